"""Burckhardt's law against its published coefficients, its speed and load terms, the
relaxation lag's time constant, the registry by name, and the C counterpart bit for bit."""

from __future__ import annotations

import math
import struct
from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_plant import c_stepper
from abs_plant.errors import ParameterError
from abs_plant.integrator import rk4_step
from abs_plant.tyre import SURFACES
from abs_plant.tyre_laws import (
    BURCKHARDT_SURFACES,
    TYRE_LAWS,
    BurckhardtSurface,
    TyreParams,
    burckhardt_law_friction,
    relaxation_rate_1_s,
    transient_slip_derivative,
    tyre_law_by_name,
)

GRID = np.linspace(0.0, 1.0, 200_001)


def _bits(value: float) -> bytes:
    return struct.pack("<d", value)


@pytest.mark.parametrize("name", list(BURCKHARDT_SURFACES))
def test_analytic_peak_is_the_curves_maximum(name: str) -> None:
    s = BURCKHARDT_SURFACES[name]
    mu = s.c1 * (1.0 - np.exp(-s.c2 * GRID)) - s.c3 * GRID
    assert s.peak_friction == pytest.approx(float(mu.max()), abs=1e-9)
    if s.c3 > 0.0:  # with c3 = 0 (ice) the curve saturates: no interior peak
        assert s.peak_slip == pytest.approx(float(GRID[np.argmax(mu)]), abs=1e-5)
    assert s.locked_friction == pytest.approx(float(mu[-1]), abs=1e-12)


def test_the_published_coefficients_give_the_published_shape() -> None:
    """Peaks and locked-wheel friction as the audit of issue 20 computed them from Kiencke and
    Nielsen's table, and where the paper's rounded form differs."""
    snow = BURCKHARDT_SURFACES["snow"]
    assert snow.locked_friction / snow.peak_friction == pytest.approx(0.684, abs=0.002)
    assert snow.locked_friction == pytest.approx(0.130, abs=0.001)
    paper_snow = SURFACES["snow"]
    assert paper_snow.locked_friction / paper_snow.peak_friction == pytest.approx(0.94,
                                                                                   abs=0.01)
    assert BURCKHARDT_SURFACES["cobblestone"].peak_friction == pytest.approx(1.000, abs=0.001)
    assert SURFACES["cobblestone"].peak_friction == pytest.approx(0.906, abs=0.001)
    dry = BURCKHARDT_SURFACES["dry_asphalt"]
    assert dry.peak_friction == pytest.approx(1.17, abs=0.005)
    assert 0.16 < dry.peak_slip < 0.18
    ice = BURCKHARDT_SURFACES["ice"]
    assert ice.peak_slip == 1.0 and ice.locked_friction == pytest.approx(0.05, abs=1e-12)
    ordered = [BURCKHARDT_SURFACES[n].peak_friction
               for n in ("ice", "snow", "wet_cobblestone", "wet_asphalt", "dry_asphalt")]
    assert ordered == sorted(ordered)


def test_speed_term_lowers_friction_with_slip_times_speed() -> None:
    p = TyreParams()
    dry = BURCKHARDT_SURFACES["dry_asphalt"]
    for slip in (0.05, 0.17, 1.0):
        at_rest = dry.friction(slip)
        for v in (4.0, 30.0):
            moving = dry.friction(slip, v, 0.0, p.speed_coefficient_s_m)
            assert moving / at_rest == pytest.approx(math.exp(-p.speed_coefficient_s_m * slip * v))
    # A locked wheel at 30 m/s keeps e^{-0.6} of its static friction at c4 = 0.02 s/m; a free
    # rolling one (λ = 0) has no force and no speed effect.
    assert dry.friction(0.0, 30.0, 0.0, p.speed_coefficient_s_m) == 0.0


def test_load_degressivity() -> None:
    p = TyreParams()
    wet = BURCKHARDT_SURFACES["wet_asphalt"]
    light = wet.friction(0.1, 0.0, 4000.0, 0.0, p.load_coefficient_1_kn2)
    heavy = wet.friction(0.1, 0.0, 8000.0, 0.0, p.load_coefficient_1_kn2)
    assert heavy < light
    assert heavy / light == pytest.approx((1 - p.load_coefficient_1_kn2 * 64.0)
                                          / (1 - p.load_coefficient_1_kn2 * 16.0))
    # The force μ·F_z still grows with load: degressive, not falling.
    assert heavy * 8000.0 > light * 4000.0


@pytest.mark.parametrize("speed_m_s", [30.0, 4.0])
def test_relaxation_lag_has_time_constant_sigma_over_v(speed_m_s: float) -> None:
    p = TyreParams()
    h = 1e-4
    expected = p.relaxation_length_m / speed_m_s

    def f(_t: float, x: Sequence[float], u: float, _params: None) -> list[float]:
        return [transient_slip_derivative(x[0], u, speed_m_s, p.relaxation_length_m,
                                          p.relaxation_speed_floor_m_s)]

    x: Sequence[float] = [0.0]
    steps, target = 0, 0.1
    while x[0] < target * (1.0 - math.exp(-1.0)):
        x = rk4_step(f, steps * h, x, h, target, target, target, None)
        steps += 1
    assert steps * h == pytest.approx(expected, abs=1.01 * h)
    assert 0.25 / speed_m_s <= expected <= 0.5 / speed_m_s  # σ within the quoted 0.3–0.5 m band


def test_relaxation_is_finite_at_standstill() -> None:
    p = TyreParams()
    rate = relaxation_rate_1_s(0.0, p.relaxation_length_m, p.relaxation_speed_floor_m_s)
    assert rate == p.relaxation_speed_floor_m_s / p.relaxation_length_m
    assert relaxation_rate_1_s(-3.0, 0.3, 1.0) == relaxation_rate_1_s(3.0, 0.3, 1.0) == 10.0


def test_registry_by_name() -> None:
    assert set(TYRE_LAWS) == {"paper", "burckhardt"}
    paper = tyre_law_by_name("paper")
    assert paper.friction("snow", 0.1, 30.0, 4000.0) == SURFACES["snow"].friction(0.1)
    burckhardt = tyre_law_by_name("burckhardt")
    assert "ice" in burckhardt.surfaces and "ice" not in paper.surfaces
    assert burckhardt.friction("snow", 0.1, 0.0, 0.0) == BURCKHARDT_SURFACES["snow"].friction(0.1)
    with pytest.raises(ParameterError, match="Expected a tyre law among paper, burckhardt"):
        tyre_law_by_name("magic")
    with pytest.raises(ParameterError, match="Burckhardt's law"):
        burckhardt.friction("gravel", 0.1, 0.0, 0.0)
    with pytest.raises(ParameterError, match="paper's law"):
        paper.friction("ice", 0.1, 0.0, 0.0)


def test_bad_parameters_are_refused() -> None:
    with pytest.raises(ParameterError, match="c1·c2 > c3"):
        BurckhardtSurface("odd", 0.1, 1.0, 0.2)
    with pytest.raises(ParameterError, match="relaxation_length_m > 0"):
        TyreParams(relaxation_length_m=0.0)


@settings(max_examples=500, deadline=None)
@given(slip=st.one_of(st.floats(-1e-3, 1.0), st.floats(0.0, 1e-12)),
       speed=st.floats(-1.0, 80.0), load=st.floats(0.0, 12000.0),
       surface=st.sampled_from(list(BURCKHARDT_SURFACES)), c4=st.sampled_from([0.0, 0.02, 0.04]),
       c5=st.sampled_from([0.0, 0.0015]))
def test_law_is_the_same_in_c(slip: float, speed: float, load: float, surface: str, c4: float,
                              c5: float) -> None:
    lib = c_stepper.load()[1]
    s = BURCKHARDT_SURFACES[surface]
    assert _bits(lib.plant_burckhardt_law_friction(slip, speed, load, s.c1, s.c2, s.c3, c4, c5)) \
        == _bits(burckhardt_law_friction(slip, speed, load, s.c1, s.c2, s.c3, c4, c5))


@settings(max_examples=300, deadline=None)
@given(transient=st.floats(-0.1, 1.0), kinematic=st.floats(0.0, 1.0), speed=st.floats(-5, 80),
       sigma=st.floats(0.05, 0.6), floor=st.floats(0.1, 2.0))
def test_relaxation_is_the_same_in_c(transient: float, kinematic: float, speed: float,
                                     sigma: float, floor: float) -> None:
    lib = c_stepper.load()[1]
    assert _bits(lib.plant_transient_slip_derivative(transient, kinematic, speed, sigma, floor)) \
        == _bits(transient_slip_derivative(transient, kinematic, speed, sigma, floor))
