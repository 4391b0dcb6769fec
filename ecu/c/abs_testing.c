/*
 * abs_testing.c - out-of-line copies of abs_q15.h's inline helpers, compiled into the host
 * (SIL) library only, so tests/equivalence/test_units.py can hold each Python/C trap helper
 * (flooring shifts and divisions, shifts of negative numbers, saturation) to the Python it
 * mirrors.
 * Not part of the firmware image.
 */
#include "abs_testing.h"

#include "abs_q15.h"

int64_t abs_test_asr_i64(int64_t x, uint32_t s) { return abs_asr_i64(x, s); }
int64_t abs_test_lsl_i64(int64_t x, uint32_t s) { return abs_lsl_i64(x, s); }
int64_t abs_test_rshift_round_i64(int64_t x, uint32_t s) { return abs_rshift_round_i64(x, s); }
int64_t abs_test_div_round_i64(int64_t n, int64_t d) { return abs_div_round_i64(n, d); }
int32_t abs_test_mod16(int32_t x) { return abs_mod16(x); }
int32_t abs_test_ssat16(int64_t x) { return abs_ssat16(x); }
int32_t abs_test_ssat32(int64_t x) { return abs_ssat32(x); }
int64_t abs_test_sat_range_i64(int64_t x, int64_t lo, int64_t hi)
{
    return abs_sat_range_i64(x, lo, hi);
}
int32_t abs_test_pwl_segment_i32(int32_t y_lo, int32_t y_hi, int32_t offset, int32_t span)
{
    return abs_pwl_segment_i32(y_lo, y_hi, offset, span);
}
