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

Integers only, a :class:`~abs_ecu.controller_interface.SlipController` like every variant
(``step(ControlInputs) -> int`` in 0.1 N·m); its one setting, the rate, is
:class:`BangBangSettings` (calibration section ``"bang-bang"``, ``abs-ecu --bang-bang-rate``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from abs_ecu.calibration import Calibration
from abs_ecu.controller_interface import ControlInputs, SlipController
from abs_ecu.intmath import div_round
from abs_ecu.q15 import sat_range, ssat16
from abs_ecu.settings import ControllerSettings, setting


@dataclass(frozen=True)
class BangBangSettings(ControllerSettings):
    """The bang-bang variant's setting (an integer; unit in the name).

    Attributes
    ----------
    rate_dnm_per_ms : int within [1, 2²⁰] [0.1 N·m per ms]
        R, the torque slew per ms. 50 (5 N·m/ms) is the largest of the rates tried (5, 15, 40
        N·m/ms, closed around the plant) that never locks the wheel on dry asphalt: the
        overshoot a slew builds during the loop's ~29 ms delay grows with R, and at 15 N·m/ms
        the wheel locks in 9 % of the ticks on dry and 7 % on wet. It brings the torque to the
        ~1550 N·m that holds λ_d on dry asphalt in about 0.3 s.
    """

    rate_dnm_per_ms: int = setting(50, option="--bang-bang-rate", lo=1, hi=1 << 20, scale=10,
                                   unit="N·m per ms", help="bang-bang torque slew rate R")


class BangBangController(SlipController[BangBangSettings]):
    """Torque slews up while λ < λ_d and down otherwise (module docstring).

    Parameters
    ----------
    calibration : Calibration
        λ_d (``slip_target_q15``), T_max (``torque_max_dnm``) and the pre-fill.
    tick_us : int > 0 [µs]
    settings : BangBangSettings or None
        The slew rate; the default above if None.
    """

    name: ClassVar[str] = "bang-bang"
    settings_type: ClassVar[type[ControllerSettings]] = BangBangSettings
    #: No first build: the baseline is the textbook law on its own, and it does not settle
    #: (a limit cycle of ±one slew step) but chatters, so a hand-over inside the settling band
    #: buys it nothing; measured, its dry stop then locks the wheel at 2.6 s (low speed).
    uses_first_build: ClassVar[bool] = False

    def __init__(
        self, calibration: Calibration, tick_us: int, settings: BangBangSettings | None = None
    ) -> None:
        super().__init__(calibration, tick_us, settings)
        #: R·Δt for this tick [0.1 N·m], derived once as arm_pid_init_q15 derives its gains.
        self.step_dnm = max(1, div_round(self.settings.rate_dnm_per_ms * tick_us, 1000))
        self.torque_dnm = 0

    def reset(self, limit_dnm: int = 0) -> None:
        """Start a new ABS cycle from the calibration's pre-fill torque, held in the window.

        The same start as the firmware's FLC variants, so a comparison differs only in the law.
        """
        self.torque_dnm = sat_range(self.calibration.prefill_dnm, 0, max(0, limit_dnm))

    def start_from(self, limit_dnm: int, torque_dnm: int) -> None:
        """Take over from the first build: the torque state at ``torque_dnm``."""
        limit = sat_range(limit_dnm, 0, self.calibration.torque_max_dnm)
        self.torque_dnm = sat_range(torque_dnm, 0, limit)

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
