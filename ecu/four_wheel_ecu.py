"""The four-wheel car's ECU side: four wheels, the speed estimated, the pass-through entry.

No speed sensor: the ECU estimates the reference speed from the four wheel speeds and the
inertial sensor's accelerometer (:mod:`abs_ecu.reference_speed`); the driver's demand comes per
axle; in ACTIVE each channel passes the driver's demand through until its wheel shows the
road's limit (:mod:`abs_ecu.pass_through`, with the yaw-moment build-up delay on the front
axle, :mod:`abs_ecu.yaw_delay`, and the rear axle's slip target capped in a turn,
:mod:`abs_ecu.cornering`); each wheel's torque balance and the ECU's model of its brake
channel (:mod:`abs_ecu.wheel_friction`) classify its road and vote for its slip target. The
brake has 4 channels, or 3 with the rear axle select-low (one controller on the larger of the
two rear slips, both rear wheels get its torque). Its status frames are AbsStatus4W,
AbsWheelStatus4W, AbsEstimates4W and AbsErrorCounters4W; on a status tick it sends them *before*
the command (:attr:`status_first`), so that a lockstep plant that decodes them has read them
when the command ends its wait.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from abs_dbc import Frame, MessageCodec
from abs_ecu.calibration import Calibration, default_calibration
from abs_ecu.channel_sets import (
    INDIVIDUAL,
    REAR_AXLE_MODES,
    SELECT_LOW,
    Calibrations,
    ChannelSet,
    EcuOptions,
)
from abs_ecu.codes import FaultCode, RefSpeedState, RxCode
from abs_ecu.core import CoreOutputs, CoreParts
from abs_ecu.cornering import CorneringRearLimit
from abs_ecu.errors import ConfigurationError
from abs_ecu.four_wheel_calibration import FourWheelCalibration, default_four_wheel_calibration
from abs_ecu.pass_through import PassThroughEntry
from abs_ecu.q15 import sat_range
from abs_ecu.slip_target import ADAPTIVE, PeakGuard, SlipTargetSelector
from abs_ecu.speed_source import EstimatedSpeed
from abs_ecu.supervision import (
    CounterRule,
    InertialCheck,
    PedalCheck,
    Sample,
    StreamFaults,
    StreamSpec,
    WheelSpeedCheck,
)
from abs_ecu.variants import make_controller
from abs_ecu.wheel_channels import WheelChannelSpec
from abs_ecu.wheel_friction import TorqueBalance
from abs_ecu.yaw_delay import YawMomentDelay


def four_wheel_streams(cal: Calibration, fw: FourWheelCalibration,
                       tick_us: int) -> tuple[StreamSpec, ...]:
    """The streams the four-wheel ECU supervises (:mod:`abs_ecu.supervision`), in the order
    their faults take precedence: WheelSpeeds4W (ω FL, FR, RL, RR [1/64 rad/s]), InertialSensor
    (a_x [mm/s²], ψ̇ raw) and DriverBrakeDemand4W (applied, front, rear [0.1 N·m]). The wheel
    speeds are judged wheel by wheel (:mod:`abs_ecu.wheel_channels`), each wheel's axle partner
    standing in for it."""
    # Rounded up, so that a legal change is never rejected by rounding.
    step = -(-fw.omega_accel_max_rad_s2 * 64 * tick_us // 1_000_000)

    def faults(prefix: str) -> StreamFaults:
        return StreamFaults.from_dbc("AbsStatus4W", "FaultCode4W", prefix)

    channels = WheelChannelSpec((1, 0, 3, 2), fw.wheel_band_margin_raw,
                                fw.ticks(fw.wheel_heal_ms * 1000, tick_us),
                                cal.debounce_increment, cal.debounce_decrement,
                                cal.debounce_limit)
    return (
        StreamSpec("wheel_speeds", faults("WHEEL_SPEED"), CounterRule.GAP_COUNTED_PER_FRAME,
                   WheelSpeedCheck((step,) * 4, (fw.omega_noise_raw,) * 4), None, channels),
        StreamSpec("inertial", faults("INERTIAL"), CounterRule.GAP_COUNTED_PER_FRAME,
                   InertialCheck(fw.accel_limit_mm_s2, fw.yaw_rate_limit_raw,
                                 fw.accel_step_max_mm_s2),
                   fw.ticks(fw.inertial_timeout_ms * 1000, tick_us)),
        StreamSpec("pedal", faults("PEDAL"), CounterRule.STEP_OF_ONE,
                   PedalCheck(2, cal.pedal_implausible_dnm),
                   cal.ticks(cal.pedal_timeout_ms * 1000, tick_us)),
    )


class FourWheelChannels(ChannelSet):
    vehicle = "four-wheel"
    streams = ("wheel_speeds", "inertial", "pedal")
    layouts = (4, 3)
    default_slip_target = ADAPTIVE
    fault_codes = FaultCode
    status_first = True

    def check(self, options: EcuOptions) -> None:
        super().check(options)
        if options.rear_axle is not None and options.rear_axle not in REAR_AXLE_MODES:
            raise ConfigurationError(f"Expected a rear axle among {', '.join(REAR_AXLE_MODES)}, "
                                     f"but got {options.rear_axle!r}.")
        if not isinstance(options.controller, str):
            raise ConfigurationError("Expected a controller name for the four-wheel car (one "
                                     "instance per channel), but got a ready controller.")

    def c_contract_lines(self, codec: Any) -> list[str]:
        from abs_ecu.c_build import e2e_data_ids_c, snake_case

        torque = codec.spec("BrakeTorqueCmd4W").signals["TorqueFL"]
        valve_on = codec.spec("ValveCmd4W").signals["InletOnFL"]
        status = codec.spec("AbsStatus4W")
        sig = status.signals
        wheel = codec.spec("AbsWheelStatus4W").signals
        friction = codec.spec("AbsEstimates4W").signals["FrictionFL"]
        lines = ["/* The four-wheel car's messages. */"]
        for message in ("WheelSpeeds4W", "InertialSensor", "DriverBrakeDemand4W",
                        "BrakeTorqueCmd4W", "ValveCmd4W"):
            lines.append(f"static const uint8_t abs_dbc_{snake_case(message)}_data_ids[16] = "
                         f"{{{e2e_data_ids_c(codec, message)}}};")
        lines += [
            f"#define ABS_DBC_FW_TORQUE_RAW_MAX {torque.raw_maximum}",
            f"#define ABS_DBC_FW_TORQUE_DNM_PER_RAW {round(torque.scale * 10)}",
            f"#define ABS_DBC_FW_VALVE_ON_RAW_MAX {valve_on.raw_maximum}",
            f"#define ABS_DBC_FW_STATUS_CYCLE_US {(status.cycle_time_ms or 10) * 1000}",
            f"#define ABS_DBC_FW_SPEED_MM_PER_RAW {round(sig['RefSpeed'].scale * 1000)}",
            f"#define ABS_DBC_FW_SPEED_RAW_MAX {sig['RefSpeed'].raw_maximum}",
            f"#define ABS_DBC_FW_AGE_US_PER_RAW {round(sig['RefSpeedAge'].scale * 1_000_000)}",
            f"#define ABS_DBC_FW_AGE_RAW_MAX {sig['RefSpeedAge'].raw_maximum}",
            f"#define ABS_DBC_FW_DECEL_MM_PER_RAW {round(sig['RefDecel'].scale * 1000)}",
            f"#define ABS_DBC_FW_DECEL_RAW_MAX {sig['RefDecel'].raw_maximum}",
            f"#define ABS_DBC_FW_SLIP_PER_UNIT {round(1.0 / wheel['SlipFL'].scale)}",
            f"#define ABS_DBC_FW_SLIP_RAW_MAX {wheel['SlipFL'].raw_maximum}",
            f"#define ABS_DBC_FW_TARGET_PER_UNIT {round(1.0 / wheel['SlipTargetFL'].scale)}",
            f"#define ABS_DBC_FW_TARGET_RAW_MAX {wheel['SlipTargetFL'].raw_maximum}",
            f"#define ABS_DBC_FW_FRICTION_PER_UNIT {round(1.0 / friction.scale)}",
            f"#define ABS_DBC_FW_FRICTION_RAW_MAX {friction.raw_maximum}",
            "",
        ]
        return lines

    def calibrations(self, options: EcuOptions) -> Calibrations:
        fw = (options.vehicle_calibration if options.vehicle_calibration is not None
              else default_four_wheel_calibration())
        base = options.calibration if options.calibration is not None else default_calibration()
        return Calibrations(fw.wheel_calibration(base), fw.wheel_calibration(base, rear=True), fw,
                            sources=(base, fw))

    def rear_axle_as_run(self, options: EcuOptions) -> str | None:
        if options.rear_axle is not None:
            return options.rear_axle
        return SELECT_LOW if self.calibrations(options).vehicle.rear_select_low else INDIVIDUAL

    def parts(self, options: EcuOptions) -> CoreParts:
        cals = self.calibrations(options)
        fw, cal, rear = cals.vehicle, cals.front, cals.rear
        tick_us = options.tick_us
        select_low = self.rear_axle_as_run(options) == SELECT_LOW
        channels = ((0,), (1,), (2, 3)) if select_low else ((0,), (1,), (2,), (3,))
        name = str(options.controller)
        adaptive = (options.slip_target or ADAPTIVE) == ADAPTIVE
        classes = fw.surface_classes()
        rate = max(1, fw.slip_target_rate_q15_per_ms * tick_us // 1000)
        guard = PeakGuard(fw.slip_guard_trial_windows, fw.slip_guard_margin_q14,
                          fw.slip_guard_lift_q14, fw.slip_guard_floor_q15,
                          fw.slip_guard_road_change_q14, fw.slip_guard_rise_q14)
        return CoreParts(
            calibration=cal, streams=four_wheel_streams(cal, fw, tick_us),
            fault_codes=FaultCode, channels=channels, corner_demands=(1, 1, 2, 2),
            speed=EstimatedSpeed(fw, tick_us, cal.slip_min_speed_mm_s, inertial=1),
            entry=PassThroughEntry(fw, cal, tick_us, len(channels)),
            observer=TorqueBalance(fw, tick_us),
            controllers=tuple(make_controller(name, cal if wheels[0] < 2 else rear, tick_us,
                                              options.settings) for wheels in channels),
            targets=tuple(SlipTargetSelector(classes, cal.slip_target_q15, rate,
                                             fw.slip_target_votes, adaptive, guard=guard)
                          for _ in range(4)),
            yaw=YawMomentDelay(fw.gma_base_dnm, (fw.gma_rate_dnm_per_ms * tick_us << 8) // 1000,
                               cal.torque_max_dnm, fw.gma_rate_knee_mm_s),
            cornering=CorneringRearLimit(
                fw.corner_start_share_q15, fw.corner_full_share_q15, fw.corner_rear_slip_min_q15,
                fw.rear_wheel_load_n, fw.load_transfer_kg,
                tuple(c for c, wheels in enumerate(channels) if wheels[0] >= 2), inertial=1))

    def sample(self, role: str, rx: RxCode, counter: int, values: Any,
               corners: Sequence[int]) -> Sample:
        if role == "wheel_speeds":
            return Sample(rx, counter, tuple(corners))
        if role == "inertial":
            return Sample(rx, counter, (0, 0) if values is None
                          else (values.LongitudinalAccel, values.YawRate))
        return Sample(rx, counter, (0, 0, 0) if values is None else (
            values.PedalApplied4W, values.FrontTorqueDemand, values.RearTorqueDemand))

    def torques_dnm(self, outputs: CoreOutputs) -> tuple[int, ...]:
        return outputs.torque_dnm

    def command_flags(self, outputs: CoreOutputs) -> dict[str, int]:
        return {"AbsActiveMask": outputs.active_mask}

    def status_encoder(self, status: Sequence[MessageCodec],
                       tick_us: int) -> Callable[[CoreOutputs], list[Frame]]:
        return _Status(status, tick_us)

    def log_line(self, outputs: CoreOutputs) -> str:
        torques = " ".join(f"{t / 10:.0f}" for t in outputs.torque_dnm)
        return (f"state={outputs.state.name} fault={outputs.fault_code.name} "
                f"torque={torques}Nm ref={outputs.ref_speed_mm_s / 1000:.3f}m/s "
                f"({RefSpeedState(outputs.ref_state).name}) mu_split={outputs.mu_split} "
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

    def __call__(self, outputs: CoreOutputs) -> list[Frame]:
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
            MuSplit=outputs.mu_split, DegradedWheels4W=outputs.degraded_wheels,
            ErrorCountTotal4W=c.total)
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
        wheels, inertial, pedal = c.streams
        counters = self.counters_tx.frame(
            WheelSpeedsCommErrors=wheels.comm, WheelSpeedsTimeouts=wheels.timeouts,
            WheelSpeedsImplausible=wheels.implausible, InertialCommErrors=inertial.comm,
            InertialTimeouts=inertial.timeouts, InertialImplausible=inertial.implausible,
            PedalErrors4W=pedal.errors, PedalTimeouts4W=pedal.timeouts)
        return [status, wheel_status, estimates, counters]


CHANNEL_SET = FourWheelChannels()
