"""Hydraulic actuator (10): dead time, exact first-order lag, saturation, bad commands."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_plant import CommandError, HydraulicActuator, PlantParams

TAU_S = 0.0143


def _response(actuator: HydraulicActuator, commands: list[float]) -> list[float]:
    """Applied torque at every sub-step boundary, starting at t = 0."""
    out = [actuator.applied_torque_nm]
    for command in commands:
        starts, _ = actuator.advance_tick(command)
        out.extend(starts[1:])
        out.append(actuator.applied_torque_nm)
    return out


@pytest.mark.parametrize("substeps", [1, 10, 13])
def test_step_response_is_dead_time_then_exact_exponential(substeps: int) -> None:
    actuator = HydraulicActuator(PlantParams(), control_tick_s=0.001, substeps=substeps)
    h = 0.001 / substeps
    dead_s = actuator.realised_dead_time_s
    assert abs(dead_s - TAU_S) <= h / 2  # rounded to the nearest sub-step
    torques = _response(actuator, [1000.0] * 100)
    for i, torque in enumerate(torques):
        t = i * h
        expected = 0.0 if t < dead_s - 1e-12 else 1000.0 * (1 - math.exp(-(t - dead_s) / TAU_S))
        assert torque == pytest.approx(expected, abs=1e-9)


def test_default_timing_realises_the_papers_dead_time_exactly() -> None:
    actuator = HydraulicActuator(PlantParams(), control_tick_s=0.001, substeps=10)
    assert actuator.dead_time_substeps == 143
    assert actuator.realised_dead_time_s == pytest.approx(0.0143, abs=1e-15)


def test_zero_lag_and_zero_dead_time_is_an_ideal_actuator() -> None:
    params = PlantParams(hydraulic_time_constant_s=0.0, hydraulic_dead_time_s=0.0)
    actuator = HydraulicActuator(params, control_tick_s=0.001, substeps=10)
    starts, targets = actuator.advance_tick(1234.0)
    assert targets == [1234.0] * 10
    assert starts[1:] == [1234.0] * 9
    assert actuator.applied_torque_nm == 1234.0


def test_commands_are_saturated_after_the_gain() -> None:
    params = PlantParams(hydraulic_time_constant_s=0.0, hydraulic_dead_time_s=0.0,
                         hydraulic_gain=2.0)
    actuator = HydraulicActuator(params, control_tick_s=0.001, substeps=4)
    assert actuator.advance_tick(1500.0)[1] == [3000.0] * 4
    assert actuator.advance_tick(2500.0)[1] == [4000.0] * 4
    assert actuator.advance_tick(-100.0)[1] == [0.0] * 4


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_command_is_refused(bad: float) -> None:
    actuator = HydraulicActuator(PlantParams(), control_tick_s=0.001, substeps=10)
    with pytest.raises(CommandError, match="finite torque_cmd_nm"):
        actuator.advance_tick(bad)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=80))
def test_applied_torque_stays_within_0_and_t_max(commands: list[float]) -> None:
    actuator = HydraulicActuator(PlantParams(), control_tick_s=0.001, substeps=10)
    for torque in _response(actuator, commands):
        assert 0.0 <= torque <= 4000.0
