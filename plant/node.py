"""``abs-plant``: a vehicle of the bench (``--vehicle``) as a process on a CAN bus.

Three modes:

* ``lockstep`` (default): simulated time waits for the ECU. Tick k's frames go out, the plant
  waits up to ``--reply-timeout-ms`` of wall time for the BrakeTorqueCmd carrying tick k's
  counter, then integrates. Runs as fast as the bus allows and reproduces an in-process run
  bit for bit. A tick inside a ``--silent-window`` (the bench names the windows of its silence
  and down faults, which no answer crosses) waits one control tick instead, so such a silence
  lasts as long on the wall clock as in simulated time.
* ``realtime``: ticks on the wall clock. The command that arrived before the tick boundary is
  used; ticks without one are deadline misses. Tick jitter (send time minus the ideal boundary)
  is measured and reported as p50/p99/max.
* ``open-loop``: no ECU; the torque comes from ``--torque-nm`` or a ``--torque-profile`` of
  breakpoints, for physics checks. Frames still go out, so the bus shows the run.

At the end (or on SIGINT/SIGTERM, with what was recorded so far) the trace and the summary are
written, and one line of summary goes to stdout. The summary's ``contract`` says whether the run
kept what its mode promises (:mod:`abs_link.run_contract`); a broken contract is also one line
on stderr. If the CAN link goes down under the run (``ip link set vcan0 down``, a bus-off), the
run ends there: the trace and summary hold what was recorded, ``end_reason`` is ``bus_lost``,
one line says when, and the exit status is 4.

With ``--secoc on`` (the key of ``--secoc-key`` or ``ABS_BENCH_SECOC_KEY``) the plant sends
its vehicle's secured wheel speeds (WheelSpeedSecured, WheelSpeeds4WSecured) and takes only
authenticated commands (BrakeTorqueCmdSecured, BrakeTorqueCmd4WSecured)
(:mod:`abs_dbc.secoc_nodes`); before tick 0 it waits for the ECU's session request and answers
it (the run's session key comes from both nodes' nonces). The bus is
opened for CAN FD; the summary's ``secoc`` counts what was rejected.

Exit status: 0 the run ended (see ``contract``), 2 bad input or no ECU, 4 the bus was lost,
130 stopped by a signal.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import FrameType
from typing import Any

import can

from abs_dbc import AbsBenchError
from abs_dbc.bus import add_bus_arguments, open_bus_from_args
from abs_dbc.rawcan import FrameIO
from abs_dbc.secoc_keys import add_secoc_arguments
from abs_dbc.secoc_nodes import PlantSecOC
from abs_dbc.vehicles import Capability
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_link.run_contract import bus_lost_contract, describe_broken
from abs_link.ticks import Lockstep, OpenLoop, Pacing, Realtime, run_ticks
from abs_link.transports import BusTransport
from abs_plant.app import PlantApp
from abs_plant.cli_args import OneLineArgumentParser, add_scenario_arguments
from abs_plant.driver import PedalProfile
from abs_plant.errors import PlantError
from abs_plant.output_paths import writable_file
from abs_plant.summary import write_summary_json
from abs_plant.trace import write_trace_csv, write_trace_npy, write_trace_npz
from abs_plant.vehicle import add_vehicle_arguments, scenario_from_args

#: Lockstep: consecutive unanswered ticks after which the ECU is taken to be gone.
DEFAULT_MAX_CONSECUTIVE_MISSES = 50
#: Exit status of a run that ended because the bus went away.
EXIT_BUS_LOST = 4


class BusLostError(PlantError, ConnectionError):
    """The CAN link went down (or stopped taking frames) while the run was going on."""


class StopRequest:
    """Set by SIGINT/SIGTERM; the loops poll it, so a signal ends the run between ticks."""

    def __init__(self) -> None:
        self.requested = False
        self.signal_name = ""

    def is_set(self) -> bool:
        # A method, not the attribute, in loop conditions: the flag changes behind the code's
        # back (in a signal handler), which a type checker's narrowing cannot know.
        return self.requested

    def __call__(self, signum: int, _frame: FrameType | None) -> None:
        self.requested = True
        self.signal_name = signal.Signals(signum).name


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineArgumentParser(
        prog="abs-plant", description="A vehicle of the bench as a process on a CAN bus."
    )
    parser.add_argument(
        "--mode", choices=("lockstep", "realtime", "open-loop"), default="lockstep"
    )
    parser.add_argument(
        "--reply-timeout-ms",
        type=float,
        default=200.0,
        help="lockstep: wall time to wait for each tick's command (default 200)",
    )
    parser.add_argument(
        "--max-consecutive-misses",
        type=int,
        default=DEFAULT_MAX_CONSECUTIVE_MISSES,
        help="lockstep: give up after this many unanswered ticks in a row (default 50)",
    )
    parser.add_argument(
        "--ecu-wait-s",
        type=float,
        default=10.0,
        help="lockstep/realtime: wall time to wait for the ECU's first frame before tick 0 "
        "(0: do not wait; default 10)",
    )
    parser.add_argument(
        "--silent-window",
        action="append",
        default=[],
        metavar="FROM:TO",
        help="lockstep: ticks [FROM, TO) (TO empty: to the end) in which the bus lets no "
        "answer through (the bench's silence and down faults); each waits one control tick, "
        "not the reply timeout (repeatable)",
    )
    parser.add_argument("--torque-nm", type=float, help="open-loop: constant command [N·m]")
    parser.add_argument(
        "--torque-profile",
        metavar="PROFILE",
        help="open-loop: command as torque_nm@time_s breakpoints, e.g. '0@0,4000@0.5'",
    )
    parser.add_argument("--trace", type=Path, metavar="PATH",
                        help="trace file (.csv, .npy or .npz)")
    parser.add_argument("--summary", type=Path, metavar="PATH", help="summary JSON file")
    add_secoc_arguments(parser)
    add_scenario_arguments(parser)
    add_vehicle_arguments(parser)
    add_bus_arguments(parser)
    return parser


def parse_silent_window(text: str) -> tuple[int, int | None]:
    """``FROM:TO`` ticks as a window; ValueError with the reason if it is not one."""
    start_text, sep, end_text = text.partition(":")
    if not sep or not start_text.isdigit() or not (end_text == "" or end_text.isdigit()):
        raise ValueError(f"expected --silent-window FROM:TO in whole ticks (TO may be empty), "
                         f"but got {text!r}")
    start, end = int(start_text), None if end_text == "" else int(end_text)
    if end is not None and end <= start:
        raise ValueError(f"expected --silent-window FROM:TO with TO > FROM, but got {text!r}")
    return start, end


def wait_for_ecu(
    transport: BusTransport, app: PlantApp, wait_s: float, stop: StopRequest
) -> None:
    """Block until the ECU shows up on the bus, so tick 0 is not sent into the void.

    With SecOC, until the ECU has asked for the freshness and been answered: its first
    WheelSpeedSecured then verifies.
    """
    if wait_s <= 0:
        return
    ecu_ids = app.codec.frame_ids(app.codec.sent_by("ECU"))
    deadline = time.monotonic() + wait_s
    seen = False
    while not stop.is_set():
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            if seen:
                raise PlantError(
                    f"Expected a SecOC freshness synchronisation request from the ECU within "
                    f"{wait_s:g} s, but it sent none (is abs-ecu running with --secoc on?)"
                )
            raise PlantError(
                f"Expected a frame from the ECU within {wait_s:g} s (is abs-ecu running on "
                "this bus?), but none came"
            )
        frame = transport.receive(min(remaining, 0.1))
        if frame is None or frame.arbitration_id not in ecu_ids:
            continue
        if app.secoc is None:
            return
        seen = True
        app.on_frame(frame)
        answer = app.secoc.take_pending()
        if answer:
            transport.send(answer)
            return


def bus_transport(bus: can.BusABC, app: PlantApp) -> BusTransport:
    """The tick protocol's transport on ``bus``; a lost link ends the run with what it has."""

    def lost(what: str, err: can.CanError) -> BusLostError:
        return BusLostError(
            f"the bus went down at tick {app.tick} (t = {app.plant.t_s:.3f} s) while {what}: "
            f"{err}; the trace and summary hold what was recorded"
        )

    return BusTransport(FrameIO(bus), lost)


def run_on_bus(
    bus: can.BusABC, app: PlantApp, pacing: Pacing, stop: StopRequest
) -> dict[str, Any]:
    """The run's ticks on ``bus`` (:func:`abs_link.ticks.run_ticks`), for the summary."""
    transport = bus_transport(bus, app)
    report = run_ticks(app, transport, pacing, stop=stop)
    if isinstance(pacing, Lockstep):
        report["fast_path"] = transport.fast
    return report


def _write_outputs(app: PlantApp, args: argparse.Namespace, extra: dict[str, Any]) -> None:
    summary = app.summary()
    summary.update(extra)
    summary["mode"] = args.mode
    summary["scenario"] = app.scenario.to_mapping()
    if args.trace is not None:
        trace = app.trace()
        if args.trace.suffix == ".npy":
            write_trace_npy(trace, args.trace)
        elif args.trace.suffix == ".npz":
            write_trace_npz(trace, args.trace)
        else:
            write_trace_csv(trace, args.trace)
    if args.summary is not None:
        write_summary_json(summary, args.summary)
    keys = (
        "end_reason",
        "stopping_distance_m",
        "final_vehicle_speed_m_s",
        "missed_commands",
        "invalid_commands",
    )
    print(json.dumps({k: summary.get(k) for k in keys}))


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.mode == "open-loop" and (args.torque_nm is None) == (args.torque_profile is None):
        parser.error("open-loop mode needs exactly one of --torque-nm and --torque-profile")
    # Finite, too: a NaN or infinite wait never ends.
    if not math.isfinite(args.reply_timeout_ms) or args.reply_timeout_ms <= 0:
        parser.error(f"expected --reply-timeout-ms > 0 and finite, but got "
                     f"{args.reply_timeout_ms:g}")
    if not math.isfinite(args.ecu_wait_s) or args.ecu_wait_s < 0:
        parser.error(f"expected --ecu-wait-s >= 0 and finite, but got {args.ecu_wait_s:g}")
    if args.max_consecutive_misses < 1:
        parser.error(f"expected --max-consecutive-misses >= 1, but got "
                     f"{args.max_consecutive_misses}")
    try:
        silent_windows = [parse_silent_window(text) for text in args.silent_window]
    except ValueError as err:
        parser.error(str(err))
    if silent_windows and args.mode != "lockstep":
        parser.error("expected --silent-window only with --mode lockstep")
    stop = StopRequest()
    signal.signal(signal.SIGINT, stop)
    signal.signal(signal.SIGTERM, stop)
    app: PlantApp | None = None
    extra: dict[str, Any] = {}
    try:
        description = vehicle_description(args.vehicle)
        if args.mode == "realtime":
            description.require(Capability.REALTIME, "abs-plant --mode realtime")
        scenario = scenario_from_args(args)  # every scenario check
        secoc = None
        if args.secoc == "on":
            description.require(Capability.SECOC, "abs-plant --secoc on")
            # One freshness value per wheel-speed frame: at most one per tick of the run.
            secoc = PlantSecOC.from_key_file(args.secoc_key, scenario.end_tick + 1,
                                            vehicle=description.name)
            args.fd = True  # the secured wheel speeds are a CAN FD frame
        app = PlantApp(scenario, secoc=secoc)  # the DBC's ranges too
        # Before the run, not after it: a path that cannot be written is one line at once.
        outputs = [(path, option) for path, option in ((args.trace, "--trace"),
                                                       (args.summary, "--summary"))
                   if path is not None]
        for path, option in outputs:
            writable_file(path, option)
        inputs = [Path(p).resolve() for p in (getattr(args, "scenario", None),) if p]
        written = [Path(path).resolve() for path, _option in outputs]
        if len(set(written)) < len(written) or set(written) & set(inputs):
            parser.error("expected --trace, --summary and --scenario to name different files "
                         "(an output would replace an input or the other output)")
        profile = None
        if args.mode == "open-loop":
            text = args.torque_profile or f"{args.torque_nm!r}@0"
            profile = PedalProfile.parse(text)
        with open_bus_from_args(args) as bus:
            pacing: Pacing
            if profile is not None:
                demand = profile.demand_nm
                pacing = OpenLoop(lambda side: demand(side.plant.t_s))
            else:
                wait_for_ecu(bus_transport(bus, app), app, args.ecu_wait_s, stop)
                if args.mode == "lockstep":
                    pacing = Lockstep(args.reply_timeout_ms / 1000.0,
                                      args.max_consecutive_misses,
                                      silent_windows=silent_windows,
                                      silent_wait_s=app.scenario.control_tick_s)
                else:
                    pacing = Realtime(app.scenario.control_tick_s)
            extra = run_on_bus(bus, app, pacing, stop)
            if app.finished is None:  # stopped early: say so on the bus
                bus_transport(bus, app).send(app.abort())
    except BusLostError as err:
        print(f"abs-plant: error: {err}", file=sys.stderr)
        assert app is not None  # the bus is opened after the app exists
        app.abort("bus_lost")
        extra["contract"] = bus_lost_contract(args.mode, ticks=app.tick)
        try:
            _write_outputs(app, args, extra)
        except OSError as write_err:
            print(f"abs-plant: error: {write_err}", file=sys.stderr)
        return EXIT_BUS_LOST
    except (AbsBenchError, OSError) as err:
        print(f"abs-plant: error: {err}", file=sys.stderr)
        if app is not None and app.tick > 0:
            try:
                _write_outputs(app, args, extra)  # keep what was recorded
            except OSError as write_err:
                print(f"abs-plant: error: {write_err}", file=sys.stderr)
        return 2
    if stop.requested:
        print(f"abs-plant: stopped by {stop.signal_name} at tick {app.tick}", file=sys.stderr)
    broken = describe_broken(extra.get("contract", {}))
    if broken and not stop.requested:
        print(f"abs-plant: warning: {broken}", file=sys.stderr)
    try:
        _write_outputs(app, args, extra)
    except OSError as err:  # checked at the start, but a disk can still fill up
        print(f"abs-plant: error: {err}", file=sys.stderr)
        return 2
    return 0 if not stop.requested else 130


if __name__ == "__main__":
    sys.exit(main())
