"""A faulty tone wheel under a wheel's sensor: :class:`ToneWheelFault`, :class:`FaultyWheelSensor`.

Where :mod:`abs_plant.wheel_dropout` cuts a sensor off (it reads 0), a tone-wheel fault leaves
it reading, wrongly, the way a real one does (:mod:`abs_plant.tone_wheel`):

* ``missing-tooth``: one tooth of the 48 gives no edge (broken off, filled with dirt), so once
  per revolution one period is two pitches long and the period measurement reads about half
  the wheel's speed for that period: a dip of 50 % every revolution, every ~60 ms at 100 rad/s,
  longer and slower as the wheel slows;
* ``air-gap=MM``: the sensor sits MM millimetres off the tone wheel (a loose sensor, a worn
  bearing), so its signal is too weak below a speed that grows with the gap (16 rad/s, 4.8 m/s
  at 1.5 mm): the wheel reads 0 under that speed, and normally above it.

The compact form is ``"FL@2:missing-tooth"`` or ``"FR@0:air-gap=1.5"``: the wheel, the time the
fault starts [s] and its kind. Until then the wheel reads as the bench's other sensors do, so
a faulted run is the healthy run up to that time; from then on that wheel's reading is the
period measurement (:class:`~abs_plant.tone_wheel.EdgeSpeedometer`) of its tone wheel
(:class:`~abs_plant.tone_wheel.ToneWheel`), which has turned with the wheel from the start.
The car's own ω is untouched: only what the ECU is sent changes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from abs_plant.errors import ParameterError
from abs_plant.tone_wheel import EdgeSpeedometer, ToneWheel, ToneWheelParams
from abs_plant.wheel_dropout import EDGE_S, WHEEL_NAMES, check_wheel_and_start, split_wheel

MISSING_TOOTH = "missing-tooth"
AIR_GAP = "air-gap"
KINDS = (MISSING_TOOTH, AIR_GAP)
#: The tooth that is missing (which one does not matter: the wheel's angle starts at 0).
_MISSING_INDEX = 0
#: How long the tone wheel turns before t = 0 at the initial speed, so that its period
#: measurement reads from the first tick [s] (the speedometer's timeout).
_PRE_ROLL_S = 0.05


@dataclass(frozen=True, slots=True)
class ToneWheelFault:
    """One wheel's tone-wheel fault from ``from_s`` on.

    Attributes
    ----------
    wheel : int in [0, 3]
        FL, FR, RL, RR.
    from_s : float >= 0 [s]
    kind : {"missing-tooth", "air-gap"}
    air_gap_mm : float > 0 [mm] or None
        ``air-gap`` only: the sensor's distance from the tone wheel (nominal 0.8 mm).
    """

    wheel: int
    from_s: float
    kind: str
    air_gap_mm: float | None = None

    def __post_init__(self) -> None:
        check_wheel_and_start("tone-wheel fault", self.wheel, self.from_s)
        if self.kind not in KINDS:
            raise ParameterError(f"Expected a tone-wheel fault among {', '.join(KINDS)}, but "
                                 f"got {self.kind!r}")
        if (self.kind == AIR_GAP) != (self.air_gap_mm is not None):
            raise ParameterError(f"Expected an air gap [mm] with {AIR_GAP} and only with it, "
                                 f"but got {self.kind!r} with {self.air_gap_mm!r}")
        if self.air_gap_mm is not None and not (
                math.isfinite(self.air_gap_mm) and self.air_gap_mm > 0.0):
            raise ParameterError(f"Expected an air gap > 0 mm, but got {self.air_gap_mm!r}")

    def active(self, t_s: float) -> bool:
        """Whether the fault has started at ``t_s`` (to within :data:`EDGE_S`)."""
        return t_s >= self.from_s - EDGE_S

    @classmethod
    def parse(cls, text: str) -> ToneWheelFault:
        """``"FL@2:missing-tooth"`` or ``"FL@2:air-gap=1.5"`` (module docstring).

        Raises
        ------
        ParameterError
            Another wheel name or kind, a missing ``@`` or ``:``, a bad number.
        """
        form = (f"WHEEL@FROM_S:KIND with WHEEL among {', '.join(WHEEL_NAMES)} and KIND "
                f"{MISSING_TOOTH} or {AIR_GAP}=MM")
        wheel, rest = split_wheel(text, "tone-wheel fault", form)
        start_text, colon, kind_text = rest.partition(":")
        if not colon:
            raise ParameterError(f"Expected a tone-wheel fault as {form}, but got {text!r}")
        kind, equals, gap_text = kind_text.partition("=")
        try:
            start = float(start_text)
            gap = float(gap_text) if equals else None
        except ValueError:
            raise ParameterError(f"Expected numbers in the tone-wheel fault {text!r}") from None
        if kind not in KINDS:
            raise ParameterError(f"Expected a tone-wheel fault as {form}, but got {text!r}")
        return cls(wheel, start, kind, gap)

    def to_string(self) -> str:
        """The inverse of :meth:`parse`."""
        tail = "" if self.air_gap_mm is None else f"={self.air_gap_mm!r}"
        return f"{WHEEL_NAMES[self.wheel]}@{self.from_s!r}:{self.kind}{tail}"


class FaultyWheelSensor:
    """The faulted wheel's tone wheel and period measurement, ticked with the wheel.

    Parameters
    ----------
    fault : ToneWheelFault
    omega0_rad_s : float >= 0 [rad/s]
        The wheel's speed at t = 0 (it has turned at that speed for a while before).
    params : ToneWheelParams, optional
    """

    def __init__(self, fault: ToneWheelFault, omega0_rad_s: float,
                 params: ToneWheelParams | None = None) -> None:
        self.fault = fault
        self.params = params or ToneWheelParams()
        # The sensor's clock starts the pre-roll before t = 0: its capture timer counts from 0
        # there (a count < 0 means "no edge yet").
        self.wheel = ToneWheel(self.params)
        self.speedometer = EdgeSpeedometer(self.params)
        steps = 50
        for k in range(1, steps + 1):
            t = k * _PRE_ROLL_S / steps
            self.wheel.advance(omega0_rad_s * t, t)
            self.speedometer.update(self.wheel.reading(), t)
        self._omega = omega0_rad_s
        self._faulted = False

    def measure(self, omega_rad_s: float, t_s: float) -> float:
        """Turn the tone wheel to ``t_s`` (ω taken linear from the last call's) and read it.

        Returns
        -------
        float [rad/s]
            The period measurement of the faulted sensor.
        """
        if not self._faulted and self.fault.active(t_s):
            self._faulted = True
            if self.fault.kind == MISSING_TOOTH:
                self.wheel.set_faults(missing_tooth=_MISSING_INDEX)
            else:
                assert self.fault.air_gap_mm is not None
                self.wheel.set_faults(air_gap_m=self.fault.air_gap_mm * 1e-3)
        t = t_s + _PRE_ROLL_S
        if t > self.wheel.t_s:
            swept = 0.5 * (self._omega + omega_rad_s) * (t - self.wheel.t_s)
            self.wheel.advance(self.wheel.angle_rad + swept, t)
        self._omega = omega_rad_s
        return self.speedometer.update(self.wheel.reading(), t)
