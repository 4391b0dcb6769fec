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

Tuning (defaults of :class:`PidSettings`; the calibration's ``"pid"`` section and ``abs-ecu
--pid-kp`` … override them). Linearised at λ_d = 0.1 on dry asphalt and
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
from abs_ecu.controller_interface import ControlInputs, SlipController
from abs_ecu.errors import SettingsError
from abs_ecu.intmath import div_round
from abs_ecu.q15 import Q15_FRAC_BITS, sat_range, ssat16
from abs_ecu.settings import ControllerSettings, setting

PID_GAIN_FRAC_BITS = 8
"""Fraction bits of A0, A1, A2 (0.1 N·m per unit slip, Q8)."""


_GAIN_MAX = 1 << 30
"""Largest gain accepted (the C core further requires A0..A2 within 2²⁸ at its tick)."""


@dataclass(frozen=True)
class PidSettings(ControllerSettings):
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
        The increment's speed scale clamp(v, min, ref)/ref (as the fuzzy PI's), min <= ref.
    """

    kp_dnm: int = setting(60000, option="--pid-kp", lo=0, hi=_GAIN_MAX, scale=10,
                          unit="N·m per unit slip", help="PID proportional gain Kp")
    ki_dnm_per_s: int = setting(1_200_000, option="--pid-ki", lo=0, hi=_GAIN_MAX, scale=10,
                                unit="N·m per unit slip per s", help="PID integral gain Ki")
    kd_dnm_us: int = setting(300_000_000, option="--pid-kd", lo=0, hi=_GAIN_MAX,
                             scale=10_000_000, unit="N·m·s per unit slip",
                             help="PID derivative gain Kd")
    speed_ref_mm_s: int = setting(30000, option="--pid-speed-ref", lo=1, hi=100_000, scale=1000,
                                  unit="m/s", help="speed at and above which the PID's "
                                  "increment is not scaled down")
    speed_min_mm_s: int = setting(2000, option="--pid-speed-min", lo=1, hi=100_000, scale=1000,
                                  unit="m/s", help="speed below which the PID's increment "
                                  "scale stops falling")

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.speed_min_mm_s <= self.speed_ref_mm_s:
            raise SettingsError(
                f"Expected 0 < speed_min_mm_s <= speed_ref_mm_s, but got "
                f"{self.speed_min_mm_s} and {self.speed_ref_mm_s}."
            )


class PidController(SlipController[PidSettings]):
    """Incremental fixed-point PID on slip (module docstring).

    Parameters
    ----------
    calibration : Calibration
        λ_d, T_max and the pre-fill.
    tick_us : int > 0 [µs]
    settings : PidSettings or None
        The gains and speed schedule (the defaults if None).
    """

    name: ClassVar[str] = "pid"
    settings_type: ClassVar[type[ControllerSettings]] = PidSettings

    def __init__(
        self, calibration: Calibration, tick_us: int, settings: PidSettings | None = None
    ) -> None:
        super().__init__(calibration, tick_us, settings)
        p = self.settings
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

    def start_from(self, limit_dnm: int, torque_dnm: int) -> None:
        """Take over from the first build: the output state at ``torque_dnm``, no past errors."""
        self.reset(limit_dnm)
        limit = sat_range(limit_dnm, 0, self.calibration.torque_max_dnm)
        self.torque_dnm = sat_range(torque_dnm, 0, limit)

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
        p = self.settings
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
