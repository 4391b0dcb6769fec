/*
 * abs_core.c - supervise, the speed source, the mode transition, and in ACTIVE per channel the
 * entry policy and the controller (mirror of ecu/core.py, method by method).
 */
#include "abs_core.h"

#include <string.h>

#include "abs_codes.h"
#include "abs_q15.h"

/*
 * Longitudinal slip (v - r*omega)/v in Q15, clamped to [0, ABS_Q15_MAX]; 0 below the minimum
 * speed (core.py slip_q15).
 *
 * Scaling and overflow: r*omega <= 2047 * 10^6 < 2^31 (int32), rounded to mm/s by /1000 (a
 * non-negative value).  v - r*omega is clamped to [0, v], so diff * 2^15 <= 10^5 * 2^15 < 2^32
 * fits a uint32 (UDIV); the quotient is truncated and <= 2^15, saturated to ABS_Q15_MAX.
 */
int32_t abs_slip_q15(int32_t omega_mrad_s, int32_t v_mm_s, int32_t radius_mm,
                     int32_t min_speed_mm_s)
{
    int32_t rw_mm_s;
    uint32_t diff;
    uint32_t lam;
    if (v_mm_s < min_speed_mm_s) {
        return 0;
    }
    rw_mm_s = (omega_mrad_s * radius_mm + 500) / 1000;
    diff = (uint32_t)abs_sat_range_i32(v_mm_s - rw_mm_s, 0, v_mm_s);
    lam = (diff << ABS_Q15_FRAC_BITS) / (uint32_t)v_mm_s;
    return lam > (uint32_t)ABS_Q15_MAX ? ABS_Q15_MAX : (int32_t)lam;
}

/* The domain checks of abs_core.h that no module's init makes itself. */
static int check_domain(const abs_calibration_t *cal, int32_t tick_us)
{
    if (tick_us < 1 || tick_us > ABS_TICK_US_MAX) {
        return ABS_INIT_TICK;
    }
    if (cal->torque_max_dnm < 1 || cal->torque_max_dnm > 0xFFFF
        || cal->debounce_limit < 1 || cal->debounce_limit > 0xFF
        || cal->z0_schedule_count < 1 || cal->z0_schedule_count > ABS_Z0_SCHEDULE_MAX
        || cal->gain_schedule_count < 0 || cal->gain_schedule_count > ABS_GAIN_SCHEDULE_MAX
        || cal->friction_lpf_shift < 0 || cal->friction_lpf_shift > 8
        || cal->first_build_rate_shift < 0 || cal->first_build_rate_shift > 8
        || (cal->flc_vzlc_z0_schedule & ~1) != 0 || (cal->flc_vzlc_gain_schedule & ~1) != 0
        || (cal->flc_vzlc_fixed_gain_schedule & ~1) != 0) {
        return ABS_INIT_CALIBRATION;
    }
    return ABS_INIT_OK;
}

/* -- outputs ---------------------------------------------------------------------------------- */

/* Keep this tick's results and the counters (EcuCore._make_outputs). */
static void keep_outputs(abs_core_t *core, const int32_t torques[], int32_t mask, int32_t mu_split)
{
    abs_core_state_t *s = &core->state;
    int32_t i;
    for (i = 0; i < core->config.corners; i++) {
        s->last.torque_dnm[i] = (uint16_t)torques[i];
        s->last.slip_q15[i] = s->slips_q15[i];
    }
    s->last.active_mask = (uint8_t)mask;
    s->last.mu_split = (uint8_t)mu_split;
    s->last.counters = s->supervisor.counters;
}

/* The latest outputs (EcuCore.outputs): the kept results and the live state. */
void abs_core_outputs(const abs_core_t *core, abs_core_outputs_t *outputs)
{
    const abs_core_state_t *s = &core->state;
    const abs_core_config_t *cfg = &core->config;
    int32_t i;
    memset(outputs, 0, sizeof *outputs);
    for (i = 0; i < cfg->corners; i++) {
        outputs->torque_dnm[i] = s->last.torque_dnm[i];
        outputs->slip_q15[i] = s->last.slip_q15[i];
        outputs->slip_target_q15[i] = s->targets[i].target_q15;
        outputs->surface_class[i] = s->targets[i].surface_class;
        outputs->wheel_mu_q14[i] = (int16_t)cfg->observer_api->observer_wheel_mu(core, i);
    }
    outputs->active_mask = s->last.active_mask;
    outputs->mu_split = s->last.mu_split;
    outputs->counters = s->last.counters;
    outputs->state = s->mode.state;
    outputs->fault_code = s->mode.fault_code;
    outputs->vehicle_mu_q14 = (int16_t)(abs_friction_valid(&s->friction, cfg->cal)
                                        ? abs_friction_mu_q14(&s->friction) : 0);
    outputs->vehicle_surface_class = s->friction.surface_class;
    outputs->z0_q15 = (int16_t)cfg->controller_api->z0_in_use_q15(&s->controllers[0]);
    outputs->ref_speed_mm_s = cfg->speed_api->speed_now(core);
    outputs->degraded_wheels = (uint8_t)abs_supervisor_degraded_wheels(&s->supervisor);
    cfg->speed_api->speed_outputs(core, outputs);
}

/* -- init ------------------------------------------------------------------------------------- */

/*
 * Build the core: the vehicle's parts (``core_parts``, its channel set's), ``streams`` supervised,
 * the calibrations (kept by pointer) and the options.  Returns ABS_INIT_OK or the first check
 * that failed (abs_core.h, "Domain").
 */
int abs_core_init(abs_core_t *core, abs_core_parts_fn core_parts, int32_t streams,
                  const abs_core_calibrations_t *cals, const abs_core_options_t *options)
{
    abs_core_config_t *cfg = &core->config;
    abs_core_state_t *s = &core->state;
    const abs_calibration_t *cal = cals->cal[0];
    int32_t i;
    int status = check_domain(cal, options->tick_us);
    int32_t torques[ABS_CORNERS_MAX] = {0};
    memset(core, 0, sizeof *core);
    if (status != ABS_INIT_OK) {
        return status;
    }
    cfg->controller_api = abs_controller_by_id(options->controller);
    if (cfg->controller_api == NULL) {
        return ABS_INIT_VARIANT;
    }
    cfg->cal = cal;
    cfg->fw = cals->fw;
    cfg->tick_us = options->tick_us;
    cfg->variant = (uint8_t)options->controller;
    for (i = 0; i < 2; i++) {
        abs_controller_env_init(&cfg->controller[i], cals->cal[i], cals->table, options->tick_us,
                                options->z0_fixed_q15);
    }
    if (abs_supervisor_init(&cfg->supervisor, &s->supervisor, cal, options->tick_us,
                            streams) != 0) {
        return ABS_INIT_SUPERVISOR;
    }
    abs_mode_init(&s->mode);
    if (abs_friction_init(&cfg->friction, &s->friction, cal, options->tick_us) != 0) {
        return ABS_INIT_FRICTION;
    }
    status = core_parts(core, cals, options);
    if (status != ABS_INIT_OK) {
        return status;
    }
    for (i = 0; i < cfg->channels; i++) {
        status = cfg->controller_api->init(&cfg->controller[cfg->channel_env[i]],
                                           &s->controllers[i]);
        if (status != ABS_INIT_OK) {
            return status;
        }
    }
    for (i = 0; i < cfg->corners; i++) {
        abs_slip_target_reset(&s->targets[i], &cfg->targets);
    }
    keep_outputs(core, torques, 0, 0);
    return ABS_INIT_OK;
}

/* -- inputs ----------------------------------------------------------------------------------- */

/* Take a frame of a stream other than the wheel speeds (EcuCore.receive). */
void abs_core_receive(abs_core_t *core, int32_t stream, const abs_sample_t *sample)
{
    (void)abs_supervisor_take(&core->state.supervisor, &core->config.supervisor, stream, sample);
}

/* -- the tick --------------------------------------------------------------------------------- */

/* PedalApplied and a demand above 0 in the last valid pedal frame (EcuCore._braking). */
static int braking(const abs_core_t *core)
{
    const abs_core_config_t *cfg = &core->config;
    const int32_t *values = core->state.supervisor.streams[cfg->pedal_stream].values;
    int32_t demand = 0;
    int32_t i;
    for (i = 0; i < cfg->corners; i++) {
        int32_t value = values[cfg->corner_demands[i]];
        demand = value > demand ? value : demand;
    }
    /* The demand test cannot fail once PedalApplied is 1: the supervisor stores a pedal sample
     * only if it is consistent, and (applied 1, no demand) is not (supervision.py PedalCheck;
     * the state starts at zeros).  Kept as the Python's expression (ccoverage UNREACHABLE). */
    return values[0] == 1 && demand > 0;
}

/* Corner ``corner``'s driver demand as the last valid pedal frame gave it, within [0, T_max]
 * (EcuCore.demands_dnm; the valve control's master-pressure estimate). */
void abs_core_take_applied(abs_core_t *core, int32_t corner, int32_t torque_dnm)
{
    core->config.observer_api->observer_take_applied(core, corner, torque_dnm);
}

int32_t abs_core_demand_dnm(const abs_core_t *core, int32_t corner)
{
    const abs_core_config_t *cfg = &core->config;
    const int32_t *values = core->state.supervisor.streams[cfg->pedal_stream].values;
    return abs_sat_range_i32(values[cfg->corner_demands[corner]], 0, cfg->cal->torque_max_dnm);
}

/* Each corner's torque window top: min(T_max, its demand) (EcuCore._demands). */
static void demands(const abs_core_t *core, int32_t demand[])
{
    int32_t i;
    for (i = 0; i < core->config.corners; i++) {
        demand[i] = abs_core_demand_dnm(core, i);
    }
}

/* The mode transition and what entering or leaving a state implies (EcuCore._transition). */
static void transition(abs_core_t *core, int32_t v_mm_s)
{
    abs_core_state_t *s = &core->state;
    abs_core_config_t *cfg = &core->config;
    abs_supervisor_state_t *sup = &s->supervisor;
    int fault = abs_supervisor_qualified_fault(sup, &cfg->supervisor);
    int latched = abs_supervisor_is_latched(&cfg->supervisor, fault);
    int before = abs_mode_update(&s->mode, fault, latched, braking(core), v_mm_s,
                                 sup->good_ticks, cfg->cal->low_speed_off_mm_s,
                                 cfg->supervisor.recovery_ticks);
    int after = s->mode.state;
    int32_t limits[ABS_CORNERS_MAX];
    int32_t i;
    if (after == before) {
        return;
    }
    if (after == ABS_STATE_FAULT) {
        sup->counters.fault_entries = abs_sat_inc8(sup->counters.fault_entries);
    } else if (before == ABS_STATE_FAULT) {
        abs_supervisor_clear_qualification(sup, &cfg->supervisor);
    }
    if (after == ABS_STATE_ACTIVE) {
        abs_friction_reset(&s->friction, cfg->cal, (uint32_t)v_mm_s);
        for (i = 0; i < cfg->corners; i++) {
            abs_slip_target_reset(&s->targets[i], &cfg->targets);
        }
        demands(core, limits);
        cfg->entry_api->entry_reset(core, limits);
        cfg->observer_api->observer_reset(core);
        abs_yaw_delay_reset(&s->yaw, &cfg->yaw);
    }
}

/*
 * The ACTIVE tick: targets, vehicle friction, the yaw window, each channel (EcuCore._control).
 *
 * Scaling and overflow: the relative slips are Q15 within [0, ABS_Q15_MAX]: their sum over 4
 * corners < 2^17 (int32), non-negative, shifted right by log2(corners).
 */
static void control(abs_core_t *core, int32_t v, const int32_t demand[], int32_t torques[],
                    int32_t *mask_out, int32_t *mu_split_out)
{
    abs_core_state_t *s = &core->state;
    abs_core_config_t *cfg = &core->config;
    int32_t targets[ABS_CORNERS_MAX];
    int32_t limits[ABS_CORNERS_MAX];
    int32_t fed = 0;
    int32_t mask = 0;
    int32_t cap = ABS_CORNERING_NO_CAP_Q15;
    abs_control_inputs_t inputs;
    int degraded = abs_supervisor_degraded(&s->supervisor);
    uint32_t degraded_wheels = abs_supervisor_degraded_wheels(&s->supervisor);
    int32_t i;
    int32_t c;
    for (i = 0; i < cfg->corners; i++) {
        targets[i] = abs_slip_target_step(&s->targets[i], &cfg->targets);
    }
    for (i = 0; i < cfg->corners; i++) {
        fed += abs_shift_slip_q15(s->slips_q15[i], targets[i], cfg->cal->slip_target_q15);
    }
    abs_friction_step(&s->friction, &cfg->friction, cfg->cal, (uint32_t)v,
                      fed >> cfg->corner_shift);
    inputs.z0_q15 = s->friction.z0_q15;
    inputs.mu_q14 = abs_friction_valid(&s->friction, cfg->cal) ? abs_friction_mu_q14(&s->friction)
                                                                : 0;
    abs_yaw_delay_limits(core, demand, v, limits);
    if (cfg->cornering.channel_mask != 0u) {
        const int32_t *inertial = s->supervisor.streams[cfg->inertial_stream].values;
        int32_t share = abs_cornering_utilisation_q15(&cfg->cornering, v, inertial[0],
                                                      inertial[1], inputs.mu_q14);
        cap = abs_cornering_cap_q15(&cfg->cornering, share, cfg->cal->slip_target_q15);
    }
    for (c = 0; c < cfg->channels; c++) {
        const uint8_t *wheels = cfg->channel_wheels[c];
        int32_t count = cfg->channel_wheel_count[c];
        int32_t slip = s->slips_q15[wheels[0]];
        int32_t target = targets[wheels[0]];
        int32_t torque;
        int controlled = 0;
        int32_t w;
        if (count == 2) {
            slip = s->slips_q15[wheels[1]] > slip ? s->slips_q15[wheels[1]] : slip;
            target = targets[wheels[1]] < target ? targets[wheels[1]] : target;
        }
        if (((((uint32_t)cfg->cornering.channel_mask >> (uint32_t)c) & 1u) != 0u)
            && (cap < target)) {
            target = cap; /* a rear channel in a turn (abs_cornering.h) */
        }
        torque = cfg->entry_api->entry_step(core, c, slip, target, v, limits[wheels[0]], &inputs,
                                            &controlled);
        if (degraded && torque > (int32_t)s->commands_dnm[c]) {
            torque = s->commands_dnm[c]; /* the wheel speeds are not trusted: never build */
        }
        for (w = 0; w < count; w++) {
            torques[wheels[w]] = torque;
            if (controlled) {
                mask |= 1 << wheels[w];
            }
        }
    }
    for (i = 0; degraded_wheels != 0 && i < cfg->corners; i++) {
        if (((degraded_wheels >> i) & 1U) != 0) {
            /* Its own slip is its partner's: the partner's controller sets the axle. */
            if (cfg->channel_wheel_count[cfg->channel_of[i]] == 1) {
                int32_t partner = torques[cfg->supervisor.wheels.partners[i]];
                torques[i] = partner < demand[i] ? partner : demand[i];
            }
            mask &= ~(1 << i);
        }
    }
    *mu_split_out = abs_yaw_delay_held(core, torques, limits, demand);
    cfg->observer_api->observer_observe(core, targets);
    *mask_out = mask;
}

/*
 * One control tick, driven by a wheel-speed frame (valid or not) (EcuCore.step).
 *
 * Scaling and overflow: torques within [0, torque_max_dnm <= 65535]; see each module.
 */
void abs_core_step(abs_core_t *core, const abs_sample_t *sample, abs_core_outputs_t *outputs)
{
    abs_core_state_t *s = &core->state;
    abs_core_config_t *cfg = &core->config;
    int32_t lost_frames = 0;
    int accepted = abs_supervisor_step(&s->supervisor, &cfg->supervisor, sample, braking(core),
                                       &lost_frames);
    int32_t demand[ABS_CORNERS_MAX];
    int32_t torques[ABS_CORNERS_MAX];
    int32_t mask = 0;
    int32_t mu_split = 0;
    int32_t v = cfg->speed_api->speed_step(core, accepted, 1 + lost_frames, braking(core));
    int32_t i;
    transition(core, v);
    cfg->observer_api->observer_begin(core);
    demands(core, demand);
    if (s->mode.state == ABS_STATE_ACTIVE) {
        control(core, v, demand, torques, &mask, &mu_split);
    } else {
        for (i = 0; i < cfg->corners; i++) {
            torques[i] = demand[i];
        }
    }
    for (i = 0; i < cfg->channels; i++) {
        s->commands_dnm[i] = (uint16_t)torques[cfg->channel_wheels[i][0]];
    }
    cfg->observer_api->observer_end(core, torques);
    keep_outputs(core, torques, mask, mu_split);
    abs_core_outputs(core, outputs);
}

/*
 * The node's watchdog expired: no wheel-speed frame for its timeout (EcuCore.watchdog).  The
 * torques are informative only (there is no frame to answer).
 */
void abs_core_watchdog(abs_core_t *core, abs_core_outputs_t *outputs)
{
    int32_t demand[ABS_CORNERS_MAX];
    if (abs_supervisor_wheel_timeout(&core->state.supervisor, &core->config.supervisor)) {
        transition(core, core->config.speed_api->speed_now(core));
    }
    demands(core, demand);
    keep_outputs(core, demand, 0, 0);
    abs_core_outputs(core, outputs);
}
