"""The four-wheel firmware core: four wheels, no speed sensor, one control tick on integers.

:class:`FourWheelCore` is what a production ABS ECU does each tick, with the project's pieces:

1. **supervise** the three input streams (:mod:`abs_ecu.four_wheel_supervision`);
2. **estimate the reference speed** from the wheels and the accelerometer
   (:mod:`abs_ecu.reference_speed`), and each wheel's ground speed from it and the yaw rate;
3. **slip** of each wheel against its own ground speed (:func:`abs_ecu.core.slip_q15`);
4. the **mode** (:class:`abs_ecu.state_machine.AbsModeMachine`, on the reference speed);
5. in ACTIVE, per brake channel: the **slip target** (:mod:`abs_ecu.slip_target`: fixed, or
   adaptive from the wheel's torque-balance friction, :mod:`abs_ecu.wheel_friction`), the
   **first cycle** and the **controller**, the project's controller classes unchanged, one per
   channel, all reading the vehicle's friction estimate (:class:`abs_ecu.friction.FrictionEstimator`
   on the reference speed).

The channels are FL, FR and either the rear axle (**select-low**: one controller on the larger
of the two rear slips, both rear wheels get its torque; a 3-channel brake needs this) or RL and
RR individually (``rear_select_low`` = 0).

**First cycle.** A production ABS does not build the brake pressure itself: the driver's pressure
passes through until a wheel shows that the road cannot take it. So in ACTIVE each channel
starts in *pass-through* (command = the driver's demand, within the yaw window below) and
enters *control* once its slip reaches ``entry_slip_share`` of its target. Its controller then
starts (``reset(limit)``, with the per-wheel calibration's pre-fill at T_max so that the limit
is the start) from ``entry_torque_share`` of the torque the ECU's actuator model says is applied
now: the dead time keeps the real torque rising for another 14 ms after the decision.

**Yaw-moment build-up delay.** On split friction the two front wheels' brake forces differ by
μ_H/μ_L and yaw the car toward the high side faster than a driver can steer. So a front wheel's
torque may exceed the other front wheel's last command only by an allowance that starts at
``gma_base_dnm`` and grows by ``gma_rate_dnm_per_ms`` from the tick the first front wheel
enters slip control: the high-μ wheel's
torque, and the yaw moment, build up at that rate while the driver counter-steers. On a uniform
road the two commands are alike and the window never binds. ``MuSplit`` on the bus says when it
holds a wheel back.

The controllers regulate to the calibration's λ_d; the slip they are handed is shifted by the
adaptive target (:func:`abs_ecu.slip_target.shift_slip_q15`). The command never exceeds the
driver's demand for its axle or T_max; outside ACTIVE it *is* that demand.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from abs_ecu.calibration import Calibration, default_calibration
from abs_ecu.codes import AbsState
from abs_ecu.controller_interface import ControlInputs, SlipController
from abs_ecu.core import slip_q15
from abs_ecu.errors import ConfigurationError
from abs_ecu.four_wheel_calibration import FourWheelCalibration, default_four_wheel_calibration
from abs_ecu.four_wheel_codes import LATCHED_FAULTS_4W, FaultCode4W, RefSpeedState
from abs_ecu.four_wheel_supervision import (
    AxlePedalSample,
    ErrorCounters4W,
    FourWheelSupervisor,
    InertialSample,
    WheelSpeedsSample,
)
from abs_ecu.friction import FrictionEstimator
from abs_ecu.intmath import pwl_interpolate
from abs_ecu.q15 import Q15_FRAC_BITS, sat_range
from abs_ecu.reference_speed import ReferenceSpeedEstimator, yaw_share_mm_s
from abs_ecu.settings import ControllerSettings
from abs_ecu.slip_target import (
    ADAPTIVE,
    FIXED,
    SLIP_TARGET_MODES,
    SlipTargetSelector,
    nearest_class,
    shift_slip_q15,
)
from abs_ecu.state_machine import AbsModeMachine, ModeInputs, ModeState
from abs_ecu.supervision import sat_inc8
from abs_ecu.variants import make_controller
from abs_ecu.wheel_friction import (
    ActuatorModel,
    WheelFrictionEstimator,
    braking_accel_mm_s2,
    friction_q14,
    hold_torque_dnm,
    road_torque_dnm,
)

FL, FR, RL, RR = 0, 1, 2, 3
#: Rear-axle layouts (``--rear-axle``).
SELECT_LOW = "select-low"
INDIVIDUAL = "individual"
REAR_AXLE_MODES = (SELECT_LOW, INDIVIDUAL)
#: A channel's phase in an ABS cycle.
PASS_THROUGH = 0
CONTROL = 1
#: A slip this deep (0.9) counts as locking, whether it still rises or not.
LOCKING_SLIP_Q15 = 29491
#: Ticks of wheel-speed history the first cycle's torque balance differentiates over.
ENTRY_SPAN_TICKS = 4


def omega_mrad_s(raw: int) -> int:
    """ω [mrad/s] from the DBC's 1/64 rad/s: raw·1000/64, rounded.

    Notes
    -----
    Scaling and overflow: raw ≤ 8191 × 125 < 2²⁰ (int32), rounded right by 3.
    """
    return (raw * 125 + 4) >> 3


@dataclass(frozen=True, slots=True)
class FourWheelOutputs:
    """What one tick produces (integers only; per-wheel tuples in FL, FR, RL, RR order).

    Attributes
    ----------
    torque_dnm : 4 int [0.1 N·m]
        Within [0, min(T_max, the axle's demand)].
    active_mask : int within [0, 15]
        Bit i: wheel i is under slip control (not passing the driver's demand through).
    state : AbsState
    fault_code : FaultCode4W
    ref_speed_mm_s, ref_state, ref_age_ticks, ref_decel_mm_s2 : int
    mu_split : int, 0 or 1
    slip_q15, slip_target_q15 : 4 int, Q15
    wheel_mu_q14, surface_class : 4 int
    vehicle_mu_q14 : int, Q14
    counters : ErrorCounters4W
    """

    torque_dnm: tuple[int, int, int, int]
    active_mask: int
    state: AbsState
    fault_code: FaultCode4W
    ref_speed_mm_s: int
    ref_state: RefSpeedState
    ref_age_ticks: int
    ref_decel_mm_s2: int
    mu_split: int
    slip_q15: tuple[int, int, int, int]
    slip_target_q15: tuple[int, int, int, int]
    wheel_mu_q14: tuple[int, int, int, int]
    surface_class: tuple[int, int, int, int]
    vehicle_mu_q14: int
    counters: ErrorCounters4W


@dataclass(slots=True)
class ChannelState:
    """The core's own per-channel memory (C widths in the comments)."""

    phase: int = PASS_THROUGH  # uint8
    command_dnm: int = 0  # uint16: last command
    held: int = 0  # uint8: the yaw window held it back
    ramp_dnm: int = 0  # uint16: the pass-through ramp
    hold_off: int = 0  # uint8: ticks before another start may happen
    low_ticks: int = 0  # uint8: ticks the slip has stayed far below its target
    last_slip_q15: int = 0  # int16: the channel's slip the tick before
    entered: int = 0  # uint8: has been under control in this ABS cycle

    C_SIZE_BYTES = 1 + 2 + 1 + 2 + 1 + 1 + 2 + 1


class FourWheelCore:
    """The four-wheel ABS firmware core (see the module docstring).

    Parameters
    ----------
    four_wheel : FourWheelCalibration or None
        The packaged four-wheel calibration by default.
    calibration : Calibration or None
        The quarter-car calibration the wheels' controllers derive theirs from (packaged).
    tick_us : int > 0 [µs]
    controller : str
        A variant of :data:`abs_ecu.variants.CONTROLLERS`, one instance per channel.
    settings : ControllerSettings or mapping or None
        The variant's settings (as :class:`abs_ecu.core.EcuCore` takes them).
    slip_target : {"adaptive", "fixed"}
        Adaptive λ_d per wheel (default) or the calibration's 0.1 throughout.
    rear_axle : {"select-low", "individual"} or None
        None: the calibration's ``rear_select_low``.

    Raises
    ------
    ConfigurationError
        A bad tick, slip-target mode or rear-axle mode.
    """

    #: The vehicle this core is written for (its channel set, :mod:`abs_ecu.channel_sets`).
    vehicle: ClassVar[str] = "four-wheel"

    def __init__(
        self,
        four_wheel: FourWheelCalibration | None = None,
        calibration: Calibration | None = None,
        tick_us: int = 1000,
        controller: str = "flc-vzlc",
        settings: ControllerSettings | Mapping[str, int] | None = None,
        slip_target: str = ADAPTIVE,
        rear_axle: str | None = None,
    ) -> None:
        if tick_us <= 0:
            raise ConfigurationError(f"Expected tick_us > 0, but got {tick_us}.")
        if slip_target not in SLIP_TARGET_MODES:
            raise ConfigurationError(f"Expected a slip target among {', '.join(SLIP_TARGET_MODES)}"
                                     f", but got {slip_target!r}.")
        if rear_axle is not None and rear_axle not in REAR_AXLE_MODES:
            raise ConfigurationError(f"Expected a rear axle among {', '.join(REAR_AXLE_MODES)}, "
                                     f"but got {rear_axle!r}.")
        fw = four_wheel if four_wheel is not None else default_four_wheel_calibration()
        base = calibration if calibration is not None else default_calibration()
        wheel_cal = fw.wheel_calibration(base)
        self.four_wheel = fw
        self.calibration = wheel_cal
        self.tick_us = tick_us
        self.controller_name = controller
        self.slip_target_mode = slip_target
        self.select_low = (fw.rear_select_low == 1) if rear_axle is None else (
            rear_axle == SELECT_LOW)
        self.supervisor = FourWheelSupervisor(wheel_cal, fw, tick_us)
        self.modes = AbsModeMachine(wheel_cal.low_speed_off_mm_s, self.supervisor.recovery_ticks,
                                    LATCHED_FAULTS_4W)
        self.modes.mode.fault_code = FaultCode4W.NONE
        self.reference = ReferenceSpeedEstimator(fw, tick_us)
        self.friction = FrictionEstimator(wheel_cal, tick_us)
        rear_cal = fw.wheel_calibration(base, rear=True)
        self.controllers: list[SlipController[Any]] = [
            make_controller(controller, wheel_cal if i < 2 else rear_cal, tick_us, settings)
            for i in range(4)]
        rate = max(1, fw.slip_target_rate_q15_per_ms * tick_us // 1000)
        classes = fw.surface_classes()
        self.targets = [SlipTargetSelector(classes, wheel_cal.slip_target_q15, rate,
                                           fw.slip_target_votes, slip_target == ADAPTIVE)
                        for _ in range(4)]
        self.wheel_friction = [WheelFrictionEstimator(fw, tick_us, front=i < 2)
                               for i in range(4)]
        self.actuators = [ActuatorModel(fw.hydraulic_dead_time_us, fw.hydraulic_lag_us, tick_us)
                          for _ in range(4)]
        self.channels = [ChannelState() for _ in range(4)]
        #: The last ENTRY_SPAN_TICKS accepted speeds of each wheel and modelled torques at the
        #: end of those ticks (uint16 rings, one index).
        self.omega_history = [[0] * ENTRY_SPAN_TICKS for _ in range(4)]
        self.torque_history = [[0] * ENTRY_SPAN_TICKS for _ in range(4)]
        self.omega_history_index = 0
        self.classes = classes
        #: Yaw-moment build-up delay: the front wheels' allowed difference [0.1 N·m] (uint16).
        self.gma_allowance_dnm = 0
        self.gma_rate_per_tick = fw.gma_rate_dnm_per_ms * tick_us // 1000
        front_rate = (fw.pass_build_dnm_per_ms * tick_us // 1000 if fw.pass_build_dnm_per_ms > 0
                      else wheel_cal.torque_max_dnm)
        #: The pass-through ramp per tick, front and rear (the rear's scaled as its gains).
        self.pass_rate_per_tick = (
            front_rate, max(1, (front_rate * fw.rear_gain_share_q15) >> Q15_FRAC_BITS))
        self.reentry_hold_ticks = min(255, fw.ticks(fw.reentry_hold_ms * 1000, tick_us))
        self.exit_ticks = min(255, fw.ticks(fw.exit_ms * 1000, tick_us))
        self.ticks = 0
        self.slips = (0, 0, 0, 0)
        self.span_ago = [0, 0, 0, 0]
        self.span_torque_sum = [0, 0, 0, 0]
        self._outputs = self._make_outputs((0, 0, 0, 0), 0, (0, 0, 0, 0), 0)

    # -- inputs between ticks --------------------------------------------------------------

    def pedal(self, sample: AxlePedalSample) -> None:
        """Take a DriverBrakeDemand4W frame (it acts from the next tick)."""
        self.supervisor.pedal_sample(sample)

    def inertial(self, sample: InertialSample) -> None:
        """Take an InertialSensor frame (it acts from the next tick)."""
        self.supervisor.inertial_sample(sample)

    # -- the tick ----------------------------------------------------------------------------

    def _limits(self) -> tuple[int, int]:
        """The torque windows' tops per front and per rear wheel: min(T_max, demand)."""
        s = self.supervisor.state
        t_max = self.calibration.torque_max_dnm
        return sat_range(s.front_dnm, 0, t_max), sat_range(s.rear_dnm, 0, t_max)

    def step(self, sample: WheelSpeedsSample) -> FourWheelOutputs:
        """One control tick, driven by a WheelSpeeds4W frame (valid or not)."""
        sup = self.supervisor
        fw = self.four_wheel
        cal = self.calibration
        accepted = sup.wheel_sample(sample)
        sup.tick(accepted)
        self.ticks += 1
        s = sup.state
        braking = s.pedal_applied == 1 and max(s.front_dnm, s.rear_dnm) > 0
        omega = (s.omega_raw[0], s.omega_raw[1], s.omega_raw[2], s.omega_raw[3])
        v = self.reference.step(omega if accepted else None, s.accel_mm_s2, s.yaw_raw, braking)
        share = yaw_share_mm_s(s.yaw_raw, fw.half_track_mm)
        slips = tuple(
            slip_q15(omega_mrad_s(omega[i]), max(0, v - share if i % 2 == 0 else v + share),
                     fw.wheel_radius_mm, cal.slip_min_speed_mm_s)
            for i in range(4))
        self.slips = (slips[0], slips[1], slips[2], slips[3])
        self._transition(v, omega)
        index = self.omega_history_index
        self.span_ago = [self.omega_history[i][index] for i in range(4)]
        # The torques that acted over the span the speeds changed in: the model's at the end
        # of each of the last ENTRY_SPAN_TICKS ticks (Σ ≤ 4·65535, int32).
        self.span_torque_sum = [sum(self.torque_history[i]) for i in range(4)]
        for i in range(4):
            self.omega_history[i][index] = omega[i]
        front, rear = self._limits()
        demand = (front, front, rear, rear)
        if self.modes.state is AbsState.ACTIVE:
            torques, mask, mu_split = self._control(v, omega, demand)
        else:
            torques, mask, mu_split = demand, 0, 0
        index = self.omega_history_index
        for i in range(4):
            self.channels[i].command_dnm = torques[i]
            self.torque_history[i][index] = self.actuators[i].step(torques[i])
        self.omega_history_index = 0 if index + 1 >= ENTRY_SPAN_TICKS else index + 1
        self._outputs = self._make_outputs(torques, mask, self.slips, mu_split)
        return self._outputs

    def _control(self, v: int, omega: tuple[int, int, int, int],
                 demand: tuple[int, int, int, int]) -> tuple[tuple[int, int, int, int], int, int]:
        """The ACTIVE tick: targets, the yaw window, each channel's phase and controller."""
        fw = self.four_wheel
        cal = self.calibration
        slips = self.slips
        targets = [selector.step() for selector in self.targets]
        fed = [shift_slip_q15(slips[i], targets[i], cal.slip_target_q15) for i in range(4)]
        self.friction.step(v, (fed[0] + fed[1] + fed[2] + fed[3]) >> 2)
        estimate = self.friction.estimate
        if self.channels[FL].entered or self.channels[FR].entered:
            # The allowance grows from when the first front wheel found its road's limit.
            self.gma_allowance_dnm = min(cal.torque_max_dnm,
                                         self.gma_allowance_dnm + self.gma_rate_per_tick)
        limits = list(demand)
        channels = self.channels
        for i, other in ((FL, FR), (FR, FL)):
            # Only a wheel that has found its road's limit sets the other's: before either has,
            # both pass the driver's demand through and their commands are the same anyway.
            if channels[other].entered:
                limits[i] = min(limits[i], channels[other].command_dnm + self.gma_allowance_dnm)
        # The channels: (controller index, the wheels it drives, its slip, its target).
        plan: tuple[tuple[int, tuple[int, ...], int, int], ...]
        if self.select_low:
            rear_slip = max(slips[RL], slips[RR])
            rear_target = min(targets[RL], targets[RR])
            plan = ((FL, (FL,), slips[FL], targets[FL]), (FR, (FR,), slips[FR], targets[FR]),
                    (RL, (RL, RR), rear_slip, rear_target))
        else:
            plan = tuple((i, (i,), slips[i], targets[i]) for i in range(4))
        torques = [0, 0, 0, 0]
        mask = 0
        for index, wheels, slip, target in plan:
            channel = channels[index]
            limit = limits[index]
            if channel.phase == PASS_THROUGH:
                rate = self.pass_rate_per_tick[index >> 1]
                if channel.entered:
                    rate = max(1, (rate * fw.rebuild_share_q15) >> Q15_FRAC_BITS)
                channel.ramp_dnm = min(cal.torque_max_dnm, channel.ramp_dnm + rate)
                if (slip << Q15_FRAC_BITS) >= target * fw.entry_slip_share_q15:
                    channel.phase = CONTROL
                    target = self._enter(index, wheels, omega, limit)
            elif channel.hold_off > 0:
                channel.hold_off -= 1
            elif ((slip - target) << Q15_FRAC_BITS >= target * fw.reentry_share_q15
                  and (slip > channel.last_slip_q15 or slip >= LOCKING_SLIP_Q15)):
                # Far past the target and still slipping further: not the first cycle's
                # overshoot dying away, a road that holds less than the controller asks.
                target = self._dump(index, wheels, limit)
            elif ((slip << Q15_FRAC_BITS) < target * fw.exit_slip_share_q15
                  and v > fw.exit_min_speed_mm_s):
                channel.low_ticks += 1
                if channel.low_ticks >= self.exit_ticks:
                    # A grippier road: start over as at the first cycle, from this command,
                    # with the target the entry will classify again.
                    channel.phase = PASS_THROUGH
                    channel.ramp_dnm = channel.command_dnm
                    channel.low_ticks = 0
                    for wheel in wheels:
                        self.targets[wheel].reset()
                    target = cal.slip_target_q15
            else:
                channel.low_ticks = 0
            channel.last_slip_q15 = slip
            if channel.phase == CONTROL:
                fed_slip = shift_slip_q15(slip, target, cal.slip_target_q15)
                torque = self.controllers[index].step(ControlInputs(fed_slip, v, limit, estimate))
                torque = sat_range(torque, 0, limit)
                for wheel in wheels:
                    mask |= 1 << wheel
            else:
                torque = min(limit, channel.ramp_dnm)
            for wheel in wheels:
                torques[wheel] = torque
        mu_split = 0
        for i in (FL, FR):
            held = 1 if torques[i] >= limits[i] and limits[i] < demand[i] else 0
            channels[i].held = held
            mu_split |= held
        # The friction estimates: each wheel's torque balance, the target's observations.
        accel = self.reference.state.accel_eff_mm_s2
        band = fw.wheel_friction_band_q15
        for i in range(4):
            controlled = channels[RL if (self.select_low and i == RR) else i].phase == CONTROL
            at_point = controlled and abs(slips[i] - targets[i]) <= band
            mu = self.wheel_friction[i].step(self.actuators[i].torque_dnm, omega[i], accel,
                                             at_point)
            if mu is not None and self.wheel_friction[i].valid:
                self.targets[i].observe(self.wheel_friction[i].mu_q14, targets[i])
        return (torques[0], torques[1], torques[2], torques[3]), mask, mu_split

    def _enter(self, index: int, wheels: tuple[int, ...], omega: tuple[int, int, int, int],
               limit: int) -> int:
        """A channel leaves the pass-through: classify its road, start its controller.

        The wheel that triggered it (the one with the larger slip on a select-low axle) has
        just shown what its road takes: its torque balance over the last ENTRY_SPAN_TICKS (the
        actuator model's mean torque over the span and the wheel's deceleration over it), over
        its load at the deceleration the four torque balances make, is a point (λ, μ) of its
        friction curve. Its nearest class sets the wheels' slip target at once (adaptive) and
        the start: ``entry_torque_share`` of the torque that holds that class's μ(λ_d) at the
        wheel's load. Returns the channel's slip target.
        """
        fw = self.four_wheel
        slips = self.slips
        wheel = wheels[0] if len(wheels) == 1 or slips[wheels[0]] >= slips[wheels[1]] else wheels[1]
        estimator = self.wheel_friction[wheel]
        span_us = ENTRY_SPAN_TICKS * self.tick_us
        roads = [road_torque_dnm(fw, self.span_torque_sum[i] // ENTRY_SPAN_TICKS,
                                 omega[i] - self.span_ago[i], span_us) for i in range(4)]
        # The load now follows from the deceleration the four wheels make now (the
        # accelerometer's frame lags the brake's build-up by up to a cycle).
        accel_now = braking_accel_mm_s2(fw, roads[0] + roads[1] + roads[2] + roads[3],
                                        self.calibration.gravity_mm_s2)
        mu = friction_q14(fw, roads[wheel], estimator.normal_load_n(accel_now))
        surface = nearest_class(mu, slips[wheel], self.classes)
        for w in wheels:
            self.targets[w].force_class(surface)
        target = min(self.targets[w].target_q15 for w in wheels)
        mu_target = pwl_interpolate(target, self.classes[surface - 1].curve)[0]
        # The load the wheel will carry once the car decelerates at that road's μ(λ_d)·g (the
        # accelerometer still lags the brake's build-up).
        predicted_accel = -((mu_target * self.calibration.gravity_mm_s2 + (1 << 13)) >> 14)
        hold = hold_torque_dnm(fw, mu_target, estimator.normal_load_n(predicted_accel))
        start = (hold * fw.entry_torque_share_q15) >> Q15_FRAC_BITS
        self.controllers[index].reset(min(start, limit))
        channel = self.channels[index]
        channel.hold_off = self.reentry_hold_ticks
        channel.low_ticks = 0
        channel.entered = 1
        return target

    def _dump(self, index: int, wheels: tuple[int, ...], limit: int) -> int:
        """A channel under control slipped far past its target: start over from the bottom.

        A wheel that has met a slipperier road than its controller holds is decelerating too
        fast, or already stopped, for its torque balance to say how slippery: once ω reaches 0
        the brake's excess is taken by static friction and the balance reads only an upper
        bound. So the controller restarts from what the slipperiest class holds at its target
        (as a production ABS dumps the pressure), and the channel finds its road again from
        there: the wheel's friction windows reclassify it, and if it is grippier the slip falls
        far below the target and the channel goes back to the pass-through ramp, whose next
        entry classifies it at once. The slip target stays. Returns it.
        """
        fw = self.four_wheel
        lowest = self.classes[-1]
        target = min(self.targets[w].target_q15 for w in wheels)
        mu = pwl_interpolate(lowest.target_q15, lowest.curve)[0]
        predicted_accel = -((mu * self.calibration.gravity_mm_s2 + (1 << 13)) >> 14)
        hold = hold_torque_dnm(fw, mu, self.wheel_friction[wheels[0]].normal_load_n(
            predicted_accel))
        self.controllers[index].reset(min((hold * fw.entry_torque_share_q15) >> Q15_FRAC_BITS,
                                          limit))
        channel = self.channels[index]
        channel.hold_off = self.reentry_hold_ticks
        channel.low_ticks = 0
        return target

    def watchdog(self) -> FourWheelOutputs:
        """The node's watchdog expired (no WheelSpeeds4W for its timeout)."""
        if self.supervisor.wheel_timeout():
            s = self.supervisor.state
            self._transition(self.reference.v_mm_s,
                             (s.omega_raw[0], s.omega_raw[1], s.omega_raw[2], s.omega_raw[3]))
        front, rear = self._limits()
        self._outputs = self._make_outputs((front, front, rear, rear), 0, self.slips, 0)
        return self._outputs

    # -- internals -------------------------------------------------------------------------

    def _transition(self, v_mm_s: int, omega: tuple[int, int, int, int]) -> None:
        sup = self.supervisor
        s = sup.state
        braking = s.pedal_applied == 1 and max(s.front_dnm, s.rear_dnm) > 0
        before, after = self.modes.update(ModeInputs(
            qualified_fault=sup.qualified_fault(), braking=braking, v_mm_s=v_mm_s,
            inputs_valid_ticks=s.good_ticks))
        if after is before:
            return
        if after is AbsState.FAULT:
            c = sup.counters
            c.fault_entries = sat_inc8(c.fault_entries)
        elif before is AbsState.FAULT:
            sup.clear_qualification()
        if after is AbsState.ACTIVE:
            self.friction.reset(v_mm_s)
            self.gma_allowance_dnm = self.four_wheel.gma_base_dnm
            for i in range(4):
                channel = self.channels[i]
                channel.phase = PASS_THROUGH
                channel.held = 0
                channel.ramp_dnm = 0
                channel.hold_off = 0
                channel.low_ticks = 0
                channel.last_slip_q15 = 0
                channel.entered = 0
                self.targets[i].reset()
                self.wheel_friction[i].reset(omega[i])

    def _make_outputs(self, torques: tuple[int, int, int, int], mask: int,
                      slips: tuple[int, int, int, int], mu_split: int) -> FourWheelOutputs:
        c = self.supervisor.counters
        snapshot = ErrorCounters4W(c.wheel_comm, c.wheel_timeouts, c.wheel_implausible,
                                   c.inertial_comm, c.inertial_timeouts, c.inertial_implausible,
                                   c.pedal_errors, c.pedal_timeouts, c.fault_entries, c.total)
        ref = self.reference
        return FourWheelOutputs(
            torque_dnm=torques, active_mask=mask, state=self.modes.state,
            fault_code=FaultCode4W(self.modes.fault_code), ref_speed_mm_s=ref.v_mm_s,
            ref_state=ref.ref_state, ref_age_ticks=ref.state.age_ticks,
            ref_decel_mm_s2=ref.decel_mm_s2, mu_split=mu_split, slip_q15=slips,
            slip_target_q15=(self.targets[0].target_q15, self.targets[1].target_q15,
                             self.targets[2].target_q15, self.targets[3].target_q15),
            wheel_mu_q14=(self.wheel_friction[0].mu_q14, self.wheel_friction[1].mu_q14,
                          self.wheel_friction[2].mu_q14, self.wheel_friction[3].mu_q14),
            surface_class=(self.targets[0].surface_class, self.targets[1].surface_class,
                           self.targets[2].surface_class, self.targets[3].surface_class),
            vehicle_mu_q14=self.friction.estimate.mu_q14,
            counters=snapshot,
        )

    @property
    def outputs(self) -> FourWheelOutputs:
        return self._outputs

    def snapshot(self) -> dict[str, int]:
        """Every state field as an int, named as the C firmware's."""
        from abs_ecu.c_four_wheel import python_snapshot

        return python_snapshot(self)

    def state_c_size_bytes(self) -> dict[str, int]:
        """Bytes of each part's state as an MCU holds it (C struct widths, no padding).

        ``tests/test_four_wheel_ecu.py`` holds every part but the controllers' (the quarter
        car's statement, :attr:`SlipController.state_c_size_bytes`) to the C struct's fields.
        """
        from abs_ecu.friction import FrictionEstimatorState
        from abs_ecu.reference_speed import ReferenceSpeedState
        from abs_ecu.slip_target import SlipTargetState
        from abs_ecu.wheel_friction import ActuatorModelState, WheelFrictionState

        return {
            "controllers (4)": 4 * self.controllers[0].state_c_size_bytes,
            "reference_speed": ReferenceSpeedState.C_SIZE_BYTES,
            "vehicle_friction": FrictionEstimatorState.C_SIZE_BYTES,
            "wheel_friction (4)": 4 * WheelFrictionState.C_SIZE_BYTES,
            "actuator_models (4)": 4 * ActuatorModelState.C_SIZE_BYTES,
            "slip_targets (4)": 4 * SlipTargetState.C_SIZE_BYTES,
            "channels (4) + yaw allowance": 4 * ChannelState.C_SIZE_BYTES + 2,
            "supervision": self.supervisor.state_c_size_bytes,
            "mode": ModeState.C_SIZE_BYTES,
            # uint16 ω and torque rings per wheel, int32 span torque sums, int16 slips, uint16
            # span ages, the rings' uint8 index.
            "entry histories (4)": 2 * 4 * ENTRY_SPAN_TICKS * 2 + 4 * 4 + 4 * 2 + 4 * 2 + 1,
            # The latest outputs' own results: uint16 torques, uint8 mask and split flag, int16
            # slips, the error counters.
            "latest outputs": 4 * 2 + 1 + 1 + 4 * 2 + ErrorCounters4W.C_SIZE_BYTES,
        }


__all__ = ["ADAPTIVE", "FIXED", "REAR_AXLE_MODES", "FourWheelCore", "FourWheelOutputs"]
