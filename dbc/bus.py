"""Opening CAN buses the way python-can users expect.

Interface and channel come, in this order, from explicit arguments, python-can's own
configuration (the ``CAN_INTERFACE``/``CAN_CHANNEL`` environment variables and its config
files), and finally this project's default, ``socketcan`` on ``vcan0``. Any interface python-can
knows works without code changes. SocketCAN receive buffers are enlarged, because the kernel's
default buffer silently drops frames at the bench's rates (vcan reports no error when it does).
"""

from __future__ import annotations

import argparse
import socket
from typing import Any

import can
import can.cli

from abs_dbc.errors import BusOpenError

DEFAULT_INTERFACE = "socketcan"
DEFAULT_CHANNEL = "vcan0"

#: Receive buffer asked for on SocketCAN sockets [bytes]. At full rate python-can loses about
#: 16 % of frames with the default buffer and none with 8 MiB (measured, see PLATFORM.md).
RECEIVE_BUFFER_BYTES = 8 * 1024 * 1024

# Linux's SO_RCVBUFFORCE lets root exceed net.core.rmem_max; the socket module lacks the name.
_SO_RCVBUFFORCE = 33


def resolve_bus_config(
    interface: str | None = None, channel: str | None = None, **kwargs: Any
) -> dict[str, Any]:
    """Merge explicit settings with python-can's configuration and the project default.

    Parameters
    ----------
    interface : str or None
        A python-can interface name (``socketcan``, ``virtual``, ``udp_multicast`` …); None
        leaves it to python-can's configuration, then to ``socketcan``.
    channel : str or None
        The channel; None leaves it to the configuration, then to ``vcan0``.
    **kwargs
        Further bus arguments passed to :class:`can.Bus` unchanged.

    Returns
    -------
    dict
        Keyword arguments for :class:`can.Bus`, with ``interface`` and ``channel`` set.
    """
    given: dict[str, Any] = dict(kwargs)
    if interface is not None:
        given["interface"] = interface
    if channel is not None:
        given["channel"] = channel
    try:
        config = dict(can.util.load_config(config=given))
    except can.CanInterfaceNotImplementedError:
        if "interface" in given:
            raise BusOpenError(
                f"Expected a python-can interface name, but got {given['interface']!r}."
            ) from None
        config = dict(can.util.load_config(config={**given, "interface": DEFAULT_INTERFACE}))
    if config.get("channel") is None:
        config["channel"] = DEFAULT_CHANNEL
    return config


def enlarge_receive_buffer(bus: can.BusABC, size_bytes: int = RECEIVE_BUFFER_BYTES) -> int | None:
    """Give a SocketCAN bus a large kernel receive buffer; other interfaces are left alone.

    Returns
    -------
    int or None
        The buffer size the kernel reports afterwards [bytes], or None for a bus without a
        socket.
    """
    sock = getattr(bus, "socket", None)
    if not isinstance(sock, socket.socket):
        return None
    try:
        sock.setsockopt(socket.SOL_SOCKET, _SO_RCVBUFFORCE, size_bytes)
    except OSError:
        # Without CAP_NET_ADMIN the kernel caps SO_RCVBUF at net.core.rmem_max: take what it gives.
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size_bytes)
    return int(sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF))


def open_bus(interface: str | None = None, channel: str | None = None, **kwargs: Any) -> can.BusABC:
    """Open a bus (see :func:`resolve_bus_config`); use it with ``with``.

    Raises
    ------
    BusOpenError
        With one line saying which bus could not be opened, why, and what to do.
    """
    config = resolve_bus_config(interface, channel, **kwargs)
    try:
        bus = can.Bus(**config)
    except (can.CanError, OSError, ValueError, ImportError) as err:
        hint = ""
        if config.get("interface") == "socketcan":
            hint = (
                " Bring it up with `abs-bench vcan-up`, or run inside `abs-bench sandbox -- …`"
                " where the kernel has no CAN."
            )
        raise BusOpenError(
            f"Cannot open {config.get('interface')} bus on {config.get('channel')}: {err}.{hint}"
        ) from err
    enlarge_receive_buffer(bus)
    return bus


def add_bus_arguments(parser: argparse.ArgumentParser) -> None:
    """Add python-can's own bus options (``-i/--interface``, ``-c/--channel``, ``--bus-kwargs``)."""
    can.cli.add_bus_arguments(parser)


def bus_kwargs_from_args(args: argparse.Namespace) -> dict[str, Any]:
    """The bus settings a namespace filled by :func:`add_bus_arguments` carries."""
    kwargs: dict[str, Any] = {}
    for key in ("interface", "channel", "bitrate", "fd", "data_bitrate", "can_filters", "timing"):
        if key in args and getattr(args, key) is not None:
            kwargs[key] = getattr(args, key)
    if "bus_kwargs" in args and args.bus_kwargs:
        kwargs.update(args.bus_kwargs)
    return kwargs


def open_bus_from_args(args: argparse.Namespace) -> can.BusABC:
    """Open the bus described by command-line options added with :func:`add_bus_arguments`."""
    return open_bus(**bus_kwargs_from_args(args))
