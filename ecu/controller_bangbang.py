"""Bang-bang slip control, as in MathWorks' "Modeling an Anti-Lock Braking System" example.

The reference for comparison with the fuzzy controller: the sign of the slip error alone decides
whether the brake torque rises or falls, at a fixed rate. In MathWorks' model the controller's
±1 output drives the *rate* of brake pressure (through the hydraulic lag, then an integrator);
here the firmware integrates that rate itself and the plant's actuator (10) supplies the lag::

    E = λ_d − λ [Q15]          E > 0 (too little slip) ⇒ T += R·Δt
                               E ≤ 0 (too much slip)   ⇒ T −= R·Δt
    T held in [0, min(T_max, driver demand)]

It never settles: the torque limit-cycles around the value that holds λ_d, with an amplitude
set by R and the loop's dead time (actuator 14.3 ms + lag 14.3 ms), which is exactly the
chattering the paper's introduction holds against it. Holding the output inside the window is
the whole anti-windup: the state *is* the clamped output.

Integers only, the same interface as :mod:`abs_ecu.controller` (``step(ControlInputs) -> int``
in 0.1 N·m).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from abs_ecu.calibration import Calibration
from abs_ecu.controller import ControlInputs
from abs_ecu.fuzzy_table import FuzzyTableQ15
from abs_ecu.intmath import div_round
from abs_ecu.q15 import sat_range, ssat16


@dataclass(frozen=True, slots=True)
class BangBangCalibration:
    """Constants of the bang-bang variant (integers; units in the names).

    Attributes
    ----------
    rate_dnm_per_ms : int > 0 [0.1 N·m per ms]
        R, the torque slew per ms. 50 (5 N·m/ms) is the largest of the rates tried (5, 15, 40
        N·m/ms, closed around the plant) that never locks the wheel on dry asphalt: the
        overshoot a slew builds during the loop's ~29 ms delay grows with R, and at 15 N·m/ms
        the wheel locks in 9 % of the ticks on dry and 7 % on wet. It brings the torque to the
        ~1550 N·m that holds λ_d on dry asphalt in about 0.3 s.
    """

    rate_dnm_per_ms: int = 50

    def __post_init__(self) -> None:
        if not isinstance(self.rate_dnm_per_ms, int) or self.rate_dnm_per_ms <= 0:
            raise ValueError(
                f"Expected rate_dnm_per_ms > 0 (int), but got {self.rate_dnm_per_ms!r}"
            )


class BangBangController:
    """Torque slews up while λ < λ_d and down otherwise (module docstring).

    Parameters
    ----------
    calibration : Calibration
        λ_d (``slip_target_q15``) and T_max (``torque_max_dnm``).
    tick_us : int > 0 [µs]
    z0_fixed_q15 : int or None
        Ignored (no compensator); accepted for the common constructor signature.
    table : FuzzyTableQ15 or None
        Ignored (no fuzzy table).
    bangbang : BangBangCalibration or None
        The slew rate; the defaults above if None.
    """

    name: ClassVar[str] = "bang-bang"

    def __init__(
        self,
        calibration: Calibration,
        tick_us: int,
        z0_fixed_q15: int | None = None,
        table: FuzzyTableQ15 | None = None,
        bangbang: BangBangCalibration | None = None,
    ) -> None:
        del z0_fixed_q15, table  # the common signature; this variant uses neither
        if tick_us <= 0:
            raise ValueError(f"Expected tick_us > 0, but got {tick_us}")
        self.calibration = calibration
        self.bangbang = bangbang or BangBangCalibration()
        #: R·Δt for this tick [0.1 N·m], derived once as arm_pid_init_q15 derives its gains.
        self.step_dnm = max(1, div_round(self.bangbang.rate_dnm_per_ms * tick_us, 1000))
        self.torque_dnm = 0

    def reset(self, limit_dnm: int = 0) -> None:
        """Start a new ABS cycle from the calibration's pre-fill torque, held in the window.

        The same start as the firmware's FLC variants, so a comparison differs only in the law.
        """
        self.torque_dnm = sat_range(self.calibration.prefill_dnm, 0, max(0, limit_dnm))

    @property
    def z0_in_use_q15(self) -> int:
        return 0

    @property
    def state_c_size_bytes(self) -> int:
        # The torque state as int32; the per-tick step is a constant in flash.
        return 4

    def step(self, inputs: ControlInputs) -> int:
        """One tick → torque [0.1 N·m] within [0, min(T_max, inputs.limit_dnm)].

        Notes
        -----
        Scaling and overflow: E = λ_d − λ is 1.15 − 1.15 saturated to 1.15; only its sign is
        used. The torque is int32 in 0.1 N·m: |T| ≤ 40000 plus one step (≤ 2¹⁶) cannot
        overflow before :func:`~abs_ecu.q15.sat_range` holds it in the window.
        """
        limit = sat_range(inputs.limit_dnm, 0, self.calibration.torque_max_dnm)
        error_q15 = ssat16(self.calibration.slip_target_q15 - inputs.slip_q15)
        delta = self.step_dnm if error_q15 > 0 else -self.step_dnm
        self.torque_dnm = sat_range(self.torque_dnm + delta, 0, limit)
        return self.torque_dnm
