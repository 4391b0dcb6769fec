"""The bench's metrics and kinematic bounds on signals whose answers are known in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from abs_bench.errors import BenchError
from abs_bench.reports import metrics
from abs_bench.reports.kinematics import PointMass, implied_friction
from abs_plant.params import PlantParams
from abs_plant.tyre import SURFACES

REF = 0.1
T = np.linspace(0.0, 5.0, 500_001)  # 10 µs steps: interpolation error far below the tolerances


@pytest.mark.parametrize("tau_s", [0.01, 0.05, 0.3])
def test_first_order_response_has_textbook_rise_and_settling(tau_s: float) -> None:
    y = REF * (1.0 - np.exp(-T / tau_s))
    assert metrics.rise_time_s(T, y, REF) == pytest.approx(tau_s * math.log(9.0), rel=1e-4)
    # ±2 % band: e^{-t/τ} = 0.02.
    assert metrics.settling_time_s(T, y, REF, 0.02) == pytest.approx(tau_s * math.log(50.0),
                                                                      rel=1e-4)
    assert metrics.overshoot_pct(y, REF) == 0.0


@pytest.mark.parametrize("zeta", [0.2, 0.5, 0.7])
def test_second_order_overshoot_matches_the_damping_formula(zeta: float) -> None:
    omega_n = 40.0
    omega_d = omega_n * math.sqrt(1 - zeta**2)
    phi = math.acos(zeta)
    y = REF * (1 - np.exp(-zeta * omega_n * T) / math.sqrt(1 - zeta**2)
               * np.sin(omega_d * T + phi))
    expected = 100.0 * math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    assert metrics.overshoot_pct(y, REF) == pytest.approx(expected, rel=1e-4)
    # The envelope bound e^{-ζω_n t}/√(1-ζ²) ≤ 0.02 is reached no earlier than settling.
    envelope_s = math.log(1 / (0.02 * math.sqrt(1 - zeta**2))) / (zeta * omega_n)
    settling = metrics.settling_time_s(T, y, REF)
    assert settling is not None and settling <= envelope_s + 1e-4


def test_a_signal_that_never_gets_there_has_no_rise_or_settling_time() -> None:
    y = np.full_like(T, 0.5 * REF)
    assert metrics.rise_time_s(T, y, REF) is None
    assert metrics.settling_time_s(T, y, REF) is None


def test_a_signal_that_leaves_the_band_at_the_end_has_not_settled() -> None:
    y = np.full_like(T, REF)
    y[-1] = 2 * REF
    assert metrics.settling_time_s(T, y, REF) is None


def test_settling_counts_the_last_exit_from_the_band() -> None:
    y = np.full_like(T, REF)
    y[(T > 1.0) & (T < 2.0)] = 1.5 * REF  # a disturbance long after the first entry
    settling = metrics.settling_time_s(T, y, REF)
    assert settling == pytest.approx(2.0, abs=2e-5)


def test_steady_value_is_the_mean_of_the_last_fifth() -> None:
    y = np.r_[np.zeros(80), np.full(20, 0.1)]
    assert metrics.steady_value(y) == pytest.approx(0.1)
    assert metrics.steady_value(np.r_[y, np.nan]) == pytest.approx(0.1)  # NaN is not a sample


def test_adhesion_utilisation_and_its_threshold() -> None:
    k_m = 1.2
    mu = np.full(100, 0.75 * k_m)
    assert metrics.adhesion_utilisation(mu, k_m) == pytest.approx(0.75)
    result = metrics.run_metrics(np.arange(100) * 1e-3, np.full(100, REF), mu, k_m)
    assert result.adhesion_ok
    low = metrics.run_metrics(np.arange(100) * 1e-3, np.full(100, REF), mu * 0.99, k_m)
    assert not low.adhesion_ok
    # Per-sample k_M on a split road: half at full use of each surface gives 1.
    split = metrics.adhesion_utilisation([1.2, 1.2, 0.19, 0.19], [1.2, 1.2, 0.19, 0.19])
    assert split == pytest.approx(1.0)


def test_bad_metric_input_is_a_bench_error() -> None:
    with pytest.raises(BenchError, match="1-D arrays of one length"):
        metrics.rise_time_s([0.0, 1.0], [0.0])
    with pytest.raises(BenchError, match="k_M > 0"):
        metrics.adhesion_utilisation([0.5], 0.0)


@pytest.mark.parametrize("surface", list(SURFACES))
def test_point_mass_closed_form_matches_numerical_integration(surface: str) -> None:
    params = PlantParams()
    mu = SURFACES[surface].friction(0.1)
    mass = PointMass(mu, params)
    b = params.drag_factor_kg_m / params.mass_kg

    def rhs(_t: float, x: list[float]) -> list[float]:
        return [x[1], -(mu * params.gravity_m_s2 + b * x[1] ** 2)]

    t_end = min(5.0, mass.time_to_speed_s(1.11))
    sol = solve_ivp(rhs, (0.0, t_end), [0.0, 30.0], rtol=1e-11, atol=1e-11)
    assert_allclose(sol.y[0, -1], mass.distance_at_m(t_end), rtol=1e-8)
    assert_allclose(sol.y[1, -1], mass.speed_at_m_s(t_end), rtol=1e-8, atol=1e-9)
    if t_end < 5.0:
        assert_allclose(sol.y[0, -1], mass.distance_to_speed_m(1.11), rtol=1e-8)


def test_min_distance_for_a_final_speed_bounds_every_monotone_trajectory() -> None:
    mass = PointMass(SURFACES["wet_asphalt"].peak_friction)
    bound = mass.min_distance_ending_at_m(7.82, 5.0)
    # One feasible trajectory: brake at peak until 7.82 m/s, then coast with drag only, which
    # ends *below* 7.82 m/s; so braking less hard to end at exactly 7.82 goes further still.
    assert bound > 7.82 * 5.0
    # It is the integral of max(v_f, v_peak(t)) over the 5 s, the speed floor of such a run.
    floor = np.maximum(7.82, [mass.speed_at_m_s(t) for t in T[::100]])
    assert bound == pytest.approx(np.trapezoid(floor, T[::100]), rel=1e-6)
    with pytest.raises(BenchError, match="final speed of at least"):
        mass.min_distance_ending_at_m(0.0, 1.0)


def test_implied_friction_recovers_the_friction_of_a_point_mass() -> None:
    mass = PointMass(0.42)
    assert implied_friction(mass.speed_at_m_s(3.0), 3.0) == pytest.approx(0.42, rel=1e-9)
    # Drag alone slows the car to ~24.4 m/s in 5 s: a higher final speed needs μ < 0.
    assert implied_friction(29.0, 5.0) == 0.0


@pytest.mark.parametrize("tau_s", [0.05, 0.3])
def test_smooth_settling_is_not_sensitive_to_the_band(tau_s: float) -> None:
    y = REF * (1.0 - np.exp(-T / tau_s))
    result = metrics.settling_sensitivity(T, y, REF)
    # e^{-t/τ} = 0.02·(1 ∓ 0.05): the textbook times of the narrower and the wider band.
    assert result.tight_s == pytest.approx(tau_s * math.log(50.0 / 0.95), rel=1e-4)
    assert result.loose_s == pytest.approx(tau_s * math.log(50.0 / 1.05), rel=1e-4)
    assert not result.sensitive


def test_a_slip_lingering_on_the_band_edge_is_marked_sensitive() -> None:
    """The issue's case: a bump that just touches the ±2 % edge decides the settling time."""
    settle_early_s, bump_s = 0.45, 0.53
    y = REF * (1.0 - np.exp(-T / 0.05))
    # From 0.45 s the slip is inside; a bump at 0.53 s reaches 1.5e-5 below the band's edge.
    edge = REF * (1 - metrics.SETTLING_BAND)
    bump = np.exp(-(((T - bump_s) / 0.005) ** 2))
    y = np.where(settle_early_s <= T, REF + (edge + 1.5e-5 - REF) * bump, y)
    nominal = metrics.settling_time_s(T, y, REF)
    result = metrics.settling_sensitivity(T, y, REF)
    assert nominal is not None and nominal < bump_s  # the bump stays inside the nominal band
    assert result.tight_s is not None and result.tight_s > bump_s  # but not the narrower one
    assert result.sensitive
    assert metrics.run_metrics(T, y, np.ones_like(T), 1.0).settling_time_sensitive


def test_the_run_table_marks_a_sensitive_settling_time_and_says_why() -> None:
    from abs_bench.reports.results import RUN_TABLE_HEADERS, run_table, run_table_row

    calm = run_table_row("calm", {"settling_time_s": 0.4, "settling_time_sensitive": False})
    edgy = run_table_row("edgy", {"settling_time_s": 0.447, "settling_time_sensitive": True})
    assert "0.447*" in edgy and "0.400" in calm
    assert "sensitive" in run_table(RUN_TABLE_HEADERS, [calm, edgy]).splitlines()[-1]
    assert "sensitive" not in run_table(RUN_TABLE_HEADERS, [calm])


def test_target_check_judges_distance_or_final_speed_against_the_held_bound() -> None:
    """The first build's targets beside Table VI: a stop judged on its distance, a run still
    moving after 5 s (snow) on its final speed; margins are the room left, negative if missed."""
    from abs_bench.reports import paper as pp

    dry = pp.surface_bounds("dry_asphalt")
    at_limit = {"rise_time_s": 0.1, "settling_time_s": 0.2, "overshoot_pct": 5.0,
                "stopping_distance_m": dry.target_distance_m * 1.03,
                "final_vehicle_speed_m_s": 1.11}
    check = pp.target_check("dry_asphalt", at_limit)
    assert check.measure == "distance" and check.met
    assert check.margins["ratio"] == pytest.approx(0.0, abs=1e-12)
    late = pp.target_check("dry_asphalt", {**at_limit, "rise_time_s": 0.12})
    assert not late.met and late.margins["rise_s"] == pytest.approx(-0.02)
    snow = pp.surface_bounds("snow")
    slow = pp.target_check("snow", {**at_limit, "stopping_distance_m": 200.0,
                                    "final_vehicle_speed_m_s": snow.target_final_speed_m_s * 1.02})
    assert slow.measure == "final speed" and not slow.met
    assert slow.margins["ratio"] == pytest.approx(-0.01)
    never = pp.target_check("snow", {**at_limit, "settling_time_s": None,
                                     "final_vehicle_speed_m_s": snow.target_final_speed_m_s})
    assert never.margins["settling_s"] is None and not never.met
