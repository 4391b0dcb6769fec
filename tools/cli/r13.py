"""``abs-bench r13``: regulation-style braking tests on the four-wheel car, in one report.

Runs the tests of :mod:`abs_bench.reports.r13` (modelled on UN R13-H Annex 6: adhesion
utilisation on all four surfaces, full sudden application at 40 and 120 km/h on high and low
adhesion, μ-jumps both ways, μ-split at 50 km/h) in-process, each with three ECUs on the same
car: the four-wheel ECU, the four-wheel ECU handed the true speed, and the quarter car's ECU
once per wheel handed the true speed. Also the stopping distances from 30 m/s on the four
surfaces against the μ_peak bound. Writes ``r13.md`` (one row per test, pass/fail with the
figures, where each bar comes from), ``r13.json`` and a figure per test and ECU (wheel speeds
against the reference and the true speed, slips and torques per wheel, yaw and steering) into
``--out``.

Exit status: 0 when the four-wheel ECU passes every test, 1 when it fails one (the report says
which and why), 2 for bad input.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from tqdm import tqdm

from abs_bench.errors import BenchError
from abs_bench.reports import r13
from abs_bench.reports.four_wheel import complete_four_wheel_summary
from abs_bench.reports.four_wheel_plots import write_four_wheel_figure
from abs_bench.reports.results import fmt, markdown_table, write_json
from abs_bench.runs.controllers import controller_names, tick_us_of
from abs_bench.runs.inprocess import run_inprocess
from abs_bench.runs.oracles import QuarterCarEcus, four_wheel_ecu_with_true_speed
from abs_bench.runs.run_dir import clear_artefacts
from abs_ecu.app import EcuApp
from abs_ecu.core import EcuCore
from abs_plant.four_wheel_scenario import FourWheelScenario
from abs_plant.output_paths import writable_directory, write_text_replacing

_FILE_TAGS = {r13.ECU_FOUR_WHEEL: "four_wheel", r13.ECU_FOUR_WHEEL_TRUE: "four_wheel_true",
              r13.ECU_QUARTER_TRUE: "quarter_true"}


def _ecu(label: str, controller: str, tick_s: float) -> Any:
    """The ECU factory for ``label`` (the in-process runner builds it from the plant)."""
    tick_us = tick_us_of(tick_s)
    if label == r13.ECU_FOUR_WHEEL:
        return EcuApp(EcuCore(tick_us=tick_us, controller=controller, vehicle="four-wheel"))
    if label == r13.ECU_FOUR_WHEEL_TRUE:
        return lambda plant: four_wheel_ecu_with_true_speed(plant, tick_us,
                                                            controller=controller)
    return lambda plant: QuarterCarEcus(plant, tick_us, controller)


def run_job(job: tuple[str, str, str, str, str]) -> dict[str, Any]:
    """One run: (kind, key, ECU, controller, plots) → its completed summary and verdict."""
    kind, key, label, controller, out = job[0], job[1], job[2], job[3], job[4]
    if kind == "test":
        test = next(t for t in r13.tests() if t.key == key)
        scenario: FourWheelScenario = test.scenario
    else:
        scenario = r13.distance_scenarios()[key]
    start = time.perf_counter()
    result = run_inprocess(scenario, _ecu(label, controller, scenario.control_tick_s))
    summary = complete_four_wheel_summary(result.summary, result.trace, scenario)
    record: dict[str, Any] = {"summary": summary, "wall_s": time.perf_counter() - start}
    if kind == "test":
        verdict = test.judge(summary, result.trace, scenario)
        record["passed"] = verdict.passed
        record["figures"] = verdict.figures
    if out:
        path = Path(out) / _figure_name(key, label)
        write_four_wheel_figure(result.trace, path, f"{key}: {label}",
                                scenario.params.wheel_radius_m)
        record["figure"] = path.name
    return record


def build_report(results: dict[str, dict[str, dict[str, Any]]], controller: str) -> str:
    lines = ["# Regulation-style braking tests on the four-wheel car (`abs-bench r13`)\n"]
    add = lines.append
    doc = (r13.__doc__ or "").split("\n\n", 1)[1]
    add("Produced by `abs-bench r13` (in-process, 1 ms tick, every per-wheel controller "
        f"`{controller}`). " + doc.replace("\n", " ") + "\n")
    headers = ["test", "bar and its source", *r13.ECUS]
    rows = []
    for test in r13.tests():
        cells = [test.title, test.clause]
        for label in r13.ECUS:
            record = results[test.key][label]
            cells.append(f"**{'PASS' if record['passed'] else 'FAIL'}**: {record['figures']}")
        rows.append(cells)
    add("## Results\n")
    add(markdown_table(headers, rows, "llll" + "l") + "\n")
    passed = sum(1 for t in r13.tests() if results[t.key][r13.ECU_FOUR_WHEEL]["passed"])
    add(f"The four-wheel ECU passes **{passed} of {len(r13.tests())}** tests.\n")
    add("## Reference speed: the four-wheel ECU's estimate against the truth\n")
    add("Over each stop, from the brake's application while the car is faster than 1.11 m/s, at "
        "every AbsStatus4W the ECU published (10 ms).\n")
    ref_rows = []
    for test in r13.tests():
        s = results[test.key][r13.ECU_FOUR_WHEEL]["summary"]
        ref_rows.append([test.key, fmt(s.get("ref_speed_error_max_m_s"), 3),
                         fmt(s.get("ref_speed_error_rms_m_s"), 3),
                         fmt(s.get("ref_speed_error_mean_m_s"), 3),
                         str(s.get("ref_speed_error_samples"))])
    add(markdown_table(["test", "max |error| m/s", "RMS m/s", "mean m/s", "samples"],
                       ref_rows) + "\n")
    add("## Stopping distance from 30 m/s against the μ_peak bound\n")
    add("The bound is a point mass at the surface's peak friction with this car's drag, from the "
        "speed at the brake's application to 1.11 m/s (`abs_bench.reports.four_wheel`); the aim "
        "is within 5 % of it.\n")
    dist_rows = []
    for name, by_ecu in results["distance"].items():
        bound = by_ecu[r13.ECU_FOUR_WHEEL]["summary"].get("distance_bound_m")
        cells = [name, fmt(bound, 2)]
        for label in r13.ECUS:
            s = by_ecu[label]["summary"]
            ratio = s.get("distance_over_bound")
            mark = "" if ratio is None else (" ✓" if ratio <= 1.05 else " ✗")
            cells.append(f"{fmt(s.get('stopping_distance_m'), 2)} ({fmt(ratio, 3)}){mark}")
        dist_rows.append(cells)
    add(markdown_table(["surface", "bound m", *(f"{e}: m (/bound)" for e in r13.ECUS)],
                       dist_rows) + "\n")
    add("## Figures\n")
    for test in r13.tests():
        for label in r13.ECUS:
            figure = results[test.key][label].get("figure")
            if figure:
                add(f"- {test.key}, {label}: ![{test.key} {label}]({figure})")
    add("")
    return "\n".join(lines)


def _do_r13(args: argparse.Namespace) -> int:
    if args.controller not in controller_names() or args.controller == "none":
        raise BenchError(f"Expected --controller among "
                         f"{', '.join(n for n in controller_names() if n != 'none')}, but got "
                         f"{args.controller!r}.")
    most = 8 * (os.cpu_count() or 1)  # processes a CPU: more only contend for it
    if not 1 <= args.jobs <= most:
        raise BenchError(f"Expected --jobs within [1, {most}], but got {args.jobs}.")
    keys = [t.key for t in r13.tests()]
    chosen = keys if args.tests is None else [k.strip() for k in args.tests.split(",")]
    unknown = sorted(set(chosen) - set(keys))
    if unknown:
        raise BenchError(f"Expected --tests among {', '.join(keys)}, but got {unknown}.")
    out = writable_directory(args.out)
    # Whatever an earlier r13 wrote here goes first: a run of some tests, or without figures,
    # must not stand beside an older run's report and figures.
    clear_artefacts(out, ["r13.json", "r13.md", *(_figure_name(k, e) for k in keys
                                                  for e in r13.ECUS)])
    plots = "" if args.no_plots else str(out)
    jobs = [("test", k, e, args.controller, plots) for k in chosen for e in r13.ECUS]
    if args.tests is None:
        jobs += [("distance", name, e, args.controller, "") for name in
                 r13.distance_scenarios() for e in r13.ECUS]
    results: dict[str, dict[str, dict[str, Any]]] = {}
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        for job, record in tqdm(zip(jobs, pool.map(run_job, jobs), strict=True), total=len(jobs),
                                desc="r13", unit="run", file=sys.stderr, delay=1.0,
                                disable=None):
            group = job[1] if job[0] == "test" else "distance"
            if job[0] == "distance":
                results.setdefault(group, {}).setdefault(job[1], {})[job[2]] = record
            else:
                results.setdefault(group, {})[job[2]] = record
    write_json(results, out / "r13.json")
    failed = [k for k in chosen if not results[k][r13.ECU_FOUR_WHEEL]["passed"]]
    if args.tests is None:
        write_text_replacing(out / "r13.md", build_report(results, args.controller))
    for key in chosen:
        line = "  ".join(f"{label}: {'PASS' if results[key][label]['passed'] else 'FAIL'}"
                         for label in r13.ECUS)
        print(f"{key:22s} {line}")
        print(f"{'':22s} {results[key][r13.ECU_FOUR_WHEEL]['figures']}")
    print(f"report, figures and JSON in {out.absolute()}")
    return 1 if failed else 0


def _figure_name(key: str, label: str) -> str:
    return f"{key}_{_FILE_TAGS[label]}.png"


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``r13`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "r13",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help=help_line,
    )
    parser.add_argument("--out", default="bench-out/r13", metavar="DIR",
                        help="output directory (default: bench-out/r13)")
    parser.add_argument("--controller", default="flc-vzlc", metavar="NAME",
                        help="every wheel's controller (default flc-vzlc)")
    parser.add_argument("--tests", metavar="KEYS",
                        help="comma-separated test keys (default: all, and the distances)")
    parser.add_argument("--jobs", type=int, default=1, metavar="N",
                        help="runs in parallel processes (default 1)")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    parser.set_defaults(func=_do_r13)
