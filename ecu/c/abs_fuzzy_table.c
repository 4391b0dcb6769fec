/*
 * abs_fuzzy_table.c - bilinear lookup of the Q15 fuzzy surface (mirror of ecu/fuzzy_table.py
 * fuzzy_lookup_q15 and _axis_index_q15).
 */
#include "abs_fuzzy_table.h"

#include "abs_q15.h"

#define AXIS_SPAN_BITS 16u

/*
 * Cell index and in-cell fraction (ABS_LOOKUP_FRAC_BITS bits) of a Q15 input on an n-knot axis.
 *
 * Scaling and overflow: (x + 2^15) is 0.16 unsigned in [0, 2^16); times (n - 1) <= 256 (the
 * table loader's limit) it stays below 2^24 (int32).  The integer part above bit 16 is the
 * cell, at most n - 2 because the input is below +1.0; the next 11 bits are the fraction
 * (truncated).  Only non-negative values are shifted, so C's ``>>`` equals Python's.
 */
static void axis_index_q15(int32_t x_q15, int32_t n, int32_t *index, int32_t *frac)
{
    int32_t pos = (x_q15 - ABS_Q15_MIN) * (n - 1);
    *index = pos >> AXIS_SPAN_BITS;
    *frac = (pos & (((int32_t)1 << AXIS_SPAN_BITS) - 1)) >> (AXIS_SPAN_BITS - ABS_LOOKUP_FRAC_BITS);
}

/*
 * Evaluate the fuzzy surface at (E, CE) by bilinear interpolation of the Q15 table.
 *
 * Inputs outside int16 are clamped to the edge first.  Returns Delta-U in Q15.
 *
 * Scaling and overflow: each input is clamped to 1.15 and split into a cell index and an
 * 11-bit fraction f (0.11).  Pass 1 along CE, per row: v0*(2^11 - f) + v1*f, 1.15 x 0.11 ->
 * 1.26, |.| <= 2^26, int32; rounded right by 7 to 1.19 (4 guard bits).  Pass 2 along E:
 * r0*(2^11 - f) + r1*f, 1.19 x 0.11 -> 1.30, |.| <= 2^30, int32; rounded right by 15 to 1.15
 * and saturated (only the rounding carry can reach it).  The rounding shifts act on negative
 * sums too, so they go through abs_rshift_round_i64 (Python's flooring ``>>``).
 */
int32_t abs_fuzzy_lookup_q15(int32_t e_q15, int32_t ce_q15, const abs_fuzzy_table_q15_t *table)
{
    const int32_t one = (int32_t)1 << ABS_LOOKUP_FRAC_BITS;
    const unsigned shift1 = ABS_LOOKUP_FRAC_BITS - ABS_LOOKUP_GUARD_BITS;
    int32_t n_ce = (int32_t)table->n_ce;
    int32_t i_e;
    int32_t f_e;
    int32_t i_ce;
    int32_t f_ce;
    axis_index_q15(abs_ssat16(e_q15), (int32_t)table->n_e, &i_e, &f_e);
    axis_index_q15(abs_ssat16(ce_q15), n_ce, &i_ce, &f_ce);
    const int16_t *base = &table->entries_q15[i_e * n_ce + i_ce];
    int32_t v00 = base[0];
    int32_t v01 = base[1];
    int32_t v10 = base[n_ce];
    int32_t v11 = base[n_ce + 1];
    int32_t row0 = (int32_t)abs_rshift_round_i64(v00 * (one - f_ce) + v01 * f_ce, shift1);
    int32_t row1 = (int32_t)abs_rshift_round_i64(v10 * (one - f_ce) + v11 * f_ce, shift1);
    int32_t acc = row0 * (one - f_e) + row1 * f_e;
#ifdef ABS_BREAK_ROUNDING
    /* Deliberately broken build (tests/equivalence/test_builds.py): truncate, not round. */
    return abs_ssat16(abs_asr_i64(acc, ABS_LOOKUP_FRAC_BITS + ABS_LOOKUP_GUARD_BITS));
#else
    return abs_ssat16(abs_rshift_round_i64(acc, ABS_LOOKUP_FRAC_BITS + ABS_LOOKUP_GUARD_BITS));
#endif
}
