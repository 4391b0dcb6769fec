/*
 * abs_app.h - the ECU's communication layer around the core: frames in, frames out, no I/O
 * and no clock (mirror of ecu/app.py EcuApp; its module docstring has the per-frame rules).
 *
 * The wire side comes from the DBC: pack/unpack are cantools' generated C
 * (`cantools generate_c_source --node ECU`, written at build time into the build directory as
 * abs_dbc.{h,c}), and the E2E data IDs, raw maxima and cycle time the app needs are written
 * beside them (abs_dbc_contract_gen.h) by abs_ecu.c_build from the same DBC.
 */
#ifndef ABS_APP_H
#define ABS_APP_H

#include <stdint.h>

#include "abs_core.h"

/* cffi:begin */
#define ABS_APP_MAX_OUT 3
#define ABS_FRAME_MAX_LEN 8

/* One classic CAN frame with a standard identifier. */
typedef struct {
    uint32_t id;
    uint8_t len;
    uint8_t data[ABS_FRAME_MAX_LEN];
} abs_frame_t;

typedef struct {
    abs_core_t core;
    uint32_t frames_ignored;
    uint16_t status_every;
    uint16_t status_phase;  /* = Python EcuApp.ticks % status_every */
} abs_app_t;

int abs_app_init(abs_app_t *app, const abs_calibration_t *cal,
                 const abs_fuzzy_table_q15_t *table, int32_t tick_us, int32_t variant,
                 int32_t z0_fixed_q15);
uint32_t abs_app_on_frame(abs_app_t *app, uint32_t frame_id, const uint8_t *data,
                          uint32_t length, abs_frame_t out[]);
uint32_t abs_app_on_watchdog(abs_app_t *app, abs_frame_t out[]);
uint32_t abs_app_hello(abs_app_t *app, abs_frame_t out[]);
uint32_t abs_app_status_frames(const abs_core_outputs_t *outputs, abs_frame_t out[]);
/* cffi:end */

#endif /* ABS_APP_H */
