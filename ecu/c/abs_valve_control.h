/*
 * abs_valve_control.h - the valve control: each channel's torque request turned into inlet and
 * outlet valve on-times from an integer model of its caliper pressure, and the pump command
 * (mirror of ecu/valve_control.py, bit for bit; read its module docstring for the decision).
 *
 * Pressures in mbar (int32), torques in 0.1 N*m, on-times in the wire's valve steps (100 us);
 * the build and dump law dp = K*sqrt(|dp|*(p + p0)) per step takes its root of a uint64, times
 * each valve's open area over the tick (its opening followed step by step, at most its travel
 * time from closed to open).
 */
#ifndef ABS_VALVE_CONTROL_H
#define ABS_VALVE_CONTROL_H

#include <stdint.h>

/* cffi:begin */
#define ABS_VALVE_CHANNELS 4

/* The calibration (ecu/valve_calibration.py ValveCalibration). */
typedef struct {
    int32_t mbar_per_dnm_q10[4];
    int32_t build_gain_q20[4];
    int32_t dump_gain_q20[4];
    int32_t floor_mbar;
    int32_t accumulator_mbar;
    int32_t max_mbar;
    int32_t hold_band_mbar;
    int32_t pump_run_on_ms;
    int32_t valve_step_us;
    int32_t inlet_travel_steps;
    int32_t outlet_travel_steps;
} abs_valve_calibration_t;

/* One tick's command (valve_control.py ValveCommand). */
typedef struct {
    uint8_t inlet_on[4];
    uint8_t outlet_on[4];
    uint8_t pump;
} abs_valve_command_t;

/* Caller-owned state of the four channels. */
typedef struct {
    abs_valve_calibration_t cal;
    int32_t steps;
    int32_t run_on_ticks;
    int32_t pressure_mbar[4];
    int32_t pump_ticks;
    int32_t inlet_opening[4];   /* 1/travel of full, at the last tick's end */
    int32_t outlet_opening[4];
} abs_valve_control_t;

uint64_t abs_isqrt_u64(uint64_t x);
int32_t abs_valve_area(int32_t *opening, int open_first, int32_t open_steps, int32_t steps,
                       int32_t travel);
int32_t abs_valve_build_rate_mbar(int32_t gain_q20, int32_t from_mbar, int32_t to_mbar,
                                  int32_t pressure_mbar, int32_t floor_mbar);
int abs_valve_control_init(abs_valve_control_t *valves, const abs_valve_calibration_t *cal,
                           int32_t tick_us);
void abs_valve_control_reset(abs_valve_control_t *valves);
int32_t abs_valve_master_mbar(const abs_valve_control_t *valves, int32_t front_demand_dnm);
void abs_valve_control_step(abs_valve_control_t *valves, const uint16_t torque_dnm[4],
                            int32_t controlled_mask, int32_t front_demand_dnm,
                            abs_valve_command_t *command);
int32_t abs_valve_applied_dnm(const abs_valve_control_t *valves, int32_t channel);
/* cffi:end */

#endif /* ABS_VALVE_CONTROL_H */
