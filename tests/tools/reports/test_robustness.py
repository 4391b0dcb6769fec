"""``abs-bench robustness``: issue 21's cases judged with r13's measures, and its command line.

The decisive cases first: the estimator defect of issue 21 (+0.05 m/s² unlearned on snow from
120 km/h, braking from t = 0) must stop within 1.10 × the bound, then the offsets of ±0.3 m/s²
and the grade of 0.5 % that is the +0.05 m/s² offset's worth, and a grade that changes mid-stop.
In-process on the C core (the faster); ``tests/ecu/test_reference_offsets.py`` runs the same
offsets on the Python core through ``abs_bench.reports.accel_offsets``.
"""

from __future__ import annotations

import itertools
import json
import math
from pathlib import Path

import pytest

from abs_bench.campaigns.bounds import (
    effective_friction,
    grade_pieces,
    point_mass_over_pieces,
    road_bound_m,
)
from abs_bench.cli import main
from abs_bench.reports import robustness
from abs_bench.reports.accel_offsets import BOUND_SHARE_MAX, fmt_ratio
from abs_bench.reports.four_wheel import point_mass_params
from abs_bench.reports.kinematics import PointMass
from abs_plant.four_wheel_scenario import FourWheelScenario
from abs_plant.grade import GradeProfile
from abs_plant.road import SurfaceProfile

CASES = {case.key: case for case in robustness.cases()}


def _run(key: str) -> dict[str, object]:
    return robustness.run_case(CASES[key], "c")


def test_the_issue_21_defect_case_stops_within_its_bound() -> None:
    row = _run("offset+0.05-snow")
    assert row["stopped"], row
    assert row["over_bound"] is not None and row["over_bound"] <= BOUND_SHARE_MAX, row
    assert row["passed"], row["failed"]


@pytest.mark.parametrize("key", ["offset-0.3-snow", "offset+0.3-snow"])
def test_offsets_of_either_sign_up_to_0_3_stop_within_the_bound(key: str) -> None:
    row = _run(key)
    assert row["stopped"] and row["over_bound"] <= BOUND_SHARE_MAX, row
    assert row["passed"], row["failed"]


def test_the_grade_that_is_the_issues_offset_stops_within_its_bound() -> None:
    # 0.5 % uphill reads +0.049 m/s² on the accelerometer; the bound is the grade's own (the
    # uphill helps the point mass too), so the ratio is not the flat road's.
    row = _run("grade+0.5-snow")
    flat = FourWheelScenario.from_mapping({**CASES["grade+0.5-snow"].scenario.to_mapping(),
                                           "grade_pct": 0})
    flat_bound = PointMass(flat.road_left.segments[0][1].peak_friction,
                           point_mass_params(flat), flat.initial_speed_m_s
                           ).distance_to_speed_m(flat.stop_speed_m_s)
    assert row["bound_m"] < flat_bound
    assert row["stopped"] and row["over_bound"] <= BOUND_SHARE_MAX, row


def test_a_downhill_step_mid_stop_is_run_and_judged_against_its_own_bound() -> None:
    row = _run("grade-change-dry")
    assert row["stopped"], row
    # The bound on that road: flat for 30 m, then −8 %: longer than the flat road's.
    case = CASES["grade-change-dry"].scenario
    flat = PointMass(case.road_left.segments[0][1].peak_friction, point_mass_params(case),
                     case.initial_speed_m_s).distance_to_speed_m(case.stop_speed_m_s)
    assert row["bound_m"] > flat
    assert row["distance_m"] >= row["bound_m"]


# -- the bound on that road ---------------------------------------------------------------------


def test_one_piece_is_the_point_mass_itself() -> None:
    params = point_mass_params(FourWheelScenario())
    mass = PointMass(0.8, params, 30.0)
    assert point_mass_over_pieces([(0.0, 0.8)], params, 30.0, 1.11) == \
        mass.distance_to_speed_m(1.11)
    assert road_bound_m([(0.0, 0.8)], GradeProfile.flat(), 12.0, params, 30.0, 1.11) == \
        mass.distance_to_speed_m(1.11)


def test_the_effective_friction_on_a_grade() -> None:
    angle = math.atan(0.08)
    assert effective_friction(0.19, 8.0) == pytest.approx(0.19 * math.cos(angle) + math.sin(angle))
    assert effective_friction(0.19, -8.0) < 0.19 < effective_friction(0.19, 8.0)


def test_a_ramp_is_bounded_by_its_steeper_uphill_end() -> None:
    pieces = grade_pieces(GradeProfile.parse("6,-6@80:40"), 20.0)
    assert pieces[0] == (0.0, 60.0, 6.0)
    ramp = [p for p in pieces if 60.0 <= p[0] < 100.0]
    assert len(ramp) == 32 and all(p[2] >= -6.0 for p in ramp)
    for (start, end, pct), (_, _, after) in itertools.pairwise(ramp):
        assert end > start and pct > after  # falling: each piece at its upper end
    assert pieces[-1] == (100.0, math.inf, -6.0)


def test_no_bound_where_the_point_mass_cannot_stop() -> None:
    params = point_mass_params(FourWheelScenario())
    assert road_bound_m([(0.0, 0.05)], GradeProfile.parse("-10"), 0.0, params, 20.0, 1.11) is None


def test_a_mu_jump_gives_each_axle_its_own_surface() -> None:
    params = FourWheelScenario().params
    a, b = params.cog_to_front_axle_m, params.cog_to_rear_axle_m
    road = SurfaceProfile.parse("snow,dry_asphalt@50")
    snow, dry = (s.peak_friction for _, s in road.segments)
    mixed = robustness.axle_friction(dry, snow, params)
    # Front on dry, rear on snow: between the two, and above the static share's mean (braking
    # loads the front, which grips more).
    share = b / (a + b)
    assert dry * share + snow * (1 - share) < mixed < dry
    assert robustness.axle_friction(snow, snow, params) == snow
    # The front axle reaches the dry road a m before the centre of gravity, the rear b m after.
    assert robustness.friction_pieces(road, 10.0, params) == [
        (0.0, snow), (50.0 - a - 10.0, mixed), (50.0 + b - 10.0, dry)]


# -- the command line ---------------------------------------------------------------------------


def test_the_campaign_writes_its_report_and_json(tmp_path: Path,
                                                 capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["robustness", "--cases", "grade-change-dry", "--out", str(tmp_path)])
    data = json.loads((tmp_path / "robustness.json").read_text())
    [row] = data["cases"]
    assert code == (0 if row["passed"] else 1)
    report = (tmp_path / "robustness.md").read_text()
    assert "| grade-change-dry |" in report and "## Not covered" in report
    assert "grade-change-dry" in capsys.readouterr().out


def test_every_case_runs_on_the_car_the_options_name() -> None:
    car = (("tyre", "burckhardt"), ("actuator", "hydraulic"))
    hostile = robustness.cases(car)
    assert [c.key for c in hostile] == list(CASES)
    assert all((c.scenario.tyre, c.scenario.actuator) == ("burckhardt", "hydraulic")
               for c in hostile)
    # Only the car changes: each case's scenario is the default case's with the two fields.
    for case in hostile:
        assert case.scenario == CASES[case.key].scenario.replace(tyre="burckhardt",
                                                                 actuator="hydraulic")


def test_the_bound_takes_the_tyres_own_peak() -> None:
    # Cobblestone peaks at 0.906 on the paper's curve and at 1.00 on Burckhardt's own law: a
    # bound from the paper's peak would be 10 % too kind to the firmware on Burckhardt's tyre.
    paper = CASES["jump-wet-cobble-100"].scenario
    burckhardt = paper.replace(tyre="burckhardt")
    cobble = paper.road_left.segments[1][1]
    assert robustness.surface_peak(paper, cobble) == pytest.approx(0.906, abs=1e-3)
    assert robustness.surface_peak(burckhardt, cobble) == pytest.approx(1.000, abs=2e-3)
    p = paper.params
    assert robustness.friction_pieces(paper.road_left, 0.0, p) == robustness.friction_pieces(
        paper.road_left, 0.0, p, lambda s: robustness.surface_peak(paper, s))
    kind = robustness.friction_pieces(paper.road_left, 0.0, p)[-1][1]
    own = robustness.friction_pieces(paper.road_left, 0.0, p,
                                     lambda s: robustness.surface_peak(burckhardt, s))[-1][1]
    assert (kind, own) == (pytest.approx(0.906, abs=1e-3), pytest.approx(1.000, abs=2e-3))


@pytest.mark.slow
def test_the_campaign_on_another_car_says_so_in_its_report_and_json(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    key = "offset+0.05-snow"
    code = main(["robustness", "--cases", key, "--tyre", "burckhardt",
                 "--out", str(tmp_path)])
    data = json.loads((tmp_path / "robustness.json").read_text())
    [row] = data["cases"]
    assert code == (0 if row["passed"] else 1)
    assert data["car"] == {"tyre": "burckhardt"}
    assert "The car: `--tyre burckhardt`" in (tmp_path / "robustness.md").read_text()
    # A run on that tyre, not the default car's: its distance differs.
    assert row["distance_m"] != _run(key)["distance_m"]
    capsys.readouterr()


@pytest.mark.parametrize(("argv", "words"), [
    (["robustness", "--cases", "nope"], "Expected --cases among"),
    (["robustness", "--jobs", "0"], "Expected --jobs within [1,"),
    (["robustness", "--bus", "socketcan:vcan0"], "Expected --bus only with --ecu-cmd"),
    (["robustness", "--ecu", "external"], "Expected --ecu-cmd, not --ecu external"),
    (["robustness", "--ecu-cmd", "no-such-ecu-program -c {channel}"], "no-such-ecu-program"),
    (["run", "--bus", "inprocess", "--grade", "3"],
     "Expected --grade only with --vehicle four-wheel"),
    (["run", "--bus", "inprocess", "--vehicle", "four-wheel", "--grade", "40"],
     "Expected a grade within [-30.0, 30.0] %, but got 40.0"),
    (["run", "--bus", "inprocess", "--vehicle", "four-wheel", "--grade", "0,5@x"],
     "Expected a distance in metres after '@' in '5@x', but got 'x'"),
])
def test_bad_input_is_one_line_and_exit_2(argv: list[str], words: str, tmp_path: Path,
                                          capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert words in err and err.count("\n") == 1, err
    assert not (tmp_path / "out" / "robustness.json").exists()


@pytest.mark.slow
@pytest.mark.parametrize("key", ["wheel-dropout-fl-snow", "wheel-glitch-fl-snow",
                                 "tone-wheel-missing-tooth-fl-dry", "tone-wheel-air-gap-fl-snow"])
def test_one_dead_wheel_speed_sensor_degrades_only_its_wheel(key: str) -> None:
    # Before per-wheel degradation the firmware latched WHEEL_SPEED_IMPLAUSIBLE and all four
    # wheels locked under the driver's torque (the degraded mask and the ECU's state on the
    # way: tests/equivalence/test_apps.py).
    row = _run(key)
    assert row["stopped"] and row["over_bound"] <= BOUND_SHARE_MAX, row
    assert row["passed"], row["failed"]


@pytest.mark.bus
def test_another_ecu_program_is_judged_case_by_case_as_the_bench_ecu(tmp_path: Path) -> None:
    """``--ecu-cmd``: the native C ECU (no Python in it) in lockstep over the bus gives the row
    the C core gives in-process, field by field; only the core and the ECU's status (read from
    its frames on the bus) say which ran."""
    from abs_ecu.c_native import build_native

    native = build_native().artefact
    key = "offset-0.3-dry"
    assert main(["robustness", "--cases", key, "--core", "c",
                 "--out", str(tmp_path / "bench")]) in (0, 1)
    cmd = f"env -i {native} --vehicle four-wheel -c {{channel}} --watchdog-ms 10000"
    code = main(["robustness", "--cases", key, "--bus", "socketcan:vcan0", "--ecu-cmd", cmd,
                 "--out", str(tmp_path / "cmd")])
    [bench] = json.loads((tmp_path / "bench" / "robustness.json").read_text())["cases"]
    [other] = json.loads((tmp_path / "cmd" / "robustness.json").read_text())["cases"]
    assert code == (0 if other["passed"] else 1)
    assert other["core"] == "ecu-cmd" and bench["core"] == "c"
    assert other["ecu_final_state"] is not None  # read from the ECU's frames on the bus
    same = {k: v for k, v in other.items()
            if k not in ("core", "ecu_first_fault", "ecu_final_state")}
    assert same == {k: bench[k] for k in same}
    assert (tmp_path / "cmd" / "ecu-cmd" / key / "bus.log").stat().st_size > 0


@pytest.mark.parametrize(("ratio", "text"), [
    (1.1000926, "1.1001"),     # over the bar: printed over it (3 decimals read "1.100")
    (1.10000004, "1.10000004"),  # beyond 7 decimals: every digit
    (1.0999, "1.100"),         # under it: 1.100 is not over 1.1, three decimals do
    (1.2345, "1.234"),
    (0.5, "0.500"),
    (None, "–"),
])
def test_a_ratio_is_printed_on_its_side_of_the_bar(ratio: float | None, text: str) -> None:
    assert BOUND_SHARE_MAX == 1.10
    assert fmt_ratio(ratio) == text
