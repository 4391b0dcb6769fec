/*
 * abs_controller_bangbang.h - bang-bang slip control: the torque slews up while the slip is
 * below the target and down otherwise (mirror of ecu/controller_bangbang.py).
 */
#ifndef ABS_CONTROLLER_BANGBANG_H
#define ABS_CONTROLLER_BANGBANG_H

#include <stdint.h>

#include "abs_calibration.h"
#include "abs_controller.h"

/* cffi:begin */
typedef struct {
    int32_t step_dnm;    /* R * dt for this tick, derived once */
} abs_bangbang_config_t;

typedef struct {
    int32_t torque_dnm;  /* the state is the clamped output */
} abs_bangbang_t;

int abs_bangbang_init(abs_bangbang_config_t *config, abs_bangbang_t *bb,
                      const abs_calibration_t *cal, int32_t tick_us);
void abs_bangbang_reset(abs_bangbang_t *bb, const abs_calibration_t *cal, int32_t limit_dnm);
void abs_bangbang_start_from(abs_bangbang_t *bb, const abs_calibration_t *cal, int32_t limit_dnm,
                             int32_t torque_dnm);
int32_t abs_bangbang_step(abs_bangbang_t *bb, const abs_bangbang_config_t *config,
                          const abs_calibration_t *cal, const abs_control_inputs_t *inputs);

/* cffi:end */

#endif /* ABS_CONTROLLER_BANGBANG_H */
