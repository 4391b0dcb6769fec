"""The compiled plant stepper equals the Python reference bit for bit, piece by piece and per run.

Two proofs: each C piece (tyre, slip, wheel, body, lock test) against its Python function on
hypothesis-drawn inputs, compared as IEEE bit patterns; and whole runs (every surface, lock and
release cycling, split roads, sensor noise, odd sub-step counts, no lag, a slip floor so small
that locked RK4 stages overshoot below v = 0, random torque sequences), every truth and sensor
value at every tick compared as bit patterns. Also how a plant picks its stepper.
"""

from __future__ import annotations

import math
import os
import struct
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_plant import (
    SURFACES,
    BodyConstants,
    CommandError,
    HydraulicActuator,
    ParameterError,
    PlantParams,
    QuarterCarPlant,
    Scenario,
    SurfaceProfile,
    WheelConstants,
    body_acceleration,
    brake_holds_wheel,
    burckhardt_friction,
    c_stepper,
    locked_slip,
    slip_ratio,
    wheel_angular_acceleration,
)
from abs_plant.c_stepper import STEPPER_ENV, CompiledActuator

P = PlantParams()
WHEEL = WheelConstants.from_params(P, P.normal_force_n)
BODY = BodyConstants.from_params(P)
ALL_SURFACES = list(SURFACES)

TorqueLaw = Callable[[int], float]


@pytest.fixture(scope="module")
def lib() -> Any:
    return c_stepper.load()[1]


def _bits(value: float) -> bytes:
    return struct.pack("<d", value)


# ----- the pieces -------------------------------------------------------------------------

_speeds = st.floats(-2.0, 80.0, allow_nan=False)
_slips = st.one_of(st.floats(0.0, 1.0), st.floats(-1e-3, 1e-3), st.floats(0.0, 1e-12))


@settings(max_examples=400, deadline=None)
@given(slip=_slips, surface=st.sampled_from(ALL_SURFACES))
def test_tyre_law_is_the_same_in_c(lib: Any, slip: float, surface: str) -> None:
    s = SURFACES[surface]
    assert _bits(lib.plant_burckhardt_friction(slip, s.a, s.b, s.c)) == _bits(
        burckhardt_friction(slip, s.a, s.b, s.c))


@settings(max_examples=400, deadline=None)
@given(v=_speeds, w=st.floats(-1.0, 250.0), floor=st.sampled_from([0.5, 0.01, 2.0]))
def test_slips_are_the_same_in_c(lib: Any, v: float, w: float, floor: float) -> None:
    r = P.wheel_radius_m
    assert _bits(lib.plant_slip_ratio(v, w, r, floor)) == _bits(slip_ratio(v, w, r, floor))
    assert _bits(lib.plant_locked_slip(v, floor)) == _bits(locked_slip(v, floor))


@settings(max_examples=400, deadline=None)
@given(mu=st.floats(-0.5, 1.5), v=_speeds, w=st.floats(0.0, 250.0),
       torque=st.floats(0.0, 4000.0))
def test_wheel_and_body_are_the_same_in_c(lib: Any, mu: float, v: float, w: float,
                                          torque: float) -> None:
    assert _bits(lib.plant_wheel_angular_acceleration(
        mu, w, torque, WHEEL.torque_per_friction_rad_s2, WHEEL.viscous_rate_1_s,
        WHEEL.inverse_inertia_1_kg_m2)) == _bits(wheel_angular_acceleration(
            mu, w, torque, WHEEL.torque_per_friction_rad_s2, WHEEL.viscous_rate_1_s,
            WHEEL.inverse_inertia_1_kg_m2))
    assert _bits(lib.plant_body_acceleration(
        mu, v, BODY.gravity_per_friction_m_s2, BODY.drag_per_mass_1_m)) == _bits(
            body_acceleration(mu, v, BODY.gravity_per_friction_m_s2, BODY.drag_per_mass_1_m))


@settings(max_examples=300, deadline=None)
@given(v=_speeds, surface=st.sampled_from(ALL_SURFACES), torque=st.floats(0.0, 4000.0))
def test_lock_test_is_the_same_in_c(lib: Any, v: float, surface: str, torque: float) -> None:
    s = SURFACES[surface]
    ffi = c_stepper.load()[0]
    wheel = ffi.new("plant_wheel_t *", {
        "wheel_radius_m": WHEEL.wheel_radius_m,
        "slip_speed_floor_m_s": WHEEL.slip_speed_floor_m_s,
        "torque_per_friction_rad_s2": WHEEL.torque_per_friction_rad_s2,
        "viscous_rate_1_s": WHEEL.viscous_rate_1_s,
        "inverse_inertia_1_kg_m2": WHEEL.inverse_inertia_1_kg_m2,
        "hold_per_friction_nm": WHEEL.hold_per_friction_nm})
    road = ffi.new("plant_surface_t *", {"a": s.a, "b": s.b, "c": s.c})
    # Right at the threshold, where a different rounding would flip the answer.
    threshold = WHEEL.hold_per_friction_nm * s.locked_friction
    for t in (torque, threshold, math.nextafter(threshold, 0.0), math.nextafter(threshold, 1e9)):
        assert bool(lib.plant_brake_holds_wheel(t, v, wheel, road)) == brake_holds_wheel(
            t, v, WHEEL, s)


_commands = st.lists(
    st.one_of(st.floats(-1e4, 1e4), st.sampled_from([0.0, -0.0, 4000.0, 4000.0000000001])),
    min_size=1, max_size=120)


@settings(max_examples=60, deadline=None)
@given(commands=_commands, substeps=st.integers(1, 13),
       dead_time_s=st.sampled_from([0.0, 0.00105, 0.0143, 0.05]),
       tau_s=st.sampled_from([0.0, 0.002, 0.0143]), gain=st.sampled_from([1.0, 0.7, 2.5]))
def test_actuator_is_the_same_in_c(commands: list[float], substeps: int, dead_time_s: float,
                                   tau_s: float, gain: float) -> None:
    params = PlantParams(hydraulic_dead_time_s=dead_time_s, hydraulic_time_constant_s=tau_s,
                         hydraulic_gain=gain)
    reference = HydraulicActuator(params, 0.001, substeps)
    compiled = CompiledActuator(params, 0.001, substeps)
    assert compiled.lag_ticks == reference.lag_ticks
    for command in commands:
        want, got = reference.advance_tick(command), compiled.advance_tick(command)
        assert [[_bits(t) for t in ts] for ts in got] == [[_bits(t) for t in ts] for ts in want]
        assert _bits(compiled.applied_torque_nm) == _bits(reference.applied_torque_nm)


def test_compiled_plant_refuses_a_bad_command_and_keeps_its_state() -> None:
    plant = QuarterCarPlant(Scenario(), stepper="c")
    plant.step((1000.0,))
    before = _observe(plant)
    for bad in (math.nan, math.inf):
        with pytest.raises(CommandError, match="finite torque_cmd_nm"):
            plant.step((bad,))
    assert _observe(plant) == before and plant.tick == 1
    plant.step((1000.0,))  # and goes on as the reference does
    reference = QuarterCarPlant(Scenario(), stepper="python")
    reference.step((1000.0,))
    reference.step((1000.0,))
    assert _observe(plant) == _observe(reference)


# ----- whole runs -------------------------------------------------------------------------


def _observe(plant: QuarterCarPlant) -> tuple[Any, ...]:
    s, m = plant.state, plant.measure()
    floats = (s.vehicle_speed_m_s, s.wheel_speed_rad_s, s.wheel_speed_m_s, s.distance_m, s.slip,
              s.friction, s.applied_torque_nm, m.wheel_speed_rad_s, m.vehicle_speed_m_s)
    return (*(_bits(f) for f in floats), s.wheel_locked, s.surface_index, plant.finished)


def _run(scenario: Scenario, law: TorqueLaw, stepper: str) -> list[tuple[Any, ...]]:
    plant = QuarterCarPlant(scenario, stepper=stepper)
    assert plant.stepper == stepper
    seen = [_observe(plant)]
    while plant.finished is None:
        plant.step((law(plant.tick),))
        seen.append(_observe(plant))
    return seen


def _assert_same_run(scenario: Scenario, law: TorqueLaw) -> int:
    reference = _run(scenario, law, "python")
    compiled = _run(scenario, law, "c")
    assert len(compiled) == len(reference)
    for tick, (want, got) in enumerate(zip(reference, compiled, strict=True)):
        assert got == want, f"first difference at tick {tick}"
    return len(reference)


def _full_lock(_tick: int) -> float:
    return 4000.0


def _lock_release(tick: int) -> float:
    return 4000.0 if math.sin(2 * math.pi * 5.0 * tick * 1e-3) >= 0.0 else 0.0


def _modulated(tick: int) -> float:
    return 1000.0 + 800.0 * math.sin(2 * math.pi * 10.0 * tick * 1e-3)


def _cases() -> Iterator[tuple[str, Scenario, TorqueLaw]]:
    for name in ALL_SURFACES:
        road = SurfaceProfile.uniform(name)
        yield f"{name}-lock", Scenario(road=road), _full_lock
        yield f"{name}-cycling", Scenario(road=road, end_time_s=1.5), _lock_release
        yield f"{name}-modulated", Scenario(road=road, end_time_s=1.0), _modulated
    yield ("split-road", Scenario(road=SurfaceProfile.parse("dry_asphalt,snow@20,cobblestone@35"),
                                  stop_speed_m_s=0.0, end_time_s=6.0),
           lambda tick: 3000.0 if (tick // 37) % 2 else 800.0)
    yield ("to-rest", Scenario(stop_speed_m_s=0.0, initial_speed_m_s=5.0, end_time_s=2.0),
           _full_lock)
    yield ("noise", Scenario(wheel_speed_noise_rad_s=0.05, vehicle_speed_noise_m_s=0.01,
                             noise_seed=3), lambda tick: 1200.0)
    yield ("tiny-floor-no-lag",
           Scenario(substeps=3, params=PlantParams(slip_speed_floor_m_s=0.01,
                                                   hydraulic_time_constant_s=0.0)),
           lambda tick: 4000.0 * (tick % 50 < 25))


@pytest.mark.slow
@pytest.mark.parametrize(("scenario", "law"), [(s, law) for _, s, law in _cases()],
                         ids=[name for name, _, _ in _cases()])
def test_compiled_run_equals_the_python_run(scenario: Scenario, law: TorqueLaw) -> None:
    assert _assert_same_run(scenario, law) > 100


@pytest.mark.slow
@settings(max_examples=40, deadline=None)
@given(
    segments=st.lists(st.tuples(st.integers(1, 60), st.floats(-1000.0, 6000.0)), min_size=1,
                      max_size=12),
    road=st.lists(st.sampled_from(ALL_SURFACES), min_size=1, max_size=3),
    v0=st.floats(1.5, 30.0),
    substeps=st.sampled_from([1, 2, 10]),
    stop_speed=st.sampled_from([0.0, 1.11]),
)
def test_compiled_run_equals_the_python_run_under_random_torque(
    segments: list[tuple[int, float]], road: list[str], v0: float, substeps: int,
    stop_speed: float,
) -> None:
    schedule = [torque for ticks, torque in segments for _ in range(ticks)]
    profile = SurfaceProfile.from_pairs((3.0 * i, name) for i, name in enumerate(road))
    scenario = Scenario(road=profile, initial_speed_m_s=v0, substeps=substeps,
                        stop_speed_m_s=stop_speed, end_time_s=0.5)
    _assert_same_run(scenario, lambda tick: schedule[tick % len(schedule)])


# ----- choosing the stepper ---------------------------------------------------------------


def test_compiled_is_the_default_and_the_environment_can_choose(
        monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(STEPPER_ENV, raising=False)
    assert QuarterCarPlant(Scenario()).stepper == "c"
    monkeypatch.setenv(STEPPER_ENV, "python")
    assert QuarterCarPlant(Scenario()).stepper == "python"
    assert QuarterCarPlant(Scenario(), stepper="c").stepper == "c"


def test_an_unknown_stepper_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(ParameterError, match=r"among c, python, but got 'fortran'"):
        QuarterCarPlant(Scenario(), stepper="fortran")
    monkeypatch.setenv(STEPPER_ENV, "cobol")
    with pytest.raises(ParameterError, match="but got 'cobol'"):
        QuarterCarPlant(Scenario())


_FALLBACK_PROBE = """
from abs_plant import ParameterError, QuarterCarPlant, Scenario
print(QuarterCarPlant(Scenario()).stepper, QuarterCarPlant(Scenario()).stepper)
try:
    QuarterCarPlant(Scenario(), stepper="c")
except ParameterError as err:
    print("refused:", err)
"""


def test_without_a_compiler_the_plant_falls_back_to_python_and_says_so(tmp_path: Path) -> None:
    # A fresh process, so that nothing is loaded yet: no compiler, an empty build directory.
    env = {**os.environ, "CC": "no-such-compiler", "ABS_PLANT_C_BUILD_DIR": str(tmp_path)}
    env.pop(STEPPER_ENV, None)
    done = subprocess.run([sys.executable, "-c", _FALLBACK_PROBE], env=env, capture_output=True,
                          text=True, check=True, timeout=120)
    lines = done.stdout.splitlines()
    assert lines[0] == "python python"
    assert lines[1].startswith("refused: Expected the compiled plant stepper to build, but: ")
    assert "no-such-compiler" in lines[1]
    # Said once per process, on one line.
    assert done.stderr.count("compiled stepper unavailable") == 1
    assert done.stderr.count("\n") == 1 and "no-such-compiler" in done.stderr
