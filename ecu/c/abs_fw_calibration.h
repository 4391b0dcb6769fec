/*
 * abs_fw_calibration.h - the four-wheel firmware's calibration block (mirror of
 * ecu/four_wheel_calibration.py FourWheelCalibration, same names, same units).
 *
 * The host fills it from the Python calibration (abs_ecu.c_core vehicle_calibration_struct);
 * the firmware reads it and never writes it.  Field widths: int32_t for every scalar (the
 * Python validates them within [0, 2^20]), the surface curves as fixed-size arrays with a count
 * per class.
 */
#ifndef ABS_FW_CALIBRATION_H
#define ABS_FW_CALIBRATION_H

#include <stdint.h>

/* cffi:begin */
#define ABS_FW_CLASSES 4
#define ABS_FW_CURVE_POINTS_MAX 24

/* One surface class: its mu(lambda) breakpoints (slip_q15, mu_q14) and its slip target. */
typedef struct {
    int32_t count;
    int32_t slip_q15[ABS_FW_CURVE_POINTS_MAX];
    int32_t mu_q14[ABS_FW_CURVE_POINTS_MAX];
    int32_t target_q15;
} abs_fw_surface_class_t;

typedef struct {
    int32_t wheel_radius_mm;
    int32_t half_track_mm;
    int32_t wheel_inertia_g_m2;
    int32_t front_wheel_load_n;
    int32_t rear_wheel_load_n;
    int32_t load_transfer_kg;
    int32_t drag_q32;
    abs_fw_surface_class_t classes[ABS_FW_CLASSES];
    int32_t ref_decel_max_mm_s2;
    int32_t ref_accel_max_mm_s2;
    int32_t ref_wheel_gain_1_s;
    int32_t ref_bias_gain_1_s2;
    int32_t ref_bias_max_mm_s2;
    int32_t ref_pullup_shift;
    int32_t ref_pullup_max_mm_s2;
    int32_t ref_confirm_mm_s;
    int32_t ref_age_max_ms;
    int32_t ref_free_delay_ms;
    int32_t ref_remeasure_bias_share_q15;
    int32_t ref_probe_slip_share_q15;
    int32_t ref_probe_drift_floor_mm_s2;
    int32_t ref_probe_drift_growth_mm_s3;
    int32_t ref_probe_learned_ms;
    int32_t ref_probe_interval_ms;
    int32_t ref_probe_settle_ms;
    int32_t ref_probe_rise_ms;
    int32_t ref_probe_max_ms;
    int32_t ref_probe_min_speed_mm_s;
    int32_t hydraulic_dead_time_us;
    int32_t hydraulic_lag_us;
    int32_t wheel_friction_window_ms;
    int32_t wheel_friction_lpf_shift;
    int32_t wheel_friction_prime_windows;
    int32_t wheel_friction_band_q15;
    int32_t slip_target_rate_q15_per_ms;
    int32_t slip_target_votes;
    int32_t slip_guard_trial_windows;
    int32_t slip_guard_margin_q14;
    int32_t slip_guard_lift_q14;
    int32_t slip_guard_floor_q15;
    int32_t slip_guard_road_change_q14;
    int32_t slip_guard_rise_q14;
    int32_t pass_build_dnm_per_ms;
    int32_t entry_slip_share_q15;
    int32_t entry_torque_share_q15;
    int32_t reentry_share_q15;
    int32_t reentry_hold_ms;
    int32_t exit_slip_share_q15;
    int32_t exit_grip_slip_share_q15;
    int32_t exit_grip_margin_q14;
    int32_t exit_ms;
    int32_t exit_jump_margin_q14;
    int32_t exit_jump_ms;
    int32_t exit_min_speed_mm_s;
    int32_t rebuild_share_q15;
    int32_t rear_select_low;
    int32_t rear_gain_share_q15;
    int32_t gma_base_dnm;
    int32_t gma_rate_dnm_per_ms;
    int32_t gma_rate_knee_mm_s;
    int32_t corner_start_share_q15;
    int32_t corner_full_share_q15;
    int32_t corner_rear_slip_min_q15;
    int32_t omega_accel_max_rad_s2;
    int32_t omega_noise_raw;
    int32_t accel_limit_mm_s2;
    int32_t accel_step_max_mm_s2;
    int32_t yaw_rate_limit_raw;
    int32_t inertial_timeout_ms;
    int32_t wheel_band_margin_raw;
    int32_t wheel_heal_ms;
} abs_fw_calibration_t;
/* cffi:end */

#endif /* ABS_FW_CALIBRATION_H */
