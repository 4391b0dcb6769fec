"""Bus logs: written through python-can's own writers, read back into a run's trace.

Writing uses :class:`can.Logger`, which picks the format from the file name: ``.log`` is the
candump log format (``(1.000100) vcan0 100#…``, what ``candump -L`` writes and ``cantools
decode`` reads), ``.asc`` and ``.blf`` are Vector's. Reading uses :class:`can.LogReader`, so
any of them — or a log someone recorded with ``candump -L`` or ``python -m can.logger`` —
decodes the same way, through the project's codec (and so with the E2E checks).

A log holds the frames, not the trace, so :func:`decode_log` rebuilds the trace in the layout of
``abs_plant.trace.TRACE_DTYPE`` as far as the frames allow:

* one row per ``WheelSpeed`` frame (one per control tick): ``vehicle_speed_m_s``,
  ``wheel_speed_rad_s`` and ``wheel_speed_m_s = r·ω`` and their ``measured_*`` twins are the
  values on the wire (the measurements; equal to the truth to the DBC's 0.001 resolution when
  the scenario has no sensor noise), and ``slip`` is computed from them as the ECU sees it;
* ``torque_cmd_nm`` from the ``BrakeTorqueCmd`` that answers the tick (matched by its E2E
  counter), ``pedal_demand_nm`` from ``DriverBrakeDemand`` (10 ms), held between frames as the
  ECU holds it;
* ``distance_m``, ``friction``, ``applied_torque_nm``, ``surface_index`` from the plant-truth
  frames (10 ms), placed at the row of their ``SimTime`` and NaN elsewhere: the log does not
  carry them in between, and inventing values would hide that.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import Any

import can
import numpy as np
from numpy.typing import NDArray

from abs_bench.errors import BenchError
from abs_dbc import Frame, default_codec, names
from abs_plant.trace import TRACE_DTYPE

#: Suffixes :class:`can.Logger` and :class:`can.LogReader` handle that the bench offers.
LOG_SUFFIXES = (".log", ".asc", ".blf")
DEFAULT_LOG_NAME = "bus.log"
#: Channel name written into logs of in-process runs, where there is no real channel.
INPROCESS_CHANNEL = "vcan0"

#: Surface signal values (DBC value table of PlantTruthKinematics.Surface) to plant names.
SURFACE_BY_CODE = {1: "dry_asphalt", 2: "wet_asphalt", 3: "cobblestone", 4: "snow"}
#: RunState value table.
RUN_STATE_BY_CODE = {0: "running", 1: "stopped", 2: "end_time", 3: "aborted"}


def check_log_path(path: str | Path) -> Path:
    """Refuse a log name whose format python-can would not write or read as the bench expects."""
    result = Path(path)
    if result.suffix.lower() not in LOG_SUFFIXES:
        raise BenchError(
            f"Expected a bus log ending in {', '.join(LOG_SUFFIXES)}, but got {str(result)!r}."
        )
    return result


class FrameLogWriter(can.Listener):
    """Writes frames into a bus log with python-can's :class:`can.Logger` (use with ``with``).

    For in-process runs, which have no bus, each frame is stamped with the simulated time of the
    tick it belongs to; over a real bus, :meth:`on_message_received` takes the messages with the
    timestamps the kernel gave them.

    Parameters
    ----------
    path : path
        ``.log`` (candump), ``.asc`` or ``.blf``.
    channel : str
        Channel name written for frames that carry none.
    """

    def __init__(self, path: str | Path, channel: str = INPROCESS_CHANNEL) -> None:
        self.path = check_log_path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.channel = channel
        self.count = 0
        self._closed = False
        self._logger: can.io.generic.MessageWriter | Any = can.Logger(str(self.path))

    def write_frame(self, frame: Frame, timestamp_s: float) -> None:
        """Log one frame at ``timestamp_s`` [s]."""
        message = can.Message(
            timestamp=timestamp_s,
            arbitration_id=frame.arbitration_id,
            data=frame.data,
            is_extended_id=False,
            channel=self.channel,
        )
        self.on_message_received(message)

    def on_message_received(self, message: can.Message) -> None:
        """Log one message as received (a :class:`can.Listener`-style hook for a Notifier)."""
        if message.channel is None:
            message.channel = self.channel
        self._logger.on_message_received(message)
        self.count += 1

    def stop(self) -> None:
        """Flush and close the file (idempotent: a Notifier stops its listeners, too)."""
        if not self._closed:
            self._closed = True
            self._logger.stop()

    def close(self) -> None:
        self.stop()

    def __enter__(self) -> FrameLogWriter:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()


def read_log(path: str | Path) -> Iterator[tuple[float, Frame]]:
    """The frames of a bus log, in order, with their timestamps [s].

    Raises
    ------
    BenchError
        Missing or unreadable file, or a format python-can cannot parse.
    """
    log_path = check_log_path(path)
    if not log_path.is_file():
        raise BenchError(f"Expected a bus log file, but {str(log_path)!r} does not exist.")
    try:
        reader = can.LogReader(str(log_path))
        with reader:
            for message in reader:
                if message.is_error_frame or message.is_remote_frame:
                    continue
                yield float(message.timestamp), Frame.from_message(message)
    except (OSError, ValueError, can.CanError) as err:
        # python-can's parsers report a malformed line by what failed inside them; say what a
        # line should look like, so the user can find the bad one.
        shape = (
            " (expected candump -L lines such as '(1700000000.000100) vcan0 100#0011')"
            if log_path.suffix == ".log"
            else ""
        )
        raise BenchError(f"Cannot read the bus log {str(log_path)!r}{shape}: {err}") from err


@dataclass
class DecodeStats:
    """What the decoder saw besides the trace.

    Attributes
    ----------
    frames : int
        Frames read.
    by_message : dict of str -> int
        Frames per message name (``"<unknown>"`` for IDs not in the DBC).
    rejected : dict of str -> int
        Frames the codec refused, by reason (bad CRC, length, range, unknown ID).
    unmatched_commands : int
        Torque commands whose counter matched none of the recent wheel-speed ticks.
    run_state : str or None
        The plant's last RunState (``stopped``, ``end_time``, ``aborted``, ``running``).
    tick_s : float [s]
        The control tick the decoder used.
    """

    frames: int = 0
    by_message: dict[str, int] = field(default_factory=dict)
    rejected: dict[str, int] = field(default_factory=dict)
    unmatched_commands: int = 0
    run_state: str | None = None
    tick_s: float = 0.001


@dataclass(frozen=True)
class DecodedLog:
    """A bus log turned back into a trace (see the module docstring for what each column is)."""

    trace: NDArray[np.void]
    stats: DecodeStats
    surfaces: tuple[str, ...]


def _estimate_tick_s(pairs: list[tuple[int, float]], default: float) -> float:
    """Control tick from (wheel-speed frames seen, SimTime) pairs of the truth frames."""
    steps = [
        (t1 - t0) / (k1 - k0)
        for (k0, t0), (k1, t1) in itertools.pairwise(pairs)
        if k1 > k0
    ]
    if not steps:
        return default
    # SimTime has 1 ms resolution: round the median to whole microseconds.
    return round(float(np.median(steps)), 6) or default


def decode_log(
    frames: Iterable[tuple[float, Frame]],
    *,
    wheel_radius_m: float = 0.32,
    tick_s: float | None = None,
) -> DecodedLog:
    """Rebuild a run's trace from its frames (module docstring).

    Parameters
    ----------
    frames : iterable of (timestamp [s], Frame)
        As :func:`read_log` gives them.
    wheel_radius_m : float > 0 [m]
        r, to turn ω into the wheel's speed r·ω and to compute the slip (Table III: 0.32 m).
    tick_s : float > 0 [s], optional
        The control tick; estimated from the truth frames' SimTime when omitted.

    Raises
    ------
    BenchError
        If the log holds no wheel-speed frame at all (not a run of this bench).
    """
    codec = default_codec()
    stats = DecodeStats()
    ws: list[tuple[float, float, int]] = []  # (v, ω, counter) per tick
    commands: dict[int, float] = {}
    pedal_at: dict[int, float] = {}
    kinematics: list[tuple[int, dict[str, float | int]]] = []
    tyre: list[tuple[int, dict[str, float | int]]] = []
    for _timestamp, frame in frames:
        stats.frames += 1
        rx = codec.decode(frame.arbitration_id, frame.data)
        name = rx.name or "<unknown>"
        stats.by_message[name] = stats.by_message.get(name, 0) + 1
        if not rx.ok:
            stats.rejected[rx.status.value] = stats.rejected.get(rx.status.value, 0) + 1
            continue
        s = rx.signals
        if name == names.WheelSpeed.MESSAGE:
            ws.append((float(s[names.WheelSpeed.VEHICLE_SPEED]),
                       float(s[names.WheelSpeed.WHEEL_ANGULAR_SPEED]), int(rx.counter or 0)))
        elif name == names.BrakeTorqueCmd.MESSAGE:
            row = _match_command(ws, commands, rx.counter)
            if row is None:
                stats.unmatched_commands += 1
            else:
                commands[row] = float(s[names.BrakeTorqueCmd.TORQUE_REQUEST])
        elif name == names.DriverBrakeDemand.MESSAGE:
            pedal_at[max(0, len(ws) - 1)] = float(s[names.DriverBrakeDemand.PEDAL_TORQUE_DEMAND])
        elif name == names.PlantTruthKinematics.MESSAGE:
            kinematics.append((len(ws), dict(s)))
        elif name == names.PlantTruthTyre.MESSAGE:
            tyre.append((len(ws), dict(s)))
    if not ws:
        raise BenchError(
            f"Expected {names.WheelSpeed.MESSAGE} frames in the log, but found none among "
            f"{stats.frames} frames: not a log of an abs-bench run."
        )
    sim = names.PlantTruthKinematics
    dt = tick_s or _estimate_tick_s([(k, float(s[sim.SIM_TIME])) for k, s in kinematics], 0.001)
    stats.tick_s = dt
    # A truth frame goes to the row of its SimTime; a tyre frame to that of the kinematics
    # frame sent in the same tick (same count of wheel-speed frames seen).
    truth_row_by_seen: dict[int, int] = {}
    kin_rows: list[tuple[int, dict[str, float | int]]] = []
    for seen, s in kinematics:
        row = round(float(s[sim.SIM_TIME]) / dt)
        truth_row_by_seen[seen] = row
        kin_rows.append((row, s))
    tyre_rows = [(truth_row_by_seen.get(seen, max(0, seen - 1)), s) for seen, s in tyre]
    last_truth = max((r for r, _ in kin_rows + tyre_rows), default=-1)
    n_rows = max(len(ws), last_truth + 1)

    trace = np.zeros(n_rows, dtype=TRACE_DTYPE)
    for column in TRACE_DTYPE.names or ():
        if TRACE_DTYPE[column].kind == "f":
            trace[column] = np.nan
    trace["tick"] = np.arange(n_rows)
    trace["t_s"] = np.arange(n_rows) * dt
    trace["surface_index"] = -1
    v = np.array([w[0] for w in ws])
    omega = np.array([w[1] for w in ws])
    n = len(ws)
    for column, values in (("vehicle_speed_m_s", v), ("measured_vehicle_speed_m_s", v),
                           ("wheel_speed_rad_s", omega), ("measured_wheel_speed_rad_s", omega),
                           ("wheel_speed_m_s", wheel_radius_m * omega)):
        trace[column][:n] = values
    with np.errstate(divide="ignore", invalid="ignore"):
        slip = np.where(v > 0, (v - wheel_radius_m * omega) / v, 0.0)
    trace["slip"][:n] = np.clip(slip, 0.0, 1.0)
    for row, torque in commands.items():
        trace["torque_cmd_nm"][row] = torque
    pedal = math.nan
    for row in range(n_rows):
        pedal = pedal_at.get(row, pedal)
        trace["pedal_demand_nm"][row] = pedal
    surfaces: list[str] = []
    for row, s in kin_rows:
        if 0 <= row < n_rows:
            trace["distance_m"][row] = float(s[sim.DISTANCE])
            name = SURFACE_BY_CODE.get(int(s[sim.SURFACE]), "unknown")
            if not surfaces or surfaces[-1] != name:
                surfaces.append(name)
            trace["surface_index"][row] = len(surfaces) - 1
        stats.run_state = RUN_STATE_BY_CODE.get(int(s[sim.RUN_STATE]), "unknown")
    tyre_names = names.PlantTruthTyre
    for row, s in tyre_rows:
        if 0 <= row < n_rows:
            trace["friction"][row] = float(s[tyre_names.FRICTION])
            trace["applied_torque_nm"][row] = float(s[tyre_names.APPLIED_TORQUE])
    return DecodedLog(trace=trace, stats=stats, surfaces=tuple(surfaces))


def _match_command(
    ws: list[tuple[float, float, int]], commands: dict[int, float], counter: int | None
) -> int | None:
    """The row a torque command answers: the latest unanswered tick with its counter.

    In lockstep that is always the last tick; in real time a late reply may follow the next
    wheel-speed frame, so up to 7 ticks back are searched (the 4-bit counter repeats after 16).
    """
    if counter is None:
        return None
    for row in range(len(ws) - 1, max(-1, len(ws) - 8), -1):
        if ws[row][2] == counter and row not in commands:
            return row
    return None


def decoded_summary(decoded: DecodedLog, stop_speed_m_s: float = 1.11) -> dict[str, Any]:
    """The plant summary's keys, as far as a log gives them (NaN-aware; see the module docstring).

    Steady values average the last 20 % of the rows that carry the column, as
    :func:`abs_plant.summary.summarize` does over all rows.
    """
    trace = decoded.trace

    def last_finite(column: str) -> float | None:
        values = trace[column][np.isfinite(trace[column])]
        return float(values[-1]) if values.size else None

    def tail_mean(column: str) -> float | None:
        values = trace[column][np.isfinite(trace[column])]
        if not values.size:
            return None
        return float(np.mean(values[len(values) - max(1, math.ceil(0.2 * len(values))):]))

    speeds = trace["vehicle_speed_m_s"]
    stopped = np.flatnonzero(np.isfinite(speeds) & (speeds <= stop_speed_m_s))
    stop_time_s = float(trace["t_s"][stopped[0]]) if stopped.size else None
    if decoded.stats.run_state == "stopped":
        # The plant's last truth frame says when it saw v ≤ the stop speed; the wheel-speed
        # frames end one tick earlier (the final state is sent as truth only).
        stop_time_s = float(trace["t_s"][-1])
    return {
        "stopping_distance_m": last_finite("distance_m"),
        "stop_time_s": stop_time_s,
        "end_time_s": float(trace["t_s"][-1]),
        "end_reason": decoded.stats.run_state,
        "final_vehicle_speed_m_s": last_finite("vehicle_speed_m_s"),
        "final_wheel_speed_m_s": last_finite("wheel_speed_m_s"),
        "steady_torque_nm": tail_mean("applied_torque_nm"),
        "steady_slip": tail_mean("slip"),
        "ticks": int(trace["tick"][-1]),
        "frames": decoded.stats.frames,
        "rejected_frames": dict(decoded.stats.rejected),
        "unmatched_commands": decoded.stats.unmatched_commands,
    }
