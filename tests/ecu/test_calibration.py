"""The calibration data: loading rules, the schedule's shape, and regeneration by the tool."""

from __future__ import annotations

import json

import pytest

from abs_bench.generators import calibrate
from abs_ecu.calibration import CalibrationError, default_calibration, parse_calibration
from abs_ecu.friction import surface_class_of, z0_schedule_q15
from abs_ecu.lag import Z0_MAX_Q15, Z0_MIN_Q15


def _text() -> str:
    return calibrate.default_path().read_text(encoding="utf-8")


def test_packaged_calibration_loads_and_schedule_stays_in_the_papers_range() -> None:
    cal = default_calibration()
    for mu in range(0, 32768, 97):
        assert Z0_MIN_Q15 <= z0_schedule_q15(mu, cal.z0_schedule) <= Z0_MAX_Q15
    # Each surface's own μ(λ_d) classifies as that surface.
    for index, mu in enumerate(cal.surface_mu_q14):
        assert surface_class_of(mu, cal.surface_mu_q14) == index + 1


@pytest.mark.parametrize("mutate", [
    lambda d: d["values"].__setitem__("drag_q32", 6428.5),
    lambda d: d["values"].__setitem__("bogus", 1),
    lambda d: d.__setitem__("sha256", "0" * 64),
    lambda d: d["values"].__setitem__("z0_default_q15", 40000),
])
def test_bad_files_are_refused_with_a_clear_error(mutate) -> None:  # type: ignore[no-untyped-def]
    doc = json.loads(_text())
    mutate(doc)
    with pytest.raises(CalibrationError, match="Expected"):
        parse_calibration(json.dumps(doc))


def test_plateau_schedule_is_flat_around_each_surface() -> None:
    points = [(3000, 31000), (9000, 27000), (13000, 30000)]
    schedule = calibrate.plateau_schedule(points)
    for mu, z0 in points:
        assert z0_schedule_q15(mu - 200, tuple(map(tuple, schedule))) == z0  # type: ignore[arg-type]
        assert z0_schedule_q15(mu + 200, tuple(map(tuple, schedule))) == z0  # type: ignore[arg-type]


@pytest.mark.slow
def test_calibration_file_is_what_the_tool_regenerates() -> None:
    assert calibrate.check() is None
