/*
 * abs_wheel_friction.h - each wheel's friction from its torque balance, and the ECU's model of
 * its brake channel (mirror of ecu/wheel_friction.py; its module docstring explains them).
 */
#ifndef ABS_WHEEL_FRICTION_H
#define ABS_WHEEL_FRICTION_H

#include <stdint.h>

#include "abs_fw_calibration.h"

/* cffi:begin */
#define ABS_ACTUATOR_DELAY_MAX_TICKS 32

/* ActuatorModelState, 69 bytes. */
typedef struct {
    int32_t torque_q8;
    uint16_t ring_dnm[ABS_ACTUATOR_DELAY_MAX_TICKS];
    uint8_t index;
} abs_actuator_model_state_t;

typedef struct {
    int32_t delay_ticks;
    int32_t alpha_q15;
} abs_actuator_model_config_t;

/* WheelFrictionState, 14 bytes. */
typedef struct {
    int32_t torque_sum_dnm;
    int32_t mu_lpf_q22;
    uint16_t omega_start_raw;
    int16_t last_mu_q14;
    uint8_t window_tick;
    uint8_t windows;
} abs_wheel_friction_state_t;

typedef struct {
    int32_t window_ticks;
    int32_t window_us;
    int32_t front;
} abs_wheel_friction_config_t;

int abs_actuator_model_init(abs_actuator_model_config_t *config,
                            abs_actuator_model_state_t *state, int32_t dead_time_us,
                            int32_t lag_us, int32_t tick_us);
int32_t abs_actuator_model_torque_dnm(const abs_actuator_model_state_t *state);
int32_t abs_actuator_model_step(abs_actuator_model_state_t *state,
                                const abs_actuator_model_config_t *config, int32_t command_dnm);

int32_t abs_road_torque_dnm(const abs_fw_calibration_t *cal, int32_t torque_dnm,
                            int32_t omega_change_raw, int32_t span_us);
int32_t abs_friction_from_torque_q14(const abs_fw_calibration_t *cal, int32_t road_dnm,
                                     int32_t load_n);
int32_t abs_hold_torque_dnm(const abs_fw_calibration_t *cal, int32_t mu_q14, int32_t load_n);
int32_t abs_braking_accel_mm_s2(const abs_fw_calibration_t *cal, int32_t road_dnm_sum,
                                int32_t gravity_mm_s2);

#define ABS_ENTRY_SPAN_TICKS 4

/* The torque-balance observer (wheel_friction.py TorqueBalance): its estimators, the actuator
 * models and the histories the pass-through's entry reads. */
typedef struct {
    abs_wheel_friction_state_t wheel_friction[4];
    abs_actuator_model_state_t actuators[4];
    uint16_t omega_history[4][ABS_ENTRY_SPAN_TICKS];
    uint16_t torque_history[4][ABS_ENTRY_SPAN_TICKS];
    int32_t span_torque_sum[4];
    uint16_t span_ago[4];
    uint8_t index;
} abs_torque_balance_state_t;

typedef struct {
    abs_wheel_friction_config_t wheel_friction[4];
    abs_actuator_model_config_t actuator;
    int32_t span_us;
    int32_t band_q15;
} abs_torque_balance_config_t;

int abs_torque_balance_init(abs_torque_balance_config_t *config,
                            abs_torque_balance_state_t *state, const abs_fw_calibration_t *cal,
                            int32_t tick_us);
int32_t abs_torque_balance_road_dnm(const abs_torque_balance_config_t *config,
                                    const abs_torque_balance_state_t *state,
                                    const abs_fw_calibration_t *cal, int32_t wheel,
                                    int32_t omega_raw);
int abs_wheel_friction_init(abs_wheel_friction_config_t *config,
                            abs_wheel_friction_state_t *state, const abs_fw_calibration_t *cal,
                            int32_t tick_us, int front);
void abs_wheel_friction_reset(abs_wheel_friction_state_t *state, int32_t omega_raw);
int abs_wheel_friction_valid(const abs_wheel_friction_state_t *state,
                             const abs_fw_calibration_t *cal);
int32_t abs_wheel_friction_mu_q14(const abs_wheel_friction_state_t *state,
                                  const abs_fw_calibration_t *cal);
int32_t abs_wheel_normal_load_n(const abs_wheel_friction_config_t *config,
                                const abs_fw_calibration_t *cal, int32_t accel_mm_s2);
/* Returns the window's mu (>= 0) when a counted window ended, else -1. */
int32_t abs_wheel_friction_step(abs_wheel_friction_state_t *state,
                                const abs_wheel_friction_config_t *config,
                                const abs_fw_calibration_t *cal, int32_t modelled_torque_dnm,
                                int32_t omega_raw, int32_t accel_mm_s2, int at_working_point);
/* cffi:end */

#endif /* ABS_WHEEL_FRICTION_H */
