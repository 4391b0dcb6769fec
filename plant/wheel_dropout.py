"""A wheel-speed sensor that drops out: :class:`WheelDropout`.

An open circuit or an air gap too wide gives the ECU no pulses, so the wheel reads 0 rad/s
whatever it turns at. The compact form is ``"FL@2"`` (the front-left sensor reads 0 from 2 s
on) or ``"FL@2:0.5"`` (for 0.5 s, then it reads again). The car's own ω is untouched: only what
the ECU is sent changes (:class:`~abs_plant.four_wheel_car.FourWheelPlant`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from abs_plant.errors import ParameterError

#: The wheels in the car's order (:data:`abs_plant.four_wheel_dynamics.WHEELS`).
WHEEL_NAMES = ("FL", "FR", "RL", "RR")
#: Times closer than this to an end count as at it [s].
EDGE_S = 1e-9


def check_wheel_and_start(what: str, wheel: int, from_s: float) -> None:
    """Refuse a wheel-speed sensor's fault on no wheel of the car or starting before 0 s.

    Parameters
    ----------
    what : str
        The fault, as the message names it (``"dropout"``).
    wheel : int
        The wheel's index in :data:`WHEEL_NAMES`.
    from_s : float [s]
        When the fault starts.

    Raises
    ------
    ParameterError
        A wheel outside [0, 3] (or a bool), a start < 0 s or not finite.
    """
    if wheel not in range(4) or isinstance(wheel, bool):
        raise ParameterError(f"Expected a {what}'s wheel within [0, 3], but got {wheel!r}")
    if not math.isfinite(from_s) or from_s < 0.0:
        raise ParameterError(f"Expected a {what}'s start >= 0 s, but got {from_s!r}")


def split_wheel(text: str, what: str, form: str) -> tuple[int, str]:
    """A sensor fault's compact form ``WHEEL@REST`` → the wheel's index and ``REST``.

    Parameters
    ----------
    text : str
        Surrounding white space is ignored.
    what, form : str
        The fault and its whole form, as the message names them (``"dropout"``,
        ``"WHEEL@FROM_S[:FOR_S] with WHEEL among …"``).

    Raises
    ------
    ParameterError
        No ``@``, or a wheel not among :data:`WHEEL_NAMES`.
    """
    name, at, rest = text.strip().partition("@")
    if not at or name not in WHEEL_NAMES:
        raise ParameterError(f"Expected a {what} as {form}, but got {text!r}")
    return WHEEL_NAMES.index(name), rest


@dataclass(frozen=True, slots=True)
class WheelDropout:
    """One sensor reading 0 from ``from_s`` for ``for_s`` (None: to the end) [s]."""

    wheel: int
    from_s: float
    for_s: float | None = None

    def __post_init__(self) -> None:
        check_wheel_and_start("dropout", self.wheel, self.from_s)
        if self.for_s is not None and (not math.isfinite(self.for_s) or self.for_s <= 0.0):
            raise ParameterError(f"Expected a dropout's duration > 0 s, but got {self.for_s!r}")

    def active(self, t_s: float) -> bool:
        """Whether the sensor reads 0 at ``t_s`` (the ends to within :data:`EDGE_S`, so that
        50 ms from a tick is 50 ticks of 1 ms whatever the sum's last bit)."""
        return t_s >= self.from_s - EDGE_S and (
            self.for_s is None or t_s < self.from_s + self.for_s - EDGE_S)

    @classmethod
    def parse(cls, text: str) -> WheelDropout:
        """``"FL@2"`` or ``"FL@2:0.5"`` (module docstring).

        Raises
        ------
        ParameterError
            Another wheel name, a missing ``@``, a bad number.
        """
        wheel, when = split_wheel(text, "dropout", f"WHEEL@FROM_S[:FOR_S] with WHEEL among "
                                  f"{', '.join(WHEEL_NAMES)}")
        start_text, colon, for_text = when.partition(":")
        try:
            start = float(start_text)
            duration = float(for_text) if colon else None
        except ValueError:
            raise ParameterError(f"Expected numbers of seconds in the dropout {text!r}, but got "
                                 f"{when!r}") from None
        return cls(wheel, start, duration)

    def to_string(self) -> str:
        """The inverse of :meth:`parse`."""
        tail = "" if self.for_s is None else f":{self.for_s!r}"
        return f"{WHEEL_NAMES[self.wheel]}@{self.from_s!r}{tail}"
