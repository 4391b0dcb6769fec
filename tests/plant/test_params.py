"""Plant parameters: Table III defaults, derived quantities, and one validation per field."""

from __future__ import annotations

import dataclasses
import math

import pytest

from abs_plant import ParameterError, PlantError, PlantParams


def test_defaults_are_table_iii() -> None:
    p = PlantParams()
    assert (p.mass_kg, p.wheel_inertia_kg_m2, p.wheel_radius_m) == (450.0, 1.6, 0.32)
    assert p.wheel_viscous_friction_nm_s_rad == 0.08
    assert p.hydraulic_time_constant_s == 0.0143
    assert p.hydraulic_dead_time_s == p.hydraulic_time_constant_s  # (10): e^{−τs} with the same τ
    assert (p.gravity_m_s2, p.hydraulic_gain, p.max_brake_torque_nm) == (9.81, 1.0, 4000.0)
    assert (p.frontal_area_m2, p.air_density_kg_m3, p.drag_coefficient) == (2.04, 1.225, 0.539)
    # Table III's "actuator pole 70" is 1/τ.
    assert 1.0 / p.hydraulic_time_constant_s == pytest.approx(70.0, abs=0.2)


def test_derived_quantities() -> None:
    p = PlantParams()
    assert p.normal_force_n == pytest.approx(450.0 * 9.81)
    assert p.drag_factor_kg_m == pytest.approx(0.5 * 1.225 * 2.04 * 0.539)


# (field, a value that must be refused, the condition the message must state)
_BAD_VALUES = [
    ("mass_kg", -450.0, "> 0"),
    ("mass_kg", 0.0, "> 0"),
    ("wheel_inertia_kg_m2", 0.0, "> 0"),
    ("wheel_radius_m", -0.32, "> 0"),
    ("wheel_viscous_friction_nm_s_rad", -0.08, ">= 0"),
    ("gravity_m_s2", 0.0, "> 0"),
    ("frontal_area_m2", -2.04, ">= 0"),
    ("air_density_kg_m3", -1.0, ">= 0"),
    ("drag_coefficient", -0.5, ">= 0"),
    ("hydraulic_time_constant_s", -0.0143, ">= 0"),
    ("hydraulic_dead_time_s", -0.001, ">= 0"),
    ("hydraulic_gain", 0.0, "> 0"),
    ("max_brake_torque_nm", -4000.0, "> 0"),
    ("slip_speed_floor_m_s", 0.0, "> 0"),
]


def test_every_field_has_a_bad_value_case() -> None:
    assert {name for name, _, _ in _BAD_VALUES} == {
        f.name for f in dataclasses.fields(PlantParams)
    }


@pytest.mark.parametrize(("name", "value", "condition"), _BAD_VALUES)
def test_out_of_range_is_refused_naming_field_and_value(
    name: str, value: float, condition: str
) -> None:
    with pytest.raises(ParameterError) as info:
        PlantParams(**{name: value})
    message = str(info.value)
    assert message.startswith(f"Expected {name} {condition}")
    assert message.endswith(f"but got {value!r}")


def test_mass_message_is_the_documented_one() -> None:
    with pytest.raises(ParameterError, match=r"^Expected mass_kg > 0 \[kg\], but got -450.0$"):
        PlantParams(mass_kg=-450.0)


@pytest.mark.parametrize("value", [math.nan, math.inf, "450", True, None])
def test_non_numbers_are_refused(value: object) -> None:
    with pytest.raises(ParameterError, match="mass_kg"):
        PlantParams(mass_kg=value)  # type: ignore[arg-type]


def test_error_is_both_plant_error_and_value_error() -> None:
    with pytest.raises(PlantError):
        PlantParams(mass_kg=-1.0)
    with pytest.raises(ValueError):
        PlantParams(mass_kg=-1.0)


def test_ints_become_floats_and_object_is_frozen() -> None:
    p = PlantParams(mass_kg=450)
    assert type(p.mass_kg) is float
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.mass_kg = 1.0  # type: ignore[misc]


def test_replace_and_mapping_round_trip() -> None:
    p = PlantParams().replace(mass_kg=400.0)
    assert p.mass_kg == 400.0
    assert PlantParams.from_mapping(p.to_mapping()) == p
    with pytest.raises(ParameterError, match="unknown"):
        PlantParams.from_mapping({"mass": 400.0})
    with pytest.raises(ParameterError, match="mass_kg"):
        PlantParams().replace(mass_kg=-1.0)
