"""On-line road friction estimate from the vehicle's deceleration, and the z_0 schedule over it.

A braking car decelerates at a = μ·g + k·v² (the paper's (7) with F_N = m·g): the tyre's
friction plus aerodynamic drag. The ECU measures v every tick, so it can estimate the friction
the tyre is using, μ̂ = (a − k·v²)/g, without knowing the surface. While ABS holds the slip near
λ_d that is μ(λ_d) of the road, which separates the four surfaces of Table I well
(1.10 / 0.80 / 0.56 / 0.19). The estimate drives two things: the surface class reported on the
bus, and the lag compensator's zero z_0, scheduled from μ̂ by a calibrated piecewise-linear table.
The estimator publishes both, with μ̂, as one record,
:class:`FrictionEstimate`, which the core hands every controller variant each tick.

Signal path (all integer)::

    v [mm/s] ──▶ windowed difference over W ticks ──▶ a [mm/s²] ──(− k·v²)──▶ ÷ g ──▶ μ_w (Q14)
                 (non-overlapping windows: one stored v, no ring buffer)         │
                                                           first-order low-pass, α = 2^−n
                                                                                 ▼
                                                         μ̂ (Q14) ──▶ nearest surface class
                                                                  └─▶ z_0(μ̂) (Q15), PWL table

Why windows and not a per-tick derivative: v is quantised to 1 mm/s, so a per-tick difference
at 1 kHz has a resolution of 1 m/s² (0.1 g); the difference over a 10 ms window has 0.1 m/s²
and costs one stored sample, where a sliding window would cost W samples of state.

A window is used only while ABS is active and the slip is at least half the target: only then is
the tyre near its working point, so that the friction it uses is the road's μ(λ_d) and not
whatever a gentle pedal asks for.

μ̂ is Q14 (1 = 16384, range [0, 2)): friction on dry asphalt exceeds 1, which Q15 cannot hold.
"""

from __future__ import annotations

from dataclasses import dataclass

from abs_ecu.calibration import Calibration
from abs_ecu.intmath import pwl_interpolate
from abs_ecu.q15 import rshift_round, sat_range

MU_Q14_ONE = 1 << 14
"""μ = 1.0 in Q14."""
MU_Q14_MAX = 0x7FFF
"""Largest μ̂, just under 2.0."""
MU_GUARD_BITS = 8
"""Fraction bits the low-pass keeps below the Q14 LSB."""

SURFACE_UNKNOWN = 0
"""SurfaceClass value-table entry for "no valid estimate"."""


def surface_class_of(mu_q14: int, surface_mu_q14: tuple[int, ...]) -> int:
    """The surface class (1-based, DBC SurfaceClass) whose μ(λ_d) is nearest to μ̂.

    Parameters
    ----------
    mu_q14 : int within [0, MU_Q14_MAX], Q14
        Friction estimate.
    surface_mu_q14 : tuple of int, Q14
        μ(λ_d) of each class in value-table order (DRY_ASPHALT first).

    Returns
    -------
    int within [1, len(surface_mu_q14)]
        Ties go to the lower class number.

    Notes
    -----
    Scaling and overflow: differences of two Q14 values fit 17 bits; no scaling.
    """
    best = 1
    best_distance = abs(mu_q14 - surface_mu_q14[0])
    for index in range(1, len(surface_mu_q14)):
        distance = abs(mu_q14 - surface_mu_q14[index])
        if distance < best_distance:
            best, best_distance = index + 1, distance
    return best


def z0_schedule_q15(mu_q14: int, schedule: tuple[tuple[int, int], ...]) -> int:
    """z_0 from μ̂ by piecewise-linear interpolation, held flat beyond the breakpoints.

    Parameters
    ----------
    mu_q14 : int, Q14
        Friction estimate.
    schedule : tuple of (mu_q14, z0_q15)
        Breakpoints, μ strictly increasing (validated by :class:`Calibration`).

    Returns
    -------
    int, Q15
        The zero, between the breakpoints' values (so within the paper's range when they are).

    Notes
    -----
    Scaling and overflow: :func:`abs_ecu.intmath.pwl_interpolate` with Δz0 (1.15, |·| < 2¹⁴)
    × Δμ (Q14, < 2¹⁵) < 2²⁹ in int32; the result lies between the segment's ends, so nothing
    saturates. It runs once per estimate window, not per tick.
    """
    return pwl_interpolate(mu_q14, schedule)[0]


@dataclass(slots=True)
class FrictionEstimate:
    """What the friction estimator publishes, as of its last window (or reset): its view.

    The estimator updates this one record in place; readers (the controller variants, the
    core's outputs) must not write it. Every field changes only at the end of a window or on a
    reset, so the record is refreshed there and costs nothing on the other ticks.

    Attributes
    ----------
    valid : int in {0, 1}
        Enough windows were seen for μ̂ and the surface class to count.
    mu_q14 : int within [0, MU_Q14_MAX], Q14
        μ̂ while valid, 0 otherwise.
    surface_class : int within [0, 4]
        DBC SurfaceClass of μ̂ (0 = UNKNOWN until valid).
    z0_q15 : int, Q15
        The lag compensator's zero scheduled from μ̂ (rate-limited; the calibration's default
        until valid).
    """

    valid: int = 0
    mu_q14: int = 0
    surface_class: int = SURFACE_UNKNOWN
    z0_q15: int = 0


@dataclass(slots=True)
class FrictionEstimatorState:
    """State of the friction estimate, as the MCU holds it.

    Attributes
    ----------
    v_window_start_mm_s : uint32 [mm/s]
        Vehicle speed at the start of the current window.
    window_tick : uint8
        Ticks into the current window.
    mu_lpf_q22 : int32, Q14 with 8 guard bits
        Low-passed μ̂.
    windows : uint8
        Valid windows since the estimate was reset (saturates at 255).
    surface_class : uint8
        DBC SurfaceClass of the estimate (0 = UNKNOWN until primed).
    z0_q15 : int16, Q15
        Scheduled zero.
    """

    v_window_start_mm_s: int = 0
    window_tick: int = 0
    mu_lpf_q22: int = 0
    windows: int = 0
    surface_class: int = SURFACE_UNKNOWN
    z0_q15: int = 0

    C_SIZE_BYTES = 4 + 1 + 4 + 1 + 1 + 2
    """Bytes as a C struct of the widths above, without padding (13)."""


class FrictionEstimator:
    """Windowed-deceleration friction estimate and z_0 schedule (see the module docstring).

    Parameters
    ----------
    calibration : Calibration
    tick_us : int > 0 [µs]
        Control tick.
    """

    def __init__(self, calibration: Calibration, tick_us: int) -> None:
        self.calibration = calibration
        self.window_ticks = calibration.ticks(calibration.friction_window_ms * 1000, tick_us)
        #: The window's real length [µs], the divisor of the deceleration.
        self.window_us = self.window_ticks * tick_us
        self.state = FrictionEstimatorState(z0_q15=calibration.z0_default_q15)
        #: The published estimate (:class:`FrictionEstimate`), refreshed by :meth:`_publish`.
        self.estimate = FrictionEstimate()
        self._publish()

    @property
    def mu_q14(self) -> int:
        """Current μ̂ in Q14 (0 before the first valid window)."""
        return rshift_round(self.state.mu_lpf_q22, MU_GUARD_BITS)

    @property
    def valid(self) -> bool:
        """True once enough windows were seen for the class and the schedule to be used."""
        return self.state.windows >= self.calibration.friction_prime_windows

    def reset(self, v_mm_s: int) -> None:
        """Start a new estimate (entry into ACTIVE): forget μ̂, restart the window at v."""
        s = self.state
        s.v_window_start_mm_s = v_mm_s
        s.window_tick = 0
        s.mu_lpf_q22 = 0
        s.windows = 0
        s.surface_class = SURFACE_UNKNOWN
        s.z0_q15 = self.calibration.z0_default_q15
        self._publish()

    def _publish(self) -> None:
        """Refresh :attr:`estimate` from the state (after a reset or a window's end)."""
        s = self.state
        e = self.estimate
        valid = self.valid
        e.valid = 1 if valid else 0
        e.mu_q14 = self.mu_q14 if valid else 0
        e.surface_class = s.surface_class
        e.z0_q15 = s.z0_q15

    def window_mu_q14(self, v_start_mm_s: int, v_end_mm_s: int) -> int:
        """Friction over one window from its start and end speeds.

        Parameters
        ----------
        v_start_mm_s, v_end_mm_s : int within [0, 100000] [mm/s]

        Returns
        -------
        int within [0, MU_Q14_MAX], Q14
            (a − k·v_mid²)/g, clamped (an accelerating car reads μ = 0).

        Notes
        -----
        Scaling and overflow: Δv (|·| ≤ 10⁵) × 10⁶ needs 37 bits: int64 (``SMULL``), divided
        by the window length in µs, rounded → a in mm/s², clamped to [0, 2g]. Drag:
        v_mid² ≤ 10¹⁰ (34 bits) × drag_q32 (≤ 2²⁰) < 2⁵⁴ in int64, rounded right by 32 → mm/s².
        μ = (a − drag) << 14 over g: ≤ 2·9810·2¹⁴ < 2²⁹, int32; clamped to [0, MU_Q14_MAX].
        """
        cal = self.calibration
        decel_num = (v_start_mm_s - v_end_mm_s) * 1_000_000
        half = self.window_us // 2
        if decel_num >= 0:
            a_mm_s2 = (decel_num + half) // self.window_us
        else:
            a_mm_s2 = -((-decel_num + half) // self.window_us)
        a_mm_s2 = sat_range(a_mm_s2, 0, 2 * cal.gravity_mm_s2)
        v_mid = (v_start_mm_s + v_end_mm_s + 1) >> 1
        drag_mm_s2 = rshift_round(v_mid * v_mid * cal.drag_q32, 32)
        net = a_mm_s2 - drag_mm_s2
        if net <= 0:
            return 0
        mu = ((net << 14) + cal.gravity_mm_s2 // 2) // cal.gravity_mm_s2
        return sat_range(mu, 0, MU_Q14_MAX)

    def step(self, v_mm_s: int, slip_q15: int) -> None:
        """One control tick while ABS is active.

        Parameters
        ----------
        v_mm_s : int within [0, 100000] [mm/s]
            Vehicle speed of this tick.
        slip_q15 : int, Q15
            Measured slip; a window ending below λ_d/2 is discarded (tyre off its working
            point).

        Notes
        -----
        Scaling and overflow: the low-pass s += (μ·2⁸ − s)·2^−n works in Q22 (μ < 2 → < 2²³)
        in int32; the difference is rounded right by n. See :meth:`window_mu_q14` for μ.
        """
        s = self.state
        s.window_tick += 1
        if s.window_tick < self.window_ticks:
            return
        self._end_window(v_mm_s, slip_q15)
        self._publish()

    def _end_window(self, v_mm_s: int, slip_q15: int) -> None:
        """A window has ended at ``v_mm_s``: μ̂, its class and z_0."""
        s = self.state
        mu_w = self.window_mu_q14(s.v_window_start_mm_s, v_mm_s)
        s.v_window_start_mm_s = v_mm_s
        s.window_tick = 0
        if slip_q15 < (self.calibration.slip_target_q15 >> 1):
            return
        target = mu_w << MU_GUARD_BITS
        if s.windows == 0:
            s.mu_lpf_q22 = target  # the first window seeds the filter: no slow start from 0
        else:
            s.mu_lpf_q22 += rshift_round(target - s.mu_lpf_q22, self.calibration.friction_lpf_shift)
        if s.windows < 0xFF:
            s.windows += 1
        if self.valid:
            cal = self.calibration
            mu = self.mu_q14
            s.surface_class = surface_class_of(mu, cal.surface_mu_q14)
            # Rate-limited: z_0 sets the loop gain, and a zero that followed every wobble of
            # the estimate would modulate the gain in step with the slip and feed it.
            target_z0 = z0_schedule_q15(mu, cal.z0_schedule)
            step = cal.z0_step_max_q15
            s.z0_q15 += sat_range(target_z0 - s.z0_q15, -step, step)
