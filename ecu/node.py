"""``abs-ecu``: the ECU as an OS process on a CAN bus, around :class:`~abs_ecu.app.EcuApp`.

The node only moves frames: it receives from the bus, hands every frame to the application and
sends what comes back. It works unchanged in lockstep and real-time runs because it only
reacts. The one clock in the ECU lives here: the **watchdog**. The receive call times out when
no WheelSpeed frame came for ``--watchdog-ms`` of wall time, and the application is told
(:meth:`~abs_ecu.app.EcuApp.on_watchdog`), which faults the ECU once a stream had been seen and
sends the status frames either way, so an idle ECU keeps saying on the bus that it is there.

In lockstep the plant may pause simulated time (a slow tick, a debugger, the UML sandbox), so
the wall-clock gap between two WheelSpeed frames says nothing about simulated time there:
orchestrators of lockstep runs pass a watchdog far above their worst tick (e.g. 1000 ms). The
default 20 ms is 20 control ticks, meant for real-time runs.

The bus comes from python-can's conventions (``-i/--interface``, ``-c/--channel``,
``--bus-kwargs``, its config files and ``CAN_INTERFACE``/``CAN_CHANNEL``; default socketcan
on vcan0). SIGINT and SIGTERM end the loop cleanly: the bus is closed and the exit status is 0.
Bad frames never end it; bad command-line input is one line on stderr and exit status 2.

With ``--secoc on`` (and the key of ``--secoc-key`` or ``ABS_BENCH_SECOC_KEY``) the app takes
only its vehicle's authenticated wheel speeds (WheelSpeedSecured, WheelSpeeds4WSecured) and
sends the secured command (BrakeTorqueCmdSecured, BrakeTorqueCmd4WSecured)
(:mod:`abs_dbc.secoc_nodes`); the bus is opened for CAN FD. At exit the node prints its SecOC
counters on stderr; they are also on the bus, in AbsSecOCStatus.

Each controller variant's settings have options of their own (``--z0`` for ``flc-vzlc-fixed``,
``--pid-kp`` … for ``pid``, ``--bang-bang-rate``, the FLC-VZLC schedules' switches), generated
from what the variant declares (:mod:`abs_ecu.settings_cli`); they override the calibration's
section for that variant.

A bench node must not outlive its run. Once the wheel-speed stream has started, ``abs-ecu``
exits (status 0, one line on stderr) when the plant has been silent for ``--partner-timeout-s``
(default 10 s; 0 waits for ever). Before the first WheelSpeed frame it waits as long as it is
left running, saying hello every 100 ms. A CAN link that goes down under it (``ip link set
vcan0 down``, a bus-off) is what a real ECU rides out: it says so once on stderr, keeps its
state (the watchdog faults it, as for any silence) and carries on when the link is back.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import Any, NoReturn

import can

from abs_dbc import AbsDbcError, Frame, default_codec
from abs_dbc.bus import add_bus_arguments, open_bus_from_args
from abs_dbc.rawcan import FrameIO, LinkDownRider
from abs_dbc.secoc_keys import add_secoc_arguments
from abs_dbc.secoc_nodes import EcuSecOC
from abs_dbc.vehicles import DEFAULT_VEHICLE, VEHICLES, Capability, vehicle
from abs_ecu.calibration import default_calibration, load_calibration
from abs_ecu.channel_sets import (
    ACTUATORS,
    REAR_AXLE_MODES,
    ChannelSet,
    EcuOptions,
    channel_set,
    make_app,
)
from abs_ecu.errors import EcuError, SettingsError
from abs_ecu.settings_cli import SettingsOptions
from abs_ecu.slip_target import SLIP_TARGET_MODES
from abs_ecu.variants import CONTROLLERS, settings_types

PROG = "abs-ecu"
DEFAULT_WATCHDOG_MS = 20.0
DEFAULT_PARTNER_TIMEOUT_S = 10.0
#: The controller variants' settings options.
SETTINGS_OPTIONS = SettingsOptions(settings_types())


class _Stop:
    """Set by SIGINT/SIGTERM; the loop checks it at least every watchdog period."""

    def __init__(self) -> None:
        self.requested = False

    def __call__(self, signum: int, frame: FrameType | None) -> None:
        self.requested = True


class _OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (``abs-ecu: error: …``) and exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _OneLineParser(
        prog=PROG,
        description="ABS firmware (fixed-point FLC-VZLC) as a node on a CAN bus: answers every "
        "WheelSpeed frame with a BrakeTorqueCmd carrying its E2E counter.",
    )
    parser.add_argument(
        "--controller",
        default="flc-vzlc",
        help=f"controller variant: {', '.join(CONTROLLERS)} (default flc-vzlc)",
    )
    parser.add_argument(
        "--core", choices=("python", "c"), default="python",
        help="firmware core: the Python model (default) or the C firmware built for the host "
        "(SIL, abs_ecu.c_core)",
    )
    parser.add_argument(
        "--tick-ms", type=float, default=1.0,
        help="control tick [ms]; must equal the plant's (default 1)",
    )
    parser.add_argument(
        "--watchdog-ms", type=float, default=DEFAULT_WATCHDOG_MS,
        help="wheel-speed timeout [ms of wall time] (default 20; lockstep orchestrators pass "
        "more, since the plant may pause simulated time)",
    )
    parser.add_argument(
        "--exit-after-idle-s", type=float, default=None,
        help="exit (status 0) after this long without any received frame",
    )
    parser.add_argument(
        "--partner-timeout-s", type=float, default=DEFAULT_PARTNER_TIMEOUT_S,
        help="once the wheel-speed stream has started, exit (status 0) when it has been silent "
        f"this long [s of wall time] (default {DEFAULT_PARTNER_TIMEOUT_S:g}; 0: never)",
    )
    parser.add_argument(
        "--calibration", type=Path, default=None,
        help="calibration JSON file (default: the packaged ecu/calibration.json)",
    )
    parser.add_argument(
        "--vehicle", choices=tuple(VEHICLES), default=DEFAULT_VEHICLE,
        help="the car whose frames the ECU speaks: the paper's quarter car (default) or the "
        "four-wheel car (four wheel speeds, inertial sensor, no vehicle speed)",
    )
    parser.add_argument(
        "--slip-target", choices=SLIP_TARGET_MODES, default=None,
        help="fixed: the calibration's 0.1 (the quarter car's default); adaptive: chosen per "
        "wheel from the friction the ECU observes (the four-wheel car's default)",
    )
    parser.add_argument(
        "--rear-axle", choices=REAR_AXLE_MODES, default=None,
        help="four-wheel: the rear axle select-low (default, the calibration's) or each rear "
        "wheel individually",
    )
    parser.add_argument(
        "--actuator", choices=ACTUATORS, default=ACTUATORS[0],
        help="four-wheel: what the ECU commands: brake torques (default) or, besides them, "
        "the valves and pump of a hydraulic modulator (ValveCmd4W)",
    )
    parser.add_argument(
        "--log-status", action="store_true",
        help="print every status cycle (state, fault, slip, z0, friction) to stderr",
    )
    parser.add_argument(
        "--fw-src", type=Path, default=None, metavar="DIR",
        help="run a firmware tree instead of the bench's firmware: every .c in DIR, implementing "
        "ecu/c/port/abs_port.h, built into SIL (docs/porting.md; abs_ecu.c_port)",
    )
    add_secoc_arguments(parser)
    SETTINGS_OPTIONS.add_to(parser)
    add_bus_arguments(parser)
    return parser


#: Options that choose the bench's own firmware: refused with --fw-src (the tree has its own).
_FIRMWARE_OPTIONS = ("--controller", "--core", "--calibration", "--slip-target", "--rear-axle",
                     "--actuator")


def _fw_src_conflicts(words: Sequence[str]) -> list[str]:
    return [option for option in _FIRMWARE_OPTIONS
            if any(word == option or word.startswith(f"{option}=") for word in words)]


def _send(io: FrameIO, frames: Sequence[Frame], errors: list[int]) -> None:
    for frame in frames:
        try:
            io.send(frame)
        except can.CanError:
            # A full transmit queue must not end the ECU; count it and go on.
            errors[0] += 1


def _log_any(app: Any, channels: ChannelSet) -> None:
    outputs = getattr(app.core, "outputs", None)
    if outputs is not None:  # the C four-wheel app's core view has none to log
        print(f"{PROG}: {channels.log_line(outputs)}", file=sys.stderr)


#: Longest single wait [s], so a stop request is seen soon even with a long watchdog.
_MAX_WAIT_S = 0.1
#: Until the first WheelSpeed frame the ECU repeats its start-up status this often [s], as a
#: real ECU sends its status cyclically: a plant that opens the bus after the first one must
#: not wait a whole (in lockstep, deliberately long) watchdog period to find the ECU.
_HELLO_PERIOD_S = 0.1
#: How much earlier than the watchdog deadline a wait may end without being shortened [s]:
#: shortening costs a system call (the socket's receive timeout), so small slack is accepted.
_WAIT_SLACK_S = 0.001


def run(bus: can.BusABC, app: Any, args: argparse.Namespace, stop: _Stop) -> int:
    """The receive loop; returns when stopped or idle.

    The watchdog is timed by the frames' receive time stamps (:attr:`FrameIO.timestamp`: the
    kernel's on SocketCAN, so no clock read per frame); the clock is read only when a wait ends
    without a frame. A wait never runs past the watchdog deadline by more than ``_WAIT_SLACK_S``.
    """
    watchdog_s = args.watchdog_ms / 1000.0
    name = getattr(args, "vehicle", DEFAULT_VEHICLE)
    channels = channel_set(name)
    status_id = default_codec().frame_id(vehicle(name).wire.messages("status")[0])
    io = FrameIO(bus, timestamps=True)
    send_errors = [0]
    _send(io, app.hello(), send_errors)
    now = io.clock()
    last_wheel = now
    last_any = last_stream = now
    last_hello: float | None = now  # None once the wheel-speed stream has started
    idle_s = args.exit_after_idle_s
    partner_s = getattr(args, "partner_timeout_s", 0.0) or None
    stream_started = False
    full_wait = min(_MAX_WAIT_S, watchdog_s)
    wait = full_wait
    log_status = args.log_status
    link = LinkDownRider(io, PROG)
    while not stop.requested:
        frame = link.recv(wait)
        if frame is not None:
            now = io.timestamp
            last_any = now
            if io.special:
                app.frames_ignored += 1
            else:
                ticks = app.ticks
                replies = app.on_frame(frame)
                # A WheelSpeed frame the app made a control tick of (with SecOC: an authentic
                # one; a forged or replayed frame must not feed the watchdog).
                if app.ticks != ticks:
                    last_wheel = last_stream = now
                    last_hello = None
                    stream_started = True
                _send(io, replies, send_errors)
                if log_status and any(r.arbitration_id == status_id for r in replies):
                    _log_any(app, channels)
        else:
            now = io.clock()
        if last_hello is not None and now - last_hello >= _HELLO_PERIOD_S:
            _send(io, app.hello(), send_errors)
            last_hello = now
        # Checked whatever arrived: other traffic must not hide a silent wheel-speed stream.
        if now - last_wheel >= watchdog_s:
            replies = app.on_watchdog()
            last_wheel = now  # the next watchdog one period later: a 1/watchdog status cycle
            _send(io, replies, send_errors)
            if log_status:
                _log_any(app, channels)
        if idle_s is not None and now - last_any >= idle_s:
            break
        if partner_s is not None and stream_started and now - last_stream >= partner_s:
            print(f"{PROG}: no WheelSpeed frame for {partner_s:g} s (the plant is gone): exiting",
                  file=sys.stderr)
            break
        # The next wait ends by the watchdog deadline (within the slack).
        remaining = last_wheel + watchdog_s - now
        wait = full_wait if remaining >= full_wait - _WAIT_SLACK_S else max(remaining, 0.0)
    if send_errors[0]:
        print(f"{PROG}: {send_errors[0]} frames could not be sent", file=sys.stderr)
    if app.secoc is not None:
        counters = " ".join(f"{k}={v}" for k, v in app.secoc.summary().items())
        print(f"{PROG}: secoc: {counters}", file=sys.stderr)
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.controller not in CONTROLLERS:
        parser.error(
            f"expected --controller among {', '.join(CONTROLLERS)}, but got {args.controller!r}"
        )
    # Finite first: round(inf) raises, and an infinite wait never ends.
    if (not math.isfinite(args.tick_ms) or not args.tick_ms > 0
            or abs(args.tick_ms * 1000 - round(args.tick_ms * 1000)) > 1e-6):
        parser.error(f"expected --tick-ms > 0 in whole µs, but got {args.tick_ms:g}")
    if not math.isfinite(args.watchdog_ms) or not args.watchdog_ms > 0:
        parser.error(f"expected --watchdog-ms > 0 and finite, but got {args.watchdog_ms:g}")
    if args.exit_after_idle_s is not None and (not math.isfinite(args.exit_after_idle_s)
                                               or not args.exit_after_idle_s > 0):
        parser.error(f"expected --exit-after-idle-s > 0 and finite, but got "
                     f"{args.exit_after_idle_s:g}")
    if not args.partner_timeout_s >= 0:
        parser.error(f"expected --partner-timeout-s >= 0, but got {args.partner_timeout_s:g}")
    try:
        settings = SETTINGS_OPTIONS.overrides(args, args.controller)
    except SettingsError as err:
        parser.error(str(err))
    if args.fw_src is not None and (given := _fw_src_conflicts(
            sys.argv[1:] if argv is None else argv)):
        parser.error(f"expected no {', '.join(given)} with --fw-src (they choose the bench's "
                     "own firmware; the tree carries its own)")
    tick_us = round(args.tick_ms * 1000)
    stop = _Stop()
    try:
        signal.signal(signal.SIGINT, stop)
        signal.signal(signal.SIGTERM, stop)
    except ValueError:  # not the main thread (an in-process test): no signals to catch
        pass
    try:
        cal = default_calibration() if args.calibration is None else load_calibration(
            args.calibration
        )
        secoc = None
        if args.secoc == "on":
            vehicle(args.vehicle).require(Capability.SECOC, "--secoc on")
            secoc = EcuSecOC.from_key_file(args.secoc_key, vehicle=args.vehicle)
            args.fd = True  # the secured wheel-speed frame is a CAN FD frame
        if args.fw_src is not None:
            from abs_ecu.c_port import PortEcuApp

            app: Any = PortEcuApp(args.fw_src, args.vehicle, tick_us, secoc=secoc)
        else:
            options = EcuOptions(None if args.calibration is None else cal, tick_us,
                                 args.controller, settings, args.slip_target, args.rear_axle,
                                 actuator=args.actuator)
            app = make_app(args.vehicle, options, core=args.core, secoc=secoc)
        with open_bus_from_args(args) as bus:
            return run(bus, app, args, stop)
    except (EcuError, AbsDbcError) as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return 2
    except OSError as err:  # e.g. a bus that cannot be opened: one line, not a traceback
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
