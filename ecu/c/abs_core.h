/*
 * abs_core.h - the firmware core: one control tick over a vehicle's channels, on integers only
 * (mirror of ecu/core.py EcuCore and ecu/policies.py; the core's module docstring has the
 * tick's order).
 *
 * CMSIS-DSP style: the caller owns one abs_core_t (configuration derived once by
 * abs_core_init, state changed by the step functions); no heap, no globals, no I/O, no clock.
 * The state is sized for the largest vehicle (ABS_CORNERS_MAX corners, ABS_CHANNELS_MAX
 * channels, ABS_STREAMS_MAX streams), as a firmware sized at compile time for its variants.
 *
 * What differs between vehicles is composed at init by the vehicle (abs_app.h abs_vehicle_t,
 * ecu/c/abs_<vehicle>.c, the mirror of its channel set): the streams, the layout, and three
 * policies behind interfaces of function pointers (as the controllers', abs_controllers.h):
 * the speed source, the entry policy and the slip targets' observer.  A policy's state is its
 * member of a union below (state_member names it; "" : none).
 *
 * Domain.  The Python model accepts any calibration its validator passes; the C core holds
 * its state in the MCU's widths, so abs_core_init also checks the narrower domain those widths
 * are proved for and refuses anything outside it (ABS_INIT_* codes): tick_us within
 * [1, 10000], torque_max_dnm <= 65535, debounce_limit <= 255, a friction window of at most 255
 * ticks, schedules of at most ABS_*_SCHEDULE_MAX points, per-tick steps within int32, the
 * schedules' switches 0 or 1, the PID / bang-bang constants of their init functions, and the
 * four-wheel calibration's (curves, shifts, dead time).  Samples: within the DBC's ranges (the
 * app checks them).
 */
#ifndef ABS_CORE_H
#define ABS_CORE_H

#include <stdint.h>

#include "abs_calibration.h"
#include "abs_controllers.h"
#include "abs_first_build.h"
#include "abs_friction.h"
#include "abs_fuzzy_table.h"
#include "abs_fw_calibration.h"
#include "abs_pass_through.h"
#include "abs_reference_axle.h"
#include "abs_reference_speed.h"
#include "abs_slip_target.h"
#include "abs_state_machine.h"
#include "abs_supervision.h"
#include "abs_wheel_friction.h"
#include "abs_yaw_delay.h"
#include "abs_cornering.h"

/* cffi:begin */
#define ABS_INIT_OK 0
#define ABS_INIT_TICK 1
#define ABS_INIT_CALIBRATION 2
#define ABS_INIT_SUPERVISOR 3
#define ABS_INIT_FRICTION 4
#define ABS_INIT_ZERO 5
#define ABS_INIT_PID 6
#define ABS_INIT_BANGBANG 7
#define ABS_INIT_VARIANT 8
#define ABS_INIT_DBC 9
#define ABS_INIT_FOUR_WHEEL 10
#define ABS_INIT_OPTIONS 11
#define ABS_INIT_VALVES 12

#define ABS_TICK_US_MAX 10000
#define ABS_Z0_NONE -1

/* What one tick produces (core.py CoreOutputs). */
typedef struct {
    uint16_t torque_dnm[ABS_CORNERS_MAX];
    int16_t slip_q15[ABS_CORNERS_MAX];
    int16_t slip_target_q15[ABS_CORNERS_MAX];
    int16_t wheel_mu_q14[ABS_CORNERS_MAX];
    uint8_t surface_class[ABS_CORNERS_MAX];
    int32_t ref_speed_mm_s;
    uint16_t ref_age_ticks;
    uint16_t ref_decel_mm_s2;
    int16_t vehicle_mu_q14;
    int16_t z0_q15;
    uint8_t active_mask;
    uint8_t state;
    uint8_t fault_code;
    uint8_t ref_state;
    uint8_t mu_split;
    uint8_t vehicle_surface_class;
    uint8_t degraded_wheels;  /* bit i: wheel i's sensor is degraded */
    abs_error_counters_t counters;
} abs_core_outputs_t;

/*
 * What the core keeps of its latest outputs (EcuCore._outputs): the tick's own results and the
 * counters as they were then (a pedal frame can change the live ones before the next hello).
 * The other fields change only where outputs are made, so they are read from the live state.
 */
typedef struct {
    uint16_t torque_dnm[ABS_CORNERS_MAX];
    int16_t slip_q15[ABS_CORNERS_MAX];
    uint8_t active_mask;
    uint8_t mu_split;
    abs_error_counters_t counters;
} abs_core_last_t;

/* The estimated speed's state (speed_source.py EstimatedSpeed): the estimator's, the axle's. */
typedef struct {
    abs_reference_speed_state_t reference;
    abs_reference_axle_state_t axle;
} abs_estimated_speed_state_t;

/* Everything that changes at run time (the field names are the Python's snapshot's). */
typedef struct {
    abs_supervisor_state_t supervisor;
    abs_mode_state_t mode;
    abs_friction_state_t friction;
    abs_slip_target_state_t targets[ABS_CORNERS_MAX];
    abs_controller_state_t controllers[ABS_CHANNELS_MAX];
    union {
        abs_estimated_speed_state_t estimated;
    } speed;
    union {
        abs_first_build_state_t first_build[ABS_CHANNELS_MAX];
        abs_pass_through_state_t pass_through;
    } entry;
    union {
        abs_torque_balance_state_t torque_balance;
    } observer;
    abs_yaw_delay_state_t yaw;
    uint16_t commands_dnm[ABS_CHANNELS_MAX];
    int16_t slips_q15[ABS_CORNERS_MAX];
    abs_core_last_t last;
} abs_core_state_t;

struct abs_core;

/* The speed source (policies.py SpeedSource). */
typedef struct {
    const char *state_member;  /* its member of abs_core_state_t.speed ("" : none) */
    /* One tick: the speed [mm/s]; writes state.slips_q15.  elapsed_ticks: the control ticks
     * since the last one (1 + the frames the supervision counted as lost before this one). */
    int32_t (*speed_step)(struct abs_core *core, int accepted, int32_t elapsed_ticks,
                          int braking);
    int32_t (*speed_now)(const struct abs_core *core);
    int32_t (*speed_accel)(const struct abs_core *core);
    /* 1: the rear axle is released this tick to measure the speed (reference_axle.py) */
    int (*speed_rear_released)(const struct abs_core *core);
    /* ref_state, ref_age_ticks and ref_decel_mm_s2 of the outputs */
    void (*speed_outputs)(const struct abs_core *core, abs_core_outputs_t *outputs);
} abs_speed_api_t;

/* The entry policy (policies.py EntryPolicy). */
typedef struct {
    const char *state_member;  /* its member of abs_core_state_t.entry */
    void (*entry_reset)(struct abs_core *core, const int32_t limits[]);
    /* One ACTIVE tick of a channel: its torque; *controlled: under slip control.  ``inputs``
     * carries the friction estimate (z0, mu); the policy fills the rest for the controller. */
    int32_t (*entry_step)(struct abs_core *core, int32_t channel, int32_t slip_q15,
                          int32_t target_q15, int32_t v_mm_s, int32_t limit_dnm,
                          abs_control_inputs_t *inputs, int *controlled);
    int (*entry_controlled)(const struct abs_core *core, int32_t channel);
    int (*entry_entered)(const struct abs_core *core, int32_t channel);
} abs_entry_api_t;

/* The slip targets' observer (policies.py SlipTargetObserver). */
typedef struct {
    const char *state_member;  /* its member of abs_core_state_t.observer ("" : none) */
    void (*observer_reset)(struct abs_core *core);
    void (*observer_begin)(struct abs_core *core);
    void (*observer_observe)(struct abs_core *core, const int32_t targets[]);
    void (*observer_end)(struct abs_core *core, const int32_t torques[]);
    int32_t (*observer_wheel_mu)(const struct abs_core *core, int32_t corner);
    /* After the tick: a corner's applied torque as the valve control models it. */
    void (*observer_take_applied)(struct abs_core *core, int32_t corner, int32_t torque_dnm);
} abs_observer_api_t;

/* What the vehicle composes the core of (core.py CoreParts), and what is derived once. */
typedef struct {
    const abs_calibration_t *cal;       /* supervision, mode, friction, the front wheels' */
    const abs_fw_calibration_t *fw;     /* the vehicle's own calibration (NULL: none) */
    const abs_controller_api_t *controller_api;  /* the controller (abs_controllers.h) */
    abs_controller_env_t controller[2];          /* what the front and rear ones run with */
    abs_supervisor_config_t supervisor;
    abs_friction_config_t friction;
    abs_slip_target_config_t targets;
    const abs_speed_api_t *speed_api;
    const abs_entry_api_t *entry_api;
    const abs_observer_api_t *observer_api;
    abs_reference_speed_config_t reference;  /* the estimated speed's */
    abs_reference_axle_config_t reference_axle;  /* the estimated speed's */
    abs_first_build_config_t first_build;    /* the first build's */
    abs_pass_through_config_t pass_through;  /* the pass-through cycle's */
    abs_torque_balance_config_t torque_balance;
    abs_yaw_delay_config_t yaw;
    abs_cornering_config_t cornering; /* the rear channels' cap in a turn */
    int32_t votes_band_q15;  /* the friction votes' working-point band */
    int32_t tick_us;
    uint8_t variant;         /* the controller's id (its index in abs_controllers.c) */
    uint8_t corners;
    uint8_t channels;
    uint8_t corner_shift;    /* log2(corners): the mean of their slips is a shift */
    uint8_t pedal_stream;    /* the pedal's index among the streams */
    uint8_t inertial_stream; /* the inertial sensor's (the estimated speed's) */
    uint8_t channel_wheels[ABS_CHANNELS_MAX][2];  /* each channel's corners */
    uint8_t channel_wheel_count[ABS_CHANNELS_MAX];
    uint8_t channel_env[ABS_CHANNELS_MAX];        /* its controller's environment: 0 front */
    uint8_t channel_of[ABS_CORNERS_MAX];
    uint8_t corner_demands[ABS_CORNERS_MAX];      /* each corner's demand among the pedal's */
} abs_core_config_t;

typedef struct abs_core {
    abs_core_config_t config;
    abs_core_state_t state;
} abs_core_t;

/* The calibrations a core runs on (kept by pointer, as const blocks in flash). */
typedef struct {
    const abs_calibration_t *cal[2];   /* the wheels' front and rear (the quarter car: one) */
    const abs_fw_calibration_t *fw;    /* the vehicle's own (NULL: none) */
    const abs_fuzzy_table_q15_t *table;
} abs_core_calibrations_t;

/* The options every vehicle takes (channel_sets.py EcuOptions). */
typedef struct {
    int32_t tick_us;
    int32_t controller;    /* its id (abs_controllers.c) */
    int32_t z0_fixed_q15;  /* ABS_Z0_NONE: none */
    int32_t adaptive;      /* the slip target: 1 adaptive, 0 fixed, -1 the vehicle's default */
    int32_t rear_axle;     /* 1 select-low, 0 individual, -1 the calibration's */
} abs_core_options_t;

/* The vehicle's composition of the core (abs_app.h abs_vehicle_t's core_init). */
typedef int (*abs_core_parts_fn)(abs_core_t *core, const abs_core_calibrations_t *cals,
                                 const abs_core_options_t *options);

int abs_core_init(abs_core_t *core, abs_core_parts_fn core_parts, int32_t streams,
                  const abs_core_calibrations_t *cals, const abs_core_options_t *options);
void abs_core_receive(abs_core_t *core, int32_t stream, const abs_sample_t *sample);
void abs_core_step(abs_core_t *core, const abs_sample_t *sample, abs_core_outputs_t *outputs);
void abs_core_watchdog(abs_core_t *core, abs_core_outputs_t *outputs);
void abs_core_outputs(const abs_core_t *core, abs_core_outputs_t *outputs);
int32_t abs_core_demand_dnm(const abs_core_t *core, int32_t corner);
/* After abs_core_step: the valve control's modelled torque of a corner for the observer
 * (EcuCore.take_applied_torques, one corner at a time). */
void abs_core_take_applied(abs_core_t *core, int32_t corner, int32_t torque_dnm);
int32_t abs_slip_q15(int32_t omega_mrad_s, int32_t v_mm_s, int32_t radius_mm,
                     int32_t min_speed_mm_s);
/* cffi:end */

/* A channel's slip controller through the interface (the entry policies start and run it). */
static inline void abs_core_controller_reset(abs_core_t *core, int32_t channel,
                                             int32_t limit_dnm)
{
    abs_core_config_t *cfg = &core->config;
    cfg->controller_api->reset(&core->state.controllers[channel],
                               &cfg->controller[cfg->channel_env[channel]], limit_dnm);
}

static inline int32_t abs_core_controller_step(abs_core_t *core, int32_t channel,
                                               const abs_control_inputs_t *inputs)
{
    abs_core_config_t *cfg = &core->config;
    return cfg->controller_api->step(&core->state.controllers[channel],
                                     &cfg->controller[cfg->channel_env[channel]], inputs);
}

/* The policies' API objects (speed_source.py, first_build.py, pass_through.py,
 * slip_target.py, wheel_friction.py). */
extern const abs_speed_api_t abs_speed_measured;
extern const abs_speed_api_t abs_speed_estimated;
extern const abs_entry_api_t abs_entry_first_build;
extern const abs_entry_api_t abs_entry_pass_through;
extern const abs_observer_api_t abs_observer_friction_votes;
extern const abs_observer_api_t abs_observer_torque_balance;

#endif /* ABS_CORE_H */
