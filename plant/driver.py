"""The driver's brake-pedal demand over time: a :class:`PedalProfile`.

The demand is the torque the driver asks for; the ECU may apply less (ABS) but never more. It is
given as ``(t_s, torque_nm)`` breakpoints, linearly interpolated (a ramp), held before the
first and after the last; a step is two breakpoints at the same time. The default is the
paper's emergency stop: full 4000 N·m from t = 0. String form for command lines and scenario
files: ``"torque@time"`` items, e.g. ``"0@0,4000@0.2"`` (a 0.2 s ramp) or
``"0@0,0@0.5,4000@0.5"`` (a step at 0.5 s); a single ``"4000"`` is constant.
"""

from __future__ import annotations

import bisect
from collections.abc import Iterable
from dataclasses import dataclass

from abs_plant._checks import as_finite_float, non_negative
from abs_plant.errors import ParameterError


@dataclass(frozen=True, slots=True)
class PedalProfile:
    """Piecewise-linear pedal demand.

    Parameters
    ----------
    breakpoints : tuple of (float >= 0 [s], float >= 0 [N·m])
        Times non-decreasing; at most two breakpoints share a time (a step).
    """

    breakpoints: tuple[tuple[float, float], ...] = ((0.0, 4000.0),)

    def __post_init__(self) -> None:
        if not self.breakpoints:
            raise ParameterError("Expected at least one pedal breakpoint, but got none")
        cleaned = []
        for t_s, torque in self.breakpoints:
            cleaned.append(
                (
                    non_negative("pedal breakpoint time", t_s, ParameterError, "s"),
                    non_negative("pedal demand", torque, ParameterError, "N·m"),
                )
            )
        times = [t for t, _ in cleaned]
        for i in range(1, len(times)):
            if times[i] < times[i - 1]:
                raise ParameterError(
                    f"Expected pedal breakpoint times non-decreasing, but got {times[i]!r} "
                    f"after {times[i - 1]!r}"
                )
            if i >= 2 and times[i] == times[i - 2]:
                raise ParameterError(
                    f"Expected at most two pedal breakpoints at t = {times[i]!r} s, but got more"
                )
        object.__setattr__(self, "breakpoints", tuple(cleaned))

    @classmethod
    def constant(cls, torque_nm: float) -> PedalProfile:
        """The same demand for the whole run."""
        return cls(((0.0, torque_nm),))

    @classmethod
    def from_pairs(cls, pairs: Iterable[tuple[float, float]]) -> PedalProfile:
        """From ``(t_s, torque_nm)`` pairs."""
        return cls(tuple((t, q) for t, q in pairs))

    @classmethod
    def parse(cls, text: str) -> PedalProfile:
        """Parse ``"0@0,4000@0.2"`` (see the module docstring)."""
        pairs = []
        for item in text.split(","):
            torque_text, sep, time_text = item.strip().partition("@")
            try:
                torque = float(torque_text)
                t_s = float(time_text) if sep else 0.0
            except ValueError:
                raise ParameterError(
                    f"Expected pedal items as torque_nm@time_s, but got {item.strip()!r}"
                ) from None
            pairs.append((t_s, torque))
        return cls.from_pairs(pairs)

    def to_string(self) -> str:
        """The inverse of :meth:`parse`."""
        return ",".join(f"{torque!r}@{t_s!r}" for t_s, torque in self.breakpoints)

    def demand_nm(self, t_s: float) -> float:
        """Pedal demand at time ``t_s`` [s] → [N·m].

        At a step (two breakpoints at the same time) the later value applies from that time on.
        """
        t_s = as_finite_float("t_s", t_s, ParameterError, "s")
        points = self.breakpoints
        times = [t for t, _ in points]
        after = bisect.bisect_right(times, t_s)
        if after == 0:
            return points[0][1]
        if after == len(points):
            return points[-1][1]
        (t0, q0), (t1, q1) = points[after - 1], points[after]
        # t0 < t1 here: equal times are both <= t_s, so bisect_right has passed them.
        return q0 + (q1 - q0) * (t_s - t0) / (t1 - t0)
