"""Where a run ran, measured there: host CAN or the UML sandbox, its kernel, a system call's cost.

Figures such as "a system call costs ~7 µs inside UML" depend on the machine: on two machines of
the same kind the cost differed by 3× (PLATFORM.md). So nothing here is a constant; every figure
is measured by the process that reports it, at the time it reports it (an in-process run: at
most :data:`REUSE_IN_PROCESS_S` before, :func:`run_environment`), and goes into the run's
summary (``environment``) and the bench's output.

* **system call**: ``os.getppid()`` in a loop, a real system call in every Linux libc (glibc
  stopped caching the pid in 2.25, and the parent pid was never cached).
* **clock read**: ``time.perf_counter()`` in a loop. On the host it is a vDSO call that never
  enters the kernel; inside UML there is no vDSO, so it is a system call too.

Both are timed over a batch with one clock read at each end, so the clock's own cost is spread
over the batch; the median of a few batches is reported, which keeps a single preemption by
another process out of the figure.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from dataclasses import asdict, dataclass
from typing import Any

from abs_bench import sandbox

#: Calls per timed batch and batches per figure: about 10 ms inside UML on a slow host.
_BATCH = 400
_BATCHES = 5


def _per_call_us(call: Any, batch: int = _BATCH, batches: int = _BATCHES) -> float:
    """Median over ``batches`` of the mean cost of one ``call()`` [µs]."""
    clock = time.perf_counter
    means = []
    for _ in range(batches):
        start = clock()
        for _ in range(batch):
            call()
        means.append((clock() - start) / batch * 1e6)
    return statistics.median(means)


def syscall_cost_us() -> float:
    """What one system call (``getppid``) costs here, now [µs]."""
    return _per_call_us(os.getppid)


def clock_read_cost_us() -> float:
    """What one ``time.perf_counter()`` costs here, now [µs]."""
    return _per_call_us(time.perf_counter)


@dataclass(frozen=True)
class RunEnvironment:
    """Where a run's processes ran, as ``summary.json`` records it.

    Attributes
    ----------
    can : str
        ``sandbox`` (the UML kernel of ``abs-bench sandbox``), ``host`` (this kernel's own
        SocketCAN) or ``none`` (an in-process run: no bus at all).
    kernel : str
        ``uname -r`` of the kernel the processes ran on.
    syscall_us : float [µs]
        One system call, measured (:func:`syscall_cost_us`).
    clock_read_us : float [µs]
        One clock read, measured (:func:`clock_read_cost_us`).
    cpus : int
        CPUs this process may run on.
    """

    can: str
    kernel: str
    syscall_us: float
    clock_read_us: float
    cpus: int

    def to_mapping(self) -> dict[str, Any]:
        return asdict(self)

    def describe(self) -> str:
        """One line for the terminal, e.g. ``UML sandbox, kernel 7.2.0, syscall 7.1 µs``."""
        where = {"sandbox": "inside the UML sandbox", "host": "on this host's SocketCAN",
                 "none": "in-process, no bus"}.get(self.can, self.can)
        return (f"{where} (kernel {self.kernel}): one system call {self.syscall_us:.2f} µs, "
                f"one clock read {self.clock_read_us:.2f} µs, measured now")


#: How old this process's measurement may be for an in-process run to reuse it [s].
REUSE_IN_PROCESS_S = 10.0

_last_in_process: tuple[float, RunEnvironment] | None = None


def run_environment(*, on_bus: bool) -> RunEnvironment:
    """Measure the environment of this process (see :class:`RunEnvironment`).

    A run on a bus measures anew every time: its timing is made of system calls. An
    in-process run makes none, so its figures describe the machine, not the run, and it
    reuses this process's own measurement if that is at most :data:`REUSE_IN_PROCESS_S` old:
    a campaign worker makes dozens of stops a second, and measuring (2000 system calls and
    2000 clock reads) cost each stop about a fifth of its CPU.

    Parameters
    ----------
    on_bus : bool
        Whether the run uses a CAN bus (else ``can`` is ``none``).
    """
    global _last_in_process
    if not on_bus:
        now = time.monotonic()
        if _last_in_process is not None and now - _last_in_process[0] <= REUSE_IN_PROCESS_S:
            return _last_in_process[1]
        measured = _measure("none")
        _last_in_process = (now, measured)
        return measured
    return _measure("sandbox" if sandbox.inside_sandbox() else "host")


def _measure(where: str) -> RunEnvironment:
    return RunEnvironment(
        can=where,
        kernel=platform.release(),
        syscall_us=round(syscall_cost_us(), 3),
        clock_read_us=round(clock_read_cost_us(), 3),
        cpus=len(os.sched_getaffinity(0)),
    )
