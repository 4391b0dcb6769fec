/* The four-wheel car's right-hand side and its sub-step sequencing, compiled. Mirrors
 * abs_plant.four_wheel_dynamics (evaluate, derivatives, road_torque_nm), abs_plant.four_wheel_tyre
 * (combined_friction) and the sub-step loop of FourWheelPlant._substeps
 * (abs_plant.four_wheel_car), which are the reference: the same operations in the same order,
 * so the same bits (tests/plant/test_four_wheel_body.py, test_four_wheel_tyre_laws.py and
 * test_grade_car.py compare whole runs). */
#ifndef PLANT_FOUR_WHEEL_H
#define PLANT_FOUR_WHEEL_H

#include <stdbool.h>

#include "plant_suspension.h"
#include "plant_tyre.h"

/* cffi:begin */
#define PLANT_FOUR_WHEEL_STATES 10
/* With Burckhardt's tyre: the four transient slips follow at x[10..13]. */
#define PLANT_FOUR_WHEEL_RELAXED_STATES 14
/* With the sprung body: heave, its rate, pitch, its rate follow at x[14..17]. */
#define PLANT_FOUR_WHEEL_BODY0 14
#define PLANT_FOUR_WHEEL_SPRUNG_STATES 18
#define PLANT_FOUR_WHEEL_SUBSTEPS_MAX 64

/* CarConstants: the car, folded once. Wheels in the order FL, FR, RL, RR. */
typedef struct {
    double wheel_x_m[4];
    double wheel_y_m[4];
    double static_load_n[4];
    double transfer_kg;
    double mass_kg;
    double inverse_mass_1_kg;
    double inverse_yaw_inertia;
    double drag_factor_kg_m;
    double wheel_radius_m;
    double slip_speed_floor_m_s;
    double lateral_slip_weight;
    double radius_per_inertia;
    double viscous_rate_1_s;
    double inverse_inertia_1_kg_m2;
} plant_four_wheel_car_t;

/* BurckhardtSurface: c1, c2, c3 of the road under one wheel. */
typedef struct {
    double c1;
    double c2;
    double c3;
} plant_law_surface_t;

/* TyreParams of Burckhardt's tyre: c4 [s/m], c5 [1/kN^2], sigma [m], the rate's speed floor. */
typedef struct {
    double c4_s_m;
    double c5_1_kn2;
    double relaxation_length_m;
    double relaxation_speed_floor_m_s;
} plant_tyre_law_t;

/* FourWheelParams: the car and what holds over one sub-step (the grade: over one tick).
 * relaxing: Burckhardt's tyre (law, law_surfaces, 14 states) instead of the paper's (surfaces). */
typedef struct {
    plant_four_wheel_car_t car;
    double cos_steer;
    double sin_steer;
    plant_surface_t surfaces[4];
    bool locked[4];
    double cos_grade;
    double gravity_along_m_s2;
    bool relaxing;
    plant_tyre_law_t law;
    plant_law_surface_t law_surfaces[4];
    bool sprung;
    plant_suspension_t body;
    double rolling_resistance_coefficient;
    double rolling_resistance_speed_m_s;
} plant_four_wheel_params_t;

/* The state vector x (u, v, r, psi, X, Y, w_FL, w_FR, w_RL, w_RR) and the lock flags. */
typedef struct {
    double x[PLANT_FOUR_WHEEL_SPRUNG_STATES];
} plant_four_wheel_state_t;

/* combined_friction: (mu_x, mu_y) of one tyre. */
void plant_combined_friction(double slip, double tan_slip_angle, double lateral_weight,
                             double a, double b, double c, double *mu_x, double *mu_y);

/* evaluate() at the state: each wheel's slip, mu_x and normal load, and the body's
 * longitudinal acceleration (what FourWheelPlant.state and its accelerometer read). */
void plant_four_wheel_forces(const plant_four_wheel_state_t *state,
                             const plant_four_wheel_params_t *params, double slip[4],
                             double friction_x[4], double normal_load_n[4],
                             double *accel_x_m_s2);
/* combined_law_friction: (mu_x, mu_y) of Burckhardt's law per unit of load degressivity. */
void plant_combined_law_friction(double slip, double tan_slip_angle, double lateral_weight,
                                 double c1, double c2, double c3, double speed_m_s,
                                 double c4_s_m, double *mu_x, double *mu_y);
/* load_degressivity: 1 - c5 Fz^2, Fz in kN from load_n [N]. */
double plant_load_degressivity(double load_n, double c5_1_kn2);

/* Sub-steps first .. count-1 of one control tick (FourWheelPlant._substeps): starts_nm and
 * targets_nm are [4][count] row-major (channel-major: starts_nm[i * count + j]). The lock flags
 * live in params->locked and are updated. After each sub-step the wheels' road positions are
 * compared with next_switch_m[4]; the loop stops after the first sub-step at which any reached
 * its switch, so the caller can change surfaces. Returns the next sub-step (count when the
 * tick is done), or -1 for a bad range. */
int plant_four_wheel_substeps(plant_four_wheel_state_t *state, plant_four_wheel_params_t *params,
                              const double *starts_nm, const double *targets_nm, int first,
                              int count, double tick_start_s, double substep_s,
                              double decay_half_substep, double decay_substep,
                              const double *next_switch_m);
/* cffi:end */

/* f(t, x, u, params) with u the four applied torques. */
void plant_four_wheel_derivatives(double t_s, const double *x, const double *u,
                                  const void *params, double *dx_dt);

#endif
