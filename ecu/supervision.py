"""Input supervision: every received sample checked, every failure debounced into a fault.

Two input streams are supervised, each with its own qualification counter:

* **Wheel speed** (WheelSpeed, every control tick): the frame's stateless checks (length, E2E CRC,
  DBC range) from the application, then here the E2E alive counter (repeated ⇒ stale data; a
  jump of d ⇒ d − 1 lost ticks, each counted as a bad tick), then plausibility against the last
  accepted sample: |Δω| ≤ n·(ω̇_max·dt) + noise, |Δv| ≤ n·(v̇_max·dt) + noise, with n the ticks
  since that sample, and r·ω ≤ 5/4·v + margin (a wheel cannot run much faster than the car while
  braking). A bad sample is not used: the last accepted one is held for the tick.
  A missing stream is the node's watchdog (wall clock, :meth:`InputSupervisor.wheel_timeout`),
  which faults at once: the node has already waited the watchdog time.
* **Pedal** (DriverBrakeDemand, every 10 ms): stateless checks, alive counter (a frame that
  failed the stateless checks still advances the expected counter, so one corrupt frame is one
  error, not two), plausibility of PedalApplied against PedalTorqueDemand, and a timeout
  counted in control ticks.

Qualification (an up/down counter per stream, as AUTOSAR's debounce counters): +increment on a
bad sample, −decrement on a good one (not below 0), fault at ≥ limit. With the default 4/1/12 a
persistent failure qualifies on its 3rd consecutive bad sample, and isolated errors at a rate up
to 1 in 5 never do. Bounds, from the first bad sample (default calibration, 1 ms tick):

==========================  =======================  ====================================
failure                     reaches FAULT after      in ms
==========================  =======================  ====================================
wheel-speed CRC / length /  3 WheelSpeed ticks       3 ms
range / repeat / implaus.
wheel-speed counter jump    the frame that shows     ≤ 1 ms after the gap
(≥ 3 frames lost)           the gap
wheel-speed silence         node watchdog            ``--watchdog-ms`` (20) + latency
pedal CRC / length / range  3 pedal frames           30 ms (pedal cycle 10 ms)
/ counter / implausible
pedal silence               50 control ticks         50 ms after the last valid frame
                            (5 missed cycles)
==========================  =======================  ====================================

Error counters are per kind and saturate at 255, as the DBC's 8-bit fields.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from abs_ecu.calibration import Calibration
from abs_ecu.codes import FaultCode, RxCode

COUNTER_MODULO = 16
ERROR_COUNTER_MAX = 0xFF


def sat_inc8(value: int, by: int = 1) -> int:
    """Saturating uint8 increment (error counters).

    Notes
    -----
    Scaling and overflow: uint8 in and out; stops at 255 instead of wrapping.
    """
    total = value + by
    return ERROR_COUNTER_MAX if total > ERROR_COUNTER_MAX else total


@dataclass(frozen=True, slots=True)
class WheelSpeedSample:
    """One received WheelSpeed frame as the core sees it.

    Attributes
    ----------
    rx : RxCode
        Stateless checks of the frame.
    counter : int within [0, 15], or -1
        E2E alive counter (-1 when the frame is too short to carry one).
    omega_mrad_s : int [mrad/s]
        Wheel angular speed, raw DBC unit (0 when rx is not OK).
    v_mm_s : int [mm/s]
        Vehicle speed, raw DBC unit (0 when rx is not OK).
    """

    rx: RxCode
    counter: int
    omega_mrad_s: int
    v_mm_s: int


@dataclass(frozen=True, slots=True)
class PedalSample:
    """One received DriverBrakeDemand frame.

    Attributes
    ----------
    rx : RxCode
    counter : int within [0, 15], or -1
    applied : int, 0 or 1
        PedalApplied.
    demand_dnm : int [0.1 N·m]
        PedalTorqueDemand, raw DBC unit.
    """

    rx: RxCode
    counter: int
    applied: int
    demand_dnm: int


@dataclass(slots=True)
class ErrorCounters:
    """Per-kind input error counters (uint8 each, saturating), the AbsErrorCounters frame."""

    wheel_speed_crc: int = 0
    wheel_speed_counter: int = 0
    wheel_speed_length: int = 0
    wheel_speed_timeouts: int = 0
    wheel_speed_implausible: int = 0
    pedal_errors: int = 0
    pedal_timeouts: int = 0
    fault_entries: int = 0
    total: int = 0
    """All input errors (not fault entries), the AbsStatus ErrorCountTotal."""


@dataclass(slots=True)
class SupervisorState:
    """What the supervisor remembers between samples (C widths in the comments)."""

    wheel_started: bool = False  # uint8 flag
    wheel_last_counter: int = -1  # int8
    wheel_bad_frames: int = 0  # uint8: frames without a usable counter since the last one
    wheel_debounce: int = 0  # uint8
    wheel_kind: FaultCode = FaultCode.NONE  # uint8: last bad kind
    omega_mrad_s: int = 0  # uint32: last accepted
    v_mm_s: int = 0  # uint32: last accepted
    ticks_since_accepted: int = 0  # uint16, saturating
    pedal_last_counter: int = -1  # int8
    pedal_debounce: int = 0  # uint8
    pedal_kind: FaultCode = FaultCode.NONE  # uint8
    pedal_applied: int = 0  # uint8: last valid
    pedal_demand_dnm: int = 0  # uint16: last valid
    pedal_seen: bool = False  # uint8 flag
    ticks_since_pedal: int = 0  # uint16, saturating
    pedal_timed_out: bool = False  # uint8 flag: this silence already counted
    good_ticks: int = 0  # uint16, saturating: consecutive ticks with every input valid
    counters: ErrorCounters = field(default_factory=ErrorCounters)

    C_SIZE_BYTES = 1 + 1 + 1 + 1 + 1 + 4 + 4 + 2 + 1 + 1 + 1 + 1 + 2 + 1 + 2 + 1 + 2 + 9
    """Bytes as a C struct of the widths above, without padding."""


_WHEEL_RX_FAULT = {
    RxCode.CRC: FaultCode.WHEEL_SPEED_CRC,
    RxCode.LENGTH: FaultCode.WHEEL_SPEED_LENGTH,
    RxCode.RANGE: FaultCode.WHEEL_SPEED_IMPLAUSIBLE,
}
_PEDAL_RX_FAULT = {
    RxCode.CRC: FaultCode.PEDAL_CRC,
    RxCode.LENGTH: FaultCode.PEDAL_LENGTH,
    RxCode.RANGE: FaultCode.PEDAL_IMPLAUSIBLE,
}
_U16_MAX = 0xFFFF


class InputSupervisor:
    """Checks both input streams and qualifies faults (see the module docstring).

    Parameters
    ----------
    calibration : Calibration
    tick_us : int > 0 [µs]
        Control tick; rate limits and timeouts are converted to it once.
    """

    def __init__(self, calibration: Calibration, tick_us: int) -> None:
        cal = calibration
        self.calibration = cal
        # Per-tick steps, rounded up so that a legal change is never rejected by rounding.
        self.omega_step_mrad_s = -(-cal.omega_accel_max_rad_s2 * tick_us // 1000)
        self.v_step_mm_s = -(-cal.vehicle_accel_max_mm_s2 * tick_us // 1_000_000)
        self.pedal_timeout_ticks = cal.ticks(cal.pedal_timeout_ms * 1000, tick_us)
        self.recovery_ticks = cal.ticks(cal.recovery_ms * 1000, tick_us)
        self.state = SupervisorState()

    # -- results read by the core ----------------------------------------------------------

    @property
    def omega_mrad_s(self) -> int:
        """Last accepted wheel speed [mrad/s]."""
        return self.state.omega_mrad_s

    @property
    def v_mm_s(self) -> int:
        """Last accepted vehicle speed [mm/s]."""
        return self.state.v_mm_s

    @property
    def pedal_applied(self) -> int:
        return self.state.pedal_applied

    @property
    def pedal_demand_dnm(self) -> int:
        """Last valid driver demand [0.1 N·m] (held through a pedal fault; 0 before any)."""
        return self.state.pedal_demand_dnm

    @property
    def counters(self) -> ErrorCounters:
        return self.state.counters

    @property
    def inputs_valid_ticks(self) -> int:
        """Consecutive ticks with every input valid (saturates at 65535)."""
        return self.state.good_ticks

    def qualified_fault(self) -> FaultCode:
        """The fault that is qualified now (wheel speed before pedal), NONE if none."""
        s = self.state
        if s.wheel_debounce >= self.calibration.debounce_limit:
            return s.wheel_kind
        if s.ticks_since_pedal > self.pedal_timeout_ticks:
            return FaultCode.PEDAL_TIMEOUT
        if s.pedal_debounce >= self.calibration.debounce_limit:
            return s.pedal_kind
        return FaultCode.NONE

    def clear_qualification(self) -> None:
        """Forget qualified faults (on recovery), so one new bad sample does not re-trip."""
        s = self.state
        s.wheel_debounce = 0
        s.pedal_debounce = 0
        s.wheel_kind = s.pedal_kind = FaultCode.NONE

    # -- wheel speed -----------------------------------------------------------------------

    def _count(self, kind: FaultCode) -> None:
        c = self.state.counters
        if kind is FaultCode.WHEEL_SPEED_CRC:
            c.wheel_speed_crc = sat_inc8(c.wheel_speed_crc)
        elif kind is FaultCode.WHEEL_SPEED_COUNTER:
            c.wheel_speed_counter = sat_inc8(c.wheel_speed_counter)
        elif kind is FaultCode.WHEEL_SPEED_LENGTH:
            c.wheel_speed_length = sat_inc8(c.wheel_speed_length)
        elif kind is FaultCode.WHEEL_SPEED_TIMEOUT:
            c.wheel_speed_timeouts = sat_inc8(c.wheel_speed_timeouts)
        elif kind is FaultCode.WHEEL_SPEED_IMPLAUSIBLE:
            c.wheel_speed_implausible = sat_inc8(c.wheel_speed_implausible)
        elif kind is FaultCode.PEDAL_TIMEOUT:
            c.pedal_timeouts = sat_inc8(c.pedal_timeouts)
        else:
            c.pedal_errors = sat_inc8(c.pedal_errors)
        c.total = sat_inc8(c.total)

    def _wheel_bad(self, kind: FaultCode, samples: int = 1) -> None:
        s = self.state
        self._count(kind)
        s.wheel_kind = kind
        step = samples * self.calibration.debounce_increment
        s.wheel_debounce = min(0xFF, s.wheel_debounce + step)
        s.good_ticks = 0

    def _plausible(self, omega: int, v: int, n: int) -> bool:
        cal = self.calibration
        s = self.state
        if cal.wheel_radius_mm * omega > (
            (v + (v >> 2) + cal.wheel_overspeed_mm_s) * 1000
        ):
            return False
        if not s.wheel_started:
            return True
        d_omega = abs(omega - s.omega_mrad_s)
        d_v = abs(v - s.v_mm_s)
        return (
            d_omega <= n * self.omega_step_mrad_s + cal.omega_noise_mrad_s
            and d_v <= n * self.v_step_mm_s + cal.vehicle_noise_mm_s
        )

    def wheel_sample(self, sample: WheelSpeedSample) -> bool:
        """Check one WheelSpeed frame; returns whether its values were accepted.

        Notes
        -----
        Scaling and overflow: r [mm] × ω [mrad/s] ≤ 2047 · 10⁶ < 2³¹ against
        (5/4·v + margin)·1000 ≤ 1.3·10⁸; rate limits n·step with n ≤ 65535 ticks and
        step ≤ 3·10⁴ stay below 2³¹. All int32.
        """
        s = self.state
        cal = self.calibration
        if s.ticks_since_accepted < _U16_MAX:
            s.ticks_since_accepted += 1
        if sample.rx is not RxCode.OK:
            self._wheel_bad(_WHEEL_RX_FAULT[sample.rx])
            # The frame came (it was a tick) but its counter is unusable: the next good counter
            # will have advanced past it, which is not a lost frame.
            s.wheel_bad_frames = min(0xFF, s.wheel_bad_frames + 1)
            return False
        lost = 0
        if s.wheel_last_counter >= 0:
            delta = (sample.counter - s.wheel_last_counter) % COUNTER_MODULO
            if delta == 0 and s.wheel_bad_frames == 0:
                self._wheel_bad(FaultCode.WHEEL_SPEED_COUNTER)
                return False
            lost = max(0, delta - 1 - s.wheel_bad_frames)
        s.wheel_last_counter = sample.counter
        s.wheel_bad_frames = 0
        if lost:
            # The frame itself is fresh and intact: count the gap, then judge its values.
            self._wheel_bad(FaultCode.WHEEL_SPEED_COUNTER, lost)
        if not self._plausible(sample.omega_mrad_s, sample.v_mm_s, s.ticks_since_accepted):
            self._wheel_bad(FaultCode.WHEEL_SPEED_IMPLAUSIBLE)
            return False
        s.wheel_started = True
        s.omega_mrad_s = sample.omega_mrad_s
        s.v_mm_s = sample.v_mm_s
        s.ticks_since_accepted = 0
        if not lost:
            s.wheel_debounce = max(0, s.wheel_debounce - cal.debounce_decrement)
        return True

    def wheel_timeout(self) -> bool:
        """The node's watchdog saw no WheelSpeed for its timeout; returns whether that faults.

        Before the first WheelSpeed frame a silent bus is not a fault (the ECU may have been
        started before the plant, as AUTOSAR E2E's initial NODATA state allows).
        """
        s = self.state
        if not s.wheel_started:
            return False
        self._count(FaultCode.WHEEL_SPEED_TIMEOUT)
        s.wheel_kind = FaultCode.WHEEL_SPEED_TIMEOUT
        s.wheel_debounce = self.calibration.debounce_limit
        s.good_ticks = 0
        s.wheel_last_counter = -1  # the next frame starts a new counter sequence
        return True

    # -- pedal -----------------------------------------------------------------------------

    def _pedal_bad(self, kind: FaultCode) -> None:
        s = self.state
        self._count(kind)
        s.pedal_kind = kind
        s.pedal_debounce = min(0xFF, s.pedal_debounce + self.calibration.debounce_increment)
        s.good_ticks = 0

    def pedal_sample(self, sample: PedalSample) -> bool:
        """Check one DriverBrakeDemand frame; returns whether its values were accepted."""
        s = self.state
        cal = self.calibration
        if sample.rx is not RxCode.OK:
            self._pedal_bad(_PEDAL_RX_FAULT[sample.rx])
            # The frame came but its counter is not used: take it as the next one, so that the
            # good frame after it is not judged a lost frame as well (counted once, as for the
            # wheel speed's frames without a usable counter).
            if s.pedal_last_counter >= 0:
                s.pedal_last_counter = (s.pedal_last_counter + 1) % COUNTER_MODULO
            return False
        last, s.pedal_last_counter = s.pedal_last_counter, sample.counter
        if last >= 0 and (sample.counter - last) % COUNTER_MODULO != 1:
            self._pedal_bad(FaultCode.PEDAL_COUNTER)
            return False
        inconsistent = (sample.applied == 0 and sample.demand_dnm > cal.pedal_implausible_dnm) or (
            sample.applied == 1 and sample.demand_dnm == 0
        )
        if inconsistent:
            self._pedal_bad(FaultCode.PEDAL_IMPLAUSIBLE)
            return False
        s.pedal_applied = sample.applied
        s.pedal_demand_dnm = sample.demand_dnm
        s.pedal_seen = True
        s.ticks_since_pedal = 0
        s.pedal_timed_out = False  # a new silence is a new timeout episode
        s.pedal_debounce = max(0, s.pedal_debounce - cal.debounce_decrement)
        return True

    # -- per control tick ------------------------------------------------------------------

    def tick(self, wheel_accepted: bool) -> None:
        """Book-keeping of one control tick: pedal timeout and the valid-input streak."""
        s = self.state
        if s.ticks_since_pedal < _U16_MAX:
            s.ticks_since_pedal += 1
        if s.ticks_since_pedal > self.pedal_timeout_ticks and not s.pedal_timed_out:
            s.pedal_timed_out = True
            self._count(FaultCode.PEDAL_TIMEOUT)
        if s.ticks_since_pedal > self.pedal_timeout_ticks:
            s.good_ticks = 0
        elif wheel_accepted and s.pedal_debounce == 0 and s.good_ticks < _U16_MAX:
            s.good_ticks += 1
        elif not wheel_accepted:
            s.good_ticks = 0
