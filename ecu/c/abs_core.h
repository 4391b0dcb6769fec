/*
 * abs_core.h - the firmware core: one control tick from checked inputs to a brake torque, on
 * integers only (mirror of ecu/core.py EcuCore; its module docstring has the tick's order).
 *
 * CMSIS-DSP style: the caller owns one abs_core_t (configuration derived once by
 * abs_core_init, state changed by the step functions); no heap, no globals, no I/O, no clock.
 *
 * Domain.  The Python model accepts any calibration its validator passes; the C core holds
 * its state in the MCU's widths, so abs_core_init also checks the narrower domain those widths
 * are proved for and refuses anything outside it (ABS_INIT_* codes): tick_us within
 * [1, 10000], torque_max_dnm <= 65535, debounce_limit <= 255, a friction window of at most 255
 * ticks, schedules of at most ABS_*_SCHEDULE_MAX points, per-tick steps within int32, the
 * schedules' switches 0 or 1, and the PID / bang-bang constants of their init functions.  Samples: omega <= 10^6 mrad/s and
 * v <= 10^5 mm/s when rx is OK (the DBC's ranges, which the app checks).
 */
#ifndef ABS_CORE_H
#define ABS_CORE_H

#include <stdint.h>

#include "abs_calibration.h"
#include "abs_controllers.h"
#include "abs_first_build.h"
#include "abs_friction.h"
#include "abs_fuzzy_table.h"
#include "abs_slip_target.h"
#include "abs_state_machine.h"
#include "abs_supervision.h"

/* cffi:begin */
#define ABS_INIT_OK 0
#define ABS_INIT_TICK 1
#define ABS_INIT_CALIBRATION 2
#define ABS_INIT_SUPERVISOR 3
#define ABS_INIT_FRICTION 4
#define ABS_INIT_ZERO 5
#define ABS_INIT_PID 6
#define ABS_INIT_BANGBANG 7
#define ABS_INIT_VARIANT 8
#define ABS_INIT_DBC 9

#define ABS_TICK_US_MAX 10000
#define ABS_Z0_NONE -1

/* What one tick produces (core.py CoreOutputs). */
typedef struct {
    uint16_t torque_dnm;
    int16_t slip_q15;
    int16_t z0_q15;
    int16_t friction_q14;
    uint8_t abs_active;
    uint8_t state;
    uint8_t fault_code;
    uint8_t surface_class;
    abs_error_counters_t counters;
} abs_core_outputs_t;

/*
 * What the core keeps of its latest outputs (EcuCore._outputs): the tick's own results and the
 * counters as they were then (a pedal frame can change the live ones before the next hello).
 * The other fields of the outputs (state, fault code, surface class, zero, friction) change
 * only where outputs are made, so they are read from the live state (abs_core_outputs).
 */
typedef struct {
    uint16_t torque_dnm;
    int16_t slip_q15;
    uint8_t abs_active;
    abs_error_counters_t counters;
} abs_core_last_t;

/* Everything that changes at run time. */
typedef struct {
    abs_supervisor_state_t supervisor;
    abs_friction_state_t friction;
    abs_first_build_state_t first_build;
    abs_controller_state_t controller;
    abs_core_last_t last;
    abs_mode_state_t mode;
    abs_slip_target_state_t slip_target;  /* the adaptive slip target (fixed: at the default) */
} abs_core_state_t;

/* Everything derived once by abs_core_init. */
typedef struct {
    const abs_calibration_t *cal;
    const abs_controller_api_t *controller_api;  /* the controller (abs_controllers.h) */
    abs_controller_env_t controller;             /* what it runs with */
    abs_supervisor_config_t supervisor;
    abs_friction_config_t friction;
    abs_first_build_config_t first_build;
    int32_t tick_us;
    uint8_t variant;          /* the controller's id (its index in abs_controllers.c) */
    uint8_t adaptive;         /* the slip target is adaptive (abs_core_set_adaptive) */
    int32_t slip_target_band_q15;  /* a window votes only with the slip this near lambda_d */
    abs_slip_target_config_t slip_target;
} abs_core_config_t;

typedef struct {
    abs_core_config_t config;
    abs_core_state_t state;
} abs_core_t;

int abs_core_init(abs_core_t *core, const abs_calibration_t *cal,
                  const abs_fuzzy_table_q15_t *table, int32_t tick_us, int32_t variant,
                  int32_t z0_fixed_q15);
/* Switch to the adaptive slip target (EcuCore's slip_target="adaptive"), right after init:
 * classes[ABS_FW_CLASSES] are kept by pointer. */
void abs_core_set_adaptive(abs_core_t *core, const abs_fw_surface_class_t *classes,
                           int32_t rate_q15_per_tick, int32_t votes_needed, int32_t band_q15,
                           int32_t settle_windows);
void abs_core_pedal(abs_core_t *core, const abs_pedal_sample_t *sample);
void abs_core_step(abs_core_t *core, const abs_wheel_speed_sample_t *sample,
                   abs_core_outputs_t *outputs);
void abs_core_watchdog(abs_core_t *core, abs_core_outputs_t *outputs);
void abs_core_outputs(const abs_core_t *core, abs_core_outputs_t *outputs);
int32_t abs_slip_q15(int32_t omega_mrad_s, int32_t v_mm_s, int32_t radius_mm,
                     int32_t min_speed_mm_s);
/* cffi:end */

#endif /* ABS_CORE_H */
