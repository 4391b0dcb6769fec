"""A robustness campaign on the four-wheel car: what a road does to the firmware (issue 21).

Every case is issue 21's stop with one thing a road, a sensor or a driver changes: the car from
120 km/h on snow (or another road) with ``abs-bench r13``'s sensor noise, the full pedal from
t = 0 (no free rolling in which the ECU could learn an offset), for 24 s
(:data:`abs_bench.reports.accel_offsets.CASE`). The changes: unlearned accelerometer offsets
of either sign, road grades (constant, and changing mid-stop), a drifting accelerometer bias,
the driver pumping the pedal, μ-jumps at several speeds, a μ-split, one wheel-speed sensor
reading 0 during ABS (for good, and for 50 ms), the loss of the wheel-speed frame for a
while during ABS, a faulty tone wheel (a missing tooth, an air gap too wide:
:mod:`abs_plant.tone_wheel_fault`), and braking in a turn (:mod:`abs_plant.lane`).

Each case is judged with r13's measures (:mod:`abs_bench.reports.r13`,
:mod:`abs_bench.reports.four_wheel`):

* **stopped**: the car reached the stop speed before the end time;
* **locks**: r13's lock verdict (no wheel held at ω = 0 for 0.1 s or more above 15 km/h),
  episodes counted by duration;
* **distance**: the stopping distance against the point-mass bound on that road
  (:func:`abs_bench.campaigns.bounds.road_bound_m`: μ_peak, with each axle on its own surface
  across a μ-jump (:func:`axle_friction`), and the grade), at most
  :data:`~abs_bench.reports.accel_offsets.BOUND_SHARE_MAX` times it. On a μ-jump the distance
  from the front axle's crossing on is judged against the bound from the speed the car had
  there (:func:`after_jump`; the whole stop's ratio is reported beside it); not judged where
  the driver himself brakes less than he could (pedal pumping) or on a μ-split, where r13's
  braking-rate bar judges instead;
* **steering**: r13's steering-correction bounds (120° within 2 s, 240° in all); the largest
  yaw rate and lateral offset are reported.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_bench.campaigns.bounds import road_bound_m
from abs_bench.reports import r13
from abs_bench.reports.accel_offsets import BOUND_SHARE_MAX, CASE, CONTROLLER, fmt_ratio
from abs_bench.reports.four_wheel import (
    complete_four_wheel_summary,
    point_mass_params,
    road_peak_friction,
)
from abs_bench.reports.results import fmt, markdown_table
from abs_bench.runs.buses import BusSpec
from abs_bench.runs.controllers import PIL_CORE, ecu_spec, make_ecu_app
from abs_bench.runs.ecu_under_test import ECU_CMD, command_ecu_spec
from abs_bench.runs.inprocess import run_inprocess
from abs_bench.runs.live_pil import run_live_over_bus
from abs_bench.runs.orchestrate import RunOutcome, run_over_bus
from abs_plant.four_wheel_params import VehicleParams
from abs_plant.four_wheel_scenario import FourWheelScenario
from abs_plant.four_wheel_summary import brake_start_index
from abs_plant.road import SurfaceProfile
from abs_plant.tyre import Surface

#: The end time of a stop downhill on snow [s] (the issue's 24 s is too short for it).
LONG_STOP_S = 45.0
#: Where a case's distance is judged against the bound, from a μ-jump on, by r13's split bar,
#: or not at all.
BOUND, AFTER_JUMP, SPLIT, NOT_JUDGED = "bound", "from the jump", "split bar", "reported"


@dataclass(frozen=True)
class RobustnessCase:
    """One case: its key, what it changes, the scenario and how its distance is judged."""

    key: str
    group: str
    title: str
    scenario: FourWheelScenario
    distance: str = BOUND


def case_scenario(**changes: Any) -> FourWheelScenario:
    """Issue 21's stop (:data:`~abs_bench.reports.accel_offsets.CASE` on snow) with ``changes``
    (plain scenario fields, as a scenario file has them)."""
    mapping = FourWheelScenario().to_mapping()
    mapping.update(CASE, surface="snow")
    mapping.update(changes)
    return FourWheelScenario.from_mapping(mapping)


#: Short names of the surfaces in the keys of the μ-jumps on the medium roads.
_SHORT = {"dry_asphalt": "dry", "wet_asphalt": "wet", "snow": "snow", "cobblestone": "cobble"}


def _kmh(speed_km_h: float) -> float:
    return round(speed_km_h / 3.6, 3)


def cases(car: r13.CarOptions = ()) -> tuple[RobustnessCase, ...]:
    """The campaign, in report order, on the car with the options ``car`` (r13's
    :data:`~abs_bench.reports.r13.CAR_OPTIONS`; none: the four-wheel car's defaults)."""
    out: list[RobustnessCase] = []
    for b in (-0.3, -0.1, -0.05, 0.05, 0.1, 0.3):
        out.append(RobustnessCase(f"offset{b:+g}-snow", "accelerometer offset",
                                  f"unlearned offset {b:+g} m/s², snow, 120 km/h",
                                  case_scenario(accel_bias_m_s2=b)))
    for b in (-0.3, 0.3):
        out.append(RobustnessCase(f"offset{b:+g}-dry", "accelerometer offset",
                                  f"unlearned offset {b:+g} m/s², dry asphalt, 120 km/h",
                                  case_scenario(accel_bias_m_s2=b, surface="dry_asphalt")))
    # Downhill on snow the point mass itself needs about 30 s: those stops get longer.
    for pct in (-8.0, -4.0, 0.5, 4.0, 8.0):
        out.append(RobustnessCase(f"grade{pct:+g}-snow", "grade",
                                  f"grade {pct:+g} % throughout, snow, 120 km/h",
                                  case_scenario(grade_pct=pct, end_time_s=LONG_STOP_S)))
    for pct in (-8.0, 8.0):
        out.append(RobustnessCase(f"grade{pct:+g}-dry", "grade",
                                  f"grade {pct:+g} % throughout, dry asphalt, 120 km/h",
                                  case_scenario(grade_pct=pct, surface="dry_asphalt")))
    out.append(RobustnessCase("grade-change-snow", "grade",
                              "flat, then −8 % from 100 m (a step mid-stop), snow, 120 km/h",
                              case_scenario(grade_pct="0,-8@100", end_time_s=LONG_STOP_S)))
    out.append(RobustnessCase("grade-crest-snow", "grade",
                              "+6 %, ramping to −6 % over 40 m from 80 m (a crest), snow",
                              case_scenario(grade_pct="6,-6@80:40", end_time_s=LONG_STOP_S)))
    out.append(RobustnessCase("grade-change-dry", "grade",
                              "flat, then −8 % from 30 m (a step mid-stop), dry asphalt",
                              case_scenario(grade_pct="0,-8@30", surface="dry_asphalt")))
    for rate in (0.01, 0.03, -0.03):
        out.append(RobustnessCase(f"drift{rate:+g}-snow", "bias drift",
                                  f"accelerometer bias drifting {rate:+g} m/s³ from 0, snow",
                                  case_scenario(accel_bias_drift_m_s3=rate)))
    out.append(RobustnessCase(
        "pump-snow", "driver", "the driver pumps the pedal (1 s on, 0.3 s off), snow",
        case_scenario(pedal=_pumping(24.0, 1.0, 0.3)), NOT_JUDGED))
    out.append(RobustnessCase(
        "pump-dry", "driver", "the driver pumps the pedal (1 s on, 0.3 s off), dry asphalt",
        case_scenario(pedal=_pumping(8.0, 1.0, 0.3), surface="dry_asphalt", end_time_s=10.0),
        NOT_JUDGED))
    for speed, at in ((50.0, 4.0), (100.0, 30.0), (130.0, 40.0)):
        out.append(RobustnessCase(
            f"jump-high-low-{speed:.0f}", "μ-jump",
            f"dry asphalt → snow {at:g} m into the stop, from {speed:.0f} km/h",
            case_scenario(initial_speed_m_s=_kmh(speed), surface=f"dry_asphalt,snow@{at!r}"),
            AFTER_JUMP))
    for speed, at in ((60.0, 20.0), (120.0, 60.0)):
        out.append(RobustnessCase(
            f"jump-low-high-{speed:.0f}", "μ-jump",
            f"snow → dry asphalt {at:g} m into the stop, from {speed:.0f} km/h",
            case_scenario(initial_speed_m_s=_kmh(speed), surface=f"snow,dry_asphalt@{at!r}"),
            AFTER_JUMP))
    # Jumps on the medium roads: the surface estimate must neither keep a high road's hold on
    # a lower one nor stay low on a higher one, and a false jump must not rebuild toward dry
    # asphalt's hold.
    for (first, then), (speed, at) in (
            (("dry_asphalt", "wet_asphalt"), (100.0, 30.0)),
            (("wet_asphalt", "dry_asphalt"), (80.0, 20.0)),
            (("wet_asphalt", "snow"), (100.0, 30.0)),
            (("snow", "wet_asphalt"), (80.0, 20.0)),
            (("cobblestone", "snow"), (100.0, 30.0)),
            (("snow", "cobblestone"), (80.0, 20.0)),
            (("wet_asphalt", "cobblestone"), (100.0, 30.0))):
        out.append(RobustnessCase(
            f"jump-{_SHORT[first]}-{_SHORT[then]}-{speed:.0f}", "μ-jump",
            f"{first.replace('_', ' ')} → {then.replace('_', ' ')} {at:g} m into the stop, "
            f"from {speed:.0f} km/h",
            case_scenario(initial_speed_m_s=_kmh(speed), surface=f"{first},{then}@{at!r}"),
            AFTER_JUMP))
    out.append(RobustnessCase(
        "split-100", "μ-split", "left dry asphalt, right snow, from 100 km/h",
        case_scenario(initial_speed_m_s=_kmh(100.0), surface="dry_asphalt/snow",
                      end_time_s=15.0), SPLIT))
    out.append(RobustnessCase(
        "wheel-dropout-fl-snow", "sensor",
        "the front-left wheel-speed sensor reads 0 from 2 s on (in ABS), snow",
        case_scenario(wheel_dropout="FL@2")))
    out.append(RobustnessCase(
        "wheel-glitch-fl-snow", "sensor",
        "the front-left wheel-speed sensor reads 0 for 50 ms at 2 s (in ABS), snow",
        case_scenario(wheel_dropout="FL@2:0.05")))
    out.append(RobustnessCase(
        "wheel-speeds-lost-snow", "sensor", "WheelSpeeds4W lost for 50 ms at 2 s (in ABS), snow",
        case_scenario(faults=["drop:WheelSpeeds4W:from=2:for=50ms"])))
    # A tone wheel that misses a tooth reads half the speed once a revolution; an air gap of
    # 2 mm loses the signal below 56 rad/s (60 km/h): the sensor reads 0 for the rest of the stop.
    out.append(RobustnessCase(
        "tone-wheel-missing-tooth-fl-snow", "sensor",
        "the front-left tone wheel misses a tooth from 2 s on (in ABS), snow",
        case_scenario(tone_wheel_fault="FL@2:missing-tooth")))
    out.append(RobustnessCase(
        "tone-wheel-missing-tooth-fl-dry", "sensor",
        "the front-left tone wheel misses a tooth from 0.5 s on (in ABS), dry asphalt",
        case_scenario(tone_wheel_fault="FL@0.5:missing-tooth", surface="dry_asphalt")))
    out.append(RobustnessCase(
        "tone-wheel-air-gap-fl-snow", "sensor",
        "the front-left sensor's air gap is 2 mm from 2 s on (no signal below 60 km/h), snow",
        case_scenario(tone_wheel_fault="FL@2:air-gap=2.0")))
    # Braking in a turn: the car corners steadily for 1 s (the driver on the curve), then the
    # full pedal. 100 km/h on R 500 m is 1.5 m/s² across (a seventh of dry asphalt's grip);
    # 80 km/h on R 1000 m on snow 0.5 m/s² (a quarter of the snow's).
    for key, surface, speed, radius in (("turn-dry-100-r500", "dry_asphalt", 100.0, 500.0),
                                        ("turn-snow-80-r1000", "snow", 80.0, 1000.0)):
        out.append(RobustnessCase(
            key, "turn",
            f"braking in a left turn of R {radius:g} m from {speed:.0f} km/h, "
            f"{surface.replace('_', ' ')}",
            case_scenario(initial_speed_m_s=_kmh(speed), surface=surface,
                          lane_radius_m=radius, pedal="0@0,0@1,4000@1")))
    return tuple(dataclasses.replace(c, scenario=r13.with_car(c.scenario, car)) for c in out)


def _pumping(until_s: float, on_s: float, off_s: float) -> str:
    """A pedal profile of full steps, ``on_s`` applied and ``off_s`` released, until ``until_s``."""
    items = ["4000@0"]
    t = on_s
    while t < until_s:
        items += [f"4000@{t:g}", f"0@{t:g}", f"0@{t + off_s:g}", f"4000@{t + off_s:g}"]
        t += on_s + off_s
    return ",".join(items)


# -- the bound on that road ---------------------------------------------------------------------


def axle_friction(front: float, rear: float, params: VehicleParams) -> float:
    """The most deceleration over g the car can have with peak friction ``front`` under the
    front wheels and ``rear`` under the rear ones.

    Each tyre gives at most μ·F_z, and braking moves load to the front
    (:mod:`abs_plant.four_wheel_dynamics`): with the static front share ψ_f = b/L and
    χ = h/L, z·m·g = μ_f·(ψ_f + χ·z)·m·g + μ_r·(1 − ψ_f − χ·z)·m·g, so
    z = (μ_f·ψ_f + μ_r·(1 − ψ_f)) / (1 − χ·(μ_f − μ_r)); z = μ when both are μ.
    """
    if front == rear:
        return front
    share = params.cog_to_rear_axle_m / params.wheelbase_m
    chi = params.cog_height_m / params.wheelbase_m
    return (front * share + rear * (1.0 - share)) / (1.0 - chi * (front - rear))


def surface_peak(scenario: FourWheelScenario, surface: Surface) -> float:
    """μ_peak of ``surface`` under the scenario's tyre: the paper's curve's, or Burckhardt's
    (:func:`abs_bench.reports.four_wheel.road_peak_friction`: cobblestone's peak is 1.00
    there, 0.906 on the paper's curve)."""
    if scenario.tyre == "paper":
        return surface.peak_friction
    return road_peak_friction(scenario, surface.name)


def friction_pieces(road: SurfaceProfile, from_m: float, params: VehicleParams,
                    peak: Callable[[Surface], float] = lambda surface: surface.peak_friction
                    ) -> list[tuple[float, float]]:
    """(start, z_max) pieces from ``from_m`` on (distances from it): at each centre-of-gravity
    distance the car's best deceleration over g with each axle on its own surface
    (:func:`axle_friction`, each surface's ``peak``: the paper's curve's by default), so no
    controller brakes the car harder there."""
    front_m, rear_m = params.cog_to_front_axle_m, params.cog_to_rear_axle_m
    starts = [start for start, _ in road.segments]
    edges = sorted({0.0, *(s - front_m - from_m for s in starts),
                    *(s + rear_m - from_m for s in starts)})
    edges = [e for e in edges if e >= 0.0]
    pieces: list[tuple[float, float]] = []
    for index, edge in enumerate(edges):
        end = edges[index + 1] if index + 1 < len(edges) else edge + 1.0
        middle = from_m + 0.5 * (edge + end)
        best = axle_friction(peak(road.surface_at(middle + front_m)),
                             peak(road.surface_at(middle - rear_m)), params)
        if not pieces or pieces[-1][1] != best:
            pieces.append((edge, best))
    return pieces


def case_bound_m(trace: NDArray[np.void], scenario: FourWheelScenario) -> float | None:
    """The point-mass bound of the run's road (module docstring); None on a μ-split."""
    if scenario.road_left != scenario.road_right:
        return None
    start = brake_start_index(trace)
    from_m = float(trace["distance_m"][start])
    p = scenario.params
    pieces = friction_pieces(scenario.road_left, from_m, p,
                             lambda surface: surface_peak(scenario, surface))
    return road_bound_m(pieces, scenario.grade, from_m, point_mass_params(scenario),
                        float(trace["vehicle_speed_m_s"][start]), scenario.stop_speed_m_s)


def after_jump(trace: NDArray[np.void], scenario: FourWheelScenario
               ) -> tuple[float, float, float] | None:
    """From the front axle's crossing of a μ-jump on: (speed there [m/s], the bound of the rest
    of the road from that speed [m], the rest's distance over it); None without a crossing or
    a bound.

    On a high-to-low road the whole stop's ratio mostly says how fast the car arrived at the
    jump (what is left of v² is spent at the low friction): this one says how the firmware
    handled the jump itself.
    """
    start_m = scenario.road_left.segments[1][0]
    front_m = trace["distance_m"] + scenario.params.cog_to_front_axle_m
    crossed = np.flatnonzero(front_m >= start_m)
    if crossed.size == 0:
        return None
    k = int(crossed[0])
    from_m = float(trace["distance_m"][k])
    speed = float(trace["vehicle_speed_m_s"][k])
    if speed <= scenario.stop_speed_m_s:
        return None
    p = scenario.params
    pieces = friction_pieces(scenario.road_left, from_m, p,
                             lambda surface: surface_peak(scenario, surface))
    bound = road_bound_m(pieces, scenario.grade, from_m, point_mass_params(scenario), speed,
                         scenario.stop_speed_m_s)
    if not bound:
        return None
    return speed, bound, (float(trace["distance_m"][-1]) - from_m) / bound


# -- a case run and judged ----------------------------------------------------------------------


def judge(case: RobustnessCase, summary: Mapping[str, Any], trace: NDArray[np.void]
          ) -> dict[str, Any]:
    """The case's row: figures, pass/fail and, for a failure, what failed."""
    scenario = case.scenario
    stopped = bool(summary["final_vehicle_speed_m_s"] <= scenario.stop_speed_m_s)
    locks = r13.judge_locks(summary, trace, scenario)
    bound = case_bound_m(trace, scenario)
    distance = float(summary["stopping_distance_m"])
    ratio = distance / bound if bound and stopped else None
    steer2 = float(summary.get("steering_correction_2s_deg") or 0.0)
    steer = float(summary.get("steering_correction_deg") or 0.0)
    failed: list[str] = []
    if not stopped:
        failed.append(f"still at {summary['final_vehicle_speed_m_s']:.2f} m/s after "
                      f"{summary['end_time_s']:g} s")
    if not locks.passed:
        failed.append("a wheel locked")
    after = after_jump(trace, scenario) if case.distance == AFTER_JUMP else None
    if case.distance == BOUND and stopped and (ratio is None or ratio > BOUND_SHARE_MAX):
        failed.append(f"distance {fmt_ratio(ratio)} × bound (> {BOUND_SHARE_MAX:g})")
    if case.distance == AFTER_JUMP and stopped and (after is None
                                                    or after[2] > BOUND_SHARE_MAX):
        failed.append(f"distance from the jump {fmt_ratio(after and after[2])} × its bound "
                      f"(> {BOUND_SHARE_MAX:g})")
    low_to_high = scenario.road_left == scenario.road_right and _rises(scenario.road_left)
    recovery = r13.recovery_time_s(trace, scenario) if low_to_high else None
    split = None
    if case.distance == SPLIT:
        split = r13.judge_split(summary, trace, scenario)
        if not split.passed:
            failed.append("r13's split verdict")
    if steer2 > r13.STEER_BOUND_2S_DEG or steer > r13.STEER_BOUND_DEG:
        failed.append(f"steering {steer2:.0f}° in 2 s, {steer:.0f}° in all")
    return {
        "key": case.key, "group": case.group, "title": case.title,
        "distance_judged": case.distance,
        "stopped": stopped, "distance_m": distance, "bound_m": bound, "over_bound": ratio,
        "stop_time_s": summary.get("stop_time_s"),
        "final_speed_m_s": float(summary["final_vehicle_speed_m_s"]),
        "mean_braking_rate": summary.get("mean_braking_rate"),
        "locks": locks.figures, "longest_lock_s": summary.get("longest_lock_s"),
        "steering_correction_2s_deg": steer2, "steering_correction_deg": steer,
        "max_yaw_rate_rad_s": summary.get("max_yaw_rate_rad_s"),
        "max_lateral_offset_m": summary.get("max_lateral_offset_m"),
        "ref_error_max_m_s": summary.get("ref_speed_error_max_m_s"),
        "ref_error_mean_m_s": summary.get("ref_speed_error_mean_m_s"),
        "split": split.figures if split is not None else None,
        "ecu_first_fault": summary.get("ecu_first_fault"),
        "ecu_final_state": summary.get("ecu_final_state"),
        "low_to_high": low_to_high, "recovery_s": recovery,
        "jump_speed_m_s": after[0] if after else None,
        "after_jump_bound_m": after[1] if after else None,
        "after_jump_over_bound": after[2] if after else None,
        "passed": not failed, "failed": failed,
    }


def distance_judgement(scenario: FourWheelScenario) -> str:
    """How a stop's distance is judged, from its scenario alone (module docstring): by r13's
    split bar on a μ-split, from the jump on across a μ-jump, not at all where the driver
    releases the pedal, else against the bound (every case of :func:`cases` says the same:
    tests/tools/campaigns/test_sweep_robustness.py)."""
    if scenario.road_left != scenario.road_right:
        return SPLIT
    if len(scenario.road_left.segments) > 1:
        return AFTER_JUMP
    torques = [torque for _t, torque in scenario.pedal.breakpoints]
    if any(later < max(torques[:i]) for i, later in enumerate(torques) if i):
        return NOT_JUDGED
    return BOUND


#: The verdict's columns in a campaign's row (``robustness_<name>``): plain values only.
VERDICT_KEYS = ("passed", "failed", "distance_judged", "stopped", "distance_m", "bound_m",
                "over_bound", "jump_speed_m_s", "after_jump_over_bound", "locks",
                "longest_lock_s", "steering_correction_2s_deg", "steering_correction_deg",
                "recovery_s")


def verdict(plant_summary: Mapping[str, Any], trace: NDArray[np.void],
            scenario: FourWheelScenario) -> dict[str, Any]:
    """A four-wheel stop judged as :func:`run_case` judges a case (:func:`judge`, the distance
    judged as :func:`distance_judgement` says): :data:`VERDICT_KEYS`, for a campaign's row."""
    summary = complete_four_wheel_summary(plant_summary, trace, scenario)
    case = RobustnessCase("", "", "", scenario, distance_judgement(scenario))
    row = judge(case, summary, trace)
    return {key: row[key] for key in VERDICT_KEYS}


def run_case(case: RobustnessCase, core: str) -> dict[str, Any]:
    """One case in-process on ``core``: its judged row."""
    scenario = case.scenario
    ecu = make_ecu_app(CONTROLLER, scenario.control_tick_s, core, vehicle="four-wheel",
                       actuator=scenario.actuator)
    result = run_inprocess(scenario, ecu)
    summary = complete_four_wheel_summary(result.summary, result.trace, scenario)
    row = judge(case, summary, result.trace)
    row["core"] = core
    return row


def run_case_over_bus(case: RobustnessCase, ecu_cmd: str, bus: BusSpec, out_dir: Path
                      ) -> dict[str, Any]:
    """One case with the ECU program ``ecu_cmd`` (``abs-bench robustness --ecu-cmd``) in
    lockstep with ``abs-plant`` over ``bus``: its judged row, its run (trace, summary, bus.log)
    in ``out_dir``/<case>. The ECU's status frames on the bus name its faults."""
    scenario = case.scenario
    out = out_dir / case.key
    out.mkdir(parents=True, exist_ok=True)
    result = run_over_bus(scenario, command_ecu_spec(ecu_cmd), bus, out, out / "bus.log",
                          mode="lockstep")
    return _judged_bus_run(case, result, ECU_CMD)


def run_case_live(case: RobustnessCase, bus: BusSpec, out_dir: Path) -> dict[str, Any]:
    """One case with the four-wheel firmware as the Cortex-M4 image live under QEMU
    (``abs-bench robustness --core pil``: ``abs-pil-ecu``, as ``abs-bench run --core pil``
    starts it) in lockstep with ``abs-plant`` over ``bus``: its judged row, with the most
    instructions the target spent on one tick; its run (trace, summary, bus.log and the
    target's ``pil.json``) in ``out_dir``/<case>. The firmware is the C core's, so the row is
    the ``--core c`` row but for ``core``, the instruction count and the ECU's final state (which
    only a run over the bus reads, from the status frames)."""
    scenario = case.scenario
    out = out_dir / case.key
    out.mkdir(parents=True, exist_ok=True)
    spec = ecu_spec(CONTROLLER, PIL_CORE, vehicle="four-wheel", actuator=scenario.actuator)
    assert spec is not None, "the live image runs a controller"
    result, measured = run_live_over_bus(scenario, spec, bus, out, out / "bus.log",
                                         mode="lockstep")
    row = _judged_bus_run(case, result, PIL_CORE)
    row["pil_instructions_per_tick_max"] = measured["instructions_per_tick"]["max"]
    return row


def _judged_bus_run(case: RobustnessCase, result: RunOutcome, core: str) -> dict[str, Any]:
    """A case's row from its run over the bus: the four-wheel summary completed, the ECU's
    faults as its status frames named them, judged, and labelled with ``core``."""
    summary = complete_four_wheel_summary(result.summary, result.trace, case.scenario)
    summary.update(result.ecu_status)
    row = judge(case, summary, result.trace)
    row["core"] = core
    return row


#: What the campaign does not cover, and why (the report names them).
NOT_COVERED = (
    ("a tone-wheel fault on every wheel at once, or the tone wheels of the healthy wheels",
     "only the faulted wheel reads its tone wheel's period measurement "
     "(abs_plant.tone_wheel_fault); the other wheels read the true ω plus noise"),
)


def table(rows: Sequence[Mapping[str, Any]]) -> str:
    """The rows as one Markdown table."""
    headers = ["case", "what", "core", "stopped", "distance m", "bound m", "/bound",
               "locks", "steer 2 s / all °", "yaw max rad/s", "ref err max m/s", "pass",
               "why not"]
    cells = []
    for r in rows:
        if "error" in r:
            cells.append([r["key"], r["title"], r["core"], "", "", "", "", "", "", "", "",
                          "**no**", f"run refused: {r['error']}"])
            continue
        ratio = fmt_ratio(r["over_bound"])
        if r["distance_judged"] == AFTER_JUMP:
            ratio += (f"; from the jump at {fmt(r['jump_speed_m_s'], 1)} m/s: "
                      f"{fmt_ratio(r['after_jump_over_bound'])} (judged)")
        elif r["distance_judged"] != BOUND:
            ratio += f" ({r['distance_judged']})"
        cells.append([r["key"], r["title"], r["core"], "yes" if r["stopped"] else "**no**",
                      fmt(r["distance_m"], 2), fmt(r["bound_m"], 2), ratio, r["locks"],
                      f"{r['steering_correction_2s_deg']:.0f} / "
                      f"{r['steering_correction_deg']:.0f}",
                      fmt(r["max_yaw_rate_rad_s"], 3), fmt(r["ref_error_max_m_s"], 3),
                      "yes" if r["passed"] else "**no**",
                      "; ".join(r["failed"]) + _detail(r)])
    return markdown_table(headers, cells)


def _detail(row: Mapping[str, Any]) -> str:
    """What explains a row: r13's split figures, the low-to-high recovery, the ECU's fault."""
    parts = []
    fault = row.get("ecu_first_fault")
    if fault and not row["passed"]:
        parts.append(f"the ECU's fault {fault['fault']} at {fault['t_s']:g} s, final state "
                     f"{row.get('ecu_final_state')}: the driver's torque passes through")
    if row.get("split"):
        parts.append(row["split"])
    if row.get("low_to_high"):
        parts.append(f"deceleration at 0.75·k_H·g {fmt(row.get('recovery_s'), 3)} s after the "
                     f"front axle's crossing (r13: ≤ {r13.RECOVERY_BOUND_S:g} s)")
    return f" ({'; '.join(parts)})" if parts else ""


def _rises(road: SurfaceProfile) -> bool:
    """A two-surface road whose second surface grips more (a low-to-high jump)."""
    return len(road.segments) == 2 and \
        road.segments[1][1].peak_friction > road.segments[0][1].peak_friction


def build_report(rows: Sequence[Mapping[str, Any]], car: r13.CarOptions = ()) -> str:
    """``robustness.md``: the method, the car's options (where any was given), the table, what
    is not covered."""
    doc = (__doc__ or "").split("\n\n", 1)[1]
    passed = sum(1 for r in rows if r["passed"])
    lines = ["# Robustness campaign on the four-wheel car (`abs-bench robustness`)\n",
             doc + "\n"]
    if car:
        lines.append("The car: " + ", ".join(f"`--{name} {value}`" for name, value in car)
                     + " (the bounds take the tyre's own μ_peak).\n")
    lines += ["## Results\n", table(rows) + "\n",
             f"**{passed} of {len(rows)}** cases pass.\n", "## Not covered\n"]
    lines += [f"- **{what}**: {why}." for what, why in NOT_COVERED]
    lines.append("")
    return "\n".join(lines)

