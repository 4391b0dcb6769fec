"""The four-wheel firmware's calibration: its car, its estimators and its slip targets, integers.

As :class:`abs_ecu.calibration.Calibration` is for the quarter car: one frozen block of integers
the firmware reads and never writes. Hand-set engineering constants have their defaults here,
each with its unit and why; the **generated** part comes from the versioned data file
``four_wheel_calibration.json`` beside this module, written by ``abs-bench calibrate-4w``
(:mod:`abs_bench.generators.four_wheel_calibration`) from the car's parameters and Table I, with
its provenance and a hash that the loader checks:

* the car as the ECU knows it: wheel radius, half track, wheel inertia, static wheel loads, the
  load transfer per m/s² and the drag (a production ECU is calibrated for its vehicle);
* the surface classes: each class's μ(λ) curve as Q14 breakpoints over λ, and its slip target
  (:mod:`abs_ecu.slip_target`), which the quarter car's ``--slip-target adaptive`` borrows too.

The per-wheel controllers and the vehicle friction estimate run on a quarter-car
:class:`~abs_ecu.calibration.Calibration` derived from the packaged one with this car's wheel
radius and drag (:meth:`FourWheelCalibration.wheel_calibration`), so the project's controllers
run unchanged, one per wheel.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

from abs_ecu.calibration import Calibration, CalibrationError, default_calibration
from abs_ecu.datafile import read_data_file
from abs_ecu.slip_target import SurfaceCurve

FOUR_WHEEL_CALIBRATION_FILENAME = "four_wheel_calibration.json"
FOUR_WHEEL_CALIBRATION_FORMAT_VERSION = 1
#: Keys of the file's "values" object, all generated.
GENERATED_KEYS_4W = ("wheel_radius_mm", "half_track_mm", "wheel_inertia_g_m2",
                     "front_wheel_load_n", "rear_wheel_load_n", "load_transfer_kg", "drag_q32",
                     "surface_curves", "surface_targets_q15")


@dataclass(frozen=True, slots=True)
class FourWheelCalibration:
    """All constants of the four-wheel firmware (integers; units and formats in the names).

    The car (generated)
    -------------------
    wheel_radius_mm, half_track_mm : int > 0 [mm]
    wheel_inertia_g_m2 : int > 0 [g·m²]
        J of (8), for the torque balance of the per-wheel friction estimate.
    front_wheel_load_n, rear_wheel_load_n : int > 0 [N]
        Static normal load per wheel.
    load_transfer_kg : int >= 0 [kg]
        m·h/(2L): normal load moved to each front wheel (from each rear) per m/s² of
        deceleration.
    drag_q32 : int >= 0
        ½ρAC_d/m in mm/s² per (mm/s)², Q32 (the vehicle friction estimate removes it).
    surface_curves : tuple of 4 tuples of (slip_q15, mu_q14)
        Each class's μ(λ) (DRY_ASPHALT, WET_ASPHALT, COBBLESTONE, SNOW).
    surface_targets_q15 : tuple of 4 int, Q15
        Each class's slip target, just below its peak.

    Reference speed (:mod:`abs_ecu.reference_speed`)
    -------------------------------------------------
    ref_decel_max_mm_s2 : int > 0 [mm/s²]
        No car decelerates faster (13000: 1.33 g, above the best tyre's μ_peak·g + drag): the
        extrapolation's limit.
    ref_accel_max_mm_s2 : int >= 0 [mm/s²]
        Largest acceleration the estimate follows while braking (500: a braked car does not
        speed up; the allowance covers the accelerometer's noise).
    ref_wheel_gain_1_s : int > 0 [1/s]
        While the wheels roll freely: gain of the correction toward them (2ζω with ω = 5 rad/s,
        ζ = 0.7: 7).
    ref_bias_gain_1_s2 : int >= 0 [1/s²]
        While rolling freely: gain of the accelerometer-bias estimate (ω² = 25).
    ref_bias_max_mm_s2 : int > 0 [mm/s²]
        The bias estimate is held within ± this (1000: 0.1 g, an accelerometer's worst zero
        offset with margin).
    ref_pullup_shift : int within [0, 8]
        While braking, an estimate below the fastest wheel is pulled up by 2^−shift of the gap
        per tick (3: 8 ms; a braked wheel is never faster than the car).
    ref_pullup_max_mm_s2 : int within [1, 2^20] [mm/s²]
        … and by no more than this rate (2000). A wheel spinning back up after a dump overshoots
        the car while its tyre's force lags the slip (the relaxation length): on Burckhardt's
        wet asphalt with σ = 0.4 m a front wheel ran at a slip of −0.29, and the unbounded
        pull-up took the estimate 3.5 m/s above the car for the rest of the stop (the phantom
        slip held the brakes off: r13's adhesion test on wet asphalt, z_AL 0.21). An estimate
        truly too low drifts at the accelerometer's residual offset, well below this.
    ref_confirm_mm_s : int >= 0 [mm/s]
        A wheel within this of the estimate confirms it (50).
    ref_age_max_ms : int > 0 [ms]
        Without a confirmation for this long the estimate counts as EXTRAPOLATED (1000).
    ref_free_delay_ms : int > 0 [ms]
        After the pedal is released the wheels count as free only after this (100: the brake
        pressure has gone and the wheels have spun up).
    ref_remeasure_bias_share_q15 : int within [0, 32768], Q15
        Share of the drift a re-measurement finds (over the time since the last) that goes
        into the accelerometer's bias estimate (16384: half, so that one measurement's error
        does not become the bias).

    Reference axle (:mod:`abs_ecu.reference_axle`)
    ----------------------------------------------
    ref_probe_slip_share_q15 : int within [1, 32767], Q15
        The rear axle is released to measure the speed once the drift the estimate may have
        gathered reaches this share of the slip the ABS holds, λ_d·v̂ (8192: a quarter) …
        … at the drift rate ``ref_bias_max_mm_s2`` before the stop's first measurement (an
        offset nothing has measured may be as large as the bias estimate may become) unless
        the wheels rolled freely for ``ref_probe_learned_ms`` before it …
    ref_probe_learned_ms : int > 0 [ms]
        … (800: the free-rolling observer's bias estimate has settled, ω = 5 rad/s and ζ = 0.7
        give a time constant of 0.29 s) …
    ref_probe_drift_floor_mm_s2 : int within [0, 65535] [mm/s²]
        … and after one, at what it found and the bias estimate did not take, but at least this
        (25: what one measurement resolves over a second, and bias drift) …
    ref_probe_drift_growth_mm_s3 : int within [0, 1024] [mm/s³]
        … and growing by this each second since the last measurement (30: the largest bias
        drift the robustness campaign brakes with): a drifting offset is a ramp, which one
        measurement's rate cannot foresee, so the drift assumed since then is
        rate·t + growth·t²/2 (:meth:`abs_ecu.reference_axle.ReferenceAxle.due`) …
    ref_probe_interval_ms : int > 0 [ms]
        … but never sooner than this after the last probe (300).
    ref_probe_settle_ms : int > 0 [ms]
        The released axle has reached the car's speed once it has set no new peak for this
        long (10: the car's deceleration then outweighs the sensor noise).
    ref_probe_rise_ms : int > 0 [ms]
        A peak counts only this long after the release (20: the hydraulics' dead time and
        some of their lag; an earlier peak is the braked wheels' speed, not the car's).
    ref_probe_max_ms : int > 0 [ms]
        A probe without a measurement ends after this (300).
    ref_probe_min_speed_mm_s : int >= 0 [mm/s]
        No probe below this speed (5000: below it the released wheel's tyre relaxation lets the
        wheel overshoot the car's speed, and the stop is nearly over).

    Per-wheel friction estimate (:mod:`abs_ecu.wheel_friction`)
    ------------------------------------------------------------
    hydraulic_dead_time_us, hydraulic_lag_us : int >= 0 [µs]
        The ECU's model of each channel (the paper's 14.3 ms and 14.3 ms): the applied torque
        is its own command, delayed and lagged.
    wheel_friction_window_ms : int > 0 [ms]
        Window of the torque balance (10).
    wheel_friction_lpf_shift : int within [0, 8]
        First-order low-pass over windows (2).
    wheel_friction_prime_windows : int >= 1
        Windows before a wheel's estimate counts (3).
    wheel_friction_band_q15 : int > 0, Q15
        A window counts only with the wheel within ± this of its slip target at its end (0.03:
        the tyre at its working point, not in a transient).

    Slip target (:mod:`abs_ecu.slip_target`)
    -----------------------------------------
    slip_target_rate_q15_per_ms : int >= 1, Q15
        λ_d moves at most this per ms (33: 0.001/ms, from 0.1 to 0.3 in 0.2 s).
    slip_target_votes : int >= 1
        Windows in a row a new class must win (2).
    slip_guard_trial_windows : int within [1, 255]
        Counted friction windows after a class change's ramp before the change is judged by
        the friction it bought (4: 40 ms, the low-pass's time constant of 4 windows;
        :class:`abs_ecu.slip_target.PeakGuard`).
    slip_guard_margin_q14 : int >= 0, Q14
        A class change that loses more friction than this is reverted (164: 0.01).
    slip_guard_lift_q14 : int >= 0, Q14
        A wheel's friction this far above the one its ceiling was learned at lifts the ceiling
        (1638: 0.1, more than the speed term moves μ over a stop).
    slip_guard_floor_q15 : int within [1, 32767], Q15
        The lowest slip ceiling a dump can set (983: 0.03).
    slip_guard_road_change_q14 : int >= 0, Q14
        A class change that loses more friction than this is a μ-jump to a slipperier road and
        stands (4915: 0.3; dry to wet asphalt loses about 0.35, a wrong guess between wet and
        cobblestone on Burckhardt's tyre about 0.15).
    slip_guard_rise_q14 : int >= 0, Q14
        A wheel's friction window whose μ̂ rose by more than this since the last one, and lies
        below the curve of the class in force, votes nothing (819: 0.05): after a jump to a
        grippier road the filtered estimate climbs through the curves of the classes between.

    First cycle and the axles
    -------------------------
    entry_slip_share_q15 : int within [1, 32767], Q15
        A wheel leaves the driver's pass-through for slip control once its slip reaches this
        share of its slip target (0.5).
    pass_build_dnm_per_ms : int >= 0 [0.1 N·m per ms]
        In the pass-through, a front channel's command may rise at most this fast from the
        start of ACTIVE (0: the driver's demand at once), a rear one at ``rear_gain_share`` of
        it. With the actuator's 14.3 ms dead time a step
        of the full demand loads far more torque into the pipeline than a snowy road holds
        before any wheel can show it.
    entry_torque_share_q15 : int within [1, 32767], Q15
        Its controller starts from this share of the modelled applied torque (0.75: the
        actuator's dead time keeps the torque rising after the decision).
    reentry_share_q15 : int within [1, 32767], Q15
        A wheel under control whose slip exceeds its target by this share of the target
        (32767: about 1, i.e. twice the target) has met a slipperier road than its controller
        holds (a μ-jump, a patch of ice): it starts over at once, from the bottom
        (:meth:`abs_ecu.pass_through.PassThroughEntry._dump`).
    reentry_hold_ms : int > 0 [ms]
        After a start, no new start for this long (80: the dead time and lag have passed and
        the first cycle's overshoot, which the pipeline of commands sent before the decision
        makes, has died away).
    exit_slip_share_q15 : int within [0, 32767], Q15
        A wheel under control whose slip stays below this share of its target (0.25) …
    exit_grip_slip_share_q15 : int within [0, 32767], Q15
        … or whose slip stays below this share (0.5) while every wheel's torque balance shows
        more friction than its class's curve reaches anywhere, by more than
        ``exit_grip_margin_q14`` (819: 0.05;
        :meth:`abs_ecu.pass_through.PassThroughEntry._grippier`) …
    exit_ms : int > 0 [ms]
        … for this long (30) has met a grippier road: it goes back to the pass-through ramp,
        from its present command and with its slip target back at the default, so that its
        next entry classifies the road again (the controllers' integrators build too slowly for
        a μ-jump from snow to asphalt).
    exit_jump_margin_q14 : int within [0, 16384], Q14
        A channel that has not dumped, whose slip stays below ``exit_slip_share`` of its target
        while every wheel's torque balance shows more friction than its class's curve gives at
        the wheel's slip by more than this (1638: 0.10) …
    exit_jump_ms : int within [1, 255] [ms]
        … for this long (10) has met a grippier road beyond doubt (a μ-jump): it exits then,
        without waiting for ``exit_ms``, and its rebuild climbs at the first cycle's rate up to
        the torque that holds the grippiest class's highest μ
        (:meth:`abs_ecu.pass_through.PassThroughEntry._jump_shown`). The margin is twice the
        grippier exit's: below a slip of 0.03 the classes' curves are straight lines under the
        tyre's stiffer start, and over a slip exit's count a wheel held on its own road read
        up to 0.09 above its class (a snow stop's exits after the first cycle, dumped wheels
        rolling free on dry asphalt); after snow → dry asphalt the front wheels read 0.13–0.17
        above snow's curve, the rear ones 0.11–0.17. A channel that has dumped exits so, also
        without waiting out the dump's hold-off, when the least μ its wheels read past the
        target since the dump lies this margin above the slipperiest class's highest
        (:meth:`abs_ecu.pass_through.PassThroughEntry._dump_outgripped`; the grippier exit's
        margin let a laden car exit its dumps on snow), and its rebuild climbs at the first
        cycle's rate only up to the torque that holds that μ.
    rebuild_share_q15 : int within [1, 32767], Q15
        A channel that goes back to the pass-through after it has been under control ramps at
        this share of the first cycle's rate (0.25): it rebuilds toward a road it has already
        met, where the full rate's overshoot (the dead time's pipeline) would lock the wheel.
        Not after an exit on a μ-jump (``exit_jump_margin_q14``): that road is new.
    exit_min_speed_mm_s : int >= 0 [mm/s]
        Not below this speed (5000): there the slip answers the torque so fast (its gain goes
        with 1/v) that a new first cycle would lock the wheel. Except after a dump: the channel
        then holds the slipperiest class's torque, which the controller's integrator (its gain
        scaled down with the speed) takes back up at a crawl, so on a grippier road only the
        exit's rebuild ramp (``rebuild_share``) brakes the wheel again.
    rear_select_low : int in {0, 1}
        1: one controller for the rear axle on the larger rear slip, both rear wheels get its
        torque (select-low); 0: each rear wheel its own.
    gma_base_dnm : int >= 0 [0.1 N·m]
        Yaw-moment build-up delay: a front wheel's torque may exceed the other front wheel's
        last command by this at first (100 N·m) …
    rear_gain_share_q15 : int within [1, 32768], Q15
        The rear wheels' controllers run with this share of the torque gains (the fuzzy PI's
        K_u and the gain schedule's K_u column): a rear wheel carries a
        quarter to two thirds of a front wheel's load under braking, so the same torque step
        moves its slip further from where the tyre holds it.
    gma_rate_dnm_per_ms : int >= 0 [0.1 N·m per ms]
        … and by this much more each ms since the ABS became active (1 N·m/ms) at and below
        ``gma_rate_knee_mm_s``. 0 disables the growth (the allowance stays at the base).
    gma_rate_knee_mm_s : int >= 0 [mm/s]
        Above this reference speed the growth falls as knee / v̂ (:mod:`abs_ecu.yaw_delay`;
        0: the same growth at every speed; 4000: at 100 km/h a seventh of the low speeds').
    corner_start_share_q15, corner_full_share_q15 : int, 0 <= start < full <= 32767, Q15
        Braking in a turn (:mod:`abs_ecu.cornering`): the rear wheels' lateral utilisation
        (the grip the turn takes at the rear, over μ̂) where their slip target's cap starts
        to fall (0.15: above straight-line braking on snow with a 0.005 rad/s yaw-rate bias at
        120 km/h, 0.10) and where it reaches ``corner_rear_slip_min_q15`` (0.30).
    corner_rear_slip_min_q15 : int within [0, 32767], Q15
        The rear's slip target at full utilisation (0.04: Burckhardt's dry asphalt keeps 60 %
        of its cornering stiffness there, against a third at λ = 0.1).

    Inputs
    ------
    omega_accel_max_rad_s2 : int > 0 [rad/s²]
        Largest plausible |dω/dt| of a wheel (T_max/J = 4000; 5000 leaves a margin).
    omega_noise_raw : int >= 0 [1/64 rad/s]
        Allowance for sensor noise on a wheel-speed step (64: 1 rad/s).
    accel_limit_mm_s2 : int > 0 [mm/s²]
        |a_x| above this is implausible (25000: 2.5 g).
    accel_step_max_mm_s2 : int > 0 [mm/s²]
        Largest plausible change between two inertial frames (24000: the whole car's tyre
        force reversing within a frame, 2 × 1.2 g). Four wheels spinning back up together
        after a dump overshoot the car and drive it for a moment: the body's a_x went from
        −6.1 to +3.1 m/s² in 12 ms on Burckhardt's wet asphalt, which the old 8000 latched
        as an implausible accelerometer, the anti-lock off for the rest of the stop.
    yaw_rate_limit_raw : int > 0 [0.0001 rad/s]
        |yaw rate| above this is implausible (25000: 2.5 rad/s).
    inertial_timeout_ms : int > 0 [ms]
        No valid InertialSensor frame for this long is a fault (5 cycles of 10 ms).
    wheel_band_margin_raw : int >= 0 [1/64 rad/s]
        A wheel's value is judged against the other wheels' band (a quarter below the
        slowest, twice the fastest) widened by this (64: 1 rad/s, 0.3 m/s at r = 0.3 m;
        :mod:`abs_ecu.wheel_channels`).
    wheel_heal_ms : int within [1, 60000] [ms]
        A degraded wheel's sensor is taken again after its value has been within that band
        for this long (100).
    """

    wheel_radius_mm: int = 300
    half_track_mm: int = 775
    wheel_inertia_g_m2: int = 1000
    front_wheel_load_n: int = 4548
    rear_wheel_load_n: int = 3167
    load_transfer_kg: int = 161
    drag_q32: int = 1104
    surface_curves: tuple[tuple[tuple[int, int], ...], ...] = ()
    surface_targets_q15: tuple[int, ...] = ()
    ref_decel_max_mm_s2: int = 13000
    ref_accel_max_mm_s2: int = 500
    ref_wheel_gain_1_s: int = 7
    ref_bias_gain_1_s2: int = 25
    ref_bias_max_mm_s2: int = 1000
    ref_pullup_shift: int = 3
    ref_pullup_max_mm_s2: int = 2000
    ref_confirm_mm_s: int = 50
    ref_age_max_ms: int = 1000
    ref_free_delay_ms: int = 100
    ref_remeasure_bias_share_q15: int = 16384
    ref_probe_slip_share_q15: int = 8192
    ref_probe_drift_floor_mm_s2: int = 25
    ref_probe_drift_growth_mm_s3: int = 30
    ref_probe_learned_ms: int = 800
    ref_probe_interval_ms: int = 300
    ref_probe_settle_ms: int = 10
    ref_probe_rise_ms: int = 20
    ref_probe_max_ms: int = 300
    ref_probe_min_speed_mm_s: int = 5000
    hydraulic_dead_time_us: int = 14300
    hydraulic_lag_us: int = 14300
    wheel_friction_window_ms: int = 10
    wheel_friction_lpf_shift: int = 2
    wheel_friction_prime_windows: int = 3
    wheel_friction_band_q15: int = 983
    slip_target_rate_q15_per_ms: int = 33
    slip_target_votes: int = 2
    slip_guard_trial_windows: int = 4
    slip_guard_margin_q14: int = 164
    slip_guard_lift_q14: int = 1638
    slip_guard_floor_q15: int = 983
    slip_guard_road_change_q14: int = 4915
    slip_guard_rise_q14: int = 819
    entry_slip_share_q15: int = 16384
    pass_build_dnm_per_ms: int = 800
    entry_torque_share_q15: int = 31130
    reentry_share_q15: int = 32767
    reentry_hold_ms: int = 80
    exit_slip_share_q15: int = 8192
    exit_grip_slip_share_q15: int = 16384
    exit_grip_margin_q14: int = 819
    exit_ms: int = 30
    exit_jump_margin_q14: int = 1638
    exit_jump_ms: int = 10
    exit_min_speed_mm_s: int = 5000
    rebuild_share_q15: int = 8192
    rear_select_low: int = 1
    rear_gain_share_q15: int = 8192
    gma_base_dnm: int = 1000
    gma_rate_dnm_per_ms: int = 10
    gma_rate_knee_mm_s: int = 4000
    corner_start_share_q15: int = 4915
    corner_full_share_q15: int = 9830
    corner_rear_slip_min_q15: int = 1311
    omega_accel_max_rad_s2: int = 5000
    omega_noise_raw: int = 64
    accel_limit_mm_s2: int = 25000
    accel_step_max_mm_s2: int = 24000
    yaw_rate_limit_raw: int = 25000
    inertial_timeout_ms: int = 50
    wheel_band_margin_raw: int = 64
    wheel_heal_ms: int = 100
    source: str = field(default="defaults", compare=False)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            if f.name in ("source", "surface_curves", "surface_targets_q15"):
                continue
            _expect_int(getattr(self, f.name), f.name)
        for name in ("wheel_radius_mm", "half_track_mm", "wheel_inertia_g_m2",
                     "front_wheel_load_n", "rear_wheel_load_n", "ref_decel_max_mm_s2",
                     "ref_wheel_gain_1_s", "ref_bias_max_mm_s2", "ref_age_max_ms",
                     "ref_free_delay_ms", "ref_probe_interval_ms", "ref_probe_settle_ms",
                     "ref_probe_rise_ms", "ref_probe_max_ms", "wheel_friction_window_ms",
                     "wheel_friction_prime_windows", "wheel_friction_band_q15",
                     "slip_target_rate_q15_per_ms", "slip_target_votes",
                     "omega_accel_max_rad_s2", "accel_limit_mm_s2", "accel_step_max_mm_s2",
                     "yaw_rate_limit_raw", "inertial_timeout_ms"):
            _within(name, getattr(self, name), 1, 1 << 20)
        _within("ref_pullup_max_mm_s2", self.ref_pullup_max_mm_s2, 1, 1 << 20)
        for name in ("load_transfer_kg", "drag_q32", "ref_accel_max_mm_s2",
                     "ref_bias_gain_1_s2", "ref_confirm_mm_s", "hydraulic_dead_time_us",
                     "hydraulic_lag_us", "gma_base_dnm", "gma_rate_dnm_per_ms",
                     "gma_rate_knee_mm_s",
                     "pass_build_dnm_per_ms", "exit_min_speed_mm_s",
                     "omega_noise_raw", "ref_probe_min_speed_mm_s", "wheel_band_margin_raw"):
            _within(name, getattr(self, name), 0, 1 << 20)
        _within("wheel_radius_mm", self.wheel_radius_mm, 1, 2047)
        _within("front_wheel_load_n", self.front_wheel_load_n, 1, 30000)
        _within("rear_wheel_load_n", self.rear_wheel_load_n, 1, 30000)
        _within("load_transfer_kg", self.load_transfer_kg, 0, 2000)
        _within("ref_pullup_shift", self.ref_pullup_shift, 0, 8)
        _within("ref_remeasure_bias_share_q15", self.ref_remeasure_bias_share_q15, 0, 32768)
        for name in ("ref_probe_interval_ms", "ref_probe_settle_ms", "ref_probe_rise_ms",
                     "ref_probe_max_ms", "ref_probe_learned_ms", "wheel_heal_ms"):
            # The probe's tick counts saturate at 65535 (65 s at a 1 ms tick).
            _within(name, getattr(self, name), 1, 60_000)
        _within("ref_probe_slip_share_q15", self.ref_probe_slip_share_q15, 1, 32767)
        _within("ref_probe_drift_floor_mm_s2", self.ref_probe_drift_floor_mm_s2, 0, 0xFFFF)
        _within("ref_probe_drift_growth_mm_s3", self.ref_probe_drift_growth_mm_s3, 0, 1024)
        _within("wheel_friction_lpf_shift", self.wheel_friction_lpf_shift, 0, 8)
        _within("slip_guard_trial_windows", self.slip_guard_trial_windows, 1, 255)
        _within("slip_guard_margin_q14", self.slip_guard_margin_q14, 0, 16384)
        _within("slip_guard_lift_q14", self.slip_guard_lift_q14, 0, 16384)
        _within("slip_guard_floor_q15", self.slip_guard_floor_q15, 1, 32767)
        _within("slip_guard_road_change_q14", self.slip_guard_road_change_q14, 0, 32767)
        _within("slip_guard_rise_q14", self.slip_guard_rise_q14, 0, 32767)
        _within("entry_slip_share_q15", self.entry_slip_share_q15, 1, 32767)
        _within("entry_torque_share_q15", self.entry_torque_share_q15, 1, 32767)
        _within("rear_select_low", self.rear_select_low, 0, 1)
        _within("reentry_share_q15", self.reentry_share_q15, 1, 32767)
        _within("reentry_hold_ms", self.reentry_hold_ms, 1, 255)
        _within("exit_slip_share_q15", self.exit_slip_share_q15, 0, 32767)
        _within("exit_grip_slip_share_q15", self.exit_grip_slip_share_q15, 0, 32767)
        _within("exit_grip_margin_q14", self.exit_grip_margin_q14, 0, 16384)
        _within("exit_ms", self.exit_ms, 1, 255)
        _within("exit_jump_margin_q14", self.exit_jump_margin_q14, 0, 16384)
        _within("exit_jump_ms", self.exit_jump_ms, 1, 255)
        _within("rebuild_share_q15", self.rebuild_share_q15, 1, 32767)
        _within("rear_gain_share_q15", self.rear_gain_share_q15, 1, 32768)
        _within("corner_start_share_q15", self.corner_start_share_q15, 0, 32766)
        _within("corner_full_share_q15", self.corner_full_share_q15,
                self.corner_start_share_q15 + 1, 32767)
        _within("corner_rear_slip_min_q15", self.corner_rear_slip_min_q15, 0, 32767)
        _within("hydraulic_dead_time_us", self.hydraulic_dead_time_us, 0, 100_000)
        if len(self.surface_curves) != 4 or len(self.surface_targets_q15) != 4:
            raise CalibrationError(
                "Expected 4 surface curves and 4 slip targets (one per SurfaceClass), but got "
                f"{len(self.surface_curves)} and {len(self.surface_targets_q15)}.")
        for c, curve in enumerate(self.surface_curves):
            if not 2 <= len(curve) <= MAX_CURVE_POINTS:
                raise CalibrationError(f"Expected surface_curves[{c}] to hold 2 to "
                                       f"{MAX_CURVE_POINTS} points, but got {len(curve)}.")
            previous = -1
            for point in curve:
                slip, mu = (_expect_int(v, f"surface_curves[{c}]") for v in point)
                _within(f"surface_curves[{c}] slip_q15", slip, 0, 32767)
                _within(f"surface_curves[{c}] mu_q14", mu, 0, 32767)
                if slip <= previous:
                    raise CalibrationError(f"Expected surface_curves[{c}] slip strictly "
                                           f"increasing, but got {slip} after {previous}.")
                previous = slip
        for c, target in enumerate(self.surface_targets_q15):
            _within(f"surface_targets_q15[{c}]", _expect_int(target, "surface_targets_q15"),
                    1, 32767)

    # -- derived ---------------------------------------------------------------------------

    def surface_classes(self) -> tuple[SurfaceCurve, ...]:
        """The classes as :class:`~abs_ecu.slip_target.SurfaceCurve` records."""
        return tuple(SurfaceCurve(curve, target) for curve, target in
                     zip(self.surface_curves, self.surface_targets_q15, strict=True))

    def wheel_calibration(self, base: Calibration | None = None, *,
                          rear: bool = False) -> Calibration:
        """The quarter-car calibration a wheel's controller (and the friction estimate) runs on.

        The packaged one with this car's wheel radius and drag, and the pre-fill at T_max: a
        wheel's controller is started (``reset(limit)``) from the torque the first cycle
        reached, which the pre-fill must not cap (see :mod:`abs_ecu.pass_through`). A rear
        wheel's has its torque gains scaled by ``rear_gain_share_q15``.

        Notes
        -----
        Scaling and overflow: gains < 2¹⁵ × share ≤ 2¹⁵ < 2³⁰ (int32), rounded right by 15,
        at least 1.
        """
        cal = base if base is not None else default_calibration()
        changes: dict[str, Any] = {"wheel_radius_mm": self.wheel_radius_mm,
                                   "drag_q32": self.drag_q32,
                                   "prefill_dnm": cal.torque_max_dnm}
        if rear:
            share = self.rear_gain_share_q15

            def scaled(gain: int) -> int:
                return max(1, (gain * share + (1 << 14)) >> 15)

            changes["du_gain_dnm_per_ms"] = scaled(cal.du_gain_dnm_per_ms)
            changes["gain_schedule"] = tuple((mu, e, ce, scaled(du))
                                             for mu, e, ce, du in cal.gain_schedule)
        where = "rear wheels" if rear else "front wheels"
        return cal.replace(**changes, source=f"{cal.source} ({where})")

    def ticks(self, duration_us: int, tick_us: int) -> int:
        """A duration in whole control ticks (at least 1), rounded to nearest."""
        return max(1, (duration_us + tick_us // 2) // tick_us)

    def replace(self, **changes: Any) -> FourWheelCalibration:
        return dataclasses.replace(self, **changes)


#: Largest number of breakpoints of one surface curve (the C table's size).
MAX_CURVE_POINTS = 24


def _expect_int(value: Any, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise CalibrationError(f"Expected calibration value {name} to be an integer, but got "
                               f"{value!r}.")
    return value


def _within(name: str, value: int, lo: int, hi: int) -> None:
    if not lo <= value <= hi:
        raise CalibrationError(f"Expected calibration value {name} within [{lo}, {hi}], but "
                               f"got {value}.")


def canonical_values_bytes_4w(values: dict[str, Any]) -> bytes:
    """The generated values as hashed: sorted-key compact JSON."""
    return json.dumps(values, sort_keys=True, separators=(",", ":")).encode("utf-8")


def parse_four_wheel_calibration(text: str, source: str = FOUR_WHEEL_CALIBRATION_FILENAME
                                 ) -> FourWheelCalibration:
    """Parse four_wheel_calibration.json over the defaults (floats never made: parse_float=str).

    Raises
    ------
    CalibrationError
        Malformed JSON, wrong version, an unknown or missing key, a hash mismatch, a value out
        of range.
    """
    try:
        doc = json.loads(text, parse_float=str)
    except (ValueError, RecursionError) as err:
        raise CalibrationError(f"Expected {source} to be JSON, but got: {err}") from err
    if not isinstance(doc, dict) or doc.get("format_version") != \
            FOUR_WHEEL_CALIBRATION_FORMAT_VERSION:
        raise CalibrationError(f"Expected a JSON object with format_version "
                               f"{FOUR_WHEEL_CALIBRATION_FORMAT_VERSION} in {source}, but got "
                               f"{str(doc)[:60]!r}.")
    values = doc.get("values")
    if not isinstance(values, dict):
        raise CalibrationError(f'Expected a "values" object in {source}, but got {values!r}.')
    unknown = sorted(set(values) - set(GENERATED_KEYS_4W))
    missing = sorted(set(GENERATED_KEYS_4W) - set(values))
    if unknown or missing:
        raise CalibrationError(f"Expected exactly the keys {list(GENERATED_KEYS_4W)} in "
                               f"{source}, but got unknown {unknown}, missing {missing}.")
    digest = hashlib.sha256(canonical_values_bytes_4w(values)).hexdigest()
    if digest != doc.get("sha256"):
        raise CalibrationError(f"Expected the values in {source} to hash to the stated sha256 "
                               f"{doc.get('sha256')!r}, but got {digest!r}.")
    kwargs: dict[str, Any] = dict(values)
    curves = values["surface_curves"]
    if not isinstance(curves, list) or not all(
            isinstance(c, list) and all(isinstance(p, list) and len(p) == 2 for p in c)
            for c in curves):
        raise CalibrationError(f"Expected surface_curves as lists of [slip_q15, mu_q14] pairs "
                               f"in {source}.")
    kwargs["surface_curves"] = tuple(tuple((p[0], p[1]) for p in c) for c in curves)
    targets = values["surface_targets_q15"]
    if not isinstance(targets, list):
        raise CalibrationError(f"Expected surface_targets_q15 to be a list in {source}.")
    kwargs["surface_targets_q15"] = tuple(targets)
    return FourWheelCalibration(**kwargs, source=source)


def load_four_wheel_calibration(path: Path | None = None) -> FourWheelCalibration:
    """Load four_wheel_calibration.json (the packaged one when ``path`` is None).

    Raises
    ------
    CalibrationError
    """
    try:
        text, source = read_data_file(FOUR_WHEEL_CALIBRATION_FILENAME, path)
    except (OSError, ValueError) as err:
        raise CalibrationError(f"Expected a readable four-wheel calibration file, but got: "
                               f"{err}") from err
    return parse_four_wheel_calibration(text, source)


@cache
def default_four_wheel_calibration() -> FourWheelCalibration:
    """The packaged four-wheel calibration, loaded once per process."""
    return load_four_wheel_calibration()
