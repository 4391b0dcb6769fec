"""``abs-pil-ecu``: the Cortex-M4 image live on the CAN bus, as an ECU process.

It starts ``qemu-system-arm`` with the live image (:func:`abs_bench.firmware.pil.build_image`
``live``; ``ecu/c/harness/abs_live.c`` says what the target does) and bridges the board's UART0
to the bus: the UART is a QEMU character device (a Unix socket in a scratch directory), every
frame received on the bus goes to it as an SLCAN line (``tIIILDD…\\r``), every SLCAN line the
target sends goes onto the bus. The target's control task runs from its own SysTick at the
control tick; this process only carries frames. Neither side reads the other's clock.

QEMU runs with ``-icount shift=6,align=on``: each instruction advances the virtual clock by
64 ns (a 15.6 MHz core, so a 1 ms tick holds 15 625 instructions), and ``align`` holds the
virtual clock to the wall clock where the host runs the guest faster than that. So the target's
SysTick paces in real time where the host keeps up; where it does not, the virtual clock falls
behind the wall clock, and the report says by how much (``virtual_s`` against ``wall_s``).
A CAN link that goes down under the bridge (a bus-off, ``ip link set … down``) does not stop
the target: the bridge says so once on stderr and carries frames again once the link is back,
as ``abs-ecu`` does; what the target sends while it is down is lost, as on a real bus.
Instruction counts are deterministic in both modes: TIMER0 counts SYSCLK (25 MHz) in virtual
time, so ``d`` counts across one call are ``d · 40 / 64`` instructions (rounded; the resolution
is one count, 1.6 instructions, so a figure can differ by one from the replay harness' at
``shift=10``).

The options are ``abs-ecu``'s that the image carries (the bench starts this program as it
starts ``abs-ecu``): ``--controller``, ``--tick-ms``, ``--watchdog-ms`` (converted to control
ticks of the target's own clock), ``--partner-timeout-s`` (this process exits once the
wheel-speed stream has been silent that long), ``--vehicle``, ``--slip-target``,
``--rear-axle``, python-can's bus options; ``--report FILE`` writes what the target measured
(JSON, :func:`read_report`) when the run ends. SIGTERM or SIGINT end it: the target is told to
stop (a ``!q`` line), writes its report by semihosting and exits; exit status 0. Bad input is
one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import os
import signal
import socket
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from types import FrameType
from typing import Any, NoReturn

import can
import numpy as np

from abs_bench.errors import BenchError
from abs_bench.firmware import pil
from abs_bench.runs.supervise import die_with_parent
from abs_bench.scratch import scratch_directory
from abs_dbc import AbsDbcError, Frame, default_codec
from abs_dbc.bus import add_bus_arguments, open_bus_from_args
from abs_dbc.rawcan import FrameIO, LinkDownRider
from abs_dbc.vehicles import DEFAULT_VEHICLE, VEHICLES, vehicle
from abs_ecu.c_core import CCoreError, c_controller
from abs_ecu.channel_sets import REAR_AXLE_MODES
from abs_ecu.slip_target import SLIP_TARGET_MODES

PROG = "abs-pil-ecu"
#: Virtual nanoseconds per instruction are 2**shift.
LIVE_ICOUNT_SHIFT = 6
#: Until the first wheel-speed frame the target sends its status this often [µs].
HELLO_PERIOD_US = 100_000
#: How long to wait for QEMU's UART socket, and for the target's report at the end [s].
_CONNECT_S = 20.0
_STOP_S = 15.0
_QUIT_LINE = b"!q\r"
_REPORT_NAME = "abs_live.bin"


def slcan_line(frame: Frame) -> bytes:
    """The SLCAN (Lawicel) line of a classic frame with a standard identifier."""
    data = frame.data.hex().upper().encode()
    return b"t%03X%d%s\r" % (frame.arbitration_id, len(frame.data), data)


def slcan_frame(line: bytes) -> Frame | None:
    """The frame of one SLCAN line without its ``\\r``; None for anything else (an SLCAN
    acknowledgement, a malformed line)."""
    if len(line) < 5 or line[:1] != b"t" or not line[4:5].isdigit():
        return None
    length = line[4] - ord("0")
    if length > 8 or len(line) != 5 + 2 * length:
        return None
    try:
        return Frame(int(line[1:4], 16), bytes.fromhex(line[5:].decode("ascii")))
    except ValueError:
        return None


@dataclass(frozen=True)
class LiveReport:
    """What the target measured over a live run (``abs_live.c`` writes it; units in names)."""

    tasks: int
    systick_interrupts: int
    late_tasks: int
    uart_overflows: int
    bad_lines: int
    stack_bytes_painted: int
    state_bytes: int
    app_bytes: int
    wheel_ticks: int
    tick_counts: list[int]


def decode_report(data: bytes) -> LiveReport:
    """Parse ``abs_live.bin``; BenchError if it is not one or is cut short."""
    head = struct.Struct("<4sB9I")
    if len(data) < head.size or data[:5] != b"ABSL\x01":
        raise BenchError(f"Expected the live image's report (ABSL, version 1), but got "
                         f"{data[:5]!r}.")
    _magic, _version, *values = head.unpack_from(data)
    fields: list[int] = list(values)
    stored = (len(data) - head.size) // 4
    if stored != fields[-1]:
        raise BenchError(f"Expected {fields[-1]} tick counts in the live image's report, but "
                         f"got {stored}.")
    counts = list(struct.unpack_from(f"<{stored}I", data, head.size))
    (tasks, interrupts, late, overflows, bad_lines, stack, state, app, wheel_ticks) = fields
    return LiveReport(tasks, interrupts, late, overflows, bad_lines, stack, state, app,
                      wheel_ticks, counts)


def counts_to_instructions(counts: int, shift: int = LIVE_ICOUNT_SHIFT) -> int:
    """TIMER0 counts of one call → instructions (module docstring)."""
    return round(counts * pil.SYSCLK_NS / (1 << shift))


def summarise(report: LiveReport, *, tick_us: int, wall_s: float, image: Path,
              command: list[str]) -> dict[str, Any]:
    """``summary.json``'s ``pil`` of a live run: how it ran and what the target measured."""
    instructions = [counts_to_instructions(c) for c in report.tick_counts]
    virtual_s = report.systick_interrupts * tick_us / 1e6
    fields = asdict(report)
    fields.pop("tick_counts")
    figures: dict[str, Any] = {}
    if instructions:
        figures = {"max": max(instructions), "p99": float(np.percentile(instructions, 99)),
                   "median": float(np.median(instructions))}
    kept_up = report.late_tasks == 0 and wall_s > 0 and virtual_s >= 0.95 * wall_s
    return {
        "machine": pil.MACHINE, "icount_shift": LIVE_ICOUNT_SHIFT, "qemu_command": command,
        "image_sha256": hashlib.sha256(image.read_bytes()).hexdigest(),
        **fields,
        "virtual_s": virtual_s, "wall_s": wall_s,
        "kept_real_time": kept_up,
        "instructions_per_tick": figures,
        "tick_instructions": instructions,
    }


def read_report(path: Path) -> dict[str, Any]:
    """The JSON ``--report`` wrote."""
    data: dict[str, Any] = json.loads(path.read_text(encoding="utf-8"))
    return data


class _OneLineParser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(prog=PROG, description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--controller", default="flc-vzlc", help="the C firmware's controller")
    parser.add_argument("--tick-ms", type=float, default=1.0, help="control tick [ms]")
    parser.add_argument("--watchdog-ms", type=float, default=20.0,
                        help="wheel-speed timeout [ms of the target's clock] (default 20)")
    parser.add_argument("--partner-timeout-s", type=float, default=10.0,
                        help="exit once the wheel-speed stream has been silent this long [s] "
                             "(0: never)")
    parser.add_argument("--vehicle", choices=tuple(VEHICLES), default=DEFAULT_VEHICLE)
    parser.add_argument("--slip-target", choices=SLIP_TARGET_MODES, default=None)
    parser.add_argument("--rear-axle", choices=REAR_AXLE_MODES, default=None)
    parser.add_argument("--report", type=Path, default=None, metavar="FILE",
                        help="write what the target measured here (JSON) when the run ends")
    add_bus_arguments(parser)
    return parser


def _target_arguments(args: argparse.Namespace, parser: argparse.ArgumentParser) -> list[str]:
    """The image's command line (``abs_live.c``)."""
    if not (math.isfinite(args.tick_ms) and args.tick_ms > 0
            and abs(args.tick_ms * 1000 - round(args.tick_ms * 1000)) < 1e-6):
        parser.error(f"expected --tick-ms > 0 in whole µs, but got {args.tick_ms:g}")
    if not (math.isfinite(args.watchdog_ms) and args.watchdog_ms > 0):
        parser.error(f"expected --watchdog-ms > 0 and finite, but got {args.watchdog_ms:g}")
    if not args.partner_timeout_s >= 0:
        parser.error(f"expected --partner-timeout-s >= 0, but got {args.partner_timeout_s:g}")
    try:
        controller = c_controller(args.controller).id
    except CCoreError as err:
        parser.error(str(err))
    if args.rear_axle is not None and args.vehicle != "four-wheel":
        parser.error("expected --rear-axle only with --vehicle four-wheel")
    tick_us = round(args.tick_ms * 1000)
    watchdog_ticks = max(1, math.ceil(args.watchdog_ms * 1000 / tick_us))
    hello_ticks = max(1, HELLO_PERIOD_US // tick_us)
    return [str(v) for v in (pil.VEHICLE_IDS[args.vehicle], controller, tick_us, watchdog_ticks,
                             hello_ticks, pil.SLIP_TARGET_IDS[args.slip_target],
                             pil.REAR_AXLE_IDS[args.rear_axle])]


def qemu_command(image: Path, uart_socket: Path, target_args: list[str]) -> list[str]:
    """``qemu-system-arm`` for the live image with UART0 on ``uart_socket`` (a server QEMU
    waits on before the guest starts)."""
    semihosting = ",".join(["enable=on", "target=native",
                            *(f"arg={a}" for a in target_args)])
    return [pil.QEMU, "-machine", pil.MACHINE, "-display", "none", "-monitor", "none",
            "-semihosting-config", semihosting,
            "-icount", f"shift={LIVE_ICOUNT_SHIFT},align=on",
            "-chardev", f"socket,id=uart0,path={uart_socket},server=on,wait=on",
            "-serial", "chardev:uart0", "-kernel", str(image)]


def _connect(path: Path, qemu: subprocess.Popen[bytes]) -> socket.socket:
    deadline = time.monotonic() + _CONNECT_S
    while True:
        if qemu.poll() is not None:
            raise BenchError(f"Expected QEMU to start the live image, but it exited "
                             f"{qemu.returncode}.")
        if path.exists():
            uart = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            try:
                uart.connect(str(path))
                return uart
            except OSError:
                uart.close()
        if time.monotonic() > deadline:
            raise BenchError(f"Expected QEMU's UART socket within {_CONNECT_S:g} s, but it "
                             "never came.")
        time.sleep(0.01)


class _Stop:
    def __init__(self) -> None:
        self.requested = threading.Event()

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.requested.set()


def _uart_to_bus(uart: socket.socket, io: FrameIO, counts: dict[str, int]) -> None:
    """Every SLCAN line the target sends, onto the bus (until the socket closes)."""
    pending = b""
    while True:
        try:
            data = uart.recv(4096)
        except OSError:
            return
        if not data:
            return
        pending += data
        *lines, pending = pending.split(b"\r")
        for line in lines:
            frame = slcan_frame(line)
            if frame is None:
                continue
            try:
                io.send(frame)
            except can.CanError:
                counts["send_errors"] += 1


def _bus_to_uart(io: FrameIO, uart: socket.socket, done: Callable[[], bool],
                 partner_s: float | None) -> None:
    """Every frame the bus brings (past the acceptance filter), to the target, until ``done``
    or the plant has been silent ``partner_s`` [s] once it had spoken.

    A link that goes down (``ip link set … down``, a fault gateway's bus-off) is what the target
    rides out as on a real bus-off: the bridge says so once on stderr and keeps the target
    running; the target's watchdog sees the silence, what it sends meanwhile is lost (counted
    by :func:`_uart_to_bus`), and frames flow again once the link is back. The silence of a
    down link counts towards ``partner_s`` as any other.
    """
    last_frame: float | None = None
    link = LinkDownRider(io, PROG)
    while not done():
        frame = link.recv(0.1)
        now = time.monotonic()
        if frame is None:
            if partner_s is not None and last_frame is not None \
                    and now - last_frame >= partner_s:
                print(f"{PROG}: no frame for {partner_s:g} s (the plant is gone): exiting",
                      file=sys.stderr)
                return
            continue
        if io.special or len(frame.data) > 8 or frame.arbitration_id >= 0x800:
            continue
        last_frame = now
        uart.sendall(slcan_line(frame))


def bridge(args: argparse.Namespace, target_args: list[str], stop: _Stop) -> int:
    """Run the image and carry frames until stopped (module docstring)."""
    image = pil.build_image(pil.LIVE)
    counts = {"send_errors": 0}
    if getattr(args, "can_filters", None) is None:
        # The CAN controller's acceptance filter: only what the ECU listens to crosses the UART.
        codec = default_codec()
        args.can_filters = [{"can_id": codec.frame_id(name), "can_mask": 0x7FF,
                             "extended": False}
                            for name in vehicle(args.vehicle).wire.sent_to_ecu]
    with scratch_directory("abs-pil-live-") as work, open_bus_from_args(args) as bus:
        uart_path = work / "uart0.sock"
        command = qemu_command(image.elf, uart_path, target_args)
        parent = os.getpid()
        # A session of its own: the signal that stops this process (the supervisor signals
        # its child's group) must not stop QEMU before the target has written its report.
        qemu = subprocess.Popen(command, cwd=work, stdin=subprocess.DEVNULL,
                                stdout=sys.stderr, stderr=sys.stderr, start_new_session=True,
                                preexec_fn=lambda: die_with_parent(parent))
        try:
            uart = _connect(uart_path, qemu)
            start = time.monotonic()
            io = FrameIO(bus, timestamps=True)
            carrier = threading.Thread(target=_uart_to_bus, args=(uart, io, counts),
                                       daemon=True)
            carrier.start()
            _bus_to_uart(io, uart, lambda: stop.requested.is_set() or qemu.poll() is not None,
                         args.partner_timeout_s or None)
            wall_s = time.monotonic() - start
            if qemu.poll() is None:
                uart.sendall(_QUIT_LINE)
            try:
                code = qemu.wait(_STOP_S)
            except subprocess.TimeoutExpired:
                qemu.kill()
                qemu.wait()
                raise BenchError(f"Expected the target to stop within {_STOP_S:g} s of being "
                                 "told, but QEMU was still running.") from None
            uart.close()
        finally:
            if qemu.poll() is None:
                qemu.kill()
                qemu.wait()
        if code != 0:
            raise BenchError(f"Expected the live image to exit 0, but it exited {code}.")
        report = decode_report((work / _REPORT_NAME).read_bytes())
    if counts["send_errors"]:
        print(f"{PROG}: {counts['send_errors']} frames could not be sent", file=sys.stderr)
    summary = summarise(report, tick_us=int(target_args[2]), wall_s=wall_s, image=image.elf,
                        command=command)
    print(f"{PROG}: {report.wheel_ticks} wheel-speed ticks, {report.tasks} tasks, "
          f"{report.late_tasks} late; instructions per tick "
          f"{summary['instructions_per_tick']}; virtual {summary['virtual_s']:.3f} s, wall "
          f"{wall_s:.3f} s", file=sys.stderr)
    if args.report is not None:
        args.report.write_text(json.dumps(summary) + "\n", encoding="utf-8")
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    target_args = _target_arguments(args, parser)
    stop = _Stop()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    reason = pil.pil_unavailable_reason()
    if reason is not None:
        print(f"{PROG}: error: Expected the PIL tools, but {reason}.", file=sys.stderr)
        return 2
    try:
        return bridge(args, target_args, stop)
    except (BenchError, AbsDbcError, OSError) as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
