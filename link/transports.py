"""Where the tick protocol's frames go (:mod:`abs_link.ticks`): a direct hand-over, or a CAN bus.

* :class:`DirectTransport` hands each frame to an ECU application in this process and keeps its
  replies for the tick to receive; nothing waits, and a listener sees every frame, in bus
  order, stamped with simulated time — which is how an in-process run still writes a bus log.
* :class:`BusTransport` moves the frames over a python-can bus through
  :class:`abs_dbc.rawcan.FrameIO` (the raw SocketCAN path where it can, python-can's otherwise).
  A link that goes down, or a transmit queue that stays full, raises the error its owner builds
  (the plant: :class:`~abs_plant.errors.BusLostError`, which ends the run with what was recorded).

Both carry the very same bytes, which is why a lockstep run over a bus reproduces the
in-process run bit for bit. Faults on the link are not a transport of their own: the direct
transport hands its frames to :class:`abs_link.faults.FaultyLink`, an :class:`EcuLike` that
puts the fault model in front of the ECU; over a bus the gateway between two interfaces does
the same (``abs_bench.faults``).
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Protocol

import can

from abs_dbc import Frame
from abs_dbc.rawcan import LINK_DOWN_ERRNOS, FrameIO

#: Sees each frame: (simulated time [s], frame, sender node name "PLANT" or "ECU").
FrameListener = Callable[[float, Frame, str], None]

#: How long a full transmit queue may keep refusing a frame before the bus counts as lost [s].
TX_FULL_PATIENCE_S = 0.05


class EcuLike(Protocol):
    """What a direct hand-over needs of an ECU application: frames in, frames out."""

    def on_frame(self, frame: Frame) -> list[Frame]: ...


class DirectTransport:
    """Frames handed to ``ecu`` directly; its replies wait here for the tick to receive them.

    Parameters
    ----------
    ecu : EcuLike or None
        None for an open-loop run: the frames only go to the listener.
    listener : FrameListener, optional
        Sees every frame with ``clock()``'s simulated time.
    clock : callable, optional
        Simulated time [s] of the tick being sent (required with a listener).

    Attributes
    ----------
    frames : int
        Frames exchanged (both ways).
    """

    synchronous = True

    def __init__(
        self, ecu: EcuLike | None, listener: FrameListener | None = None,
        clock: Callable[[], float] | None = None,
    ) -> None:
        if listener is not None and clock is None:
            raise ValueError("Expected a clock for the listener's time stamps")
        self._on_frame = None if ecu is None else ecu.on_frame
        self._listener = listener
        self._clock = clock
        self._replies: deque[Frame] = deque()
        self.frames = 0

    def send(self, frames: Sequence[Frame]) -> None:
        on_frame, listener, replies = self._on_frame, self._listener, self._replies
        self.frames += len(frames)
        if listener is None:
            if on_frame is not None:
                for frame in frames:
                    answer = on_frame(frame)
                    self.frames += len(answer)
                    replies.extend(answer)
            return
        assert self._clock is not None
        t_s = self._clock()
        for frame in frames:
            listener(t_s, frame, "PLANT")
            if on_frame is None:
                continue
            for reply in on_frame(frame):
                self.frames += 1
                listener(t_s, reply, "ECU")
                replies.append(reply)

    def receive(self, timeout_s: float) -> Frame | None:
        return self._replies.popleft() if self._replies else None


class BusTransport:
    """Frames over a python-can bus (see the module docstring).

    Parameters
    ----------
    io : FrameIO
    lost : callable (what, error) -> Exception
        Builds the error raised when the link is gone; ``what`` is ``"sending"`` or
        ``"receiving"``.
    """

    synchronous = False

    def __init__(self, io: FrameIO, lost: Callable[[str, can.CanError], Exception]) -> None:
        self.io = io
        self._lost = lost

    @property
    def fast(self) -> bool:
        """Whether the raw SocketCAN path is in use."""
        return self.io.fast

    def send(self, frames: Sequence[Frame]) -> None:
        for frame in frames:
            patience_end: float | None = None
            while True:
                try:
                    self.io.send(frame)
                    break
                except can.CanError as err:
                    if getattr(err, "error_code", None) in LINK_DOWN_ERRNOS:
                        raise self._lost("sending", err) from err
                    # A full queue drains within microseconds on a healthy bus: wait a little.
                    now = time.monotonic()
                    if patience_end is None:
                        patience_end = now + TX_FULL_PATIENCE_S
                    elif now >= patience_end:
                        raise self._lost("sending", err) from err
                    time.sleep(0.001)

    def receive(self, timeout_s: float) -> Frame | None:
        try:
            return self.io.recv(timeout_s)
        except can.CanError as err:
            raise self._lost("receiving", err) from err
