/* The sensors; abs_plant.grade, abs_plant.tone_wheel and abs_plant.accelerometer are the
 * references they equal bit for bit. */
#include "plant_sensors.h"

#include <math.h>

double plant_grade_pct_at(double distance_m, const double *starts_m, const double *grades_pct,
                          const double *ramps_m, int count)
{
    int index = count - 1;
    double into, previous;

    /* bisect_right(starts, d) - 1 */
    while (index > 0 && starts_m[index] > distance_m) {
        index--;
    }
    if (index == 0 && starts_m[0] > distance_m) {
        return grades_pct[0];
    }
    previous = index > 0 ? grades_pct[index - 1] : 0.0;
    into = distance_m - starts_m[index];
    if (ramps_m[index] > 0.0 && into < ramps_m[index]) {
        return previous + (grades_pct[index] - previous) * (into / ramps_m[index]);
    }
    return grades_pct[index];
}

void plant_tone_wheel_advance(plant_tone_wheel_t *w, double angle_rad, double t_s)
{
    double theta0 = w->angle_rad, theta1 = angle_rad;
    double t0 = w->t_s;
    double swept, duration, speed, amplitude, pitch;
    int64_t first, last, k;

    w->angle_rad = theta1;
    w->t_s = t_s;
    swept = theta1 - theta0;
    if (w->open_circuit || !(swept > 0.0)) {
        return;
    }
    duration = t_s - t0;
    speed = swept / duration;
    amplitude = w->sensitivity_mv_per_rad_s * speed
        * exp(-(w->air_gap_m - w->nominal_air_gap_m) / w->gap_decay_m);
    if (amplitude < w->threshold_mv) {
        return;
    }
    pitch = w->tooth_pitch_rad;
    first = (int64_t)floor(theta0 / pitch) + 1;
    last = (int64_t)floor(theta1 / pitch);
    for (k = first; k <= last; k++) {
        int64_t tooth = ((k % w->teeth) + w->teeth) % w->teeth; /* Python's k % N */
        double t_edge;

        if (tooth == w->missing_tooth) {
            continue;
        }
        t_edge = t0 + ((double)k * pitch - theta0) / swept * duration;
        w->edge_count += 1;
        w->last_edge_timer = (int64_t)floor(t_edge / w->timer_resolution_s);
    }
}

double plant_specific_force_m_s2(double accel_x_m_s2, double accel_z_m_s2, double grade_rad,
                                 double tilt_rad, double gravity_m_s2)
{
    double along = accel_x_m_s2 + gravity_m_s2 * sin(grade_rad);
    double normal = accel_z_m_s2 + gravity_m_s2 * cos(grade_rad);
    return along * cos(tilt_rad) + normal * sin(tilt_rad);
}

double plant_accelerometer_sample(plant_accelerometer_t *s, double accel_x_m_s2,
                                  double accel_z_m_s2, double grade_rad, double pitch_rad,
                                  double bias_normal, double noise_normal)
{
    double force, drift, bias, raw, clipped;

    s->markov_bias_m_s2 = s->bias_decay * s->markov_bias_m_s2 + s->bias_kick * bias_normal;
    s->samples += 1;
    force = plant_specific_force_m_s2(accel_x_m_s2, accel_z_m_s2, grade_rad,
                                      pitch_rad + s->misalignment_rad, s->gravity_m_s2);
    drift = s->bias_drift_m_s3 * ((double)s->samples * s->sample_s);
    bias = s->initial_bias_m_s2 + drift + s->markov_bias_m_s2;
    raw = force + bias + s->noise_m_s2 * noise_normal;
    clipped = raw < s->range_m_s2 ? raw : s->range_m_s2;
    clipped = clipped > -s->range_m_s2 ? clipped : -s->range_m_s2;
    return floor(clipped / s->lsb_m_s2 + 0.5) * s->lsb_m_s2;
}
