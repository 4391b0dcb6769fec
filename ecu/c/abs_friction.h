/*
 * abs_friction.h - on-line road friction estimate from the vehicle's deceleration, and the
 * z_0 schedule over it (mirror of ecu/friction.py; its module docstring has the signal path).
 */
#ifndef ABS_FRICTION_H
#define ABS_FRICTION_H

#include <stdint.h>

#include "abs_calibration.h"

/* cffi:begin */
#define ABS_MU_Q14_ONE 16384
#define ABS_MU_Q14_MAX 32767
#define ABS_MU_GUARD_BITS 8

/* State of the friction estimate (friction.py FrictionEstimatorState). */
typedef struct {
    uint32_t v_window_start_mm_s;
    int32_t mu_lpf_q22;
    int16_t z0_q15;
    uint8_t window_tick;
    uint8_t windows;
    uint8_t surface_class;
} abs_friction_state_t;

typedef struct {
    int32_t window_ticks;  /* <= 255: window_tick is a uint8 */
    int32_t window_us;
} abs_friction_config_t;

int32_t abs_surface_class_of(int32_t mu_q14, const int32_t surface_mu_q14[]);
int32_t abs_z0_schedule_q15(int32_t mu_q14, const abs_z0_point_t schedule[], int32_t count);
int32_t abs_friction_window_mu_q14(const abs_friction_config_t *config,
                                   const abs_calibration_t *cal, int32_t v_start_mm_s,
                                   int32_t v_end_mm_s);

int abs_friction_init(abs_friction_config_t *config, abs_friction_state_t *state,
                      const abs_calibration_t *cal, int32_t tick_us);
void abs_friction_reset(abs_friction_state_t *state, const abs_calibration_t *cal,
                        uint32_t v_mm_s);
int32_t abs_friction_mu_q14(const abs_friction_state_t *state);
int abs_friction_valid(const abs_friction_state_t *state, const abs_calibration_t *cal);
void abs_friction_step(abs_friction_state_t *state, const abs_friction_config_t *config,
                       const abs_calibration_t *cal, uint32_t v_mm_s, int32_t slip_q15);

/* cffi:end */

#endif /* ABS_FRICTION_H */
