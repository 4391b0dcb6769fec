/*
 * abs_reference_speed.c - complementary filter of the wheels and the accelerometer, bounded by
 * the fastest wheel and the deceleration limit while braking (mirror of
 * ecu/reference_speed.py).
 */
#include "abs_reference_speed.h"

#include "abs_calibration.h"
#include "abs_q15.h"

#define REF_SPEED_MAX_MM_S (1 << 18)
#define PULLUP_MAX_Q8 INT32_MAX
#define U16_MAX 0xFFFF

/* r*w [mm/s] from 1/64 rad/s (wheel_speed_mm_s): raw (13 bits) x r (11 bits) < 2^24. */
int32_t abs_wheel_speed_mm_s(int32_t raw, int32_t radius_mm)
{
    return (raw * radius_mm + 32) >> 6;
}

/* psi_dot*t/2 [mm/s] from 0.0001 rad/s (yaw_share_mm_s): |product| < 2^26, rounded. */
int32_t abs_yaw_share_mm_s(int32_t yaw_raw, int32_t half_track_mm)
{
    int32_t product = yaw_raw * half_track_mm;
    if (product >= 0) {
        return (product + 5000) / 10000;
    }
    return -((-product + 5000) / 10000);
}

void abs_reference_speed_init(abs_reference_speed_config_t *config,
                              abs_reference_speed_state_t *state,
                              const abs_fw_calibration_t *cal, int32_t tick_us)
{
    config->wheel_gain_q16 = (int32_t)(((int64_t)cal->ref_wheel_gain_1_s * tick_us << 16)
                                       / 1000000);
    config->bias_gain_q16 = (int32_t)(((int64_t)cal->ref_bias_gain_1_s2 * tick_us << 16)
                                      / 1000000);
    config->dt_q24 = (int32_t)(((int64_t)tick_us << 24) / 1000000);
    /* The most the fastest wheel pulls the estimate up per tick: ref_pullup_max x dt, from
       Q24 to Q8 (a shift of 24 - ABS_REF_FRAC_BITS = 16; <= 2^20 x 2^18 < 2^38 before it;
       at least 1). */
    config->pullup_cap_q8 = (int32_t)abs_rshift_round_i64(
        (int64_t)cal->ref_pullup_max_mm_s2 * config->dt_q24, 16U);
    if (config->pullup_cap_q8 < 1) {
        config->pullup_cap_q8 = 1;
    }
    config->age_max_ticks = (int32_t)abs_calibration_ticks((int64_t)cal->ref_age_max_ms * 1000,
                                                           tick_us);
    config->free_delay_ticks = (int32_t)abs_calibration_ticks(
        (int64_t)cal->ref_free_delay_ms * 1000, tick_us);
    config->tick_us = tick_us;
    state->v_q8 = 0;
    state->bias_q8 = 0;
    state->accel_eff_mm_s2 = 0;
    state->pullup_q8 = 0;
    state->age_ticks = 0;
    state->free_ticks = 0;
    state->fix_ticks = 0;
    state->state = ABS_REF_STATE_INVALID;
}

int32_t abs_reference_speed_mm_s(const abs_reference_speed_state_t *state)
{
    return (int32_t)abs_rshift_round_i64(state->v_q8, ABS_REF_FRAC_BITS);
}

/* The mean of the two middle values of four; of fewer, the middle one (the upper middle of
 * two) (_middle_mean): a sum of two < 2^19. */
static int32_t middle_mean(const int32_t speeds[4], int32_t count)
{
    int32_t s[4];
    int32_t i, j;
    for (i = 0; i < count; i++) {
        s[i] = speeds[i];
    }
    for (i = 1; i < count; i++) {
        int32_t x = s[i];
        for (j = i - 1; j >= 0 && s[j] > x; j--) {
            s[j + 1] = s[j];
        }
        s[j + 1] = x;
    }
    return count == 4 ? (s[1] + s[2]) >> 1 : s[count >> 1];
}

uint16_t abs_add_u16(uint16_t x, int32_t n)
{
    int32_t sum = (int32_t)x + n;
    return (uint16_t)(sum < U16_MAX ? sum : U16_MAX);
}

/*
 * One control tick, over the elapsed ticks n (ReferenceSpeedEstimator.step).
 *
 * Scaling and overflow: v_q8 <= 2^26 (int32); accel x dt_q24 x n < 2^15 x 2^18 x 2^4 = 2^37
 * and the corrections
 * error x gain < 2^42 in int64, rounded right by 16; the bias held within +-ref_bias_max * 2^8;
 * the pull-ups since the last measurement saturate at INT32_MAX, the ticks advance by n and
 * saturate at 65535.
 */
int32_t abs_reference_speed_step(abs_reference_speed_state_t *state,
                                 const abs_reference_speed_config_t *config,
                                 const abs_fw_calibration_t *cal, const uint16_t *wheels_raw,
                                 int32_t accel_mm_s2, int32_t yaw_raw, int braking,
                                 int32_t elapsed_ticks, uint32_t ignored)
{
    int32_t n = abs_sat_range_i32(elapsed_ticks, 1, ABS_REF_ELAPSED_TICKS_MAX);
    int32_t speeds[4];
    int32_t count = 0;
    int32_t accel;
    int64_t predicted;
    int free;
    int i;

    state->free_ticks = braking ? 0 : abs_add_u16(state->free_ticks, n);
    if (wheels_raw != 0) {
        int32_t share = abs_yaw_share_mm_s(yaw_raw, cal->half_track_mm);
        for (i = 0; i < 4; i++) {
            int32_t centre;
            if ((ignored >> i) & 1U) {
                continue; /* a degraded sensor (wheel_channels.py) */
            }
            centre = abs_wheel_speed_mm_s(wheels_raw[i], cal->wheel_radius_mm)
                     + (i % 2 == 0 ? share : -share);
            speeds[count++] = centre > 0 ? centre : 0;
        }
    }
    if (state->state == ABS_REF_STATE_INVALID) {
        if (count == 0) {
            return 0;
        }
        state->v_q8 = middle_mean(speeds, count) << ABS_REF_FRAC_BITS;
        state->bias_q8 = 0;
        state->age_ticks = 0;
        state->fix_ticks = 0;
        state->pullup_q8 = 0;
        state->state = ABS_REF_STATE_WHEELS;
        return abs_reference_speed_mm_s(state);
    }
    accel = accel_mm_s2 - (int32_t)abs_rshift_round_i64(state->bias_q8, ABS_REF_FRAC_BITS);
    accel = abs_sat_range_i32(accel, -cal->ref_decel_max_mm_s2, cal->ref_accel_max_mm_s2);
    state->accel_eff_mm_s2 = accel;
    predicted = state->v_q8 + abs_rshift_round_i64((int64_t)accel * config->dt_q24 * n,
                                                   24 - ABS_REF_FRAC_BITS);
    free = state->free_ticks >= config->free_delay_ticks;
    if (free && count != 0) {
        int64_t error = ((int64_t)middle_mean(speeds, count) << ABS_REF_FRAC_BITS) - predicted;
        int64_t bias_max = (int64_t)cal->ref_bias_max_mm_s2 << ABS_REF_FRAC_BITS;
        predicted += abs_rshift_round_i64(error * config->wheel_gain_q16, 16);
        state->bias_q8 = (int32_t)abs_sat_range_i64(
            state->bias_q8 - abs_rshift_round_i64(error * config->bias_gain_q16, 16),
            -bias_max, bias_max);
        state->age_ticks = 0;
        state->fix_ticks = 0;
        state->pullup_q8 = 0;
        state->state = ABS_REF_STATE_WHEELS;
    } else {
        state->fix_ticks = abs_add_u16(state->fix_ticks, n);
        if (count != 0) {
            int32_t fastest = speeds[0];
            int64_t fastest_q8;
            for (i = 1; i < count; i++) {
                if (speeds[i] > fastest) {
                    fastest = speeds[i];
                }
            }
            fastest_q8 = (int64_t)fastest << ABS_REF_FRAC_BITS;
            if (fastest_q8 > predicted) {
                int64_t pullup = abs_rshift_round_i64(fastest_q8 - predicted,
                                                      (unsigned)cal->ref_pullup_shift);
                int64_t cap = (int64_t)config->pullup_cap_q8 * n;
                if (pullup > cap) {
                    pullup = cap;
                }
                int64_t sum = (int64_t)state->pullup_q8 + pullup;
                predicted += pullup;
                state->pullup_q8 = (int32_t)(sum < PULLUP_MAX_Q8 ? sum : PULLUP_MAX_Q8);
            }
            if (fastest_q8 >= predicted - ((int64_t)cal->ref_confirm_mm_s << ABS_REF_FRAC_BITS)) {
                state->age_ticks = 0;
            } else {
                state->age_ticks = abs_add_u16(state->age_ticks, n);
            }
        } else {
            state->age_ticks = abs_add_u16(state->age_ticks, n);
        }
        state->state = state->age_ticks < config->age_max_ticks ? ABS_REF_STATE_FUSED
                                                                : ABS_REF_STATE_EXTRAPOLATED;
    }
    state->v_q8 = (int32_t)abs_sat_range_i64(predicted, 0,
                                             (int64_t)REF_SPEED_MAX_MM_S << ABS_REF_FRAC_BITS);
    return abs_reference_speed_mm_s(state);
}

/*
 * An under-braked wheel measured the car's speed (ReferenceSpeedEstimator.remeasure).
 *
 * Scaling and overflow: the drift d = speed * 2^8 - v_q8 + pull-ups (|d| < 2^32) x 10^6 < 2^52
 * in int64, over fix_ticks x tick_us (>= 1, < 2^30) rounded to nearest (abs_div_round_i64),
 * saturated to +-ref_bias_max * 2^8 (< 2^28) before the share (x <= 2^15 < 2^44, rounded right
 * by 15); the bias saturates to +-ref_bias_max * 2^8, the estimate to [0, 2^26].  Returns the
 * drift rate found that the bias estimate did not take [mm/s^2].
 */
int32_t abs_reference_speed_remeasure(abs_reference_speed_state_t *state,
                                      const abs_reference_speed_config_t *config,
                                      const abs_fw_calibration_t *cal, int32_t speed_mm_s)
{
    int64_t measured_q8, drift_q8, error_q8, step_q8;
    int64_t bias_max = (int64_t)cal->ref_bias_max_mm_s2 << ABS_REF_FRAC_BITS;
    int64_t ticks = state->fix_ticks > 0 ? state->fix_ticks : 1;
    if (state->state == ABS_REF_STATE_INVALID) {
        return 0;
    }
    measured_q8 = (int64_t)abs_sat_range_i32(speed_mm_s, 0, REF_SPEED_MAX_MM_S)
                  << ABS_REF_FRAC_BITS;
    drift_q8 = measured_q8 - state->v_q8 + state->pullup_q8;
    error_q8 = abs_sat_range_i64(abs_div_round_i64(drift_q8 * 1000000, ticks * config->tick_us),
                                 -bias_max, bias_max);
    step_q8 = abs_rshift_round_i64(error_q8 * cal->ref_remeasure_bias_share_q15,
                                   ABS_Q15_FRAC_BITS);
    state->bias_q8 = (int32_t)abs_sat_range_i64(state->bias_q8 - step_q8, -bias_max, bias_max);
    state->v_q8 = (int32_t)measured_q8;
    state->pullup_q8 = 0;
    state->fix_ticks = 0;
    state->age_ticks = 0;
    return (int32_t)abs_rshift_round_i64(error_q8 - step_q8, ABS_REF_FRAC_BITS);
}
