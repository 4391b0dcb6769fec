/*
 * abs_wheel_friction.c - the actuator model, the torque balance and the windowed per-wheel
 * friction estimate (mirror of ecu/wheel_friction.py).
 */
#include "abs_wheel_friction.h"

#include "abs_calibration.h"
#include "abs_core.h"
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

/* -- TorqueBalance: the four-wheel car's observer (wheel_friction.py) ----------------------- */

/* The estimators, the actuator models and empty histories.  Returns 0, or -1 outside the C
 * domain (a window over 255 ticks, a dead time over the delay line). */
int abs_torque_balance_init(abs_torque_balance_config_t *config,
                            abs_torque_balance_state_t *state, const abs_fw_calibration_t *cal,
                            int32_t tick_us)
{
    int32_t i;
    config->span_us = ABS_ENTRY_SPAN_TICKS * tick_us;
    config->band_q15 = cal->wheel_friction_band_q15;
    for (i = 0; i < 4; i++) {
        if (abs_wheel_friction_init(&config->wheel_friction[i], &state->wheel_friction[i], cal,
                                    tick_us, i < 2) != 0
            || abs_actuator_model_init(&config->actuator, &state->actuators[i],
                                       cal->hydraulic_dead_time_us, cal->hydraulic_lag_us,
                                       tick_us) != 0) {
            return -1;
        }
    }
    return 0;
}

/* A wheel's road torque over the span that ends now (TorqueBalance.road_torques_dnm). */
int32_t abs_torque_balance_road_dnm(const abs_torque_balance_config_t *config,
                                    const abs_torque_balance_state_t *state,
                                    const abs_fw_calibration_t *cal, int32_t wheel,
                                    int32_t omega_raw)
{
    return abs_road_torque_dnm(cal, state->span_torque_sum[wheel] / ABS_ENTRY_SPAN_TICKS,
                               omega_raw - state->span_ago[wheel], config->span_us);
}

static void balance_reset(abs_core_t *core)
{
    const int32_t *omega = core->state.supervisor.streams[0].values;
    int32_t i;
    for (i = 0; i < 4; i++) {
        abs_wheel_friction_reset(&core->state.observer.torque_balance.wheel_friction[i], omega[i]);
    }
}

/*
 * The span the entry differentiates over ends now (TorqueBalance.begin_tick).
 *
 * Scaling and overflow: the span's torques, 4 x uint16: < 2^18 (int32).
 */
static void balance_begin(abs_core_t *core)
{
    abs_torque_balance_state_t *s = &core->state.observer.torque_balance;
    const int32_t *omega = core->state.supervisor.streams[0].values;
    int32_t index = s->index;
    int32_t i;
    int32_t k;
    for (i = 0; i < 4; i++) {
        int32_t sum = 0;
        s->span_ago[i] = s->omega_history[i][index];
        for (k = 0; k < ABS_ENTRY_SPAN_TICKS; k++) {
            sum += s->torque_history[i][k];
        }
        s->span_torque_sum[i] = sum;
        s->omega_history[i][index] = (uint16_t)omega[i];
    }
}

static void balance_observe(abs_core_t *core, const int32_t targets[])
{
    abs_torque_balance_state_t *s = &core->state.observer.torque_balance;
    const abs_core_config_t *cfg = &core->config;
    const int32_t *omega = core->state.supervisor.streams[0].values;
    int32_t accel = cfg->speed_api->speed_accel(core);
    /* A released reference axle's wheels are nowhere near their working point. */
    int released = cfg->speed_api->speed_rear_released(core);
    int32_t i;
    for (i = 0; i < 4; i++) {
        if (cfg->entry_api->entry_controlled(core, cfg->channel_of[i]) && !(released && i >= 2)) {
            int32_t road = abs_torque_balance_road_dnm(&cfg->torque_balance, s, cfg->fw, i,
                                                       omega[i]);
            int32_t load = abs_wheel_normal_load_n(&cfg->torque_balance.wheel_friction[i],
                                                   cfg->fw, accel);
            abs_slip_target_note_friction(&core->state.targets[i], &cfg->targets,
                                          abs_friction_from_torque_q14(cfg->fw, road, load),
                                          core->state.slips_q15[i]);
        }
    }
    for (i = 0; i < 4; i++) {
        int32_t gap = core->state.slips_q15[i] - targets[i];
        int at_point = cfg->entry_api->entry_controlled(core, cfg->channel_of[i])
                       && !(released && i >= 2)
                       && (gap < 0 ? -gap : gap) <= cfg->torque_balance.band_q15;
        int32_t mu = abs_wheel_friction_step(&s->wheel_friction[i],
                                             &cfg->torque_balance.wheel_friction[i], cfg->fw,
                                             abs_actuator_model_torque_dnm(&s->actuators[i]),
                                             omega[i], accel, at_point);
        if (mu >= 0 && abs_wheel_friction_valid(&s->wheel_friction[i], cfg->fw)) {
            abs_slip_target_observe(&core->state.targets[i], &cfg->targets,
                                    abs_wheel_friction_mu_q14(&s->wheel_friction[i], cfg->fw),
                                    targets[i]);
        }
    }
}

static void balance_end(abs_core_t *core, const int32_t torques[])
{
    abs_torque_balance_state_t *s = &core->state.observer.torque_balance;
    int32_t index = s->index;
    int32_t i;
    for (i = 0; i < 4; i++) {
        s->torque_history[i][index] = (uint16_t)abs_actuator_model_step(
            &s->actuators[i], &core->config.torque_balance.actuator, torques[i]);
    }
    s->index = (uint8_t)(index + 1 >= ABS_ENTRY_SPAN_TICKS ? 0 : index + 1);
}

/*
 * The valve control's modelled torques replace the actuator models' for the tick that just
 * ended (TorqueBalance.take_applied): the models' state and the history entry balance_end
 * wrote.  Torques <= 65535, shifted by 8 below 2^24 (int32).
 */
static void balance_take_applied(abs_core_t *core, int32_t corner, int32_t torque_dnm)
{
    abs_torque_balance_state_t *s = &core->state.observer.torque_balance;
    int32_t index = s->index;
    int32_t last = ABS_ENTRY_SPAN_TICKS - 1;
    if (index > 0) {
        last = index - 1;
    }
    s->actuators[corner].torque_q8 = torque_dnm * 256;
    s->torque_history[corner][last] = (uint16_t)torque_dnm;
}

static int32_t balance_wheel_mu(const abs_core_t *core, int32_t corner)
{
    return abs_wheel_friction_mu_q14(&core->state.observer.torque_balance.wheel_friction[corner],
                                     core->config.fw);
}

const abs_observer_api_t abs_observer_torque_balance = {
    .state_member = "torque_balance",
    .observer_reset = balance_reset,
    .observer_begin = balance_begin,
    .observer_observe = balance_observe,
    .observer_end = balance_end,
    .observer_wheel_mu = balance_wheel_mu,
    .observer_take_applied = balance_take_applied,
};
