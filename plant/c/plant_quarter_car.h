/* The quarter-car's right-hand side and its sub-step sequencing (stick-slip, surface switch),
 * compiled. Mirrors abs_plant.dynamics and QuarterCarPlant.step's sub-step loop in
 * abs_plant.quarter_car, which are the reference: the same operations in the same order, so
 * the same bits (tests/plant/test_c_stepper.py compares whole runs). */
#ifndef PLANT_QUARTER_CAR_H
#define PLANT_QUARTER_CAR_H

#include <stdbool.h>

#include "plant_actuator.h"
#include "plant_body.h"
#include "plant_tyre.h"
#include "plant_wheel.h"

/* cffi:begin */
/* QuarterCarParams: what the derivatives need besides the state. */
typedef struct {
    plant_wheel_t wheel;
    plant_body_t body;
    plant_surface_t surface; /* the road under the wheel; the caller switches it */
} plant_quarter_car_params_t;

/* The truth at a sub-step boundary. */
typedef struct {
    double vehicle_speed_m_s; /* v >= 0 [m/s] */
    double wheel_speed_rad_s; /* w >= 0 [rad/s]; exactly 0 while locked */
    double distance_m;        /* [m] */
    bool wheel_locked;        /* w held at 0 by the brake (stick mode) */
} plant_quarter_car_state_t;

/* Sub-steps first .. count-1 of one control tick, each an RK4 step of length substep_s with
 * the applied torque starts_nm[j] -> targets_nm[j] (the lag's exact solution at theta = 0,
 * 1/2, 1 through decay_half_substep and decay_substep). Stops early after the sub-step whose
 * end distance reaches next_switch_m, so the caller can switch the surface. Returns the number
 * of the next sub-step to take (count when the tick is done), or -1 if first or count is out of
 * range. */
int plant_quarter_car_substeps(plant_quarter_car_state_t *state,
                               const plant_quarter_car_params_t *params,
                               const double *starts_nm, const double *targets_nm, int first,
                               int count, double tick_start_s, double substep_s,
                               double decay_half_substep, double decay_substep,
                               double next_switch_m);
/* One control tick: the actuator takes torque_cmd_nm (finite) and writes the tick's torques
 * to starts_nm[N] and targets_nm[N], then the sub-steps run as plant_quarter_car_substeps from
 * 0 with the actuator's decays. Returns as plant_quarter_car_substeps; when that is below N
 * (the road changes), the caller switches the surface and continues with it. */
int plant_quarter_car_tick(plant_quarter_car_state_t *state,
                           const plant_quarter_car_params_t *params, plant_actuator_t *actuator,
                           double torque_cmd_nm, double *starts_nm, double *targets_nm,
                           double tick_start_s, double substep_s, double next_switch_m);
/* cffi:end */

/* f(t, x, u, params) of a rolling wheel and of a locked one; x = (v, w, distance), u = &T_b. */
void plant_quarter_car_rolling_derivatives(double t_s, const double *x, const double *u,
                                           const void *params, double *dx_dt);
void plant_quarter_car_locked_derivatives(double t_s, const double *x, const double *u,
                                          const void *params, double *dx_dt);

#endif
