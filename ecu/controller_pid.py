"""A fixed-point PID on wheel slip, in CMSIS-DSP's incremental form, as a firmware variant.

The classical baseline of the paper's introduction. The PID works on the slip error and
produces the brake torque, in the velocity (incremental) form ``arm_pid_q15`` uses, with the
three gains folded into A0, A1, A2 once at initialisation::

    E[n] = λ_d − λ[n]                                         [Q15]
    Δu[n] = A0·E[n] + A1·E[n−1] + A2·E[n−2]                   A0 = Kp + Ki·Δt + Kd/Δt
                                                              A1 = −Kp − 2·Kd/Δt,  A2 = Kd/Δt
    u[n] = clamp(u[n−1] + Δu[n]·v_s/v_ref, 0, min(T_max, driver demand))

Holding the *output* in the torque window is the anti-windup (simple-pid clamps its integrator
the same way): the integral cannot run past the window, so the controller comes off a
saturation at once. The increment is scaled by clamp(v, v_min, v_ref)/v_ref, the same gain
schedule as the fuzzy PI of :mod:`abs_ecu.controller`: the slip responds to torque with gain
r/(J·v), 27 times more at the 1.11 m/s cut-out than at 30 m/s.

Tuning (defaults of :class:`PidCalibration`). Linearised at λ_d = 0.1 on dry asphalt and
30 m/s, the slip answers the torque as (r/(J·v))/(s + a): gain r/(J·v) = 0.0067 per N·m·s and a
pole a = r²·F_N·μ'(λ_d)/(J·v) ≈ 20 /s, behind the actuator's 14.3 ms dead time and 14.3 ms lag.
The integral zero cancels that pole (Ki/Kp = 20 /s), leaving an integrator of gain
Kp·r/(J·v_ref): Kp = 6000 N·m per unit slip puts the crossover at 40 rad/s, where dead time
and lag leave about 27° of phase margin; the speed schedule keeps that crossover at every speed.
Kd = Kp × 5 ms adds a little lead. Measured closed around the plant (no ECU state machine): rise
0.23 s, overshoot 0.2 %, steady slip 0.100 on dry asphalt; on snow λ_d = 0.1 lies past the
friction peak (λ* = 0.078), the linearisation's pole is unstable and the PID overshoots ~32 %.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from abs_ecu.calibration import Calibration
from abs_ecu.controller import ControlInputs
from abs_ecu.fuzzy_table import FuzzyTableQ15
from abs_ecu.intmath import div_round
from abs_ecu.q15 import Q15_FRAC_BITS, sat_range, ssat16

PID_GAIN_FRAC_BITS = 8
"""Fraction bits of A0, A1, A2 (0.1 N·m per unit slip, Q8)."""


@dataclass(frozen=True, slots=True)
class PidCalibration:
    """PID gains and the speed schedule (integers; units in the names; see the module docstring).

    Attributes
    ----------
    kp_dnm : int >= 0 [0.1 N·m per unit slip]
        Kp: 60000 is 6000 N·m for a slip error of 1 (600 N·m at |E| = λ_d).
    ki_dnm_per_s : int >= 0 [0.1 N·m per unit slip per s]
        Ki: 20·Kp, placing the integral zero on the slip lag's 50 ms pole.
    kd_dnm_us : int >= 0 [0.1 N·m·µs per unit slip]
        Kd: Kp × 5 ms.
    speed_ref_mm_s, speed_min_mm_s : int > 0 [mm/s]
        The increment's speed scale clamp(v, min, ref)/ref (as the fuzzy PI's).
    """

    kp_dnm: int = 60000
    ki_dnm_per_s: int = 1_200_000
    kd_dnm_us: int = 300_000_000
    speed_ref_mm_s: int = 30000
    speed_min_mm_s: int = 2000

    def __post_init__(self) -> None:
        for name in ("kp_dnm", "ki_dnm_per_s", "kd_dnm_us"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 0:
                raise ValueError(f"Expected {name} >= 0 (int), but got {value!r}")
        if not 0 < self.speed_min_mm_s <= self.speed_ref_mm_s:
            raise ValueError(
                f"Expected 0 < speed_min_mm_s <= speed_ref_mm_s, but got "
                f"{self.speed_min_mm_s} and {self.speed_ref_mm_s}"
            )


class PidController:
    """Incremental fixed-point PID on slip (module docstring).

    Parameters
    ----------
    calibration : Calibration
        λ_d and T_max.
    tick_us : int > 0 [µs]
    z0_fixed_q15 : int or None
        Ignored (no compensator); accepted for the common constructor signature.
    table : FuzzyTableQ15 or None
        Ignored.
    pid : PidCalibration or None
    """

    name: ClassVar[str] = "pid"

    def __init__(
        self,
        calibration: Calibration,
        tick_us: int,
        z0_fixed_q15: int | None = None,
        table: FuzzyTableQ15 | None = None,
        pid: PidCalibration | None = None,
    ) -> None:
        del z0_fixed_q15, table  # the common signature; this variant uses neither
        if tick_us <= 0:
            raise ValueError(f"Expected tick_us > 0, but got {tick_us}")
        self.calibration = calibration
        self.pid = pid or PidCalibration()
        p = self.pid
        one = 1 << PID_GAIN_FRAC_BITS
        # Derived once, as arm_pid_init_q15 does: Ki·Δt and Kd/Δt for this tick, in Q8.
        ki_dt = div_round(p.ki_dnm_per_s * tick_us * one, 1_000_000)
        kd_dt = div_round(p.kd_dnm_us * one, tick_us)
        kp = p.kp_dnm * one
        self.a0_q8 = kp + ki_dt + kd_dt
        self.a1_q8 = -kp - 2 * kd_dt
        self.a2_q8 = kd_dt
        self.e1_q15 = 0
        self.e2_q15 = 0
        self.primed = False
        self.torque_dnm = 0

    def reset(self, limit_dnm: int = 0) -> None:
        """Start a new ABS cycle from the calibration's pre-fill torque, held in the window.

        The same start as the firmware's FLC variants, so a comparison differs only in the law;
        the past errors are forgotten, and the first step takes E[n−1] = E[n−2] = E[n] (see
        :meth:`step`).
        """
        self.e1_q15 = 0
        self.e2_q15 = 0
        self.primed = False
        self.torque_dnm = sat_range(self.calibration.prefill_dnm, 0, max(0, limit_dnm))

    @property
    def z0_in_use_q15(self) -> int:
        return 0

    @property
    def state_c_size_bytes(self) -> int:
        # Two int16 past errors, the primed flag (uint8) and the int32 output.
        return 2 + 2 + 1 + 4

    def step(self, inputs: ControlInputs) -> int:
        """One tick → torque [0.1 N·m] within [0, min(T_max, inputs.limit_dnm)].

        Notes
        -----
        Scaling and overflow: E is 1.15 (saturated). A_i·E: |A_i| < 2²⁵ (Q8 gains up to
        ~1.2·10⁵ dNm · 2⁸) × 2¹⁵ → < 2⁴⁰; three of them accumulate in int64 (``SMLALD``) below 2⁴²;
        × v_s (≤ 10⁵ < 2¹⁷) < 2⁵⁹, still int64; divided by v_ref·2²³ with rounding to 0.1 N·m.
        The output is int32 and held in the window before it is stored.

        The first step after a reset takes the past errors equal to the present one, so it adds
        only the integral term: with E[n−1] = 0 the velocity form would apply the full
        proportional step and a derivative kick of Kd/Δt·E (3000 N·m at E = λ_d) at once.
        """
        cal = self.calibration
        p = self.pid
        limit = sat_range(inputs.limit_dnm, 0, cal.torque_max_dnm)
        e0 = ssat16(cal.slip_target_q15 - inputs.slip_q15)
        if not self.primed:
            self.e1_q15 = self.e2_q15 = e0
            self.primed = True
        acc = self.a0_q8 * e0 + self.a1_q8 * self.e1_q15 + self.a2_q8 * self.e2_q15
        v_s = sat_range(inputs.v_mm_s, p.speed_min_mm_s, p.speed_ref_mm_s)
        delta = div_round(acc * v_s, p.speed_ref_mm_s << (Q15_FRAC_BITS + PID_GAIN_FRAC_BITS))
        self.e2_q15 = self.e1_q15
        self.e1_q15 = e0
        self.torque_dnm = sat_range(self.torque_dnm + delta, 0, limit)
        return self.torque_dnm
