"""Regulation-style braking tests on the four-wheel car, modelled on UN R13-H Annex 6.

Each test is a :class:`FourWheelScenario` and a verdict over the run's figures
(:mod:`abs_bench.reports.four_wheel`). Where the figures come from:

* **from R13-H Annex 6** (as this bench reads the regulation; no copy of its text ships with the
  project): the adhesion utilisation ε = z_AL/k_M ≥ 0.75 with z_AL = 0.566/t_m timed from 40 to
  20 km/h in a stop from 50 km/h (§5.2, Appendix 2) and k_M from the k_f and k_r measured as
  Appendix 2 §1.1 writes it, ABS disconnected (:mod:`abs_bench.reports.r13_adhesion`), weighted
  by the dynamic axle loads (§1.2.3); the full sudden application at 40 km/h and at
  0.8·v_max ≤ 120 km/h on a high- and a low-adhesion surface with no directly controlled wheel
  locking (§5.3.1), wheel locking allowed below 15 km/h; the passage from a high to a low
  adhesion surface without locking, at the high and the low speed of §5.3.1, the anti-lock fully
  cycling on the high surface first (§5.3.2); from low to high, the deceleration rising to the
  high value "within a reasonable time" and the car not deviating from its initial course
  (§5.3.3); on split adhesion (k_H ≥ 0.5, k_H/k_L ≥ 2) from 50 km/h no locking and no tyre
  crossing the boundary (§5.3.4) and a braking rate z ≥ 0.75·(4·k_L + k_H)/5 and z ≥ k_L
  (§5.3.5), with a steering correction of at most 120° within the first 2 s and 240° in all;
  the anti-lock failed during a stop: the failure signalled by a specific optical warning
  signal (§4.1), and the service brake then braking as it would without the anti-lock;
  every check laden and unladen (:mod:`abs_plant.four_wheel_load`);
* **the bench's own** (the regulation states none, or the bench cannot measure it as a test
  track does): a lock is a wheel held at ω = 0 above 15 km/h; every lock is reported by its
  duration, and one shorter than 0.1 s passes (FMVSS 135's figure for a brief lockup: R13-H
  gives none); "shall not deviate from its initial course" is judged as every tyre staying
  inside a lane of :data:`LANE_WIDTH_M` centred on the initial course; the μ boundary of the
  split is the line under the car's centre at the start (the plant gives each side its own
  surface whatever the position, so the crossing is judged from the tyres' positions,
  :data:`TYRE_WIDTH_M` wide); the recovery on the low-to-high passage must bring the car's
  deceleration to 0.75·k_H·g within :data:`RECOVERY_BOUND_S` of the front axle's crossing, k_H
  the tyre law's μ_peak; k_H and k_L of the split bar are each surface's measured k_M at the
  split run's z; z on split adhesion is the mean braking rate from the brake's application to
  the stop; the high → low jump is placed where a run on the high surface alone (same car, same
  ECU) slows to the passage speed, and the car is taken to reach v_max ≥ 150 km/h, so the high
  speed is 120 km/h; the road surfaces are Table I's (high: dry asphalt; low: snow); a brake
  application is a step of the full pedal 1 s into the run (the reference speed's estimator
  learns the accelerometer's bias while the car rolls); every run has sensor noise and bias
  (:data:`SENSORS`); the anti-lock is failed by corrupting every WheelSpeeds4W frame from
  :data:`ABS_FAILED_AFTER_S` after the application (the wheel-speed stream unusable), its
  warning signal is AbsStatus4W in FAULT, due within the supervision's bound (the debounce's
  frames and one AbsStatus4W cycle, :func:`warning_bound_s`), and braking without the
  anti-lock is every wheel's command equal to the driver's demand from the warning to the stop;
  the stop's distance and deceleration are reported, not judged against R13-H's residual
  performance figure (not verified here).
* **not covered**: the energy consumption of §5.1 (it needs a hydraulic modulator that draws
  on a stored energy, which the plant does not model yet: its brake channels are first-order
  torque lags); wheels controlled indirectly (every wheel here has its own channel, or the
  rear axle one, select-low).

Every test runs with three ECUs on the same car: the **four-wheel ECU** (estimating the speed),
the **four-wheel ECU handed the true speed** (so the difference is the cost of estimation alone)
and **the quarter car's ECU, once per wheel, handed the true speed**
(:mod:`abs_bench.runs.oracles`).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_bench.reports.four_wheel import (
    BRIEF_LOCK_S,
    LOCK_SPEED_M_S,
    crossing_time_s,
    lock_lengths_s,
    road_peak_friction,
)
from abs_bench.reports.r13_adhesion import k_m
from abs_bench.reports.results import fmt
from abs_dbc import default_codec
from abs_ecu.calibration import default_calibration
from abs_plant.driver import PedalProfile
from abs_plant.four_wheel_load import UNLADEN
from abs_plant.four_wheel_params import VehicleParams
from abs_plant.four_wheel_scenario import (
    ACCELEROMETERS,
    ACTUATORS,
    BODIES,
    FourWheelScenario,
    parse_sides,
)
from abs_plant.four_wheel_summary import brake_start_index
from abs_plant.four_wheel_trace import SUFFIXES
from abs_plant.scenario import parse_fault_list
from abs_plant.tyre import SURFACES
from abs_plant.tyre_laws import TYRE_LAWS

#: ε's threshold (Annex 6 §5.2).
ADHESION_BAR = 0.75
#: Steering-correction bounds on split adhesion (Annex 6): first 2 s, and in all [°].
STEER_BOUND_2S_DEG = 120.0
STEER_BOUND_DEG = 240.0
#: The bench's bound on the low-to-high recovery [s] (the regulation: "a reasonable time").
RECOVERY_BOUND_S = 0.5
#: The lane every tyre stays in on the low-to-high passage [m] (the bench's reading of "shall
#: not deviate from its initial course", which has no figure: FMVSS 135's 3.5 m lane).
LANE_WIDTH_M = 3.5
#: Tyre width [m]: the 205/55 R16 tyre the car's rolling radius is taken from
#: (:class:`~abs_plant.four_wheel_params.VehicleParams`).
TYRE_WIDTH_M = 0.205
#: The full pedal applied as a step at this time [s]: the car rolls at the test speed before
#: it, as it approaches the test section (the ECU's estimator learns the accelerometer's bias).
BRAKE_AT_S = 1.0
#: The sensors of every test run (a bench choice: a MEMS inertial cluster after its factory
#: calibration, and wheel-speed sensors of a few LSB of noise): noise σ and bias.
SENSORS: dict[str, Any] = {"wheel_speed_noise_rad_s": 0.02, "accel_noise_m_s2": 0.05,
                           "accel_bias_m_s2": 0.1, "yaw_rate_noise_rad_s": 0.002,
                           "yaw_rate_bias_rad_s": 0.005}
HIGH, LOW = "dry_asphalt", "snow"
#: The three ECUs, by report column.
ECU_FOUR_WHEEL = "four-wheel ECU"
ECU_FOUR_WHEEL_TRUE = "four-wheel ECU, true speed"
ECU_QUARTER_TRUE = "quarter-car ECU ×4, true speed"
ECUS = (ECU_FOUR_WHEEL, ECU_FOUR_WHEEL_TRUE, ECU_QUARTER_TRUE)


def kmh(speed_km_h: float) -> float:
    return speed_km_h / 3.6


#: The car's options a suite may be run with (``abs-bench r13`` and ``abs-bench robustness``
#: ``--tyre/--body/--accelerometer/--actuator``): (scenario field, value) pairs; none: the
#: four-wheel car's defaults.
CarOptions = tuple[tuple[str, str], ...]
#: The scenario fields the options set, in the order they are named.
CAR_OPTIONS = ("tyre", "body", "accelerometer", "actuator")


def add_car_arguments(parser: argparse.ArgumentParser) -> None:
    """``--tyre``, ``--body``, ``--accelerometer`` and ``--actuator`` (:data:`CAR_OPTIONS`)."""
    parser.add_argument("--tyre", choices=tuple(TYRE_LAWS),
                        help="the car's tyre (default: the four-wheel car's, paper)")
    parser.add_argument("--body", choices=BODIES,
                        help="the car's body (default: the four-wheel car's, rigid)")
    parser.add_argument("--accelerometer", choices=ACCELEROMETERS,
                        help="the car's accelerometer (default: the four-wheel car's, ideal)")
    parser.add_argument("--actuator", choices=ACTUATORS,
                        help="the car's brake: torque channels or the hydraulic modulator, whose "
                        "valves every ECU commands (default: the four-wheel car's, torque)")


def car_from_args(args: argparse.Namespace) -> CarOptions:
    """The options of :func:`add_car_arguments` that were given."""
    return tuple((name, getattr(args, name)) for name in CAR_OPTIONS
                 if getattr(args, name, None) is not None)


def with_car(scenario: FourWheelScenario, car: CarOptions) -> FourWheelScenario:
    """``scenario`` with the car's options ``car`` (itself without any)."""
    return scenario.replace(**dict(car)) if car else scenario


def scenario(road: str, speed_km_h: float, end_time_s: float,
             load_state: str = UNLADEN, car: CarOptions = ()) -> FourWheelScenario:
    """A test run: the road, the initial speed, the full pedal stepped in at
    :data:`BRAKE_AT_S`, the car in ``load_state`` with the options ``car``."""
    left, right = parse_sides(road)
    return with_car(FourWheelScenario(
        initial_speed_m_s=kmh(speed_km_h), road_left=left, road_right=right,
        pedal=PedalProfile.parse(f"0@0,0@{BRAKE_AT_S!r},4000@{BRAKE_AT_S!r}"),
        end_time_s=end_time_s + BRAKE_AT_S, load_state=load_state, **SENSORS
    ), car)


@dataclass(frozen=True)
class Verdict:
    """A test's outcome for one ECU: passed, and the figures behind it (one line)."""

    passed: bool
    figures: str


@dataclass(frozen=True)
class R13Test:
    """One test: its key, what it is, where its bar comes from, its run and its judge."""

    key: str
    title: str
    clause: str
    scenario: FourWheelScenario
    judge: Callable[[Mapping[str, Any], NDArray[np.void], FourWheelScenario], Verdict]
    notes: tuple[str, ...] = field(default=())
    #: A high → low passage: the front axle meets the jump at this speed [km/h] (§5.3.2). The
    #: jump in :attr:`scenario` is an estimate; :func:`place_jump` puts it where a run on the
    #: high surface alone with the same ECU says.
    passage_km_h: float | None = None
    #: The judge reads the ECU's status on the bus (the summary's ``ecu_first_fault``).
    watches_ecu: bool = False


def _locks(summary: Mapping[str, Any]) -> tuple[bool, str]:
    """No lock of 0.1 s or more above 15 km/h; the figures of the locks (counts only: the
    durations need the trace, :func:`lock_durations_s`)."""
    longest = float(summary.get("longest_lock_s") or 0.0)
    count = sum((summary.get("lock_episodes") or {}).values())
    brief = sum((summary.get("brief_lock_episodes") or {}).values())
    text = f"locks >15 km/h {count} ({brief} brief), longest {longest:.3f} s"
    return longest < BRIEF_LOCK_S, text


def lock_durations_s(trace: NDArray[np.void], scenario: FourWheelScenario
                     ) -> dict[str, list[float]]:
    """Per wheel, how long each lock above 15 km/h lasted [s], over the stop."""
    stop = trace[brake_start_index(trace):]
    fast = stop["vehicle_speed_m_s"] > LOCK_SPEED_M_S
    return {s: [float(x) for x in lock_lengths_s(stop[f"wheel_locked_{s}"] != 0, fast,
                                                 scenario.control_tick_s)] for s in SUFFIXES}


def lock_figures(trace: NDArray[np.void], scenario: FourWheelScenario) -> tuple[bool, str]:
    """No lock of :data:`BRIEF_LOCK_S` or longer above 15 km/h; every lock by its duration."""
    durations = lock_durations_s(trace, scenario)
    longest = max((d for ds in durations.values() for d in ds), default=0.0)
    listed = "; ".join(f"{s.upper()} " + ", ".join(f"{d:.3f}" for d in ds)
                       for s, ds in durations.items() if ds)
    text = (f"locks >15 km/h: {listed} s (longest {longest:.3f} s, bar < {BRIEF_LOCK_S:g} s)"
            if listed else "locks >15 km/h: none")
    return longest < BRIEF_LOCK_S, text


def tyre_lateral_positions_m(trace: NDArray[np.void], params: VehicleParams
                             ) -> NDArray[np.float64]:
    """Each tyre's centre to the left of the initial course [m], shape (ticks, 4) in FL, FR,
    RL, RR order: the car's offset plus the corner turned by the heading."""
    heading = trace["heading_rad"]
    sin_h, cos_h = np.sin(heading), np.cos(heading)
    half_track = 0.5 * params.track_width_m
    corners = ((params.cog_to_front_axle_m, half_track), (params.cog_to_front_axle_m, -half_track),
               (-params.cog_to_rear_axle_m, half_track), (-params.cog_to_rear_axle_m, -half_track))
    return np.stack([trace["lateral_offset_m"] + x * sin_h + y * cos_h for x, y in corners],
                    axis=1)


def lane_margin_m(trace: NDArray[np.void], params: VehicleParams,
                  lane_width_m: float = LANE_WIDTH_M) -> float:
    """Over the stop, the least room between a tyre's outer edge and the edge of a lane of
    ``lane_width_m`` centred on the initial course [m]; negative: a tyre left the lane."""
    y = tyre_lateral_positions_m(trace[brake_start_index(trace):], params)
    return float(0.5 * lane_width_m - np.max(np.abs(y) + 0.5 * TYRE_WIDTH_M))


def boundary_margin_m(trace: NDArray[np.void], params: VehicleParams) -> float:
    """Over the stop, the least room between a tyre's inner edge and the μ boundary under the
    initial course [m] (left tyres on the left of it, right tyres on the right); negative: a
    tyre crossed it."""
    y = tyre_lateral_positions_m(trace[brake_start_index(trace):], params)
    half = 0.5 * TYRE_WIDTH_M
    left = y[:, [0, 2]] - half
    right = -(y[:, [1, 3]] + half)
    return float(min(np.min(left), np.min(right)))


def judge_locks(summary: Mapping[str, Any], trace: NDArray[np.void],
                scenario: FourWheelScenario) -> Verdict:
    ok, text = lock_figures(trace, scenario)
    return Verdict(ok, text)


#: The summary key under which a run carries the k measured per Appendix 2 for its surfaces:
#: {surface: {"k_f": .., "k_r": ..}} (:mod:`abs_bench.reports.r13_adhesion`).
MEASURED_K = "adhesion_k_measured"
#: ε above this asks for the k measurement to be repeated (App. 2 §1.2.4).
EPSILON_REPEAT = 1.00


def measured_k_m(summary: Mapping[str, Any], surface: str, params: VehicleParams,
                 z: float) -> float | None:
    """k_M of ``surface`` from the measured k_f, k_r at braking rate z (App. 2 §1.2.3); None
    when the run carries no measurement of that surface."""
    measured = (summary.get(MEASURED_K) or {}).get(surface)
    if measured is None:
        return None
    return k_m(params, float(measured["k_f"]), float(measured["k_r"]), z)


def judge_adhesion(summary: Mapping[str, Any], trace: NDArray[np.void],
                   scenario: FourWheelScenario) -> Verdict:
    """ε = z_AL/k_M ≥ 0.75 with k_M from the k measured per Appendix 2 (the tyre law's μ_peak
    when the run carries none), both figures shown."""
    peak_epsilon = summary.get("adhesion_utilisation_r13")
    z_al = summary.get("z_al")
    _ok, locks = lock_figures(trace, scenario)
    surface = scenario.road_left.segments[0][1].name
    k_measured = None if z_al is None else measured_k_m(summary, surface, scenario.params,
                                                        float(z_al))
    if k_measured is None:
        passed = peak_epsilon is not None and peak_epsilon >= ADHESION_BAR
        return Verdict(passed, f"ε = {fmt(peak_epsilon, 3)} (z_AL {fmt(z_al, 3)}, k_M = μ_peak "
                               f"{fmt(summary.get('k_m'), 3)}); {locks}")
    assert z_al is not None
    epsilon = float(z_al) / k_measured
    measured = summary[MEASURED_K][surface]
    repeat = (f"; ε > {EPSILON_REPEAT:.2f}: App. 2 §1.2.4 asks for k to be measured again"
              if epsilon > EPSILON_REPEAT else "")
    return Verdict(epsilon >= ADHESION_BAR,
                   f"ε = {epsilon:.3f} (z_AL {float(z_al):.3f}, k_M {k_measured:.3f} from "
                   f"measured k_f {measured['k_f']:.3f}, k_r {measured['k_r']:.3f}); with "
                   f"μ_peak {fmt(summary.get('k_m'), 3)}: ε {fmt(peak_epsilon, 3)}{repeat}; "
                   f"{locks}")


def recovery_time_s(trace: NDArray[np.void], scenario: FourWheelScenario) -> float | None:
    """Low → high: from the front axle's crossing of the jump to a deceleration of
    0.75·k_H·g; None if it never gets there."""
    start_m = scenario.road_left.segments[1][0]
    k_high = road_peak_friction(scenario, scenario.road_left.segments[1][1].name)
    front_m = trace["distance_m"] + scenario.params.cog_to_front_axle_m
    crossing = crossing_time_s(trace["t_s"], -front_m, -start_m)
    if crossing is None:
        return None
    after = trace[trace["t_s"] >= crossing]
    level = -ADHESION_BAR * k_high * scenario.params.gravity_m_s2
    reached = np.flatnonzero(after["accel_x_m_s2"] <= level)
    return float(after["t_s"][reached[0]] - crossing) if reached.size else None


def judge_low_high(summary: Mapping[str, Any], trace: NDArray[np.void],
                   scenario: FourWheelScenario) -> Verdict:
    ok, locks = lock_figures(trace, scenario)
    recovery = recovery_time_s(trace, scenario)
    lane = lane_margin_m(trace, scenario.params)
    passed = ok and recovery is not None and recovery <= RECOVERY_BOUND_S and lane >= 0.0
    return Verdict(passed, f"deceleration at 0.75·k_H·g {fmt(recovery, 3)} s after the front "
                           f"axle's crossing (≤ {RECOVERY_BOUND_S:g} s); course: tyres "
                           f"{lane:.2f} m inside the {LANE_WIDTH_M:g} m lane (≥ 0), lateral "
                           f"offset {fmt(summary.get('max_lateral_offset_m'), 2)} m; {locks}")


def front_axle_m(trace: NDArray[np.void], params: VehicleParams) -> NDArray[np.float64]:
    """Where the front axle is along the lane [m] (the position its wheels read the road at)."""
    front: NDArray[np.float64] = trace["distance_m"] + params.cog_to_front_axle_m
    return front


def passage_speed_m_s(trace: NDArray[np.void], scenario: FourWheelScenario) -> float | None:
    """The car's speed when its front axle reaches the road's first jump [m/s]; None if it
    never does."""
    start_m = scenario.road_left.segments[1][0]
    reached = np.flatnonzero(front_axle_m(trace, scenario.params) >= start_m)
    return float(trace["vehicle_speed_m_s"][reached[0]]) if reached.size else None


def place_jump(test: R13Test, high_run: NDArray[np.void]) -> FourWheelScenario:
    """``test``'s scenario with its jump where the front axle of ``high_run`` (the same car and
    ECU on the high surface alone) had slowed to the passage speed: "the running speed and the
    instant of applying the brakes shall be so calculated" that the passage is made at that
    speed with the anti-lock cycling on the high surface (§5.3.2)."""
    assert test.passage_km_h is not None
    scenario = test.scenario
    slower = np.flatnonzero(high_run["vehicle_speed_m_s"] <= kmh(test.passage_km_h))
    if not slower.size:
        raise ValueError(f"Expected the run on {HIGH} to slow to {test.passage_km_h:g} km/h, "
                         f"but its least speed was {high_run['vehicle_speed_m_s'].min():.2f} m/s")
    at_m = round(float(front_axle_m(high_run, scenario.params)[slower[0]]), 2)
    road = f"{HIGH},{LOW}@{at_m!r}"
    left, right = parse_sides(road)
    return scenario.replace(road_left=left, road_right=right)


def high_surface_run(test: R13Test) -> FourWheelScenario:
    """The run :func:`place_jump` reads: ``test``'s scenario on the high surface alone."""
    left, right = parse_sides(HIGH)
    return test.scenario.replace(road_left=left, road_right=right)


def cycling_before_passage_s(trace: NDArray[np.void], scenario: FourWheelScenario
                             ) -> float | None:
    """How long the anti-lock had been cycling on the front axle when it met the jump [s]:
    from the first tick a front command fell below the pedal's demand to the crossing; None if
    it had not begun or the axle never met the jump."""
    start_m = scenario.road_left.segments[1][0]
    crossing = np.flatnonzero(front_axle_m(trace, scenario.params) >= start_m)
    braking = trace[brake_start_index(trace):]
    released = np.flatnonzero(
        (np.minimum(braking["torque_cmd_nm_fl"], braking["torque_cmd_nm_fr"])
         < braking["pedal_front_nm"] - 1.0) & (braking["pedal_front_nm"] > 0.0))
    if not crossing.size or not released.size:
        return None
    cycling = float(trace["t_s"][crossing[0]] - braking["t_s"][released[0]])
    return cycling if cycling > 0.0 else None


def judge_high_low(summary: Mapping[str, Any], trace: NDArray[np.void],
                   scenario: FourWheelScenario) -> Verdict:
    """No lock (§5.3.2), the passage made at its speed with the anti-lock already cycling."""
    ok, locks = lock_figures(trace, scenario)
    speed = passage_speed_m_s(trace, scenario)
    cycling = cycling_before_passage_s(trace, scenario)
    passed = ok and speed is not None and cycling is not None
    speed_text = "never" if speed is None else f"at {3.6 * speed:.1f} km/h"
    return Verdict(passed, f"front axle meets the jump ({scenario.road_left.segments[1][0]:g} m) "
                           f"{speed_text}, the anti-lock cycling on {HIGH} for "
                           f"{fmt(cycling, 3)} s before; {locks}")


def split_bar(k_low: float, k_high: float) -> float:
    """max(0.75·(4·k_L + k_H)/5, k_L): the braking rate split adhesion asks for."""
    return max(0.75 * (4.0 * k_low + k_high) / 5.0, k_low)


def judge_split(summary: Mapping[str, Any], trace: NDArray[np.void],
                scenario: FourWheelScenario) -> Verdict:
    ok, locks = lock_figures(trace, scenario)
    boundary = boundary_margin_m(trace, scenario.params)
    z = summary.get("mean_braking_rate")
    surfaces = {s.name: road_peak_friction(scenario, s.name)
                for road in (scenario.road_left, scenario.road_right) for _, s in road.segments}
    measured = {name: measured_k_m(summary, name, scenario.params, float(z or 0.0))
                for name in surfaces}
    source = "measured k_M" if all(v is not None for v in measured.values()) else "μ_peak"
    k = sorted(v if source == "measured k_M" and v is not None else surfaces[name]
               for name, v in measured.items())
    bar = split_bar(k[0], k[-1])
    steer2 = float(summary.get("steering_correction_2s_deg") or 0.0)
    steer = float(summary.get("steering_correction_deg") or 0.0)
    passed = (ok and z is not None and z >= bar and steer2 <= STEER_BOUND_2S_DEG
              and steer <= STEER_BOUND_DEG and boundary >= 0.0)
    return Verdict(passed, f"z = {fmt(z, 3)} (≥ {bar:.3f}, k_L {k[0]:.3f}, k_H {k[-1]:.3f}: "
                           f"{source}); steering {steer2:.0f}° in 2 s "
                           f"(≤ {STEER_BOUND_2S_DEG:.0f}), {steer:.0f}° in all "
                           f"(≤ {STEER_BOUND_DEG:.0f}); tyres {boundary:.2f} m clear of the μ "
                           f"boundary (≥ 0), lateral offset "
                           f"{fmt(summary.get('max_lateral_offset_m'), 2)} m; {locks}")


#: The anti-lock is failed this long after the brake's application, while it cycles [s].
ABS_FAILED_AFTER_S = 0.5


def warning_bound_s(tick_s: float) -> float:
    """When the ECU's warning must be on the bus after the failure: the frames its debounce
    needs to qualify a corrupt stream (the calibration's limit over its increment) and one
    AbsStatus4W cycle (the DBC's) [s]."""
    cal = default_calibration()
    frames = -(-cal.debounce_limit // cal.debounce_increment)
    cycle_s = (default_codec().spec("AbsStatus4W").cycle_time_ms or 10) / 1000.0
    return frames * tick_s + cycle_s


def judge_abs_failed(summary: Mapping[str, Any], trace: NDArray[np.void],
                     scenario: FourWheelScenario) -> Verdict:
    """The warning within its bound; from it to the stop, every wheel's command the driver's
    demand (no anti-lock); the car stops. The distance, the mean deceleration and the locks
    are reported."""
    tick_s = scenario.control_tick_s
    failed_at = float(trace["t_s"][brake_start_index(trace)]) + ABS_FAILED_AFTER_S
    first = summary.get("ecu_first_fault")
    bound = warning_bound_s(tick_s)
    stopped = bool(summary["final_vehicle_speed_m_s"] <= scenario.stop_speed_m_s)
    _ok, locks = lock_figures(trace, scenario)
    if first is None:
        return Verdict(False, f"no warning on the bus (AbsStatus4W never in FAULT); {locks}")
    delay = float(first["t_s"]) - failed_at
    after = (trace["t_s"] >= float(first["t_s"]) + tick_s) & (
        trace["vehicle_speed_m_s"] > scenario.stop_speed_m_s)
    gaps = [np.abs(trace[f"torque_cmd_nm_{s}"][after]
                   - trace["pedal_front_nm" if s[0] == "f" else "pedal_rear_nm"][after])
            for s in SUFFIXES]
    gap = max((float(g.max()) for g in gaps if g.size), default=0.0)
    passed = 0.0 <= delay <= bound + 1e-9 and stopped and bool(after.any()) and gap <= 1.0
    return Verdict(passed, f"warning {first['fault']} {delay * 1000:.0f} ms after the failure "
                           f"(≤ {bound * 1000:.0f} ms); then every command within "
                           f"{gap:.1f} N·m of the driver's demand (≤ 1, one DBC step); "
                           f"{'stopped' if stopped else 'not stopped'} in "
                           f"{fmt(summary.get('stopping_distance_m'), 2)} m, mean braking rate "
                           f"z = {fmt(summary.get('mean_braking_rate'), 3)}; {locks}")


#: The high → low passages (§5.3.2 under §5.3.1's speeds): the high one at 0.8·v_max capped at
#: 120 km/h (the bench's car is taken to reach v_max ≥ 150 km/h, so 120 km/h), the low one at
#: 40 km/h; the brake is applied this much faster, so the anti-lock cycles before the jump.
HIGH_PASSAGE_KM_H, HIGH_START_KM_H = 120.0, 135.0
LOW_PASSAGE_KM_H, LOW_START_KM_H = 40.0, 50.0


def estimated_jump_m(start_km_h: float, passage_km_h: float) -> float:
    """Where the front axle is at ``passage_km_h`` if the car braked at μ_peak of the high
    surface [m]: the estimate :func:`place_jump` replaces with a run's."""
    k_high = SURFACES[HIGH].peak_friction
    decel = k_high * VehicleParams().gravity_m_s2
    braking_m = (kmh(start_km_h) ** 2 - kmh(passage_km_h) ** 2) / (2.0 * decel)
    return round(kmh(start_km_h) * BRAKE_AT_S + braking_m + VehicleParams().cog_to_front_axle_m,
                 1)


def jump_at(speed_km_h: float, after_brake_m: float) -> float:
    """Where a μ-jump starts [m]: ``after_brake_m`` past where the brake is applied."""
    return round(kmh(speed_km_h) * BRAKE_AT_S + after_brake_m, 1)


def tests(load_state: str = UNLADEN, car: CarOptions = ()) -> tuple[R13Test, ...]:
    """The suite, in report order, with the car in ``load_state`` (R13-H tests every check
    laden and unladen) with the options ``car``."""

    def run(road: str, speed_km_h: float, end_time_s: float) -> FourWheelScenario:
        return scenario(road, speed_km_h, end_time_s, load_state, car)

    out: list[R13Test] = []
    for name in ("dry_asphalt", "wet_asphalt", "cobblestone", "snow"):
        out.append(R13Test(
            f"adhesion-{name}", f"Adhesion utilisation, {name.replace('_', ' ')}",
            "§5.2, App. 2: ε = z_AL/k_M ≥ 0.75, z_AL = 0.566/t_m (40 → 20 km/h) from 50 km/h",
            run(name, 50.0, 12.0), judge_adhesion))
    for name, label in ((HIGH, "high"), (LOW, "low")):
        for speed in (40.0, 120.0):
            out.append(R13Test(
                f"sudden-{label}-{speed:.0f}",
                f"Full sudden application at {speed:.0f} km/h, {label} adhesion ({name})",
                "§5.3.1: no directly controlled wheel locks (allowed below 15 km/h)",
                run(name, speed, 25.0), judge_locks))
    for key, label, start_km_h, passage_km_h in (
            ("jump-high-low-fast", "high", HIGH_START_KM_H, HIGH_PASSAGE_KM_H),
            ("jump-high-low-slow", "low", LOW_START_KM_H, LOW_PASSAGE_KM_H)):
        out.append(R13Test(
            key, f"μ-jump high → low at {label} speed (dry → snow, the front axle meeting it at "
            f"{passage_km_h:g} km/h; brake applied at {start_km_h:g} km/h)",
            f"§5.3.2: no directly controlled wheel locks; the passage at {label} speed "
            f"({'0.8·v_max ≤ 120' if label == 'high' else '40'} km/h, §5.3.1) with the "
            "anti-lock fully cycling on the high surface",
            run(f"{HIGH},{LOW}@{estimated_jump_m(start_km_h, passage_km_h)!r}", start_km_h,
                25.0), judge_high_low, passage_km_h=passage_km_h))
    out.append(R13Test(
        "jump-low-high", "μ-jump low → high (snow → dry 23 m after the brake's application, "
        "from 60 km/h)",
        f"§5.3.3: deceleration rises to the high value in a reasonable time (bench: "
        f"0.75·k_H·g within {RECOVERY_BOUND_S:g} s) and the car does not deviate from its "
        f"initial course (bench: tyres in a {LANE_WIDTH_M:g} m lane); no lock",
        run(f"{LOW},{HIGH}@{jump_at(60.0, 23.0)!r}", 60.0, 15.0), judge_low_high))
    out.append(R13Test(
        "split-50", "μ-split at 50 km/h (left dry, right snow)",
        "§5.3.4–5.3.5: no lock, no tyre crosses the μ boundary; z ≥ 0.75·(4k_L + k_H)/5 and "
        "z ≥ k_L; steering ≤ 120° in 2 s, ≤ 240° in all",
        run(f"{HIGH}/{LOW}", 50.0, 12.0), judge_split))
    failed_at = BRAKE_AT_S + ABS_FAILED_AFTER_S
    out.append(R13Test(
        "abs-failed", f"Anti-lock failed during a stop ({HIGH} from 50 km/h, every "
        f"WheelSpeeds4W corrupt from {ABS_FAILED_AFTER_S:g} s after the application)",
        "Annex 6 §4.1: \"any electrical failure or sensor anomaly that affects the system … "
        "shall be signalled to the driver by a specific optical warning signal\" (bench: "
        "AbsStatus4W in FAULT within the debounce and one status cycle); with the anti-lock "
        "failed, the service brake as without it (bench: every command the driver's demand to "
        "the stop; distance and z reported, R13-H's residual figure not judged)",
        run(HIGH, 50.0, 12.0).replace(faults=parse_fault_list(
            [f"corrupt:WheelSpeeds4W:xor=01:from={failed_at!r}"])),
        judge_abs_failed, watches_ecu=True))
    return tuple(out)


#: Stopping distances against the μ_peak bound: the paper's 30 m/s on each surface.
DISTANCE_SPEED_M_S = 30.0


def distance_scenarios(load_state: str = UNLADEN, car: CarOptions = ()
                       ) -> dict[str, FourWheelScenario]:
    """The four surfaces from 30 m/s (snow to the stop: 25 s), the car in ``load_state`` with
    the options ``car``."""
    return {name: with_car(FourWheelScenario(
        initial_speed_m_s=DISTANCE_SPEED_M_S, road_left=parse_sides(name)[0],
        road_right=parse_sides(name)[1],
        pedal=PedalProfile.parse(f"0@0,0@{BRAKE_AT_S!r},4000@{BRAKE_AT_S!r}"), end_time_s=25.0,
        load_state=load_state, **SENSORS), car) for name in SURFACES}


def brake_time_index(trace: NDArray[np.void]) -> int:
    return brake_start_index(trace)


def markdown_row(cells: Sequence[str]) -> str:
    return "| " + " | ".join(cells) + " |"
