/*
 * abs_app.c - the wheel-speed frame in -> one command (with the frame's counter; with the valve
 * control, the valve command of the same counter before it) and the status frames every status
 * cycle, the other streams into the core, watchdog and hello, for every vehicle (mirror of
 * ecu/app.py).
 */
#include "abs_app.h"

#include <string.h>

#include "abs_codes.h"
#include "abs_e2e.h"
#include "abs_q15.h"

/* The vehicles by name (channel_sets.py CHANNEL_SET_TABLE). */
static const abs_vehicle_t *const vehicles[] = {
    &abs_vehicle_quarter_car,
    &abs_vehicle_four_wheel,
};

const abs_vehicle_t *abs_vehicle_by_name(const char *name)
{
    uint32_t i;
    for (i = 0; i < sizeof vehicles / sizeof vehicles[0]; i++) {
        if (strcmp(vehicles[i]->name, name) == 0) {
            return vehicles[i];
        }
    }
    return NULL;
}

int abs_app_init(abs_app_t *app, const abs_vehicle_t *vehicle,
                 const abs_core_calibrations_t *cals, const abs_core_options_t *options)
{
    int status;
    memset(app, 0, sizeof *app);
    status = abs_core_init(&app->core, vehicle->core_parts, (int32_t)vehicle->input_count, cals,
                           options);
    if (status != ABS_INIT_OK) {
        return status;
    }
    /* EcuApp's checks: T_max is the DBC's command torque maximum, and the tick divides the
     * status cycle. */
    if (vehicle->torque_raw_max * vehicle->torque_dnm_per_raw != cals->cal[0]->torque_max_dnm
        || vehicle->status_cycle_us % (uint32_t)options->tick_us != 0) {
        return ABS_INIT_DBC;
    }
    app->vehicle = vehicle;
    app->status_every = (uint16_t)(vehicle->status_cycle_us / (uint32_t)options->tick_us);
    return ABS_INIT_OK;
}

/*
 * From now on each tick also runs the valve control on ``cal`` and sends its command before
 * the torque command (EcuApp with ``valves``; abs-ecu --actuator hydraulic).  After
 * abs_app_init; ABS_INIT_VALVES for a vehicle whose wire has no valve command, or a tick that
 * is not a whole number of valve steps or has more of them than the DBC's on-time signals
 * carry (EcuApp's and ValveControl's checks).
 */
int abs_app_use_valves(abs_app_t *app, const abs_valve_calibration_t *cal)
{
    const abs_vehicle_t *vehicle = app->vehicle;
    if (vehicle->valve_command == NULL
        || abs_valve_control_init(&app->valves, cal, app->core.config.tick_us) != 0
        || app->valves.steps > vehicle->valve_on_raw_max) {
        return ABS_INIT_VALVES;
    }
    app->valves_on = 1;
    return ABS_INIT_OK;
}

/*
 * Length, then E2E CRC (abs_dbc.codec MessageCodec.decode's order), then the input's own range
 * check; fills the sample (its values 0 where the checks leave none).
 */
static void decode(const abs_input_t *input, const uint8_t *data, uint32_t length,
                   abs_sample_t *sample)
{
    memset(sample, 0, sizeof *sample);
    sample->counter = -1;
    if (length != input->length) {
        sample->rx = ABS_RX_LENGTH;
    } else if (abs_e2e_profile2_crc(data, length, input->data_ids[data[1] & 0x0Fu]) != data[0]) {
        sample->rx = ABS_RX_CRC;
    } else {
        sample->counter = (int8_t)(data[1] & 0x0F);
        sample->rx = (int8_t)input->unpack(data, length, sample->values);
    }
}

/* The status frames for the given outputs (EcuApp.status_frames). */
uint32_t abs_app_status_frames(const abs_app_t *app, const abs_core_outputs_t *outputs,
                               abs_frame_t out[])
{
    return app->vehicle->status(&app->core, outputs, out);
}

/* The command (EcuApp._command_frame): each corner's torque in the signal's raw unit, the
 * 0.1 N·m truncated to it, then sealed (byte 0: the CRC with the counter's data ID). */
static void command_frame(const abs_app_t *app, const abs_core_outputs_t *outputs, int32_t counter,
                          abs_frame_t *out)
{
    const abs_vehicle_t *vehicle = app->vehicle;
    int32_t raw[ABS_CORNERS_MAX];
    int32_t i;
    for (i = 0; i < app->core.config.corners; i++) {
        raw[i] = abs_sat_range_i32(outputs->torque_dnm[i] / vehicle->torque_dnm_per_raw, 0,
                                   vehicle->torque_raw_max);
    }
    vehicle->command(outputs, raw, counter, out);
    out->data[0] = abs_e2e_profile2_crc(out->data, out->len,
                                        vehicle->command_data_ids[out->data[1] & 0x0Fu]);
}

/* The valve command of the tick (EcuApp._valve_frame), sealed as the command. */
static void valve_frame(const abs_app_t *app, int32_t counter, abs_frame_t *out)
{
    const abs_vehicle_t *vehicle = app->vehicle;
    vehicle->valve_command(&app->tick_valves, counter, out);
    out->data[0] = abs_e2e_profile2_crc(out->data, out->len,
                                        vehicle->valve_command_data_ids[out->data[1] & 0x0Fu]);
}

/* The valve control's modelled torques to the core's observer, a corner at a time (no array
 * on on_wheel_speeds' frame, which abs_core_step's deepest path already counts). */
static void take_applied(abs_app_t *app)
{
    int32_t i;
    for (i = 0; i < ABS_VALVE_CHANNELS; i++) {
        abs_core_take_applied(&app->core, i, abs_valve_applied_dnm(&app->valves, i));
    }
}

static uint32_t on_wheel_speeds(abs_app_t *app, const uint8_t *data, uint32_t length,
                                abs_frame_t out[])
{
    abs_sample_t *sample = &app->tick_sample;
    abs_core_outputs_t *outputs = &app->tick_outputs;
    int32_t counter;
    uint32_t count = 0;
    decode(&app->vehicle->inputs[0], data, length, sample);
    abs_core_step(&app->core, sample, outputs);
    if (app->valves_on != 0u) {
        /* A channel under slip control follows its request; the others rest de-energised
         * (the driver's brake).  Stepped on every tick, answered or not (app.py). */
        abs_valve_control_step(&app->valves, outputs->torque_dnm, outputs->active_mask,
                               abs_core_demand_dnm(&app->core, 0), &app->tick_valves);
        /* The pressure model knows each caliper's torque better than the core's actuator
         * model of its commands (valve_control.py's module docstring). */
        take_applied(app);
    }
    /* The reply's counter is the frame's nibble even when its CRC failed: the plant matches
     * commands to ticks by it.  A frame too short to carry one names no tick and gets no
     * command (app.py). */
    counter = sample->counter;
    if (counter < 0 && length >= 2) {
        counter = data[1] & 0x0F;
    }
    if (app->status_phase == 0 && app->vehicle->status_first) {
        count = abs_app_status_frames(app, outputs, out);
    }
    if (counter >= 0 && app->valves_on != 0u) {
        valve_frame(app, counter, &out[count]);
        count++;
    }
    if (counter >= 0) {
        command_frame(app, outputs, counter, &out[count]);
        count++;
    }
    if (app->status_phase == 0 && !app->vehicle->status_first) {
        count += abs_app_status_frames(app, outputs, &out[count]);
    }
    app->status_phase = (uint16_t)(app->status_phase + 1 >= app->status_every
                                   ? 0 : app->status_phase + 1);
    return count;
}

/*
 * Handle one received frame; writes the frames to send into out (room for ABS_APP_MAX_OUT)
 * and returns how many.  No input makes it fail.
 */
uint32_t abs_app_on_frame(abs_app_t *app, uint32_t frame_id, const uint8_t *data,
                          uint32_t length, abs_frame_t out[])
{
    const abs_vehicle_t *vehicle = app->vehicle;
    uint32_t i;
    if (frame_id == vehicle->inputs[0].frame_id) {
        return on_wheel_speeds(app, data, length, out);
    }
    for (i = 1; i < vehicle->input_count; i++) {
        if (frame_id == vehicle->inputs[i].frame_id) {
            abs_sample_t sample;
            decode(&vehicle->inputs[i], data, length, &sample);
            abs_core_receive(&app->core, (int32_t)i, &sample);
            return 0;
        }
    }
    app->frames_ignored++;
    return 0;
}

/* The node's watchdog expired (no wheel-speed frame for its timeout): status frames. */
uint32_t abs_app_on_watchdog(abs_app_t *app, abs_frame_t out[])
{
    abs_core_outputs_t outputs;
    abs_core_watchdog(&app->core, &outputs);
    return abs_app_status_frames(app, &outputs, out);
}

/* Status frames for start-up, so a waiting plant sees the ECU on the bus. */
uint32_t abs_app_hello(abs_app_t *app, abs_frame_t out[])
{
    abs_core_outputs_t outputs;
    abs_core_outputs(&app->core, &outputs);
    return abs_app_status_frames(app, &outputs, out);
}
