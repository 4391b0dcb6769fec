"""The adaptive slip target: λ_d per wheel from the road the firmware sees, on integers.

The paper's fixed λ_d = 0.1 lies below every surface's friction peak but dry asphalt's nearly at
it, and far below cobblestone's (λ* = 0.35), where it wastes 38 % of the grip. A production ABS
aims near each road's peak. The firmware cannot see the road, but it sees two things: the
friction μ̂ the tyre is using (from the deceleration, or per wheel from its torque balance) and
the slip it is using it at, λ_d itself while the controller holds it. The calibration knows the
friction curve of each surface class (Burckhardt's Table I, sampled offline into Q14 breakpoints
over λ) and the target λ_d of each class (near its peak). So:

* **classify**: the class whose curve passes nearest to the observed point (λ, μ̂), by
  |μ̂ − μ_c(λ)| at the operating slip, a piecewise-linear lookup per class
  (:func:`abs_ecu.intmath.pwl_interpolate`). At λ = 0.1 the classes lie 0.24–0.37 apart in μ;
  near the targets still 0.07 (wet against cobblestone at 0.135) or more.
* **debounce**: a new class is taken only when ``votes`` windows in a row voted for it (the first
  class of a stop is taken at once: there is none to defend); while λ_d is still ramping to its
  class's target a window votes nothing (the slip then sweeps along the curve, through where two
  classes' curves cross);
* **move**: λ_d moves to the class's target at most ``rate`` per tick, so the controller sees a
  ramp, not a step (a step in λ_d is a step in the slip error); before any class, and always in
  the ``fixed`` mode, λ_d is the calibration's default (0.1).

**Guarded by the friction it buys** (:class:`PeakGuard`, the four-wheel car's). The class
curves are one tyre's; a car on another tyre (Burckhardt's own law with its speed term, whose
peaks lie at other slips, and a relaxation length that makes μ̂ lag the slip) puts the observed
point between two classes' curves, and nearest-class then picks a class whose target lies past
this tyre's peak (wet asphalt read as cobblestone: λ_d = 0.31 where the peak is near 0.12) or
far below it, and flips between two classes every cycle. A production ABS does not trust a
surface table that far: it looks for the slip where the tyre's force stops rising (the
optimum-search ABS of Drakunov, Özgüner, Dix and Ashrafi, IEEE Trans. Control Syst. Technol.
3(1), 1995; the friction-slope estimate of "Adaptive optimal slip ratio estimator for effective
braking on a non-uniform condition road", Automatika 60(4), 2019). So, with the guard:

* **trial**: a class change is on trial; once its ramp is done, ``trial_windows`` counted
  windows later, its μ̂ is compared with the μ̂ the old class held when the change was voted.
  A change that lost more than ``margin`` (but less than ``road_change``: a μ-jump to a
  slipperier road loses more, and its change stands) is reverted and the tried class banned
  (votes for it count as votes for the class in force) until the channel restarts;
* **ceiling**: each tick under control the wheel's torque balance (:mod:`abs_ecu.wheel_friction`)
  gives μ at its slip; the largest of the cycle, and its slip, are kept. A dump (the wheel ran
  away past λ_d, :mod:`abs_ecu.pass_through`) proves λ_d lies past the road's peak: a change on
  trial is reverted, and λ_d is capped at the slip of the cycle's largest μ (at least
  ``floor``) for the rest of the stop, through restarts of the channel, until the wheel shows a
  μ ``lift`` above the one the cap was learned at (a grippier road).

The controllers (:mod:`abs_ecu.controller` and the others) regulate the slip to the
calibration's λ_d; they are not changed. The core hands them the slip relative to the adaptive
target instead (:func:`shift_slip_q15`): λ_c = λ − (λ_d − λ_d,cal), so their error
λ_d,cal − λ_c is exactly λ_d − λ. Where the shifted slip would fall below 0 it is held at 0:
the error saturates at λ_d,cal (0.1), which the fuzzy PI's table already reads as full scale
(K_e ≥ 10 maps |E| ≥ 0.1 onto its edge), so only a PID sees a smaller error there.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from abs_ecu.errors import ConfigurationError
from abs_ecu.intmath import pwl_interpolate
from abs_ecu.policies import SlipTargetObserver
from abs_ecu.q15 import Q15_MAX, sat_range

if TYPE_CHECKING:
    from abs_ecu.core import EcuCore

#: Slip-target modes (``--slip-target``).
FIXED = "fixed"
ADAPTIVE = "adaptive"
SLIP_TARGET_MODES = (FIXED, ADAPTIVE)

CLASS_UNKNOWN = 0
"""No class yet (the DBC's SurfaceClass UNKNOWN)."""


@dataclass(frozen=True, slots=True)
class SurfaceCurve:
    """One surface class as the firmware knows it (generated offline).

    Attributes
    ----------
    curve : tuple of (slip_q15, mu_q14)
        μ(λ) breakpoints, λ strictly increasing.
    target_q15 : int, Q15
        The class's slip target.
    """

    curve: tuple[tuple[int, int], ...]
    target_q15: int


def shift_slip_q15(slip_q15: int, target_q15: int, calibrated_target_q15: int) -> int:
    """The slip a controller tuned for λ_d,cal sees when the target is λ_d (module docstring).

    Parameters
    ----------
    slip_q15 : int within [0, Q15_MAX], Q15
    target_q15, calibrated_target_q15 : int within [1, Q15_MAX], Q15

    Returns
    -------
    int within [0, Q15_MAX], Q15
        λ − λ_d + λ_d,cal, saturated.

    Notes
    -----
    Scaling and overflow: three Q15 values, |sum| < 2¹⁷ in int32; saturated to [0, Q15_MAX].
    """
    return sat_range(slip_q15 - target_q15 + calibrated_target_q15, 0, Q15_MAX)


def nearest_class(mu_q14: int, slip_q15: int, classes: Sequence[SurfaceCurve]) -> int:
    """The class (1-based) whose μ(λ) at ``slip_q15`` is nearest ``mu_q14``; ties: the lower.

    Notes
    -----
    Scaling and overflow: each lookup is :func:`pwl_interpolate` over Q15 × Q14 spans (< 2³⁰,
    int32); the distances are differences of Q14 values (17 bits).
    """
    best = 1
    best_distance = -1
    for index, surface in enumerate(classes):
        distance = abs(mu_q14 - pwl_interpolate(slip_q15, surface.curve)[0])
        if best_distance < 0 or distance < best_distance:
            best, best_distance = index + 1, distance
    return best


@dataclass(frozen=True, slots=True)
class PeakGuard:
    """The constants of the peak guard (module docstring, "Guarded by the friction it buys").

    Attributes
    ----------
    trial_windows : int within [1, 255]
        Counted windows after a class change's ramp before the change is judged.
    margin_q14 : int >= 0, Q14
        A change that loses more friction than this is reverted.
    lift_q14 : int >= 0, Q14
        A tick's friction this far above the one the ceiling was learned at lifts the ceiling
        (a grippier road).
    floor_q15 : int within [1, Q15_MAX], Q15
        The lowest ceiling.
    road_change_q14 : int >= 0, Q14
        A change that loses more than this is the road's (a μ-jump to a slipperier one), not
        a wrong guess, and stands.
    rise_q14 : int >= 0, Q14
        A window whose μ̂ rose by more than this since the last window, and still lies below the
        class in force's curve, votes nothing: the estimate is catching up after a jump to a
        grippier road, and on its way up it passes the curves of the classes between (snow →
        dry asphalt voted cobblestone at μ̂ 0.60 and 0.72, and its target of 0.31 ran the
        wheels past dry asphalt's peak into a lock).
    """

    trial_windows: int
    margin_q14: int
    lift_q14: int
    floor_q15: int
    road_change_q14: int
    rise_q14: int


@dataclass(slots=True)
class SlipTargetState:
    """One wheel's slip-target selector state, as the MCU holds it.

    Attributes
    ----------
    surface_class : uint8
        The class in force (0 = none yet).
    candidate : uint8
        A class that voted against it.
    votes : uint8
        Consecutive windows the candidate won.
    target_q15 : int16, Q15
        λ_d in use.
    settle : uint8
        Windows still to pass, after λ_d reached its class's target, before one votes.
    """

    surface_class: int = CLASS_UNKNOWN
    candidate: int = CLASS_UNKNOWN
    votes: int = 0
    target_q15: int = 0
    settle: int = 0
    peak_mu_q14: int = 0
    peak_slip_q15: int = 0
    ceiling_q15: int = Q15_MAX
    ceiling_mu_q14: int = 0
    prior_class: int = CLASS_UNKNOWN
    prior_mu_q14: int = 0
    trial: int = 0
    banned: int = CLASS_UNKNOWN
    last_mu_q14: int = 0
    tick_mu_q14: int = 0

    C_SIZE_BYTES = 1 + 1 + 1 + 2 + 1 + 2 + 2 + 2 + 2 + 1 + 2 + 1 + 1 + 2 + 2


class SlipTargetSelector:
    """Chooses one wheel's λ_d (module docstring).

    Parameters
    ----------
    classes : sequence of SurfaceCurve
        One per surface class, in the DBC's SurfaceClass order (1..n).
    default_q15 : int within [1, Q15_MAX], Q15
        λ_d before any class, and always when not adaptive.
    rate_q15_per_tick : int >= 1, Q15
        Largest change of λ_d per tick.
    votes_needed : int >= 1
    adaptive : bool
        False: λ_d stays at the default (the class is still tracked and published).
    settle_windows : int within [0, 255]
        Windows that vote nothing once λ_d has reached its class's target (0: none): a friction
        estimate behind a low-pass is still catching up with the new working point then.

    Raises
    ------
    ConfigurationError
        An empty class table, a default or rate out of range.
    """

    def __init__(self, classes: Sequence[SurfaceCurve], default_q15: int,
                 rate_q15_per_tick: int, votes_needed: int, adaptive: bool,
                 settle_windows: int = 0, guard: PeakGuard | None = None) -> None:
        if adaptive and not classes:
            raise ConfigurationError("Expected at least one surface class for an adaptive "
                                     "target, but got none.")
        if not 1 <= default_q15 <= Q15_MAX or rate_q15_per_tick < 1 or votes_needed < 1:
            raise ConfigurationError(
                f"Expected a default slip target within [1, {Q15_MAX}], a rate >= 1 and votes "
                f">= 1, but got {default_q15}, {rate_q15_per_tick}, {votes_needed}.")
        if guard is not None and not (1 <= guard.trial_windows <= 0xFF
                                      and 1 <= guard.floor_q15 <= Q15_MAX):
            raise ConfigurationError(f"Expected guard trial windows within [1, 255] and a floor "
                                     f"within [1, {Q15_MAX}], but got {guard.trial_windows}, "
                                     f"{guard.floor_q15}.")
        if not 0 <= settle_windows <= 0xFF:
            raise ConfigurationError(f"Expected settle windows within [0, 255], but got "
                                     f"{settle_windows}.")
        self.classes = tuple(classes)
        self.default_q15 = default_q15
        self.rate_q15_per_tick = rate_q15_per_tick
        self.votes_needed = votes_needed
        self.adaptive = adaptive
        self.settle_windows = settle_windows
        self.guard = guard
        self.state = SlipTargetState(target_q15=default_q15)

    @property
    def target_q15(self) -> int:
        """λ_d in use, Q15."""
        return self.state.target_q15

    @property
    def surface_class(self) -> int:
        return self.state.surface_class

    def reset(self) -> None:
        """A new stop: no class, λ_d at the default."""
        s = self.state
        s.surface_class = CLASS_UNKNOWN
        s.candidate = CLASS_UNKNOWN
        s.votes = 0
        s.target_q15 = self.default_q15
        s.settle = 0
        s.ceiling_q15 = Q15_MAX
        s.ceiling_mu_q14 = 0
        s.peak_mu_q14 = 0
        s.peak_slip_q15 = 0
        s.prior_class = CLASS_UNKNOWN
        s.prior_mu_q14 = 0
        s.trial = 0
        s.banned = CLASS_UNKNOWN
        s.last_mu_q14 = 0
        s.tick_mu_q14 = 0

    def _revert(self) -> None:
        """The class change on trial lost friction: back to the class before, the tried one
        banned until the channel restarts."""
        s = self.state
        s.banned = s.surface_class
        s.surface_class = s.prior_class
        s.candidate = CLASS_UNKNOWN
        s.votes = 0
        s.trial = 0

    def restart(self) -> None:
        """The channel went back to the pass-through (a grippier road): as :meth:`reset`, but
        the ceiling stays (a wheel that dumped goes back to the pass-through too, and its next
        entry must not climb past the peak it found)."""
        s = self.state
        ceiling, ceiling_mu = s.ceiling_q15, s.ceiling_mu_q14
        self.reset()
        s.ceiling_q15, s.ceiling_mu_q14 = ceiling, ceiling_mu

    def note_friction(self, mu_q14: int, slip_q15: int) -> None:
        """One tick's torque-balance μ at the wheel's slip, its channel under control: kept (the
        entry policy's exit reads it), the largest since the cycle started, and the slip it came
        at (the guard's peak); a μ well above the ceiling's lifts the ceiling."""
        s = self.state
        if self.guard is None:
            return
        s.tick_mu_q14 = mu_q14
        if mu_q14 > s.peak_mu_q14:
            s.peak_mu_q14 = mu_q14
            s.peak_slip_q15 = slip_q15
        if s.ceiling_q15 < Q15_MAX and mu_q14 > s.ceiling_mu_q14 + self.guard.lift_q14:
            s.ceiling_q15 = Q15_MAX

    def overshot(self) -> None:
        """A dump: the wheel ran away past λ_d, so λ_d lies past this road's peak. A class
        change on trial is reverted; λ_d is capped at the slip of the cycle's largest friction
        (at least the guard's floor)."""
        s = self.state
        guard = self.guard
        if guard is None or not self.adaptive:
            return
        if s.trial > 0:
            self._revert()
        if s.peak_mu_q14 == 0:
            return
        s.ceiling_q15 = max(guard.floor_q15, s.peak_slip_q15)
        s.ceiling_mu_q14 = s.peak_mu_q14
        s.peak_mu_q14 = 0
        s.peak_slip_q15 = 0

    def force_class(self, surface_class: int) -> None:
        """Take ``surface_class`` at once, and (adaptive) its target without the ramp.

        For the first cycle, before the wheel's controller starts: there is no controller yet
        for a step in λ_d to disturb (:mod:`abs_ecu.pass_through`).
        """
        s = self.state
        s.surface_class = surface_class
        s.candidate = CLASS_UNKNOWN
        s.votes = 0
        s.settle = 0
        s.peak_mu_q14 = 0
        s.peak_slip_q15 = 0
        s.trial = 0
        if self.adaptive:
            s.target_q15 = self._goal_q15()

    def _goal_q15(self) -> int:
        """The class's target, held at the ceiling; the default before any class."""
        s = self.state
        if not self.adaptive or s.surface_class == CLASS_UNKNOWN:
            return self.default_q15
        goal = self.classes[s.surface_class - 1].target_q15
        return goal if goal <= s.ceiling_q15 else s.ceiling_q15

    def _catching_up(self, mu_q14: int, last_mu_q14: int, slip_q15: int,
                     guard: PeakGuard) -> bool:
        """Whether this window's μ̂ is a filter still climbing toward the class in force.

        It rose by more than ``rise_q14`` since the last window (0: none since a reset) and lies
        below the class in force's curve at the slip. On its way up after a jump to a grippier
        road it passes the curves of the classes between; a climb above the class in force's
        curve is the road showing more grip than that class, and votes (a rear axle braked
        lightly after the jump climbs slowly from snow's class and must be let out of it).
        """
        s = self.state
        if s.surface_class == CLASS_UNKNOWN or last_mu_q14 <= 0:
            return False
        if mu_q14 - last_mu_q14 <= guard.rise_q14:
            return False
        in_force = pwl_interpolate(slip_q15, self.classes[s.surface_class - 1].curve)[0]
        return mu_q14 < in_force

    def observe(self, mu_q14: int, slip_q15: int) -> None:
        """A friction window ended with μ̂ used at ``slip_q15``: vote for its class."""
        s = self.state
        guard = self.guard
        # Judged window to window, whatever this one does (0: the first since a reset).
        last_mu_q14 = s.last_mu_q14
        s.last_mu_q14 = mu_q14
        if (self.adaptive and s.surface_class != CLASS_UNKNOWN
                and s.target_q15 != self._goal_q15()):
            # Still ramping to the class's target: the slip moves along the curve, through where
            # two classes' curves cross (wet and cobblestone near λ = 0.2), so it votes nothing;
            # nor do the settle windows after it.
            s.settle = self.settle_windows
            return
        if s.settle > 0:
            s.settle -= 1
            return
        if s.trial > 0:
            s.trial -= 1
            if (s.trial == 0 and guard is not None
                    and s.prior_mu_q14 - guard.road_change_q14 < mu_q14
                    < s.prior_mu_q14 - guard.margin_q14):
                self._revert()
            return
        if guard is not None and self._catching_up(mu_q14, last_mu_q14, slip_q15, guard):
            return
        voted = nearest_class(mu_q14, slip_q15, self.classes)
        if voted == s.banned:
            voted = s.surface_class
        if s.surface_class == CLASS_UNKNOWN:
            s.surface_class = voted
            s.votes = 0
            return
        if voted == s.surface_class:
            s.votes = 0
            return
        if voted == s.candidate:
            s.votes += 1
        else:
            s.candidate = voted
            s.votes = 1
        if s.votes >= self.votes_needed:
            if self.guard is not None and self.adaptive:
                # On trial: judged once its ramp is done (module docstring).
                s.prior_class = s.surface_class
                s.prior_mu_q14 = mu_q14
                s.trial = self.guard.trial_windows
            s.surface_class = voted
            s.votes = 0

    def step(self) -> int:
        """One tick: move λ_d toward the class's target by at most the rate; returns it.

        Notes
        -----
        Scaling and overflow: Q15 differences (17 bits) saturated to ±rate; the result lies
        between the old value and the goal.
        """
        s = self.state
        goal = self._goal_q15()
        rate = self.rate_q15_per_tick
        s.target_q15 += sat_range(goal - s.target_q15, -rate, rate)
        return s.target_q15


class FrictionVotes(SlipTargetObserver):
    """The quarter car's observer: each window of the vehicle friction estimate that ends with a
    valid μ̂ votes for the class of (λ, μ̂), for every adaptive target whose slip is within
    ``band_q15`` of it (a window votes only with the tyre at its working point, as the
    four-wheel car's torque balance does: in a transient μ̂ lags the slip)."""

    def __init__(self, band_q15: int) -> None:
        self.band_q15 = band_q15

    def observe(self, core: EcuCore, targets: list[int]) -> None:
        friction = core.friction
        estimate = friction.estimate
        if friction.state.window_tick != 0 or not estimate.valid:
            return
        for i, selector in enumerate(core.targets):
            slip = core.slips[i]
            if selector.adaptive and abs(slip - targets[i]) <= self.band_q15:
                selector.observe(estimate.mu_q14, slip)
