"""The state sizes the Python core states are the C struct's, part by part, for every vehicle.

:meth:`abs_ecu.core.EcuCore.state_c_size_bytes` says how many bytes each part of the state
takes as an MCU holds it (the C widths, no padding); the C core's state struct, sized for the
largest vehicle, holds each part in exactly that many bytes of the fields the vehicle uses
(:meth:`abs_ecu.c_core.CEcuCore.state_leaf_bytes`: the same fields the differential tests
compare by name). The controllers' statement is theirs
(:attr:`~abs_ecu.controller_interface.SlipController.state_c_size_bytes`): it also counts the
fuzzy PI's per-tick gains, which the C derives once and keeps with the configuration
(``abs_controller_env_t``), so it is left out here.
"""

from __future__ import annotations

import pytest

from abs_ecu.c_core import CEcuCore
from abs_ecu.core import EcuCore
from abs_ecu.variants import CONTROLLER_TABLE


@pytest.mark.parametrize(("vehicle", "options"), [
    ("quarter-car", {}), ("quarter-car", {"slip_target": "adaptive"}),
    ("four-wheel", {}), ("four-wheel", {"rear_axle": "individual", "slip_target": "fixed"}),
])
@pytest.mark.parametrize("controller", list(CONTROLLER_TABLE))
def test_stated_state_sizes_are_the_c_structs(vehicle: str, options: dict[str, str],
                                              controller: str) -> None:
    stated = EcuCore(controller=controller, vehicle=vehicle, **options).state_c_size_bytes()
    leaves = CEcuCore(controller=controller, vehicle=vehicle, **options).state_leaf_bytes()
    parts: dict[str, int] = {}
    for name, size in leaves.items():
        part = name.split(".")[0].split("[")[0]
        parts[part] = parts.get(part, 0) + size
    del parts["controllers"]
    assert {part: size for part, size in stated.items() if size and part != "controllers"} \
        == parts
