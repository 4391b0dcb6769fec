"""The plant's pieces: the RK4 integrator, the wheel, the body and the quarter-car's f(t, x, u, p).

Physical and numerical facts, each checked on the piece alone: RK4's order and its stage inputs,
the regularised slip's edges, the lock criterion at its threshold, the force balance of (7) and
(8) at zero and full slip.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest

from abs_plant import (
    SURFACES,
    BodyConstants,
    PlantParams,
    QuarterCarParams,
    WheelConstants,
    body_acceleration,
    brake_holds_wheel,
    locked_derivatives,
    locked_slip,
    rk4_step,
    rolling_derivatives,
    slip_ratio,
    wheel_angular_acceleration,
)

P = PlantParams()
DRY = SURFACES["dry_asphalt"]


# ----- integrator -------------------------------------------------------------------------


def _decay(_t: float, x: Sequence[float], _u: None, rate: float) -> list[float]:
    return [-rate * x[0]]


def test_rk4_is_fourth_order_on_exponential_decay() -> None:
    # One step of dx/dt = −x: the local error of RK4 is h⁵/120 + O(h⁶).
    for h in (0.1, 0.05):
        (x,) = rk4_step(_decay, 0.0, [1.0], h, None, None, None, 1.0)
        assert abs(x - math.exp(-h)) == pytest.approx(h**5 / 120, rel=0.1)


def test_rk4_integrates_a_cubic_in_time_exactly() -> None:
    # RK4 reduces to Simpson's rule when f depends on t only: exact up to cubics.
    def f(t: float, _x: Sequence[float], _u: None, _p: None) -> list[float]:
        return [3.0 * t * t + 2.0 * t + 1.0, 4.0 * t**3]

    x = rk4_step(f, 1.0, [0.0, 0.0], 0.5, None, None, None, None)
    np.testing.assert_allclose(x, [1.5**3 + 1.5**2 + 1.5 - 3.0, 1.5**4 - 1.0], rtol=1e-14)


def test_rk4_applies_the_inputs_at_start_middle_and_end() -> None:
    # dx/dt = u, with u given at θ = 0, ½, 1: the step is Simpson's rule on u.
    def f(_t: float, _x: Sequence[float], u: float, _p: None) -> list[float]:
        return [u]

    (x,) = rk4_step(f, 0.0, [0.0], 0.3, 1.0, 4.0, 10.0, None)
    assert x == pytest.approx(0.3 * (1.0 + 4 * 4.0 + 10.0) / 6)


def test_rk4_keeps_an_oscillator_on_its_circle() -> None:
    def f(_t: float, x: Sequence[float], _u: None, _p: None) -> list[float]:
        return [x[1], -x[0]]

    x: Sequence[float] = [1.0, 0.0]
    for k in range(1000):
        x = rk4_step(f, k * 0.01, x, 0.01, None, None, None, None)
    np.testing.assert_allclose(x, [math.cos(10.0), -math.sin(10.0)], atol=1e-9)


def test_rk4_refuses_a_derivative_of_the_wrong_size() -> None:
    def f(_t: float, _x: Sequence[float], _u: None, _p: None) -> list[float]:
        return [1.0]

    with pytest.raises(ValueError):
        rk4_step(f, 0.0, [0.0, 0.0], 0.1, None, None, None, None)


# ----- wheel ------------------------------------------------------------------------------


def test_slip_is_zero_when_rolling_freely_and_one_when_locked() -> None:
    r, v_eps = P.wheel_radius_m, P.slip_speed_floor_m_s
    assert slip_ratio(20.0, 20.0 / r, r, v_eps) == 0.0
    assert slip_ratio(20.0, 0.0, r, v_eps) == 1.0
    assert slip_ratio(20.0, 18.0 / r, r, v_eps) == pytest.approx(0.1)
    # A wheel faster than the road transmits no (traction) force: clipped at 0.
    assert slip_ratio(20.0, 25.0 / r, r, v_eps) == 0.0
    # Below v_ε the denominator is held, so λ stays finite at standstill.
    assert slip_ratio(0.25, 0.0, r, v_eps) == pytest.approx(0.25 / v_eps)
    assert slip_ratio(0.0, 0.0, r, v_eps) == 0.0


@pytest.mark.parametrize("v", [0.0, 0.1, 0.4999, 0.5, 0.7, 3.0, 30.0])
def test_locked_slip_is_the_slip_at_zero_wheel_speed(v: float) -> None:
    v_eps = P.slip_speed_floor_m_s
    assert locked_slip(v, v_eps) == slip_ratio(v, 0.0, P.wheel_radius_m, v_eps)


def test_brake_holds_a_stopped_wheel_exactly_up_to_the_road_torque() -> None:
    wheel = WheelConstants.from_params(P, P.normal_force_n)
    road_torque = P.wheel_radius_m * P.normal_force_n * DRY.locked_friction  # r·F_N·μ(1)
    assert brake_holds_wheel(road_torque * (1 + 1e-9), 20.0, wheel, DRY)
    assert not brake_holds_wheel(road_torque * (1 - 1e-9), 20.0, wheel, DRY)
    # At rest the tyre has no slip, so no torque turns the wheel: any brake holds it.
    assert brake_holds_wheel(0.0, 0.0, wheel, DRY)
    assert brake_holds_wheel(0.0, -1e-12, wheel, DRY)


def test_wheel_balance_of_equation_8() -> None:
    wheel = WheelConstants.from_params(P, P.normal_force_n)
    mu, w, torque = 0.8, 50.0, 900.0
    expected = (P.wheel_radius_m * mu * P.normal_force_n
                - P.wheel_viscous_friction_nm_s_rad * w - torque) / P.wheel_inertia_kg_m2
    got = wheel_angular_acceleration(mu, w, torque, wheel.torque_per_friction_rad_s2,
                                     wheel.viscous_rate_1_s, wheel.inverse_inertia_1_kg_m2)
    assert got == pytest.approx(expected, rel=1e-14)


# ----- body and the quarter-car's f(t, x, u, p) ---------------------------------------------


def test_body_balance_of_equation_7() -> None:
    body = BodyConstants.from_params(P)
    mu, v = 0.9, 25.0
    expected = -(mu * P.normal_force_n + P.drag_factor_kg_m * v * v) / P.mass_kg
    got = body_acceleration(mu, v, body.gravity_per_friction_m_s2, body.drag_per_mass_1_m)
    assert got == pytest.approx(expected, rel=1e-14)


def test_free_rolling_wheel_feels_only_drag_viscosity_and_brake() -> None:
    params = QuarterCarParams.from_params(P, DRY)
    v, torque = 20.0, 300.0
    w = v / P.wheel_radius_m
    dv, dw, dx = rolling_derivatives(0.0, (v, w, 5.0), torque, params)
    assert dv == pytest.approx(-P.drag_factor_kg_m * v * v / P.mass_kg, rel=1e-14)
    assert dw == pytest.approx(
        -(P.wheel_viscous_friction_nm_s_rad * w + torque) / P.wheel_inertia_kg_m2, rel=1e-14)
    assert dx == v


@pytest.mark.parametrize("surface", list(SURFACES))
def test_locked_wheel_sees_the_sliding_friction_and_stays_locked(surface: str) -> None:
    params = QuarterCarParams.from_params(P, SURFACES[surface])
    v = 15.0
    dv, dw, dx = locked_derivatives(0.0, (v, 0.0, 0.0), 4000.0, params)
    locked_mu = SURFACES[surface].locked_friction
    assert dv == pytest.approx(
        -(locked_mu * P.normal_force_n + P.drag_factor_kg_m * v * v) / P.mass_kg, rel=1e-14)
    assert (dw, dx) == (0.0, v)
    # The rolling law at ω = 0 sees the same tyre and body: only dω/dt differs.
    assert rolling_derivatives(0.0, (v, 0.0, 0.0), 4000.0, params)[0] == dv


def test_the_same_car_on_another_surface() -> None:
    params = QuarterCarParams.from_params(P, DRY)
    snow = params.on(SURFACES["snow"])
    assert (snow.wheel, snow.body, snow.surface) == (params.wheel, params.body, SURFACES["snow"])
