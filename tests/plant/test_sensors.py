"""The sensors' physical facts (tone-wheel quantisation and faults, the accelerometer's pitch,
grade, misalignment, drift and LSB, grade profiles parsed like surfaces) and their C
counterparts bit for bit."""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_plant import c_stepper
from abs_plant.accelerometer import Accelerometer, AccelerometerParams, specific_force_m_s2
from abs_plant.errors import ParameterError
from abs_plant.grade import GradeProfile
from abs_plant.tone_wheel import (
    STATUS_OPEN_CIRCUIT,
    EdgeSpeedometer,
    ToneWheel,
    ToneWheelParams,
)

TICK = 1e-3
G = 9.81


def _bits(value: float) -> bytes:
    return struct.pack("<d", value)


def _spin(wheel: ToneWheel, speed: EdgeSpeedometer, omega_rad_s: float, ticks: int,
          start_tick: int = 0) -> list[float]:
    out = []
    for k in range(start_tick + 1, start_tick + ticks + 1):
        wheel.advance(wheel.angle_rad + omega_rad_s * TICK, k * TICK)
        out.append(speed.update(wheel.reading(), k * TICK))
    return out


# ----- tone wheel ---------------------------------------------------------------------------

@pytest.mark.parametrize("omega_rad_s", [100.0, 30.0, 8.0])
def test_edge_speed_is_exact_but_for_the_timer_and_coarse_at_low_speed(omega_rad_s: float
                                                                        ) -> None:
    p = ToneWheelParams()
    wheel, speed = ToneWheel(p), EdgeSpeedometer(p)
    estimates = np.array(_spin(wheel, speed, omega_rad_s, 400)[50:])
    period_s = p.tooth_pitch_rad / omega_rad_s
    # One timer count of error in a period of period_s: relative error ≤ resolution/period.
    bound = p.timer_resolution_s / period_s * 1.01
    assert np.max(np.abs(estimates / omega_rad_s - 1.0)) <= bound
    # Edges per tick: below one edge per tick most ticks bring nothing new (a held value).
    edges_per_tick = omega_rad_s * TICK / p.tooth_pitch_rad
    assert wheel.edge_count == pytest.approx(400 * edges_per_tick, abs=1.0)


def test_no_speed_below_the_timeout_speed_and_below_the_amplitude_threshold() -> None:
    p = ToneWheelParams()
    slowest = p.tooth_pitch_rad / 0.05
    wheel, speed = ToneWheel(p), EdgeSpeedometer(p, timeout_s=0.05)
    assert _spin(wheel, speed, 0.8 * slowest, 1000)[-1] == 0.0
    # Above the timeout speed but below the amplitude threshold: no edges at all.
    weak = 0.9 * p.lowest_detected_speed_rad_s(p.nominal_air_gap_m)
    wheel = ToneWheel(p)
    _spin(wheel, EdgeSpeedometer(p), weak, 500)
    assert wheel.edge_count == 0
    strong = 1.1 * p.lowest_detected_speed_rad_s(p.nominal_air_gap_m)
    wheel = ToneWheel(p)
    _spin(wheel, EdgeSpeedometer(p), strong, 500)
    assert wheel.edge_count > 0


def test_a_wider_air_gap_loses_the_signal_at_a_higher_speed() -> None:
    p = ToneWheelParams()
    nominal = p.lowest_detected_speed_rad_s(p.nominal_air_gap_m)
    wide = p.lowest_detected_speed_rad_s(1.5e-3)
    assert wide > 4.0 * nominal
    wheel, speed = ToneWheel(p), EdgeSpeedometer(p)
    omega = 0.5 * (nominal + wide)
    assert _spin(wheel, speed, omega, 200)[-1] == pytest.approx(omega, rel=1e-3)
    wheel.set_faults(air_gap_m=1.5e-3)
    counted = wheel.edge_count
    assert _spin(wheel, speed, omega, 200, 200)[-1] == 0.0
    assert wheel.edge_count == counted


def test_a_missing_tooth_doubles_one_period_per_revolution() -> None:
    p = ToneWheelParams()
    wheel, speed = ToneWheel(p), EdgeSpeedometer(p)
    wheel.set_faults(missing_tooth=5)
    omega = 20.0  # below one edge per tick: each new edge is measured alone
    estimates = np.array(_spin(wheel, speed, omega, 3000)[100:])
    revolutions = 2900 * TICK * omega / (2 * math.pi)
    dips = np.flatnonzero(np.diff((estimates < 0.75 * omega).astype(int)) == 1)
    assert len(dips) == pytest.approx(revolutions, abs=1.0)
    assert estimates.min() == pytest.approx(0.5 * omega, rel=1e-3)


def test_open_circuit_is_reported_and_gives_no_edges() -> None:
    p = ToneWheelParams()
    wheel, speed = ToneWheel(p), EdgeSpeedometer(p)
    _spin(wheel, speed, 50.0, 100)
    wheel.set_faults(open_circuit=True)
    counted = wheel.edge_count
    assert _spin(wheel, speed, 50.0, 10, 100)[-1] == 0.0
    assert wheel.reading().status == STATUS_OPEN_CIRCUIT and wheel.edge_count == counted
    with pytest.raises(ParameterError, match="missing_tooth within"):
        wheel.set_faults(missing_tooth=48)


def _c_wheel(ffi: Any, p: ToneWheelParams) -> Any:
    return ffi.new("plant_tone_wheel_t *", {
        "teeth": p.teeth, "tooth_pitch_rad": p.tooth_pitch_rad,
        "timer_resolution_s": p.timer_resolution_s,
        "sensitivity_mv_per_rad_s": p.sensitivity_mv_per_rad_s, "threshold_mv": p.threshold_mv,
        "nominal_air_gap_m": p.nominal_air_gap_m, "gap_decay_m": p.gap_decay_m,
        "air_gap_m": p.nominal_air_gap_m, "missing_tooth": -1, "open_circuit": False,
        "angle_rad": 0.0, "t_s": 0.0, "edge_count": 0, "last_edge_timer": -1})


@pytest.mark.parametrize("seed", [3, 4])
def test_tone_wheel_is_the_same_in_c(seed: int) -> None:
    ffi, lib = c_stepper.load()
    rng = np.random.default_rng(seed)
    p = ToneWheelParams(teeth=int(rng.choice([43, 48])))
    py, c = ToneWheel(p), _c_wheel(ffi, p)
    omega, angle = 90.0, 0.0
    for k in range(1, 4001):
        if k % 500 == 0:  # faults switched on and off mid-run
            gap = float(rng.choice([0.8e-3, 1.4e-3]))
            tooth = int(rng.integers(-1, p.teeth))
            cut = bool(rng.integers(0, 4) == 0)
            py.set_faults(air_gap_m=gap, missing_tooth=tooth, open_circuit=cut)
            c.air_gap_m, c.missing_tooth, c.open_circuit = gap, tooth, cut
        omega = max(0.0, omega + float(rng.normal(-0.02, 1.0)))
        angle = angle + omega * TICK / 10 * float(rng.uniform(5, 15))
        py.advance(angle, k * TICK)
        lib.plant_tone_wheel_advance(c, angle, k * TICK)
        assert (int(c.edge_count), int(c.last_edge_timer)) == (py.edge_count,
                                                               py.last_edge_timer)


# ----- accelerometer ------------------------------------------------------------------------

def test_at_rest_on_a_grade_it_reads_gravitys_share() -> None:
    sensor = Accelerometer(AccelerometerParams(lsb_m_s2=1e-6), TICK)
    grade = GradeProfile.parse("0.5").angle_rad_at(0.0)
    reading = sensor.sample(0.0, 0.0, grade, 0.0, 0.0, 0.0)
    assert reading == pytest.approx(G * math.sin(math.atan(0.005)), abs=1e-6)
    assert reading == pytest.approx(0.049, abs=0.001)  # issue 21's +0.05 m/s² offset


def test_pitch_and_misalignment_add_gravity_and_braking_reads_deeper() -> None:
    braking = -8.0
    nose_down = -0.02  # rad
    f = specific_force_m_s2(braking, 0.0, 0.0, nose_down, G)
    assert f == pytest.approx(braking * math.cos(nose_down) + G * math.sin(nose_down))
    assert f < braking
    sensor = Accelerometer(AccelerometerParams(misalignment_rad=0.01, lsb_m_s2=1e-9), TICK)
    assert sensor.sample(0.0, 0.0, 0.0, 0.0, 0.0, 0.0) == pytest.approx(G * math.sin(0.01),
                                                                       abs=1e-9)


def test_bias_drifts_as_its_model_says() -> None:
    rng = np.random.default_rng(21)
    ramp = Accelerometer(AccelerometerParams(bias_drift_m_s3=0.01, lsb_m_s2=1e-9), TICK)
    for _ in range(10_000):
        last = ramp.sample(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert last == pytest.approx(0.1, abs=1e-6)  # 0.01 m/s³ over 10 s
    p = AccelerometerParams(bias_instability_m_s2=0.05, bias_correlation_s=0.5, lsb_m_s2=1e-9)
    walker = Accelerometer(p, TICK)
    biases = []
    for _ in range(200_000):
        walker.sample(0.0, 0.0, 0.0, 0.0, float(rng.standard_normal()), 0.0)
        biases.append(walker.bias_m_s2)
    b = np.array(biases[5000:])
    assert float(np.std(b)) == pytest.approx(0.05, rel=0.15)
    lag = round(p.bias_correlation_s / TICK)
    correlation = float(np.corrcoef(b[:-lag], b[lag:])[0, 1])
    assert correlation == pytest.approx(math.exp(-1.0), abs=0.12)


def test_output_is_quantised_and_clipped() -> None:
    sensor = Accelerometer(AccelerometerParams(), TICK)
    value = sensor.sample(-3.14159, 0.0, 0.0, 0.0, 0.0, 0.0)
    assert value == pytest.approx(-3.14) and round(value / 0.01) * 0.01 == value
    assert sensor.sample(-40.0, 0.0, 0.0, 0.0, 0.0, 0.0) == pytest.approx(-19.62)
    with pytest.raises(ParameterError, match="misalignment_rad within"):
        AccelerometerParams(misalignment_rad=0.5)


@settings(max_examples=80, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_accelerometer_is_the_same_in_c(seed: int) -> None:
    ffi, lib = c_stepper.load()
    rng = np.random.default_rng(seed)
    p = AccelerometerParams(initial_bias_m_s2=float(rng.uniform(-0.3, 0.3)),
                            bias_drift_m_s3=float(rng.uniform(-0.01, 0.01)),
                            bias_instability_m_s2=0.02, bias_correlation_s=3.0,
                            noise_m_s2=0.05, misalignment_rad=float(rng.uniform(-0.05, 0.05)))
    py = Accelerometer(p, TICK)
    c = ffi.new("plant_accelerometer_t *", {
        "initial_bias_m_s2": p.initial_bias_m_s2, "bias_drift_m_s3": p.bias_drift_m_s3,
        "noise_m_s2": p.noise_m_s2, "misalignment_rad": p.misalignment_rad,
        "lsb_m_s2": p.lsb_m_s2, "range_m_s2": p.range_m_s2, "gravity_m_s2": p.gravity_m_s2,
        "sample_s": py.sample_s, "bias_decay": py.bias_decay, "bias_kick": py.bias_kick,
        "markov_bias_m_s2": 0.0, "samples": 0})
    for _ in range(200):
        args = (float(rng.uniform(-12, 3)), float(rng.uniform(-1, 1)),
                float(rng.uniform(-0.08, 0.08)), float(rng.uniform(-0.03, 0.03)),
                float(rng.standard_normal()), float(rng.standard_normal()))
        assert _bits(lib.plant_accelerometer_sample(c, *args)) == _bits(py.sample(*args))


# ----- grade profiles -----------------------------------------------------------------------

def test_grade_profiles_parse_round_trip_and_interpolate() -> None:
    profile = GradeProfile.parse("0, 8@50, -3@120:20")
    assert GradeProfile.parse(profile.to_string()) == profile
    assert profile.grade_pct_at(10.0) == 0.0
    assert profile.grade_pct_at(50.0) == 8.0 and profile.grade_pct_at(119.9) == 8.0
    assert profile.grade_pct_at(130.0) == pytest.approx(2.5)  # halfway down the ramp
    assert profile.grade_pct_at(500.0) == -3.0
    assert profile.angle_rad_at(60.0) == pytest.approx(math.atan(0.08))


@pytest.mark.parametrize("text, match", [
    ("0@0,8@50", "first grade"), ("0,8", "pct@distance_m"), ("0,8@x", "distance in metres"),
    ("0,8@50,2@40", "strictly increasing"), ("0,40@50", "within"),
    ("0,8@50:80,2@100", "ramp from 50.0 m"), ("0,8@50:-1", "ramp >= 0"), ("zero", "grade in per"),
    ("0,8@inf", "finite"),
])
def test_bad_grade_profiles_are_refused_in_one_line(text: str, match: str) -> None:
    with pytest.raises(ParameterError, match=match):
        GradeProfile.parse(text)


@settings(max_examples=300, deadline=None)
@given(distance=st.floats(-5.0, 300.0))
def test_grade_lookup_is_the_same_in_c(distance: float) -> None:
    lib = c_stepper.load()[1]
    profile = GradeProfile.parse("1.5,8@50:10,-3@120:20,0@200")
    s = profile.segments
    got = lib.plant_grade_pct_at(distance, [x.start_m for x in s], [x.grade_pct for x in s],
                                 [x.ramp_m for x in s], len(s))
    assert _bits(got) == _bits(profile.grade_pct_at(distance))
