"""r13's measures on their own: k as Appendix 2 measures it, the tyres against the lane and the
μ boundary, locks by duration, the high → low jump placed at its passage speed."""

from __future__ import annotations

import numpy as np
import pytest

from abs_bench.reports import r13
from abs_bench.reports.r13_adhesion import (
    ROLLING_DRIVEN,
    ROLLING_NON_DRIVEN,
    axle_k,
    axle_test,
    dynamic_axle_loads_n,
    k_m,
    mean_near_minimum_s,
)
from abs_plant.four_wheel_params import VehicleParams
from abs_plant.four_wheel_trace import FOUR_WHEEL_TRACE_DTYPE
from abs_plant.tyre import SURFACES

PARAMS = VehicleParams()


def test_t_m_is_the_mean_of_three_within_five_percent_of_t_min_else_t_min() -> None:
    assert mean_near_minimum_s([1.00, 1.04, 1.02, 1.20]) == (pytest.approx(1.02), 3)
    assert mean_near_minimum_s([1.00, 1.06, 1.02]) == (1.00, 1)
    with pytest.raises(ValueError, match="Expected at least one test"):
        mean_near_minimum_s([])


def test_k_of_an_axle_corrects_for_the_unbraked_axles_rolling_resistance() -> None:
    weight = PARAMS.mass_kg * PARAMS.gravity_m_s2
    front_static = 2.0 * PARAMS.static_front_wheel_load_n
    rear_static = 2.0 * PARAMS.static_rear_wheel_load_n
    z = 0.6
    front_dyn, rear_dyn = dynamic_axle_loads_n(PARAMS, z)
    assert front_dyn + rear_dyn == pytest.approx(weight)
    assert front_dyn - front_static == pytest.approx(
        PARAMS.cog_height_m / PARAMS.wheelbase_m * z * weight)
    # Front braked: the rear (not driven) rolls; rear braked: the front (driven) rolls.
    assert axle_k(PARAMS, "front", z) == round(
        (z * weight - ROLLING_NON_DRIVEN * rear_static) / front_dyn, 3)
    assert axle_k(PARAMS, "rear", 0.3) == round(
        (0.3 * weight - ROLLING_DRIVEN * front_static) / dynamic_axle_loads_n(PARAMS, 0.3)[1], 3)
    # Equal k on both axles: k_M is that k whatever z.
    assert k_m(PARAMS, 0.8, 0.8, 0.7) == pytest.approx(0.8)


def test_one_axle_test_times_40_to_20_kmh_and_refuses_a_lock_above_20() -> None:
    light = axle_test(PARAMS, "dry_asphalt", "front", 1200.0)
    assert not light.locked and light.t_s is not None
    z = 0.566 / light.t_s
    # One axle, below its limit: less than the whole car could, more than nothing.
    assert 0.2 < z < SURFACES["dry_asphalt"].peak_friction * 0.75
    heavy = axle_test(PARAMS, "dry_asphalt", "rear", PARAMS.max_brake_torque_nm)
    assert heavy.locked and heavy.t_s is None


def _trace(offset_m: float, heading_rad: float = 0.0) -> np.ndarray:
    trace = np.zeros(3, dtype=FOUR_WHEEL_TRACE_DTYPE)
    trace["t_s"] = [0.0, 0.001, 0.002]
    trace["pedal_front_nm"] = 3000.0
    trace["lateral_offset_m"] = offset_m
    trace["heading_rad"] = heading_rad
    return trace


def test_the_tyres_against_the_boundary_and_the_lane() -> None:
    half = 0.5 * PARAMS.track_width_m - 0.5 * r13.TYRE_WIDTH_M
    assert r13.boundary_margin_m(_trace(0.0), PARAMS) == pytest.approx(half)
    # Drifting left by more than the inner edge's room: the right tyres cross the boundary.
    assert r13.boundary_margin_m(_trace(half + 0.05), PARAMS) == pytest.approx(-0.05)
    # A heading turns the front axle further than the offset alone.
    assert r13.boundary_margin_m(_trace(0.0, 0.05), PARAMS) < half - 0.05
    room = 0.5 * r13.LANE_WIDTH_M - 0.5 * PARAMS.track_width_m - 0.5 * r13.TYRE_WIDTH_M
    assert r13.lane_margin_m(_trace(0.0), PARAMS) == pytest.approx(room)
    assert r13.lane_margin_m(_trace(-(room + 0.1)), PARAMS) == pytest.approx(-0.1)


def test_locks_are_reported_by_duration_and_judged_against_the_brief_bar() -> None:
    scenario = r13.tests()[0].scenario
    trace = np.zeros(400, dtype=FOUR_WHEEL_TRACE_DTYPE)
    trace["t_s"] = np.arange(400) * scenario.control_tick_s
    trace["pedal_front_nm"] = 3000.0
    trace["vehicle_speed_m_s"] = 20.0
    trace["wheel_locked_fl"][10:60] = 1   # 50 ms
    trace["wheel_locked_rr"][100:250] = 1  # 150 ms
    durations = r13.lock_durations_s(trace, scenario)
    assert durations["fl"] == [pytest.approx(0.05)] and durations["rr"] == [pytest.approx(0.15)]
    ok, text = r13.lock_figures(trace, scenario)
    assert not ok and "RR 0.150" in text and "FL 0.050" in text
    trace["wheel_locked_rr"] = 0
    assert r13.lock_figures(trace, scenario)[0]


def test_the_jump_is_placed_where_the_high_run_slows_to_the_passage_speed() -> None:
    test = next(t for t in r13.tests() if t.key == "jump-high-low-fast")
    assert test.passage_km_h == r13.HIGH_PASSAGE_KM_H
    run = np.zeros(5, dtype=FOUR_WHEEL_TRACE_DTYPE)
    run["vehicle_speed_m_s"] = [37.5, 35.0, 33.4, 33.0, 30.0]
    run["distance_m"] = [0.0, 30.0, 40.0, 41.0, 50.0]
    placed = r13.place_jump(test, run)
    # The first tick at or below 120 km/h (33.33 m/s) is the fourth.
    assert placed.road_left.segments[1][0] == pytest.approx(41.0 + PARAMS.cog_to_front_axle_m)
    assert placed.road_left == placed.road_right
    assert r13.passage_speed_m_s(run, placed) == pytest.approx(33.0)
    with pytest.raises(ValueError, match="Expected the run on dry_asphalt to slow to 120"):
        r13.place_jump(test, run[:2])
