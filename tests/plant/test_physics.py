"""Physical facts the quarter-car must reproduce, checked against independent references."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from scipy.integrate import solve_ivp

from abs_plant import (
    SURFACES,
    EndReason,
    PlantParams,
    PlantState,
    QuarterCarPlant,
    Scenario,
    SurfaceProfile,
    run_open_loop,
)

P = PlantParams()
G_EFF = P.normal_force_n / P.mass_kg
DRAG_PER_MASS = P.drag_factor_kg_m / P.mass_kg
ALL_SURFACES = list(SURFACES)


def _on(surface: str, **changes: object) -> Scenario:
    return Scenario(road=SurfaceProfile.uniform(surface)).replace(**changes)


# ----- Table IV: the unassisted case ------------------------------------------------------


@pytest.mark.parametrize("surface", ALL_SURFACES)
def test_table_iv_unassisted_constant_0p1_nm(surface: str) -> None:
    """A 0.1 N·m command barely brakes: drag and wheel friction alone slow the car."""
    trace, summary = run_open_loop(_on(surface), 0.1)
    assert summary["end_reason"] == EndReason.END_TIME.value
    assert summary["end_time_s"] == pytest.approx(5.0)
    assert summary["stopping_distance_m"] == pytest.approx(135.2, abs=0.3)
    assert summary["final_vehicle_speed_m_s"] == pytest.approx(24.44, abs=0.1)
    # Wheel speed equals vehicle speed to the paper's 4 digits (slip ~1e-4).
    assert summary["final_wheel_speed_m_s"] == pytest.approx(24.44, abs=0.1)
    assert 0.0 < summary["final_slip"] < 2e-4
    assert not trace["wheel_locked"].any()


def test_table_iv_is_drag_on_the_quarter_car_mass() -> None:
    """Pure drag on m = 450 kg from 30 m/s: x(5 s) = ln(1 + k·v0·t)/k, k = ½ρAC_d/m.

    The plant lands just below it (wheel friction adds a little braking); drag on the full
    car's 1800 kg would give 145.9 m, far from the paper's 135.2 m.
    """
    k = DRAG_PER_MASS
    drag_only_m = math.log(1 + k * 30.0 * 5.0) / k
    _, summary = run_open_loop(_on("dry_asphalt"), 0.1)
    assert 0.0 < drag_only_m - summary["stopping_distance_m"] < 0.2


# ----- full brake: lock, then sliding -----------------------------------------------------


@pytest.mark.parametrize("surface", ALL_SURFACES)
def test_full_torque_locks_then_decelerates_at_sliding_friction(surface: str) -> None:
    trace, summary = run_open_loop(_on(surface, end_time_s=30.0), 4000.0)
    lock_s = summary["first_lock_time_s"]
    # Angular-impulse bound: the brake must at least cancel J·ω0, and it cannot apply more
    # than 4000 N·m after the 14.3 ms dead time, so locking needs > 14.3 ms + J·ω0/4000.
    assert 0.0143 + P.wheel_inertia_kg_m2 * (30.0 / P.wheel_radius_m) / 4000.0 < lock_s < 0.1
    locked = trace["t_s"] >= lock_s
    # No chatter: once locked under full torque, ω is exactly 0 and the wheel never unlocks.
    assert np.all(trace["wheel_speed_rad_s"][locked] == 0.0)
    assert np.all(trace["wheel_locked"][locked] == 1)
    assert np.count_nonzero(np.diff(trace["wheel_locked"])) == 1
    # Sliding: dv/dt = −(μ(1)·g + ½ρAC_d·v²/m), from central differences of the trace.
    v, t = trace["vehicle_speed_m_s"], trace["t_s"]
    inner = np.flatnonzero(locked)[2:-2]
    measured = (v[inner + 1] - v[inner - 1]) / (t[inner + 1] - t[inner - 1])
    expected = -(SURFACES[surface].locked_friction * G_EFF + DRAG_PER_MASS * v[inner] ** 2)
    np.testing.assert_allclose(measured, expected, rtol=0, atol=1e-6)
    assert summary["end_reason"] == EndReason.STOPPED.value


def test_lock_time_on_dry_asphalt_is_as_documented() -> None:
    _, summary = run_open_loop(_on("dry_asphalt"), 4000.0)
    assert summary["first_lock_time_s"] == pytest.approx(0.089, abs=0.0005)


@pytest.mark.parametrize("surface", ALL_SURFACES)
def test_locked_wheel_unlocks_exactly_when_the_brake_can_no_longer_hold_it(surface: str) -> None:
    release_s = 0.5
    trace, _ = run_open_loop(
        _on(surface, end_time_s=2.0), lambda s: 4000.0 if s.t_s < release_s else 0.0
    )
    hold_nm = P.wheel_radius_m * SURFACES[surface].locked_friction * P.normal_force_n
    locked, torque = trace["wheel_locked"], trace["applied_torque_nm"]
    after = np.flatnonzero(trace["t_s"] >= release_s)
    # A tick that begins and ends locked began with the brake at or above the holding torque.
    stays = after[:-1][(locked[after[:-1]] == 1) & (locked[after[:-1] + 1] == 1)]
    assert np.all(torque[stays] >= hold_nm)
    first_free = after[np.argmax(locked[after] == 0)]
    assert locked[first_free] == 0 and torque[first_free] < hold_nm
    # The dead time keeps it locked for at least 14 ticks after the release command.
    assert trace["t_s"][first_free] > release_s + 0.014
    # Released, it rolls again: ω > 0, and within 1.5 s (snow, the slowest: the road spins the
    # wheel up with at most r·μ*·F_N) the slip falls back near free rolling.
    assert np.all(trace["wheel_speed_rad_s"][first_free:] > 0.0)
    assert trace["slip"][-1] < 0.01


# ----- ideal slip holding versus a point mass ----------------------------------------------


def _slip_holding_law(target_slip: float, surface: str, params: PlantParams) -> object:
    """Torque from (8) that makes ω follow (1 − λ_r)·v/r, with a 10 ms correction for drift."""
    mu_of = SURFACES[surface].friction
    r, fn, j = params.wheel_radius_m, params.normal_force_n, params.wheel_inertia_kg_m2

    def law(state: PlantState) -> float:
        v, w = state.vehicle_speed_m_s, state.wheel_speed_rad_s
        mu = mu_of(state.slip)
        dv = -(mu * fn + params.drag_factor_kg_m * v * v) / params.mass_kg
        w_ref = (1.0 - target_slip) * v / r
        dw_ref = (1.0 - target_slip) * dv / r + (w_ref - w) / 0.010
        return r * mu * fn - params.wheel_viscous_friction_nm_s_rad * w - j * dw_ref

    return law


def _point_mass_stop(mu: float, v0: float, v_stop: float) -> tuple[float, float, object]:
    """Distance, time and dense solution of m·dv/dt = −μ·m·g − ½ρAC_d·v² down to v_stop."""

    def rhs(_t: float, y: NDArray[np.float64]) -> list[float]:
        return [-(mu * G_EFF + DRAG_PER_MASS * y[0] ** 2), y[0]]

    def reaches_stop(_t: float, y: NDArray[np.float64]) -> float:
        return float(y[0] - v_stop)

    reaches_stop.terminal = True  # type: ignore[attr-defined]
    sol = solve_ivp(rhs, (0.0, 60.0), [v0, 0.0], events=reaches_stop, dense_output=True,
                    rtol=1e-11, atol=1e-11, method="DOP853")
    t_stop = float(sol.t_events[0][0])
    return float(sol.y_events[0][0][1]), t_stop, sol.sol


@pytest.mark.parametrize("surface", ALL_SURFACES)
def test_ideal_slip_holding_matches_a_point_mass_at_mu_of_0p1(surface: str) -> None:
    # An ideal actuator (no lag, no dead time) and a wheel starting at λ = 0.1, so the law can
    # hold the slip from t = 0 and only the plant's integration is being compared.
    params = PlantParams(hydraulic_time_constant_s=0.0, hydraulic_dead_time_s=0.0)
    scenario = _on(surface, params=params, initial_slip=0.1, end_time_s=60.0)
    trace, summary = run_open_loop(scenario, _slip_holding_law(0.1, surface, params))  # type: ignore[arg-type]
    # The law is evaluated once per tick and held (ZOH): the slip wanders by < 2e-4 at first.
    assert np.max(np.abs(trace["slip"] - 0.1)) < 3e-4
    mu = SURFACES[surface].friction(0.1)
    distance_m, stop_s, dense = _point_mass_stop(mu, 30.0, scenario.stop_speed_m_s)
    # The plant ends at the first tick with v ≤ 1.11 m/s, i.e. ≤ 1 ms after the event.
    assert 0.0 <= summary["stop_time_s"] - stop_s < 0.001
    reference = dense(trace["t_s"])  # type: ignore[operator]
    np.testing.assert_allclose(trace["vehicle_speed_m_s"], reference[0], rtol=0, atol=1e-4)
    np.testing.assert_allclose(trace["distance_m"], reference[1], rtol=0, atol=5e-4)
    assert summary["stopping_distance_m"] == pytest.approx(distance_m, abs=2e-3)


# ----- road profile -----------------------------------------------------------------------


@pytest.mark.parametrize(("first", "second"), [("dry_asphalt", "snow"), ("snow", "dry_asphalt")])
def test_surface_switches_at_20_m_and_changes_the_sliding_deceleration(
    first: str, second: str
) -> None:
    scenario = Scenario(road=SurfaceProfile.parse(f"{first},{second}@20"))
    trace, _ = run_open_loop(scenario, 4000.0)
    x, index = trace["distance_m"], trace["surface_index"]
    np.testing.assert_array_equal(index, (x >= 20.0).astype(np.int16))
    assert index[0] == 0 and index[-1] == 1
    v, t = trace["vehicle_speed_m_s"], trace["t_s"]
    decel = -np.diff(v) / np.diff(t)
    # A forward difference is the derivative at the tick's mid-point: evaluate drag there.
    drag = DRAG_PER_MASS * (0.5 * (v[:-1] + v[1:])) ** 2
    friction = (decel - drag) / G_EFF  # μ seen by the car over each tick
    sliding = trace["wheel_locked"][:-1] == 1
    before = sliding & (x[1:] < 20.0)
    after = sliding & (x[:-1] >= 20.0)
    np.testing.assert_allclose(friction[before], SURFACES[first].locked_friction, atol=1e-6)
    np.testing.assert_allclose(friction[after], SURFACES[second].locked_friction, atol=1e-6)


# ----- invariants -------------------------------------------------------------------------

_segments = st.lists(
    st.tuples(st.integers(1, 60), st.floats(-1000.0, 6000.0)), min_size=1, max_size=12
)


@settings(max_examples=80, deadline=None)
@given(
    segments=_segments,
    surface=st.sampled_from(ALL_SURFACES),
    v0=st.floats(1.5, 30.0),
    stop_speed=st.sampled_from([0.0, 1.11]),
)
def test_state_stays_physical_under_arbitrary_torque(
    segments: list[tuple[int, float]], surface: str, v0: float, stop_speed: float
) -> None:
    plant = QuarterCarPlant(
        _on(surface, initial_speed_m_s=v0, stop_speed_m_s=stop_speed, end_time_s=1.0)
    )
    previous_v = v0
    for ticks, torque in segments:
        for _ in range(ticks):
            if plant.finished is not None:
                return
            plant.step((torque,))
            s = plant.state
            assert s.vehicle_speed_m_s >= 0.0
            assert s.wheel_speed_rad_s >= 0.0
            assert 0.0 <= s.slip <= 1.0
            assert 0.0 <= s.applied_torque_nm <= 4000.0
            assert s.vehicle_speed_m_s <= previous_v  # braking never accelerates the car
            # Braking only: the wheel never turns faster than the road under it.
            assert s.wheel_speed_m_s <= s.vehicle_speed_m_s * (1 + 1e-9) + 1e-12
            if s.wheel_locked:
                assert s.wheel_speed_rad_s == 0.0
            previous_v = s.vehicle_speed_m_s


def test_car_comes_to_rest_below_the_slip_floor_without_reversing() -> None:
    trace, summary = run_open_loop(
        _on("dry_asphalt", stop_speed_m_s=0.0, initial_speed_m_s=5.0, end_time_s=2.0), 4000.0
    )
    assert summary["end_reason"] in (EndReason.END_TIME.value, EndReason.STOPPED.value)
    v = trace["vehicle_speed_m_s"]
    assert np.all(np.isfinite(v)) and np.all(v >= 0.0) and np.all(np.diff(v) <= 0.0)
    assert v[-1] < 1e-3
    assert trace["wheel_speed_rad_s"][-1] == 0.0
