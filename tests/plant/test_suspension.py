"""The body on its suspension: the front load builds over the first pitch cycle instead of
instantly and settles at the rigid body's transfer, the pitch mode's frequency and damping,
lateral load transfer, rolling resistance; the C counterpart bit for bit."""

from __future__ import annotations

import itertools
import math
import struct
from collections.abc import Sequence
from typing import Any

import numpy as np
import pytest

from abs_plant import c_stepper
from abs_plant.errors import ParameterError
from abs_plant.four_wheel_params import VehicleParams
from abs_plant.integrator import rk4_step
from abs_plant.suspension import (
    SuspensionConstants,
    SuspensionParams,
    derivatives,
    grade_acceleration_m_s2,
    rolling_resistance_torque_nm,
    wheel_loads_n,
)

CAR = VehicleParams()
C = SuspensionConstants.from_vehicle(CAR, SuspensionParams())
H = 1e-4


def _bits(values: Sequence[float]) -> list[bytes]:
    return [struct.pack("<d", v) for v in values]


def _simulate(force_n: float, seconds: float, x0: Sequence[float] = (0.0, 0.0, 0.0, 0.0)
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    x: Sequence[float] = list(x0)
    times, states, loads = [], [], []
    for k in range(round(seconds / H)):
        x = rk4_step(derivatives, k * H, x, H, [force_n], [force_n], [force_n], C)
        times.append((k + 1) * H)
        states.append(list(x))
        loads.append(wheel_loads_n(x, 0.0, C))
    return np.array(times), np.array(states), np.array(loads)


@pytest.mark.slow
def test_front_load_builds_over_the_first_cycle_then_settles_at_the_rigid_transfer() -> None:
    decel = 9.0  # m/s², a hard stop
    force = -CAR.mass_kg * decel
    t, x, loads = _simulate(force, 4.0)
    static = C.static_load_n[0]
    rigid = CAR.load_transfer_kg * decel  # per front wheel, what today's car applies at once
    gained = loads[:, 0] - static
    assert gained[9] < 0.05 * rigid  # 1 ms in: almost nothing yet (rigid: all of it)
    rise = t[int(np.argmax(gained >= 0.9 * rigid))]
    assert 0.05 < rise < 0.4
    assert gained[-1] == pytest.approx(rigid, rel=1e-3)
    overshoot = gained.max() / rigid - 1.0
    assert 0.1 < overshoot < 0.6  # underdamped, ζ ≈ 0.3
    assert x[-1, 2] < 0.0  # nose down
    # Weight is carried whole once settled.
    assert loads[-1].sum() == pytest.approx(CAR.mass_kg * CAR.gravity_m_s2, rel=1e-4)


@pytest.mark.slow
def test_pitch_mode_is_near_one_and_a_half_hertz_and_damped_as_set() -> None:
    f_pitch = C.pitch_frequency_hz()
    assert 1.3 < f_pitch < 1.7
    # A free pitch oscillation: measure its period and decay from the simulated response.
    t, x, _ = _simulate(0.0, 6.0, (0.0, 0.0, 0.02, 0.0))
    pitch = x[:, 2]
    ups = np.flatnonzero((pitch[:-1] < 0.0) & (pitch[1:] >= 0.0))
    period = float(np.mean(np.diff(t[ups])))
    zeta = SuspensionParams().ride_damping_ratio
    assert 1.0 / period == pytest.approx(f_pitch * math.sqrt(1 - zeta**2), rel=0.08)
    peaks = [float(pitch[a:b].max()) for a, b in itertools.pairwise(ups)]
    decrement = math.log(peaks[0] / peaks[1])
    measured = decrement / math.sqrt(4 * math.pi**2 + decrement**2)
    assert measured == pytest.approx(zeta, rel=0.15)


def test_lateral_transfer_moves_load_to_the_outer_wheels_and_keeps_the_sum() -> None:
    x = (0.0, 0.0, 0.0, 0.0)
    ay = 6.0  # turning left
    loads = wheel_loads_n(x, ay, C)
    assert loads[1] > C.static_load_n[1] and loads[0] < C.static_load_n[0]
    assert sum(loads) == pytest.approx(sum(C.static_load_n))
    moment = ((loads[1] - loads[0]) + (loads[3] - loads[2])) * 0.5 * CAR.track_width_m
    assert moment == pytest.approx(CAR.mass_kg * ay * CAR.cog_height_m)
    share = (loads[1] - loads[0]) / ((loads[1] - loads[0]) + (loads[3] - loads[2]))
    assert share == pytest.approx(SuspensionParams().front_roll_stiffness_share)
    assert min(wheel_loads_n(x, 30.0, C)) == 0.0  # a lifted wheel carries nothing


def test_rolling_resistance_is_a_share_of_the_load_and_vanishes_at_rest() -> None:
    p = SuspensionParams()
    load, r = 4000.0, CAR.wheel_radius_m
    full = rolling_resistance_torque_nm(load, 50.0, r, p.rolling_resistance_coefficient,
                                        p.rolling_resistance_speed_m_s)
    assert full == pytest.approx(p.rolling_resistance_coefficient * load * r)
    assert 0.010 <= p.rolling_resistance_coefficient <= 0.015
    assert rolling_resistance_torque_nm(load, 0.0, r, 0.012, 0.1) == 0.0
    assert rolling_resistance_torque_nm(load, -50.0, r, 0.012, 0.1) == -full
    assert grade_acceleration_m_s2(math.atan(0.08), 9.81) == pytest.approx(
        -9.81 * 0.08 / math.sqrt(1 + 0.08**2))
    with pytest.raises(ParameterError, match="ride_damping_ratio within"):
        SuspensionParams(ride_damping_ratio=1.5)


def _c_struct(ffi: Any) -> Any:
    return ffi.new("plant_suspension_t *", {
        name: (list(getattr(C, name)) if name == "static_load_n" else getattr(C, name))
        for name in C.__dataclass_fields__})


def test_suspension_is_the_same_in_c() -> None:
    ffi, lib = c_stepper.load()
    rng = np.random.default_rng(9)
    constants = _c_struct(ffi)
    x: Sequence[float] = [0.0, 0.0, 0.0, 0.0]
    cx = ffi.new("double[4]", [0.0] * 4)
    loads = ffi.new("double[4]")
    force = 0.0
    for k in range(20_000):
        if k % 700 == 0:
            force = float(rng.uniform(-16000.0, 2000.0))
        x = rk4_step(derivatives, k * H, x, H, [force], [force], [force], C)
        lib.plant_suspension_substep(cx, force, k * H, H, constants)
        assert _bits(list(ffi.unpack(cx, 4))) == _bits(x)
        ay = float(rng.uniform(-8, 8))
        lib.plant_suspension_wheel_loads_n(cx, ay, constants, loads)
        assert _bits(list(ffi.unpack(loads, 4))) == _bits(wheel_loads_n(x, ay, C))
    for args in ((4000.0, 0.2, 0.3, 0.012, 0.1), (5000.0, -3.0, 0.3, 0.015, 0.1)):
        assert _bits([lib.plant_rolling_resistance_torque_nm(*args)]) == _bits(
            [rolling_resistance_torque_nm(*args)])
    assert _bits([lib.plant_grade_acceleration_m_s2(0.07, 9.81)]) == _bits(
        [grade_acceleration_m_s2(0.07, 9.81)])
