"""The valve control (:mod:`abs_ecu.valve_control`): its decisions, its integer square root,
its calibration derived from the modulator's data, and its pressure model against the plant's
hydraulic modulator driven by its own commands."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import given
from hypothesis import strategies as st

from abs_bench.generators.valve_calibration import derive
from abs_ecu.errors import ConfigurationError, FixedPointDomainError
from abs_ecu.intmath import U64_MAX, isqrt_u64
from abs_ecu.valve_calibration import ValveCalibration, default_valve_calibration
from abs_ecu.valve_control import ValveControl, build_rate_mbar
from abs_plant.hydraulics import HydraulicModulator, pedal_force_for_pressure_n
from abs_plant.hydraulics_params import BAR_PA, HydraulicParams

CAL = default_valve_calibration()
STEPS = 10


@given(st.integers(min_value=0, max_value=U64_MAX))
def test_isqrt_u64_is_the_floor_square_root(x: int) -> None:
    assert isqrt_u64(x) == math.isqrt(x)


def test_isqrt_u64_at_its_edges_and_outside() -> None:
    for x in (0, 1, 2, 3, 4, (1 << 32) - 1, 1 << 62, U64_MAX):
        assert isqrt_u64(x) == math.isqrt(x)
    for bad in (-1, U64_MAX + 1):
        with pytest.raises(FixedPointDomainError, match="Expected x within"):
            isqrt_u64(bad)


def test_the_packaged_calibration_is_derived_from_the_modulator_data() -> None:
    assert derive(HydraulicParams()) == CAL


def test_a_bad_calibration_or_tick_is_refused_in_one_line() -> None:
    with pytest.raises(ConfigurationError, match="Expected build_gain_q20 within"):
        ValveCalibration(build_gain_q20=(0, 1, 1, 1))
    with pytest.raises(ConfigurationError, match="valve steps, at most 100, but got 1050"):
        ValveControl(CAL, 1050)


def test_a_channel_not_under_control_leaves_its_valves_de_energised() -> None:
    valves = ValveControl(CAL, 1000)
    demand = 20000  # 2000 N·m per front wheel
    master = valves.master_mbar(demand)
    for _ in range(300):
        command = valves.step((demand,) * 4, 0, demand)
        assert command.inlet_on == (0,) * 4 and command.outlet_on == (0,) * 4
        assert command.pump == 0
    # The estimate has followed the master cylinder up, and not beyond it.
    assert command.pressure_mbar[0] == master
    assert 0 < command.pressure_mbar[2] <= master


def test_a_channel_under_control_builds_holds_and_dumps_toward_its_target() -> None:
    valves = ValveControl(CAL, 1000)
    demand = 20000
    for _ in range(300):
        valves.step((demand,) * 4, 0, demand)
    full = valves.pressure_mbar[0]
    # Ask for half the pressure on FL: the outlet opens, the inlet closes.
    command = valves.step((demand // 2, demand, demand, demand), 0b0001, demand)
    assert command.inlet_on[0] == STEPS and command.outlet_on[0] > 0
    assert command.pressure_mbar[0] < full
    assert command.pump == 1
    for _ in range(50):
        command = valves.step((demand // 2, demand, demand, demand), 0b0001, demand)
    target = (demand // 2 * CAL.mbar_per_dnm_q10[0] + 512) >> 10
    assert abs(command.pressure_mbar[0] - target) <= CAL.hold_band_mbar
    assert command.inlet_on[0] == STEPS and command.outlet_on[0] == 0  # holding
    # Back to the full demand: the inlet opens for part or all of the tick.
    command = valves.step((demand,) * 4, 0b0001, demand)
    assert command.inlet_on[0] < STEPS and command.outlet_on[0] == 0
    # The other channels never left the driver's brake.
    assert command.inlet_on[1:] == (0, 0, 0)


def test_the_pump_runs_on_after_the_last_controlled_tick() -> None:
    valves = ValveControl(CAL, 1000)
    valves.step((0,) * 4, 0b1000, 0)
    pumped = [valves.step((0,) * 4, 0, 0).pump for _ in range(valves.run_on_ticks + 5)]
    assert pumped.count(1) == valves.run_on_ticks - 1
    assert pumped[-1] == 0


def test_build_rate_is_zero_without_a_pressure_drop_and_grows_with_it() -> None:
    assert build_rate_mbar(CAL.build_gain_q20[0], 50000, 50000, 50000, CAL.floor_mbar) == 0
    rates = [build_rate_mbar(CAL.build_gain_q20[0], 50000, 50000 + d, 50000, CAL.floor_mbar)
             for d in (1000, 10000, 100000)]
    assert rates == sorted(rates) and rates[0] > 0


def test_the_pressure_model_tracks_the_modulator_it_commands() -> None:
    """The estimate against the modulator the commands drive (its valve delays and travel,
    orifice law and accumulator, which the model only approximates): a stop's worth of
    torque requests that build, hold and dump."""
    params = HydraulicParams()
    modulator = HydraulicModulator(params, 1e-4)
    valves = ValveControl(CAL, 1000)
    demand_dnm = 20000
    master_pa = demand_dnm / 10.0 / params.torque_per_pressure_nm_pa[0]
    force = pedal_force_for_pressure_n(master_pa, params)
    errors_bar = []
    for tick in range(1200):
        phase = (tick // 100) % 4
        request = (demand_dnm, demand_dnm // 2, demand_dnm // 4, demand_dnm // 2)[phase]
        active = 0 if tick < 300 else 0b1111
        command = valves.step((request,) * 4, active, demand_dnm)
        modulator.tick(force, [n * 1e-4 for n in command.inlet_on],
                       [n * 1e-4 for n in command.outlet_on], bool(command.pump), STEPS)
        if tick % 100 == 99:  # the end of each phase, once the valves have settled
            real = modulator.caliper_pressures_pa()
            errors_bar.extend(abs(e / 1000.0 - r / BAR_PA)
                              for e, r in zip(command.pressure_mbar, real, strict=True))
    print(f"pressure model error at phase ends: max {max(errors_bar):.2f} bar")
    assert max(errors_bar) < 3.0, errors_bar


def test_the_applied_torques_are_the_pressures_over_the_torque_gain() -> None:
    valves = ValveControl(CAL, 1000)
    valves.pressure_mbar = [0, 5847, 100_000, CAL.max_mbar]
    gains = CAL.mbar_per_dnm_q10
    assert valves.applied_torques_dnm() == (0, 1024, round(100_000 * 1024 / gains[2]),
                                            round(CAL.max_mbar * 1024 / gains[3]))


@pytest.mark.slow
@pytest.mark.parametrize("core", ["python", "c"])
def test_the_torque_balance_reads_the_pressure_models_torque(core: str) -> None:
    """On the hydraulic car the four-wheel ECU's torque balance takes each wheel's applied
    torque from the valve control's pressure model, not from its actuator model of the
    commands (a torque channel's dead time and lag): at every tick of a wet-asphalt stop, on
    either core, the model's torque is the pressure model's. With the lagging model the two
    parted by up to 540 N·m at a re-entry, and the entry classified the wrong road."""
    from abs_bench.runs.controllers import ecu_spec
    from abs_bench.runs.inprocess import run_inprocess
    from abs_plant.four_wheel_scenario import FourWheelScenario

    scenario = FourWheelScenario.from_mapping({
        "surface": "wet_asphalt", "end_time_s": 0.8, "initial_speed_m_s": 14.0,
        "pedal": "0@0,0@0.1,4000@0.1", "actuator": "hydraulic"})
    spec = ecu_spec("flc-vzlc", core, vehicle="four-wheel", actuator="hydraulic")
    assert spec is not None
    apps: list[Any] = []

    def make_app(tick_s: float) -> Any:
        apps.append(spec.make_app(tick_s))
        return apps[-1]

    parted: list[int] = []
    compared = [0]

    def on_tick(_reached: object) -> None:
        snap = apps[0].snapshot()
        for i in range(4):
            q = CAL.mbar_per_dnm_q10[i]
            pressure = snap[f"valves.pressure_mbar[{i}]"]
            modelled = snap[f"core.state.observer.torque_balance.actuators[{i}].torque_q8"]
            if pressure > 0:
                compared[0] += 1
                if modelled != ((pressure << 10) + (q >> 1)) // q << 8:
                    parted.append(i)

    run_inprocess(scenario, make_app(scenario.control_tick_s), on_tick=on_tick, loop="python")
    assert compared[0] > 4 * 500  # the brake applied for most of the stop
    assert parted == []
