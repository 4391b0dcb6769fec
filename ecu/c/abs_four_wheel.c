/*
 * abs_four_wheel.c - the four-wheel car's ECU side: four wheels, the speed estimated, the
 * pass-through entry (mirror of ecu/four_wheel_ecu.py; its module docstring describes the car).
 */
#include "abs_app.h"

#include <stddef.h>

#include "abs_codes.h"
#include "abs_dbc.h"
#include "abs_dbc_contract_gen.h"
#include "abs_q15.h"

/* The streams, in the order their faults take precedence (four_wheel_ecu.py). */
#define WHEELS 0
#define INERTIAL 1
#define PEDAL 2

/*
 * The streams (four_wheel_ecu.py four_wheel_streams); the wheel speeds judged wheel by wheel,
 * each wheel's axle partner standing in for it (wheel_channels.py).
 *
 * Scaling and overflow: the step is rounded up (ceil of a non-negative quotient, as the
 * Python's -(-x // d)), omega_accel * 64 * tick < 2^48 in int64; durations as
 * abs_calibration_ticks (wheel_heal_ms <= 60000: < 2^36 us in int64).
 */
static void four_wheel_streams(abs_supervisor_config_t *config, const abs_calibration_t *cal,
                               const abs_fw_calibration_t *fw, int32_t tick_us)
{
    abs_stream_config_t *wheels = &config->streams[WHEELS];
    abs_stream_config_t *inertial = &config->streams[INERTIAL];
    abs_stream_config_t *pedal = &config->streams[PEDAL];
    int32_t step = (int32_t)(((int64_t)fw->omega_accel_max_rad_s2 * 64 * tick_us + 999999)
                             / 1000000);
    int32_t i;
    wheels->check_kind = ABS_CHECK_WHEEL_SPEED;
    wheels->counter_rule = ABS_COUNTER_GAP_COUNTED_PER_FRAME;
    wheels->timeout_ticks = ABS_NO_TIMEOUT;
    wheels->check.wheel_speed.count = 4;
    for (i = 0; i < 4; i++) {
        wheels->check.wheel_speed.step[i] = step;
        wheels->check.wheel_speed.noise[i] = fw->omega_noise_raw;
    }
    wheels->faults = (abs_stream_faults_t)ABS_DBC_FAULT_CODE4_W_WHEEL_SPEED_FAULTS;
    inertial->check_kind = ABS_CHECK_INERTIAL;
    inertial->counter_rule = ABS_COUNTER_GAP_COUNTED_PER_FRAME;
    inertial->timeout_ticks = (int32_t)abs_calibration_ticks(
        (int64_t)fw->inertial_timeout_ms * 1000, tick_us);
    inertial->check.inertial.accel_limit_mm_s2 = fw->accel_limit_mm_s2;
    inertial->check.inertial.yaw_rate_limit_raw = fw->yaw_rate_limit_raw;
    inertial->check.inertial.accel_step_max_mm_s2 = fw->accel_step_max_mm_s2;
    inertial->faults = (abs_stream_faults_t)ABS_DBC_FAULT_CODE4_W_INERTIAL_FAULTS;
    pedal->check_kind = ABS_CHECK_PEDAL;
    pedal->counter_rule = ABS_COUNTER_STEP_OF_ONE;
    pedal->timeout_ticks = (int32_t)abs_calibration_ticks((int64_t)cal->pedal_timeout_ms * 1000,
                                                          tick_us);
    pedal->check.pedal.demands = 2;
    pedal->check.pedal.implausible_dnm = cal->pedal_implausible_dnm;
    pedal->faults = (abs_stream_faults_t)ABS_DBC_FAULT_CODE4_W_PEDAL_FAULTS;
    config->wheels.count = 4;
    config->wheels.band_margin_raw = fw->wheel_band_margin_raw;
    config->wheels.heal_ticks = (int32_t)abs_calibration_ticks((int64_t)fw->wheel_heal_ms * 1000,
                                                               tick_us);
    config->wheels.partners[0] = 1;
    config->wheels.partners[1] = 0;
    config->wheels.partners[2] = 3;
    config->wheels.partners[3] = 2;
}

/* FourWheelChannels.parts: four corners, the estimated speed, 4 channels or 3 with the rear
 * axle select-low, the pass-through cycle, each wheel's torque balance, the yaw window. */
static int four_wheel_parts(abs_core_t *core, const abs_core_calibrations_t *cals,
                            const abs_core_options_t *options)
{
    abs_core_config_t *cfg = &core->config;
    abs_core_state_t *s = &core->state;
    const abs_fw_calibration_t *fw = cals->fw;
    const abs_calibration_t *cal = cals->cal[0];
    int32_t tick_us = options->tick_us;
    int32_t rate;
    int32_t i;
    int select_low;
    if (fw == NULL) {
        return ABS_INIT_FOUR_WHEEL;
    }
    for (i = 0; i < ABS_FW_CLASSES; i++) {
        if (fw->classes[i].count < 2 || fw->classes[i].count > ABS_FW_CURVE_POINTS_MAX) {
            return ABS_INIT_FOUR_WHEEL;
        }
    }
    if (fw->ref_pullup_shift < 0 || fw->ref_pullup_shift > 8
        || fw->wheel_friction_lpf_shift < 0 || fw->wheel_friction_lpf_shift > 8) {
        return ABS_INIT_FOUR_WHEEL;
    }
    four_wheel_streams(&cfg->supervisor, cal, fw, tick_us);
    select_low = options->rear_axle < 0 ? fw->rear_select_low == 1 : options->rear_axle == 1;
    cfg->corners = 4;
    cfg->corner_shift = 2;
    cfg->channels = (uint8_t)(select_low ? 3 : 4);
    for (i = 0; i < cfg->channels; i++) {
        cfg->channel_wheels[i][0] = (uint8_t)i;
        cfg->channel_wheel_count[i] = 1;
        cfg->channel_env[i] = (uint8_t)(i < 2 ? 0 : 1);
    }
    if (select_low) {
        cfg->channel_wheels[2][1] = 3;
        cfg->channel_wheel_count[2] = 2;
    }
    for (i = 0; i < 4; i++) {
        cfg->channel_of[i] = (uint8_t)(select_low && i == 3 ? 2 : i);
        cfg->corner_demands[i] = (uint8_t)(i < 2 ? 1 : 2);
    }
    cfg->pedal_stream = PEDAL;
    cfg->inertial_stream = INERTIAL;
    cfg->speed_api = &abs_speed_estimated;
    cfg->entry_api = &abs_entry_pass_through;
    cfg->observer_api = &abs_observer_torque_balance;
    abs_reference_speed_init(&cfg->reference, &s->speed.estimated.reference, fw, tick_us);
    abs_reference_axle_init(&cfg->reference_axle, &s->speed.estimated.axle, fw, tick_us);
    abs_pass_through_init(&cfg->pass_through, fw, cal, tick_us);
    if (abs_torque_balance_init(&cfg->torque_balance, &s->observer.torque_balance, fw,
                                tick_us) != 0) {
        return ABS_INIT_FOUR_WHEEL;
    }
    rate = fw->slip_target_rate_q15_per_ms * tick_us / 1000;
    cfg->targets.classes = fw->classes;
    cfg->targets.default_q15 = cal->slip_target_q15;
    cfg->targets.rate_q15_per_tick = rate < 1 ? 1 : rate;
    cfg->targets.votes_needed = fw->slip_target_votes;
    cfg->targets.adaptive = options->adaptive != 0;
    cfg->targets.guard = 1;
    cfg->targets.trial_windows = fw->slip_guard_trial_windows;
    cfg->targets.margin_q14 = fw->slip_guard_margin_q14;
    cfg->targets.lift_q14 = fw->slip_guard_lift_q14;
    cfg->targets.floor_q15 = fw->slip_guard_floor_q15;
    cfg->targets.road_change_q14 = fw->slip_guard_road_change_q14;
    cfg->targets.rise_q14 = fw->slip_guard_rise_q14;
    cfg->yaw.base_dnm = fw->gma_base_dnm;
    cfg->yaw.rate_q8_per_tick =
        (int32_t)(((int64_t)fw->gma_rate_dnm_per_ms * tick_us << 8) / 1000);
    cfg->yaw.knee_mm_s = fw->gma_rate_knee_mm_s;
    cfg->yaw.torque_max_dnm = cal->torque_max_dnm;
    cfg->yaw.enabled = 1;
    cfg->cornering.start_share_q15 = fw->corner_start_share_q15;
    cfg->cornering.full_share_q15 = fw->corner_full_share_q15;
    cfg->cornering.slip_min_q15 = fw->corner_rear_slip_min_q15;
    cfg->cornering.rear_load_n = fw->rear_wheel_load_n;
    cfg->cornering.load_transfer_kg = fw->load_transfer_kg;
    /* The rear channels: 2 (select-low), or 2 and 3. */
    cfg->cornering.channel_mask = (uint8_t)(select_low ? 0x4u : 0xCu);
    return ABS_INIT_OK;
}

/* -- frames in -------------------------------------------------------------------------------- */

/* Every signal's generated range check, as the codec checks every signal (values stay 0 unless
 * the frame is in range, as the Python sample's). */
static int four_wheel_unpack_wheel_speeds(const uint8_t *data, uint32_t length, int32_t values[])
{
    struct abs_dbc_wheel_speeds4_w_t ws;
    (void)abs_dbc_wheel_speeds4_w_unpack(&ws, data, length);
    /* The four wheel speeds' DBC ranges 0..8191 cover their 13-bit fields, so none of these
     * checks can fail (ccoverage UNREACHABLE): kept, so that a narrower range in the DBC is
     * checked here as it is in the codec. */
    if (!(abs_dbc_wheel_speeds4_w_wheel_speed_fl_is_in_range(ws.wheel_speed_fl)
          && abs_dbc_wheel_speeds4_w_wheel_speed_fr_is_in_range(ws.wheel_speed_fr)
          && abs_dbc_wheel_speeds4_w_wheel_speed_rl_is_in_range(ws.wheel_speed_rl)
          && abs_dbc_wheel_speeds4_w_wheel_speed_rr_is_in_range(ws.wheel_speed_rr))) {
        return ABS_RX_RANGE;
    }
    values[0] = ws.wheel_speed_fl;
    values[1] = ws.wheel_speed_fr;
    values[2] = ws.wheel_speed_rl;
    values[3] = ws.wheel_speed_rr;
    return ABS_RX_OK;
}

/* Values exist for OK and out-of-range frames (the supervision judges them). */
static int four_wheel_unpack_inertial(const uint8_t *data, uint32_t length, int32_t values[])
{
    struct abs_dbc_inertial_sensor_t inertial;
    (void)abs_dbc_inertial_sensor_unpack(&inertial, data, length);
    values[0] = inertial.longitudinal_accel;
    values[1] = inertial.yaw_rate;
    /* a_x's and the yaw rate's DBC ranges cover their signed 16-bit fields (ccoverage
     * UNREACHABLE), as the wheel speeds' do. */
    if (!(abs_dbc_inertial_sensor_longitudinal_accel_is_in_range(inertial.longitudinal_accel)
          && abs_dbc_inertial_sensor_yaw_rate_is_in_range(inertial.yaw_rate))) {
        return ABS_RX_RANGE;
    }
    return ABS_RX_OK;
}

/* Values exist for OK and out-of-range frames. */
static int four_wheel_unpack_pedal(const uint8_t *data, uint32_t length, int32_t values[])
{
    struct abs_dbc_driver_brake_demand4_w_t pedal;
    (void)abs_dbc_driver_brake_demand4_w_unpack(&pedal, data, length);
    values[0] = pedal.pedal_applied4_w;
    values[1] = pedal.front_torque_demand;
    values[2] = pedal.rear_torque_demand;
    /* PedalApplied4W's range covers its bit (ccoverage UNREACHABLE); the two demands (16 bits,
     * 0..40000) can be out of range. */
    if (!(abs_dbc_driver_brake_demand4_w_pedal_applied4_w_is_in_range(pedal.pedal_applied4_w)
          && abs_dbc_driver_brake_demand4_w_front_torque_demand_is_in_range(
              pedal.front_torque_demand)
          && abs_dbc_driver_brake_demand4_w_rear_torque_demand_is_in_range(
              pedal.rear_torque_demand))) {
        return ABS_RX_RANGE;
    }
    return ABS_RX_OK;
}

/* -- frames out ------------------------------------------------------------------------------- */

static void four_wheel_command(const abs_core_outputs_t *outputs, const int32_t torques_raw[],
                               int32_t counter, abs_frame_t *out)
{
    struct abs_dbc_brake_torque_cmd4_w_t cmd;
    cmd.brake_torque_cmd4_w_crc = 0;
    cmd.brake_torque_cmd4_w_counter = (uint8_t)counter;
    cmd.abs_active_mask = outputs->active_mask;
    cmd.torque_fl = (uint16_t)torques_raw[0];
    cmd.torque_fr = (uint16_t)torques_raw[1];
    cmd.torque_rl = (uint16_t)torques_raw[2];
    cmd.torque_rr = (uint16_t)torques_raw[3];
    out->id = ABS_DBC_BRAKE_TORQUE_CMD4_W_FRAME_ID;
    out->len = ABS_DBC_BRAKE_TORQUE_CMD4_W_LENGTH;
    (void)abs_dbc_brake_torque_cmd4_w_pack(out->data, &cmd, ABS_FRAME_MAX_LEN);
}

/* The valve command (four_wheel_ecu.py's wire map: ValveCmd4W, the inlets then the outlets). */
static void four_wheel_valve_command(const abs_valve_command_t *valves, int32_t counter,
                                     abs_frame_t *out)
{
    struct abs_dbc_valve_cmd4_w_t cmd;
    cmd.valve_cmd4_w_crc = 0;
    cmd.valve_cmd4_w_counter = (uint8_t)counter;
    cmd.pump_motor = valves->pump;
    cmd.inlet_on_fl = valves->inlet_on[0];
    cmd.inlet_on_fr = valves->inlet_on[1];
    cmd.inlet_on_rl = valves->inlet_on[2];
    cmd.inlet_on_rr = valves->inlet_on[3];
    cmd.outlet_on_fl = valves->outlet_on[0];
    cmd.outlet_on_fr = valves->outlet_on[1];
    cmd.outlet_on_rl = valves->outlet_on[2];
    cmd.outlet_on_rr = valves->outlet_on[3];
    out->id = ABS_DBC_VALVE_CMD4_W_FRAME_ID;
    out->len = ABS_DBC_VALVE_CMD4_W_LENGTH;
    (void)abs_dbc_valve_cmd4_w_pack(out->data, &cmd, ABS_FRAME_MAX_LEN);
}

/* A Q-format value in a DBC unit of 1/per_unit, rounded and clamped (four_wheel_ecu.py _q_raw). */
static int32_t q_raw(int32_t value, int frac_bits, int32_t per_unit, int32_t top)
{
    return abs_sat_range_i32((int32_t)abs_asr_i64((int64_t)value * per_unit
                                                  + ((int64_t)1 << (frac_bits - 1)),
                                                  (unsigned)frac_bits), 0, top);
}

/* The four status frames of the outputs (four_wheel_ecu.py _Status). */
static uint32_t four_wheel_status(const abs_core_t *core, const abs_core_outputs_t *outputs,
                                  abs_frame_t out[])
{
    struct abs_dbc_abs_status4_w_t st;
    struct abs_dbc_abs_wheel_status4_w_t wheel;
    struct abs_dbc_abs_estimates4_w_t estimates;
    struct abs_dbc_abs_error_counters4_w_t counters;
    const abs_error_counters_t *c = &outputs->counters;
    int32_t tick_us = core->config.tick_us;
    int32_t slip[4], target[4], mu[4];
    int i;
    st.abs_state4_w = outputs->state;
    st.ref_speed_state = outputs->ref_state;
    st.fault_code4_w = outputs->fault_code;
    st.ref_speed = (uint16_t)abs_sat_range_i32(
        (outputs->ref_speed_mm_s + ABS_DBC_FW_SPEED_MM_PER_RAW / 2) / ABS_DBC_FW_SPEED_MM_PER_RAW,
        0, ABS_DBC_FW_SPEED_RAW_MAX);
    st.ref_speed_age = (uint8_t)abs_sat_range_i32(
        (int32_t)((int64_t)outputs->ref_age_ticks * tick_us / ABS_DBC_FW_AGE_US_PER_RAW), 0,
        ABS_DBC_FW_AGE_RAW_MAX);
    st.ref_decel = (uint16_t)abs_sat_range_i32(
        (outputs->ref_decel_mm_s2 + ABS_DBC_FW_DECEL_MM_PER_RAW / 2) / ABS_DBC_FW_DECEL_MM_PER_RAW,
        0, ABS_DBC_FW_DECEL_RAW_MAX);
    st.mu_split = outputs->mu_split;
    st.degraded_wheels4_w = outputs->degraded_wheels;
    st.error_count_total4_w = c->total;
    out[0].id = ABS_DBC_ABS_STATUS4_W_FRAME_ID;
    out[0].len = ABS_DBC_ABS_STATUS4_W_LENGTH;
    (void)abs_dbc_abs_status4_w_pack(out[0].data, &st, ABS_FRAME_MAX_LEN);
    for (i = 0; i < 4; i++) {
        slip[i] = q_raw(outputs->slip_q15[i], 15, ABS_DBC_FW_SLIP_PER_UNIT,
                        ABS_DBC_FW_SLIP_RAW_MAX);
        target[i] = q_raw(outputs->slip_target_q15[i], 15, ABS_DBC_FW_TARGET_PER_UNIT,
                          ABS_DBC_FW_TARGET_RAW_MAX);
        mu[i] = q_raw(outputs->wheel_mu_q14[i], 14, ABS_DBC_FW_FRICTION_PER_UNIT,
                      ABS_DBC_FW_FRICTION_RAW_MAX);
    }
    wheel.slip_fl = (uint8_t)slip[0];
    wheel.slip_fr = (uint8_t)slip[1];
    wheel.slip_rl = (uint8_t)slip[2];
    wheel.slip_rr = (uint8_t)slip[3];
    wheel.slip_target_fl = (uint8_t)target[0];
    wheel.slip_target_fr = (uint8_t)target[1];
    wheel.slip_target_rl = (uint8_t)target[2];
    wheel.slip_target_rr = (uint8_t)target[3];
    out[1].id = ABS_DBC_ABS_WHEEL_STATUS4_W_FRAME_ID;
    out[1].len = ABS_DBC_ABS_WHEEL_STATUS4_W_LENGTH;
    (void)abs_dbc_abs_wheel_status4_w_pack(out[1].data, &wheel, ABS_FRAME_MAX_LEN);
    estimates.vehicle_friction = (uint8_t)q_raw(outputs->vehicle_mu_q14, 14,
                                                ABS_DBC_FW_FRICTION_PER_UNIT,
                                                ABS_DBC_FW_FRICTION_RAW_MAX);
    estimates.friction_fl = (uint8_t)mu[0];
    estimates.friction_fr = (uint8_t)mu[1];
    estimates.friction_rl = (uint8_t)mu[2];
    estimates.friction_rr = (uint8_t)mu[3];
    estimates.surface_class_fl = outputs->surface_class[0];
    estimates.surface_class_fr = outputs->surface_class[1];
    estimates.surface_class_rl = outputs->surface_class[2];
    estimates.surface_class_rr = outputs->surface_class[3];
    estimates.fault_entries4_w = c->fault_entries;
    out[2].id = ABS_DBC_ABS_ESTIMATES4_W_FRAME_ID;
    out[2].len = ABS_DBC_ABS_ESTIMATES4_W_LENGTH;
    (void)abs_dbc_abs_estimates4_w_pack(out[2].data, &estimates, ABS_FRAME_MAX_LEN);
    counters.wheel_speeds_comm_errors = abs_stream_comm(&c->streams[WHEELS]);
    counters.wheel_speeds_timeouts = c->streams[WHEELS].timeouts;
    counters.wheel_speeds_implausible = c->streams[WHEELS].implausible;
    counters.inertial_comm_errors = abs_stream_comm(&c->streams[INERTIAL]);
    counters.inertial_timeouts = c->streams[INERTIAL].timeouts;
    counters.inertial_implausible = c->streams[INERTIAL].implausible;
    counters.pedal_errors4_w = abs_stream_errors(&c->streams[PEDAL]);
    counters.pedal_timeouts4_w = c->streams[PEDAL].timeouts;
    out[3].id = ABS_DBC_ABS_ERROR_COUNTERS4_W_FRAME_ID;
    out[3].len = ABS_DBC_ABS_ERROR_COUNTERS4_W_LENGTH;
    (void)abs_dbc_abs_error_counters4_w_pack(out[3].data, &counters, ABS_FRAME_MAX_LEN);
    return 4;
}

const abs_vehicle_t abs_vehicle_four_wheel = {
    .name = "four-wheel",
    .inputs = {
        {.frame_id = ABS_DBC_WHEEL_SPEEDS4_W_FRAME_ID,
         .length = ABS_DBC_WHEEL_SPEEDS4_W_LENGTH,
         .data_ids = abs_dbc_wheel_speeds4_w_data_ids,
         .unpack = four_wheel_unpack_wheel_speeds},
        {.frame_id = ABS_DBC_INERTIAL_SENSOR_FRAME_ID,
         .length = ABS_DBC_INERTIAL_SENSOR_LENGTH,
         .data_ids = abs_dbc_inertial_sensor_data_ids,
         .unpack = four_wheel_unpack_inertial},
        {.frame_id = ABS_DBC_DRIVER_BRAKE_DEMAND4_W_FRAME_ID,
         .length = ABS_DBC_DRIVER_BRAKE_DEMAND4_W_LENGTH,
         .data_ids = abs_dbc_driver_brake_demand4_w_data_ids,
         .unpack = four_wheel_unpack_pedal},
    },
    .input_count = 3,
    .status_cycle_us = ABS_DBC_FW_STATUS_CYCLE_US,
    .torque_raw_max = ABS_DBC_FW_TORQUE_RAW_MAX,
    .torque_dnm_per_raw = ABS_DBC_FW_TORQUE_DNM_PER_RAW,
    .command_data_ids = abs_dbc_brake_torque_cmd4_w_data_ids,
    .status_first = 1,
    .core_parts = four_wheel_parts,
    .command = four_wheel_command,
    .status = four_wheel_status,
    .valve_command = four_wheel_valve_command,
    .valve_command_data_ids = abs_dbc_valve_cmd4_w_data_ids,
    .valve_on_raw_max = ABS_DBC_FW_VALVE_ON_RAW_MAX,
};
