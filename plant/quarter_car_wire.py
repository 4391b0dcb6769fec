"""The quarter car on the wire: what its frames carry, and its entry in the plant's registry.

The paper's car (:class:`~abs_plant.quarter_car.QuarterCarPlant`) is one corner, the wheel, with
a measured vehicle speed: ``WheelSpeed`` carries the wheel's ω and the speed v, the pedal frame
the driver's demand, and two truth frames the kinematics and the tyre
(:class:`QuarterCarSignals`); :func:`worst_cases` says what a scenario can make them carry.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from abs_dbc import Codec
from abs_plant.app import value_code
from abs_plant.cli_args import scenario_from_args
from abs_plant.quarter_car import QuarterCarPlant
from abs_plant.scenario import Scenario
from abs_plant.summary import summarize
from abs_plant.trace import TRACE_DTYPE, quarter_car_row
from abs_plant.vehicle import VehicleEntry


def surface_code(codec: Codec, surface_name: str) -> int:
    """A surface's code on the wire: its name in the DBC's ``Surface`` value table.

    Raises
    ------
    ScenarioError
        The DBC's table has no such surface.
    """
    return value_code(codec, "PlantTruthKinematics", "Surface", surface_name)


def worst_cases(scenario: Scenario) -> Iterator[tuple[str, str, float, str, str]]:
    """The largest value of each of the quarter car's signals a run of ``scenario`` can send
    (:func:`abs_plant.app.check_scenario_fits_the_wire` holds each to its signal's range).

    * SimTime: the last truth frame's time, ``end_tick · tick`` (≥ ``end_time_s``);
    * Distance: ``v0 · end_tick · tick``, as if the car never braked (it only slows down);
    * VehicleSpeed: v0 (braking and drag only slow the car);
    * WheelAngularSpeed: ``v0 / r``: the tyre force never drives the wheel past free rolling
      at the car's speed. Sensor noise on top of either speed saturates at the wire's range
      (:class:`~abs_plant.app.PlantApp`), as a sensor's output stage does;
    * PedalTorqueDemand: every pedal breakpoint (the profile interpolates between them);
    * AppliedTorque: T_max (the actuator holds 0 ≤ T_b ≤ T_max);
    * Friction: the peak μ of each surface on the road.
    """
    v0 = scenario.initial_speed_m_s
    last_time_s = scenario.end_tick * scenario.control_tick_s
    yield ("WheelSpeed", "VehicleSpeed", v0, "initial_speed_m_s", "")
    yield ("WheelSpeed", "WheelAngularSpeed", v0 / scenario.params.wheel_radius_m,
           "the free-rolling wheel speed initial_speed_m_s / params.wheel_radius_m", "")
    yield ("PlantTruthKinematics", "SimTime", last_time_s, "end_time_s (at its last whole tick)",
           "")
    yield ("PlantTruthKinematics", "Distance", v0 * last_time_s,
           "the worst-case distance initial_speed_m_s · end_time_s",
           "; the worst case is a car that never brakes: shorten end_time_s")
    for _, demand_nm in scenario.pedal.breakpoints:
        yield ("DriverBrakeDemand", "PedalTorqueDemand", demand_nm, "every pedal demand", "")
    yield ("PlantTruthTyre", "AppliedTorque", scenario.params.max_brake_torque_nm,
           "params.max_brake_torque_nm", "")
    for _, surface in scenario.road.segments:
        yield ("PlantTruthTyre", "Friction", surface.peak_friction,
               f"the peak friction of surface {surface.name!r}", "")


class QuarterCarSignals:
    """What the quarter car's frames carry (:class:`~abs_plant.vehicle.VehicleSignals`)."""

    def __init__(self, codec: Codec, scenario: Scenario) -> None:
        self._surface_codes = {surface.name: surface_code(codec, surface.name)
                               for _, surface in scenario.road.segments}
        self._run_states = {name: code for code, name in
                            codec.value_table("PlantTruthKinematics", "RunState").items()}

    def pedal(self, plant: QuarterCarPlant) -> dict[str, float]:
        demand = plant.pedal_demand_nm()
        return {"PedalApplied": 1 if demand > 0.0 else 0, "PedalTorqueDemand": demand}

    def inertial(self, plant: QuarterCarPlant) -> dict[str, float]:
        return {}  # the quarter car measures its speed: it has no inertial sensor

    def wheel_speeds(self, plant: QuarterCarPlant) -> dict[str, float]:
        measurement = plant.measure()
        return {"WheelAngularSpeed": measurement.wheel_speed_rad_s,
                "VehicleSpeed": measurement.vehicle_speed_m_s}

    def truth(self, plant: QuarterCarPlant, run_state: str) -> list[dict[str, float]]:
        state = plant.state
        return [
            {"SimTime": state.t_s, "Distance": state.distance_m,
             "Surface": self._surface_codes[state.surface_name],
             "RunState": self._run_states[run_state]},
            {"TrueSlip": state.slip, "AppliedTorque": state.applied_torque_nm,
             "Friction": state.friction, "VehicleDecel": plant.decel_m_s2},
        ]


def _summarize(trace: Any, end_reason: Any, scenario: Scenario) -> dict[str, Any]:
    return summarize(trace, end_reason, scenario.stop_speed_m_s)


ENTRY = VehicleEntry(
    name=Scenario.vehicle, scenario_type=Scenario, scenario_from_args=scenario_from_args,
    worst_cases=worst_cases, model=QuarterCarPlant,
    signals=QuarterCarSignals, trace_dtype=TRACE_DTYPE, trace_row=quarter_car_row,
    summarize=_summarize)
