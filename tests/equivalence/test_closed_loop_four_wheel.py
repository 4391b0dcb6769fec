"""The four-wheel car's fused closed loop ≡ the Python-driven one: the same bytes, or a fallback.

Each scenario runs twice with the C firmware, through the tick protocol in Python
(``loop="python"``) and fused (``tools/runs/c/closed_loop_four_wheel.c``); the trace (with the
ECU view the bench fills), every frame with its time stamp and sender, every summary value but
the ``inprocess_loop`` keys, the frame count and the firmware's state afterwards must be equal.
The cases: the four surfaces, a μ-jump (with the three-channel layout), a μ-split, a grade, an
accelerometer bias (with its drift, and noise on every sensor), both load states, a wheel-speed
sensor that drops out, a driver who does not steer, another controller. A run with faults, or
a scenario field the C does not model, takes the Python path and says why.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import pytest

from abs_bench.runs import closed_loop_four_wheel
from abs_bench.runs.inprocess import RunResult
from abs_link.fault_spec import parse_fault
from abs_plant.four_wheel_scenario import FourWheelScenario, parse_sides
from abs_plant.grade import GradeProfile
from abs_plant.wheel_dropout import WheelDropout


def _road(text: str) -> dict[str, Any]:
    left, right = parse_sides(text)
    return {"road_left": left, "road_right": right}


@pytest.mark.slow
@pytest.mark.parametrize("surface", ["dry_asphalt", "wet_asphalt", "cobblestone", "snow"])
def test_every_surface(surface: str, fused_identical: Callable[..., RunResult]) -> None:
    fused_identical(FourWheelScenario(**_road(surface)))


@pytest.mark.slow
@pytest.mark.parametrize("scenario", [
    FourWheelScenario(**_road("dry_asphalt,snow@20"), channels=3),
    FourWheelScenario(**_road("dry_asphalt/snow")),
    FourWheelScenario(**_road("wet_asphalt"), grade=GradeProfile.parse("0,-8@20:10")),
    FourWheelScenario(**_road("wet_asphalt"), accel_bias_m_s2=0.05, accel_bias_drift_m_s3=0.02,
                      wheel_speed_noise_rad_s=0.02, accel_noise_m_s2=0.05,
                      yaw_rate_noise_rad_s=0.002, yaw_rate_bias_rad_s=0.005, noise_seed=2),
    FourWheelScenario(load_state="laden", **_road("snow")),
    FourWheelScenario(load_state="unladen", **_road("cobblestone")),
    FourWheelScenario(wheel_dropout=WheelDropout(1, 0.5, 0.3), end_time_s=2.0),
    FourWheelScenario(driver_steers=False, **_road("dry_asphalt/wet_asphalt"), end_time_s=1.5),
], ids=["mu-jump-3-channels", "mu-split", "grade", "accel-bias-noise", "laden", "unladen",
        "wheel-dropout", "no-driver"])
def test_hostile_conditions(scenario: FourWheelScenario,
                            fused_identical: Callable[..., RunResult]) -> None:
    fused_identical(scenario)


def test_another_controller(fused_identical: Callable[..., RunResult]) -> None:
    fused_identical(FourWheelScenario(**_road("snow"), end_time_s=1.0), "pid")


def test_bus_logs_are_the_same_bytes(logs_identical: Callable[..., None]) -> None:
    logs_identical(FourWheelScenario(**_road("dry_asphalt,snow@20"), end_time_s=1.5), "flc-vzlc")


def test_faults_fall_back_and_say_why(loop_run: Callable[..., Any]) -> None:
    scenario = FourWheelScenario(end_time_s=0.3,
                                 faults=(parse_fault("drop:WheelSpeeds4W:rate=0.1:seed=1"),))
    result, _frames, _ecu = loop_run(scenario, "fused")
    assert result.loop == "python"
    assert "faults" in result.summary["inprocess_loop_fallback"]


def test_a_field_the_loop_does_not_model_falls_back(monkeypatch: pytest.MonkeyPatch,
                                                    loop_run: Callable[..., Any]) -> None:
    """A feature added to the car (a scenario field the C does not know) runs the Python way,
    and the summary names the field."""
    known = closed_loop_four_wheel.KNOWN_SCENARIO_FIELDS - {"wheel_dropout"}
    monkeypatch.setattr(closed_loop_four_wheel, "KNOWN_SCENARIO_FIELDS", known)
    result, _frames, _ecu = loop_run(FourWheelScenario(end_time_s=0.2), "fused")
    assert result.loop == "python"
    assert "wheel_dropout" in result.summary["inprocess_loop_fallback"]


@pytest.mark.parametrize("change", [{"tyre": "burckhardt"}, {"body": "sprung"},
                                    {"accelerometer": "mounted"}, {"actuator": "hydraulic"}])
def test_a_feature_away_from_its_default_falls_back(change: dict[str, str]) -> None:
    """The car's features the C loop does not model fuse only at their defaults."""
    scenario = dataclasses.replace(FourWheelScenario(end_time_s=0.2), **change)
    reason = closed_loop_four_wheel.unavailable_reason(scenario)
    assert reason is not None and next(iter(change)) in reason


def test_the_loop_knows_every_field_of_the_car_today() -> None:
    """Every scenario field and vehicle parameter is one the C loop models: a new one must be
    added to the loop (or left to fall back) on purpose."""
    scenario = FourWheelScenario()
    assert {f.name for f in dataclasses.fields(scenario)} == \
        closed_loop_four_wheel.KNOWN_SCENARIO_FIELDS | closed_loop_four_wheel.AT_DEFAULT_ONLY
    assert {f.name for f in dataclasses.fields(scenario.params)} == \
        closed_loop_four_wheel.KNOWN_PARAMS
    assert closed_loop_four_wheel.unavailable_reason(scenario) is None
