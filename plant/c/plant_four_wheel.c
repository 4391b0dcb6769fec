/* The four-wheel car, compiled; abs_plant.four_wheel_dynamics, abs_plant.four_wheel_tyre and
 * FourWheelPlant._substeps (abs_plant.four_wheel_car) are the reference (their docstrings
 * explain the model). */
#include "plant_four_wheel.h"

#include <math.h>

#include "plant_rk4.h"
#include "plant_suspension.h"
#include "plant_tyre_laws.h"
#include "plant_wheel.h"

/* combined_friction's first half: the lateral slip and the resultant slip. */
static double combined_resultant(double slip, double tan_slip_angle, double lateral_weight,
                                 double *lateral_out)
{
    double lateral = lateral_weight * tan_slip_angle;

    *lateral_out = lateral;
    return sqrt(slip * slip + lateral * lateral);
}

/* combined_friction's curve at the resultant slip (not taken at a resultant of 0). */
static double combined_curve(double resultant, double a, double b, double c)
{
    return resultant == 0.0 ? 0.0 : plant_burckhardt_friction(resultant, a, b, c);
}

/* combined_friction's second half: the curve at the resultant, split along the two slips. */
static void combined_split(double slip, double lateral, double resultant, double curve,
                           double *mu_x, double *mu_y)
{
    double per_slip;

    if (resultant == 0.0) {
        *mu_x = 0.0;
        *mu_y = 0.0;
        return;
    }
    per_slip = curve / resultant;
    *mu_x = per_slip * slip;
    *mu_y = per_slip * lateral;
}

void plant_combined_friction(double slip, double tan_slip_angle, double lateral_weight,
                             double a, double b, double c, double *mu_x, double *mu_y)
{
    double lateral;
    double resultant = combined_resultant(slip, tan_slip_angle, lateral_weight, &lateral);

    combined_split(slip, lateral, resultant, combined_curve(resultant, a, b, c), mu_x, mu_y);
}

void plant_combined_law_friction(double slip, double tan_slip_angle, double lateral_weight,
                                 double c1, double c2, double c3, double speed_m_s,
                                 double c4_s_m, double *mu_x, double *mu_y)
{
    double lateral = lateral_weight * tan_slip_angle;
    double resultant = sqrt(slip * slip + lateral * lateral);
    double per_slip;

    if (resultant == 0.0) {
        *mu_x = 0.0;
        *mu_y = 0.0;
        return;
    }
    per_slip = plant_burckhardt_law_friction(resultant, speed_m_s, 0.0, c1, c2, c3, c4_s_m, 0.0)
               / resultant;
    *mu_x = per_slip * slip;
    *mu_y = per_slip * lateral;
}

double plant_load_degressivity(double load_n, double c5_1_kn2)
{
    double load_kn = load_n * 1.0e-3;
    return 1.0 - c5_1_kn2 * load_kn * load_kn;
}

/* _wheel_kinematics(): a wheel's speed along its own (steered) frame and the tangent of its
 * slip angle (the wheel centre's velocity in the car's frame, turned into the wheel's). */
static void wheel_kinematics(const double *x, const plant_four_wheel_params_t *params, int i,
                             double *wheel_u_out, double *tan_alpha_out)
{
    const plant_four_wheel_car_t *car = &params->car;
    double vx = x[0] - x[2] * car->wheel_y_m[i];
    double vy = x[1] + x[2] * car->wheel_x_m[i];
    double wheel_u, wheel_v;

    if (i < 2) {
        wheel_u = vx * params->cos_steer + vy * params->sin_steer;
        wheel_v = vy * params->cos_steer - vx * params->sin_steer;
    } else {
        wheel_u = vx;
        wheel_v = vy;
    }
    *wheel_u_out = wheel_u;
    *tan_alpha_out = wheel_v / (wheel_u > car->slip_speed_floor_m_s ? wheel_u
                                                                    : car->slip_speed_floor_m_s);
}

/* _to_car_frame(): a wheel's force coefficients (-mu: against the slip) in the car's frame. */
static void to_car_frame(const plant_four_wheel_params_t *params, int i, double fx, double fy,
                         double *gx, double *gy)
{
    if (i < 2) {
        *gx = -fx * params->cos_steer + fy * params->sin_steer;
        *gy = -fx * params->sin_steer - fy * params->cos_steer;
    } else {
        *gx = -fx;
        *gy = -fy;
    }
}

/* _rigid_body_degressive(): the rigid body's loads with Burckhardt's load degressivity, the
 * closed form at the static loads' degressivity and once more at the loads it gave. */
static void rigid_body_degressive(const plant_four_wheel_params_t *params, const double *gx,
                                  double c5, double drag, double *loads, double *degress,
                                  double *accel_x_out, double *sum_fx_out)
{
    const plant_four_wheel_car_t *car = &params->car;
    double k = car->transfer_kg;
    double along = params->gravity_along_m_s2;
    double front_load = car->static_load_n[0] * params->cos_grade;
    double rear_load = car->static_load_n[2] * params->cos_grade;
    double accel_x = 0.0;
    double front_sum, rear_sum, specific_x, sum_fx;
    int i, pass;

    for (pass = 0; pass < 2; pass++) {
        degress[0] = plant_load_degressivity(front_load, c5);
        degress[1] = plant_load_degressivity(front_load, c5);
        degress[2] = plant_load_degressivity(rear_load, c5);
        degress[3] = plant_load_degressivity(rear_load, c5);
        front_sum = gx[0] * degress[0] + gx[1] * degress[1];
        rear_sum = gx[2] * degress[2] + gx[3] * degress[3];
        accel_x = ((front_sum * car->static_load_n[0] + rear_sum * car->static_load_n[2])
                       * params->cos_grade - drag)
                  / (car->mass_kg + k * (front_sum - rear_sum)) - along;
        specific_x = accel_x + along;
        front_load = car->static_load_n[0] * params->cos_grade - k * specific_x;
        rear_load = car->static_load_n[2] * params->cos_grade + k * specific_x;
        front_load = front_load > 0.0 ? front_load : 0.0;
        rear_load = rear_load > 0.0 ? rear_load : 0.0;
    }
    loads[0] = front_load;
    loads[1] = front_load;
    loads[2] = rear_load;
    loads[3] = rear_load;
    sum_fx = 0.0;
    for (i = 0; i < 4; i++) {
        sum_fx += gx[i] * degress[i] * loads[i];
    }
    *accel_x_out = accel_x;
    *sum_fx_out = sum_fx;
}

/* _sprung_body(): the loads from the springs, the lateral transfer at a_y = u r. */
static void sprung_body(const double *x, const plant_four_wheel_params_t *params,
                        const double *gx, double c5, double drag, double *loads,
                        double *degress, double *accel_x_out, double *sum_fx_out)
{
    const plant_four_wheel_car_t *car = &params->car;
    const plant_suspension_t *body = &params->body;
    double front, rear, lateral, lateral_front, lateral_rear, sum_fx;
    double raw[4];
    int i;

    plant_suspension_axle_load_changes_n(&x[PLANT_FOUR_WHEEL_BODY0], body, &front, &rear);
    lateral = x[0] * x[2];
    lateral_front = body->lateral_transfer_front_kg * lateral;
    lateral_rear = body->lateral_transfer_rear_kg * lateral;
    raw[0] = car->static_load_n[0] * params->cos_grade + 0.5 * front - lateral_front;
    raw[1] = car->static_load_n[1] * params->cos_grade + 0.5 * front + lateral_front;
    raw[2] = car->static_load_n[2] * params->cos_grade + 0.5 * rear - lateral_rear;
    raw[3] = car->static_load_n[3] * params->cos_grade + 0.5 * rear + lateral_rear;
    for (i = 0; i < 4; i++) {
        loads[i] = raw[i] > 0.0 ? raw[i] : 0.0;
    }
    for (i = 0; i < 4; i++) {
        degress[i] = plant_load_degressivity(loads[i], c5);
    }
    sum_fx = 0.0;
    for (i = 0; i < 4; i++) {
        sum_fx += gx[i] * degress[i] * loads[i];
    }
    *accel_x_out = (sum_fx - drag) * car->inverse_mass_1_kg - params->gravity_along_m_s2;
    *sum_fx_out = sum_fx;
}

/* _evaluate_extended(): evaluate() with Burckhardt's tyre on the transient slips and/or the
 * sprung body; rates gets d(lambda_t)/dt of each wheel (0 with the paper's tyre). */
static void evaluate_extended(const double *x, const plant_four_wheel_params_t *params,
                              double *mu_x, double *loads, double *accel_x_out,
                              double *accel_y_out, double *moment_out, double *rates,
                              double *sum_fx_out)
{
    const plant_four_wheel_car_t *car = &params->car;
    const plant_tyre_law_t *law = &params->law;
    double u = x[0];
    double floor_m_s = car->slip_speed_floor_m_s;
    double gx[4], gy[4], fxs[4], degress[4];
    double drag, c5, force_y, moment;
    int i;

    for (i = 0; i < 4; i++) {
        double wheel_u, lam, tan_alpha, fx, fy;

        wheel_kinematics(x, params, i, &wheel_u, &tan_alpha);
        if (params->relaxing) {
            const plant_law_surface_t *surface = &params->law_surfaces[i];
            double transient = x[PLANT_FOUR_WHEEL_STATES + i];

            if (params->locked[i]) {
                lam = plant_locked_slip(wheel_u, floor_m_s);
            } else {
                lam = plant_signed_slip(wheel_u, x[6 + i], car->wheel_radius_m, floor_m_s);
            }
            plant_combined_law_friction(transient, tan_alpha, car->lateral_slip_weight,
                                        surface->c1, surface->c2, surface->c3, wheel_u,
                                        law->c4_s_m, &fx, &fy);
            rates[i] = plant_transient_slip_derivative(transient, lam, wheel_u,
                                                       law->relaxation_length_m,
                                                       law->relaxation_speed_floor_m_s);
        } else {
            const plant_surface_t *surface = &params->surfaces[i];

            if (params->locked[i]) {
                lam = plant_locked_slip(wheel_u, floor_m_s);
            } else {
                lam = plant_slip_ratio(wheel_u, x[6 + i], car->wheel_radius_m, floor_m_s);
            }
            plant_combined_friction(lam, tan_alpha, car->lateral_slip_weight, surface->a,
                                    surface->b, surface->c, &fx, &fy);
            rates[i] = 0.0;
        }
        fxs[i] = fx;
        to_car_frame(params, i, fx, fy, &gx[i], &gy[i]);
    }
    c5 = params->relaxing ? law->c5_1_kn2 : 0.0;
    drag = car->drag_factor_kg_m * u * u;
    if (params->sprung) {
        sprung_body(x, params, gx, c5, drag, loads, degress, accel_x_out, sum_fx_out);
    } else {
        rigid_body_degressive(params, gx, c5, drag, loads, degress, accel_x_out, sum_fx_out);
    }
    force_y = 0.0;
    moment = 0.0;
    for (i = 0; i < 4; i++) {
        double fx_body = gx[i] * degress[i] * loads[i];
        double fy_body = gy[i] * degress[i] * loads[i];
        force_y += fy_body;
        moment += car->wheel_x_m[i] * fy_body - car->wheel_y_m[i] * fx_body;
    }
    for (i = 0; i < 4; i++) {
        mu_x[i] = fxs[i] * degress[i];
    }
    *accel_y_out = force_y * car->inverse_mass_1_kg;
    *moment_out = moment;
}

/* evaluate() with the paper's tyre: slips, mu_x, loads and the body's accelerations. */
static void evaluate_paper(const double *x, const plant_four_wheel_params_t *params,
                           double *slips, double *mu_x, double *loads, double *accel_x_out,
                           double *accel_y_out, double *moment_out)
{
    const plant_four_wheel_car_t *car = &params->car;
    double u = x[0];
    double floor_m_s = car->slip_speed_floor_m_s;
    double gx[4], gy[4], lams[4], tan_alphas[4], laterals[4], resultants[4], curves[4];
    double drag, k, front_sum, rear_sum, accel_x, front_load, rear_load, force_y, moment;
    double along, specific_x;
    int i;

    /* combined_friction stage by stage over the four wheels (their slips, their resultants,
     * the curve at each, the split): the wheels are independent, so each stage's divisions,
     * square roots and expm1 calls find their arguments ready and the processor overlaps them
     * (wheel by wheel, each waited on the one before). The same operations on the same values
     * as wheel by wheel, so the same bits. */
    for (i = 0; i < 4; i++) {
        double wheel_u;

        wheel_kinematics(x, params, i, &wheel_u, &tan_alphas[i]);
        if (params->locked[i]) {
            lams[i] = plant_locked_slip(wheel_u, floor_m_s);
        } else {
            lams[i] = plant_slip_ratio(wheel_u, x[6 + i], car->wheel_radius_m, floor_m_s);
        }
    }
    for (i = 0; i < 4; i++) {
        resultants[i] = combined_resultant(lams[i], tan_alphas[i], car->lateral_slip_weight,
                                           &laterals[i]);
    }
    for (i = 0; i < 4; i++) {
        const plant_surface_t *surface = &params->surfaces[i];

        curves[i] = combined_curve(resultants[i], surface->a, surface->b, surface->c);
    }
    for (i = 0; i < 4; i++) {
        double lam = lams[i], fx, fy;

        combined_split(lam, laterals[i], resultants[i], curves[i], &fx, &fy);
        if (slips != NULL) {
            slips[i] = lam;
        }
        mu_x[i] = fx;
        to_car_frame(params, i, fx, fy, &gx[i], &gy[i]);
    }
    drag = car->drag_factor_kg_m * u * u;
    k = car->transfer_kg;
    front_sum = gx[0] + gx[1];
    rear_sum = gx[2] + gx[3];
    along = params->gravity_along_m_s2;
    accel_x = ((front_sum * car->static_load_n[0] + rear_sum * car->static_load_n[2])
                   * params->cos_grade - drag)
              / (car->mass_kg + k * (front_sum - rear_sum)) - along;
    specific_x = accel_x + along;
    front_load = car->static_load_n[0] * params->cos_grade - k * specific_x;
    rear_load = car->static_load_n[2] * params->cos_grade + k * specific_x;
    front_load = front_load > 0.0 ? front_load : 0.0;
    rear_load = rear_load > 0.0 ? rear_load : 0.0;
    loads[0] = front_load;
    loads[1] = front_load;
    loads[2] = rear_load;
    loads[3] = rear_load;
    force_y = 0.0;
    moment = 0.0;
    for (i = 0; i < 4; i++) {
        double fx_body = gx[i] * loads[i];
        double fy_body = gy[i] * loads[i];
        force_y += fy_body;
        moment += car->wheel_x_m[i] * fy_body - car->wheel_y_m[i] * fx_body;
    }
    *accel_x_out = accel_x;
    *accel_y_out = force_y * car->inverse_mass_1_kg;
    *moment_out = moment;
}

/* evaluate(): the paper's tyre on the rigid body (slips, if not NULL, gets each wheel's slip),
 * or the extended car (rates then gets d(lambda_t)/dt, sum_fx the tyres' force sum; slips is
 * not written: the fused loop, its one reader, runs the paper's car only). */
static void evaluate(const double *x, const plant_four_wheel_params_t *params, double *slips,
                     double *mu_x, double *loads, double *accel_x_out, double *accel_y_out,
                     double *moment_out, double *rates, double *sum_fx)
{
    if (params->relaxing || params->sprung) {
        evaluate_extended(x, params, mu_x, loads, accel_x_out, accel_y_out, moment_out, rates,
                          sum_fx);
    } else {
        evaluate_paper(x, params, slips, mu_x, loads, accel_x_out, accel_y_out, moment_out);
    }
}

void plant_four_wheel_forces(const plant_four_wheel_state_t *state,
                             const plant_four_wheel_params_t *params, double slip[4],
                             double friction_x[4], double normal_load_n[4],
                             double *accel_x_m_s2)
{
    double accel_y, moment, rates[4], sum_fx = 0.0;

    evaluate(state->x, params, slip, friction_x, normal_load_n, accel_x_m_s2, &accel_y,
             &moment, rates, &sum_fx);
}

void plant_four_wheel_derivatives(double t_s, const double *x, const double *u,
                                  const void *params, double *dx_dt)
{
    const plant_four_wheel_params_t *p = params;
    const plant_four_wheel_car_t *car = &p->car;
    double mu_x[4], loads[4], rates[4], accel_x, accel_y, moment, sum_fx = 0.0;
    double speed_u = x[0], speed_v = x[1], yaw_rate = x[2], heading = x[3];
    double cos_h, sin_h;
    int i;

    (void)t_s;
    /* the heading's cos and sin first: independent of the tyres, they then overlap them */
    cos_h = cos(heading);
    sin_h = sin(heading);
    evaluate(x, p, NULL, mu_x, loads, &accel_x, &accel_y, &moment, rates, &sum_fx);
    dx_dt[0] = accel_x + speed_v * yaw_rate;
    dx_dt[1] = accel_y - speed_u * yaw_rate;
    dx_dt[2] = moment * car->inverse_yaw_inertia;
    dx_dt[3] = yaw_rate;
    dx_dt[4] = speed_u * cos_h - speed_v * sin_h;
    dx_dt[5] = speed_u * sin_h + speed_v * cos_h;
    for (i = 0; i < 4; i++) {
        if (p->locked[i]) {
            dx_dt[6 + i] = 0.0;
        } else {
            double torque = u[i];

            if (p->sprung) {
                torque = torque + plant_rolling_resistance_torque_nm(
                    loads[i], x[6 + i], car->wheel_radius_m, p->rolling_resistance_coefficient,
                    p->rolling_resistance_speed_m_s);
            }
            dx_dt[6 + i] = plant_wheel_angular_acceleration(
                mu_x[i], x[6 + i], torque, car->radius_per_inertia * loads[i],
                car->viscous_rate_1_s, car->inverse_inertia_1_kg_m2);
        }
    }
    if (p->relaxing || p->sprung) {
        for (i = 0; i < 4; i++) {
            dx_dt[PLANT_FOUR_WHEEL_STATES + i] = rates[i];
        }
    }
    if (p->sprung) {
        double force[1];

        force[0] = sum_fx;
        plant_suspension_derivatives(t_s, &x[PLANT_FOUR_WHEEL_BODY0], force, &p->body,
                                     &dx_dt[PLANT_FOUR_WHEEL_BODY0]);
    }
}

/* road_torque_nm: r*mu_x*F_z of wheel `wheel` held at w = 0. */
static double road_torque_nm(const double *x, const plant_four_wheel_params_t *params,
                             int wheel)
{
    plant_four_wheel_params_t held = *params;
    double mu_x[4], loads[4], rates[4], accel_x, accel_y, moment, sum_fx = 0.0;

    held.locked[wheel] = true;
    evaluate(x, &held, NULL, mu_x, loads, &accel_x, &accel_y, &moment, rates, &sum_fx);
    return params->car.wheel_radius_m * mu_x[wheel] * loads[wheel];
}

/* cos and sin of the heading given: the same for every wheel, so taken once (the same values
 * as the Python's per-wheel calls, which take them of the same heading). */
static double wheel_position_m(const double *x, const plant_four_wheel_car_t *car, int wheel,
                               double cos_heading, double sin_heading)
{
    return x[4] + car->wheel_x_m[wheel] * cos_heading - car->wheel_y_m[wheel] * sin_heading;
}

int plant_four_wheel_substeps(plant_four_wheel_state_t *state, plant_four_wheel_params_t *params,
                              const double *starts_nm, const double *targets_nm, int first,
                              int count, double tick_start_s, double substep_s,
                              double decay_half_substep, double decay_substep,
                              const double *next_switch_m)
{
    double *x = state->x;
    size_t states = params->sprung ? PLANT_FOUR_WHEEL_SPRUNG_STATES
                    : (params->relaxing ? PLANT_FOUR_WHEEL_RELAXED_STATES
                                        : PLANT_FOUR_WHEEL_STATES);
    int j, i;

    if (first < 0 || count < first || count > PLANT_FOUR_WHEEL_SUBSTEPS_MAX) {
        return -1;
    }
    for (j = first; j < count; j++) {
        double starts[4], mids[4], ends[4];
        double cos_heading, sin_heading;
        bool switched = false;

        for (i = 0; i < 4; i++) {
            starts[i] = starts_nm[i * count + j];
        }
        for (i = 0; i < 4; i++) {
            if (params->locked[i] && starts[i] < road_torque_nm(x, params, i)) {
                params->locked[i] = false; /* the road now turns the wheel against the brake */
            }
        }
        for (i = 0; i < 4; i++) {
            double target = targets_nm[i * count + j];
            mids[i] = target + (starts[i] - target) * decay_half_substep;
        }
        for (i = 0; i < 4; i++) {
            double target = targets_nm[i * count + j];
            ends[i] = target + (starts[i] - target) * decay_substep;
        }
        (void)plant_rk4_step(plant_four_wheel_derivatives, states,
                             tick_start_s + (double)j * substep_s, x, substep_s, starts, mids,
                             ends, params, x);
        if (x[0] < 0.0) {
            x[0] = 0.0;
        }
        for (i = 0; i < 4; i++) {
            if (!params->locked[i] && x[6 + i] <= 0.0) {
                x[6 + i] = 0.0;
                params->locked[i] = ends[i] >= road_torque_nm(x, params, i);
            }
        }
        cos_heading = cos(x[3]);
        sin_heading = sin(x[3]);
        for (i = 0; i < 4; i++) {
            if (wheel_position_m(x, &params->car, i, cos_heading, sin_heading)
                >= next_switch_m[i]) {
                switched = true;
            }
        }
        if (switched) {
            j++;
            break;
        }
    }
    return j;
}
