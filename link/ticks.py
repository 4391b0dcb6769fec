"""The bench's tick, written once: this tick's frames out, its command in, the physics advanced.

Every run of the bench is the same loop over control ticks k = 0, 1, …::

    transport.send(side.tick_frames())        # DriverBrakeDemand, WheelSpeed, PlantTruth*
    until side.command_received():            # the BrakeTorqueCmd carrying tick k's counter
        side.on_frame(transport.receive(…))   # … or the pacing says to stop waiting
    side.advance()                            # integrate [t_k, t_k+1) with that command
    …
    transport.send(side.final_frames())       # the run has ended, and why

What differs between runs is only where the frames go (the **transport**) and how long a tick
waits for its command (the **pacing**):

* transports (:mod:`abs_link.transports`): a direct hand-over to an ECU application in this
  process, or a CAN bus (python-can, or the raw SocketCAN path of :class:`abs_dbc.rawcan.FrameIO`);
* pacings: :class:`Lockstep` (simulated time waits for the ECU: bit-exact with any transport),
  :class:`Realtime` (ticks on the wall clock; a late command is a deadline miss) and
  :class:`OpenLoop` (no ECU: the command comes from a torque law).

The side is a :class:`TickSide`: the plant application (:class:`abs_plant.app.PlantApp`), or a
recording played back to a fresh ECU (``abs-bench replay``), which speaks the same protocol.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from abs_dbc import Frame
from abs_link.errors import EcuSilentError
from abs_link.run_contract import lockstep_contract, realtime_contract


class Transport(Protocol):
    """Where a run's frames go and come from."""

    #: True when nothing arrives but in answer to ``send`` (a direct hand-over): an empty
    #: ``receive`` then means nothing more will come, and no tick waits for it.
    synchronous: bool

    def send(self, frames: Sequence[Frame]) -> None:
        """Put this tick's frames on the way, in order."""

    def receive(self, timeout_s: float) -> Frame | None:
        """The next frame, or None when none came within ``timeout_s`` [s]."""


class TickSide(Protocol):
    """The side that owns the ticks: the plant application, or a recording played back."""

    @property
    def finished(self) -> object | None: ...

    @property
    def tick(self) -> int: ...

    def tick_frames(self) -> list[Frame]: ...

    def on_frame(self, frame: Frame) -> None: ...

    def command_received(self) -> bool: ...

    def advance(self) -> None: ...

    def final_frames(self) -> list[Frame]: ...


class StopFlag(Protocol):
    """Asked between ticks and during waits (a signal handler sets it)."""

    def is_set(self) -> bool: ...


class _Never:
    def is_set(self) -> bool:
        return False


NEVER = _Never()


class Pacing(Protocol):
    """How a tick waits for its command, and what the run reports about its waiting."""

    def start(self) -> None: ...

    def before_tick(self, side: TickSide) -> None: ...

    def await_command(self, side: TickSide, transport: Transport, stop: StopFlag) -> None: ...

    def after_tick(self, side: TickSide) -> None: ...

    def report(self, side: TickSide) -> dict[str, Any]: ...


def run_ticks(
    side: TickSide, transport: Transport, pacing: Pacing, *, stop: StopFlag = NEVER,
    on_tick: Callable[[], None] | None = None,
) -> dict[str, Any]:
    """Run ``side`` tick by tick to its end (or until ``stop``), as the module docstring says.

    Returns
    -------
    dict
        The pacing's report for the summary (contract, waits, misses).
    """
    pacing.start()
    while side.finished is None and not stop.is_set():
        pacing.before_tick(side)
        transport.send(side.tick_frames())
        pacing.await_command(side, transport, stop)
        if stop.is_set():
            break
        pacing.after_tick(side)
        side.advance()
        if on_tick is not None:
            on_tick()
    report = pacing.report(side)
    if side.finished is not None:
        # The moment the run has ended, tell the bus (a real-time ECU's watchdog faults else).
        transport.send(side.final_frames())
    return report


# -- lockstep ----------------------------------------------------------------------------------

#: Longest single wait for a reply [s], so a stop request is seen soon.
_MAX_WAIT_S = 0.1


@dataclass
class Lockstep:
    """Simulated time waits for the ECU: each tick waits for its own command.

    The clock is read only when a tick's command is not the next thing that arrives (a wait
    that ends without a frame, or a frame that does not answer the tick), so an answered tick
    costs no clock read: the reply timeout starts at the first such event. A tick therefore
    waits at least ``reply_timeout_s`` for its command and at most one wait (``min(0.1,
    reply_timeout_s / 4)``) longer, counting the time the plant was awake to wait: a wait
    that took more than twice as long as asked (the machine was away) counts twice its length.
    After ``max_consecutive_misses`` unanswered ticks in a row the ECU is taken to be gone
    (:class:`~abs_link.errors.EcuSilentError`). Reported: the loop's wall time and tick count
    (two clock reads per run) and the lockstep contract.

    A tick in one of ``silent_windows`` — where the bench's fault link lets no answer through
    (:func:`abs_link.faults.unanswerable_windows`) — waits ``silent_wait_s`` instead, the
    control tick: it goes unanswered whatever the wait, and waiting out the reply timeout made
    100 simulated ms of silence last 10 s of wall time, which an ECU on its own clock takes for
    a plant that has gone. Paced at the control tick the silence lasts on the wall clock what
    it lasts in simulated time, as on a car. The first tick after a window waits in full.

    Parameters
    ----------
    reply_timeout_s : float > 0 [s]
    max_consecutive_misses : int >= 1
    gone : callable, optional
        Builds the error for an ECU taken to be gone (default: the plant's wording).
    silent_windows : sequence of (int, int or None)
        [from, to) ticks (``to`` None: to the end) that no answer can reach.
    silent_wait_s : float >= 0 [s]
        The wait of a tick in a silent window.
    """

    reply_timeout_s: float = 0.2
    max_consecutive_misses: int = 50
    gone: Callable[[int, float], Exception] | None = None
    silent_windows: Sequence[tuple[int, int | None]] = ()
    silent_wait_s: float = 0.0
    _consecutive: int = field(default=0, init=False)
    _first_tick: int | None = field(default=None, init=False)
    _start: float = field(default=0.0, init=False)

    def start(self) -> None:
        self._start = time.perf_counter()
        self._consecutive = 0

    def before_tick(self, side: TickSide) -> None:
        if self._first_tick is None:
            self._first_tick = side.tick

    def _timeout_s(self, tick: int) -> float:
        for start, end in self.silent_windows:
            if tick >= start and (end is None or tick < end):
                return self.silent_wait_s
        return self.reply_timeout_s

    def await_command(self, side: TickSide, transport: Transport, stop: StopFlag) -> None:
        timeout = self._timeout_s(side.tick) if self.silent_windows else self.reply_timeout_s
        wait = min(_MAX_WAIT_S, timeout / 4)
        waited = 0.0  # of the reply timeout, since the first clock read
        last: float | None = None
        while not side.command_received():
            frame = transport.receive(wait)
            if transport.synchronous:
                # A hand-over: what it holds is all there is, and no clock is needed.
                if frame is None:
                    break
                side.on_frame(frame)
                continue
            if frame is not None:
                side.on_frame(frame)
                if side.command_received():
                    break
            if stop.is_set():
                break
            now = time.monotonic()
            if last is None:
                # A wait that ended empty began at least ``wait`` ago.
                waited = wait if frame is None else 0.0
            else:
                # One wait that took far longer than asked is time the whole machine was away
                # (a loaded host that descheduled the sandbox, a suspended VM: the ECU did not
                # run either), not time the ECU had to answer: it counts as two waits at most,
                # so a stall does not turn a slow answer into a miss and the run stays the
                # in-process run.
                waited += min(now - last, 2 * wait)
            last = now
            if waited >= timeout:
                break

    def after_tick(self, side: TickSide) -> None:
        self._consecutive = 0 if side.command_received() else self._consecutive + 1
        if self._consecutive >= self.max_consecutive_misses:
            if self.gone is not None:
                raise self.gone(self._consecutive, self.reply_timeout_s)
            raise EcuSilentError(
                f"Expected the ECU to answer, but {self._consecutive} ticks in a row went "
                f"unanswered (reply timeout {self.reply_timeout_s * 1000:g} ms)"
            )

    def report(self, side: TickSide) -> dict[str, Any]:
        wall_s = time.perf_counter() - self._start
        stats = getattr(side, "stats", None)
        first = side.tick if self._first_tick is None else self._first_tick
        report: dict[str, Any] = {"lockstep_wall_s": wall_s,
                                  "lockstep_ticks": side.tick - first}
        if stats is not None:
            report["contract"] = lockstep_contract(
                ticks=side.tick, missed=stats.missed, late=stats.late, invalid=stats.invalid)
        return report


# -- real time ---------------------------------------------------------------------------------

#: Real time: the last stretch before a tick boundary is waited out by reading the clock, not
#: by sleeping [s]. Inside the UML sandbox a sleep ends 0.1-0.2 ms late at its median (more on
#: a loaded host); reading the clock until the boundary keeps the tick's start on time.
REALTIME_SPIN_S = 0.0004


def _wait_until(boundary: float) -> None:
    """Return at ``boundary`` (perf_counter [s]): sleep most of the way, then read the clock."""
    remaining = boundary - time.perf_counter()
    if remaining > REALTIME_SPIN_S:
        time.sleep(remaining - REALTIME_SPIN_S)
    while time.perf_counter() < boundary:
        pass


def _percentiles_us(samples_s: list[float], prefix: str) -> dict[str, float | None]:
    values = np.asarray(samples_s) * 1e6
    return {f"{prefix}_p50": float(np.percentile(values, 50)) if samples_s else None,
            f"{prefix}_p99": float(np.percentile(values, 99)) if samples_s else None,
            f"{prefix}_max": float(values.max()) if samples_s else None}


@dataclass
class Realtime:
    """Tick on the wall clock: tick k's frames at t0 + k·tick, its command due by the next tick.

    The command that answers tick k must arrive before tick k+1's boundary; the side then
    integrates at once (off the next tick's critical path) and waits for the boundary. A tick
    without its command in time is a deadline miss: it is integrated with the last valid
    command, and an answer that comes later is counted as late, never applied. Reported:
    deadline misses with the run's contract, the tick jitter (frames sent − boundary) and the
    command latency (boundary → command received) as p50/p99/max in µs.

    Parameters
    ----------
    tick_s : float > 0 [s]
    wait_for_command_s : float >= 0 [s]
        0 for real time. Above 0 (a trial that measures the bus), a tick waits up to this long
        for its own command, so even a slow answer is measured rather than cut off at the
        deadline; the next tick then starts at its boundary or at once if that has passed.
    latencies_us : list, optional
        Receives every answered tick's command latency [µs].
    """

    tick_s: float
    wait_for_command_s: float = 0.0
    latencies_us: list[float] | None = None
    _jitter_s: list[float] = field(default_factory=list, init=False)
    _latency_s: list[float] = field(default_factory=list, init=False)
    _misses: int = field(default=0, init=False)
    _start: float = field(default=0.0, init=False)
    _late_by: float = field(default=0.0, init=False)  # a trial's slip behind the schedule
    _boundary: float = field(default=0.0, init=False)

    def start(self) -> None:
        self._start = time.perf_counter()

    def before_tick(self, side: TickSide) -> None:
        self._boundary = self._start + side.tick * self.tick_s + self._late_by
        _wait_until(self._boundary)
        self._jitter_s.append(time.perf_counter() - self._boundary)

    def await_command(self, side: TickSide, transport: Transport, stop: StopFlag) -> None:
        boundary = self._boundary
        deadline = boundary + (self.wait_for_command_s or self.tick_s)
        while not side.command_received():
            remaining = deadline - time.perf_counter()
            if remaining <= 0:
                break
            frame = transport.receive(remaining)
            if frame is not None:
                side.on_frame(frame)
            elif transport.synchronous:
                break
        now = time.perf_counter()
        if side.command_received():
            self._latency_s.append(now - boundary)
        if self.wait_for_command_s:
            # A trial: the command was waited for; it missed if it came after the deadline.
            self._misses += not side.command_received() or now > boundary + self.tick_s
            self._late_by += max(0.0, now - (boundary + self.tick_s))
        else:
            self._misses += not side.command_received()

    def after_tick(self, side: TickSide) -> None:
        pass

    def report(self, side: TickSide) -> dict[str, Any]:
        if self.latencies_us is not None:
            self.latencies_us.extend(latency * 1e6 for latency in self._latency_s)
        stats = getattr(side, "stats", None)
        return {
            "contract": realtime_contract(ticks=len(self._jitter_s),
                                          deadline_misses=self._misses,
                                          foreign_commands=getattr(stats, "foreign", 0)),
            "deadline_misses": self._misses,
            **_percentiles_us(self._jitter_s, "tick_jitter_us"),
            **_percentiles_us(self._latency_s, "command_latency_us"),
        }


# -- open loop ---------------------------------------------------------------------------------


class CommandInjecting(TickSide, Protocol):
    """A side that can take a command from elsewhere than the bus (open loop)."""

    def inject_command(self, torque_nm: float) -> None: ...


@dataclass
class OpenLoop:
    """No ECU: each tick's command is what ``law`` says for it; frames still go out.

    Parameters
    ----------
    law : callable side -> float [N·m]
        The command to hold over the tick (a constant, a profile over time, a law of the
        truth state: :mod:`abs_plant.open_loop`).
    """

    law: Callable[[Any], float]

    def start(self) -> None:
        pass

    def before_tick(self, side: TickSide) -> None:
        pass

    def await_command(self, side: TickSide, transport: Transport, stop: StopFlag) -> None:
        injecting: Any = side
        injecting.inject_command(self.law(side))

    def after_tick(self, side: TickSide) -> None:
        pass

    def report(self, side: TickSide) -> dict[str, Any]:
        return {}
