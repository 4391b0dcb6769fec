"""Starting, watching and stopping the bench's node processes, leaving nothing running.

Each child runs in its own session (``start_new_session=True``), so it leads a process group and
everything it forks can be signalled at once. Each child also asks the kernel to send it SIGTERM
when the bench that started it dies (``PR_SET_PDEATHSIG``), so even a bench killed with SIGKILL,
which runs no clean-up of its own, leaves no node behind: the nodes end their runs on SIGTERM.
Stopping is the usual escalation: SIGTERM to the group (the nodes write what they recorded and
exit), a grace period, then SIGKILL. A child that exits on its own with a non-zero status, or
outlives its deadline, is reported by name with the tail of its standard error, and the others
are stopped. :class:`Supervisor` is a context
manager whose exit stops whatever is still running, also on an exception or Ctrl-C.

A child's standard output and error are written under temporary names and put in place when it
has been stopped (:class:`abs_plant.output_paths.PendingFile`), so a link planted under
``abs-ecu.stderr`` is replaced, never written through.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
import subprocess
import time
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO

from abs_bench.errors import BenchError
from abs_plant.output_paths import PendingFile


class ProcessFailedError(BenchError, RuntimeError):
    """A node exited with an error, died on a signal, or hung past its deadline."""


_PR_SET_PDEATHSIG = 1


def _find_prctl() -> Callable[..., int] | None:
    try:
        prctl: Callable[..., int] = ctypes.CDLL(None, use_errno=True).prctl
    except (OSError, AttributeError):  # pragma: no cover - not Linux
        return None
    return prctl


# Resolved once here: the child runs the call between fork and exec, where nothing that might
# take a lock (an import, a library load) is safe.
_prctl = _find_prctl()


def die_with_parent(parent_pid: int) -> None:
    """In the child, before exec: SIGTERM when the parent dies; at once if it already has."""
    if _prctl is None:  # pragma: no cover - not Linux
        return
    _prctl(_PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if os.getppid() != parent_pid:  # the parent died before the request took effect
        os.kill(os.getpid(), signal.SIGTERM)


@dataclass
class Child:
    """One supervised process.

    Attributes
    ----------
    name : str
        Shown in reports (``abs-ecu``, ``abs-plant``).
    argv : list of str
    popen : subprocess.Popen
    stderr_path : Path
        Where its standard error is (kept for the report): the temporary file while it runs,
        ``<name>.stderr`` once it has been stopped.
    """

    name: str
    argv: list[str]
    popen: subprocess.Popen[bytes]
    _stderr_file: PendingFile
    _stdout_file: PendingFile
    _stderr: IO[bytes]
    _stdout: IO[bytes]

    @property
    def stderr_path(self) -> Path:
        file = self._stderr_file
        return file.path if file.done else file.partial

    @property
    def stdout_path(self) -> Path:
        file = self._stdout_file
        return file.path if file.done else file.partial

    def close_output(self) -> None:
        """Close its output files and put them in place (idempotent)."""
        for handle, file in ((self._stdout, self._stdout_file),
                             (self._stderr, self._stderr_file)):
            handle.close()
            # Diagnostics only: a file that cannot be put in place must not hide the run's
            # own outcome (or error) behind its own.
            with contextlib.suppress(OSError):
                file.commit()

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def stderr_tail(self, lines: int = 3) -> str:
        """Last lines of its standard error, joined with " | " for a one-line report."""
        try:
            text = self.stderr_path.read_text(encoding="utf-8", errors="replace")
        except OSError:
            return ""
        kept = [line.strip() for line in text.splitlines() if line.strip()]
        return " | ".join(kept[-lines:])

    def describe_exit(self) -> str:
        code = self.returncode
        if code is None:
            return f"{self.name} is still running"
        if code < 0:
            try:
                sig = signal.Signals(-code).name
            except ValueError:
                sig = f"signal {-code}"
            text = f"{self.name} was killed by {sig}"
        else:
            text = f"{self.name} exited with status {code}"
        tail = self.stderr_tail()
        return f"{text}: {tail}" if tail else text


#: SIGTERM to SIGKILL when stopping a child [s] (:class:`Supervisor`'s ``grace_s``).
DEFAULT_GRACE_S = 10.0


class Supervisor:
    """Runs node processes and guarantees they are gone when it exits.

    Parameters
    ----------
    log_dir : path
        Each child's standard output and error go to ``<log_dir>/<name>.stdout|stderr``.
    grace_s : float > 0 [s]
        Time between SIGTERM and SIGKILL when stopping (10: a node writes what it recorded on
        SIGTERM, and on a loaded machine inside the sandbox that took more than the 3 s this
        was: the SIGHUP test's one failure took 9.7 s, start-up plus twice 3 s). It costs only
        a child that is slow to go.
    """

    def __init__(self, log_dir: str | Path, grace_s: float = DEFAULT_GRACE_S) -> None:
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.grace_s = grace_s
        self.children: dict[str, Child] = {}

    def start(
        self, name: str, argv: Sequence[str], *, env: Mapping[str, str] | None = None,
        cwd: str | Path | None = None,
    ) -> Child:
        """Start ``argv`` as a new process group; raises :class:`ProcessFailedError` if it can't."""
        if name in self.children:
            raise BenchError(f"Expected a new process name, but {name!r} is already running.")
        stdout_file = PendingFile(self.log_dir / f"{name}.stdout")
        stderr_file = PendingFile(self.log_dir / f"{name}.stderr")
        stdout = stdout_file.open("wb")
        stderr = stderr_file.open("wb")
        parent_pid = os.getpid()
        try:
            popen = subprocess.Popen(
                list(argv), stdin=subprocess.DEVNULL, stdout=stdout, stderr=stderr,
                start_new_session=True, env=None if env is None else dict(env), cwd=cwd,
                # Between fork and exec: only the prctl call resolved above, no lock taken.
                preexec_fn=lambda: die_with_parent(parent_pid),
            )
        except OSError as err:
            stdout.close()
            stderr.close()
            stdout_file.discard()
            stderr_file.discard()
            raise ProcessFailedError(f"Cannot start {name} ({argv[0]}): {err.strerror}") from err
        child = Child(name, list(argv), popen, stderr_file, stdout_file, stderr, stdout)
        self.children[name] = child
        return child

    def check_alive(self, *names: str) -> None:
        """Raise :class:`ProcessFailedError` if any of ``names`` (default: all) has exited."""
        for name in names or tuple(self.children):
            child = self.children[name]
            if child.returncode is not None:
                raise ProcessFailedError(f"{child.describe_exit()} before the run ended")

    def wait_until(
        self, condition: Callable[[], bool], timeout_s: float, what: str,
        *, poll_s: float = 0.01, watch: Sequence[str] = (),
    ) -> None:
        """Poll ``condition`` until it holds; a watched child exiting or the timeout is an error."""
        deadline = time.monotonic() + timeout_s
        while not condition():
            if watch:
                self.check_alive(*watch)
            if time.monotonic() > deadline:
                raise ProcessFailedError(f"Timed out after {timeout_s:g} s waiting for {what}")
            time.sleep(poll_s)

    def wait_exit(
        self, name: str, timeout_s: float, *, watch: Sequence[str] = (),
        tick: Callable[[], None] | None = None, poll_s: float = 0.05,
        accept: Collection[int] = (0,),
    ) -> int:
        """Wait for ``name`` to exit with a status in ``accept`` within ``timeout_s``.

        Parameters
        ----------
        name : str
        timeout_s : float [s]
            Deadline; past it the child counts as hung and is reported.
        watch : sequence of str
            Other children that must stay alive meanwhile (a dying ECU ends a run early).
        tick : callable, optional
            Called every poll (e.g. to advance a progress bar).
        accept : collection of int
            Exit statuses that are outcomes, not failures (default: 0 only).
        """
        child = self.children[name]
        deadline = time.monotonic() + timeout_s
        while True:
            try:
                code = child.popen.wait(timeout=poll_s)
                break
            except subprocess.TimeoutExpired:
                pass
            if tick is not None:
                tick()
            for other in watch:
                if self.children[other].returncode is not None:
                    raise ProcessFailedError(
                        f"{self.children[other].describe_exit()} while {name} was running"
                    )
            if time.monotonic() > deadline:
                raise ProcessFailedError(
                    f"{name} did not finish within {timeout_s:g} s (hung?); stopped it"
                )
        if code not in accept:
            raise ProcessFailedError(child.describe_exit())
        return code

    def stop(self, name: str) -> int | None:
        """Stop one child: SIGTERM to its group, then SIGKILL after the grace period."""
        child = self.children[name]
        if child.returncode is None:
            self._signal_group(child, signal.SIGTERM)
            try:
                child.popen.wait(timeout=self.grace_s)
            except subprocess.TimeoutExpired:
                self._signal_group(child, signal.SIGKILL)
                # SIGKILL cannot be refused: wait for it to be reaped however long a loaded
                # machine takes (a timeout here escaped as a traceback, the run's exit status 1,
                # while the bench was unwinding a SIGHUP/SIGTERM).
                child.popen.wait()
        else:
            # The leader is gone; anything it left in its group goes too.
            self._signal_group(child, signal.SIGKILL)
        child.close_output()
        return child.returncode

    def stop_all(self) -> None:
        """Stop every child, the most recently started first."""
        for name in reversed(list(self.children)):
            self.stop(name)

    @staticmethod
    def _signal_group(child: Child, sig: signal.Signals) -> None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(child.popen.pid, sig)

    def __enter__(self) -> Supervisor:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.stop_all()
