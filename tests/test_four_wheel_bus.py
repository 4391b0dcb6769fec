"""The four-wheel car over vcan0: abs-ecu and abs-plant in lockstep, separate OS processes, give
the in-process run bit for bit (trace, summary and every frame either node sent).

Marked ``bus``: where the host has no vcan0 the sandbox plugin runs it inside User-Mode Linux.
A μ-split stop with sensor noise and bias (0.7 s simulated: the brake applied at 0.2 s, so the
ECU regulates every wheel and the yaw-moment build-up runs).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from abs_bench.logs.buslog import read_log
from abs_bench.reports.r13 import SENSORS
from abs_bench.runs.buses import BusSpec
from abs_bench.runs.controllers import ecu_spec
from abs_bench.runs.orchestrate import run_inprocess_logged, run_over_bus
from abs_dbc import default_codec
from abs_plant.driver import PedalProfile
from abs_plant.four_wheel_scenario import FourWheelScenario, parse_sides

#: Keys that say where and how a run ran, not what it computed.
VOLATILE = {"bus", "mode", "wall_time_s", "frames_logged", "late_commands", "received_commands",
            "contract", "environment", "fast_path"}


def _same_trace(a: np.ndarray, b: np.ndarray) -> bool:  # type: ignore[type-arg]
    return len(a) == len(b) and all(
        np.array_equal(a[c], b[c], equal_nan=a[c].dtype.kind == "f") for c in a.dtype.names or ()
    )


def _run_frames(log: Path) -> tuple[list[tuple[int, bytes]], list[tuple[int, bytes]]]:
    """The plant's frames and the ECU's, each in order, from the plant's first frame to its
    last (the ECU's start-up hellos, repeated until the plant starts, depend on timing)."""
    codec = default_codec()
    plant_ids = codec.frame_ids(codec.sent_by("PLANT"))
    frames = [(f.arbitration_id, f.data) for _t, f in read_log(log)]
    first = next(i for i, (frame_id, _d) in enumerate(frames) if frame_id in plant_ids)
    last = max(i for i, (frame_id, _d) in enumerate(frames) if frame_id in plant_ids)
    run = frames[first:last + 1]
    return ([f for f in run if f[0] in plant_ids], [f for f in run if f[0] not in plant_ids])


@pytest.mark.bus
@pytest.mark.parametrize("core", ["python", "c"])
def test_four_wheel_lockstep_over_vcan0_equals_the_inprocess_run(core: str,
                                                                 tmp_path: Path) -> None:
    left, right = parse_sides("dry_asphalt/snow")
    scenario = FourWheelScenario(initial_speed_m_s=13.9, road_left=left, road_right=right,
                                 end_time_s=0.7, pedal=PedalProfile.parse("0@0,0@0.2,4000@0.2"),
                                 **SENSORS)
    over_bus, in_process = (ecu_spec("flc-vzlc", core, vehicle="four-wheel"),
                            ecu_spec("flc-vzlc", vehicle="four-wheel"))
    assert over_bus is not None and in_process is not None
    bus = run_over_bus(scenario, over_bus, BusSpec("socketcan", "vcan0"), tmp_path / "bus",
                       tmp_path / "bus" / "bus.log")
    here = run_inprocess_logged(scenario, in_process, tmp_path / "inprocess.log")
    assert bus.summary["missed_commands"] == 0 and bus.summary["invalid_commands"] == 0
    assert _same_trace(bus.trace, here.trace)
    # The run did regulate: a wheel under ABS, the split seen.
    assert np.nanmax(here.trace["slip_fr"]) > 0.05
    differing = {k for k in here.summary if bus.summary.get(k) != here.summary[k]} - VOLATILE
    assert not differing, {k: (bus.summary.get(k), here.summary[k]) for k in differing}
    plant_frames, ecu_frames = _run_frames(tmp_path / "bus" / "bus.log")
    assert len(plant_frames) > 700 and len(ecu_frames) > 700
    assert (plant_frames, ecu_frames) == _run_frames(tmp_path / "inprocess.log")
