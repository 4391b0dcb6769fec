"""Physical facts of the hydraulic modulator (abs_plant.hydraulics), on the Python reference.

The figures a braking engineer reads (build and dump gradients, hold, volumes) are measured
here from the model's own response and held to the literature's band or to conservation.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from abs_plant.errors import CommandError, ParameterError
from abs_plant.hydraulics import (
    ACCUMULATOR0,
    MASTER_OUT,
    PUMPED,
    HydraulicModulator,
    master_pressure_pa,
    orifice_flow_m3_s,
    pedal_force_for_pressure_n,
    stiffest_time_constant_s,
)
from abs_plant.hydraulics_figures import gradient_bar_s
from abs_plant.hydraulics_params import BAR_PA, HydraulicParams

P = HydraulicParams()
H = 1e-4  # the plant's default sub-step
SUBSTEPS = 10
OFF = (False, False, False, False)
ON = (True, True, True, True)


def _pressures_over(modulator: HydraulicModulator, n: int, force_n: float,
                    inlet: tuple[bool, ...], outlet: tuple[bool, ...], pump: bool
                    ) -> tuple[np.ndarray, np.ndarray]:
    times, pressures = [], []
    for _ in range(n):
        modulator.substep(force_n, inlet, outlet, pump)
        times.append(modulator.t_s)
        pressures.append(modulator.caliper_pressures_pa())
    return np.array(times), np.array(pressures) / BAR_PA


def test_booster_gives_its_ratio_then_runs_out() -> None:
    below = 100.0
    assert master_pressure_pa(below, P) == pytest.approx(
        below * P.pedal_ratio * P.booster_ratio / P.master_bore_area_m2)
    # Past run-out, one more newton of foot force adds only the pedal ratio's push-rod force.
    runout_foot_n = P.booster_max_assist_n / (P.booster_ratio - 1.0) / P.pedal_ratio
    slope = (master_pressure_pa(runout_foot_n + 20.0, P)
             - master_pressure_pa(runout_foot_n + 10.0, P)) / 10.0
    assert slope == pytest.approx(P.pedal_ratio / P.master_bore_area_m2)
    assert master_pressure_pa(1e6, P) == P.max_master_pressure_pa
    assert master_pressure_pa(0.0, P) == 0.0 and master_pressure_pa(-5.0, P) == 0.0
    for bar in (5.0, 60.0, 100.0, 150.0, 190.0):
        force = pedal_force_for_pressure_n(bar * BAR_PA, P)
        assert master_pressure_pa(force, P) == pytest.approx(bar * BAR_PA, rel=1e-12)


def test_orifice_is_turbulent_far_from_zero_and_linear_near_it() -> None:
    gain, t2 = 1e-9, P.transition_pressure_pa ** 2
    big = 100.0 * BAR_PA
    assert orifice_flow_m3_s(gain, big, t2) == pytest.approx(gain * math.sqrt(big), rel=1e-5)
    assert orifice_flow_m3_s(gain, -big, t2) == -orifice_flow_m3_s(gain, big, t2)
    tiny = 1.0  # Pa
    conductance = orifice_flow_m3_s(gain, tiny, t2) / tiny
    assert conductance == pytest.approx(gain / math.sqrt(P.transition_pressure_pa), rel=1e-9)


def test_stiffest_time_constant_is_many_substeps() -> None:
    assert stiffest_time_constant_s(P) > 5.0 * H


def test_build_gradient_from_atmospheric_is_in_the_literature_band() -> None:
    modulator = HydraulicModulator(P, H)
    force = pedal_force_for_pressure_n(100.0 * BAR_PA, P)
    t, p = _pressures_over(modulator, 3000, force, OFF, OFF, False)
    for channel in range(4):
        gradient = gradient_bar_s(t, p[:, channel], 10.0, 90.0)
        assert 1000.0 <= gradient <= 2000.0, (channel, gradient)
    # The caliper never passes the master pressure it is fed from.
    assert p.max() <= 100.0 * (1 + 1e-12)


def test_dump_gradient_and_the_accumulator_fills_then_the_pump_empties_it() -> None:
    modulator = HydraulicModulator(P, H)
    force = pedal_force_for_pressure_n(100.0 * BAR_PA, P)
    _pressures_over(modulator, 2000, force, OFF, OFF, False)
    t, p = _pressures_over(modulator, 1500, force, ON, ON, False)  # dump, pump off
    for channel in range(4):
        gradient = -gradient_bar_s(t, p[:, channel], 90.0, 10.0)
        assert 1000.0 <= gradient <= 2000.0, (channel, gradient)
    _pressures_over(modulator, 30, force, OFF, OFF, False)  # the outlets close (3 ms)
    held = [modulator.volumes[ACCUMULATOR0 + k] for k in range(2)]
    assert min(held) > 0.5e-6  # the dumped fluid is in the accumulators
    # Pump off: nothing leaves the accumulators while the inlets build again.
    _pressures_over(modulator, 500, force, OFF, OFF, False)
    assert [modulator.volumes[ACCUMULATOR0 + k] for k in range(2)] == pytest.approx(held,
                                                                                      rel=1e-12)
    pumped_before = modulator.volumes[PUMPED]
    _pressures_over(modulator, 9000, force, ON, OFF, True)  # hold, pump on
    emptied = [held[k] - modulator.volumes[ACCUMULATOR0 + k] for k in range(2)]
    assert modulator.volumes[PUMPED] - pumped_before == pytest.approx(sum(emptied), rel=1e-9)
    assert max(modulator.volumes[ACCUMULATOR0 + k] for k in range(2)) < 0.02e-6
    assert min(modulator.volumes[ACCUMULATOR0 + k] for k in range(2)) >= 0.0


@pytest.mark.slow
def test_hold_keeps_the_pressure() -> None:
    modulator = HydraulicModulator(P, H)
    force = pedal_force_for_pressure_n(120.0 * BAR_PA, P)
    _pressures_over(modulator, 400, force, OFF, OFF, False)  # part-way up: about 50 bar
    # Delay + travel: the inlets close fully within 3 ms; then nothing may move.
    _pressures_over(modulator, 30, force, ON, OFF, False)
    before = modulator.caliper_pressures_pa()
    assert 20.0 * BAR_PA < min(before) < 100.0 * BAR_PA
    _pressures_over(modulator, 5000, force, ON, OFF, False)
    assert modulator.caliper_pressures_pa() == before


def test_volume_is_conserved_and_nothing_leaves_the_reservoir_range() -> None:
    rng = np.random.default_rng(20)
    modulator = HydraulicModulator(P, H)
    for _ in range(400):  # ticks of random valve patterns, pedal and pump
        force = float(rng.uniform(0.0, 500.0))
        inlet = [float(v) for v in rng.choice([0.0, 0.0004, 0.001], size=4)]
        outlet = [float(v) for v in rng.choice([0.0, 0.0, 0.0007, 0.001], size=4)]
        modulator.tick(force, inlet, outlet, bool(rng.integers(0, 2)), SUBSTEPS)
        v = modulator.volumes
        stored = sum(v[0:4]) + v[ACCUMULATOR0] + v[ACCUMULATOR0 + 1]
        assert v[MASTER_OUT] == pytest.approx(stored, rel=1e-12, abs=1e-18)
        assert min(v[0:6]) >= 0.0
        assert max(modulator.caliper_pressures_pa()) <= P.max_master_pressure_pa
        assert max(modulator.accumulator_pressures_pa()) <= P.pump_relief_pressure_pa


def test_released_pedal_returns_the_fluid_through_the_bypass_even_with_inlets_closed() -> None:
    modulator = HydraulicModulator(P, H)
    force = pedal_force_for_pressure_n(100.0 * BAR_PA, P)
    _pressures_over(modulator, 2000, force, OFF, OFF, False)
    _, p = _pressures_over(modulator, 10000, 0.0, ON, OFF, False)
    # The one-way valve leaves the cracking pressure (and the slow laminar tail below it).
    assert p[-1].max() < 1.0


def test_brake_torque_from_pressure() -> None:
    modulator = HydraulicModulator(P, H)
    _pressures_over(modulator, 2000, pedal_force_for_pressure_n(100.0 * BAR_PA, P), OFF, OFF,
                    False)
    for channel, (torque, pressure) in enumerate(zip(modulator.brake_torques_nm(),
                                                     modulator.caliper_pressures_pa(),
                                                     strict=True)):
        expected = (pressure * P.caliper_piston_area_m2[channel] * 2.0 * P.pad_friction
                    * P.effective_radius_m[channel])
        assert torque == pytest.approx(expected)
    assert 1500.0 < modulator.brake_torques_nm()[0] < 2000.0  # ~17.5 N·m/bar at 100 bar


def test_valve_delay_and_travel_are_realised() -> None:
    modulator = HydraulicModulator(P, H)
    for j in range(60):
        modulator.substep(0.0, ON, ON, False)
        elapsed = (j + 1) * H
        if elapsed <= modulator.realised_delay_s + 1e-12:
            assert modulator.inlet_open == [1.0] * 4 and modulator.outlet_open == [0.0] * 4
    assert modulator.inlet_open == [0.0] * 4 and modulator.outlet_open == [1.0] * 4
    # Halfway through the travel after the delay the valve is half open.
    modulator = HydraulicModulator(P, H)
    n = modulator.delay_substeps + round(0.5 * P.outlet_travel_s / H)
    for _ in range(n):
        modulator.substep(0.0, OFF, ON, False)
    assert modulator.outlet_open[0] == pytest.approx(0.5)


def test_bad_commands_and_parameters_are_refused() -> None:
    modulator = HydraulicModulator(P, H)
    with pytest.raises(CommandError, match="inlet_on_s"):
        modulator.tick(0.0, [0.0, 0.0, 0.0], [0.0] * 4, False, SUBSTEPS)
    with pytest.raises(CommandError, match="outlet_on_s"):
        modulator.tick(0.0, [0.0] * 4, [0.0, math.nan, 0.0, 0.0], False, SUBSTEPS)
    with pytest.raises(ParameterError, match="inlet_orifice_diameter_m"):
        HydraulicParams(inlet_orifice_diameter_m=(1e-3, 1e-3, 1e-3))  # type: ignore[arg-type]
    with pytest.raises(ParameterError, match="channel_circuit"):
        HydraulicParams(channel_circuit=(0, 1, 2, 0))
    with pytest.raises(ParameterError, match="pump_relief_pressure_pa"):
        HydraulicParams(pump_relief_pressure_pa=100e5)


def test_figures_entry_measures_and_refuses_bad_input_in_one_line(
        capsys: pytest.CaptureFixture[str]) -> None:
    from abs_plant.hydraulics_figures import main

    assert main(["--master-bar", "500"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Expected --master-bar within [20, 190], but got 500" in err
    assert main(["--cycles", "2"]) == 0
    out = capsys.readouterr().out
    assert "build from atmospheric" in out and "pump delivery duty" in out
