"""Runs that do not go as planned say so: conflicting senders, a lost link, a killed bench.

Each bus test gets a vcan interface of its own (created inside the sandbox, where the tests run
as root), so taking a link down or leaving traffic on it never touches another test's vcan0.
What is asserted is behaviour and accounting — which runs stand, what is written, which
processes are left — never how fast anything was.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from abs_bench.reports.results import run_table_row, run_validity
from abs_bench.runs.ecu_status import EcuStatusWatch
from abs_dbc import Frame, default_codec
from abs_dbc.bus import open_bus
from abs_dbc.rawcan import FrameIO
from abs_link.run_contract import (
    REALTIME_MAX_MISS_RATE,
    describe_broken,
    lockstep_contract,
    realtime_contract,
)

CODEC = default_codec()
BENCH = [sys.executable, "-m", "abs_bench.cli"]
_NAMES = itertools.count()


@pytest.fixture
def vcan() -> Iterator[str]:
    """A fresh vcan interface, up, removed afterwards."""
    name = f"vcant{os.getpid() % 1000}{next(_NAMES)}"
    subprocess.run(["ip", "link", "add", "dev", name, "type", "vcan"], check=True)
    subprocess.run(["ip", "link", "set", "up", name], check=True)
    try:
        yield name
    finally:
        subprocess.run(["ip", "link", "del", name], check=False)


def wait_for_wheel_speed(channel: str, timeout_s: float = 60.0) -> None:
    """Block until the plant's first WheelSpeed frame is on ``channel`` (the run is ticking)."""
    ws_id = CODEC.frame_id("WheelSpeed")
    deadline = time.monotonic() + timeout_s
    with open_bus("socketcan", channel) as bus:
        io = FrameIO(bus)
        while time.monotonic() < deadline:
            frame = io.recv(0.2)
            if frame is not None and frame.arbitration_id == ws_id:
                return
    pytest.fail(f"no WheelSpeed frame on {channel} within {timeout_s:g} s")


def processes_mentioning(text: str) -> list[int]:
    """PIDs whose command line contains ``text`` (this test's own out directory)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if text in cmdline:
            found.append(int(entry.name))
    return found


def wait_until_gone(text: str, timeout_s: float = 30.0) -> list[int]:
    deadline = time.monotonic() + timeout_s
    while (left := processes_mentioning(text)) and time.monotonic() < deadline:
        time.sleep(0.1)
    return left


# ---------------------------------------------------------------------------------------------
# The contract, judged (no bus)


def test_lockstep_contract_holds_only_with_every_tick_answered_once() -> None:
    assert lockstep_contract(ticks=100, missed=0, late=0, invalid=0)["met"] is True
    broken = lockstep_contract(ticks=100, missed=0, late=87, invalid=0)
    assert broken["met"] is False and broken["violations"] == {"late_commands": 87}
    assert "another ECU" in describe_broken(broken)
    for kwargs in ({"missed": 1, "late": 0, "invalid": 0}, {"missed": 0, "late": 0, "invalid": 2}):
        assert lockstep_contract(ticks=100, **kwargs)["met"] is False


def test_realtime_contract_follows_its_stated_rule() -> None:
    allowed = int(REALTIME_MAX_MISS_RATE * 1000)
    assert realtime_contract(ticks=1000, deadline_misses=allowed)["met"] is True
    broken = realtime_contract(ticks=1000, deadline_misses=allowed + 1)
    assert broken["met"] is False
    assert f"{allowed + 1} of 1000 ticks missed" in describe_broken(broken)


def test_the_run_table_marks_a_run_that_does_not_stand() -> None:
    base = {"stopping_distance_m": 43.0, "missed_commands": 0}
    ok = {**base, "contract": lockstep_contract(ticks=10, missed=0, late=0, invalid=0)}
    late = {**base, "contract": lockstep_contract(ticks=10, missed=0, late=3, invalid=0)}
    slow = {**base, "contract": realtime_contract(ticks=100, deadline_misses=50)}
    lost = {**base, "end_reason": "bus_lost"}
    assert [run_validity(s) for s in (ok, late, slow, lost)] == [
        "yes", "NO: lockstep", "NO: real time", "BUS LOST"]
    assert run_table_row("x", late)[-1] == "NO: lockstep"


# ---------------------------------------------------------------------------------------------
# ECU faults reach the summary and the table


def _status(state: int, fault: int) -> Frame:
    codec = CODEC.message("AbsStatus", scaling=False)
    values = {name: 0 for name in codec.signal_names}
    values.update({"AbsState": state, "FaultCode": fault})
    return codec.frame(**values)


def test_status_watch_dates_faults_by_the_tick_they_answer() -> None:
    ws = Frame(CODEC.frame_id("WheelSpeed"), bytes(8))
    kin = CODEC.message("PlantTruthKinematics", scaling=False)
    final = kin.frame(SimTime=0, Distance=0, Surface=1, RunState=1)  # ENDED_LOW_SPEED
    frames = [ws, _status(1, 0), *[ws] * 130, _status(3, 5), ws, _status(3, 5), final,
              _status(3, 1)]  # the last one comes after the run: not part of it
    summary = EcuStatusWatch(0.001).feed_all(frames).summary()
    assert summary["ecu_first_fault"] == {"t_s": 0.13, "fault": "WHEEL_SPEED_IMPLAUSIBLE"}
    assert summary["ecu_fault_entries"] == 1 and summary["ecu_final_state"] == "FAULT"


@pytest.mark.slow
def test_a_latched_sensor_fault_is_in_the_summary_and_the_table(tmp_path: Path) -> None:
    # Sensor noise far beyond the plausibility checks: the ECU latches a wheel-speed fault
    # and hands the driver's torque through; the wheel locks. The run must say why.
    done = subprocess.run(
        [*BENCH, "run", "--bus", "inprocess", "--wheel-noise", "0.5", "--vehicle-noise", "0.1",
         "--end-time", "0.5", "--out", str(tmp_path), "--quiet", "--no-plots"],
        capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    first = summary["ecu_first_fault"]
    assert first["fault"] == "WHEEL_SPEED_IMPLAUSIBLE" and 0 < first["t_s"] < 0.5
    assert f"WHEEL_SPEED_IMPLAUSIBLE@{first['t_s']:.3f}s" in done.stdout
    assert summary["ecu_final_state"] == "FAULT"
    assert summary["contract"]["met"] is True  # the exchange itself was fine
    assert summary["environment"]["can"] == "none"


# ---------------------------------------------------------------------------------------------
# On a bus


def _scripted_ecu(channel: str) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [sys.executable, "-m", "abs_bench.runs.scripted_ecu", "--torque-profile", "500@0",
         "-i", "socketcan", "-c", channel], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
    return proc


@pytest.mark.bus
def test_a_second_ecu_breaks_the_lockstep_contract_and_the_plant_says_so(
    vcan: str, tmp_path: Path
) -> None:
    senders = [_scripted_ecu(vcan), _scripted_ecu(vcan)]
    try:
        plant = subprocess.run(
            [sys.executable, "-m", "abs_plant.node", "--mode", "lockstep", "--end-time", "0.3",
             "--summary", str(tmp_path / "summary.json"), "-i", "socketcan", "-c", vcan],
            capture_output=True, text=True, timeout=120)
    finally:
        for sender in senders:
            sender.terminate()
            sender.wait(timeout=10)
    assert plant.returncode == 0, plant.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    contract = summary["contract"]
    # Both answer every tick: the second answer of each tick is counted, never applied.
    assert contract["met"] is False
    assert contract["violations"]["late_commands"] == summary["late_commands"] > 0
    assert summary["received_commands"] + summary["missed_commands"] == summary["ticks"]
    assert "warning: lockstep broken" in plant.stderr and "another ECU" in plant.stderr


@pytest.mark.bus
def test_a_run_refuses_a_bus_where_another_node_already_talks(vcan: str, tmp_path: Path) -> None:
    leftover = _scripted_ecu(vcan)  # says hello every 0.1 s, as a left-over abs-ecu would
    try:
        done = subprocess.run(
            [*BENCH, "run", "--bus", f"socketcan:{vcan}", "--end-time", "0.2", "--out",
             str(tmp_path), "--quiet", "--no-plots"], capture_output=True, text=True, timeout=120)
    finally:
        leftover.terminate()
        leftover.wait(timeout=10)
    assert done.returncode == 2
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "Traceback" not in done.stderr
    assert "Expected a quiet bus" in lines[0] and "AbsStatus" in lines[0]
    assert not (tmp_path / "bus.log").exists()  # refused before anything was written


@pytest.mark.bus
@pytest.mark.parametrize("flap_s", [None, 0.2], ids=["down", "flap"])
def test_a_lost_link_ends_the_run_with_what_was_recorded(
    vcan: str, tmp_path: Path, flap_s: float | None
) -> None:
    run = subprocess.Popen(
        [*BENCH, "run", "--bus", f"socketcan:{vcan}", "--end-time", "30", "--stop-speed", "0",
         "--out", str(tmp_path), "--quiet", "--no-plots"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        wait_for_wheel_speed(vcan)
        subprocess.run(["ip", "link", "set", "down", vcan], check=True)
        if flap_s is not None:
            time.sleep(flap_s)
            subprocess.run(["ip", "link", "set", "up", vcan], check=True)
        out, err = run.communicate(timeout=120)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 4, err
    assert "Traceback" not in err and "the bus was lost" in err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["end_reason"] == "bus_lost" and summary["contract"]["met"] is False
    assert "BUS LOST" in out
    trace = (tmp_path / "trace.csv").read_text().splitlines()
    assert len(trace) >= 2 and int(trace[-1].split(",")[0]) == summary["ticks"]
    for node in ("abs-plant", "abs-ecu"):
        assert "Traceback" not in (tmp_path / f"{node}.stderr").read_text()
    assert "went down" in (tmp_path / "abs-plant.stderr").read_text()


@pytest.mark.bus
@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGHUP, signal.SIGKILL],
                         ids=["TERM", "HUP", "KILL"])
def test_nothing_the_bench_starts_outlives_it(vcan: str, tmp_path: Path,
                                              sig: signal.Signals) -> None:
    out = tmp_path / f"run-{sig.name}"
    run = subprocess.Popen(
        [*BENCH, "run", "--bus", f"socketcan:{vcan}", "--end-time", "60", "--stop-speed", "0",
         "--out", str(out), "--quiet", "--no-plots"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        wait_for_wheel_speed(vcan)
        assert len(processes_mentioning(str(out))) >= 2  # the plant and the ECU are running
        run.send_signal(sig)
        _, err = run.communicate(timeout=60)
        left = wait_until_gone(str(out))
    finally:
        if run.poll() is None:
            run.kill()
        for pid in processes_mentioning(str(out)):
            os.kill(pid, signal.SIGKILL)
    assert not left, f"still running after the bench got {sig.name}: {left}"
    if sig is signal.SIGKILL:
        assert run.returncode == -signal.SIGKILL
    else:
        assert run.returncode == 128 + sig, err
        assert f"stopped by {sig.name}" in err and "Traceback" not in err
    # The plant ended its run on the SIGTERM it got, and wrote what it had.
    summary = json.loads((out / "summary.json").read_text())
    assert summary["end_reason"] == "interrupted"


@pytest.mark.bus
def test_a_realtime_run_is_judged_before_and_after(vcan: str, tmp_path: Path) -> None:
    done = subprocess.run(
        [*BENCH, "run", "--bus", f"socketcan:{vcan}", "--mode", "realtime", "--end-time", "0.3",
         "--out", str(tmp_path), "--quiet", "--no-plots"],
        capture_output=True, text=True, timeout=300)
    assert "Traceback" not in done.stderr
    if done.returncode == 2:
        # Refused: the one line names what was measured and the ways out.
        lines = [line for line in done.stderr.splitlines() if line.strip()]
        assert len(lines) == 1
        for text in ("trial", "p99", "--mode lockstep", "--force"):
            assert text in lines[0]
        assert not (tmp_path / "summary.json").exists()
        return
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["realtime_trial"]["holds"] is True and summary["realtime_forced"] is False
    contract = summary["contract"]
    assert contract["mode"] == "realtime"
    assert done.returncode == (0 if contract["met"] else 3)
    assert summary["environment"]["can"] in ("sandbox", "host")


@pytest.mark.bus
def test_a_forced_realtime_run_runs_whatever_the_trial_says(vcan: str, tmp_path: Path) -> None:
    done = subprocess.run(
        [*BENCH, "run", "--bus", f"socketcan:{vcan}", "--mode", "realtime", "--force",
         "--end-time", "0.3", "--out", str(tmp_path), "--quiet", "--no-plots"],
        capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    trial, contract = summary["realtime_trial"], summary["contract"]
    assert summary["realtime_forced"] is (not trial["holds"])
    assert contract["ticks"] == summary["ticks"] == 300
    assert contract["met"] is (contract["miss_rate"] <= contract["max_miss_rate"])
    assert ("do not stand" in done.stderr) is (not contract["met"])
