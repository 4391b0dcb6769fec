"""A new controller is one file and one table entry, and runs in the closed loop at once.

:mod:`example_controller` (beside this test) is a controller written as a contributor would;
the test adds its one entry to :data:`abs_ecu.variants.CONTROLLER_TABLE` and closes the loop
around both vehicles with it, through the real frames. The table imports a controller's module
only when the controller is asked for (python-can's interface table is the model), checked here
in a fresh interpreter.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from abs_bench.runs.inprocess import run_inprocess
from abs_dbc import Frame, default_codec
from abs_ecu import variants
from abs_ecu.app import EcuApp
from abs_ecu.core import EcuCore
from abs_plant.driver import PedalProfile
from abs_plant.four_wheel_scenario import FourWheelScenario, parse_sides
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario

NAME = "integral-slip"
CODEC = default_codec()


@pytest.fixture
def added(monkeypatch: pytest.MonkeyPatch) -> None:
    """The one entry a contributor adds to the table."""
    monkeypatch.syspath_prepend(str(__import__("pathlib").Path(__file__).parent))
    monkeypatch.setitem(variants.CONTROLLER_TABLE, NAME,
                        "example_controller:IntegralSlipController")


class _Commands:
    """Records the torque commands' AbsActive flags (or masks) the ECU sent."""

    def __init__(self, message: str, signal: str) -> None:
        self.frame_id = CODEC.frame_id(message)
        self.signal = signal
        self.active: list[int] = []

    def __call__(self, t_s: float, frame: Frame, sender: str) -> None:
        if frame.arbitration_id == self.frame_id:
            rx = CODEC.decode(frame.arbitration_id, frame.data, scaling=False)
            self.active.append(int(rx.signals[self.signal]))


@pytest.mark.usefixtures("added")
def test_the_new_controller_brakes_the_quarter_car() -> None:
    assert NAME in variants.CONTROLLERS and variants.CONTROLLERS[NAME].name == NAME
    app = EcuApp(EcuCore(controller=NAME))
    commands = _Commands("BrakeTorqueCmd", "AbsActive")
    result = run_inprocess(Scenario(road=SurfaceProfile.uniform("dry_asphalt")), app,
                           listener=commands)
    trace = result.trace
    assert type(app.core.controllers[0]).__name__ == "IntegralSlipController"
    assert sum(commands.active) > 1000  # the new law was in control for most of the stop
    # It brakes (the car slows from 30 m/s to below a third of it) without locking the wheel.
    assert trace["vehicle_speed_m_s"][-1] < 10.0
    active = trace[np.asarray(trace["t_s"]) > 0.5]
    assert np.mean(active["wheel_locked"]) < 0.05
    # An integral law on the slip error holds the slip at λ_d = 0.1 once it has built up.
    assert 0.08 < float(np.mean(active["slip"])) < 0.12


@pytest.mark.usefixtures("added")
def test_the_new_controller_brakes_the_four_wheel_car() -> None:
    left, right = parse_sides("wet_asphalt")
    scenario = FourWheelScenario(initial_speed_m_s=13.9, road_left=left, road_right=right,
                                 end_time_s=1.5, pedal=PedalProfile.parse("4000@0"))
    app = EcuApp(EcuCore(controller=NAME, vehicle="four-wheel"))
    commands = _Commands("BrakeTorqueCmd4W", "AbsActiveMask")
    run_inprocess(scenario, app, listener=commands)
    assert all(type(c).__name__ == "IntegralSlipController" for c in app.core.controllers)
    assert max(commands.active) > 0  # a channel came under the new law's control


def test_a_controller_module_is_imported_only_when_asked_for() -> None:
    probe = ("import sys, abs_ecu.variants as v; "
             "print('abs_ecu.controller_pid' in sys.modules, 'pid' in list(v.CONTROLLERS), "
             "'abs_ecu.controller_pid' in sys.modules, v.CONTROLLERS['pid'].name, "
             "'abs_ecu.controller_pid' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False", "True", "False", "pid", "True"]
