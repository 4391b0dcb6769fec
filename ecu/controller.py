"""The fuzzy slip controllers as firmware variants: the paper's FLC-VZLC, with a fixed zero, FLC.

Each is a :class:`~abs_ecu.controller_interface.SlipController` (slip, speed, torque window
and the friction estimate in, torque out, integers only), registered by name in
:mod:`abs_ecu.variants`. Their own settings (:class:`FlcVzlcSettings`,
:class:`FlcVzlcFixedSettings`) are the switches of the two schedules and the fixed zero; the
fuzzy PI's tuning is the calibration's.

FLC-VZLC, signal path per tick (formats in brackets)::

    λ [Q15] ─▶ E = λ_d − λ ─▶ LPF τ₁ ─▶ E_f [Q15+8] ─┬─▶ ×K_e ─▶ e_n [Q15, sat] ─┐
                                                     └─▶ ΔE_f ─▶ LPF τ₂ ─▶ CE_f ─▶ ×K_ce ─▶ ce_n ─┤
                                              fuzzy table (bilinear) ◀──────────────────────────┘
                                                       │ ΔU [Q15]
                    ×K_u·clamp(v, v_min, v_ref)/v_ref  ▼   [0.1 N·m per tick]
             integrator I += Δu, held in [0, min(T_max, demand)·(1 − z_p)/(1 − z_0)]
                                                       │
                      lag C(z) = (z − z_0)/(z − z_p) ──▶ saturate to [0, min(T_max, demand)]

Signs: λ above target ⇒ E < 0 ⇒ ΔU < 0 (Table II's lower-left half) ⇒ the integrator falls ⇒
less torque ⇒ the wheel spins up and λ falls.

The lag's DC gain and the integrator bound: C(z) with K = 1 (the paper's (15)) has DC gain
G = (1 − z_0)/(1 − z_p), from 1.06 (z_0 = 0.9472) to 6.18 (z_0 = 0.691), and a non-negative
impulse response (1, (z_p − z_0)·z_pᵏ⁻¹, … since z_0 < z_p), so for an input in [0, U] its
output stays in [0, G·U]. Holding the integrator in [0, limit/G] therefore keeps the lag's output
inside the torque window by construction: the output saturation never has to hold back a wound-up
integrator and only acts when the window itself shrinks (the driver lifts off). The alternative,
normalising the lag to unit DC gain, would make z_0 a pure shape parameter; the K = 1 form is
kept because it is the paper's, and because it makes z_0 also a loop-gain schedule (G grows as
z_0 falls), which is what the friction schedule is calibrated on. The zero changes bumplessly
(:func:`abs_ecu.lag.lag_set_zero_q15`).

The input low-passes (:meth:`FuzzyPi.filter_inputs_q23`) keep the sensor noise, which the slip
carries divided by v, out of the one-tick CE. The gains K_e, K_ce, K_u are scheduled from the
friction estimate μ̂ (:func:`scheduled_gains`, calibrated by ``abs-bench calibrate``), starting
each ABS cycle from the hand-set conservative set until μ̂ is valid; the change is bumpless
because the fuzzy PI is in velocity form. The zero's schedule and the gains' are switched
separately (``--z0-schedule``, ``--gain-schedule``): ``flc-vzlc`` runs both by default,
``flc-vzlc-fixed`` neither, its zero fixed (``--z0``).

Start: each variant begins an ABS cycle after the first build (:mod:`abs_ecu.first_build`)
from the torque it ended on (:meth:`FlcVzlcBase.start_from`), or from the pre-fill when the
calibration switches the first build off.

The torque gain is scaled by vehicle speed: the slip's response to torque is r/(J·v), 27 times
larger at the 1.11 m/s cut-out than at 30 m/s, so a fixed gain tuned at speed would chatter at
the end of every stop.
"""

from __future__ import annotations

from abc import abstractmethod
from dataclasses import dataclass
from typing import ClassVar, TypeVar

from abs_ecu.calibration import Calibration
from abs_ecu.controller_interface import ControlInputs, SlipController
from abs_ecu.fuzzy_table import FuzzyTableQ15, default_fuzzy_table, fuzzy_lookup_q15
from abs_ecu.intmath import div_round, pwl_interpolate
from abs_ecu.lag import (
    Z0_MAX_Q15,
    Z0_MIN_Q15,
    Z_P_Q15,
    LagStateQ15,
    lag_dc_gain_q12,
    lag_init_q15,
    lag_reset_q15,
    lag_set_zero_q15,
    lag_step_clamped_q15,
)
from abs_ecu.q15 import Q15_FRAC_BITS, Q15_ONE, rshift_round, sat_range, ssat16
from abs_ecu.settings import ControllerSettings, NoSettings, setting

DU_GAIN_FRAC_BITS = 8
"""Fraction bits of the per-tick torque gain K_u (0.1 N·m per tick, Q8)."""
INTEGRATOR_FRAC_BITS = 8
"""Fraction bits of the integrator (0.1 N·m, Q8): the same as K_u's, so Δu adds directly."""
FILTER_GUARD_BITS = 8
"""Guard bits the input low-passes keep below the Q15 LSB (so a slow E still moves them)."""


def lpf_shift_for(tau_us: int, tick_us: int) -> int:
    """Shift n of a first-order low-pass y += (x − y)·2^−n with time constant ≈ τ.

    α = 2^−n gives τ ≈ 2ⁿ ticks; n = ⌊log₂(τ / tick)⌋ (the nearest power of two at or below,
    so the filter is never slower than stated), 0 (no filtering) for τ ≤ one tick, at most 8.
    """
    if tau_us <= tick_us:
        return 0
    return min(8, (tau_us // tick_us).bit_length() - 1)


def _gain_schedule_setting(default: int) -> int:
    """The gain schedule's switch, declared alike by both FLC-VZLC variants (one option)."""
    switch: int = setting(
        default, option="--gain-schedule", lo=0, hi=1, switch=True,
        help="schedule the fuzzy PI's gains K_e, K_ce, K_u from the friction estimate (off: the "
             "calibration's hand-set gains throughout)")
    return switch


@dataclass(frozen=True)
class FlcVzlcSettings(ControllerSettings):
    """Settings of ``flc-vzlc``: which of its two schedules over μ̂ run.

    Attributes
    ----------
    z0_schedule : int in {0, 1}
        Follow the friction estimator's scheduled zero (0: the zero stays at the calibration's
        ``z0_default_q15``).
    gain_schedule : int in {0, 1}
        Schedule the fuzzy PI's gains from μ̂ (0: the hand-set gains).
    """

    z0_schedule: int = setting(
        1, option="--z0-schedule", lo=0, hi=1, switch=True,
        help="follow the zero the friction estimator schedules from mu (off: the calibration's "
             "z0_default_q15 throughout)")
    gain_schedule: int = _gain_schedule_setting(1)


@dataclass(frozen=True)
class FlcVzlcFixedSettings(ControllerSettings):
    """Settings of ``flc-vzlc-fixed``: its zero, and whether the gains are scheduled.

    Attributes
    ----------
    z0_q15 : int within [Z0_MIN_Q15, Z0_MAX_Q15] or None, Q15
        The fixed zero (the paper's per-surface hand tuning); None: the calibration's
        ``z0_default_q15``.
    gain_schedule : int in {0, 1}
        Schedule the fuzzy PI's gains from μ̂ (default 0: the hand-set gains, as the paper).
    """

    z0_q15: int | None = setting(
        None, option="--z0", lo=Z0_MIN_Q15, hi=Z0_MAX_Q15, scale=Q15_ONE,
        help="the fixed zero z_0 of the lag compensator, as a fraction (the calibration's is its "
             "z0_default_q15)")
    gain_schedule: int = _gain_schedule_setting(0)


FUZZY_PI_C_SIZE_BYTES = 3 * 4 + 1 + 2 + 4 + 4
"""Bytes of :class:`FuzzyPi`'s state as an MCU holds it (filters, primed flag, gains)."""

Gains = tuple[int, int, int]
"""(K_e Q8, K_ce Q8 per ms, K_u 0.1 N·m per ms): the fuzzy PI's gains in calibration units."""


def scheduled_gains(mu_q14: int, calibration: Calibration) -> Gains:
    """The fuzzy PI's gains for a friction estimate: piecewise linear over μ̂, flat at the ends.

    Parameters
    ----------
    mu_q14 : int >= 0, Q14
        μ̂; 0 means "no valid estimate yet" and gives the calibration's own hand-set gains
        (K_e 10, K_ce 1000, K_u 5 N·m/ms), as does an empty ``gain_schedule``.
    calibration : Calibration
        ``gain_schedule``: (mu_q14, e_gain_q8, ce_gain_q8, du_gain_dnm_per_ms) breakpoints,
        μ strictly increasing.

    Why schedule the gains and not only z_0: the fuzzy PI acts like a PI with its zero at
    K_e/K_ce and a gain ∝ K_u. A tyre far from its peak at λ_d (dry, cobblestone) tolerates a
    faster zero and more gain, and needs them to bring the slip up in the paper's ~0.1 s; on
    snow (peak below λ_d) or wet (a small torque margin below its peak) the same gains
    overshoot or limit-cycle. Until the estimate is valid the ECU does not know which, so it
    starts with the hand-set set, which is stable on all four. A slower start (a smaller K_u)
    would cut snow's overshoot only a little but delay dry's rise markedly, because on dry the
    estimate becomes valid only once the slip passes λ_d/2, late in the torque build-up.

    Notes
    -----
    Scaling and overflow: :func:`abs_ecu.intmath.pwl_interpolate`, per gain Δgain (|·| < 2²⁰)
    × Δμ (Q14, < 2¹⁵) < 2³⁵ in int64, one division by the segment's Δμ (> 0), rounded half away
    from zero; the result lies between the segment's ends. The per-tick gains are re-derived
    only when the result changes (:meth:`FlcVzlcBase._set_gains`), i.e. at most once per
    friction window.
    """
    schedule = calibration.gain_schedule
    if mu_q14 <= 0 or not schedule:
        return (calibration.e_gain_q8, calibration.ce_gain_q8, calibration.du_gain_dnm_per_ms)
    e_gain, ce_gain, du_gain = pwl_interpolate(mu_q14, schedule)
    return e_gain, ce_gain, du_gain


class FuzzyPi:
    """The fuzzy PI part shared by the FLC variants: E, CE, table, speed-scaled increment.

    Parameters
    ----------
    calibration : Calibration
    tick_us : int > 0 [µs]
    table : FuzzyTableQ15 or None
        The fuzzy surface (the packaged one by default).
    """

    def __init__(
        self, calibration: Calibration, tick_us: int, table: FuzzyTableQ15 | None = None
    ) -> None:
        cal = calibration
        self.calibration = cal
        self.tick_us = tick_us
        self.table = table if table is not None else default_fuzzy_table()
        self.e_gain_q8 = cal.e_gain_q8
        self.ce_gain_q8 = 1
        self.du_gain_q8 = 1
        self.set_gains(cal.e_gain_q8, cal.ce_gain_q8, cal.du_gain_dnm_per_ms)
        #: Shifts of the two input low-passes (α = 2^−n), from their time constants.
        self.slip_lpf_shift = lpf_shift_for(cal.slip_lpf_tau_us, tick_us)
        self.ce_lpf_shift = lpf_shift_for(cal.ce_lpf_tau_us, tick_us)
        #: Low-passed E, Q15 with FILTER_GUARD_BITS guard bits (int32).
        self.e_lpf_q23 = 0
        #: Low-passed E on the previous tick, the same format (int32).
        self.e_prev_q23 = 0
        #: Low-passed CE = ΔE_lpf per tick, the same format (int32).
        self.ce_lpf_q23 = 0
        self.primed = False

    def set_gains(self, e_gain_q8: int, ce_gain_q8: int, du_gain_dnm_per_ms: int) -> None:
        """Take new gains (calibration units), derived once per change into per-tick gains.

        Bumpless by construction: the fuzzy PI is in velocity form (the table gives Δu and
        the integrator sums it), so a gain change alters only the increments from this tick
        on; the integrator, the lag and the filters keep their state and the torque does not
        jump.

        Notes
        -----
        As arm_pid_init_q15 does: K_ce per tick = K_ce per ms · 1 ms / tick (the change of E
        over a longer tick is larger, so the gain falls); K_u per tick in 0.1 N·m Q8 =
        K_u per ms · tick / 1 ms · 2⁸ (< 2¹⁵ · 2¹⁰ · 2⁸ for ticks ≤ 1 s: int32).
        """
        self.e_gain_q8 = e_gain_q8
        self.ce_gain_q8 = max(1, div_round(ce_gain_q8 * 1000, self.tick_us))
        self.du_gain_q8 = max(1, div_round(du_gain_dnm_per_ms * self.tick_us
                                           << DU_GAIN_FRAC_BITS, 1000))

    def reset(self) -> None:
        self.e_lpf_q23 = 0
        self.e_prev_q23 = 0
        self.ce_lpf_q23 = 0
        self.primed = False

    def filter_inputs_q23(self, slip_q15: int) -> tuple[int, int]:
        """E and CE of this tick, low-passed: (E_lpf, CE_lpf) in Q15 with 8 guard bits.

        Why: the measured slip carries the wheel-speed and vehicle-speed sensor noise divided
        by v (σ_λ ≈ √((r·σ_ω)² + σ_v²)/v: 0.0006 at 30 m/s, 0.006 at 3 m/s for the bench's
        0.05 rad/s / 0.01 m/s sensors). CE as a raw one-tick difference, times K_ce = 1000,
        turns that into a CE of σ ≈ 1.4·σ_λ·K_ce ≈ 1 (the table's full scale) at 20 m/s: the
        fuzzy PI then integrates noise, and the slip wanders by ±0.007 around λ_d. So:

        * E is low-passed once, E_f += (E − E_f)·2^−n₁ (τ₁ = slip_lpf_tau_us): the proportional
          path sees σ reduced by √(α/(2 − α)) (0.58 at α = 1/2), for a lag of τ₁, small beside
          the brake actuator's 28.6 ms delay.
        * CE is the one-tick difference of E_f, low-passed again, CE_f += (ΔE_f − CE_f)·2^−n₂
          (τ₂ = ce_lpf_tau_us). The difference of a first-order low-pass already scales white
          noise by ≈ α₁; the second stage by √(α₂/(2 − α₂)). A windowed difference over N
          ticks would do similarly but costs N samples of state; two IIRs cost two words.

        Neither filter changes a slowly varying E or CE (unit DC gain), so the noise-free
        response changes only by the filters' lag (held by the noise-free bounds of
        tests/ecu/test_closed_loop.py).

        Notes
        -----
        Scaling and overflow: E (1.15, |·| ≤ 2¹⁵) << 8 guard bits < 2²⁴ in int32; the update
        (x − y) is < 2²⁵ and is rounded right by n (round-to-nearest, ties up), so y stays
        between its old value and x: no saturation possible. ΔE_f < 2²⁵, CE_f likewise.
        The rounding leaves y within 2^(n−1) guard LSB of a constant x (≤ 2/256 of a Q15 LSB
        for n = 2): the reason for the guard bits.
        The first tick after a reset seeds E_f with E and CE_f with 0 (no history).
        """
        cal = self.calibration
        e_q23 = ssat16(cal.slip_target_q15 - slip_q15) << FILTER_GUARD_BITS
        if not self.primed:
            self.e_lpf_q23 = e_q23
            self.e_prev_q23 = e_q23
            self.ce_lpf_q23 = 0
            self.primed = True
        else:
            self.e_lpf_q23 += rshift_round(e_q23 - self.e_lpf_q23, self.slip_lpf_shift)
            ce_q23 = self.e_lpf_q23 - self.e_prev_q23
            self.e_prev_q23 = self.e_lpf_q23
            self.ce_lpf_q23 += rshift_round(ce_q23 - self.ce_lpf_q23, self.ce_lpf_shift)
        return self.e_lpf_q23, self.ce_lpf_q23

    def increment_q8(self, slip_q15: int, v_mm_s: int) -> int:
        """Δu for this tick in 0.1 N·m with 8 fraction bits: the table's output, scaled.

        Notes
        -----
        Scaling and overflow: E_f and CE_f come from :meth:`filter_inputs_q23` (Q15 with 8
        guard bits, < 2²⁵). e_n = E_f·K_e (Q8): < 2²⁵ × 2¹⁵ = 2⁴⁰ in int64 (``SMULL``),
        rounded right by 8 + 8, saturated to 1.15 (|E| beyond the table's scale reads its
        edge). CE likewise with K_ce ≤ 2²⁰: < 2⁴⁵, int64. ΔU (1.15) × K_u (Q8, < 2²³) × v_s
        (≤ 10⁵ < 2¹⁷) < 2⁵⁵: int64, divided by v_ref·2¹⁵ with rounding → 0.1 N·m in Q8. The
        8 fraction bits matter: near the target a tick's increment is a small fraction of
        0.1 N·m, and rounding it to whole units would leave a dead band of several 10⁻³ in
        slip around λ_d, and a limit cycle in it.
        The first tick after a reset has CE = 0 (no previous error).
        """
        cal = self.calibration
        e_q23, ce_q23 = self.filter_inputs_q23(slip_q15)
        shift = 8 + FILTER_GUARD_BITS
        e_n = ssat16(rshift_round(e_q23 * self.e_gain_q8, shift))
        ce_n = ssat16(rshift_round(ce_q23 * self.ce_gain_q8, shift))
        du_q15 = fuzzy_lookup_q15(e_n, ce_n, self.table)
        v_s = sat_range(v_mm_s, cal.du_speed_min_mm_s, cal.du_speed_ref_mm_s)
        return div_round(du_q15 * self.du_gain_q8 * v_s, cal.du_speed_ref_mm_s << Q15_FRAC_BITS)


_FS = TypeVar("_FS", bound=ControllerSettings)


class FlcVzlcBase(SlipController[_FS]):
    """The paper's FLC with the variable-zero lag compensator (see the module docstring).

    ``flc-vzlc`` and ``flc-vzlc-fixed`` are this law with different settings: whether the zero
    follows the friction estimate, which zero it starts from, whether the gains are scheduled.

    Parameters
    ----------
    calibration : Calibration
    tick_us : int > 0 [µs]
    settings : FlcVzlcSettings or FlcVzlcFixedSettings or None
        The variant's (its defaults if None).
    table : FuzzyTableQ15 or None
        The fuzzy surface (the packaged one by default).

    Raises
    ------
    LagConfigError
        A zero outside the paper's range.
    """

    def __init__(
        self,
        calibration: Calibration,
        tick_us: int,
        settings: _FS | None = None,
        *,
        table: FuzzyTableQ15 | None = None,
    ) -> None:
        super().__init__(calibration, tick_us, settings)
        self.fuzzy = FuzzyPi(calibration, tick_us, table)
        #: The zero follows the friction estimate's / the gains are scheduled from μ̂.
        self.z0_scheduled, self.gains_scheduled = self._schedules()
        #: The zero every ABS cycle starts from (and keeps, unless scheduled).
        self.z0_start_q15 = self._start_zero()
        self.lag: LagStateQ15 = lag_init_q15(self.z0_start_q15, Z_P_Q15)
        self.dc_gain_q12 = lag_dc_gain_q12(self.lag.z0_q15, Z_P_Q15)
        #: Integrated Δu, 0.1 N·m in Q8 (int32).
        self.integrator_q8 = 0
        #: Last output [0.1 N·m] (uint16), for the bumpless zero change.
        self.output_dnm = 0
        #: The fuzzy PI's gains in force (the hand-set ones unless scheduled).
        self.gains: Gains = scheduled_gains(0, calibration)

    @abstractmethod
    def _schedules(self) -> tuple[bool, bool]:
        """(zero scheduled, gains scheduled) from the settings."""

    @abstractmethod
    def _start_zero(self) -> int:
        """The zero, Q15, an ABS cycle starts from."""

    def reset(self, limit_dnm: int = 0) -> None:
        """Start a new ABS cycle from the calibrated pre-fill torque (bounded by the window).

        The lag is initialised as if it had been running at that torque (its output equal to its
        DC gain times the integrator), so the first output is the pre-fill, without a transient.
        """
        self.fuzzy.reset()
        self._set_gains(scheduled_gains(0, self.calibration))
        z0 = self.z0_start_q15
        self.dc_gain_q12 = lag_dc_gain_q12(z0, Z_P_Q15)
        preset = sat_range(self.calibration.prefill_dnm, 0, max(0, limit_dnm))
        u0 = (preset << 12) // self.dc_gain_q12
        self.integrator_q8 = u0 << INTEGRATOR_FRAC_BITS
        self.output_dnm = (u0 * self.dc_gain_q12) >> 12
        self.lag = lag_init_q15(z0, Z_P_Q15, u0, self.output_dnm)

    def start_from(self, limit_dnm: int, torque_dnm: int) -> None:
        """Take over from the first build at ``torque_dnm``: integrator = torque / G, the lag as
        if settled there (its output is the torque, so the next command differs by one
        increment)."""
        self.reset(limit_dnm)
        torque = sat_range(torque_dnm, 0, sat_range(limit_dnm, 0, self.calibration.torque_max_dnm))
        u0 = (torque << 12) // self.dc_gain_q12
        self.integrator_q8 = u0 << INTEGRATOR_FRAC_BITS
        self.output_dnm = torque
        self.lag = lag_init_q15(self.lag.z0_q15, Z_P_Q15, u0, torque)

    @property
    def z0_in_use_q15(self) -> int:
        return self.lag.z0_q15

    @property
    def integrator_dnm(self) -> int:
        """The integrator rounded to 0.1 N·m (the lag's input)."""
        return rshift_round(self.integrator_q8, INTEGRATOR_FRAC_BITS)

    @property
    def state_c_size_bytes(self) -> int:
        # Fuzzy PI: E_lpf, E_lpf₋₁, CE_lpf int32, primed uint8, per-tick gains (K_e uint16,
        # K_ce int32, K_u int32); integrator int32, lag (int32 + 2 × int16), DC gain uint16,
        # last output uint16. The scheduled gains in calibration units are not kept: they are
        # recomputed from μ̂ and compared with the per-tick ones' source in flash.
        return FUZZY_PI_C_SIZE_BYTES + 4 + 8 + 2 + 2

    def integrator_limit_q8(self, limit_dnm: int) -> int:
        """The integrator's top: limit / G in 0.1 N·m Q8, so the lag's output stays in the window.

        Notes
        -----
        Scaling and overflow: limit (≤ 2¹⁶) << (12 + 8) < 2³⁶ over G in Q12 (≥ 4096·1.06):
        int64 numerator, quotient < 2²⁴ (int32); truncated so that G·(limit/G) ≤ limit, and
        the rounding of the integrator to whole 0.1 N·m at the lag's input can add at most half
        a unit, which the lag's output clamp absorbs.
        """
        return (max(0, limit_dnm) << (12 + INTEGRATOR_FRAC_BITS)) // self.dc_gain_q12

    def step(self, inputs: ControlInputs) -> int:
        """One tick of FLC-VZLC → torque [0.1 N·m] within [0, inputs.limit_dnm].

        Notes
        -----
        Scaling and overflow: the integrator is int32 in 0.1 N·m Q8 (≤ 40000·2⁸ < 2²⁴ after
        clamping; increments ≤ K_u·2⁸ < 2²³); it enters the lag rounded to 0.1 N·m. The lag is
        :func:`abs_ecu.lag.lag_step_clamped_q15` (int64 accumulator, output clamped to the
        window and the clamped value fed back).
        """
        friction = inputs.friction
        if self.z0_scheduled and friction.z0_q15 != self.lag.z0_q15:
            self._change_zero(friction.z0_q15)
        if self.gains_scheduled:
            self._set_gains(scheduled_gains(friction.mu_q14, self.calibration))
        limit = sat_range(inputs.limit_dnm, 0, self.calibration.torque_max_dnm)
        du_q8 = self.fuzzy.increment_q8(inputs.slip_q15, inputs.v_mm_s)
        self.integrator_q8 = sat_range(
            self.integrator_q8 + du_q8, 0, self.integrator_limit_q8(limit)
        )
        self.output_dnm = lag_step_clamped_q15(self.lag, self.integrator_dnm, 0, limit)
        return self.output_dnm

    def _set_gains(self, gains: Gains) -> None:
        """Take scheduled gains (bumpless: see :meth:`FuzzyPi.set_gains`)."""
        if gains != self.gains:
            self.gains = gains
            self.fuzzy.set_gains(*gains)

    def _change_zero(self, z0_q15: int) -> None:
        """Schedule a new zero with bumpless gain transfer.

        The lag's own zero change is bumpless for one step only: its output then drifts to the
        new DC gain times the integrator, i.e. the torque moves by ΔG/G (40 % from z_0 = 0.93 to
        0.90) although the slip asked for nothing. So the integrator is rescaled by G_old/G_new,
        keeping the steady torque G·u, and the lag restarts as if settled at (u, y_last).

        Notes
        -----
        Scaling and overflow: integrator (0.1 N·m Q8, < 2²⁴) × G_old (Q12, < 2¹⁵) < 2³⁹ in
        int64, divided by G_new (Q12) with rounding → 0.1 N·m Q8, then clamped again by the
        next step's anti-windup bound.
        """
        g_old = self.dc_gain_q12
        lag_set_zero_q15(self.lag, z0_q15)
        self.dc_gain_q12 = lag_dc_gain_q12(self.lag.z0_q15, Z_P_Q15)
        self.integrator_q8 = div_round(self.integrator_q8 * g_old, self.dc_gain_q12)
        lag_reset_q15(self.lag, self.integrator_dnm, self.output_dnm)


class FlcVzlcController(FlcVzlcBase[FlcVzlcSettings]):
    """``flc-vzlc``: the zero and the gains scheduled from μ̂ (each switchable off)."""

    name: ClassVar[str] = "flc-vzlc"
    settings_type: ClassVar[type[ControllerSettings]] = FlcVzlcSettings

    def _schedules(self) -> tuple[bool, bool]:
        return self.settings.z0_schedule != 0, self.settings.gain_schedule != 0

    def _start_zero(self) -> int:
        return self.calibration.z0_default_q15


class FlcVzlcFixedController(FlcVzlcBase[FlcVzlcFixedSettings]):
    """``flc-vzlc-fixed``: a fixed zero (``--z0``, default the calibration's z0_default_q15)."""

    name: ClassVar[str] = "flc-vzlc-fixed"
    settings_type: ClassVar[type[ControllerSettings]] = FlcVzlcFixedSettings

    def _schedules(self) -> tuple[bool, bool]:
        return False, self.settings.gain_schedule != 0

    def _start_zero(self) -> int:
        z0 = self.settings.z0_q15
        return self.calibration.z0_default_q15 if z0 is None else z0


class FlcController(SlipController[NoSettings]):
    """The fuzzy PI alone, no compensator (the paper's "FLC only").

    Parameters
    ----------
    calibration, tick_us, settings
        As :class:`~abs_ecu.controller_interface.SlipController` (no settings of its own).
    table : FuzzyTableQ15 or None
        The fuzzy surface (the packaged one by default).
    """

    name: ClassVar[str] = "flc"
    settings_type: ClassVar[type[ControllerSettings]] = NoSettings

    def __init__(
        self,
        calibration: Calibration,
        tick_us: int,
        settings: NoSettings | None = None,
        *,
        table: FuzzyTableQ15 | None = None,
    ) -> None:
        super().__init__(calibration, tick_us, settings)
        self.fuzzy = FuzzyPi(calibration, tick_us, table)
        self.integrator_q8 = 0

    def reset(self, limit_dnm: int = 0) -> None:
        """Start a new ABS cycle from the calibrated pre-fill torque (bounded by the window)."""
        self.fuzzy.reset()
        preset = sat_range(self.calibration.prefill_dnm, 0, max(0, limit_dnm))
        self.integrator_q8 = preset << INTEGRATOR_FRAC_BITS

    def start_from(self, limit_dnm: int, torque_dnm: int) -> None:
        """Take over from the first build: the integrator (the torque itself) at ``torque_dnm``."""
        self.fuzzy.reset()
        limit = sat_range(limit_dnm, 0, self.calibration.torque_max_dnm)
        self.integrator_q8 = sat_range(torque_dnm, 0, limit) << INTEGRATOR_FRAC_BITS

    @property
    def state_c_size_bytes(self) -> int:
        return FUZZY_PI_C_SIZE_BYTES + 4

    def step(self, inputs: ControlInputs) -> int:
        """One tick → the integrator, held in [0, limit], rounded to 0.1 N·m, is the torque.

        Notes
        -----
        Scaling and overflow: as :meth:`FuzzyPi.increment_q8`; the integrator is int32 Q8.
        """
        limit = sat_range(inputs.limit_dnm, 0, self.calibration.torque_max_dnm)
        du_q8 = self.fuzzy.increment_q8(inputs.slip_q15, inputs.v_mm_s)
        self.integrator_q8 = sat_range(
            self.integrator_q8 + du_q8, 0, limit << INTEGRATOR_FRAC_BITS
        )
        return sat_range(rshift_round(self.integrator_q8, INTEGRATOR_FRAC_BITS), 0, limit)
