"""The four-wheel plant's side of the bus protocol: frames out, frames in, one tick at a time.

:class:`FourWheelPlantApp` wraps :class:`~abs_plant.four_wheel_car.FourWheelPlant` with the DBC
contract's four-wheel messages, as :class:`abs_plant.app.PlantApp` does the quarter car; it is a
:class:`abs_link.ticks.TickSide`, so the one tick protocol runs it over any transport and a
lockstep run over a bus equals the in-process run bit for bit. Tick k sends, in order::

    DriverBrakeDemand4W (every pedal cycle), InertialSensor (every inertial cycle),
    WheelSpeeds4W, PlantTruth* (every truth cycle)

and waits for the ``BrakeTorqueCmd4W`` whose E2E counter is WheelSpeeds4W's. As the quarter
car's plant, it holds the last valid command through a missing one and counts it. No frame
carries the vehicle speed to the ECU: only the truth frames have it.

It also reads what the ECU says of itself (``AbsStatus4W``, ``AbsWheelStatus4W``) into the
trace: the reference speed the ECU estimated, its state and the slip targets, with the tick
they arrived at. (The four-wheel ECU sends its status frames before the tick's command, so a
lockstep run reads them within the same tick on any transport.)
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_dbc import Codec, Frame, RxStatus, default_codec, e2e
from abs_plant.app import ABORTED_RUN_STATE, RUN_STATE_NAMES, CommandStats, cycle_in_ticks
from abs_plant.errors import ScenarioError
from abs_plant.four_wheel_car import FourWheelPlant
from abs_plant.four_wheel_scenario import FourWheelScenario
from abs_plant.four_wheel_summary import summarize_four_wheel
from abs_plant.four_wheel_trace import EcuView, FourWheelTraceRecorder
from abs_plant.quarter_car import EndReason

_WHEEL_NAMES = ("FL", "FR", "RL", "RR")


def truth_surface_code(codec: Codec, surface_name: str) -> int:
    """A surface's code in the four-wheel truth frame's value table.

    Raises
    ------
    ScenarioError
        The DBC's table has no such surface.
    """
    table = codec.value_table("PlantTruthMotion", "SurfaceFL")
    for value, name in table.items():
        if name == surface_name.upper():
            return value
    raise ScenarioError(
        f"Expected surfaces among {', '.join(n.lower() for n in table.values())} (the DBC's "
        f"SurfaceFL value table), but got {surface_name!r}")


def check_four_wheel_scenario_fits_the_wire(
    scenario: FourWheelScenario, codec: Codec | None = None
) -> None:
    """Refuse a four-wheel scenario whose values the DBC cannot carry, before anything runs.

    The worst cases, as :func:`abs_plant.app.check_scenario_fits_the_wire` argues them for the
    quarter car: free-rolling wheel speed v0/r, the truth speed v0, SimTime and the distance of
    a car that never brakes, every pedal breakpoint times the larger pedal share, T_max, the
    peak friction of every surface on either side and its code, and control ticks that divide
    the cycle times.

    Raises
    ------
    ScenarioError
    """
    c = codec or default_codec()

    def check(message: str, signal: str, value: float, what: str) -> None:
        spec = c.spec(message).signals[signal]
        if not spec.minimum <= value <= spec.maximum:
            raise ScenarioError(
                f"Expected {what} within {spec.describe_range(True)} (the DBC's {signal} in "
                f"{message}), but got {value:.10g}")

    for message in ("DriverBrakeDemand4W", "InertialSensor", "PlantTruthVehicle"):
        cycle_in_ticks(c, message, scenario.control_tick_s)
    v0 = scenario.initial_speed_m_s
    p = scenario.params
    check("WheelSpeeds4W", "WheelSpeedFL", v0 / p.wheel_radius_m,
          "the free-rolling wheel speed initial_speed_m_s / params.wheel_radius_m")
    check("PlantTruthVehicle", "TrueVehicleSpeed", v0, "initial_speed_m_s")
    last_time_s = scenario.end_tick * scenario.control_tick_s
    check("PlantTruthVehicle", "SimTime4W", last_time_s, "end_time_s (at its last whole tick)")
    check("PlantTruthVehicle", "Distance4W", v0 * last_time_s,
          "the worst-case distance initial_speed_m_s · end_time_s")
    share = max(p.pedal_front_share, p.pedal_rear_share)
    for _, demand_nm in scenario.pedal.breakpoints:
        check("DriverBrakeDemand4W", "FrontTorqueDemand", demand_nm * share,
              "every pedal demand times the larger pedal share")
    check("PlantTruthWheelTorque", "AppliedTorqueFL", p.max_brake_torque_nm,
          "params.max_brake_torque_nm")
    for road in (scenario.road_left, scenario.road_right):
        for _, surface in road.segments:
            check("PlantTruthWheelFriction", "TrueFrictionFL", surface.peak_friction,
                  f"the peak friction of surface {surface.name!r}")
            truth_surface_code(c, surface.name)


class FourWheelPlantApp:
    """The four-wheel plant node's logic (see the module docstring).

    Parameters
    ----------
    scenario : FourWheelScenario
    codec : Codec, optional
    """

    def __init__(self, scenario: FourWheelScenario, codec: Codec | None = None) -> None:
        self.codec = c = codec or default_codec()
        self.scenario = scenario
        check_four_wheel_scenario_fits_the_wire(scenario, c)
        self.plant = FourWheelPlant(scenario)
        self.recorder = FourWheelTraceRecorder()
        self.stats = CommandStats()
        self.ecu_view = EcuView()
        #: SecOC covers the quarter car's frames only (the node's wait for the ECU reads this).
        self.secoc: None = None
        tick_s = scenario.control_tick_s
        self._pedal_every = cycle_in_ticks(c, "DriverBrakeDemand4W", tick_s)
        self._inertial_every = cycle_in_ticks(c, "InertialSensor", tick_s)
        self._truth_every = cycle_in_ticks(c, "PlantTruthVehicle", tick_s)
        self._cmd_rx = c.message("BrakeTorqueCmd4W")
        self._cmd_id = self._cmd_rx.frame_id
        self._status_rx = c.message("AbsStatus4W")
        self._wheel_status_rx = c.message("AbsWheelStatus4W")
        self._ws_tx = c.message("WheelSpeeds4W")
        self._inertial_tx = c.message("InertialSensor")
        self._pedal_tx = c.message("DriverBrakeDemand4W")
        self._truth_tx = [c.message(name) for name in (
            "PlantTruthVehicle", "PlantTruthMotion", "PlantTruthWheelSlip",
            "PlantTruthWheelFriction", "PlantTruthWheelLoad", "PlantTruthWheelTorque")]
        ws = self._ws_tx.spec.signals["WheelSpeedFL"]
        self._omega_max = ws.maximum
        inertial = self._inertial_tx.spec.signals
        self._accel_range = (inertial["LongitudinalAccel"].minimum,
                             inertial["LongitudinalAccel"].maximum)
        self._yaw_range = (inertial["YawRate"].minimum, inertial["YawRate"].maximum)
        motion = self._truth_tx[1].spec.signals
        self._steer_range = (motion["SteeringWheelAngle"].minimum,
                             motion["SteeringWheelAngle"].maximum)
        self._offset_range = (motion["LateralOffset"].minimum, motion["LateralOffset"].maximum)
        self._truth_yaw_range = (motion["TrueYawRate"].minimum, motion["TrueYawRate"].maximum)
        self._surface_codes = {surface.name: truth_surface_code(c, surface.name)
                               for road in (scenario.road_left, scenario.road_right)
                               for _, surface in road.segments}
        self._run_states = {reason: c.value_of("PlantTruthMotion", "RunState4W", name)
                            for reason, name in RUN_STATE_NAMES.items()}
        self._run_state_aborted = c.value_of("PlantTruthMotion", "RunState4W", ABORTED_RUN_STATE)
        self._ws_counter = 0
        self._pedal_counter = 0
        self._inertial_counter = 0
        self._cmd_for_tick: tuple[float, float, float, float] | None = None
        self._last_valid_cmd: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 0.0)
        self._aborted = False
        self._abort_reason = "interrupted"

    # ----- state -------------------------------------------------------------------------

    @property
    def tick(self) -> int:
        return self.plant.tick

    @property
    def finished(self) -> EndReason | None:
        return self.plant.finished

    @property
    def wheel_speed_counter(self) -> int:
        return self._ws_counter

    def command_received(self) -> bool:
        return self._cmd_for_tick is not None

    # ----- frames out --------------------------------------------------------------------

    def tick_frames(self) -> list[Frame]:
        """The frames the plant sends at the start of this tick, in sending order."""
        plant = self.plant
        k = plant.tick
        frames: list[Frame] = []
        if k % self._pedal_every == 0:
            front, rear = plant.axle_demands_nm()
            frames.append(self._pedal_tx.frame(
                DriverBrakeDemand4W_Counter=self._pedal_counter,
                PedalApplied4W=1 if front > 0.0 or rear > 0.0 else 0,
                FrontTorqueDemand=front, RearTorqueDemand=rear))
            self._pedal_counter = e2e.next_counter(self._pedal_counter)
        m = plant.measure()
        if k % self._inertial_every == 0:
            # A sensor's output stage saturates at its range, as the wheel speeds do.
            frames.append(self._inertial_tx.frame(
                InertialSensor_Counter=self._inertial_counter,
                LongitudinalAccel=_clip(m.accel_x_m_s2, self._accel_range),
                YawRate=_clip(m.yaw_rate_rad_s, self._yaw_range)))
            self._inertial_counter = e2e.next_counter(self._inertial_counter)
        top = self._omega_max
        w = m.wheel_speeds_rad_s
        frames.append(self._ws_tx.frame(
            WheelSpeeds4W_Counter=self._ws_counter, WheelSpeedFL=min(w[0], top),
            WheelSpeedFR=min(w[1], top), WheelSpeedRL=min(w[2], top),
            WheelSpeedRR=min(w[3], top)))
        if k % self._truth_every == 0:
            frames.extend(self.truth_frames())
        return frames

    def truth_frames(self) -> list[Frame]:
        """The six PlantTruth frames of the four-wheel car for the current tick."""
        s = self.plant.state
        run_state = (self._run_state_aborted if self._aborted
                     else self._run_states[self.plant.finished])
        codes = [self._surface_codes[name] for name in s.surface_name]
        vehicle, motion, slip, friction, load, torque = self._truth_tx
        return [
            vehicle.frame(SimTime4W=s.t_s, Distance4W=s.distance_m,
                          TrueVehicleSpeed=s.speed_m_s),
            motion.frame(TrueYawRate=_clip(s.yaw_rate_rad_s, self._truth_yaw_range),
                         LateralOffset=_clip(s.lateral_offset_m, self._offset_range),
                         SteeringWheelAngle=_clip(s.steering_wheel_deg, self._steer_range),
                         RunState4W=run_state, SurfaceFL=codes[0], SurfaceFR=codes[1],
                         SurfaceRL=codes[2], SurfaceRR=codes[3]),
            slip.frame(
                TrueSlipFL=s.slip[0], TrueSlipFR=s.slip[1], TrueSlipRL=s.slip[2],
                TrueSlipRR=s.slip[3]),
            friction.frame(TrueFrictionFL=s.friction[0], TrueFrictionFR=s.friction[1],
                           TrueFrictionRL=s.friction[2], TrueFrictionRR=s.friction[3]),
            load.frame(NormalLoadFL=s.normal_load_n[0], NormalLoadFR=s.normal_load_n[1],
                       NormalLoadRL=s.normal_load_n[2], NormalLoadRR=s.normal_load_n[3]),
            torque.frame(AppliedTorqueFL=s.applied_torque_nm[0],
                         AppliedTorqueFR=s.applied_torque_nm[1],
                         AppliedTorqueRL=s.applied_torque_nm[2],
                         AppliedTorqueRR=s.applied_torque_nm[3]),
        ]

    # ----- frames in ---------------------------------------------------------------------

    def on_frame(self, frame: Frame) -> None:
        """Take one frame: the command (physics) and the ECU's status (the trace)."""
        frame_id, data = frame
        if frame_id == self._cmd_id:
            self._on_command(data)
        elif frame_id == self._status_rx.frame_id:
            status, _counter, values = self._status_rx.decode(data)
            if status is RxStatus.OK and values is not None:
                view = self.ecu_view
                view.status_tick = self.plant.tick
                view.ref_speed_m_s = float(values.RefSpeed)
                view.ref_state = int(values.RefSpeedState)
        elif frame_id == self._wheel_status_rx.frame_id:
            status, _counter, values = self._wheel_status_rx.decode(data)
            if status is RxStatus.OK and values is not None:
                self.ecu_view.slip_targets = (
                    float(values.SlipTargetFL), float(values.SlipTargetFR),
                    float(values.SlipTargetRL), float(values.SlipTargetRR))

    def _on_command(self, data: bytes) -> None:
        status, counter, values = self._cmd_rx.decode(data)
        if status is not RxStatus.OK or values is None:
            self.stats.invalid += 1
            return
        if counter != self._ws_counter or self._cmd_for_tick is not None:
            self.stats.late += 1
            return
        self.stats.received += 1
        command = (float(values.TorqueFL), float(values.TorqueFR), float(values.TorqueRL),
                   float(values.TorqueRR))
        self._cmd_for_tick = command
        self._last_valid_cmd = command

    def inject_command(self, torque_nm: float) -> None:
        """Open loop: the same torque on all four channels as this tick's command."""
        self.stats.received += 1
        command = (torque_nm, torque_nm, torque_nm, torque_nm)
        self._cmd_for_tick = command
        self._last_valid_cmd = command

    # ----- advancing ---------------------------------------------------------------------

    def command_for_tick(self) -> tuple[float, float, float, float]:
        return self._last_valid_cmd if self._cmd_for_tick is None else self._cmd_for_tick

    def advance(self) -> None:
        """Integrate this tick with its command (counting a miss if it has none)."""
        if self._cmd_for_tick is None:
            self.stats.missed += 1
        command = self.command_for_tick()
        plant = self.plant
        self.recorder.record(plant.state, plant.measure(), plant.axle_demands_nm(),
                             self.ecu_view, command)
        plant.step(command)
        self._cmd_for_tick = None
        self._ws_counter = e2e.next_counter(self._ws_counter)
        if plant.finished is not None:
            self.recorder.record(plant.state, plant.measure(), plant.axle_demands_nm(),
                                 self.ecu_view)

    def abort(self, reason: str = "interrupted") -> list[Frame]:
        """End the run early: record the state, say so on the bus (RunState ABORTED)."""
        self._aborted = True
        self._abort_reason = reason
        self.recorder.record(self.plant.state, self.plant.measure(),
                             self.plant.axle_demands_nm(), self.ecu_view)
        return self.truth_frames()

    def final_frames(self) -> list[Frame]:
        return self.truth_frames()

    # ----- results -----------------------------------------------------------------------

    def trace(self) -> NDArray[np.void]:
        return self.recorder.to_array()

    def summary(self) -> dict[str, Any]:
        end_reason = None if self._aborted else self.plant.finished
        summary = summarize_four_wheel(
            self.trace(), end_reason, self.scenario.stop_speed_m_s,
            missed_commands=self.stats.missed, invalid_commands=self.stats.invalid)
        if self._aborted:
            summary["end_reason"] = self._abort_reason
        summary["late_commands"] = self.stats.late
        summary["received_commands"] = self.stats.received
        return summary


def _clip(value: float, bounds: tuple[float, float]) -> float:
    low, high = bounds
    return low if value < low else (high if value > high else value)
