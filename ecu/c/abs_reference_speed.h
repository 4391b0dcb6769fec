/*
 * abs_reference_speed.h - the vehicle's reference speed from four wheel speeds and the
 * accelerometer (mirror of ecu/reference_speed.py; its module docstring explains the filter).
 */
#ifndef ABS_REFERENCE_SPEED_H
#define ABS_REFERENCE_SPEED_H

#include <stdint.h>

#include "abs_fw_calibration.h"

/* cffi:begin */
#define ABS_REF_FRAC_BITS 8
/* Most control ticks one step advances by (ELAPSED_TICKS_MAX: the 4-bit alive counter's). */
#define ABS_REF_ELAPSED_TICKS_MAX 16
#define ABS_REF_STATE_INVALID 0
#define ABS_REF_STATE_WHEELS 1
#define ABS_REF_STATE_FUSED 2
#define ABS_REF_STATE_EXTRAPOLATED 3

/* ReferenceSpeedState, 23 bytes. */
typedef struct {
    int32_t v_q8;
    int32_t bias_q8;
    int32_t accel_eff_mm_s2;
    int32_t pullup_q8;
    uint16_t age_ticks;
    uint16_t free_ticks;
    uint16_t fix_ticks;
    uint8_t state;
} abs_reference_speed_state_t;

/* The estimator's per-tick constants, derived once. */
typedef struct {
    int32_t wheel_gain_q16;
    int32_t bias_gain_q16;
    int32_t dt_q24;
    int32_t pullup_cap_q8;
    int32_t age_max_ticks;
    int32_t free_delay_ticks;
    int32_t tick_us;
} abs_reference_speed_config_t;

int32_t abs_wheel_speed_mm_s(int32_t raw, int32_t radius_mm);
int32_t abs_yaw_share_mm_s(int32_t yaw_raw, int32_t half_track_mm);
void abs_reference_speed_init(abs_reference_speed_config_t *config,
                              abs_reference_speed_state_t *state,
                              const abs_fw_calibration_t *cal, int32_t tick_us);
int32_t abs_reference_speed_mm_s(const abs_reference_speed_state_t *state);
/* wheels_raw NULL: this tick's frame was rejected (the estimate only extrapolates);
 * elapsed_ticks: control ticks since the last step, held within [1, ABS_REF_ELAPSED_TICKS_MAX];
 * ignored: bit i, wheel i's sensor is degraded and left out. */
int32_t abs_reference_speed_step(abs_reference_speed_state_t *state,
                                 const abs_reference_speed_config_t *config,
                                 const abs_fw_calibration_t *cal, const uint16_t *wheels_raw,
                                 int32_t accel_mm_s2, int32_t yaw_raw, int braking,
                                 int32_t elapsed_ticks, uint32_t ignored);
/* x + n, saturating at 65535 (n within [0, 65535]). */
uint16_t abs_add_u16(uint16_t x, int32_t n);
/* Under-braked wheels measured the car's speed [mm/s]: take it, learn the bias; returns the
 * drift rate found that the bias estimate did not take [mm/s^2]. */
int32_t abs_reference_speed_remeasure(abs_reference_speed_state_t *state,
                                      const abs_reference_speed_config_t *config,
                                      const abs_fw_calibration_t *cal, int32_t speed_mm_s);
/* cffi:end */

#endif /* ABS_REFERENCE_SPEED_H */
