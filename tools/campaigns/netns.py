"""A CAN bus of the worker's own: a network namespace with its own vcan0, per worker thread.

Two workers that both run ``abs-ecu`` and ``abs-plant`` on "vcan0" must not hear each other's
frames. A network namespace gives each its own interfaces: inside one, ``vcan0`` is a vcan of
its own, with its own gateway rules and queueing disciplines (``/work/notes``' kernel probe,
section 4: a frame sent in one namespace reaches none of the others).

The namespace is the calling **thread**'s: Linux keeps the network namespace per thread, so
``unshare(CLONE_NEWNET)`` moves only the thread that asks, and every process it starts (the
nodes, ``ip``) and every socket it opens are in the new one. A Dask worker runs its tasks in
the same thread of its pool each time, so the namespace is made on the first run and kept for
the next. It needs root (``CAP_SYS_ADMIN``) and a kernel with vcan: the sandbox's, or an
ordinary Linux with the module.
"""

from __future__ import annotations

import contextlib
import ctypes
import errno
import os
import subprocess
import threading
from pathlib import Path

from abs_bench.errors import BenchError
from abs_bench.sandbox import RMEM_DEFAULT_BYTES, RMEM_MAX_BYTES
from abs_bench.sandbox.kernel import which_program

#: From <sched.h>.
CLONE_NEWNET = 0x40000000
CHANNEL = "vcan0"

_thread = threading.local()


class PrivateBusError(BenchError, OSError):
    """The worker's own bus cannot be made here."""


def _ip(*args: str) -> None:
    program = which_program("ip")
    if program is None:
        raise PrivateBusError("Expected the ip command (Debian: iproute2) to make the worker's "
                              "vcan0, but it is not installed.")
    done = subprocess.run([program, *args], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise PrivateBusError(f"Expected `ip {' '.join(args)}` to make the worker's own "
                              f"{CHANNEL}, but it failed: {done.stderr.strip() or done.returncode}"
                              " (a private bus needs root and a kernel with vcan)")


def enter_private_bus() -> None:
    """Move this thread into a network namespace of its own with ``vcan0`` up (once a thread).

    Raises
    ------
    PrivateBusError
        No permission, or no vcan in this kernel; the thread keeps the reason and raises it
        again on the next call rather than trying once more.
    """
    failure = getattr(_thread, "failure", None)
    if failure is not None:
        raise PrivateBusError(failure)
    if getattr(_thread, "ready", False):
        return
    try:
        _make_private_bus()
    except PrivateBusError as err:
        _thread.failure = str(err)
        raise
    _thread.ready = True


def _make_private_bus() -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.unshare(CLONE_NEWNET) != 0:
        code = ctypes.get_errno()
        raise PrivateBusError(f"Expected to make a network namespace for the worker's own "
                              f"{CHANNEL}, but unshare failed: {os.strerror(code)}"
                              + (" (needs root)" if code == errno.EPERM else ""))
    _ip("link", "set", "up", "lo")
    _ip("link", "add", "dev", CHANNEL, "type", "vcan")
    _ip("link", "set", "up", CHANNEL)
    # Receive buffers are the namespace's own settings: raise them as the sandbox does for its
    # vcan0 (the default loses frames at full rate without a word). Best effort: the nodes also
    # ask for big buffers on their own sockets.
    for name, value in (("rmem_max", RMEM_MAX_BYTES), ("rmem_default", RMEM_DEFAULT_BYTES)):
        with contextlib.suppress(OSError):
            Path(f"/proc/sys/net/core/{name}").write_text(str(value))


def namespace_id() -> int:
    """The inode of this thread's network namespace (two threads share a bus iff equal)."""
    return os.stat("/proc/thread-self/ns/net").st_ino
