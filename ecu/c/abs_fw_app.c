/*
 * abs_fw_app.c - WheelSpeeds4W in -> status frames and BrakeTorqueCmd4W out, InertialSensor and
 * DriverBrakeDemand4W into the core (mirror of ecu/app.py, ecu/four_wheel_ecu.py).
 */
#include "abs_fw_app.h"

#include <string.h>

#include "abs_codes.h"
#include "abs_dbc.h"
#include "abs_dbc_contract_gen.h"
#include "abs_e2e.h"
#include "abs_q15.h"

typedef struct {
    int32_t rx;
    int32_t counter;
} rx_result_t;

static rx_result_t check_e2e(const uint8_t *data, uint32_t length, uint32_t expected_length,
                             const uint8_t data_ids[16])
{
    rx_result_t r;
    r.counter = -1;
    if (length != expected_length) {
        r.rx = ABS_RX_LENGTH;
        return r;
    }
    if (abs_e2e_profile2_crc(data, length, data_ids[data[1] & 0x0Fu]) != data[0]) {
        r.rx = ABS_RX_CRC;
        return r;
    }
    r.counter = data[1] & 0x0F;
    r.rx = ABS_RX_OK;
    return r;
}

int abs_fw_app_init(abs_fw_app_t *app, const abs_fw_calibration_t *fw,
                    const abs_calibration_t *front_cal, const abs_calibration_t *rear_cal,
                    const abs_fuzzy_table_q15_t *table, int32_t tick_us, int32_t variant,
                    int32_t z0_fixed_q15, int32_t adaptive, int32_t rear_axle)
{
    int status;
    memset(app, 0, sizeof *app);
    status = abs_fw_core_init(&app->core, fw, front_cal, rear_cal, table, tick_us, variant,
                              z0_fixed_q15, adaptive, rear_axle);
    if (status != ABS_INIT_OK) {
        return status;
    }
    if (ABS_DBC_FW_TORQUE_RAW_MAX * ABS_DBC_FW_TORQUE_DNM_PER_RAW != front_cal->torque_max_dnm
        || ABS_DBC_FW_STATUS_CYCLE_US % tick_us != 0) {
        return ABS_INIT_DBC;
    }
    app->status_every = (uint16_t)(ABS_DBC_FW_STATUS_CYCLE_US / tick_us);
    return ABS_INIT_OK;
}

/* A Q-format value in a DBC unit of 1/per_unit, rounded and clamped (four_wheel_ecu.py _q_raw). */
static int32_t q_raw(int32_t value, int frac_bits, int32_t per_unit, int32_t top)
{
    return abs_sat_range_i32((int32_t)abs_asr_i64((int64_t)value * per_unit
                                                  + ((int64_t)1 << (frac_bits - 1)),
                                                  (unsigned)frac_bits), 0, top);
}

uint32_t abs_fw_app_status_frames(const abs_fw_app_t *app, const abs_fw_outputs_t *outputs,
                                  abs_frame_t out[])
{
    struct abs_dbc_abs_status4_w_t status;
    struct abs_dbc_abs_wheel_status4_w_t wheel;
    struct abs_dbc_abs_estimates4_w_t estimates;
    struct abs_dbc_abs_error_counters4_w_t counters;
    const abs_fw_error_counters_t *c = &outputs->counters;
    int32_t tick_us = app->core.config.tick_us;
    int32_t slip[4], target[4], mu[4];
    int i;
    status.abs_state4_w = outputs->state;
    status.ref_speed_state = outputs->ref_state;
    status.fault_code4_w = outputs->fault_code;
    status.ref_speed = (uint16_t)abs_sat_range_i32(
        (outputs->ref_speed_mm_s + ABS_DBC_FW_SPEED_MM_PER_RAW / 2) / ABS_DBC_FW_SPEED_MM_PER_RAW,
        0, ABS_DBC_FW_SPEED_RAW_MAX);
    status.ref_speed_age = (uint8_t)abs_sat_range_i32(
        (int32_t)((int64_t)outputs->ref_age_ticks * tick_us / ABS_DBC_FW_AGE_US_PER_RAW), 0,
        ABS_DBC_FW_AGE_RAW_MAX);
    status.ref_decel = (uint16_t)abs_sat_range_i32(
        (outputs->ref_decel_mm_s2 + ABS_DBC_FW_DECEL_MM_PER_RAW / 2) / ABS_DBC_FW_DECEL_MM_PER_RAW,
        0, ABS_DBC_FW_DECEL_RAW_MAX);
    status.mu_split = outputs->mu_split;
    status.error_count_total4_w = c->total;
    out[0].id = ABS_DBC_ABS_STATUS4_W_FRAME_ID;
    out[0].len = ABS_DBC_ABS_STATUS4_W_LENGTH;
    (void)abs_dbc_abs_status4_w_pack(out[0].data, &status, ABS_FRAME_MAX_LEN);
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
    counters.wheel_speeds_comm_errors = c->wheel_comm;
    counters.wheel_speeds_timeouts = c->wheel_timeouts;
    counters.wheel_speeds_implausible = c->wheel_implausible;
    counters.inertial_comm_errors = c->inertial_comm;
    counters.inertial_timeouts = c->inertial_timeouts;
    counters.inertial_implausible = c->inertial_implausible;
    counters.pedal_errors4_w = c->pedal_errors;
    counters.pedal_timeouts4_w = c->pedal_timeouts;
    out[3].id = ABS_DBC_ABS_ERROR_COUNTERS4_W_FRAME_ID;
    out[3].len = ABS_DBC_ABS_ERROR_COUNTERS4_W_LENGTH;
    (void)abs_dbc_abs_error_counters4_w_pack(out[3].data, &counters, ABS_FRAME_MAX_LEN);
    return 4;
}

static void command_frame(const abs_fw_outputs_t *outputs, int32_t counter, abs_frame_t *out)
{
    struct abs_dbc_brake_torque_cmd4_w_t cmd;
    uint16_t t[4];
    int i;
    for (i = 0; i < 4; i++) {
        t[i] = (uint16_t)abs_sat_range_i32(outputs->torque_dnm[i] / ABS_DBC_FW_TORQUE_DNM_PER_RAW,
                                           0, ABS_DBC_FW_TORQUE_RAW_MAX);
    }
    cmd.brake_torque_cmd4_w_crc = 0;
    cmd.brake_torque_cmd4_w_counter = (uint8_t)counter;
    cmd.abs_active_mask = outputs->active_mask;
    cmd.torque_fl = t[0];
    cmd.torque_fr = t[1];
    cmd.torque_rl = t[2];
    cmd.torque_rr = t[3];
    out->id = ABS_DBC_BRAKE_TORQUE_CMD4_W_FRAME_ID;
    out->len = ABS_DBC_BRAKE_TORQUE_CMD4_W_LENGTH;
    (void)abs_dbc_brake_torque_cmd4_w_pack(out->data, &cmd, ABS_FRAME_MAX_LEN);
    out->data[0] = abs_e2e_profile2_crc(out->data, out->len,
                                        abs_dbc_brake_torque_cmd4_w_data_ids[out->data[1] & 0x0Fu]);
}

static uint32_t on_wheel_speeds(abs_fw_app_t *app, const uint8_t *data, uint32_t length,
                                abs_frame_t out[])
{
    abs_fw_wheel_speeds_sample_t sample;
    abs_fw_outputs_t outputs;
    rx_result_t r = check_e2e(data, length, ABS_DBC_WHEEL_SPEEDS4_W_LENGTH,
                              abs_dbc_wheel_speeds4_w_data_ids);
    int32_t counter = r.counter;
    uint32_t count = 0;
    int i;
    for (i = 0; i < 4; i++) {
        sample.omega_raw[i] = 0;
    }
    if (r.rx == ABS_RX_OK) {
        struct abs_dbc_wheel_speeds4_w_t ws;
        (void)abs_dbc_wheel_speeds4_w_unpack(&ws, data, length);
        if (abs_dbc_wheel_speeds4_w_wheel_speed_fl_is_in_range(ws.wheel_speed_fl)
            && abs_dbc_wheel_speeds4_w_wheel_speed_fr_is_in_range(ws.wheel_speed_fr)
            && abs_dbc_wheel_speeds4_w_wheel_speed_rl_is_in_range(ws.wheel_speed_rl)
            && abs_dbc_wheel_speeds4_w_wheel_speed_rr_is_in_range(ws.wheel_speed_rr)) {
            sample.omega_raw[0] = ws.wheel_speed_fl;
            sample.omega_raw[1] = ws.wheel_speed_fr;
            sample.omega_raw[2] = ws.wheel_speed_rl;
            sample.omega_raw[3] = ws.wheel_speed_rr;
        } else {
            r.rx = ABS_RX_RANGE;
        }
    }
    sample.rx = (int8_t)r.rx;
    sample.counter = (int8_t)r.counter;
    abs_fw_core_step(&app->core, &sample, &outputs);
    if (counter < 0 && length >= 2) {
        counter = data[1] & 0x0F;
    }
    if (app->status_phase == 0) {
        count = abs_fw_app_status_frames(app, &outputs, out);
    }
    if (counter >= 0) {  /* a frame too short to carry a counter gets no command */
        command_frame(&outputs, counter, &out[count]);
        count++;
    }
    app->status_phase = (uint16_t)(app->status_phase + 1 >= app->status_every
                                   ? 0 : app->status_phase + 1);
    return count;
}

static void on_inertial(abs_fw_app_t *app, const uint8_t *data, uint32_t length)
{
    abs_fw_inertial_sample_t sample;
    rx_result_t r = check_e2e(data, length, ABS_DBC_INERTIAL_SENSOR_LENGTH,
                              abs_dbc_inertial_sensor_data_ids);
    sample.accel_mm_s2 = 0;
    sample.yaw_raw = 0;
    if (r.rx == ABS_RX_OK) {
        struct abs_dbc_inertial_sensor_t inertial;
        (void)abs_dbc_inertial_sensor_unpack(&inertial, data, length);
        sample.accel_mm_s2 = inertial.longitudinal_accel;
        sample.yaw_raw = inertial.yaw_rate;
        if (!(abs_dbc_inertial_sensor_longitudinal_accel_is_in_range(inertial.longitudinal_accel)
              && abs_dbc_inertial_sensor_yaw_rate_is_in_range(inertial.yaw_rate))) {
            r.rx = ABS_RX_RANGE;
        }
    }
    sample.rx = (int8_t)r.rx;
    sample.counter = (int8_t)r.counter;
    abs_fw_core_inertial(&app->core, &sample);
}

static void on_pedal(abs_fw_app_t *app, const uint8_t *data, uint32_t length)
{
    abs_fw_pedal_sample_t sample;
    rx_result_t r = check_e2e(data, length, ABS_DBC_DRIVER_BRAKE_DEMAND4_W_LENGTH,
                              abs_dbc_driver_brake_demand4_w_data_ids);
    sample.applied = 0;
    sample.front_dnm = 0;
    sample.rear_dnm = 0;
    if (r.rx == ABS_RX_OK) {
        struct abs_dbc_driver_brake_demand4_w_t pedal;
        (void)abs_dbc_driver_brake_demand4_w_unpack(&pedal, data, length);
        sample.applied = pedal.pedal_applied4_w;
        sample.front_dnm = pedal.front_torque_demand;
        sample.rear_dnm = pedal.rear_torque_demand;
        if (!(abs_dbc_driver_brake_demand4_w_pedal_applied4_w_is_in_range(pedal.pedal_applied4_w)
              && abs_dbc_driver_brake_demand4_w_front_torque_demand_is_in_range(
                  pedal.front_torque_demand)
              && abs_dbc_driver_brake_demand4_w_rear_torque_demand_is_in_range(
                  pedal.rear_torque_demand))) {
            r.rx = ABS_RX_RANGE;
        }
    }
    sample.rx = (int8_t)r.rx;
    sample.counter = (int8_t)r.counter;
    abs_fw_core_pedal(&app->core, &sample);
}

uint32_t abs_fw_app_on_frame(abs_fw_app_t *app, uint32_t frame_id, const uint8_t *data,
                             uint32_t length, abs_frame_t out[])
{
    if (frame_id == ABS_DBC_WHEEL_SPEEDS4_W_FRAME_ID) {
        return on_wheel_speeds(app, data, length, out);
    }
    if (frame_id == ABS_DBC_INERTIAL_SENSOR_FRAME_ID) {
        on_inertial(app, data, length);
        return 0;
    }
    if (frame_id == ABS_DBC_DRIVER_BRAKE_DEMAND4_W_FRAME_ID) {
        on_pedal(app, data, length);
        return 0;
    }
    app->frames_ignored++;
    return 0;
}

uint32_t abs_fw_app_on_watchdog(abs_fw_app_t *app, abs_frame_t out[])
{
    abs_fw_outputs_t outputs;
    abs_fw_core_watchdog(&app->core, &outputs);
    return abs_fw_app_status_frames(app, &outputs, out);
}

uint32_t abs_fw_app_hello(abs_fw_app_t *app, abs_frame_t out[])
{
    abs_fw_outputs_t outputs;
    abs_fw_core_outputs(&app->core, &outputs);
    return abs_fw_app_status_frames(app, &outputs, out);
}
