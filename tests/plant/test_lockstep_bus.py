"""The plant process in lockstep on a real vcan0 reproduces the in-process run byte for byte,
and in real time accounts for every tick, for every vehicle.

A scripted torque sender (:mod:`abs_bench.runs.scripted_ecu`) plays the ECU in a separate OS
process; the plant runs as ``abs-plant`` in another. The same scenario and the same script run
in-process through :func:`abs_bench.runs.inprocess.run_inprocess`; the two trace files must be
equal.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

from abs_bench.runs.inprocess import run_inprocess
from abs_bench.runs.scripted_ecu import ScriptedTorqueEcu
from abs_link.run_contract import REALTIME_MAX_MISS_RATE
from abs_plant.driver import PedalProfile
from abs_plant.node import build_parser
from abs_plant.trace import write_trace_csv
from abs_plant.vehicle import scenario_from_args

if TYPE_CHECKING:
    from conftest import Car

# A torque step that locks the wheel, released to let it spin up again: exercises stick-slip.
PROFILE = "0@0,3000@0.05,3000@0.25,500@0.3"
PLANT_ARGS = ["--surface", "wet_asphalt,snow@4", "--end-time", "0.4"]


VCAN0 = ["-i", "socketcan", "-c", "vcan0"]


def against_scripted_ecu(car: Car, profile: str, plant_args: list[str],
                         summary_path: Path) -> tuple[str, dict[str, Any]]:
    """``abs-plant`` against the scripted ECU on vcan0, each its own process: its stderr and
    summary."""
    vehicle = ["--vehicle", car.name]
    sender = subprocess.Popen(
        [sys.executable, "-m", "abs_bench.runs.scripted_ecu", "--torque-profile", profile,
         *vehicle, *VCAN0])
    try:
        plant = subprocess.run(
            [sys.executable, "-m", "abs_plant.node", *plant_args, *vehicle,
             "--summary", str(summary_path), *VCAN0],
            capture_output=True, text=True, timeout=120)
    finally:
        sender.terminate()
        sender.wait(timeout=10)
    assert plant.returncode == 0, plant.stderr
    return plant.stderr, json.loads(summary_path.read_text())


@pytest.mark.bus
def test_plant_process_in_lockstep_matches_in_process(tmp_path: Path, car: Car) -> None:
    bus_trace = tmp_path / "bus_trace.csv"
    _, summary = against_scripted_ecu(
        car, PROFILE, [*PLANT_ARGS, "--mode", "lockstep", "--trace", str(bus_trace)],
        tmp_path / "summary.json")
    assert summary["missed_commands"] == 0 and summary["invalid_commands"] == 0

    scenario = scenario_from_args(build_parser().parse_args([*PLANT_ARGS,
                                                             "--vehicle", car.name]))
    ecu = ScriptedTorqueEcu(PedalProfile.parse(PROFILE), scenario.control_tick_s, car.name)
    result = run_inprocess(scenario, ecu)
    local_trace = tmp_path / "local_trace.csv"
    write_trace_csv(result.trace, local_trace)
    assert result.summary["first_lock_time_s"] is not None  # the profile does lock the wheel
    assert bus_trace.read_bytes() == local_trace.read_bytes()


@pytest.mark.bus
def test_plant_process_in_realtime_accounts_for_every_tick(tmp_path: Path, car: Car) -> None:
    stderr, summary = against_scripted_ecu(car, "1000@0", ["--mode", "realtime",
                                                           "--end-time", "0.5"],
                                           tmp_path / "summary.json")
    assert summary["ticks"] == 500
    # How many ticks miss depends on the host (a system call costs 3x more on some machines of
    # this kind): the test holds the accounting, never the count. Every tick is either answered
    # in time or a counted deadline miss; late answers are counted, never applied to the wrong
    # tick; and the run's verdict follows its stated rule.
    misses = summary["deadline_misses"]
    assert summary["missed_commands"] == misses
    assert summary["received_commands"] + misses == summary["ticks"]
    assert 0 <= summary["tick_jitter_us_p50"] <= summary["tick_jitter_us_p99"]
    assert summary["tick_jitter_us_p99"] <= summary["tick_jitter_us_max"]
    contract = summary["contract"]
    assert contract["mode"] == "realtime" and contract["deadline_misses"] == misses
    assert contract["miss_rate"] == misses / summary["ticks"]
    assert contract["met"] is (misses <= REALTIME_MAX_MISS_RATE * summary["ticks"])
    assert ("warning:" in stderr) is (not contract["met"])
    assert summary["foreign_commands"] == contract["foreign_commands"] == 0
    if summary["received_commands"] > 0 and "steady_torque_nm" in summary:
        # 1000 N·m from t = 0: the plant really applied what it received (dead time + lag);
        # the quarter car's summary says so (the four-wheel car's has no steady torque).
        assert summary["steady_torque_nm"] == pytest.approx(1000.0, rel=0.01)
