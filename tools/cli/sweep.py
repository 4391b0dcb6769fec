"""``abs-bench sweep``: a campaign of runs as one command, in parallel, into a Parquet dataset.

``abs-bench sweep [-f CAMPAIGN.toml] [axis options]`` runs the product (or, with ``--sample N``,
a random sample) of the campaign's axes — vehicles, surface profiles, initial speeds, pedal
profiles, controllers and their settings, ticks, noise and its seeds, cores, buses, SecOC off or
on, the ECU's slip target (fixed or adaptive), fault schedules (``--fault SPEC``, in-process) —
one run per point, on a local pool of worker processes (one per core) or on a Dask cluster
(``--dask tcp://HOST:8786``; ``--dask local`` starts an announced local one). Each run's row (its
``summary.json``, flattened) goes into ``--out DATASET/campaign=NAME/`` as Parquet; a campaign
run again skips the runs already there, so an interrupted one resumes. Options given beside a
file replace that axis of the file. The file format is :mod:`abs_bench.campaigns.spec`'s.

``abs-bench sweep report DATASET`` writes a Markdown report with heatmaps from the dataset
(DuckDB queries): stopping distance over the constant-slip bound and adhesion utilisation by
surface × speed × controller, failed runs, the worst cases with the command that makes each
one again.

Exit status: 0 every run finished; 3 some runs failed (their rows say why); 2 bad input;
130 interrupted (what finished is kept).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import sys
from pathlib import Path
from typing import Any

from abs_bench import sandbox
from abs_bench.campaigns import CampaignError
from abs_bench.campaigns.spec import (
    BUS_MODES,
    SECOC_MODES,
    Campaign,
    RunSpec,
    campaign_from_mapping,
    load_campaign_file,
)
from abs_bench.errors import TerminatedError
from abs_bench.runs.controllers import CORES, DEFAULT_CORE, PIL_CORE
from abs_bench.runs.ecu_under_test import ECU_CMD, command_ecu_spec
from abs_dbc.secoc_keys import key_path, load_key
from abs_dbc.vehicles import DEFAULT_VEHICLE, VEHICLES
from abs_ecu.slip_target import SLIP_TARGET_MODES

# Dask, pyarrow and DuckDB are imported by the commands that use them (schedule, report), not
# when abs-bench builds its parser: every other command starts without them.

EXIT_RUNS_FAILED = 3
#: Most local worker processes a CPU: more only contend for it (and a typo could fork
#: thousands).
MAX_WORKERS_PER_CPU = 8
DEFAULT_DATASET = "sweeps"
#: ``local``, or a scheduler address as Dask takes it (``tcp://host:8786``, ``host:8786``).
_ADDRESS = re.compile(r"(local|[a-z][a-z0-9+.-]*://\S+|[^\s/:]+:\d+)\Z")
#: ``--setting CONTROLLER:NAME=V[,V…]``.
_SETTING = re.compile(r"([a-z0-9-]+):([a-z0-9_]+)=(-?\d+(?:,-?\d+)*)\Z")


def _say(line: str) -> None:
    print(f"abs-bench sweep: {line}", file=sys.stderr, flush=True)


# -- the campaign from a file and options -------------------------------------------------------


def campaign_mapping(args: argparse.Namespace) -> dict[str, Any]:
    """The campaign the file and the options describe, as plain data (options win)."""
    mapping = load_campaign_file(args.campaign) if args.campaign else {}
    if args.name is not None:
        mapping["name"] = args.name
    if args.sample is not None:
        mapping["sample"] = args.sample
    if args.sample_seed is not None:
        mapping["sample_seed"] = args.sample_seed
    scenario = dict(mapping.get("scenario") or {})
    for dest, field in (("end_time", "end_time_s"), ("stop_speed", "stop_speed_m_s"),
                        ("substeps", "substeps")):
        if getattr(args, dest) is not None:
            scenario[field] = getattr(args, dest)
    if scenario:
        mapping["scenario"] = scenario
    axes = dict(mapping.get("axes") or {})
    for dest, axis, factor in (("surface", "surface", None), ("speed", "initial_speed_m_s", None),
                               ("pedal", "pedal", None), ("tick_ms", "control_tick_s", 1e-3),
                               ("seed", "noise_seed", None),
                               ("wheel_noise", "wheel_speed_noise_rad_s", None),
                               ("vehicle_noise", "vehicle_speed_noise_m_s", None),
                               ("core", "core", None), ("bus", "bus", None),
                               ("secoc", "secoc", None), ("vehicle", "vehicle", None),
                               ("slip_target", "slip_target", None)):
        values = getattr(args, dest)
        if values is not None:
            axes[axis] = [v * factor for v in values] if factor else list(values)
    if args.controller is not None:
        axes["controller"] = list(args.controller)
    if args.setting:
        axes["controller"] = _with_settings(axes.get("controller", ["flc-vzlc"]), args.setting)
    if args.fault:
        axes["faults"] = [list(args.fault)]
    if axes:
        mapping["axes"] = axes
    return mapping


def _with_settings(controllers: Any, settings: list[str]) -> list[Any]:
    """The controller axis with ``--setting CONTROLLER:NAME=V,…`` added to its entries."""
    if not isinstance(controllers, list):
        raise CampaignError(f"Expected axis controller to be a list, but got {controllers!r}.")
    entries = [dict(c) if isinstance(c, dict) else {"name": c} for c in controllers]
    for text in settings:
        match = _SETTING.match(text)
        if match is None:
            raise CampaignError("Expected --setting CONTROLLER:NAME=VALUE[,VALUE…] with firmware "
                                f"integers (e.g. pid:kp_dnm=40000,60000), but got {text!r}.")
        controller, name, values = match.groups()
        targets = [e for e in entries if e.get("name") == controller]
        if not targets:
            raise CampaignError(f"Expected --setting {text} for a controller of the campaign "
                                f"({', '.join(str(e.get('name')) for e in entries)}), but "
                                f"{controller} is not one.")
        for entry in targets:
            entry["settings"] = {**dict(entry.get("settings") or {}),
                                 name: [int(v) for v in values.split(",")]}
    return entries


# -- sweep --------------------------------------------------------------------------------------


def _check_buses(campaign: Campaign, local: bool) -> bool:
    """Whether the campaign must run inside one sandbox (netns runs on a host without CAN).

    Raises
    ------
    CampaignError
        Bus runs that cannot be had here.
    """
    if not local:
        # The workers are elsewhere: their kernels and sandboxes decide, and a run that cannot
        # be had there says so in its row.
        return False
    buses = {run.bus for run in campaign.runs}
    if "sandbox" in buses:
        reason = sandbox.unavailable_reason()
        if reason is not None:
            raise CampaignError(f"Expected a sandbox for the runs on bus sandbox, but {reason}.")
        if "netns" in buses and not sandbox.kernel_has_can():
            raise CampaignError("Expected bus netns or bus sandbox in one campaign on a host "
                                "without CAN, not both: netns runs the campaign inside one "
                                "sandbox, and a sandbox does not nest.")
    if "netns" not in buses or sandbox.kernel_has_can():
        return False
    reason = sandbox.unavailable_reason()
    if reason is not None:
        raise CampaignError("Expected a kernel with CAN for the runs on bus netns (or the "
                            f"sandbox, to run the campaign in), but {reason}.")
    return True


def with_ecu_cmd(campaign: Campaign, template: str | None) -> Campaign:
    """Every run of ``campaign`` with the ECU of ``--ecu-cmd`` (unchanged for None); the runs'
    controller is ``ecu-cmd`` and their core the default (the row's ``ecu_under_test_command``
    says what ran).

    Raises
    ------
    CampaignError
        A run in-process or with SecOC on, a slip target, or axes of the bench's ECU
        (controller, core) that would only repeat the same run.
    """
    if template is None:
        return campaign
    command_ecu_spec(template)  # a bad CMD is one line now
    bad = sorted({f"bus {r.bus}" if r.bus == "inprocess" else "secoc on"
                  for r in campaign.runs if r.bus == "inprocess" or r.secoc == "on"})
    if bad:
        raise CampaignError(f"Expected --bus netns or sandbox and SecOC off with --ecu-cmd (the "
                            f"ECU is a process on the bus), but the campaign has {', '.join(bad)}.")
    runs = tuple(dataclasses.replace(r, controller=ECU_CMD, settings=(), core=DEFAULT_CORE,
                                     ecu_cmd=template, slip_target=None) for r in campaign.runs)
    if any(r.slip_target is not None for r in campaign.runs):
        raise CampaignError("Expected no slip_target axis with --ecu-cmd (it chooses the bench's "
                            "own ECU's slip target; another ECU runs its own).")
    if len(set(runs)) < len(runs):
        raise CampaignError("Expected no controller or core axis with --ecu-cmd (they choose the "
                            "bench's own ECU; with another they would repeat the same runs).")
    return dataclasses.replace(campaign, runs=runs)


def _do_sweep(args: argparse.Namespace) -> int:
    if getattr(args, "sweep_command", None) == "report":
        return _do_report(args)
    from abs_bench.campaigns.dataset import partition_lock
    from abs_bench.campaigns.schedule import (
        LOCAL,
        MAX_BATCH,
        CampaignOutcome,
        ClusterChoice,
        plan,
        run_plan,
        throughput_lines,
    )

    if args.dask is not None and not _ADDRESS.match(args.dask):
        raise CampaignError(f"Expected --dask local or a scheduler address such as "
                            f"tcp://HOST:8786, but got {args.dask!r}.")
    if args.workers is not None and args.dask not in (None, LOCAL):
        raise CampaignError("Expected --workers only with the local pool (an existing Dask "
                            "cluster has its own workers).")
    most = MAX_WORKERS_PER_CPU * (os.cpu_count() or 1)
    if args.workers is not None and not 1 <= args.workers <= most:
        raise CampaignError(f"Expected --workers within [1, {most}] ({MAX_WORKERS_PER_CPU} "
                            f"processes a CPU: runs are CPU-bound), but got {args.workers}.")
    if args.batch is not None and not 1 <= args.batch <= MAX_BATCH:
        raise CampaignError(f"Expected --batch within [1, {MAX_BATCH}] (runs a Dask task), but "
                            f"got {args.batch}.")
    campaign = with_ecu_cmd(campaign_from_mapping(campaign_mapping(args)), args.ecu_cmd)
    choice = ClusterChoice(address=args.dask, workers=args.workers)
    if choice.local and any(run.secoc == "on" for run in campaign.runs):
        load_key(key_path())  # the workers' key, here: a bad one is one line now, not each row
    if _check_buses(campaign, choice.local):
        _say("bus netns: this host's kernel has no CAN, so the campaign runs inside one "
             "sandbox, each worker on a vcan0 of its own there")
        result = sandbox.run([sys.executable, "-m", "abs_bench.cli", *args.command_line],
                             timeout_s=args.sandbox_timeout, log=_say)
        return result.returncode
    root = Path(args.out)
    if args.dry_run:
        todo = plan(campaign, root, retry_failed=args.retry_failed)
        for line in todo.lines(root):
            print(line)
        for task in todo.todo[:args.dry_run_list]:
            print(f"  {task['run_key'][:12]}  "
                  f"{RunSpec.from_parameters(task['parameters']).describe()}")
        if len(todo.todo) > args.dry_run_list:
            print(f"  … and {len(todo.todo) - args.dry_run_list} more")
        return 0
    # One sweep of a campaign at a time: planned and written under the partition's lock.
    with partition_lock(root, campaign.name):
        todo = plan(campaign, root, retry_failed=args.retry_failed)
        for line in todo.lines(root):
            print(line)
        outcome = CampaignOutcome(planned=len(todo.todo))
        try:
            run_plan(todo, root, choice, quiet=args.quiet, say=_say, outcome=outcome,
                     batch=args.batch)
        except (KeyboardInterrupt, TerminatedError):
            print(f"interrupted: {outcome.kept} runs kept in {root}, "
                  f"{outcome.not_run} not run; the same command resumes")
            raise
    for line in throughput_lines(outcome):
        print(line)
    print(f"{outcome.done} runs finished, {outcome.failed} failed; rows in "
          f"{root / ('campaign=' + campaign.name)}; report: abs-bench sweep report {root}")
    return EXIT_RUNS_FAILED if outcome.failed else 0


def _do_report(args: argparse.Namespace) -> int:
    from abs_bench.campaigns.report import write_report

    root = Path(args.dataset)
    out = Path(args.report_out) if args.report_out else root / "report"
    if args.worst < 0:
        raise CampaignError(f"Expected --worst >= 0, but got {args.worst}.")
    done = write_report(root, out, campaign=args.report_name, worst=args.worst,
                        all_code=args.all_code)
    print(f"report of {len(done.campaigns)} campaigns ({', '.join(done.campaigns)}): "
          f"{done.path} with {len(done.figures)} heatmaps")
    return 0


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``sweep`` (and ``sweep report``) on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "sweep",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help=help_line,
    )
    parser.add_argument("-f", "--campaign", metavar="FILE",
                        help="campaign file (.toml or .json); options replace its axes")
    parser.add_argument("--name", metavar="NAME",
                        help="the campaign's name, its partition in the dataset (default: the "
                             "file's stem, or sweep-<hash of the options>)")
    parser.add_argument("--out", default=DEFAULT_DATASET, metavar="DATASET",
                        help=f"the Parquet dataset's directory (default {DEFAULT_DATASET})")
    parser.add_argument("--dask", metavar="ADDRESS",
                        help="run on the Dask scheduler at ADDRESS (tcp://HOST:8786), or "
                             "'local' for an announced local cluster (default: a local pool "
                             "of one worker process per core)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="worker processes of the local pool (default: one per core)")
    parser.add_argument("--batch", type=int, metavar="N",
                        help="runs a Dask task (default: measured at the start, so that the "
                             "scheduling stays under 5 %% of the work)")
    parser.add_argument("--retry-failed", action="store_true",
                        help="run again the runs whose rows say they failed")
    parser.add_argument("--dry-run", action="store_true",
                        help="say what would run, and run nothing")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--sandbox-timeout", type=float, default=86400.0, metavar="S",
                        help="with bus netns on a host without CAN: stop the sandbox the "
                             "campaign runs in after S seconds (default 86400)")
    parser.set_defaults(dry_run_list=20)
    axes = parser.add_argument_group(
        "axes", "each takes one or more values; the campaign is their product")
    axes.add_argument("--surface", nargs="+", metavar="PROFILE",
                      help="surfaces or profiles such as 'dry_asphalt,snow@20'")
    axes.add_argument("--speed", nargs="+", type=float, metavar="M_S",
                      help="initial speeds [m/s]")
    axes.add_argument("--pedal", nargs="+", metavar="PROFILE",
                      help="pedal profiles as torque_nm@time_s breakpoints, e.g. '0@0,4000@0.2'")
    axes.add_argument("--tick-ms", nargs="+", type=float, metavar="MS", help="control ticks [ms]")
    axes.add_argument("--seed", nargs="+", type=int, metavar="N", help="sensor-noise seeds")
    axes.add_argument("--wheel-noise", nargs="+", type=float, metavar="RAD_S",
                      help="sensor noise on ω, std [rad/s]")
    axes.add_argument("--vehicle-noise", nargs="+", type=float, metavar="M_S",
                      help="sensor noise on v, std [m/s]")
    axes.add_argument("--vehicle", nargs="+", choices=tuple(VEHICLES),
                      help=f"vehicles (default {DEFAULT_VEHICLE})")
    axes.add_argument("--controller", nargs="+", metavar="NAME", help="controller variants")
    axes.add_argument("--setting", action="append", metavar="CONTROLLER:NAME=V[,V…]",
                      help="a controller's setting in firmware integers, several values "
                           "multiplying (e.g. pid:kp_dnm=40000,60000); repeatable")
    axes.add_argument("--core", nargs="+", choices=(*CORES, PIL_CORE),
                      help="firmware cores: python, c (SIL), pil (the Cortex-M4 image live under "
                           "QEMU; bus netns or sandbox)")
    axes.add_argument("--bus", nargs="+", choices=BUS_MODES,
                      help="inprocess (default); netns: abs-ecu and abs-plant on a vcan0 of the "
                           "worker's own (network namespace); sandbox: the same in a sandbox "
                           "of the run's own")
    axes.add_argument("--secoc", nargs="+", choices=SECOC_MODES,
                      help="off (default); on: authenticated WheelSpeed and BrakeTorqueCmd, as "
                           "abs-bench run --secoc on, with the worker's key file")
    axes.add_argument("--slip-target", nargs="+", choices=SLIP_TARGET_MODES,
                      help="the ECU's slip target, as abs-bench run --slip-target (default: "
                           "each vehicle's own)")
    axes.add_argument("--ecu-cmd", metavar="CMD",
                      help="every run with this program as the ECU instead of abs-ecu, as "
                           "abs-bench run --ecu-cmd takes it (bus netns or sandbox)")
    axes.add_argument("--fault", action="append", metavar="SPEC",
                      help="a fault for every run, as abs-bench run --fault takes it (repeatable: "
                           "one schedule; a campaign file's faults axis lists several); "
                           "inprocess bus only")
    fixed = parser.add_argument_group("scenario", "the same for every run")
    fixed.add_argument("--end-time", type=float, metavar="S", help="end time [s] (5)")
    fixed.add_argument("--stop-speed", type=float, metavar="M_S",
                       help="speed that ends a run [m/s] (1.11)")
    fixed.add_argument("--substeps", type=int, metavar="N", help="RK4 sub-steps per tick (10)")
    sampling = parser.add_argument_group("sampling")
    sampling.add_argument("--sample", type=int, metavar="N",
                          help="a random sample of N runs instead of the whole product")
    sampling.add_argument("--sample-seed", type=int, metavar="N",
                          help="the sample's seed (default 0)")
    parser.set_defaults(func=_do_sweep)

    commands = parser.add_subparsers(dest="sweep_command", metavar="report")
    report = commands.add_parser(
        "report", help="a Markdown report with heatmaps from a campaign dataset",
        description="A Markdown report with heatmaps (DuckDB queries over the Parquet "
                    "dataset): stopping distance over the constant-slip bound and adhesion "
                    "utilisation by surface × speed × controller, failures, worst cases.")
    report.add_argument("dataset", metavar="DATASET", help="the dataset (sweep --out)")
    report.add_argument("--name", dest="report_name", metavar="NAME",
                        help="only this campaign (default: all)")
    report.add_argument("--out", dest="report_out", metavar="DIR",
                        help="where report.md and the PNGs go (default DATASET/report)")
    report.add_argument("--worst", type=int, default=10, metavar="N",
                        help="worst cases listed per measure (default 10)")
    report.add_argument("--all-code", action="store_true",
                        help="keep rows made by older code too (default: each campaign's "
                             "newest code only)")
    report.set_defaults(func=_do_sweep)
