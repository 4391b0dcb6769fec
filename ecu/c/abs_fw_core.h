/*
 * abs_fw_core.h - the four-wheel firmware core: four wheels, no speed sensor, one control tick
 * on integers (mirror of ecu/four_wheel_core.py FourWheelCore; its module docstring has the
 * tick, the first cycle, select-low and the yaw-moment build-up delay).
 *
 * The caller owns one abs_fw_core_t; init takes the four-wheel calibration and the two
 * quarter-car calibrations the wheels' controllers run on (front and rear: the host derives
 * them as FourWheelCalibration.wheel_calibration does), kept by pointer, as blocks in flash.
 */
#ifndef ABS_FW_CORE_H
#define ABS_FW_CORE_H

#include <stdint.h>

#include "abs_calibration.h"
#include "abs_controllers.h"
#include "abs_core.h"
#include "abs_friction.h"
#include "abs_fuzzy_table.h"
#include "abs_fw_calibration.h"
#include "abs_fw_supervision.h"
#include "abs_reference_speed.h"
#include "abs_slip_target.h"
#include "abs_state_machine.h"
#include "abs_wheel_friction.h"

/* cffi:begin */
#define ABS_FW_PASS_THROUGH 0
#define ABS_FW_CONTROL 1
#define ABS_FW_ENTRY_SPAN_TICKS 4
#define ABS_FW_LOCKING_SLIP_Q15 29491
#define ABS_FW_INIT_FOUR_WHEEL 10

/* ChannelState, 11 bytes. */
typedef struct {
    uint16_t command_dnm;
    uint16_t ramp_dnm;
    int16_t last_slip_q15;
    uint8_t phase;
    uint8_t held;
    uint8_t hold_off;
    uint8_t low_ticks;
    uint8_t entered;
} abs_fw_channel_t;

typedef struct {
    uint16_t torque_dnm[4];
    int16_t slip_q15[4];
    int16_t slip_target_q15[4];
    int16_t wheel_mu_q14[4];
    uint8_t surface_class[4];
    int32_t ref_speed_mm_s;
    uint16_t ref_age_ticks;
    uint16_t ref_decel_mm_s2;
    int16_t vehicle_mu_q14;
    uint8_t active_mask;
    uint8_t state;
    uint8_t fault_code;
    uint8_t ref_state;
    uint8_t mu_split;
    abs_fw_error_counters_t counters;
} abs_fw_outputs_t;

/* Everything that changes at run time (the field names are the Python's). */
typedef struct {
    abs_fw_supervisor_state_t supervisor;
    abs_mode_state_t mode;
    abs_reference_speed_state_t reference;
    abs_friction_state_t friction;
    abs_controller_state_t controllers[4];
    abs_slip_target_state_t targets[4];
    abs_wheel_friction_state_t wheel_friction[4];
    abs_actuator_model_state_t actuators[4];
    abs_fw_channel_t channels[4];
    uint16_t omega_history[4][ABS_FW_ENTRY_SPAN_TICKS];
    uint16_t torque_history[4][ABS_FW_ENTRY_SPAN_TICKS];
    int32_t span_torque_sum[4];
    int16_t slips[4];
    uint16_t span_ago[4];
    uint16_t gma_allowance_dnm;
    uint8_t omega_history_index;
    /* the latest outputs' own results (FourWheelCore._outputs) */
    uint16_t last_torque_dnm[4];
    uint8_t last_active_mask;
    uint8_t last_mu_split;
    int16_t last_slips[4];
    abs_fw_error_counters_t last_counters;
} abs_fw_core_state_t;

/* Everything derived once. */
typedef struct {
    const abs_fw_calibration_t *fw;
    const abs_calibration_t *cal[2];  /* front, rear */
    const abs_controller_api_t *controller_api;  /* the controller (abs_controllers.h) */
    abs_controller_env_t controller[2];          /* what the front and rear ones run with */
    abs_fw_supervisor_config_t supervisor;
    abs_reference_speed_config_t reference;
    abs_friction_config_t friction;
    abs_slip_target_config_t targets;
    abs_wheel_friction_config_t wheel_friction[4];
    abs_actuator_model_config_t actuator;
    int32_t tick_us;
    int32_t gma_rate_per_tick;
    int32_t pass_rate_per_tick[2];
    int32_t reentry_hold_ticks;
    int32_t exit_ticks;
    uint8_t variant;  /* the controller's id (its index in abs_controllers.c) */
    uint8_t select_low;
} abs_fw_core_config_t;

typedef struct {
    abs_fw_core_config_t config;
    abs_fw_core_state_t state;
} abs_fw_core_t;

/* rear_axle: 1 select-low, 0 individual, -1 the calibration's; adaptive: 1 or 0. */
int abs_fw_core_init(abs_fw_core_t *core, const abs_fw_calibration_t *fw,
                     const abs_calibration_t *front_cal, const abs_calibration_t *rear_cal,
                     const abs_fuzzy_table_q15_t *table, int32_t tick_us, int32_t variant,
                     int32_t z0_fixed_q15, int32_t adaptive, int32_t rear_axle);
void abs_fw_core_pedal(abs_fw_core_t *core, const abs_fw_pedal_sample_t *sample);
void abs_fw_core_inertial(abs_fw_core_t *core, const abs_fw_inertial_sample_t *sample);
void abs_fw_core_step(abs_fw_core_t *core, const abs_fw_wheel_speeds_sample_t *sample,
                      abs_fw_outputs_t *outputs);
void abs_fw_core_watchdog(abs_fw_core_t *core, abs_fw_outputs_t *outputs);
void abs_fw_core_outputs(const abs_fw_core_t *core, abs_fw_outputs_t *outputs);
/* cffi:end */

#endif /* ABS_FW_CORE_H */
