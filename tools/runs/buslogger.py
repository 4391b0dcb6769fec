"""The bench's bus logger for runs over a real bus: every frame into ``bus.log``, cheaply.

A bus run's logger is a third receiver of every frame, and inside the UML sandbox it shares the
one vCPU with both nodes, so what it costs per frame is added to every lockstep tick. python-can's
:class:`can.Notifier` wakes up for each frame (a context switch, ``time()`` + ``select()`` +
``recvmsg()``, a :class:`can.Message`, and the writer). :class:`BusLogger` instead, on a
SocketCAN bus (see :func:`abs_dbc.rawcan.socketcan_socket`), lets frames queue in the socket's
large receive buffer and drains it in batches from a thread, every ``batch_s``: one non-blocking
``recvmsg()`` per frame, no wake-up per frame, and the raw frames are only kept: they are
formatted and written every ``_FLUSH_FRAMES`` frames and at the end. Time stamps are the
kernel's receive stamps (``SO_TIMESTAMPNS``), exactly what python-can would have logged, so
batching does not move them. Frames the kernel had to drop because the buffer overflowed are
counted (``SO_RXQ_OVFL``) and reported in :attr:`BusLogger.dropped`, never hidden.

A ``.log`` file is written in the candump log format line by line, the same text python-can's
``CanutilsLogWriter`` writes (``(1700000000.000100) vcan0 100#0011… T``); ``.asc`` and ``.blf``
go through python-can's :class:`can.Logger` as messages. Either way the log is written under a
temporary name beside its own and renamed into place when the logger stops
(:class:`abs_plant.output_paths.PendingFile`); a log whose writing failed is removed and the
failure named when the logger stops. On any other interface (or with
``ABS_CAN_FAST_PATH=0``, or ``batched=False``) the logger is python-can's own Notifier with
:class:`~abs_bench.logs.buslog.FrameLogWriter`, unchanged.
"""

from __future__ import annotations

import socket
import struct
import threading
import time
from pathlib import Path
from types import TracebackType
from typing import TextIO, cast

import can

from abs_bench.logs.buslog import FrameLogWriter
from abs_dbc.rawcan import (
    CAN_EFF_FLAG,
    CAN_ERR_FLAG,
    CAN_FRAME_HEADER,
    CAN_RTR_FLAG,
    CANFD_MTU,
    TIMESPEC,
    socketcan_socket,
)
from abs_plant.errors import OutputPathError
from abs_plant.output_paths import PendingFile

_U32 = struct.Struct("@I")
# python-can writes error frames with CAN_ERR_FLAG | CAN_ERR_BUSERROR as their identifier.
_ERROR_FRAME_ID = 0x20000080
_SO_RXQ_OVFL = 40  # <asm-generic/socket.h>; the socket module lacks the name
_ANCILLARY_SIZE = socket.CMSG_SPACE(TIMESPEC.size) + socket.CMSG_SPACE(_U32.size)
_SCM_TIMESTAMPNS = 35  # SO_TIMESTAMPNS
# struct canfd_frame flags that candump's log format keeps (<linux/can.h>).
_CANFD_BRS = 0x01
_CANFD_ESI = 0x02

#: How often the batched logger drains the socket [s].
DEFAULT_BATCH_S = 0.01
#: Frames kept unformatted before they are written (formatting is the logger's main cost, so
#: a run of up to about this many frames formats its log once, after the run).
_FLUSH_FRAMES = 200_000


class BusLogger:
    """Log every frame on ``bus`` to ``path`` while a run goes on (use with ``with``).

    Attributes
    ----------
    ticks : int
        WheelSpeed frames seen (one per control tick), for progress bars.
    last_frame_s : float
        :func:`time.monotonic` when the logger last found frames.
    count : int
        Frames written (after :meth:`stop`).
    dropped : int
        Frames the kernel dropped from the logger's receive buffer (batched path only).
    failure : str or None
        The first error the bus reported to the logger (e.g. "Network is down" when the link
        went down under the run); the logger keeps what it had and goes on reading.
    batched : bool
        Whether the batched socket path is in use.
    """

    def __init__(
        self, bus: can.BusABC, path: Path, *, channel: str, wheel_speed_id: int,
        batch_s: float | None = None, batched: bool = True,
    ) -> None:
        self.ticks = 0
        self.last_frame_s = time.monotonic()
        self.count = 0
        self.dropped = 0
        self.failure: str | None = None
        self._ws_id = wheel_speed_id
        self._channel = channel
        self._batch_s = DEFAULT_BATCH_S if batch_s is None else batch_s
        self._sock = socketcan_socket(bus) if batched else None
        self._stopping = threading.Event()
        self._notifier: can.Notifier | None = None
        self._writer: FrameLogWriter | None = None
        self._text: TextIO | None = None
        self._text_file: PendingFile | None = None
        self._write_error: OSError | None = None
        self._text_count = 0
        self._pending: list[tuple[bytes, list[tuple[int, int, bytes]], int]] = []
        self._ws_prefix = struct.pack("=I", wheel_speed_id)
        self.batched = self._sock is not None
        if self._sock is None:
            self._writer = FrameLogWriter(path, channel=channel)
            self._notifier = can.Notifier(bus, [self._writer, _Counter(self)], timeout=0.05)
            self._thread: threading.Thread | None = None
            return
        self._sock.setsockopt(socket.SOL_SOCKET, _SO_RXQ_OVFL, 1)
        if path.suffix.lower() == ".log":
            self._text_file = PendingFile(path, "the bus log")
            self._text = cast(TextIO, self._text_file.open("w", encoding="ascii",
                                                          buffering=1 << 16))
        else:
            self._writer = FrameLogWriter(path, channel=channel)
        self._thread = threading.Thread(target=self._drain_loop, name="bus-logger", daemon=True)
        self._thread.start()

    # -- the batched path ------------------------------------------------------------------

    def _drain_loop(self) -> None:
        while not self._stopping.wait(self._batch_s):
            self._drain()
        self._drain()
        self._flush()

    def _drain(self) -> None:
        """Take every queued frame off the socket; only keep it (formatting comes later)."""
        sock = self._sock
        assert sock is not None
        pending = self._pending
        recvmsg = sock.recvmsg
        before = len(pending)
        while True:
            try:
                raw, ancillary, msg_flags, _addr = recvmsg(
                    CANFD_MTU, _ANCILLARY_SIZE, socket.MSG_DONTWAIT
                )
            except (BlockingIOError, InterruptedError):
                break
            except OSError as error:
                # The link went down (ENETDOWN): keep what was logged, say so, read on.
                if self.failure is None:
                    self.failure = f"the bus reported: {error.strerror or error}"
                break
            pending.append((raw, ancillary, msg_flags))
        if len(pending) > before:
            self.last_frame_s = time.monotonic()
            ws_frame = self._ws_prefix
            self.ticks += sum(1 for raw, _a, _f in pending[before:] if raw[:4] == ws_frame)
        if len(pending) >= _FLUSH_FRAMES:
            self._flush()

    def _flush(self) -> None:
        """Format and write the kept frames."""
        lines: list[str] = []
        channel = self._channel
        for raw, ancillary, msg_flags in self._pending:
            stamp = 0.0
            for level, kind, data in ancillary:
                if level == socket.SOL_SOCKET and kind == _SCM_TIMESTAMPNS:
                    seconds, nanoseconds = TIMESPEC.unpack_from(data)
                    stamp = seconds + nanoseconds * 1e-9
                elif level == socket.SOL_SOCKET and kind == _SO_RXQ_OVFL:
                    self.dropped = _U32.unpack_from(data)[0]
            can_id, size, fd_flags, _dlc = CAN_FRAME_HEADER.unpack_from(raw)
            if self._text is not None:
                lines.append(_candump_line(stamp, channel, can_id, raw[8:8 + size],
                                           not msg_flags & socket.MSG_DONTROUTE,
                                           fd_flags=fd_flags if len(raw) == CANFD_MTU else None))
            else:
                self._log_message(stamp, can_id, raw[8:8 + size], len(raw) == CANFD_MTU,
                                  not msg_flags & socket.MSG_DONTROUTE)
        self._pending.clear()
        if lines and self._write_error is None:
            assert self._text is not None
            try:
                self._text.write("".join(lines))
            except OSError as err:  # a full disk: said when the logger stops
                self._write_error = err
                return
            self._text_count += len(lines)

    def _log_message(
        self, stamp: float, can_id: int, data: bytes, is_fd: bool, is_rx: bool
    ) -> None:
        assert self._writer is not None
        self._writer.on_message_received(can.Message(
            timestamp=stamp, channel=self._channel, arbitration_id=can_id & 0x1FFFFFFF,
            is_extended_id=bool(can_id & CAN_EFF_FLAG),
            is_remote_frame=bool(can_id & CAN_RTR_FLAG),
            is_error_frame=bool(can_id & CAN_ERR_FLAG), is_fd=is_fd, is_rx=is_rx, data=data,
        ))

    # -- both paths -------------------------------------------------------------------------

    def stop(self) -> None:
        """Stop logging (draining what is queued) and close the file; idempotent."""
        if self._notifier is not None:
            self._notifier.stop()
            self._notifier = None
        if self._thread is not None:
            self._stopping.set()
            self._thread.join()
            self._thread = None
        if self._text is not None:
            assert self._text_file is not None
            text, self._text = self._text, None
            try:
                text.close()
            except OSError as err:
                self._write_error = self._write_error or err
            self.count = self._text_count
            if self._write_error is not None:
                self._text_file.discard()
                raise OutputPathError(f"Cannot write {str(self._text_file.path)!r}: "
                                      f"{self._write_error.strerror or self._write_error}")
            self._text_file.commit()
        if self._writer is not None:
            writer, self._writer = self._writer, None
            writer.close()
            self.count = writer.count

    def __enter__(self) -> BusLogger:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop()


def _candump_line(stamp: float, channel: str, can_id: int, data: bytes, is_rx: bool,
                  fd_flags: int | None = None) -> str:
    """One frame as python-can's CanutilsLogWriter writes it.

    Like python-can, a frame the kernel marks as sent from this host (``MSG_DONTROUTE``, which
    every vcan frame is) ends in `` T``, another in `` R``. A CAN FD frame (``fd_flags``: its
    ``struct canfd_frame`` flags) is ``ID##<BRS|ESI nibble><data>``.
    """
    eol = " R\n" if is_rx else " T\n"
    if can_id & CAN_ERR_FLAG:
        return f"({stamp:f}) {channel} {_ERROR_FRAME_ID:08X}#{data.hex().upper()}\n"
    ident = f"{can_id & 0x1FFFFFFF:08X}" if can_id & CAN_EFF_FLAG else f"{can_id & 0x7FF:03X}"
    if can_id & CAN_RTR_FLAG:
        return f"({stamp:f}) {channel} {ident}#R{eol}"
    if fd_flags is not None:
        nibble = fd_flags & (_CANFD_BRS | _CANFD_ESI)
        return f"({stamp:f}) {channel} {ident}##{nibble:X}{data.hex().upper()}{eol}"
    return f"({stamp:f}) {channel} {ident}#{data.hex().upper()}{eol}"


class _Counter(can.Listener):
    """The Notifier path's tick counter and last-frame clock, feeding :class:`BusLogger`."""

    def __init__(self, owner: BusLogger) -> None:
        self._owner = owner

    def on_message_received(self, msg: can.Message) -> None:
        owner = self._owner
        owner.last_frame_s = time.monotonic()
        if msg.arbitration_id == owner._ws_id and not msg.is_extended_id:
            owner.ticks += 1
