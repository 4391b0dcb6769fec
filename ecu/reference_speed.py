"""The vehicle's reference speed from four wheel speeds and the accelerometer, on integers.

No production ABS sees the vehicle speed; it estimates it while it is deliberately making the
wheels slip. This estimator is a complementary filter with two modes:

* **wheels free** (no brake for ``ref_free_delay_ms``): the wheels roll at the car's speed, so
  they are the measurement. A second-order observer integrates the accelerometer and corrects
  toward the wheels, learning the accelerometer's bias on the way::

      v̂ ← v̂ + (a − b̂)·dt + K₁·dt·(v_w − v̂),      b̂ ← b̂ − K₂·dt·(v_w − v̂)

  with v_w the mean of the two middle wheel speeds (one odd wheel cannot pull it), K₁ = 2ζω,
  K₂ = ω² (ω = 5 rad/s, ζ = 0.7).
* **braking**: every braked wheel is slower than the car and the controllers hold all four at a
  slip on purpose, so no wheel measures the speed. The estimate then follows the accelerometer
  alone, with its learned bias removed and the deceleration **limited** to what a car can do
  (``ref_decel_max_mm_s2``) — deceleration-limited extrapolation with accelerometer fusion —
  and it is bounded from below by the fastest wheel: a wheel faster than the estimate proves it
  too low, and pulls it up (2^−shift of the gap per tick, at most ``ref_pullup_max_mm_s2``:
  a wheel spinning back up after a dump overshoots the car while its tyre's force lags, and
  an estimate that followed it would read phantom slip). A wheel within ``ref_confirm_mm_s``
  of the estimate confirms it; the time since the last confirmation is the estimate's age.

A wheel whose sensor the supervision has degraded (:mod:`abs_ecu.wheel_channels`) is left out
of all of this: the estimate is then the middle one of three (one odd wheel still cannot pull
it), and the fastest of three bounds it.

Each wheel's speed is first moved to the centre of gravity with the yaw rate (a left wheel runs
ψ̇·t/2 slower than the car's centre, a right one faster), so a yawing car does not read as
slipping. What is published with the speed is its plausibility (:class:`RefSpeedState`):
INVALID before the first wheel speeds, WHEELS while free, FUSED while braking and confirmed
within ``ref_age_max_ms``, EXTRAPOLATED beyond that.

**Re-measured while braking.** While all four wheels slip nothing above pulls a *high* estimate
down, and an accelerometer offset the free-rolling observer never saw (braking from the start,
a grade, drift) makes it drift by the offset times the time: the ECU then sees phantom slip and
releases the brakes. So the ECU under-brakes the rear axle now and then
(:mod:`abs_ecu.reference_axle`) and hands the speed it spins up to to :meth:`remeasure`: the
estimate takes it, and the drift since the last measurement (the wheels' own, or the last
re-measurement), less what the fastest wheel pulled up in between, over that time, is the
part of the accelerometer's offset not yet removed; ``ref_remeasure_bias_share`` of it goes
into the bias estimate, so that the next stretch drifts less.

Units: wheel speeds arrive in the DBC's 1/64 rad/s, the accelerometer in mm/s², the yaw rate in
0.0001 rad/s; the estimate is kept in mm/s with 8 fraction bits (Q8), the bias in mm/s² Q8.
"""

from __future__ import annotations

from dataclasses import dataclass

from abs_ecu.codes import RefSpeedState
from abs_ecu.four_wheel_calibration import FourWheelCalibration
from abs_ecu.intmath import div_round
from abs_ecu.q15 import Q15_FRAC_BITS, rshift_round, sat_range

#: Fraction bits of the speed and bias states.
REF_FRAC_BITS = 8
#: Fraction bits of the per-tick gains derived at init.
GAIN_FRAC_BITS = 16
#: Largest speed the estimate holds [mm/s] (the wheel-speed frame's range at r ≤ 2047 mm).
REF_SPEED_MAX_MM_S = 1 << 18
#: The pull-ups since the last measurement are held within ± this [mm/s, Q8] (int32).
PULLUP_MAX_Q8 = (1 << 31) - 1
#: Most control ticks one step advances by: the wheel-speed frame's 4-bit alive counter can
#: count no longer a gap (1 + at most 14 lost frames; held within [1, this]).
ELAPSED_TICKS_MAX = 16
_U16_MAX = 0xFFFF


def wheel_speed_mm_s(raw: int, radius_mm: int) -> int:
    """A wheel's circumferential speed r·ω [mm/s] from the DBC's raw 1/64 rad/s.

    Notes
    -----
    Scaling and overflow: raw ≤ 8191 (13 bits) × r ≤ 2047 < 2²⁴ (int32), rounded right by 6.
    """
    return (raw * radius_mm + 32) >> 6


def yaw_share_mm_s(yaw_raw: int, half_track_mm: int) -> int:
    """ψ̇·t/2 [mm/s] from the yaw rate in 0.0001 rad/s.

    Notes
    -----
    Scaling and overflow: |yaw| ≤ 32768 × t/2 ≤ 2¹⁰·… < 2²⁶ (int32), divided by 10⁴ with
    rounding half away from zero.
    """
    product = yaw_raw * half_track_mm
    if product >= 0:
        return (product + 5000) // 10000
    return -((-product + 5000) // 10000)


@dataclass(slots=True)
class ReferenceSpeedState:
    """The estimator's state, as the MCU holds it.

    Attributes
    ----------
    v_q8 : int32 [mm/s, Q8]
    bias_q8 : int32 [mm/s², Q8]
        The accelerometer's bias estimate.
    accel_eff_mm_s2 : int32 [mm/s²]
        The acceleration the estimate followed last tick (bias removed, limited).
    age_ticks : uint16
        Ticks since a wheel last confirmed the estimate (saturating).
    free_ticks : uint16
        Ticks since the brake was last applied (saturating).
    pullup_q8 : int32 [mm/s, Q8]
        What the fastest wheel has pulled the estimate up by since it was last measured
        (saturating).
    fix_ticks : uint16
        Ticks since the estimate was last measured: by the free wheels, or re-measured
        (saturating).
    state : uint8
        RefSpeedState.
    """

    v_q8: int = 0
    bias_q8: int = 0
    accel_eff_mm_s2: int = 0
    pullup_q8: int = 0
    age_ticks: int = 0
    free_ticks: int = 0
    fix_ticks: int = 0
    state: int = RefSpeedState.INVALID

    C_SIZE_BYTES = 4 + 4 + 4 + 4 + 2 + 2 + 2 + 1


class ReferenceSpeedEstimator:
    """Reference speed from the wheels and the accelerometer (module docstring).

    Parameters
    ----------
    calibration : FourWheelCalibration
    tick_us : int > 0 [µs]
    """

    def __init__(self, calibration: FourWheelCalibration, tick_us: int) -> None:
        cal = calibration
        self.calibration = cal
        self.tick_us = tick_us
        # Per-tick constants, derived once (arm_pid_init style): gains × dt in Q16, the
        # acceleration's per-tick speed step factor dt·2⁸ in Q16, tick counts.
        self.wheel_gain_q16 = (cal.ref_wheel_gain_1_s * tick_us << GAIN_FRAC_BITS) // 1_000_000
        self.bias_gain_q16 = (cal.ref_bias_gain_1_s2 * tick_us << GAIN_FRAC_BITS) // 1_000_000
        self.dt_q24 = (tick_us << 24) // 1_000_000
        self.pullup_cap_q8 = max(1, rshift_round(cal.ref_pullup_max_mm_s2 * self.dt_q24,
                                                 24 - REF_FRAC_BITS))
        self.age_max_ticks = cal.ticks(cal.ref_age_max_ms * 1000, tick_us)
        self.free_delay_ticks = cal.ticks(cal.ref_free_delay_ms * 1000, tick_us)
        self.state = ReferenceSpeedState()

    # -- results ---------------------------------------------------------------------------

    @property
    def v_mm_s(self) -> int:
        """The estimate [mm/s], rounded."""
        return rshift_round(self.state.v_q8, REF_FRAC_BITS)

    @property
    def decel_mm_s2(self) -> int:
        """The deceleration the estimate follows [mm/s², ≥ 0]."""
        return max(0, -self.state.accel_eff_mm_s2)

    @property
    def ref_state(self) -> RefSpeedState:
        return RefSpeedState(self.state.state)

    # -- the tick --------------------------------------------------------------------------

    def step(self, wheels_raw: tuple[int, int, int, int] | None, accel_mm_s2: int,
             yaw_raw: int, braking: bool, elapsed_ticks: int = 1, ignored: int = 0) -> int:
        """One control tick; returns the estimate [mm/s].

        The control task runs on each wheel-speed frame received, so when frames were lost
        more time has passed than one tick: the estimate extrapolates the acceleration over
        the ticks that elapsed, and its tick counters advance by them (the corrections toward
        the wheels are one per measurement, as each is one measurement).

        Parameters
        ----------
        wheels_raw : 4 int within [0, 8191] [1/64 rad/s], or None
            This tick's accepted wheel speeds (FL, FR, RL, RR); None when the frame was
            rejected (the estimate then only extrapolates).
        accel_mm_s2 : int [mm/s²]
            The latest accepted longitudinal acceleration (0 before any).
        yaw_raw : int [0.0001 rad/s]
            The latest accepted yaw rate.
        braking : bool
            The pedal is applied (the wheels do not measure the speed).
        elapsed_ticks : int within [1, ELAPSED_TICKS_MAX]
            Control ticks since the last step: 1 + the frames the supervision counted as lost
            before this one (held within the range).
        ignored : int
            Bit i: wheel i's sensor is degraded; its speed is left out.

        Notes
        -----
        Scaling and overflow: v_q8 ≤ 2¹⁸·2⁸ = 2²⁶ (int32). The acceleration step a·dt_q24·n
        (|a| ≤ 2¹⁵ × dt_q24 < 2¹⁸ for a tick ≤ 10 ms × n ≤ 2⁴ elapsed ticks < 2³⁷) needs int64,
        rounded right by 16 into mm/s Q8; the tick counters advance by n and saturate at
        65535. The corrections e·gain_q16 (|e| < 2²⁶ × gain < 2¹⁶) are int64, rounded
        right by 16. The bias is held within ±ref_bias_max·2⁸ (< 2²⁸).
        """
        cal = self.calibration
        s = self.state
        n = sat_range(elapsed_ticks, 1, ELAPSED_TICKS_MAX)
        s.free_ticks = 0 if braking else min(_U16_MAX, s.free_ticks + n)
        speeds: list[int] = []
        if wheels_raw is not None:
            share = yaw_share_mm_s(yaw_raw, cal.half_track_mm)
            for i, raw in enumerate(wheels_raw):
                if ignored >> i & 1:
                    continue
                # Left wheels (FL, RL) run ψ̇·t/2 slower than the centre, right ones faster.
                centre = wheel_speed_mm_s(raw, cal.wheel_radius_mm) + (
                    share if i % 2 == 0 else -share)
                speeds.append(max(0, centre))
        if s.state == RefSpeedState.INVALID:
            if not speeds:
                return 0
            s.v_q8 = _middle_mean(speeds) << REF_FRAC_BITS
            s.bias_q8 = 0
            s.age_ticks = 0
            s.fix_ticks = 0
            s.pullup_q8 = 0
            s.state = RefSpeedState.WHEELS
            return self.v_mm_s
        accel = accel_mm_s2 - rshift_round(s.bias_q8, REF_FRAC_BITS)
        accel = sat_range(accel, -cal.ref_decel_max_mm_s2, cal.ref_accel_max_mm_s2)
        s.accel_eff_mm_s2 = accel
        predicted = s.v_q8 + rshift_round(accel * self.dt_q24 * n, 24 - REF_FRAC_BITS)
        free = s.free_ticks >= self.free_delay_ticks
        if free and speeds:
            error = (_middle_mean(speeds) << REF_FRAC_BITS) - predicted
            predicted += rshift_round(error * self.wheel_gain_q16, GAIN_FRAC_BITS)
            bias_max = cal.ref_bias_max_mm_s2 << REF_FRAC_BITS
            s.bias_q8 = sat_range(
                s.bias_q8 - rshift_round(error * self.bias_gain_q16, GAIN_FRAC_BITS),
                -bias_max, bias_max)
            s.age_ticks = 0
            s.fix_ticks = 0
            s.pullup_q8 = 0
            s.state = RefSpeedState.WHEELS
        else:
            s.fix_ticks = min(_U16_MAX, s.fix_ticks + n)
            if speeds:
                fastest = max(speeds) << REF_FRAC_BITS
                if fastest > predicted:
                    pullup = min(rshift_round(fastest - predicted, cal.ref_pullup_shift),
                                 self.pullup_cap_q8 * n)
                    predicted += pullup
                    s.pullup_q8 = min(PULLUP_MAX_Q8, s.pullup_q8 + pullup)
                if fastest >= predicted - (cal.ref_confirm_mm_s << REF_FRAC_BITS):
                    s.age_ticks = 0
                else:
                    s.age_ticks = min(_U16_MAX, s.age_ticks + n)
            else:
                s.age_ticks = min(_U16_MAX, s.age_ticks + n)
            s.state = (RefSpeedState.FUSED if s.age_ticks < self.age_max_ticks
                       else RefSpeedState.EXTRAPOLATED)
        s.v_q8 = sat_range(predicted, 0, REF_SPEED_MAX_MM_S << REF_FRAC_BITS)
        return self.v_mm_s

    def remeasure(self, speed_mm_s: int) -> int:
        """Wheels the ECU has under-braked measured the car's speed: take it, learn the bias.

        Parameters
        ----------
        speed_mm_s : int within [0, 2¹⁸] [mm/s]
            The under-braked wheels' speed at the centre of gravity, now.

        Returns
        -------
        int
            The drift rate this measurement found that the bias estimate did not take
            [mm/s², signed, rounded]: what the estimate may still drift by per second.

        Notes
        -----
        Scaling and overflow: the error e = speed·2⁸ − v_q8 (|e| ≤ 2²⁶) plus the pull-ups
        since the last measurement (≤ 2³¹ − 1) is the drift d < 2³² [mm/s, Q8]; d·10⁶ < 2⁵²
        (int64) over fix_ticks·tick_us (≥ 1, < 2³⁰) is the bias error in mm/s² Q8, rounded to
        nearest (:func:`~abs_ecu.intmath.div_round`), saturated to ±ref_bias_max·2⁸ (< 2²⁸)
        before the share (× ≤ 2¹⁵ < 2⁴⁴, rounded right by 15); the bias saturates to
        ±ref_bias_max·2⁸, the estimate to [0, 2²⁶].
        """
        cal = self.calibration
        s = self.state
        if s.state == RefSpeedState.INVALID:
            return 0
        measured_q8 = sat_range(speed_mm_s, 0, REF_SPEED_MAX_MM_S) << REF_FRAC_BITS
        drift_q8 = measured_q8 - s.v_q8 + s.pullup_q8
        bias_max = cal.ref_bias_max_mm_s2 << REF_FRAC_BITS
        error_q8 = sat_range(div_round(drift_q8 * 1_000_000, max(1, s.fix_ticks) * self.tick_us),
                             -bias_max, bias_max)
        step_q8 = rshift_round(error_q8 * cal.ref_remeasure_bias_share_q15, Q15_FRAC_BITS)
        s.bias_q8 = sat_range(s.bias_q8 - step_q8, -bias_max, bias_max)
        s.v_q8 = measured_q8
        s.pullup_q8 = 0
        s.fix_ticks = 0
        s.age_ticks = 0
        return rshift_round(error_q8 - step_q8, REF_FRAC_BITS)


def _middle_mean(speeds: list[int]) -> int:
    """The mean of the two middle values of four; of fewer, the middle one (the upper middle
    of two).

    Notes
    -----
    Scaling and overflow: sums of two speeds < 2¹⁹ (int32); truncating division by 2.
    """
    ordered = sorted(speeds)
    if len(ordered) == 4:
        return (ordered[1] + ordered[2]) >> 1
    return ordered[len(ordered) >> 1]
