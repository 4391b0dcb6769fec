"""Firmware regression check: play a recorded run's plant frames into a fresh ECU, compare replies.

The ECU only reacts to frames (no clock in the control path), so a recorded run's plant frames
— WheelSpeed, DriverBrakeDemand, the truth frames it ignores — played in their recorded order
into a fresh ECU must give back the very BrakeTorqueCmd frames of the recording, byte for byte,
unless the firmware changed. :func:`replay_inprocess` plays them into an
:class:`abs_ecu.app.EcuApp`; :func:`replay_over_bus` into a fresh ``abs-ecu`` process. Both are
the bench's one tick protocol (:mod:`abs_link.ticks`, lockstep) with the recording on the
plant's side (:class:`RecordingPlayback`). :func:`compare_commands` says where the
first difference is.

A damaged log (:mod:`abs_bench.logs.integrity`) must not pass for a regression: a lost
WheelSpeed or DriverBrakeDemand frame changes what a fresh ECU does from there on, whatever the
firmware. :func:`vouched_recording` therefore keeps the plant's frames up to the first damage in
the ECU's input, and the recorded commands of the ticks before it that the log holds intact;
:func:`compare_rows` compares exactly those, tick by tick.
"""

from __future__ import annotations

import sys
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import can

from abs_bench.errors import BenchError
from abs_bench.logs.buslog import DecodedLog
from abs_bench.logs.candump import LogRecord
from abs_bench.runs.buses import BusSpec
from abs_bench.runs.orchestrate import EcuSpec, console_script
from abs_bench.runs.supervise import ProcessFailedError, Supervisor
from abs_dbc import Frame, default_codec
from abs_dbc.bus import open_bus
from abs_dbc.rawcan import FrameIO
from abs_link.ticks import Lockstep, run_ticks
from abs_link.transports import BusTransport, DirectTransport, EcuLike

_REPLY_TIMEOUT_S = 2.0
_HELLO_TIMEOUT_S = 20.0


@dataclass(frozen=True)
class Recording:
    """A log split by sender: what the plant sent, and the ECU's torque commands.

    Attributes
    ----------
    plant_frames : list of Frame
        Every frame the DBC says the plant sends, in log order.
    commands : list of Frame
        The BrakeTorqueCmd frames, in log order (one per WheelSpeed frame of the run).
    """

    plant_frames: list[Frame]
    commands: list[Frame]


def split_recording(frames: Iterable[tuple[float, Frame]]) -> Recording:
    """Sort a log's frames into the plant's and the ECU's torque commands."""
    codec = default_codec()
    cmd_id = codec.frame_id("BrakeTorqueCmd")
    plant_ids = {codec.frame_id(name) for name in codec.message_names
                 if "PLANT" in codec.spec(name).senders}
    plant: list[Frame] = []
    commands: list[Frame] = []
    for _timestamp, frame in frames:
        if frame.arbitration_id in plant_ids:
            plant.append(frame)
        elif frame.arbitration_id == cmd_id:
            commands.append(frame)
    if not commands:
        raise BenchError("Expected BrakeTorqueCmd frames in the log, but found none: an open-loop "
                         "run has no ECU commands to compare.")
    return Recording(plant, commands)


@dataclass(frozen=True)
class VouchedRecording:
    """The part of a recorded run a replay can be judged on.

    Attributes
    ----------
    recording : Recording
        The plant's frames before the first damage in the ECU's input (all of them for an
        intact log), and every recorded command.
    recorded_by_row : dict of int -> Frame
        The recorded command of each tick that is compared: before ``limit_row``, present,
        answered once.
    limit_row : int or None
        Ticks from here on are not compared (None: the log vouches for all of them).
    unanswered_rows : int
        Ticks before ``limit_row`` with no recorded command to compare (lost from the log, a
        second sender's, or the run's last tick).
    """

    recording: Recording
    recorded_by_row: dict[int, Frame]
    limit_row: int | None
    unanswered_rows: int


def vouched_recording(records: Sequence[LogRecord], decoded: DecodedLog) -> VouchedRecording:
    """What of a log a replay compares (module docstring).

    Parameters
    ----------
    records : sequence of LogRecord
        The log, as :func:`abs_bench.logs.buslog.read_log_records` read it.
    decoded : DecodedLog
        :func:`abs_bench.logs.buslog.decode_log` of the same records (its audit and command rows).

    Raises
    ------
    BenchError
        The log holds no BrakeTorqueCmd frame (an open-loop run).
    """
    limit = decoded.stats.audit.replay_limit
    limit_position, limit_row = (None, None) if limit is None else limit
    fed = [(record.timestamp_s, record.frame) for record in records
           if record.frame is not None
           and (limit_position is None or record.position < limit_position)]
    everything = split_recording(
        (record.timestamp_s, record.frame) for record in records if record.frame is not None)
    plant = split_recording(fed).plant_frames if fed else []
    ws_rows = decoded.stats.wheel_speed_rows
    rows = ws_rows if limit_row is None else min(limit_row, ws_rows)
    recorded = {row: frame for row, frame in decoded.command_frames.items()
                if row < rows and row not in decoded.conflicting_rows}
    return VouchedRecording(Recording(plant, everything.commands), recorded, limit_row,
                            rows - len(recorded))


class RecordingPlayback:
    """A recording's plant frames as the plant's side of the tick protocol (``abs_link.ticks``).

    Tick k is the plant frames up to and including the k-th WheelSpeed frame, in recorded
    order (the truth frames of tick k−1 come first in it, as they did on the bus); the frames
    after the last WheelSpeed (the run's final truth) are the final frames. A tick is answered
    by the first BrakeTorqueCmd that comes back; every command that comes back is kept, in
    order, in :attr:`commands`.
    """

    def __init__(self, recording: Recording) -> None:
        codec = default_codec()
        ws_id = codec.frame_id("WheelSpeed")
        self._cmd_id = codec.frame_id("BrakeTorqueCmd")
        self._ticks: list[list[Frame]] = []
        pending: list[Frame] = []
        for frame in recording.plant_frames:
            pending.append(frame)
            if frame.arbitration_id == ws_id:
                self._ticks.append(pending)
                pending = []
        self._final = pending
        self._tick = 0
        self._answered = False
        #: Every BrakeTorqueCmd the ECU sent back, in order (one per WheelSpeed frame played).
        self.commands: list[Frame] = []

    @property
    def finished(self) -> str | None:
        return "played" if self._tick >= len(self._ticks) else None

    @property
    def tick(self) -> int:
        return self._tick

    def tick_frames(self) -> list[Frame]:
        return self._ticks[self._tick]

    def on_frame(self, frame: Frame) -> None:
        if frame.arbitration_id == self._cmd_id:
            self.commands.append(frame)
            self._answered = True

    def command_received(self) -> bool:
        return self._answered

    def advance(self) -> None:
        self._tick += 1
        self._answered = False

    def final_frames(self) -> list[Frame]:
        return self._final


def replay_inprocess(recording: Recording, ecu: EcuLike) -> list[Frame]:
    """The BrakeTorqueCmd frames a fresh in-process ECU sends for the recorded plant frames."""
    playback = RecordingPlayback(recording)
    transport = DirectTransport(ecu)
    run_ticks(playback, transport, Lockstep(reply_timeout_s=0.0,
                                            max_consecutive_misses=sys.maxsize))
    # Replies still waiting after the last tick (none, for the bench's ECU) count too.
    while (frame := transport.receive(0.0)) is not None:
        playback.on_frame(frame)
    return playback.commands


def replay_over_bus(
    recording: Recording, spec: EcuSpec, bus: BusSpec, tick_s: float, work_dir: Path
) -> list[Frame]:
    """The same through a fresh ``abs-ecu`` process on ``bus``: the tick protocol, lockstep.

    Raises
    ------
    ProcessFailedError
        The ECU process failed, or did not answer a WheelSpeed frame within 2 s.
    """
    codec = default_codec()
    ecu_ids = codec.frame_ids(codec.sent_by("ECU"))
    program, *rest = spec.node_command
    if "/" not in program:
        program = console_script(program)
    playback = RecordingPlayback(recording)
    with open_bus(bus.interface, bus.channel) as can_bus, Supervisor(work_dir) as supervisor:
        # Replay is lockstep: a long watchdog, so pauses between frames are no timeouts.
        supervisor.start("abs-ecu", [program, *rest, "--tick-ms", repr(tick_s * 1000.0),
                                     "--watchdog-ms", "10000", *bus.node_arguments()])

        def lost(what: str, err: can.CanError) -> ProcessFailedError:
            return ProcessFailedError(f"the bus went down while {what} (tick "
                                      f"{playback.tick}): {err}")

        transport = BusTransport(FrameIO(can_bus), lost)

        def ecu_seen() -> bool:
            frame = transport.receive(0.05)
            return frame is not None and frame.arbitration_id in ecu_ids

        supervisor.wait_until(ecu_seen, _HELLO_TIMEOUT_S, "abs-ecu's first frame",
                              poll_s=0.0, watch=["abs-ecu"])
        while transport.receive(0.05) is not None:
            pass  # drop the start-up chatter

        def gone(_ticks: int, timeout_s: float) -> ProcessFailedError:
            supervisor.check_alive("abs-ecu")
            return ProcessFailedError(f"abs-ecu did not answer WheelSpeed frame "
                                      f"{playback.tick} within {timeout_s:g} s")

        run_ticks(playback, transport, Lockstep(reply_timeout_s=_REPLY_TIMEOUT_S,
                                                max_consecutive_misses=1, gone=gone))
    return playback.commands


def statuses_with_commands(frames: Iterable[Frame | tuple[float, Frame]]) -> list[Frame]:
    """The AbsStatus frames sent with a command (the ECU's reply to a WheelSpeed tick).

    Start-up (hello) and watchdog status frames have no command before them, and a recording
    over a bus has them where a replay does not; the status of a tick follows its command.
    """
    codec = default_codec()
    cmd_id = codec.frame_id("BrakeTorqueCmd")
    status_id = codec.frame_id("AbsStatus")
    ecu_ids = {codec.frame_id(name) for name in codec.message_names
               if "ECU" in codec.spec(name).senders}
    out: list[Frame] = []
    previous_ecu: int | None = None
    for item in frames:
        frame = item if isinstance(item, Frame) else item[1]
        if frame.arbitration_id not in ecu_ids:
            continue
        if frame.arbitration_id == status_id and previous_ecu == cmd_id:
            out.append(frame)
        previous_ecu = frame.arbitration_id
    return out


@dataclass(frozen=True)
class Difference:
    """Where a replay first departs from the recording.

    Attributes
    ----------
    index : int
        Index of the command (= the control tick it answers).
    time_s : float [s]
        index × control tick.
    recorded, replayed : Frame or None
        None where one side has no command at that index.
    count : int
        Commands that differ in all (including a length difference).
    """

    index: int
    time_s: float
    recorded: Frame | None
    replayed: Frame | None
    count: int

    def describe(self) -> str:
        codec = default_codec()

        def show(frame: Frame | None) -> str:
            if frame is None:
                return "no command"
            rx = codec.decode(frame.arbitration_id, frame.data)
            torque = rx.signals.get("TorqueRequest")
            active = rx.signals.get("AbsActive")
            shown = f"{torque:.1f}" if isinstance(torque, float) else str(torque)
            return (f"{shown} N·m, AbsActive {active}, counter {rx.counter}, "
                    f"bytes {frame.data.hex().upper()}")

        return (f"first difference at command {self.index} (tick {self.index}, "
                f"t = {self.time_s:.3f} s): recorded {show(self.recorded)}; replayed "
                f"{show(self.replayed)}; {self.count} commands differ")


def _first_difference(
    pairs: Iterable[tuple[int, Frame | None, Frame | None]], tick_s: float
) -> Difference | None:
    """The first (index, recorded, replayed) whose two commands differ, with the count."""
    first: tuple[int, Frame | None, Frame | None] | None = None
    count = 0
    for index, a, b in pairs:
        if a != b:
            count += 1
            if first is None:
                first = (index, a, b)
    if first is None:
        return None
    index, a, b = first
    return Difference(index=index, time_s=index * tick_s, recorded=a, replayed=b, count=count)


def compare_commands(
    recorded: Sequence[Frame], replayed: Sequence[Frame], tick_s: float
) -> Difference | None:
    """The first difference between two command sequences, or None if they are identical."""

    def at(frames: Sequence[Frame], index: int) -> Frame | None:
        return frames[index] if index < len(frames) else None

    return _first_difference(
        ((i, at(recorded, i), at(replayed, i))
         for i in range(max(len(recorded), len(replayed)))), tick_s)


def compare_rows(
    recorded_by_row: dict[int, Frame], replayed: Sequence[Frame], tick_s: float
) -> Difference | None:
    """The first tick whose recorded command differs from the replayed one (or is unanswered).

    Only the ticks in ``recorded_by_row`` are compared (:func:`vouched_recording`); ``replayed``
    holds one command per WheelSpeed frame played, so its index is the tick's row.
    """
    return _first_difference(
        ((row, recorded_by_row[row], replayed[row] if row < len(replayed) else None)
         for row in sorted(recorded_by_row)), tick_s)
