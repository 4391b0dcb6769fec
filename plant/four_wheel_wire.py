"""The four-wheel car on the wire: what its frames carry, and its entry in the plant's registry.

The car (:class:`~abs_plant.four_wheel_car.FourWheelPlant`) has four corners and no
vehicle-speed sensor: tick k sends, in order, ``DriverBrakeDemand4W`` (the axle demands, every
pedal cycle), ``InertialSensor`` (accelerometer and yaw rate, every inertial cycle),
``WheelSpeeds4W`` and the six ``PlantTruth*`` frames (every truth cycle); only the truth frames
carry the vehicle speed (:class:`FourWheelSignals`). Its trace has the ECU's view in it
(:data:`~abs_plant.four_wheel_trace.ECU_VIEW`), which the bench fills from the bus.
"""

from __future__ import annotations

from collections.abc import Iterator

from abs_dbc import Codec
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_plant.app import value_code
from abs_plant.four_wheel_car import FourWheelPlant
from abs_plant.four_wheel_scenario import (
    CAMPAIGN_FIELDS,
    FOUR_WHEEL,
    FourWheelScenario,
    add_four_wheel_arguments,
    four_wheel_options_given,
    four_wheel_scenario_from_args,
)
from abs_plant.four_wheel_summary import summarize_four_wheel
from abs_plant.four_wheel_trace import ECU_VIEW, FOUR_WHEEL_TRACE_DTYPE, four_wheel_row
from abs_plant.vehicle import VehicleEntry


def worst_cases(scenario: FourWheelScenario) -> Iterator[tuple[str, str, float, str, str]]:
    """The largest value of each of the car's signals a run of ``scenario`` can send, as
    :func:`abs_plant.quarter_car_wire.worst_cases` argues them for the quarter car:
    free-rolling wheel speed v0/r, the truth speed v0, SimTime and the distance of a car that
    never brakes, every pedal breakpoint times the larger pedal share, T_max, the peak friction
    of every surface on either side."""
    v0 = scenario.initial_speed_m_s
    p = scenario.params
    last_time_s = scenario.end_tick * scenario.control_tick_s
    yield ("WheelSpeeds4W", "WheelSpeedFL", v0 / p.wheel_radius_m,
           "the free-rolling wheel speed initial_speed_m_s / params.wheel_radius_m", "")
    yield ("PlantTruthVehicle", "TrueVehicleSpeed", v0, "initial_speed_m_s", "")
    yield ("PlantTruthVehicle", "SimTime4W", last_time_s, "end_time_s (at its last whole tick)",
           "")
    yield ("PlantTruthVehicle", "Distance4W", v0 * last_time_s,
           "the worst-case distance initial_speed_m_s · end_time_s", "")
    share = max(p.pedal_front_share, p.pedal_rear_share)
    for _, demand_nm in scenario.pedal.breakpoints:
        yield ("DriverBrakeDemand4W", "FrontTorqueDemand", demand_nm * share,
               "every pedal demand times the larger pedal share", "")
    yield ("PlantTruthWheelTorque", "AppliedTorqueFL", p.max_brake_torque_nm,
           "params.max_brake_torque_nm", "")
    for road in (scenario.road_left, scenario.road_right):
        for _, surface in road.segments:
            yield ("PlantTruthWheelFriction", "TrueFrictionFL", surface.peak_friction,
                   f"the peak friction of surface {surface.name!r}", "")


class FourWheelSignals:
    """What the four-wheel car's frames carry (:class:`~abs_plant.vehicle.VehicleSignals`)."""

    def __init__(self, codec: Codec, scenario: FourWheelScenario) -> None:
        wire = vehicle_description(FOUR_WHEEL).wire
        self._wheel_speed_signals = wire.signals(wire.message("wheel_speeds"))
        self._surface_codes = {surface.name: value_code(codec, "PlantTruthMotion", "SurfaceFL",
                                                        surface.name)
                               for road in (scenario.road_left, scenario.road_right)
                               for _, surface in road.segments}
        self._run_states = {name: code for code, name in
                            codec.value_table("PlantTruthMotion", "RunState4W").items()}

    def pedal(self, plant: FourWheelPlant) -> dict[str, float]:
        front, rear = plant.axle_demands_nm()
        return {"PedalApplied4W": 1 if front > 0.0 or rear > 0.0 else 0,
                "FrontTorqueDemand": front, "RearTorqueDemand": rear}

    def inertial(self, plant: FourWheelPlant) -> dict[str, float]:
        measurement = plant.measure()
        return {"LongitudinalAccel": measurement.accel_x_m_s2,
                "YawRate": measurement.yaw_rate_rad_s}

    def wheel_speeds(self, plant: FourWheelPlant) -> dict[str, float]:
        return dict(zip(self._wheel_speed_signals, plant.measure().wheel_speeds_rad_s,
                        strict=True))

    def truth(self, plant: FourWheelPlant, run_state: str) -> list[dict[str, float]]:
        s = plant.state
        codes = [self._surface_codes[name] for name in s.surface_name]
        return [
            {"SimTime4W": s.t_s, "Distance4W": s.distance_m, "TrueVehicleSpeed": s.speed_m_s},
            {"TrueYawRate": s.yaw_rate_rad_s, "LateralOffset": s.lateral_offset_m,
             "SteeringWheelAngle": s.steering_wheel_deg,
             "RunState4W": self._run_states[run_state], "SurfaceFL": codes[0],
             "SurfaceFR": codes[1], "SurfaceRL": codes[2], "SurfaceRR": codes[3]},
            _per_wheel("TrueSlip", s.slip),
            _per_wheel("TrueFriction", s.friction),
            _per_wheel("NormalLoad", s.normal_load_n),
            _per_wheel("AppliedTorque", s.applied_torque_nm),
        ]


def _per_wheel(prefix: str, values: tuple[float, float, float, float]) -> dict[str, float]:
    return {f"{prefix}{corner}": value
            for corner, value in zip(("FL", "FR", "RL", "RR"), values, strict=True)}


ENTRY = VehicleEntry(
    name=FOUR_WHEEL, scenario_type=FourWheelScenario,
    scenario_from_args=four_wheel_scenario_from_args,
    worst_cases=worst_cases, model=FourWheelPlant,
    signals=FourWheelSignals, trace_dtype=FOUR_WHEEL_TRACE_DTYPE, trace_row=four_wheel_row,
    summarize=lambda trace, end_reason, scenario: summarize_four_wheel(
        trace, end_reason, scenario.stop_speed_m_s),
    ecu_view=ECU_VIEW, campaign_fields=CAMPAIGN_FIELDS, add_arguments=add_four_wheel_arguments,
    options_given=four_wheel_options_given)
