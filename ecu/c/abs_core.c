/*
 * abs_core.c - supervise, slip, mode transition, friction estimate, controller, outputs
 * (mirror of ecu/core.py).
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

/* Keep this tick's results and the counters (EcuCore._make_outputs). */
static void make_outputs(abs_core_t *core, int32_t torque_dnm, int32_t abs_active,
                         int32_t lam_q15)
{
    abs_core_last_t *last = &core->state.last;
    last->counters = core->state.supervisor.counters;
    last->torque_dnm = (uint16_t)torque_dnm;
    last->abs_active = (uint8_t)abs_active;
    last->slip_q15 = (int16_t)lam_q15;
}

/* The latest outputs (EcuCore.outputs): the kept results and the live state. */
void abs_core_outputs(const abs_core_t *core, abs_core_outputs_t *outputs)
{
    const abs_core_state_t *s = &core->state;
    int valid = abs_friction_valid(&s->friction, core->config.cal);
    outputs->counters = s->last.counters;
    outputs->torque_dnm = s->last.torque_dnm;
    outputs->abs_active = s->last.abs_active;
    outputs->slip_q15 = s->last.slip_q15;
    outputs->state = s->mode.state;
    outputs->fault_code = s->mode.fault_code;
    outputs->surface_class = s->friction.surface_class;
    outputs->z0_q15 = (int16_t)core->config.controller_api->z0_in_use_q15(&s->controller);
    outputs->friction_q14 = (int16_t)(valid ? abs_friction_mu_q14(&s->friction) : 0);
}

/*
 * Build the core: calibration (kept by pointer, as a const block in flash), table, tick,
 * controller id (abs_controllers.c) and the fixed zero (ABS_Z0_NONE: none).  Returns
 * ABS_INIT_OK or the first check that failed (abs_core.h, "Domain").
 */
int abs_core_init(abs_core_t *core, const abs_calibration_t *cal,
                  const abs_fuzzy_table_q15_t *table, int32_t tick_us, int32_t variant,
                  int32_t z0_fixed_q15)
{
    abs_core_config_t *cfg = &core->config;
    int status = check_domain(cal, tick_us);
    memset(core, 0, sizeof *core);
    if (status != ABS_INIT_OK) {
        return status;
    }
    cfg->controller_api = abs_controller_by_id(variant);
    if (cfg->controller_api == NULL) {
        return ABS_INIT_VARIANT;
    }
    cfg->cal = cal;
    cfg->tick_us = tick_us;
    cfg->variant = (uint8_t)variant;
    abs_controller_env_init(&cfg->controller, cal, table, tick_us, z0_fixed_q15);
    if (abs_supervisor_init(&cfg->supervisor, &core->state.supervisor, cal, tick_us) != 0) {
        return ABS_INIT_SUPERVISOR;
    }
    abs_mode_init(&core->state.mode);
    if (abs_friction_init(&cfg->friction, &core->state.friction, cal, tick_us) != 0) {
        return ABS_INIT_FRICTION;
    }
    abs_first_build_config(&cfg->first_build, cal, tick_us);
    core->state.first_build.ticks = ABS_FIRST_BUILD_DONE;  /* FirstBuildState(): not active */
    status = cfg->controller_api->init(&cfg->controller, &core->state.controller);
    if (status != ABS_INIT_OK) {
        return status;
    }
    cfg->slip_target.default_q15 = cal->slip_target_q15;
    cfg->slip_target.rate_q15_per_tick = 1;
    cfg->slip_target.votes_needed = 1;
    abs_slip_target_reset(&core->state.slip_target, &cfg->slip_target);
    make_outputs(core, 0, 0, 0);
    return ABS_INIT_OK;
}

void abs_core_set_adaptive(abs_core_t *core, const abs_fw_surface_class_t *classes,
                           int32_t rate_q15_per_tick, int32_t votes_needed, int32_t band_q15,
                           int32_t settle_windows)
{
    abs_slip_target_config_t *c = &core->config.slip_target;
    core->config.slip_target_band_q15 = band_q15;
    c->classes = classes;
    c->rate_q15_per_tick = rate_q15_per_tick;
    c->votes_needed = votes_needed;
    c->settle_windows = settle_windows;
    c->adaptive = 1;
    core->config.adaptive = 1;
    abs_slip_target_reset(&core->state.slip_target, c);
}

/* Take a DriverBrakeDemand frame (between ticks; it acts from the next tick). */
void abs_core_pedal(abs_core_t *core, const abs_pedal_sample_t *sample)
{
    (void)abs_supervisor_pedal_sample(&core->state.supervisor, core->config.cal, sample);
}

/* The mode transition and what entering or leaving a state implies (EcuCore._transition). */
static void transition(abs_core_t *core, int32_t v_mm_s)
{
    abs_core_state_t *s = &core->state;
    abs_core_config_t *cfg = &core->config;
    abs_supervisor_state_t *sup = &s->supervisor;
    /* The demand test cannot fail once PedalApplied is 1: the supervisor stores a pedal sample
     * only if it is consistent, and (applied 1, demand 0) is not (abs_supervisor_pedal_sample;
     * the state starts at (0, 0)).  Kept as the Python's expression (ccoverage UNREACHABLE). */
    int braking = sup->pedal_applied == 1 && sup->pedal_demand_dnm > 0;
    int fault = abs_supervisor_qualified_fault(sup, &cfg->supervisor, cfg->cal);
    int before = abs_mode_update(&s->mode, fault, braking, v_mm_s, sup->good_ticks,
                                 cfg->cal->low_speed_off_mm_s, cfg->supervisor.recovery_ticks);
    int after = s->mode.state;
    if (after == before) {
        return;
    }
    if (after == ABS_STATE_FAULT) {
        sup->counters.fault_entries = abs_sat_inc8(sup->counters.fault_entries);
    } else if (before == ABS_STATE_FAULT) {
        abs_supervisor_clear_qualification(sup);
    }
    if (after == ABS_STATE_ACTIVE) {
        int32_t limit = abs_sat_range_i32(sup->pedal_demand_dnm, 0, cfg->cal->torque_max_dnm);
        cfg->controller_api->reset(&s->controller, &cfg->controller, limit);
        abs_friction_reset(&s->friction, cfg->cal, (uint32_t)v_mm_s);
        if (cfg->adaptive) {
            abs_slip_target_reset(&s->slip_target, &cfg->slip_target);
        }
        abs_first_build_reset(&s->first_build, &cfg->first_build);
    }
}

/*
 * One control tick, driven by a WheelSpeed frame (valid or not) (EcuCore.step).
 *
 * Scaling and overflow: v <= 10^5 and omega <= 10^6 (accepted samples only), torques within
 * [0, torque_max_dnm <= 65535]; see each module.
 */
void abs_core_step(abs_core_t *core, const abs_wheel_speed_sample_t *sample,
                   abs_core_outputs_t *outputs)
{
    abs_core_state_t *s = &core->state;
    abs_core_config_t *cfg = &core->config;
    const abs_calibration_t *cal = cfg->cal;
    int accepted = abs_supervisor_wheel_sample(&s->supervisor, &cfg->supervisor, cal, sample);
    int32_t v;
    int32_t lam;
    int32_t limit;
    int32_t torque;
    int32_t active;
    abs_supervisor_tick(&s->supervisor, &cfg->supervisor, accepted);
    v = (int32_t)s->supervisor.v_mm_s;
    lam = abs_slip_q15((int32_t)s->supervisor.omega_mrad_s, v, cal->wheel_radius_mm,
                       cal->slip_min_speed_mm_s);
    transition(core, v);
    limit = abs_sat_range_i32(s->supervisor.pedal_demand_dnm, 0, cal->torque_max_dnm);
    if (s->mode.state == ABS_STATE_ACTIVE) {
        abs_control_inputs_t inputs;
        int valid;
        int32_t fed = lam;
        int32_t target = 0;
        if (cfg->adaptive) {
            /* EcuCore's adaptive slip target: the slip relative to lambda_d (slip_target.py) */
            target = abs_slip_target_step(&s->slip_target, &cfg->slip_target);
            fed = abs_shift_slip_q15(lam, target, cal->slip_target_q15);
        }
        abs_friction_step(&s->friction, &cfg->friction, cal, (uint32_t)v, fed);
        valid = abs_friction_valid(&s->friction, cal);
        if (cfg->adaptive && s->friction.window_tick == 0 && valid
            && (lam - target < 0 ? target - lam : lam - target) <= cfg->slip_target_band_q15) {
            abs_slip_target_observe(&s->slip_target, &cfg->slip_target,
                                    abs_friction_mu_q14(&s->friction), lam);
        }
        inputs.slip_q15 = fed;
        inputs.v_mm_s = v;
        inputs.limit_dnm = limit;
        inputs.z0_q15 = s->friction.z0_q15;
        inputs.mu_q14 = valid ? abs_friction_mu_q14(&s->friction) : 0;
        /* bang-bang builds the torque itself (BangBangController.uses_first_build); the first
         * build and the regulator see the slip relative to lambda_d (fed) */
        if (s->first_build.ticks != ABS_FIRST_BUILD_DONE
            && cfg->controller_api->uses_first_build) {
            torque = abs_first_build_step(&s->first_build, &cfg->first_build, cal, fed, v, limit);
            if (s->first_build.ticks == ABS_FIRST_BUILD_DONE) {
                cfg->controller_api->start_from(&s->controller, &cfg->controller, limit, torque);
            }
        } else {
            torque = abs_sat_range_i32(
                cfg->controller_api->step(&s->controller, &cfg->controller, &inputs), 0, limit);
            if (cfg->controller_api->uses_first_build) {
                abs_first_build_track(&s->first_build, &cfg->first_build, cal, fed, torque);
                if (fed >= cal->first_build_rearm_slip_q15) {
                    abs_first_build_rearm(&s->first_build, &cfg->first_build);
                }
            }
        }
        /* Belt and braces: whatever a variant does, the window holds. */
        torque = abs_sat_range_i32(torque, 0, limit);
        active = 1;
    } else {
        torque = limit;
        active = 0;
    }
    make_outputs(core, torque, active, lam);
    abs_core_outputs(core, outputs);
}

/*
 * The node's watchdog expired: no WheelSpeed frame for its timeout (EcuCore.watchdog).  The
 * torque is informative only (there is no frame to answer).
 */
void abs_core_watchdog(abs_core_t *core, abs_core_outputs_t *outputs)
{
    abs_core_state_t *s = &core->state;
    const abs_calibration_t *cal = core->config.cal;
    int32_t limit;
    if (abs_supervisor_wheel_timeout(&s->supervisor, cal)) {
        transition(core, (int32_t)s->supervisor.v_mm_s);
    }
    limit = abs_sat_range_i32(s->supervisor.pedal_demand_dnm, 0, cal->torque_max_dnm);
    make_outputs(core, limit, 0, s->last.slip_q15);
    abs_core_outputs(core, outputs);
}
