/*
 * abs_pass_through.c - the four-wheel car's entry policy: each channel's pass-through, enter,
 * dump and exit cycle (mirror of ecu/pass_through.py, method by method).
 */
#include "abs_pass_through.h"

#include "abs_core.h"
#include "abs_q15.h"

void abs_pass_through_init(abs_pass_through_config_t *config, const abs_fw_calibration_t *fw,
                           const abs_calibration_t *cal, int32_t tick_us)
{
    int32_t c;
    int32_t i;
    int32_t front_rate = fw->pass_build_dnm_per_ms > 0 ? fw->pass_build_dnm_per_ms * tick_us / 1000
                                                       : cal->torque_max_dnm;
    config->pass_rate_per_tick[0] = front_rate;
    config->pass_rate_per_tick[1] = (int32_t)(((int64_t)front_rate * fw->rear_gain_share_q15)
                                              >> ABS_Q15_FRAC_BITS);
    if (config->pass_rate_per_tick[1] < 1) {
        config->pass_rate_per_tick[1] = 1;
    }
    config->reentry_hold_ticks = (int32_t)abs_calibration_ticks((int64_t)fw->reentry_hold_ms * 1000,
                                                                tick_us);
    if (config->reentry_hold_ticks > 255) {
        config->reentry_hold_ticks = 255;
    }
    config->exit_ticks = (int32_t)abs_calibration_ticks((int64_t)fw->exit_ms * 1000, tick_us);
    if (config->exit_ticks > 255) {
        config->exit_ticks = 255;
    }
    config->jump_ticks = (int32_t)abs_calibration_ticks((int64_t)fw->exit_jump_ms * 1000, tick_us);
    if (config->jump_ticks > 255) {
        config->jump_ticks = 255;
    }
    config->grip_top_mu_q14 = 0;
    for (c = 0; c < ABS_FW_CLASSES; c++) {
        int32_t top = 0;
        for (i = 0; i < fw->classes[c].count; i++) {
            top = (fw->classes[c].mu_q14[i] > top) ? fw->classes[c].mu_q14[i] : top;
        }
        config->class_top_mu_q14[c] = top;
        if (top > config->grip_top_mu_q14) {
            config->grip_top_mu_q14 = top;
        }
    }
}

/* The channel shows a grippier road by its friction: its slip below exit_grip_slip_share of
 * the target and every wheel's torque-balance mu, this tick, above the highest its class's
 * curve reaches, by more than exit_grip_margin (PassThroughEntry._grippier).
 *
 * Scaling and overflow: slip x 2^15 (the Q15 scale) < 2^30 against target x share < 2^30
 * (int64, as the exit's); Q14 values (< 2^15). */
static int grippier(const abs_core_t *core, int32_t channel, int32_t slip, int32_t target)
{
    const abs_core_config_t *cfg = &core->config;
    int all = 1;
    int32_t w;
    if (((int64_t)slip * 32768) >= ((int64_t)target * cfg->fw->exit_grip_slip_share_q15)) {
        all = 0;
    }
    for (w = 0; w < (int32_t)cfg->channel_wheel_count[channel]; w++) {
        const abs_slip_target_state_t *t = &core->state.targets[cfg->channel_wheels[channel][w]];
        if ((t->surface_class == 0u)
            || ((int32_t)t->tick_mu_q14
                <= (cfg->pass_through.class_top_mu_q14[t->surface_class - 1u]
                    + cfg->fw->exit_grip_margin_q14))) {
            all = 0;
        }
    }
    return all;
}

/* Every wheel's torque-balance mu, as last noted, above its class's curve at the wheel's slip
 * by more than exit_jump_margin: a mu-jump to a grippier road (PassThroughEntry._jump_shown).
 *
 * Scaling and overflow: Q14 values and their differences (< 2^16). */
static int jump_shown(const abs_core_t *core, int32_t channel)
{
    const abs_core_config_t *cfg = &core->config;
    int all = 1;
    int32_t w;
    for (w = 0; w < (int32_t)cfg->channel_wheel_count[channel]; w++) {
        int32_t wheel = cfg->channel_wheels[channel][w];
        const abs_slip_target_state_t *t = &core->state.targets[wheel];
        if ((t->surface_class == 0u)
            || (((int32_t)t->tick_mu_q14
                 - abs_class_mu_q14(&cfg->fw->classes[t->surface_class - 1u],
                                    core->state.slips_q15[wheel]))
                <= cfg->fw->exit_jump_margin_q14)) {
            all = 0;
        }
    }
    return all;
}

/* A dumped channel's road has shown more than the dump's torque needs: the least torque-balance
 * mu its wheels read past their target since the dump lies exit_jump_margin above the highest
 * the slipperiest class's curve reaches (PassThroughEntry._dump_outgripped).
 *
 * Scaling and overflow: Q14 values (< 2^16). */
static int dump_outgripped(const abs_core_t *core, const abs_pass_through_channel_t *state)
{
    const abs_core_config_t *cfg = &core->config;
    int32_t mu = (int32_t)state->dump_mu_q14;
    return (mu != (int32_t)ABS_DUMP_MU_NONE)
           && (mu > (cfg->pass_through.class_top_mu_q14[ABS_FW_CLASSES - 1]
                     + cfg->fw->exit_jump_margin_q14));
}

/* The class in force on the channel's wheels whose curve reaches the least mu; 0 (unknown) if
 * any wheel has none (PassThroughEntry._slipperiest_class). */
static uint8_t slipperiest_class(const abs_core_t *core, int32_t channel)
{
    const abs_core_config_t *cfg = &core->config;
    uint8_t worst = 0u;
    int known = 1;
    int32_t w;
    for (w = 0; w < (int32_t)cfg->channel_wheel_count[channel]; w++) {
        uint8_t surface = core->state.targets[cfg->channel_wheels[channel][w]].surface_class;
        if (surface == 0u) {
            known = 0;
        } else if ((worst == 0u)
                   || (cfg->pass_through.class_top_mu_q14[surface - 1u]
                       < cfg->pass_through.class_top_mu_q14[worst - 1u])) {
            worst = surface;
        } else {
            /* a grippier class than the worst so far */
        }
    }
    return (known != 0) ? worst : 0u;
}

/* A dumped channel's wheels have been classified since the dump on a grippier road than the one
 * in force at it: every wheel's class now reaches a higher mu (PassThroughEntry._reclassified). */
static int reclassified(const abs_core_t *core, int32_t channel,
                        const abs_pass_through_channel_t *state)
{
    const abs_core_config_t *cfg = &core->config;
    uint8_t now = slipperiest_class(core, channel);
    return (state->dump_class != 0u) && (now != 0u)
           && (cfg->pass_through.class_top_mu_q14[now - 1u]
               > cfg->pass_through.class_top_mu_q14[state->dump_class - 1u]);
}

/* A grippier road: start over as at the first cycle, from this command, with the target the
 * entry will classify again; jumped says what the rebuild follows (PassThroughEntry._exit).
 * Returns the target (the calibration's default). */
static int32_t exit_to_pass_through(abs_core_t *core, int32_t channel, uint8_t jumped)
{
    abs_core_config_t *cfg = &core->config;
    abs_pass_through_channel_t *state = &core->state.entry.pass_through.channels[channel];
    int32_t w;
    state->phase = ABS_PHASE_PASS_THROUGH;
    state->ramp_dnm = core->state.commands_dnm[channel];
    state->jumped = jumped;
    state->low_ticks = 0;
    state->jump_ticks = 0;
    state->dumped = 0;
    state->dump_class = 0;
    for (w = 0; w < (int32_t)cfg->channel_wheel_count[channel]; w++) {
        abs_slip_target_restart(&core->state.targets[cfg->channel_wheels[channel][w]],
                                &cfg->targets);
    }
    return cfg->cal->slip_target_q15;
}

static void pass_through_reset(abs_core_t *core, const int32_t limits[])
{
    int32_t c;
    (void)limits;
    for (c = 0; c < core->config.channels; c++) {
        abs_pass_through_channel_t *channel = &core->state.entry.pass_through.channels[c];
        channel->phase = ABS_PHASE_PASS_THROUGH;
        channel->ramp_dnm = 0;
        channel->hold_off = 0;
        channel->low_ticks = 0;
        channel->last_slip_q15 = 0;
        channel->entered = 0;
        channel->dumped = 0;
        channel->jump_ticks = 0;
        channel->jumped = 0;
        channel->dump_mu_q14 = 0;
        channel->dump_class = 0;
    }
}

static int pass_through_controlled(const abs_core_t *core, int32_t channel)
{
    return core->state.entry.pass_through.channels[channel].phase == ABS_PHASE_CONTROL;
}

static int pass_through_entered(const abs_core_t *core, int32_t channel)
{
    return core->state.entry.pass_through.channels[channel].entered == 1u;
}

static int32_t min_target(const abs_core_t *core, int32_t channel)
{
    const abs_core_config_t *cfg = &core->config;
    const uint8_t *wheels = cfg->channel_wheels[channel];
    int32_t target = core->state.targets[wheels[0]].target_q15;
    if (cfg->channel_wheel_count[channel] == 2u
        && core->state.targets[wheels[1]].target_q15 < target) {
        target = core->state.targets[wheels[1]].target_q15;
    }
    return target;
}

/*
 * The torque that holds mu at a wheel's load once the car decelerates at mu*g
 * (PassThroughEntry._predicted_hold_dnm).
 *
 * Scaling and overflow: mu (Q14 <= 2^15) x g (<= 10^4) < 2^29 (int32), rounded right by 14.
 */
static int32_t predicted_hold_dnm(const abs_core_t *core, int32_t wheel, int32_t mu_q14)
{
    const abs_core_config_t *cfg = &core->config;
    int32_t accel = -(int32_t)((mu_q14 * cfg->cal->gravity_mm_s2 + (1 << 13)) >> 14);
    return abs_hold_torque_dnm(cfg->fw, mu_q14,
                               abs_wheel_normal_load_n(&cfg->torque_balance.wheel_friction[wheel],
                                                       cfg->fw, accel));
}

/*
 * The torque a rebuild after an exit on a mu-jump climbs to at the first cycle's rate
 * (PassThroughEntry._jump_cap_dnm): the grippiest class's hold, or after a dump the hold of the
 * least mu the wheels read past the target since.
 *
 * Scaling and overflow: mu at most the grippiest class's (Q14 < 2^15).
 */
static int32_t jump_cap_dnm(const abs_core_t *core, int32_t wheel,
                            const abs_pass_through_channel_t *state)
{
    int32_t top = core->config.pass_through.grip_top_mu_q14;
    int32_t mu = (int32_t)state->dump_mu_q14;
    if ((state->jumped == (uint8_t)ABS_JUMP_GRIP) || (mu > top)) {
        mu = top;
    }
    return predicted_hold_dnm(core, wheel, mu);
}

/* PassThroughEntry._enter: classify the road from the torque balance, start the controller. */
__attribute__((noinline)) static int32_t enter(abs_core_t *core, int32_t channel, int32_t limit)
{
    abs_core_state_t *s = &core->state;
    const abs_core_config_t *cfg = &core->config;
    const abs_fw_calibration_t *fw = cfg->fw;
    const uint8_t *wheels = cfg->channel_wheels[channel];
    int32_t count = cfg->channel_wheel_count[channel];
    int32_t wheel = (count == 1 || s->slips_q15[wheels[0]] >= s->slips_q15[wheels[1]])
                    ? wheels[0] : wheels[1];
    const int32_t *omega = s->supervisor.streams[0].values;
    int32_t roads[4];
    int32_t accel_now;
    int32_t mu;
    int32_t surface;
    int32_t target;
    int32_t start;
    int32_t i;
    for (i = 0; i < 4; i++) {
        roads[i] = abs_torque_balance_road_dnm(&cfg->torque_balance,
                                               &s->observer.torque_balance, fw, i, omega[i]);
    }
    accel_now = abs_braking_accel_mm_s2(fw, roads[0] + roads[1] + roads[2] + roads[3],
                                        cfg->cal->gravity_mm_s2);
    mu = abs_friction_from_torque_q14(
        fw, roads[wheel],
        abs_wheel_normal_load_n(&cfg->torque_balance.wheel_friction[wheel], fw, accel_now));
    surface = abs_nearest_class(mu, s->slips_q15[wheel], fw->classes);
    for (i = 0; i < count; i++) {
        abs_slip_target_force_class(&s->targets[wheels[i]], &cfg->targets, surface);
    }
    target = min_target(core, channel);
    start = (int32_t)(((int64_t)predicted_hold_dnm(
                           core, wheel, abs_class_mu_q14(&fw->classes[surface - 1], target))
                       * fw->entry_torque_share_q15) >> ABS_Q15_FRAC_BITS);
    abs_core_controller_reset(core, channel, start < limit ? start : limit);
    abs_pass_through_channel_t *state = &s->entry.pass_through.channels[channel];
    state->hold_off = (uint8_t)cfg->pass_through.reentry_hold_ticks;
    state->low_ticks = 0;
    state->jump_ticks = 0;
    state->entered = 1;
    state->dumped = 0;
    state->jumped = 0;
    return target;
}

/* PassThroughEntry._dump: restart the controller from the slipperiest class's hold torque. */
__attribute__((noinline)) static int32_t dump(abs_core_t *core, int32_t channel, int32_t limit)
{
    const abs_core_config_t *cfg = &core->config;
    const abs_fw_surface_class_t *lowest = &cfg->fw->classes[ABS_FW_CLASSES - 1];
    int32_t w;
    int32_t target;
    int32_t mu = abs_class_mu_q14(lowest, lowest->target_q15);
    int32_t start;
    int32_t locking = 0;
    for (w = 0; w < cfg->channel_wheel_count[channel]; w++) {
        abs_slip_target_overshot(&core->state.targets[cfg->channel_wheels[channel][w]],
                                 &cfg->targets);
        if (core->state.slips_q15[cfg->channel_wheels[channel][w]] >= ABS_LOCKING_SLIP_Q15) {
            locking = 1;
        }
    }
    target = min_target(core, channel);
    start = (int32_t)(((int64_t)predicted_hold_dnm(core, cfg->channel_wheels[channel][0], mu)
                       * cfg->fw->entry_torque_share_q15) >> ABS_Q15_FRAC_BITS);
    /* Dumped already and still locking: that hold did not bring the wheel back, and a
       re-dump never raises the torque (PassThroughEntry._dump). */
    if ((core->state.entry.pass_through.channels[channel].dumped != 0U) && (locking != 0)
        && (start > (int32_t)core->state.commands_dnm[channel])) {
        start = (int32_t)core->state.commands_dnm[channel];
    }
    abs_core_controller_reset(core, channel, start < limit ? start : limit);
    core->state.entry.pass_through.channels[channel].hold_off =
        (uint8_t)cfg->pass_through.reentry_hold_ticks;
    core->state.entry.pass_through.channels[channel].low_ticks = 0;
    core->state.entry.pass_through.channels[channel].jump_ticks = 0;
    core->state.entry.pass_through.channels[channel].dumped = 1;
    core->state.entry.pass_through.channels[channel].dump_mu_q14 = (uint16_t)ABS_DUMP_MU_NONE;
    core->state.entry.pass_through.channels[channel].dump_class = slipperiest_class(core, channel);
    return target;
}

/*
 * One ACTIVE tick of a channel (PassThroughEntry.step).
 *
 * Scaling and overflow: slip << 15 < 2^30 against target x share < 2^30, in int64.
 */
/*
 * This tick's mu-jump test for a channel under control (PassThroughEntry.step's `jump`): a
 * dumped channel first keeps the least torque-balance mu its wheels read past the target, short
 * of a lock, then asks dump_outgripped; any other channel asks jump_shown; both only with the
 * slip below exit_slip_share of the target.
 *
 * Not inlined, as enter and dump: its loop's registers stay out of pass_through_step's frame,
 * which lies on the image's worst stack path (abs_core_step > pass_through_step > the
 * controller; inlined, that path took 520 bytes against the 512 the PIL tests hold it to).
 */
static int exit_jump(abs_core_t *core, int32_t channel, int32_t slip, int32_t target)
    __attribute__((noinline));
static int exit_jump(abs_core_t *core, int32_t channel, int32_t slip, int32_t target)
{
    const abs_core_config_t *cfg = &core->config;
    const abs_fw_calibration_t *fw = cfg->fw;
    abs_pass_through_channel_t *state = &core->state.entry.pass_through.channels[channel];
    const uint8_t *wheels = cfg->channel_wheels[channel];
    int32_t w;
    int jump = 0;
    if (state->phase == ABS_PHASE_CONTROL) {
        if (state->dumped != 0u) {
            for (w = 0; w < (int32_t)cfg->channel_wheel_count[channel]; w++) {
                /* Past its target, short of a lock, a wheel uses what its road gives there (a
                 * locked wheel's balance reads only an upper bound); the least since the dump. */
                int32_t wheel_slip = core->state.slips_q15[wheels[w]];
                int32_t mu = core->state.targets[wheels[w]].tick_mu_q14;
                if ((wheel_slip >= target) && (wheel_slip < ABS_LOCKING_SLIP_Q15)
                    && (mu < (int32_t)state->dump_mu_q14)) {
                    state->dump_mu_q14 = (uint16_t)mu;
                }
            }
        }
        if (((int64_t)slip << ABS_Q15_FRAC_BITS) < (int64_t)target * fw->exit_slip_share_q15) {
            if (state->dumped != 0u) {
                jump = dump_outgripped(core, state);
            } else {
                jump = jump_shown(core, channel);
            }
        }
    }
    return jump;
}

static int32_t pass_through_step(abs_core_t *core, int32_t channel, int32_t slip, int32_t target,
                                 int32_t v, int32_t limit, abs_control_inputs_t *inputs,
                                 int *controlled)
{
    abs_core_config_t *cfg = &core->config;
    const abs_fw_calibration_t *fw = cfg->fw;
    const abs_calibration_t *cal = cfg->cal;
    abs_pass_through_channel_t *state = &core->state.entry.pass_through.channels[channel];
    const uint8_t *wheels = cfg->channel_wheels[channel];
    int locking = 0;
    int jump;
    if (cfg->speed_api->speed_rear_released(core) != 0) {
        if (state->phase == ABS_PHASE_CONTROL) {
            /* While the reference axle is released and for a re-entry hold after it, no
             * channel dumps or exits (pass_through.py), except a wheel still slipping on
             * into a lock: that one dumps. */
            state->hold_off = (uint8_t)cfg->pass_through.reentry_hold_ticks;
            if ((slip >= ABS_LOCKING_SLIP_Q15) && (slip > (int32_t)state->last_slip_q15)) {
                locking = 1;
            }
        }
        if (wheels[0] >= 2u) {
            /* The reference axle: released, its channel held (reference_axle.py). */
            *controlled = 1;
            return 0;
        }
    }
    jump = exit_jump(core, channel, slip, target);
    if (state->phase == ABS_PHASE_PASS_THROUGH) {
        int32_t rate = cfg->pass_through.pass_rate_per_tick[wheels[0] >> 1];
        int32_t ramp;
        /* After a mu-jump, the first cycle's rate up to jump_cap_dnm. */
        if (state->entered != 0u
            && !(state->jumped != (uint8_t)ABS_JUMP_NONE
                 && (int32_t)state->ramp_dnm < jump_cap_dnm(core, wheels[0], state))) {
            rate = (int32_t)(((int64_t)rate * fw->rebuild_share_q15) >> ABS_Q15_FRAC_BITS);
            if (rate < 1) {
                rate = 1;
            }
        }
        ramp = state->ramp_dnm + rate;
        state->ramp_dnm = (uint16_t)(ramp < cal->torque_max_dnm ? ramp : cal->torque_max_dnm);
        if (((int64_t)slip << ABS_Q15_FRAC_BITS) >= (int64_t)target * fw->entry_slip_share_q15) {
            state->phase = ABS_PHASE_CONTROL;
            target = enter(core, channel, limit);
        }
    } else if ((state->hold_off > 0u) && (locking == 0)
               && !(jump != 0 && state->dumped != 0u
                    && cfg->speed_api->speed_rear_released(core) == 0)) {
        /* Except a dumped channel whose wheels have spun back up on a road grippier than the
         * dump's torque needs (pass_through.py): that overshoot is over. */
        state->hold_off--;
    } else if (((int64_t)(slip - target) << ABS_Q15_FRAC_BITS)
                   >= (int64_t)target * fw->reentry_share_q15
               && (slip > state->last_slip_q15 || slip >= ABS_LOCKING_SLIP_Q15)) {
        target = dump(core, channel, limit);
    } else if ((state->dumped != 0u) && (slip < target) && (reclassified(core, channel, state) != 0)) {
        /* The wheels' friction windows have shown, since the dump, a grippier road than the one
         * in force at it: rebuild at the first cycle's rate up to what its class holds at the
         * target (pass_through.py). */
        uint8_t surface = slipperiest_class(core, channel);
        state->dump_mu_q14 = (uint16_t)abs_class_mu_q14(&fw->classes[surface - 1u], target);
        target = exit_to_pass_through(core, channel, (uint8_t)ABS_JUMP_DUMPED);
    } else if (((((int64_t)slip << ABS_Q15_FRAC_BITS) < (int64_t)target * fw->exit_slip_share_q15)
                || (grippier(core, channel, slip, target) != 0))
               && (v > fw->exit_min_speed_mm_s || state->dumped != 0u)) {
        /* Below exit_min_speed only after a dump (pass_through.py): only the exit's rebuild
         * ramp takes the slipperiest class's torque back up on a grippier road. */
        state->low_ticks++;
        if (jump != 0) {
            state->jump_ticks++;
        } else {
            state->jump_ticks = 0;
        }
        if (state->low_ticks >= cfg->pass_through.exit_ticks
            || state->jump_ticks >= cfg->pass_through.jump_ticks) {
            uint8_t jumped;
            if ((int32_t)state->jump_ticks < cfg->pass_through.jump_ticks) {
                jumped = (uint8_t)ABS_JUMP_NONE;
            } else if (state->dumped != 0u) {
                jumped = (uint8_t)ABS_JUMP_DUMPED;
            } else {
                jumped = (uint8_t)ABS_JUMP_GRIP;
            }
            target = exit_to_pass_through(core, channel, jumped);
        }
    } else {
        state->low_ticks = 0;
        state->jump_ticks = 0;
    }
    state->last_slip_q15 = (int16_t)slip;
    if (state->phase == ABS_PHASE_CONTROL) {
        inputs->slip_q15 = abs_shift_slip_q15(slip, target, cal->slip_target_q15);
        inputs->v_mm_s = v;
        inputs->limit_dnm = limit;
        *controlled = 1;
        return abs_sat_range_i32(abs_core_controller_step(core, channel, inputs), 0, limit);
    }
    *controlled = 0;
    return limit < state->ramp_dnm ? limit : state->ramp_dnm;
}

const abs_entry_api_t abs_entry_pass_through = {
    .state_member = "pass_through",
    .entry_reset = pass_through_reset,
    .entry_step = pass_through_step,
    .entry_controlled = pass_through_controlled,
    .entry_entered = pass_through_entered,
};
