/*
 * abs_slip_target.h - the adaptive slip target: lambda_d per wheel from the road the firmware
 * sees (mirror of ecu/slip_target.py; its module docstring explains it).
 */
#ifndef ABS_SLIP_TARGET_H
#define ABS_SLIP_TARGET_H

#include <stdint.h>

#include "abs_fw_calibration.h"

/* cffi:begin */
/* SlipTargetState, 19 bytes of fields. */
typedef struct {
    int16_t target_q15;
    uint8_t surface_class;
    uint8_t candidate;
    uint8_t votes;
    uint8_t settle;  /* windows still voting nothing after lambda_d reached its target */
    int16_t peak_mu_q14;  /* the guard: the cycle's largest tick mu, and its slip */
    int16_t peak_slip_q15;
    int16_t ceiling_q15;  /* lambda_d's cap from a dump (ABS_Q15_MAX: none) */
    int16_t ceiling_mu_q14;  /* the mu the cap was learned at */
    uint8_t prior_class;  /* the class before a change on trial */
    int16_t prior_mu_q14;  /* the mu it held when the change was voted */
    uint8_t trial;  /* counted windows still to pass before the change is judged */
    uint8_t banned;  /* a class that lost friction on trial (0: none) */
    int16_t last_mu_q14;  /* the last window's mu (0: none since a reset) */
    int16_t tick_mu_q14;  /* the last tick's torque-balance mu under control */
} abs_slip_target_state_t;

/* SlipTargetSelector's constants. */
typedef struct {
    const abs_fw_surface_class_t *classes;  /* ABS_FW_CLASSES of them */
    int32_t default_q15;
    int32_t rate_q15_per_tick;
    int32_t votes_needed;
    int32_t adaptive;
    int32_t settle_windows;  /* 0..255; 0: none (the four-wheel car's) */
    int32_t guard;  /* the peak guard (PeakGuard) on: the four-wheel car's */
    int32_t trial_windows;
    int32_t margin_q14;
    int32_t lift_q14;
    int32_t floor_q15;
    int32_t road_change_q14;  /* a loss beyond this is a mu-jump: the change stands */
    int32_t rise_q14;  /* a rise past this, below the class in force: no vote */
} abs_slip_target_config_t;

int32_t abs_shift_slip_q15(int32_t slip_q15, int32_t target_q15, int32_t calibrated_q15);
int32_t abs_class_mu_q14(const abs_fw_surface_class_t *surface, int32_t slip_q15);
int32_t abs_nearest_class(int32_t mu_q14, int32_t slip_q15,
                          const abs_fw_surface_class_t classes[]);
void abs_slip_target_reset(abs_slip_target_state_t *s, const abs_slip_target_config_t *c);
void abs_slip_target_restart(abs_slip_target_state_t *s, const abs_slip_target_config_t *c);
void abs_slip_target_note_friction(abs_slip_target_state_t *s, const abs_slip_target_config_t *c,
                                   int32_t mu_q14, int32_t slip_q15);
void abs_slip_target_overshot(abs_slip_target_state_t *s, const abs_slip_target_config_t *c);
void abs_slip_target_force_class(abs_slip_target_state_t *s, const abs_slip_target_config_t *c,
                                 int32_t surface_class);
void abs_slip_target_observe(abs_slip_target_state_t *s, const abs_slip_target_config_t *c,
                             int32_t mu_q14, int32_t slip_q15);
int32_t abs_slip_target_step(abs_slip_target_state_t *s, const abs_slip_target_config_t *c);
/* cffi:end */

#endif /* ABS_SLIP_TARGET_H */
