"""Integrator error at the default step (10 RK4 sub-steps per 1 ms tick) against a 40× finer one.

Measured (and asserted with a ~5× margin):

================================  ===========  ============
run                               max |Δv|     max |Δω|
================================  ===========  ============
full 4000 N·m lock, dry, 30 m/s   1e-10 m/s    4e-9 rad/s
10 Hz modulation 1000 ± 800 N·m   3e-10 m/s    1e-9 rad/s
5 Hz full lock/release cycling    1e-5 m/s     2.5e-4 rad/s
================================  ===========  ============

The last is first order: lock and unlock instants are resolved to one sub-step.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from abs_plant import SURFACES, PlantState, Scenario, SurfaceProfile, run_open_loop

FINE_SUBSTEPS = 400  # 2.5 µs; the dead time (14.3 ms = 5720 sub-steps) stays exact


def _max_errors(scenario: Scenario, law: object) -> dict[str, float]:
    coarse, _ = run_open_loop(scenario, law)  # type: ignore[arg-type]
    fine, _ = run_open_loop(scenario.replace(substeps=FINE_SUBSTEPS), law)  # type: ignore[arg-type]
    assert len(coarse) == len(fine)
    return {
        key: float(np.max(np.abs(coarse[key] - fine[key])))
        for key in ("vehicle_speed_m_s", "wheel_speed_rad_s", "distance_m", "slip")
    }


def _modulated(state: PlantState) -> float:
    return 1000.0 + 800.0 * math.sin(2 * math.pi * 10.0 * state.t_s)


def _lock_release(state: PlantState) -> float:
    return 4000.0 if math.sin(2 * math.pi * 5.0 * state.t_s) >= 0.0 else 0.0


def test_full_lock_run_error() -> None:
    errors = _max_errors(Scenario(), 4000.0)
    assert errors["vehicle_speed_m_s"] < 1e-9
    assert errors["wheel_speed_rad_s"] < 2e-8
    assert errors["distance_m"] < 2e-9


@pytest.mark.parametrize("surface", list(SURFACES))
def test_smooth_modulation_error(surface: str) -> None:
    scenario = Scenario(road=SurfaceProfile.uniform(surface), end_time_s=1.0)
    errors = _max_errors(scenario, _modulated)
    assert errors["vehicle_speed_m_s"] < 1.5e-9
    assert errors["wheel_speed_rad_s"] < 5e-9
    assert errors["slip"] < 1e-10


@pytest.mark.slow
@pytest.mark.parametrize("surface", list(SURFACES))
def test_lock_release_cycling_error(surface: str) -> None:
    scenario = Scenario(road=SurfaceProfile.uniform(surface), end_time_s=2.0)
    errors = _max_errors(scenario, _lock_release)
    assert errors["vehicle_speed_m_s"] < 5e-5
    assert errors["wheel_speed_rad_s"] < 1.2e-3
    assert errors["slip"] < 2.5e-5
