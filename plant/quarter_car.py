"""The braking quarter-car of (7), (8), (12): one object a node drives tick by tick.

:class:`QuarterCarPlant` owns simulated time. Each control tick the node reads
:meth:`~QuarterCarPlant.measure` (what the wheel-speed and vehicle-speed sensors would send),
hands the ECU's command to :meth:`~QuarterCarPlant.step`, and checks
:attr:`~QuarterCarPlant.finished`. The truth is in :attr:`~QuarterCarPlant.state`.

Dynamics, with λ the regularised slip, μ the Burckhardt friction, F_N = m·g::

    m·dv/dt = −μ(λ)·F_N − ½·ρ·A·C_d·v²                          (7)
    J·dω/dt =  r·μ(λ)·F_N − f_w·ω − T_b·sign(ω)                  (8)
    dx/dt   =  v
    λ       = clip((v − r·ω) / max(v, v_ε), 0, 1)                (12), regularised

Integration is classical RK4 with ``substeps`` fixed sub-steps per control tick (default
10 × 0.1 ms). The actuator's applied torque inside a sub-step is its exact solution (see
:mod:`abs_plant.actuator`), evaluated at the RK4 stage times. Measured integrator error at
the default step against a 40× finer one (``tests/test_plant_integrator.py``): below 1e-9 m/s
in v and 1e-8 rad/s in ω for a smooth run (a 10 Hz torque modulation, or a full lock from
30 m/s). With 5 Hz full lock/release cycling it is below 2e-5 m/s and 5e-4 rad/s, because
lock and unlock instants are resolved to one sub-step (first order).

Wheel lock (stick–slip). Brake torque is dry friction: while the wheel turns it is T_b against
the rotation, but a stationary wheel is held by any torque up to T_b. Integrating
T_b·sign(ω) naively makes ω chatter around 0. Instead the wheel has two modes:

* *rolling* (ω > 0): the full RK4 of (7), (8). If a sub-step ends with ω ≤ 0, ω is set to
  exactly 0 and the wheel *locks* if the brake can hold it against the tyre,
  T_b ≥ r·μ(λ(v, 0))·F_N, the torque with which the road would turn it back.
* *locked* (ω = 0 exactly): only (7) is integrated, at λ(v, 0) = 1 (v ≥ v_ε). At the start of
  each sub-step the wheel unlocks, and rolls from ω = 0, once T_b < r·μ(λ(v, 0))·F_N.

The lock instant is resolved to one sub-step. That costs little accuracy: near ω = 0 the slip is
already ≈ 1 and the tyre force barely depends on it, so v and x are insensitive to the exact
instant. No sign of ω is ever taken, and ω is never negative.

Low speed: below v_ε (``PlantParams.slip_speed_floor_m_s``, 0.5 m/s) the slip denominator is
held at v_ε, so a locked wheel's slip becomes v/v_ε and the tyre force fades to zero with the
speed. The car then comes to rest without dividing by zero and without reversing; v ≥ 0 is
also enforced. A wheel spinning faster than the car (r·ω > v) transmits no force (λ clipped
at 0): the plant models braking, not traction.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from abs_plant.actuator import HydraulicActuator
from abs_plant.errors import RunFinishedError
from abs_plant.params import PlantParams
from abs_plant.scenario import Scenario
from abs_plant.tyre import Surface


class EndReason(enum.Enum):
    """Why a run ended."""

    #: v ≤ the scenario's stop speed (paper: 1.11 m/s, where the ABS disengages).
    STOPPED = "stopped"
    #: The scenario's end time was reached first.
    END_TIME = "end_time"


@dataclass(frozen=True, slots=True)
class Measurement:
    """What the sensors report to the ECU at one tick (noisy if the scenario says so).

    Parameters
    ----------
    wheel_speed_rad_s : float >= 0 [rad/s]
    vehicle_speed_m_s : float >= 0 [m/s]
        Noise is added to the truth and the result clipped at 0: speed sensors do not report
        negative speeds.
    """

    wheel_speed_rad_s: float
    vehicle_speed_m_s: float


@dataclass(frozen=True, slots=True)
class PlantState:
    """The noise-free truth at one tick boundary.

    Parameters
    ----------
    tick : int >= 0
        Control tick index; ``t_s = tick · control_tick_s``.
    t_s : float >= 0 [s]
    vehicle_speed_m_s : float >= 0 [m/s]
    wheel_speed_rad_s : float >= 0 [rad/s]
    wheel_speed_m_s : float >= 0 [m/s]
        r·ω, the wheel's circumferential speed (the paper's "wheel speed").
    distance_m : float >= 0 [m]
    slip : float within [0, 1] [1]
    friction : float >= 0 [1]
        μ(slip) on the surface under the wheel.
    applied_torque_nm : float within [0, T_max] [N·m]
        Brake torque at the wheel (actuator output).
    wheel_locked : bool
        ω is held at 0 by the brake (stick mode).
    surface_index : int >= 0
        Segment of the scenario's surface profile under the wheel.
    surface_name : str
    """

    tick: int
    t_s: float
    vehicle_speed_m_s: float
    wheel_speed_rad_s: float
    wheel_speed_m_s: float
    distance_m: float
    slip: float
    friction: float
    applied_torque_nm: float
    wheel_locked: bool
    surface_index: int
    surface_name: str


def slip_ratio(
    vehicle_speed_m_s: float, wheel_speed_rad_s: float, params: PlantParams
) -> float:
    """Regularised slip λ = clip((v − r·ω) / max(v, v_ε), 0, 1) [1]."""
    v = vehicle_speed_m_s
    denominator = v if v > params.slip_speed_floor_m_s else params.slip_speed_floor_m_s
    lam = (v - params.wheel_radius_m * wheel_speed_rad_s) / denominator
    return 0.0 if lam < 0.0 else (1.0 if lam > 1.0 else lam)


def rolling_derivatives(
    vehicle_speed_m_s: float,
    wheel_speed_rad_s: float,
    brake_torque_nm: float,
    surface: Surface,
    params: PlantParams,
) -> tuple[float, float, float]:
    """Right-hand side of (7), (8) and dx/dt = v for a rolling wheel (ω > 0).

    This is the readable reference of what :meth:`QuarterCarPlant.step` integrates (the hot
    loop inlines it). For a locked wheel use ω = 0 and ignore the returned dω/dt.

    Returns
    -------
    dv_dt : float [m/s²]
    domega_dt : float [rad/s²]
    dx_dt : float [m/s]
    """
    lam = slip_ratio(vehicle_speed_m_s, wheel_speed_rad_s, params)
    tyre_force_n = surface.friction(lam) * params.normal_force_n
    drag_n = params.drag_factor_kg_m * vehicle_speed_m_s**2
    dv_dt = -(tyre_force_n + drag_n) / params.mass_kg
    domega_dt = (
        params.wheel_radius_m * tyre_force_n
        - params.wheel_viscous_friction_nm_s_rad * wheel_speed_rad_s
        - brake_torque_nm
    ) / params.wheel_inertia_kg_m2
    return dv_dt, domega_dt, vehicle_speed_m_s


class QuarterCarPlant:
    """The quarter-car, its tyre on the scenario's road, and the hydraulic brake.

    Parameters
    ----------
    scenario : Scenario
        Initial condition, road, timing, noise and parameters of the run.

    Notes
    -----
    Protocol per control tick k (at t_k = k · control_tick_s)::

        m = plant.measure()          # sensors at t_k
        plant.step(torque_cmd_nm)    # command held over [t_k, t_k+1); advances to t_k+1
        if plant.finished: ...

    Noise, if any, is drawn once per tick in a fixed order (vehicle, then wheel speed) whether
    or not :meth:`measure` is called, so a run's noise never depends on how it is observed.
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        p = scenario.params
        self.params = p
        self.actuator = HydraulicActuator(p, scenario.control_tick_s, scenario.substeps)
        self._dt = scenario.control_tick_s
        self._end_tick = scenario.end_tick
        self._stop_speed = scenario.stop_speed_m_s
        self._road = scenario.road
        # Constants of the hot loop, folded once: dv/dt = −(g_eff·μ + drag_per_mass·v²),
        # dω/dt = torque_per_friction·μ − viscous_rate·ω − T_b / J.
        self._g_eff = p.normal_force_n / p.mass_kg
        self._drag_per_mass = p.drag_factor_kg_m / p.mass_kg
        self._torque_per_friction = p.wheel_radius_m * p.normal_force_n / p.wheel_inertia_kg_m2
        self._viscous_rate = p.wheel_viscous_friction_nm_s_rad / p.wheel_inertia_kg_m2
        self._inv_inertia = 1.0 / p.wheel_inertia_kg_m2
        self._hold_per_friction = p.wheel_radius_m * p.normal_force_n  # r·F_N [N·m]
        # Truth state.
        self._tick = 0
        self._v = scenario.initial_speed_m_s
        self._w = (1.0 - scenario.initial_slip) * self._v / p.wheel_radius_m
        self._x = 0.0
        self._locked = False
        self._set_surface(0)
        self._end_reason: EndReason | None = None
        self._state_cache: PlantState | None = None
        noisy = scenario.wheel_speed_noise_rad_s > 0 or scenario.vehicle_speed_noise_m_s > 0
        self._rng = np.random.default_rng(scenario.noise_seed) if noisy else None
        self._measurement = self._sense()

    # ----- what the node reads -----------------------------------------------------------

    @property
    def tick(self) -> int:
        """Index of the current tick (number of steps taken)."""
        return self._tick

    @property
    def t_s(self) -> float:
        """Simulated time of the current tick [s] (tick · control_tick_s, never accumulated)."""
        return self._tick * self._dt

    def measure(self) -> Measurement:
        """Sensor values at the current tick, for the ECU (noisy if configured)."""
        return self._measurement

    def pedal_demand_nm(self) -> float:
        """The driver's demand at the current tick [N·m] (from the scenario's pedal profile)."""
        return self.scenario.pedal.demand_nm(self.t_s)

    @property
    def finished(self) -> EndReason | None:
        """Why the run has ended, or ``None`` while it goes on."""
        return self._end_reason

    @property
    def state(self) -> PlantState:
        """The noise-free truth at the current tick."""
        if self._state_cache is None:
            p = self.params
            lam = slip_ratio(self._v, self._w, p)
            self._state_cache = PlantState(
                tick=self._tick,
                t_s=self.t_s,
                vehicle_speed_m_s=self._v,
                wheel_speed_rad_s=self._w,
                wheel_speed_m_s=p.wheel_radius_m * self._w,
                distance_m=self._x,
                slip=lam,
                friction=self._surface.friction(lam),
                applied_torque_nm=self.actuator.applied_torque_nm,
                wheel_locked=self._locked,
                surface_index=self._surface_index,
                surface_name=self._surface.name,
            )
        return self._state_cache

    # ----- advancing ---------------------------------------------------------------------

    def step(self, torque_cmd_nm: float) -> None:
        """Advance one control tick with ``torque_cmd_nm`` held over it.

        Parameters
        ----------
        torque_cmd_nm : float, finite [N·m]
            Commanded brake torque; saturated to [0, T_max] by the actuator.

        Raises
        ------
        CommandError
            The command is not finite (the state is left unchanged).
        RunFinishedError
            The run has already ended.
        """
        if self._end_reason is not None:
            raise RunFinishedError(
                f"Expected step() while the run goes on, but it ended: {self._end_reason.value}"
            )
        starts, targets = self.actuator.advance_tick(torque_cmd_nm)
        # expm1: 1 − e^{−bλ} cancels to 0 for tiny λ, which made μ < 0 near standstill.
        expm1 = math.expm1
        n = len(starts)
        h = self._dt / n
        half_h = 0.5 * h
        sixth_h = h / 6.0
        decay_half = self.actuator.decay_half_substep
        decay_full = self.actuator.decay_substep
        r = self.params.wheel_radius_m
        v_eps = self.params.slip_speed_floor_m_s
        g_eff = self._g_eff
        kdm = self._drag_per_mass
        mu_gain = self._torque_per_friction
        visc = self._viscous_rate
        inv_j = self._inv_inertia
        hold = self._hold_per_friction
        a, b, c = self._a, self._b, self._c
        next_switch = self._next_switch_m
        v, w, x, locked = self._v, self._w, self._x, self._locked

        for j in range(n):
            torque0 = starts[j]
            target = targets[j]
            if locked:
                lam = 1.0 if v >= v_eps else v / v_eps
                if torque0 < hold * a * (-expm1(-b * lam) - c * lam):
                    locked = False  # the tyre now turns the wheel against the brake
            if locked:
                # Stick: ω ≡ 0, only (7). λ = 1 above v_ε (then μ is constant over the step).
                mu1 = a * (-expm1(-b) - c)
                lam = 1.0 if v >= v_eps else v / v_eps
                m1 = mu1 if lam == 1.0 else a * (-expm1(-b * lam) - c * lam)
                dv1 = -(g_eff * m1 + kdm * v * v)
                v2 = v + half_h * dv1
                lam = 1.0 if v2 >= v_eps else v2 / v_eps
                m2 = mu1 if lam == 1.0 else a * (-expm1(-b * lam) - c * lam)
                dv2 = -(g_eff * m2 + kdm * v2 * v2)
                v3 = v + half_h * dv2
                lam = 1.0 if v3 >= v_eps else v3 / v_eps
                m3 = mu1 if lam == 1.0 else a * (-expm1(-b * lam) - c * lam)
                dv3 = -(g_eff * m3 + kdm * v3 * v3)
                v4 = v + h * dv3
                lam = 1.0 if v4 >= v_eps else v4 / v_eps
                m4 = mu1 if lam == 1.0 else a * (-expm1(-b * lam) - c * lam)
                dv4 = -(g_eff * m4 + kdm * v4 * v4)
                x += sixth_h * (v + 2.0 * (v2 + v3) + v4)
                v += sixth_h * (dv1 + 2.0 * (dv2 + dv3) + dv4)
            else:
                # Slip: RK4 on (v, ω, x); the applied torque at the stages is the lag's exact
                # value at θ = 0, ½, ½, 1 of the sub-step.
                torque_mid = target + (torque0 - target) * decay_half
                torque1 = target + (torque0 - target) * decay_full
                # stage 1
                lam = (v - r * w) / (v if v > v_eps else v_eps)
                lam = 0.0 if lam < 0.0 else (1.0 if lam > 1.0 else lam)
                mu = a * (-expm1(-b * lam) - c * lam)
                dv1 = -(g_eff * mu + kdm * v * v)
                dw1 = mu_gain * mu - visc * w - torque0 * inv_j
                # stage 2
                v2 = v + half_h * dv1
                w2 = w + half_h * dw1
                lam = (v2 - r * w2) / (v2 if v2 > v_eps else v_eps)
                lam = 0.0 if lam < 0.0 else (1.0 if lam > 1.0 else lam)
                mu = a * (-expm1(-b * lam) - c * lam)
                dv2 = -(g_eff * mu + kdm * v2 * v2)
                dw2 = mu_gain * mu - visc * w2 - torque_mid * inv_j
                # stage 3
                v3 = v + half_h * dv2
                w3 = w + half_h * dw2
                lam = (v3 - r * w3) / (v3 if v3 > v_eps else v_eps)
                lam = 0.0 if lam < 0.0 else (1.0 if lam > 1.0 else lam)
                mu = a * (-expm1(-b * lam) - c * lam)
                dv3 = -(g_eff * mu + kdm * v3 * v3)
                dw3 = mu_gain * mu - visc * w3 - torque_mid * inv_j
                # stage 4
                v4 = v + h * dv3
                w4 = w + h * dw3
                lam = (v4 - r * w4) / (v4 if v4 > v_eps else v_eps)
                lam = 0.0 if lam < 0.0 else (1.0 if lam > 1.0 else lam)
                mu = a * (-expm1(-b * lam) - c * lam)
                dv4 = -(g_eff * mu + kdm * v4 * v4)
                dw4 = mu_gain * mu - visc * w4 - torque1 * inv_j
                x += sixth_h * (v + 2.0 * (v2 + v3) + v4)
                v += sixth_h * (dv1 + 2.0 * (dv2 + dv3) + dv4)
                w += sixth_h * (dw1 + 2.0 * (dw2 + dw3) + dw4)
                if w <= 0.0:
                    # The wheel reached standstill inside this sub-step: stop it exactly and
                    # let the brake hold it if it can (see the module docstring).
                    w = 0.0
                    lam = 1.0 if v >= v_eps else (v / v_eps if v > 0.0 else 0.0)
                    locked = torque1 >= hold * a * (-expm1(-b * lam) - c * lam)
            if v < 0.0:
                v = 0.0
            if x >= next_switch:
                self._set_surface(self._road.index_at(x))
                a, b, c = self._a, self._b, self._c
                next_switch = self._next_switch_m

        self._v, self._w, self._x, self._locked = v, w, x, locked
        self._tick += 1
        self._state_cache = None
        if v <= self._stop_speed:
            self._end_reason = EndReason.STOPPED
        elif self._tick >= self._end_tick:
            self._end_reason = EndReason.END_TIME
        self._measurement = self._sense()

    # ----- internals ---------------------------------------------------------------------

    def _set_surface(self, index: int) -> None:
        self._surface_index = index
        self._surface = self._road.segments[index][1]
        self._a, self._b, self._c = self._surface.a, self._surface.b, self._surface.c
        self._next_switch_m = self._road.next_start_m(index)

    def _sense(self) -> Measurement:
        if self._rng is None:
            return Measurement(self._w, self._v)
        noise_v, noise_w = self._rng.standard_normal(2)
        v = self._v + self.scenario.vehicle_speed_noise_m_s * float(noise_v)
        w = self._w + self.scenario.wheel_speed_noise_rad_s * float(noise_w)
        return Measurement(wheel_speed_rad_s=max(w, 0.0), vehicle_speed_m_s=max(v, 0.0))
