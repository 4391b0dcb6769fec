"""The four-wheel car's ECU side: four wheels, the speed estimated, the pass-through entry.

No speed sensor: the ECU estimates the reference speed from the four wheel speeds and the
inertial sensor's accelerometer (:mod:`abs_ecu.reference_speed`); the driver's demand comes per
axle; in ACTIVE each channel passes the driver's demand through until its wheel shows the
road's limit (:mod:`abs_ecu.four_wheel_core`). The brake has 4 channels, or 3 with the rear
axle select-low. Its status frames are AbsStatus4W, AbsWheelStatus4W, AbsEstimates4W and
AbsErrorCounters4W; on a status tick it sends them *before* the command (:attr:`status_first`),
so that a lockstep plant that decodes them has read them when the command ends its wait.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from abs_dbc import Frame, MessageCodec
from abs_dbc.secoc_nodes import EcuSecOC
from abs_ecu.channel_sets import ESTIMATED, PASS_THROUGH, ChannelSet, EcuOptions
from abs_ecu.codes import RxCode
from abs_ecu.four_wheel_calibration import default_four_wheel_calibration
from abs_ecu.four_wheel_core import INDIVIDUAL, SELECT_LOW, FourWheelCore, FourWheelOutputs
from abs_ecu.four_wheel_supervision import AxlePedalSample, InertialSample, WheelSpeedsSample
from abs_ecu.q15 import sat_range
from abs_ecu.slip_target import ADAPTIVE


class FourWheelChannels(ChannelSet):
    vehicle = "four-wheel"
    streams = ("wheel_speeds", "pedal", "inertial")
    speed_source = ESTIMATED
    entry_policy = PASS_THROUGH
    layouts = (4, 3)
    default_slip_target = ADAPTIVE
    status_first = True

    def _options(self, options: EcuOptions) -> dict[str, Any]:
        return {"calibration": options.calibration, "tick_us": options.tick_us,
                "controller": options.controller, "settings": options.settings,
                "slip_target": options.slip_target or ADAPTIVE,
                "rear_axle": options.rear_axle}

    def calibrations(self, options: EcuOptions) -> tuple[Any, ...]:
        """The quarter-car calibration the wheels' controllers derive theirs from, and the
        four-wheel calibration."""
        return (*super().calibrations(options), default_four_wheel_calibration())

    def rear_axle_as_run(self, options: EcuOptions) -> str | None:
        if options.rear_axle is not None:
            return options.rear_axle
        return SELECT_LOW if default_four_wheel_calibration().rear_select_low else INDIVIDUAL

    def core(self, options: EcuOptions) -> FourWheelCore:
        return FourWheelCore(**self._options(options))

    def c_app(self, options: EcuOptions, secoc: EcuSecOC | None, build: str) -> Any:
        from abs_ecu.c_four_wheel import CFourWheelEcuApp

        return CFourWheelEcuApp(**self._options(options), variant=build)

    def sample(self, role: str, rx: RxCode, counter: int, values: Any,
               corners: Sequence[int]) -> WheelSpeedsSample | InertialSample | AxlePedalSample:
        if role == "wheel_speeds":
            return WheelSpeedsSample(rx=rx, counter=counter,
                                     omega_raw=(corners[0], corners[1], corners[2], corners[3]))
        if role == "inertial":
            return InertialSample(
                rx=rx, counter=counter,
                accel_mm_s2=values.LongitudinalAccel if values is not None else 0,
                yaw_raw=values.YawRate if values is not None else 0)
        return AxlePedalSample(
            rx=rx, counter=counter, applied=values.PedalApplied4W if values is not None else 0,
            front_dnm=values.FrontTorqueDemand if values is not None else 0,
            rear_dnm=values.RearTorqueDemand if values is not None else 0)

    def torques_dnm(self, outputs: FourWheelOutputs) -> tuple[int, ...]:
        return outputs.torque_dnm

    def command_flags(self, outputs: FourWheelOutputs) -> dict[str, int]:
        return {"AbsActiveMask": outputs.active_mask}

    def status_encoder(self, status: Sequence[MessageCodec],
                       tick_us: int) -> Callable[[FourWheelOutputs], list[Frame]]:
        return _Status(status, tick_us)

    def log_line(self, outputs: FourWheelOutputs) -> str:
        torques = " ".join(f"{t / 10:.0f}" for t in outputs.torque_dnm)
        return (f"state={outputs.state.name} fault={outputs.fault_code.name} "
                f"torque={torques}Nm ref={outputs.ref_speed_mm_s / 1000:.3f}m/s "
                f"({outputs.ref_state.name}) mu_split={outputs.mu_split} "
                f"errors={outputs.counters.total}")


def _q_raw(value: int, frac_bits: int, per_unit: int, top: int) -> int:
    """A Q-format value in a DBC unit of 1/per_unit, rounded and clamped.

    Notes
    -----
    Scaling and overflow: |value| < 2¹⁶ × per_unit ≤ 500 < 2²⁵ (int32), rounded right.
    """
    return sat_range((value * per_unit + (1 << (frac_bits - 1))) >> frac_bits, 0, top)


class _Status:
    """The four status frames of the core's outputs."""

    def __init__(self, status: Sequence[MessageCodec], tick_us: int) -> None:
        self.status_tx, self.wheel_status_tx, self.estimates_tx, self.counters_tx = status
        self.tick_us = tick_us
        # Configuration time, outside the control path: the DBC's scales as integers.
        sig = self.status_tx.spec.signals
        self.speed_mm_per_raw = round(sig["RefSpeed"].scale * 1000)
        self.speed_raw_max = sig["RefSpeed"].raw_maximum
        self.age_us_per_raw = round(sig["RefSpeedAge"].scale * 1_000_000)
        self.age_raw_max = sig["RefSpeedAge"].raw_maximum
        self.decel_mm_per_raw = round(sig["RefDecel"].scale * 1000)
        self.decel_raw_max = sig["RefDecel"].raw_maximum
        wheel = self.wheel_status_tx.spec.signals
        self.slip_per_unit = round(1.0 / wheel["SlipFL"].scale)
        self.slip_raw_max = wheel["SlipFL"].raw_maximum
        self.target_per_unit = round(1.0 / wheel["SlipTargetFL"].scale)
        self.target_raw_max = wheel["SlipTargetFL"].raw_maximum
        friction = self.estimates_tx.spec.signals["FrictionFL"]
        self.friction_per_unit = round(1.0 / friction.scale)
        self.friction_raw_max = friction.raw_maximum

    def __call__(self, outputs: FourWheelOutputs) -> list[Frame]:
        c = outputs.counters
        age_raw = sat_range(outputs.ref_age_ticks * self.tick_us // self.age_us_per_raw, 0,
                            self.age_raw_max)
        status = self.status_tx.frame(
            AbsState4W=int(outputs.state), RefSpeedState=int(outputs.ref_state),
            FaultCode4W=int(outputs.fault_code),
            RefSpeed=sat_range((outputs.ref_speed_mm_s + self.speed_mm_per_raw // 2)
                               // self.speed_mm_per_raw, 0, self.speed_raw_max),
            RefSpeedAge=age_raw,
            RefDecel=sat_range((outputs.ref_decel_mm_s2 + self.decel_mm_per_raw // 2)
                               // self.decel_mm_per_raw, 0, self.decel_raw_max),
            MuSplit=outputs.mu_split, ErrorCountTotal4W=c.total)
        slip = [_q_raw(x, 15, self.slip_per_unit, self.slip_raw_max) for x in outputs.slip_q15]
        target = [_q_raw(x, 15, self.target_per_unit, self.target_raw_max)
                  for x in outputs.slip_target_q15]
        wheel_status = self.wheel_status_tx.frame(
            SlipFL=slip[0], SlipFR=slip[1], SlipRL=slip[2], SlipRR=slip[3],
            SlipTargetFL=target[0], SlipTargetFR=target[1], SlipTargetRL=target[2],
            SlipTargetRR=target[3])
        mu = [_q_raw(x, 14, self.friction_per_unit, self.friction_raw_max)
              for x in (outputs.vehicle_mu_q14, *outputs.wheel_mu_q14)]
        cls = outputs.surface_class
        estimates = self.estimates_tx.frame(
            VehicleFriction=mu[0], FrictionFL=mu[1], FrictionFR=mu[2], FrictionRL=mu[3],
            FrictionRR=mu[4], SurfaceClassFL=cls[0], SurfaceClassFR=cls[1],
            SurfaceClassRL=cls[2], SurfaceClassRR=cls[3], FaultEntries4W=c.fault_entries)
        counters = self.counters_tx.frame(
            WheelSpeedsCommErrors=c.wheel_comm, WheelSpeedsTimeouts=c.wheel_timeouts,
            WheelSpeedsImplausible=c.wheel_implausible, InertialCommErrors=c.inertial_comm,
            InertialTimeouts=c.inertial_timeouts, InertialImplausible=c.inertial_implausible,
            PedalErrors4W=c.pedal_errors, PedalTimeouts4W=c.pedal_timeouts)
        return [status, wheel_status, estimates, counters]


CHANNEL_SET = FourWheelChannels()
