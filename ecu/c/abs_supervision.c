/*
 * abs_supervision.c - wheel-speed and pedal supervision with debounced qualification
 * (mirror of ecu/supervision.py, function by function).
 */
#include "abs_supervision.h"

#include <string.h>

#include "abs_codes.h"
#include "abs_q15.h"

#define U16_MAX 0xFFFF

/*
 * Saturating uint8 increment (supervision.py sat_inc8 with by = 1).
 *
 * Scaling and overflow: uint8 in and out, widened to int before the +1; stops at 255.
 */
uint8_t abs_sat_inc8(uint8_t value)
{
    int32_t total = (int32_t)value + 1;
    return (uint8_t)(total > ABS_ERROR_COUNTER_MAX ? ABS_ERROR_COUNTER_MAX : total);
}

/*
 * Derive the per-tick constants and clear the state (InputSupervisor.__init__).
 *
 * Returns 0, or -1 if a derived step does not fit its int32 (outside the C core's domain).
 *
 * Scaling and overflow: the per-tick steps are rounded up, ceil(a * tick / d) with a <= 2^30
 * and tick <= 10^4: products < 2^44 in int64; Python's -(-x // d) on positive x is
 * (x + d - 1) / d.  Durations: ms * 1000 < 2^40, int64 (abs_calibration_ticks).
 */
int abs_supervisor_init(abs_supervisor_config_t *config, abs_supervisor_state_t *state,
                        const abs_calibration_t *cal, int32_t tick_us)
{
    int64_t omega_step = ((int64_t)cal->omega_accel_max_rad_s2 * tick_us + 999) / 1000;
    int64_t v_step = ((int64_t)cal->vehicle_accel_max_mm_s2 * tick_us + 999999) / 1000000;
    int64_t pedal_timeout = abs_calibration_ticks((int64_t)cal->pedal_timeout_ms * 1000, tick_us);
    int64_t recovery = abs_calibration_ticks((int64_t)cal->recovery_ms * 1000, tick_us);
    if (omega_step > ABS_Q31_MAX || v_step > ABS_Q31_MAX) {
        return -1;
    }
    config->omega_step_mrad_s = (int32_t)omega_step;
    config->v_step_mm_s = (int32_t)v_step;
    config->pedal_timeout_ticks = (int32_t)(pedal_timeout > U16_MAX ? U16_MAX : pedal_timeout);
    config->recovery_ticks = (int32_t)(recovery > U16_MAX + 1 ? U16_MAX + 1 : recovery);
    memset(state, 0, sizeof *state);
    state->wheel_last_counter = -1;
    state->pedal_last_counter = -1;
    state->wheel_kind = ABS_FAULT_NONE;
    state->pedal_kind = ABS_FAULT_NONE;
    return 0;
}

/*
 * The fault that is qualified now (wheel speed before pedal), ABS_FAULT_NONE if none.
 *
 * Scaling and overflow: comparisons of uint8/uint16 state with int32 limits; no arithmetic.
 */
int abs_supervisor_qualified_fault(const abs_supervisor_state_t *state,
                                   const abs_supervisor_config_t *config,
                                   const abs_calibration_t *cal)
{
    if ((int32_t)state->wheel_debounce >= cal->debounce_limit) {
        return state->wheel_kind;
    }
    if ((int32_t)state->ticks_since_pedal > config->pedal_timeout_ticks) {
        return ABS_FAULT_PEDAL_TIMEOUT;
    }
    if ((int32_t)state->pedal_debounce >= cal->debounce_limit) {
        return state->pedal_kind;
    }
    return ABS_FAULT_NONE;
}

/* Forget qualified faults (on recovery), so one new bad sample does not re-trip. */
void abs_supervisor_clear_qualification(abs_supervisor_state_t *state)
{
    state->wheel_debounce = 0;
    state->pedal_debounce = 0;
    state->wheel_kind = ABS_FAULT_NONE;
    state->pedal_kind = ABS_FAULT_NONE;
}

/* Count one input error of a kind, and the total (InputSupervisor._count). */
static void count_error(abs_supervisor_state_t *state, int kind)
{
    abs_error_counters_t *c = &state->counters;
    switch (kind) {
    case ABS_FAULT_WHEEL_SPEED_CRC:
        c->wheel_speed_crc = abs_sat_inc8(c->wheel_speed_crc);
        break;
    case ABS_FAULT_WHEEL_SPEED_COUNTER:
        c->wheel_speed_counter = abs_sat_inc8(c->wheel_speed_counter);
        break;
    case ABS_FAULT_WHEEL_SPEED_LENGTH:
        c->wheel_speed_length = abs_sat_inc8(c->wheel_speed_length);
        break;
    case ABS_FAULT_WHEEL_SPEED_TIMEOUT:
        c->wheel_speed_timeouts = abs_sat_inc8(c->wheel_speed_timeouts);
        break;
    case ABS_FAULT_WHEEL_SPEED_IMPLAUSIBLE:
        c->wheel_speed_implausible = abs_sat_inc8(c->wheel_speed_implausible);
        break;
    case ABS_FAULT_PEDAL_TIMEOUT:
        c->pedal_timeouts = abs_sat_inc8(c->pedal_timeouts);
        break;
    default:
        c->pedal_errors = abs_sat_inc8(c->pedal_errors);
        break;
    }
    c->total = abs_sat_inc8(c->total);
}

/*
 * A bad wheel-speed sample, weighing `samples` ticks (InputSupervisor._wheel_bad).
 *
 * Scaling and overflow: samples <= 15 (a counter gap) times debounce_increment <= 2^30: int64,
 * then min(255, .) back into the uint8.
 */
static void wheel_bad(abs_supervisor_state_t *state, const abs_calibration_t *cal, int kind,
                      int32_t samples)
{
    int64_t debounce;
    count_error(state, kind);
    state->wheel_kind = (uint8_t)kind;
    debounce = (int64_t)state->wheel_debounce + (int64_t)samples * cal->debounce_increment;
    state->wheel_debounce = (uint8_t)(debounce > 0xFF ? 0xFF : debounce);
    state->good_ticks = 0;
}

/*
 * Plausibility of a new (omega, v) against the last accepted sample, n ticks ago.
 *
 * Scaling and overflow: r * omega <= 2047 * 10^6 < 2^31; (v + v/4 + margin) * 1000 with
 * margin <= 2^30: < 2^41, int64.  Rate limits n * step + noise with n <= 65535 and
 * step, noise < 2^31: < 2^48, int64.  v >> 2 acts on a non-negative value.
 */
static int plausible(const abs_supervisor_state_t *state, const abs_supervisor_config_t *config,
                     const abs_calibration_t *cal, int64_t omega, int64_t v, int64_t n)
{
    int64_t d_omega;
    int64_t d_v;
    if ((int64_t)cal->wheel_radius_mm * omega > (v + (v >> 2) + cal->wheel_overspeed_mm_s) * 1000) {
        return 0;
    }
    if (!state->wheel_started) {
        return 1;
    }
    d_omega = abs_abs_i64(omega - (int64_t)state->omega_mrad_s);
    d_v = abs_abs_i64(v - (int64_t)state->v_mm_s);
    return d_omega <= n * config->omega_step_mrad_s + cal->omega_noise_mrad_s
        && d_v <= n * config->v_step_mm_s + cal->vehicle_noise_mm_s;
}

static int wheel_rx_fault(int rx)
{
    if (rx == ABS_RX_CRC) {
        return ABS_FAULT_WHEEL_SPEED_CRC;
    }
    if (rx == ABS_RX_LENGTH) {
        return ABS_FAULT_WHEEL_SPEED_LENGTH;
    }
    return ABS_FAULT_WHEEL_SPEED_IMPLAUSIBLE; /* ABS_RX_RANGE */
}

/*
 * Check one WheelSpeed frame; returns whether its values were accepted
 * (InputSupervisor.wheel_sample).
 *
 * Scaling and overflow: the counter difference may be negative: abs_mod16 is Python's
 * flooring ``% 16``; lost = delta - 1 - bad_frames within [-256, 14].  See plausible().
 */
int abs_supervisor_wheel_sample(abs_supervisor_state_t *state,
                                const abs_supervisor_config_t *config,
                                const abs_calibration_t *cal,
                                const abs_wheel_speed_sample_t *sample)
{
    int32_t lost = 0;
    if (state->ticks_since_accepted < U16_MAX) {
        state->ticks_since_accepted++;
    }
    if (sample->rx != ABS_RX_OK) {
        wheel_bad(state, cal, wheel_rx_fault(sample->rx), 1);
        /* The frame came but its counter is unusable: the next good counter will have advanced
         * past it, which is not a lost frame. */
        if (state->wheel_bad_frames < 0xFF) {
            state->wheel_bad_frames++;
        }
        return 0;
    }
    if (state->wheel_last_counter >= 0) {
        int32_t delta = abs_mod16((int32_t)sample->counter - (int32_t)state->wheel_last_counter);
        if (delta == 0 && state->wheel_bad_frames == 0) {
            wheel_bad(state, cal, ABS_FAULT_WHEEL_SPEED_COUNTER, 1);
            return 0;
        }
        lost = delta - 1 - (int32_t)state->wheel_bad_frames;
        if (lost < 0) {
            lost = 0;
        }
    }
    state->wheel_last_counter = sample->counter;
    state->wheel_bad_frames = 0;
    if (lost != 0) {
        /* The frame itself is fresh and intact: count the gap, then judge its values. */
        wheel_bad(state, cal, ABS_FAULT_WHEEL_SPEED_COUNTER, lost);
    }
    if (!plausible(state, config, cal, sample->omega_mrad_s, sample->v_mm_s,
                   state->ticks_since_accepted)) {
        wheel_bad(state, cal, ABS_FAULT_WHEEL_SPEED_IMPLAUSIBLE, 1);
        return 0;
    }
    state->wheel_started = 1;
    state->omega_mrad_s = sample->omega_mrad_s;
    state->v_mm_s = sample->v_mm_s;
    state->ticks_since_accepted = 0;
    if (lost == 0) {
        int32_t debounce = (int32_t)state->wheel_debounce - cal->debounce_decrement;
        state->wheel_debounce = (uint8_t)(debounce < 0 ? 0 : debounce);
    }
    return 1;
}

/*
 * The node's watchdog saw no WheelSpeed for its timeout; returns whether that faults
 * (InputSupervisor.wheel_timeout).  Not before the first frame (AUTOSAR's NODATA).
 *
 * Scaling and overflow: debounce_limit <= 255 (abs_core_init's domain) fits the uint8.
 */
int abs_supervisor_wheel_timeout(abs_supervisor_state_t *state, const abs_calibration_t *cal)
{
    if (!state->wheel_started) {
        return 0;
    }
    count_error(state, ABS_FAULT_WHEEL_SPEED_TIMEOUT);
    state->wheel_kind = ABS_FAULT_WHEEL_SPEED_TIMEOUT;
    state->wheel_debounce = (uint8_t)cal->debounce_limit;
    state->good_ticks = 0;
    state->wheel_last_counter = -1; /* the next frame starts a new counter sequence */
    return 1;
}

/*
 * A bad pedal sample (InputSupervisor._pedal_bad).
 *
 * Scaling and overflow: debounce + increment (<= 2^30) in int64, min(255, .).
 */
static void pedal_bad(abs_supervisor_state_t *state, const abs_calibration_t *cal, int kind)
{
    int64_t debounce;
    count_error(state, kind);
    state->pedal_kind = (uint8_t)kind;
    debounce = (int64_t)state->pedal_debounce + cal->debounce_increment;
    state->pedal_debounce = (uint8_t)(debounce > 0xFF ? 0xFF : debounce);
    state->good_ticks = 0;
}

/*
 * Check one DriverBrakeDemand frame; returns whether its values were accepted
 * (InputSupervisor.pedal_sample).
 *
 * Scaling and overflow: the counter difference and the advance past a rejected frame go
 * through abs_mod16 (Python's ``%``) on values within [-15, 16]; the demand is uint16 against
 * an int32 threshold.
 */
int abs_supervisor_pedal_sample(abs_supervisor_state_t *state, const abs_calibration_t *cal,
                                const abs_pedal_sample_t *sample)
{
    int32_t last;
    int inconsistent;
    int32_t debounce;
    if (sample->rx != ABS_RX_OK) {
        int kind = sample->rx == ABS_RX_CRC ? ABS_FAULT_PEDAL_CRC
                 : sample->rx == ABS_RX_LENGTH ? ABS_FAULT_PEDAL_LENGTH
                 : ABS_FAULT_PEDAL_IMPLAUSIBLE;
        pedal_bad(state, cal, kind);
        /* The frame came but its counter is not used: take it as the next one, so that the
         * good frame after it is not judged a lost frame as well (supervision.py). */
        if (state->pedal_last_counter >= 0) {
            state->pedal_last_counter = (int8_t)abs_mod16((int32_t)state->pedal_last_counter + 1);
        }
        return 0;
    }
    last = state->pedal_last_counter;
    state->pedal_last_counter = sample->counter;
    if (last >= 0 && abs_mod16((int32_t)sample->counter - last) != 1) {
        pedal_bad(state, cal, ABS_FAULT_PEDAL_COUNTER);
        return 0;
    }
    inconsistent = (sample->applied == 0 && (int32_t)sample->demand_dnm > cal->pedal_implausible_dnm)
        || (sample->applied == 1 && sample->demand_dnm == 0);
    if (inconsistent) {
        pedal_bad(state, cal, ABS_FAULT_PEDAL_IMPLAUSIBLE);
        return 0;
    }
    state->pedal_applied = sample->applied;
    state->pedal_demand_dnm = sample->demand_dnm;
    state->pedal_seen = 1;
    state->ticks_since_pedal = 0;
    state->pedal_timed_out = 0; /* a new silence is a new timeout episode */
    debounce = (int32_t)state->pedal_debounce - cal->debounce_decrement;
    state->pedal_debounce = (uint8_t)(debounce < 0 ? 0 : debounce);
    return 1;
}

/*
 * Book-keeping of one control tick: pedal timeout and the valid-input streak
 * (InputSupervisor.tick).
 *
 * Scaling and overflow: uint16 counters, each incremented only below 65535.
 */
void abs_supervisor_tick(abs_supervisor_state_t *state, const abs_supervisor_config_t *config,
                         int wheel_accepted)
{
    int timed_out;
    if (state->ticks_since_pedal < U16_MAX) {
        state->ticks_since_pedal++;
    }
    timed_out = (int32_t)state->ticks_since_pedal > config->pedal_timeout_ticks;
    if (timed_out && !state->pedal_timed_out) {
        state->pedal_timed_out = 1;
        count_error(state, ABS_FAULT_PEDAL_TIMEOUT);
    }
    if (timed_out) {
        state->good_ticks = 0;
    } else if (wheel_accepted && state->pedal_debounce == 0 && state->good_ticks < U16_MAX) {
        state->good_ticks++;
    } else if (!wheel_accepted) {
        state->good_ticks = 0;
    }
}
