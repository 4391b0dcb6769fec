"""The body on its suspension: pitch and heave, the wheel loads they make, lateral load transfer
and rolling resistance.

The four-wheel car today moves load to the front axle the instant it brakes (k·a_x, a rigid
body). On springs, the load comes through the suspension: the braking force at the ground,
h below the centre of gravity, pitches the body nose down, the front springs compress, and only
their force reaches the tyres. The front load therefore builds over the first pitch cycle,
overshoots (the body is underdamped) and settles at the rigid body's transfer.

State ``x = (z, ż, θ, θ̇)``: heave of the centre of gravity (up positive) [m, m/s] and pitch
(nose up positive) [rad, rad/s], both from the static ride position. Input: the sum of the
tyres' longitudinal forces ΣF_x [N] (negative while braking). Small angles; the tyres are
rigid vertically (below 3 Hz they hardly move, Guiggiani, *The Science of Vehicle Dynamics*,
ch. 10); no anti-dive geometry (all of the pitching moment goes through the springs, the
kindest assumption for a load that lags)::

    z_f = z + l_f·θ,   z_r = z − l_r·θ                     body above each axle
    ΔF_f = −k_f·z_f − c_f·ż_f,   ΔF_r = −k_r·z_r − c_r·ż_r   axle loads from the springs
    m·z̈ = ΔF_f + ΔF_r
    I_y·θ̈ = l_f·ΔF_f − l_r·ΔF_r + h·ΣF_x

At steady state ΔF_f = −h·ΣF_x/L: the rigid body's transfer. Per wheel the load is its static
share plus half its axle's ΔF plus the lateral transfer: per axle, ΔF_z = ±m·a_y·h·s/t
(s that axle's share of the roll stiffness), the outer (right when a_y > 0, turning left)
wheel gaining it; loads are kept ≥ 0 (a wheel that lifts carries nothing).

The axle rates and dampers come from ride figures: with a dynamic index DI = I_y/(m·l_f·l_r)
the front and rear ends carry m·l_r/L and m·l_f/L, k = m_end·(2π·f_ride)², c = 2ζ·√(k·m_end).
With DI = 1 the two ends are decoupled; the pitch frequency √((k_f·l_f² + k_r·l_r²)/I_y) is
then √((l_f·ω_f² + l_r·ω_r²)/L)/2π.

Rolling resistance is a torque on each wheel against its rotation, f_r·F_z·r, regularised
linearly within ±v_ε of wheel surface speed (as Modelica's RollingResistance does) so that it
vanishes at rest instead of switching sign.

Sources: [RIDE] ride frequencies of 1–1.5 Hz are felt as comfortable and above 2 Hz as harsh
(public ride-quality notes); road-car
damping ratios about 0.3–0.5 (the same notes). [RR] rolling-resistance coefficient
0.010–0.015 for ordinary car tyres on concrete or new asphalt (engineering tables; R13's own
k formula assumes 0.010–0.015 of the axle load). [B] a bench choice.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

from abs_plant._checks import positive, within
from abs_plant.errors import ParameterError

STATE_SIZE = 4


class VehicleGeometry(Protocol):
    """What the suspension needs of a vehicle description (the four-wheel car's
    ``VehicleParams`` has these fields)."""

    @property
    def mass_kg(self) -> float: ...
    @property
    def cog_to_front_axle_m(self) -> float: ...
    @property
    def cog_to_rear_axle_m(self) -> float: ...
    @property
    def cog_height_m(self) -> float: ...
    @property
    def track_width_m(self) -> float: ...
    @property
    def gravity_m_s2(self) -> float: ...


@dataclass(frozen=True, slots=True)
class SuspensionParams:
    """Ride, roll and rolling-resistance figures.

    Parameters
    ----------
    front_ride_frequency_hz, rear_ride_frequency_hz : float > 0 [Hz]
        1.5 Hz each [RIDE], the top of the comfortable band. With DI = 1 and equal ends, pure
        pitch and pure heave are the body's two modes, both at 1.5 Hz. (Olley's flat-ride rule
        puts the rear 10–20 % higher; then the modes are the two ends' bounce and pitch is no
        longer a mode of its own.)
    ride_damping_ratio : float within (0, 1) [1]
        ζ of each end. 0.3 [RIDE].
    pitch_dynamic_index : float > 0 [1]
        DI = I_y/(m·l_f·l_r). 1.0 [B] (the textbook examples range 0.4–1.4).
    front_roll_stiffness_share : float within [0, 1] [1]
        The front axle's share of the roll stiffness, so of the lateral transfer. 0.6 [B] (a
        front-heavy car with a front anti-roll bar).
    rolling_resistance_coefficient : float within [0, 0.05] [1]
        f_r. 0.012 [RR].
    rolling_resistance_speed_m_s : float > 0 [m/s]
        v_ε of the regularisation. 0.1 m/s [B].
    """

    front_ride_frequency_hz: float = 1.5
    rear_ride_frequency_hz: float = 1.5
    ride_damping_ratio: float = 0.3
    pitch_dynamic_index: float = 1.0
    front_roll_stiffness_share: float = 0.6
    rolling_resistance_coefficient: float = 0.012
    rolling_resistance_speed_m_s: float = 0.1

    def __post_init__(self) -> None:
        for name, unit in (("front_ride_frequency_hz", "Hz"), ("rear_ride_frequency_hz", "Hz"),
                           ("pitch_dynamic_index", ""), ("rolling_resistance_speed_m_s", "m/s")):
            object.__setattr__(self, name, positive(name, getattr(self, name), ParameterError,
                                                    unit))
        object.__setattr__(self, "ride_damping_ratio", within(
            "ride_damping_ratio", self.ride_damping_ratio, 1e-3, 0.999, ParameterError))
        object.__setattr__(self, "front_roll_stiffness_share", within(
            "front_roll_stiffness_share", self.front_roll_stiffness_share, 0.0, 1.0,
            ParameterError))
        object.__setattr__(self, "rolling_resistance_coefficient", within(
            "rolling_resistance_coefficient", self.rolling_resistance_coefficient, 0.0, 0.05,
            ParameterError))


@dataclass(frozen=True, slots=True)
class SuspensionConstants:
    """The equations' constants, folded once (module docstring)."""

    mass_kg: float
    inverse_mass_1_kg: float
    inverse_pitch_inertia: float
    front_m: float
    rear_m: float
    cog_height_m: float
    front_rate_n_m: float
    rear_rate_n_m: float
    front_damping_n_s_m: float
    rear_damping_n_s_m: float
    static_load_n: tuple[float, float, float, float]
    lateral_transfer_front_kg: float
    lateral_transfer_rear_kg: float

    @classmethod
    def from_vehicle(cls, vehicle: VehicleGeometry, p: SuspensionParams) -> SuspensionConstants:
        m, lf, lr = vehicle.mass_kg, vehicle.cog_to_front_axle_m, vehicle.cog_to_rear_axle_m
        wheelbase = lf + lr
        front_mass, rear_mass = m * lr / wheelbase, m * lf / wheelbase
        kf = front_mass * (2.0 * math.pi * p.front_ride_frequency_hz) ** 2
        kr = rear_mass * (2.0 * math.pi * p.rear_ride_frequency_hz) ** 2
        zeta = p.ride_damping_ratio
        weight = m * vehicle.gravity_m_s2
        front_static, rear_static = 0.5 * weight * lr / wheelbase, 0.5 * weight * lf / wheelbase
        per_track = m * vehicle.cog_height_m / vehicle.track_width_m
        share = p.front_roll_stiffness_share
        return cls(
            mass_kg=m, inverse_mass_1_kg=1.0 / m,
            inverse_pitch_inertia=1.0 / (p.pitch_dynamic_index * m * lf * lr),
            front_m=lf, rear_m=lr, cog_height_m=vehicle.cog_height_m,
            front_rate_n_m=kf, rear_rate_n_m=kr,
            front_damping_n_s_m=2.0 * zeta * math.sqrt(kf * front_mass),
            rear_damping_n_s_m=2.0 * zeta * math.sqrt(kr * rear_mass),
            static_load_n=(front_static, front_static, rear_static, rear_static),
            lateral_transfer_front_kg=per_track * share,
            lateral_transfer_rear_kg=per_track * (1.0 - share),
        )

    def pitch_frequency_hz(self) -> float:
        """√((k_f·l_f² + k_r·l_r²)/I_y)/2π [Hz]: the pitch stiffness over the pitch inertia."""
        stiffness = (self.front_rate_n_m * self.front_m * self.front_m
                     + self.rear_rate_n_m * self.rear_m * self.rear_m)
        return math.sqrt(stiffness * self.inverse_pitch_inertia) / (2.0 * math.pi)


def axle_load_changes_n(x: Sequence[float], c: SuspensionConstants) -> tuple[float, float]:
    """(ΔF_f, ΔF_r): each axle's load over its static share, from the springs [N]."""
    z, z_rate, pitch, pitch_rate = x[0], x[1], x[2], x[3]
    front = -c.front_rate_n_m * (z + c.front_m * pitch) \
        - c.front_damping_n_s_m * (z_rate + c.front_m * pitch_rate)
    rear = -c.rear_rate_n_m * (z - c.rear_m * pitch) \
        - c.rear_damping_n_s_m * (z_rate - c.rear_m * pitch_rate)
    return front, rear


def derivatives(t_s: float, x: Sequence[float], u: Sequence[float], c: SuspensionConstants
                ) -> list[float]:
    """dx/dt of the body (module docstring); ``u[0]`` = ΣF_x [N]."""
    front, rear = axle_load_changes_n(x, c)
    heave_accel = (front + rear) * c.inverse_mass_1_kg
    pitch_accel = (c.front_m * front - c.rear_m * rear + c.cog_height_m * u[0]) \
        * c.inverse_pitch_inertia
    return [x[1], heave_accel, x[3], pitch_accel]


def wheel_loads_n(x: Sequence[float], lateral_accel_m_s2: float, c: SuspensionConstants
                  ) -> list[float]:
    """F_z of FL, FR, RL, RR [N]: static + half the axle's ΔF ± lateral transfer, ≥ 0."""
    front, rear = axle_load_changes_n(x, c)
    lateral_front = c.lateral_transfer_front_kg * lateral_accel_m_s2
    lateral_rear = c.lateral_transfer_rear_kg * lateral_accel_m_s2
    s = c.static_load_n
    loads = [s[0] + 0.5 * front - lateral_front, s[1] + 0.5 * front + lateral_front,
             s[2] + 0.5 * rear - lateral_rear, s[3] + 0.5 * rear + lateral_rear]
    return [load if load > 0.0 else 0.0 for load in loads]


def rolling_resistance_torque_nm(load_n: float, wheel_speed_rad_s: float, wheel_radius_m: float,
                                 coefficient: float, speed_floor_m_s: float) -> float:
    """f_r·F_z·r against the rotation, linear within ±v_ε of surface speed [N·m]."""
    surface = wheel_speed_rad_s * wheel_radius_m
    share = surface / speed_floor_m_s
    share = share if share < 1.0 else 1.0
    share = share if share > -1.0 else -1.0
    return coefficient * load_n * wheel_radius_m * share


def grade_acceleration_m_s2(grade_rad: float, gravity_m_s2: float) -> float:
    """Gravity along a road rising by γ: −g·sin γ [m/s²] (a car rolling uphill slows)."""
    return -gravity_m_s2 * math.sin(grade_rad)
