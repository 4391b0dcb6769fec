"""Provisioning the sandbox's kernel: Debian unstable's User-Mode Linux in a private cache.

Fetches ``user-mode-linux`` and the C library of its suite with ``apt-get download`` against
private apt lists (``Dir::Etc::SourceList``, ``Dir::State::Lists`` and ``Dir::Cache`` all point
into the cache directory), so the system's apt state is never touched; unpacks them with
``dpkg -x`` and writes the private loader into a copy of ``linux.uml`` with ``patchelf``. Host
packages the sandbox needs are installed with apt-get when root, and named when not.
``/work/shared/PLATFORM.md`` records why each step is there. :mod:`abs_bench.sandbox` is the
interface; this module is its first half.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import platform
import shutil
import subprocess
import sys
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from abs_bench.errors import BenchError

#: Overrides the cache directory the kernel is provisioned into.
SANDBOX_DIR_ENV = "ABS_BENCH_SANDBOX_DIR"

#: Overrides the Debian mirror the kernel is fetched from (a snapshot.debian.org URL pins a date).
MIRROR_ENV = "ABS_BENCH_DEBIAN_MIRROR"
DEFAULT_MIRROR = "http://deb.debian.org/debian"
#: Only unstable's kernel boots on CPUs with a large XSAVE state (AMX): bookworm's and trixie's
#: die with "ptrace set fp regs failed" right after starting init (PLATFORM.md).
SUITE = "unstable"
DEBIAN_KEYRING = Path("/usr/share/keyrings/debian-archive-keyring.gpg")

#: Host programs the sandbox needs, with the Debian package providing each. ``insmod``/``ip`` run
#: inside the sandbox from the host's disk; ``patchelf`` rewrites the kernel's loader once;
#: can-utils gives users ``candump``/``cansend`` beside the bench inside the same kernel.
HOST_PROGRAMS: dict[str, str] = {
    "insmod": "kmod",
    "ip": "iproute2",
    "patchelf": "patchelf",
    "candump": "can-utils",
    "cansend": "can-utils",
    "cangw": "can-utils",
    "cangen": "can-utils",
    "tc": "iproute2",
    "taskset": "util-linux",
    "dpkg": "dpkg",
    "apt-get": "apt",
}

#: Loaded in this order: each needs the one before (modprobe cannot resolve them, as the host has
#: no /lib/modules for this kernel).
CAN_MODULES: tuple[str, ...] = (
    "net/can/can.ko",
    "net/can/can-raw.ko",
    "drivers/net/can/dev/can-dev.ko",
    "drivers/net/can/vcan.ko",
    # The hostile bus (abs_bench.faults.link): vxcan pairs (needs can-dev), the kernel's CAN
    # gateway (needs can), and the qdiscs and filter that make seeded per-message netem
    # (no dependencies, modules.dep says).
    "drivers/net/can/vxcan.ko",
    "net/can/can-gw.ko",
    "net/sched/sch_prio.ko",
    "net/sched/sch_netem.ko",
    "net/sched/cls_basic.ko",
    "net/sched/em_canid.ko",
)

# Bumped whenever the cache layout changes, so an old cache is provisioned again.
_LAYOUT_VERSION = 1
_STAMP_NAME = "provisioned.json"


def cache_dir() -> Path:
    """The directory the sandbox lives in: ``$ABS_BENCH_SANDBOX_DIR`` or the user's cache."""
    configured = os.environ.get(SANDBOX_DIR_ENV)
    if configured:
        return Path(configured).expanduser().absolute()
    return Path.home() / ".cache" / "abs-can-bench" / "uml"


# --------------------------------------------------------------------------------------------
# Host checks


def platform_problem() -> str | None:
    """Why this host cannot run the sandbox at all, or None when it can."""
    if sys.platform != "linux":
        return f"the sandbox needs Linux (User-Mode Linux), but this is {platform.system()}"
    machine = platform.machine()
    if machine not in ("x86_64", "amd64"):
        return f"the sandbox needs an x86_64 host (Debian's user-mode-linux), but this is {machine}"
    return None


def missing_host_packages() -> list[str]:
    """Debian packages whose programs (or keyring) the sandbox needs and this host lacks."""
    missing = {package for program, package in HOST_PROGRAMS.items() if not which_program(program)}
    if not DEBIAN_KEYRING.is_file():
        missing.add("debian-archive-keyring")
    return sorted(missing)


def which_program(program: str) -> str | None:
    # Root's programs live in sbin, which an ordinary user's PATH may lack.
    path = os.environ.get("PATH", os.defpath) + ":/usr/local/sbin:/usr/sbin:/sbin"
    return shutil.which(program, path=path)


def _is_root() -> bool:
    return os.geteuid() == 0


def ensure_host_packages(log: Callable[[str], None] | None = None) -> None:
    """Install :func:`missing_host_packages` when root on Debian; else say what is missing.

    Raises
    ------
    BenchError
        Not Linux/x86_64, not Debian-family, not root while packages are missing, or apt failed.
    """
    problem = platform_problem()
    if problem is not None:
        raise BenchError(problem)
    missing = missing_host_packages()
    if not missing:
        return
    names = " ".join(missing)
    if not which_program("apt-get") or not which_program("dpkg"):
        raise BenchError(
            "the sandbox is provisioned with apt-get and dpkg (Debian-family Linux), which this "
            f"host lacks; it also needs the programs of: {names}"
        )
    if not _is_root():
        raise BenchError(
            f"the sandbox needs these Debian packages, missing here: {names} "
            f"(install them as root: apt-get install {names})"
        )
    if log is not None:
        log(f"installing host packages: {names}")
    command = ["apt-get", "install", "-y", "-q", "--no-install-recommends", *missing]
    env = {**os.environ, "DEBIAN_FRONTEND": "noninteractive"}
    if _run_quiet(command, env=env) is not None:
        # A fresh machine may have no package lists yet.
        _run_step("apt-get update (system lists)", ["apt-get", "update", "-q"], env=env)
        _run_step(f"apt-get install {names}", command, env=env)


def _run_quiet(
    command: Sequence[str], *, env: Mapping[str, str] | None = None, cwd: Path | None = None
) -> str | None:
    """Run a command; None when it succeeded, else the last lines it printed."""
    try:
        done = subprocess.run(
            list(command),
            env=None if env is None else dict(env),
            cwd=cwd,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            check=False,
        )
    except OSError as err:
        return str(err)
    if done.returncode == 0:
        return None
    text = (done.stderr.strip() or done.stdout.strip() or f"exit status {done.returncode}")
    return " | ".join(text.splitlines()[-3:])


def _run_step(
    step: str,
    command: Sequence[str],
    *,
    env: Mapping[str, str] | None = None,
    cwd: Path | None = None,
) -> None:
    failure = _run_quiet(command, env=env, cwd=cwd)
    if failure is not None:
        raise BenchError(f"sandbox provisioning failed at step '{step}': {failure}")


# --------------------------------------------------------------------------------------------
# Provisioning


@dataclass(frozen=True)
class Kernel:
    """A provisioned User-Mode Linux kernel.

    Attributes
    ----------
    binary : Path
        ``linux.uml`` patched to load the private C library.
    modules : Path
        Its ``.../modules/<version>/kernel`` directory holding the CAN modules.
    package_version : str
        The ``user-mode-linux`` package version, e.g. ``7.2um1``.
    libc_version : str
        The ``libc6`` package version it runs on.
    """

    binary: Path
    modules: Path
    package_version: str
    libc_version: str


def provisioned_kernel(directory: Path | None = None) -> Kernel | None:
    """The kernel already provisioned in ``directory`` (default :func:`cache_dir`), or None."""
    directory = directory or cache_dir()
    try:
        stamp = json.loads((directory / _STAMP_NAME).read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(stamp, dict) or stamp.get("layout") != _LAYOUT_VERSION:
        return None
    kernel = Kernel(
        binary=directory / "linux",
        modules=directory / str(stamp.get("modules", "")),
        package_version=str(stamp.get("user-mode-linux")),
        libc_version=str(stamp.get("libc6")),
    )
    if not os.access(kernel.binary, os.X_OK):
        return None
    if not all((kernel.modules / module).is_file() for module in CAN_MODULES):
        return None
    return kernel


@contextlib.contextmanager
def _locked(directory: Path) -> Iterator[None]:
    """Hold an exclusive lock on ``directory`` (two first runs must not provision at once)."""
    directory.mkdir(parents=True, exist_ok=True)
    with open(directory / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)


def provision(
    directory: Path | None = None, log: Callable[[str], None] | None = None
) -> Kernel:
    """Make sure a bootable kernel sits in ``directory``; fetch and prepare it the first time.

    Idempotent and safe to call from several processes at once. The system's apt state is not
    touched: lists, caches and the downloaded packages are all private to ``directory``.

    Parameters
    ----------
    directory : Path or None
        The cache directory; default :func:`cache_dir`.
    log : callable or None
        Called with one line per provisioning step (not called when already provisioned).

    Raises
    ------
    BenchError
        Saying which step failed and why.
    """
    directory = (directory or cache_dir()).absolute()
    kernel = provisioned_kernel(directory)
    if kernel is not None:
        return kernel
    ensure_host_packages(log)
    with _locked(directory):
        kernel = provisioned_kernel(directory)  # another process may have finished meanwhile
        if kernel is not None:
            return kernel
        return _provision_locked(directory, log or (lambda _line: None))


def _apt_options(apt_dir: Path) -> list[str]:
    return [
        "-o", f"Dir::Etc::SourceList={apt_dir / 'sources.list'}",
        "-o", "Dir::Etc::SourceParts=/dev/null",
        "-o", f"Dir::State::Lists={apt_dir / 'lists'}",
        "-o", f"Dir::Cache={apt_dir / 'cache'}",
        "-o", "Dir::Cache::pkgcache=",
        "-o", "Dir::Cache::srcpkgcache=",
        # The private directories are root's; apt's unprivileged _apt user could not write them.
        "-o", "APT::Sandbox::User=root",
        # System hooks that refresh caches derived from the system's own lists have no business
        # running after an update of these private lists.
        "-c", str(apt_dir / "apt.conf"),
    ]


def _provision_locked(directory: Path, log: Callable[[str], None]) -> Kernel:
    apt_dir = directory / "apt"
    for sub in ("lists/partial", "cache/archives/partial"):
        (apt_dir / sub).mkdir(parents=True, exist_ok=True)
    mirror = os.environ.get(MIRROR_ENV, DEFAULT_MIRROR)
    (apt_dir / "sources.list").write_text(
        f"deb [signed-by={DEBIAN_KEYRING}] {mirror} {SUITE} main\n"
    )
    (apt_dir / "apt.conf").write_text(
        "#clear APT::Update::Post-Invoke;\n"
        "#clear APT::Update::Post-Invoke-Success;\n"
        "#clear DPkg::Post-Invoke;\n"
    )
    options = _apt_options(apt_dir)
    env = {**os.environ, "LC_ALL": "C", "DEBIAN_FRONTEND": "noninteractive"}

    log(f"fetching Debian {SUITE} package lists from {mirror} (private to {apt_dir})")
    _run_step(f"apt-get update ({SUITE} lists)", ["apt-get", *options, "-q", "update"], env=env)

    debs = directory / "debs"
    shutil.rmtree(debs, ignore_errors=True)
    debs.mkdir()
    log(f"downloading user-mode-linux and libc6 from {SUITE}")
    _run_step(
        "apt-get download user-mode-linux libc6",
        ["apt-get", *options, "-q", "download", "user-mode-linux", "libc6"],
        env=env,
        cwd=debs,
    )
    versions: dict[str, str] = {}
    for deb in sorted(debs.glob("*.deb")):
        versions[deb.name.split("_", 1)[0]] = deb.name.split("_")[1].replace("%3a", ":")
    for package in ("user-mode-linux", "libc6"):
        if package not in versions:
            raise BenchError(
                f"sandbox provisioning failed at step 'apt-get download': no {package} .deb "
                f"arrived in {debs}"
            )

    root = directory / "root"
    staging = directory / "root.new"
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir()
    for deb in sorted(debs.glob("*.deb")):
        log(f"unpacking {deb.name}")
        _run_step(f"dpkg -x {deb.name}", ["dpkg", "-x", str(deb), str(staging)])
    shutil.rmtree(root, ignore_errors=True)
    staging.rename(root)
    shutil.rmtree(debs, ignore_errors=True)  # 37 MB the unpacked tree already holds

    loader = root / "usr/lib64/ld-linux-x86-64.so.2"
    libdir = root / "usr/lib/x86_64-linux-gnu"
    _check_libraries(root / "usr/bin/linux.uml", libdir)
    # Through the private loader directly the kernel fails ("Too few physical memory"): the
    # loader maps it too high. A copy with the loader and library path written into it works.
    binary = directory / "linux"
    patched = directory / "linux.new"
    shutil.copyfile(root / "usr/bin/linux.uml", patched)
    patched.chmod(0o755)
    log("pointing linux.uml at its own C library (patchelf)")
    _run_step(
        "patchelf",
        [
            which_program("patchelf") or "patchelf",
            "--set-interpreter", str(loader),
            "--set-rpath", str(libdir),
            str(patched),
        ],
    )
    _run_step("linux --version", [str(patched), "--version"])
    patched.rename(binary)

    module_dirs = sorted((root / "usr/lib/uml/modules").glob("*/kernel"))
    if len(module_dirs) != 1:
        raise BenchError(
            "sandbox provisioning failed at step 'find modules': expected one "
            f"usr/lib/uml/modules/<version>/kernel in {root}, found {len(module_dirs)}"
        )
    modules = module_dirs[0]
    for module in CAN_MODULES:
        if not (modules / module).is_file():
            raise BenchError(
                f"sandbox provisioning failed at step 'find modules': {module} is missing "
                f"from {modules}"
            )
    stamp = {
        "layout": _LAYOUT_VERSION,
        "user-mode-linux": versions["user-mode-linux"],
        "libc6": versions["libc6"],
        "modules": str(modules.relative_to(directory)),
        "mirror": mirror,
    }
    (directory / f"{_STAMP_NAME}.new").write_text(json.dumps(stamp, indent=2) + "\n")
    (directory / f"{_STAMP_NAME}.new").rename(directory / _STAMP_NAME)
    kernel = provisioned_kernel(directory)
    if kernel is None:  # pragma: no cover - the checks above are the same ones
        raise BenchError(f"sandbox provisioning failed at step 'final check' in {directory}")
    log(f"sandbox ready: user-mode-linux {kernel.package_version} in {directory}")
    return kernel


def _check_libraries(binary: Path, libdir: Path) -> None:
    """Fail early, naming the library, when the kernel needs one its libc package lacks."""
    try:
        dynamic = subprocess.run(
            ["readelf", "-d", str(binary)], capture_output=True, text=True, check=True
        ).stdout
    except (OSError, subprocess.CalledProcessError):
        return  # binutils is optional: the --version run below catches the same problem
    for line in dynamic.splitlines():
        if "(NEEDED)" in line and "[" in line:
            library = line.rsplit("[", 1)[1].rstrip("]")
            if not (libdir / library).exists():
                raise BenchError(
                    f"sandbox provisioning failed at step 'check libraries': linux.uml needs "
                    f"{library}, which is not in {libdir}"
                )
