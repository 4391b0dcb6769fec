"""Offline calibration of the ECU: the data the firmware cannot compute, made here with floats.

What it generates (the "values" of ``ecu/calibration.json``, all integers):

* ``surface_mu_q14``: μ(λ_d) of each road surface of Table I (Burckhardt's curve at the target
  slip), the centres the on-line friction estimate is classified against.
* ``drag_q32``: the aerodynamic deceleration coefficient ½ρAC_d/m of the vehicle, in the
  firmware's mm/s² per (mm/s)² with 32 fraction bits.
* ``prefill_dnm``: the torque an ABS cycle starts from, 90 % of what the slipperiest surface
  needs at λ_d (r·μ(λ_d)·m·g), so that no surface is over-braked by it.
* ``z0_schedule`` and ``z0_default_q15``: the zero of the lag compensator as a function of the
  friction estimate. For each surface the fixed-zero firmware (``flc-vzlc-fixed``) is run closed
  loop in-process against the plant, through the real DBC frames, for every zero of a grid over
  the paper's 0.691 … 0.9472, and scored by the cost

      J = t_settle [s] + overshoot [%] / 50 + (distance − best distance of the grid) [m] / 10

  (t_settle = the run's end when the slip never settles in the ±2 % band). The zero with the
  lowest J is that surface's breakpoint at its μ(λ_d); the schedule interpolates linearly in μ
  between them and holds the ends.
* ``z0_default_q15`` and ``gain_schedule``, chosen together in a second pass. The gains are the
  fuzzy PI's (K_e, K_ce, K_u) over μ̂. For each candidate default zero (each surface's best
  zero) and each surface, the scheduled firmware (that zero schedule and default; the hand-set
  conservative gains of :class:`abs_ecu.calibration.Calibration` until μ̂ is valid) runs once
  per gain set of :data:`GAIN_GRID`, the set being its only gain breakpoint, i.e. what that
  surface runs once its estimate is valid. The set of least J (the same cost) becomes the
  surface's breakpoint at its μ(λ_d), with the same plateaus as the zero's schedule. Then each
  candidate runs on all four surfaces with its own gain schedule, the firmware as it would
  ship, and the default with the lowest summed J wins: a default scored with the hand-set
  gains alone would be judged on snow by an overshoot that its own scheduled K_u removes. The
  cost is what makes snow pick the smaller K_u: its overshoot counts 1/50 s per %.
* ``first_build_approach_ms`` and ``first_build_secant_share_q8``, the first build's two
  shaping parameters (:mod:`abs_ecu.first_build`), last: the complete scheduled firmware (the
  zero and gain schedules just chosen) runs on all four surfaces once per pair of
  :data:`FIRST_BUILD_GRID`, and the pair that misses the first build's targets least wins
  (:meth:`RunScore.target_excess`: rise ≤ 0.10 s, settling ≤ 0.20 s, overshoot ≤ 5 %, distance
  ≤ 1.03 × the bound held at λ_d, final speed ≤ 1.01 × on snow, each miss in shares of its
  allowance), ties by J. Not J alone: J weighs settling time above everything and picked the
  slowest approach of the grid, which misses the rise and distance targets on dry asphalt and
  cobblestone by more than the faster pairs miss anything. The zero and gain sweeps before it
  run with the first build's hand-set defaults in place, so they tune the regulator for the
  hand-over it really gets.

Everything that went into the file (grid, cost, the sweep's table, plant parameters, the
firmware's gains, the fuzzy table's hash) is written beside the values, and ``--check``
regenerates and compares the values exactly.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from abs_bench.errors import BenchError
from abs_bench.reports import metrics
from abs_bench.reports.paper import (
    DISTANCE_SHARE,
    FINAL_SPEED_SHARE,
    OVERSHOOT_TARGET_PCT,
    RISE_TARGET_S,
    SETTLE_TARGET_S,
    surface_bounds,
)
from abs_bench.runs.inprocess import run_inprocess
from abs_ecu.app import EcuApp
from abs_ecu.calibration import (
    CALIBRATION_FORMAT_VERSION,
    GENERATED_KEYS,
    Calibration,
    canonical_values_bytes,
    parse_calibration,
)
from abs_ecu.core import EcuCore
from abs_ecu.fuzzy_table import default_fuzzy_table
from abs_ecu.qconvert import q15_from_float
from abs_plant.output_paths import write_text_replacing
from abs_plant.params import PlantParams
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario
from abs_plant.tyre import SURFACES

#: Surfaces in the order of the DBC's SurfaceClass value table (1..4).
SURFACE_ORDER = ("dry_asphalt", "wet_asphalt", "cobblestone", "snow")
#: The zeros swept, spanning the paper's range.
Z0_GRID = (0.691, 0.75, 0.80, 0.85, 0.90, 0.93, 0.9472)
PREFILL_SHARE = 0.9
#: Half-width of the flat zone around each surface's μ, as a share of the gap to the next.
PLATEAU_SHARE = 0.35
TICK_US = 1000
#: Fuzzy-PI gain sets swept per surface, (e_gain_q8, ce_gain_q8, du_gain_dnm_per_ms): the
#: hand-set conservative gains (K_e 10, K_ce 1000, K_u 5 N·m/ms: zero at 10 rad/s), a faster
#: zero with the same increment gain (K_e 14, K_ce 700: zero at 20 rad/s), and the
#: conservative zero with a smaller increment gain (K_u 3 N·m/ms) for a tyre whose peak lies
#: below λ_d. Larger gains (K_u 8, K_e 20) limit-cycled on every surface in trials.
GAIN_GRID = ((2560, 256000, 50), (3584, 179200, 50), (2560, 256000, 30))
#: First-build pairs swept (first_build_approach_ms, first_build_secant_share_q8): approach time
#: constants around the brake's 28.6 ms pipeline, secant shares around the 0.3 that dry and wet
#: asphalt's curves need from λ = 0.03 to 0.1. In trials, approaches below 12 ms rang on
#: cobblestone and snow, and shares above 0.4 overshot by 5–15 % on wet asphalt and snow.
FIRST_BUILD_GRID = tuple((approach, share) for approach in (12, 16, 20, 24)
                         for share in (80, 90, 100, 110))

FIRST_BUILD_COST_DESCRIPTION = (
    "first build: sum over the surfaces of max(0, rise_s/0.10 - 1) + max(0, settling_s/0.20 - 1)"
    " + max(0, overshoot_pct/5 - 1) + max(0, distance/bound - 1.03)/0.03 (snow: final speed/"
    "bound - 1.01, over 0.01); ties within 0.001 broken by the zero sweep's J"
)

COST_DESCRIPTION = (
    "J = settling_time_s (run end if never settled in +-2 %) + overshoot_pct / 50 "
    "+ (stopping_distance_m - best of the grid) / 10"
)


def z0_grid_q15(grid: Sequence[float] = Z0_GRID) -> tuple[int, ...]:
    """The grid in Q15 (:func:`abs_ecu.qconvert.q15_from_float`), clamped into the firmware's
    accepted zero range."""
    from abs_ecu.lag import Z0_MAX_Q15, Z0_MIN_Q15

    return tuple(min(Z0_MAX_Q15, max(Z0_MIN_Q15, q15_from_float(z))) for z in grid)


def physical_constants(base: Calibration, params: PlantParams) -> dict[str, Any]:
    """The values computed from physics alone: surface μ table, drag, pre-fill."""
    target = base.slip_target_q15 / 32768
    mu = [SURFACES[name].friction(target) for name in SURFACE_ORDER]
    drag_per_m = params.drag_factor_kg_m / params.mass_kg  # [1/m]: a = k·v²
    prefill_nm = PREFILL_SHARE * params.wheel_radius_m * min(mu) * params.normal_force_n
    return {
        "surface_mu_q14": [round(m * 16384) for m in mu],
        "drag_q32": round(drag_per_m / 1000 * 2**32),
        "prefill_dnm": round(prefill_nm * 10),
    }


@dataclass(frozen=True)
class RunScore:
    """One closed-loop run of the sweep."""

    surface: str
    controller: str
    z0_q15: int
    rise_time_s: float | None
    settling_time_s: float | None
    overshoot_pct: float
    stopping_distance_m: float
    end_time_s: float
    final_speed_m_s: float = math.nan

    def cost(self, best_distance_m: float) -> float:
        settle = self.end_time_s if self.settling_time_s is None else self.settling_time_s
        return settle + self.overshoot_pct / 50 + (self.stopping_distance_m - best_distance_m) / 10

    def target_excess(self) -> float:
        """How far the run misses the first build's targets, in shares of each allowance.

        Rise ≤ 0.10 s, settling ≤ 0.20 s, overshoot ≤ 5 %, and the distance within 3 % of the
        bound held at λ_d from t = 0 (snow, still moving after 5 s: the final speed within
        1 %), as :mod:`abs_bench.reports.paper` computes the bound. Each miss counts as its
        excess over the target divided by the target's allowance (0.10 s, 0.20 s, 5 %, 3 % or
        1 %), so a run that meets them all scores 0.
        """
        bound = surface_bounds(self.surface)
        rise = self.end_time_s if self.rise_time_s is None else self.rise_time_s
        settle = self.end_time_s if self.settling_time_s is None else self.settling_time_s
        if bound.target_stop_time_s is None:
            ratio = self.final_speed_m_s / bound.target_final_speed_m_s
            over_distance = max(0.0, ratio - 1 - FINAL_SPEED_SHARE) / FINAL_SPEED_SHARE
        else:
            ratio = self.stopping_distance_m / bound.target_distance_m
            over_distance = max(0.0, ratio - 1 - DISTANCE_SHARE) / DISTANCE_SHARE
        return (max(0.0, rise - RISE_TARGET_S) / RISE_TARGET_S
                + max(0.0, settle - SETTLE_TARGET_S) / SETTLE_TARGET_S
                + max(0.0, self.overshoot_pct - OVERSHOOT_TARGET_PCT) / OVERSHOOT_TARGET_PCT
                + over_distance)


def score_run(
    base: Calibration, surface: str, controller: str, z0_q15: int, scenario: Scenario | None = None
) -> RunScore:
    """Run one emergency stop in-process and score it (module docstring)."""
    sc = (scenario or Scenario()).replace(road=SurfaceProfile.uniform(surface))
    fixed = controller == "flc-vzlc-fixed"
    cal = base if fixed else base.replace(z0_default_q15=z0_q15)
    app = EcuApp(EcuCore(cal, TICK_US, controller, {"z0_q15": z0_q15} if fixed else None))
    result = run_inprocess(sc, app)
    trace = result.trace
    t, slip = trace["t_s"], trace["slip"]
    return RunScore(
        surface=surface,
        controller=controller,
        z0_q15=z0_q15,
        rise_time_s=metrics.rise_time_s(t, slip),
        settling_time_s=metrics.settling_time_s(t, slip),
        overshoot_pct=float(metrics.overshoot_pct(slip)),
        stopping_distance_m=float(result.summary["stopping_distance_m"]),
        end_time_s=float(t[-1]),
        final_speed_m_s=float(result.summary["final_vehicle_speed_m_s"]),
    )


def _score_job(job: tuple[Calibration, str, str, int]) -> RunScore:
    return score_run(*job)


def _map(jobs: list[tuple[Calibration, str, str, int]], workers: int) -> list[RunScore]:
    if workers <= 1:
        return [_score_job(job) for job in jobs]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(_score_job, jobs))


def best_by_cost(scores: Sequence[RunScore]) -> tuple[RunScore, dict[int, float]]:
    """The lowest-cost run of one surface's sweep, and every zero's cost."""
    best_distance = min(s.stopping_distance_m for s in scores)
    costs = {s.z0_q15: s.cost(best_distance) for s in scores}
    # Ties (within 1 ms of cost) go to the larger zero: the gentler loop.
    best = min(scores, key=lambda s: (round(costs[s.z0_q15], 3), -s.z0_q15))
    return best, costs


def _gain_schedule_from(
    own_all: Sequence[RunScore], surface_mu_q14: Sequence[int]
) -> tuple[list[list[int]], dict[str, list[dict[str, Any]]]]:
    """The gain schedule from one default zero's gain sweep (surfaces × GAIN_GRID, in order)."""
    gain_table: dict[str, list[dict[str, Any]]] = {}
    best_gain: dict[str, int] = {}
    for si, surface in enumerate(SURFACE_ORDER):
        own = own_all[si * len(GAIN_GRID):(si + 1) * len(GAIN_GRID)]
        bd = min(s.stopping_distance_m for s in own)
        costs_g = [s.cost(bd) for s in own]
        # Ties (within 1 ms of cost) go to the earlier set of GAIN_GRID (the hand-set one first).
        best_gain[surface] = min(range(len(own)), key=lambda i: (round(costs_g[i], 3), i))
        gain_table[surface] = [
            {
                "gains": list(GAIN_GRID[i]),
                "rise_time_s": s.rise_time_s,
                "settling_time_s": s.settling_time_s,
                "overshoot_pct": round(s.overshoot_pct, 3),
                "stopping_distance_m": round(s.stopping_distance_m, 3),
                "cost": round(costs_g[i], 4),
            }
            for i, s in enumerate(own)
        ]
    gain_points = sorted(
        (surface_mu_q14[i], best_gain[name]) for i, name in enumerate(SURFACE_ORDER)
    )
    return [[mu, *GAIN_GRID[i]] for mu, i in plateau_schedule(gain_points)], gain_table


def calibrate(
    base: Calibration,
    params: PlantParams | None = None,
    grid: Sequence[float] = Z0_GRID,
    workers: int = 2,
    progress: Callable[[str], None] | None = None,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Generate the calibration values and the record of how they were made.

    Returns
    -------
    values, provenance : dict, dict
        ``values`` holds exactly :data:`abs_ecu.calibration.GENERATED_KEYS`.
    """
    params = params or PlantParams()
    if params != PlantParams():
        raise BenchError("Expected the default plant parameters (Table III) for calibration.")
    say = progress or (lambda _text: None)
    values = physical_constants(base, params)
    base = base.replace(
        surface_mu_q14=tuple(values["surface_mu_q14"]),
        drag_q32=values["drag_q32"],
        prefill_dnm=values["prefill_dnm"],
    )
    zeros = z0_grid_q15(grid)
    say(f"sweeping {len(zeros)} zeros × {len(SURFACE_ORDER)} surfaces (flc-vzlc-fixed)")
    jobs = [(base, s, "flc-vzlc-fixed", z) for s in SURFACE_ORDER for z in zeros]
    scores = _map(jobs, workers)
    best: dict[str, RunScore] = {}
    table: dict[str, list[dict[str, Any]]] = {}
    for surface in SURFACE_ORDER:
        own = [s for s in scores if s.surface == surface]
        winner, costs = best_by_cost(own)
        best[surface] = winner
        table[surface] = [
            {
                "z0_q15": s.z0_q15,
                "rise_time_s": s.rise_time_s,
                "settling_time_s": s.settling_time_s,
                "overshoot_pct": round(s.overshoot_pct, 3),
                "stopping_distance_m": round(s.stopping_distance_m, 3),
                "cost": round(costs[s.z0_q15], 4),
            }
            for s in own
        ]
    points = sorted(
        (values["surface_mu_q14"][i], best[name].z0_q15) for i, name in enumerate(SURFACE_ORDER)
    )
    schedule = plateau_schedule(points)
    base = base.replace(z0_schedule=tuple((mu, z0) for mu, z0 in schedule))
    candidates = sorted({best[name].z0_q15 for name in SURFACE_ORDER})
    best_distance = {
        name: min(s.stopping_distance_m for s in scores if s.surface == name)
        for name in SURFACE_ORDER
    }
    say(f"choosing the default zero among {len(candidates)} candidates, each with its own "
        f"gain schedule ({len(GAIN_GRID)} gain sets × {len(SURFACE_ORDER)} surfaces, flc-vzlc)")
    # The default zero and the gain schedule are chosen together: for each candidate default,
    # the gain pass below makes the schedule that default would ship with, and the candidate is
    # scored on the complete scheduled firmware (that default, those gains) on all surfaces:
    # scored with the hand-set gains alone, snow would be judged by an overshoot its own
    # scheduled K_u removes, and that would decide the default for every surface.
    gain_jobs = [
        (base.replace(z0_default_q15=z, gain_schedule=((1, *g),)), s, "flc-vzlc", z)
        for z in candidates for s in SURFACE_ORDER for g in GAIN_GRID
    ]
    gain_scores = _map(gain_jobs, workers)
    per_candidate: dict[int, tuple[list[list[int]], dict[str, list[dict[str, Any]]]]] = {}
    for ci, z in enumerate(candidates):
        block = gain_scores[ci * len(SURFACE_ORDER) * len(GAIN_GRID):
                            (ci + 1) * len(SURFACE_ORDER) * len(GAIN_GRID)]
        per_candidate[z] = _gain_schedule_from(block, values["surface_mu_q14"])
    final_jobs = [
        (base.replace(z0_default_q15=z,
                      gain_schedule=tuple(tuple(row) for row in per_candidate[z][0])),
         s, "flc-vzlc", z)
        for z in candidates for s in SURFACE_ORDER
    ]
    scheduled = _map(final_jobs, workers)
    totals = {
        z: sum(s.cost(best_distance[s.surface]) for s in scheduled if s.z0_q15 == z)
        for z in candidates
    }
    default = min(candidates, key=lambda z: (round(totals[z], 3), -z))
    gain_schedule, gain_table = per_candidate[default]
    base = base.replace(z0_default_q15=default,
                        gain_schedule=tuple(tuple(row) for row in gain_schedule))
    values["z0_schedule"] = schedule
    values["z0_default_q15"] = default
    values["gain_schedule"] = gain_schedule
    say(f"choosing the first build among {len(FIRST_BUILD_GRID)} pairs × {len(SURFACE_ORDER)} "
        "surfaces (flc-vzlc, as scheduled)")
    build_jobs = [
        (base.replace(first_build_approach_ms=approach, first_build_secant_share_q8=share),
         s, "flc-vzlc", default)
        for approach, share in FIRST_BUILD_GRID for s in SURFACE_ORDER
    ]
    build_scores = _map(build_jobs, workers)
    build_best_distance = {
        name: min(s.stopping_distance_m for s in build_scores if s.surface == name)
        for name in SURFACE_ORDER
    }
    build_table: list[dict[str, Any]] = []
    for gi, (approach, share) in enumerate(FIRST_BUILD_GRID):
        own = build_scores[gi * len(SURFACE_ORDER):(gi + 1) * len(SURFACE_ORDER)]
        build_table.append({
            "first_build_approach_ms": approach,
            "first_build_secant_share_q8": share,
            "runs": {
                s.surface: {
                    "rise_time_s": s.rise_time_s,
                    "settling_time_s": s.settling_time_s,
                    "overshoot_pct": round(s.overshoot_pct, 3),
                    "stopping_distance_m": round(s.stopping_distance_m, 3),
                }
                for s in own
            },
            "target_excess": round(sum(s.target_excess() for s in own), 4),
            "cost": round(sum(s.cost(build_best_distance[s.surface]) for s in own), 4),
        })
    # Least target excess; ties (within 0.001) by J, then the slower approach and the smaller
    # share: the gentler.
    chosen = min(build_table, key=lambda row: (round(row["target_excess"], 3),
                                               round(row["cost"], 3),
                                               -row["first_build_approach_ms"],
                                               row["first_build_secant_share_q8"]))
    values["first_build_approach_ms"] = chosen["first_build_approach_ms"]
    values["first_build_secant_share_q8"] = chosen["first_build_secant_share_q8"]
    provenance = {
        "generator": "abs_bench.generators.calibrate",
        "method": (
            "per surface, the fixed-zero firmware closed loop in-process against the plant "
            "(emergency stop from 30 m/s, full pedal, 1 ms tick), one run per zero of the grid; "
            "the zero of least cost becomes the schedule's breakpoint at the surface's "
            "mu(lambda_d); for each breakpoint value as the default zero, the gain set of least "
            "cost per surface (scheduled firmware) makes that default's gain schedule, and the "
            "default whose scheduled firmware (its own gain schedule) has the least summed cost "
            "over the four surfaces wins, with its gain schedule; then the first build's pair "
            "(approach time, secant share) of least summed cost on that scheduled firmware"
        ),
        "cost": COST_DESCRIPTION,
        "z0_grid": list(grid),
        "surfaces": list(SURFACE_ORDER),
        "sweep": table,
        "gain_grid": [list(g) for g in GAIN_GRID],
        "gain_sweep": gain_table,
        "default_candidates": {str(z): round(totals[z], 4) for z in candidates},
        "first_build_grid": [list(pair) for pair in FIRST_BUILD_GRID],
        "first_build_cost": FIRST_BUILD_COST_DESCRIPTION,
        "first_build_sweep": build_table,
        "plant_params": params.to_mapping(),
        "firmware_gains": {
            "slip_target_q15": base.slip_target_q15,
            "e_gain_q8": base.e_gain_q8,
            "ce_gain_q8": base.ce_gain_q8,
            "du_gain_dnm_per_ms": base.du_gain_dnm_per_ms,
            "du_speed_ref_mm_s": base.du_speed_ref_mm_s,
            "du_speed_min_mm_s": base.du_speed_min_mm_s,
            "slip_lpf_tau_us": base.slip_lpf_tau_us,
            "ce_lpf_tau_us": base.ce_lpf_tau_us,
            "first_build_max_ms": base.first_build_max_ms,
            "first_build_secant_min_slip_q15": base.first_build_secant_min_slip_q15,
            "first_build_rate_shift": base.first_build_rate_shift,
            "first_build_exit_band_q15": base.first_build_exit_band_q15,
            "first_build_rearm_slip_q15": base.first_build_rearm_slip_q15,
            "brake_dead_time_us": base.brake_dead_time_us,
            "brake_time_constant_us": base.brake_time_constant_us,
            "wheel_inertia_g_m2": base.wheel_inertia_g_m2,
        },
        "fuzzy_table_sha256": default_fuzzy_table().sha256,
        "prefill_share": PREFILL_SHARE,
    }
    return values, provenance


def plateau_schedule(points: Sequence[tuple[int, int]]) -> list[list[int]]:
    """Breakpoints with a flat zone around each surface's μ (± PLATEAU_SHARE of the gaps).

    A schedule that is linear right through each surface's μ(λ_d) moves z_0 with every wobble
    of the estimate, and z_0 sets the loop gain: on wet asphalt that fed the slip oscillation
    it was meant to damp. Flat around each surface, ramps only between them.
    """
    result: list[list[int]] = []
    for i, (mu, z0) in enumerate(points):
        below = mu - points[i - 1][0] if i > 0 else None
        above = points[i + 1][0] - mu if i + 1 < len(points) else None
        if below is not None:
            result.append([mu - int(PLATEAU_SHARE * below), z0])
        if below is None and above is None:
            result.append([mu, z0])
        if above is not None:
            result.append([mu + int(PLATEAU_SHARE * above), z0])
    return result


def render(values: dict[str, Any], provenance: dict[str, Any]) -> str:
    """The JSON text of calibration.json."""
    missing = [k for k in GENERATED_KEYS if k not in values]
    if missing:
        raise BenchError(
            f"Expected generated values {list(GENERATED_KEYS)}, but {missing} are missing."
        )
    doc = {
        "format_version": CALIBRATION_FORMAT_VERSION,
        "description": (
            "ECU calibration generated by `abs-bench calibrate` (abs_bench.generators.calibrate); "
            "do not "
            "edit. 'values' are what the firmware reads (integers); the rest records how they "
            "were made."
        ),
        "values": values,
        "sha256": hashlib.sha256(canonical_values_bytes(values)).hexdigest(),
        "provenance": provenance,
    }
    return json.dumps(doc, indent=1) + "\n"


def default_path() -> Path:
    """``ecu/calibration.json`` in the source tree (the editable install's package dir)."""
    return Path(str(resources.files("abs_ecu").joinpath("calibration.json"))).resolve()


def base_calibration() -> Calibration:
    """The hand-set constants (the dataclass defaults), before generation."""
    return Calibration()


def write(path: Path | None = None, workers: int = 2,
          progress: Callable[[str], None] | None = None) -> tuple[Path, dict[str, Any]]:
    """Generate and write calibration.json; returns the path and the values."""
    values, provenance = calibrate(base_calibration(), workers=workers, progress=progress)
    target = path or default_path()
    text = render(values, provenance)
    parse_calibration(text, str(target))  # the firmware must accept what we write
    write_text_replacing(target, text)
    return target, values


def check(path: Path | None = None, workers: int = 2) -> str | None:
    """Regenerate and compare with the file's values; a problem description, or None."""
    target = path or default_path()
    try:
        doc = json.loads(target.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as err:  # ValueError: not UTF-8, not JSON
        return f"cannot read {target}: {err}"
    if not isinstance(doc, dict):
        return f"Expected a JSON object in {target}, but got {type(doc).__name__}"
    values, _ = calibrate(base_calibration(), workers=workers)
    if doc.get("values") != values:
        return (
            f"{target} is out of date: regenerated values {values}, file has {doc.get('values')}"
        )
    return None


def format_sweep(provenance: dict[str, Any]) -> str:
    """The sweep as a plain-text table."""
    lines = [f"cost: {provenance['cost']}"]
    for surface, rows in provenance["sweep"].items():
        lines.append(surface)
        for row in rows:
            settle = row["settling_time_s"]
            rise = row["rise_time_s"]
            lines.append(
                f"  z0={row['z0_q15'] / 32768:.4f} rise={_fmt(rise)} settle={_fmt(settle)} "
                f"overshoot={row['overshoot_pct']:.1f}% "
                f"distance={row['stopping_distance_m']:.2f} m "
                f"cost={row['cost']:.3f}"
            )
    return "\n".join(lines)


def _fmt(value: float | None) -> str:
    return "never" if value is None or (isinstance(value, float) and math.isnan(value)) else (
        f"{value:.3f} s"
    )
