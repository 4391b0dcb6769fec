"""The quarter car's ECU side: one channel, the vehicle speed measured, the first build.

The paper's car: the WheelSpeed frame carries the wheel's speed (its one corner) and the
vehicle's measured speed (:data:`MEASURED_SPEED_SIGNAL`), the driver's demand comes as one
torque, and the ECU builds the first brake torque itself (:mod:`abs_ecu.first_build`) before it
hands over to the controller. Its slip target is the calibration's λ_d, or (``adaptive``) chosen
from the road: each window of the vehicle friction estimate at the target's working point
votes for the surface class of its point (λ, μ̂), with the four-wheel calibration's classes
(the same tyre curves; :class:`~abs_ecu.slip_target.FrictionVotes`). Its status frames are
AbsStatus and AbsErrorCounters; on a status tick it sends the command first.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from abs_dbc import Frame, MessageCodec
from abs_ecu.calibration import Calibration, default_calibration
from abs_ecu.channel_sets import Calibrations, ChannelSet, EcuOptions
from abs_ecu.codes import FaultCode, RxCode
from abs_ecu.controller_interface import SlipController
from abs_ecu.core import CoreOutputs, CoreParts
from abs_ecu.first_build import FirstBuildEntry
from abs_ecu.friction import MU_Q14_ONE
from abs_ecu.q15 import sat_range
from abs_ecu.slip_target import ADAPTIVE, FIXED, FrictionVotes, SlipTargetSelector
from abs_ecu.speed_source import MeasuredSpeed
from abs_ecu.supervision import (
    CounterRule,
    PedalCheck,
    Sample,
    StreamFaults,
    StreamSpec,
    WheelSpeedCheck,
)
from abs_ecu.variants import make_controller
from abs_ecu.yaw_delay import YawMomentDelay

#: The signal of the wheel-speed frame that carries the measured vehicle speed [mm/s].
MEASURED_SPEED_SIGNAL = "VehicleSpeed"
#: The adaptive slip target (``slip_target="adaptive"``): the votes a change of class takes,
#: and the friction windows that vote nothing once λ_d has reached its class's target. Its
#: friction estimate (:mod:`abs_ecu.friction`) is low-passed, so right after λ_d moved it still
#: reads the old working point and, on cobblestone, points to wet asphalt (the four-wheel car
#: votes with its per-wheel torque-balance estimate and its own calibration).
SLIP_TARGET_VOTES = 3
SLIP_TARGET_SETTLE_WINDOWS = 10
#: The largest move of λ_d [Q15 per ms]: 0.1 → 0.31 (cobblestone) in 70 ms. With the settle
#: windows a faster ramp costs no wrong vote; twice this, the regulators lag it.
SLIP_TARGET_RATE_Q15_PER_MS = 100


def quarter_car_streams(cal: Calibration, tick_us: int) -> tuple[StreamSpec, ...]:
    """The streams the quarter car's ECU supervises (:mod:`abs_ecu.supervision`): WheelSpeed
    (ω [mrad/s], v [mm/s]) and DriverBrakeDemand (applied, demand [0.1 N·m])."""
    # Per-tick steps, rounded up so that a legal change is never rejected by rounding.
    steps = (-(-cal.omega_accel_max_rad_s2 * tick_us // 1000),
             -(-cal.vehicle_accel_max_mm_s2 * tick_us // 1_000_000))
    return (
        StreamSpec("wheel_speeds", StreamFaults.from_dbc("AbsStatus", "FaultCode", "WHEEL_SPEED"),
                   CounterRule.GAP_COUNTED_ONCE,
                   WheelSpeedCheck(steps, (cal.omega_noise_mrad_s, cal.vehicle_noise_mm_s),
                                   (cal.wheel_radius_mm, cal.wheel_overspeed_mm_s)), None),
        StreamSpec("pedal", StreamFaults.from_dbc("AbsStatus", "FaultCode", "PEDAL"),
                   CounterRule.STEP_OF_ONE, PedalCheck(1, cal.pedal_implausible_dnm),
                   cal.ticks(cal.pedal_timeout_ms * 1000, tick_us)),
    )


class QuarterCarChannels(ChannelSet):
    vehicle = "quarter-car"
    streams = ("wheel_speeds", "pedal")
    layouts = (1,)
    default_slip_target = FIXED
    fault_codes = FaultCode
    status_first = False

    def c_contract_lines(self, codec: Any) -> list[str]:
        from abs_ecu.c_build import e2e_data_ids_c

        def ids(message: str) -> str:
            return e2e_data_ids_c(codec, message)

        status = codec.spec("AbsStatus")
        friction = status.signals["FrictionEstimate"]
        torque = codec.spec("BrakeTorqueCmd").signals["TorqueRequest"]
        cycle_ms = status.cycle_time_ms or 10
        return [
            "/* E2E profile 2 data IDs per alive counter value (E2EDataIDList). */",
            f"static const uint8_t abs_dbc_wheel_speed_data_ids[16] = {{{ids('WheelSpeed')}}};",
            "static const uint8_t abs_dbc_driver_brake_demand_data_ids[16] = "
            f"{{{ids('DriverBrakeDemand')}}};",
            "static const uint8_t abs_dbc_brake_torque_cmd_data_ids[16] = "
            f"{{{ids('BrakeTorqueCmd')}}};",
            "",
            f"#define ABS_DBC_TORQUE_REQUEST_RAW_MAX {torque.raw_maximum}",
            f"#define ABS_DBC_TORQUE_REQUEST_DNM_PER_RAW {round(torque.scale * 10)}",
            f"#define ABS_DBC_SLIP_ESTIMATE_RAW_MAX "
            f"{status.signals['SlipEstimate'].raw_maximum}",
            f"#define ABS_DBC_Z0_IN_USE_RAW_MAX {status.signals['Z0InUse'].raw_maximum}",
            f"#define ABS_DBC_FRICTION_ESTIMATE_RAW_MAX {friction.raw_maximum}",
            "/* Raw units per 1.0 of the estimate (the DBC's 0.01 step). */",
            f"#define ABS_DBC_FRICTION_ESTIMATE_PER_UNIT {round(1.0 / friction.scale)}",
            f"#define ABS_DBC_ABS_STATUS_CYCLE_US {cycle_ms * 1000}",
            "",
        ]

    def calibrations(self, options: EcuOptions) -> Calibrations:
        cal = options.calibration if options.calibration is not None else default_calibration()
        fw = None
        if (options.slip_target or FIXED) == ADAPTIVE:
            # Imported here: the four-wheel calibration holds the surface classes' curves, and
            # the fixed core (the paper's) never needs it.
            from abs_ecu.four_wheel_calibration import default_four_wheel_calibration

            fw = (options.vehicle_calibration if options.vehicle_calibration is not None
                  else default_four_wheel_calibration())
        return Calibrations(cal, cal, fw, sources=(cal,) if fw is None else (cal, fw))

    def parts(self, options: EcuOptions) -> CoreParts:
        cals = self.calibrations(options)
        cal, fw = cals.front, cals.vehicle
        tick_us = options.tick_us
        controller = (options.controller if isinstance(options.controller, SlipController)
                      else make_controller(options.controller, cal, tick_us, options.settings))
        if fw is not None:
            target = SlipTargetSelector(
                fw.surface_classes(), cal.slip_target_q15,
                max(1, SLIP_TARGET_RATE_Q15_PER_MS * tick_us // 1000), SLIP_TARGET_VOTES,
                adaptive=True, settle_windows=SLIP_TARGET_SETTLE_WINDOWS)
            band_q15 = fw.wheel_friction_band_q15
        else:
            target = SlipTargetSelector((), cal.slip_target_q15, 1, 1, adaptive=False)
            band_q15 = 0
        return CoreParts(
            calibration=cal, streams=quarter_car_streams(cal, tick_us), fault_codes=FaultCode,
            channels=((0,),), corner_demands=(1,),
            speed=MeasuredSpeed(cal.wheel_radius_mm, cal.slip_min_speed_mm_s),
            entry=FirstBuildEntry(cal, tick_us, 1), observer=FrictionVotes(band_q15),
            controllers=(controller,), targets=(target,), yaw=YawMomentDelay.disabled())

    def sample(self, role: str, rx: RxCode, counter: int, values: Any,
               corners: Sequence[int]) -> Sample:
        if role == "wheel_speeds":
            v = getattr(values, MEASURED_SPEED_SIGNAL) if rx is RxCode.OK else 0
            return Sample(rx, counter, (corners[0], v))
        # Values exist for OK and OUT_OF_RANGE frames (the supervision judges them).
        if values is None:
            return Sample(rx, counter, (0, 0))
        return Sample(rx, counter, (values.PedalApplied, values.PedalTorqueDemand))

    def torques_dnm(self, outputs: CoreOutputs) -> tuple[int, ...]:
        return outputs.torque_dnm

    def command_flags(self, outputs: CoreOutputs) -> dict[str, int]:
        return {"AbsActive": outputs.active_mask}

    def status_encoder(self, status: Sequence[MessageCodec],
                       tick_us: int) -> Callable[[CoreOutputs], list[Frame]]:
        return _Status(*status)

    def log_line(self, outputs: CoreOutputs) -> str:
        return (f"state={outputs.state.name} fault={outputs.fault_code.name} "
                f"torque={outputs.torque_dnm[0] / 10:.1f}Nm "
                f"slip={outputs.slip_q15[0] / 32768:.4f} z0={outputs.z0_q15 / 32768:.4f} "
                f"mu={outputs.vehicle_mu_q14 / 16384:.3f} "
                f"surface={outputs.vehicle_surface_class} errors={outputs.counters.total}")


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
            SurfaceClass=outputs.vehicle_surface_class,
            FaultCode=int(outputs.fault_code),
            SlipEstimate=sat_range(outputs.slip_q15[0], 0, self.slip_raw_max),
            Z0InUse=sat_range(outputs.z0_q15, 0, self.z0_raw_max),
            FrictionEstimate=self.friction_raw(outputs.vehicle_mu_q14),
            ErrorCountTotal=c.total,
        )
        wheel, pedal = c.streams
        counters = self.counters.frame(
            WheelSpeedCrcErrors=wheel.crc,
            WheelSpeedCounterErrors=wheel.counter,
            WheelSpeedLengthErrors=wheel.length,
            WheelSpeedTimeouts=wheel.timeouts,
            WheelSpeedImplausible=wheel.implausible,
            PedalErrors=pedal.errors,
            PedalTimeouts=pedal.timeouts,
            FaultEntries=c.fault_entries,
        )
        return [status, counters]


CHANNEL_SET = QuarterCarChannels()
