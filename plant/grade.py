"""The road's grade along the travelled distance: a :class:`GradeProfile`.

Parsed and validated as the surface profiles of :mod:`abs_plant.road` are. The compact string
form is ``"0,8@50,-3@120:20"``: comma-separated grades in per cent (rise over run × 100,
positive uphill), each but the first followed by ``@<distance in m>`` where it begins, and
optionally ``:<ramp in m>`` over which it blends linearly from the grade before (a vertical
curve; without it the grade steps). The first grade holds from 0 m.

The grade enters the car twice: gravity along the road, −m·g·sin γ, and the accelerometer,
which reads +g·sin γ at rest on an uphill (:mod:`abs_plant.accelerometer`).
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass

from abs_plant.errors import ParameterError

#: The steepest grade a profile may hold [%]: well past public roads' (about 25 %).
MAX_GRADE_PCT = 30.0


@dataclass(frozen=True, slots=True)
class GradeSegment:
    """One grade from ``start_m`` on, reached over ``ramp_m`` from the one before [m, %, m]."""

    start_m: float
    grade_pct: float
    ramp_m: float = 0.0


@dataclass(frozen=True, slots=True)
class GradeProfile:
    """Grades along the travelled distance.

    Parameters
    ----------
    segments : tuple of GradeSegment
        Strictly increasing starts, the first at 0 m with no ramp; each ramp ends before the
        next segment starts; grades within ±:data:`MAX_GRADE_PCT`.
    """

    segments: tuple[GradeSegment, ...]

    def __post_init__(self) -> None:
        if not self.segments:
            raise ParameterError("Expected at least one grade segment, but got none")
        first = self.segments[0]
        if first.start_m != 0.0 or first.ramp_m != 0.0:
            raise ParameterError("Expected the first grade to start at 0 m without a ramp, but "
                                 f"got start {first.start_m!r} m, ramp {first.ramp_m!r} m")
        for segment in self.segments:
            for name, value in (("start_m", segment.start_m), ("grade_pct", segment.grade_pct),
                                ("ramp_m", segment.ramp_m)):
                if isinstance(value, bool) or not isinstance(value, (int, float)) \
                        or not math.isfinite(value):
                    raise ParameterError(f"Expected grade {name} to be a finite number, but got "
                                         f"{value!r}")
            if not -MAX_GRADE_PCT <= segment.grade_pct <= MAX_GRADE_PCT:
                raise ParameterError(f"Expected a grade within [{-MAX_GRADE_PCT}, "
                                     f"{MAX_GRADE_PCT}] %, but got {segment.grade_pct!r}")
            if segment.ramp_m < 0.0:
                raise ParameterError(f"Expected a grade ramp >= 0 m, but got {segment.ramp_m!r}")
        for before, after in itertools.pairwise(self.segments):
            if not after.start_m > before.start_m:
                raise ParameterError("Expected grade start distances strictly increasing, but "
                                     f"got {after.start_m!r} after {before.start_m!r}")
            if before.start_m + before.ramp_m > after.start_m:
                raise ParameterError(
                    f"Expected the ramp from {before.start_m!r} m to end by the next grade at "
                    f"{after.start_m!r} m, but it runs to {before.start_m + before.ramp_m!r} m")

    @classmethod
    def flat(cls) -> GradeProfile:
        return cls((GradeSegment(0.0, 0.0),))

    @classmethod
    def parse(cls, text: str) -> GradeProfile:
        """Parse ``"0,8@50,-3@120:20"`` (module docstring).

        Raises
        ------
        ParameterError
            A malformed number, a missing or extra ``@``, or a profile that does not validate.
        """
        segments = []
        for index, item in enumerate(text.split(",")):
            item = item.strip()
            grade_text, at, where = item.partition("@")
            if index == 0 and at:
                raise ParameterError(f"Expected the first grade of {text!r} without '@' (it "
                                     f"holds from 0 m), but got {item!r}")
            if index > 0 and not at:
                raise ParameterError(f"Expected grade {index + 1} of {text!r} as "
                                     f"pct@distance_m[:ramp_m], but got {item!r}")
            start_text, colon, ramp_text = where.partition(":")
            grade = _number(grade_text, "grade in per cent", item)
            start = _number(start_text, "distance in metres after '@'", item) if at else 0.0
            ramp = _number(ramp_text, "ramp in metres after ':'", item) if colon else 0.0
            segments.append(GradeSegment(start, grade, ramp))
        return cls(tuple(segments))

    def to_string(self) -> str:
        """The inverse of :meth:`parse`."""
        items = [f"{self.segments[0].grade_pct!r}"]
        for s in self.segments[1:]:
            items.append(f"{s.grade_pct!r}@{s.start_m!r}" + (f":{s.ramp_m!r}" if s.ramp_m else ""))
        return ",".join(items)

    @property
    def starts_m(self) -> list[float]:
        return [s.start_m for s in self.segments]

    def grade_pct_at(self, distance_m: float) -> float:
        """The grade at ``distance_m`` [%] (the first one before 0 m)."""
        index = bisect.bisect_right(self.starts_m, distance_m) - 1
        if index < 0:
            return self.segments[0].grade_pct
        return grade_in_segment(distance_m, self.segments[index].start_m,
                                self.segments[index].ramp_m, self.segments[index].grade_pct,
                                self.segments[index - 1].grade_pct if index > 0 else 0.0)

    def angle_rad_at(self, distance_m: float) -> float:
        """γ = atan(grade/100) [rad], positive uphill."""
        return math.atan(self.grade_pct_at(distance_m) * 0.01)


def grade_in_segment(distance_m: float, start_m: float, ramp_m: float, grade_pct: float,
                     previous_pct: float) -> float:
    """The grade inside one segment: blended linearly from ``previous_pct`` over its ramp."""
    into = distance_m - start_m
    if ramp_m > 0.0 and into < ramp_m:
        return previous_pct + (grade_pct - previous_pct) * (into / ramp_m)
    return grade_pct


def _number(text: str, what: str, item: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise ParameterError(f"Expected a {what} in {item!r}, but got {text!r}") from None
    if not math.isfinite(value):
        raise ParameterError(f"Expected a finite {what} in {item!r}, but got {text!r}")
    return value
