"""Unlearned accelerometer offsets against the four-wheel ECU's reference speed (issue 21).

The case a braking engineer tries first: the four-wheel car from 120 km/h with ``abs-bench
r13``'s sensors, an accelerometer offset B the ECU has had no chance to learn (the brake is
applied at t = 0, so the car never rolls freely), for 24 s. Run from the command line it is::

    abs-bench run --vehicle four-wheel --bus inprocess --surface snow --speed 33.333
        --end-time 24 --wheel-noise 0.02 --accel-noise 0.05 --yaw-noise 0.002 --yaw-bias 0.005
        --accel-bias B --pedal 4000@0

Each row is judged with the bench's own figures (:mod:`abs_bench.reports.four_wheel`): the car
stopped or not, the stopping distance against the point-mass bound at the road's μ_peak (on a
uniform road), the mean braking rate against R13-H's split-adhesion bar on a μ-split
(:func:`abs_bench.reports.r13.split_bar`), and the published reference speed's error.

``python -m abs_bench.reports.accel_offsets`` prints the whole table (every offset, every road,
both cores); the test suite runs only the decisive cases (``tests/test_reference_offsets.py``).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from abs_bench.errors import BenchError
from abs_bench.reports.four_wheel import complete_four_wheel_summary
from abs_bench.reports.r13 import split_bar
from abs_bench.reports.results import fmt, markdown_table
from abs_bench.runs.controllers import CORES, make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_dbc.errors import AbsDbcError
from abs_ecu.errors import EcuError
from abs_plant.errors import PlantError
from abs_plant.four_wheel_scenario import FourWheelScenario

#: The offsets of issue 21's campaign [m/s²] (±0.3 m/s² is 3 % of g: a grade of 3 %, or a
#: MEMS sensor's zero offset after years in a car).
OFFSETS_M_S2 = (-0.3, -0.2, -0.1, -0.05, 0.0, 0.05, 0.1, 0.2, 0.3)
#: The roads: the issue's snow, dry and wet asphalt, a μ-split (left/right).
ROADS = ("snow", "dry_asphalt", "wet_asphalt", "dry_asphalt/snow")
#: A uniform road's stop may take at most this share of the point-mass bound (issue 21).
BOUND_SHARE_MAX = 1.10
#: The issue's sensors and stop.
CASE: dict[str, Any] = {"initial_speed_m_s": 33.333, "end_time_s": 24.0,
                        "wheel_speed_noise_rad_s": 0.02, "accel_noise_m_s2": 0.05,
                        "yaw_rate_noise_rad_s": 0.002, "yaw_rate_bias_rad_s": 0.005,
                        "pedal": "4000@0"}
CONTROLLER = "flc-vzlc"


def offset_scenario(road: str, offset_m_s2: float) -> FourWheelScenario:
    """The issue's stop on ``road`` (a profile, or LEFT/RIGHT) with the offset ``offset_m_s2``."""
    mapping = FourWheelScenario().to_mapping()
    mapping.update(CASE, surface=road, accel_bias_m_s2=offset_m_s2)
    return FourWheelScenario.from_mapping(mapping)


def fmt_ratio(ratio: float | None) -> str:
    """A distance over its bound to 3 decimals, or to as many more as keep it off the bar.

    1.1000926 read "1.100 × its bound (> 1.1)" on a failing case: the figure that failed has
    to show that it is over (1.1001).
    """
    if ratio is None:
        return fmt(None)
    for digits in range(3, 8):
        text = f"{ratio:.{digits}f}"
        if (float(text) > BOUND_SHARE_MAX) == (ratio > BOUND_SHARE_MAX):
            return text
    return repr(ratio)


def run_case(road: str, offset_m_s2: float, core: str) -> dict[str, Any]:
    """One stop in-process: the completed summary's figures this campaign reads."""
    scenario = offset_scenario(road, offset_m_s2)
    ecu = make_ecu_app(CONTROLLER, scenario.control_tick_s, core, vehicle="four-wheel")
    result = run_inprocess(scenario, ecu)
    summary = complete_four_wheel_summary(result.summary, result.trace, scenario)
    peaks = sorted({s.peak_friction for side in (scenario.road_left, scenario.road_right)
                    for _, s in side.segments})
    stopped = summary["distance_bound_m"] is not None or (
        summary["final_vehicle_speed_m_s"] <= scenario.stop_speed_m_s)
    ratio = summary.get("distance_over_bound")
    z = summary.get("mean_braking_rate")
    bar = split_bar(peaks[0], peaks[-1]) if len(peaks) > 1 else None
    if bar is not None:
        passed = stopped and z is not None and z >= bar
    else:
        passed = stopped and ratio is not None and ratio <= BOUND_SHARE_MAX
    return {"road": road, "offset_m_s2": offset_m_s2, "core": core, "stopped": stopped,
            "distance_m": summary["stopping_distance_m"],
            "bound_m": summary.get("distance_bound_m"), "over_bound": ratio,
            "final_speed_m_s": summary["final_vehicle_speed_m_s"],
            "mean_braking_rate": z, "split_bar": bar,
            "ref_error_max_m_s": summary.get("ref_speed_error_max_m_s"),
            "ref_error_rms_m_s": summary.get("ref_speed_error_rms_m_s"),
            "longest_lock_s": summary.get("longest_lock_s"), "passed": passed}


def _run(job: tuple[str, float, str]) -> dict[str, Any]:
    """One row; a run the bench refuses part-way is a row that says so (and does not pass)."""
    try:
        return run_case(*job)
    except (AbsDbcError, PlantError, EcuError, BenchError) as err:
        road, offset, core = job
        return {"road": road, "offset_m_s2": offset, "core": core, "error": str(err),
                "passed": False}


def table(rows: Sequence[dict[str, Any]]) -> str:
    """The rows as one markdown table."""
    headers = ["road", "B m/s²", "core", "stopped", "distance m", "bound m", "/bound",
               "z (split bar)", "v end m/s", "ref err max / RMS m/s", "longest lock s",
               "pass"]
    cells = []
    for r in rows:
        if "error" in r:
            cells.append([r["road"], f"{r['offset_m_s2']:+g}", r["core"],
                          f"**run refused: {r['error']}**", *([""] * (len(headers) - 4))])
            continue
        z = fmt(r["mean_braking_rate"], 3)
        if r["split_bar"] is not None:
            z += f" (≥ {r['split_bar']:.3f})"
        cells.append([r["road"], f"{r['offset_m_s2']:+g}", r["core"],
                      "yes" if r["stopped"] else "**no**", fmt(r["distance_m"], 2),
                      fmt(r["bound_m"], 2), fmt_ratio(r["over_bound"]), z,
                      fmt(r["final_speed_m_s"], 2),
                      f"{fmt(r['ref_error_max_m_s'], 3)} / {fmt(r['ref_error_rms_m_s'], 3)}",
                      fmt(r["longest_lock_s"], 3), "yes" if r["passed"] else "**no**"])
    return markdown_table(headers, cells)


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m abs_bench.reports.accel_offsets",
                                     description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--roads", default=",".join(ROADS),
                        help=f"comma-separated roads (default {','.join(ROADS)})")
    parser.add_argument("--offsets", default=",".join(f"{b:g}" for b in OFFSETS_M_S2),
                        help="comma-separated offsets [m/s²] (default: the campaign's nine)")
    parser.add_argument("--cores", default=",".join(CORES),
                        help=f"comma-separated firmware cores (default {','.join(CORES)})")
    parser.add_argument("--jobs", type=int, default=1, help="runs in parallel processes (1)")
    args = parser.parse_args(argv)
    try:
        offsets = [float(b) for b in args.offsets.split(",")]
    except ValueError as err:
        parser.error(f"Expected comma-separated numbers for --offsets, but got "
                     f"{args.offsets!r} ({err})")
    cores = args.cores.split(",")
    for core in cores:
        if core not in CORES:
            parser.error(f"Expected cores among {', '.join(CORES)}, but got {core!r}")
    if args.jobs < 1:
        parser.error(f"Expected --jobs >= 1, but got {args.jobs}")
    jobs = [(road, b, core) for road in args.roads.split(",") for b in offsets for core in cores]
    if args.jobs == 1:
        rows = [_run(job) for job in jobs]
    else:
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            rows = list(pool.map(_run, jobs))
    sys.stdout.write(table(rows) + "\n")
    return 0 if all(r["passed"] for r in rows) else 1


if __name__ == "__main__":
    raise SystemExit(main())
