/*
 * abs_codes.h - the integer codes the firmware reports (mirror of ecu/codes.py).
 *
 * AbsState and SurfaceClass are the DBC's AbsStatus value tables; the Python mirror is tested
 * against the DBC (tests/ecu/test_app.py) and tests/equivalence/test_units.py holds these to the
 * Python enums, so a change of the wire contract fails a test, not a run.
 * RxCode is the firmware's own view of a received frame's stateless checks.
 */
#ifndef ABS_CODES_H
#define ABS_CODES_H

/* cffi:begin */
#define ABS_STATE_STANDBY 0
#define ABS_STATE_ACTIVE 1
#define ABS_STATE_LOW_SPEED_OFF 2
#define ABS_STATE_FAULT 3

/* The fault codes are each vehicle's DBC value table (abs_dbc_contract_gen.h); NONE is 0 in
 * every one. */
#define ABS_FAULT_NONE 0

#define ABS_SURFACE_UNKNOWN 0

#define ABS_RX_OK 0
#define ABS_RX_CRC 1
#define ABS_RX_LENGTH 2
#define ABS_RX_RANGE 3
/* cffi:end */

#endif /* ABS_CODES_H */
