/*
 * abs_controllers.c - the table of controllers (ecu/variants.py CONTROLLER_TABLE), made from
 * ABS_CONTROLLER_LIST: a controller's id is its index here, its name the table entry's.
 */
#include "abs_controllers.h"

#include <stddef.h>

#include "abs_core.h"

/* One entry per controller of ABS_CONTROLLER_LIST (abs_controllers.h), in its order. */
#define ABS_CONTROLLER_ENTRY(api) &(api),
static const abs_controller_api_t *const controllers[] = {
    ABS_CONTROLLER_LIST(ABS_CONTROLLER_ENTRY)
};

const abs_controller_api_t *abs_controller_by_id(int32_t id)
{
    if (id < 0 || (uint32_t)id >= sizeof controllers / sizeof controllers[0]) {
        return NULL;
    }
    return controllers[id];
}

void abs_controller_env_init(abs_controller_env_t *env, const abs_calibration_t *cal,
                             const abs_fuzzy_table_q15_t *table, int32_t tick_us,
                             int32_t z0_fixed_q15)
{
    env->cal = cal;
    env->table = table;
    env->tick_us = tick_us;
    env->z0_given = (uint8_t)(z0_fixed_q15 != ABS_Z0_NONE);
    env->z0_q15 = z0_fixed_q15 == ABS_Z0_NONE ? cal->z0_default_q15 : z0_fixed_q15;
    env->z0_scheduled = 0;
    env->gains_scheduled = 0;
    abs_fuzzy_pi_config(&env->fuzzy, cal, tick_us);
}
