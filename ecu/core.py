"""The firmware core: one control tick from checked inputs to a brake torque, on integers only.

:class:`EcuCore` owns the input supervisor, the mode state machine, the friction estimate and a
slip controller variant, and runs them in a fixed order each tick. It has no I/O and no clock:
the application (:mod:`abs_ecu.app`) decodes frames into :class:`WheelSpeedSample` and
:class:`PedalSample`, and the node tells it when its watchdog expired. Everything here is integer
arithmetic in the raw units of the DBC: ω in mrad/s, v in mm/s, torques in 0.1 N·m; slip, error
and z_0 in Q15, friction in Q14.

One control tick (:meth:`EcuCore.step`, driven by a WheelSpeed frame)::

    supervise the sample (hold the last accepted one if bad) → pedal timeout book-keeping
    → slip λ = (v − r·ω)/v → mode transition → in ACTIVE: friction estimate, z_0 schedule,
    the first build (:mod:`abs_ecu.first_build`) until it hands over, then the controller;
    otherwise the driver's demand → outputs

Every variant that declares ``uses_first_build`` (all but bang-bang) gets the same first build:
it ends by starting the variant from its last torque
(:meth:`~abs_ecu.controller_interface.SlipController.start_from`), so the command has no step.

Every variant gets the same :class:`~abs_ecu.controller_interface.ControlInputs`: slip, speed,
the torque window and the friction estimator's published estimate
(:class:`~abs_ecu.friction.FrictionEstimate`: μ̂, its class, the scheduled zero, "not snow"),
from which each law reads what it needs.

Slip target (``slip_target``): ``fixed`` (the default) is the calibration's λ_d = 0.1 and the
core as it always was. ``adaptive`` chooses λ_d from the friction estimate at the slip it was
used at (:mod:`abs_ecu.slip_target`, with the surface classes of the four-wheel calibration,
the same tyre curves): each friction window that ends with a valid μ̂ and the slip within
``wheel_friction_band_q15`` of λ_d votes for the class whose curve at that slip is nearest μ̂
(:data:`QUARTER_CAR_SLIP_TARGET_VOTES` in a row change it, none in the
:data:`QUARTER_CAR_SLIP_TARGET_SETTLE_WINDOWS` after λ_d reached its target), λ_d ramps to that
class's target, and the controller, the first build and the friction estimate are handed the
slip relative to it (:func:`~abs_ecu.slip_target.shift_slip_q15`).

The command never exceeds min(T_max, driver demand): outside ACTIVE it *is* that value, and in
ACTIVE every variant clamps to it (``tests/test_ecu_core.py`` checks it with hypothesis over
arbitrary input sequences).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

from abs_ecu.calibration import Calibration, default_calibration
from abs_ecu.codes import AbsState, FaultCode
from abs_ecu.controller_interface import ControlInputs, SlipController
from abs_ecu.errors import ConfigurationError
from abs_ecu.first_build import FirstBuild, FirstBuildState
from abs_ecu.friction import FrictionEstimator, FrictionEstimatorState
from abs_ecu.q15 import Q15_FRAC_BITS, Q15_MAX, sat_range
from abs_ecu.settings import ControllerSettings
from abs_ecu.slip_target import (
    ADAPTIVE,
    FIXED,
    SLIP_TARGET_MODES,
    SlipTargetSelector,
    shift_slip_q15,
)
from abs_ecu.snapshot import core_snapshot
from abs_ecu.state_machine import AbsModeMachine, ModeInputs, ModeState
from abs_ecu.supervision import (
    ErrorCounters,
    InputSupervisor,
    PedalSample,
    SupervisorState,
    WheelSpeedSample,
    sat_inc8,
)
from abs_ecu.variants import make_controller


def slip_q15(omega_mrad_s: int, v_mm_s: int, radius_mm: int, min_speed_mm_s: int) -> int:
    """Longitudinal slip λ = (v − r·ω)/v in Q15, clamped to [0, Q15_MAX].

    Parameters
    ----------
    omega_mrad_s : int within [0, 10⁶] [mrad/s]
        Wheel angular speed.
    v_mm_s : int within [0, 10⁵] [mm/s]
        Vehicle speed.
    radius_mm : int within [1, 2047] [mm]
        Wheel radius calibration.
    min_speed_mm_s : int > 0 [mm/s]
        Below this speed the slip is 0 (undefined at standstill).

    Returns
    -------
    int within [0, Q15_MAX], Q15
        A wheel faster than the car (traction, noise) reads 0; a locked wheel reads Q15_MAX.

    Notes
    -----
    Scaling and overflow: r·ω: 2047 × 10⁶ < 2³¹ in int32, rounded to mm/s by /1000. The
    difference v − r·ω is clamped to [0, v], so (v − r·ω) << 15 ≤ 10⁵ · 2¹⁵ < 2³² fits a uint32
    (``UDIV``); the quotient is truncated (≤ 1 LSB low) and ≤ 2¹⁵, saturated to Q15_MAX.
    """
    if v_mm_s < min_speed_mm_s:
        return 0
    rw_mm_s = (omega_mrad_s * radius_mm + 500) // 1000
    diff = sat_range(v_mm_s - rw_mm_s, 0, v_mm_s)
    lam = (diff << Q15_FRAC_BITS) // v_mm_s
    return Q15_MAX if lam > Q15_MAX else lam


#: The quarter car's adaptive slip target (``slip_target="adaptive"``): the votes a change of
#: class takes, and the friction windows that vote nothing once λ_d has reached its class's
#: target. Its friction estimate (:mod:`abs_ecu.friction`) is low-passed, so right after λ_d
#: moved it still reads the old working point and, on cobblestone, points to wet asphalt
#: (the four-wheel car votes with its per-wheel torque-balance estimate and its own calibration).
QUARTER_CAR_SLIP_TARGET_VOTES = 3
QUARTER_CAR_SLIP_TARGET_SETTLE_WINDOWS = 10
#: The quarter car's largest move of λ_d [Q15 per ms]: 0.1 → 0.31 (cobblestone) in 70 ms. With
#: the settle windows a faster ramp costs no wrong vote; twice this, the regulators lag it.
QUARTER_CAR_SLIP_TARGET_RATE_Q15_PER_MS = 100


@dataclass(frozen=True, slots=True)
class CoreOutputs:
    """What one tick produces (integers and int enums only).

    Attributes
    ----------
    torque_dnm : int within [0, min(T_max, demand)] [0.1 N·m]
        Brake torque command (the BrakeTorqueCmd TorqueRequest).
    abs_active : int, 0 or 1
        1 only in ACTIVE.
    state : AbsState
    fault_code : FaultCode
    surface_class : int within [0, 4]
        DBC SurfaceClass of the friction estimate (0 = UNKNOWN).
    slip_q15 : int, Q15
        Slip the ECU computed this tick.
    z0_q15 : int, Q15
        Zero in use (0 for variants without a compensator).
    friction_q14 : int, Q14
        Friction estimate μ̂ (0 until valid).
    counters : ErrorCounters
        A snapshot of the error counters.
    """

    torque_dnm: int
    abs_active: int
    state: AbsState
    fault_code: FaultCode
    surface_class: int
    slip_q15: int
    z0_q15: int
    friction_q14: int
    counters: ErrorCounters


class EcuCore:
    """The ABS firmware core (see the module docstring).

    Parameters
    ----------
    calibration : Calibration or None
        The packaged calibration by default.
    tick_us : int > 0 [µs]
        Control tick; must equal the plant's (``abs-ecu --tick-ms``).
    controller : str or SlipController
        A variant name of :data:`abs_ecu.variants.CONTROLLERS` or a ready instance.
    settings : ControllerSettings or mapping of str to int or None
        With a variant name: its settings, or overrides of the calibration's section for it
        (:func:`abs_ecu.variants.controller_settings`), e.g. ``{"z0_q15": 29491}`` for
        ``flc-vzlc-fixed``.
    slip_target : {"fixed", "adaptive"}
        The calibration's λ_d (default), or λ_d chosen from the road (module docstring).

    Raises
    ------
    ConfigurationError
        ``tick_us <= 0``, settings given with a ready controller instance, or an unknown
        slip-target mode.
    UnknownControllerError, SettingsError
        From :func:`abs_ecu.variants.make_controller`.
    """

    #: The vehicle this core is written for (its channel set, :mod:`abs_ecu.channel_sets`).
    vehicle: ClassVar[str] = "quarter-car"

    def __init__(
        self,
        calibration: Calibration | None = None,
        tick_us: int = 1000,
        controller: str | SlipController[Any] = "flc-vzlc",
        settings: ControllerSettings | Mapping[str, int] | None = None,
        slip_target: str = FIXED,
    ) -> None:
        cal = calibration if calibration is not None else default_calibration()
        if slip_target not in SLIP_TARGET_MODES:
            raise ConfigurationError(f"Expected a slip target among "
                                     f"{', '.join(SLIP_TARGET_MODES)}, but got {slip_target!r}.")
        if tick_us <= 0:
            raise ConfigurationError(f"Expected tick_us > 0, but got {tick_us}.")
        if settings is not None and not isinstance(controller, str):
            raise ConfigurationError("Expected settings only with a controller name; a ready "
                                     "controller brings its own.")
        self.calibration = cal
        self.tick_us = tick_us
        self.supervisor = InputSupervisor(cal, tick_us)
        self.modes = AbsModeMachine(cal.low_speed_off_mm_s, self.supervisor.recovery_ticks)
        self.friction = FrictionEstimator(cal, tick_us)
        self.first_build = FirstBuild(cal, tick_us)
        self.controller: SlipController[Any] = (
            make_controller(controller, cal, tick_us, settings)
            if isinstance(controller, str)
            else controller
        )
        #: The adaptive slip target's selector (None: the calibration's λ_d, fixed).
        self.slip_target: SlipTargetSelector | None = None
        if slip_target == ADAPTIVE:
            # Imported here: the four-wheel calibration holds the surface classes' curves, and
            # the fixed core (the paper's) never needs it.
            from abs_ecu.four_wheel_calibration import default_four_wheel_calibration

            fw = default_four_wheel_calibration()
            self.slip_target = SlipTargetSelector(
                fw.surface_classes(), cal.slip_target_q15,
                max(1, QUARTER_CAR_SLIP_TARGET_RATE_Q15_PER_MS * tick_us // 1000),
                QUARTER_CAR_SLIP_TARGET_VOTES, adaptive=True,
                settle_windows=QUARTER_CAR_SLIP_TARGET_SETTLE_WINDOWS)
            self._slip_target_band_q15 = fw.wheel_friction_band_q15
        self.ticks = 0
        self._outputs = self._make_outputs(0, 0, 0)

    # -- inputs ----------------------------------------------------------------------------

    def pedal(self, sample: PedalSample) -> None:
        """Take a DriverBrakeDemand frame (between ticks; it acts from the next tick)."""
        self.supervisor.pedal_sample(sample)

    def step(self, sample: WheelSpeedSample) -> CoreOutputs:
        """One control tick, driven by a WheelSpeed frame (valid or not).

        Returns
        -------
        CoreOutputs
            Its torque answers this frame.
        """
        sup = self.supervisor
        cal = self.calibration
        accepted = sup.wheel_sample(sample)
        sup.tick(accepted)
        self.ticks += 1
        v = sup.v_mm_s
        lam = slip_q15(sup.omega_mrad_s, v, cal.wheel_radius_mm, cal.slip_min_speed_mm_s)
        self._transition(v)
        demand = sup.pedal_demand_dnm
        limit = sat_range(demand, 0, cal.torque_max_dnm)
        if self.modes.state is AbsState.ACTIVE:
            selector = self.slip_target
            fed = lam
            if selector is None:
                self.friction.step(v, lam)
            else:
                target = selector.step()
                fed = shift_slip_q15(lam, target, cal.slip_target_q15)
                self.friction.step(v, fed)
                estimate = self.friction.estimate
                # A window votes only with the tyre at its working point (as the four-wheel
                # car's torque balance does): in a transient μ̂ lags the slip.
                if (self.friction.state.window_tick == 0 and estimate.valid
                        and abs(lam - target) <= self._slip_target_band_q15):
                    selector.observe(estimate.mu_q14, lam)
            # The first build and the regulator see the slip relative to λ_d (``fed``: the
            # slip itself with the fixed target).
            if self.first_build.running() and self.controller.uses_first_build:
                torque = self.first_build.step(fed, v, limit)
                if not self.first_build.running():
                    self.controller.start_from(limit, torque)
            else:
                torque = sat_range(self.controller.step(ControlInputs(
                    fed, v, limit, self.friction.estimate)), 0, limit)
                if self.controller.uses_first_build:
                    self.first_build.track(fed, torque)
                    if fed >= cal.first_build_rearm_slip_q15:
                        self.first_build.rearm()
            # Belt and braces: whatever a variant does, the window holds.
            torque = sat_range(torque, 0, limit)
            active = 1
        else:
            torque, active = limit, 0
        self._outputs = self._make_outputs(torque, active, lam)
        return self._outputs

    def watchdog(self) -> CoreOutputs:
        """The node's watchdog expired: no WheelSpeed frame for its timeout.

        Returns
        -------
        CoreOutputs
            Status after the timeout (FAULT once a first frame had been seen). There is no
            frame to answer, so the torque is informative only.
        """
        if self.supervisor.wheel_timeout():
            self._transition(self.supervisor.v_mm_s)
        limit = sat_range(self.supervisor.pedal_demand_dnm, 0, self.calibration.torque_max_dnm)
        self._outputs = self._make_outputs(limit, 0, self._outputs.slip_q15)
        return self._outputs

    # -- internals -------------------------------------------------------------------------

    def _transition(self, v_mm_s: int) -> None:
        sup = self.supervisor
        braking = sup.pedal_applied == 1 and sup.pedal_demand_dnm > 0
        before, after = self.modes.update(
            ModeInputs(
                qualified_fault=sup.qualified_fault(),
                braking=braking,
                v_mm_s=v_mm_s,
                inputs_valid_ticks=sup.inputs_valid_ticks,
            )
        )
        if after is before:
            return
        if after is AbsState.FAULT:
            c = sup.counters
            c.fault_entries = sat_inc8(c.fault_entries)
        elif before is AbsState.FAULT:
            sup.clear_qualification()
        if after is AbsState.ACTIVE:
            limit = sat_range(sup.pedal_demand_dnm, 0, self.calibration.torque_max_dnm)
            self.controller.reset(limit)
            self.friction.reset(v_mm_s)
            if self.slip_target is not None:
                self.slip_target.reset()
            self.first_build.reset()

    def _make_outputs(self, torque_dnm: int, abs_active: int, lam_q15: int) -> CoreOutputs:
        c = self.supervisor.counters
        snapshot = ErrorCounters(
            c.wheel_speed_crc, c.wheel_speed_counter, c.wheel_speed_length,
            c.wheel_speed_timeouts, c.wheel_speed_implausible, c.pedal_errors,
            c.pedal_timeouts, c.fault_entries, c.total,
        )
        estimate = self.friction.estimate
        return CoreOutputs(
            torque_dnm=torque_dnm,
            abs_active=abs_active,
            state=self.modes.state,
            fault_code=self.modes.fault_code,
            surface_class=estimate.surface_class,
            slip_q15=lam_q15,
            z0_q15=self.controller.z0_in_use_q15,
            friction_q14=estimate.mu_q14,
            counters=snapshot,
        )

    @property
    def outputs(self) -> CoreOutputs:
        """The latest outputs."""
        return self._outputs

    @property
    def fault_code(self) -> FaultCode:
        return FaultCode(self.modes.fault_code)

    def snapshot(self) -> dict[str, int]:
        """Every state field as an int, named as the C firmware's (:mod:`abs_ecu.snapshot`)."""
        return core_snapshot(self)

    def state_c_size_bytes(self) -> dict[str, int]:
        """Bytes of each part's state as an MCU would hold it (C struct widths, no padding)."""
        return {
            "controller": self.controller.state_c_size_bytes,
            "friction_estimate": FrictionEstimatorState.C_SIZE_BYTES,
            "first_build": FirstBuildState.C_SIZE_BYTES,
            "supervision": SupervisorState.C_SIZE_BYTES,
            "mode": ModeState.C_SIZE_BYTES,
        }
