"""The porting interface (``ecu/c/port/abs_port.h``, ``--fw-src DIR``): a firmware tree in SIL.

Our own firmware is a tree (``ecu/c/`` through ``abs_port_adapter.c``): its runs with
``--fw-src ecu/c`` are byte for byte those of ``--core c`` (bus log, trace; the summary but for
the ECU's identity, the loop that ran and the wall-clock figures), also on a hostile link with
the watchdog running. A foreign tree (``examples/firmware/bang-bang``) builds and runs, and the
conformance suite fails it for the reasons it leaves out on purpose. A tree that is no
directory, has no sources, does not compile, lacks an entry point or refuses its start is one
line and exit status 2; a tree that breaks the interface's bounds is refused as a defect.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import pytest

from abs_bench.cli import main
from abs_bench.conformance.checks import check_names
from abs_bench.conformance.report import failed_verdicts, junit_verdicts
from abs_dbc import Frame
from abs_ecu.c_port import PortEcuApp, PortError, example_tree, tree_sha256

REPO = Path(__file__).resolve().parents[2]
BANG_BANG = REPO / "examples" / "firmware" / "bang-bang"
INPROCESS = ["--bus", "inprocess", "--quiet", "--no-plots"]
#: Summary keys that name the ECU, the loop that ran, or a wall-clock measurement.
_NOT_COMPARED = {"controller", "core", "ecu_settings", "rear_axle", "calibration_sha256",
                 "slip_target", "ecu_under_test", "inprocess_loop", "inprocess_loop_fallback",
                 "wall_time_s", "environment"}
ENTRY_POINTS = """
int32_t abs_port_init(const char *vehicle, uint32_t tick_us) { (void)vehicle; (void)tick_us;
    return 0; }
uint32_t abs_port_hello(abs_port_frame_t out[]) { (void)out; return 0u; }
uint32_t abs_port_on_frame(const abs_port_frame_t *frame, abs_port_frame_t out[])
{ (void)frame; (void)out; return 0u; }
"""


def _run(tmp_path: Path, name: str, options: list[str]) -> tuple[Path, int]:
    out = tmp_path / name
    return out, main(["run", *INPROCESS, "--out", str(out), *options])


def _summary(path: Path) -> dict[str, Any]:
    data = json.loads((path / "summary.json").read_text())
    return {k: v for k, v in data.items() if k not in _NOT_COMPARED}


@pytest.mark.slow
@pytest.mark.parametrize("scenario", [
    ["--surface", "wet_asphalt", "--wheel-noise", "0.05", "--vehicle-noise", "0.05", "--seed",
     "3"],
    ["--surface", "dry_asphalt,snow@20", "--end-time", "1.5"],
    # A hostile link with the watchdog in simulated time: faults, fault codes and the
    # watchdog's frames go through the interface too.
    ["--surface", "snow", "--end-time", "1.5", "--fault", "silence:PLANT:from=0.4:for=60ms",
     "--fault", "corrupt:WheelSpeed:xor=00000040:crc=fixed:from=0.8:for=30ms",
     "--sim-watchdog-ms", "20"],
], ids=["noisy", "split", "faults-watchdog"])
def test_our_tree_runs_byte_identical_to_core_c(scenario: list[str], tmp_path: Path) -> None:
    c_out, c_status = _run(tmp_path, "c", ["--core", "c", *scenario])
    port_out, port_status = _run(tmp_path, "port", ["--fw-src", str(example_tree()),
                                                    *scenario])
    assert c_status == port_status
    for name in ("bus.log", "trace.csv"):
        assert (port_out / name).read_bytes() == (c_out / name).read_bytes(), name
    assert _summary(port_out) == _summary(c_out)
    marked = json.loads((port_out / "summary.json").read_text())
    assert marked["controller"] == "fw-src" and "core" not in marked
    assert marked["ecu_under_test"] == {"kind": "fw-src", "tree": str(example_tree().resolve()),
                                        "tree_sha256": tree_sha256(example_tree().resolve())}


def test_our_tree_answers_frame_for_frame_as_the_c_app() -> None:
    from abs_ecu.c_core import CEcuApp

    ours, port = CEcuApp(), PortEcuApp(example_tree())
    assert port.hello() == ours.hello()
    # A wheel-speed frame with a wrong CRC, then too short, then an unknown identifier, then
    # the watchdog: the fault path as well as the healthy one.
    for frame in [Frame(0x100, bytes(8)), Frame(0x100, b"\x01"), Frame(0x7FF, b"\x00")]:
        assert port.on_frame(frame) == ours.on_frame(frame)
    assert port.on_watchdog() == ours.on_watchdog()
    assert port.ticks == ours.ticks == 2


@pytest.mark.slow
def test_a_foreign_tree_runs_in_process(tmp_path: Path) -> None:
    out, status = _run(tmp_path, "bb", ["--fw-src", str(BANG_BANG), "--surface", "snow",
                                        "--speed", "15"])
    assert status == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["contract"]["met"] is True, summary["contract"]
    assert summary["ecu_under_test"]["tree"] == str(BANG_BANG)
    # It brakes: the car stops or slows well below its start.
    assert summary["final_vehicle_speed_m_s"] < 10.0


def test_a_later_instance_takes_the_static_state_over() -> None:
    first = PortEcuApp(BANG_BANG)
    second = PortEcuApp(BANG_BANG)
    assert second.hello()
    with pytest.raises(PortError, match="one live instance"):
        first.hello()


def _tree(tmp_path: Path, text: str) -> Path:
    tree = tmp_path / "tree"
    tree.mkdir(exist_ok=True)
    (tree / "fw.c").write_text('#include "abs_port.h"\n' + text)
    return tree


@pytest.mark.slow
@pytest.mark.parametrize(("make", "said"), [
    (lambda tmp: tmp / "absent", "is not a directory"),
    (lambda tmp: (tmp / "empty").mkdir() or tmp / "empty", "has none"),
    (lambda tmp: _tree(tmp, ENTRY_POINTS + "int broken( {\n"),
     "gcc says: {tree}/fw.c:8:13: error: expected"),
    (lambda tmp: _tree(tmp, ENTRY_POINTS), "undefined reference to `abs_port_on_watchdog'"),
])
def test_a_bad_tree_is_one_line(make: Any, said: str, tmp_path: Path,
                                capsys: pytest.CaptureFixture[str]) -> None:
    tree = make(tmp_path)
    assert main(["run", *INPROCESS, "--out", str(tmp_path / "out"), "--fw-src",
                 str(tree)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert said.format(tree=tree) in err[0], err
    assert not (tmp_path / "out" / "summary.json").exists()


def test_a_tree_that_refuses_its_start_is_one_line(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", *INPROCESS, "--out", str(tmp_path / "out"), "--fw-src", str(BANG_BANG),
                 "--vehicle", "four-wheel"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "start for the four-wheel" in err[0] and "returned 1" in err[0], err


def test_options_of_the_bench_firmware_are_refused_with_a_tree(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", *INPROCESS, "--out", str(tmp_path), "--fw-src", str(BANG_BANG),
                 "--controller", "pid"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Expected no --controller with --fw-src" in err[0], err


@pytest.mark.slow
def test_a_reply_beyond_the_interfaces_bounds_is_a_defect(tmp_path: Path) -> None:
    tree = _tree(tmp_path, ENTRY_POINTS.replace("return 0u; }\nuint32_t abs_port_on_frame",
                                                "return 9u; }\nuint32_t abs_port_on_frame")
                 + "uint32_t abs_port_on_watchdog(abs_port_frame_t out[]) { (void)out; "
                   "return 0u; }\n")
    with pytest.raises(PortError, match="Expected at most 8 frames from abs_port_hello"):
        PortEcuApp(tree).hello()


def _verdicts(out: Path) -> dict[str, str | None]:
    return junit_verdicts(out / "conformance.xml")


BUS = ["--bus", "socketcan:vcan0", "--quiet"]


@pytest.mark.bus
@pytest.mark.slow
def test_our_tree_passes_conformance(tmp_path: Path) -> None:
    status = main(["conformance", *BUS, "--fw-src", str(example_tree()), "--out",
                   str(tmp_path)])
    verdicts = _verdicts(tmp_path)
    assert set(verdicts) == set(check_names())
    # Nothing failed: PASS, or INCONCLUSIVE (exit 3) where the bench itself stalled in every
    # attempt of a session on this machine (tests/tools/conformance/test_conformance.py says
    # the same).
    assert failed_verdicts(verdicts) == {}
    report = (tmp_path / "conformance.md").read_text()
    assert (status, "**PASS**" in report) in ((0, True), (3, False))
    assert verdicts["torque.never_above_demand"] is None and verdicts["closed_loop.stop"] is None
    assert str(example_tree().resolve()) in report


#: What the bang-bang tree leaves out (its source says so), and how the suite names it.
BANG_BANG_FAILS = {
    "fault.wheel_speed_crc": "no AbsStatus with FAULT WHEEL_SPEED_CRC",
    "fault.wheel_speed_counter_stuck": "no AbsStatus with FAULT WHEEL_SPEED_COUNTER",
    "fault.wheel_speed_length": "no AbsStatus with FAULT WHEEL_SPEED_LENGTH",
    "fault.wheel_speed_implausible": "no AbsStatus with FAULT WHEEL_SPEED_IMPLAUSIBLE",
    "fault.pedal_silence": "no AbsStatus with FAULT PEDAL_TIMEOUT",
    "fault.pedal_crc": "no AbsStatus with FAULT PEDAL_CRC",
    # Full demand after each release locks the wheel on dry asphalt: no modulation.
    "closed_loop.stop": "a wheel locked",
}


@pytest.mark.bus
@pytest.mark.slow
def test_a_foreign_tree_fails_conformance_for_its_reasons(tmp_path: Path) -> None:
    status = main(["conformance", *BUS, "--fw-src", str(BANG_BANG), "--out", str(tmp_path)])
    verdicts = _verdicts(tmp_path)
    assert status == 1
    assert set(verdicts) == set(check_names())
    failed = failed_verdicts(verdicts)
    assert set(failed) == set(BANG_BANG_FAILS), failed
    for name, reason in BANG_BANG_FAILS.items():
        assert reason in (failed[name] or ""), (name, failed[name])


def test_conformance_refuses_a_bad_tree_before_the_bus(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["conformance", "--out", str(tmp_path), "--fw-src",
                 str(tmp_path / "absent")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "is not a directory" in err[0], err
    assert not (tmp_path / "conformance.xml").exists()


def test_abs_ecu_runs_a_tree_and_refuses_firmware_options() -> None:
    import subprocess

    abs_ecu = str(Path(sys.executable).parent / "abs-ecu")
    done = subprocess.run([abs_ecu, "--fw-src", str(BANG_BANG), "--controller", "pid"],
                          capture_output=True, text=True, check=False)
    assert done.returncode == 2
    assert "expected no --controller with --fw-src" in done.stderr


@pytest.mark.bus
@pytest.mark.parametrize("tree", [example_tree(), BANG_BANG], ids=["ours", "bang-bang"])
def test_a_tree_over_vcan0_runs_as_in_process(tree: Path, tmp_path: Path) -> None:
    # abs-ecu --fw-src in a lockstep run over the bus: the in-process run's trace, byte for byte.
    scenario = ["--surface", "snow", "--end-time", "0.5", "--fw-src", str(tree)]
    bus_out = tmp_path / "bus"
    assert main(["run", "--bus", "socketcan:vcan0", "--quiet", "--no-plots", "--out",
                 str(bus_out), *scenario]) == 0
    here_out, status = _run(tmp_path, "here", scenario)
    assert status == 0
    assert (bus_out / "trace.csv").read_bytes() == (here_out / "trace.csv").read_bytes()
    summary = json.loads((bus_out / "summary.json").read_text())
    assert summary["contract"]["met"] is True and summary["ecu_under_test"]["kind"] == "fw-src"
