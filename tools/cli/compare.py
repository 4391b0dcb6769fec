"""``abs-bench compare``: every controller on every surface, in one table and one figure.

Rows, all on the paper's emergency stop (30 m/s, full pedal from t = 0, 5 s or down to
1.11 m/s), run in-process through the DBC codec:

* **no ABS**: the driver's full 4000 N·m passes straight to the brake; the wheel locks;
* **unassisted**: the paper's constant 0.1 N·m command (Table IV);
* **bang-bang** on slip (as in MathWorks' ABS example), **pid** (fixed-point, incremental),
  **flc** (fuzzy PI without compensator), **flc-vzlc-fixed** (fixed z_0) and **flc-vzlc**
  (z_0 scheduled from the on-line friction estimate): firmware variants in ``ecu/``, all inside
  the same ECU core. Every variant that declares ``uses_first_build`` (all but bang-bang,
  whose class says why) starts after the same first build (``ecu/first_build.py``); the
  table's note lists which did. A variant of :data:`~abs_ecu.variants.CONTROLLER_TABLE`
  not named here (:data:`PAPER_ORDER`) follows them, in the table's order.

A second table sets **pid** and **flc-vzlc** with the paper's fixed λ_d = 0.1 beside the same
controller with the adaptive slip target (``--slip-target adaptive``: λ_d chosen from the friction
the ECU observes, :mod:`abs_ecu.slip_target`), each distance also against the bound of a car
braking at μ_peak from t = 0 (:func:`abs_bench.reports.kinematics.peak_friction_run`).

Each row gives stopping distance, stop time, steady slip and ECE R13 Annex 13's adhesion
utilisation ε = z_AL / k_M against its 0.75 threshold. Writes ``compare.md``, ``compare.json``
and ``compare.png`` into ``--out``.

``--vehicle four-wheel`` runs every controller on the four surfaces on another car of the bench
(:mod:`abs_dbc.vehicles`), in-process, with that car's own slip target and its report's table
and figures (:mod:`abs_bench.reports.vehicles`): distance against the μ_peak bound, ε of R13,
wheel locks, steering. The paper's tables above are the quarter car's.

``--ecu-cmd 'CMD …'`` adds a row for another ECU (``abs-bench run --ecu-cmd`` takes it the same
way): CMD is started afresh for each surface and runs the same stop in lockstep against
``abs-plant`` over ``--bus`` (auto: inside the sandbox where this kernel has no CAN, the whole
command with it), its run directories under ``--out``/``ecu-cmd/``; so a user's firmware is
compared against ours in the same table and figures.

``--core pil`` runs every controller row as the Cortex-M4 image live under QEMU
(``abs-pil-ecu``, :mod:`abs_bench.firmware.pil_node`) in lockstep with ``abs-plant`` over
``--bus`` (auto: inside the sandbox, as for ``--ecu-cmd``), its run directories under
``--out``/``pil/``; each of its summaries in ``compare.json`` carries what the target measured
(``pil``: instructions per control tick, stack painting). The open-loop rows have no ECU and run
in-process. ``--end-time`` shortens every stop (the paper's is 5 s).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from abs_bench import sandbox
from abs_bench.errors import BenchError
from abs_bench.reports.kinematics import peak_friction_run
from abs_bench.reports.metrics import ADHESION_THRESHOLD
from abs_bench.reports.paper import SURFACE_ORDER, SURFACE_TITLES
from abs_bench.reports.plots import write_bar_figure
from abs_bench.reports.results import (
    complete_summary,
    fmt,
    markdown_table,
    segment_peaks,
    text_table,
    write_json,
)
from abs_bench.runs import ecu_under_test
from abs_bench.runs.buses import BusSpec, choose_bus
from abs_bench.runs.controllers import (
    CORES,
    DEFAULT_CORE,
    PIL_CORE,
    controller_names,
    ecu_spec,
    make_ecu_app,
)
from abs_bench.runs.inprocess import run_inprocess
from abs_bench.runs.live_pil import run_live_over_bus
from abs_bench.runs.orchestrate import EcuSpec, run_over_bus
from abs_dbc.vehicles import DEFAULT_VEHICLE, VEHICLES, Capability
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_ecu.variants import CONTROLLER_TABLE, CONTROLLERS
from abs_plant.output_paths import writable_directory, write_text_replacing
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario
from abs_plant.tyre import surface_by_name
from abs_plant.vehicle import plant_vehicle


@dataclass(frozen=True)
class Contender:
    """One row: a controller name, an open-loop torque, or another ECU over a bus."""

    label: str
    controller: str | None = None
    torque_nm: float | None = None
    slip_target: str = "fixed"
    foreign: tuple[EcuSpec, BusSpec, Path] | None = None


#: The controllers in the order of the paper's tables (the simplest law first, the paper's
#: last); a controller of :data:`~abs_ecu.variants.CONTROLLER_TABLE` not named here follows
#: them in the table's order, so that a new variant is compared without an entry here.
PAPER_ORDER = ("bang-bang", "pid", "flc", "flc-vzlc-fixed", "flc-vzlc")

CONTENDERS: tuple[Contender, ...] = (
    Contender("no ABS (4000 N·m)", torque_nm=4000.0),
    Contender("unassisted (0.1 N·m)", torque_nm=0.1),
    *(Contender(name, controller=name)
      for name in (*PAPER_ORDER, *(n for n in CONTROLLER_TABLE if n not in PAPER_ORDER))),
)

#: The second table: each with its fixed-target twin of :data:`CONTENDERS` beside it.
ADAPTIVE_CONTENDERS: tuple[tuple[Contender, Contender], ...] = (
    (Contender("pid, adaptive λ_d", controller="pid", slip_target="adaptive"), CONTENDERS[3]),
    (Contender("flc-vzlc, adaptive λ_d", controller="flc-vzlc", slip_target="adaptive"),
     CONTENDERS[6]),
)


#: The paper's stop ends at 5 s at the latest [s].
PAPER_END_TIME_S = 5.0


def _contract_kept(summary: dict[str, Any], who: str, surface: str, where: Path) -> None:
    contract = summary.get("contract") or {}
    if not contract.get("met", False):
        raise BenchError(f"Expected {who} to keep the lockstep contract on {surface}, but it "
                         f"broke it ({contract.get('violations')}); see {where}.")


def run_contender(
    contender: Contender, surface: str, tick_s: float, core: str = DEFAULT_CORE, *,
    end_time_s: float = PAPER_END_TIME_S, pil_bus: tuple[BusSpec, Path] | None = None
) -> dict[str, Any]:
    """One contender on one surface, in-process, on ``core``; the completed summary.

    ``core`` ``pil``: a controller's row runs the live image over the bus of ``pil_bus``, its
    run directory under that path (module docstring)."""
    scenario = Scenario(road=SurfaceProfile.uniform(surface), control_tick_s=tick_s,
                        end_time_s=end_time_s)
    if contender.foreign is not None:
        spec, bus, out = contender.foreign
        outcome = run_over_bus(scenario, spec, bus, out / surface, out / surface / "bus.log")
        _contract_kept(outcome.summary, "the ECU of --ecu-cmd", surface, out / surface)
        return complete_summary(outcome.summary, outcome.trace, segment_peaks(scenario.road))
    if core == PIL_CORE and contender.controller is not None:
        if pil_bus is None:
            raise BenchError("Expected a bus with --core pil (the image under QEMU is a process "
                             "on it), but got none.")
        bus, root = pil_bus
        where = root / f"{contender.controller}-{contender.slip_target}" / surface
        live = ecu_spec(contender.controller, PIL_CORE, slip_target=contender.slip_target)
        assert live is not None
        where.mkdir(parents=True, exist_ok=True)
        outcome, measured = run_live_over_bus(scenario, live, bus, where, where / "bus.log")
        _contract_kept(outcome.summary, f"the Cortex-M4 image ({contender.label})", surface,
                       where)
        summary = complete_summary(outcome.summary, outcome.trace, segment_peaks(scenario.road))
        summary["pil"] = measured
        return summary
    ecu = (None if contender.controller is None
           else make_ecu_app(contender.controller, tick_s, core,
                             slip_target=contender.slip_target))
    result = run_inprocess(scenario, ecu, open_loop_torque_nm=contender.torque_nm)
    return complete_summary(result.summary, result.trace, segment_peaks(scenario.road))


def _slip_target_table(results: dict[str, dict[str, dict[str, Any]]]
                       ) -> tuple[list[str], list[list[str]]]:
    """Fixed against adaptive λ_d, per controller and surface, with the μ_peak bound."""
    bounds = {surface: peak_friction_run(surface_by_name(surface)).distance_m
              for surface in SURFACE_ORDER}
    headers = ["controller", "λ_d", "surface", "distance m", "/μ_peak", "steady λ",
               f"ε (threshold {ADHESION_THRESHOLD:g})"]
    rows = []
    for adaptive, fixed in ADAPTIVE_CONTENDERS:
        for surface in SURFACE_ORDER:
            for contender in (fixed, adaptive):
                s = results[contender.label][surface]
                rows.append([str(contender.controller), contender.slip_target,
                             SURFACE_TITLES[surface], fmt(s["stopping_distance_m"], 2),
                             fmt(s["stopping_distance_m"] / bounds[surface], 3),
                             fmt(s["steady_slip"], 4), _epsilon_cell(s)])
    return headers, rows


def _epsilon_cell(summary: dict[str, Any]) -> str:
    epsilon = summary["adhesion_utilisation"]
    return f"{epsilon:.3f} {'≥' if epsilon >= ADHESION_THRESHOLD else '<'} {ADHESION_THRESHOLD:g}"


def _say(line: str) -> None:
    print(f"abs-bench compare: {line}", file=sys.stderr, flush=True)


def _pil_bus(args: argparse.Namespace, out: Path) -> tuple[BusSpec, Path] | None:
    """The bus and run directories of ``--core pil`` (None for another core)."""
    if args.core != PIL_CORE:
        return None
    choice = choose_bus(args.bus or "auto", _say)
    if choice.kind != "bus" or choice.bus is None:
        raise BenchError("Expected a bus for --core pil (the image under QEMU is a process on "
                         "it), but got none: give --bus auto or --bus <interface>:<channel>.")
    return choice.bus, out / "pil"


def _foreign_contender(args: argparse.Namespace, out: Path) -> Contender | None:
    """The row of ``--ecu-cmd`` (None without it); refuses what cannot be compared."""
    if not ecu_under_test.given(args):
        if args.bus is not None and args.core != PIL_CORE:
            raise BenchError("Expected --bus only with --ecu-cmd or --core pil (our controllers "
                             "run in-process).")
        return None
    if args.ecu == ecu_under_test.EXTERNAL:
        raise BenchError("Expected --ecu-cmd, not --ecu external (compare starts the ECU "
                         "afresh for each surface).")
    spec = ecu_under_test.foreign_ecu_spec(args)  # a bad CMD is one line now
    choice = choose_bus(args.bus or "auto", _say)
    if choice.kind != "bus" or choice.bus is None:
        raise BenchError("Expected a bus for --ecu-cmd (another ECU runs as a process on it), "
                         "but got none: give --bus auto or --bus <interface>:<channel>.")
    program = Path(spec.node_command[0]).name if spec.node_command else "?"
    return Contender(f"ecu-cmd ({program})", foreign=(spec, choice.bus, out / "ecu-cmd"))


#: The quarter car's stop [s]: the paper's, which its tables and bounds are for.
PAPER_END_TIME_S = 5.0


def compare_vehicle(vehicle: str, out: Path, tick_s: float, core: str,
                    end_time_s: float) -> int:
    """``abs-bench compare --vehicle`` for a car other than the quarter car (module docstring):
    every controller of :data:`CONTENDERS` on every surface, in-process, its report's table."""
    from abs_bench.reports.vehicles import vehicle_report

    report = vehicle_report(vehicle)
    scenario_type: Any = plant_vehicle(vehicle).scenario_type
    contenders = [c for c in CONTENDERS if c.controller is not None]
    results: dict[str, dict[str, dict[str, Any]]] = {c.label: {} for c in contenders}
    jobs = [(c, s) for c in contenders for s in SURFACE_ORDER]
    for contender, surface in tqdm(jobs, desc="compare", unit="run", delay=1.0,
                                   file=sys.stderr, leave=False, disable=None):
        scenario = scenario_type.from_mapping({"surface": surface}).replace(
            control_tick_s=tick_s, end_time_s=end_time_s)
        ecu = make_ecu_app(str(contender.controller), tick_s, core, vehicle=vehicle)
        result = run_inprocess(scenario, ecu)
        results[contender.label][surface] = report.complete_summary(result.summary,
                                                                    result.trace, scenario)
    headers = ["controller", "surface", *report.table_headers[1:]]
    rows = [[c.label, SURFACE_TITLES[s], *report.table_row(c.label, results[c.label][s])[1:]]
            for c in contenders for s in SURFACE_ORDER]
    print(text_table(headers, rows))
    figures = []
    for key, name, ylabel in (
            ("adhesion_utilisation_r13", "compare.png", "adhesion utilisation ε (ECE R13)"),
            ("stopping_distance_m", "compare_distance.png",
             "distance at the end of the run [m]")):
        bars = {SURFACE_TITLES[s]: {c.label: results[c.label][s].get(key) for c in contenders}
                for s in SURFACE_ORDER}
        epsilon = name == "compare.png"
        figures.append(write_bar_figure(
            bars, out / name, ylabel=ylabel,
            title=f"Controllers on the {vehicle} car (30 m/s, {end_time_s:g} s at most)",
            threshold=ADHESION_THRESHOLD if epsilon else None,
            threshold_label="ECE R13 Annex 13: ε ≥ 0.75" if epsilon else ""))
    md = [f"# Controllers compared on all four surfaces: the {vehicle} car\n",
          f"Produced by `abs-bench compare --vehicle {vehicle}` (in-process, "
          f"{tick_s * 1e3:g} ms tick, {core} core, each controller with the car's own slip "
          f"target; the runs end at {end_time_s:g} s or at the car's stop speed).\n",
          markdown_table(headers, rows, "ll" + "r" * (len(headers) - 2)) + "\n",
          *(f"![{figure.stem}]({figure.name})\n" for figure in figures)]
    write_text_replacing(out / "compare.md", "\n".join(md))
    write_json({"vehicle": vehicle, "results": results}, out / "compare.json")
    print(f"table, figures and JSON in {out.absolute()}")
    return 0


def _do_compare(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.tick_ms) and args.tick_ms > 0):
        raise BenchError(f"Expected --tick-ms > 0 and finite, but got {args.tick_ms:g}.")
    if not (math.isfinite(args.end_time) and args.end_time > 0):
        raise BenchError(f"Expected --end-time > 0 and finite, but got {args.end_time:g}.")
    vehicle_description(args.vehicle).require(Capability.COMPARE, "abs-bench compare")
    if args.vehicle != DEFAULT_VEHICLE:
        if ecu_under_test.given(args) or args.bus is not None or args.core == PIL_CORE:
            raise BenchError(f"Expected --ecu-cmd, --bus and --core pil only with --vehicle "
                             f"{DEFAULT_VEHICLE} (compare --vehicle {args.vehicle} runs the "
                             "bench's controllers in-process).")
        return compare_vehicle(args.vehicle, writable_directory(args.out),
                               args.tick_ms / 1000.0, args.core, args.end_time)
    over_bus = ecu_under_test.given(args) or args.core == PIL_CORE
    if over_bus and args.bus in (None, "auto") and args.ecu != "external":
        if ecu_under_test.given(args):
            ecu_under_test.foreign_ecu_spec(args)  # a bad CMD is one line, not a sandbox boot
        choice = choose_bus("auto", _say)
        if choice.kind == "sandbox":
            return sandbox.rerun_inside(args.command_line, timeout_s=args.sandbox_timeout,
                                        log=_say)
    missing = [c.controller for c in CONTENDERS
               if c.controller is not None and c.controller not in controller_names()]
    if missing:
        raise BenchError(f"Expected the controllers {', '.join(map(str, missing))} to exist, "
                         "but the firmware does not offer them.")
    tick_s = args.tick_ms / 1000.0
    foreign = _foreign_contender(args, Path(args.out))  # refused before anything is written
    pil_bus = _pil_bus(args, Path(args.out))
    out = writable_directory(args.out)
    contenders = CONTENDERS if foreign is None else (*CONTENDERS, foreign)
    adaptive = [a for a, _fixed in ADAPTIVE_CONTENDERS]
    results: dict[str, dict[str, dict[str, Any]]] = {c.label: {} for c in (*contenders,
                                                                            *adaptive)}
    jobs = [(c, s) for c in (*contenders, *adaptive) for s in SURFACE_ORDER]
    for contender, surface in tqdm(jobs, desc="compare", unit="run", delay=1.0,
                                   file=sys.stderr, leave=False, disable=None):
        results[contender.label][surface] = run_contender(
            contender, surface, tick_s, args.core, end_time_s=args.end_time, pil_bus=pil_bus)
    headers = ["controller", "surface", "distance m", "stop s", "steady λ",
               f"ε (threshold {ADHESION_THRESHOLD:g})"]
    rows = []
    for contender in contenders:
        for surface in SURFACE_ORDER:
            s = results[contender.label][surface]
            rows.append([contender.label, SURFACE_TITLES[surface],
                         fmt(s["stopping_distance_m"], 2), fmt(s["stop_time_s"], 3),
                         fmt(s["steady_slip"], 4), _epsilon_cell(s)])
    print(text_table(headers, rows))
    bars = {
        SURFACE_TITLES[surface]: {
            c.label: results[c.label][surface]["adhesion_utilisation"] for c in contenders
        }
        for surface in SURFACE_ORDER
    }
    figure = write_bar_figure(
        bars, out / "compare.png", ylabel="adhesion utilisation ε = z_AL / k_M",
        title="Controllers on the paper's emergency stop (30 m/s)",
        threshold=ADHESION_THRESHOLD, threshold_label="ECE R13 Annex 13: ε ≥ 0.75",
    )
    distance_figure = write_bar_figure(
        {SURFACE_TITLES[s]: {c.label: results[c.label][s]["stopping_distance_m"]
                             for c in contenders} for s in SURFACE_ORDER},
        out / "compare_distance.png", ylabel="distance at the end of the run [m]",
        title="Stopping distance (5 s or down to 1.11 m/s)",
    )
    note = (
        "Stopping distance is the distance when the run ended (v ≤ 1.11 m/s or 5 s, the "
        "paper's convention), so runs still moving after 5 s (snow, unassisted) are not "
        "comparable on distance alone. ε is the mean of μ(λ)/μ_peak over the run "
        "(abs_bench.reports.metrics); on cobblestone λ_d = 0.1 sits far below the friction peak at "
        "λ* = 0.35, which caps every slip-tracking controller near μ(0.1)/μ_peak = 0.62.\n"
    )
    with_build = [c.controller for c in CONTENDERS
                  if c.controller in CONTROLLERS and CONTROLLERS[c.controller].uses_first_build]
    without = [c.controller for c in CONTENDERS
               if c.controller in CONTROLLERS and not CONTROLLERS[c.controller].uses_first_build]
    note += (f"\nThe same first build (`ecu/first_build.py`) runs before {', '.join(with_build)}"
             f"; {', '.join(without) or 'none'} {'builds' if len(without) == 1 else 'build'} the "
             "torque by its own law (each variant declares it: `uses_first_build`). The "
             "open-loop rows have no ECU.\n")
    if foreign is not None and foreign.foreign is not None:
        spec, bus, _out = foreign.foreign
        note += (f"\nThe row {foreign.label} is the ECU `{' '.join(spec.node_command)}`, "
                 f"started for each surface, in lockstep with `abs-plant` over {bus}.\n")
    if pil_bus is not None:
        note += (f"\nThe controllers' rows ran on the Cortex-M4 image live under QEMU "
                 f"(`abs-pil-ecu`), in lockstep with `abs-plant` over {pil_bus[0]}; "
                 f"compare.json's `pil` holds what the target measured in each run.\n")
    where = "in-process" if pil_bus is None else f"the firmware on the Cortex-M4 image over " \
        f"{pil_bus[0]}"
    if args.end_time != PAPER_END_TIME_S:
        where += f", stops cut at {args.end_time:g} s"
    md = ["# Controllers compared on all four surfaces\n",
          f"Produced by `abs-bench compare` ({where}, {args.tick_ms:g} ms tick).\n",
          markdown_table(headers, rows, "llrrrr") + "\n", note,
          f"![adhesion utilisation]({figure.name})\n",
          f"![stopping distance]({distance_figure.name})\n"]
    adaptive_headers, adaptive_rows = _slip_target_table(results)
    print()
    print(text_table(adaptive_headers, adaptive_rows))
    md += ["## The slip target: fixed (the paper's 0.1) and adaptive\n",
           markdown_table(adaptive_headers, adaptive_rows, "lllrrrr") + "\n",
           "\"/μ_peak\" is the distance over the bound of a car braking at μ_peak from t = 0 "
           "with the paper's drag (`abs_bench.reports.kinematics`), to 1.11 m/s or 5 s; on snow "
           "both end at 5 s, so the ratio compares the distances then. The aim is within 5 % "
           "(≤ 1.050).\n"]
    write_text_replacing(out / "compare.md", "\n".join(md))
    write_json(results, out / "compare.json")
    print(f"table, figures and JSON in {out.absolute()}")
    return 0


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``compare`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "compare",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help=help_line,
    )
    parser.add_argument("--out", default="bench-out/compare", metavar="DIR",
                        help="output directory (default: bench-out/compare)")
    parser.add_argument("--vehicle", choices=tuple(VEHICLES), default=DEFAULT_VEHICLE,
                        help=f"the car (default {DEFAULT_VEHICLE}, the paper's tables)")
    parser.add_argument("--core", choices=(*CORES, PIL_CORE), default=DEFAULT_CORE,
                        help="the firmware: the Python model (default), the C firmware (SIL), "
                             "or pil: the C firmware on the Cortex-M4 image live under QEMU, "
                             "over --bus")
    parser.add_argument("--end-time", type=float, default=PAPER_END_TIME_S, metavar="S",
                        help=f"end every stop at S seconds at the latest (default "
                             f"{PAPER_END_TIME_S:g}, the paper's)")
    parser.add_argument("--tick-ms", type=float, default=1.0, metavar="MS",
                        help="control tick [ms] (default 1)")
    ecu_under_test.add_ecu_arguments(parser)
    parser.add_argument("--bus", default=None, metavar="BUS",
                        help="with --ecu-cmd or --core pil: auto (default: vcan0, else the "
                             "sandbox) or <interface>:<channel>")
    parser.add_argument("--sandbox-timeout", type=float, default=3600.0, metavar="S",
                        help="with --ecu-cmd in the sandbox: stop it after S seconds")
    parser.set_defaults(func=_do_compare)
