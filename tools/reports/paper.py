"""The paper's Tables IV–VII, our runs beside them, and whether its numbers are possible at all.

Agwah & Eze report, per surface, the unassisted run (Table IV: a constant 0.1 N·m command),
the FLC-VZLC run (Table V: slip, stopping distance, torque, final vehicle and wheel speed; Table
VI: rise and settling time, overshoot) and the improvement (20) (Table VII). This module holds
those numbers as printed and checks each against its own model (Table III, (7), (8), (11)) with
bounds no controller can beat (:mod:`abs_bench.reports.kinematics`):

* **held at the target slip from t = 0**: the point mass at μ(λ_d)·g + drag, which is what a
  perfect tracker of λ_d = 0.1 achieves (a real one loses a little during the rise);
* **at peak friction from t = 0**: the point mass at μ_peak·g + drag, a hard lower bound on the
  distance to any speed and on the speed at any time, for every controller;
* **the paper's own final speed**: a run that is at v_f after 5 s was never slower than v_f, so
  its distance is at least ∫ max(v_f, v_peak(t)) dt; and v_f itself implies a mean friction;
* **the fastest possible rise**: the slip's 10→90 % rise with the full 4000 N·m from t = 0
  through the actuator (10) — no controller limited to T_max rises faster;
* **the paper's own arithmetic** of (20).

Where a number fails a bound, the report says which and why. Nothing here changes the model to
meet a number.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from abs_bench.reports.kinematics import PAPER_PARAMS, PointMass, implied_friction
from abs_plant.params import PlantParams
from abs_plant.tyre import SURFACES, Surface

#: Surfaces in the paper's column order.
SURFACE_ORDER = ("dry_asphalt", "wet_asphalt", "cobblestone", "snow")
SURFACE_TITLES = {"dry_asphalt": "Dry asphalt", "wet_asphalt": "Wet asphalt",
                  "cobblestone": "Cobblestone", "snow": "Snow"}

END_TIME_S = 5.0
STOP_SPEED_M_S = 1.11
TARGET_SLIP = 0.1
INITIAL_SPEED_M_S = 30.0


@dataclass(frozen=True)
class PaperRun:
    """One surface's column of Tables IV/V (and VI for the assisted run), as printed.

    Attributes
    ----------
    slip : float [1]
    stopping_distance_m : float [m]
    torque_nm : float [N·m]
    vehicle_speed_m_s, wheel_speed_m_s : float [m/s]
        The final speeds, after the run (the paper's simulations last 5 s).
    rise_time_s, settling_time_s, overshoot_pct : float or None
        Table VI (assisted only).
    """

    slip: float
    stopping_distance_m: float
    torque_nm: float
    vehicle_speed_m_s: float
    wheel_speed_m_s: float
    rise_time_s: float | None = None
    settling_time_s: float | None = None
    overshoot_pct: float | None = None


#: Table IV, unassisted ABS (constant 0.1 N·m).
TABLE_IV: Mapping[str, PaperRun] = {
    "dry_asphalt": PaperRun(3.517e-05, 135.2, 0.1, 24.44, 24.44),
    "wet_asphalt": PaperRun(3.671e-05, 135.2, 0.1, 24.44, 24.44),
    "cobblestone": PaperRun(1.331e-04, 135.2, 0.1, 24.44, 24.44),
    "snow": PaperRun(5.924e-04, 135.2, 0.1, 24.44, 24.44),
}

#: Tables V and VI, FLC-VZLC.
TABLE_V_VI: Mapping[str, PaperRun] = {
    "dry_asphalt": PaperRun(0.1, 39.92, 1538.0, 0.50, 0.45, 0.076, 0.145, 5.8),
    "wet_asphalt": PaperRun(0.1, 49.59, 1121.0, 7.82, 7.03, 0.134, 0.178, 3.9),
    "cobblestone": PaperRun(0.1, 57.35, 786.4, 13.6, 12.23, 0.090, 0.099, 1.1),
    "snow": PaperRun(0.1, 69.13, 263.1, 22.41, 20.17, 0.610, 2.590, 0.0),
}

#: Table VII as printed: improvement (20) [%].
TABLE_VII: Mapping[str, float] = {
    "dry_asphalt": 70.5, "wet_asphalt": 63.3, "cobblestone": 57.6, "snow": 50.0,
}


def improvement_pct(unassisted_m: float, assisted_m: float) -> float:
    """(20): SDI = (SD_unassisted − SD_assisted) / SD_unassisted · 100 [%]."""
    return (unassisted_m - assisted_m) / unassisted_m * 100.0


def steady_torque_range_nm(
    surface: Surface, slip: float = TARGET_SLIP, params: PlantParams = PAPER_PARAMS
) -> tuple[float, float]:
    """Brake torque that holds ``slip`` steadily, at 30 m/s and at 1.11 m/s [N·m].

    From (8) with ω = (1 − λ)·v/r and ω̇ = (1 − λ)·v̇/r, v̇ from (7) at μ(λ):
    T_b = r·μ·F_N − f_w·ω − J·ω̇.
    """
    mu = surface.friction(slip)
    b = params.drag_factor_kg_m / params.mass_kg
    r = params.wheel_radius_m

    def torque(v: float) -> float:
        omega = (1 - slip) * v / r
        omega_dot = -(1 - slip) * (mu * params.gravity_m_s2 + b * v * v) / r
        return (r * mu * params.normal_force_n - params.wheel_viscous_friction_nm_s_rad * omega
                - params.wheel_inertia_kg_m2 * omega_dot)

    return torque(INITIAL_SPEED_M_S), torque(STOP_SPEED_M_S)


@dataclass(frozen=True)
class Verdict:
    """Whether one printed number is possible on the paper's model, and why.

    Attributes
    ----------
    possible : bool or None
        None where no bound applies (nothing to say either way).
    reason : str
        One sentence with the numbers behind the verdict.
    """

    possible: bool | None
    reason: str

    @property
    def label(self) -> str:
        return {True: "possible", False: "**impossible**", None: "–"}[self.possible]


@dataclass(frozen=True)
class SurfaceBounds:
    """The kinematic yardsticks of one surface (see the module docstring)."""

    surface: str
    mu_target: float
    mu_peak: float
    slip_peak: float
    target_distance_m: float
    target_final_speed_m_s: float
    target_stop_time_s: float | None
    peak_distance_m: float
    peak_final_speed_m_s: float
    torque_hold_30_nm: float
    torque_hold_end_nm: float


def surface_bounds(name: str, params: PlantParams = PAPER_PARAMS) -> SurfaceBounds:
    """Held-at-target and peak-friction runs of one surface (5 s or down to 1.11 m/s)."""
    surface = SURFACES[name]
    target = PointMass(surface.friction(TARGET_SLIP), params).run(END_TIME_S, STOP_SPEED_M_S)
    peak = PointMass(surface.peak_friction, params).run(END_TIME_S, STOP_SPEED_M_S)
    hold_30, hold_end = steady_torque_range_nm(surface, TARGET_SLIP, params)
    return SurfaceBounds(
        surface=name, mu_target=surface.friction(TARGET_SLIP), mu_peak=surface.peak_friction,
        slip_peak=surface.peak_slip, target_distance_m=target.distance_m,
        target_final_speed_m_s=target.final_speed_m_s, target_stop_time_s=target.stop_time_s,
        peak_distance_m=peak.distance_m, peak_final_speed_m_s=peak.final_speed_m_s,
        torque_hold_30_nm=hold_30, torque_hold_end_nm=hold_end,
    )


def judge_distance(name: str, paper: PaperRun, params: PlantParams = PAPER_PARAMS) -> Verdict:
    """Is the printed stopping distance possible together with the printed final speed?"""
    surface = SURFACES[name]
    peak = PointMass(surface.peak_friction, params)
    target = PointMass(surface.friction(TARGET_SLIP), params)
    v_f, d = paper.vehicle_speed_m_s, paper.stopping_distance_m
    v_floor = peak.speed_at_m_s(END_TIME_S)
    if v_f < v_floor:
        return Verdict(False, f"no controller gets below {v_floor:.2f} m/s in {END_TIME_S:g} s "
                              f"(μ_peak = {surface.peak_friction:.3f}), yet v_f = {v_f:g} m/s")
    t_reach = peak.time_to_speed_s(v_f)
    if t_reach >= END_TIME_S:
        least = peak.distance_at_m(END_TIME_S)
    else:
        least = peak.min_distance_ending_at_m(v_f, END_TIME_S)
    # The distance down to v_f alone, whenever it was reached (valid also if the run ended
    # before 5 s, as the paper's dry run at 0.50 m/s must have).
    to_speed_peak = peak.distance_to_speed_m(v_f)
    to_speed_target = target.distance_to_speed_m(v_f)
    if d < to_speed_peak:
        return Verdict(False, f"slowing from 30 to {v_f:g} m/s takes at least "
                              f"{to_speed_peak:.2f} m even at peak friction")
    if v_f > STOP_SPEED_M_S and d < least:
        return Verdict(False, f"a run still at {v_f:g} m/s after {END_TIME_S:g} s never went "
                              f"slower than that, so it covered at least {least:.2f} m "
                              f"(braking at μ_peak until {v_f:g} m/s, then no slower)")
    if d < to_speed_target:
        return Verdict(True, f"needs friction above μ(λ_d): held at λ_d it takes "
                             f"{to_speed_target:.2f} m to {v_f:g} m/s, at μ_peak "
                             f"{to_speed_peak:.2f} m")
    note = ""
    if v_f < STOP_SPEED_M_S:
        note = (f"; but v_f = {v_f:g} m/s is below the {STOP_SPEED_M_S:g} m/s at which the "
                "paper says its simulation ends")
    return Verdict(True, f"at least {to_speed_target:.2f} m held at λ_d "
                         f"({to_speed_peak:.2f} m at μ_peak) to reach {v_f:g} m/s{note}")


def judge_final_speed(name: str, paper: PaperRun, params: PlantParams = PAPER_PARAMS) -> Verdict:
    """Does the printed final speed fit holding λ_d = 0.1, as Table V says the run did?"""
    surface = SURFACES[name]
    target = PointMass(surface.friction(TARGET_SLIP), params).run(END_TIME_S, STOP_SPEED_M_S)
    v_f = paper.vehicle_speed_m_s
    if v_f <= STOP_SPEED_M_S:
        t_stop = target.stop_time_s
        return Verdict(True, f"held at λ_d the car reaches {STOP_SPEED_M_S:g} m/s at "
                             f"{t_stop:.2f} s" if t_stop is not None else "held at λ_d")
    mu_implied = implied_friction(v_f, END_TIME_S, params)
    mu_target = surface.friction(TARGET_SLIP)
    if target.stop_time_s is not None:
        return Verdict(False, f"held at λ_d (μ = {mu_target:.3f}) the car is down to "
                              f"{STOP_SPEED_M_S:g} m/s after {target.stop_time_s:.2f} s, not at "
                              f"{v_f:g} m/s after {END_TIME_S:g} s; that speed implies a mean "
                              f"μ of {mu_implied:.3f}")
    if mu_implied is not None and mu_implied < 0.9 * mu_target:
        return Verdict(False, f"v_f = {v_f:g} m/s after {END_TIME_S:g} s implies a mean μ of "
                              f"{mu_implied:.3f}, far below μ(λ_d) = {mu_target:.3f}; held at "
                              f"λ_d the car is at {target.final_speed_m_s:.2f} m/s")
    return Verdict(True, f"held at λ_d the car is at {target.final_speed_m_s:.2f} m/s after "
                         f"{END_TIME_S:g} s")


def judge_rise_time(paper_rise_s: float | None, fastest_rise_s: float | None) -> Verdict:
    """Is the printed rise time possible with at most 4000 N·m through the actuator?"""
    if paper_rise_s is None or fastest_rise_s is None:
        return Verdict(None, "no figure to compare")
    if paper_rise_s < fastest_rise_s:
        return Verdict(False, f"full 4000 N·m from t = 0 rises 10→90 % in {fastest_rise_s:.3f} "
                              "s; no controller limited to T_max is faster")
    return Verdict(True, f"full torque rises in {fastest_rise_s:.3f} s")


def judge_wheel_speed(paper: PaperRun) -> Verdict:
    """Do the printed final vehicle and wheel speed agree with the printed slip (12)?"""
    if paper.vehicle_speed_m_s <= 0:
        return Verdict(None, "no speed")
    slip = (paper.vehicle_speed_m_s - paper.wheel_speed_m_s) / paper.vehicle_speed_m_s
    agrees = abs(slip - paper.slip) <= 0.02 + 0.05 * paper.slip
    return Verdict(agrees, f"(12) gives λ = {slip:.3f} from the printed speeds, printed "
                           f"slip {paper.slip:g}")


def judge_improvement(name: str) -> Verdict:
    """Does Table VII follow from Tables IV and V by (20)?"""
    computed = improvement_pct(TABLE_IV[name].stopping_distance_m,
                               TABLE_V_VI[name].stopping_distance_m)
    printed = TABLE_VII[name]
    ok = abs(computed - printed) < 0.05 + 1e-9
    return Verdict(ok, f"(20) on the printed distances gives {computed:.2f} %, printed "
                       f"{printed:g} %")


#: The first build's targets (issue 14), judged on our assisted runs beside Table VI.
RISE_TARGET_S = 0.10
SETTLE_TARGET_S = 0.20
OVERSHOOT_TARGET_PCT = 5.0
#: Stopping distance at most this share above the bound held at λ_d from t = 0 …
DISTANCE_SHARE = 0.03
#: … or, for a run still moving after 5 s (snow), the final speed at most this share above it.
FINAL_SPEED_SHARE = 0.01


@dataclass(frozen=True)
class TargetCheck:
    """One run's figures against the first build's targets and the held-at-λ_d bound.

    Attributes
    ----------
    rise_time_s, settling_time_s : float or None [s]
    overshoot_pct : float [%]
    measure : str
        "distance" (the run stopped) or "final speed" (still moving after 5 s).
    ours, bound : float [m] or [m/s]
        Our stopping distance or final speed, and the same held at λ_d from t = 0.
    limit_share : float
        The allowance above the bound (0.03 or 0.01).
    """

    rise_time_s: float | None
    settling_time_s: float | None
    overshoot_pct: float
    measure: str
    ours: float
    bound: float
    limit_share: float

    @property
    def ratio(self) -> float:
        """Ours over the bound."""
        return self.ours / self.bound

    @property
    def margins(self) -> dict[str, float | None]:
        """Room left to each target (negative: missed), in the target's own unit."""
        return {
            "rise_s": None if self.rise_time_s is None else RISE_TARGET_S - self.rise_time_s,
            "settling_s": (None if self.settling_time_s is None
                           else SETTLE_TARGET_S - self.settling_time_s),
            "overshoot_pct": OVERSHOOT_TARGET_PCT - self.overshoot_pct,
            "ratio": 1 + self.limit_share - self.ratio,
        }

    @property
    def met(self) -> bool:
        """Every target met."""
        return all(m is not None and m >= 0 for m in self.margins.values())


def target_check(name: str, run: Mapping[str, Any], params: PlantParams = PAPER_PARAMS
                 ) -> TargetCheck:
    """Our assisted run of surface ``name`` (a completed summary) against the targets."""
    bounds = surface_bounds(name, params)
    if bounds.target_stop_time_s is None:
        measure, ours, bound, share = ("final speed", float(run["final_vehicle_speed_m_s"]),
                                       bounds.target_final_speed_m_s, FINAL_SPEED_SHARE)
    else:
        measure, ours, bound, share = ("distance", float(run["stopping_distance_m"]),
                                       bounds.target_distance_m, DISTANCE_SHARE)
    return TargetCheck(run.get("rise_time_s"), run.get("settling_time_s"),
                       float(run.get("overshoot_pct") or 0.0), measure, ours, bound, share)


def summary_of(run: Mapping[str, Any], key: str) -> Any:
    """A key of one of our run summaries (None if absent)."""
    return run.get(key)
