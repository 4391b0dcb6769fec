"""Frames in and out of a python-can bus, with a direct socket path when the bus is SocketCAN.

The nodes open their bus through python-can's conventions (:func:`abs_dbc.bus.open_bus`) and
then move :class:`~abs_dbc.frame.Frame` values through a :class:`FrameIO` around it. For any
interface, :class:`FrameIO` calls ``bus.recv`` / ``bus.send`` with :class:`can.Message` objects.
When the bus is a :class:`can.interfaces.socketcan.SocketcanBus` bound to one channel (and has
no software filters), it reads and writes ``bus.socket`` itself instead, because inside the UML
sandbox every system call costs 6.5–8 µs and python-can spends three per frame each way:

* python-can's ``recv(timeout)`` is ``time()`` + ``select()`` + ``recvmsg()`` (+ a
  ``can.Message``); here, for a long timeout, it is one blocking ``recvmsg()`` whose timeout is
  the socket's ``SO_RCVTIMEO``, set only when the timeout asked for changes. The kernel rounds
  ``SO_RCVTIMEO`` up to whole scheduler ticks (measured in the UML sandbox: a 0.5 ms timeout
  blocks 20 ms), so a timeout below :data:`COARSE_TIMEOUT_S` — the real-time plant's wait for
  the tick boundary, the ECU's 20 ms watchdog — is a ``select()`` (high-resolution timer,
  microsecond timeout) followed by a non-blocking ``recvmsg()``: one system call more, and the
  deadline kept. The receive time stamp the kernel puts on every frame (``SO_TIMESTAMPNS``,
  which python-can enables) comes back with it, so a caller needs no clock read per frame.
* python-can's ``send()`` is ``time()`` + ``select()`` + ``send()``; here it is one
  non-blocking ``send()`` of the same ``struct can_frame`` bytes python-can builds. A full
  transmit queue raises :class:`can.CanOperationError` ("Transmit buffer full"), as python-can's
  ``send()`` without timeout does.

Both paths hand the application the same ``Frame(arbitration_id, data)``, which is what keeps a
lockstep run over the bus bit-identical to the in-process run. Set ``ABS_CAN_FAST_PATH=0`` in the
environment to force the python-can path on SocketCAN too (tests run both).
"""

from __future__ import annotations

import errno
import os
import select
import socket
import struct
import sys
import time

import can

from abs_dbc.frame import CLASSIC_MAX_BYTES, Frame

#: Environment switch: ``0`` forces the python-can path on every interface.
FAST_PATH_ENV = "ABS_CAN_FAST_PATH"

#: errno values with which a CAN socket says its link is gone: ENETDOWN (interface down), ENXIO
#: and ENODEV (interface removed), ENETUNREACH. They come back as the ``error_code`` of the
#: :class:`can.CanOperationError` that :class:`FrameIO` (and python-can) raise.
LINK_DOWN_ERRNOS = frozenset({errno.ENETDOWN, errno.ENXIO, errno.ENODEV, errno.ENETUNREACH})

#: While a link is down, how long a node waits between attempts to receive again [s].
LINK_RETRY_S = 0.05

# struct can_frame / canfd_frame header (<linux/can.h>), the layout python-can packs; shared
# with the bench's raw-socket logger (abs_bench.runs.buslogger).
CAN_FRAME_HEADER = struct.Struct("=IBB1xB")
_CAN_MTU = 16
CANFD_MTU = 72
#: struct canfd_frame's flag marking a CAN FD frame (<linux/can.h>), as python-can sets it.
CANFD_FDF = 0x04
CAN_EFF_FLAG = 0x80000000
CAN_RTR_FLAG = 0x40000000
CAN_ERR_FLAG = 0x20000000
_SPECIAL_FLAGS = CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG
#: struct timespec, the payload of an SO_TIMESTAMPNS control message.
TIMESPEC = struct.Struct("@ll")
_TIMEVAL = struct.Struct("@ll")
_ANCILLARY_SIZE = socket.CMSG_SPACE(TIMESPEC.size)
_PADDING = bytes(8)

#: Timeouts at or above this [s] may use SO_RCVTIMEO, whose rounding to scheduler ticks (up to
#: 20 ms seen) is then a small fraction of the wait; shorter ones poll.
COARSE_TIMEOUT_S = 0.1


def socketcan_socket(bus: can.BusABC) -> socket.socket | None:
    """The raw socket behind ``bus`` when the direct path can serve it, else None.

    The direct path needs a python-can SocketCAN bus bound to one channel whose filters (if any)
    the kernel applies; ``ABS_CAN_FAST_PATH=0`` turns it off.
    """
    if os.environ.get(FAST_PATH_ENV, "1") == "0":
        return None
    try:
        from can.interfaces.socketcan import SocketcanBus
    except ImportError:  # pragma: no cover - python-can always ships it
        return None
    if not isinstance(bus, SocketcanBus) or not bus.channel:
        return None
    if bus.filters and not getattr(bus, "_is_filtered", False):
        return None  # python-can filters in software here: keep its recv
    sock = getattr(bus, "socket", None)
    return sock if isinstance(sock, socket.socket) else None


def pack_frame(frame: Frame) -> bytes:
    """A frame as ``struct can_frame`` bytes (``struct canfd_frame`` for a CAN FD frame, which
    needs a socket with ``CAN_RAW_FD_FRAMES``, python-can's ``fd=True``), exactly as python-can
    builds them."""
    data = frame.data
    size = len(data)
    if size > CLASSIC_MAX_BYTES:
        # The bench's FD frames have a length CAN FD can carry as it is (the DBC's rule).
        return (CAN_FRAME_HEADER.pack(frame.arbitration_id, size, CANFD_FDF, size)
                + data.ljust(CANFD_MTU - CAN_FRAME_HEADER.size, b"\0"))
    return CAN_FRAME_HEADER.pack(frame.arbitration_id, size, 0, size) + data + _PADDING[size:]


class FrameIO:
    """Send and receive :class:`Frame` values on a python-can bus (see the module docstring).

    After :meth:`recv` returned a frame, :attr:`timestamp` is its receive time (seconds on the
    :func:`time.time` scale: the kernel's receive stamp on the direct path, else a clock read
    when the message came back, since not every interface stamps on that scale; only when
    ``timestamps`` was asked for) and :attr:`special` says whether it was an error, remote or
    extended-identifier frame, which the bench's nodes do not act on.

    Parameters
    ----------
    bus : can.BusABC
        An open python-can bus; this object does not close it.
    timestamps : bool
        Whether :attr:`timestamp` is wanted (the ECU's watchdog); the plant does without.
    """

    def __init__(self, bus: can.BusABC, *, timestamps: bool = False) -> None:
        self.bus = bus
        self.timestamp = 0.0
        self.special = False
        self._timestamps = timestamps
        self._sock = socketcan_socket(bus)
        self._rcvtimeo: float | None = None
        self._readable = [self._sock] if self._sock is not None else []

    @property
    def fast(self) -> bool:
        """Whether the direct socket path is in use."""
        return self._sock is not None

    # -- sending -----------------------------------------------------------------------------

    def send(self, frame: Frame) -> None:
        """Send one frame; :class:`can.CanError` if it cannot be sent (as python-can does)."""
        sock = self._sock
        if sock is None:
            self.bus.send(frame.to_message())
            return
        try:
            sock.send(pack_frame(frame), socket.MSG_DONTWAIT)
        except BlockingIOError:
            raise can.CanOperationError("Transmit buffer full") from None
        except OSError as error:
            raise can.CanOperationError(
                f"Failed to transmit: {error.strerror}", error.errno
            ) from error

    # -- receiving ---------------------------------------------------------------------------

    def _set_rcvtimeo(self, sock: socket.socket, timeout: float) -> None:
        # SO_RCVTIMEO of zero means "block for ever": a timeout this short is a poll instead.
        usec = max(1, round(timeout * 1e6))
        timeval = _TIMEVAL.pack(usec // 1_000_000, usec % 1_000_000)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVTIMEO, timeval)
        self._rcvtimeo = timeout

    def recv(self, timeout: float) -> Frame | None:
        """The next frame, or None when none came within ``timeout`` [s] (≤ 0: do not wait)."""
        sock = self._sock
        if sock is None:
            return self._recv_python_can(timeout)
        try:
            flags = 0
            if timeout <= 0:
                flags = socket.MSG_DONTWAIT
            elif timeout < COARSE_TIMEOUT_S:
                if not select.select(self._readable, [], [], timeout)[0]:
                    return None
                flags = socket.MSG_DONTWAIT
            else:
                if timeout != self._rcvtimeo:
                    self._set_rcvtimeo(sock, timeout)
            if self._timestamps:
                raw, ancillary, _flags, _addr = sock.recvmsg(CANFD_MTU, _ANCILLARY_SIZE, flags)
                if ancillary:
                    seconds, nanoseconds = TIMESPEC.unpack_from(ancillary[0][2])
                    self.timestamp = seconds + nanoseconds * 1e-9
                else:  # pragma: no cover - python-can always enables SO_TIMESTAMPNS
                    self.timestamp = time.time()
            else:
                raw = sock.recv(CANFD_MTU, flags)
        except BlockingIOError:  # EAGAIN: the timeout expired
            return None
        except OSError as error:
            raise can.CanOperationError(
                f"Failed to receive: {error.strerror}", error.errno
            ) from error
        can_id, size, _fd_flags, _len8_dlc = CAN_FRAME_HEADER.unpack_from(raw)
        if can_id & _SPECIAL_FLAGS:
            self.special = True
            arbitration_id = can_id & (0x1FFFFFFF if can_id & CAN_EFF_FLAG else 0x7FF)
        else:
            self.special = False
            arbitration_id = can_id & 0x7FF
        if len(raw) == _CAN_MTU and size > 8:
            size = 8
        return Frame(arbitration_id, raw[8:8 + size])

    def _recv_python_can(self, timeout: float) -> Frame | None:
        message = self.bus.recv(timeout=max(0.0, timeout))
        if message is None:
            return None
        self.special = bool(
            message.is_error_frame or message.is_remote_frame or message.is_extended_id
        )
        if self._timestamps:
            # Not every interface stamps on the time.time() scale: the clock is the one truth.
            self.timestamp = time.time()
        return Frame.from_message(message)

    def clock(self) -> float:
        """Now, on the scale of :attr:`timestamp` (:func:`time.time`)."""
        return time.time()


class LinkDownRider:
    """Receive through a link that goes down and comes back (``ip link set … down``, a fault
    gateway's bus-off), as a node on a real bus rides out a bus-off.

    :meth:`recv` is :meth:`FrameIO.recv`, but a link-down error (:data:`LINK_DOWN_ERRNOS`) is
    a timeout after :data:`LINK_RETRY_S`, said once on stderr (``PROG: the bus went down …``)
    and once more when a frame comes again (``PROG: the bus is back``); any other bus error
    is raised. One piece for every node that must outlive a bus-off (``abs-ecu``,
    ``abs-pil-ecu``'s bridge).

    Parameters
    ----------
    io : FrameIO
    prog : str
        The program's name, for its lines on stderr.
    """

    def __init__(self, io: FrameIO, prog: str) -> None:
        self.io = io
        self.prog = prog
        #: Whether the link was down at the last receive.
        self.down = False

    def recv(self, timeout: float) -> Frame | None:
        try:
            frame = self.io.recv(timeout)
        except can.CanError as err:
            if getattr(err, "error_code", None) not in LINK_DOWN_ERRNOS:
                raise
            if not self.down:
                print(f"{self.prog}: the bus went down ({err}); waiting for it to come back",
                      file=sys.stderr)
                self.down = True
            time.sleep(LINK_RETRY_S)
            return None
        if self.down and frame is not None:
            print(f"{self.prog}: the bus is back", file=sys.stderr)
            self.down = False
        return frame
