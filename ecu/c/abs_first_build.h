/*
 * abs_first_build.h - the first torque build of an ABS cycle (mirror of ecu/first_build.py;
 * its module docstring has the end-slip prediction and the command law).
 */
#ifndef ABS_FIRST_BUILD_H
#define ABS_FIRST_BUILD_H

#include <stdint.h>

#include "abs_calibration.h"

/* cffi:begin */
#define ABS_FIRST_BUILD_DEAD_TIME_STAGES 4
#define ABS_FIRST_BUILD_STAGES 5 /* the dead time's stages and the lag */
#define ABS_FIRST_BUILD_RATE_GUARD_BITS 4
#define ABS_FIRST_BUILD_DONE 0xFFFF

/* State (first_build.py FirstBuildState). */
typedef struct {
    uint16_t ticks;
    uint16_t model_dnm[ABS_FIRST_BUILD_STAGES];
    int16_t slip_prev_q15;
    int16_t slip_rate_q19;
} abs_first_build_state_t;

/* Constants derived once (FirstBuild.__init__). */
typedef struct {
    int32_t stage_tau_us[ABS_FIRST_BUILD_STAGES];
    int32_t stage_alpha_q15[ABS_FIRST_BUILD_STAGES];
    int32_t pipeline_ticks_q4;
    int32_t max_ticks;
    int32_t tick_us;
} abs_first_build_config_t;

int32_t abs_first_build_alpha_q15(int32_t tau_us, int32_t tick_us);
void abs_first_build_config(abs_first_build_config_t *config, const abs_calibration_t *cal,
                            int32_t tick_us);
void abs_first_build_reset(abs_first_build_state_t *state,
                           const abs_first_build_config_t *config);
void abs_first_build_track(abs_first_build_state_t *state,
                           const abs_first_build_config_t *config,
                           const abs_calibration_t *cal, int32_t slip_q15, int32_t torque_dnm);
void abs_first_build_rearm(abs_first_build_state_t *state,
                           const abs_first_build_config_t *config);
int32_t abs_first_build_step(abs_first_build_state_t *state,
                             const abs_first_build_config_t *config,
                             const abs_calibration_t *cal, int32_t slip_q15, int32_t v_mm_s,
                             int32_t limit_dnm);
/* cffi:end */

#endif /* ABS_FIRST_BUILD_H */
