/*
 * abs_app.c - WheelSpeed in -> BrakeTorqueCmd out (with the frame's counter), DriverBrakeDemand
 * into the core, AbsStatus and AbsErrorCounters every status cycle, watchdog and hello (mirror
 * of ecu/app.py).
 */
#include "abs_app.h"

#include <string.h>

#include "abs_codes.h"
#include "abs_dbc.h"
#include "abs_dbc_contract_gen.h"
#include "abs_e2e.h"
#include "abs_q15.h"

/* The codec's status of a received E2E frame, reduced as EcuApp's _RX_CODES does. */
typedef struct {
    int32_t rx;       /* ABS_RX_* */
    int32_t counter;  /* -1 unless the CRC matched (MessageCodec.decode's None) */
} rx_result_t;

/*
 * Length, then E2E CRC (abs_dbc.codec MessageCodec.decode's order); the range check follows
 * per message.
 */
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

/* Write byte 0 of an encoded E2E frame: the CRC over bytes 1.. and the counter's data ID. */
static void seal_e2e(abs_frame_t *frame, const uint8_t data_ids[16])
{
    frame->data[0] = abs_e2e_profile2_crc(frame->data, frame->len,
                                          data_ids[frame->data[1] & 0x0Fu]);
}

int abs_app_init(abs_app_t *app, const abs_calibration_t *cal,
                 const abs_fuzzy_table_q15_t *table, int32_t tick_us, int32_t variant,
                 int32_t z0_fixed_q15)
{
    int status;
    memset(app, 0, sizeof *app);
    status = abs_core_init(&app->core, cal, table, tick_us, variant, z0_fixed_q15);
    if (status != ABS_INIT_OK) {
        return status;
    }
    /* EcuApp's checks: T_max is the DBC's TorqueRequest maximum, and the tick divides
     * AbsStatus' cycle. */
    if (cal->torque_max_dnm != ABS_DBC_TORQUE_REQUEST_RAW_MAX
        || ABS_DBC_ABS_STATUS_CYCLE_US % tick_us != 0) {
        return ABS_INIT_DBC;
    }
    app->status_every = (uint16_t)(ABS_DBC_ABS_STATUS_CYCLE_US / tick_us);
    app->status_phase = 0;
    app->frames_ignored = 0;
    return ABS_INIT_OK;
}

/*
 * mu (Q14) in the DBC's FrictionEstimate raw unit, rounded and clamped (EcuApp.friction_raw).
 *
 * Scaling and overflow: Q14 (<= 2^15) x 100 < 2^22 (int32), non-negative, rounded right by 14.
 */
static int32_t friction_raw(int32_t friction_q14)
{
    int32_t raw = (friction_q14 * ABS_DBC_FRICTION_ESTIMATE_PER_UNIT + (ABS_MU_Q14_ONE >> 1)) >> 14;
    return abs_sat_range_i32(raw, 0, ABS_DBC_FRICTION_ESTIMATE_RAW_MAX);
}

/* AbsStatus and AbsErrorCounters for the given outputs (EcuApp.status_frames). */
uint32_t abs_app_status_frames(const abs_core_outputs_t *outputs, abs_frame_t out[])
{
    struct abs_dbc_abs_status_t status;
    struct abs_dbc_abs_error_counters_t counters;
    const abs_error_counters_t *c = &outputs->counters;
    status.abs_state = outputs->state;
    status.surface_class = outputs->surface_class;
    status.fault_code = outputs->fault_code;
    status.slip_estimate = (uint16_t)abs_sat_range_i32(outputs->slip_q15, 0,
                                                       ABS_DBC_SLIP_ESTIMATE_RAW_MAX);
    status.z0_in_use = (uint16_t)abs_sat_range_i32(outputs->z0_q15, 0, ABS_DBC_Z0_IN_USE_RAW_MAX);
    status.friction_estimate = (uint8_t)friction_raw(outputs->friction_q14);
    status.error_count_total = c->total;
    out[0].id = ABS_DBC_ABS_STATUS_FRAME_ID;
    out[0].len = ABS_DBC_ABS_STATUS_LENGTH;
    (void)abs_dbc_abs_status_pack(out[0].data, &status, ABS_FRAME_MAX_LEN);
    counters.wheel_speed_crc_errors = c->wheel_speed_crc;
    counters.wheel_speed_counter_errors = c->wheel_speed_counter;
    counters.wheel_speed_length_errors = c->wheel_speed_length;
    counters.wheel_speed_timeouts = c->wheel_speed_timeouts;
    counters.wheel_speed_implausible = c->wheel_speed_implausible;
    counters.pedal_errors = c->pedal_errors;
    counters.pedal_timeouts = c->pedal_timeouts;
    counters.fault_entries = c->fault_entries;
    out[1].id = ABS_DBC_ABS_ERROR_COUNTERS_FRAME_ID;
    out[1].len = ABS_DBC_ABS_ERROR_COUNTERS_LENGTH;
    (void)abs_dbc_abs_error_counters_pack(out[1].data, &counters, ABS_FRAME_MAX_LEN);
    return 2;
}

static void command_frame(const abs_core_outputs_t *outputs, int32_t counter, abs_frame_t *out)
{
    struct abs_dbc_brake_torque_cmd_t cmd;
    cmd.brake_torque_cmd_crc = 0;
    cmd.brake_torque_cmd_counter = (uint8_t)counter;
    cmd.abs_active = outputs->abs_active;
    cmd.torque_request = outputs->torque_dnm;
    out->id = ABS_DBC_BRAKE_TORQUE_CMD_FRAME_ID;
    out->len = ABS_DBC_BRAKE_TORQUE_CMD_LENGTH;
    (void)abs_dbc_brake_torque_cmd_pack(out->data, &cmd, ABS_FRAME_MAX_LEN);
    seal_e2e(out, abs_dbc_brake_torque_cmd_data_ids);
}

static uint32_t on_wheel_speed(abs_app_t *app, const uint8_t *data, uint32_t length,
                               abs_frame_t out[])
{
    abs_wheel_speed_sample_t sample;
    rx_result_t r = check_e2e(data, length, ABS_DBC_WHEEL_SPEED_LENGTH,
                              abs_dbc_wheel_speed_data_ids);
    abs_core_outputs_t outputs;
    int32_t counter = r.counter;
    uint32_t count = 0;
    sample.omega_mrad_s = 0;
    sample.v_mm_s = 0;
    if (r.rx == ABS_RX_OK) {
        struct abs_dbc_wheel_speed_t ws;
        (void)abs_dbc_wheel_speed_unpack(&ws, data, length);
        /* Every signal's generated range check, as the codec checks every signal.  The CRC's
         * and the counter's cannot fail: their DBC ranges cover their fields (8 bits 0..255,
         * 4 bits 0..15), so those two "out of range" branches are unreachable (listed in
         * tools/firmware/ccoverage.py UNREACHABLE). */
        if (abs_dbc_wheel_speed_wheel_speed_crc_is_in_range(ws.wheel_speed_crc)
            && abs_dbc_wheel_speed_wheel_speed_counter_is_in_range(ws.wheel_speed_counter)
            && abs_dbc_wheel_speed_wheel_angular_speed_is_in_range(ws.wheel_angular_speed)
            && abs_dbc_wheel_speed_vehicle_speed_is_in_range(ws.vehicle_speed)) {
            sample.omega_mrad_s = ws.wheel_angular_speed;
            sample.v_mm_s = ws.vehicle_speed;
        } else {
            r.rx = ABS_RX_RANGE;
        }
    }
    sample.rx = (int8_t)r.rx;
    sample.counter = (int8_t)r.counter;
    abs_core_step(&app->core, &sample, &outputs);
    /* The reply's counter is the frame's nibble even when its CRC failed: the plant matches
     * commands to ticks by it.  A frame too short to carry one names no tick and gets no
     * command (app.py). */
    if (counter < 0 && length >= 2) {
        counter = data[1] & 0x0F;
    }
    if (counter >= 0) {
        command_frame(&outputs, counter, &out[0]);
        count = 1;
    }
    if (app->status_phase == 0) {
        count += abs_app_status_frames(&outputs, &out[count]);
    }
    app->status_phase = (uint16_t)(app->status_phase + 1 >= app->status_every
                                   ? 0 : app->status_phase + 1);
    return count;
}

static void on_pedal(abs_app_t *app, const uint8_t *data, uint32_t length)
{
    abs_pedal_sample_t sample;
    rx_result_t r = check_e2e(data, length, ABS_DBC_DRIVER_BRAKE_DEMAND_LENGTH,
                              abs_dbc_driver_brake_demand_data_ids);
    sample.applied = 0;
    sample.demand_dnm = 0;
    if (r.rx == ABS_RX_OK) {
        /* Values exist for OK and out-of-range frames (the core's supervision judges them). */
        struct abs_dbc_driver_brake_demand_t pedal;
        (void)abs_dbc_driver_brake_demand_unpack(&pedal, data, length);
        sample.applied = pedal.pedal_applied;
        sample.demand_dnm = pedal.pedal_torque_demand;
        /* As for WheelSpeed: the CRC's, the counter's and PedalApplied's checks cannot fail
         * (DBC ranges 0..255, 0..15 and 0..1 cover their 8-, 4- and 1-bit fields); only
         * PedalTorqueDemand (16 bits, 0..40000) can be out of range (ccoverage UNREACHABLE). */
        if (!(abs_dbc_driver_brake_demand_driver_brake_demand_crc_is_in_range(
                  pedal.driver_brake_demand_crc)
              && abs_dbc_driver_brake_demand_driver_brake_demand_counter_is_in_range(
                  pedal.driver_brake_demand_counter)
              && abs_dbc_driver_brake_demand_pedal_applied_is_in_range(pedal.pedal_applied)
              && abs_dbc_driver_brake_demand_pedal_torque_demand_is_in_range(
                  pedal.pedal_torque_demand))) {
            r.rx = ABS_RX_RANGE;
        }
    }
    sample.rx = (int8_t)r.rx;
    sample.counter = (int8_t)r.counter;
    abs_core_pedal(&app->core, &sample);
}

/*
 * Handle one received frame; writes the frames to send into out (room for ABS_APP_MAX_OUT)
 * and returns how many.  No input makes it fail.
 */
uint32_t abs_app_on_frame(abs_app_t *app, uint32_t frame_id, const uint8_t *data,
                          uint32_t length, abs_frame_t out[])
{
    if (frame_id == ABS_DBC_WHEEL_SPEED_FRAME_ID) {
        return on_wheel_speed(app, data, length, out);
    }
    if (frame_id == ABS_DBC_DRIVER_BRAKE_DEMAND_FRAME_ID) {
        on_pedal(app, data, length);
        return 0;
    }
    app->frames_ignored++;
    return 0;
}

/* The node's watchdog expired (no WheelSpeed for its timeout): status frames. */
uint32_t abs_app_on_watchdog(abs_app_t *app, abs_frame_t out[])
{
    abs_core_outputs_t outputs;
    abs_core_watchdog(&app->core, &outputs);
    return abs_app_status_frames(&outputs, out);
}

/* Status frames for start-up, so a waiting plant sees the ECU on the bus. */
uint32_t abs_app_hello(abs_app_t *app, abs_frame_t out[])
{
    abs_core_outputs_t outputs;
    abs_core_outputs(&app->core, &outputs);
    return abs_app_status_frames(&outputs, out);
}
