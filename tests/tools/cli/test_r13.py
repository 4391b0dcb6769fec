"""``abs-bench r13`` and ``run --vehicle four-wheel`` from the command line: one short test and
the refusals (one line, non-zero exit, before any work).

The whole suite (its tests × 3 ECUs × 2 load states, and the distances) is a command that
prints its figures, not part of the default test run; here one test runs end to end with its
three ECUs.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from numpy.typing import NDArray

from abs_bench.cli import main
from abs_bench.reports import r13
from abs_plant.four_wheel_trace import FOUR_WHEEL_TRACE_DTYPE


@pytest.mark.slow
def test_one_r13_test_runs_with_its_three_ecus_and_is_judged(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = main(["r13", "--tests", "sudden-high-40", "--load", "unladen", "--no-plots",
                 "--out", str(tmp_path)])
    out = capsys.readouterr().out
    results = json.loads((tmp_path / "r13.json").read_text())
    assert set(results) == {"unladen"}
    records = results["unladen"]["sudden-high-40"]
    assert set(records) == set(r13.ECUS)
    four = records[r13.ECU_FOUR_WHEEL]
    assert code == (0 if four["passed"] else 1)
    summary = four["summary"]
    # The reference-speed error is a first-class output: measured over the stop.
    assert summary["ref_speed_error_samples"] > 50
    assert 0.0 < summary["ref_speed_error_rms_m_s"] <= summary["ref_speed_error_max_m_s"]
    assert summary["ref_speed_error_max_m_s"] < 1.0
    assert "locks >15 km/h" in four["figures"] and "sudden-high-40" in out


@pytest.mark.slow
def test_the_abs_failed_test_sees_the_warning_and_the_drivers_demand_passed_through(
        tmp_path: Path) -> None:
    code = main(["r13", "--tests", "abs-failed", "--load", "unladen", "--ecus", "four_wheel",
                 "--no-plots", "--out", str(tmp_path)])
    record = json.loads((tmp_path / "r13.json").read_text())["unladen"]["abs-failed"][
        r13.ECU_FOUR_WHEEL]
    assert code == 0 and record["passed"], record["figures"]
    summary = record["summary"]
    test = next(t for t in r13.tests() if t.key == "abs-failed")
    failed_at = r13.BRAKE_AT_S + r13.ABS_FAILED_AFTER_S
    # The warning is the ECU's own, read from AbsStatus4W on the bus: after the failure, within
    # the bound; without the ECU's status the judge fails the test.
    first = summary["ecu_first_fault"]
    assert first["fault"] == "WHEEL_SPEED_CRC"
    assert 0.0 <= first["t_s"] - failed_at <= r13.warning_bound_s(test.scenario.control_tick_s)
    without = r13.judge_abs_failed({**summary, "ecu_first_fault": None}, _empty_trace(),
                                   test.scenario)
    assert not without.passed and "no warning" in without.figures


#: Summary keys that name the in-process loop that ran (the C core's run is fused).
LOOP_KEYS = ("inprocess_loop", "inprocess_loop_fallback")


@pytest.mark.slow
@pytest.mark.parametrize(("key", "actuator", "loop"), [
    ("sudden-low-40", "torque", "fused"),
    # The C core in the Python loop: faults on the link, and the valves (neither is in the
    # four-wheel fused loop yet).
    ("abs-failed", "torque", "python"),
    ("sudden-high-40", "hydraulic", "python"),
])
def test_the_four_wheel_ecu_on_the_c_core_gets_the_python_cores_record(
        key: str, actuator: str, loop: str, tmp_path: Path) -> None:
    records = {}
    for core in ("python", "c"):
        out = tmp_path / core
        main(["r13", "--tests", key, "--load", "laden", "--ecus", "four_wheel", "--actuator",
              actuator, "--core", core, "--no-plots", "--out", str(out)])
        records[core] = json.loads((out / "r13.json").read_text())["laden"][key][
            r13.ECU_FOUR_WHEEL]
    python, c = records["python"], records["c"]
    assert "core" not in python and c.pop("core") == "c"
    assert c["summary"]["inprocess_loop"] == loop
    for record in (python, c):
        record.pop("wall_s")
        for loop_key in LOOP_KEYS:
            record["summary"].pop(loop_key, None)
    # Judged alike, figure for figure: the C firmware is the Python firmware, bit for bit.
    assert c == python
    assert python["summary"]["stopping_distance_m"] > 0


def _empty_trace() -> NDArray[np.void]:
    """Three rows of a stop: the brake applied at 1 s, nothing else."""
    trace = np.zeros(3, dtype=FOUR_WHEEL_TRACE_DTYPE)
    trace["t_s"] = [0.0, 1.0, 2.0]
    trace["pedal_front_nm"] = [0.0, 400.0, 400.0]
    return trace


@pytest.mark.parametrize(("argv", "expected"), [
    (["r13", "--tests", "nonsense"], "Expected --tests among"),
    (["r13", "--controller", "none"], "Expected --controller among"),
    (["r13", "--jobs", "0"], "Expected --jobs within [1, "),
    (["r13", "--load", "full"], "Expected --load as a comma-separated list among unladen, laden"),
    (["r13", "--ecus", "quarter_true"], "Expected --ecus to include four_wheel"),
    (["r13", "--ecu", "external"], "Expected --ecu-cmd, not --ecu external, with r13"),
    (["r13", "--bus", "auto"], "Expected --bus only with --ecu-cmd"),
    (["r13", "--core", "c", "--ecu-cmd", "abs-ecu -c {channel}"],
     "Expected --core c or --ecu-cmd, not both"),
    (["r13", "--ecu-cmd", "/nonexistent/ecu"], "executable file"),
    (["r13", "--ecu-cmd", "abs-ecu -c {channel}", "--ecus", "nonsense"],
     "Expected --ecus as a comma-separated list among four_wheel, four_wheel_true"),
    (["run", "--bus", "inprocess", "--vehicle", "four-wheel", "--vehicle-noise", "0.1"],
     "Expected no --vehicle-noise with --vehicle four-wheel"),
    (["run", "--bus", "inprocess", "--rear-axle", "individual"],
     "--rear-axle only with --vehicle four-wheel"),
])
def test_bad_four_wheel_options_are_one_line(argv: list[str], expected: str, tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    code = main([*argv, "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code != 0 and len(err) == 1 and expected in err[0], err
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_the_suite_runs_on_the_car_options_it_is_given_and_on_the_defaults_without() -> None:
    car = (("tyre", "burckhardt"), ("body", "sprung"), ("accelerometer", "mounted"))
    chosen = [t.scenario for t in r13.tests("laden", car)]
    chosen += list(r13.distance_scenarios("laden", car).values())
    assert all((s.tyre, s.body, s.accelerometer) == ("burckhardt", "sprung", "mounted")
               and s.load_state == "laden" for s in chosen)
    plain = [t.scenario for t in r13.tests("laden")] + list(
        r13.distance_scenarios("laden").values())
    assert all((s.tyre, s.body, s.accelerometer) == ("paper", "rigid", "ideal") for s in plain)
    assert [s.replace(tyre="burckhardt", body="sprung", accelerometer="mounted")
            for s in plain] == chosen
