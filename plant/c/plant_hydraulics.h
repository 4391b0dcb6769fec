/* The four-channel ABS hydraulic modulator, compiled. Mirrors abs_plant.hydraulics, the
 * reference (its module docstring explains the model; abs_plant.hydraulics_params gives the
 * constants and their sources): the same operations in the same order, so the same bits
 * (tests/plant/test_hydraulics_c.py compares every state). */
#ifndef PLANT_HYDRAULICS_H
#define PLANT_HYDRAULICS_H

#include <stdbool.h>

/* cffi:begin */
#define PLANT_HYDRAULICS_STATES 8
#define PLANT_HYDRAULICS_INPUTS 10
#define PLANT_HYDRAULICS_DELAY_MAX 256

/* ModulatorConstants: what the right-hand side needs, folded once. */
typedef struct {
    double inlet_gain[4];          /* C_d*A*sqrt(2/rho) [m^3/(s sqrt(Pa))] */
    double outlet_gain[4];
    double bypass_gain;
    double bypass_cracking_pa;
    double transition_squared_pa2; /* dp_t^2 [Pa^2] */
    double caliper_volume_ref_m3[4];
    double caliper_pressure_ref_pa;
    double caliper_exponent;
    int circuit[4];
    double preload_pa;
    double rate_pa_m3;
    double capacity_m3;
    double stop_rate_pa_m3;
    double empty_volume_m3;
    double pump_flow_m3_s;
    double relief_pa;
} plant_hydraulics_constants_t;

/* The driver side of HydraulicParams (master_pressure_pa). */
typedef struct {
    double pedal_ratio;
    double booster_ratio;
    double booster_max_assist_n;
    double master_bore_area_m2;
    double max_master_pressure_pa;
} plant_master_t;

/* HydraulicModulator: constants, per-sub-step factors and the state. */
typedef struct {
    plant_hydraulics_constants_t constants;
    plant_master_t master;
    double substep_s;
    double inlet_step;     /* h / inlet travel time */
    double outlet_step;
    double spin_up_half;   /* e^(-h/(2 tau_up)) */
    double spin_up_full;
    double spin_down_half;
    double spin_down_full;
    int delay_substeps;    /* <= PLANT_HYDRAULICS_DELAY_MAX */
    double volumes[PLANT_HYDRAULICS_STATES];
    double inlet_open[4];
    double outlet_open[4];
    double motor_speed;
    double master_pressure_pa;
    double t_s;
    bool pending[8][PLANT_HYDRAULICS_DELAY_MAX]; /* inlets 0..3, outlets 4..7 */
    int pending_index;
} plant_modulator_t;

double plant_master_pressure_pa(double pedal_force_n, const plant_master_t *master);
double plant_orifice_flow_m3_s(double gain, double pressure_drop_pa,
                               double transition_squared_pa2);
double plant_caliper_pressure_pa(double volume_m3, double volume_ref_m3, double pressure_ref_pa,
                                 double exponent);
/* f(t, y[8], u[10], constants, dy[8]) */
void plant_hydraulics_derivatives(double t_s, const double *y, const double *u,
                                  const void *constants, double *dy_dt);
/* One sub-step with these commands (energised: inlet closing, outlet opening). Returns 0, or
 * -1 for a delay beyond PLANT_HYDRAULICS_DELAY_MAX. */
int plant_modulator_substep(plant_modulator_t *modulator, double pedal_force_n,
                            const bool *inlet_energised, const bool *outlet_energised,
                            bool pump_on);
/* One control tick: valve v energised for its first on_substeps[v] sub-steps (inlets 0..3,
 * outlets 4..7). Returns 0 or -1 as plant_modulator_substep. */
int plant_modulator_tick(plant_modulator_t *modulator, double pedal_force_n,
                         const int *on_substeps, bool pump_on, int substeps);
/* cffi:end */

#endif
