/*
 * abs_controller_pid.h - a fixed-point PID on wheel slip in CMSIS-DSP's incremental form
 * (mirror of ecu/controller_pid.py; its module docstring has the tuning).
 */
#ifndef ABS_CONTROLLER_PID_H
#define ABS_CONTROLLER_PID_H

#include <stdint.h>

#include "abs_calibration.h"
#include "abs_controller.h"

/* cffi:begin */
#define ABS_PID_GAIN_FRAC_BITS 8

/* PidController's gains A0, A1, A2, derived once as arm_pid_init_q15 does. */
typedef struct {
    int32_t a0_q8;
    int32_t a1_q8;
    int32_t a2_q8;
} abs_pid_config_t;

/* PidController's state. */
typedef struct {
    int32_t torque_dnm;
    int16_t e1_q15;
    int16_t e2_q15;
    uint8_t primed;
} abs_pid_t;

int abs_pid_init(abs_pid_config_t *config, abs_pid_t *pid, const abs_calibration_t *cal,
                 int32_t tick_us);
void abs_pid_reset(abs_pid_t *pid, const abs_calibration_t *cal, int32_t limit_dnm);
void abs_pid_start_from(abs_pid_t *pid, const abs_calibration_t *cal, int32_t limit_dnm,
                        int32_t torque_dnm);
int32_t abs_pid_step(abs_pid_t *pid, const abs_pid_config_t *config,
                     const abs_calibration_t *cal, const abs_control_inputs_t *inputs);

/* cffi:end */

#endif /* ABS_CONTROLLER_PID_H */
