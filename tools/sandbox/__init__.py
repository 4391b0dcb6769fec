"""A real SocketCAN kernel where the host has none: commands run inside User-Mode Linux.

Many machines (this project's own, its CI, WSL2, most containers) run a kernel without CAN, so
``vcan0`` cannot exist there. Debian's ``user-mode-linux`` package is a Linux kernel that runs as an
ordinary process, mounts the host's filesystem as its root and ships the CAN modules. This module
(with :mod:`abs_bench.sandbox.kernel`, re-exported here) provisions that kernel once into a
private cache directory (Debian *unstable*'s package and its C library, fetched with ``apt-get
download`` against private apt lists, so the system's apt state is never touched) and runs one
command inside it with ``vcan0`` up, relaying the command's standard output, standard error and exit
status. ``/work/shared/PLATFORM.md`` records the facts this relies on (which package version boots,
the loader trick, the module order).

Everything a run leaves (init script, environment file, output, status) lives in a fresh run
directory under the cache, on the host disk: the sandbox covers ``/tmp`` with its own tmpfs, and
two sandboxes running at once never share a file.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import os
import re
import shlex
import shutil
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO

from abs_bench.errors import BenchError
from abs_bench.sandbox.kernel import (
    CAN_MODULES,
    HOST_PROGRAMS,
    SANDBOX_DIR_ENV,
    Kernel,
    cache_dir,
    ensure_host_packages,
    missing_host_packages,
    platform_problem,
    provision,
    provisioned_kernel,
    which_program,
)
from abs_bench.scratch import make_scratch_directory

__all__ = [
    "CAN_MODULES",
    "HOST_PROGRAMS",
    "INSIDE_SANDBOX_ENV",
    "SANDBOX_DIR_ENV",
    "Kernel",
    "SandboxResult",
    "cache_dir",
    "ensure_host_packages",
    "env_file_text",
    "init_script",
    "inside_sandbox",
    "kernel_has_can",
    "missing_host_packages",
    "platform_problem",
    "provision",
    "provisioned_kernel",
    "run",
    "vcan_available",
]

#: Set to ``1`` for every command run inside the sandbox (see :func:`inside_sandbox`).
INSIDE_SANDBOX_ENV = "ABS_BENCH_IN_SANDBOX"
#: ``on`` (the default) boots the kernel with ``seccomp=on`` (system calls of its processes
#: intercepted with seccomp instead of ptrace), ``off`` with ptrace; see :func:`seccomp_wanted`.
SECCOMP_ENV = "ABS_BENCH_UML_SECCOMP"
#: Inside the sandbox every socket may queue this much [bytes]; the default loses ~16 % of frames
#: at full rate, silently (PLATFORM.md).
RMEM_MAX_BYTES = 16 * 1024 * 1024
RMEM_DEFAULT_BYTES = 8 * 1024 * 1024

_SHELL_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def unavailable_reason() -> str | None:
    """Why no sandbox can be had on this host, or None when it can be provisioned and run."""
    if inside_sandbox():
        return "this already runs inside the sandbox, and a sandbox does not nest"
    problem = platform_problem()
    if problem is not None:
        return problem
    if provisioned_kernel() is not None:
        return None
    missing = missing_host_packages()
    if missing and (os.geteuid() != 0 or not shutil.which("apt-get")):
        return (
            f"the sandbox needs the Debian packages {' '.join(missing)} "
            f"(as root: apt-get install {' '.join(missing)})"
        )
    return None


def seccomp_wanted() -> bool:
    """Whether the sandbox kernel boots with ``seccomp=on`` (``$ABS_BENCH_UML_SECCOMP``).

    On by default, because it won where it was measured (``abs-bench bench --compare-seccomp``,
    figures in the README): a system call inside the sandbox costs about 0.6 of what it costs
    under ptrace, and the ping-pong and lockstep figures follow. ``off`` boots with ptrace.
    """
    value = os.environ.get(SECCOMP_ENV, "on").strip().lower()
    if value not in ("on", "off"):
        raise BenchError(f"Expected {SECCOMP_ENV} to be on or off, but got {value!r}.")
    return value == "on"


def inside_sandbox() -> bool:
    """True when this process runs inside an ``abs-bench sandbox`` kernel."""
    return os.environ.get(INSIDE_SANDBOX_ENV) == "1"


def vcan_available(channel: str = "vcan0") -> bool:
    """True when a raw CAN socket can be bound to ``channel`` and the interface is up.

    Parameters
    ----------
    channel : str
        A SocketCAN interface name such as ``vcan0``.
    """
    family = getattr(socket, "AF_CAN", None)
    if family is None:
        return False
    try:
        with socket.socket(family, socket.SOCK_RAW, socket.CAN_RAW) as sock:
            sock.bind((channel,))
    except OSError:
        return False
    # A raw socket binds to an interface that is down, too; sending on it would fail.
    try:
        flags = int(Path(f"/sys/class/net/{channel}/flags").read_text(), 16)
    except (OSError, ValueError):
        return True
    return bool(flags & 0x1)  # IFF_UP


def kernel_has_can() -> bool:
    """True when this kernel knows the CAN address family at all (errno 97 says it does not)."""
    family = getattr(socket, "AF_CAN", None)
    if family is None:
        return False
    try:
        socket.socket(family, socket.SOCK_RAW, socket.CAN_RAW).close()
    except OSError as err:
        return err.errno not in (errno.EAFNOSUPPORT, errno.EPROTONOSUPPORT)
    return True


# --------------------------------------------------------------------------------------------
# Running


@dataclass(frozen=True)
class SandboxResult:
    """What one sandbox run did.

    Attributes
    ----------
    returncode : int
        The command's exit status (128 + N when a signal N ended it).
    boot_s : float [s]
        From starting the kernel to vcan0 being up, just before the command starts.
    command_s : float [s]
        The command's own run time inside the sandbox.
    total_s : float [s]
        From starting the kernel to its exit.
    """

    returncode: int
    boot_s: float
    command_s: float
    total_s: float


def _under(path: Path, parent: Path) -> bool:
    try:
        path.resolve().relative_to(parent)
    except ValueError:
        return False
    return True


def _sandbox_env(base: Mapping[str, str]) -> dict[str, str]:
    """The caller's environment, with this Python's venv ``bin`` first on PATH."""
    env = {key: value for key, value in base.items() if _SHELL_NAME.match(key)}
    path = [p for p in env.get("PATH", os.defpath).split(":") if p]
    if sys.prefix != sys.base_prefix:
        # The venv's programs (python, pytest, abs-bench) must win over same-named ones
        # elsewhere, even when the caller never activated it.
        venv_bin = str(Path(sys.prefix) / "bin")
        path = [venv_bin, *(p for p in path if p != venv_bin)]
    # Root's sbin holds ip and insmod; an ordinary user's PATH may lack it.
    path += [p for p in ("/usr/local/sbin", "/usr/sbin", "/sbin") if p not in path]
    env["PATH"] = ":".join(path)
    env.setdefault("HOME", str(Path.home()))
    env[INSIDE_SANDBOX_ENV] = "1"
    return env


def env_file_text(env: Mapping[str, str]) -> str:
    """Shell text that exports ``env`` exactly (init sources it: no length limit, any bytes).

    Names that are not shell identifiers cannot be exported by ``sh`` and are left out.
    """
    return "".join(
        f"export {key}={shlex.quote(value)}\n"
        for key, value in env.items()
        if _SHELL_NAME.match(key)
    )


def init_script(
    kernel: Kernel,
    run_dir: Path,
    command: Sequence[str],
    cwd: Path,
    *,
    private_tmp: bool = True,
) -> str:
    """The ``/bin/sh`` init the sandbox kernel runs: set up, run ``command``, record, halt.

    The command's output goes to files in ``run_dir`` (on the host disk, which the caller
    relays while it grows); its exit status to ``run_dir/status``. A set-up failure writes
    ``run_dir/setup-error`` instead.
    """
    q = shlex.quote
    run = q(str(run_dir))
    lines = [
        "#!/bin/sh",
        f"# Generated by abs_bench.sandbox for one run in {run_dir}.",
        f"RUN={run}",
        'fail() { echo "$*" > "$RUN/setup-error"; halt -f; echo o > /proc/sysrq-trigger; exit 1; }',
        "mount -t proc proc /proc || fail 'mount /proc failed'",
        "mount -t sysfs sysfs /sys || fail 'mount /sys failed'",
        # devtmpfs is mounted on /dev by the kernel, without these two directories.
        "mkdir -p /dev/shm /dev/pts",
        # Without /dev/shm, multiprocessing.Queue() fails.
        "mount -t tmpfs -o mode=1777 tmpfs /dev/shm || fail 'mount /dev/shm failed'",
        "mount -t devpts devpts /dev/pts || fail 'mount /dev/pts failed'",
        "mount -t tmpfs -o mode=755 tmpfs /run || fail 'mount /run failed'",
    ]
    if private_tmp:
        lines.append("mount -t tmpfs -o mode=1777 tmpfs /tmp || fail 'mount /tmp failed'")
    for module in CAN_MODULES:
        path = q(str(kernel.modules / module))
        lines.append(f"insmod {path} || fail 'insmod {module} failed'")
    lines += [
        "ip link set up lo || fail 'ip link set up lo failed'",
        "ip link add dev vcan0 type vcan && ip link set up vcan0 || fail 'vcan0 set-up failed'",
        # Big default receive buffers: at full rate the default loses frames without an error.
        f"echo {RMEM_MAX_BYTES} > /proc/sys/net/core/rmem_max",
        f"echo {RMEM_DEFAULT_BYTES} > /proc/sys/net/core/rmem_default",
        "unset TERM HOME",
        '. "$RUN/env.sh" || fail "reading $RUN/env.sh failed"',
        f"cd {q(str(cwd))} || fail 'cannot cd into {q(str(cwd))[1:-1]}'",
        'date +%s.%N > "$RUN/started"',
        " ".join(q(word) for word in command)
        + ' </dev/null >"$RUN/stdout" 2>"$RUN/stderr"',
        'echo $? > "$RUN/status.new" && mv "$RUN/status.new" "$RUN/status"',
        'date +%s.%N > "$RUN/finished"',
        "sync",
        # If halt is missing the kernel panics when init ends: the status is written already.
        "halt -f",
        "echo o > /proc/sysrq-trigger",
        "",
    ]
    return "\n".join(lines)


def _read_float(path: Path) -> float | None:
    try:
        return float(path.read_text().strip())
    except (OSError, ValueError):
        return None


class _Relay:
    """Copies what a growing file gained since the last call to a binary stream."""

    def __init__(self, source: Path, sink: BinaryIO) -> None:
        self._source = source
        self._sink = sink
        self._offset = 0

    def pump(self) -> None:
        try:
            with open(self._source, "rb") as handle:
                handle.seek(self._offset)
                chunk = handle.read()
        except FileNotFoundError:
            return
        if chunk:
            self._offset += len(chunk)
            self._sink.write(chunk)
            self._sink.flush()


def _boot_failure(run_dir: Path, console: Path, returncode: int) -> str:
    setup_error = run_dir / "setup-error"
    if setup_error.is_file():
        return f"the sandbox's set-up failed: {setup_error.read_text().strip()}"
    text = ""
    with contextlib.suppress(OSError):
        text = console.read_text(errors="replace") + (run_dir / "kernel-stderr").read_text(
            errors="replace"
        )
    interesting = [
        line.strip()
        for line in text.splitlines()
        if any(k in line for k in ("init", "panic", "Panic", "failed", "error", "Error"))
    ]
    detail = interesting[-1] if interesting else f"kernel exit status {returncode}"
    return f"the sandbox kernel did not run the command ({detail}); kernel log: {console}"


@contextlib.contextmanager
def _claim_cpu() -> Iterator[int]:
    """A CPU of its own for one sandbox, held while it runs.

    Pinned to one CPU the kernel's two vCPUs' slow wake-ups vanish (2-10x faster, PLATFORM.md);
    but the sandbox kernel runs its processes on that one CPU, so two sandboxes pinned to the
    same CPU each run at half speed (measured: a busy loop took 1.97x as long), while on two
    CPUs they run side by side. Each sandbox therefore takes the first free CPU (a lock file per
    CPU under the cache, highest CPU first: CPU 0 is where the host does most of its own work)
    and shares one only when every allowed CPU already has a sandbox.
    """
    cpus = sorted(os.sched_getaffinity(0), reverse=True)
    locks = cache_dir() / "cpus"
    locks.mkdir(parents=True, exist_ok=True)
    for cpu in cpus:
        handle = open(locks / f"cpu{cpu}.lock", "w")  # noqa: SIM115 - held across the yield
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        try:
            yield cpu
        finally:
            handle.close()  # releases the lock
        return
    yield cpus[0]


def run(
    command: Sequence[str],
    *,
    cwd: Path | None = None,
    env: Mapping[str, str] | None = None,
    stdout: BinaryIO | None = None,
    stderr: BinaryIO | None = None,
    timeout_s: float | None = None,
    memory_mib: int = 1024,
    keep_run_dir: bool = False,
    kernel: Kernel | None = None,
    log: Callable[[str], None] | None = None,
    seccomp: bool | None = None,
) -> SandboxResult:
    """Run ``command`` inside a fresh sandbox kernel with vcan0 up; relay its output.

    Parameters
    ----------
    command : sequence of str
        Program and arguments; the program is looked up on the host with the PATH it will get.
    cwd : Path or None
        Working directory inside (the host path, as the root is the host's); default the
        current one.
    env : mapping or None
        The command's environment; default this process's. The project's venv ``bin`` comes
        first on PATH and ``ABS_BENCH_IN_SANDBOX=1`` is added.
    stdout, stderr : binary streams or None
        Where the command's output is relayed as it grows; default this process's.
    timeout_s : float or None [s]
        Stop the kernel after this long, raising :class:`BenchError`.
    memory_mib : int > 0 [MiB]
        The sandbox's memory.
    keep_run_dir : bool
        Keep the run directory (init script, outputs, kernel log) afterwards.
    kernel : Kernel or None
        An already provisioned kernel; default :func:`provision`.
    log : callable or None
        Receives provisioning progress lines.
    seccomp : bool or None
        Boot with ``seccomp=on``; None: as :func:`seccomp_wanted` says.

    Returns
    -------
    SandboxResult

    Raises
    ------
    BenchError
        Host unsupported, provisioning failed, the command is not found, the kernel failed to
        run it, or the timeout expired.
    """
    if not command:
        raise BenchError("no command given to run inside the sandbox")
    problem = platform_problem()
    if problem is not None:
        raise BenchError(problem)
    kernel = kernel or provision(log=log)
    cwd = (cwd or Path.cwd()).absolute()
    env_out = _sandbox_env(os.environ if env is None else env)
    program = command[0]
    resolved = program if "/" in program else shutil.which(program, path=env_out["PATH"])
    if resolved is None or not os.access(resolved, os.X_OK):
        raise BenchError(f"command not found for the sandbox: {program}")
    argv = [str(Path(resolved).absolute()) if "/" in resolved else resolved, *command[1:]]

    runs = cache_dir() / "runs"
    runs.mkdir(parents=True, exist_ok=True)
    run_dir = make_scratch_directory("run-", runs)
    if any(ch.isspace() for ch in str(run_dir)):
        raise BenchError(f"the sandbox directory must not contain whitespace: {run_dir}")
    # The sandbox's own /tmp hides the host's; where the command, its files or a path among its
    # arguments (``--out /tmp/run``, ``--out=/tmp/run``) lie under the host's /tmp, it has to
    # stay visible, or what the command writes there would vanish with the sandbox.
    tmp = Path("/tmp").resolve()
    places = [cwd, run_dir, Path(argv[0]), Path(sys.prefix), kernel.binary]
    places += [Path(arg.partition("=")[2] or arg) for arg in argv[1:] if "/" in arg]
    private_tmp = not any(_under(p, tmp) for p in places)
    (run_dir / "env.sh").write_text(env_file_text(env_out))
    init = run_dir / "init"
    init.write_text(init_script(kernel, run_dir, argv, cwd, private_tmp=private_tmp))
    init.chmod(0o755)
    console = run_dir / "console.log"
    relays = [
        _Relay(run_dir / "stdout", stdout or sys.stdout.buffer),
        _Relay(run_dir / "stderr", stderr or sys.stderr.buffer),
    ]
    use_seccomp = seccomp_wanted() if seccomp is None else seccomp
    cpu_claim = contextlib.ExitStack()
    cpu = cpu_claim.enter_context(_claim_cpu())
    boot_command = [
        which_program("taskset") or "taskset", "-c", str(cpu),
        str(kernel.binary),
        f"mem={memory_mib}M", "rootfstype=hostfs", "rw", f"init={init}",
        "con=null", "con0=fd:0,fd:1", "quiet",
        *(["seccomp=on"] if use_seccomp else []),
    ]
    start = time.time()
    with cpu_claim, open(console, "wb") as console_out, \
            open(run_dir / "kernel-stderr", "wb") as kernel_err:
        # An open standard input is a must: with it closed the kernel cannot start init.
        proc = subprocess.Popen(
            boot_command,
            stdin=subprocess.DEVNULL,
            stdout=console_out,
            stderr=kernel_err,
            start_new_session=True,
        )
        try:
            while proc.poll() is None:
                for relay in relays:
                    relay.pump()
                if timeout_s is not None and time.time() - start > timeout_s:
                    raise BenchError(
                        f"the sandbox command did not finish within {timeout_s:g} s: "
                        f"{shlex.join(command)}"
                    )
                time.sleep(0.02)
        finally:
            if proc.poll() is None:
                _stop(proc)
                # Stopped early (timeout, Ctrl-C): its output was relayed already.
                if not keep_run_dir:
                    shutil.rmtree(run_dir, ignore_errors=True)
    end = time.time()
    for relay in relays:
        relay.pump()
    status = _read_float(run_dir / "status")
    if status is None and use_seccomp and seccomp is None and not (run_dir / "started").exists():
        # seccomp=on is the default because it is faster; a host where it cannot boot still
        # gets a sandbox, the slower ptrace one.
        (log or (lambda line: print(line, file=sys.stderr)))(
            "the sandbox kernel did not start its command with seccomp=on; booting it again "
            f"with ptrace (set {SECCOMP_ENV}=off to skip this)")
        shutil.rmtree(run_dir, ignore_errors=True)
        return run(command, cwd=cwd, env=env, stdout=stdout, stderr=stderr, timeout_s=timeout_s,
                   memory_mib=memory_mib, keep_run_dir=keep_run_dir, kernel=kernel, log=log,
                   seccomp=False)
    if status is None:
        message = _boot_failure(run_dir, console, proc.returncode)
        raise BenchError(f"{message} (run directory kept: {run_dir})")
    started = _read_float(run_dir / "started") or start
    finished = _read_float(run_dir / "finished") or end
    if not keep_run_dir:
        shutil.rmtree(run_dir, ignore_errors=True)
    return SandboxResult(
        returncode=int(status),
        boot_s=started - start,
        command_s=finished - started,
        total_s=end - start,
    )


#: The channel a command run again in the sandbox is told to use: the one the init script
#: brings up (:func:`init_script`).
SANDBOX_BUS = "socketcan:vcan0"


def rerun_inside(
    command_line: Sequence[str],
    *,
    timeout_s: float | None = None,
    log: Callable[[str], None] | None = None,
) -> int:
    """Run ``abs-bench COMMAND_LINE`` again inside a sandbox, on its vcan0: its exit status.

    A command that needs a bus where the kernel has no CAN comes here. It runs in this working
    directory, so relative paths mean the same inside; the ``--bus`` added last overrides the
    one the user gave (argparse keeps an option's last value).

    Parameters
    ----------
    command_line : sequence of str
        The ``abs-bench`` arguments as the user gave them (``args.command_line``).
    timeout_s : float or None [s]
        As for :func:`run`.
    log : callable or None
        As for :func:`run`: provisioning progress lines.

    Returns
    -------
    int
        The command's exit status inside the sandbox.
    """
    argv = [sys.executable, "-m", "abs_bench.cli", *command_line, "--bus", SANDBOX_BUS]
    return run(argv, timeout_s=timeout_s, log=log).returncode


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """End the kernel we started, with its helper processes (its own session)."""
    for sig, wait_s in ((15, 2.0), (9, 5.0)):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, sig)
        try:
            proc.wait(wait_s)
            return
        except subprocess.TimeoutExpired:
            continue
