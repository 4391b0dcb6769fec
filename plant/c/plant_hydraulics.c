/* The four-channel ABS hydraulic modulator; abs_plant.hydraulics is the reference. */
#include "plant_hydraulics.h"

#include <math.h>

#include "plant_rk4.h"

double plant_master_pressure_pa(double pedal_force_n, const plant_master_t *master)
{
    double push_rod_n, boosted_n, assisted_n, limited_n, pressure;

    if (!(pedal_force_n > 0.0)) {
        return 0.0;
    }
    push_rod_n = pedal_force_n * master->pedal_ratio;
    boosted_n = master->booster_ratio * push_rod_n;
    limited_n = push_rod_n + master->booster_max_assist_n;
    assisted_n = limited_n < boosted_n ? limited_n : boosted_n; /* Python's min(a, b) */
    pressure = assisted_n / master->master_bore_area_m2;
    return master->max_master_pressure_pa < pressure ? master->max_master_pressure_pa : pressure;
}

double plant_orifice_flow_m3_s(double gain, double pressure_drop_pa,
                               double transition_squared_pa2)
{
    double dp = pressure_drop_pa;
    return gain * dp / sqrt(sqrt(dp * dp + transition_squared_pa2));
}

double plant_caliper_pressure_pa(double volume_m3, double volume_ref_m3, double pressure_ref_pa,
                                 double exponent)
{
    if (volume_m3 <= 0.0) {
        return 0.0;
    }
    return pressure_ref_pa * pow(volume_m3 / volume_ref_m3, exponent);
}

static double accumulator_pressure_pa(double volume_m3, const plant_hydraulics_constants_t *c)
{
    double over = volume_m3 - c->capacity_m3;
    double stop = over > 0.0 ? c->stop_rate_pa_m3 * over : 0.0;
    return c->preload_pa + c->rate_pa_m3 * volume_m3 + stop;
}

static double accumulator_fade(double volume_m3, double empty_volume_m3)
{
    if (volume_m3 >= empty_volume_m3) {
        return 1.0;
    }
    if (volume_m3 <= 0.0) {
        return 0.0;
    }
    return volume_m3 / empty_volume_m3;
}

void plant_hydraulics_derivatives(double t_s, const double *y, const double *u,
                                  const void *constants, double *dy_dt)
{
    const plant_hydraulics_constants_t *c = constants;
    double master = u[9];
    double motor = u[8];
    double relief = master < c->relief_pa ? 1.0 : 0.0;
    double acc_pressure[2], fade[2], pump[2], into_acc[2] = {0.0, 0.0};
    double from_master = 0.0;
    int i, k;

    (void)t_s;
    for (k = 0; k < 2; k++) {
        acc_pressure[k] = accumulator_pressure_pa(y[4 + k], c);
    }
    for (k = 0; k < 2; k++) {
        fade[k] = accumulator_fade(y[4 + k], c->empty_volume_m3);
    }
    for (k = 0; k < 2; k++) {
        pump[k] = c->pump_flow_m3_s * motor * fade[k] * relief;
    }
    for (i = 0; i < 4; i++) {
        double p_c, q_in, lift, q_bypass, q_out;

        k = c->circuit[i];
        p_c = plant_caliper_pressure_pa(y[i], c->caliper_volume_ref_m3[i],
                                        c->caliper_pressure_ref_pa, c->caliper_exponent);
        q_in = plant_orifice_flow_m3_s(u[i] * c->inlet_gain[i], master - p_c,
                                       c->transition_squared_pa2);
        lift = p_c - master - c->bypass_cracking_pa;
        q_bypass = lift > 0.0
            ? plant_orifice_flow_m3_s(c->bypass_gain, lift, c->transition_squared_pa2)
            : 0.0;
        q_out = plant_orifice_flow_m3_s(u[4 + i] * c->outlet_gain[i], p_c - acc_pressure[k],
                                        c->transition_squared_pa2);
        if (q_out < 0.0) {
            q_out = q_out * fade[k];
        }
        dy_dt[i] = q_in - q_bypass - q_out;
        into_acc[k] += q_out;
        from_master += q_in - q_bypass;
    }
    dy_dt[4] = into_acc[0] - pump[0];
    dy_dt[5] = into_acc[1] - pump[1];
    dy_dt[6] = from_master - (pump[0] + pump[1]);
    dy_dt[7] = pump[0] + pump[1];
}

static double toward(double x, double target, double step)
{
    double moved;

    if (target > x) {
        moved = x + step;
        return moved < target ? moved : target;
    }
    moved = x - step;
    return moved > target ? moved : target;
}

int plant_modulator_substep(plant_modulator_t *m, double pedal_force_n,
                            const bool *inlet_energised, const bool *outlet_energised,
                            bool pump_on)
{
    bool raw[8], delayed[8];
    double u0[PLANT_HYDRAULICS_INPUTS], u_mid[PLANT_HYDRAULICS_INPUTS],
        u1[PLANT_HYDRAULICS_INPUTS];
    double master, command, half, full, s;
    int v, i, d = m->delay_substeps;

    if (d < 0 || d > PLANT_HYDRAULICS_DELAY_MAX) {
        return -1;
    }
    for (i = 0; i < 4; i++) {
        raw[i] = inlet_energised[i];
        raw[4 + i] = outlet_energised[i];
    }
    if (d == 0) {
        for (v = 0; v < 8; v++) {
            delayed[v] = raw[v];
        }
    } else {
        int j = m->pending_index;
        for (v = 0; v < 8; v++) {
            delayed[v] = m->pending[v][j];
            m->pending[v][j] = raw[v];
        }
        m->pending_index = (j + 1) % d;
    }
    master = plant_master_pressure_pa(pedal_force_n, &m->master);
    for (i = 0; i < 4; i++) {
        double target = delayed[i] ? 0.0 : 1.0;
        double x = m->inlet_open[i];
        u0[i] = x;
        u_mid[i] = toward(x, target, 0.5 * m->inlet_step);
        u1[i] = toward(x, target, m->inlet_step);
        target = delayed[4 + i] ? 1.0 : 0.0;
        x = m->outlet_open[i];
        u0[4 + i] = x;
        u_mid[4 + i] = toward(x, target, 0.5 * m->outlet_step);
        u1[4 + i] = toward(x, target, m->outlet_step);
    }
    command = pump_on ? 1.0 : 0.0;
    half = pump_on ? m->spin_up_half : m->spin_down_half;
    full = pump_on ? m->spin_up_full : m->spin_down_full;
    s = m->motor_speed;
    u0[8] = s;
    u_mid[8] = command + (s - command) * half;
    u1[8] = command + (s - command) * full;
    u0[9] = master;
    u_mid[9] = master;
    u1[9] = master;
    (void)plant_rk4_step(plant_hydraulics_derivatives, PLANT_HYDRAULICS_STATES, m->t_s,
                         m->volumes, m->substep_s, u0, u_mid, u1, &m->constants, m->volumes);
    for (i = 0; i < 4; i++) {
        m->inlet_open[i] = u1[i];
        m->outlet_open[i] = u1[4 + i];
    }
    m->motor_speed = u1[8];
    m->master_pressure_pa = master;
    m->t_s = m->t_s + m->substep_s;
    return 0;
}

int plant_modulator_tick(plant_modulator_t *m, double pedal_force_n, const int *on_substeps,
                         bool pump_on, int substeps)
{
    int j, i;

    for (j = 0; j < substeps; j++) {
        bool inlet[4], outlet[4];
        for (i = 0; i < 4; i++) {
            inlet[i] = j < on_substeps[i];
            outlet[i] = j < on_substeps[4 + i];
        }
        if (plant_modulator_substep(m, pedal_force_n, inlet, outlet, pump_on) != 0) {
            return -1;
        }
    }
    return 0;
}
