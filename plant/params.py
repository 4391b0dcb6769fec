"""Physical parameters of the braking quarter-car (the paper's Table III), frozen and validated.

One :class:`PlantParams` holds every constant the physics needs, with its unit in its name. The
defaults are Table III. Three Table III rows live elsewhere on purpose: the initial speed
v0 = 30 m/s is a property of a run (``Scenario.initial_speed_m_s``), the desired slip
λ_r = 0.1 belongs to the controller (``abs_ecu``), and the "actuator pole 70" is not a separate
parameter but 1/τ = 1/0.0143 s ≈ 69.9 rad/s. Two parameters are not in the paper and are
documented where they are used: the dead time of the actuator (the paper's (10) writes
e^{−τs} with the hydraulic time constant itself, so the default equals τ) and the speed floor
used to regularise the slip at standstill.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from abs_plant._checks import non_negative, positive
from abs_plant.errors import ParameterError

#: Table III: hydraulic time constant τ [s].
PAPER_HYDRAULIC_TIME_CONSTANT_S = 0.0143


@dataclass(frozen=True, slots=True)
class PlantParams:
    """Constants of the quarter-car, its wheel, the air and the hydraulic brake.

    Parameters
    ----------
    mass_kg : float > 0 [kg]
        Quarter-car mass m carried by the wheel; also sets the normal load F_N = m·g.
    wheel_inertia_kg_m2 : float > 0 [kg·m²]
        Moment of inertia J of the wheel.
    wheel_radius_m : float > 0 [m]
        Rolling radius r.
    wheel_viscous_friction_nm_s_rad : float >= 0 [N·m·s/rad]
        Viscous wheel friction f_w of (8).
    gravity_m_s2 : float > 0 [m/s²]
        Gravitational acceleration g.
    frontal_area_m2 : float >= 0 [m²]
        Projected area A of the drag term ½·ρ·A·C_d·v². The paper applies the whole car's area
        to the quarter-car mass; so do we (it is what reproduces its Table IV).
    air_density_kg_m3 : float >= 0 [kg/m³]
        Air density ρ.
    drag_coefficient : float >= 0 [1]
        Aerodynamic drag coefficient C_d.
    hydraulic_time_constant_s : float >= 0 [s]
        Time constant τ of the first-order brake lag k/(τs + 1) in (10). 0 means no lag (an
        ideal actuator, used by physics checks).
    hydraulic_dead_time_s : float >= 0 [s]
        Dead time of e^{−sT_d} in (10). The paper uses the same symbol τ as the lag, so the
        default equals τ = 14.3 ms. It is realised in whole plant sub-steps (see
        :mod:`abs_plant.actuator`).
    hydraulic_gain : float > 0 [1]
        Gain k from commanded to applied brake torque.
    max_brake_torque_nm : float > 0 [N·m]
        T_max: the applied torque is held in 0 ≤ T_b ≤ T_max.
    slip_speed_floor_m_s : float > 0 [m/s]
        v_ε of the regularised slip λ = (v − r·ω) / max(v, v_ε); below it the tyre force fades
        to zero with the vehicle speed instead of dividing by zero. 0.5 m/s lies below the
        paper's ABS cut-out speed of 1.11 m/s, so it never changes a default run.
    """

    mass_kg: float = 450.0
    wheel_inertia_kg_m2: float = 1.6
    wheel_radius_m: float = 0.32
    wheel_viscous_friction_nm_s_rad: float = 0.08
    gravity_m_s2: float = 9.81
    frontal_area_m2: float = 2.04
    air_density_kg_m3: float = 1.225
    drag_coefficient: float = 0.539
    hydraulic_time_constant_s: float = PAPER_HYDRAULIC_TIME_CONSTANT_S
    hydraulic_dead_time_s: float = PAPER_HYDRAULIC_TIME_CONSTANT_S
    hydraulic_gain: float = 1.0
    max_brake_torque_nm: float = 4000.0
    slip_speed_floor_m_s: float = 0.5

    def __post_init__(self) -> None:
        for name, unit, check in _FIELD_CHECKS:
            # Coerce ints to float so the hot loop only ever sees floats.
            object.__setattr__(self, name, check(name, getattr(self, name), ParameterError, unit))

    @property
    def normal_force_n(self) -> float:
        """F_N = m·g [N]: the normal load on the tyre."""
        return self.mass_kg * self.gravity_m_s2

    @property
    def drag_factor_kg_m(self) -> float:
        """½·ρ·A·C_d [kg/m], so that the drag force is this times v²."""
        return 0.5 * self.air_density_kg_m3 * self.frontal_area_m2 * self.drag_coefficient

    def replace(self, **changes: float) -> PlantParams:
        """Return a copy with some fields changed, validated like a new object."""
        return self.from_mapping({**self.to_mapping(), **changes})

    def to_mapping(self) -> dict[str, float]:
        """All fields as a plain dict (for scenario files and run summaries)."""
        return {field.name: float(getattr(self, field.name)) for field in dataclasses.fields(self)}

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> PlantParams:
        """Build from a dict of field names, refusing unknown names.

        Raises
        ------
        ParameterError
            An unknown field name, or a value out of range.
        """
        known = {field.name for field in dataclasses.fields(cls)}
        unknown = sorted(set(mapping) - known)
        if unknown:
            raise ParameterError(
                f"Expected plant parameters among {sorted(known)}, but got unknown {unknown}"
            )
        return cls(**mapping)


_FIELD_CHECKS = (
    ("mass_kg", "kg", positive),
    ("wheel_inertia_kg_m2", "kg·m²", positive),
    ("wheel_radius_m", "m", positive),
    ("wheel_viscous_friction_nm_s_rad", "N·m·s/rad", non_negative),
    ("gravity_m_s2", "m/s²", positive),
    ("frontal_area_m2", "m²", non_negative),
    ("air_density_kg_m3", "kg/m³", non_negative),
    ("drag_coefficient", "", non_negative),
    ("hydraulic_time_constant_s", "s", non_negative),
    ("hydraulic_dead_time_s", "s", non_negative),
    ("hydraulic_gain", "", positive),
    ("max_brake_torque_nm", "N·m", positive),
    ("slip_speed_floor_m_s", "m/s", positive),
)
