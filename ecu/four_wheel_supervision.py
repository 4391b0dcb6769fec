"""Input supervision of the four-wheel firmware: three streams, each checked and debounced.

The same rules as the quarter car's (:mod:`abs_ecu.supervision`), for the four-wheel frames:

* **WheelSpeeds4W** (every tick): the frame's stateless checks (length, E2E CRC, range), its
  alive counter (a repeat is stale data, a jump of d is d − 1 lost ticks), and each wheel's
  plausibility against its last accepted value, |Δω| ≤ n·ω̇_max·dt + noise. A bad frame is not
  used: the last accepted speeds are held. Silence is the node's watchdog (it faults at once).
* **InertialSensor** (every 10 ms): stateless checks, alive counter, |a_x| and |ψ̇| within the
  sensor's range, |Δa_x| per frame within ``accel_step_max_mm_s2``, and a timeout counted in
  control ticks (``inertial_timeout_ms``).
* **DriverBrakeDemand4W** (every 10 ms): stateless checks, alive counter, PedalApplied consistent
  with the two demands, and a timeout (the quarter car's ``pedal_timeout_ms``).

Each stream has its own up/down qualification counter (the calibration's 4/1/12: a persistent
failure qualifies on its 3rd consecutive bad sample; isolated errors at up to 1 in 5 never do),
implemented once in :class:`StreamMonitor`. The qualified fault, wheel speeds first, then the
inertial sensor, then the pedal, puts the ECU into FAULT (:mod:`abs_ecu.state_machine`): ABS
passive, the driver's demand passes through. Plausibility faults latch until a power cycle.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from abs_ecu.calibration import Calibration
from abs_ecu.codes import RxCode
from abs_ecu.four_wheel_calibration import FourWheelCalibration
from abs_ecu.four_wheel_codes import FaultCode4W
from abs_ecu.supervision import COUNTER_MODULO, sat_inc8

_U16_MAX = 0xFFFF


@dataclass(frozen=True, slots=True)
class WheelSpeedsSample:
    """One received WheelSpeeds4W frame (raw DBC units).

    Attributes
    ----------
    rx : RxCode
    counter : int within [0, 15], or -1
    omega_raw : 4 int [1/64 rad/s]
        FL, FR, RL, RR (0 when rx is not OK).
    """

    rx: RxCode
    counter: int
    omega_raw: tuple[int, int, int, int]


@dataclass(frozen=True, slots=True)
class InertialSample:
    """One received InertialSensor frame: a_x [mm/s²] and ψ̇ [0.0001 rad/s] (raw)."""

    rx: RxCode
    counter: int
    accel_mm_s2: int
    yaw_raw: int


@dataclass(frozen=True, slots=True)
class AxlePedalSample:
    """One received DriverBrakeDemand4W frame: applied flag, front and rear demand [0.1 N·m]."""

    rx: RxCode
    counter: int
    applied: int
    front_dnm: int
    rear_dnm: int


@dataclass(slots=True)
class ErrorCounters4W:
    """Per-kind input error counters (uint8 each, saturating): AbsErrorCounters4W."""

    wheel_comm: int = 0
    wheel_timeouts: int = 0
    wheel_implausible: int = 0
    inertial_comm: int = 0
    inertial_timeouts: int = 0
    inertial_implausible: int = 0
    pedal_errors: int = 0
    pedal_timeouts: int = 0
    fault_entries: int = 0
    total: int = 0

    C_SIZE_BYTES = 10


@dataclass(slots=True)
class StreamState:
    """One stream's memory (C: int8 last counter, uint8 bad frames, debounce, kind, flags)."""

    started: bool = False
    last_counter: int = -1
    bad_frames: int = 0
    debounce: int = 0
    kind: FaultCode4W = FaultCode4W.NONE

    C_SIZE_BYTES = 5


class StreamMonitor:
    """Alive-counter check and fault qualification of one E2E-protected stream.

    Parameters
    ----------
    calibration : Calibration
        The debounce increment, decrement and limit.
    """

    def __init__(self, calibration: Calibration) -> None:
        self.increment = calibration.debounce_increment
        self.decrement = calibration.debounce_decrement
        self.limit = calibration.debounce_limit
        self.state = StreamState()

    @property
    def qualified(self) -> bool:
        return self.state.debounce >= self.limit

    def bad(self, kind: FaultCode4W, samples: int = 1) -> None:
        """Count ``samples`` bad samples of ``kind`` toward qualification."""
        s = self.state
        s.kind = kind
        s.debounce = min(0xFF, s.debounce + samples * self.increment)

    def bad_frame(self, kind: FaultCode4W) -> None:
        """A frame that failed its stateless checks: its counter cannot be trusted either."""
        self.bad(kind)
        self.state.bad_frames = min(0xFF, self.state.bad_frames + 1)

    def counter(self, counter: int, kind: FaultCode4W) -> int | None:
        """Judge an intact frame's alive counter; returns the lost frames, None if repeated.

        A repeat (stale data) is counted as bad; lost frames are counted by the caller.
        """
        s = self.state
        lost = 0
        if s.last_counter >= 0:
            delta = (counter - s.last_counter) % COUNTER_MODULO
            if delta == 0 and s.bad_frames == 0:
                self.bad(kind)
                return None
            lost = max(0, delta - 1 - s.bad_frames)
        s.last_counter = counter
        s.bad_frames = 0
        return lost

    def good(self) -> None:
        s = self.state
        s.started = True
        s.debounce = max(0, s.debounce - self.decrement)

    def clear(self) -> None:
        self.state.debounce = 0
        self.state.kind = FaultCode4W.NONE

    def restart(self) -> None:
        """After a timeout the next frame starts a new counter sequence."""
        self.state.last_counter = -1


_WHEEL_RX = {RxCode.CRC: FaultCode4W.WHEEL_SPEED_CRC, RxCode.LENGTH: FaultCode4W.WHEEL_SPEED_LENGTH,
             RxCode.RANGE: FaultCode4W.WHEEL_SPEED_IMPLAUSIBLE}
_INERTIAL_RX = {RxCode.CRC: FaultCode4W.INERTIAL_CRC, RxCode.LENGTH: FaultCode4W.INERTIAL_LENGTH,
                RxCode.RANGE: FaultCode4W.INERTIAL_IMPLAUSIBLE}
_PEDAL_RX = {RxCode.CRC: FaultCode4W.PEDAL_CRC, RxCode.LENGTH: FaultCode4W.PEDAL_LENGTH,
             RxCode.RANGE: FaultCode4W.PEDAL_IMPLAUSIBLE}


@dataclass(slots=True)
class FourWheelSupervisorState:
    """What the supervisor remembers besides the streams (C widths in the comments)."""

    omega_raw: list[int] = field(default_factory=lambda: [0, 0, 0, 0])  # uint16 × 4
    ticks_since_wheels: int = 0  # uint16, saturating
    accel_mm_s2: int = 0  # int16: last accepted
    yaw_raw: int = 0  # int16: last accepted
    inertial_seen: bool = False  # uint8
    ticks_since_inertial: int = 0  # uint16
    inertial_timed_out: bool = False  # uint8
    pedal_applied: int = 0  # uint8
    front_dnm: int = 0  # uint16
    rear_dnm: int = 0  # uint16
    ticks_since_pedal: int = 0  # uint16
    pedal_timed_out: bool = False  # uint8
    good_ticks: int = 0  # uint16
    counters: ErrorCounters4W = field(default_factory=ErrorCounters4W)

    C_SIZE_BYTES = 8 + 2 + 2 + 2 + 1 + 2 + 1 + 1 + 2 + 2 + 2 + 1 + 2 + ErrorCounters4W.C_SIZE_BYTES


class FourWheelSupervisor:
    """Checks the three input streams and qualifies faults (module docstring).

    Parameters
    ----------
    calibration : Calibration
        Debounce, pedal timeout and plausibility of the pedal (the quarter car's).
    four_wheel : FourWheelCalibration
        Wheel-speed and inertial plausibility, the inertial timeout.
    tick_us : int > 0 [µs]
    """

    def __init__(self, calibration: Calibration, four_wheel: FourWheelCalibration,
                 tick_us: int) -> None:
        self.calibration = calibration
        self.four_wheel = four_wheel
        # Rounded up, so that a legal change is never rejected by rounding (as the quarter's).
        self.omega_step_raw = -(-four_wheel.omega_accel_max_rad_s2 * 64 * tick_us // 1_000_000)
        self.pedal_timeout_ticks = calibration.ticks(calibration.pedal_timeout_ms * 1000, tick_us)
        self.inertial_timeout_ticks = four_wheel.ticks(four_wheel.inertial_timeout_ms * 1000,
                                                       tick_us)
        self.recovery_ticks = calibration.ticks(calibration.recovery_ms * 1000, tick_us)
        self.wheels = StreamMonitor(calibration)
        self.inertial = StreamMonitor(calibration)
        self.pedal = StreamMonitor(calibration)
        self.state = FourWheelSupervisorState()

    @property
    def counters(self) -> ErrorCounters4W:
        return self.state.counters

    @property
    def state_c_size_bytes(self) -> int:
        """Bytes of the supervisor's state as an MCU holds it (three streams and the rest)."""
        return 3 * StreamState.C_SIZE_BYTES + FourWheelSupervisorState.C_SIZE_BYTES

    def _count(self, kind: FaultCode4W) -> None:
        c = self.state.counters
        if kind in (FaultCode4W.WHEEL_SPEED_CRC, FaultCode4W.WHEEL_SPEED_COUNTER,
                    FaultCode4W.WHEEL_SPEED_LENGTH):
            c.wheel_comm = sat_inc8(c.wheel_comm)
        elif kind is FaultCode4W.WHEEL_SPEED_TIMEOUT:
            c.wheel_timeouts = sat_inc8(c.wheel_timeouts)
        elif kind is FaultCode4W.WHEEL_SPEED_IMPLAUSIBLE:
            c.wheel_implausible = sat_inc8(c.wheel_implausible)
        elif kind in (FaultCode4W.INERTIAL_CRC, FaultCode4W.INERTIAL_COUNTER,
                      FaultCode4W.INERTIAL_LENGTH):
            c.inertial_comm = sat_inc8(c.inertial_comm)
        elif kind is FaultCode4W.INERTIAL_TIMEOUT:
            c.inertial_timeouts = sat_inc8(c.inertial_timeouts)
        elif kind is FaultCode4W.INERTIAL_IMPLAUSIBLE:
            c.inertial_implausible = sat_inc8(c.inertial_implausible)
        elif kind is FaultCode4W.PEDAL_TIMEOUT:
            c.pedal_timeouts = sat_inc8(c.pedal_timeouts)
        else:
            c.pedal_errors = sat_inc8(c.pedal_errors)
        c.total = sat_inc8(c.total)

    def _bad(self, stream: StreamMonitor, kind: FaultCode4W, samples: int = 1,
             frame: bool = False) -> None:
        for _ in range(samples):
            self._count(kind)
        if frame:
            stream.bad_frame(kind)
        else:
            stream.bad(kind, samples)
        self.state.good_ticks = 0

    def _received(self, stream: StreamMonitor, rx_faults: dict[RxCode, FaultCode4W], rx: RxCode,
                  counter: int, counter_fault: FaultCode4W) -> int | None:
        """The reception and counter checks a wheel-speed or inertial frame starts with.

        Returns the samples lost before this one (counted as bad), or None when the frame is
        refused (a reception error, or a repeated counter).
        """
        if rx is not RxCode.OK:
            self._bad(stream, rx_faults[rx], frame=True)
            return None
        lost = stream.counter(counter, counter_fault)
        if lost is None:
            self._count(counter_fault)
            self.state.good_ticks = 0
            return None
        if lost:
            self._bad(stream, counter_fault, lost)
        return lost

    def qualified_fault(self) -> FaultCode4W:
        """The fault that is qualified now (wheels, inertial, pedal), NONE if none."""
        s = self.state
        if self.wheels.qualified:
            return self.wheels.state.kind
        if s.ticks_since_inertial > self.inertial_timeout_ticks:
            return FaultCode4W.INERTIAL_TIMEOUT
        if self.inertial.qualified:
            return self.inertial.state.kind
        if s.ticks_since_pedal > self.pedal_timeout_ticks:
            return FaultCode4W.PEDAL_TIMEOUT
        if self.pedal.qualified:
            return self.pedal.state.kind
        return FaultCode4W.NONE

    def clear_qualification(self) -> None:
        for stream in (self.wheels, self.inertial, self.pedal):
            stream.clear()

    # -- wheel speeds ----------------------------------------------------------------------

    def wheel_sample(self, sample: WheelSpeedsSample) -> bool:
        """Check one WheelSpeeds4W frame; returns whether its values were accepted.

        Notes
        -----
        Scaling and overflow: n ≤ 65535 ticks × step ≤ 2¹⁴ < 2³¹ (int32).
        """
        s = self.state
        if s.ticks_since_wheels < _U16_MAX:
            s.ticks_since_wheels += 1
        lost = self._received(self.wheels, _WHEEL_RX, sample.rx, sample.counter,
                              FaultCode4W.WHEEL_SPEED_COUNTER)
        if lost is None:
            return False
        if self.wheels.state.started:
            allowed = s.ticks_since_wheels * self.omega_step_raw + self.four_wheel.omega_noise_raw
            for i in range(4):
                if abs(sample.omega_raw[i] - s.omega_raw[i]) > allowed:
                    self._bad(self.wheels, FaultCode4W.WHEEL_SPEED_IMPLAUSIBLE)
                    return False
        for i in range(4):
            s.omega_raw[i] = sample.omega_raw[i]
        s.ticks_since_wheels = 0
        if lost:
            self.wheels.state.started = True
        else:
            self.wheels.good()
        return True

    def wheel_timeout(self) -> bool:
        """The node's watchdog saw no WheelSpeeds4W for its timeout; whether that faults."""
        if not self.wheels.state.started:
            return False
        self._count(FaultCode4W.WHEEL_SPEED_TIMEOUT)
        self.wheels.state.kind = FaultCode4W.WHEEL_SPEED_TIMEOUT
        self.wheels.state.debounce = self.wheels.limit
        self.wheels.restart()
        self.state.good_ticks = 0
        return True

    # -- inertial --------------------------------------------------------------------------

    def inertial_sample(self, sample: InertialSample) -> bool:
        """Check one InertialSensor frame; returns whether its values were accepted."""
        s = self.state
        fw = self.four_wheel
        lost = self._received(self.inertial, _INERTIAL_RX, sample.rx, sample.counter,
                              FaultCode4W.INERTIAL_COUNTER)
        if lost is None:
            return False
        implausible = (abs(sample.accel_mm_s2) > fw.accel_limit_mm_s2
                       or abs(sample.yaw_raw) > fw.yaw_rate_limit_raw
                       or (s.inertial_seen
                           and abs(sample.accel_mm_s2 - s.accel_mm_s2) > fw.accel_step_max_mm_s2))
        if implausible:
            self._bad(self.inertial, FaultCode4W.INERTIAL_IMPLAUSIBLE)
            return False
        s.accel_mm_s2 = sample.accel_mm_s2
        s.yaw_raw = sample.yaw_raw
        s.inertial_seen = True
        s.ticks_since_inertial = 0
        s.inertial_timed_out = False
        if lost:
            self.inertial.state.started = True
        else:
            self.inertial.good()
        return True

    # -- pedal -----------------------------------------------------------------------------

    def pedal_sample(self, sample: AxlePedalSample) -> bool:
        """Check one DriverBrakeDemand4W frame; returns whether its values were accepted."""
        s = self.state
        if sample.rx is not RxCode.OK:
            self._bad(self.pedal, _PEDAL_RX[sample.rx], frame=True)
            return False
        lost = self.pedal.counter(sample.counter, FaultCode4W.PEDAL_COUNTER)
        if lost is None or lost:
            # The quarter car's rule: the pedal's counter must advance by exactly 1.
            if lost is None:
                self._count(FaultCode4W.PEDAL_COUNTER)
                self.state.good_ticks = 0
            else:
                self._bad(self.pedal, FaultCode4W.PEDAL_COUNTER)
            return False
        limit = self.calibration.pedal_implausible_dnm
        demand = max(sample.front_dnm, sample.rear_dnm)
        if (sample.applied == 0 and demand > limit) or (sample.applied == 1 and demand == 0):
            self._bad(self.pedal, FaultCode4W.PEDAL_IMPLAUSIBLE)
            return False
        s.pedal_applied = sample.applied
        s.front_dnm = sample.front_dnm
        s.rear_dnm = sample.rear_dnm
        s.ticks_since_pedal = 0
        s.pedal_timed_out = False
        self.pedal.good()
        return True

    # -- per control tick ------------------------------------------------------------------

    def tick(self, wheels_accepted: bool) -> None:
        """Book-keeping of one control tick: the two timeouts and the valid-input streak."""
        s = self.state
        timed_out = False
        if s.ticks_since_pedal < _U16_MAX:
            s.ticks_since_pedal += 1
        if s.ticks_since_pedal > self.pedal_timeout_ticks:
            timed_out = True
            if not s.pedal_timed_out:
                s.pedal_timed_out = True
                self._count(FaultCode4W.PEDAL_TIMEOUT)
        if s.ticks_since_inertial < _U16_MAX:
            s.ticks_since_inertial += 1
        if s.ticks_since_inertial > self.inertial_timeout_ticks:
            timed_out = True
            if not s.inertial_timed_out:
                s.inertial_timed_out = True
                self._count(FaultCode4W.INERTIAL_TIMEOUT)
        if timed_out or not wheels_accepted:
            s.good_ticks = 0
        elif (self.pedal.state.debounce == 0 and self.inertial.state.debounce == 0
              and s.good_ticks < _U16_MAX):
            s.good_ticks += 1
