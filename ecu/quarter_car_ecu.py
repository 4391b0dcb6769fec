"""The quarter car's ECU side: one channel, the vehicle speed measured, the first build.

The paper's car: the WheelSpeed frame carries the wheel's speed (its one corner) and the
vehicle's measured speed (:data:`MEASURED_SPEED_SIGNAL`), the driver's demand comes as one
torque, and the ECU builds the first brake torque itself (:mod:`abs_ecu.first_build`) before it
hands over to the controller. Its status frames are AbsStatus and AbsErrorCounters; on a status
tick it sends the command first.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from abs_dbc import Frame, MessageCodec
from abs_dbc.secoc_nodes import EcuSecOC
from abs_ecu.channel_sets import FIRST_BUILD, MEASURED, ChannelSet, EcuOptions
from abs_ecu.codes import RxCode
from abs_ecu.core import CoreOutputs, EcuCore
from abs_ecu.friction import MU_Q14_ONE
from abs_ecu.q15 import sat_range
from abs_ecu.slip_target import FIXED
from abs_ecu.supervision import PedalSample, WheelSpeedSample

#: The signal of the wheel-speed frame that carries the measured vehicle speed [mm/s].
MEASURED_SPEED_SIGNAL = "VehicleSpeed"


class QuarterCarChannels(ChannelSet):
    vehicle = "quarter-car"
    streams = ("wheel_speeds", "pedal")
    speed_source = MEASURED
    entry_policy = FIRST_BUILD
    layouts = (1,)
    default_slip_target = FIXED
    status_first = False

    def core(self, options: EcuOptions) -> EcuCore:
        return EcuCore(options.calibration, options.tick_us, options.controller,
                       options.settings, slip_target=options.slip_target or FIXED)

    def c_app(self, options: EcuOptions, secoc: EcuSecOC | None, build: str) -> Any:
        from abs_ecu.c_core import CEcuApp

        return CEcuApp(options.calibration, options.tick_us, options.controller,
                       options.settings, slip_target=options.slip_target or FIXED,
                       variant=build, secoc=secoc)

    def sample(self, role: str, rx: RxCode, counter: int, values: Any,
               corners: Sequence[int]) -> WheelSpeedSample | PedalSample:
        if role == "wheel_speeds":
            v = getattr(values, MEASURED_SPEED_SIGNAL) if rx is RxCode.OK else 0
            return WheelSpeedSample(rx=rx, counter=counter, omega_mrad_s=corners[0], v_mm_s=v)
        # Values exist for OK and OUT_OF_RANGE frames (the supervision judges them).
        return PedalSample(rx=rx, counter=counter,
                           applied=values.PedalApplied if values is not None else 0,
                           demand_dnm=values.PedalTorqueDemand if values is not None else 0)

    def torques_dnm(self, outputs: CoreOutputs) -> tuple[int]:
        return (outputs.torque_dnm,)

    def command_flags(self, outputs: CoreOutputs) -> dict[str, int]:
        return {"AbsActive": outputs.abs_active}

    def status_encoder(self, status: Sequence[MessageCodec],
                       tick_us: int) -> Callable[[CoreOutputs], list[Frame]]:
        return _Status(*status)

    def log_line(self, outputs: CoreOutputs) -> str:
        return (f"state={outputs.state.name} fault={outputs.fault_code.name} "
                f"torque={outputs.torque_dnm / 10:.1f}Nm slip={outputs.slip_q15 / 32768:.4f} "
                f"z0={outputs.z0_q15 / 32768:.4f} mu={outputs.friction_q14 / 16384:.3f} "
                f"surface={outputs.surface_class} errors={outputs.counters.total}")


class _Status:
    """AbsStatus and AbsErrorCounters of the core's outputs."""

    def __init__(self, status: MessageCodec, counters: MessageCodec) -> None:
        self.status, self.counters = status, counters
        signals = status.spec.signals
        friction = signals["FrictionEstimate"]
        # Configuration time, outside the control path: the DBC's 0.01 step as an integer.
        self.friction_per_unit = round(1.0 / friction.scale)
        self.friction_raw_max = friction.raw_maximum
        self.slip_raw_max = signals["SlipEstimate"].raw_maximum
        self.z0_raw_max = signals["Z0InUse"].raw_maximum

    def friction_raw(self, friction_q14: int) -> int:
        """μ̂ (Q14) in the DBC's FrictionEstimate raw unit (0.01), rounded and clamped.

        Notes
        -----
        Scaling and overflow: Q14 × 100 < 2²² (int32), rounded right by 14.
        """
        raw = (friction_q14 * self.friction_per_unit + (MU_Q14_ONE >> 1)) >> 14
        return sat_range(raw, 0, self.friction_raw_max)

    def __call__(self, outputs: CoreOutputs) -> list[Frame]:
        c = outputs.counters
        status = self.status.frame(
            AbsState=int(outputs.state),
            SurfaceClass=outputs.surface_class,
            FaultCode=int(outputs.fault_code),
            SlipEstimate=sat_range(outputs.slip_q15, 0, self.slip_raw_max),
            Z0InUse=sat_range(outputs.z0_q15, 0, self.z0_raw_max),
            FrictionEstimate=self.friction_raw(outputs.friction_q14),
            ErrorCountTotal=c.total,
        )
        counters = self.counters.frame(
            WheelSpeedCrcErrors=c.wheel_speed_crc,
            WheelSpeedCounterErrors=c.wheel_speed_counter,
            WheelSpeedLengthErrors=c.wheel_speed_length,
            WheelSpeedTimeouts=c.wheel_speed_timeouts,
            WheelSpeedImplausible=c.wheel_speed_implausible,
            PedalErrors=c.pedal_errors,
            PedalTimeouts=c.pedal_timeouts,
            FaultEntries=c.fault_entries,
        )
        return [status, counters]


CHANNEL_SET = QuarterCarChannels()
