/*
 * abs_fw_supervision.c - the three streams' checks and their qualification (mirror of
 * ecu/four_wheel_supervision.py: StreamMonitor, FourWheelSupervisor).
 */
#include "abs_fw_supervision.h"

#include "abs_codes.h"
#include "abs_q15.h"
#include "abs_supervision.h"

#define U16_MAX 0xFFFF

/* -- StreamMonitor ----------------------------------------------------------------------- */

static void stream_bad(abs_fw_stream_t *s, const abs_calibration_t *cal, int kind, int samples)
{
    int32_t debounce = s->debounce + samples * cal->debounce_increment;
    s->kind = (uint8_t)kind;
    s->debounce = (uint8_t)(debounce < 0xFF ? debounce : 0xFF);
}

static void stream_bad_frame(abs_fw_stream_t *s, const abs_calibration_t *cal, int kind)
{
    stream_bad(s, cal, kind, 1);
    s->bad_frames = (uint8_t)(s->bad_frames < 0xFF ? s->bad_frames + 1 : 0xFF);
}

/* The lost frames, or -1 for a repeated counter (StreamMonitor.counter's None). */
static int stream_counter(abs_fw_stream_t *s, const abs_calibration_t *cal, int counter,
                          int kind)
{
    int lost = 0;
    if (s->last_counter >= 0) {
        int delta = abs_mod16(counter - s->last_counter);
        if (delta == 0 && s->bad_frames == 0) {
            stream_bad(s, cal, kind, 1);
            return -1;
        }
        lost = delta - 1 - s->bad_frames;
        if (lost < 0) {
            lost = 0;
        }
    }
    s->last_counter = (int8_t)counter;
    s->bad_frames = 0;
    return lost;
}

static void stream_good(abs_fw_stream_t *s, const abs_calibration_t *cal)
{
    int32_t debounce = s->debounce - cal->debounce_decrement;
    s->started = 1;
    s->debounce = (uint8_t)(debounce > 0 ? debounce : 0);
}

static void stream_clear(abs_fw_stream_t *s)
{
    s->debounce = 0;
    s->kind = ABS_FAULT_NONE;
}

static void stream_init(abs_fw_stream_t *s)
{
    s->started = 0;
    s->last_counter = -1;
    s->bad_frames = 0;
    s->debounce = 0;
    s->kind = ABS_FAULT_NONE;
}

/* -- the supervisor ---------------------------------------------------------------------- */

void abs_fw_supervisor_init(abs_fw_supervisor_config_t *config,
                            abs_fw_supervisor_state_t *state, const abs_calibration_t *cal,
                            const abs_fw_calibration_t *fw, int32_t tick_us)
{
    int i;
    /* Rounded up (ceil of a non-negative quotient), as the Python's -(-x // d). */
    config->omega_step_raw = (int32_t)(((int64_t)fw->omega_accel_max_rad_s2 * 64 * tick_us
                                        + 999999) / 1000000);
    config->pedal_timeout_ticks = (int32_t)abs_calibration_ticks(
        (int64_t)cal->pedal_timeout_ms * 1000, tick_us);
    config->inertial_timeout_ticks = (int32_t)abs_calibration_ticks(
        (int64_t)fw->inertial_timeout_ms * 1000, tick_us);
    config->recovery_ticks = (int32_t)abs_calibration_ticks((int64_t)cal->recovery_ms * 1000,
                                                            tick_us);
    stream_init(&state->wheels);
    stream_init(&state->inertial);
    stream_init(&state->pedal);
    for (i = 0; i < 4; i++) {
        state->omega_raw[i] = 0;
    }
    state->ticks_since_wheels = 0;
    state->accel_mm_s2 = 0;
    state->yaw_raw = 0;
    state->inertial_seen = 0;
    state->ticks_since_inertial = 0;
    state->inertial_timed_out = 0;
    state->pedal_applied = 0;
    state->front_dnm = 0;
    state->rear_dnm = 0;
    state->ticks_since_pedal = 0;
    state->pedal_timed_out = 0;
    state->good_ticks = 0;
    state->counters = (abs_fw_error_counters_t){0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
}

static void count(abs_fw_supervisor_state_t *state, int kind)
{
    abs_fw_error_counters_t *c = &state->counters;
    if (kind == ABS_FAULT_WHEEL_SPEED_CRC || kind == ABS_FAULT_WHEEL_SPEED_COUNTER
        || kind == ABS_FAULT_WHEEL_SPEED_LENGTH) {
        c->wheel_comm = abs_sat_inc8(c->wheel_comm);
    } else if (kind == ABS_FAULT_WHEEL_SPEED_TIMEOUT) {
        c->wheel_timeouts = abs_sat_inc8(c->wheel_timeouts);
    } else if (kind == ABS_FAULT_WHEEL_SPEED_IMPLAUSIBLE) {
        c->wheel_implausible = abs_sat_inc8(c->wheel_implausible);
    } else if (kind == ABS_FW_FAULT_INERTIAL_CRC || kind == ABS_FW_FAULT_INERTIAL_COUNTER
               || kind == ABS_FW_FAULT_INERTIAL_LENGTH) {
        c->inertial_comm = abs_sat_inc8(c->inertial_comm);
    } else if (kind == ABS_FW_FAULT_INERTIAL_TIMEOUT) {
        c->inertial_timeouts = abs_sat_inc8(c->inertial_timeouts);
    } else if (kind == ABS_FW_FAULT_INERTIAL_IMPLAUSIBLE) {
        c->inertial_implausible = abs_sat_inc8(c->inertial_implausible);
    } else if (kind == ABS_FAULT_PEDAL_TIMEOUT) {
        c->pedal_timeouts = abs_sat_inc8(c->pedal_timeouts);
    } else {
        c->pedal_errors = abs_sat_inc8(c->pedal_errors);
    }
    c->total = abs_sat_inc8(c->total);
}

static void bad(abs_fw_supervisor_state_t *state, abs_fw_stream_t *stream,
                const abs_calibration_t *cal, int kind, int samples, int frame)
{
    int i;
    for (i = 0; i < samples; i++) {
        count(state, kind);
    }
    if (frame) {
        stream_bad_frame(stream, cal, kind);
    } else {
        stream_bad(stream, cal, kind, samples);
    }
    state->good_ticks = 0;
}

static int rx_kind(int rx, int crc, int length, int range)
{
    return rx == ABS_RX_CRC ? crc : (rx == ABS_RX_LENGTH ? length : range);
}

int abs_fw_qualified_fault(const abs_fw_supervisor_state_t *state,
                           const abs_fw_supervisor_config_t *config,
                           const abs_calibration_t *cal)
{
    if (state->wheels.debounce >= cal->debounce_limit) {
        return state->wheels.kind;
    }
    if (state->ticks_since_inertial > config->inertial_timeout_ticks) {
        return ABS_FW_FAULT_INERTIAL_TIMEOUT;
    }
    if (state->inertial.debounce >= cal->debounce_limit) {
        return state->inertial.kind;
    }
    if (state->ticks_since_pedal > config->pedal_timeout_ticks) {
        return ABS_FAULT_PEDAL_TIMEOUT;
    }
    if (state->pedal.debounce >= cal->debounce_limit) {
        return state->pedal.kind;
    }
    return ABS_FAULT_NONE;
}

void abs_fw_clear_qualification(abs_fw_supervisor_state_t *state)
{
    stream_clear(&state->wheels);
    stream_clear(&state->inertial);
    stream_clear(&state->pedal);
}

/*
 * One WheelSpeeds4W frame; whether its values were accepted (wheel_sample).
 *
 * Scaling and overflow: n <= 65535 x step <= 2^14 < 2^31 (int32).
 */
int abs_fw_wheel_sample(abs_fw_supervisor_state_t *state, const abs_fw_supervisor_config_t *config,
                        const abs_calibration_t *cal, const abs_fw_calibration_t *fw,
                        const abs_fw_wheel_speeds_sample_t *sample)
{
    int lost;
    int i;
    if (state->ticks_since_wheels < U16_MAX) {
        state->ticks_since_wheels++;
    }
    if (sample->rx != ABS_RX_OK) {
        bad(state, &state->wheels, cal,
            rx_kind(sample->rx, ABS_FAULT_WHEEL_SPEED_CRC, ABS_FAULT_WHEEL_SPEED_LENGTH,
                    ABS_FAULT_WHEEL_SPEED_IMPLAUSIBLE), 1, 1);
        return 0;
    }
    lost = stream_counter(&state->wheels, cal, sample->counter, ABS_FAULT_WHEEL_SPEED_COUNTER);
    if (lost < 0) {
        count(state, ABS_FAULT_WHEEL_SPEED_COUNTER);
        state->good_ticks = 0;
        return 0;
    }
    if (lost) {
        bad(state, &state->wheels, cal, ABS_FAULT_WHEEL_SPEED_COUNTER, lost, 0);
    }
    if (state->wheels.started) {
        int32_t allowed = state->ticks_since_wheels * config->omega_step_raw + fw->omega_noise_raw;
        for (i = 0; i < 4; i++) {
            int32_t step = (int32_t)sample->omega_raw[i] - state->omega_raw[i];
            if ((step < 0 ? -step : step) > allowed) {
                bad(state, &state->wheels, cal, ABS_FAULT_WHEEL_SPEED_IMPLAUSIBLE, 1, 0);
                return 0;
            }
        }
    }
    for (i = 0; i < 4; i++) {
        state->omega_raw[i] = sample->omega_raw[i];
    }
    state->ticks_since_wheels = 0;
    if (lost) {
        state->wheels.started = 1;
    } else {
        stream_good(&state->wheels, cal);
    }
    return 1;
}

int abs_fw_wheel_timeout(abs_fw_supervisor_state_t *state, const abs_calibration_t *cal)
{
    if (!state->wheels.started) {
        return 0;
    }
    count(state, ABS_FAULT_WHEEL_SPEED_TIMEOUT);
    state->wheels.kind = ABS_FAULT_WHEEL_SPEED_TIMEOUT;
    state->wheels.debounce = (uint8_t)cal->debounce_limit;
    state->wheels.last_counter = -1;
    state->good_ticks = 0;
    return 1;
}

int abs_fw_inertial_sample(abs_fw_supervisor_state_t *state, const abs_calibration_t *cal,
                           const abs_fw_calibration_t *fw, const abs_fw_inertial_sample_t *sample)
{
    int lost;
    int32_t step;
    if (sample->rx != ABS_RX_OK) {
        bad(state, &state->inertial, cal,
            rx_kind(sample->rx, ABS_FW_FAULT_INERTIAL_CRC, ABS_FW_FAULT_INERTIAL_LENGTH,
                    ABS_FW_FAULT_INERTIAL_IMPLAUSIBLE), 1, 1);
        return 0;
    }
    lost = stream_counter(&state->inertial, cal, sample->counter, ABS_FW_FAULT_INERTIAL_COUNTER);
    if (lost < 0) {
        count(state, ABS_FW_FAULT_INERTIAL_COUNTER);
        state->good_ticks = 0;
        return 0;
    }
    if (lost) {
        bad(state, &state->inertial, cal, ABS_FW_FAULT_INERTIAL_COUNTER, lost, 0);
    }
    step = sample->accel_mm_s2 - state->accel_mm_s2;
    if ((sample->accel_mm_s2 < 0 ? -sample->accel_mm_s2 : sample->accel_mm_s2)
            > fw->accel_limit_mm_s2
        || (sample->yaw_raw < 0 ? -sample->yaw_raw : sample->yaw_raw) > fw->yaw_rate_limit_raw
        || (state->inertial_seen && (step < 0 ? -step : step) > fw->accel_step_max_mm_s2)) {
        bad(state, &state->inertial, cal, ABS_FW_FAULT_INERTIAL_IMPLAUSIBLE, 1, 0);
        return 0;
    }
    state->accel_mm_s2 = (int16_t)sample->accel_mm_s2;
    state->yaw_raw = (int16_t)sample->yaw_raw;
    state->inertial_seen = 1;
    state->ticks_since_inertial = 0;
    state->inertial_timed_out = 0;
    if (lost) {
        state->inertial.started = 1;
    } else {
        stream_good(&state->inertial, cal);
    }
    return 1;
}

int abs_fw_pedal_sample(abs_fw_supervisor_state_t *state, const abs_calibration_t *cal,
                        const abs_fw_pedal_sample_t *sample)
{
    int lost;
    int32_t demand;
    if (sample->rx != ABS_RX_OK) {
        bad(state, &state->pedal, cal,
            rx_kind(sample->rx, ABS_FAULT_PEDAL_CRC, ABS_FAULT_PEDAL_LENGTH,
                    ABS_FAULT_PEDAL_IMPLAUSIBLE), 1, 1);
        return 0;
    }
    lost = stream_counter(&state->pedal, cal, sample->counter, ABS_FAULT_PEDAL_COUNTER);
    if (lost != 0) {
        /* The quarter car's rule: the pedal's counter must advance by exactly 1. */
        if (lost < 0) {
            count(state, ABS_FAULT_PEDAL_COUNTER);
            state->good_ticks = 0;
        } else {
            bad(state, &state->pedal, cal, ABS_FAULT_PEDAL_COUNTER, 1, 0);
        }
        return 0;
    }
    demand = sample->front_dnm > sample->rear_dnm ? sample->front_dnm : sample->rear_dnm;
    if ((sample->applied == 0 && demand > cal->pedal_implausible_dnm)
        || (sample->applied == 1 && demand == 0)) {
        bad(state, &state->pedal, cal, ABS_FAULT_PEDAL_IMPLAUSIBLE, 1, 0);
        return 0;
    }
    state->pedal_applied = sample->applied;
    state->front_dnm = sample->front_dnm;
    state->rear_dnm = sample->rear_dnm;
    state->ticks_since_pedal = 0;
    state->pedal_timed_out = 0;
    stream_good(&state->pedal, cal);
    return 1;
}

void abs_fw_supervisor_tick(abs_fw_supervisor_state_t *state,
                            const abs_fw_supervisor_config_t *config, int wheels_accepted)
{
    int timed_out = 0;
    if (state->ticks_since_pedal < U16_MAX) {
        state->ticks_since_pedal++;
    }
    if (state->ticks_since_pedal > config->pedal_timeout_ticks) {
        timed_out = 1;
        if (!state->pedal_timed_out) {
            state->pedal_timed_out = 1;
            count(state, ABS_FAULT_PEDAL_TIMEOUT);
        }
    }
    if (state->ticks_since_inertial < U16_MAX) {
        state->ticks_since_inertial++;
    }
    if (state->ticks_since_inertial > config->inertial_timeout_ticks) {
        timed_out = 1;
        if (!state->inertial_timed_out) {
            state->inertial_timed_out = 1;
            count(state, ABS_FW_FAULT_INERTIAL_TIMEOUT);
        }
    }
    if (timed_out || !wheels_accepted) {
        state->good_ticks = 0;
    } else if (state->pedal.debounce == 0 && state->inertial.debounce == 0
               && state->good_ticks < U16_MAX) {
        state->good_ticks++;
    }
}
