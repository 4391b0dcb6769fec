/*
 * abs_pass_through.h - the four-wheel car's entry policy: each channel's pass-through, enter,
 * dump and exit cycle (mirror of ecu/pass_through.py; its module docstring has the cycle).
 */
#ifndef ABS_PASS_THROUGH_H
#define ABS_PASS_THROUGH_H

#include <stdint.h>

#include "abs_calibration.h"
#include "abs_fw_calibration.h"

/* cffi:begin */
#define ABS_PHASE_PASS_THROUGH 0
#define ABS_PHASE_CONTROL 1
#define ABS_LOCKING_SLIP_Q15 29491
/* What a rebuild follows (abs_pass_through_channel_t.jumped; pass_through.py JUMP_*). */
#define ABS_JUMP_NONE 0
#define ABS_JUMP_GRIP 1
#define ABS_JUMP_DUMPED 2
/* abs_pass_through_channel_t.dump_mu_q14 before any reading since the dump. */
#define ABS_DUMP_MU_NONE 0xFFFF

/* One channel's cycle (ChannelState). */
typedef struct {
    uint16_t ramp_dnm;
    int16_t last_slip_q15;
    uint16_t dump_mu_q14;  /* the least torque-balance mu read past the target since a dump */
    uint8_t phase;
    uint8_t hold_off;
    uint8_t low_ticks;
    uint8_t entered;
    uint8_t dumped;
    uint8_t jump_ticks;
    uint8_t jumped;
    uint8_t dump_class;  /* the slipperiest class in force on the channel's wheels at the dump */
} abs_pass_through_channel_t;

typedef struct {
    abs_pass_through_channel_t channels[ABS_CHANNELS_MAX];
} abs_pass_through_state_t;

typedef struct {
    int32_t pass_rate_per_tick[2];  /* front, rear */
    int32_t reentry_hold_ticks;
    int32_t exit_ticks;
    int32_t jump_ticks;
    int32_t class_top_mu_q14[ABS_FW_CLASSES];  /* each class curve's highest mu */
    int32_t grip_top_mu_q14;  /* the highest mu any class's curve reaches */
} abs_pass_through_config_t;

void abs_pass_through_init(abs_pass_through_config_t *config, const abs_fw_calibration_t *fw,
                           const abs_calibration_t *cal, int32_t tick_us);
/* cffi:end */

#endif /* ABS_PASS_THROUGH_H */
