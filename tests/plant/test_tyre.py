"""Burckhardt friction (11) with Table I: coefficients, shape, analytic peak, registry errors."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from numpy.testing import assert_allclose

from abs_plant import SURFACES, ParameterError, Surface, burckhardt_friction, surface_by_name

TABLE_I = {
    "dry_asphalt": (1.28, 23.99, 0.52),
    "wet_asphalt": (0.86, 33.82, 0.35),
    "cobblestone": (1.37, 6.46, 0.67),
    "snow": (0.19, 94.13, 0.06),
}


def test_registry_holds_table_i() -> None:
    assert {name: (s.a, s.b, s.c) for name, s in SURFACES.items()} == TABLE_I


@pytest.mark.parametrize("name", list(TABLE_I))
def test_peak_is_the_maximum_of_the_curve(name: str) -> None:
    surface = SURFACES[name]
    grid = np.linspace(0.0, 1.0, 1_000_001)
    mu = surface.friction_array(grid)
    assert surface.peak_slip == pytest.approx(grid[np.argmax(mu)], abs=2e-6)
    assert surface.peak_friction == pytest.approx(mu.max(), rel=1e-12)
    # The slope vanishes at the peak: a(b·e^{−bλ*} − c) = 0 ⇔ λ* = ln(b/c)/b.
    assert surface.friction_slope(surface.peak_slip) == pytest.approx(0.0, abs=1e-12)


def test_peak_values_by_hand() -> None:
    # λ* = ln(b/c)/b; μ* = a(1 − c/b − c·λ*).
    assert SURFACES["dry_asphalt"].peak_slip == pytest.approx(math.log(23.99 / 0.52) / 23.99)
    assert SURFACES["dry_asphalt"].peak_slip == pytest.approx(0.1597, abs=1e-4)
    assert SURFACES["wet_asphalt"].peak_slip == pytest.approx(0.1352, abs=1e-4)
    assert SURFACES["cobblestone"].peak_slip == pytest.approx(0.3508, abs=1e-4)
    assert SURFACES["snow"].peak_slip == pytest.approx(0.0782, abs=1e-4)
    assert SURFACES["dry_asphalt"].peak_friction == pytest.approx(1.1460, abs=1e-4)


@pytest.mark.parametrize("name", list(TABLE_I))
def test_shape_zero_at_no_slip_positive_and_scalar_equals_vector(name: str) -> None:
    surface = SURFACES[name]
    assert surface.friction(0.0) == 0.0
    grid = np.linspace(0.0, 1.0, 101)
    vector = surface.friction_array(grid)
    assert np.all(vector[1:] > 0.0)
    assert_allclose(vector, [surface.friction(float(x)) for x in grid], rtol=1e-15, atol=0)
    assert surface.locked_friction == pytest.approx(burckhardt_friction(1.0, *TABLE_I[name]))


def test_unknown_surface_lists_the_valid_ones() -> None:
    with pytest.raises(ParameterError) as info:
        surface_by_name("ice")
    message = str(info.value)
    assert "'ice'" in message
    for name in TABLE_I:
        assert name in message


def test_c_zero_peaks_at_full_slip() -> None:
    assert Surface("ideal", 1.0, 20.0, 0.0).peak_slip == 1.0


@pytest.mark.parametrize(
    ("a", "b", "c", "fragment"),
    [(-1.0, 20.0, 0.5, "a > 0"), (1.0, 0.0, 0.5, "b > 0"), (1.0, 20.0, -0.1, "c >= 0"),
     (1.0, 0.5, 0.6, "b > c"), (1.0, 20.0, 1.01, "μ(1) >= 0")],
)
def test_invalid_surfaces_are_refused(a: float, b: float, c: float, fragment: str) -> None:
    with pytest.raises(ParameterError, match=re.escape(fragment)):
        Surface("bad", a, b, c)
