"""Physical parameters of the four-wheel car, frozen and validated (``--vehicle four-wheel``).

One :class:`VehicleParams` holds every constant the four-wheel physics needs, units in the names,
in the style of :class:`abs_plant.params.PlantParams`. The defaults are a typical mid-size
passenger car; each field says where its value comes from:

* [R] R. Rajamani, *Vehicle Dynamics and Control*, 2nd ed., Springer 2012: the example car of
  its lateral-dynamics chapters (m = 1573 kg, I_z = 2873 kg·m², l_f = 1.10 m, l_r = 1.58 m).
* [G] T. D. Gillespie, *Fundamentals of Vehicle Dynamics*, SAE 1992: typical centre-of-gravity
  heights (0.5–0.6 m for sedans), track widths, wheel inertias and drag figures.
* [P] H. B. Pacejka, *Tire and Vehicle Dynamics*, 3rd ed., 2012: cornering stiffness of a
  passenger-car tyre at nominal load, roughly 15–20 per rad per unit load, and about 0.6 of its
  longitudinal slip stiffness.
* [T] The paper's Table III, where the four-wheel car keeps the quarter-car's value (the
  hydraulic actuator's time constant and dead time, the wheel's viscous friction, T_max).
* [B] A bench choice, not a measured car: said where used.

The brake-force distribution is a fixed proportioning: the driver's pedal gives
``pedal_front_share`` of the demand per front wheel and ``pedal_rear_share`` per rear wheel
(the demand on the wire is per axle). The driver model's constants are here too, because the
driver is part of the simulated world, not of the ECU.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from abs_plant._checks import non_negative, positive
from abs_plant.errors import ParameterError
from abs_plant.params import PAPER_HYDRAULIC_TIME_CONSTANT_S, PlantParams


@dataclass(frozen=True, slots=True)
class VehicleParams:
    """Constants of the four-wheel car, its tyres, its brakes and its driver.

    Body and geometry
    -----------------
    mass_kg : float > 0 [kg]
        Vehicle mass m with driver and test equipment. 1573 kg [R].
    yaw_inertia_kg_m2 : float > 0 [kg·m²]
        Yaw moment of inertia I_z. 2873 kg·m² [R].
    cog_to_front_axle_m, cog_to_rear_axle_m : float > 0 [m]
        l_f and l_r; the wheelbase is their sum. 1.10 m and 1.58 m [R]: 59 % of the static load
        on the front axle, as a front-engined car.
    cog_height_m : float > 0 [m]
        h, for the longitudinal load transfer m·h·a_x/L. 0.55 m [G].
    track_width_m : float > 0 [m]
        Distance between the left and right wheels (both axles). 1.55 m [G].
    frontal_area_m2, drag_coefficient, air_density_kg_m3 : float >= 0
        ½·ρ·A·C_d·u² of air drag. 2.2 m², 0.30, 1.225 kg/m³ [G]. Unlike the paper's
        quarter car, the whole car's area acts on the whole car's mass.
    gravity_m_s2 : float > 0 [m/s²]
        9.81.

    Wheels and tyres
    ----------------
    wheel_radius_m : float > 0 [m]
        Rolling radius r, all four wheels. 0.30 m: a 205/55 R16 tyre [G].
    wheel_inertia_kg_m2 : float > 0 [kg·m²]
        J of wheel, tyre, disc and hub (eq. 8). 1.0 kg·m² [G].
    wheel_viscous_friction_nm_s_rad : float >= 0 [N·m·s/rad]
        f_w of (8). 0.08 [T].
    slip_speed_floor_m_s : float > 0 [m/s]
        v_ε of the regularised slip (as the quarter car's). 0.5 m/s.
    lateral_slip_weight : float > 0 [1]
        κ of the combined-slip tyre (:mod:`abs_plant.four_wheel_tyre`): the lateral slip
        tan α counts κ-fold in the resultant slip, so the cornering stiffness per unit load is
        κ·a·(b − c) of the surface's Burckhardt curve: 18 /rad on dry asphalt for 0.6 [P].

    Brakes and pedal
    ----------------
    hydraulic_time_constant_s, hydraulic_dead_time_s : float >= 0 [s]
        Each channel's lag and dead time, (10) of the paper. 14.3 ms each [T].
    hydraulic_gain : float > 0 [1]
        1 [T].
    max_brake_torque_nm : float > 0 [N·m]
        T_max of every channel. 4000 N·m [T].
    pedal_front_share, pedal_rear_share : float within [0, 1] [1]
        Wheel torque per front / rear wheel as a share of the pedal demand. 0.75 and 0.35 [B]:
        with the default full pedal of 4000 N·m that is 3000 / 1400 N·m, above what locks
        either axle on dry asphalt (about 1900 / 800 N·m under the load transfer), as a full
        sudden application must be.

    Driver (:mod:`abs_plant.four_wheel_driver`)
    -------------------------------------------
    steering_ratio : float > 0 [1]
        Steering-wheel angle over road-wheel angle. 16 [G].
    driver_preview_time_s : float > 0 [s]
        The driver aims at the lane centre this far ahead. 1.0 s [B].
    driver_min_preview_m : float > 0 [m]
        Shortest preview distance (at low speed). 5 m [B].
    driver_reaction_time_s : float >= 0 [s]
        The driver sees the car's position this late. 0.2 s [B] (a trained test driver who
        expects the pull).
    driver_steering_rate_deg_s : float > 0 [°/s]
        Fastest steering-wheel motion. 600 °/s [B].
    """

    mass_kg: float = 1573.0
    yaw_inertia_kg_m2: float = 2873.0
    cog_to_front_axle_m: float = 1.10
    cog_to_rear_axle_m: float = 1.58
    cog_height_m: float = 0.55
    track_width_m: float = 1.55
    frontal_area_m2: float = 2.2
    drag_coefficient: float = 0.30
    air_density_kg_m3: float = 1.225
    gravity_m_s2: float = 9.81
    wheel_radius_m: float = 0.30
    wheel_inertia_kg_m2: float = 1.0
    wheel_viscous_friction_nm_s_rad: float = 0.08
    slip_speed_floor_m_s: float = 0.5
    lateral_slip_weight: float = 0.6
    hydraulic_time_constant_s: float = PAPER_HYDRAULIC_TIME_CONSTANT_S
    hydraulic_dead_time_s: float = PAPER_HYDRAULIC_TIME_CONSTANT_S
    hydraulic_gain: float = 1.0
    max_brake_torque_nm: float = 4000.0
    pedal_front_share: float = 0.75
    pedal_rear_share: float = 0.35
    steering_ratio: float = 16.0
    driver_preview_time_s: float = 0.5
    driver_min_preview_m: float = 5.0
    driver_reaction_time_s: float = 0.2
    driver_steering_rate_deg_s: float = 600.0

    def __post_init__(self) -> None:
        for name, unit, check in _FIELD_CHECKS:
            object.__setattr__(self, name, check(name, getattr(self, name), ParameterError, unit))
        for name in ("pedal_front_share", "pedal_rear_share"):
            if getattr(self, name) > 1.0:
                raise ParameterError(f"Expected {name} within [0, 1], but got "
                                     f"{getattr(self, name)!r}")

    # -- derived constants ---------------------------------------------------------------------

    @property
    def wheelbase_m(self) -> float:
        """L = l_f + l_r [m]."""
        return self.cog_to_front_axle_m + self.cog_to_rear_axle_m

    @property
    def static_front_wheel_load_n(self) -> float:
        """m·g·l_r / (2L) [N]: the normal load on one front wheel at rest."""
        weight = self.mass_kg * self.gravity_m_s2
        return weight * self.cog_to_rear_axle_m / (2.0 * self.wheelbase_m)

    @property
    def static_rear_wheel_load_n(self) -> float:
        """m·g·l_f / (2L) [N]: the normal load on one rear wheel at rest."""
        weight = self.mass_kg * self.gravity_m_s2
        return weight * self.cog_to_front_axle_m / (2.0 * self.wheelbase_m)

    @property
    def load_transfer_kg(self) -> float:
        """m·h / (2L) [kg]: normal load moved to each front wheel per m/s² of deceleration."""
        return self.mass_kg * self.cog_height_m / (2.0 * self.wheelbase_m)

    @property
    def drag_factor_kg_m(self) -> float:
        """½·ρ·A·C_d [kg/m]: drag force over u²."""
        return 0.5 * self.air_density_kg_m3 * self.frontal_area_m2 * self.drag_coefficient

    def actuator_params(self) -> PlantParams:
        """The hydraulic channel's constants in the form :class:`HydraulicActuator` reads."""
        return PlantParams(
            hydraulic_time_constant_s=self.hydraulic_time_constant_s,
            hydraulic_dead_time_s=self.hydraulic_dead_time_s,
            hydraulic_gain=self.hydraulic_gain,
            max_brake_torque_nm=self.max_brake_torque_nm,
        )

    # -- plain data ----------------------------------------------------------------------------

    def replace(self, **changes: float) -> VehicleParams:
        """A copy with some fields changed, validated like a new object."""
        return self.from_mapping({**self.to_mapping(), **changes})

    def to_mapping(self) -> dict[str, float]:
        """All fields as a plain dict (scenario files, summaries)."""
        return {f.name: float(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> VehicleParams:
        """Build from a dict of field names, refusing unknown names.

        Raises
        ------
        ParameterError
            An unknown field name, or a value out of range.
        """
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(mapping) - known)
        if unknown:
            raise ParameterError(
                f"Expected vehicle parameters among {sorted(known)}, but got unknown {unknown}"
            )
        return cls(**mapping)


_FIELD_CHECKS = (
    ("mass_kg", "kg", positive),
    ("yaw_inertia_kg_m2", "kg·m²", positive),
    ("cog_to_front_axle_m", "m", positive),
    ("cog_to_rear_axle_m", "m", positive),
    ("cog_height_m", "m", positive),
    ("track_width_m", "m", positive),
    ("frontal_area_m2", "m²", non_negative),
    ("drag_coefficient", "", non_negative),
    ("air_density_kg_m3", "kg/m³", non_negative),
    ("gravity_m_s2", "m/s²", positive),
    ("wheel_radius_m", "m", positive),
    ("wheel_inertia_kg_m2", "kg·m²", positive),
    ("wheel_viscous_friction_nm_s_rad", "N·m·s/rad", non_negative),
    ("slip_speed_floor_m_s", "m/s", positive),
    ("lateral_slip_weight", "", positive),
    ("hydraulic_time_constant_s", "s", non_negative),
    ("hydraulic_dead_time_s", "s", non_negative),
    ("hydraulic_gain", "", positive),
    ("max_brake_torque_nm", "N·m", positive),
    ("pedal_front_share", "", non_negative),
    ("pedal_rear_share", "", non_negative),
    ("steering_ratio", "", positive),
    ("driver_preview_time_s", "s", positive),
    ("driver_min_preview_m", "m", positive),
    ("driver_reaction_time_s", "s", non_negative),
    ("driver_steering_rate_deg_s", "°/s", positive),
)
