"""What the ECU said about itself during a run: its faults, when, and the state it ended in.

The plant's summary knows the physics; whether the firmware went into FAULT (and so handed the
driver's torque straight through, wheel lock included) only the ECU's ``AbsStatus`` frames tell.
:class:`EcuStatusWatch` reads them from the run's frames, in bus order, the same way for an
in-process run (fed as the frames are exchanged) and a bus run (fed from its ``bus.log``), so
both give the same summary keys.

Time base: an AbsStatus frame goes out in reply to the WheelSpeed frame of tick k, so it is
dated k · control tick — the simulated time, not the wall clock, which is what makes the two
paths agree. Watching stops at the plant's final truth frame (``RunState`` no longer
RUNNING): after that the plant is gone and an ECU's watchdog rightly faults on the silence, which
is not part of the run. Fault and state names come from the DBC's value tables, and so do the
signals, for any vehicle: its first status message's signal whose table has a ``FAULT`` state,
the one whose table starts with ``NONE`` (the fault code), and the truth signal whose table has
``RUNNING`` (the plant's run state).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_dbc import Codec, Frame, RxStatus, default_codec
from abs_dbc.codec import SignalSpec
from abs_dbc.errors import DatabaseError
from abs_dbc.vehicles import DEFAULT_VEHICLE, VehicleDescription
from abs_dbc.vehicles import vehicle as vehicle_description

#: At most this many fault entries go into a summary (a flapping input could make thousands).
MAX_EVENTS = 20


def signal_with_value(codec: Codec, messages: Iterable[str], value: str,
                      code: int | None = None) -> tuple[str, str]:
    """(message, signal) of the first signal among ``messages`` whose value table names
    ``value`` (at ``code``, if given).

    Raises
    ------
    DatabaseError
        None does.
    """
    for message in messages:
        for signal in codec.spec(message).signals:
            table = codec.value_table(message, signal)
            if value in table.values() and (code is None or table.get(code) == value):
                return message, signal
    raise DatabaseError(f"Expected a signal with the value {value!r} in a value table of "
                        f"{', '.join(messages)}, but found none.")


class EcuStatusWatch:
    """Follows AbsStatus through a run (module docstring).

    Parameters
    ----------
    tick_s : float > 0 [s]
        The control tick, to date a status frame by the wheel-speed frames before it.
    vehicle : VehicleDescription, optional
        The vehicle whose frames to follow (its wire map); the default vehicle's by default.
    codec : Codec, optional
    """

    def __init__(self, tick_s: float, vehicle: VehicleDescription | None = None,
                 codec: Codec | None = None) -> None:
        c = codec or default_codec()
        wire = (vehicle or vehicle_description(DEFAULT_VEHICLE)).wire
        statuses = wire.messages("status")
        status, state = signal_with_value(c, statuses[:1], "FAULT")
        _status, fault = signal_with_value(c, statuses[:1], "NONE", 0)
        truth, run_state = signal_with_value(c, wire.messages("truth"), "RUNNING")
        ws = wire.tick_message()
        self._tick_s = tick_s
        self._names = (run_state, state, fault)
        self._status = c.message(status, scaling=False)
        self._kinematics = c.message(truth, scaling=False)
        # A tick is a wheel-speed frame, plain or (with SecOC) secured.
        self._ws_ids = c.frame_ids((ws, *([wire.tick_message(secured=True)] if wire.secured
                                          else [])))
        self._status_id = self._status.frame_id
        self._kinematics_id = self._kinematics.frame_id
        self._running = c.value_of(truth, run_state, "RUNNING")
        self._states = c.value_table(status, state)
        self._faults = c.value_table(status, fault)
        self._fault_state = next(k for k, v in self._states.items() if v == "FAULT")
        self._ticks_seen = 0
        self._ended = False
        self._last: tuple[int, int] | None = None
        self.events: list[dict[str, Any]] = []
        self.fault_entries = 0
        self.status_frames = 0

    def feed(self, frame: Frame) -> None:
        """One frame of the run, in the order the bus carried it."""
        if self._ended:
            return
        frame_id, data = frame
        if frame_id in self._ws_ids:
            self._ticks_seen += 1
        else:
            self._feed_other(frame_id, data)

    def _feed_other(self, frame_id: int, data: bytes) -> bool:
        """A frame other than a tick's wheel speed (:meth:`feed`); whether watching ended."""
        if frame_id == self._kinematics_id:
            _status, _counter, values = self._kinematics.decode(data)
            if values is not None and getattr(values, self._names[0]) != self._running:
                self._ended = True
        elif frame_id == self._status_id:
            status, _counter, values = self._status.decode(data)
            if values is None or status is not RxStatus.OK:
                return False
            self.status_frames += 1
            state, fault = getattr(values, self._names[1]), getattr(values, self._names[2])
            entering = state == self._fault_state and (
                self._last is None or self._last[0] != self._fault_state
                or self._last[1] != fault)
            if entering:
                self._enter_fault(self._ticks_seen, fault)
            self._last = (state, fault)
        return self._ended

    def _enter_fault(self, ticks_seen: int, fault: int) -> None:
        """A status frame entered ``fault`` with ``ticks_seen`` ticks of the run seen: count
        it, and keep it as an event while there is room (:data:`MAX_EVENTS`)."""
        self.fault_entries += 1
        if len(self.events) < MAX_EVENTS:
            self.events.append({
                "t_s": round(max(0, ticks_seen - 1) * self._tick_s, 9),
                "fault": self._faults.get(fault, str(fault)),
            })

    def feed_block(self, ids: NDArray[Any], data: NDArray[np.uint8],
                   lengths: NDArray[Any]) -> None:
        """Frames of the run as arrays, in bus order, as :meth:`feed` one after the other would
        take them: ``ids`` their arbitration ids, ``data`` their bytes a row each (padded),
        ``lengths`` their data lengths. The wheel-speed frames before each frame are counted at
        once, the status frames read as arrays (:meth:`_feed_statuses`); only the truth frames
        that may end the run are decoded one by one."""
        if self._ended or not len(ids):
            return
        is_tick = np.isin(ids, list(self._ws_ids))
        ticks_before = np.cumsum(is_tick)  # at a frame that is not a tick: the ticks before it
        seen = self._ticks_seen
        # The run ends at the first truth frame that decodes (its length is right) to a run
        # state other than RUNNING: only those whose run-state bits say so are decoded.
        end = len(ids)
        kinematics = (ids == self._kinematics_id) & (lengths == self._kinematics.spec.length)
        if kinematics.any():
            kinematics[kinematics] = self._may_end(data[kinematics])
            for index in np.flatnonzero(kinematics).tolist():
                if self._feed_other(self._kinematics_id,
                                    data[index, :int(lengths[index])].tobytes()):
                    end = index
                    break
        statuses = np.flatnonzero(ids[:end] == self._status_id)
        if len(statuses):
            self._feed_statuses(data[statuses], lengths[statuses],
                                seen + ticks_before[statuses])
        if end < len(ids):
            self._ended = True
            self._ticks_seen = seen + int(ticks_before[end])
        else:
            self._ticks_seen = seen + int(ticks_before[-1])

    def _feed_statuses(self, data: NDArray[np.uint8], lengths: NDArray[Any],
                       ticks_seen: NDArray[Any]) -> None:
        """Status frames (rows of their bytes), each with the ticks seen at it, as
        :meth:`_feed_other` takes them one by one: a frame that does not decode OK (its length,
        a field out of its range) is skipped; a fault is entered where a frame says FAULT and
        the frame before it (the last one OK) said another state or another fault."""
        spec = self._status.spec
        if spec.length > 8 or spec.e2e_data_ids is not None:  # the codec decodes every one
            for row, length, ticks in zip(data, lengths.tolist(), ticks_seen.tolist(),
                                          strict=True):
                self._ticks_seen = int(ticks)
                self._feed_other(self._status_id, row[:length].tobytes())
            return
        word = _words(data, spec.length)
        ok = lengths == spec.length
        for signal in spec.signals.values():
            if not signal.covers_its_field:
                raw = _field(word, signal)
                ok &= (raw >= signal.raw_minimum) & (raw <= signal.raw_maximum)
        if not ok.any():
            return
        states = _field(word[ok], spec.signals[self._names[1]])
        faults = _field(word[ok], spec.signals[self._names[2]])
        ticks = ticks_seen[ok]
        # Each frame's predecessor: the last OK frame before it (the watch's _last for the
        # first one; none at the start of the run).
        before_state = np.concatenate(([-1 if self._last is None else self._last[0]],
                                       states[:-1]))
        before_fault = np.concatenate(([-1 if self._last is None else self._last[1]],
                                       faults[:-1]))
        entering = (states == self._fault_state) & (
            (before_state != self._fault_state) | (before_fault != faults))
        for index in np.flatnonzero(entering).tolist():
            self._enter_fault(int(ticks[index]), int(faults[index]))
        self.status_frames += len(states)
        self._last = (int(states[-1]), int(faults[-1]))

    def _may_end(self, data: NDArray[np.uint8]) -> NDArray[np.bool_]:
        """Which truth frames (rows of their bytes, of the right length) may end the watch:
        those whose run-state field, read as the codec reads it, is not RUNNING."""
        length = self._kinematics.spec.length
        if length > 8:  # beyond one 64-bit word: the codec decodes every one
            return np.ones(len(data), dtype=np.bool_)
        raw = _field(_words(data, length), self._kinematics.spec.signals[self._names[0]])
        ends: NDArray[np.bool_] = raw != self._running
        return ends

    def feed_all(self, frames: Iterable[Frame]) -> EcuStatusWatch:
        for frame in frames:
            self.feed(frame)
        return self

    def summary(self) -> dict[str, Any]:
        """The summary keys: ``ecu_first_fault`` (or None), ``ecu_faults``, ``ecu_final_state``."""
        final = None if self._last is None else self._states.get(self._last[0])
        return {
            "ecu_first_fault": self.events[0] if self.events else None,
            "ecu_faults": list(self.events),
            "ecu_fault_entries": self.fault_entries,
            "ecu_final_state": final,
        }


def _words(data: NDArray[np.uint8], length: int) -> NDArray[np.uint64]:
    """Each row's first ``length`` ≤ 8 bytes as one little-endian integer, as the codec reads
    a payload."""
    word = np.zeros(len(data), dtype=np.uint64)
    for byte in range(length):
        word |= data[:, byte].astype(np.uint64) << np.uint64(8 * byte)
    return word


def _field(word: NDArray[np.uint64], signal: SignalSpec) -> NDArray[np.int64]:
    """A signal's raw values from payload words: its bits, sign extended as the codec does."""
    raw = ((word >> np.uint64(signal.start_bit)) & np.uint64(signal.mask)).astype(np.int64)
    if signal.sign_bit:
        raw = np.where(raw & signal.sign_bit, raw - (signal.sign_bit << 1), raw)
    return raw


def fault_cell(summary: Mapping[str, Any]) -> str:
    """The run table's cell: ``none``, or the first fault and when (``+k`` more entries)."""
    first = summary.get("ecu_first_fault")
    if not first:
        return "none"
    more = int(summary.get("ecu_fault_entries") or 1) - 1
    return f"{first['fault']}@{first['t_s']:.3f}s" + (f" +{more}" if more > 0 else "")
