"""``abs-bench faults``: the fault campaign — every fault kind on every control message.

Runs each fault kind (drop, corrupt with a stale and with a valid CRC, delay, duplicate,
replay, freeze, babble; silence of each node; the ECU's segment down) on the car's control
messages (``--vehicle``: the quarter car's WheelSpeed, DriverBrakeDemand and BrakeTorqueCmd by
default; the four-wheel car's wheel speeds, pedal, inertial sensor and command) at two levels,
on each surface, against a fault-free run (:mod:`abs_bench.faults.campaign`), and writes
``faults.md`` (the table), ``faults.json`` (every run) and ``faults.png`` into ``--out``.

In-process by default (a few minutes; the ECU's watchdog runs in simulated time). ``--bus``
runs every case over a bus instead, lockstep, each node on an interface of its own with the
faults in the kernel's CAN gateway or the bench's gateway process; ``--bus auto`` re-runs the
command inside ``abs-bench sandbox`` where there is no vcan0. ``--quick`` runs the bursts only.
``--core pil`` (over a bus only) runs the firmware as the Cortex-M4 image live under QEMU
(``abs-pil-ecu``); each run's ``pil.json`` holds what the target measured.

Exit status: 0 the campaign ran and held (no crash, no command above the demand the ECU was
given, no frame lost from a log); 1 it did not hold (the report says where); 2 bad input.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from abs_bench import sandbox
from abs_bench.errors import BenchError
from abs_bench.faults.campaign import (
    DEFAULT_WATCHDOG_S,
    NEVER_ACTIVE,
    campaign_cases,
    control_messages,
    run_campaign,
)
from abs_bench.faults.link import PATHS as FAULT_PATHS
from abs_bench.faults.report import write_report
from abs_bench.runs import ecu_under_test
from abs_bench.runs.buses import choose_bus
from abs_bench.runs.controllers import (
    CORES,
    DEFAULT_CONTROLLER,
    DEFAULT_CORE,
    PIL_CORE,
    controller_names,
)
from abs_dbc.vehicles import DEFAULT_VEHICLE, VEHICLES, Capability
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_plant.output_paths import writable_directory
from abs_plant.road import SurfaceProfile

DEFAULT_SURFACES = "dry_asphalt,snow"


def _say(line: str) -> None:
    print(f"abs-bench faults: {line}", file=sys.stderr, flush=True)


def _surfaces(text: str) -> list[str]:
    names = [name.strip() for name in text.split(",") if name.strip()]
    if not names:
        raise BenchError(f"Expected --surfaces as names such as {DEFAULT_SURFACES}, but got "
                         f"{text!r}.")
    for name in names:
        SurfaceProfile.uniform(name)  # an unknown surface is one line naming the known ones
    return names


def _do_faults(args: argparse.Namespace) -> int:
    if args.controller not in controller_names() or args.controller == "none":
        raise BenchError(f"Expected --controller among "
                         f"{', '.join(n for n in controller_names() if n != 'none')}, but got "
                         f"{args.controller!r}.")
    surfaces = _surfaces(args.surfaces)
    description = vehicle_description(args.vehicle)
    description.require(Capability.FAULTS, "abs-bench faults")
    if args.bus != "inprocess":
        description.require(Capability.FAULTS_ON_BUS, "abs-bench faults --bus")
    known = control_messages(args.vehicle)
    text = ",".join(known) if args.messages is None else args.messages
    messages = tuple(m.strip() for m in text.split(",") if m.strip())
    unknown = [m for m in messages if m not in known]
    if unknown or not messages:
        raise BenchError(f"Expected --messages among {', '.join(known)} (the {args.vehicle} "
                         f"car's control messages), but got {text!r}.")
    if args.watchdog_ms is not None and not args.watchdog_ms > 0:
        raise BenchError(f"Expected --watchdog-ms > 0, but got {args.watchdog_ms:g}.")
    if args.watchdog_ms is not None and args.no_watchdog:
        raise BenchError("Expected either --watchdog-ms or --no-watchdog, not both.")
    if args.bus != "inprocess" and (args.watchdog_ms is not None or args.no_watchdog):
        raise BenchError("Expected --watchdog-ms and --no-watchdog only with --bus inprocess "
                         "(a lockstep run over a bus has no watchdog in simulated time).")
    if args.bus == "inprocess" and args.fault_path != "auto":
        raise BenchError(f"Expected --fault-path only over a bus (in-process the fault model "
                         f"carries the faults), but got --fault-path {args.fault_path}.")
    if not args.end_time > 0:
        raise BenchError(f"Expected --end-time > 0, but got {args.end_time:g}.")
    if args.core == PIL_CORE and args.bus == "inprocess":
        raise BenchError("Expected a bus with --core pil (the image under QEMU is a process on "
                         "it), but got --bus inprocess: give --bus auto or "
                         "--bus <interface>:<channel>.")
    ecu = None
    if ecu_under_test.given(args):
        if args.core == PIL_CORE:
            raise BenchError("Expected --core pil or --ecu-cmd, not both (the ECU of --ecu-cmd "
                             "is its own firmware).")
        if args.bus == "inprocess":
            raise BenchError("Expected --bus with --ecu-cmd (the campaign runs another ECU as a "
                             "process on a bus, through the fault gateway).")
        if args.ecu == ecu_under_test.EXTERNAL:
            raise BenchError("Expected --ecu-cmd, not --ecu external, with faults (the fault "
                             "gateway needs the ECU on an interface of its own).")
        ecu = ecu_under_test.foreign_ecu_spec(args)
    cases = campaign_cases(messages, quick=args.quick)
    bus = None
    if args.bus != "inprocess":
        choice = choose_bus(args.bus, _say)
        if choice.kind == "sandbox":
            return sandbox.rerun_inside(args.command_line, timeout_s=args.sandbox_timeout,
                                        log=_say)
        bus = choice.bus
    out = writable_directory(args.out)  # before minutes of runs, not after

    def progress(done: int, total: int, label: str) -> None:
        if not args.quiet:
            print(f"\r[{done}/{total}] {label[:90]:<90}", end="", file=sys.stderr, flush=True)

    watchdog_s = None if args.no_watchdog else (
        DEFAULT_WATCHDOG_S if args.watchdog_ms is None else args.watchdog_ms / 1e3)
    campaign = run_campaign(surfaces, cases=cases, controller=args.controller, core=args.core,
                            bus=bus, out_dir=out, watchdog_s=watchdog_s,
                            end_time_s=args.end_time, fault_path=args.fault_path,
                            progress=progress, ecu=ecu, vehicle=args.vehicle)
    if not args.quiet:
        print(file=sys.stderr)
    paths = write_report(campaign, out)
    outcomes = [r.detected for r in campaign.results]
    print(f"{len(campaign.results)} faulted runs on {', '.join(surfaces)} "
          f"({campaign.settings['bus']}, {campaign.wall_s:.0f} s): ECU FAULT in "
          f"{outcomes.count('FAULT')}, counted only in {outcomes.count('counted')}, not noticed "
          f"in {outcomes.count('no')}, never active in {outcomes.count(NEVER_ACTIVE)}; crashes "
          f"{campaign.crashes}, "
          f"commands above the demand {campaign.torque_violations}, frames lost from the logs "
          f"{campaign.frames_lost}")
    print(f"report {paths['report']}, figure {paths['figure']}, every run in {paths['results']}")
    held = campaign.crashes == 0 and campaign.torque_violations == 0 and (
        campaign.frames_lost == 0)
    if not held:
        _say("the campaign did not hold: see the crash, cmd/demand and lost columns")
    return 0 if held else 1


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``faults`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "faults", description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help=help_line)
    parser.add_argument("--bus", default="inprocess", metavar="BUS",
                        help="inprocess (default), auto, or <interface>:<channel> (lockstep "
                             "runs with the faults in a gateway)")
    parser.add_argument("--surfaces", default=DEFAULT_SURFACES, metavar="LIST",
                        help=f"comma-separated surfaces (default {DEFAULT_SURFACES})")
    parser.add_argument("--vehicle", choices=tuple(VEHICLES), default=DEFAULT_VEHICLE,
                        help=f"the car (default {DEFAULT_VEHICLE})")
    parser.add_argument("--messages", default=None, metavar="LIST",
                        help="the messages to fault (default: the car's control messages: "
                             + "; ".join(f"{name}: {','.join(control_messages(name))}"
                                         for name in VEHICLES) + ")")
    parser.add_argument("--quick", action="store_true", help="the burst cases only")
    parser.add_argument("--controller", default=DEFAULT_CONTROLLER, metavar="NAME")
    parser.add_argument("--core", choices=(*CORES, PIL_CORE), default=DEFAULT_CORE,
                        help="python (default), c (SIL) or pil (the Cortex-M4 image live "
                             "under QEMU; over a bus only)")
    parser.add_argument("--end-time", type=float, default=5.0, metavar="S",
                        help="each run's end time [s] (default 5)")
    parser.add_argument("--watchdog-ms", type=float, metavar="MS",
                        help="in-process: the ECU's watchdog in simulated time (default 20)")
    parser.add_argument("--no-watchdog", action="store_true",
                        help="in-process: no watchdog, as in a lockstep bus run")
    parser.add_argument("--fault-path", choices=FAULT_PATHS, default="auto",
                        help="over a bus: which gateway carries the faults (default auto)")
    parser.add_argument("--out", default="faults-out", metavar="DIR",
                        help="output directory (default faults-out)")
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    ecu_under_test.add_ecu_arguments(parser)
    parser.add_argument("--sandbox-timeout", type=float, default=7200.0, metavar="S",
                        help="with --bus auto in the sandbox: stop it after S seconds")
    parser.set_defaults(func=_do_faults)
