"""The C firmware as a native SocketCAN process (``ecu/c/native/``) equals ``--core c``.

A lockstep run with ``abs-ecu-native`` started through ``--ecu-cmd`` gives the in-process run
of the C firmware (``--bus inprocess --core c``) byte for byte, for each controller of the
quarter car and for the four-wheel car (its default adaptive select-low ECU on a μ jump, and
PID on individual rear wheels with a fixed slip target on a μ-split); the program runs with an
empty environment (nothing of Python in it) and refuses bad options in one line. ``abs-bench
r13 --ecu-cmd`` judges it over the bus as it judges the bench's four-wheel ECU in-process, with
the same verdict and the same figures.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from abs_bench.cli import main
from abs_ecu.c_native import build_native

SCENARIO = ["--surface", "dry_asphalt,snow@300", "--end-time", "0.6", "--no-plots", "--quiet"]


@pytest.fixture(scope="module")
def native() -> Path:
    return build_native().artefact


@pytest.mark.bus
@pytest.mark.parametrize("controller", ["flc-vzlc", "pid", "bang-bang"])
def test_native_ecu_in_lockstep_equals_the_c_core_inprocess(
        native: Path, controller: str, tmp_path: Path) -> None:
    assert main(["run", "--bus", "inprocess", "--core", "c", "--controller", controller,
                 *SCENARIO, "--out", str(tmp_path / "inprocess")]) == 0
    # env -i: no PYTHONPATH, no virtualenv, nothing but the program and the bus.
    cmd = (f"env -i {native} -c {{channel}} --controller {controller} "
           "--watchdog-ms 10000")
    assert main(["run", "--bus", "socketcan:vcan0", *SCENARIO, "--ecu-cmd", cmd,
                 "--out", str(tmp_path / "native")]) == 0
    assert (tmp_path / "native" / "trace.csv").read_bytes() == (
        tmp_path / "inprocess" / "trace.csv").read_bytes()


FOUR_WHEEL = ["--vehicle", "four-wheel", "--end-time", "0.6", "--no-plots", "--quiet"]


@pytest.mark.bus
@pytest.mark.parametrize(("scenario", "ecu_options"), [
    (["--surface", "dry_asphalt,snow@12"], []),
    (["--surface", "dry_asphalt/snow", "--controller", "pid", "--rear-axle", "individual",
      "--slip-target", "fixed"],
     ["--controller", "pid", "--rear-axle", "individual", "--slip-target", "fixed"]),
], ids=["flc-vzlc-jump", "pid-individual-split"])
def test_native_four_wheel_ecu_in_lockstep_equals_the_c_core_inprocess(
        native: Path, scenario: list[str], ecu_options: list[str], tmp_path: Path) -> None:
    assert main(["run", "--bus", "inprocess", "--core", "c", *FOUR_WHEEL, *scenario,
                 "--out", str(tmp_path / "inprocess")]) == 0
    bench_only = {"--controller", "--rear-axle", "--slip-target"}  # the ECU's, with --ecu-cmd
    plant_side = [word for i, word in enumerate(scenario)
                  if word not in bench_only and (i == 0 or scenario[i - 1] not in bench_only)]
    cmd = (f"env -i {native} --vehicle four-wheel -c {{channel}} {' '.join(ecu_options)} "
           "--watchdog-ms 10000")
    assert main(["run", "--bus", "socketcan:vcan0", *FOUR_WHEEL, *plant_side, "--ecu-cmd", cmd,
                 "--out", str(tmp_path / "native")]) == 0
    native_trace = (tmp_path / "native" / "trace.csv").read_bytes()
    assert native_trace.count(b"\n") > 100  # a run, not a header
    assert native_trace == (tmp_path / "inprocess" / "trace.csv").read_bytes()


@pytest.mark.bus
def test_native_ecu_commands_the_valves_as_the_c_core_inprocess(native: Path,
                                                                tmp_path: Path) -> None:
    """``--actuator hydraulic``: the native ECU sends ValveCmd4W before each command, as the
    in-process C firmware does (the same bus log's frames, the same trace)."""
    run = [*FOUR_WHEEL, "--surface", "wet_asphalt,snow@8", "--actuator", "hydraulic"]
    assert main(["run", "--bus", "inprocess", "--core", "c", *run,
                 "--out", str(tmp_path / "inprocess")]) == 0
    cmd = (f"env -i {native} --vehicle four-wheel --actuator hydraulic -c {{channel}} "
           "--watchdog-ms 10000")
    assert main(["run", "--bus", "socketcan:vcan0", *run, "--ecu-cmd", cmd,
                 "--out", str(tmp_path / "native")]) == 0
    native_trace = (tmp_path / "native" / "trace.csv").read_bytes()
    assert native_trace.count(b"\n") > 100
    assert native_trace == (tmp_path / "inprocess" / "trace.csv").read_bytes()
    summary = json.loads((tmp_path / "native" / "summary.json").read_text())
    assert summary["valve_commands"]["missed"] == 0
    assert summary["valve_commands"]["received"] == summary["received_commands"]
    assert summary["hydraulics"] == json.loads(
        (tmp_path / "inprocess" / "summary.json").read_text())["hydraulics"]


@pytest.mark.parametrize(("argv", "said"), [
    (["--controller", "fuzzy"], "Expected --controller naming one of the C firmware's"),
    (["--tick-ms", "1.5x"], "Expected --tick-ms as milliseconds"),
    (["--interface", "virtual"], "Expected --interface socketcan"),
    (["--channel", "no-such-can9"], "Expected -c/--channel naming a CAN interface"),
    (["--tick-ms", "3"], "abs_app_init refused it"),
    (["--frobnicate", "1"], "Expected one of -i/--interface"),
    (["--vehicle", "tricycle"], "Expected --vehicle quarter-car or four-wheel"),
    (["--slip-target", "wild"], "Expected --slip-target fixed or adaptive"),
    (["--rear-axle", "select-low"], "Expected --rear-axle only with --vehicle four-wheel"),
    (["--vehicle", "four-wheel", "--rear-axle", "both"], "Expected --rear-axle select-low"),
    (["--actuator", "pneumatic"], "Expected --actuator torque or hydraulic"),
    (["--actuator", "hydraulic"], "Expected --actuator hydraulic only with --vehicle four-wheel"),
    (["--vehicle", "four-wheel", "--actuator", "hydraulic", "--tick-ms", "2"],
     "Expected --tick-ms of whole valve steps"),
])
def test_bad_options_are_one_line_and_status_2(native: Path, argv: list[str], said: str) -> None:
    done = subprocess.run([str(native), *argv], capture_output=True, text=True, timeout=10,
                          env={})
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and said in lines[0], done.stderr


R13 = ["r13", "--tests", "sudden-high-40", "--load", "unladen", "--no-plots"]


@pytest.mark.bus
@pytest.mark.slow
def test_r13_judges_the_native_ecu_as_the_bench_ecu(native: Path, tmp_path: Path) -> None:
    bench_status = main([*R13, "--ecus", "four_wheel", "--out", str(tmp_path / "bench")])
    cmd = f"env -i {native} --vehicle four-wheel -c {{channel}} --watchdog-ms 10000"
    status = main([*R13, "--bus", "socketcan:vcan0", "--ecu-cmd", cmd,
                   "--out", str(tmp_path / "cmd")])
    bench = json.loads((tmp_path / "bench" / "r13.json").read_text())["unladen"][
        "sudden-high-40"]["four-wheel ECU"]
    ran = json.loads((tmp_path / "cmd" / "r13.json").read_text())["unladen"]["sudden-high-40"]
    assert set(ran) == {"ECU of --ecu-cmd"}  # --ecu-cmd alone runs none of the bench's ECUs
    other = ran["ECU of --ecu-cmd"]
    # The exit status judges CMD's ECU, by the same judge: the same verdict, the same figures.
    assert (status, other["passed"], other["figures"]) == (
        bench_status, bench["passed"], bench["figures"])
    for key in ("stopping_distance_m", "ticks", "lock_ticks", "ref_speed_error_max_m_s",
                "received_commands", "missed_commands"):
        assert other["summary"][key] == bench["summary"][key], key
    assert other["summary"]["ticks"] > 100
    assert (tmp_path / "cmd" / "ecu-cmd" / "sudden-high-40_unladen" / "bus.log").stat().st_size
