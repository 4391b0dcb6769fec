"""The plant's side of the bus protocol, without any I/O: frames out, frames in, one tick at a time.

:class:`PlantApp` wraps :class:`~abs_plant.quarter_car.QuarterCarPlant` with the DBC contract.
The process (:mod:`abs_plant.node`) moves its frames over a real bus; the in-process runner
hands them to the ECU application directly. Both see the same bytes, so a lockstep run over the
bus reproduces an in-process run bit for bit.

Protocol of tick k (t_k = k · control tick)::

    frames = app.tick_frames()     # DriverBrakeDemand (every pedal cycle), WheelSpeed,
                                   # PlantTruth* (every truth cycle), in that order
    ... deliver them, and feed everything the ECU sends to app.on_frame(frame) ...
    app.command_received()         # True once the BrakeTorqueCmd answering tick k arrived
    app.advance()                  # integrate [t_k, t_k+1) with that command

A command answers tick k when its E2E counter equals tick k's WheelSpeed counter. A command that
fails its checks (length, CRC, range) is counted as invalid; one with another counter is late
(it answers an earlier tick) and counted as such. When tick k's command is missing the plant
holds the last valid command and counts the miss: the world does not stop because the ECU
misbehaves. A command that no ECU could have sent — a second answer to a tick that already had
its answer (the ECU answers each WheelSpeed once), or one whose counter stands for a tick before
the first — is counted as foreign too (besides late): it shows a second sender, or a bus that
repeats frames, in any mode.

Cycle times come from the DBC (``GenMsgCycleTime``) and are converted to whole control ticks;
the surface and run-state codes from its value tables. Each message's codec is fetched once.

With a SecOC layer (``secoc``, :class:`abs_dbc.secoc_nodes.PlantSecOC`; ``abs-plant --secoc
on``) the tick's frames leave through it (WheelSpeed secured, a freshness synchronisation
response first when the ECU asked for one) and every received frame passes through it first:
only an authentic command reaches the handling above, as the plain BrakeTorqueCmd. A command it
rejects (plain, MAC failure, replay) is counted as invalid, and by kind in the summary's
``secoc``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_dbc import Codec, Frame, RxStatus, default_codec, e2e
from abs_dbc.secoc_nodes import PlantSecOC, Verdict
from abs_plant.errors import ScenarioError
from abs_plant.quarter_car import EndReason, QuarterCarPlant
from abs_plant.scenario import Scenario
from abs_plant.summary import summarize
from abs_plant.trace import TraceRecorder

#: How the plant's end reasons read in the DBC's RunState value table (None: still running).
RUN_STATE_NAMES = {None: "RUNNING", EndReason.STOPPED: "ENDED_LOW_SPEED",
                   EndReason.END_TIME: "ENDED_TIME"}
#: RunState of a run that was stopped before its end (a signal, the ECU or the bus lost).
ABORTED_RUN_STATE = "ABORTED"
#: The messages the quarter car's plant sends (the SecOC-secured ones only with SecOC); the
#: DBC's other PLANT messages are the four-wheel car's.
SENT_MESSAGES = ("WheelSpeed", "DriverBrakeDemand", "PlantTruthKinematics", "PlantTruthTyre")


def surface_code(codec: Codec, surface_name: str) -> int:
    """A surface's code on the wire: its registry name in the DBC's ``Surface`` value table.

    Raises
    ------
    ScenarioError
        The DBC's table has no such surface.
    """
    table = codec.value_table("PlantTruthKinematics", "Surface")
    for value, name in table.items():
        if name == surface_name.upper():
            return value
    raise ScenarioError(
        f"Expected surfaces among {', '.join(n.lower() for n in table.values())} (the DBC's "
        f"Surface value table), but got {surface_name!r}"
    )


@dataclass
class CommandStats:
    """What the plant saw of the ECU's commands over a run."""

    received: int = 0
    invalid: int = 0
    late: int = 0
    missed: int = 0
    foreign: int = 0
    """Late commands that cannot be the ECU's (module docstring)."""


def run_summary(trace: NDArray[np.void], end_reason: EndReason | None, scenario: Scenario,
                stats: CommandStats) -> dict[str, Any]:
    """The plant's summary of a run: :func:`~abs_plant.summary.summarize` and the command stats.

    (:meth:`PlantApp.summary`; the fused closed loop, :mod:`abs_bench.runs.closed_loop`, gives
    its runs the same.)
    """
    summary = summarize(trace, end_reason, scenario.stop_speed_m_s,
                        missed_commands=stats.missed, invalid_commands=stats.invalid)
    summary["late_commands"] = stats.late
    summary["foreign_commands"] = stats.foreign
    summary["received_commands"] = stats.received
    return summary


def cycle_in_ticks(codec: Codec, message: str, control_tick_s: float) -> int:
    """A message's DBC cycle time in whole control ticks (at least 1).

    Raises
    ------
    ScenarioError
        If the cycle time is not a whole number of control ticks.
    """
    cycle_ms = codec.spec(message).cycle_time_ms
    if cycle_ms is None:
        raise ScenarioError(f'Expected message "{message}" to have a cycle time in the DBC')
    ticks = cycle_ms / (control_tick_s * 1000.0)
    whole = max(1, round(ticks))
    if abs(ticks - whole) > 1e-9 * whole and ticks > 1:
        raise ScenarioError(
            f"Expected a control tick that divides the {cycle_ms} ms cycle of {message}, "
            f"but got {control_tick_s * 1000.0:g} ms"
        )
    return whole


def check_scenario_fits_the_wire(scenario: Scenario, codec: Codec | None = None) -> None:
    """Refuse a scenario whose values the DBC cannot carry, before anything runs or is written.

    Every frame the plant sends must encode for the whole run; otherwise the run fails when the
    value is first sent (SimTime after hours of simulated time, the pedal at tick 0 with a
    bus log already open). The limits are the DBC's signal ranges, read through the codec; the
    worst case of each value over the run follows from the scenario alone:

    * SimTime: the last truth frame's time, ``end_tick · tick`` (≥ ``end_time_s``);
    * Distance: ``v0 · end_tick · tick``, as if the car never braked (it only slows down);
    * VehicleSpeed: v0 (braking and drag only slow the car);
    * WheelAngularSpeed: ``v0 / r``: the tyre force never drives the wheel past free rolling
      at the car's speed. Sensor noise on top of either speed saturates at the wire's range
      (:meth:`PlantApp.tick_frames`), as a sensor's output stage does;
    * PedalTorqueDemand: every pedal breakpoint (the profile interpolates between them);
    * AppliedTorque: T_max (the actuator holds 0 ≤ T_b ≤ T_max);
    * Friction: the peak μ of each surface on the road; Surface: its code in the value table;
    * the control tick divides the DriverBrakeDemand and PlantTruth cycle times.

    Parameters
    ----------
    scenario : Scenario
    codec : Codec, optional
        The bench's codec by default.

    Raises
    ------
    ScenarioError
        Naming the scenario field, its worst-case value, the signal and the signal's range.
    """
    c = codec or default_codec()

    def check(message: str, signal: str, value: float, what: str, why: str = "") -> None:
        spec = c.spec(message).signals[signal]
        if not spec.minimum <= value <= spec.maximum:
            raise ScenarioError(
                f"Expected {what} within {spec.describe_range(True)} (the DBC's {signal} in "
                f"{message}{why}), but got {value:.10g}"
            )

    cycle_in_ticks(c, "DriverBrakeDemand", scenario.control_tick_s)
    cycle_in_ticks(c, "PlantTruthKinematics", scenario.control_tick_s)
    v0 = scenario.initial_speed_m_s
    check("WheelSpeed", "VehicleSpeed", v0, "initial_speed_m_s")
    check("WheelSpeed", "WheelAngularSpeed",
          v0 / scenario.params.wheel_radius_m,
          "the free-rolling wheel speed initial_speed_m_s / params.wheel_radius_m")
    last_time_s = scenario.end_tick * scenario.control_tick_s
    check("PlantTruthKinematics", "SimTime", last_time_s,
          "end_time_s (at its last whole tick)")
    check("PlantTruthKinematics", "Distance", v0 * last_time_s,
          "the worst-case distance initial_speed_m_s · end_time_s",
          "; the worst case is a car that never brakes: shorten end_time_s")
    for _, demand_nm in scenario.pedal.breakpoints:
        check("DriverBrakeDemand", "PedalTorqueDemand", demand_nm,
              "every pedal demand")
    check("PlantTruthTyre", "AppliedTorque",
          scenario.params.max_brake_torque_nm, "params.max_brake_torque_nm")
    for _, surface in scenario.road.segments:
        check("PlantTruthTyre", "Friction", surface.peak_friction,
              f"the peak friction of surface {surface.name!r}")
        surface_code(c, surface.name)


class PlantApp:
    """The plant node's logic: a quarter-car run spoken in DBC frames.

    Parameters
    ----------
    scenario : Scenario
    codec : Codec, optional
        The bench's codec by default.
    secoc : PlantSecOC, optional
        The SecOC layer between the app and the bus (module docstring).
    """

    def __init__(self, scenario: Scenario, codec: Codec | None = None,
                 secoc: PlantSecOC | None = None) -> None:
        self.codec = codec or default_codec()
        self.secoc = secoc
        self.scenario = scenario
        check_scenario_fits_the_wire(scenario, self.codec)
        self.plant = QuarterCarPlant(scenario)
        self.recorder = TraceRecorder()
        self.stats = CommandStats()
        tick_s = scenario.control_tick_s
        self._pedal_every = cycle_in_ticks(self.codec, "DriverBrakeDemand", tick_s)
        self._truth_every = cycle_in_ticks(self.codec, "PlantTruthKinematics", tick_s)
        c = self.codec
        self._cmd_rx = c.message("BrakeTorqueCmd")
        self._cmd_id = self._cmd_rx.frame_id
        self._ws_tx, self._pedal_tx, self._kinematics_tx, self._tyre_tx = (
            c.message(name) for name in SENT_MESSAGES)
        decel = self._tyre_tx.spec.signals["VehicleDecel"]
        self._decel_min, self._decel_max = decel.minimum, decel.maximum
        ws_signals = self._ws_tx.spec.signals
        self._omega_max = ws_signals["WheelAngularSpeed"].maximum
        self._v_max = ws_signals["VehicleSpeed"].maximum
        # Coded values come from the DBC's value tables.
        self._surface_codes = {surface.name: surface_code(c, surface.name)
                               for _, surface in scenario.road.segments}
        self._run_states = {reason: c.value_of("PlantTruthKinematics", "RunState", name)
                            for reason, name in RUN_STATE_NAMES.items()}
        self._run_state_aborted = c.value_of("PlantTruthKinematics", "RunState",
                                             ABORTED_RUN_STATE)
        self._ws_counter = 0
        self._pedal_counter = 0
        self._cmd_nm_for_tick: float | None = None
        # Per counter value: the tick that value last answered (-1: none yet).
        self._answered_tick = [-1] * e2e.COUNTER_MODULO
        self._last_valid_cmd_nm = 0.0
        self._aborted = False
        self._abort_reason = "interrupted"
        self._previous_v_m_s: float | None = None

    # ----- state -------------------------------------------------------------------------

    @property
    def tick(self) -> int:
        return self.plant.tick

    @property
    def finished(self) -> EndReason | None:
        return self.plant.finished

    @property
    def wheel_speed_counter(self) -> int:
        """E2E counter of this tick's WheelSpeed frame, which the answering command carries."""
        return self._ws_counter

    def command_received(self) -> bool:
        """Whether the command answering this tick has arrived (lockstep waits for it)."""
        return self._cmd_nm_for_tick is not None

    # ----- frames out --------------------------------------------------------------------

    def tick_frames(self) -> list[Frame]:
        """The frames the plant sends at the start of this tick, in sending order."""
        plant = self.plant
        k = plant.tick
        frames = [self._pedal_frame()] if k % self._pedal_every == 0 else []
        measurement = plant.measure()
        ws = self._ws_tx
        # The truth stays within the wire's range (check_scenario_fits_the_wire); sensor noise
        # on top saturates there, as a sensor's output stage does (the sensor clips at 0).
        frames.append(ws.frame(
            WheelSpeed_Counter=self._ws_counter,
            WheelAngularSpeed=min(measurement.wheel_speed_rad_s, self._omega_max),
            VehicleSpeed=min(measurement.vehicle_speed_m_s, self._v_max),
        ))
        if k % self._truth_every == 0:
            frames.extend(self.truth_frames())
        if self.secoc is not None:
            return self.secoc.outgoing(frames)
        return frames

    def _pedal_frame(self) -> Frame:
        demand = self.plant.pedal_demand_nm()
        tx = self._pedal_tx
        frame = tx.frame(DriverBrakeDemand_Counter=self._pedal_counter,
                         PedalApplied=1 if demand > 0.0 else 0, PedalTorqueDemand=demand)
        self._pedal_counter = e2e.next_counter(self._pedal_counter)
        return frame

    def truth_frames(self) -> list[Frame]:
        """PlantTruthKinematics and PlantTruthTyre for the current tick."""
        state = self.plant.state
        run_state = (self._run_state_aborted if self._aborted
                     else self._run_states[self.plant.finished])
        # Deceleration over the last tick (0 on the first tick).
        decel = 0.0
        if self._previous_v_m_s is not None:
            decel = (self._previous_v_m_s - state.vehicle_speed_m_s) / self.scenario.control_tick_s
        decel = min(max(decel, self._decel_min), self._decel_max)
        kinematics, tyre = self._kinematics_tx, self._tyre_tx
        return [
            kinematics.frame(
                SimTime=state.t_s, Distance=state.distance_m,
                Surface=self._surface_codes[state.surface_name], RunState=run_state),
            tyre.frame(
                TrueSlip=state.slip, AppliedTorque=state.applied_torque_nm,
                Friction=state.friction, VehicleDecel=decel),
        ]

    # ----- frames in ---------------------------------------------------------------------

    def on_frame(self, frame: Frame) -> None:
        """Take one frame from the bus; only BrakeTorqueCmd concerns the physics."""
        if self.secoc is not None:
            verdict, frame = self.secoc.receive(frame)
            if verdict is Verdict.REJECTED:
                self.stats.invalid += 1
            if verdict is not Verdict.FORWARD:
                return
        frame_id, data = frame
        if frame_id != self._cmd_id:
            return
        status, counter, values = self._cmd_rx.decode(data)
        if status is not RxStatus.OK or values is None:
            self.stats.invalid += 1
            return
        assert counter is not None  # a frame that passed E2E carries its counter
        # The latest tick whose WheelSpeed carried this counter is the one it answers.
        answers = self.plant.tick - (self._ws_counter - counter) % e2e.COUNTER_MODULO
        if answers < 0 or self._answered_tick[counter] == answers:
            # A second answer to a tick, or an answer to a tick before the first: not the ECU.
            self.stats.late += 1
            self.stats.foreign += 1
            return
        self._answered_tick[counter] = answers
        if counter != self._ws_counter:
            # A late answer to an earlier tick.
            self.stats.late += 1
            return
        self.stats.received += 1
        torque = float(values.TorqueRequest)
        self._cmd_nm_for_tick = torque
        self._last_valid_cmd_nm = torque

    def inject_command(self, torque_nm: float) -> None:
        """Open loop: use ``torque_nm`` as this tick's command, as if the ECU had sent it."""
        self.stats.received += 1
        self._cmd_nm_for_tick = torque_nm
        self._last_valid_cmd_nm = torque_nm

    # ----- advancing ---------------------------------------------------------------------

    def command_for_tick(self) -> float:
        """The torque this tick is integrated with: its own command, else the last valid one."""
        if self._cmd_nm_for_tick is None:
            return self._last_valid_cmd_nm
        return self._cmd_nm_for_tick

    def advance(self) -> None:
        """Integrate this tick with its command (counting a miss if it has none)."""
        if self._cmd_nm_for_tick is None:
            self.stats.missed += 1
        command = self.command_for_tick()
        plant = self.plant
        self.recorder.record(plant.state, plant.measure(), plant.pedal_demand_nm(), command)
        self._previous_v_m_s = plant.state.vehicle_speed_m_s
        plant.step(command)
        self._cmd_nm_for_tick = None
        self._ws_counter = e2e.next_counter(self._ws_counter)
        if plant.finished is not None:
            self.recorder.record(plant.state, plant.measure(), plant.pedal_demand_nm())

    def abort(self, reason: str = "interrupted") -> list[Frame]:
        """End the run early: record the state, say so on the bus (RunState ABORTED).

        Parameters
        ----------
        reason : str
            The summary's ``end_reason``: ``interrupted`` (SIGINT/SIGTERM, the ECU lost) or
            ``bus_lost`` (the CAN link went down under the run).
        """
        self._aborted = True
        self._abort_reason = reason
        self.recorder.record(self.plant.state, self.plant.measure(), self.plant.pedal_demand_nm())
        return self.truth_frames()

    def final_frames(self) -> list[Frame]:
        """Truth frames that tell the bus the run has ended, and why."""
        return self.truth_frames()

    # ----- results -----------------------------------------------------------------------

    def trace(self) -> NDArray[np.void]:
        return self.recorder.to_array()

    def summary(self) -> dict[str, Any]:
        end_reason = None if self._aborted else self.plant.finished
        summary = run_summary(self.trace(), end_reason, self.scenario, self.stats)
        if self._aborted:
            summary["end_reason"] = self._abort_reason
        if self.secoc is not None:
            summary["secoc"] = self.secoc.summary()
        return summary
