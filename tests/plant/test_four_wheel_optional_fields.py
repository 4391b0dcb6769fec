"""The four-wheel scenario's optional fields are declared once (``OPTIONAL_FIELDS``), and what
reads them (the plain form, campaigns, the fused loop) reads that declaration."""

from __future__ import annotations

import dataclasses

import pytest

from abs_bench.campaigns.spec import vehicle_fields
from abs_bench.runs import closed_loop_four_wheel
from abs_plant.errors import ScenarioError
from abs_plant.four_wheel_scenario import (
    CAMPAIGN_FIELDS,
    FOUR_WHEEL,
    OPTIONAL_FIELDS,
    FourWheelScenario,
)

#: The plain form's one key for two fields: the road of both sides.
_ROAD = {"road_left": "surface", "road_right": "surface"}


def _written_by_default() -> set[str]:
    return set(FourWheelScenario().to_mapping())


def test_a_field_left_out_of_the_plain_form_is_declared() -> None:
    """A field of the scenario either is in the default scenario's plain form or is declared
    optional, never both and never neither: a new field with a default that ``to_mapping``
    leaves out fails here until it is declared (and so known to from_mapping, campaigns and
    the fused loop)."""
    written = _written_by_default()
    declared = {item.name for item in OPTIONAL_FIELDS}
    undeclared_optional = []
    declared_but_written = []
    for item in dataclasses.fields(FourWheelScenario):
        in_plain_form = _ROAD.get(item.name, item.name) in written
        if not in_plain_form and item.name not in declared:
            undeclared_optional.append(item.name)
        if in_plain_form and item.name in declared:
            declared_but_written.append(item.name)
    assert undeclared_optional == []
    assert declared_but_written == []


def test_every_declared_field_is_a_field_left_out_at_its_default() -> None:
    names = [item.name for item in OPTIONAL_FIELDS]
    assert len(names) == len(set(names))
    assert set(names) <= {item.name for item in dataclasses.fields(FourWheelScenario)}
    written = _written_by_default()
    assert [item.key for item in OPTIONAL_FIELDS if item.key in written] == []


def test_from_mapping_knows_the_plain_form_and_the_declared_keys() -> None:
    """The fields a scenario file may have are the default's plain form's and the declared
    ones' (the message lists them sorted)."""
    expected = sorted(_written_by_default()
                      | {item.key for item in OPTIONAL_FIELDS if item.key is not None})
    with pytest.raises(ScenarioError) as caught:
        FourWheelScenario.from_mapping({"vehicle": FOUR_WHEEL, "bogus": 1})
    assert str(caught.value) == (f"Expected four-wheel scenario fields among {expected}, but "
                                 f"got unknown ['bogus']")


def test_campaigns_and_the_fused_loop_read_the_declaration() -> None:
    fields = vehicle_fields(FOUR_WHEEL)
    assert fields[len(fields) - len(CAMPAIGN_FIELDS):] == CAMPAIGN_FIELDS
    at_default_only = {item.name for item in OPTIONAL_FIELDS if not item.fused}
    assert at_default_only == closed_loop_four_wheel.AT_DEFAULT_ONLY
    fused = {item.name for item in OPTIONAL_FIELDS if item.fused}
    assert fused <= closed_loop_four_wheel.KNOWN_SCENARIO_FIELDS
