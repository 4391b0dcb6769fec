/*
 * abs_reference_axle.c - release the rear axle, take its speed's peak as the car's speed
 * (mirror of ecu/reference_axle.py).
 */
#include "abs_reference_axle.h"

#include "abs_calibration.h"
#include "abs_q15.h"

#define RL 2
#define RR 3
#define U16_MAX 0xFFFF

/* Before a stop's first measurement, unless the observer has learned the offset: the largest
 * offset the bias estimate may become. */
static uint16_t prior_mm_s2(const abs_fw_calibration_t *cal)
{
    return (uint16_t)(cal->ref_bias_max_mm_s2 < U16_MAX ? cal->ref_bias_max_mm_s2 : U16_MAX);
}

void abs_reference_axle_init(abs_reference_axle_config_t *config,
                             abs_reference_axle_state_t *state,
                             const abs_fw_calibration_t *cal, int32_t tick_us)
{
    config->interval_ticks = (int32_t)abs_calibration_ticks(
        (int64_t)cal->ref_probe_interval_ms * 1000, tick_us);
    config->settle_ticks = (int32_t)abs_calibration_ticks(
        (int64_t)cal->ref_probe_settle_ms * 1000, tick_us);
    config->rise_ticks = (int32_t)abs_calibration_ticks(
        (int64_t)cal->ref_probe_rise_ms * 1000, tick_us);
    config->max_ticks = (int32_t)abs_calibration_ticks(
        (int64_t)cal->ref_probe_max_ms * 1000, tick_us);
    config->learned_ticks = (int32_t)abs_calibration_ticks(
        (int64_t)cal->ref_probe_learned_ms * 1000, tick_us);
    config->tick_us = tick_us;
    state->peak_mm_s = 0;
    state->elapsed_ticks = 0;
    state->since_peak_ticks = 0;
    state->idle_ticks = 0;
    state->count = 0;
    state->drift_mm_s2 = prior_mm_s2(cal);
    state->phase = ABS_REF_AXLE_IDLE;
}

int abs_reference_axle_released(const abs_reference_axle_state_t *state)
{
    return state->phase == ABS_REF_AXLE_RELEASE;
}

/*
 * The drift the estimate may have gathered is as large as the ECU tolerates
 * (ReferenceAxle.due).
 *
 * Scaling and overflow: tolerated = v (< 2^18) x lambda_d (Q15) x share (Q15), rounded right by
 * 30, in int64 [mm/s]; the drift rate (< 2^16) x the time since the last measurement
 * t = fix_ticks (< 2^16) x tick_us (< 2^14) < 2^46, plus the growth (<= 2^10) x t / 1000
 * (< 2^24) x t / 2000 (< 2^43, both divisions truncating on non-negative values), against
 * tolerated x 10^6 < 2^38, all int64.
 */
int abs_reference_axle_due(const abs_reference_axle_state_t *state,
                           const abs_reference_axle_config_t *config,
                           const abs_reference_speed_state_t *reference,
                           const abs_fw_calibration_t *cal, int32_t slip_target_q15)
{
    int64_t tolerated = abs_rshift_round_i64((int64_t)abs_reference_speed_mm_s(reference)
                                                 * slip_target_q15
                                                 * cal->ref_probe_slip_share_q15,
                                             2 * ABS_Q15_FRAC_BITS);
    int64_t since_us = (int64_t)reference->fix_ticks * config->tick_us;
    int64_t growing = (int64_t)cal->ref_probe_drift_growth_mm_s3 * since_us / 1000 * since_us
                      / 2000;
    return (int64_t)state->drift_mm_s2 * since_us + growing >= tolerated * 1000000;
}

/*
 * One control tick, after the estimator's (ReferenceAxle.step).
 *
 * Scaling and overflow: the axle's speed (r*w_RL + r*w_RR)/2 as the estimator's wheel speeds
 * (each < 2^19, the sum int32), truncated by 1; the peak moved on to now (to gain on, or when
 * the frame was lost), accel_eff x since_peak x dt_q24 (< 2^14 x 2^16 x 2^18 = 2^48) in
 * int64, rounded right by 24 into mm/s;
 * tick counters advance by the elapsed ticks (<= 2^4) and saturate at 65535, the drift rate
 * at 65535 mm/s^2.
 */
int32_t abs_reference_axle_step(abs_reference_axle_state_t *state,
                                const abs_reference_axle_config_t *config,
                                abs_reference_speed_state_t *reference,
                                const abs_reference_speed_config_t *reference_config,
                                const abs_fw_calibration_t *cal, const uint16_t *wheels_raw,
                                int active, int rear_controlled, int32_t slip_target_q15,
                                int32_t elapsed_ticks)
{
    int32_t n = abs_sat_range_i32(elapsed_ticks, 1, ABS_REF_ELAPSED_TICKS_MAX);
    int32_t speed = -1;
    int risen;
    if (!active) {
        state->phase = ABS_REF_AXLE_IDLE;
        if (reference->state == ABS_REF_STATE_WHEELS) {
            /* A stop to come starts from the offset the free-rolling observer has learned, or,
             * if it has not rolled long enough to, from one nothing has measured. */
            state->drift_mm_s2 = (uint16_t)(reference->free_ticks >= config->learned_ticks
                                                ? cal->ref_probe_drift_floor_mm_s2
                                                : prior_mm_s2(cal));
        }
        state->idle_ticks = abs_add_u16(state->idle_ticks, n);
        return abs_reference_speed_mm_s(reference);
    }
    if (state->phase == ABS_REF_AXLE_IDLE) {
        state->idle_ticks = abs_add_u16(state->idle_ticks, n);
        if (rear_controlled && state->idle_ticks >= config->interval_ticks
            && abs_reference_speed_mm_s(reference) >= cal->ref_probe_min_speed_mm_s
            && abs_reference_axle_due(state, config, reference, cal, slip_target_q15)) {
            state->phase = ABS_REF_AXLE_RELEASE;
            state->elapsed_ticks = 0;
            state->since_peak_ticks = 0;
            state->peak_mm_s = 0;
        }
        return abs_reference_speed_mm_s(reference);
    }
    state->elapsed_ticks = abs_add_u16(state->elapsed_ticks, n);
    if (wheels_raw != 0) {
        int32_t since = (int32_t)abs_add_u16(state->since_peak_ticks, n);
        int32_t gain_on = state->peak_mm_s;
        speed = (abs_wheel_speed_mm_s(wheels_raw[RL], cal->wheel_radius_mm)
                 + abs_wheel_speed_mm_s(wheels_raw[RR], cal->wheel_radius_mm)) >> 1;
        if (((int32_t)state->elapsed_ticks - since) < config->rise_ticks) {
            /* A peak from before the release acted: the speed to gain on, moved on with the
             * car (a freed wheel gains on it, a held one follows it down at its slip). */
            gain_on += (int32_t)abs_rshift_round_i64(
                (int64_t)reference->accel_eff_mm_s2 * since * reference_config->dt_q24, 24);
        }
        if (speed > gain_on) {
            state->peak_mm_s = speed;
            state->since_peak_ticks = 0;
        } else {
            state->since_peak_ticks = abs_add_u16(state->since_peak_ticks, n);
        }
    } else {
        state->since_peak_ticks = abs_add_u16(state->since_peak_ticks, n);
    }
    risen = (int32_t)state->elapsed_ticks - state->since_peak_ticks >= config->rise_ticks;
    if (risen && state->since_peak_ticks >= config->settle_ticks) {
        int32_t moved = (int32_t)abs_rshift_round_i64(
            (int64_t)reference->accel_eff_mm_s2 * state->since_peak_ticks
                * reference_config->dt_q24, 24);
        /* The axle's speed now, once settled: a released wheel on a relaxing tyre overshoots
         * the car's speed before it follows it, so the peak itself reads high. Without this
         * tick's speeds, the peak moved on. */
        int32_t settled = speed >= 0 ? speed : state->peak_mm_s + moved;
        int32_t measured = settled > 0 ? settled : 0;
        int32_t residual = abs_reference_speed_remeasure(reference, reference_config, cal,
                                                         measured);
        int32_t rate = residual < 0 ? -residual : residual;
        if (rate < cal->ref_probe_drift_floor_mm_s2) {
            rate = cal->ref_probe_drift_floor_mm_s2;
        }
        state->drift_mm_s2 = (uint16_t)(rate < U16_MAX ? rate : U16_MAX);
        state->phase = ABS_REF_AXLE_IDLE;
        state->idle_ticks = 0;
        state->count = abs_add_u16(state->count, 1);
        return abs_reference_speed_mm_s(reference);
    }
    if (state->elapsed_ticks >= config->max_ticks) {
        state->phase = ABS_REF_AXLE_IDLE;
        state->idle_ticks = 0;
    }
    return abs_reference_speed_mm_s(reference);
}
