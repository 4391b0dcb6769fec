"""Where a run ran (:mod:`abs_bench.sandbox.hostinfo`): a bus run measures the system call's
cost every time; an in-process run reuses its process's measurement while it is at most
``REUSE_IN_PROCESS_S`` old, and measures again after."""

from __future__ import annotations

import pytest

from abs_bench.sandbox import hostinfo


@pytest.fixture
def measurements(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """Counts the measurements made; the clock is the test's."""
    made: list[str] = []
    monkeypatch.setattr(hostinfo, "_last_in_process", None)

    def syscall() -> float:
        made.append("syscall")
        return 1.0 + len(made)

    monkeypatch.setattr(hostinfo, "syscall_cost_us", syscall)
    monkeypatch.setattr(hostinfo, "clock_read_cost_us", lambda: 0.05)
    return made


def test_in_process_runs_reuse_a_recent_measurement_and_renew_an_old_one(
        measurements: list[str], monkeypatch: pytest.MonkeyPatch) -> None:
    now = [100.0]
    monkeypatch.setattr(hostinfo.time, "monotonic", lambda: now[0])
    first = hostinfo.run_environment(on_bus=False)
    now[0] += hostinfo.REUSE_IN_PROCESS_S
    again = hostinfo.run_environment(on_bus=False)
    now[0] += 0.001
    renewed = hostinfo.run_environment(on_bus=False)
    assert again is first and first.can == "none"
    assert renewed.syscall_us != first.syscall_us
    assert len(measurements) == 2


def test_bus_runs_measure_every_time(measurements: list[str]) -> None:
    envs = [hostinfo.run_environment(on_bus=True) for _ in range(3)]
    assert len(measurements) == 3
    assert len({env.syscall_us for env in envs}) == 3
    assert {env.can for env in envs} <= {"host", "sandbox"}
