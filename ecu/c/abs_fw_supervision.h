/*
 * abs_fw_supervision.h - input supervision of the four-wheel firmware: three streams, each
 * checked and debounced (mirror of ecu/four_wheel_supervision.py; its module docstring has the
 * rules).
 */
#ifndef ABS_FW_SUPERVISION_H
#define ABS_FW_SUPERVISION_H

#include <stdint.h>

#include "abs_calibration.h"
#include "abs_fw_calibration.h"

/* cffi:begin */
#define ABS_FW_FAULT_INERTIAL_TIMEOUT 11
#define ABS_FW_FAULT_INERTIAL_CRC 12
#define ABS_FW_FAULT_INERTIAL_COUNTER 13
#define ABS_FW_FAULT_INERTIAL_LENGTH 14
#define ABS_FW_FAULT_INERTIAL_IMPLAUSIBLE 15

typedef struct {
    uint16_t omega_raw[4];
    int8_t rx;
    int8_t counter;
} abs_fw_wheel_speeds_sample_t;

typedef struct {
    int32_t accel_mm_s2;
    int32_t yaw_raw;
    int8_t rx;
    int8_t counter;
} abs_fw_inertial_sample_t;

typedef struct {
    uint16_t front_dnm;
    uint16_t rear_dnm;
    int8_t rx;
    int8_t counter;
    uint8_t applied;
} abs_fw_pedal_sample_t;

/* ErrorCounters4W, uint8 each, saturating. */
typedef struct {
    uint8_t wheel_comm;
    uint8_t wheel_timeouts;
    uint8_t wheel_implausible;
    uint8_t inertial_comm;
    uint8_t inertial_timeouts;
    uint8_t inertial_implausible;
    uint8_t pedal_errors;
    uint8_t pedal_timeouts;
    uint8_t fault_entries;
    uint8_t total;
} abs_fw_error_counters_t;

/* StreamState, 5 bytes. */
typedef struct {
    uint8_t started;
    int8_t last_counter;
    uint8_t bad_frames;
    uint8_t debounce;
    uint8_t kind;
} abs_fw_stream_t;

/* FourWheelSupervisorState with its three streams. */
typedef struct {
    abs_fw_stream_t wheels;
    abs_fw_stream_t inertial;
    abs_fw_stream_t pedal;
    uint16_t omega_raw[4];
    uint16_t ticks_since_wheels;
    int16_t accel_mm_s2;
    int16_t yaw_raw;
    uint16_t ticks_since_inertial;
    uint16_t front_dnm;
    uint16_t rear_dnm;
    uint16_t ticks_since_pedal;
    uint16_t good_ticks;
    uint8_t inertial_seen;
    uint8_t inertial_timed_out;
    uint8_t pedal_applied;
    uint8_t pedal_timed_out;
    abs_fw_error_counters_t counters;
} abs_fw_supervisor_state_t;

typedef struct {
    int32_t omega_step_raw;
    int32_t pedal_timeout_ticks;
    int32_t inertial_timeout_ticks;
    int32_t recovery_ticks;
} abs_fw_supervisor_config_t;

void abs_fw_supervisor_init(abs_fw_supervisor_config_t *config,
                            abs_fw_supervisor_state_t *state, const abs_calibration_t *cal,
                            const abs_fw_calibration_t *fw, int32_t tick_us);
int abs_fw_qualified_fault(const abs_fw_supervisor_state_t *state,
                           const abs_fw_supervisor_config_t *config,
                           const abs_calibration_t *cal);
void abs_fw_clear_qualification(abs_fw_supervisor_state_t *state);
int abs_fw_wheel_sample(abs_fw_supervisor_state_t *state, const abs_fw_supervisor_config_t *config,
                        const abs_calibration_t *cal, const abs_fw_calibration_t *fw,
                        const abs_fw_wheel_speeds_sample_t *sample);
int abs_fw_wheel_timeout(abs_fw_supervisor_state_t *state, const abs_calibration_t *cal);
int abs_fw_inertial_sample(abs_fw_supervisor_state_t *state, const abs_calibration_t *cal,
                           const abs_fw_calibration_t *fw, const abs_fw_inertial_sample_t *sample);
int abs_fw_pedal_sample(abs_fw_supervisor_state_t *state, const abs_calibration_t *cal,
                        const abs_fw_pedal_sample_t *sample);
void abs_fw_supervisor_tick(abs_fw_supervisor_state_t *state,
                            const abs_fw_supervisor_config_t *config, int wheels_accepted);
/* cffi:end */

#endif /* ABS_FW_SUPERVISION_H */
