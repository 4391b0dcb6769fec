"""A lockstep run of abs-ecu and abs-plant over vcan0 reproduces the in-process run bit for bit.

Marked ``bus``: where the host has no vcan0 the sandbox plugin runs it inside User-Mode Linux.
One short run per test keeps it cheap (0.5 s simulated, 500 ticks).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from abs_bench.cli.run import run_one
from abs_bench.logs.buslog import read_log
from abs_bench.logs.replay import compare_commands, replay_over_bus, split_recording
from abs_bench.runs.buses import BusChoice, BusSpec
from abs_bench.runs.controllers import ecu_spec
from abs_bench.runs.orchestrate import run_inprocess_logged, run_over_bus
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario

#: Keys that say where and how a run ran, not what it computed.
VOLATILE = {"bus", "mode", "wall_time_s", "frames_logged", "late_commands", "received_commands",
            "inprocess_loop", "inprocess_loop_fallback",
            "contract", "environment"}


def _same_trace(a: np.ndarray, b: np.ndarray) -> bool:  # type: ignore[type-arg]
    return len(a) == len(b) and all(
        np.array_equal(a[c], b[c], equal_nan=a[c].dtype.kind == "f") for c in a.dtype.names or ()
    )


@pytest.mark.bus
@pytest.mark.parametrize("controller", ["flc-vzlc", "pid"])
def test_lockstep_over_vcan0_equals_the_inprocess_run(controller: str, tmp_path: Path) -> None:
    scenario = Scenario(end_time_s=0.5, road=SurfaceProfile.uniform("wet_asphalt"))
    spec = ecu_spec(controller)
    assert spec is not None
    bus = run_over_bus(scenario, spec, BusSpec("socketcan", "vcan0"), tmp_path / "bus",
                       tmp_path / "bus" / "bus.log")
    here = run_inprocess_logged(scenario, spec, tmp_path / "inprocess.log")
    assert bus.summary["missed_commands"] == 0
    assert _same_trace(bus.trace, here.trace)
    differing = {k for k in here.summary if bus.summary.get(k) != here.summary[k]} - VOLATILE
    assert not differing, {k: (bus.summary.get(k), here.summary[k]) for k in differing}


@pytest.mark.bus
def test_run_command_over_vcan0_gives_the_inprocess_summary(tmp_path: Path) -> None:
    import argparse

    args = argparse.Namespace(controller="flc-vzlc", torque_nm=None, mode="lockstep",
                              log_format="log", quiet=True, no_plots=True)
    scenario = Scenario(end_time_s=0.3)
    _, over_bus = run_one("dry", scenario, BusChoice("bus", BusSpec("socketcan", "vcan0")),
                          args, tmp_path / "bus")
    _, inproc = run_one("dry", scenario, BusChoice("inprocess"), args, tmp_path / "inproc")
    differing = {k for k in inproc if over_bus.get(k) != inproc[k]} - VOLATILE
    assert not differing, {k: (over_bus.get(k), inproc[k]) for k in differing}
    assert (tmp_path / "bus" / "trace.csv").read_bytes() == (
        tmp_path / "inproc" / "trace.csv").read_bytes()


@pytest.mark.bus
def test_replay_into_a_fresh_abs_ecu_process_matches(tmp_path: Path) -> None:
    scenario = Scenario(end_time_s=0.3)
    spec = ecu_spec("flc-vzlc")
    assert spec is not None
    recorded = run_inprocess_logged(scenario, spec, tmp_path / "bus.log")
    recording = split_recording(read_log(recorded.log_path))
    replayed = replay_over_bus(recording, spec, BusSpec("socketcan", "vcan0"), 0.001,
                               tmp_path / "replay")
    assert compare_commands(recording.commands, replayed, 0.001) is None


def _run_frames(log: Path) -> tuple[list[tuple[int, bytes]], list[tuple[int, bytes]]]:
    """The plant's frames and the ECU's, each in order, from the plant's first to its final
    truth frame. (Between the two senders the order on a bus is the bus's: a reply comes after
    the frames the plant sent with the WheelSpeed it answers. The ECU's start-up status, repeated
    until the plant starts, depends on timing and is left out.)"""
    from abs_dbc import default_codec

    plant_ids = default_codec().frame_ids(default_codec().sent_by("PLANT"))
    frames = [(f.arbitration_id, f.data) for _t, f in read_log(log)]
    first = next(i for i, (frame_id, _d) in enumerate(frames) if frame_id in plant_ids)
    last = max(i for i, (frame_id, _d) in enumerate(frames) if frame_id in plant_ids)
    run = frames[first:last + 1]
    return ([f for f in run if f[0] in plant_ids], [f for f in run if f[0] not in plant_ids])


@pytest.mark.bus
def test_lockstep_with_the_c_core_logs_every_frame_of_the_python_run(tmp_path: Path) -> None:
    scenario = Scenario(end_time_s=0.5, road=SurfaceProfile.uniform("dry_asphalt"))
    c_spec, py_spec = ecu_spec("flc-vzlc", core="c"), ecu_spec("flc-vzlc")
    assert c_spec is not None and py_spec is not None
    bus = run_over_bus(scenario, c_spec, BusSpec("socketcan", "vcan0"), tmp_path / "bus",
                       tmp_path / "bus" / "bus.log")
    here = run_inprocess_logged(scenario, py_spec, tmp_path / "inprocess.log")
    assert bus.summary["missed_commands"] == 0
    assert _same_trace(bus.trace, here.trace)
    plant_frames, ecu_frames = _run_frames(tmp_path / "bus" / "bus.log")
    assert len(plant_frames) > 500 and len(ecu_frames) > 500
    assert (plant_frames, ecu_frames) == _run_frames(tmp_path / "inprocess.log")
