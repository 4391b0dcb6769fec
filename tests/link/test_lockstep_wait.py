"""The lockstep reply timeout counts the time the plant was awake to wait.

A clock that jumps (the whole machine was away: a loaded host descheduling the sandbox, a
suspended VM) must not turn the next answer into a miss, or a faulted lockstep run over the bus
would stop being the in-process run; an ECU that never answers must still be given up on after
the reply timeout. The clock here is a fake one, moved by the fake transport's waits.
"""

from __future__ import annotations

import time

import pytest

from abs_dbc import Frame
from abs_link.ticks import NEVER, Lockstep

ANSWER = Frame(0x100, b"\x00" * 8)


class _Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def monotonic(self) -> float:
        return self.now


class _Transport:
    """Each receive takes the time its script says; a frame or None comes back."""

    synchronous = False

    def __init__(self, clock: _Clock, script: list[tuple[float, Frame | None]],
                 idle_s: float | None = None) -> None:
        self.clock = clock
        self.script = list(script)
        #: Once the script is used up, each wait takes this long (None: as long as asked).
        self.idle_s = idle_s
        self.waits = 0

    def send(self, frames: object) -> None:
        pass

    def receive(self, timeout_s: float) -> Frame | None:
        self.waits += 1
        if self.script:
            took, frame = self.script.pop(0)
        else:
            took, frame = (timeout_s if self.idle_s is None else self.idle_s), None
        self.clock.now += took
        return frame


class _Side:
    def __init__(self) -> None:
        self.answered = False

    def on_frame(self, frame: Frame) -> None:
        self.answered = frame == ANSWER

    def command_received(self) -> bool:
        return self.answered


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> _Clock:
    fake = _Clock()
    monkeypatch.setattr(time, "monotonic", fake.monotonic)
    return fake


def test_an_answer_after_the_machine_was_away_is_taken(clock: _Clock) -> None:
    pacing = Lockstep(reply_timeout_s=0.1)
    side = _Side()
    # One empty wait, then a 5 s jump of the clock (the whole machine stopped), then the answer
    # 10 ms later: 25 + 50 + 10 ms of waiting, under the 100 ms timeout.
    transport = _Transport(clock, [(0.025, None), (5.0, None), (0.010, ANSWER)])
    pacing.await_command(side, transport, NEVER)  # type: ignore[arg-type]
    assert side.answered
    assert transport.waits == 3


def test_an_ecu_that_never_answers_is_given_up_on_after_the_reply_timeout(
        clock: _Clock) -> None:
    pacing = Lockstep(reply_timeout_s=0.1)
    side = _Side()
    start = clock.now
    transport = _Transport(clock, [])
    pacing.await_command(side, transport, NEVER)  # type: ignore[arg-type]
    assert not side.answered
    # At least the timeout, at most one wait (25 ms) longer.
    assert 0.1 <= clock.now - start <= 0.125 + 1e-9


def test_waits_that_keep_overrunning_still_end(clock: _Clock) -> None:
    # Every wait takes 1 s (a machine that keeps stalling): each counts as 50 ms, so the
    # 100 ms timeout is reached after a few of them, not never.
    pacing = Lockstep(reply_timeout_s=0.1)
    transport = _Transport(clock, [], idle_s=1.0)
    side = _Side()
    pacing.await_command(side, transport, NEVER)  # type: ignore[arg-type]
    assert not side.answered
    assert transport.waits == 3  # 25 ms (the first, as asked) + 50 + 50 >= 100


class _SideAt(_Side):
    def __init__(self, tick: int) -> None:
        super().__init__()
        self.tick = tick


@pytest.mark.parametrize(("tick", "waited_s"), [(4, 0.5), (5, 0.001), (9, 0.001), (10, 0.5)])
def test_a_tick_no_answer_can_reach_waits_one_control_tick_not_the_timeout(
        clock: _Clock, tick: int, waited_s: float) -> None:
    """Inside a silent window (a silence or bus-down of the bench's fault link) the tick gives
    up after the control tick; the ticks around it wait the whole reply timeout."""
    pacing = Lockstep(reply_timeout_s=0.5, silent_windows=[(5, 10)], silent_wait_s=0.001)
    start = clock.now
    pacing.await_command(_SideAt(tick), _Transport(clock, []), NEVER)  # type: ignore[arg-type]
    assert clock.now - start == pytest.approx(waited_s, rel=0.3)


def test_a_silent_window_to_the_end_of_the_run_has_no_end(clock: _Clock) -> None:
    pacing = Lockstep(reply_timeout_s=0.5, silent_windows=[(5, None)], silent_wait_s=0.001)
    start = clock.now
    pacing.await_command(_SideAt(10**6), _Transport(clock, []), NEVER)  # type: ignore[arg-type]
    assert clock.now - start == pytest.approx(0.001, rel=0.3)


def test_an_answer_in_a_silent_window_is_still_taken(clock: _Clock) -> None:
    pacing = Lockstep(reply_timeout_s=0.5, silent_windows=[(0, None)], silent_wait_s=0.001)
    side = _SideAt(3)
    pacing.await_command(side, _Transport(clock, [(0.0001, ANSWER)]), NEVER)  # type: ignore[arg-type]
    assert side.answered
