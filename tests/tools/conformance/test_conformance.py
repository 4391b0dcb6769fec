"""``abs-bench conformance``: our ECUs pass, and each deliberately broken ECU fails for its reason.

The broken ECUs are the bench's Python ECU with one defect each (``broken_ecus/`` here); each
is judged on the check its defect breaks, and the JUnit XML must name that check's failure with
the reason. Our Python ECU and the native C ECU pass every check; for the four-wheel car
(``--vehicle four-wheel``) so do its Python ECU, its C firmware in ``abs-ecu`` (SIL) and the
native C ECU, and broken four-wheel ECUs fail for their reasons. The fault reactions' codes
and bounds are read from ``docs/bus-contract.md`` (a table without a check's row is refused).
"""

from __future__ import annotations

import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from abs_bench.cli import main
from abs_bench.conformance.cases import STIMULUS_GAP_LIMIT_S, fault_cases
from abs_bench.conformance.checks import CheckResult, Sessions, check_names
from abs_bench.conformance.driver import Session, TickRecord
from abs_bench.conformance.report import (
    INCONCLUSIVE,
    failed_verdicts,
    junit_verdicts,
    junit_xml,
    markdown,
)
from abs_bench.conformance.wire import conformance_wire
from abs_bench.errors import BenchError
from abs_ecu.c_native import build_native

BUS = ["--bus", "socketcan:vcan0", "--quiet"]
BROKEN = Path(__file__).parent / "broken_ecus" / "broken_ecu.py"


def _abs_ecu() -> str:
    return str(Path(sys.executable).parent / "abs-ecu")


def _verdicts(out: Path) -> dict[str, str | None]:
    """Each check's failure message (None: passed), from the JUnit XML."""
    return junit_verdicts(out / "conformance.xml")


def passed_or_inconclusive(status: int, out: Path, verdicts: dict[str, str | None]) -> None:
    """Nothing failed; PASS (exit 0), or INCONCLUSIVE (exit 3) where the bench stalled on this
    machine in every attempt of a session. The checks no stall can excuse passed outright."""
    assert failed_verdicts(verdicts) == {}
    report = (out / "conformance.md").read_text()
    assert (status, "**PASS**" in report) in ((0, True), (3, False))
    assert status == 0 or "**INCONCLUSIVE**" in report
    assert verdicts["torque.never_above_demand"] is None
    assert verdicts["closed_loop.stop"] is None


@pytest.mark.bus
@pytest.mark.slow
@pytest.mark.parametrize("ecu", ["python", "native-c"])
def test_our_ecus_pass_every_check(ecu: str, tmp_path: Path) -> None:
    cmd = (f"{_abs_ecu()} -i {{interface}} -c {{channel}}" if ecu == "python"
           else f"{build_native().artefact} -c {{channel}}")
    status = main(["conformance", *BUS, "--ecu-cmd", cmd, "--out", str(tmp_path)])
    verdicts = _verdicts(tmp_path)
    assert set(verdicts) == set(check_names())
    passed_or_inconclusive(status, tmp_path, verdicts)


@pytest.mark.bus
@pytest.mark.slow
@pytest.mark.parametrize("ecu", ["python", "c-sil", "native-c"])
def test_our_four_wheel_ecus_pass_every_check(ecu: str, tmp_path: Path) -> None:
    cmd = {"python": f"{_abs_ecu()} --vehicle four-wheel -i {{interface}} -c {{channel}}",
           "c-sil": f"{_abs_ecu()} --core c --vehicle four-wheel -i {{interface}} -c {{channel}}",
           "native-c": f"{build_native().artefact} --vehicle four-wheel -c {{channel}}"}[ecu]
    status = main(["conformance", *BUS, "--vehicle", "four-wheel", "--ecu-cmd", cmd,
                   "--out", str(tmp_path)])
    verdicts = _verdicts(tmp_path)
    assert set(verdicts) == set(check_names())
    passed_or_inconclusive(status, tmp_path, verdicts)
    report = (tmp_path / "conformance.md").read_text()
    # The report speaks the four-wheel car's messages.
    assert "WheelSpeeds4W" in report and "AbsStatus4W" in report


@pytest.mark.bus
@pytest.mark.parametrize(("defect", "check", "reason"), [
    ("no-watchdog", "fault.wheel_speed_silence", "no AbsStatus4W with FAULT WHEEL_SPEED_TIMEOUT"),
    ("counter-unchecked", "fault.wheel_speed_counter_stuck",
     "no AbsStatus4W with FAULT WHEEL_SPEED_COUNTER"),
    ("wrong-crc", "contract.frames", "BrakeTorqueCmd4W CRC_ERROR"),
])
def test_a_broken_four_wheel_ecu_fails_for_its_reason(defect: str, check: str, reason: str,
                                                      tmp_path: Path) -> None:
    cmd = f"{sys.executable} {BROKEN} {defect} --vehicle four-wheel -i {{interface}} -c {{channel}}"
    status = main(["conformance", *BUS, "--vehicle", "four-wheel", "--ecu-cmd", cmd,
                   "--only", check, "--out", str(tmp_path)])
    verdicts = _verdicts(tmp_path)
    assert status == 1
    said = verdicts[check]
    assert said is not None and reason in said, said


@pytest.mark.bus
@pytest.mark.parametrize(("defect", "check", "reason"), [
    ("no-watchdog", "fault.wheel_speed_silence", "no AbsStatus with FAULT WHEEL_SPEED_TIMEOUT"),
    ("counter-unchecked", "fault.wheel_speed_counter_stuck",
     "no AbsStatus with FAULT WHEEL_SPEED_COUNTER"),
    ("torque-above-demand", "torque.never_above_demand", "above the driver's 2000 N·m"),
    ("wrong-crc", "contract.frames", "BrakeTorqueCmd CRC_ERROR"),
    ("late", "contract.answers_in_time", "command latency median"),
])
def test_a_broken_ecu_fails_for_its_reason(defect: str, check: str, reason: str,
                                           tmp_path: Path) -> None:
    cmd = f"{sys.executable} {BROKEN} {defect} -i {{interface}} -c {{channel}}"
    status = main(["conformance", *BUS, "--ecu-cmd", cmd, "--only", check,
                   "--out", str(tmp_path)])
    verdicts = _verdicts(tmp_path)
    assert status == 1
    assert check in verdicts
    said = verdicts[check]
    assert said is not None and reason in said, said


def test_reports_count_and_name_the_failures() -> None:
    results = [CheckResult("contract.frames", True, "12 frames"),
               CheckResult("fault.pedal_crc", False, "no AbsStatus with FAULT PEDAL_CRC | x")]
    root = ET.fromstring(junit_xml(results, {"ecu_cmd": "my_ecu"}))
    suite = root.find("testsuite")
    assert suite is not None and suite.get("tests") == "2" and suite.get("failures") == "1"
    failures = [case.get("name") for case in root.iter("testcase")
                if case.find("failure") is not None]
    assert failures == ["pedal_crc"]
    text = markdown(results, {"ecu_cmd": "my_ecu"})
    assert "**FAIL**" in text and "1 of 2 checks passed" in text and "\\| x" in text


def test_a_check_whose_session_stalled_is_inconclusive_not_passed(tmp_path: Path) -> None:
    results = [CheckResult("contract.frames", True, "12 frames"),
               CheckResult("contract.status_cycle", True, "every 10 ticks [stalled]",
                           inconclusive=True)]
    assert [r.verdict for r in results] == ["pass", "inconclusive"]
    root = ET.fromstring(junit_xml(results, {}))
    suite = root.find("testsuite")
    assert suite is not None and (suite.get("failures"), suite.get("skipped")) == ("0", "1")
    text = markdown(results, {})
    assert "**INCONCLUSIVE**" in text and "1 of 2 checks passed, 1 inconclusive" in text
    path = tmp_path / "conformance.xml"
    path.write_text(junit_xml(results, {}))
    assert junit_verdicts(path)["contract.status_cycle"] == (
        INCONCLUSIVE + "every 10 ticks [stalled]")
    # A failure stays a failure, stalled or not: the verdict is FAIL.
    failed = [*results, CheckResult("fault.pedal_crc", False, "no FAULT", inconclusive=True)]
    assert failed[-1].verdict == "fail" and "**FAIL**" in markdown(failed, {})


def test_the_junit_file_reads_back_as_its_verdicts(tmp_path: Path) -> None:
    results = [CheckResult("contract.frames", True, "12 frames"),
               CheckResult("fault.pedal_crc", False, "no AbsStatus with FAULT PEDAL_CRC")]
    path = tmp_path / "conformance.xml"
    path.write_text(junit_xml(results, {"ecu_cmd": "my_ecu"}))
    assert junit_verdicts(path) == {"contract.frames": None,
                                    "fault.pedal_crc": "no AbsStatus with FAULT PEDAL_CRC"}


@pytest.mark.parametrize(("options", "said"), [
    (["--ecu", "external"], "not --ecu external"),
    ([], "Expected --ecu-cmd"),
    (["--ecu-cmd", "abs-ecu", "--only", "nonsense"], "Expected --only among"),
    (["--ecu-cmd", "abs-ecu", "--bus", "inprocess"], "Expected a bus"),
    (["--ecu-cmd", "no-such-ecu-program"], "on the PATH"),
])
def test_bad_input_is_one_line(options: list[str], said: str, tmp_path: Path,
                               capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["conformance", "--out", str(tmp_path), *options]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0], err
    assert not (tmp_path / "conformance.xml").exists()


DOCUMENT = Path(__file__).resolve().parents[3] / "docs" / "bus-contract.md"


def test_the_suites_bounds_are_the_contract_documents() -> None:
    rows = {line.split("|")[4].strip(" `"): line for line in DOCUMENT.read_text().splitlines()
            if line.startswith("|") and "`fault." in line}
    cases = fault_cases(DOCUMENT)
    assert {case.name for case in cases} == set(rows)
    for case in cases:
        bound = (f"{case.bound_ms:g} ms" if case.bound_ms is not None
                 else f"{case.bound_ticks} ticks")
        assert bound in rows[case.name] and f"`{case.fault_code}`" in rows[case.name]


def test_a_bound_changed_in_the_document_changes_the_check(tmp_path: Path) -> None:
    text = DOCUMENT.read_text()
    row = next(line for line in text.splitlines() if "`fault.pedal_crc`" in line)
    changed = tmp_path / "bus-contract.md"
    changed.write_text(text.replace(row, row.replace("| 50 ticks |", "| 35 ticks |")))
    case = next(c for c in fault_cases(changed) if c.name == "fault.pedal_crc")
    assert case.bound_ticks == 35
    changed.write_text(text.replace(row + "\n", ""))
    with pytest.raises(BenchError, match=r"Expected a row for each of fault\.pedal_crc"):
        fault_cases(changed)


def test_a_session_the_bench_stalled_in_is_named_and_judged_again() -> None:
    # Ticks sent 1 ms apart but for one 41 ms stall: the session's stimulus gap is the stall.
    stalled = Session(ticks=[TickRecord(k, [], 0, k, sent_s=t) for k, t in
                             enumerate([0.0, 0.001, 0.042, 0.043])])
    assert stalled.stimulus_gap_s == pytest.approx(0.041)
    clean = Session(ticks=[TickRecord(k, [], 0, k, sent_s=k * 0.001) for k in range(5)])
    assert clean.stimulus_gap_s <= STIMULUS_GAP_LIMIT_S
    sessions = Sessions({"healthy": clean}, {"healthy": ""}, {"healthy": 1.0},
                        conformance_wire("quarter-car"), {"healthy": [0.041]})
    assert sessions.note("healthy") == (" [attempt 2 of 3: the bench stalled 41 ms before, "
                                        "above its 10 ms limit]")
    sessions.by_name["healthy"] = stalled
    assert sessions.note("healthy").endswith("(the last stalled too: inconclusive)]")
    assert Sessions({}, {}, {}, conformance_wire("quarter-car")).note("healthy") == ""
    assert sessions.stalled("healthy")
    sessions.by_name["healthy"] = clean
    assert not sessions.stalled("healthy")


def test_the_closed_loop_stop_is_one_plain_form_for_every_vehicle() -> None:
    """Each vehicle's stop is its own scenario type made from the one plain form, and it is the
    stop the suite ran before that form replaced a per-vehicle table."""
    from abs_bench.conformance.checks import stop_scenario
    from abs_dbc.vehicles import VEHICLES
    from abs_plant.four_wheel_scenario import FourWheelScenario
    from abs_plant.road import SurfaceProfile
    from abs_plant.scenario import Scenario
    from abs_plant.vehicle import plant_vehicle

    dry = SurfaceProfile.uniform("dry_asphalt")
    assert stop_scenario("quarter-car") == Scenario(initial_speed_m_s=15.0, end_time_s=3.0,
                                                    road=dry)
    assert stop_scenario("four-wheel") == FourWheelScenario(
        initial_speed_m_s=15.0, end_time_s=3.0, road_left=dry, road_right=dry)
    for name in VEHICLES:
        assert type(stop_scenario(name)) is plant_vehicle(name).scenario_type
