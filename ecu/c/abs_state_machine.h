/*
 * abs_state_machine.h - the ABS mode state machine (mirror of ecu/state_machine.py; its module
 * docstring has the transition table and the recovery rule).
 */
#ifndef ABS_STATE_MACHINE_H
#define ABS_STATE_MACHINE_H

#include <stdint.h>

/* cffi:begin */
/* The state machine's memory (state_machine.py ModeState), 3 bytes. */
typedef struct {
    uint8_t state;       /* ABS_STATE_* */
    uint8_t fault_code;  /* the vehicle's (its DBC value table), 0: none */
    uint8_t latched;
} abs_mode_state_t;

void abs_mode_init(abs_mode_state_t *mode);
int abs_mode_update(abs_mode_state_t *mode, int qualified_fault, int latched, int braking,
                    int32_t v_mm_s, int32_t inputs_valid_ticks, int32_t low_speed_off_mm_s,
                    int32_t recovery_ticks);

/* cffi:end */

#endif /* ABS_STATE_MACHINE_H */
