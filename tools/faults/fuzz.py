"""Fuzzing the nodes: random and structured frames into the ECU and the plant, every one judged.

In-process, frames go straight into the applications the nodes run
(:class:`~abs_ecu.app.EcuApp` and the C firmware's ``CEcuApp``, :class:`~abs_plant.app.PlantApp`)
in chunks of at most :data:`CHUNK_FRAMES`, a fresh application per chunk (so the 8-bit error
counters, which saturate at 255, count every frame of a chunk exactly). The frames are:

* **random**: any standard identifier, any length 0–8, any bytes;
* **structured**, on the contract's own identifiers: random bytes of the right length with a
  valid E2E CRC for a counter that counts on, jumps or repeats (in-range and out-of-range
  values alike), valid frames with one bit flipped, wrong lengths, random payloads.

What must hold, checked frame by frame and per chunk (:class:`FuzzCounts` adds it up):

* nothing raises (a crash) and no frame takes unbounded time (the slowest is reported);
* the ECU answers every WheelSpeed frame with exactly one BrakeTorqueCmd that passes its own
  checks, and nothing else with one; the command never exceeds the largest valid pedal demand
  the ECU was given nor T_max;
* every bad frame is counted: per chunk, the ECU's CRC and length counters of WheelSpeed grow
  by exactly the frames that failed those checks, its implausibility and pedal error counters
  by at least theirs, its ignored-frame count by exactly the frames of other identifiers; the
  plant's received, late and invalid commands add up to exactly the BrakeTorqueCmd frames it
  was given, its invalid count to exactly those that failed the codec's checks.

:func:`hypothesis_sequences` drives the same checks from hypothesis strategies (structured
sequences, shrunk to a minimal failing one if a check fails). Over a bus the frames come from
``cangen`` (:mod:`abs_bench.faults.fuzz_bus`).
"""

from __future__ import annotations

import random
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

from abs_bench.errors import BenchError
from abs_bench.runs.controllers import make_ecu_app
from abs_dbc import Frame, RxStatus, default_codec, e2e
from abs_plant.app import PlantApp
from abs_plant.scenario import Scenario

#: Frames per fresh application: fewer than the 8-bit counters' 255.
CHUNK_FRAMES = 200
#: Identifiers the fuzzer aims at besides random ones.
CONTRACT_TARGETS = ("WheelSpeed", "DriverBrakeDemand", "BrakeTorqueCmd")


class FuzzCheckError(BenchError, AssertionError):
    """A fuzz check did not hold (names the check, the target and the frame)."""


@dataclass
class FuzzCounts:
    """What a fuzz run fed in and found.

    Attributes
    ----------
    frames : dict of str -> int
        Frames fed per target (``ecu-python``, ``ecu-c``, ``plant``).
    bad_frames : dict of str -> int
        Of those, frames that fail the codec's checks or are not the contract's.
    counted : dict of str -> int
        Bad frames the target counted (error counters, ignored frames, invalid commands).
    commands : int
        BrakeTorqueCmd frames the ECUs sent (one per WheelSpeed frame, checked).
    crashes : int
    failures : list of str
        Checks that did not hold (empty when the run held).
    slowest_frame_us : float [µs]
        The longest any single frame took.
    """

    frames: dict[str, int] = field(default_factory=dict)
    bad_frames: dict[str, int] = field(default_factory=dict)
    counted: dict[str, int] = field(default_factory=dict)
    commands: int = 0
    crashes: int = 0
    failures: list[str] = field(default_factory=list)
    slowest_frame_us: float = 0.0

    @property
    def total_frames(self) -> int:
        return sum(self.frames.values())

    def add(self, target: str, frames: int, bad: int, counted: int) -> None:
        self.frames[target] = self.frames.get(target, 0) + frames
        self.bad_frames[target] = self.bad_frames.get(target, 0) + bad
        self.counted[target] = self.counted.get(target, 0) + counted

    def fail(self, text: str) -> None:
        if len(self.failures) < 20:
            self.failures.append(text)

    def merge(self, other: FuzzCounts) -> None:
        for target in other.frames:
            self.add(target, other.frames[target], other.bad_frames.get(target, 0),
                     other.counted.get(target, 0))
        self.commands += other.commands
        self.crashes += other.crashes
        for text in other.failures:
            self.fail(text)
        self.slowest_frame_us = max(self.slowest_frame_us, other.slowest_frame_us)


# -- frames ------------------------------------------------------------------------------------


class FrameMaker:
    """Random and structured frames from one seeded generator (module docstring)."""

    def __init__(self, seed: int) -> None:
        self.rng = random.Random(seed)
        codec = default_codec()
        self._specs = [codec.spec(name) for name in CONTRACT_TARGETS]
        self._counters = {spec.frame_id: 0 for spec in self._specs}

    def random_frame(self) -> Frame:
        rng = self.rng
        return Frame(rng.randrange(0x800), rng.randbytes(rng.randrange(9)))

    def valid_e2e(self, frame_id: int, data_ids: tuple[int, ...], length: int,
                  step: int) -> Frame:
        """Random bytes with a valid CRC for a counter ``step`` on from the last one."""
        counter = (self._counters[frame_id] + step) & e2e.COUNTER_MASK
        self._counters[frame_id] = counter
        payload = bytearray(self.rng.randbytes(length))
        payload[1] = (payload[1] & 0xF0) | counter
        e2e.protect(payload, e2e.data_id_list(data_ids))
        return Frame(frame_id, bytes(payload))

    def structured_frame(self) -> Frame:
        rng = self.rng
        spec = rng.choice(self._specs)
        assert spec.e2e_data_ids is not None
        kind = rng.randrange(6)
        step = rng.choice((1, 1, 1, 0, 2, 5, 15))
        frame = self.valid_e2e(spec.frame_id, spec.e2e_data_ids, spec.length, step)
        if kind == 0:
            return frame  # valid CRC, any values, a counter that counts on or not
        if kind == 1:
            data = bytearray(frame.data)
            bit = rng.randrange(8 * len(data))
            data[bit // 8] ^= 1 << (bit % 8)
            return Frame(spec.frame_id, bytes(data))
        if kind == 2:
            length = rng.choice([n for n in range(9) if n != spec.length])
            return Frame(spec.frame_id, (frame.data + rng.randbytes(8))[:length])
        if kind == 3:
            return Frame(spec.frame_id, rng.randbytes(spec.length))
        if kind == 4:
            # In range: the frame as the sender builds it, from random raw values in range.
            raw = default_codec().message(spec.name, scaling=False)
            values = {}
            for name in raw.signal_names:
                signal = spec.signals[name]
                values[name] = (self._counters[spec.frame_id] if name == spec.counter_signal
                                else rng.randint(signal.raw_minimum, signal.raw_maximum))
            return Frame(spec.frame_id, raw.pack(**values))
        return frame

    def frames(self, count: int, structured_share: float = 0.7) -> Iterator[Frame]:
        for _ in range(count):
            yield (self.structured_frame() if self.rng.random() < structured_share
                   else self.random_frame())


# -- judging -----------------------------------------------------------------------------------


#: The ECU's counter fields (its snapshot's, below ``core.state.supervisor.counters.``) that
#: count each kind the fuzzer expects: the quarter car's pedal errors are its pedal stream's
#: every error but timeouts.
_COUNTER_FIELDS = {
    "wheel_speed_crc": ("streams[0].crc",),
    "wheel_speed_length": ("streams[0].length",),
    "wheel_speed_implausible": ("streams[0].implausible",),
    "pedal_errors": tuple(f"streams[1].{kind}" for kind in ("crc", "counter", "length",
                                                             "implausible")),
}


def _chunks(frames: Sequence[Frame]) -> Iterator[Sequence[Frame]]:
    for start in range(0, len(frames), CHUNK_FRAMES):
        yield frames[start:start + CHUNK_FRAMES]


def _timed(call: Callable[[Frame], Any], frame: Frame, counts: FuzzCounts) -> Any:
    """``call(frame)``, its time kept if it is the slowest yet."""
    start = time.perf_counter()
    result = call(frame)
    counts.slowest_frame_us = max(counts.slowest_frame_us, (time.perf_counter() - start) * 1e6)
    return result


def fuzz_ecu_chunk(frames: Sequence[Frame], core: str, counts: FuzzCounts,
                   controller: str = "flc-vzlc",
                   make_app: Callable[[], Any] | None = None) -> None:
    """One chunk into a fresh ECU application, every check of the module docstring.

    ``make_app`` builds the application instead of ``core``'s (a test's broken one).
    """
    codec = default_codec()
    ws, pedal, cmd = (codec.message(n) for n in ("WheelSpeed", "DriverBrakeDemand",
                                                 "BrakeTorqueCmd"))
    torque_max = cmd.spec.signals["TorqueRequest"].maximum
    target = f"ecu-{core}"
    app = make_ecu_app(controller, 0.001, core) if make_app is None else make_app()
    expected = {"wheel_speed_crc": 0, "wheel_speed_length": 0, "wheel_speed_implausible": 0,
                "pedal_errors": 0}
    ignored = bad = 0
    demand_max = 0.0
    for frame in frames:
        try:
            replies = _timed(app.on_frame, frame, counts)
        except Exception as err:
            counts.crashes += 1
            counts.fail(f"{target} raised {type(err).__name__}: {err} on {frame}")
            return
        frame_id = frame.arbitration_id
        if frame_id == ws.frame_id:
            status = ws.decode(frame.data)[0]
            key = {RxStatus.CRC_ERROR: "wheel_speed_crc",
                   RxStatus.WRONG_LENGTH: "wheel_speed_length",
                   RxStatus.OUT_OF_RANGE: "wheel_speed_implausible"}.get(status)
            if key is not None:
                expected[key] += 1
                bad += 1
        elif frame_id == pedal.frame_id:
            status, _c, values = pedal.decode(frame.data)
            if status is not RxStatus.OK:
                expected["pedal_errors"] += 1
                bad += 1
            elif values is not None:
                demand_max = max(demand_max, float(values.PedalTorqueDemand))
        else:
            ignored += 1
            bad += 1
        commands = [r for r in replies if r.arbitration_id == cmd.frame_id]
        # A WheelSpeed frame too short to carry a counter names no tick: no command for it.
        owed = frame_id == ws.frame_id and e2e.counter_of(frame.data) is not None
        if len(commands) != owed:
            counts.fail(f"{target} answered {frame} with {len(commands)} commands")
        for command in commands:
            counts.commands += 1
            status, _c, values = cmd.decode(command.data)
            if status is not RxStatus.OK or values is None:
                counts.fail(f"{target} sent a command that fails its checks: {command}")
            elif values.TorqueRequest > min(demand_max, torque_max) + 1e-9:
                counts.fail(f"{target} commanded {values.TorqueRequest} N·m above the largest "
                            f"demand it was given ({demand_max} N·m) after {frame}")
    snapshot = app.snapshot()
    counted = 0
    for key, want in expected.items():
        got = min(255, sum(snapshot[f"core.state.supervisor.counters.{field}"]
                           for field in _COUNTER_FIELDS[key]))
        exact = key in ("wheel_speed_crc", "wheel_speed_length")
        if (got != want) if exact else (got < want):
            counts.fail(f"{target} counted {got} {key} for {want} such frames in a chunk")
        counted += min(got, want)
    if app.frames_ignored != ignored:
        counts.fail(f"{target} ignored {app.frames_ignored} frames, {ignored} were not its own")
    counts.add(target, len(frames), bad, counted + min(app.frames_ignored, ignored))


def fuzz_plant_chunk(frames: Sequence[Frame], counts: FuzzCounts,
                     frames_per_tick: int = 4) -> None:
    """One chunk into a fresh plant application, ticking as a run does (its own tick frames
    out, ``frames_per_tick`` fuzz frames in, the tick integrated with what it took)."""
    codec = default_codec()
    cmd = codec.message("BrakeTorqueCmd")
    torque_max = cmd.spec.signals["TorqueRequest"].maximum
    app = PlantApp(Scenario())
    fed = at_cmd = invalid = 0
    for index, frame in enumerate(frames):
        if index % frames_per_tick == 0:
            if app.finished is not None:
                break
            app.tick_frames()
        try:
            _timed(app.on_frame, frame, counts)
            if index % frames_per_tick == frames_per_tick - 1:
                for applied in app.command_for_tick():
                    if not 0.0 <= applied <= torque_max:
                        counts.fail(f"plant applied {applied} N·m, outside [0, {torque_max}]")
                app.advance()
        except Exception as err:
            counts.crashes += 1
            counts.fail(f"plant raised {type(err).__name__}: {err} on {frame}")
            return
        fed += 1
        if frame.arbitration_id == cmd.frame_id:
            at_cmd += 1
            invalid += cmd.decode(frame.data)[0] is not RxStatus.OK
    stats = app.stats
    if stats.received + stats.late + stats.invalid != at_cmd:
        counts.fail(f"plant counted {stats.received} + {stats.late} + {stats.invalid} commands "
                    f"for {at_cmd} BrakeTorqueCmd frames")
    if stats.invalid != invalid:
        counts.fail(f"plant counted {stats.invalid} invalid commands for {invalid} such frames")
    # Bad for the plant: commands that fail their checks, and every frame of another
    # identifier (which it ignores, as it should).
    others = fed - at_cmd
    counts.add("plant", fed, invalid + others, min(stats.invalid, invalid) + others)


def fuzz_frames(frames: Sequence[Frame], *, cores: Sequence[str] = ("python", "c"),
                plant: bool = True) -> FuzzCounts:
    """Every check of the module docstring on ``frames``, into each target."""
    counts = FuzzCounts()
    for chunk in _chunks(frames):
        for core in cores:
            fuzz_ecu_chunk(chunk, core, counts)
        if plant:
            fuzz_plant_chunk(chunk, counts)
    return counts


def fuzz_random(frames_per_target: int, seed: int = 0, *,
                cores: Sequence[str] = ("python", "c"), plant: bool = True) -> FuzzCounts:
    """``frames_per_target`` seeded random and structured frames into every target."""
    maker = FrameMaker(seed)
    return fuzz_frames(list(maker.frames(frames_per_target)), cores=cores, plant=plant)


def hypothesis_sequences(examples: int, *, cores: Sequence[str] = ("python", "c"),
                         plant: bool = True, max_frames: int = CHUNK_FRAMES) -> FuzzCounts:
    """Frame sequences from hypothesis strategies through the same checks.

    The strategies draw contract frames (valid E2E with any counter step and any values,
    bit flips, wrong lengths) and random ones; hypothesis runs ``examples`` sequences
    (derandomised, so a run is reproducible) and, if a check fails, shrinks the sequence
    to a minimal one, which the raised :class:`FuzzCheckError` names.
    """
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    total = FuzzCounts()
    codec = default_codec()
    specs = [codec.spec(name) for name in CONTRACT_TARGETS]

    @st.composite
    def contract_frame(draw: Any) -> Frame:
        spec = draw(st.sampled_from(specs))
        assert spec.e2e_data_ids is not None
        length = draw(st.one_of(st.just(spec.length), st.integers(0, 8)))
        payload = bytearray(draw(st.binary(min_size=length, max_size=length)))
        if len(payload) == spec.length and draw(st.booleans()):
            payload[1] = (payload[1] & 0xF0) | draw(st.integers(0, 15))
            e2e.protect(payload, e2e.data_id_list(spec.e2e_data_ids))
            if draw(st.booleans()):
                bit = draw(st.integers(0, 8 * len(payload) - 1))
                payload[bit // 8] ^= 1 << (bit % 8)
        return Frame(spec.frame_id, bytes(payload))

    any_frame = st.builds(Frame, st.integers(0, 0x7FF), st.binary(max_size=8))
    sequence = st.lists(st.one_of(contract_frame(), any_frame), min_size=1, max_size=max_frames)

    @settings(max_examples=examples, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(sequence)
    def property_holds(frames: list[Frame]) -> None:
        counts = fuzz_frames(frames, cores=cores, plant=plant)
        if counts.failures or counts.crashes:
            raise FuzzCheckError("; ".join(counts.failures))
        total.merge(counts)

    property_holds()
    return total
