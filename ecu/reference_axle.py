"""The reference axle: the rear axle under-braked now and then, to re-measure the car's speed.

While the ABS holds all four wheels at a slip, no wheel rolls at the car's speed, and the
reference speed (:mod:`abs_ecu.reference_speed`) is the accelerometer's integral alone: an
offset it has not learned — braking before the observer could learn it, a grade, drift — makes
the estimate drift by offset × time. A high estimate is the dangerous one: the ECU reads
phantom slip and releases the brakes (issue 21: +0.05 m/s², the gravity of a 0.5 % grade, and
the car on snow does not stop in 24 s). Nothing in the wheels pulls a high estimate down.

So, as production ABS does when every wheel may slip (all wheels braked, or all driven), the
ECU under-brakes wheels on purpose now and then to measure the vehicle speed with them: here
the rear axle is released briefly, and the speed its wheels spin up to is read:

* **when**: once the drift the estimate may have gathered since it was last measured could
  matter. The ECU holds the wheels at its slip target λ_d, so a drift of
  ``ref_probe_slip_share`` × λ_d × v̂ is what it tolerates (a quarter of the slip it holds);
  the drift rate it must assume before the first measurement of a stop is
  ``ref_probe_drift_floor_mm_s2`` if the wheels rolled freely for ``ref_probe_learned_ms``
  before the brake (the observer has learned the offset), else ``ref_bias_max_mm_s2`` (an
  offset nothing has measured may be as large as the bias estimate may become); after each
  measurement it is the part of the rate that measurement found and the bias estimate did not
  take, at least the floor; and to it the drift adds ``ref_probe_drift_growth_mm_s3`` × t²/2
  over the time t since the measurement, since an offset that drifts is a ramp which no rate
  found at one measurement foresees (an estimate left to drift on it reads ever more phantom
  slip, and the ECU releases all four wheels). So a probe comes early where the slip
  margin is small (snow, low speed, a large offset) and seldom where it is large (dry asphalt
  at speed), and never more often than every ``ref_probe_interval_ms``: each costs the rear
  axle's braking, and on a grippy road the fronts' too (their load falls with the
  deceleration);
* **why the rear axle, both wheels**: under braking the rear carries the least load (the load
  moves forward), so releasing it costs the least braking force; releasing both at once makes
  no yaw moment (one rear wheel alone does: on snow its periodic release excites the car's
  lateral oscillation with the lane-keeping driver until it spins), and a released rear axle
  gains lateral grip, which stabilises; the mean of the two speeds is the speed of the axle's
  centre, so the yaw rate drops out of it;
* **release**: both rear commands are 0 and the rear channels are held (their controllers and
  phases are not stepped, and for a re-entry hold after it they take no decision): a
  controller must not wind up on a slip that the release makes, nor leave control for a
  "grippier road";
* **measured**: a released wheel accelerates until its tyre no longer transmits force, i.e.
  until it rolls at the car's speed, then follows the car's deceleration. So the axle speed's
  peak is the car's speed at that time — on a tyre whose force lags its slip (a relaxation
  length) the wheel overshoots it first, so the peak reads high: once it has set no new peak
  for ``ref_probe_settle_ms``, and the peak came at least ``ref_probe_rise_ms`` after the
  release (the hydraulics' dead time and lag have let the torque fall: an earlier peak is the
  braked wheels' own speed, before the release acted), the axle's speed at that tick is the
  measurement (the peak moved on to now with the estimate's own deceleration when that tick's
  frame was lost)
  (:meth:`~abs_ecu.reference_speed.ReferenceSpeedEstimator.remeasure`). A peak from before
  the rise is the speed the released wheels must *gain on*, moved on with the estimate's own
  acceleration: a wheel the release frees gains on the car, a wheel the brake still holds
  follows it down at its slip. An axle that barely slipped when released never spins up
  above its speed at the release while the car decelerates: on a μ-split the select-low
  rear's high-μ wheel rolls almost free. Against the peak itself no later speed would count,
  and every such probe would end unmeasured (issue 21: split-50 from 3.68 s, the estimate
  ending 0.8 m/s high: the released wheels, free above the car's speed, pulled it up);
* **bounded**: no probe below ``ref_probe_min_speed_mm_s`` (there a released wheel's tyre,
  whose force lags its slip by the relaxation length over the speed, lets the wheel overshoot
  the car's speed, and the stop is nearly over), none while a rear channel is not yet under
  slip control (the first cycle), and one that finds no peak within ``ref_probe_max_ms`` ends
  without a measurement; the next may follow only an interval later.

Sources: US 5,185,702 (Akebono: the estimated vehicle speed corrected when the four wheel
speeds fall together, the case where no wheel measures it); EP 0 392 686 (a released wheel
re-accelerates toward the vehicle speed, which is what an ABS cycle's release phase shows);
EP 0 348 072 (the reference as a slew-limited filter of a selected wheel speed); US 5,644,490
(Kelsey-Hayes: the reference limited to the acceleration the vehicle can have).

Units: wheel speeds in the DBC's 1/64 rad/s, turned into mm/s as the estimator does
(:func:`~abs_ecu.reference_speed.wheel_speed_mm_s`).
"""

from __future__ import annotations

from dataclasses import dataclass

from abs_ecu.codes import RefSpeedState
from abs_ecu.four_wheel_calibration import FourWheelCalibration
from abs_ecu.q15 import Q15_FRAC_BITS, rshift_round, sat_range
from abs_ecu.reference_speed import ELAPSED_TICKS_MAX, ReferenceSpeedEstimator, wheel_speed_mm_s

#: The rear wheels' indices (FL, FR, RL, RR).
RL, RR = 2, 3
#: Phases.
IDLE = 0
RELEASE = 1
_U16_MAX = 0xFFFF


@dataclass(slots=True)
class ReferenceAxleState:
    """The probe's state, as the MCU holds it.

    Attributes
    ----------
    peak_mm_s : int32 [mm/s]
        The released axle's highest speed so far.
    elapsed_ticks : uint16
        Ticks since the release (saturating).
    since_peak_ticks : uint16
        Ticks since the peak (saturating).
    idle_ticks : uint16
        Ticks since the last probe ended (saturating).
    drift_mm_s2 : uint16 [mm/s²]
        The drift rate the estimate must be assumed to have (module docstring).
    count : uint16
        Probes that measured (saturating).
    phase : uint8
        IDLE or RELEASE.
    """

    peak_mm_s: int = 0
    elapsed_ticks: int = 0
    since_peak_ticks: int = 0
    idle_ticks: int = 0
    drift_mm_s2: int = 0
    count: int = 0
    phase: int = IDLE

    C_SIZE_BYTES = 4 + 2 + 2 + 2 + 2 + 2 + 1


class ReferenceAxle:
    """Under-brakes the rear axle now and then and re-measures the reference speed with it.

    Parameters
    ----------
    calibration : FourWheelCalibration
    tick_us : int > 0 [µs]
    """

    def __init__(self, calibration: FourWheelCalibration, tick_us: int) -> None:
        cal = calibration
        self.calibration = cal
        self.tick_us = tick_us
        self.interval_ticks = cal.ticks(cal.ref_probe_interval_ms * 1000, tick_us)
        self.settle_ticks = cal.ticks(cal.ref_probe_settle_ms * 1000, tick_us)
        self.rise_ticks = cal.ticks(cal.ref_probe_rise_ms * 1000, tick_us)
        self.max_ticks = cal.ticks(cal.ref_probe_max_ms * 1000, tick_us)
        self.learned_ticks = cal.ticks(cal.ref_probe_learned_ms * 1000, tick_us)
        self.state = ReferenceAxleState(
            drift_mm_s2=min(_U16_MAX, cal.ref_bias_max_mm_s2))

    @property
    def released(self) -> bool:
        """The ECU releases the rear axle this tick."""
        return self.state.phase == RELEASE

    def due(self, reference: ReferenceSpeedEstimator, slip_target_q15: int) -> bool:
        """The drift the estimate may have gathered is as large as the ECU tolerates.

        Notes
        -----
        Scaling and overflow: tolerated = v̂ (< 2¹⁸) × λ_d (Q15) × share (Q15), rounded right
        by 30, in int64 [mm/s]; the drift rate (< 2¹⁶) × the time since the last measurement
        t = fix_ticks (< 2¹⁶) × tick_us (< 2¹⁴) < 2⁴⁶, plus the growth (≤ 2¹⁰) × t / 1000
        (< 2²⁴) × t / 2000 (< 2⁴³; both divisions truncating, on non-negative values), against
        tolerated × 10⁶ < 2³⁸, all int64.
        """
        cal = self.calibration
        tolerated = rshift_round(reference.v_mm_s * slip_target_q15
                                 * cal.ref_probe_slip_share_q15, 2 * Q15_FRAC_BITS)
        since_us = reference.state.fix_ticks * self.tick_us
        growing = cal.ref_probe_drift_growth_mm_s3 * since_us // 1000 * since_us // 2000
        return self.state.drift_mm_s2 * since_us + growing >= tolerated * 1_000_000

    def step(self, reference: ReferenceSpeedEstimator,
             wheels_raw: tuple[int, int, int, int] | None, active: bool,
             rear_controlled: bool, slip_target_q15: int, elapsed_ticks: int = 1) -> int:
        """One control tick, after the estimator's; returns the estimate [mm/s].

        Parameters
        ----------
        reference : ReferenceSpeedEstimator
            Its estimate is re-measured when a probe ends with a measurement.
        wheels_raw : 4 int within [0, 8191] [1/64 rad/s], or None
            This tick's accepted wheel speeds, None when the frame was rejected.
        active : bool
            The ABS is active and the driver brakes (otherwise no probe runs).
        rear_controlled : bool
            Every rear channel is under slip control (past its first cycle).
        slip_target_q15 : int within [0, 32767], Q15
            The rear axle's slip target (λ_d of :meth:`due`).
        elapsed_ticks : int within [1, ELAPSED_TICKS_MAX]
            Control ticks since the last step (the estimator's): the tick counters advance
            by them.

        Notes
        -----
        Scaling and overflow: the axle's speed (r·ω_RL + r·ω_RR)/2 as the estimator's wheel
        speeds (each < 2¹⁹, the sum int32), truncated by 1; the peak moved on to now (to gain
        on, or when the frame was lost), accel_eff·since_peak·dt_q24 (|a| ≤ 13000 < 2¹⁴,
        × 2¹⁶ ticks × dt_q24 < 2¹⁸ for a tick ≤ 10 ms: < 2⁴⁸) in int64, rounded right by 24
        into mm/s; tick counters advance by the elapsed ticks (≤ 2⁴) and saturate at 65535;
        the drift rate saturates at 65535 mm/s².
        """
        cal = self.calibration
        s = self.state
        n = sat_range(elapsed_ticks, 1, ELAPSED_TICKS_MAX)
        if not active:
            s.phase = IDLE
            if reference.state.state == RefSpeedState.WHEELS:
                # A stop to come starts from the offset the free-rolling observer has learned,
                # or, if it has not rolled long enough to, from one nothing has measured.
                s.drift_mm_s2 = (cal.ref_probe_drift_floor_mm_s2
                                 if reference.state.free_ticks >= self.learned_ticks
                                 else min(_U16_MAX, cal.ref_bias_max_mm_s2))
            s.idle_ticks = min(_U16_MAX, s.idle_ticks + n)
            return reference.v_mm_s
        if s.phase == IDLE:
            s.idle_ticks = min(_U16_MAX, s.idle_ticks + n)
            if (rear_controlled and s.idle_ticks >= self.interval_ticks
                    and reference.v_mm_s >= cal.ref_probe_min_speed_mm_s
                    and self.due(reference, slip_target_q15)):
                s.phase = RELEASE
                s.elapsed_ticks = 0
                s.since_peak_ticks = 0
                s.peak_mm_s = 0
            return reference.v_mm_s
        s.elapsed_ticks = min(_U16_MAX, s.elapsed_ticks + n)
        speed = -1
        if wheels_raw is not None:
            speed = (wheel_speed_mm_s(wheels_raw[RL], cal.wheel_radius_mm)
                     + wheel_speed_mm_s(wheels_raw[RR], cal.wheel_radius_mm)) >> 1
            since = min(_U16_MAX, s.since_peak_ticks + n)
            gain_on = s.peak_mm_s
            if s.elapsed_ticks - since < self.rise_ticks:
                # A peak from before the release acted: the speed to gain on, moved on with
                # the car (module docstring, "measured").
                gain_on += rshift_round(reference.state.accel_eff_mm_s2 * since
                                        * reference.dt_q24, 24)
            if speed > gain_on:
                s.peak_mm_s = speed
                s.since_peak_ticks = 0
            else:
                s.since_peak_ticks = since
        else:
            s.since_peak_ticks = min(_U16_MAX, s.since_peak_ticks + n)
        risen = s.elapsed_ticks - s.since_peak_ticks >= self.rise_ticks
        if risen and s.since_peak_ticks >= self.settle_ticks:
            moved = rshift_round(reference.state.accel_eff_mm_s2 * s.since_peak_ticks
                                 * reference.dt_q24, 24)
            # The axle's speed now, once it has settled: a relaxing tyre's force lags its slip,
            # so a released wheel overshoots the car's speed before it follows it, and the
            # peak itself would read high. Without this tick's speeds, the peak moved on.
            measured = speed if speed >= 0 else s.peak_mm_s + moved
            residual = reference.remeasure(max(0, measured))
            s.drift_mm_s2 = min(_U16_MAX, max(cal.ref_probe_drift_floor_mm_s2, abs(residual)))
            s.phase = IDLE
            s.idle_ticks = 0
            s.count = min(_U16_MAX, s.count + 1)
            return reference.v_mm_s
        if s.elapsed_ticks >= self.max_ticks:
            s.phase = IDLE
            s.idle_ticks = 0
        return reference.v_mm_s


__all__ = ["ReferenceAxle", "ReferenceAxleState"]
