"""Q15/Q31 helpers: int16/int32 edges with hypothesis, and the ``cmsisdsp`` wheel as an oracle."""

from __future__ import annotations

from fractions import Fraction

import cmsisdsp as dsp
import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from abs_bench.generators.lutgen import q15_from_float, q15_to_float
from abs_ecu.q15 import (
    Q15_MAX,
    Q15_MIN,
    Q31_MAX,
    Q31_MIN,
    clip_q31_to_q15,
    q15_add,
    q15_mul,
    q15_sadd,
    q15_sneg,
    q15_ssub,
    q15_sub,
    q31_add,
    q31_sadd,
    q31_ssub,
    q31_sub,
    rshift_round,
    sat_range,
    ssat16,
    ssat32,
    wrap16,
    wrap32,
)

int16s = st.integers(Q15_MIN, Q15_MAX)
int32s = st.integers(Q31_MIN, Q31_MAX)
int16_lists = st.lists(int16s, min_size=1, max_size=64)


def _i16(values: list[int]) -> np.ndarray:
    return np.array(values, dtype=np.int16)


# --- edges, exactly ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("a", "b", "wrapped", "saturated"),
    [
        (Q15_MAX, 1, Q15_MIN, Q15_MAX),
        (Q15_MIN, -1, Q15_MAX, Q15_MIN),
        (Q15_MAX, Q15_MAX, -2, Q15_MAX),
        (Q15_MIN, Q15_MIN, 0, Q15_MIN),
        (100, -100, 0, 0),
    ],
)
def test_add_wraps_or_saturates_at_both_edges(a: int, b: int, wrapped: int, saturated: int) -> None:
    assert q15_add(a, b) == wrapped
    assert q15_sadd(a, b) == saturated


@pytest.mark.parametrize(
    ("a", "b", "wrapped", "saturated"),
    [
        (0, Q15_MIN, Q15_MIN, Q15_MAX),
        (Q15_MIN, 1, Q15_MAX, Q15_MIN),
        (Q15_MAX, -1, Q15_MIN, Q15_MAX),
        (-1, Q15_MAX, Q15_MIN, Q15_MIN),
    ],
)
def test_sub_wraps_or_saturates_at_both_edges(a: int, b: int, wrapped: int, saturated: int) -> None:
    assert q15_sub(a, b) == wrapped
    assert q15_ssub(a, b) == saturated


def test_mul_minus_one_squared_saturates() -> None:
    # 1.15 × 1.15 → 2.30: (−1)·(−1) = +1.0 = 2³⁰, which 1.15 cannot hold.
    assert q15_mul(Q15_MIN, Q15_MIN) == Q15_MAX
    assert q15_mul(Q15_MIN, Q15_MAX) == -Q15_MAX
    assert q15_mul(Q15_MAX, Q15_MAX) == 32766


def test_int32_edges() -> None:
    assert q31_add(Q31_MAX, 1) == Q31_MIN
    assert q31_sadd(Q31_MAX, 1) == Q31_MAX
    assert q31_sub(Q31_MIN, 1) == Q31_MAX
    assert q31_ssub(Q31_MIN, 1) == Q31_MIN
    assert ssat32(1 << 40) == Q31_MAX
    assert ssat32(-(1 << 40)) == Q31_MIN
    assert clip_q31_to_q15(Q31_MAX) == Q15_MAX
    assert clip_q31_to_q15(Q31_MIN) == Q15_MIN


# --- hypothesis: every input stays in range, wrapping is two's complement -------------------------


@given(int16s, int16s)
def test_q15_add_sub_match_int16_twos_complement(a: int, b: int) -> None:
    with np.errstate(over="ignore"):
        assert q15_add(a, b) == int(np.int16(a) + np.int16(b))
        assert q15_sub(a, b) == int(np.int16(a) - np.int16(b))
    assert q15_sadd(a, b) == min(max(a + b, Q15_MIN), Q15_MAX)
    assert q15_ssub(a, b) == min(max(a - b, Q15_MIN), Q15_MAX)
    for r in (q15_add(a, b), q15_sadd(a, b), q15_sub(a, b), q15_ssub(a, b), q15_mul(a, b)):
        assert Q15_MIN <= r <= Q15_MAX


@given(int32s, int32s)
def test_q31_add_sub_match_int32_twos_complement(a: int, b: int) -> None:
    with np.errstate(over="ignore"):
        assert q31_add(a, b) == int(np.int32(a) + np.int32(b))
        assert q31_sub(a, b) == int(np.int32(a) - np.int32(b))
    assert q31_sadd(a, b) == min(max(a + b, Q31_MIN), Q31_MAX)
    assert q31_ssub(a, b) == min(max(a - b, Q31_MIN), Q31_MAX)


@given(st.integers(-(1 << 70), 1 << 70))
def test_wrap_and_saturate_land_in_range(x: int) -> None:
    assert Q15_MIN <= wrap16(x) <= Q15_MAX and (wrap16(x) - x) % (1 << 16) == 0
    assert Q31_MIN <= wrap32(x) <= Q31_MAX and (wrap32(x) - x) % (1 << 32) == 0
    assert Q15_MIN <= ssat16(x) <= Q15_MAX
    assert Q31_MIN <= ssat32(x) <= Q31_MAX


@given(st.integers(-(1 << 63), (1 << 63) - 1), st.integers(0, 40))
@example(3, 1)
@example(-3, 1)
@example(-1, 1)
def test_rshift_round_is_nearest_ties_up(x: int, shift: int) -> None:
    exact = Fraction(x, 1 << shift)
    r = rshift_round(x, shift)
    assert exact - Fraction(1, 2) < r <= exact + Fraction(1, 2)


def test_rshift_round_ties_go_up_not_away_from_zero() -> None:
    assert rshift_round(3, 1) == 2  # 1.5 → 2
    assert rshift_round(-3, 1) == -1  # −1.5 → −1 (ADD + ASR), not −2
    assert rshift_round(5, 0) == 5
    with pytest.raises(ValueError, match="shift >= 0"):
        rshift_round(1, -1)


@given(int16s)
def test_mul_is_rounded_product(a: int) -> None:
    for b in (Q15_MIN, -1, 0, 1, 16384, Q15_MAX):
        exact = Fraction(a * b, 1 << 15)
        r = q15_mul(a, b)
        if Q15_MIN <= exact <= Q15_MAX:
            assert abs(r - exact) <= Fraction(1, 2)
        else:
            assert r == Q15_MAX


@given(int16s, int16s, int16s)
def test_sat_range_clamps(x: int, lo: int, hi: int) -> None:
    r = sat_range(x, lo, hi)
    if lo <= hi:
        assert lo <= r <= hi
        assert r == x or r in (lo, hi)
    else:
        assert r == lo  # the lower (safety) bound wins when the window is empty


# --- the cmsisdsp wheel as an independent oracle --------------------------------------------------


@given(int16_lists, int16_lists)
def test_saturating_add_sub_equal_cmsis(a: list[int], b: list[int]) -> None:
    n = min(len(a), len(b))
    a, b = a[:n], b[:n]
    pairs = list(zip(a, b, strict=True))
    assert dsp.arm_add_q15(_i16(a), _i16(b)).tolist() == [q15_sadd(x, y) for x, y in pairs]
    assert dsp.arm_sub_q15(_i16(a), _i16(b)).tolist() == [q15_ssub(x, y) for x, y in pairs]


@given(int16_lists)
def test_saturating_negate_equals_cmsis(a: list[int]) -> None:
    assert dsp.arm_negate_q15(_i16(a)).tolist() == [q15_sneg(x) for x in a]


@given(int16_lists, int16s, int16s)
def test_clamp_equals_cmsis_clip(a: list[int], lo: int, hi: int) -> None:
    lo, hi = min(lo, hi), max(lo, hi)
    assert dsp.arm_clip_q15(_i16(a), lo, hi).tolist() == [sat_range(x, lo, hi) for x in a]


@given(int16_lists, int16_lists)
@example([Q15_MIN, 3, -3, 1], [Q15_MIN, 16384, 16384, 16384])
def test_mul_differs_from_cmsis_only_by_its_rounding_bit(a: list[int], b: list[int]) -> None:
    # CMSIS's arm_mult_q15 truncates: ssat16((a·b) >> 15). Ours rounds to nearest, so it is one
    # LSB higher exactly when bit 14 of the 2.30 product (the half LSB) is set; the saturated
    # (−1)·(−1) agrees (both 32767).
    n = min(len(a), len(b))
    a, b = a[:n], b[:n]
    cmsis = dsp.arm_mult_q15(_i16(a), _i16(b)).tolist()
    for x, y, c in zip(a, b, cmsis, strict=True):
        ours = q15_mul(x, y)
        if x == y == Q15_MIN:
            assert ours == c == Q15_MAX
        else:
            assert ours - c == ((x * y) >> 14) & 1


@given(int16_lists, int16s)
def test_mul_by_scale_differs_from_cmsis_scale_by_rounding_bit(a: list[int], scale: int) -> None:
    # arm_scale_q15(src, scaleFract, shift=0) is the same truncating product as arm_mult_q15.
    cmsis = dsp.arm_scale_q15(_i16(a), scale, 0).tolist()
    for x, c in zip(a, cmsis, strict=True):
        if x == scale == Q15_MIN:
            assert q15_mul(x, scale) == c == Q15_MAX
        else:
            assert q15_mul(x, scale) - c == ((x * scale) >> 14) & 1


def test_q15_to_float_equals_cmsis_exhaustively() -> None:
    every = np.arange(Q15_MIN, Q15_MAX + 1, dtype=np.int16)
    np.testing.assert_array_equal(q15_to_float(every), dsp.arm_q15_to_float(every))


@given(st.lists(st.floats(-1.5, 1.5, width=32), min_size=1, max_size=64))
@example([0.5 / 32768, 1.5 / 32768, -0.5 / 32768, -1.5 / 32768, 1.0, -1.0, 2.0 - 1.5])
def test_float_to_q15_rounds_where_cmsis_truncates(xs: list[float]) -> None:
    # The cmsisdsp wheel's arm_float_to_q15 is built without ARM_MATH_ROUNDING: it truncates
    # towards zero, then saturates. Ours rounds to nearest (ties up) then saturates, like
    # cmsisdsp's own fixedpoint.toQ15 helper; both agree on exact Q15 values.
    x = np.array(xs, dtype=np.float32)
    ours = q15_from_float(x).astype(np.int64)
    cmsis = dsp.arm_float_to_q15(x).astype(np.int64)
    scaled = x.astype(np.float64) * 32768
    np.testing.assert_array_equal(cmsis, np.clip(np.trunc(scaled), Q15_MIN, Q15_MAX))
    np.testing.assert_array_equal(ours, np.clip(np.floor(scaled + 0.5), Q15_MIN, Q15_MAX))
    in_range = (scaled >= Q15_MIN) & (scaled <= Q15_MAX)
    assert np.all(np.abs(ours[in_range] - scaled[in_range]) <= 0.5)
    exact = scaled == np.round(scaled)
    np.testing.assert_array_equal(ours[exact], cmsis[exact])


def test_float_to_q15_rejects_nan() -> None:
    with pytest.raises(ValueError, match="NaN"):
        q15_from_float([0.0, float("nan")])
