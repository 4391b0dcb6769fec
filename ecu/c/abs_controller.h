/*
 * abs_controller.h - slip controllers as firmware variants with one step interface: the
 * paper's FLC-VZLC (scheduled or fixed zero) and the fuzzy PI alone (mirror of
 * ecu/controller.py; its module docstring has the signal path, the sign convention, the
 * integrator bound and the start phase).
 */
#ifndef ABS_CONTROLLER_H
#define ABS_CONTROLLER_H

#include <stdint.h>

#include "abs_calibration.h"
#include "abs_fuzzy_table.h"
#include "abs_lag.h"

/* cffi:begin */
#define ABS_DU_GAIN_FRAC_BITS 8
#define ABS_INTEGRATOR_FRAC_BITS 8
#define ABS_FILTER_GUARD_BITS 8

/*
 * One tick's inputs of a slip controller: controller_interface.py ControlInputs, with the
 * fields of its friction estimate (friction.py FrictionEstimate) that the FLC-VZLC variants
 * read copied in.
 */
typedef struct {
    int32_t slip_q15;
    int32_t v_mm_s;
    int32_t limit_dnm;
    int32_t z0_q15;
    int32_t mu_q14;
} abs_control_inputs_t;

/* The fuzzy PI's filter state, shared by the FLC variants (controller.py FuzzyPi). */
typedef struct {
    int32_t e_lpf_q23;
    int32_t e_prev_q23;
    int32_t ce_lpf_q23;
    uint8_t primed;
} abs_fuzzy_pi_t;

/*
 * The fuzzy PI's per-tick gains (FuzzyPi.e_gain_q8, ce_gain_q8, du_gain_q8).  Not state: the
 * Python keeps them as attributes, but they are a pure function of the gains in calibration
 * units, which are the hand-set ones (FLC, FLC-VZLC without the gain schedule) or scheduled
 * from this tick's mu: the C derives them when it needs them (config for the constant ones, a
 * local for the scheduled ones).
 */
typedef struct {
    int32_t ce_gain_q8;
    int32_t du_gain_q8;
    int32_t e_gain_q8;
} abs_fuzzy_pi_gains_t;

typedef struct {
    abs_fuzzy_pi_gains_t hand_set;  /* from the calibration's e/ce/du gains */
    int32_t tick_us;
    uint8_t slip_lpf_shift;
    uint8_t ce_lpf_shift;
} abs_fuzzy_pi_config_t;

/* FLC-VZLC (controller.py FlcVzlcBase: FlcVzlcController and FlcVzlcFixedController). */
typedef struct {
    abs_fuzzy_pi_t fuzzy;
    abs_lag_state_q15_t lag;
    int32_t integrator_q8;
    uint16_t dc_gain_q12;
    uint16_t output_dnm;
} abs_flc_vzlc_t;

/* The fuzzy PI alone (controller.py FlcController). */
typedef struct {
    abs_fuzzy_pi_t fuzzy;
    int32_t integrator_q8;
} abs_flc_t;

int32_t abs_lpf_shift_for(int32_t tau_us, int32_t tick_us);
void abs_scheduled_gains(int32_t mu_q14, const abs_calibration_t *cal, int32_t gains[3]);

void abs_fuzzy_pi_config(abs_fuzzy_pi_config_t *config, const abs_calibration_t *cal,
                         int32_t tick_us);
void abs_fuzzy_pi_gains(abs_fuzzy_pi_gains_t *gains, int32_t tick_us, int32_t e_gain_q8,
                        int32_t ce_gain_q8, int32_t du_gain_dnm_per_ms);
void abs_fuzzy_pi_reset(abs_fuzzy_pi_t *pi);
int32_t abs_fuzzy_pi_increment_q8(abs_fuzzy_pi_t *pi, const abs_fuzzy_pi_config_t *config,
                                  const abs_fuzzy_pi_gains_t *gains,
                                  const abs_calibration_t *cal,
                                  const abs_fuzzy_table_q15_t *table, int32_t slip_q15,
                                  int32_t v_mm_s);

int abs_flc_vzlc_init(abs_flc_vzlc_t *ctl, int32_t z0_q15);
void abs_flc_vzlc_reset(abs_flc_vzlc_t *ctl, const abs_calibration_t *cal, int32_t z0_q15,
                        int32_t limit_dnm);
void abs_flc_vzlc_start_from(abs_flc_vzlc_t *ctl, const abs_calibration_t *cal, int32_t z0_q15,
                             int32_t limit_dnm, int32_t torque_dnm);
int32_t abs_flc_vzlc_step(abs_flc_vzlc_t *ctl, const abs_fuzzy_pi_config_t *config,
                          const abs_calibration_t *cal, const abs_fuzzy_table_q15_t *table,
                          int z0_scheduled, int gains_scheduled,
                          const abs_control_inputs_t *inputs);

void abs_flc_init(abs_flc_t *ctl);
void abs_flc_reset(abs_flc_t *ctl, const abs_calibration_t *cal, int32_t limit_dnm);
void abs_flc_start_from(abs_flc_t *ctl, const abs_calibration_t *cal, int32_t limit_dnm,
                        int32_t torque_dnm);
int32_t abs_flc_step(abs_flc_t *ctl, const abs_fuzzy_pi_config_t *config,
                     const abs_calibration_t *cal, const abs_fuzzy_table_q15_t *table,
                     const abs_control_inputs_t *inputs);

/* cffi:end */

#endif /* ABS_CONTROLLER_H */
