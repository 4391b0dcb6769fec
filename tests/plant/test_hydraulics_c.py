"""The compiled hydraulic modulator (plant/c/plant_hydraulics.c) equals the Python reference bit
for bit: every state (volumes, valve openings, motor speed, master pressure) after every
sub-step, over random and scripted command sequences and odd parameters."""

from __future__ import annotations

import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_plant import c_stepper
from abs_plant.hydraulics import CompiledModulator, HydraulicModulator, orifice_flow_m3_s
from abs_plant.hydraulics_params import BAR_PA, HydraulicParams

H = 1e-4


def _bits(values: list[float]) -> list[bytes]:
    return [struct.pack("<d", v) for v in values]


def _snapshot(m: HydraulicModulator | CompiledModulator) -> list[bytes]:
    return _bits(m.volumes + m.inlet_open + m.outlet_open + [m.motor_speed,
                                                               m.master_pressure_pa])


def _compare_ticks(params: HydraulicParams, seed: int, ticks: int, substeps: int) -> None:
    rng = np.random.default_rng(seed)
    reference, compiled = HydraulicModulator(params, H), CompiledModulator(params, H)
    tick_s = substeps * H
    for _ in range(ticks):
        force = float(rng.choice([0.0, float(rng.uniform(0.0, 900.0)), 185.0]))
        inlet = [float(v) for v in rng.choice([0.0, tick_s, float(rng.uniform(0, tick_s))],
                                              size=4)]
        outlet = [float(v) for v in rng.choice([0.0, 0.0, tick_s, float(rng.uniform(0, tick_s))],
                                               size=4)]
        pump = bool(rng.integers(0, 2))
        reference.tick(force, inlet, outlet, pump, substeps)
        compiled.tick(force, inlet, outlet, pump, substeps)
        assert _snapshot(compiled) == _snapshot(reference)


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_ticks_are_the_same_in_c(seed: int) -> None:
    _compare_ticks(HydraulicParams(), seed, 600, 10)


def test_odd_parameters_are_the_same_in_c() -> None:
    odd = HydraulicParams(valve_delay_s=0.0, caliper_pv_exponent=1.7,
                          accumulator_capacity_m3=0.3e-6, booster_ratio=1.0,
                          transition_pressure_pa=0.05 * BAR_PA,
                          channel_circuit=(0, 0, 1, 1))
    _compare_ticks(odd, 7, 400, 7)
    _compare_ticks(HydraulicParams(valve_delay_s=0.0123), 8, 300, 13)


def test_scripted_substeps_are_the_same_in_c() -> None:
    params = HydraulicParams()
    reference, compiled = HydraulicModulator(params, H), CompiledModulator(params, H)
    on, off = [True] * 4, [False] * 4
    script = [(185.0, off, off, False, 1500), (185.0, on, on, True, 400),
              (185.0, on, off, True, 800), (0.0, on, off, False, 900),
              (400.0, [True, False, True, False], [False, True, False, True], True, 700)]
    for force, inlet, outlet, pump, n in script:
        for _ in range(n):
            reference.substep(force, inlet, outlet, pump)
            compiled.substep(force, inlet, outlet, pump)
            assert _snapshot(compiled) == _snapshot(reference)


@settings(max_examples=300, deadline=None)
@given(gain=st.floats(0.0, 1e-7), dp=st.floats(-3e7, 3e7), t2=st.floats(1e6, 1e12))
def test_orifice_law_is_the_same_in_c(gain: float, dp: float, t2: float) -> None:
    lib = c_stepper.load()[1]
    assert _bits([lib.plant_orifice_flow_m3_s(gain, dp, t2)]) == _bits(
        [orifice_flow_m3_s(gain, dp, t2)])
