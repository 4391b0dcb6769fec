/*
 * abs_fw_app.h - the four-wheel ECU's communication layer: its DBC frames in and out, no I/O
 * and no clock (mirror of ecu/app.py EcuApp and ecu/four_wheel_ecu.py; their docstrings have the
 * per-frame rules).
 */
#ifndef ABS_FW_APP_H
#define ABS_FW_APP_H

#include <stdint.h>

#include "abs_app.h"
#include "abs_fw_core.h"

/* cffi:begin */
#define ABS_FW_APP_MAX_OUT 5

typedef struct {
    abs_fw_core_t core;
    uint32_t frames_ignored;
    uint16_t status_every;
    uint16_t status_phase;
} abs_fw_app_t;

int abs_fw_app_init(abs_fw_app_t *app, const abs_fw_calibration_t *fw,
                    const abs_calibration_t *front_cal, const abs_calibration_t *rear_cal,
                    const abs_fuzzy_table_q15_t *table, int32_t tick_us, int32_t variant,
                    int32_t z0_fixed_q15, int32_t adaptive, int32_t rear_axle);
uint32_t abs_fw_app_on_frame(abs_fw_app_t *app, uint32_t frame_id, const uint8_t *data,
                             uint32_t length, abs_frame_t out[]);
uint32_t abs_fw_app_on_watchdog(abs_fw_app_t *app, abs_frame_t out[]);
uint32_t abs_fw_app_hello(abs_fw_app_t *app, abs_frame_t out[]);
uint32_t abs_fw_app_status_frames(const abs_fw_app_t *app, const abs_fw_outputs_t *outputs,
                                  abs_frame_t out[]);
/* cffi:end */

#endif /* ABS_FW_APP_H */
