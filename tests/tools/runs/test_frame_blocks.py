"""A fused run's frames a block at a time ≡ one at a time: the frames, the ECU's status, the row.

A campaign's in-process run takes its frames as arrays
(:class:`abs_bench.runs.closed_loop.FrameBlockListener`,
:meth:`abs_bench.runs.ecu_status.EcuStatusWatch.feed_block`) where ``abs-bench run`` takes
them one call each. Held here: the blocks carry every frame, its time and sender in bus order;
the watch fed blocks (cut anywhere) says what it says fed frame by frame, faults, frames that
do not decode and the end of the run included; and a campaign's row of a fused run is the row
of the same run the Python way (which hands over one frame at a time).
"""

from __future__ import annotations

import itertools
import os
from typing import Any

import numpy as np
import pytest
from numpy.typing import NDArray

from abs_bench.campaigns.execute import make_task, run_point
from abs_bench.campaigns.keys import run_key, this_code
from abs_bench.campaigns.spec import campaign_from_mapping
from abs_bench.runs.closed_loop import LOOP_ENV
from abs_bench.runs.controllers import make_ecu_app
from abs_bench.runs.ecu_status import EcuStatusWatch
from abs_bench.runs.inprocess import run_inprocess
from abs_dbc import Frame, default_codec
from abs_plant.scenario import Scenario

TICK_S = 0.001
#: Columns a machine measures, and the ones that name the loop that ran.
MEASURED = ("wall_time_s", "task_wall_s", "task_cpu_s", "environment_syscall_us",
            "environment_clock_read_us", "worker", "recorded_at", "inprocess_loop",
            "inprocess_loop_fallback")


class _Blocks:
    """A block listener that keeps what it was given, both ways."""

    def __init__(self) -> None:
        self.blocks: list[NDArray[np.void]] = []
        self.frames: list[tuple[float, Frame, str]] = []

    def __call__(self, t_s: float, frame: Frame, sender: str) -> None:
        self.frames.append((t_s, frame, sender))

    def take_frames(self, block: NDArray[np.void]) -> None:
        self.blocks.append(block.copy())


def _scenario() -> Scenario:
    return Scenario.from_mapping({"surface": "dry_asphalt,snow@20", "initial_speed_m_s": 25.0,
                                  "vehicle_speed_noise_m_s": 0.02, "noise_seed": 3})


def test_a_fused_run_hands_a_block_listener_every_frame_in_order() -> None:
    scenario = _scenario()
    one_by_one: list[tuple[float, Frame, str]] = []
    run_inprocess(scenario, make_ecu_app("flc-vzlc", TICK_S, "c"),
                  listener=lambda t_s, frame, sender: one_by_one.append((t_s, frame, sender)))
    blocks = _Blocks()
    result = run_inprocess(scenario, make_ecu_app("flc-vzlc", TICK_S, "c"), listener=blocks)
    assert result.loop == "fused"
    assert blocks.frames == []  # no frame one call at a time: all came as blocks
    got = [(float(row["t_s"]), Frame(int(row["id"]), row["data"][:int(row["len"])].tobytes()),
            ("PLANT", "ECU")[int(row["sender"])]) for block in blocks.blocks for row in block]
    assert len(got) > 1000
    assert got == one_by_one


def _frames() -> list[Frame]:
    """Ticks, status frames into and out of faults (one out of range, one too short), truth
    frames, the run's end and frames after it."""
    codec = default_codec()
    ws = codec.message("WheelSpeed", scaling=False)
    status = codec.message("AbsStatus", scaling=False)
    truth = codec.message("PlantTruthKinematics", scaling=False)
    states = codec.value_table("AbsStatus", "AbsState")
    fault_state = next(k for k, v in states.items() if v == "FAULT")
    active = next(k for k, v in states.items() if v == "ACTIVE")
    running = codec.value_of("PlantTruthKinematics", "RunState", "RUNNING")
    ended = codec.value_of("PlantTruthKinematics", "RunState", "ENDED_LOW_SPEED")
    plan = [(active, 0)] * 3 + [(fault_state, 1)] * 2 + [(fault_state, 2), (active, 0),
                                                         (fault_state, 1)]
    frames: list[Frame] = []
    for tick, (state, fault) in enumerate(plan * 3):
        frames.append(Frame(ws.frame_id, ws.pack(tick % 15, 1000 + tick, 2000)))
        frames.append(Frame(status.frame_id, status.pack(state, 0, fault, 100, 100, 100, 0)))
        if tick == 5:  # out of range (AbsState 0..3): not OK, skipped
            frames.append(Frame(status.frame_id, bytes([0x0F]) + bytes(7)))
        if tick == 7:  # too short: decodes to nothing
            frames.append(Frame(status.frame_id, bytes(3)))
            frames.append(Frame(truth.frame_id, bytes(3)))
        if tick % 4 == 0:
            frames.append(Frame(truth.frame_id, truth.pack(tick, tick, 1, running)))
    frames.append(Frame(truth.frame_id, truth.pack(99, 99, 1, ended)))
    frames += [Frame(ws.frame_id, ws.pack(0, 1, 1)),
               Frame(status.frame_id, status.pack(fault_state, 0, 3, 0, 0, 0, 0))]
    return frames


def _block(frames: list[Frame]) -> tuple[NDArray[Any], NDArray[np.uint8], NDArray[Any]]:
    data = np.zeros((len(frames), 64), dtype=np.uint8)
    for row, frame in enumerate(frames):
        data[row, :len(frame.data)] = np.frombuffer(frame.data, dtype=np.uint8)
    return (np.array([f.arbitration_id for f in frames], dtype=np.uint32), data,
            np.array([len(f.data) for f in frames], dtype=np.uint8))


def _watched_by_frame(frames: list[Frame]) -> tuple[dict[str, Any], int]:
    watch = EcuStatusWatch(TICK_S).feed_all(frames)
    return watch.summary(), watch.status_frames


@pytest.mark.parametrize("cuts", [(), (1,), (7, 20), (30,), (40, 41, 42), (60,)])
def test_the_watch_fed_blocks_says_what_it_says_fed_frames(cuts: tuple[int, ...]) -> None:
    frames = _frames()
    expected, status_frames = _watched_by_frame(frames)
    assert expected["ecu_fault_entries"] >= 6  # the stream has what the watch counts
    assert expected["ecu_faults"][1]["t_s"] > 0
    watch = EcuStatusWatch(TICK_S)
    bounds = [0, *cuts, len(frames)]
    for start, end in itertools.pairwise(bounds):
        watch.feed_block(*_block(frames[start:end]))
    assert watch.summary() == expected
    assert watch.status_frames == status_frames
    # Frames after the end are not the run's: a whole second stream fed after it changes nothing.
    watch.feed_block(*_block(frames))
    assert watch.summary() == expected


def test_a_campaign_row_of_a_fused_run_is_that_of_the_run_the_python_way(
        monkeypatch: pytest.MonkeyPatch) -> None:
    spec = campaign_from_mapping({"name": "blocks", "axes": {
        "surface": ["dry_asphalt,snow@20"], "initial_speed_m_s": [25.0],
        "vehicle_speed_noise_m_s": [0.02], "noise_seed": [3], "core": ["c"]}}).runs[0]
    code = this_code()
    task = make_task("blocks", run_key(spec.parameters(), code), spec, code)
    rows = {}
    for loop in ("fused", "python"):
        monkeypatch.setitem(os.environ, LOOP_ENV, loop)
        rows[loop] = run_point(task)
    assert rows["fused"]["inprocess_loop"] == "fused"
    assert rows["python"]["inprocess_loop"] == "python"
    fused, python = ({k: v for k, v in row.items() if k not in MEASURED}
                     for row in (rows["fused"], rows["python"]))
    assert fused["status"] == "ok"
    assert fused["frames_logged"] > 1000
    assert fused == python
