"""Float → fixed-point conversion, once, for everything that turns a real number into firmware.

The firmware never sees a float: the generators (``abs-bench lutgen``, ``abs-bench calibrate``)
and the command line (``abs-ecu --z0 0.9``, the PID gains) convert their real numbers to
integers at configuration time, and they all do it here, with one rule: **scale, round to
nearest, then saturate** (CMSIS-DSP's ``toQ15`` in ``cmsisdsp/fixedpoint.py`` does the same
steps). Ties round towards +inf, like the firmware's own rounding shift
(:func:`abs_ecu.q15.rshift_round`), so a value exactly k + ½ LSB converts as an integer shift
would; CMSIS's ``np.round`` would send it to the even neighbour instead. The two differ only on
exact ties, which no generated value of this project hits (``lutgen --check`` and ``calibrate
--check`` regenerate the packaged files through this module).

This module is on the configuration side, not the control path: it uses floats, and no module of
the control path imports it (``tests/ecu/test_nofloat.py`` checks both).
"""

from __future__ import annotations

from abs_ecu.errors import FloatConversionError
from abs_ecu.q15 import Q15_MAX, Q15_MIN, Q15_ONE


def round_half_up(x: float) -> int:
    """The integer nearest to ``x``, ties towards +inf: ⌊x + ½⌋, evaluated exactly.

    ``(x + 0.5) // 1`` in floating point would round the sum first and take the float just
    below a half (0.49999999999999994) up to 1; the fraction x − ⌊x⌋ is exact, so it is
    compared instead.

    Raises
    ------
    FloatConversionError
        ``x`` is NaN or infinite.
    """
    if x != x:
        raise FloatConversionError("Expected a finite number to convert, but got NaN.")
    if x in (float("inf"), float("-inf")):
        raise FloatConversionError(f"Expected a finite number to convert, but got {x}.")
    whole = x // 1
    return int(whole) + (1 if x - whole >= 0.5 else 0)


def fixed_from_float(x: float, scale: int, lo: int, hi: int) -> int:
    """``x`` in units of 1/``scale``: round_half_up(x · scale), saturated to [lo, hi].

    Parameters
    ----------
    x : float
        The real value; ±inf (or a product beyond the float range) saturates.
    scale : int > 0
        Integer units per unit of ``x`` (2¹⁵ for Q15, 10 for N·m → 0.1 N·m).
    lo, hi : int
        The target's range (its register width), lo <= hi.

    Raises
    ------
    FloatConversionError
        ``x`` is NaN.

    Notes
    -----
    Scaling and overflow: the product x · scale is a float64; a power-of-two scale multiplies
    exactly, so for Q formats the only rounding is the one stated.
    """
    if x != x:
        raise FloatConversionError("Expected a finite number to convert, but got NaN.")
    scaled = x * scale
    if scaled == float("inf"):
        return hi
    if scaled == float("-inf"):
        return lo
    value = round_half_up(scaled)
    return hi if value > hi else lo if value < lo else value


def q15_from_float(x: float) -> int:
    """``x`` in Q15: round_half_up(x · 2¹⁵), saturated to [−32768, 32767].

    Values in [−1, 1) map into range; others saturate (1.0 → 32767).
    """
    return fixed_from_float(x, Q15_ONE, Q15_MIN, Q15_MAX)
