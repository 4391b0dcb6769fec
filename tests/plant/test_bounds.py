"""Scenario values past what the plant can hold are refused when a scenario is built, for both
cars: road profiles of more segments than the traces' int16 ``surface_index`` holds (the fused C
loop wrapped the index), sub-step counts that allocate gigabytes, a hydraulic dead time the
actuator would keep a command a tick of. The limits come from the trace dtypes and the modules'
own constants, never written here; the commands' refusals are in
``tests/tools/cli/test_bounds.py``.
"""

from __future__ import annotations

import numpy as np
import pytest

from abs_plant.errors import ParameterError, ScenarioError
from abs_plant.four_wheel_params import VehicleParams
from abs_plant.four_wheel_scenario import FourWheelScenario
from abs_plant.four_wheel_trace import FOUR_WHEEL_TRACE_DTYPE, wheel_columns
from abs_plant.params import PlantParams
from abs_plant.road import MAX_SEGMENTS, SurfaceProfile
from abs_plant.scenario import MAX_DEAD_TIME_TICKS, MAX_SUBSTEPS, Scenario
from abs_plant.trace import TRACE_DTYPE


def test_the_most_segments_are_what_every_trace_index_holds() -> None:
    columns = [TRACE_DTYPE["surface_index"], *(FOUR_WHEEL_TRACE_DTYPE[name] for name in
                                              wheel_columns("surface_index"))]
    for index in columns:
        assert int(np.iinfo(index).max) + 1 == MAX_SEGMENTS


def _many_segments(count: int) -> list[tuple[float, str]]:
    return [(k * 0.001, "snow" if k % 2 else "dry_asphalt") for k in range(count)]


def test_a_profile_of_more_segments_than_the_index_holds_is_refused() -> None:
    assert len(SurfaceProfile.from_pairs(_many_segments(MAX_SEGMENTS)).segments) == MAX_SEGMENTS
    with pytest.raises(ParameterError, match=f"at most {MAX_SEGMENTS} surface segments"):
        SurfaceProfile.from_pairs(_many_segments(MAX_SEGMENTS + 1))


def test_substeps_past_the_steppers_arrays_are_refused_for_both_cars() -> None:
    assert Scenario(substeps=MAX_SUBSTEPS).substeps == MAX_SUBSTEPS
    for make in (Scenario, FourWheelScenario):
        with pytest.raises(ScenarioError, match=f"substeps within \\[1, {MAX_SUBSTEPS}\\]"):
            make(substeps=MAX_SUBSTEPS + 1)


def test_a_dead_time_past_what_the_actuator_keeps_is_refused_for_both_cars() -> None:
    """A dead time of 10⁶ s made the actuator allocate a command a tick of it: a hang, then a
    MemoryError."""
    tick_s = 0.001
    fits = Scenario(params=PlantParams(hydraulic_dead_time_s=MAX_DEAD_TIME_TICKS * tick_s))
    assert fits.params.hydraulic_dead_time_s == MAX_DEAD_TIME_TICKS * tick_s
    with pytest.raises(ScenarioError, match="hydraulic_dead_time_s within"):
        Scenario(params=PlantParams(hydraulic_dead_time_s=1e6))
    with pytest.raises(ScenarioError, match="hydraulic_dead_time_s within"):
        FourWheelScenario(params=VehicleParams(hydraulic_dead_time_s=1e6))
