"""The four-wheel car on its suspension (``body = "sprung"``) and with the mounted accelerometer
(``accelerometer = "mounted"``): the compiled stepper bit for bit with the Python one, the pitch
mode, the front load building over the first cycle, rolling resistance, lateral load transfer,
and an accelerometer that reads the pitch and its misalignment.

Physical facts from :mod:`abs_plant.suspension` and :mod:`abs_plant.accelerometer`: the body
pitches nose down under braking at the ride frequency (1.5 Hz, damped by ζ = 0.3), the front
load overshoots the rigid body's transfer; rolling resistance slows a free-rolling car by about
f_r·g; turning left moves load to the right wheels; the accelerometer reads the specific force
along its tilted axis.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from abs_plant.errors import ScenarioError
from abs_plant.four_wheel_car import FourWheelPlant
from abs_plant.four_wheel_dynamics import BODY0, evaluate
from abs_plant.four_wheel_scenario import FourWheelScenario

G = 9.81


def _scenario(**changes: object) -> FourWheelScenario:
    mapping = FourWheelScenario().to_mapping()
    mapping.update({"pedal": "0", "end_time_s": 1.5, "initial_speed_m_s": 25.0,
                    "body": "sprung", "driver_steers": False}, **changes)
    return FourWheelScenario.from_mapping(mapping)


def _rows(scenario: FourWheelScenario, stepper: str) -> np.ndarray:
    plant = FourWheelPlant(scenario, stepper=stepper)
    rows = []
    while plant.finished is None:
        torque = 2500.0 if (plant.tick // 70) % 2 == 0 else 200.0
        plant.step((torque, 0.7 * torque, 0.5 * torque, 0.3 * torque))
        s, m = plant.state, plant.measure()
        rows.append((*plant._x, *s.normal_load_n, *s.friction, *s.wheel_locked,
                     s.accel_x_m_s2, m.accel_x_m_s2, *m.wheel_speeds_rad_s))
    return np.array(rows)


@pytest.mark.slow
@pytest.mark.parametrize("tyre", ["paper", "burckhardt"])
def test_the_compiled_stepper_equals_python_on_the_sprung_body(tyre: str) -> None:
    scenario = _scenario(tyre=tyre, surface="dry_asphalt/wet_asphalt,snow@9", end_time_s=0.6,
                         grade_pct="2,-5@4:2", accelerometer="mounted",
                         accelerometer_params={"misalignment_rad": 0.01,
                                               "bias_instability_m_s2": 0.02},
                         accel_noise_m_s2=0.05, wheel_speed_noise_rad_s=0.02,
                         driver_steers=True)
    python = _rows(scenario, "python")
    compiled = _rows(scenario, "c")
    assert python.shape[0] == 600
    assert np.max(np.abs(python[:, 2])) > 0.0  # the split road yawed the car
    assert python.tobytes() == compiled.tobytes()


def test_the_body_pitches_at_its_ride_frequency_and_the_front_load_overshoots() -> None:
    scenario = _scenario(surface="dry_asphalt")
    plant = FourWheelPlant(scenario, stepper="c")
    pitch, front = [], []
    for _ in range(1200):
        plant.step((700.0, 700.0, 350.0, 350.0))  # steady braking well below the peak
        pitch.append(plant._x[BODY0 + 2])
        front.append(plant.state.normal_load_n[0])
    theta = np.array(pitch)
    assert theta[-1] < 0.0  # nose down
    settled = float(np.mean(theta[-300:]))
    crossings = np.flatnonzero(np.diff(np.sign(theta[50:] - settled)) != 0)
    period_s = 2.0 * float(np.mean(np.diff(crossings))) * scenario.control_tick_s
    body = plant._body
    assert body is not None and body.pitch_frequency_hz() == pytest.approx(1.5)
    # The whole car's pitch mode (the tyres' forces change with the loads they carry) is within
    # 10 % of the body's.
    assert 1.0 / period_s == pytest.approx(body.pitch_frequency_hz(), rel=0.1)
    # The load comes through the springs: small at first, then beyond where it settles.
    loads = np.array(front)
    static = plant.car.static_load_n[0]
    settled_load = float(np.mean(loads[-300:]))
    assert loads[20] - static < 0.5 * (settled_load - static)
    assert loads.max() > settled_load + 0.1 * (settled_load - static)


def test_rolling_resistance_slows_a_free_rolling_car_by_about_fr_g() -> None:
    speeds = {}
    for body in ("rigid", "sprung"):
        plant = FourWheelPlant(_scenario(body=body), stepper="c")
        for _ in range(1000):
            plant.step((0.0, 0.0, 0.0, 0.0))
        speeds[body] = plant.state.speed_m_s
    extra_decel = (speeds["rigid"] - speeds["sprung"]) / 1.0
    coefficient = FourWheelScenario().suspension_params.rolling_resistance_coefficient
    assert extra_decel == pytest.approx(coefficient * G, rel=0.1)


def test_turning_left_moves_load_to_the_right_wheels() -> None:
    plant = FourWheelPlant(_scenario(), stepper="python")
    x = list(plant._x)
    x[2] = 0.2  # yaw rate to the left: a_y = u·r = 5 m/s²
    loads = evaluate(x, plant._params()).normal_load_n
    assert loads[1] > loads[0] and loads[3] > loads[2]
    body = plant._body
    assert body is not None
    lateral = x[0] * x[2]
    assert loads[1] - loads[0] == pytest.approx(2.0 * body.lateral_transfer_front_kg * lateral)


def test_the_mounted_accelerometer_reads_its_misalignment_and_the_pitch() -> None:
    delta = 0.02
    rolling = {}
    for accelerometer, mounting in (("ideal", {}),
                                    ("mounted", {"misalignment_rad": delta, "lsb_m_s2": 0.001})):
        plant = FourWheelPlant(_scenario(accelerometer=accelerometer, initial_speed_m_s=5.0,
                                         accelerometer_params=mounting), stepper="c")
        plant.step((0.0, 0.0, 0.0, 0.0))
        rolling[accelerometer] = plant.measure().accel_x_m_s2
    # Rolling freely on the flat: the axis tilted by δ sees g·sin δ of gravity more.
    assert rolling["mounted"] - rolling["ideal"] == pytest.approx(G * math.sin(delta),
                                                                    abs=0.002)
    braking = {}
    for accelerometer in ("ideal", "mounted"):
        plant = FourWheelPlant(_scenario(accelerometer=accelerometer,
                                         accelerometer_params={"lsb_m_s2": 0.001}
                                         if accelerometer == "mounted" else {}), stepper="c")
        for _ in range(1000):
            plant.step((700.0, 700.0, 350.0, 350.0))
        braking[accelerometer] = (plant.measure().accel_x_m_s2, plant._x[BODY0 + 2])
    ideal, (mounted, pitch) = braking["ideal"][0], braking["mounted"]
    # Nose down, the axis points into the road: gravity adds g·sin θ of deceleration.
    assert mounted == pytest.approx(ideal + G * math.sin(pitch), abs=0.01)
    assert mounted < ideal - 0.05


def test_the_defaults_are_not_written_and_the_options_round_trip() -> None:
    mapping = FourWheelScenario().to_mapping()
    assert not {"body", "suspension_params", "accelerometer", "accelerometer_params"} & set(
        mapping)
    chosen = _scenario(accelerometer="mounted", accelerometer_params={"misalignment_rad": 0.01})
    again = FourWheelScenario.from_mapping(chosen.to_mapping())
    assert again == chosen
    assert again.to_mapping()["accelerometer_params"] == {"misalignment_rad": 0.01}


@pytest.mark.parametrize("change, words", [
    ({"body": "soft"}, "Expected body among rigid, sprung, but got 'soft'"),
    ({"accelerometer": "mems"}, "Expected accelerometer among ideal, mounted"),
    ({"accelerometer_params": {"noise_m_s2": 1.0}}, "but got unknown ['noise_m_s2']"),
    ({"accelerometer_params": {"misalignment_rad": 0.5}}, "misalignment_rad within"),
    ({"suspension_params": {"ride_damping_ratio": 2.0}}, "ride_damping_ratio"),
    ({"suspension_params": {"spring": 1.0}}, "suspension_params fields among"),
])
def test_a_bad_body_or_accelerometer_is_one_line_naming_it(change: dict[str, object],
                                                           words: str) -> None:
    with pytest.raises(ScenarioError) as info:
        _scenario(**change)
    assert words in str(info.value) and "\n" not in str(info.value)
