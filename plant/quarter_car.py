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
the default step against a 40× finer one (``tests/plant/test_integrator.py``): below 1e-9 m/s
in v and 1e-8 rad/s in ω for a smooth run (a 10 Hz torque modulation, or a full lock from
30 m/s). With 5 Hz full lock/release cycling it is below 2e-5 m/s and 5e-4 rad/s, because
lock and unlock instants are resolved to one sub-step (first order).

Pieces. The right-hand side f(t, x, u, params) is :mod:`abs_plant.dynamics`, assembled from the
tyre law (:mod:`abs_plant.tyre`), the wheel (:mod:`abs_plant.wheel`) and the body
(:mod:`abs_plant.body`); :func:`abs_plant.integrator.rk4_step` integrates it. This class only
sequences the sub-steps: the actuator's torque, the wheel's stick–slip mode and the surface
under the wheel. The same tick, actuator and sub-steps, also exists compiled
(:mod:`abs_plant.c_stepper`, the same pieces in ``plant/c/``), bit for bit equal to this Python
reference and faster; a plant uses it wherever it builds (``stepper=`` chooses).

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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from abs_plant.actuator import HydraulicActuator, checked_command_nm
from abs_plant.c_stepper import CompiledActuator, CompiledQuarterCar, resolve_stepper
from abs_plant.dynamics import QuarterCarParams, locked_derivatives, rolling_derivatives
from abs_plant.errors import CommandError, RunFinishedError
from abs_plant.integrator import rk4_step
from abs_plant.scenario import Scenario
from abs_plant.wheel import brake_holds_wheel, slip_ratio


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


def sensor_noise_generator(scenario: Scenario) -> np.random.Generator | None:
    """The generator of a scenario's sensor noise (None for noise-free sensors).

    The plant draws two standard normals from it per tick (vehicle, then wheel speed), the
    first pair for tick 0; the fused closed loop (:mod:`abs_bench.runs.closed_loop`) draws the
    same sequence from it ahead of the run.
    """
    noisy = scenario.wheel_speed_noise_rad_s > 0 or scenario.vehicle_speed_noise_m_s > 0
    return np.random.default_rng(scenario.noise_seed) if noisy else None


class QuarterCarPlant:
    """The quarter-car, its tyre on the scenario's road, and the hydraulic brake.

    A :class:`~abs_plant.vehicle.Vehicle` of one corner, the wheel.

    Parameters
    ----------
    scenario : Scenario
        Initial condition, road, timing, noise and parameters of the run.
    stepper : {"c", "python"}, optional
        Which implementation advances a tick, actuator and sub-steps
        (:mod:`abs_plant.c_stepper`): the compiled one or the Python reference; both give the
        same bits. Default: the ``ABS_PLANT_STEPPER`` environment variable, else ``c`` where it
        builds.

    Notes
    -----
    Protocol per control tick k (at t_k = k · control_tick_s)::

        m = plant.measure()          # sensors at t_k
        plant.step((torque_cmd_nm,)) # command held over [t_k, t_k+1); advances to t_k+1
        if plant.finished: ...

    Noise, if any, is drawn once per tick in a fixed order (vehicle, then wheel speed) whether
    or not :meth:`measure` is called, so a run's noise never depends on how it is observed.
    """

    #: The wheels: one.
    corners = 1

    def __init__(self, scenario: Scenario, *, stepper: str | None = None) -> None:
        self.scenario = scenario
        p = scenario.params
        self.params = p
        self._dt = scenario.control_tick_s
        self._end_tick = scenario.end_tick
        self._stop_speed = scenario.stop_speed_m_s
        self._road = scenario.road
        # Truth state.
        self._tick = 0
        self._v = scenario.initial_speed_m_s
        self._w = (1.0 - scenario.initial_slip) * self._v / p.wheel_radius_m
        self._x = 0.0
        self._previous_v: float | None = None
        self._locked = False
        self._params = QuarterCarParams.from_params(p, self._road.segments[0][1])
        #: Which implementation advances a tick: "c" or "python" (same results).
        self.stepper = resolve_stepper(stepper)
        self.actuator: HydraulicActuator | CompiledActuator
        self._compiled: CompiledQuarterCar | None
        if self.stepper == "c":
            self.actuator = CompiledActuator(p, scenario.control_tick_s, scenario.substeps)
            self._compiled = CompiledQuarterCar(self._params, self.actuator, self._v, self._w,
                                                self._x, self._locked)
        else:
            self.actuator = HydraulicActuator(p, scenario.control_tick_s, scenario.substeps)
            self._compiled = None
        self._set_surface(0)
        self._end_reason: EndReason | None = None
        self._state_cache: PlantState | None = None
        self._pedal_tick = -1
        self._pedal_demand_nm = 0.0
        self._rng = sensor_noise_generator(scenario)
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
        # Looked up once per tick: a node asks for it more than once (the pedal frame, the
        # trace), and the profile's lookup validates and bisects each time.
        if self._pedal_tick != self._tick:
            self._pedal_demand_nm = self.scenario.pedal.demand_nm(self.t_s)
            self._pedal_tick = self._tick
        return self._pedal_demand_nm

    @property
    def finished(self) -> EndReason | None:
        """Why the run has ended, or ``None`` while it goes on."""
        return self._end_reason

    @property
    def decel_m_s2(self) -> float:
        """The car's deceleration over the last tick [m/s²] (0 before the first step)."""
        if self._previous_v is None:
            return 0.0
        return (self._previous_v - self._v) / self._dt

    @property
    def state(self) -> PlantState:
        """The noise-free truth at the current tick."""
        if self._state_cache is None:
            p = self.params
            lam = slip_ratio(self._v, self._w, p.wheel_radius_m, p.slip_speed_floor_m_s)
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

    def step(self, torque_cmd_nm: Sequence[float]) -> None:
        """Advance one control tick with the wheel's command held over it.

        Parameters
        ----------
        torque_cmd_nm : 1 finite float [N·m]
            The commanded brake torque of the one corner (the vehicle interface's per-corner
            commands, :class:`abs_plant.vehicle.Vehicle`); saturated to [0, T_max] by the
            actuator.

        Raises
        ------
        CommandError
            The command is not finite, or not one of them (the state is left unchanged).
        RunFinishedError
            The run has already ended.
        """
        if self._end_reason is not None:
            raise RunFinishedError(
                f"Expected step() while the run goes on, but it ended: {self._end_reason.value}"
            )
        if len(torque_cmd_nm) != self.corners:
            raise CommandError(f"Expected one torque command, but got {len(torque_cmd_nm)}")
        (command,) = torque_cmd_nm
        if self._compiled is None:
            starts, targets = self.actuator.advance_tick(command)
            v, w, x, locked = self._substeps_python(starts, targets)
        else:
            v, w, x, locked = self._tick_compiled(checked_command_nm(command))
        self._previous_v = self._v
        self._v, self._w, self._x, self._locked = v, w, x, locked
        self._tick += 1
        self._state_cache = None
        if v <= self._stop_speed:
            self._end_reason = EndReason.STOPPED
        elif self._tick >= self._end_tick:
            self._end_reason = EndReason.END_TIME
        self._measurement = self._sense()

    # ----- internals ---------------------------------------------------------------------

    def _substeps_python(
        self, starts: list[float], targets: list[float]
    ) -> tuple[float, float, float, bool]:
        """The tick's sub-steps in Python: the reference :mod:`abs_plant.c_stepper` equals."""
        n = len(starts)
        h = self._dt / n
        t0 = self._tick * self._dt
        decay_half = self.actuator.decay_half_substep
        decay_full = self.actuator.decay_substep
        params, wheel = self._params, self._params.wheel
        v, w, x, locked = self._v, self._w, self._x, self._locked
        for j in range(n):
            torque0 = starts[j]
            target = targets[j]
            if locked and not brake_holds_wheel(torque0, v, wheel, params.surface):
                locked = False  # the tyre now turns the wheel against the brake
            # The applied torque at the RK4 stages: the lag's exact value at θ = 0, ½, ½, 1 of
            # the sub-step.
            torque_mid = target + (torque0 - target) * decay_half
            torque1 = target + (torque0 - target) * decay_full
            derivatives = locked_derivatives if locked else rolling_derivatives
            v, w, x = rk4_step(derivatives, t0 + j * h, (v, w, x), h, torque0, torque_mid,
                               torque1, params)
            if not locked and w <= 0.0:
                # The wheel reached standstill inside this sub-step: stop it exactly and let the
                # brake hold it if it can (see the module docstring).
                w = 0.0
                locked = brake_holds_wheel(torque1, v, wheel, params.surface)
            if v < 0.0:
                v = 0.0
            if x >= self._next_switch_m:
                self._set_surface(self._road.index_at(x))
                params = self._params
        return v, w, x, locked

    def _tick_compiled(self, torque_cmd_nm: float) -> tuple[float, float, float, bool]:
        """The actuator and the sub-steps in C; it returns to switch the surface on the way."""
        compiled = self._compiled
        assert compiled is not None
        state = compiled.state
        n = self.scenario.substeps
        h = self._dt / n
        t0 = self._tick * self._dt
        j = compiled.tick(torque_cmd_nm, t0, h, self._next_switch_m)
        while True:
            if state.distance_m >= self._next_switch_m:
                self._set_surface(self._road.index_at(state.distance_m))
            if j >= n:
                break
            j = compiled.resume(j, t0, h, self._next_switch_m)
        return (state.vehicle_speed_m_s, state.wheel_speed_rad_s, state.distance_m,
                state.wheel_locked)

    def _set_surface(self, index: int) -> None:
        self._surface_index = index
        self._surface = self._road.segments[index][1]
        self._params = self._params.on(self._surface)
        if self._compiled is not None:
            self._compiled.set_surface(self._surface)
        self._next_switch_m = self._road.next_start_m(index)

    def _sense(self) -> Measurement:
        if self._rng is None:
            return Measurement(self._w, self._v)
        noise_v, noise_w = self._rng.standard_normal(2)
        v = self._v + self.scenario.vehicle_speed_noise_m_s * float(noise_v)
        w = self._w + self.scenario.wheel_speed_noise_rad_s * float(noise_w)
        return Measurement(wheel_speed_rad_s=max(w, 0.0), vehicle_speed_m_s=max(v, 0.0))
