"""``abs-bench run``: one emergency stop (or one per surface), over the bus or in-process, shown.

Starts ``abs-ecu`` and ``abs-plant`` as separate processes on the chosen bus and runs the
scenario (``--bus <interface>:<channel>``), or runs both cores in this process without CAN
(``--bus inprocess``, the fast path). ``--bus auto`` (the default) takes vcan0 when it is up;
where it is not, it re-runs the whole command inside ``abs-bench sandbox`` (User-Mode Linux with
vcan0) when that can be had, and otherwise says why neither works and falls back to in-process.

Writes into ``--out``: ``bus.log`` (every frame, candump format; ``--log-format asc|blf`` for
Vector's), ``trace.csv``, ``summary.json`` (the plant's keys plus rise and settling time,
overshoot, steady slip, adhesion utilisation, deadline misses), ``scenario.json`` and the
figures. ``--surface all`` runs the four surfaces into ``<out>/<surface>/`` and draws each
figure with all four in ``<out>``.

``--vehicle four-wheel`` runs the four-wheel car and its ECU instead (four wheel speeds and an
inertial sensor on the bus, no vehicle speed): ``--surface`` then takes a profile for both
sides or ``LEFT/RIGHT`` (``dry_asphalt/snow`` is a μ-split), the table shows the braking figures
against the μ_peak bound, locks, steering and the reference speed's error, and the figure is
the run's wheel speeds, slips, torques, yaw and steering (``four_wheel.png``). ``--slip-target
fixed|adaptive`` chooses the ECU's slip target (the quarter car's default is fixed, the paper's
0.1; the four-wheel car's adaptive).

A run's numbers stand only if the run kept its contract (:mod:`abs_link.run_contract`): a
lockstep run answered tick by tick by one ECU, a real-time run with few enough deadline misses.
A real-time run first makes a short real-time trial on the same bus against a real ``abs-ecu``
and is refused when the tick cannot hold it (``--force`` runs anyway). The table's ``valid``
column says which runs stand, and the ECU's own faults are in it too; ``summary.json`` has the
details (``contract``, ``ecu_faults``, ``realtime_trial``, ``environment``: where the run ran
and what a system call cost there).

``--fault SPEC`` (repeatable; also a scenario file's ``faults`` list) runs on a hostile bus:
drop, corrupt, delay, duplicate, replay, freeze, babble, silence or down, on a message, in a
window of simulated time, with a seed (:mod:`abs_link.fault_spec` has the syntax). In-process
the fault model sits in front of the ECU; over a bus each node gets an interface of its own
with the kernel's CAN gateway or the bench's gateway process between
(:mod:`abs_bench.faults.link`; ``--fault-path`` chooses), and ``bus-ecu.log`` records the ECU's
side. A faulted run's contract shows what the faults did to the exchange; it does not fail the
run (the run is still a function of its seeds).

``--secoc on`` runs both nodes with SecOC-style authenticated wheel speeds and command
(WheelSpeed and BrakeTorqueCmd, or the four-wheel car's; :mod:`abs_dbc.secoc_nodes`; the key
of ``--secoc-key`` or ``ABS_BENCH_SECOC_KEY``, made by ``scripts/setup``), in-process and on a
bus alike; the control is the same, and ``summary.json`` adds what each side rejected
(``secoc``, ``ecu_secoc``). Faults and SecOC compose: a fault on the wheel speeds or the command
hits the secured frame that carries it.

Exit status: 0 every run stands; 2 bad input or a failed node; 3 a run broke its contract
(not with ``--force``, nor with faults injected); 4 the bus was lost under a run.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import Any

from tqdm import tqdm

from abs_bench import sandbox
from abs_bench.errors import BenchError
from abs_bench.faults.link import PATHS as FAULT_PATHS
from abs_bench.logs.buslog import DEFAULT_LOG_NAME
from abs_bench.reports.results import run_table, write_json
from abs_bench.reports.vehicles import report_of
from abs_bench.runs import ecu_under_test, firmware_tree
from abs_bench.runs.buses import BusChoice, choose_bus
from abs_bench.runs.controllers import (
    CORES,
    DEFAULT_CONTROLLER,
    DEFAULT_CORE,
    NONE,
    PIL_CORE,
    controller_names,
    ecu_spec,
)
from abs_bench.runs.live_pil import run_live_over_bus
from abs_bench.runs.orchestrate import (
    RunOutcome,
    run_inprocess_logged,
    run_over_bus,
)
from abs_bench.runs.run_dir import (
    check_inputs_outside,
    prepare_run_dir,
    run_artefact_names,
)
from abs_bench.runs.run_summary import add_fault_keys, run_summary
from abs_dbc import default_codec
from abs_dbc.secoc_keys import add_secoc_arguments, key_path, load_key
from abs_dbc.vehicles import DEFAULT_VEHICLE, Capability
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_ecu.channel_sets import REAR_AXLE_MODES
from abs_ecu.settings_cli import SettingsOptions
from abs_ecu.slip_target import SLIP_TARGET_MODES
from abs_ecu.variants import settings_types
from abs_link.fault_spec import EXAMPLE as FAULT_EXAMPLE
from abs_link.fault_spec import KINDS as FAULT_KINDS
from abs_link.fault_spec import parse_faults
from abs_link.run_contract import describe_broken
from abs_plant.app import check_scenario_fits_the_wire
from abs_plant.cli_args import add_scenario_arguments
from abs_plant.trace import write_trace_csv
from abs_plant.tyre import SURFACES
from abs_plant.vehicle import add_vehicle_arguments, other_vehicles_options, scenario_from_args

ALL_SURFACES = "all"
EXIT_CONTRACT_BROKEN = 3
EXIT_BUS_LOST = 4
#: The controller variants' settings as options (``--pid-kp`` …), as ``abs-ecu`` has them.
_SETTINGS_OPTIONS = SettingsOptions(settings_types())


def _say(line: str) -> None:
    print(f"abs-bench run: {line}", file=sys.stderr, flush=True)


#: Any vehicle's scenario (:mod:`abs_plant.vehicle`).
AnyScenario = Any


def _vehicle(args: argparse.Namespace) -> str:
    return getattr(args, "vehicle", None) or DEFAULT_VEHICLE


def _scenarios(args: argparse.Namespace) -> list[tuple[str, AnyScenario]]:
    """(label, scenario) per run: one, or the four surfaces for ``--surface all``.

    ``--fault`` specs come after the scenario file's own ``faults``.
    """
    extra = parse_faults(getattr(args, "fault", None) or [])
    if extra:
        vehicle_description(_vehicle(args)).require(Capability.FAULTS, "--fault")

    def scenario(surface: str | None = None) -> AnyScenario:
        built = scenario_from_args(args, surface=surface)
        return built.replace(faults=(*built.faults, *extra)) if extra else built

    if args.surface == ALL_SURFACES:
        return [(name, scenario(name)) for name in SURFACES]
    one = scenario()
    return [(one.road_string.replace("/", "|"), one)]


def _spec(args: argparse.Namespace, secoc_key: Path | None = None,
          scenario: AnyScenario | None = None) -> Any:
    """The run's ECU (:func:`~abs_bench.runs.controllers.ecu_spec`, or the one ``--ecu-cmd`` /
    ``--ecu external`` names) from the options; it commands the valves of the scenario's
    hydraulic modulator if it has one (``actuator``, else ``--actuator``)."""
    if ecu_under_test.given(args):
        return ecu_under_test.foreign_ecu_spec(args)
    if firmware_tree.given(args):
        return firmware_tree.fw_src_spec(args.fw_src, _vehicle(args), secoc_key)
    return ecu_spec(args.controller, getattr(args, "core", DEFAULT_CORE), _settings(args),
                    secoc_key=secoc_key, vehicle=_vehicle(args),
                    slip_target=getattr(args, "slip_target", None),
                    rear_axle=getattr(args, "rear_axle", None),
                    actuator=getattr(scenario, "actuator", None) or getattr(args, "actuator",
                                                                             None))


def _settings(args: argparse.Namespace) -> dict[str, int]:
    """The controller settings given as options, as the firmware's integers."""
    return _SETTINGS_OPTIONS.overrides(args, args.controller)


def _check_args(args: argparse.Namespace) -> None:
    if firmware_tree.given(args):
        if ecu_under_test.given(args):
            raise BenchError("Expected --fw-src or --ecu-cmd / --ecu external, not both.")
        ignored = [option for option in ("--controller", "--core", "--torque-nm",
                                         "--slip-target", "--rear-axle")
                   if any(word == option or word.startswith(f"{option}=")
                          for word in getattr(args, "command_line", []))]
        if ignored:
            raise BenchError(f"Expected no {', '.join(ignored)} with --fw-src (they choose the "
                             "bench's own ECU; the tree carries its own).")
    if ecu_under_test.given(args):
        ignored = [option for option in ("--controller", "--core", "--torque-nm")
                   if any(word == option or word.startswith(f"{option}=")
                          for word in getattr(args, "command_line", []))]
        if ignored:
            raise BenchError(f"Expected no {', '.join(ignored)} with --ecu-cmd or --ecu "
                             "external (they choose the bench's own ECU).")
    if args.controller not in controller_names():
        raise BenchError(f"Expected --controller among {', '.join(controller_names())}, but got "
                         f"{args.controller!r}.")
    if args.controller == NONE and args.torque_nm is None:
        raise BenchError("Expected --torque-nm with --controller none (an open-loop run).")
    if args.controller != NONE and args.torque_nm is not None:
        raise BenchError("Expected --torque-nm only with --controller none; the controller "
                         f"{args.controller!r} sets the torque itself.")
    wire = vehicle_description(_vehicle(args)).wire
    command = wire.message("command")
    signal = wire.signals(command)[0]
    torque = default_codec().spec(command).signals[signal]
    if args.torque_nm is not None and not torque.minimum <= args.torque_nm <= torque.maximum:
        raise BenchError(f"Expected --torque-nm within {torque.describe_range(True)} (the DBC's "
                         f"{signal}), but got {args.torque_nm:g}.")
    if args.controller == NONE and getattr(args, "secoc", "off") == "on":
        raise BenchError("Expected --secoc off with --controller none (SecOC authenticates the "
                         "link to the ECU; an open-loop run has none).")
    if args.controller == NONE and args.mode == "realtime":
        raise BenchError("Expected --mode lockstep for an open-loop run (there is no ECU to "
                         "keep up with).")
    if getattr(args, "secoc", "off") == "on":
        vehicle_description(_vehicle(args)).require(Capability.SECOC, "--secoc on")
    if args.mode == "realtime":
        vehicle_description(_vehicle(args)).require(Capability.REALTIME, "--mode realtime")
    if given := other_vehicles_options(args):
        raise BenchError("Expected " + ", ".join(f"{option} only with --vehicle {name}"
                                                 for option, name in given)
                         + f" (a {_vehicle(args)} run would ignore them).")


def _check_bus_options(args: argparse.Namespace, runs: list[tuple[str, AnyScenario]],
                       choice: BusChoice) -> None:
    """Refuse the options that the chosen bus, or the absence of faults, would ignore."""
    inprocess = choice.kind == "inprocess"
    if inprocess and getattr(args, "core", DEFAULT_CORE) == PIL_CORE:
        raise BenchError("Expected a bus with --core pil (the image under QEMU is a process on "
                         "the bus, never in-process), but the run is in-process"
                         + ("" if args.bus == "inprocess" else
                            f" (--bus {args.bus} found no bus here)") + ".")
    if inprocess and ecu_under_test.given(args):
        raise BenchError("Expected a bus with --ecu-cmd or --ecu external (another ECU runs as "
                         "a process on the bus, never in-process), but the run is in-process"
                         + ("" if args.bus == "inprocess" else
                            f" (--bus {args.bus} found no bus here)") + ".")
    if inprocess and args.mode != "lockstep":
        raise BenchError(f"Expected --mode lockstep with --bus inprocess (in-process there is "
                         f"no wall clock to keep up with), but got --mode {args.mode}"
                         + ("" if args.bus == "inprocess" else
                            f" and --bus {args.bus} runs in-process here") + ".")
    faults = any(getattr(scenario, "faults", ()) for _label, scenario in runs)
    if args.fault_path != "auto" and inprocess:
        raise BenchError(f"Expected --fault-path only over a bus (in-process the fault model "
                         f"carries the faults), but got --fault-path {args.fault_path} with "
                         "--bus inprocess.")
    if args.fault_path != "auto" and not faults:
        raise BenchError(f"Expected --fault-path only with --fault (it chooses the gateway that "
                         f"carries them), but got --fault-path {args.fault_path} without one.")
    if args.sim_watchdog_ms is not None and not inprocess:
        raise BenchError("Expected --sim-watchdog-ms only with --bus inprocess (over a bus the "
                         "ECU keeps its own watchdog).")
    if args.sim_watchdog_ms is not None and not faults:
        raise BenchError("Expected --sim-watchdog-ms only with --fault (it is the ECU's "
                         "watchdog between the fault model and the ECU).")
    if args.sim_watchdog_ms is not None and not (math.isfinite(args.sim_watchdog_ms)
                                                 and args.sim_watchdog_ms > 0):
        raise BenchError(f"Expected --sim-watchdog-ms > 0 and finite, but got "
                         f"{args.sim_watchdog_ms:g}.")


def _secoc_key(args: argparse.Namespace) -> Path | None:
    """The SecOC key file of ``--secoc on`` (checked: it loads), or None for off."""
    if getattr(args, "secoc", "off") != "on":
        return None
    path = key_path(args.secoc_key).absolute()
    load_key(path)  # a missing or bad key is one line now, not a failed node later
    return path


def _check_runs(runs: list[tuple[str, AnyScenario]], args: argparse.Namespace) -> None:
    """Everything a run would refuse once started, refused before --out is touched.

    The plant's side: every value the scenario makes the plant send fits the DBC's range
    (:func:`~abs_plant.app.check_scenario_fits_the_wire`). The firmware's: it accepts the
    control tick (building the in-process ECU makes the checks ``abs-ecu`` makes).
    """
    for _label, scenario in runs:
        check_scenario_fits_the_wire(scenario)
        if scenario.faults and args.controller == NONE:
            raise BenchError("Expected a controller with --fault (an open-loop run has no "
                             "link to the ECU to fault).")
    for _label, scenario in runs:
        spec = _spec(args, scenario=scenario)
        if spec is not None and spec.is_bench_ecu:
            spec.make_app(scenario.control_tick_s)


def run_one(
    label: str, scenario: AnyScenario, choice: BusChoice, args: argparse.Namespace, out: Path
) -> tuple[RunOutcome, dict[str, Any]]:
    """One run into ``out``: outputs written, summary completed with the metrics."""
    secoc_key = _secoc_key(args)
    spec = _spec(args, secoc_key, scenario)
    log_path = out / f"{Path(DEFAULT_LOG_NAME).stem}.{args.log_format}"
    out.mkdir(parents=True, exist_ok=True)
    live = spec is not None and getattr(args, "core", DEFAULT_CORE) == PIL_CORE
    measured: dict[str, Any] | None = None
    bar = tqdm(total=scenario.end_tick, desc=label, unit="tick", delay=1.0, leave=False,
               file=sys.stderr, disable=args.quiet or None)

    def progress(ticks: int) -> None:
        bar.update(max(0, ticks - bar.n))

    try:
        if choice.kind == "inprocess":
            watchdog_ms = getattr(args, "sim_watchdog_ms", None)
            outcome = run_inprocess_logged(
                scenario, spec, log_path, open_loop_torque_nm=args.torque_nm,
                progress=progress, watchdog_s=None if watchdog_ms is None else watchdog_ms / 1e3,
                secoc_key=secoc_key)
            write_trace_csv(outcome.trace, out / "trace.csv")
            write_json(scenario.to_mapping(), out / "scenario.json")
        else:
            assert choice.bus is not None
            options = {"mode": args.mode, "open_loop_torque_nm": args.torque_nm,
                       "progress": progress, "force": getattr(args, "force", False),
                       "fault_path": getattr(args, "fault_path", "auto"),
                       "secoc_key": secoc_key}
            if live:
                outcome, measured = run_live_over_bus(scenario, spec, choice.bus, out,
                                                      log_path, **options)
            else:
                outcome = run_over_bus(scenario, spec, choice.bus, out, log_path, **options)
    finally:
        bar.close()
    summary = run_summary(outcome, scenario, controller=args.controller,
                          core=getattr(args, "core", DEFAULT_CORE), bus=choice.bus,
                          mode=args.mode, slip_target=getattr(args, "slip_target", None),
                          settings=_settings(args), rear_axle=getattr(args, "rear_axle", None))
    add_fault_keys(summary, outcome, scenario)
    if measured is not None:
        summary["pil"] = measured
    if spec is not None and not spec.is_bench_ecu:
        ecu_under_test.mark_summary(summary, spec)
    if firmware_tree.given(args):
        firmware_tree.mark_summary(summary, args.fw_src)
    write_json(summary, out / "summary.json")
    if not args.no_plots:
        title = f"{label}, {summary['controller']}, {summary['bus']}"
        report_of(scenario).write_figures(label, outcome.trace, out, title, scenario)
    for warning in outcome.warnings:
        _say(f"warning: {warning}")
    for fault in summary.get("faults") or ():
        # The kernel's gateway keeps no per-fault counts: silence is not "never active" there.
        if fault.get("via") != "kernel" and not fault.get("hit"):
            _say(f"{label}: {fault.get('fault')} never became active: it hit no frame of the "
                 "run")
    return outcome, summary


def _do_run(args: argparse.Namespace) -> int:
    _check_args(args)
    _secoc_key(args)
    runs = _scenarios(args)  # validates the scenario options before anything starts
    _check_runs(runs, args)
    report = report_of(runs[0][1])
    if getattr(args, "scenario", None):
        # --surface all runs into one subdirectory per surface: those names are the run's too.
        check_inputs_outside(args.out, [args.scenario], owned=run_artefact_names())
        for surface in SURFACES:
            check_inputs_outside(Path(args.out) / surface, [args.scenario],
                                 owned=run_artefact_names())
    choice = choose_bus(args.bus, _say)
    _check_bus_options(args, runs, choice)
    out = prepare_run_dir(args.out)  # only now: a refused run leaves the last one's files alone
    if choice.kind == "sandbox":
        return sandbox.rerun_inside(args.command_line, timeout_s=args.sandbox_timeout,
                                    log=_say)
    traces: dict[str, Any] = {}
    rows = []
    summaries: dict[str, Any] = {}
    for label, scenario in runs:
        run_dir = out / label if len(runs) > 1 else out
        outcome, summary = run_one(label, scenario, choice, args, run_dir)
        traces[label] = outcome.trace
        summaries[label] = summary
        rows.append(report.table_row(label, summary))
    if len(runs) > 1:
        write_json(summaries, out / "summary.json")
        if not args.no_plots and report.write_overview is not None:
            report.write_overview(traces, out, f"all surfaces, {args.controller}")
    where = "in-process (no CAN)" if choice.bus is None else f"on {choice.bus}"
    ecu_name = (_spec(args).name if ecu_under_test.given(args) or firmware_tree.given(args)
                else args.controller)
    print(f"{ecu_name} {where}, {runs[0][1].initial_speed_m_s:g} m/s, "
          f"tick {runs[0][1].control_tick_s * 1000:g} ms")
    print(run_table(report.table_headers, rows))
    extra = None if report.extra_table is None else report.extra_table(summaries)
    if extra is not None:
        print(extra)
    print(f"bus log, trace, summary.json and plots in {out.absolute()}")
    return _verdict(summaries, forced=args.force)


def _verdict(summaries: dict[str, Any], *, forced: bool) -> int:
    """Say which runs do not stand, and the exit status that goes with it."""
    status = 0
    for label, summary in summaries.items():
        if summary.get("end_reason") == "bus_lost":
            _say(f"{label}: the bus was lost under the run; trace.csv and summary.json hold "
                 "what was recorded until then")
            status = EXIT_BUS_LOST
            continue
        broken = describe_broken(summary.get("contract") or {})
        if broken and summary.get("faults"):
            _say(f"{label}: {broken}: as the faults injected made it "
                 f"({', '.join(f['fault'] for f in summary['faults'])})")
            continue
        if broken:
            _say(f"{label}: {broken}: its figures do not stand"
                 + (" (--force: exit status 0)" if forced else ""))
            if not forced and status == 0:
                status = EXIT_CONTRACT_BROKEN
    return status


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``run`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "run",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help=help_line,
    )
    parser.add_argument("--bus", default="auto", metavar="BUS",
                        help="auto (default), inprocess, or <interface>:<channel> such as "
                             "socketcan:vcan0")
    parser.add_argument("--core", choices=(*CORES, PIL_CORE), default=DEFAULT_CORE,
                        help="the firmware: the Python model (default), the C firmware built "
                             "for the host (SIL; abs-ecu runs either), or pil: the Cortex-M4 "
                             "image live under QEMU, bridged to the bus over its UART "
                             "(abs-pil-ecu; a bus run only, summary.json's pil has its "
                             "instructions per tick)")
    parser.add_argument("--controller", default=DEFAULT_CONTROLLER, metavar="NAME",
                        help=f"one of {', '.join(controller_names())} (default "
                             f"{DEFAULT_CONTROLLER}); none runs open loop with --torque-nm")
    parser.add_argument("--torque-nm", type=float, metavar="NM",
                        help="open-loop brake torque command [N·m] (with --controller none)")
    parser.add_argument("--mode", choices=("lockstep", "realtime"), default="lockstep",
                        help="over a bus: lockstep (default, as fast as the bus allows) or "
                             "realtime (the plant ticks on the wall clock)")
    parser.add_argument("--out", default="bench-out", metavar="DIR",
                        help="output directory (default: bench-out)")
    parser.add_argument("--log-format", choices=("log", "asc", "blf"), default="log",
                        help="bus log format: log (candump, default), asc or blf")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--sandbox-timeout", type=float, default=1800.0, metavar="S",
                        help="stop the sandbox after S seconds (default 1800)")
    parser.add_argument("--force", action="store_true",
                        help="run in real time even when the trial made first says the bus is "
                             "too slow for the tick, and exit 0 when a run breaks its contract")
    parser.add_argument("--fault", action="append", metavar="SPEC",
                        help="a fault on the plant-ECU link, e.g. "
                             f"{FAULT_EXAMPLE} (repeatable; kinds: {', '.join(FAULT_KINDS)})")
    parser.add_argument("--fault-path", choices=FAULT_PATHS, default="auto",
                        help="over a bus: the kernel's CAN gateway, the bench's gateway "
                             "process, or auto (the kernel where it can; default)")
    parser.add_argument("--sim-watchdog-ms", type=float, metavar="MS",
                        help="in-process with faults: run the ECU's watchdog in simulated time "
                             "(abs-ecu's is 20 ms; a lockstep bus run has none)")
    parser.add_argument("--slip-target", choices=SLIP_TARGET_MODES, default=None,
                        help="the ECU's slip target: fixed (the calibration's 0.1; the quarter "
                             "car's default) or adaptive (per wheel from the road the ECU sees; "
                             "the four-wheel car's default)")
    parser.add_argument("--rear-axle", choices=REAR_AXLE_MODES, default=None,
                        help="four-wheel: the rear axle select-low (default) or individual")
    add_secoc_arguments(parser)
    ecu_under_test.add_ecu_arguments(parser)
    firmware_tree.add_fw_src_argument(parser)
    add_scenario_arguments(parser)
    add_vehicle_arguments(parser)
    _SETTINGS_OPTIONS.add_to(parser)
    parser.set_defaults(func=_do_run)
