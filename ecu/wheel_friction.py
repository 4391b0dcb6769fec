"""Each wheel's friction from its own torque balance, and the ECU's model of its brake channel.

The vehicle's deceleration says how much friction the four tyres use together; on split
friction that is an average of two roads. Each wheel's own friction follows from (8)::

    r·μ·F_z = T_b + J·dω/dt  (+ f_w·ω, negligible)

The ECU knows J and r (calibration), dω/dt from its wheel speed, and F_z from the static load
and the load transfer the accelerometer measures (F_z,front = F_s − k·a_x, F_z,rear = F_s + k·a_x).
It does not measure T_b, but it commands it: its **actuator model** (:class:`ActuatorModel`) runs
its own commands through the channel's dead time (a delay line of whole ticks) and lag (a
backward-Euler first-order filter), as a production ECU's pressure model does.

Over windows of ``wheel_friction_window_ms`` the mean modelled torque and the change of ω give
one μ_w per wheel; a window counts only while the wheel is under slip control and at its end
within ``wheel_friction_band_q15`` of its slip target (the tyre at its working point, not in a
transient), and the counted windows are low-passed. Each counted window is also an observation
(λ_d, μ_w) for the wheel's slip-target selector (:mod:`abs_ecu.slip_target`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from abs_ecu.errors import ConfigurationError
from abs_ecu.four_wheel_calibration import FourWheelCalibration
from abs_ecu.friction import MU_GUARD_BITS, MU_Q14_MAX
from abs_ecu.policies import SlipTargetObserver
from abs_ecu.q15 import rshift_round, sat_range
from abs_ecu.snapshot import state_fields

if TYPE_CHECKING:
    from abs_ecu.core import EcuCore

#: Longest dead time the delay line holds [ticks].
ACTUATOR_DELAY_MAX_TICKS = 32
#: Fraction bits of the modelled torque.
MODEL_FRAC_BITS = 8


@dataclass(slots=True)
class ActuatorModelState:
    """One channel's model state (C: uint16 ring[32], uint8 index, int32 torque_q8)."""

    ring_dnm: list[int] = field(default_factory=lambda: [0] * ACTUATOR_DELAY_MAX_TICKS)
    index: int = 0
    torque_q8: int = 0

    C_SIZE_BYTES = 2 * ACTUATOR_DELAY_MAX_TICKS + 1 + 4


class ActuatorModel:
    """The ECU's model of one brake channel: dead time in whole ticks, then a first-order lag.

    Parameters
    ----------
    dead_time_us, lag_us : int >= 0 [µs]
    tick_us : int > 0 [µs]

    Raises
    ------
    ConfigurationError
        A dead time longer than the delay line.
    """

    def __init__(self, dead_time_us: int, lag_us: int, tick_us: int) -> None:
        self.delay_ticks = (dead_time_us + tick_us // 2) // tick_us
        if self.delay_ticks > ACTUATOR_DELAY_MAX_TICKS:
            raise ConfigurationError(
                f"Expected a hydraulic dead time of at most {ACTUATOR_DELAY_MAX_TICKS} ticks, "
                f"but got {self.delay_ticks}.")
        #: Backward-Euler lag coefficient dt/(τ + dt), Q15 (1.0 without lag).
        self.alpha_q15 = (tick_us << 15) // (lag_us + tick_us)
        self.state = ActuatorModelState()

    @property
    def torque_dnm(self) -> int:
        """The modelled applied torque [0.1 N·m]."""
        return rshift_round(self.state.torque_q8, MODEL_FRAC_BITS)

    def reset(self) -> None:
        s = self.state
        for i in range(ACTUATOR_DELAY_MAX_TICKS):
            s.ring_dnm[i] = 0
        s.index = 0
        s.torque_q8 = 0

    def step(self, command_dnm: int) -> int:
        """Take this tick's command; returns the modelled applied torque [0.1 N·m].

        Notes
        -----
        Scaling and overflow: commands ≤ 65535 (uint16 ring). The lag's update
        (target·2⁸ − y) < 2²⁵ × α (Q15) < 2⁴⁰ is int64, rounded right by 15; y stays between
        its old value and the target (α ≤ 1).
        """
        s = self.state
        if self.delay_ticks == 0:
            delayed = command_dnm
        else:
            delayed = s.ring_dnm[s.index]
            s.ring_dnm[s.index] = command_dnm
            s.index = 0 if s.index + 1 >= self.delay_ticks else s.index + 1
        target = delayed << MODEL_FRAC_BITS
        s.torque_q8 += rshift_round((target - s.torque_q8) * self.alpha_q15, 15)
        return self.torque_dnm


@dataclass(slots=True)
class WheelFrictionState:
    """One wheel's torque-balance estimate (C widths in the comments)."""

    torque_sum_dnm: int = 0  # int32: Σ modelled torque over the window
    omega_start_raw: int = 0  # uint16: ω at the window's start [1/64 rad/s]
    window_tick: int = 0  # uint8
    mu_lpf_q22: int = 0  # int32: low-passed μ, Q14 with 8 guard bits
    windows: int = 0  # uint8, saturating
    last_mu_q14: int = 0  # int16: the last counted window's μ

    C_SIZE_BYTES = 4 + 2 + 1 + 4 + 1 + 2


class WheelFrictionEstimator:
    """One wheel's friction from its torque balance (module docstring).

    Parameters
    ----------
    calibration : FourWheelCalibration
    tick_us : int > 0 [µs]
    front : bool
        A front wheel (it gains load when the car decelerates) or a rear one.
    """

    def __init__(self, calibration: FourWheelCalibration, tick_us: int, front: bool) -> None:
        cal = calibration
        self.calibration = cal
        self.front = front
        self.window_ticks = cal.ticks(cal.wheel_friction_window_ms * 1000, tick_us)
        if self.window_ticks > 255:
            raise ConfigurationError(f"Expected a wheel friction window of at most 255 ticks, "
                                     f"but got {self.window_ticks}.")
        #: The window's length [µs].
        self.window_us = self.window_ticks * tick_us
        self.state = WheelFrictionState()

    @property
    def valid(self) -> bool:
        return self.state.windows >= self.calibration.wheel_friction_prime_windows

    @property
    def mu_q14(self) -> int:
        """μ̂ of this wheel, Q14 (0 until valid)."""
        if not self.valid:
            return 0
        return rshift_round(self.state.mu_lpf_q22, MU_GUARD_BITS)

    def reset(self, omega_raw: int) -> None:
        """A new stop: forget μ̂, start a window at ω."""
        s = self.state
        s.torque_sum_dnm = 0
        s.omega_start_raw = omega_raw
        s.window_tick = 0
        s.mu_lpf_q22 = 0
        s.windows = 0
        s.last_mu_q14 = 0

    def normal_load_n(self, accel_mm_s2: int) -> int:
        """F̂_z [N] from the static load and the load transfer (accel negative when braking).

        Notes
        -----
        Scaling and overflow: k ≤ 2000 kg × |a| ≤ 2¹⁵ < 2²⁶ (int32), /1000 with rounding half
        away from zero; held ≥ 1 N (the division below needs it).
        """
        cal = self.calibration
        product = cal.load_transfer_kg * accel_mm_s2
        transfer = (product + 500) // 1000 if product >= 0 else -((-product + 500) // 1000)
        load = cal.front_wheel_load_n - transfer if self.front else cal.rear_wheel_load_n + transfer
        return max(1, load)

    def window_mu_q14(self, torque_mean_dnm: int, omega_change_raw: int,
                      accel_mm_s2: int) -> int:
        """μ of one window from the mean torque, the change of ω and the acceleration."""
        return torque_balance_mu_q14(self.calibration, torque_mean_dnm, omega_change_raw,
                                     self.window_us, self.normal_load_n(accel_mm_s2))

    def step(self, modelled_torque_dnm: int, omega_raw: int, accel_mm_s2: int,
             at_working_point: bool) -> int | None:
        """One tick; at a window's end returns its μ if the window counts, else None.

        Parameters
        ----------
        modelled_torque_dnm : int >= 0 [0.1 N·m]
            The actuator model's applied torque this tick.
        omega_raw : int [1/64 rad/s]
        accel_mm_s2 : int [mm/s²]
            The accelerometer (bias removed).
        at_working_point : bool
            The wheel is under slip control and near its target at this tick.

        Notes
        -----
        Scaling and overflow: the torque sum ≤ 255 × 65535 < 2²⁴ (int32); the low-pass as
        :class:`abs_ecu.friction.FrictionEstimator`'s (Q22 in int32).
        """
        s = self.state
        s.torque_sum_dnm += modelled_torque_dnm
        s.window_tick += 1
        if s.window_tick < self.window_ticks:
            return None
        mean = s.torque_sum_dnm // self.window_ticks
        mu = self.window_mu_q14(mean, omega_raw - s.omega_start_raw, accel_mm_s2)
        s.torque_sum_dnm = 0
        s.window_tick = 0
        s.omega_start_raw = omega_raw
        if not at_working_point:
            return None
        target = mu << MU_GUARD_BITS
        if s.windows == 0:
            s.mu_lpf_q22 = target
        else:
            s.mu_lpf_q22 += rshift_round(target - s.mu_lpf_q22,
                                         self.calibration.wheel_friction_lpf_shift)
        if s.windows < 0xFF:
            s.windows += 1
        s.last_mu_q14 = mu
        return mu


def road_torque_dnm(calibration: FourWheelCalibration, torque_dnm: int, omega_change_raw: int,
                    span_us: int) -> int:
    """The road's torque on a wheel from (8): T_b + J·Δω/Δt [0.1 N·m] (f_w·ω neglected).

    Parameters
    ----------
    torque_dnm : int >= 0 [0.1 N·m]
        The (modelled) brake torque over the span.
    omega_change_raw : int [1/64 rad/s]
        The wheel's change of speed over the span (negative while it decelerates).
    span_us : int > 0 [µs]

    Notes
    -----
    Scaling and overflow: J·Δω in 0.1 N·m is J [g·m²] (≤ 2²⁰) × Δω (|·| < 2¹⁴) × 10⁴ over
    64·span: the numerator < 2⁴⁸ needs int64, rounded half away from zero.
    """
    numerator = calibration.wheel_inertia_g_m2 * omega_change_raw * 10_000
    denominator = 64 * span_us
    if numerator >= 0:
        inertia_dnm = (numerator + denominator // 2) // denominator
    else:
        inertia_dnm = -((-numerator + denominator // 2) // denominator)
    return torque_dnm + inertia_dnm


def friction_q14(calibration: FourWheelCalibration, road_dnm: int, load_n: int) -> int:
    """μ = road torque / (r·F_z), Q14, clamped to [0, MU_Q14_MAX].

    Notes
    -----
    Scaling and overflow: the road torque (≤ 2¹⁷ dnm) × 100 × 2¹⁴ < 2⁴¹ (int64) over r·F
    (> 0, < 2³⁶), rounded.
    """
    if road_dnm <= 0:
        return 0
    divisor = calibration.wheel_radius_mm * load_n
    mu = ((road_dnm * 100 << 14) + divisor // 2) // divisor
    return sat_range(mu, 0, MU_Q14_MAX)


def torque_balance_mu_q14(calibration: FourWheelCalibration, torque_dnm: int,
                          omega_change_raw: int, span_us: int, load_n: int) -> int:
    """μ from (8): (T_b + J·Δω/Δt)/(r·F_z), Q14 (:func:`road_torque_dnm`, :func:`friction_q14`)."""
    return friction_q14(calibration,
                        road_torque_dnm(calibration, torque_dnm, omega_change_raw, span_us),
                        load_n)


def braking_accel_mm_s2(calibration: FourWheelCalibration, road_dnm_sum: int,
                        gravity_mm_s2: int) -> int:
    """The car's acceleration [mm/s², < 0 braking] from the sum of its four road torques.

    a = −Σ(T_road/r) / m with m = 2·(F_s,front + F_s,rear)/g: the deceleration the wheels
    make now, without the accelerometer's frame delay (drag left out).

    Notes
    -----
    Scaling and overflow: Σ ≤ 2¹⁹ dnm × 100 × g (< 2¹⁴) < 2⁴⁰ (int64), over 2·r·ΣF_s (< 2²⁸).
    """
    if road_dnm_sum <= 0:
        return 0
    divisor = 2 * calibration.wheel_radius_mm * (calibration.front_wheel_load_n
                                                 + calibration.rear_wheel_load_n)
    return -((road_dnm_sum * 100 * gravity_mm_s2 + divisor // 2) // divisor)


def hold_torque_dnm(calibration: FourWheelCalibration, mu_q14: int, load_n: int) -> int:
    """r·μ·F_z [0.1 N·m]: the torque a wheel holds at friction μ (the inverse of the above).

    Notes
    -----
    Scaling and overflow: μ (< 2¹⁵) × r (< 2¹¹) × F (< 2¹⁵) < 2⁴¹ (int64), over 100·2¹⁴,
    rounded; ≤ 2¹⁷ for the calibration's ranges.
    """
    product = mu_q14 * calibration.wheel_radius_mm * load_n
    return (product + (100 << 13)) // (100 << 14)


#: Ticks of wheel-speed history the entry's torque balance differentiates over.
ENTRY_SPAN_TICKS = 4


@dataclass(slots=True)
class TorqueBalanceState:
    """The observer's histories (C widths in the comments): each wheel's last
    ENTRY_SPAN_TICKS accepted speeds and modelled torques at the end of those ticks, and what
    the entry reads of them this tick."""

    omega_history: list[list[int]] = field(
        default_factory=lambda: [[0] * ENTRY_SPAN_TICKS for _ in range(4)])  # uint16 rings
    torque_history: list[list[int]] = field(
        default_factory=lambda: [[0] * ENTRY_SPAN_TICKS for _ in range(4)])  # uint16 rings
    span_torque_sum: list[int] = field(default_factory=lambda: [0] * 4)  # int32
    span_ago: list[int] = field(default_factory=lambda: [0] * 4)  # uint16: ω a span ago
    index: int = 0  # uint8: the rings' position

    C_SIZE_BYTES = 2 * 4 * ENTRY_SPAN_TICKS * 2 + 4 * 4 + 4 * 2 + 1


class TorqueBalance(SlipTargetObserver):
    """Each wheel's friction from its torque balance votes for its slip target (module
    docstring); the actuator models and the histories the pass-through's entry reads.

    Parameters
    ----------
    calibration : FourWheelCalibration
    tick_us : int > 0 [µs]
    """

    c_member = "torque_balance"

    def __init__(self, calibration: FourWheelCalibration, tick_us: int) -> None:
        cal = calibration
        self.calibration = cal
        self.band_q15 = cal.wheel_friction_band_q15
        self.span_us = ENTRY_SPAN_TICKS * tick_us
        self.estimators = [WheelFrictionEstimator(cal, tick_us, front=i < 2) for i in range(4)]
        self.actuators = [ActuatorModel(cal.hydraulic_dead_time_us, cal.hydraulic_lag_us, tick_us)
                          for _ in range(4)]
        self.state = TorqueBalanceState()

    state_c_size_bytes = (4 * (WheelFrictionState.C_SIZE_BYTES + ActuatorModelState.C_SIZE_BYTES)
                          + TorqueBalanceState.C_SIZE_BYTES)

    def snapshot(self, prefix: str) -> dict[str, int]:
        out: dict[str, int] = {}
        for i in range(4):
            out.update(state_fields(f"{prefix}wheel_friction[{i}].", self.estimators[i].state))
            out.update(state_fields(f"{prefix}actuators[{i}].", self.actuators[i].state))
        out.update(state_fields(prefix, self.state))
        return out

    def reset(self, core: EcuCore) -> None:
        omega = core.supervisor.streams[0].state.values
        for i, estimator in enumerate(self.estimators):
            estimator.reset(omega[i])

    def begin_tick(self, core: EcuCore) -> None:
        """The span the entry differentiates over ends now.

        Notes
        -----
        Scaling and overflow: the torques that acted over the span, the model's at the end of
        each of the last ENTRY_SPAN_TICKS ticks: Σ ≤ 4·65535 (int32).
        """
        s = self.state
        omega = core.supervisor.streams[0].state.values
        index = s.index
        for i in range(4):
            s.span_ago[i] = s.omega_history[i][index]
            s.span_torque_sum[i] = sum(s.torque_history[i])
            s.omega_history[i][index] = omega[i]

    def observe(self, core: EcuCore, targets: list[int]) -> None:
        omega = core.supervisor.streams[0].state.values
        accel = core.speed.accel_mm_s2
        # A released reference axle's wheels are nowhere near their working point.
        released = core.speed.rear_axle_released
        roads = self.road_torques_dnm(omega)
        for i, estimator in enumerate(self.estimators):
            if core.entry.controlled(core.channel_of[i]) and not (released and i >= 2):
                core.targets[i].note_friction(
                    friction_q14(self.calibration, roads[i], estimator.normal_load_n(accel)),
                    core.slips[i])
            at_point = (core.entry.controlled(core.channel_of[i])
                        and not (released and i >= 2)
                        and abs(core.slips[i] - targets[i]) <= self.band_q15)
            mu = estimator.step(self.actuators[i].torque_dnm, omega[i], accel, at_point)
            if mu is not None and estimator.valid:
                core.targets[i].observe(estimator.mu_q14, targets[i])

    def end_tick(self, core: EcuCore, torques: list[int]) -> None:
        s = self.state
        index = s.index
        for i in range(4):
            s.torque_history[i][index] = self.actuators[i].step(torques[i])
        s.index = 0 if index + 1 >= ENTRY_SPAN_TICKS else index + 1

    def take_applied(self, core: EcuCore, torques_dnm: Sequence[int]) -> None:
        """The valve control's modelled torques replace the actuator models' for the tick
        that just ended: the model's state (what the next tick's friction window reads) and
        the entry's history entry that :meth:`end_tick` wrote.

        Notes
        -----
        Scaling and overflow: torques ≤ 65535 (the history's uint16), shifted by the model's
        8 fraction bits below 2²⁴ (int32).
        """
        s = self.state
        last = s.index - 1 if s.index > 0 else ENTRY_SPAN_TICKS - 1
        for i in range(4):
            self.actuators[i].state.torque_q8 = torques_dnm[i] << MODEL_FRAC_BITS
            s.torque_history[i][last] = torques_dnm[i]

    def wheel_mu_q14(self, corner: int) -> int:
        return self.estimators[corner].mu_q14

    def road_torques_dnm(self, omega_raw: list[int]) -> list[int]:
        """Each wheel's road torque over the span that ends now (:func:`road_torque_dnm`)."""
        s = self.state
        return [road_torque_dnm(self.calibration, s.span_torque_sum[i] // ENTRY_SPAN_TICKS,
                                omega_raw[i] - s.span_ago[i], self.span_us) for i in range(4)]
