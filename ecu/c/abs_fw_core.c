/*
 * abs_fw_core.c - supervise, estimate the reference speed, slips, mode, and per channel the
 * slip target, the first cycle and the controller (mirror of ecu/four_wheel_core.py, method by
 * method).
 */
#include "abs_fw_core.h"

#include <string.h>

#include "abs_codes.h"
#include "abs_q15.h"
#include "abs_supervision.h"

#define FL 0
#define FR 1
#define RL 2
#define RR 3

/* -- one controller per channel, through the controller interface (abs_controllers.h) -- */

static void channel_reset(abs_fw_core_t *core, int index, int32_t limit_dnm)
{
    abs_fw_core_config_t *cfg = &core->config;
    cfg->controller_api->reset(&core->state.controllers[index], &cfg->controller[index >> 1],
                               limit_dnm);
}

/* -- init --------------------------------------------------------------------------------- */

int abs_fw_core_init(abs_fw_core_t *core, const abs_fw_calibration_t *fw,
                     const abs_calibration_t *front_cal, const abs_calibration_t *rear_cal,
                     const abs_fuzzy_table_q15_t *table, int32_t tick_us, int32_t variant,
                     int32_t z0_fixed_q15, int32_t adaptive, int32_t rear_axle)
{
    abs_fw_core_config_t *cfg = &core->config;
    abs_fw_core_state_t *s = &core->state;
    int32_t front_rate;
    int i;
    int status;
    memset(core, 0, sizeof *core);
    if (tick_us < 1 || tick_us > ABS_TICK_US_MAX) {
        return ABS_INIT_TICK;
    }
    cfg->controller_api = abs_controller_by_id(variant);
    if (cfg->controller_api == NULL) {
        return ABS_INIT_VARIANT;
    }
    if (front_cal->debounce_limit < 1 || front_cal->debounce_limit > 0xFF
        || front_cal->torque_max_dnm < 1 || front_cal->torque_max_dnm > 0xFFFF) {
        return ABS_INIT_CALIBRATION;
    }
    for (i = 0; i < ABS_FW_CLASSES; i++) {
        if (fw->classes[i].count < 2 || fw->classes[i].count > ABS_FW_CURVE_POINTS_MAX) {
            return ABS_FW_INIT_FOUR_WHEEL;
        }
    }
    if (fw->ref_pullup_shift < 0 || fw->ref_pullup_shift > 8
        || fw->wheel_friction_lpf_shift < 0 || fw->wheel_friction_lpf_shift > 8) {
        return ABS_FW_INIT_FOUR_WHEEL;
    }
    cfg->fw = fw;
    cfg->cal[0] = front_cal;
    cfg->cal[1] = rear_cal;
    cfg->tick_us = tick_us;
    cfg->variant = (uint8_t)variant;
    cfg->select_low = (uint8_t)(rear_axle < 0 ? fw->rear_select_low == 1 : rear_axle == 1);
    abs_fw_supervisor_init(&cfg->supervisor, &s->supervisor, front_cal, fw, tick_us);
    abs_mode_init(&s->mode);
    abs_reference_speed_init(&cfg->reference, &s->reference, fw, tick_us);
    if (abs_friction_init(&cfg->friction, &s->friction, front_cal, tick_us) != 0) {
        return ABS_INIT_FRICTION;
    }
    abs_controller_env_init(&cfg->controller[0], front_cal, table, tick_us, z0_fixed_q15);
    abs_controller_env_init(&cfg->controller[1], rear_cal, table, tick_us, z0_fixed_q15);
    for (i = 0; i < 4; i++) {
        status = cfg->controller_api->init(&cfg->controller[i >> 1], &s->controllers[i]);
        if (status != ABS_INIT_OK) {
            return status;
        }
    }
    cfg->targets.classes = fw->classes;
    cfg->targets.default_q15 = front_cal->slip_target_q15;
    cfg->targets.rate_q15_per_tick = fw->slip_target_rate_q15_per_ms * tick_us / 1000;
    if (cfg->targets.rate_q15_per_tick < 1) {
        cfg->targets.rate_q15_per_tick = 1;
    }
    cfg->targets.votes_needed = fw->slip_target_votes;
    cfg->targets.adaptive = adaptive != 0;
    cfg->targets.settle_windows = 0; /* SlipTargetSelector's default: no settle windows */
    for (i = 0; i < 4; i++) {
        abs_slip_target_reset(&s->targets[i], &cfg->targets);
        if (abs_wheel_friction_init(&cfg->wheel_friction[i], &s->wheel_friction[i], fw, tick_us,
                                    i < 2) != 0
            || abs_actuator_model_init(&cfg->actuator, &s->actuators[i], fw->hydraulic_dead_time_us,
                                       fw->hydraulic_lag_us, tick_us) != 0) {
            return ABS_FW_INIT_FOUR_WHEEL;
        }
    }
    cfg->gma_rate_per_tick = fw->gma_rate_dnm_per_ms * tick_us / 1000;
    front_rate = fw->pass_build_dnm_per_ms > 0 ? fw->pass_build_dnm_per_ms * tick_us / 1000
                                               : front_cal->torque_max_dnm;
    cfg->pass_rate_per_tick[0] = front_rate;
    cfg->pass_rate_per_tick[1] = (int32_t)(((int64_t)front_rate * fw->rear_gain_share_q15)
                                           >> ABS_Q15_FRAC_BITS);
    if (cfg->pass_rate_per_tick[1] < 1) {
        cfg->pass_rate_per_tick[1] = 1;
    }
    cfg->reentry_hold_ticks = (int32_t)abs_calibration_ticks((int64_t)fw->reentry_hold_ms * 1000,
                                                             tick_us);
    if (cfg->reentry_hold_ticks > 255) {
        cfg->reentry_hold_ticks = 255;
    }
    cfg->exit_ticks = (int32_t)abs_calibration_ticks((int64_t)fw->exit_ms * 1000, tick_us);
    if (cfg->exit_ticks > 255) {
        cfg->exit_ticks = 255;
    }
    return ABS_INIT_OK;
}

void abs_fw_core_pedal(abs_fw_core_t *core, const abs_fw_pedal_sample_t *sample)
{
    (void)abs_fw_pedal_sample(&core->state.supervisor, core->config.cal[0], sample);
}

void abs_fw_core_inertial(abs_fw_core_t *core, const abs_fw_inertial_sample_t *sample)
{
    (void)abs_fw_inertial_sample(&core->state.supervisor, core->config.cal[0], core->config.fw,
                                 sample);
}

/* -- the tick ------------------------------------------------------------------------------ */

static int braking(const abs_fw_supervisor_state_t *sup)
{
    int32_t demand = sup->front_dnm > sup->rear_dnm ? sup->front_dnm : sup->rear_dnm;
    return sup->pedal_applied == 1 && demand > 0;
}

static void transition(abs_fw_core_t *core, int32_t v_mm_s, const uint16_t omega[4])
{
    abs_fw_core_state_t *s = &core->state;
    abs_fw_core_config_t *cfg = &core->config;
    abs_fw_supervisor_state_t *sup = &s->supervisor;
    int fault = abs_fw_qualified_fault(sup, &cfg->supervisor, cfg->cal[0]);
    int latched = abs_fault_is_latched(fault) || fault == ABS_FW_FAULT_INERTIAL_IMPLAUSIBLE;
    int before = abs_mode_update_with(&s->mode, fault, latched, braking(sup), v_mm_s,
                                      sup->good_ticks, cfg->cal[0]->low_speed_off_mm_s,
                                      cfg->supervisor.recovery_ticks);
    int after = s->mode.state;
    int i;
    if (after == before) {
        return;
    }
    if (after == ABS_STATE_FAULT) {
        sup->counters.fault_entries = abs_sat_inc8(sup->counters.fault_entries);
    } else if (before == ABS_STATE_FAULT) {
        abs_fw_clear_qualification(sup);
    }
    if (after == ABS_STATE_ACTIVE) {
        abs_friction_reset(&s->friction, cfg->cal[0], (uint32_t)v_mm_s);
        s->gma_allowance_dnm = (uint16_t)cfg->fw->gma_base_dnm;
        for (i = 0; i < 4; i++) {
            abs_fw_channel_t *channel = &s->channels[i];
            channel->phase = ABS_FW_PASS_THROUGH;
            channel->held = 0;
            channel->ramp_dnm = 0;
            channel->hold_off = 0;
            channel->low_ticks = 0;
            channel->last_slip_q15 = 0;
            channel->entered = 0;
            abs_slip_target_reset(&s->targets[i], &cfg->targets);
            abs_wheel_friction_reset(&s->wheel_friction[i], omega[i]);
        }
    }
}

static int32_t min_target(const abs_fw_core_state_t *s, const int *wheels, int count)
{
    int32_t target = s->targets[wheels[0]].target_q15;
    if (count == 2 && s->targets[wheels[1]].target_q15 < target) {
        target = s->targets[wheels[1]].target_q15;
    }
    return target;
}

/* The hold torque of a class's mu at a wheel's load when the car decelerates at mu*g. */
static int32_t predicted_hold_dnm(const abs_fw_core_t *core, int wheel, int32_t mu_q14)
{
    const abs_fw_core_config_t *cfg = &core->config;
    int32_t predicted_accel = -(int32_t)((mu_q14 * cfg->cal[0]->gravity_mm_s2 + (1 << 13)) >> 14);
    return abs_hold_torque_dnm(cfg->fw, mu_q14,
                               abs_wheel_normal_load_n(&cfg->wheel_friction[wheel], cfg->fw,
                                                       predicted_accel));
}

/* FourWheelCore._enter: classify the road from the torque balance, start the controller. */
static int32_t enter(abs_fw_core_t *core, int index, const int *wheels, int count,
                     const uint16_t omega[4], int32_t limit)
{
    abs_fw_core_state_t *s = &core->state;
    abs_fw_core_config_t *cfg = &core->config;
    const abs_fw_calibration_t *fw = cfg->fw;
    int wheel = (count == 1 || s->slips[wheels[0]] >= s->slips[wheels[1]]) ? wheels[0] : wheels[1];
    int32_t span_us = ABS_FW_ENTRY_SPAN_TICKS * cfg->tick_us;
    int32_t roads[4];
    int32_t accel_now, mu, surface, target, mu_target, hold, start;
    int i;
    for (i = 0; i < 4; i++) {
        roads[i] = abs_road_torque_dnm(fw, s->span_torque_sum[i] / ABS_FW_ENTRY_SPAN_TICKS,
                                       (int32_t)omega[i] - s->span_ago[i], span_us);
    }
    accel_now = abs_braking_accel_mm_s2(fw, roads[0] + roads[1] + roads[2] + roads[3],
                                        cfg->cal[0]->gravity_mm_s2);
    mu = abs_friction_from_torque_q14(
        fw, roads[wheel], abs_wheel_normal_load_n(&cfg->wheel_friction[wheel], fw, accel_now));
    surface = abs_nearest_class(mu, s->slips[wheel], fw->classes);
    for (i = 0; i < count; i++) {
        abs_slip_target_force_class(&s->targets[wheels[i]], &cfg->targets, surface);
    }
    target = min_target(s, wheels, count);
    mu_target = abs_class_mu_q14(&fw->classes[surface - 1], target);
    hold = predicted_hold_dnm(core, wheel, mu_target);
    start = (int32_t)(((int64_t)hold * fw->entry_torque_share_q15) >> ABS_Q15_FRAC_BITS);
    channel_reset(core, index, start < limit ? start : limit);
    s->channels[index].hold_off = (uint8_t)cfg->reentry_hold_ticks;
    s->channels[index].low_ticks = 0;
    s->channels[index].entered = 1;
    return target;
}

/* FourWheelCore._dump: restart the controller from the slipperiest class's hold torque. */
static int32_t dump(abs_fw_core_t *core, int index, const int *wheels, int count, int32_t limit)
{
    abs_fw_core_state_t *s = &core->state;
    abs_fw_core_config_t *cfg = &core->config;
    const abs_fw_surface_class_t *lowest = &cfg->fw->classes[ABS_FW_CLASSES - 1];
    int32_t target = min_target(s, wheels, count);
    int32_t mu = abs_class_mu_q14(lowest, lowest->target_q15);
    int32_t hold = predicted_hold_dnm(core, wheels[0], mu);
    int32_t start = (int32_t)(((int64_t)hold * cfg->fw->entry_torque_share_q15)
                              >> ABS_Q15_FRAC_BITS);
    channel_reset(core, index, start < limit ? start : limit);
    s->channels[index].hold_off = (uint8_t)cfg->reentry_hold_ticks;
    s->channels[index].low_ticks = 0;
    return target;
}

static void control(abs_fw_core_t *core, int32_t v, const uint16_t omega[4],
                    const int32_t demand[4], int32_t torques[4], int32_t *mask_out,
                    int32_t *mu_split_out)
{
    abs_fw_core_state_t *s = &core->state;
    abs_fw_core_config_t *cfg = &core->config;
    const abs_fw_calibration_t *fw = cfg->fw;
    const abs_calibration_t *cal = cfg->cal[0];
    int32_t targets[4];
    int32_t fed[4];
    int32_t limits[4];
    int32_t mask = 0;
    int32_t mu_split = 0;
    int32_t accel;
    abs_control_inputs_t inputs;
    int valid;
    int plan_count;
    int plan_index[4];
    int plan_wheels[4][2];
    int plan_wheel_count[4];
    int32_t plan_slip[4];
    int32_t plan_target[4];
    int i, p;

    for (i = 0; i < 4; i++) {
        targets[i] = abs_slip_target_step(&s->targets[i], &cfg->targets);
    }
    for (i = 0; i < 4; i++) {
        fed[i] = abs_shift_slip_q15(s->slips[i], targets[i], cal->slip_target_q15);
    }
    abs_friction_step(&s->friction, &cfg->friction, cal, (uint32_t)v,
                      (fed[0] + fed[1] + fed[2] + fed[3]) >> 2);
    valid = abs_friction_valid(&s->friction, cal);
    inputs.z0_q15 = s->friction.z0_q15;
    inputs.mu_q14 = valid ? abs_friction_mu_q14(&s->friction) : 0;
    if (s->channels[FL].entered || s->channels[FR].entered) {
        int32_t grown = s->gma_allowance_dnm + cfg->gma_rate_per_tick;
        s->gma_allowance_dnm = (uint16_t)(grown < cal->torque_max_dnm ? grown
                                                                      : cal->torque_max_dnm);
    }
    for (i = 0; i < 4; i++) {
        limits[i] = demand[i];
    }
    for (i = FL; i <= FR; i++) {
        int other = i == FL ? FR : FL;
        if (s->channels[other].entered) {
            int32_t bound = s->channels[other].command_dnm + s->gma_allowance_dnm;
            if (bound < limits[i]) {
                limits[i] = bound;
            }
        }
    }
    if (cfg->select_low) {
        plan_count = 3;
        for (i = 0; i < 2; i++) {
            plan_index[i] = i;
            plan_wheels[i][0] = i;
            plan_wheel_count[i] = 1;
            plan_slip[i] = s->slips[i];
            plan_target[i] = targets[i];
        }
        plan_index[2] = RL;
        plan_wheels[2][0] = RL;
        plan_wheels[2][1] = RR;
        plan_wheel_count[2] = 2;
        plan_slip[2] = s->slips[RL] > s->slips[RR] ? s->slips[RL] : s->slips[RR];
        plan_target[2] = targets[RL] < targets[RR] ? targets[RL] : targets[RR];
    } else {
        plan_count = 4;
        for (i = 0; i < 4; i++) {
            plan_index[i] = i;
            plan_wheels[i][0] = i;
            plan_wheel_count[i] = 1;
            plan_slip[i] = s->slips[i];
            plan_target[i] = targets[i];
        }
    }
    for (i = 0; i < 4; i++) {
        torques[i] = 0;
    }
    for (p = 0; p < plan_count; p++) {
        int index = plan_index[p];
        const int *wheels = plan_wheels[p];
        int count = plan_wheel_count[p];
        int32_t slip = plan_slip[p];
        int32_t target = plan_target[p];
        abs_fw_channel_t *channel = &s->channels[index];
        int32_t limit = limits[index];
        int32_t torque;
        int w;
        if (channel->phase == ABS_FW_PASS_THROUGH) {
            int32_t rate = cfg->pass_rate_per_tick[index >> 1];
            int32_t ramp;
            if (channel->entered) {
                rate = (int32_t)(((int64_t)rate * fw->rebuild_share_q15) >> ABS_Q15_FRAC_BITS);
                if (rate < 1) {
                    rate = 1;
                }
            }
            ramp = channel->ramp_dnm + rate;
            channel->ramp_dnm = (uint16_t)(ramp < cal->torque_max_dnm ? ramp
                                                                      : cal->torque_max_dnm);
            if (((int64_t)slip << ABS_Q15_FRAC_BITS)
                >= (int64_t)target * fw->entry_slip_share_q15) {
                channel->phase = ABS_FW_CONTROL;
                target = enter(core, index, wheels, count, omega, limit);
            }
        } else if (channel->hold_off > 0) {
            channel->hold_off--;
        } else if (((int64_t)(slip - target) << ABS_Q15_FRAC_BITS)
                       >= (int64_t)target * fw->reentry_share_q15
                   && (slip > channel->last_slip_q15 || slip >= ABS_FW_LOCKING_SLIP_Q15)) {
            target = dump(core, index, wheels, count, limit);
        } else if (((int64_t)slip << ABS_Q15_FRAC_BITS)
                       < (int64_t)target * fw->exit_slip_share_q15
                   && v > fw->exit_min_speed_mm_s) {
            channel->low_ticks++;
            if (channel->low_ticks >= cfg->exit_ticks) {
                channel->phase = ABS_FW_PASS_THROUGH;
                channel->ramp_dnm = channel->command_dnm;
                channel->low_ticks = 0;
                for (w = 0; w < count; w++) {
                    abs_slip_target_reset(&s->targets[wheels[w]], &cfg->targets);
                }
                target = cal->slip_target_q15;
            }
        } else {
            channel->low_ticks = 0;
        }
        channel->last_slip_q15 = (int16_t)slip;
        if (channel->phase == ABS_FW_CONTROL) {
            inputs.slip_q15 = abs_shift_slip_q15(slip, target, cal->slip_target_q15);
            inputs.v_mm_s = v;
            inputs.limit_dnm = limit;
            torque = cfg->controller_api->step(&s->controllers[index],
                                               &cfg->controller[index >> 1], &inputs);
            torque = abs_sat_range_i32(torque, 0, limit);
            for (w = 0; w < count; w++) {
                mask |= 1 << wheels[w];
            }
        } else {
            torque = limit < channel->ramp_dnm ? limit : channel->ramp_dnm;
        }
        for (w = 0; w < count; w++) {
            torques[wheels[w]] = torque;
        }
    }
    for (i = FL; i <= FR; i++) {
        uint8_t held = (uint8_t)(torques[i] >= limits[i] && limits[i] < demand[i]);
        s->channels[i].held = held;
        mu_split |= held;
    }
    accel = s->reference.accel_eff_mm_s2;
    for (i = 0; i < 4; i++) {
        int controller = (cfg->select_low && i == RR) ? RL : i;
        int32_t gap = s->slips[i] - targets[i];
        int at_point = s->channels[controller].phase == ABS_FW_CONTROL
                       && (gap < 0 ? -gap : gap) <= fw->wheel_friction_band_q15;
        int32_t mu = abs_wheel_friction_step(&s->wheel_friction[i], &cfg->wheel_friction[i], fw,
                                             abs_actuator_model_torque_dnm(&s->actuators[i]),
                                             omega[i], accel, at_point);
        if (mu >= 0 && abs_wheel_friction_valid(&s->wheel_friction[i], fw)) {
            abs_slip_target_observe(&s->targets[i], &cfg->targets,
                                    abs_wheel_friction_mu_q14(&s->wheel_friction[i], fw),
                                    targets[i]);
        }
    }
    *mask_out = mask;
    *mu_split_out = mu_split;
}

static void keep_outputs(abs_fw_core_t *core, const int32_t torques[4], int32_t mask,
                         int32_t mu_split)
{
    abs_fw_core_state_t *s = &core->state;
    int i;
    for (i = 0; i < 4; i++) {
        s->last_torque_dnm[i] = (uint16_t)torques[i];
        s->last_slips[i] = s->slips[i];
    }
    s->last_active_mask = (uint8_t)mask;
    s->last_mu_split = (uint8_t)mu_split;
    s->last_counters = s->supervisor.counters;
}

void abs_fw_core_outputs(const abs_fw_core_t *core, abs_fw_outputs_t *outputs)
{
    const abs_fw_core_state_t *s = &core->state;
    const abs_fw_core_config_t *cfg = &core->config;
    int i;
    for (i = 0; i < 4; i++) {
        outputs->torque_dnm[i] = s->last_torque_dnm[i];
        outputs->slip_q15[i] = s->last_slips[i];
        outputs->slip_target_q15[i] = s->targets[i].target_q15;
        outputs->wheel_mu_q14[i] = (int16_t)abs_wheel_friction_mu_q14(&s->wheel_friction[i],
                                                                     cfg->fw);
        outputs->surface_class[i] = s->targets[i].surface_class;
    }
    outputs->active_mask = s->last_active_mask;
    outputs->mu_split = s->last_mu_split;
    outputs->state = s->mode.state;
    outputs->fault_code = s->mode.fault_code;
    outputs->ref_speed_mm_s = abs_reference_speed_mm_s(&s->reference);
    outputs->ref_state = s->reference.state;
    outputs->ref_age_ticks = s->reference.age_ticks;
    outputs->ref_decel_mm_s2 = (uint16_t)(s->reference.accel_eff_mm_s2 < 0
                                          ? -s->reference.accel_eff_mm_s2 : 0);
    outputs->vehicle_mu_q14 = (int16_t)(abs_friction_valid(&s->friction, cfg->cal[0])
                                        ? abs_friction_mu_q14(&s->friction) : 0);
    outputs->counters = s->last_counters;
}

/*
 * One control tick, driven by a WheelSpeeds4W frame (FourWheelCore.step).
 *
 * Scaling and overflow: see each module; torques within [0, torque_max_dnm <= 65535].
 */
void abs_fw_core_step(abs_fw_core_t *core, const abs_fw_wheel_speeds_sample_t *sample,
                      abs_fw_outputs_t *outputs)
{
    abs_fw_core_state_t *s = &core->state;
    abs_fw_core_config_t *cfg = &core->config;
    const abs_fw_calibration_t *fw = cfg->fw;
    const abs_calibration_t *cal = cfg->cal[0];
    abs_fw_supervisor_state_t *sup = &s->supervisor;
    int accepted = abs_fw_wheel_sample(sup, &cfg->supervisor, cal, fw, sample);
    int32_t v, share, front, rear;
    int32_t demand[4], torques[4];
    int32_t mask = 0, mu_split = 0;
    uint16_t omega[4];
    int index;
    int i, k;

    abs_fw_supervisor_tick(sup, &cfg->supervisor, accepted);
    for (i = 0; i < 4; i++) {
        omega[i] = sup->omega_raw[i];
    }
    v = abs_reference_speed_step(&s->reference, &cfg->reference, fw, accepted ? omega : 0,
                                 sup->accel_mm_s2, sup->yaw_raw, braking(sup));
    share = abs_yaw_share_mm_s(sup->yaw_raw, fw->half_track_mm);
    for (i = 0; i < 4; i++) {
        int32_t ground = i % 2 == 0 ? v - share : v + share;
        int32_t omega_mrad = ((int32_t)omega[i] * 125 + 4) >> 3;
        s->slips[i] = (int16_t)abs_slip_q15(omega_mrad, ground > 0 ? ground : 0,
                                            fw->wheel_radius_mm, cal->slip_min_speed_mm_s);
    }
    transition(core, v, omega);
    index = s->omega_history_index;
    for (i = 0; i < 4; i++) {
        int32_t sum = 0;
        s->span_ago[i] = s->omega_history[i][index];
        for (k = 0; k < ABS_FW_ENTRY_SPAN_TICKS; k++) {
            sum += s->torque_history[i][k];
        }
        s->span_torque_sum[i] = sum;
        s->omega_history[i][index] = omega[i];
    }
    front = abs_sat_range_i32(sup->front_dnm, 0, cal->torque_max_dnm);
    rear = abs_sat_range_i32(sup->rear_dnm, 0, cal->torque_max_dnm);
    demand[0] = demand[1] = front;
    demand[2] = demand[3] = rear;
    if (s->mode.state == ABS_STATE_ACTIVE) {
        control(core, v, omega, demand, torques, &mask, &mu_split);
    } else {
        for (i = 0; i < 4; i++) {
            torques[i] = demand[i];
        }
    }
    for (i = 0; i < 4; i++) {
        s->channels[i].command_dnm = (uint16_t)torques[i];
        s->torque_history[i][index] = (uint16_t)abs_actuator_model_step(
            &s->actuators[i], &cfg->actuator, torques[i]);
    }
    s->omega_history_index = (uint8_t)(index + 1 >= ABS_FW_ENTRY_SPAN_TICKS ? 0 : index + 1);
    keep_outputs(core, torques, mask, mu_split);
    abs_fw_core_outputs(core, outputs);
}

void abs_fw_core_watchdog(abs_fw_core_t *core, abs_fw_outputs_t *outputs)
{
    abs_fw_core_state_t *s = &core->state;
    const abs_calibration_t *cal = core->config.cal[0];
    int32_t torques[4];
    int32_t front, rear;
    if (abs_fw_wheel_timeout(&s->supervisor, cal)) {
        transition(core, abs_reference_speed_mm_s(&s->reference), s->supervisor.omega_raw);
    }
    front = abs_sat_range_i32(s->supervisor.front_dnm, 0, cal->torque_max_dnm);
    rear = abs_sat_range_i32(s->supervisor.rear_dnm, 0, cal->torque_max_dnm);
    torques[0] = torques[1] = front;
    torques[2] = torques[3] = rear;
    keep_outputs(core, torques, 0, 0);
    abs_fw_core_outputs(core, outputs);
}
