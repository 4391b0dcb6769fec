/*
 * abs_slip_target.c - classify the road from (lambda, mu), debounce the class, ramp lambda_d
 * (mirror of ecu/slip_target.py, function by function).
 */
#include "abs_slip_target.h"

#include "abs_core.h"
#include "abs_q15.h"

/*
 * lambda - lambda_d + lambda_d,cal, saturated to [0, ABS_Q15_MAX] (shift_slip_q15).
 *
 * Scaling and overflow: three Q15 values, |sum| < 2^17 in int32.
 */
int32_t abs_shift_slip_q15(int32_t slip_q15, int32_t target_q15, int32_t calibrated_q15)
{
    return abs_sat_range_i32(slip_q15 - target_q15 + calibrated_q15, 0, ABS_Q15_MAX);
}

/*
 * mu(lambda) of one class, piecewise linear over its breakpoints, flat beyond the ends
 * (intmath.py pwl_interpolate).
 *
 * Scaling and overflow: abs_pwl_segment_i32 with Delta mu (Q14, < 2^15) x offset (Q15,
 * < 2^15) < 2^30.
 */
int32_t abs_class_mu_q14(const abs_fw_surface_class_t *surface, int32_t slip_q15)
{
    int32_t i;
    if (slip_q15 <= surface->slip_q15[0]) {
        return surface->mu_q14[0];
    }
    for (i = 0; i + 1 < surface->count; i++) {
        int32_t lo = surface->slip_q15[i];
        int32_t hi = surface->slip_q15[i + 1];
        if (slip_q15 <= hi) {
            return abs_pwl_segment_i32(surface->mu_q14[i], surface->mu_q14[i + 1],
                                       slip_q15 - lo, hi - lo);
        }
    }
    return surface->mu_q14[surface->count - 1];
}

/* The class (1-based) whose curve at slip_q15 is nearest mu_q14; ties: the lower
 * (nearest_class). */
int32_t abs_nearest_class(int32_t mu_q14, int32_t slip_q15,
                          const abs_fw_surface_class_t classes[])
{
    int32_t best = 1;
    int32_t best_distance = -1;
    int32_t i;
    for (i = 0; i < ABS_FW_CLASSES; i++) {
        int32_t distance = mu_q14 - abs_class_mu_q14(&classes[i], slip_q15);
        if (distance < 0) {
            distance = -distance;
        }
        if (best_distance < 0 || distance < best_distance) {
            best = i + 1;
            best_distance = distance;
        }
    }
    return best;
}

void abs_slip_target_reset(abs_slip_target_state_t *s, const abs_slip_target_config_t *c)
{
    s->surface_class = 0;
    s->candidate = 0;
    s->votes = 0;
    s->target_q15 = (int16_t)c->default_q15;
    s->settle = 0;
    s->ceiling_q15 = (int16_t)ABS_Q15_MAX;
    s->ceiling_mu_q14 = 0;
    s->peak_mu_q14 = 0;
    s->peak_slip_q15 = 0;
    s->prior_class = 0;
    s->prior_mu_q14 = 0;
    s->trial = 0;
    s->banned = 0;
    s->last_mu_q14 = 0;
    s->tick_mu_q14 = 0;
}

/* The change on trial lost friction: back to the class before, the tried one banned
 * (SlipTargetSelector._revert). */
static void slip_target_revert(abs_slip_target_state_t *s)
{
    s->banned = s->surface_class;
    s->surface_class = s->prior_class;
    s->candidate = 0;
    s->votes = 0;
    s->trial = 0;
}

/* As reset, the ceiling kept (SlipTargetSelector.restart). */
void abs_slip_target_restart(abs_slip_target_state_t *s, const abs_slip_target_config_t *c)
{
    int16_t ceiling = s->ceiling_q15;
    int16_t ceiling_mu = s->ceiling_mu_q14;
    abs_slip_target_reset(s, c);
    s->ceiling_q15 = ceiling;
    s->ceiling_mu_q14 = ceiling_mu;
}

/*
 * One tick's torque-balance mu at the wheel's slip (SlipTargetSelector.note_friction).
 *
 * Scaling and overflow: Q14 values below 2^15; the ceiling's mu + lift < 2^16 in int32.
 */
void abs_slip_target_note_friction(abs_slip_target_state_t *s, const abs_slip_target_config_t *c,
                                   int32_t mu_q14, int32_t slip_q15)
{
    if (c->guard == 0) {
        return;
    }
    s->tick_mu_q14 = (int16_t)mu_q14;
    if (mu_q14 > s->peak_mu_q14) {
        s->peak_mu_q14 = (int16_t)mu_q14;
        s->peak_slip_q15 = (int16_t)slip_q15;
    }
    if (s->ceiling_q15 < ABS_Q15_MAX && mu_q14 > s->ceiling_mu_q14 + c->lift_q14) {
        s->ceiling_q15 = (int16_t)ABS_Q15_MAX;
    }
}

/* A dump: revert a change on trial, cap lambda_d at the cycle's peak slip
 * (SlipTargetSelector.overshot). */
void abs_slip_target_overshot(abs_slip_target_state_t *s, const abs_slip_target_config_t *c)
{
    if (c->guard == 0 || c->adaptive == 0) {
        return;
    }
    if (s->trial > 0u) {
        slip_target_revert(s);
    }
    if (s->peak_mu_q14 == 0) {
        return;
    }
    s->ceiling_q15 = (int16_t)(s->peak_slip_q15 > c->floor_q15 ? s->peak_slip_q15 : c->floor_q15);
    s->ceiling_mu_q14 = s->peak_mu_q14;
    s->peak_mu_q14 = 0;
    s->peak_slip_q15 = 0;
}

/* The class's target held at the ceiling; the default before any class
 * (SlipTargetSelector._goal_q15). */
static int32_t slip_target_goal(const abs_slip_target_state_t *s,
                                const abs_slip_target_config_t *c)
{
    int32_t goal;
    if (c->adaptive == 0 || s->surface_class == 0u) {
        return c->default_q15;
    }
    goal = c->classes[s->surface_class - 1u].target_q15;
    return goal <= s->ceiling_q15 ? goal : s->ceiling_q15;
}

void abs_slip_target_force_class(abs_slip_target_state_t *s, const abs_slip_target_config_t *c,
                                 int32_t surface_class)
{
    s->surface_class = (uint8_t)surface_class;
    s->candidate = 0;
    s->votes = 0;
    s->settle = 0;
    s->peak_mu_q14 = 0;
    s->peak_slip_q15 = 0;
    s->trial = 0;
    if (c->adaptive != 0) {
        s->target_q15 = (int16_t)slip_target_goal(s, c);
    }
}

/*
 * Whether this window's mu is a filter still climbing toward the class in force: it rose by
 * more than rise_q14 since the last window (0: none since a reset) and lies below that class's
 * curve at the slip (SlipTargetSelector._catching_up).
 *
 * Scaling and overflow: Q14 differences (17 bits); the curve lookup as abs_class_mu_q14.
 */
static int slip_target_catching_up(const abs_slip_target_state_t *s,
                                   const abs_slip_target_config_t *c, int32_t mu_q14,
                                   int32_t last_mu_q14, int32_t slip_q15)
{
    int result = 0;
    if ((s->surface_class != 0u) && (last_mu_q14 > 0) && ((mu_q14 - last_mu_q14) > c->rise_q14)) {
        const abs_fw_surface_class_t *in_force = &c->classes[s->surface_class - 1u];
        if (mu_q14 < abs_class_mu_q14(in_force, slip_q15)) {
            result = 1;
        }
    }
    return result;
}

void abs_slip_target_observe(abs_slip_target_state_t *s, const abs_slip_target_config_t *c,
                             int32_t mu_q14, int32_t slip_q15)
{
    int32_t voted;
    /* Judged window to window, whatever this one does (0: the first since a reset). */
    int32_t last_mu_q14 = (int32_t)s->last_mu_q14;
    s->last_mu_q14 = (int16_t)mu_q14;
    if ((c->adaptive != 0) && (s->surface_class != 0u)
        && (s->target_q15 != slip_target_goal(s, c))) {
        s->settle = (uint8_t)c->settle_windows;
        return; /* still ramping to the class's target: no vote, nor in the settle windows */
    }
    if (s->settle > 0u) {
        s->settle--;
        return;
    }
    if (s->trial > 0u) {
        s->trial--;
        if (s->trial == 0u && c->guard != 0 && mu_q14 > s->prior_mu_q14 - c->road_change_q14
            && mu_q14 < s->prior_mu_q14 - c->margin_q14) {
            slip_target_revert(s);
        }
        return;
    }
    if ((c->guard != 0) && (slip_target_catching_up(s, c, mu_q14, last_mu_q14, slip_q15) != 0)) {
        return; /* the estimate still climbs toward the class in force: no vote */
    }
    voted = abs_nearest_class(mu_q14, slip_q15, c->classes);
    if (voted == s->banned) {
        voted = s->surface_class;
    }
    if (s->surface_class == 0u) {
        s->surface_class = (uint8_t)voted;
        s->votes = 0;
        return;
    }
    if (voted == s->surface_class) {
        s->votes = 0;
        return;
    }
    if (voted == s->candidate) {
        s->votes++;
    } else {
        s->candidate = (uint8_t)voted;
        s->votes = 1;
    }
    if (s->votes >= c->votes_needed) {
        if (c->guard != 0 && c->adaptive != 0) {
            /* on trial: judged once its ramp is done */
            s->prior_class = s->surface_class;
            s->prior_mu_q14 = (int16_t)mu_q14;
            s->trial = (uint8_t)c->trial_windows;
        }
        s->surface_class = (uint8_t)voted;
        s->votes = 0;
    }
}

/*
 * Move lambda_d toward the class's target by at most the rate (SlipTargetSelector.step).
 *
 * Scaling and overflow: Q15 differences (17 bits) saturated to +-rate.
 */
int32_t abs_slip_target_step(abs_slip_target_state_t *s, const abs_slip_target_config_t *c)
{
    int32_t goal = slip_target_goal(s, c);
    s->target_q15 = (int16_t)(s->target_q15 + abs_sat_range_i32(goal - s->target_q15,
                                                                 -c->rate_q15_per_tick,
                                                                 c->rate_q15_per_tick));
    return s->target_q15;
}

/* -- FrictionVotes: the quarter car's observer (slip_target.py) ------------------------------ */

static void votes_reset(abs_core_t *core)
{
    (void)core;
}

static void votes_begin(abs_core_t *core)
{
    (void)core;
}

/* A window of the vehicle friction estimate that ends valid votes for every adaptive target
 * whose slip is near it (FrictionVotes.observe). */
static void votes_observe(abs_core_t *core, const int32_t targets[])
{
    abs_core_state_t *s = &core->state;
    const abs_core_config_t *cfg = &core->config;
    int32_t i;
    if ((s->friction.window_tick != 0u) || !abs_friction_valid(&s->friction, cfg->cal)) {
        return;
    }
    for (i = 0; i < cfg->corners; i++) {
        int32_t gap = s->slips_q15[i] - targets[i];
        if (cfg->targets.adaptive && (gap < 0 ? -gap : gap) <= cfg->votes_band_q15) {
            abs_slip_target_observe(&s->targets[i], &cfg->targets,
                                    abs_friction_mu_q14(&s->friction), s->slips_q15[i]);
        }
    }
}

static void votes_end(abs_core_t *core, const int32_t torques[])
{
    (void)core;
    (void)torques;
}

static int32_t votes_wheel_mu(const abs_core_t *core, int32_t corner)
{
    (void)core;
    (void)corner;
    return 0;
}

static void votes_take_applied(abs_core_t *core, int32_t corner, int32_t torque_dnm)
{
    (void)core;
    (void)corner;
    (void)torque_dnm;
}

const abs_observer_api_t abs_observer_friction_votes = {
    .state_member = "",
    .observer_reset = votes_reset,
    .observer_begin = votes_begin,
    .observer_observe = votes_observe,
    .observer_end = votes_end,
    .observer_wheel_mu = votes_wheel_mu,
    .observer_take_applied = votes_take_applied,
};
