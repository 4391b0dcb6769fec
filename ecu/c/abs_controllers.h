/*
 * abs_controllers.h - the one controller interface of the firmware, and the table of
 * controllers by name (mirror of ecu/controller_interface.py SlipController and
 * ecu/variants.py CONTROLLER_TABLE).
 *
 * A core runs a controller only through its abs_controller_api_t (a struct of function
 * pointers, as a Zephyr driver's API struct): init, reset, start_from, step and the zero in use.
 * Each controller's source defines its API object next to its functions; ABS_CONTROLLER_LIST
 * at the end of this header names them, and a controller's id is its place there (what
 * abs_core_init takes).  Adding a controller is three files: its source and header
 * (abs_controller_<law>.c/.h, which the build finds by name), and this one: its header's
 * include, its state's member of abs_controller_state_t (and of abs_controller_config_t if it
 * derives constants), and its line in ABS_CONTROLLER_LIST.
 */
#ifndef ABS_CONTROLLERS_H
#define ABS_CONTROLLERS_H

#include <stdint.h>

#include "abs_calibration.h"
#include "abs_controller.h"
#include "abs_controller_bangbang.h"
#include "abs_controller_pid.h"
#include "abs_fuzzy_table.h"

/* cffi:begin */
/* The controllers' states share one place (one controller type runs per core). */
typedef union {
    abs_flc_vzlc_t flc_vzlc;
    abs_flc_t flc;
    abs_pid_t pid;
    abs_bangbang_t bangbang;
} abs_controller_state_t;

/* The controllers' own constants, derived by their init. */
typedef union {
    abs_pid_config_t pid;
    abs_bangbang_config_t bangbang;
} abs_controller_config_t;

/*
 * What one controller instance runs with besides its state: its calibration (a channel's),
 * the fuzzy table, the fuzzy PI's constants, its own constants, the tick and the zero.
 */
typedef struct {
    const abs_calibration_t *cal;
    const abs_fuzzy_table_q15_t *table;
    abs_fuzzy_pi_config_t fuzzy;
    abs_controller_config_t controller;
    int32_t tick_us;
    int32_t z0_q15;
    uint8_t z0_given;         /* a fixed zero was given (--z0): no schedule of it */
    uint8_t z0_scheduled;     /* FLC-VZLC: the zero follows the friction estimate */
    uint8_t gains_scheduled;  /* FLC-VZLC: the fuzzy PI's gains are scheduled from mu */
} abs_controller_env_t;

/* One controller: SlipController's interface (init returns ABS_INIT_OK or its check's code). */
typedef struct {
    const char *name;          /* as --controller names it */
    const char *state_member;  /* its member of abs_controller_state_t */
    uint8_t uses_first_build;
    int (*init)(abs_controller_env_t *env, abs_controller_state_t *state);
    void (*reset)(abs_controller_state_t *state, const abs_controller_env_t *env,
                  int32_t limit_dnm);
    void (*start_from)(abs_controller_state_t *state, const abs_controller_env_t *env,
                       int32_t limit_dnm, int32_t torque_dnm);
    int32_t (*step)(abs_controller_state_t *state, const abs_controller_env_t *env,
                    const abs_control_inputs_t *inputs);
    int32_t (*z0_in_use_q15)(const abs_controller_state_t *state);
} abs_controller_api_t;

/* The controller of id ``id`` (its index in the table), NULL if there is none. */
const abs_controller_api_t *abs_controller_by_id(int32_t id);
/* Fill the generic part of ``env`` (the fixed zero: ABS_Z0_NONE for none). */
void abs_controller_env_init(abs_controller_env_t *env, const abs_calibration_t *cal,
                             const abs_fuzzy_table_q15_t *table, int32_t tick_us,
                             int32_t z0_fixed_q15);
/* cffi:end */

/*
 * The controllers: the API object each controller's source defines, in the order of
 * ecu/variants.py CONTROLLER_TABLE (a test holds the two to the same names in the same order).
 * One list, so that the declarations below and the table of abs_controllers.c cannot disagree;
 * X is applied to each entry (the "X macro" idiom).
 */
#define ABS_CONTROLLER_LIST(X) \
    X(abs_controller_flc_vzlc) \
    X(abs_controller_flc_vzlc_fixed) \
    X(abs_controller_flc) \
    X(abs_controller_bangbang) \
    X(abs_controller_pid)

#define ABS_CONTROLLER_DECLARE(api) extern const abs_controller_api_t api;
ABS_CONTROLLER_LIST(ABS_CONTROLLER_DECLARE)

#endif /* ABS_CONTROLLERS_H */
