"""The variable-zero lag compensator: against scipy's lfilter, across blocks, bumpless zero."""

from __future__ import annotations

import copy
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.signal import lfilter

from abs_ecu.errors import LagConfigError
from abs_ecu.lag import (
    LAG_INPUT_ABS_MAX,
    Z0_MAX_Q15,
    Z0_MIN_Q15,
    Z_P_Q15,
    LagStateQ15,
    lag_block_q15,
    lag_dc_gain_q12,
    lag_init_q15,
    lag_output_sat,
    lag_set_zero_q15,
    lag_step_clamped_q15,
    lag_step_q15,
)
from abs_ecu.q15 import Q31_MAX, Q31_MIN

LFILTER_BOUND_LSB = 0.5 + 2**-9 / (1 - Z_P_Q15 / 32768)  # ≈ 0.5391: see lag_step_q15
T_MAX_DNM = 40000  # 4000 N·m in the DBC's 0.1 N·m raw units
ZEROS = (Z0_MIN_Q15, 27000, Z0_MAX_Q15)


def _reference(u: np.ndarray, z0_q15: int, zp_q15: int = Z_P_Q15) -> np.ndarray:
    """Float64 lfilter on the same quantised coefficients."""
    b = [1.0, -z0_q15 / 32768]
    a = [1.0, -zp_q15 / 32768]
    return np.asarray(lfilter(b, a, u.astype(np.float64)))


def _inputs() -> dict[str, np.ndarray]:
    rng = np.random.default_rng(12345)
    k = np.arange(600)
    return {
        "random_torque": rng.integers(0, T_MAX_DNM + 1, 600),
        "random_signed_full_range": rng.integers(-LAG_INPUT_ABS_MAX, LAG_INPUT_ABS_MAX + 1, 600),
        "step": np.where(k >= 10, T_MAX_DNM, 0),
        "ramp_then_hold": np.minimum(k * 97, 31000),
    }


def test_quantised_coefficients_match_the_paper() -> None:
    assert abs(Z_P_Q15 / 32768 - 0.95) <= 0.5 / 32768
    assert abs(Z0_MIN_Q15 / 32768 - 0.691) <= 0.5 / 32768
    assert abs(Z0_MAX_Q15 / 32768 - 0.9472) <= 0.5 / 32768


@pytest.mark.parametrize("z0_q15", ZEROS)
@pytest.mark.parametrize("name", sorted(_inputs()))
def test_matches_lfilter_within_stated_bound(name: str, z0_q15: int) -> None:
    u = _inputs()[name]
    state = lag_init_q15(z0_q15)
    ours = np.array(lag_block_q15(state, (int(v) for v in u)), dtype=np.float64)
    err = np.abs(ours - _reference(u, z0_q15))
    assert err.max() <= LFILTER_BOUND_LSB, f"max error {err.max():.4f} LSB"


def test_step_response_reaches_the_dc_gain() -> None:
    u = np.full(1000, 10000)
    for z0 in ZEROS:
        y = lag_block_q15(lag_init_q15(z0), (int(v) for v in u))
        dc = Fraction(32768 - z0, 32768 - Z_P_Q15)
        assert abs(y[-1] - dc * 10000) <= 1  # after 50 time constants, the DC gain
        assert y[0] == 10000  # the direct term: b0 = 1


def test_state_carries_across_blocks() -> None:
    u = [int(v) for v in _inputs()["random_torque"]]
    whole = lag_block_q15(lag_init_q15(Z0_MIN_Q15), u)
    state = lag_init_q15(Z0_MIN_Q15)
    halves = lag_block_q15(state, u[:257]) + lag_block_q15(state, u[257:])
    assert halves == whole
    # and a fresh state for the second half would not do: the state matters.
    assert lag_block_q15(lag_init_q15(Z0_MIN_Q15), u[257:]) != whole[257:]


def test_zero_change_is_bumpless() -> None:
    u_dnm = 6000
    state = lag_init_q15(Z0_MAX_Q15)
    for _ in range(400):
        y_old = lag_step_q15(state, u_dnm)
    dc_old = Fraction(32768 - Z0_MAX_Q15, 32768 - Z_P_Q15)
    assert abs(y_old - dc_old * u_dnm) <= 1

    unchanged = copy.deepcopy(state)
    assert lag_set_zero_q15(state, Z0_MIN_Q15) == Z0_MIN_Q15
    first_new = lag_step_q15(state, u_dnm)
    # The first output after the change is exactly what the old zero would have given ...
    assert first_new == lag_step_q15(unchanged, u_dnm)
    # ... where a direct-form-I filter keeping y[k−1], u[k−1] would have stepped by −Δz0·u[k−1].
    df1_first = round((Z_P_Q15 * y_old + 32768 * u_dnm - Z0_MIN_Q15 * u_dnm) / 32768)
    assert df1_first - y_old > 400

    # Then the output moves monotonically, with the pole's time constant, to the new DC gain.
    trajectory = [first_new] + [lag_step_q15(state, u_dnm) for _ in range(600)]
    steps = np.diff(trajectory)
    assert np.all(steps >= 0)
    assert steps.max() <= (Z0_MAX_Q15 - Z0_MIN_Q15) * u_dnm / 32768 + 1  # no jump beyond one Δz0·u
    dc_new = Fraction(32768 - Z0_MIN_Q15, 32768 - Z_P_Q15)
    assert abs(trajectory[-1] - dc_new * u_dnm) <= 1


def test_set_zero_saturates_to_the_paper_range_and_init_refuses() -> None:
    state = lag_init_q15(27000)
    assert lag_set_zero_q15(state, 0) == Z0_MIN_Q15
    assert lag_set_zero_q15(state, 40000) == Z0_MAX_Q15
    with pytest.raises(LagConfigError, match="Expected z0_q15 within"):
        lag_init_q15(Z0_MIN_Q15 - 1)
    with pytest.raises(LagConfigError, match="Expected zp_q15 within"):
        lag_init_q15(Z0_MIN_Q15, zp_q15=32767)


def test_init_from_running_values_is_bumpless() -> None:
    # Engaging on a running torque: the first output continues from y_prev for an unchanged u.
    u, y = 5000, 17000
    state = lag_init_q15(Z0_MIN_Q15, u_prev_dnm=u, y_prev_dnm=y)
    expected = (Z_P_Q15 * y + 32768 * u - Z0_MIN_Q15 * u) / 32768
    assert abs(lag_step_q15(state, u) - expected) <= 0.5 + 2**-8


@given(
    st.lists(st.integers(-200_000, 200_000), min_size=1, max_size=200),
    st.lists(st.integers(-10, 40000), min_size=1, max_size=200),
)
@settings(max_examples=60)
def test_clamped_variant_equals_unclamped_while_inside_the_window(
    u: list[int], _unused: list[int]
) -> None:
    a = lag_init_q15(Z0_MIN_Q15)
    b = lag_init_q15(Z0_MIN_Q15)
    wide = 1 << 22
    assert [lag_step_clamped_q15(a, x, -wide, wide) for x in u] == lag_block_q15(b, u)
    assert a == b


def test_clamped_state_does_not_wind_up() -> None:
    hi = 20000
    clamped = lag_init_q15(Z0_MIN_Q15)
    unclamped = lag_init_q15(Z0_MIN_Q15)
    # Hold a large integrated command: the unclamped output would settle at 6.18 × 10000.
    for _ in range(200):
        y_c = lag_step_clamped_q15(clamped, 10000, 0, hi)
        y_u = lag_output_sat(lag_step_q15(unclamped, 10000), 0, hi)
    assert y_c == y_u == hi
    # The integrator falls to a value whose steady output (6.18 × 1000) is inside the window.
    after_c = [lag_step_clamped_q15(clamped, 1000, 0, hi) for _ in range(400)]
    after_u = [lag_output_sat(lag_step_q15(unclamped, 1000), 0, hi) for _ in range(400)]
    assert after_c[0] < hi  # leaves the limit on the very next step
    pinned = next(i for i, y in enumerate(after_u) if y < hi)
    assert pinned >= 10  # the unclamped state kept its excess and stays pinned for a while
    assert abs(after_c[-1] - after_u[-1]) <= 1  # and both settle to the same DC value


@given(
    st.lists(st.sampled_from([-LAG_INPUT_ABS_MAX, LAG_INPUT_ABS_MAX, 0]), min_size=1, max_size=300),
    st.lists(st.sampled_from([Z0_MIN_Q15, Z0_MAX_Q15]), min_size=1, max_size=300),
)
@settings(max_examples=60)
def test_state_stays_inside_int32_under_worst_inputs(u: list[int], zeros: list[int]) -> None:
    state = lag_init_q15(Z0_MIN_Q15)
    bound = (1 + Fraction(Z0_MAX_Q15, 32768)) / (1 - Fraction(Z_P_Q15, 32768)) * LAG_INPUT_ABS_MAX
    for k, x in enumerate(u):
        lag_set_zero_q15(state, zeros[k % len(zeros)])
        y = lag_step_q15(state, x * 3)  # beyond the input limit: saturated at entry
        assert abs(y) <= bound + 1
        # ssat32 on the state must never be what keeps it in range
        assert Q31_MIN < state.s_dnm_q8 < Q31_MAX
        assert abs(state.s_dnm_q8) < (1 << 30)


def test_dc_gain_q12() -> None:
    for z0 in ZEROS:
        exact = Fraction(32768 - z0, 32768 - Z_P_Q15) * 4096
        assert abs(lag_dc_gain_q12(z0) - exact) <= Fraction(1, 2)
    assert abs(lag_dc_gain_q12(Z0_MIN_Q15) / 4096 - 6.18) < 0.01


def test_state_object_is_small() -> None:
    state = LagStateQ15(z0_q15=Z0_MIN_Q15, zp_q15=Z_P_Q15)
    assert set(state.__slots__) == {"z0_q15", "zp_q15", "s_dnm_q8"}  # int16 + int16 + int32
