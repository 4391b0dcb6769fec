/*
 * abs_quarter_car.c - the quarter car's ECU side: one channel, the vehicle speed measured, the
 * first build (mirror of ecu/quarter_car_ecu.py; its module docstring describes the car).
 */
#include "abs_app.h"

#include <stddef.h>

#include "abs_codes.h"
#include "abs_dbc.h"
#include "abs_dbc_contract_gen.h"
#include "abs_q15.h"

/* The adaptive slip target (quarter_car_ecu.py SLIP_TARGET_*). */
#define SLIP_TARGET_VOTES 3
#define SLIP_TARGET_SETTLE_WINDOWS 10
#define SLIP_TARGET_RATE_Q15_PER_MS 100

/*
 * The streams: WheelSpeed (omega, v) and DriverBrakeDemand (applied, demand)
 * (quarter_car_ecu.py quarter_car_streams).  Returns 0, or -1 if a per-tick step does not fit
 * its int32.
 *
 * Scaling and overflow: the per-tick steps are rounded up, ceil(a * tick / d) with a <= 2^30
 * and tick <= 10^4: products < 2^44 in int64; Python's -(-x // d) on positive x is
 * (x + d - 1) / d.  Durations: ms * 1000 < 2^40, int64 (abs_calibration_ticks).
 */
static int quarter_car_streams(abs_supervisor_config_t *config, const abs_calibration_t *cal,
                               int32_t tick_us)
{
    abs_stream_config_t *wheel = &config->streams[0];
    abs_stream_config_t *pedal = &config->streams[1];
    int64_t omega_step = ((int64_t)cal->omega_accel_max_rad_s2 * tick_us + 999) / 1000;
    int64_t v_step = ((int64_t)cal->vehicle_accel_max_mm_s2 * tick_us + 999999) / 1000000;
    int64_t pedal_timeout = abs_calibration_ticks((int64_t)cal->pedal_timeout_ms * 1000, tick_us);
    if (omega_step > ABS_Q31_MAX || v_step > ABS_Q31_MAX) {
        return -1;
    }
    wheel->check_kind = ABS_CHECK_WHEEL_SPEED;
    wheel->counter_rule = ABS_COUNTER_GAP_COUNTED_ONCE;
    wheel->timeout_ticks = ABS_NO_TIMEOUT;
    wheel->check.wheel_speed.count = 2;
    wheel->check.wheel_speed.step[0] = (int32_t)omega_step;
    wheel->check.wheel_speed.step[1] = (int32_t)v_step;
    wheel->check.wheel_speed.noise[0] = cal->omega_noise_mrad_s;
    wheel->check.wheel_speed.noise[1] = cal->vehicle_noise_mm_s;
    wheel->check.wheel_speed.overspeed_radius_mm = cal->wheel_radius_mm;
    wheel->check.wheel_speed.overspeed_margin_mm_s = cal->wheel_overspeed_mm_s;
    wheel->faults = (abs_stream_faults_t)ABS_DBC_FAULT_CODE_WHEEL_SPEED_FAULTS;
    pedal->check_kind = ABS_CHECK_PEDAL;
    pedal->counter_rule = ABS_COUNTER_STEP_OF_ONE;
    /* Clamped to 65535: ticks_since never exceeds it. */
    pedal->timeout_ticks = (int32_t)(pedal_timeout > 0xFFFF ? 0xFFFF : pedal_timeout);
    pedal->check.pedal.demands = 1;
    pedal->check.pedal.implausible_dnm = cal->pedal_implausible_dnm;
    pedal->faults = (abs_stream_faults_t)ABS_DBC_FAULT_CODE_PEDAL_FAULTS;
    return 0;
}

/* QuarterCarChannels.parts: one corner, one channel, measured speed, the first build, the
 * vehicle friction's votes (with the four-wheel calibration's classes when adaptive). */
static int quarter_car_parts(abs_core_t *core, const abs_core_calibrations_t *cals,
                             const abs_core_options_t *options)
{
    abs_core_config_t *cfg = &core->config;
    const abs_calibration_t *cal = cals->cal[0];
    abs_slip_target_config_t *targets = &cfg->targets;
    if (quarter_car_streams(&cfg->supervisor, cal, options->tick_us) != 0) {
        return ABS_INIT_SUPERVISOR;
    }
    cfg->corners = 1;
    cfg->channels = 1;
    cfg->channel_wheel_count[0] = 1;
    cfg->pedal_stream = 1;
    cfg->corner_demands[0] = 1;
    cfg->speed_api = &abs_speed_measured;
    cfg->entry_api = &abs_entry_first_build;
    cfg->observer_api = &abs_observer_friction_votes;
    abs_first_build_config(&cfg->first_build, cal, options->tick_us);
    core->state.entry.first_build[0].ticks = ABS_FIRST_BUILD_DONE; /* not active */
    targets->default_q15 = cal->slip_target_q15;
    targets->rate_q15_per_tick = 1;
    targets->votes_needed = 1;
    if (options->adaptive == 1) {
        int32_t rate = SLIP_TARGET_RATE_Q15_PER_MS * options->tick_us / 1000;
        if (cals->fw == NULL) {
            return ABS_INIT_OPTIONS;
        }
        targets->classes = cals->fw->classes;
        targets->rate_q15_per_tick = rate < 1 ? 1 : rate;
        targets->votes_needed = SLIP_TARGET_VOTES;
        targets->settle_windows = SLIP_TARGET_SETTLE_WINDOWS;
        targets->adaptive = 1;
        cfg->votes_band_q15 = cals->fw->wheel_friction_band_q15;
    }
    return ABS_INIT_OK;
}

/* -- frames in -------------------------------------------------------------------------------- */

/* Every signal's generated range check, as the codec checks every signal.  The CRC's and the
 * counter's cannot fail: their DBC ranges cover their fields (8 bits 0..255, 4 bits 0..15),
 * so those two "out of range" branches are unreachable (tools/firmware/ccoverage.py
 * UNREACHABLE); the values stay 0 unless the frame is in range (the Python sample's). */
static int quarter_car_unpack_wheel_speed(const uint8_t *data, uint32_t length, int32_t values[])
{
    struct abs_dbc_wheel_speed_t ws;
    (void)abs_dbc_wheel_speed_unpack(&ws, data, length);
    if (!(abs_dbc_wheel_speed_wheel_speed_crc_is_in_range(ws.wheel_speed_crc)
          && abs_dbc_wheel_speed_wheel_speed_counter_is_in_range(ws.wheel_speed_counter)
          && abs_dbc_wheel_speed_wheel_angular_speed_is_in_range(ws.wheel_angular_speed)
          && abs_dbc_wheel_speed_vehicle_speed_is_in_range(ws.vehicle_speed))) {
        return ABS_RX_RANGE;
    }
    values[0] = (int32_t)ws.wheel_angular_speed;
    values[1] = (int32_t)ws.vehicle_speed;
    return ABS_RX_OK;
}

/* Values exist for OK and out-of-range frames (the supervision judges them). */
static int quarter_car_unpack_pedal(const uint8_t *data, uint32_t length, int32_t values[])
{
    struct abs_dbc_driver_brake_demand_t pedal;
    (void)abs_dbc_driver_brake_demand_unpack(&pedal, data, length);
    values[0] = pedal.pedal_applied;
    values[1] = pedal.pedal_torque_demand;
    /* As for WheelSpeed, the CRC's, the counter's and PedalApplied's checks cannot fail (DBC
     * ranges 0..255, 0..15 and 0..1 cover their 8-, 4- and 1-bit fields); only
     * PedalTorqueDemand (16 bits, 0..40000) can be out of range (ccoverage UNREACHABLE). */
    if (!(abs_dbc_driver_brake_demand_driver_brake_demand_crc_is_in_range(
              pedal.driver_brake_demand_crc)
          && abs_dbc_driver_brake_demand_driver_brake_demand_counter_is_in_range(
              pedal.driver_brake_demand_counter)
          && abs_dbc_driver_brake_demand_pedal_applied_is_in_range(pedal.pedal_applied)
          && abs_dbc_driver_brake_demand_pedal_torque_demand_is_in_range(
              pedal.pedal_torque_demand))) {
        return ABS_RX_RANGE;
    }
    return ABS_RX_OK;
}

/* -- frames out ------------------------------------------------------------------------------- */

static void quarter_car_command(const abs_core_outputs_t *outputs, const int32_t torques_raw[],
                                int32_t counter, abs_frame_t *out)
{
    struct abs_dbc_brake_torque_cmd_t cmd;
    cmd.brake_torque_cmd_crc = 0;
    cmd.brake_torque_cmd_counter = (uint8_t)counter;
    cmd.abs_active = outputs->active_mask;
    cmd.torque_request = (uint16_t)torques_raw[0];
    out->id = ABS_DBC_BRAKE_TORQUE_CMD_FRAME_ID;
    out->len = ABS_DBC_BRAKE_TORQUE_CMD_LENGTH;
    (void)abs_dbc_brake_torque_cmd_pack(out->data, &cmd, ABS_FRAME_MAX_LEN);
}

/*
 * mu (Q14) in the DBC's FrictionEstimate raw unit, rounded and clamped (_Status.friction_raw).
 *
 * Scaling and overflow: Q14 (<= 2^15) x 100 < 2^22 (int32), non-negative, rounded right by 14.
 */
static int32_t friction_raw(int32_t friction_q14)
{
    int32_t raw = (friction_q14 * ABS_DBC_FRICTION_ESTIMATE_PER_UNIT + (ABS_MU_Q14_ONE >> 1)) >> 14;
    return abs_sat_range_i32(raw, 0, ABS_DBC_FRICTION_ESTIMATE_RAW_MAX);
}

/* AbsStatus and AbsErrorCounters for the given outputs (_Status). */
static uint32_t quarter_car_status(const abs_core_t *core, const abs_core_outputs_t *outputs,
                                   abs_frame_t out[])
{
    struct abs_dbc_abs_status_t st;
    struct abs_dbc_abs_error_counters_t counters;
    const abs_error_counters_t *c = &outputs->counters;
    (void)core;
    st.abs_state = outputs->state;
    st.surface_class = outputs->vehicle_surface_class;
    st.fault_code = outputs->fault_code;
    st.slip_estimate = (uint16_t)abs_sat_range_i32(outputs->slip_q15[0], 0,
                                                   ABS_DBC_SLIP_ESTIMATE_RAW_MAX);
    st.z0_in_use = (uint16_t)abs_sat_range_i32(outputs->z0_q15, 0, ABS_DBC_Z0_IN_USE_RAW_MAX);
    st.friction_estimate = (uint8_t)friction_raw(outputs->vehicle_mu_q14);
    st.error_count_total = c->total;
    out[0].id = ABS_DBC_ABS_STATUS_FRAME_ID;
    out[0].len = ABS_DBC_ABS_STATUS_LENGTH;
    (void)abs_dbc_abs_status_pack(out[0].data, &st, ABS_FRAME_MAX_LEN);
    counters.wheel_speed_crc_errors = c->streams[0].crc;
    counters.wheel_speed_counter_errors = c->streams[0].counter;
    counters.wheel_speed_length_errors = c->streams[0].length;
    counters.wheel_speed_timeouts = c->streams[0].timeouts;
    counters.wheel_speed_implausible = c->streams[0].implausible;
    counters.pedal_errors = abs_stream_errors(&c->streams[1]);
    counters.pedal_timeouts = c->streams[1].timeouts;
    counters.fault_entries = c->fault_entries;
    out[1].id = ABS_DBC_ABS_ERROR_COUNTERS_FRAME_ID;
    out[1].len = ABS_DBC_ABS_ERROR_COUNTERS_LENGTH;
    (void)abs_dbc_abs_error_counters_pack(out[1].data, &counters, ABS_FRAME_MAX_LEN);
    return 2;
}

const abs_vehicle_t abs_vehicle_quarter_car = {
    .name = "quarter-car",
    .inputs = {
        {.frame_id = ABS_DBC_WHEEL_SPEED_FRAME_ID,
         .length = ABS_DBC_WHEEL_SPEED_LENGTH,
         .data_ids = abs_dbc_wheel_speed_data_ids,
         .unpack = quarter_car_unpack_wheel_speed},
        {.frame_id = ABS_DBC_DRIVER_BRAKE_DEMAND_FRAME_ID,
         .length = ABS_DBC_DRIVER_BRAKE_DEMAND_LENGTH,
         .data_ids = abs_dbc_driver_brake_demand_data_ids,
         .unpack = quarter_car_unpack_pedal},
    },
    .input_count = 2,
    .status_cycle_us = ABS_DBC_ABS_STATUS_CYCLE_US,
    .torque_raw_max = ABS_DBC_TORQUE_REQUEST_RAW_MAX,
    .torque_dnm_per_raw = ABS_DBC_TORQUE_REQUEST_DNM_PER_RAW,
    .command_data_ids = abs_dbc_brake_torque_cmd_data_ids,
    .status_first = 0,
    .core_parts = quarter_car_parts,
    .command = quarter_car_command,
    .status = quarter_car_status,
};
