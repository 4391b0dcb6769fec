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

    C_SIZE_BYTES = 1 + 1 + 1 + 2 + 1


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
                 settle_windows: int = 0) -> None:
        if adaptive and not classes:
            raise ConfigurationError("Expected at least one surface class for an adaptive "
                                     "target, but got none.")
        if not 1 <= default_q15 <= Q15_MAX or rate_q15_per_tick < 1 or votes_needed < 1:
            raise ConfigurationError(
                f"Expected a default slip target within [1, {Q15_MAX}], a rate >= 1 and votes "
                f">= 1, but got {default_q15}, {rate_q15_per_tick}, {votes_needed}.")
        if not 0 <= settle_windows <= 0xFF:
            raise ConfigurationError(f"Expected settle windows within [0, 255], but got "
                                     f"{settle_windows}.")
        self.classes = tuple(classes)
        self.default_q15 = default_q15
        self.rate_q15_per_tick = rate_q15_per_tick
        self.votes_needed = votes_needed
        self.adaptive = adaptive
        self.settle_windows = settle_windows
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
        if self.adaptive:
            s.target_q15 = self.classes[surface_class - 1].target_q15

    def observe(self, mu_q14: int, slip_q15: int) -> None:
        """A friction window ended with μ̂ used at ``slip_q15``: vote for its class."""
        s = self.state
        if (self.adaptive and s.surface_class != CLASS_UNKNOWN
                and s.target_q15 != self.classes[s.surface_class - 1].target_q15):
            # Still ramping to the class's target: the slip moves along the curve, through where
            # two classes' curves cross (wet and cobblestone near λ = 0.2), so it votes nothing;
            # nor do the settle windows after it.
            s.settle = self.settle_windows
            return
        if s.settle > 0:
            s.settle -= 1
            return
        voted = nearest_class(mu_q14, slip_q15, self.classes)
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
        goal = self.default_q15
        if self.adaptive and s.surface_class != CLASS_UNKNOWN:
            goal = self.classes[s.surface_class - 1].target_q15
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
