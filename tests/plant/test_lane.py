"""Braking in a turn (abs_plant.lane): where the car is in a curved lane, the car that enters
the curve in steady cornering and holds it, and the straight lane unchanged."""

from __future__ import annotations

import math

import pytest

from abs_bench.reports import robustness
from abs_plant.errors import ScenarioError
from abs_plant.four_wheel_car import FourWheelPlant
from abs_plant.four_wheel_scenario import FourWheelScenario
from abs_plant.lane import MIN_LANE_RADIUS_M, lane_frame


def test_the_straight_lane_is_y_and_the_heading() -> None:
    assert lane_frame(12.0, -0.3, 0.01, None) == (-0.3, 0.01)


@pytest.mark.parametrize("radius", [500.0, -500.0])
def test_on_the_curve_the_car_is_on_its_centre_line_heading_along_it(radius: float) -> None:
    for phi in (0.0, 0.1, 0.4):
        # The lane's point at angle φ along it, and its direction (turning the curve's way).
        sign = math.copysign(1.0, radius)
        x = abs(radius) * math.sin(phi)
        y = radius * (1.0 - math.cos(phi))
        offset, heading = lane_frame(x, y, sign * phi, radius)
        assert offset == pytest.approx(0.0, abs=1e-9)
        assert heading == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize(("radius", "y", "expected"), [
    (500.0, 0.5, 0.5),     # left of the line: towards the inside of a left turn
    (500.0, -0.5, -0.5),
    (-500.0, 0.5, 0.5),    # left of the line: the outside of a right turn
    (-500.0, -0.5, -0.5),
])
def test_the_offset_is_to_the_left_of_the_centre_line(radius: float, y: float,
                                                      expected: float) -> None:
    assert lane_frame(0.0, y, 0.0, radius)[0] == pytest.approx(expected)


@pytest.mark.parametrize("radius", [500.0, -500.0])
def test_the_car_enters_the_curve_cornering_and_the_driver_holds_it(radius: float) -> None:
    # The second before the robustness cases brake: 100 km/h on R 500 m, rolling.
    mapping = {**FourWheelScenario().to_mapping(), "initial_speed_m_s": 27.78,
               "end_time_s": 1.0, "lane_radius_m": radius, "pedal": 0.0}
    plant = FourWheelPlant(FourWheelScenario.from_mapping(mapping))
    assert plant.state.yaw_rate_rad_s == pytest.approx(27.78 / radius)
    offsets, headings, yaw = [], [], []
    while plant.finished is None:
        offsets.append(plant.state.lateral_offset_m)
        headings.append(plant.state.heading_rad)
        yaw.append(plant.state.yaw_rate_rad_s)
        plant.step((0.0,) * 4)
    assert max(abs(o) for o in offsets) < 0.2
    assert max(abs(h) for h in headings) < 0.02
    # It turns the curve's way all along (without the lane frame it would read 0.4 m and more
    # off the line after the 28 m: 28²/(2·500)).
    assert all(r * radius > 0 for r in yaw)


def test_a_curve_tighter_than_the_bench_takes_is_refused() -> None:
    with pytest.raises(ScenarioError, match="lane_radius_m"):
        FourWheelScenario(lane_radius_m=MIN_LANE_RADIUS_M / 2)
    assert "lane_radius_m" not in FourWheelScenario().to_mapping()
    curved = FourWheelScenario(lane_radius_m=-800)
    assert FourWheelScenario.from_mapping(curved.to_mapping()) == curved


@pytest.mark.slow
@pytest.mark.parametrize("key", ["turn-dry-100-r500", "turn-snow-80-r1000"])
def test_braking_in_a_turn_keeps_the_car_in_its_lane(key: str) -> None:
    # Before the rear axle's cap (abs_ecu.cornering) the ECU held the rear wheels at the
    # front's slip target and the car yawed out of the dry curve: 1.29 rad/s, 589° of steering
    # in 2 s, 1.259 × the bound; with the rear brake share cut from 0.35 to 0.05 the yaw stayed
    # under 0.073 rad/s, which is how the rear axle was found to be the cause.
    case = next(c for c in robustness.cases() if c.key == key)
    row = robustness.run_case(case, "c")
    assert row["passed"], row["failed"]
    assert row["max_yaw_rate_rad_s"] < 0.25
