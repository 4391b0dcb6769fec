"""The ``abs-plant`` process: outputs, clean ends on signals, one-line errors for bad input.

These run the node as a separate OS process on python-can's ``virtual`` bus in open-loop mode
(which needs no partner), or with no partner at all where the test is about waiting for one.
The lockstep and real-time modes against a partner process are bus tests on vcan0
(``tests/plant/test_lockstep_bus.py``).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from abs_plant.trace import read_trace_csv, read_trace_npy

if TYPE_CHECKING:
    from conftest import Car

NODE = [sys.executable, "-m", "abs_plant.node"]
VIRTUAL = ["-i", "virtual", "-c", "abs-plant-test"]


def wait_until_it_catches(pid: int, sig: signal.Signals, timeout_s: float = 60.0) -> None:
    """Wait until process ``pid`` has installed a handler for ``sig`` (its SigCgt mask)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        status = Path(f"/proc/{pid}/status").read_text()
        caught = int(next(line for line in status.splitlines()
                          if line.startswith("SigCgt:")).split()[1], 16)
        if caught >> (int(sig) - 1) & 1:
            return
        time.sleep(0.02)
    pytest.fail(f"process {pid} never installed a {sig.name} handler")


def run_node(*args: str, timeout: float = 120) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*NODE, *args], capture_output=True, text=True, timeout=timeout)


@pytest.mark.slow
def test_open_loop_writes_trace_and_summary_with_table_iv_figures(tmp_path: Path) -> None:
    trace, summary = tmp_path / "trace.csv", tmp_path / "summary.json"
    done = run_node(
        "--mode", "open-loop", "--torque-nm", "0.1", "--surface", "snow",
        "--trace", str(trace), "--summary", str(summary), *VIRTUAL,
    )
    assert done.returncode == 0, done.stderr
    result = json.loads(summary.read_text())
    for key in ("stopping_distance_m", "stop_time_s", "final_vehicle_speed_m_s",
                "final_wheel_speed_m_s", "steady_torque_nm", "missed_commands",
                "invalid_commands"):
        assert key in result
    # Table IV: 135.2 m and 24.44 m/s after 5 s, whatever the surface.
    assert result["stopping_distance_m"] == pytest.approx(135.2, abs=0.3)
    assert result["final_vehicle_speed_m_s"] == pytest.approx(24.44, abs=0.1)
    rows = read_trace_csv(trace)
    assert len(rows) == 5001
    assert np.all(np.diff(rows["t_s"]) > 0)
    assert json.loads(done.stdout.strip().splitlines()[-1])["end_reason"] == "end_time"


@pytest.mark.slow
def test_any_vehicle_runs_open_loop_with_its_trace_exact_in_npy_and_csv(
        tmp_path: Path, car: Car) -> None:
    csv, npy = tmp_path / "trace.csv", tmp_path / "trace.npy"
    for trace in (csv, npy):
        done = run_node("--vehicle", car.name, "--mode", "open-loop", "--torque-nm", "200",
                        "--end-time", "0.3", "--trace", str(trace),
                        "--summary", str(tmp_path / "summary.json"), *VIRTUAL)
        assert done.returncode == 0, done.stderr
    summary = json.loads((tmp_path / "summary.json").read_text())
    rows = read_trace_npy(npy, car.entry.trace_dtype)
    assert len(rows) == summary["ticks"] + 1 == 301 and summary["received_commands"] == 300
    assert rows.tobytes() == read_trace_csv(csv, car.entry.trace_dtype).tobytes()
    commands = [name for name in rows.dtype.names or () if name.startswith("torque_cmd_nm")]
    assert len(commands) == len(car.wire.corners)
    assert all(np.all(rows[name][:-1] == 200.0) for name in commands)


@pytest.mark.slow
def test_sigterm_ends_the_run_cleanly_with_what_was_recorded(tmp_path: Path, car: Car) -> None:
    trace, summary = tmp_path / "trace.csv", tmp_path / "summary.json"
    proc = subprocess.Popen(
        [*NODE, "--vehicle", car.name, "--mode", "open-loop", "--torque-nm", "0.1",
         "--end-time", "500", "--stop-speed", "0", "--trace", str(trace),
         "--summary", str(summary), *VIRTUAL],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    wait_until_it_catches(proc.pid, signal.SIGTERM)
    time.sleep(0.2)  # some ticks; how many depends on the host, and does not matter
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130, err
    assert "stopped by SIGTERM" in err and "Traceback" not in err
    result = json.loads(summary.read_text())
    assert result["end_reason"] == "interrupted"
    rows = read_trace_csv(trace, car.entry.trace_dtype)
    assert 1 <= len(rows) < 1_000_000
    assert rows["tick"][-1] == result["ticks"]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--surface", "ice"], "Expected a surface among dry_asphalt"),
        (["--speed", "-3"], "initial_speed_m_s"),
        (["--speed", "150"], "DBC's VehicleSpeed"),
        (["--scenario", "/nonexistent/scenario.toml"], "readable scenario file"),
        (["--pedal", "lots@0"], "torque_nm@time_s"),
        (["--tick-ms", "3"], "divides the 10 ms cycle"),
    ],
)
def test_bad_input_is_one_line_and_a_non_zero_exit(args: list[str], expected: str) -> None:
    done = run_node("--mode", "open-loop", "--torque-nm", "0", *args, *VIRTUAL)
    assert done.returncode != 0
    assert "Traceback" not in done.stderr
    assert expected in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr


@pytest.mark.slow
def test_open_loop_needs_exactly_one_torque_source() -> None:
    done = run_node("--mode", "open-loop", *VIRTUAL)
    assert done.returncode == 2 and "exactly one of --torque-nm" in done.stderr


@pytest.mark.slow
def test_lockstep_without_an_ecu_says_so(tmp_path: Path, car: Car) -> None:
    done = run_node("--vehicle", car.name, "--mode", "lockstep", "--ecu-wait-s", "0.5",
                    *VIRTUAL)
    assert done.returncode == 2
    assert "Expected a frame from the ECU within 0.5 s" in done.stderr
    assert "Traceback" not in done.stderr


@pytest.mark.slow
def test_bad_scenario_file_names_the_field(tmp_path: Path) -> None:
    scenario = tmp_path / "s.toml"
    scenario.write_text('initial_speed_m_s = 20.0\nsurface = "gravel"\n')
    done = run_node("--mode", "open-loop", "--torque-nm", "0", "--scenario", str(scenario),
                    *VIRTUAL)
    assert done.returncode == 2
    assert "surface" in done.stderr and "gravel" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1
