"""A controller added to the firmware as a contributor would: this one file and one table entry.

``integral-slip`` integrates the slip error into the torque, T += (λ_d − λ)·k per tick, held in
the window — a law simple enough to read at a glance, there to show the extension point
(:data:`abs_ecu.variants.CONTROLLER_TABLE`), not to brake well. ``tests/ecu/test_new_controller.py``
adds its entry and runs it in the closed loop.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from abs_ecu.calibration import Calibration
from abs_ecu.controller_interface import ControlInputs, SlipController
from abs_ecu.q15 import sat_range, ssat16
from abs_ecu.settings import ControllerSettings, setting


@dataclass(frozen=True)
class IntegralSlipSettings(ControllerSettings):
    """Its one setting: the gain k [0.1 N·m per tick per 2⁸ Q15 of slip error]."""

    gain_q8: int = setting(4, option="--integral-slip-gain", lo=1, hi=64, unit="Q8",
                           help="integral-slip gain")


class IntegralSlipController(SlipController[IntegralSlipSettings]):
    """T += ((λ_d − λ)·k) >> 8 per tick, T within [0, min(T_max, the limit)].

    Notes
    -----
    Scaling and overflow: the error is 1.15 − 1.15 saturated to 1.15; × k ≤ 64 < 2²² (int32),
    shifted right by 8 (floor); T ≤ 65535 plus one step cannot overflow before the clamp.
    """

    name: ClassVar[str] = "integral-slip"
    settings_type: ClassVar[type[ControllerSettings]] = IntegralSlipSettings
    uses_first_build: ClassVar[bool] = False

    def __init__(self, calibration: Calibration, tick_us: int,
                 settings: IntegralSlipSettings | None = None) -> None:
        super().__init__(calibration, tick_us, settings)
        self.torque_dnm = 0

    def reset(self, limit_dnm: int = 0) -> None:
        self.torque_dnm = sat_range(self.calibration.prefill_dnm, 0, max(0, limit_dnm))

    def start_from(self, limit_dnm: int, torque_dnm: int) -> None:
        self.torque_dnm = sat_range(torque_dnm, 0, max(0, limit_dnm))

    @property
    def state_c_size_bytes(self) -> int:
        return 4

    def step(self, inputs: ControlInputs) -> int:
        limit = sat_range(inputs.limit_dnm, 0, self.calibration.torque_max_dnm)
        error_q15 = ssat16(self.calibration.slip_target_q15 - inputs.slip_q15)
        self.torque_dnm = sat_range(
            self.torque_dnm + ((error_q15 * self.settings.gain_q8) >> 8), 0, limit)
        return self.torque_dnm
