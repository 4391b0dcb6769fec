/*
 * abs_controller_bangbang.c - bang-bang slip control (mirror of ecu/controller_bangbang.py).
 */
#include "abs_controller_bangbang.h"

#include "abs_controllers.h"
#include "abs_core.h"
#include "abs_q15.h"

#define BANGBANG_RATE_MAX ((int32_t)1 << 20)

/*
 * R * dt for this tick, at least 1 (BangBangController.__init__).  Returns 0, or -1 for a rate
 * outside [1, 2^20] (the C domain).
 *
 * Scaling and overflow: rate (<= 2^20) x tick (<= 10^4) < 2^34 in int64, rounded / 1000.
 */
int abs_bangbang_init(abs_bangbang_config_t *config, abs_bangbang_t *bb,
                      const abs_calibration_t *cal, int32_t tick_us)
{
    int64_t step;
    config->step_dnm = 1;
    if (cal->bangbang_rate_dnm_per_ms <= 0 || cal->bangbang_rate_dnm_per_ms > BANGBANG_RATE_MAX) {
        return -1;
    }
    step = abs_div_round_i64((int64_t)cal->bangbang_rate_dnm_per_ms * tick_us, 1000);
    config->step_dnm = (int32_t)(step < 1 ? 1 : step);
    bb->torque_dnm = 0;
    return 0;
}

void abs_bangbang_reset(abs_bangbang_t *bb, const abs_calibration_t *cal, int32_t limit_dnm)
{
    bb->torque_dnm = abs_sat_range_i32(cal->prefill_dnm, 0, limit_dnm > 0 ? limit_dnm : 0);
}

/* Take over from the first build (BangBangController.start_from). */
void abs_bangbang_start_from(abs_bangbang_t *bb, const abs_calibration_t *cal, int32_t limit_dnm,
                             int32_t torque_dnm)
{
    bb->torque_dnm = abs_sat_range_i32(torque_dnm, 0,
                                       abs_sat_range_i32(limit_dnm, 0, cal->torque_max_dnm));
}

/*
 * One tick -> torque within [0, min(T_max, limit)] (BangBangController.step).
 *
 * Scaling and overflow: E = target - slip saturated to 1.15, only its sign used; the torque
 * (<= 2^16) plus one step (< 2^24) cannot overflow int32 before it is held in the window.
 */
int32_t abs_bangbang_step(abs_bangbang_t *bb, const abs_bangbang_config_t *config,
                          const abs_calibration_t *cal, const abs_control_inputs_t *inputs)
{
    int32_t limit = abs_sat_range_i32(inputs->limit_dnm, 0, cal->torque_max_dnm);
    int32_t error_q15 = abs_ssat16((int64_t)cal->slip_target_q15 - inputs->slip_q15);
    int32_t delta = error_q15 > 0 ? config->step_dnm : -config->step_dnm;
    bb->torque_dnm = abs_sat_range_i32(bb->torque_dnm + delta, 0, limit);
    return bb->torque_dnm;
}

/* -- the controller interface (abs_controllers.h) ------------------------------------------ */

static int bangbang_init(abs_controller_env_t *env, abs_controller_state_t *state)
{
    return abs_bangbang_init(&env->controller.bangbang, &state->bangbang, env->cal,
                             env->tick_us) == 0 ? ABS_INIT_OK : ABS_INIT_BANGBANG;
}

static void bangbang_reset(abs_controller_state_t *state, const abs_controller_env_t *env,
                           int32_t limit_dnm)
{
    abs_bangbang_reset(&state->bangbang, env->cal, limit_dnm);
}

/* Never called by a core: bang-bang does not use the first build, whose hand-over is the only
 * caller (BangBangController.uses_first_build); kept so that every controller has it. */
static void bangbang_start_from(abs_controller_state_t *state, const abs_controller_env_t *env,
                                int32_t limit_dnm, int32_t torque_dnm)
{
    abs_bangbang_start_from(&state->bangbang, env->cal, limit_dnm, torque_dnm);
}

static int32_t bangbang_step(abs_controller_state_t *state, const abs_controller_env_t *env,
                             const abs_control_inputs_t *inputs)
{
    return abs_bangbang_step(&state->bangbang, &env->controller.bangbang, env->cal, inputs);
}

static int32_t bangbang_z0(const abs_controller_state_t *state)
{
    (void)state;
    return 0;
}

const abs_controller_api_t abs_controller_bangbang = {
    "bang-bang", "bangbang", 0, bangbang_init, bangbang_reset, bangbang_start_from,
    bangbang_step, bangbang_z0,
};
