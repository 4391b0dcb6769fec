"""Fuzzing in-process: random, structured and hypothesis-generated frames into the ECU (both
cores) and the plant; nothing crashes, every WheelSpeed is answered within the demand, every
bad frame is counted — and the checks do catch a firmware that breaks those rules."""

from __future__ import annotations

import subprocess
import sys
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_bench.faults.fuzz import (
    CHUNK_FRAMES,
    FrameMaker,
    FuzzCounts,
    fuzz_ecu_chunk,
    fuzz_frames,
    fuzz_random,
)
from abs_bench.runs.controllers import make_ecu_app
from abs_dbc import Frame, default_codec

CODEC = default_codec()
CMD = CODEC.message("BrakeTorqueCmd")


def test_seeded_random_and_structured_frames_are_all_answered_and_counted() -> None:
    counts = fuzz_random(3 * CHUNK_FRAMES, seed=11)
    assert counts.failures == [] and counts.crashes == 0
    assert set(counts.frames) == {"ecu-python", "ecu-c", "plant"}
    for target, fed in counts.frames.items():
        assert fed == 3 * CHUNK_FRAMES
        assert 0 < counts.bad_frames[target] == counts.counted[target] <= fed
    assert counts.commands > 0


def test_the_frame_maker_aims_at_the_contract_and_beyond() -> None:
    frames = list(FrameMaker(3).frames(2000))
    contract = {CODEC.frame_id(n) for n in ("WheelSpeed", "DriverBrakeDemand", "BrakeTorqueCmd")}
    assert sum(f.arbitration_id in contract for f in frames) > 1000
    assert len({len(f.data) for f in frames}) == 9  # every length 0..8
    decoded = [CODEC.message(CODEC.spec_by_id(f.arbitration_id).name).decode(f.data)[0]
               for f in frames if f.arbitration_id in contract]
    assert len({status.name for status in decoded}) >= 4  # OK, CRC, length, range at least


contract_ids = st.sampled_from([CODEC.frame_id(n) for n in
                                ("WheelSpeed", "DriverBrakeDemand", "BrakeTorqueCmd")])
frames_strategy = st.lists(
    st.builds(Frame, st.one_of(contract_ids, st.integers(0, 0x7FF)), st.binary(max_size=8)),
    min_size=1, max_size=60)


@settings(max_examples=40, deadline=None, database=None)
@given(frames_strategy)
def test_hypothesis_sequences_hold_every_check(frames: list[Frame]) -> None:
    counts = fuzz_frames(frames)
    assert counts.failures == [] and counts.crashes == 0
    assert counts.frames["ecu-python"] == len(frames)


class _TooMuchTorque:
    """A broken firmware: answers as the real one, but always with T_max."""

    def __init__(self) -> None:
        self.app = make_ecu_app("flc-vzlc", 0.001)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.app, name)

    def on_frame(self, frame: Frame) -> list[Frame]:
        replies: list[Frame] = self.app.on_frame(frame)
        return [CMD.frame(BrakeTorqueCmd_Counter=CMD.decode(r.data)[1], AbsActive=1,
                          TorqueRequest=4000.0) if r.arbitration_id == CMD.frame_id else r
                for r in replies]


class _Crashes(_TooMuchTorque):
    def on_frame(self, frame: Frame) -> list[Frame]:
        if len(frame.data) == 0:
            raise IndexError("index out of range")
        return self.app.on_frame(frame)  # type: ignore[no-any-return]


def test_the_checks_catch_a_firmware_that_breaks_the_rules() -> None:
    frames = list(FrameMaker(5).frames(CHUNK_FRAMES))
    counts = FuzzCounts()
    fuzz_ecu_chunk(frames, "python", counts, make_app=_TooMuchTorque)
    assert any("above the largest demand" in failure for failure in counts.failures)
    crash = FuzzCounts()
    fuzz_ecu_chunk([Frame(0x100, b"")], "python", crash, make_app=_Crashes)
    assert crash.crashes == 1 and "IndexError" in crash.failures[0]


@pytest.mark.slow
def test_the_fuzz_command_prints_its_counts() -> None:
    done = subprocess.run(
        [sys.executable, "-m", "abs_bench.cli", "fuzz", "--frames", "400", "--examples", "3",
         "--cores", "python"], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert "random and structured frames: 800 frames" in done.stdout
    assert "ecu-python       400 frames" in done.stdout and "every check held" in done.stdout
