"""Slip controllers, as firmware variants with one step interface: the paper's FLC-VZLC and kin.

Every variant maps one tick's :class:`ControlInputs` (slip, vehicle speed, torque window, the
scheduled zero) to a brake torque in 0.1 N·m inside the window [0, min(T_max, driver demand)],
on integers only. The bench selects a variant by name (:data:`CONTROLLERS`, ``abs-ecu
--controller``); adding one (bang-bang, PID) is a small class with the same :meth:`step`.

FLC-VZLC, signal path per tick (formats in brackets)::

    λ [Q15] ─▶ E = λ_d − λ [Q15] ─┬─▶ ×K_e ─▶ e_n [Q15, sat] ─┐
                                  └─▶ CE = E − E₋₁ ─▶ ×K_ce ─▶ ce_n [Q15, sat] ─┤
                                              fuzzy table (bilinear) ◀──────────┘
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

The torque gain is scaled by vehicle speed: the slip's response to torque is r/(J·v), 27 times
larger at the 1.11 m/s cut-out than at 30 m/s, so a fixed gain tuned at speed would chatter at
the end of every stop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol

from abs_ecu.calibration import Calibration
from abs_ecu.fuzzy_table import FuzzyTableQ15, default_fuzzy_table, fuzzy_lookup_q15
from abs_ecu.intmath import div_round
from abs_ecu.lag import (
    Z_P_Q15,
    LagStateQ15,
    lag_dc_gain_q12,
    lag_init_q15,
    lag_reset_q15,
    lag_set_zero_q15,
    lag_step_clamped_q15,
)
from abs_ecu.q15 import Q15_FRAC_BITS, rshift_round, sat_range, ssat16

DU_GAIN_FRAC_BITS = 8
"""Fraction bits of the per-tick torque gain K_u (0.1 N·m per tick, Q8)."""
INTEGRATOR_FRAC_BITS = 8
"""Fraction bits of the integrator (0.1 N·m, Q8): the same as K_u's, so Δu adds directly."""


@dataclass(frozen=True, slots=True)
class ControlInputs:
    """One tick's inputs of a slip controller (integers only).

    Attributes
    ----------
    slip_q15 : int within [0, 32767], Q15
        Measured slip λ.
    v_mm_s : int >= 0 [mm/s]
        Vehicle speed.
    limit_dnm : int within [0, T_max] [0.1 N·m]
        The torque window's top, min(T_max, driver demand).
    z0_q15 : int, Q15
        The zero scheduled from the friction estimate (variants without a scheduled zero
        ignore it).
    """

    slip_q15: int
    v_mm_s: int
    limit_dnm: int
    z0_q15: int


class SlipController(Protocol):
    """What the core needs of a controller variant."""

    name: ClassVar[str]

    def reset(self, limit_dnm: int = 0) -> None:
        """Forget all state (entry into ACTIVE); start from the pre-fill within the window."""

    def step(self, inputs: ControlInputs) -> int:
        """One tick → torque [0.1 N·m] within [0, inputs.limit_dnm]."""

    @property
    def z0_in_use_q15(self) -> int:
        """The compensator's zero now in force (0 for variants without one)."""

    @property
    def state_c_size_bytes(self) -> int:
        """Bytes of the variant's state as an MCU holds it."""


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
        self.table = table if table is not None else default_fuzzy_table()
        # Derived once (as arm_pid_init_q15 does): per-tick gains from the per-ms calibration.
        #: K_ce for this tick: the change of E over a longer tick is larger, so the gain falls.
        self.ce_gain_q8 = max(1, div_round(cal.ce_gain_q8 * 1000, tick_us))
        #: K_u in 0.1 N·m per tick at full table output, Q8.
        self.du_gain_q8 = max(1, div_round(cal.du_gain_dnm_per_ms * tick_us << DU_GAIN_FRAC_BITS,
                                           1000))
        self.e_prev_q15 = 0
        self.primed = False

    def reset(self) -> None:
        self.e_prev_q15 = 0
        self.primed = False

    def increment_q8(self, slip_q15: int, v_mm_s: int) -> int:
        """Δu for this tick in 0.1 N·m with 8 fraction bits: the table's output, scaled.

        Notes
        -----
        Scaling and overflow: E = λ_d − λ, 1.15 − 1.15 saturated to 1.15. e_n = E·K_e (Q8):
        1.15 × 8.8 → .23, |·| < 2³⁰ (K_e ≤ 2¹⁵) in int32, rounded right by 8, saturated to
        1.15 (|E| beyond the table's scale reads its edge). CE likewise with K_ce ≤ 2²⁰: the
        product needs 36 bits, int64 (``SMULL``). ΔU (1.15) × K_u (Q8, < 2²³) × v_s
        (≤ 10⁵ < 2¹⁷) < 2⁵⁵: int64, divided by v_ref·2¹⁵ with rounding → 0.1 N·m in Q8. The
        8 fraction bits matter: near the target a tick's increment is a small fraction of
        0.1 N·m, and rounding it to whole units would leave a dead band of several 10⁻³ in
        slip around λ_d, and a limit cycle in it.
        The first tick after a reset has CE = 0 (no previous error).
        """
        cal = self.calibration
        e_q15 = ssat16(cal.slip_target_q15 - slip_q15)
        ce_q15 = ssat16(e_q15 - self.e_prev_q15) if self.primed else 0
        self.e_prev_q15 = e_q15
        self.primed = True
        e_n = ssat16(rshift_round(e_q15 * cal.e_gain_q8, 8))
        ce_n = ssat16(rshift_round(ce_q15 * self.ce_gain_q8, 8))
        du_q15 = fuzzy_lookup_q15(e_n, ce_n, self.table)
        v_s = sat_range(v_mm_s, cal.du_speed_min_mm_s, cal.du_speed_ref_mm_s)
        return div_round(du_q15 * self.du_gain_q8 * v_s, cal.du_speed_ref_mm_s << Q15_FRAC_BITS)


class FlcVzlcController:
    """The paper's FLC with the variable-zero lag compensator (see the module docstring).

    Parameters
    ----------
    calibration : Calibration
    tick_us : int > 0 [µs]
    z0_fixed_q15 : int or None, Q15
        None schedules z_0 from the friction estimate (``flc-vzlc``); a value fixes it
        (``flc-vzlc-fixed``, the paper's per-surface hand tuning).
    table : FuzzyTableQ15 or None
    """

    name: ClassVar[str] = "flc-vzlc"

    def __init__(
        self,
        calibration: Calibration,
        tick_us: int,
        z0_fixed_q15: int | None = None,
        table: FuzzyTableQ15 | None = None,
    ) -> None:
        self.calibration = calibration
        self.fuzzy = FuzzyPi(calibration, tick_us, table)
        self.z0_fixed_q15 = z0_fixed_q15
        z0 = calibration.z0_default_q15 if z0_fixed_q15 is None else z0_fixed_q15
        self.lag: LagStateQ15 = lag_init_q15(z0, Z_P_Q15)
        self.dc_gain_q12 = lag_dc_gain_q12(self.lag.z0_q15, Z_P_Q15)
        #: Integrated Δu, 0.1 N·m in Q8 (int32).
        self.integrator_q8 = 0
        #: Last output [0.1 N·m] (uint16), for the bumpless zero change.
        self.output_dnm = 0

    def reset(self, limit_dnm: int = 0) -> None:
        """Start a new ABS cycle from the calibrated pre-fill torque (bounded by the window).

        The lag is initialised as if it had been running at that torque (its output equal to its
        DC gain times the integrator), so the first output is the pre-fill, without a transient.
        """
        self.fuzzy.reset()
        z0 = self.calibration.z0_default_q15 if self.z0_fixed_q15 is None else self.z0_fixed_q15
        self.dc_gain_q12 = lag_dc_gain_q12(z0, Z_P_Q15)
        preset = sat_range(self.calibration.prefill_dnm, 0, max(0, limit_dnm))
        u0 = (preset << 12) // self.dc_gain_q12
        self.integrator_q8 = u0 << INTEGRATOR_FRAC_BITS
        self.output_dnm = (u0 * self.dc_gain_q12) >> 12
        self.lag = lag_init_q15(z0, Z_P_Q15, u0, self.output_dnm)

    @property
    def z0_in_use_q15(self) -> int:
        return self.lag.z0_q15

    @property
    def integrator_dnm(self) -> int:
        """The integrator rounded to 0.1 N·m (the lag's input)."""
        return rshift_round(self.integrator_q8, INTEGRATOR_FRAC_BITS)

    @property
    def state_c_size_bytes(self) -> int:
        # e_prev int16, primed uint8, integrator int32, lag (int32 + 2 × int16), DC gain uint16,
        # last output uint16.
        return 2 + 1 + 4 + 8 + 2 + 2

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
        if self.z0_fixed_q15 is None and inputs.z0_q15 != self.lag.z0_q15:
            self._change_zero(inputs.z0_q15)
        limit = sat_range(inputs.limit_dnm, 0, self.calibration.torque_max_dnm)
        du_q8 = self.fuzzy.increment_q8(inputs.slip_q15, inputs.v_mm_s)
        self.integrator_q8 = sat_range(
            self.integrator_q8 + du_q8, 0, self.integrator_limit_q8(limit)
        )
        self.output_dnm = lag_step_clamped_q15(self.lag, self.integrator_dnm, 0, limit)
        return self.output_dnm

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


class FlcVzlcFixedController(FlcVzlcController):
    """FLC-VZLC with a fixed zero (``--z0``); default the calibration's z0_default_q15."""

    name: ClassVar[str] = "flc-vzlc-fixed"

    def __init__(
        self,
        calibration: Calibration,
        tick_us: int,
        z0_fixed_q15: int | None = None,
        table: FuzzyTableQ15 | None = None,
    ) -> None:
        z0 = calibration.z0_default_q15 if z0_fixed_q15 is None else z0_fixed_q15
        super().__init__(calibration, tick_us, z0, table)


class FlcController:
    """The fuzzy PI alone, no compensator (the paper's "FLC only")."""

    name: ClassVar[str] = "flc"

    def __init__(
        self,
        calibration: Calibration,
        tick_us: int,
        z0_fixed_q15: int | None = None,
        table: FuzzyTableQ15 | None = None,
    ) -> None:
        self.calibration = calibration
        self.fuzzy = FuzzyPi(calibration, tick_us, table)
        self.integrator_q8 = 0

    def reset(self, limit_dnm: int = 0) -> None:
        """Start a new ABS cycle from the calibrated pre-fill torque (bounded by the window)."""
        self.fuzzy.reset()
        preset = sat_range(self.calibration.prefill_dnm, 0, max(0, limit_dnm))
        self.integrator_q8 = preset << INTEGRATOR_FRAC_BITS

    @property
    def z0_in_use_q15(self) -> int:
        return 0

    @property
    def state_c_size_bytes(self) -> int:
        return 2 + 1 + 4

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


ControllerClass = type[FlcVzlcController] | type[FlcController]

#: Variants by their ``--controller`` name.
CONTROLLERS: dict[str, ControllerClass] = {
    FlcVzlcController.name: FlcVzlcController,
    FlcVzlcFixedController.name: FlcVzlcFixedController,
    FlcController.name: FlcController,
}


def make_controller(
    name: str,
    calibration: Calibration,
    tick_us: int,
    z0_fixed_q15: int | None = None,
    table: FuzzyTableQ15 | None = None,
) -> SlipController:
    """Build a variant by name.

    Raises
    ------
    KeyError
        Unknown name (the node turns it into a one-line CLI error).
    """
    return CONTROLLERS[name](calibration, tick_us, z0_fixed_q15, table)
