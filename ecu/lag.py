"""The variable-zero lag compensator (15)/(19) in fixed point: C(z) = (z − z_0)/(z − z_p), K = 1.

Difference equation: y[k] = z_p·y[k−1] + u[k] − z_0·u[k−1], with z_p = 0.95 and z_0 scheduled
at run time within the paper's 0.691 … 0.9472. Its DC gain (1 − z_0)/(1 − z_p) runs from 1.06
to 6.18, so the output needs headroom over the input.

Realisation: transposed direct form II, one wide state word ``s``::

    u[k] ──┬──────────────(+)──┬──▶ y[k]            y[k]   = u[k] + s[k−1]
           │               ▲   │                    s[k]   = z_p·y[k] − z_0·u[k]
           │   ┌──────┐    │   │
           │   │ z⁻¹  │────┘   │
           │   └──────┘        │
           │      ▲            │
           └─(·−z_0)──(+)◀──(·z_p)─┘

Why this form: its single state already contains the zero's contribution for the next sample,
so changing z_0 between two steps changes nothing that has been computed: the next output is the
one the old zero would have given, and the new zero acts from the next input on. That makes
:func:`lag_set_zero_q15` bumpless for free, with no state adjustment and no division.

Signal units: ``u`` and ``y`` are integer brake torques in 0.1 N·m, the raw unit of the DBC's
``TorqueRequest`` and ``PedalTorqueDemand`` (0 … 40000 for 0 … T_max = 4000 N·m), so the ECU
can send the clamped output without rescaling. The ``_q15`` in the names is the coefficients'
format (z_0, z_p in Q15) and the arithmetic's, as in CMSIS-DSP.

Formats and headroom (proved in :func:`lag_step_q15`): u is saturated to ±``LAG_INPUT_ABS_MAX``
(±65535, 17-bit signed), the state holds y and z_p·y − z_0·u with ``LAG_STATE_GUARD_BITS`` = 8
extra fraction bits in an int32, products accumulate in int64 (Cortex-M ``SMLAL``), and the final
output is saturated to the caller's torque window with :func:`lag_output_sat`.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

from abs_ecu.errors import LagConfigError
from abs_ecu.q15 import Q15_FRAC_BITS, Q15_MAX, rshift_round, sat_range, ssat32

Z_P_Q15: int = 31130
"""The pole z_p = 0.95 in Q15: round(0.95 · 2¹⁵) = round(31129.6) (error 1.2·10⁻⁵)."""
Z0_MIN_Q15: int = 22643
"""The paper's smallest zero 0.691 in Q15: round(22642.7) (error 9·10⁻⁶)."""
Z0_MAX_Q15: int = 31038
"""The paper's largest zero 0.9472 in Q15: round(31037.85) (error 4.6·10⁻⁶)."""

ZP_MAX_Q15: int = 32113
"""Largest pole accepted, ≈ 0.98: keeps |y| ≤ (1 + z_0)/(1 − z_p)·65535 ≤ 97·65535 with its 8
guard bits (≤ 1.63·10⁹) inside the int32 state."""

LAG_STATE_GUARD_BITS: int = 8
"""Fraction bits the state keeps below the output LSB, so rounding in the recursion (amplified
by up to 1/(1 − z_p) = 20) stays far below one output LSB."""

LAG_INPUT_ABS_MAX: int = 0xFFFF
"""Inputs are saturated to ±65535 (0.1 N·m, i.e. ±6553.5 N·m): ample for 0 … 40000, and the bound
every headroom figure below is computed from."""

_Y_SCALE = 1 << LAG_STATE_GUARD_BITS


@dataclass(slots=True)
class LagStateQ15:
    """Caller-owned state of one lag compensator (CMSIS ``arm_..._instance_q15`` style).

    Attributes
    ----------
    z0_q15 : int within [Z0_MIN_Q15, Z0_MAX_Q15]
        The zero in Q15, as now in force.
    zp_q15 : int within [0, ZP_MAX_Q15]
        The pole in Q15.
    s_dnm_q8 : int32
        The transposed-form state s[k−1] = z_p·y[k−1] − z_0·u[k−1], in 0.1 N·m with 8 fraction
        bits. 4 bytes; the whole instance is 8 bytes as a C struct (int32 + 2 × int16).
    """

    z0_q15: int
    zp_q15: int
    s_dnm_q8: int = 0


def _check_coefficients(z0_q15: int, zp_q15: int) -> None:
    if not Z0_MIN_Q15 <= z0_q15 <= Z0_MAX_Q15:
        raise LagConfigError(
            f"Expected z0_q15 within [{Z0_MIN_Q15}, {Z0_MAX_Q15}] (0.691 … 0.9472), "
            f"but got {z0_q15}."
        )
    if not 0 <= zp_q15 <= ZP_MAX_Q15:
        raise LagConfigError(f"Expected zp_q15 within [0, {ZP_MAX_Q15}], but got {zp_q15}.")


def lag_init_q15(
    z0_q15: int,
    zp_q15: int = Z_P_Q15,
    u_prev_dnm: int = 0,
    y_prev_dnm: int = 0,
) -> LagStateQ15:
    """Create a lag compensator, optionally as if it had been running with given last samples.

    Parameters
    ----------
    z0_q15 : int within [Z0_MIN_Q15, Z0_MAX_Q15]
        The zero in Q15.
    zp_q15 : int within [0, ZP_MAX_Q15]
        The pole in Q15 (default 0.95).
    u_prev_dnm, y_prev_dnm : int [0.1 N·m]
        The previous input and output to start from. Zero for a filter at rest; to engage the
        compensator bumplessly on a running torque T with the integrator at u, pass u and T.

    Returns
    -------
    LagStateQ15
        The state, ready for :func:`lag_step_q15`.

    Raises
    ------
    LagConfigError
        If a coefficient is outside its range (configuration time only; the run-time
        :func:`lag_set_zero_q15` saturates instead).
    """
    _check_coefficients(z0_q15, zp_q15)
    state = LagStateQ15(z0_q15=z0_q15, zp_q15=zp_q15)
    lag_reset_q15(state, u_prev_dnm, y_prev_dnm)
    return state


def lag_reset_q15(state: LagStateQ15, u_prev_dnm: int, y_prev_dnm: int) -> None:
    """Set the state as if the last input and output had been ``u_prev_dnm`` and ``y_prev_dnm``.

    Parameters
    ----------
    state : LagStateQ15
        The compensator, modified in place.
    u_prev_dnm, y_prev_dnm : int [0.1 N·m]
        Previous input (saturated to ±LAG_INPUT_ABS_MAX) and output (saturated to ±2¹⁷).

    Notes
    -----
    Scaling and overflow: s = z_p·y − z_0·u: 17.0 × 1.15 → 33.15 each, difference in int64,
    rounded right by 15 − 8 = 7 to 0.1 N·m with 8 fraction bits; |s| ≤ 1.95·2¹⁷·2⁸ < 2²⁶, int32.
    """
    u = sat_range(u_prev_dnm, -LAG_INPUT_ABS_MAX, LAG_INPUT_ABS_MAX)
    y = sat_range(y_prev_dnm, -(1 << 17), 1 << 17)
    acc = state.zp_q15 * y - state.z0_q15 * u
    state.s_dnm_q8 = ssat32(rshift_round(acc, Q15_FRAC_BITS - LAG_STATE_GUARD_BITS))


def lag_set_zero_q15(state: LagStateQ15, z0_q15: int) -> int:
    """Change the zero at run time, bumplessly; out-of-range values saturate to the paper's range.

    Parameters
    ----------
    state : LagStateQ15
        The compensator, modified in place.
    z0_q15 : int
        The scheduled zero in Q15.

    Returns
    -------
    int
        The zero now in force, within [Z0_MIN_Q15, Z0_MAX_Q15].

    Notes
    -----
    What happens to the state: nothing. In the transposed form the state s[k−1] already holds
    −z_0·u[k−1] with the zero that was in force when u[k−1] arrived, so the next output
    y[k] = u[k] + s[k−1] is exactly what the old filter would give (no step), and the new zero
    enters with the term −z_0·u[k] of the next state. From there the output drifts to the new
    DC gain with the pole's time constant, 1/(1 − z_p) = 20 steps, never jumping. (A direct-form-I
    filter keeping y[k−1], u[k−1] would instead step by −Δz_0·u[k−1]: up to 0.256 · 40000 =
    10240 units, 1024 N·m, on a zero change at full torque.)

    Scaling and overflow: no arithmetic on the state; the headroom proof of :func:`lag_step_q15`
    holds for any sequence of zeros within [0, 1).
    """
    z0 = sat_range(z0_q15, Z0_MIN_Q15, Z0_MAX_Q15)
    state.z0_q15 = z0
    return z0


def lag_output_sat(y_dnm: int, lo_dnm: int, hi_dnm: int) -> int:
    """Saturate the compensator's wide output to the torque window [lo, hi].

    Parameters
    ----------
    y_dnm : int [0.1 N·m]
        The wide output of :func:`lag_step_q15`.
    lo_dnm, hi_dnm : int [0.1 N·m]
        The window, typically 0 and min(T_max, driver demand). If ``hi < lo`` the result is
        ``lo``.

    Returns
    -------
    int [0.1 N·m]
        ``y`` clamped; it fits whatever width the bounds fit (0 … 40000 fits uint16).

    Notes
    -----
    Scaling and overflow: format unchanged; this is the only saturation of the signal itself.
    """
    return sat_range(y_dnm, lo_dnm, hi_dnm)


def _step_wide(state: LagStateQ15, u_dnm: int) -> tuple[int, int]:
    """One step before rounding the output: (u saturated, y in 0.1 N·m with 8 fraction bits)."""
    u = sat_range(u_dnm, -LAG_INPUT_ABS_MAX, LAG_INPUT_ABS_MAX)
    return u, (u << LAG_STATE_GUARD_BITS) + state.s_dnm_q8


def _update_state(state: LagStateQ15, y_dnm_q8: int, u_dnm: int) -> None:
    # z_p·y: 1.15 × (0.1 N·m).8 → .23; z_0·u: 1.15 × (0.1 N·m).0 → .15, aligned up by 8 to .23.
    acc = state.zp_q15 * y_dnm_q8 - ((state.z0_q15 * u_dnm) << LAG_STATE_GUARD_BITS)
    state.s_dnm_q8 = ssat32(rshift_round(acc, Q15_FRAC_BITS))


def lag_step_q15(state: LagStateQ15, u_dnm: int) -> int:
    """One sample of the compensator, unclamped: y[k] = z_p·y[k−1] + u[k] − z_0·u[k−1].

    Parameters
    ----------
    state : LagStateQ15
        The compensator, updated in place.
    u_dnm : int [0.1 N·m]
        The integrated controller output u[k]; saturated to ±LAG_INPUT_ABS_MAX.

    Returns
    -------
    int [0.1 N·m]
        y[k], wide (up to the DC gain times u: 6.18 × 40000 = 247200 at the smallest zero).
        Clamp it with :func:`lag_output_sat`, or use :func:`lag_step_clamped_q15`.

    Notes
    -----
    Scaling and overflow: u is 17.0 signed (|u| ≤ 2¹⁶ − 1). y = (u << 8) + s is in 0.1 N·m with
    8 fraction bits (".8"). Bound: |s| ≤ z_p·|y| + z_0·|u| and |y| ≤ |u| + |s| give, for any
    zeros in [0, 1) even when they change every step, |y| ≤ (1 + z_0)/(1 − z_p)·|u|max
    ≤ 40·65535 ≈ 2²¹·³, so |y.8| ≤ 2²⁹·³: int32 with 1.7 bits to spare, and ``ssat32`` on the
    state never engages. The state update z_p·y.8 − (z_0·u) << 8 is a .23 value of at most
    2⁴⁴·³, accumulated in int64, then rounded right by 15 back to .8. The output is y.8 rounded
    right by 8. Against float ``lfilter`` on the same Q15 coefficients the error is at most
    0.5 (output rounding) + 2⁻⁹/(1 − z_p) (state rounding through the pole) ≤ 0.54 LSB
    (0.054 N·m).
    """
    u, y_q8 = _step_wide(state, u_dnm)
    _update_state(state, y_q8, u)
    return rshift_round(y_q8, LAG_STATE_GUARD_BITS)


def lag_step_clamped_q15(state: LagStateQ15, u_dnm: int, lo_dnm: int, hi_dnm: int) -> int:
    """One sample with the output clamped to [lo, hi] and the *clamped* value fed back.

    Parameters
    ----------
    state : LagStateQ15
        The compensator, updated in place.
    u_dnm : int [0.1 N·m]
        The integrated controller output u[k].
    lo_dnm, hi_dnm : int [0.1 N·m]
        The torque window, typically 0 and min(T_max, driver demand), which may change every
        step.

    Returns
    -------
    int [0.1 N·m]
        The applied torque, within [lo, hi].

    Notes
    -----
    Anti-windup choice: the recursion y[k] = z_p·y[k−1] + … uses the torque actually applied,
    not the unclamped value. With the unclamped value the pole would keep storing the excess
    above the window (up to the DC gain times u), and when the window opens or the demand falls
    the output would stay pinned until that excess decayed with 0.95ᵏ; feeding back the clamped
    value (back-calculation with infinite tracking gain) leaves no hidden excess, so the output
    leaves the limit on the very step the input asks it to. While the clamp is inactive the
    result is bit-identical to :func:`lag_step_q15`. This does not replace anti-windup of the
    integrator upstream, which should hold u within the window divided by the DC gain.

    Scaling and overflow: as :func:`lag_step_q15`; the clamped value is re-expressed in .8 by a
    left shift of 8 (|hi| ≤ 2¹⁷ keeps it in int32).
    """
    u, y_q8 = _step_wide(state, u_dnm)
    y = rshift_round(y_q8, LAG_STATE_GUARD_BITS)
    y_applied = lag_output_sat(y, lo_dnm, hi_dnm)
    if y_applied != y:
        y_q8 = y_applied << LAG_STATE_GUARD_BITS
    _update_state(state, y_q8, u)
    return y_applied


def lag_block_q15(state: LagStateQ15, u_dnm: Iterable[int]) -> list[int]:
    """Run :func:`lag_step_q15` over a block; the state carries over to the next block.

    Parameters
    ----------
    state : LagStateQ15
        The compensator, updated in place.
    u_dnm : iterable of int [0.1 N·m]
        Input samples.

    Returns
    -------
    list of int [0.1 N·m]
        The wide outputs, one per input.
    """
    return [lag_step_q15(state, u) for u in u_dnm]


def lag_dc_gain_q12(z0_q15: int, zp_q15: int = Z_P_Q15) -> int:
    """The DC gain (1 − z_0)/(1 − z_p) in Q3.12, for sizing the integrator's anti-windup limit.

    Parameters
    ----------
    z0_q15 : int within [Z0_MIN_Q15, Z0_MAX_Q15]
        The zero in Q15.
    zp_q15 : int within [0, ZP_MAX_Q15]
        The pole in Q15.

    Returns
    -------
    int
        round((2¹⁵ − z_0)/(2¹⁵ − z_p) · 2¹²): 25319 (6.181) at the smallest zero, 4326 (1.056)
        at the largest.

    Notes
    -----
    Scaling and overflow: (1.15 numerator << 12) / 1.15 denominator → Q.12; |num| < 2²⁸. One
    integer division, meant for scheduling time (when the zero changes), not for every tick.
    """
    num = (Q15_MAX + 1 - z0_q15) << 12
    den = Q15_MAX + 1 - zp_q15
    return (2 * num + den) // (2 * den)
