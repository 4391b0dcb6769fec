"""The C valve control (``ecu/c/abs_valve_control.c``) equals the Python one
(:mod:`abs_ecu.valve_control`) bit for bit: its square root and rate on hypothesis-chosen
inputs, and every tick's command and pressure estimates over random request sequences and
over a closed-loop stop of the hydraulic four-wheel car; and the C app's valve command (its
frames and state) equals the Python app's, closed around the car and on random frame streams."""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_bench.firmware import cdiff
from abs_bench.runs.controllers import ecu_spec
from abs_bench.runs.orchestrate import run_inprocess_logged
from abs_ecu.app import EcuApp
from abs_ecu.c_core import CCoreError, CEcuApp, load_sil
from abs_ecu.c_valve_control import CValveControl
from abs_ecu.core import EcuCore
from abs_ecu.intmath import U64_MAX, isqrt_u64
from abs_ecu.valve_calibration import default_valve_calibration
from abs_ecu.valve_control import ValveCommand, ValveControl, build_rate_mbar
from abs_plant.four_wheel_scenario import FourWheelScenario

FFI, LIB = load_sil("release")
CAL = default_valve_calibration()


@given(st.integers(0, U64_MAX))
def test_isqrt_matches_python(x: int) -> None:
    assert LIB.abs_isqrt_u64(x) == isqrt_u64(x)


@given(st.integers(0, 100), st.booleans(), st.integers(0, 100), st.integers(1, 100),
       st.data())
def test_valve_area_matches_python(opening: int, open_first: bool, steps: int, travel: int,
                                   data: st.DataObject) -> None:
    from abs_ecu.valve_control import valve_area

    opening = min(opening, travel)
    open_steps = data.draw(st.integers(0, steps))
    o = FFI.new("int32_t *", opening)
    area = LIB.abs_valve_area(o, open_first, open_steps, steps, travel)
    assert (area, o[0]) == valve_area(opening, open_first, open_steps, steps, travel)


@given(st.integers(1, 1 << 16), st.integers(0, 250_000), st.integers(0, 250_000),
       st.integers(0, 250_000), st.integers(1, 10_000))
def test_build_rate_matches_python(gain: int, a: int, b: int, p: int, floor: int) -> None:
    assert LIB.abs_valve_build_rate_mbar(gain, a, b, p, floor) == \
        build_rate_mbar(gain, a, b, p, floor)


@given(st.lists(st.integers(0, 250_000), min_size=4, max_size=4))
def test_applied_torques_match_python(pressures: list[int]) -> None:
    python, c = ValveControl(CAL, 1000), CValveControl(CAL, 1000)
    python.pressure_mbar = list(pressures)
    c._state.pressure_mbar[0:4] = pressures
    assert c.applied_torques_dnm() == python.applied_torques_dnm()


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.lists(st.integers(0, 40_000), min_size=4, max_size=4),
                          st.integers(0, 15), st.integers(0, 40_000)),
                min_size=1, max_size=400))
def test_every_tick_matches_python(ticks: list[tuple[list[int], int, int]]) -> None:
    python, c = ValveControl(CAL, 1000), CValveControl(CAL, 1000)
    assert (python.steps, python.run_on_ticks) == (c.steps, c.run_on_ticks)
    for torques, mask, demand in ticks:
        assert c.step(torques, mask, demand) == python.step(torques, mask, demand)
        assert (c.pump_ticks, c.inlet_opening, c.outlet_opening) == \
            (python.pump_ticks, python.inlet_opening, python.outlet_opening)
        assert c.applied_torques_dnm() == python.applied_torques_dnm()


class _Twin(ValveControl):
    """The Python valve control that steps the C one beside it and compares every tick."""

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.c = CValveControl(self.cal, self.steps * self.cal.valve_step_us)
        self.ticks = 0
        self.kinds: set[str] = set()

    def step(self, torque_dnm: Any, controlled_mask: int, front_demand_dnm: int) -> ValveCommand:
        command = super().step(torque_dnm, controlled_mask, front_demand_dnm)
        assert self.c.step(torque_dnm, controlled_mask, front_demand_dnm) == command, self.ticks
        assert self.c.applied_torques_dnm() == self.applied_torques_dnm(), self.ticks
        self.kinds.update("dump" if o else ("hold" if i == self.steps else "build")
                          for i, o in zip(command.inlet_on, command.outlet_on, strict=True))
        self.ticks += 1
        return command


@pytest.mark.slow
def test_every_tick_of_a_hydraulic_stop_matches_python(tmp_path: Any) -> None:
    scenario = FourWheelScenario.from_mapping({
        "surface": "wet_asphalt,snow@10", "end_time_s": 2.0, "initial_speed_m_s": 20.0,
        "actuator": "hydraulic"})
    spec = ecu_spec("flc-vzlc", vehicle="four-wheel", actuator="hydraulic")
    assert spec is not None
    twins: list[_Twin] = []

    def make_app(tick_s: float) -> Any:
        app = spec.make_app(tick_s)
        app.valves = _Twin(app.valves.cal, round(tick_s * 1e6))
        twins.append(app.valves)
        return app

    run_inprocess_logged(scenario, dataclasses.replace(spec, make_app=make_app),
                         tmp_path / "bus.log")
    assert twins and twins[0].ticks > 1000
    assert twins[0].kinds == {"build", "hold", "dump"}  # every decision was compared


# -- the C app's valve command (abs_app_use_valves) -------------------------------------------


@pytest.mark.slow
def test_the_c_app_commands_the_valves_as_the_python_app() -> None:
    """Closed around the hydraulic car: every frame either app sends (ValveCmd4W before each
    BrakeTorqueCmd4W) and every state field, the valve control's included, at every tick; the
    closed loop with the C app gives the same trace."""
    scenario = FourWheelScenario.from_mapping({
        "surface": "dry_asphalt,snow@8", "end_time_s": 1.5, "initial_speed_m_s": 15.0,
        "pedal": "0@0,0@0.2,4000@0.2", "wheel_speed_noise_rad_s": 0.02, "noise_seed": 4,
        "actuator": "hydraulic"})
    _events, ticks, mismatch, same_trace = cdiff.closed_loop(
        scenario, "flc-vzlc", valves=CAL, vehicle="four-wheel")
    assert mismatch is None, mismatch.describe()
    assert ticks == 1500 and same_trace


@pytest.mark.slow
def test_the_c_app_commands_the_valves_on_random_frame_streams() -> None:
    """Corrupt, short and missing frames, silences and hellos: the valve control steps on every
    tick (answered or not) alike, its command goes out with the same counter."""
    options: dict[str, Any] = {"controller": "flc-vzlc", "vehicle": "four-wheel"}
    python = EcuApp(EcuCore(**options), valves=ValveControl(CAL, 1000))
    c = CEcuApp(**options, valves=CAL)
    events = cdiff.random_four_wheel_events(5, 2000, cdiff.FourWheelStreamMix())
    _count, ticks, mismatch = cdiff.compare_apps(events, python, c)
    assert mismatch is None, mismatch.describe()
    assert ticks > 1900
    assert any(c.snapshot()[f"valves.pressure_mbar[{i}]"] for i in range(4))  # it braked


def test_the_c_app_refuses_valves_where_the_wire_has_none() -> None:
    with pytest.raises(CCoreError, match="valve command"):
        CEcuApp(vehicle="quarter-car", valves=CAL)
    with pytest.raises(CCoreError, match="valve command"):
        CEcuApp(vehicle="four-wheel", tick_us=2000, valves=CAL)  # 20 steps: beyond the wire's
