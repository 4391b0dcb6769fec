"""Shared pytest set-up for the whole suite.

Keep fixtures here small and generic; the plumbing that runs ``bus``-marked tests on a real
SocketCAN vcan0 (inside the User-Mode Linux sandbox where the kernel has no CAN) is a plugin of its
own, :mod:`abs_bench.sandbox.pytest_plugin`, which also provides the ``uml_sandbox`` fixture.

The ``car`` fixture runs a test once per vehicle of the bench (:data:`abs_dbc.vehicles.VEHICLES`):
the suites that apply to any car (plant app, node, trace, lockstep over the bus, foreign
commands, faults…) take it instead of naming one.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pytest

from abs_dbc import Frame, default_codec
from abs_dbc.vehicles import VEHICLES, WireMap
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_plant.vehicle import VehicleEntry, plant_vehicle

pytest_plugins = ["abs_bench.sandbox.pytest_plugin"]


@dataclass(frozen=True)
class Car:
    """One vehicle, as a test sees it: its plant entry, its wire map and frames to forge."""

    name: str
    entry: VehicleEntry
    wire: WireMap

    @property
    def tick_message(self) -> str:
        """The frame a tick answers (``WheelSpeed``, ``WheelSpeeds4W``)."""
        return self.wire.tick_message()

    @property
    def command_message(self) -> str:
        return self.wire.message("command")

    def scenario(self, **fields: Any) -> Any:
        """The vehicle's scenario with ``fields`` (its own names) changed."""
        return self.entry.scenario_type(**fields)

    def ecu(self, tick_s: float = 0.001, core: str = "python",
            controller: str = "flc-vzlc") -> Any:
        """A fresh in-process ECU application of this vehicle."""
        from abs_bench.runs.controllers import make_ecu_app

        return make_ecu_app(controller, tick_s, core, vehicle=self.name)

    def command(self, counter: int, torque_nm: float) -> Frame:
        """A valid command (E2E right) with ``torque_nm`` on every corner."""
        rx = default_codec().message(self.command_message)
        corners = set(self.wire.signals(self.command_message))
        values = {name: (torque_nm if name in corners else 0) for name in rx.signal_names}
        values[str(rx.spec.counter_signal)] = counter
        frame: Frame = rx.frame(**values)
        return frame


@pytest.fixture(params=tuple(VEHICLES))
def car(request: pytest.FixtureRequest) -> Car:
    """Each vehicle of the bench in turn."""
    name: str = request.param
    return Car(name, plant_vehicle(name), vehicle_description(name).wire)
