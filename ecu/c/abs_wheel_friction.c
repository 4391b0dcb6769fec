/*
 * abs_wheel_friction.c - the actuator model, the torque balance and the windowed per-wheel
 * friction estimate (mirror of ecu/wheel_friction.py).
 */
#include "abs_wheel_friction.h"

#include "abs_calibration.h"
#include "abs_friction.h"
#include "abs_q15.h"

int abs_actuator_model_init(abs_actuator_model_config_t *config,
                            abs_actuator_model_state_t *state, int32_t dead_time_us,
                            int32_t lag_us, int32_t tick_us)
{
    int i;
    config->delay_ticks = (dead_time_us + tick_us / 2) / tick_us;
    if (config->delay_ticks > ABS_ACTUATOR_DELAY_MAX_TICKS) {
        return -1;
    }
    config->alpha_q15 = (int32_t)(((int64_t)tick_us << 15) / (lag_us + tick_us));
    for (i = 0; i < ABS_ACTUATOR_DELAY_MAX_TICKS; i++) {
        state->ring_dnm[i] = 0;
    }
    state->index = 0;
    state->torque_q8 = 0;
    return 0;
}

int32_t abs_actuator_model_torque_dnm(const abs_actuator_model_state_t *state)
{
    return (int32_t)abs_rshift_round_i64(state->torque_q8, 8);
}

/*
 * Take this tick's command; returns the modelled applied torque (ActuatorModel.step).
 *
 * Scaling and overflow: commands <= 65535 (uint16 ring); (target * 2^8 - y) < 2^25 x alpha
 * (Q15) < 2^40 in int64, rounded right by 15.
 */
int32_t abs_actuator_model_step(abs_actuator_model_state_t *state,
                                const abs_actuator_model_config_t *config, int32_t command_dnm)
{
    int32_t delayed;
    int32_t target;
    if (config->delay_ticks == 0) {
        delayed = command_dnm;
    } else {
        delayed = state->ring_dnm[state->index];
        state->ring_dnm[state->index] = (uint16_t)command_dnm;
        state->index = (uint8_t)(state->index + 1 >= config->delay_ticks ? 0 : state->index + 1);
    }
    target = delayed << 8;
    state->torque_q8 += (int32_t)abs_rshift_round_i64(
        (int64_t)(target - state->torque_q8) * config->alpha_q15, 15);
    return abs_actuator_model_torque_dnm(state);
}

/* T_b + J*dw/dt [0.1 N*m] (road_torque_dnm): J x dw x 10^4 < 2^48 in int64, rounded. */
int32_t abs_road_torque_dnm(const abs_fw_calibration_t *cal, int32_t torque_dnm,
                            int32_t omega_change_raw, int32_t span_us)
{
    int64_t numerator = (int64_t)cal->wheel_inertia_g_m2 * omega_change_raw * 10000;
    int64_t denominator = (int64_t)64 * span_us;
    int64_t inertia;
    if (numerator >= 0) {
        inertia = (numerator + denominator / 2) / denominator;
    } else {
        inertia = -((-numerator + denominator / 2) / denominator);
    }
    return (int32_t)(torque_dnm + inertia);
}

/* mu = road / (r*F), Q14 (friction_q14): road x 100 x 2^14 < 2^41 in int64. */
int32_t abs_friction_from_torque_q14(const abs_fw_calibration_t *cal, int32_t road_dnm,
                                     int32_t load_n)
{
    int64_t divisor;
    int64_t mu;
    if (road_dnm <= 0) {
        return 0;
    }
    divisor = (int64_t)cal->wheel_radius_mm * load_n;
    mu = (((int64_t)road_dnm * 100 << 14) + divisor / 2) / divisor;
    return (int32_t)abs_sat_range_i64(mu, 0, ABS_MU_Q14_MAX);
}

/* r*mu*F [0.1 N*m] (hold_torque_dnm): mu x r x F < 2^41 in int64. */
int32_t abs_hold_torque_dnm(const abs_fw_calibration_t *cal, int32_t mu_q14, int32_t load_n)
{
    int64_t product = (int64_t)mu_q14 * cal->wheel_radius_mm * load_n;
    return (int32_t)((product + ((int64_t)100 << 13)) / ((int64_t)100 << 14));
}

/* -sum(T_road/r)/m [mm/s^2] (braking_accel_mm_s2): sum x 100 x g < 2^40 in int64. */
int32_t abs_braking_accel_mm_s2(const abs_fw_calibration_t *cal, int32_t road_dnm_sum,
                                int32_t gravity_mm_s2)
{
    int64_t divisor;
    if (road_dnm_sum <= 0) {
        return 0;
    }
    divisor = (int64_t)2 * cal->wheel_radius_mm
              * (cal->front_wheel_load_n + cal->rear_wheel_load_n);
    return (int32_t)(-(((int64_t)road_dnm_sum * 100 * gravity_mm_s2 + divisor / 2) / divisor));
}

int abs_wheel_friction_init(abs_wheel_friction_config_t *config,
                            abs_wheel_friction_state_t *state, const abs_fw_calibration_t *cal,
                            int32_t tick_us, int front)
{
    config->window_ticks = (int32_t)abs_calibration_ticks(
        (int64_t)cal->wheel_friction_window_ms * 1000, tick_us);
    if (config->window_ticks > 255) {
        return -1;
    }
    config->window_us = config->window_ticks * tick_us;
    config->front = front;
    abs_wheel_friction_reset(state, 0);
    return 0;
}

void abs_wheel_friction_reset(abs_wheel_friction_state_t *state, int32_t omega_raw)
{
    state->torque_sum_dnm = 0;
    state->omega_start_raw = (uint16_t)omega_raw;
    state->window_tick = 0;
    state->mu_lpf_q22 = 0;
    state->windows = 0;
    state->last_mu_q14 = 0;
}

int abs_wheel_friction_valid(const abs_wheel_friction_state_t *state,
                             const abs_fw_calibration_t *cal)
{
    return state->windows >= cal->wheel_friction_prime_windows;
}

int32_t abs_wheel_friction_mu_q14(const abs_wheel_friction_state_t *state,
                                  const abs_fw_calibration_t *cal)
{
    if (!abs_wheel_friction_valid(state, cal)) {
        return 0;
    }
    return (int32_t)abs_rshift_round_i64(state->mu_lpf_q22, ABS_MU_GUARD_BITS);
}

/* F_s -+ k*a/1000 [N], at least 1 (normal_load_n): k x |a| < 2^26. */
int32_t abs_wheel_normal_load_n(const abs_wheel_friction_config_t *config,
                                const abs_fw_calibration_t *cal, int32_t accel_mm_s2)
{
    int32_t product = cal->load_transfer_kg * accel_mm_s2;
    int32_t transfer = product >= 0 ? (product + 500) / 1000 : -((-product + 500) / 1000);
    int32_t load = config->front ? cal->front_wheel_load_n - transfer
                                 : cal->rear_wheel_load_n + transfer;
    return load > 1 ? load : 1;
}

/*
 * One tick (WheelFrictionEstimator.step); the window's mu when a counted window ended, else -1.
 *
 * Scaling and overflow: the torque sum <= 255 x 65535 < 2^24; the low-pass in Q22 (int32).
 */
int32_t abs_wheel_friction_step(abs_wheel_friction_state_t *state,
                                const abs_wheel_friction_config_t *config,
                                const abs_fw_calibration_t *cal, int32_t modelled_torque_dnm,
                                int32_t omega_raw, int32_t accel_mm_s2, int at_working_point)
{
    int32_t mean;
    int32_t mu;
    int32_t target;
    state->torque_sum_dnm += modelled_torque_dnm;
    state->window_tick++;
    if (state->window_tick < config->window_ticks) {
        return -1;
    }
    mean = state->torque_sum_dnm / config->window_ticks;
    mu = abs_friction_from_torque_q14(
        cal, abs_road_torque_dnm(cal, mean, omega_raw - state->omega_start_raw,
                                 config->window_us),
        abs_wheel_normal_load_n(config, cal, accel_mm_s2));
    state->torque_sum_dnm = 0;
    state->window_tick = 0;
    state->omega_start_raw = (uint16_t)omega_raw;
    if (!at_working_point) {
        return -1;
    }
    target = mu << ABS_MU_GUARD_BITS;
    if (state->windows == 0) {
        state->mu_lpf_q22 = target;
    } else {
        state->mu_lpf_q22 += (int32_t)abs_rshift_round_i64(
            (int64_t)target - state->mu_lpf_q22, (unsigned)cal->wheel_friction_lpf_shift);
    }
    if (state->windows < 0xFF) {
        state->windows++;
    }
    state->last_mu_q14 = (int16_t)mu;
    return mu;
}
