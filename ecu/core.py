"""The firmware core: one control tick over a vehicle's channels, on integers only.

:class:`EcuCore` runs every vehicle. What differs between vehicles is the channel set
(:mod:`abs_ecu.channel_sets`): the streams it supervises, its speed source, its channels'
layout, their entry policy and the observers of the slip targets (:mod:`abs_ecu.policies`).
The core has no I/O and no clock: the application (:mod:`abs_ecu.app`) decodes frames into
:class:`~abs_ecu.supervision.Sample`, and the node tells it when its watchdog expired.
Everything here is integer arithmetic in the raw units of the DBC: ω as its frame carries it,
v in mm/s, torques in 0.1 N·m; slip, error and z_0 in Q15, friction in Q14.

One control tick (:meth:`EcuCore.step`, driven by a wheel-speed frame)::

    supervise the streams (hold the last accepted samples if bad; timeouts)
    → the speed source: v and each corner's slip λ = (v − r·ω)/v
    → the mode transition (:mod:`abs_ecu.state_machine`)
    → the slip target observer's book-keeping
    → in ACTIVE: each corner's slip target (:mod:`abs_ecu.slip_target`), the vehicle friction
      estimate on the mean relative slip, the front axle's yaw-moment window
      (:mod:`abs_ecu.yaw_delay`), then per brake channel (its wheels' largest slip against
      their lowest target: select-low) the entry policy and the controller, and in the degraded
      mode (the wheel-speed window INVALID, :mod:`abs_ecu.e2e_window`) no more than the
      channel's last command; a wheel whose own sensor is degraded
      (:mod:`abs_ecu.wheel_channels`) and that has a channel of its own gets its axle
      partner's torque instead; the observer votes; otherwise each corner's driver demand
    → the commands' book-keeping (the last command per channel, the actuator models) → outputs

The quarter car is the one-channel case with a measured speed and the first build
(:mod:`abs_ecu.first_build`); the four-wheel car has four corners, an estimated speed, three or
four channels and the pass-through cycle (:mod:`abs_ecu.pass_through`).

Every controller gets the same :class:`~abs_ecu.controller_interface.ControlInputs`: the slip
relative to the calibration's λ_d (:func:`~abs_ecu.slip_target.shift_slip_q15`), the speed, the
torque window and the vehicle friction estimate (:class:`~abs_ecu.friction.FrictionEstimate`).

The command never exceeds min(T_max, the corner's driver demand): outside ACTIVE it *is* that
value, and in ACTIVE every entry policy and controller clamps to it
(``tests/ecu/test_core.py`` checks it with hypothesis over arbitrary input sequences).
"""

from __future__ import annotations

import enum
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from abs_ecu.calibration import Calibration
from abs_ecu.codes import AbsState
from abs_ecu.controller_interface import SlipController
from abs_ecu.cornering import NO_CAP_Q15, CorneringRearLimit
from abs_ecu.errors import ConfigurationError
from abs_ecu.friction import FrictionEstimator, FrictionEstimatorState
from abs_ecu.policies import EntryPolicy, SlipTargetObserver, SpeedSource
from abs_ecu.q15 import Q15_FRAC_BITS, Q15_MAX, sat_range
from abs_ecu.settings import ControllerSettings
from abs_ecu.slip_target import SlipTargetSelector, SlipTargetState, shift_slip_q15
from abs_ecu.snapshot import controller_snapshot, state_fields
from abs_ecu.state_machine import AbsModeMachine, ModeInputs, ModeState
from abs_ecu.supervision import (
    ErrorCounters,
    Sample,
    StreamCounters,
    StreamSpec,
    Supervisor,
    counters_snapshot,
    sat_inc8,
)
from abs_ecu.yaw_delay import YawMomentDelay


def slip_q15(omega_mrad_s: int, v_mm_s: int, radius_mm: int, min_speed_mm_s: int) -> int:
    """Longitudinal slip λ = (v − r·ω)/v in Q15, clamped to [0, Q15_MAX].

    Parameters
    ----------
    omega_mrad_s : int within [0, 10⁶] [mrad/s]
        Wheel angular speed.
    v_mm_s : int within [0, 10⁵] [mm/s]
        The wheel's ground speed.
    radius_mm : int within [1, 2047] [mm]
        Wheel radius calibration.
    min_speed_mm_s : int > 0 [mm/s]
        Below this speed the slip is 0 (undefined at standstill).

    Returns
    -------
    int within [0, Q15_MAX], Q15
        A wheel faster than the car (traction, noise) reads 0; a locked wheel reads Q15_MAX.

    Notes
    -----
    Scaling and overflow: r·ω: 2047 × 10⁶ < 2³¹ in int32, rounded to mm/s by /1000. The
    difference v − r·ω is clamped to [0, v], so (v − r·ω) << 15 ≤ 10⁵ · 2¹⁵ < 2³² fits a uint32
    (``UDIV``); the quotient is truncated (≤ 1 LSB low) and ≤ 2¹⁵, saturated to Q15_MAX.
    """
    if v_mm_s < min_speed_mm_s:
        return 0
    rw_mm_s = (omega_mrad_s * radius_mm + 500) // 1000
    diff = sat_range(v_mm_s - rw_mm_s, 0, v_mm_s)
    lam = (diff << Q15_FRAC_BITS) // v_mm_s
    return Q15_MAX if lam > Q15_MAX else lam


@dataclass(frozen=True)
class CoreParts:
    """What a vehicle's channel set builds the core from (:meth:`ChannelSet.parts`).

    Attributes
    ----------
    calibration : Calibration
        Supervision, mode, vehicle friction estimate and torque window.
    streams : tuple of StreamSpec
        The supervised streams, the driving one (wheel speeds) first.
    fault_codes : IntEnum type
        The vehicle's fault code table (its status frame's).
    channels : tuple of tuple of int
        The layout: each brake channel's corners (one controller each; two corners: select-low).
    corner_demands : tuple of int
        Each corner's driver demand: its index among the pedal stream's values.
    speed, entry, observer : the policies (:mod:`abs_ecu.policies`)
    controllers : tuple of SlipController
        One per channel.
    targets : tuple of SlipTargetSelector
        One per corner.
    yaw : YawMomentDelay
        The front axle's yaw-moment window (disabled without two front channels).
    cornering : CorneringRearLimit
        The rear channels' slip-target cap in a turn (:mod:`abs_ecu.cornering`; disabled
        without rear channels).
    """

    calibration: Calibration
    streams: tuple[StreamSpec, ...]
    fault_codes: type[enum.IntEnum]
    channels: tuple[tuple[int, ...], ...]
    corner_demands: tuple[int, ...]
    speed: SpeedSource
    entry: EntryPolicy
    observer: SlipTargetObserver
    controllers: tuple[SlipController[Any], ...]
    targets: tuple[SlipTargetSelector, ...]
    yaw: YawMomentDelay
    cornering: CorneringRearLimit = field(default_factory=CorneringRearLimit.disabled)


@dataclass(frozen=True, slots=True)
class CoreOutputs:
    """What one tick produces (integers and int enums only; per-corner tuples in corner order).

    Attributes
    ----------
    torque_dnm : tuple of int [0.1 N·m]
        Each corner's command, within [0, min(T_max, its demand)].
    active_mask : int
        Bit i: corner i is under slip control.
    state : AbsState
    fault_code : IntEnum
        The vehicle's fault code (its DBC value table).
    slip_q15, slip_target_q15 : tuple of int, Q15
    surface_class : tuple of int
        Each corner's slip target's surface class (0 = UNKNOWN).
    wheel_mu_q14 : tuple of int, Q14
        Each corner's own friction estimate (0 without one).
    vehicle_mu_q14 : int, Q14
        The vehicle friction estimate μ̂ (0 until valid).
    vehicle_surface_class : int within [0, 4]
        DBC SurfaceClass of μ̂.
    z0_q15 : int, Q15
        The first channel's zero in use (0 for controllers without a compensator).
    ref_speed_mm_s, ref_state, ref_age_ticks, ref_decel_mm_s2 : int
        The speed source's speed and, for an estimate, how it is known.
    mu_split : int, 0 or 1
        The yaw-moment window held a front wheel back this tick.
    counters : ErrorCounters
        A copy of the error counters.
    degraded_wheels : int
        Bit i: wheel i's speed sensor is degraded (out of its own ABS control).
    """

    torque_dnm: tuple[int, ...]
    active_mask: int
    state: AbsState
    fault_code: enum.IntEnum
    slip_q15: tuple[int, ...]
    slip_target_q15: tuple[int, ...]
    surface_class: tuple[int, ...]
    wheel_mu_q14: tuple[int, ...]
    vehicle_mu_q14: int
    vehicle_surface_class: int
    z0_q15: int
    ref_speed_mm_s: int
    ref_state: int
    ref_age_ticks: int
    ref_decel_mm_s2: int
    mu_split: int
    counters: ErrorCounters
    degraded_wheels: int = 0


class EcuCore:
    """The ABS firmware core of a vehicle (see the module docstring).

    Parameters
    ----------
    calibration : Calibration or None
        The packaged calibration by default (the four-wheel car derives its wheels' from it).
    tick_us : int > 0 [µs]
        Control tick; must equal the plant's (``abs-ecu --tick-ms``).
    controller : str or SlipController
        A name of :data:`abs_ecu.variants.CONTROLLERS` (one instance per channel), or a ready
        instance for a one-channel vehicle.
    settings : ControllerSettings or mapping of str to int or None
        With a controller name: its settings, or overrides of the calibration's section for it
        (:func:`abs_ecu.variants.controller_settings`), e.g. ``{"z0_q15": 29491}`` for
        ``flc-vzlc-fixed``.
    slip_target : {"fixed", "adaptive"} or None
        The calibration's λ_d, or λ_d chosen from the road (:mod:`abs_ecu.slip_target`); None:
        the vehicle's default.
    vehicle : str
        A vehicle of :mod:`abs_ecu.channel_sets`.
    rear_axle : {"select-low", "individual"} or None
        The rear channels' layout, for a vehicle with a choice (None: its calibration's).
    vehicle_calibration : object or None
        The vehicle's own calibration (:class:`~abs_ecu.channel_sets.EcuOptions`).

    Raises
    ------
    ConfigurationError
        ``tick_us <= 0``, settings given with a ready controller instance, or options the
        vehicle refuses.
    UnknownControllerError, SettingsError
        From :func:`abs_ecu.variants.make_controller`.
    """

    def __init__(
        self,
        calibration: Calibration | None = None,
        tick_us: int = 1000,
        controller: str | SlipController[Any] = "flc-vzlc",
        settings: ControllerSettings | Mapping[str, int] | None = None,
        slip_target: str | None = None,
        *,
        vehicle: str = "quarter-car",
        rear_axle: str | None = None,
        vehicle_calibration: Any = None,
    ) -> None:
        from abs_ecu.channel_sets import EcuOptions, channel_set

        if tick_us <= 0:
            raise ConfigurationError(f"Expected tick_us > 0, but got {tick_us}.")
        if settings is not None and not isinstance(controller, str):
            raise ConfigurationError("Expected settings only with a controller name; a ready "
                                     "controller brings its own.")
        self.vehicle = vehicle
        self.channel_set = chosen = channel_set(vehicle)
        options = EcuOptions(calibration, tick_us, controller, settings, slip_target, rear_axle,
                             vehicle_calibration)
        chosen.check(options)
        parts = chosen.parts(options)
        self.parts = parts
        self.calibration = cal = parts.calibration
        self.tick_us = tick_us
        self.supervisor = Supervisor(cal, parts.streams, tick_us)
        self._pedal = self.supervisor.streams[self.supervisor.roles["pedal"]].state
        self.fault_codes = parts.fault_codes
        self.modes = AbsModeMachine(cal.low_speed_off_mm_s, self.supervisor.recovery_ticks,
                                    self.supervisor.latched_faults)
        self.friction = FrictionEstimator(cal, tick_us)
        self.channels = parts.channels
        self.corner_demands = parts.corner_demands
        self._demand_values = tuple(sorted(set(parts.corner_demands)))
        corners = len(parts.corner_demands)
        if corners & (corners - 1) or len(parts.targets) != corners:
            raise ConfigurationError(f"Expected a power of two of corners, each with its slip "
                                     f"target, but got {corners} and {len(parts.targets)}.")
        #: log2 of the corners: the mean of their slips is a shift.
        self.corner_shift = corners.bit_length() - 1
        #: Each corner's channel.
        self.channel_of = tuple(next(c for c, wheels in enumerate(parts.channels)
                                     if corner in wheels) for corner in range(corners))
        self.speed = parts.speed
        self.entry = parts.entry
        self.observer = parts.observer
        self.yaw = parts.yaw
        self.cornering = parts.cornering
        self.controllers = list(parts.controllers)
        self.targets = list(parts.targets)
        #: Each corner's slip this tick, Q15 (int16).
        self.slips = [0] * corners
        #: Each channel's last command [0.1 N·m] (uint16).
        self.commands_dnm = [0] * len(parts.channels)
        self.ticks = 0
        self._outputs = self._make_outputs([0] * corners, 0, 0)

    # -- inputs ----------------------------------------------------------------------------

    def receive(self, role: str, sample: Sample) -> None:
        """Take a frame of a stream other than the wheel speeds (between ticks; it acts from
        the next tick)."""
        self.supervisor.take(self.supervisor.roles[role], sample)

    def pedal(self, sample: Sample) -> None:
        """Take a driver demand frame (:meth:`receive` of the pedal stream)."""
        self.receive("pedal", sample)

    def step(self, sample: Sample) -> CoreOutputs:
        """One control tick, driven by a wheel-speed frame (valid or not).

        Returns
        -------
        CoreOutputs
            Its torques answer this frame.
        """
        accepted = self.supervisor.step(sample, self._braking())
        self.ticks += 1
        v = self.speed.step(self, accepted, 1 + self.supervisor.lost_frames, self._braking())
        self._transition(v)
        self.observer.begin_tick(self)
        demand = self._demands()
        if self.modes.state is AbsState.ACTIVE:
            torques, mask, mu_split = self._control(v, demand)
        else:
            torques, mask, mu_split = demand, 0, 0
        for channel, wheels in enumerate(self.channels):
            self.commands_dnm[channel] = torques[wheels[0]]
        self.observer.end_tick(self, torques)
        self._outputs = self._make_outputs(torques, mask, mu_split)
        return self._outputs

    def watchdog(self) -> CoreOutputs:
        """The node's watchdog expired: no wheel-speed frame for its timeout.

        Returns
        -------
        CoreOutputs
            Status after the timeout (FAULT once a first frame had been seen). There is no
            frame to answer, so the torques are informative only.
        """
        if self.supervisor.wheel_timeout():
            self._transition(self.speed.v_mm_s(self))
        self._outputs = self._make_outputs(self._demands(), 0, 0)
        return self._outputs

    # -- the tick --------------------------------------------------------------------------

    def _braking(self) -> bool:
        """PedalApplied and a demand above 0 in the last valid pedal frame."""
        values = self._pedal.values
        return values[0] == 1 and max(values[k] for k in self._demand_values) > 0

    def demands_dnm(self) -> list[int]:
        """Each corner's driver demand as the last valid pedal frame gave it, within
        [0, T_max] [0.1 N·m] (the valve control's master-pressure estimate)."""
        return self._demands()

    def take_applied_torques(self, torques_dnm: Sequence[int]) -> None:
        """After :meth:`step`: each corner's applied torque at the tick's end as the ECU's
        valve control models it [0.1 N·m], for the observer
        (:meth:`abs_ecu.policies.SlipTargetObserver.take_applied`)."""
        self.observer.take_applied(self, torques_dnm)

    def _demands(self) -> list[int]:
        """Each corner's torque window top: min(T_max, its demand)."""
        values, t_max = self._pedal.values, self.calibration.torque_max_dnm
        return [sat_range(values[k], 0, t_max) for k in self.corner_demands]

    def _control(self, v: int, demand: list[int]) -> tuple[list[int], int, int]:
        """The ACTIVE tick: targets, vehicle friction, the yaw window, each channel."""
        default = self.calibration.slip_target_q15
        slips = self.slips
        targets = [selector.step() for selector in self.targets]
        fed = [shift_slip_q15(slips[i], targets[i], default) for i in range(len(slips))]
        self.friction.step(v, sum(fed) >> self.corner_shift)
        estimate = self.friction.estimate
        limits = self.yaw.limits(self, demand, v)
        torques = [0] * len(slips)
        mask = 0
        degraded = self.supervisor.degraded
        cornering = self.cornering
        cap = NO_CAP_Q15
        if cornering.channels:
            accel, yaw = self.supervisor.streams[cornering.inertial].state.values[:2]
            share = cornering.utilisation_q15(v, accel, yaw, estimate.mu_q14)
            cap = cornering.cap_q15(share, default)
        for channel, wheels in enumerate(self.channels):
            slip = max(slips[w] for w in wheels)
            target = min(targets[w] for w in wheels)
            if channel in cornering.channels and cap < target:
                target = cap
            torque, controlled = self.entry.step(self, channel, wheels, slip, target, v,
                                                 limits[wheels[0]], estimate)
            if degraded:
                # The wheel speeds are not trusted: hold or release, never build.
                torque = min(torque, self.commands_dnm[channel])
            for w in wheels:
                torques[w] = torque
                if controlled:
                    mask |= 1 << w
        judged = self.supervisor.wheel_channels
        degraded_wheels = self.supervisor.degraded_wheels
        if judged is not None and degraded_wheels:
            for w in range(len(slips)):
                if degraded_wheels >> w & 1:
                    # Its own slip is its partner's: the partner's controller sets the axle.
                    if len(self.channels[self.channel_of[w]]) == 1:
                        torques[w] = min(torques[judged.spec.partners[w]], demand[w])
                    mask &= ~(1 << w)
        mu_split = self.yaw.held(self, torques, limits, demand)
        self.observer.observe(self, targets)
        return torques, mask, mu_split

    def _transition(self, v_mm_s: int) -> None:
        sup = self.supervisor
        before, after = self.modes.update(ModeInputs(
            qualified_fault=sup.qualified_fault(), braking=self._braking(), v_mm_s=v_mm_s,
            inputs_valid_ticks=sup.good_ticks))
        if after is before:
            return
        if after is AbsState.FAULT:
            sup.counters.fault_entries = sat_inc8(sup.counters.fault_entries)
        elif before is AbsState.FAULT:
            sup.clear_qualification()
        if after is AbsState.ACTIVE:
            self.friction.reset(v_mm_s)
            for selector in self.targets:
                selector.reset()
            self.entry.reset(self, self._demands())
            self.observer.reset(self)
            self.yaw.reset()

    def _make_outputs(self, torques: list[int], mask: int, mu_split: int) -> CoreOutputs:
        estimate = self.friction.estimate
        ref_state, ref_age, ref_decel = self.speed.reference_fields()
        corners = range(len(self.slips))
        return CoreOutputs(
            torque_dnm=tuple(torques), active_mask=mask, state=self.modes.state,
            fault_code=self.fault_codes(self.modes.fault_code), slip_q15=tuple(self.slips),
            slip_target_q15=tuple(t.target_q15 for t in self.targets),
            surface_class=tuple(t.surface_class for t in self.targets),
            wheel_mu_q14=tuple(self.observer.wheel_mu_q14(i) for i in corners),
            vehicle_mu_q14=estimate.mu_q14, vehicle_surface_class=estimate.surface_class,
            z0_q15=self.controllers[0].z0_in_use_q15, ref_speed_mm_s=self.speed.v_mm_s(self),
            ref_state=ref_state, ref_age_ticks=ref_age, ref_decel_mm_s2=ref_decel,
            mu_split=mu_split,
            counters=self.supervisor.counters.copy(),
            degraded_wheels=self.supervisor.degraded_wheels)

    # -- views -----------------------------------------------------------------------------

    @property
    def outputs(self) -> CoreOutputs:
        """The latest outputs."""
        return self._outputs

    @property
    def fault_code(self) -> enum.IntEnum:
        return self.fault_codes(self.modes.fault_code)

    def snapshot(self) -> dict[str, int]:
        """Every state field as an int, named as the C firmware's (``abs_core_state_t``)."""
        out = self.supervisor.snapshot("supervisor.")
        out.update(state_fields("mode.", self.modes.mode))
        out.update(state_fields("friction.", self.friction.state))
        for i, selector in enumerate(self.targets):
            out.update(state_fields(f"targets[{i}].", selector.state))
        for c, controller in enumerate(self.controllers):
            for key, value in controller_snapshot(controller).items():
                out[key.replace("controller.", f"controllers[{c}].", 1)] = value
        for name, policy in (("speed", self.speed), ("entry", self.entry),
                             ("observer", self.observer)):
            if policy.c_member:
                out.update(policy.snapshot(f"{name}.{policy.c_member}."))
        out.update(self.yaw.snapshot("yaw."))
        out.update({f"commands_dnm[{c}]": v for c, v in enumerate(self.commands_dnm)})
        out.update({f"slips_q15[{i}]": v for i, v in enumerate(self.slips)})
        last = self._outputs
        out.update({f"last.torque_dnm[{i}]": v for i, v in enumerate(last.torque_dnm)})
        out.update({f"last.slip_q15[{i}]": v for i, v in enumerate(last.slip_q15)})
        out["last.active_mask"] = last.active_mask
        out["last.mu_split"] = last.mu_split
        out.update(counters_snapshot("last.counters.", last.counters))
        return out

    def state_c_size_bytes(self) -> dict[str, int]:
        """Bytes of each part's state as an MCU holds it (C struct widths, no padding), by the
        C state's members (``tests/ecu/test_state_size.py`` holds them to the C structs)."""
        corners, channels = len(self.slips), len(self.channels)
        counters = len(self.supervisor.streams) * StreamCounters.C_SIZE_BYTES + 2
        return {
            "supervisor": self.supervisor.state_c_size_bytes,
            "mode": ModeState.C_SIZE_BYTES,
            "friction": FrictionEstimatorState.C_SIZE_BYTES,
            "targets": corners * SlipTargetState.C_SIZE_BYTES,
            "controllers": sum(c.state_c_size_bytes for c in self.controllers),
            "speed": self.speed.state_c_size_bytes,
            "entry": self.entry.state_c_size_bytes,
            "observer": self.observer.state_c_size_bytes,
            "yaw": self.yaw.state_c_size_bytes,
            "commands_dnm": 2 * channels,
            "slips_q15": 2 * corners,
            # uint16 torques and int16 slips per corner, uint8 mask and split flag, counters.
            "last": 2 * corners + 2 * corners + 1 + 1 + counters,
        }
