/* The sensors the firmware reads, compiled: the road's grade profile, the tone wheel with its
 * capture timer and faults, the accelerometer with pitch, grade, misalignment, drifting bias and
 * quantisation. Mirrors abs_plant.grade, abs_plant.tone_wheel (ToneWheel) and
 * abs_plant.accelerometer, the references (their docstrings explain the models). */
#ifndef PLANT_SENSORS_H
#define PLANT_SENSORS_H

#include <stdbool.h>
#include <stdint.h>

/* cffi:begin */
/* GradeProfile.grade_pct_at over its segments (count >= 1, starts strictly increasing). */
double plant_grade_pct_at(double distance_m, const double *starts_m, const double *grades_pct,
                          const double *ramps_m, int count);

/* ToneWheel: constants, faults and state. */
typedef struct {
    int teeth;
    double tooth_pitch_rad;
    double timer_resolution_s;
    double sensitivity_mv_per_rad_s;
    double threshold_mv;
    double nominal_air_gap_m;
    double gap_decay_m;
    double air_gap_m;
    int missing_tooth;      /* -1: none */
    bool open_circuit;
    double angle_rad;
    double t_s;
    int64_t edge_count;
    int64_t last_edge_timer; /* -1 before the first edge */
} plant_tone_wheel_t;

void plant_tone_wheel_advance(plant_tone_wheel_t *wheel, double angle_rad, double t_s);

/* Accelerometer: constants and the bias state. */
typedef struct {
    double initial_bias_m_s2;
    double bias_drift_m_s3;
    double noise_m_s2;
    double misalignment_rad;
    double lsb_m_s2;
    double range_m_s2;
    double gravity_m_s2;
    double sample_s;
    double bias_decay;
    double bias_kick;
    double markov_bias_m_s2;
    int64_t samples;
} plant_accelerometer_t;

double plant_specific_force_m_s2(double accel_x_m_s2, double accel_z_m_s2, double grade_rad,
                                 double tilt_rad, double gravity_m_s2);
double plant_accelerometer_sample(plant_accelerometer_t *sensor, double accel_x_m_s2,
                                  double accel_z_m_s2, double grade_rad, double pitch_rad,
                                  double bias_normal, double noise_normal);
/* cffi:end */

#endif
