"""Scratch directories that name their owner, so the next start reclaims what a killed one left.

A command that needs room for files nobody keeps (a sweep's faulted run, the fault campaign's
logs, a benchmark's nodes) makes a directory with :func:`scratch_directory` and removes it when
done. A process killed with SIGKILL removes nothing, so the name says who owns it:
``<prefix><pid>-<start>-<scope>-<random>``, the owner's process ID and its start time (clock
ticks after boot, ``/proc/<pid>/stat``), which together tell a live owner from a dead one whose
ID was taken again, and the scope those numbers mean something in: a digest of the kernel's
boot ID and the PID namespace (the sandbox's kernel, a container, see the same directories with
other process IDs). Every new scratch directory first removes the stale ones with its prefix in
its parent: those of this user, made in this scope, whose owner is gone. Nothing else is
touched: a directory of a live process, of another scope or user, or whose name does not
parse stays.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path


def _start_ticks(pid: int) -> int | None:
    """The start time of process ``pid`` [clock ticks after boot], None if there is none."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text(encoding="ascii", errors="replace")
    except OSError:
        return None
    # The command name (field 2) is in parentheses and may hold anything: count after it.
    fields = text[text.rfind(")") + 2:].split()
    try:
        return int(fields[19])  # field 22 of the whole line
    except (IndexError, ValueError):
        return None


@functools.cache
def _scope() -> str:
    """Where process IDs mean what they say here: the kernel's boot and the PID namespace."""
    try:
        boot = Path("/proc/sys/kernel/random/boot_id").read_text(encoding="ascii").strip()
        namespace = os.readlink("/proc/self/ns/pid")
    except OSError:
        boot, namespace = "unknown", "unknown"
    return hashlib.sha256(f"{boot} {namespace}".encode()).hexdigest()[:8]


def _owner_tag() -> str:
    pid = os.getpid()
    return f"{pid}-{_start_ticks(pid) or 0}-{_scope()}"


def _is_stale(name: str, prefix: str) -> bool:
    match = re.fullmatch(re.escape(prefix) + r"(\d+)-(\d+)-([0-9a-f]{8})-.+", name)
    if match is None or match.group(3) != _scope():
        return False
    pid, start = int(match.group(1)), int(match.group(2))
    return _start_ticks(pid) != start


def reclaim_stale(parent: Path, prefix: str) -> list[Path]:
    """Remove the stale scratch directories ``parent/<prefix>…`` (module docstring).

    Returns
    -------
    list of Path
        The directories removed.
    """
    removed: list[Path] = []
    try:
        entries = list(os.scandir(parent))
    except OSError:
        return removed
    me = os.geteuid()
    for entry in entries:
        if not entry.name.startswith(prefix) or not _is_stale(entry.name, prefix):
            continue
        try:
            info = entry.stat(follow_symlinks=False)
        except OSError:
            continue
        if not stat.S_ISDIR(info.st_mode) or info.st_uid != me:
            continue
        shutil.rmtree(entry.path, ignore_errors=True)
        removed.append(Path(entry.path))
    return removed


def make_scratch_directory(prefix: str, parent: str | Path | None = None) -> Path:
    """A new scratch directory named for this process (module docstring), stale ones of the
    same prefix reclaimed first; the caller removes it (see :func:`scratch_directory`)."""
    where = Path(parent if parent is not None else tempfile.gettempdir())
    reclaim_stale(where, prefix)
    return Path(tempfile.mkdtemp(prefix=f"{prefix}{_owner_tag()}-", dir=where))


@contextlib.contextmanager
def scratch_directory(prefix: str, parent: str | Path | None = None) -> Iterator[Path]:
    """:func:`make_scratch_directory`, removed with everything in it when the block ends."""
    path = make_scratch_directory(prefix, parent)
    try:
        yield path
    finally:
        shutil.rmtree(path, ignore_errors=True)
