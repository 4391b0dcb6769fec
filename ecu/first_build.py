"""The first torque build of an ABS cycle: bring the slip to λ_d fast, then hand over bumplessly.

Why a phase of its own: the regulators (fuzzy PI with lag, PID, bang-bang) are tuned to hold the
slip at λ_d on every surface, and gains slow enough for snow (a tyre past its peak at λ_d) take
0.3–0.45 s to build the 1600 N·m dry asphalt needs. Production ABS does not ask one linear law
to do the first build either (Bosch's cycle: build, hold at a wheel-deceleration threshold,
dump past a slip threshold, then regulate). The problem here is the brake's 14.3 ms dead time
and 14.3 ms lag: whatever the ECU commands acts 20–30 ms later, so a build that waits for the
wheel to say "enough" has already overfilled the pipeline.

So the first build predicts where the slip would end if the torque were held from now on at the
value that keeps the slip where it is, and commands what brings that end point to λ_d. It uses
only what the ECU measures or knows of its own vehicle, never the surface:

* **The brake's pipeline** from the ECU's own commands: a model of dead time (four first-order
  stages of D/4 each: fewer put the predicted slip's timing off enough to make the approach
  ring on snow and wet asphalt) and lag (one stage of τ), :data:`MODEL_STAGES` states. A first-order
  stage preserves area: held at a final value u, its output's integral above u is
  τ·(state − u). So the torque still to come above any level is known exactly in area, and
  only roughly in timing.
* **The wheel's torque balance**: the torque beyond what holds the slip goes into spinning the
  wheel down relative to the car, E = (J·v/r)·dλ/dt (wheel inertia J, radius r: vehicle data).
  With the modelled applied torque T_a, the *hold torque* at this slip is T_eq = T_a − E, on
  any surface, without knowing its friction. It is floored at the calibration's pre-fill
  (90 % of what the slipperiest road takes at λ_d): until the brake's dead time has passed the
  wheel says nothing, and the floor is what the ECU knows every road holds.
* **The end slip**: held at T_eq from now on, the pending torque area above T_eq turns into
  slip at (r/(J·v)) per N·m·s (exact for a flat tyre, conservative for a rising one)::

      λ_end = λ + (Σ τ_i)·dλ/dt + Σ_{dead-time stages} τ_i·(m_i − m_lag)·r/(J·v)

* **The command** u = T_eq + S + (J·v/r)·(λ_d − λ_end)/T_h, where T_h
  (``first_build_approach_ms``) sets how fast the end point approaches λ_d (for the model and a
  flat tyre, dλ_end/dt = (λ_d − λ_end)/T_h exactly, whatever the delay), and S =
  s·(T_eq/λ)·(λ_d − λ) (λ ≥ ``first_build_secant_min_slip_q15``, s =
  ``first_build_secant_share_q8``) is the extra steady torque a *rising* tyre needs for the slip
  still missing, guessed from the secant of the tyre curve measured so far. S vanishes at λ_d,
  so on a flat tyre (snow) it only speeds the approach.

The phase ends when the slip and its predicted end both lie within
``first_build_exit_band_q15`` of λ_d, or after ``first_build_max_ms``; the regulator then
starts from the torque of the last tick (:meth:`SlipController.start_from`), so the command has
no step. While the regulator runs, the model and the slip rate keep tracking
(:meth:`FirstBuild.track`), and a slip beyond ``first_build_rearm_slip_q15`` (the road's
friction dropped under the wheel: the regulators, tuned to hold, dump far too slowly to save
it) runs the phase again (:meth:`FirstBuild.rearm`): Bosch's dump, by the same law.
``first_build_max_ms = 0`` switches the phase off.

State (:attr:`FirstBuildState.C_SIZE_BYTES`): the tick count, five uint16 model stages, the
previous slip and the filtered slip rate.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from abs_ecu.calibration import Calibration
from abs_ecu.controller_interface import ControlInputs
from abs_ecu.intmath import div_round
from abs_ecu.policies import EntryPolicy
from abs_ecu.q15 import Q15_FRAC_BITS, rshift_round, sat_range, ssat16
from abs_ecu.slip_target import shift_slip_q15
from abs_ecu.snapshot import state_fields

if TYPE_CHECKING:
    from abs_ecu.core import EcuCore
    from abs_ecu.friction import FrictionEstimate

DEAD_TIME_STAGES = 4
"""First-order stages the brake model's dead time is split into (D/n each)."""
MODEL_STAGES = DEAD_TIME_STAGES + 1
"""Stages of the brake model: the dead time's, then the lag τ."""
RATE_GUARD_BITS = 4
"""Fraction bits the slip rate keeps below the Q15 LSB per tick."""
FIRST_BUILD_DONE = 0xFFFF
"""``ticks`` value that marks the phase as over for this ABS cycle."""


def model_alpha_q15(tau_us: int, tick_us: int) -> int:
    """Coefficient α of a first-order stage y += α·(x − y) with time constant τ, Q15.

    Backward Euler, α = tick/(τ + tick): its step response's area above the final value is
    exactly τ per unit step, the property the end-slip prediction rests on. τ = 0: α = 1.
    """
    return ((tick_us << Q15_FRAC_BITS) + (tau_us + tick_us) // 2) // (tau_us + tick_us)


@dataclass(slots=True)
class FirstBuildState:
    """State of the first build, as the MCU holds it.

    Attributes
    ----------
    ticks : uint16
        Ticks in the phase; :data:`FIRST_BUILD_DONE` once it has handed over.
    model_dnm : list of MODEL_STAGES uint16 [0.1 N·m]
        The brake model's stages (dead time D/4 × 4, lag τ); the last is the modelled
        applied torque.
    slip_prev_q15 : int16, Q15
        Slip of the previous tick.
    slip_rate_q19 : int16, Q15 per tick with RATE_GUARD_BITS guard bits
        Low-passed slip rate.
    """

    ticks: int = FIRST_BUILD_DONE
    model_dnm: list[int] = field(default_factory=lambda: [0] * MODEL_STAGES)
    slip_prev_q15: int = 0
    slip_rate_q19: int = 0

    C_SIZE_BYTES = 2 + 2 * MODEL_STAGES + 2 + 2
    """Bytes as a C struct of the widths above (16)."""


class FirstBuild:
    """The first-build phase (see the module docstring).

    Parameters
    ----------
    calibration : Calibration
        ``first_build_*``, ``brake_dead_time_us``, ``brake_time_constant_us``,
        ``wheel_inertia_g_m2``, ``wheel_radius_mm``, ``slip_target_q15``, ``torque_max_dnm``.
    tick_us : int > 0 [µs]
    """

    def __init__(self, calibration: Calibration, tick_us: int) -> None:
        cal = calibration
        self.calibration = cal
        self.tick_us = tick_us
        part_us = cal.brake_dead_time_us // DEAD_TIME_STAGES
        last_us = cal.brake_dead_time_us - part_us * (DEAD_TIME_STAGES - 1)
        #: Time constants of the model's stages [µs] and their coefficients (Q15).
        self.stage_tau_us = (*([part_us] * (DEAD_TIME_STAGES - 1)), last_us,
                             cal.brake_time_constant_us)
        self.stage_alpha_q15 = tuple(model_alpha_q15(t, tick_us) for t in self.stage_tau_us)
        #: The whole pipeline's time constant in ticks ×2^4 (the slip-rate term of λ_end).
        self.pipeline_ticks_q4 = (sum(self.stage_tau_us) << 4) // tick_us
        #: Time-out in ticks (0: phase off), below the DONE marker so it fits the uint16.
        self.max_ticks = min(FIRST_BUILD_DONE - 1, cal.ticks(cal.first_build_max_ms * 1000,
                                                             tick_us)) \
            if cal.first_build_max_ms > 0 else 0
        self.state = FirstBuildState()

    @property
    def enabled(self) -> bool:
        """False when the calibration switches the phase off (``first_build_max_ms = 0``)."""
        return self.max_ticks > 0

    def running(self) -> bool:
        """True while the phase runs (from entry into ACTIVE until it hands over)."""
        return self.state.ticks != FIRST_BUILD_DONE

    def reset(self) -> None:
        """Entry into ACTIVE: the brake is taken as released (the model at 0)."""
        s = self.state
        s.ticks = 0 if self.enabled else FIRST_BUILD_DONE
        for i in range(MODEL_STAGES):
            s.model_dnm[i] = 0
        s.slip_prev_q15 = 0
        s.slip_rate_q19 = 0

    def inertia_dnm_s(self, v_mm_s: int) -> int:
        """K = J·v/r in 0.1 N·m·s per unit slip (≥ 1): the torque a slip rate of 1/s takes.

        Notes
        -----
        Scaling and overflow: J [g·m²] (≤ 2¹⁶) × v (≤ 10⁵ mm/s) < 2³³: int64, over 100·r [mm];
        the quotient ≤ 2²⁴ (int32).
        """
        cal = self.calibration
        return max(1, (cal.wheel_inertia_g_m2 * max(0, v_mm_s)) // (100 * cal.wheel_radius_mm))

    def step(self, slip_q15: int, v_mm_s: int, limit_dnm: int) -> int:
        """One tick of the phase → torque [0.1 N·m] within [0, min(T_max, limit_dnm)].

        Ends the phase (:meth:`running` False afterwards) when the slip and its predicted end are
        within the exit band of λ_d, or at the time-out; the caller then hands the returned
        torque to the regulator.

        Notes
        -----
        Scaling and overflow: slip rate: a one-tick difference (|·| < 2¹⁵) << 4, low-passed by
        rshift_round, saturated to int16. K·rate·10⁶: 2²⁴ × 2¹⁵ × 2²⁰ < 2⁵⁹ in int64, over
        tick·2¹⁹. The pending area τ (< 2¹⁷ µs) × Δm (< 2¹⁶) × 4 stages × 2¹⁵ < 2⁵⁰ in int64,
        over K·10⁶. λ_end and the errors are saturated to int16. The approach term
        K·Δλ·10⁶ < 2²⁴·2¹⁵·2²⁰ in int64 over T_h·2¹⁵; the secant term share (< 2¹⁰) × T_eq
        (< 2¹⁷) × Δλ (< 2¹⁵) < 2⁴² over λ·2⁸. The sum is clamped to the window before it is
        stored (uint16) and fed to the model.
        """
        cal = self.calibration
        s = self.state
        limit = sat_range(limit_dnm, 0, cal.torque_max_dnm)
        lam = slip_q15
        self._rate_step(lam, first=s.ticks == 0)
        rate = s.slip_rate_q19
        k_dnm_s = self.inertia_dnm_s(v_mm_s)
        m_c = s.model_dnm[MODEL_STAGES - 1]
        # Torque going into the wheel's spin-down, and the torque that would hold this slip.
        spin_dnm = div_round(k_dnm_s * rate * 1_000_000,
                             self.tick_us << (Q15_FRAC_BITS + RATE_GUARD_BITS))
        # Floored at the pre-fill: by its calibration a torque every road takes at λ_d (90 % of
        # the slipperiest's), known before the wheel has said anything.
        hold_dnm = max(m_c - spin_dnm, cal.prefill_dnm)
        area = 0
        for i in range(DEAD_TIME_STAGES):
            area += self.stage_tau_us[i] * (s.model_dnm[i] - m_c)
        pending_q15 = div_round(area << Q15_FRAC_BITS, k_dnm_s * 1_000_000)
        end_q15 = ssat16(lam + rshift_round(self.pipeline_ticks_q4 * rate,
                                            4 + RATE_GUARD_BITS) + pending_q15)
        target = cal.slip_target_q15
        approach_dnm = div_round(k_dnm_s * (target - end_q15) * 1_000_000,
                                 (cal.first_build_approach_ms * 1000) << Q15_FRAC_BITS)
        secant_dnm = 0
        if cal.first_build_secant_min_slip_q15 <= lam < target and hold_dnm > 0:
            secant_dnm = div_round(cal.first_build_secant_share_q8 * hold_dnm * (target - lam),
                                   lam << 8)
        torque = sat_range(hold_dnm + secant_dnm + approach_dnm, 0, limit)
        self._model_step(torque)
        s.ticks += 1
        band = cal.first_build_exit_band_q15
        if (abs(lam - target) <= band and abs(end_q15 - target) <= band) \
                or s.ticks >= self.max_ticks:
            s.ticks = FIRST_BUILD_DONE
        return torque

    def track(self, slip_q15: int, torque_dnm: int) -> None:
        """A tick of the regulated phase: keep the slip rate and the brake model current.

        So that a re-entry (:meth:`rearm`) predicts from the brake's real state, the model
        follows the regulator's commands (``torque_dnm``, already inside the window) and the
        slip-rate filter the slip, as during the phase.
        """
        self._rate_step(slip_q15, first=False)
        self._model_step(torque_dnm)

    def rearm(self) -> None:
        """Run the phase again from the next tick (the regulated slip ran away: a μ drop).

        Bosch's cycle dumps pressure once the slip passes a threshold; here the phase's own
        law does it: with the slip beyond λ_d its end slip lies beyond λ_d too, so it commands
        the hold torque less the approach term, down to 0, and then builds to the new road's
        hold torque and hands over again. The model and the slip rate carry on (``ticks`` = 1:
        the rate's history is valid). No effect when the phase is switched off.
        """
        if self.enabled:
            self.state.ticks = 1

    def _rate_step(self, slip_q15: int, first: bool) -> None:
        """Low-pass the one-tick slip difference (0 on the first tick of an ABS cycle)."""
        s = self.state
        raw_q19 = 0 if first else (slip_q15 - s.slip_prev_q15) << RATE_GUARD_BITS
        s.slip_prev_q15 = slip_q15
        s.slip_rate_q19 = ssat16(s.slip_rate_q19 + rshift_round(
            raw_q19 - s.slip_rate_q19, self.calibration.first_build_rate_shift))

    def _model_step(self, torque_dnm: int) -> None:
        """Advance the brake model by one tick with this tick's command.

        Notes
        -----
        Scaling and overflow: each stage y += round((x − y)·α / 2¹⁵): |x − y| ≤ 40000 < 2¹⁶
        × α ≤ 2¹⁵ < 2³¹ in int32; y stays between its old value and x (uint16).
        """
        s = self.state
        x = torque_dnm
        for i in range(MODEL_STAGES):
            y = s.model_dnm[i]
            y += rshift_round((x - y) * self.stage_alpha_q15[i], Q15_FRAC_BITS)
            s.model_dnm[i] = y
            x = y


class FirstBuildEntry(EntryPolicy):
    """The quarter car's entry policy: each channel's first build, then its controller.

    Every controller that declares ``uses_first_build`` (all but bang-bang) gets the same
    first build (module docstring): it ends by starting the controller from its last torque
    (:meth:`~abs_ecu.controller_interface.SlipController.start_from`), so the command has no
    step; while the controller runs, the build keeps tracking and rearms on a slip beyond
    ``first_build_rearm_slip_q15``. The channel is under slip control from the entry into
    ACTIVE on.

    Parameters
    ----------
    calibration : Calibration
    tick_us : int > 0 [µs]
    channels : int >= 1
    """

    c_member = "first_build"

    def __init__(self, calibration: Calibration, tick_us: int, channels: int) -> None:
        self.builds = [FirstBuild(calibration, tick_us) for _ in range(channels)]
        self.state_c_size_bytes = channels * FirstBuildState.C_SIZE_BYTES
        self.default_q15 = calibration.slip_target_q15
        self.rearm_slip_q15 = calibration.first_build_rearm_slip_q15

    def snapshot(self, prefix: str) -> dict[str, int]:
        out: dict[str, int] = {}
        for c, build in enumerate(self.builds):
            out.update(state_fields(f"{prefix[:-1]}[{c}].", build.state))
        return out

    def reset(self, core: EcuCore, limits: list[int]) -> None:
        for c, build in enumerate(self.builds):
            core.controllers[c].reset(limits[core.channels[c][0]])
            build.reset()

    def step(self, core: EcuCore, channel: int, wheels: tuple[int, ...], slip_q15: int,
             target_q15: int, v_mm_s: int, limit_dnm: int,
             estimate: FrictionEstimate) -> tuple[int, bool]:
        # The first build and the regulator see the slip relative to λ_d.
        fed = shift_slip_q15(slip_q15, target_q15, self.default_q15)
        build = self.builds[channel]
        controller = core.controllers[channel]
        if build.running() and controller.uses_first_build:
            torque = build.step(fed, v_mm_s, limit_dnm)
            if not build.running():
                controller.start_from(limit_dnm, torque)
        else:
            torque = sat_range(controller.step(ControlInputs(fed, v_mm_s, limit_dnm, estimate)),
                               0, limit_dnm)
            if controller.uses_first_build:
                build.track(fed, torque)
                if fed >= self.rearm_slip_q15:
                    build.rearm()
        # Belt and braces: whatever a controller does, the window holds.
        return sat_range(torque, 0, limit_dnm), True

    def controlled(self, channel: int) -> bool:
        return True

    def entered(self, channel: int) -> bool:
        return not self.builds[channel].running()
