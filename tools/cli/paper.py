"""``abs-bench paper``: reproduce Tables IV–VII on the paper's model and check the paper's numbers.

Runs, in-process on the paper's model (Table III, 30 m/s, 5 s or down to 1.11 m/s), for each
surface: the unassisted case (constant 0.1 N·m, Table IV), the FLC-VZLC firmware (Tables V and
VI) and full 4000 N·m from t = 0 (the fastest rise any controller can have). Writes
``paper.md`` with, for every printed number, ours and whether the paper's is possible on its own
model, and why (see :mod:`abs_bench.reports.paper`), plus the figures, into ``--out``.
"""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

from tqdm import tqdm

from abs_bench.errors import BenchError
from abs_bench.reports import paper as pp
from abs_bench.reports.metrics import rise_time_s
from abs_bench.reports.plots import write_bar_figure, write_run_figures
from abs_bench.reports.results import (
    complete_summary,
    fmt,
    markdown_table,
    segment_peaks,
    write_json,
)
from abs_bench.runs.controllers import DEFAULT_CONTROLLER, controller_names, make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_plant.output_paths import writable_directory, write_text_replacing
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario

UNASSISTED_TORQUE_NM = 0.1
FULL_TORQUE_NM = 4000.0


def _run(surface: str, controller: str | None, torque_nm: float | None, tick_s: float
         ) -> tuple[Any, dict[str, Any]]:
    scenario = Scenario(road=SurfaceProfile.uniform(surface), control_tick_s=tick_s)
    ecu = None if controller is None else make_ecu_app(controller, tick_s)
    result = run_inprocess(scenario, ecu, open_loop_torque_nm=torque_nm)
    return result.trace, complete_summary(result.summary, result.trace,
                                          segment_peaks(scenario.road))


def _cell(paper: float | None, digits: int) -> str:
    return fmt(paper, digits)


def _row(quantity: str, paper: float | None, ours: float | None, verdict: pp.Verdict | None,
         digits: int = 2) -> list[str]:
    return [quantity, _cell(paper, digits), _cell(ours, digits),
            verdict.label if verdict else "–", verdict.reason if verdict else ""]


def build_report(
    runs: dict[str, dict[str, Any]], fastest_rise: dict[str, float | None], controller: str,
    figures: dict[str, str],
) -> tuple[str, int]:
    """The Markdown report and the number of printed figures found impossible."""
    impossible = 0
    lines: list[str] = []
    add = lines.append
    add("# The paper's Tables IV–VII on its own model\n")
    add("Agwah & Eze, *An Intelligent Controller Augmented with Variable Zero Lag Compensation "
        "for Antilock Braking System*. Our numbers come from this bench: the paper's model "
        "(Table III, quarter car (7), (8), Burckhardt friction (11) with Table I, actuator (10)), "
        "30 m/s, 5 s or down to 1.11 m/s, 1 ms control tick, both cores in one process through "
        f"the DBC codec. Assisted runs use the firmware's `{controller}` controller. Produced by "
        "`abs-bench paper`; nothing in the model was changed to meet a number.\n")
    add("**Bounds used** (point mass with the paper's drag, closed form, "
        "`abs_bench.reports.kinematics`):"
        " *held at λ_d* is a car at λ = 0.1 from t = 0 (μ(0.1)·g + drag): what a perfect tracker"
        " achieves; *at μ_peak* is the best any controller can do (μ(λ*)·g + drag): a hard bound"
        " on distance to any speed and speed at any time. A run still at v_f after 5 s was never"
        " slower than v_f (drag always decelerates), so it covered at least "
        "∫ max(v_f, v_peak(t)) dt. The fastest rise is the slip's 10→90 % rise with 4000 N·m "
        "from t = 0 through the actuator.\n")
    add("## The yardsticks per surface\n")
    headers = ["surface", "μ(0.1)", "μ_peak (λ*)", "held at λ_d: distance, stop", "v(5 s)",
               "at μ_peak: distance", "hold torque 30 → 1.11 m/s", "fastest rise"]
    rows = []
    bounds = {name: pp.surface_bounds(name) for name in pp.SURFACE_ORDER}
    for name, b in bounds.items():
        stop = "no stop" if b.target_stop_time_s is None else f"{b.target_stop_time_s:.2f} s"
        rows.append([pp.SURFACE_TITLES[name], f"{b.mu_target:.4f}",
                     f"{b.mu_peak:.4f} ({b.slip_peak:.3f})",
                     f"{b.target_distance_m:.2f} m, {stop}", f"{b.target_final_speed_m_s:.2f} m/s",
                     f"{b.peak_distance_m:.2f} m",
                     f"{b.torque_hold_30_nm:.0f} → {b.torque_hold_end_nm:.0f} N·m",
                     f"{fmt(fastest_rise[name], 3)} s"])
    add(markdown_table(headers, rows) + "\n")

    verdict_headers = ["quantity", "paper", "ours", "paper possible?", "why"]
    add("## Table IV — unassisted (constant 0.1 N·m)\n")
    for name in pp.SURFACE_ORDER:
        paper, ours = pp.TABLE_IV[name], runs[f"unassisted/{name}"]
        d_ok = abs(ours["stopping_distance_m"] - paper.stopping_distance_m) <= 0.3
        v_ok = abs(ours["final_vehicle_speed_m_s"] - paper.vehicle_speed_m_s) <= 0.1
        rows = [
            _row("slip", paper.slip, ours["steady_slip"], None, 7),
            _row("stopping distance after 5 s [m]", paper.stopping_distance_m,
                 ours["stopping_distance_m"], pp.Verdict(d_ok, "our model gives it within "
                 "0.3 m" if d_ok else "our model differs by more than 0.3 m")),
            _row("braking torque [N·m]", paper.torque_nm, ours["steady_torque_nm"], None, 3),
            _row("vehicle speed [m/s]", paper.vehicle_speed_m_s, ours["final_vehicle_speed_m_s"],
                 pp.Verdict(v_ok, "within 0.1 m/s" if v_ok else "differs by more than 0.1 m/s")),
            _row("wheel speed [m/s]", paper.wheel_speed_m_s, ours["final_wheel_speed_m_s"],
                 pp.judge_wheel_speed(paper)),
        ]
        impossible += sum(1 for r in rows if r[3] == "**impossible**")
        add(f"### {pp.SURFACE_TITLES[name]}\n")
        add(markdown_table(verdict_headers, rows, "lrrll") + "\n")
    add("The unassisted distance is the distance covered in 5 s with practically no brake: the "
        "car is still at 24.4 m/s, so it is not a stopping distance.\n")

    add(f"## Table V — assisted (FLC-VZLC; ours: `{controller}`)\n")
    for name in pp.SURFACE_ORDER:
        paper, ours, b = pp.TABLE_V_VI[name], runs[f"assisted/{name}"], bounds[name]
        low, high = sorted((b.torque_hold_30_nm, b.torque_hold_end_nm))
        t_ok = 0.95 * low <= paper.torque_nm <= 1.05 * high
        rows = [
            _row("slip", paper.slip, ours["steady_slip"], None, 4),
            _row("stopping distance [m]", paper.stopping_distance_m, ours["stopping_distance_m"],
                 pp.judge_distance(name, paper)),
            _row("braking torque [N·m]", paper.torque_nm, ours["steady_torque_nm"],
                 pp.Verdict(t_ok, f"holding λ_d needs {b.torque_hold_30_nm:.0f} N·m at 30 m/s "
                                  f"and {b.torque_hold_end_nm:.0f} N·m at 1.11 m/s (±5 % "
                                  "allowed)")),
            _row("vehicle speed [m/s]", paper.vehicle_speed_m_s, ours["final_vehicle_speed_m_s"],
                 pp.judge_final_speed(name, paper)),
            _row("wheel speed [m/s]", paper.wheel_speed_m_s, ours["final_wheel_speed_m_s"],
                 pp.judge_wheel_speed(paper)),
        ]
        impossible += sum(1 for r in rows if r[3] == "**impossible**")
        add(f"### {pp.SURFACE_TITLES[name]}\n")
        add(markdown_table(verdict_headers, rows, "lrrll") + "\n")
        stop_s = ours.get("stop_time_s")
        add(f"Ours: ended by {ours.get('end_reason')} at {fmt(ours.get('end_time_s'), 3)} s"
            f"{'' if stop_s is None else f' (v ≤ 1.11 m/s at {stop_s:.3f} s)'}; adhesion "
            f"utilisation ε = {fmt(ours.get('adhesion_utilisation'), 3)}.\n")

    add("## Table VI — time-domain performance of FLC-VZLC\n")
    add("The paper's figures beside ours, and ours against the first build's targets (rise "
        f"≤ {pp.RISE_TARGET_S:g} s, settling ≤ {pp.SETTLE_TARGET_S:g} s, overshoot ≤ "
        f"{pp.OVERSHOOT_TARGET_PCT:g} %, stopping distance ≤ {1 + pp.DISTANCE_SHARE:g} × held at "
        f"λ_d from t = 0, or the final speed ≤ {1 + pp.FINAL_SPEED_SHARE:g} × for a run still "
        "moving after 5 s). Margin: the room left to each target, negative where missed.\n")
    headers = ["surface", "rise s paper / ours", "settling s paper / ours",
               "overshoot % paper / ours", "ours vs held at λ_d", "margins (rise, settling, "
               "overshoot, ratio)", "targets"]
    rows = []
    for name in pp.SURFACE_ORDER:
        paper, ours = pp.TABLE_V_VI[name], runs[f"assisted/{name}"]
        check = pp.target_check(name, ours)
        m = check.margins
        unit = "m" if check.measure == "distance" else "m/s"
        rows.append([
            pp.SURFACE_TITLES[name],
            f"{fmt(paper.rise_time_s, 3)} / {fmt(check.rise_time_s, 3)}",
            f"{fmt(paper.settling_time_s, 3)} / {fmt(check.settling_time_s, 3)}",
            f"{fmt(paper.overshoot_pct, 1)} / {check.overshoot_pct:.1f}",
            f"{check.measure} {check.ours:.2f} / {check.bound:.2f} {unit} = {check.ratio:.4f}",
            f"{fmt(m['rise_s'], 3)} s, {fmt(m['settling_s'], 3)} s, "
            f"{m['overshoot_pct']:.1f} %, {m['ratio']:+.4f}",
            "met" if check.met else "**missed**",
        ])
    add(markdown_table(headers, rows, "lrrrrll") + "\n")
    add("Rise time 10→90 % of λ_d = 0.1, settling time into ±2 % of λ_d (±0.002) for good, "
        "overshoot over λ_d, as MATLAB's `stepinfo` defines them (`abs_bench.reports.metrics`).\n")
    for name in pp.SURFACE_ORDER:
        paper, ours = pp.TABLE_V_VI[name], runs[f"assisted/{name}"]
        rows = [
            _row("rise time [s]", paper.rise_time_s, ours["rise_time_s"],
                 pp.judge_rise_time(paper.rise_time_s, fastest_rise[name]), 3),
            _row("settling time [s]", paper.settling_time_s, ours["settling_time_s"], None, 3),
            _row("peak overshoot [%]", paper.overshoot_pct, ours["overshoot_pct"], None, 1),
            _row("final value (slip)", paper.slip, ours["steady_slip"], None, 4),
        ]
        impossible += sum(1 for r in rows if r[3] == "**impossible**")
        add(f"### {pp.SURFACE_TITLES[name]}\n")
        add(markdown_table(verdict_headers, rows, "lrrll") + "\n")

    add("## Table VII — stopping-distance improvement (20)\n")
    headers = ["surface", "paper SD_un / SD_as [m]", "printed SDI %", "(20) on printed",
               "arithmetic", "ours SD_un / SD_as [m]", "ours SDI %"]
    rows = []
    for name in pp.SURFACE_ORDER:
        verdict = pp.judge_improvement(name)
        impossible += 0 if verdict.possible else 1
        un, ass = runs[f"unassisted/{name}"], runs[f"assisted/{name}"]
        ours_sdi = pp.improvement_pct(un["stopping_distance_m"], ass["stopping_distance_m"])
        rows.append([
            pp.SURFACE_TITLES[name],
            f"{pp.TABLE_IV[name].stopping_distance_m:g} / "
            f"{pp.TABLE_V_VI[name].stopping_distance_m:g}",
            f"{pp.TABLE_VII[name]:g}",
            f"{pp.improvement_pct(pp.TABLE_IV[name].stopping_distance_m, pp.TABLE_V_VI[name].stopping_distance_m):.2f}",  # noqa: E501
            "ok" if verdict.possible else "**wrong**",
            f"{un['stopping_distance_m']:.2f} / {ass['stopping_distance_m']:.2f}",
            f"{ours_sdi:.1f}",
        ])
    add(markdown_table(headers, rows) + "\n")
    add("(20) compares a 5-s distance of a car still doing 24.4 m/s with distances that end "
        "either at the 1.11 m/s cut-out or after 5 s at widely different speeds, so the "
        "percentages measure the end condition as much as the controller.\n")
    add("## Figures\n")
    for title, file in figures.items():
        add(f"![{title}]({file})\n")
    add(f"\n**{impossible} printed figures are impossible on the paper's own model** (marked "
        "above, each with its reason).\n")
    return "\n".join(lines), impossible


def _do_paper(args: argparse.Namespace) -> int:
    if args.controller not in controller_names() or args.controller == "none":
        raise BenchError(f"Expected --controller among "
                         f"{', '.join(n for n in controller_names() if n != 'none')}, but got "
                         f"{args.controller!r}.")
    if not (math.isfinite(args.tick_ms) and args.tick_ms > 0):
        raise BenchError(f"Expected --tick-ms > 0 and finite, but got {args.tick_ms:g}.")
    tick_s = args.tick_ms / 1000.0
    out = writable_directory(args.out)
    writable_directory(out / "figures", "--out's figures/")
    runs: dict[str, dict[str, Any]] = {}
    traces: dict[str, Any] = {}
    fastest: dict[str, float | None] = {}
    jobs = [(kind, name) for name in pp.SURFACE_ORDER for kind in ("unassisted", "assisted",
                                                                    "full")]
    for kind, name in tqdm(jobs, desc="paper runs", unit="run", delay=1.0, file=sys.stderr,
                           leave=False, disable=None):
        if kind == "unassisted":
            trace, summary = _run(name, None, UNASSISTED_TORQUE_NM, tick_s)
        elif kind == "assisted":
            trace, summary = _run(name, args.controller, None, tick_s)
            traces[pp.SURFACE_TITLES[name]] = trace
        else:
            trace, summary = _run(name, None, FULL_TORQUE_NM, tick_s)
            fastest[name] = rise_time_s(trace["t_s"], trace["slip"], pp.TARGET_SLIP)
        runs[f"{kind}/{name}"] = summary
    figure_dir = out / "figures"
    write_run_figures(traces, figure_dir, title=f"ours: {args.controller}, all four surfaces")
    bars: dict[str, dict[str, float | None]] = {}
    for name in pp.SURFACE_ORDER:
        b = pp.surface_bounds(name)
        bars[pp.SURFACE_TITLES[name]] = {
            "paper (Table V)": pp.TABLE_V_VI[name].stopping_distance_m,
            f"ours ({args.controller})": runs[f"assisted/{name}"]["stopping_distance_m"],
            "held at λ_d": b.target_distance_m,
            "at μ_peak (bound)": b.peak_distance_m,
        }
    write_bar_figure(bars, figure_dir / "distances.png", ylabel="distance [m]",
                     title="Stopping distance (5 s or down to 1.11 m/s)")
    figures = {
        "Stopping distance: paper, ours and the kinematic bounds": "figures/distances.png",
        "Our runs, as the paper's Figs 10–13": "figures/overview.png",
    }
    report, impossible = build_report(runs, fastest, args.controller, figures)
    write_text_replacing(out / "paper.md", report)
    write_json(runs, out / "runs.json")
    print(f"{impossible} of the paper's printed figures are impossible on its own model; "
          f"report in {(out / 'paper.md').absolute()}")
    return 0


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``paper`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "paper",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help=help_line,
    )
    parser.add_argument("--out", default="bench-out/paper", metavar="DIR",
                        help="output directory (default: bench-out/paper)")
    parser.add_argument("--controller", default=DEFAULT_CONTROLLER, metavar="NAME",
                        help=f"the assisted runs' controller (default {DEFAULT_CONTROLLER})")
    parser.add_argument("--tick-ms", type=float, default=1.0, metavar="MS",
                        help="control tick [ms] (default 1)")
    parser.set_defaults(func=_do_paper)
