"""A lockstep run of abs-ecu and abs-plant over vcan0 reproduces the in-process run bit for bit,
for every vehicle: trace, summary and every frame either node sent.

Marked ``bus``: where the host has no vcan0 the sandbox plugin runs it inside User-Mode Linux.
One short run per test keeps it cheap (0.5 s simulated, 500 ticks; with sensor noise, the brake
applied at 0.2 s, so the ECU regulates).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from abs_bench.cli.run import run_one
from abs_bench.logs.buslog import read_log
from abs_bench.logs.replay import compare_commands, replay_over_bus, split_recording
from abs_bench.runs.buses import BusChoice, BusSpec
from abs_bench.runs.controllers import ecu_spec
from abs_bench.runs.orchestrate import run_inprocess_logged, run_over_bus
from abs_dbc import default_codec
from abs_plant.scenario import Scenario

if TYPE_CHECKING:
    from conftest import Car

#: Keys that say where and how a run ran, not what it computed.
VOLATILE = {"bus", "mode", "wall_time_s", "frames_logged", "late_commands", "received_commands",
            "inprocess_loop", "inprocess_loop_fallback", "fast_path",
            "contract", "environment"}


def _same_trace(a: np.ndarray, b: np.ndarray) -> bool:  # type: ignore[type-arg]
    return len(a) == len(b) and all(
        np.array_equal(a[c], b[c], equal_nan=a[c].dtype.kind == "f") for c in a.dtype.names or ()
    )


def _run_frames(log: Path, car: Car) -> tuple[list[tuple[int, bytes]], list[tuple[int, bytes]]]:
    """The plant's frames and the ECU's, each in order, up to the plant's last frame: the
    plant's from its first, the ECU's from its first command (the ECU's start-up hellos,
    repeated until it hears the plant, depend on timing)."""
    codec = default_codec()
    plant_ids = codec.frame_ids(codec.sent_by("PLANT"))
    frames = [(f.arbitration_id, f.data) for _t, f in read_log(log)]
    last = max(i for i, (frame_id, _d) in enumerate(frames) if frame_id in plant_ids)
    command = codec.frame_id(car.command_message)
    first = next(i for i, (frame_id, _d) in enumerate(frames) if frame_id == command)
    return ([f for f in frames[:last + 1] if f[0] in plant_ids],
            [f for f in frames[first:last + 1] if f[0] not in plant_ids])


@pytest.mark.bus
@pytest.mark.parametrize(("controller", "core"),
                         [("flc-vzlc", "python"), ("flc-vzlc", "c"), ("pid", "python")])
def test_lockstep_over_vcan0_equals_the_inprocess_run(controller: str, core: str, car: Car,
                                                      tmp_path: Path) -> None:
    scenario = car.entry.scenario_type.from_mapping({
        "surface": "wet_asphalt,snow@4", "end_time_s": 0.5, "pedal": "0@0,0@0.2,4000@0.2",
        "wheel_speed_noise_rad_s": 0.02, "noise_seed": 3})
    over_bus = ecu_spec(controller, core, vehicle=car.name)
    in_process = ecu_spec(controller, vehicle=car.name)
    assert over_bus is not None and in_process is not None
    bus = run_over_bus(scenario, over_bus, BusSpec("socketcan", "vcan0"), tmp_path / "bus",
                       tmp_path / "bus" / "bus.log")
    here = run_inprocess_logged(scenario, in_process, tmp_path / "inprocess.log")
    assert bus.summary["missed_commands"] == 0 and bus.summary["invalid_commands"] == 0
    assert _same_trace(bus.trace, here.trace)
    slips = [name for name in here.trace.dtype.names or () if name.startswith("slip")]
    assert max(float(np.nanmax(here.trace[name])) for name in slips) > 0.05  # it regulated
    differing = {k for k in here.summary if bus.summary.get(k) != here.summary[k]} - VOLATILE
    assert not differing, {k: (bus.summary.get(k), here.summary[k]) for k in differing}
    plant_frames, ecu_frames = _run_frames(tmp_path / "bus" / "bus.log", car)
    assert len(plant_frames) > 500 and len(ecu_frames) > 500
    assert (plant_frames, ecu_frames) == _run_frames(tmp_path / "inprocess.log", car)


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
def test_replay_into_a_fresh_abs_ecu_process_matches(car: Car, tmp_path: Path) -> None:
    scenario = car.scenario(end_time_s=0.3)
    spec = ecu_spec("flc-vzlc", vehicle=car.name)
    assert spec is not None
    recorded = run_inprocess_logged(scenario, spec, tmp_path / "bus.log")
    recording = split_recording(read_log(recorded.log_path))
    replayed = replay_over_bus(recording, spec, BusSpec("socketcan", "vcan0"), 0.001,
                               tmp_path / "replay")
    assert compare_commands(recording.commands, replayed, 0.001) is None


@pytest.mark.bus
@pytest.mark.parametrize("core", ["python", "c"])
def test_hydraulic_car_over_vcan0_equals_the_inprocess_run(core: str, tmp_path: Path) -> None:
    """The four-wheel car with its hydraulic modulator (``--actuator hydraulic``): abs-ecu
    (the Python firmware or the C) sends ValveCmd4W before each BrakeTorqueCmd4W, abs-plant
    steps the modulator on it; trace, summary (the hydraulic figures included) and every frame
    equal the in-process run's of the Python firmware."""
    from abs_plant.four_wheel_scenario import FourWheelScenario

    scenario = FourWheelScenario.from_mapping({
        "surface": "wet_asphalt,snow@4", "end_time_s": 0.6, "pedal": "0@0,0@0.2,4000@0.2",
        "wheel_speed_noise_rad_s": 0.02, "noise_seed": 3, "actuator": "hydraulic"})
    over_bus = ecu_spec("flc-vzlc", core, vehicle="four-wheel", actuator="hydraulic")
    in_process = ecu_spec("flc-vzlc", vehicle="four-wheel", actuator="hydraulic")
    assert over_bus is not None and "--actuator" in over_bus.node_command
    assert in_process is not None
    bus = run_over_bus(scenario, over_bus, BusSpec("socketcan", "vcan0"), tmp_path / "bus",
                       tmp_path / "bus" / "bus.log")
    here = run_inprocess_logged(scenario, in_process, tmp_path / "inprocess.log")
    assert bus.summary["missed_commands"] == 0 and bus.summary["invalid_commands"] == 0
    assert bus.summary["valve_commands"]["missed"] == 0
    assert here.summary["valve_commands"]["received"] == len(here.trace) - 1
    assert here.summary["hydraulics"]["valve_switchings_total"] > 0  # the valves did switch
    assert _same_trace(bus.trace, here.trace)
    differing = {k for k in here.summary if bus.summary.get(k) != here.summary[k]} - VOLATILE
    assert not differing, {k: (bus.summary.get(k), here.summary[k]) for k in differing}

    class _FourWheel:
        command_message = "BrakeTorqueCmd4W"

    car: Car = _FourWheel()  # type: ignore[assignment]
    plant_frames, ecu_frames = _run_frames(tmp_path / "bus" / "bus.log", car)
    valve_id = default_codec().frame_id("ValveCmd4W")
    assert sum(1 for frame_id, _ in ecu_frames if frame_id == valve_id) > 300
    assert (plant_frames, ecu_frames) == _run_frames(tmp_path / "inprocess.log", car)
