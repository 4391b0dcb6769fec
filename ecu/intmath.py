"""Integer helpers the firmware needs beyond :mod:`abs_ecu.q15`: rounded division.

Kept apart from the Q15 helpers because they are not Q-format operations: they divide by a
calibration constant (a tick length, a reference speed), which an MCU does with ``SDIV`` or, for
constants, a compiler-generated multiply.
"""

from __future__ import annotations


def div_round(num: int, den: int) -> int:
    """num / den rounded to nearest, ties away from zero, for den > 0.

    Parameters
    ----------
    num : int
        Dividend (any sign; the caller states its width).
    den : int > 0
        Divisor.

    Returns
    -------
    int
        round(num / den); symmetric in the sign of ``num`` (Python's ``//`` alone floors, which
        would bias negative increments by up to one LSB every tick).

    Notes
    -----
    Scaling and overflow: the quotient's format is num's format minus den's; adding den/2 needs
    one bit of headroom above |num|.
    """
    if den <= 0:
        raise ValueError(f"Expected a divisor > 0, but got {den}.")
    if num >= 0:
        return (num + (den >> 1)) // den
    return -((-num + (den >> 1)) // den)
