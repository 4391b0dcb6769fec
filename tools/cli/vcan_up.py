"""``abs-bench vcan-up``: bring up a virtual CAN interface on an ordinary Linux.

Does what python-can's own CI does (``modprobe vcan; ip link add dev vcan0 type vcan; ip link set
up vcan0``), does nothing when the interface is up already, and says plainly why it cannot where
it cannot: a kernel without CAN (then ``abs-bench sandbox`` is the way), no root, no module.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
from pathlib import Path
from typing import Any

from abs_bench import sandbox
from abs_bench.errors import BenchError

_IFNAME = re.compile(r"^[A-Za-z0-9_.-]{1,15}$")


def _run(command: list[str]) -> str | None:
    """None on success, else what the command said."""
    try:
        done = subprocess.run(command, capture_output=True, text=True, check=False)
    except OSError as err:
        return str(err)
    if done.returncode == 0:
        return None
    return (done.stderr.strip() or done.stdout.strip() or f"exit status {done.returncode}").replace(
        "\n", " | "
    )


def bring_up(channel: str = "vcan0") -> str:
    """Bring ``channel`` up as a vcan interface; returns what was done, in one line.

    Raises
    ------
    BenchError
        Saying why it cannot be done here and what to do instead.
    """
    if not _IFNAME.match(channel):
        raise BenchError(f"expected an interface name such as vcan0, but got {channel!r}")
    if sandbox.vcan_available(channel):
        return f"{channel} is already up"
    if not sandbox.kernel_has_can() and not sandbox.inside_sandbox():
        # Without CONFIG_CAN, modprobe has nothing to load; the kernel itself must change.
        modules = Path(f"/lib/modules/{os.uname().release}")
        if not (modules / "kernel/drivers/net/can/vcan.ko").exists() and not any(
            modules.glob("kernel/drivers/net/can/vcan.ko*")
        ):
            raise BenchError(
                "this kernel has no SocketCAN (AF_CAN is not supported and no vcan module is "
                f"installed for {os.uname().release}); run the bus inside User-Mode Linux "
                "instead: abs-bench sandbox -- CMD"
            )
    if os.geteuid() != 0:
        raise BenchError(f"bringing up {channel} needs root: sudo abs-bench vcan-up")
    link_exists = Path(f"/sys/class/net/{channel}").exists()
    if not link_exists:
        failure = _run(["modprobe", "vcan"])
        if failure is not None and not sandbox.kernel_has_can():
            raise BenchError(
                f"modprobe vcan failed ({failure}); on Ubuntu install "
                f"linux-modules-extra-{os.uname().release}, or use abs-bench sandbox -- CMD"
            )
        failure = _run(["ip", "link", "add", "dev", channel, "type", "vcan"])
        if failure is not None:
            raise BenchError(f"ip link add dev {channel} type vcan failed: {failure}")
    failure = _run(["ip", "link", "set", "up", channel])
    if failure is not None:
        raise BenchError(f"ip link set up {channel} failed: {failure}")
    if not sandbox.vcan_available(channel):
        raise BenchError(f"{channel} was set up but a CAN socket still cannot bind to it")
    return f"{channel} is up" + (" (it existed, was down)" if link_exists else "")


def _do_vcan_up(args: argparse.Namespace) -> int:
    print(bring_up(args.channel))
    return 0


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``vcan-up`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "vcan-up",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help=help_line,
    )
    parser.add_argument(
        "--channel", default="vcan0", help="the interface to bring up (default vcan0)"
    )
    parser.set_defaults(func=_do_vcan_up)
