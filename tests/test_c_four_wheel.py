"""Python firmware ≡ C firmware for what issue 12 added: the four-wheel ECU and the adaptive slip
target of the quarter car's ECU, every output frame and every state field at every event.

Closed loops around the four-wheel car (μ-split with the 4-channel brake, a μ-jump with the
3-channel brake and the rear axle individual, cobblestone; sensor noise and bias as in
``abs-bench r13``), seeded random streams of the three supervised inputs (every disturbance
their supervision handles), and the quarter car's ECU with ``slip_target="adaptive"`` closed
around the quarter car on the surfaces where the target moves. About a minute on a 2-core
machine.
"""

from __future__ import annotations

import pytest

from abs_bench.firmware.cdiff import compare_apps
from abs_bench.firmware.cdiff_four_wheel import (
    FourWheelStreamMix,
    closed_loop_four_wheel,
    compare_four_wheel_apps,
    random_four_wheel_events,
)
from abs_bench.reports.r13 import SENSORS
from abs_bench.runs.inprocess import run_inprocess
from abs_dbc import Frame
from abs_ecu.app import EcuApp
from abs_ecu.c_core import CEcuApp
from abs_ecu.c_four_wheel import CFourWheelEcuApp
from abs_ecu.core import EcuCore
from abs_ecu.four_wheel_core import FourWheelCore
from abs_plant.driver import PedalProfile
from abs_plant.four_wheel_scenario import FourWheelScenario, parse_sides
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario

PEDAL_STEP = PedalProfile.parse("0@0,0@0.2,4000@0.2")


@pytest.mark.parametrize(("road", "controller", "slip_target", "rear_axle", "channels"), [
    ("dry_asphalt/snow", "flc-vzlc", "adaptive", None, 4),
    ("dry_asphalt,snow@8", "pid", "fixed", "individual", 3),
    ("cobblestone", "flc-vzlc", "adaptive", None, 4),
])
def test_four_wheel_closed_loop(road: str, controller: str, slip_target: str,
                                rear_axle: str | None, channels: int) -> None:
    left, right = parse_sides(road)
    scenario = FourWheelScenario(initial_speed_m_s=13.9, road_left=left, road_right=right,
                                 end_time_s=1.5, pedal=PEDAL_STEP, channels=channels, **SENSORS)
    ticks, mismatch, same_trace = closed_loop_four_wheel(scenario, controller, slip_target,
                                                         rear_axle)
    assert mismatch is None, mismatch.describe()
    assert ticks == 1500 and same_trace


#: Rare disturbances: the stream stays in ACTIVE long enough to exercise the control path.
RARE = FourWheelStreamMix(crc=0.001, length=0.0005, counter_repeat=0.0005, counter_jump=0.0005,
                          implausible=0.0003, missing=0.002, garbage=0.005, silence=0.0002,
                          hello=0.001)


@pytest.mark.parametrize("controller", ["flc-vzlc", "pid", "bang-bang"])
@pytest.mark.parametrize("mix", [FourWheelStreamMix(), RARE], ids=["frequent", "rare"])
def test_four_wheel_random_frame_streams(controller: str, mix: FourWheelStreamMix) -> None:
    seed = {"flc-vzlc": 1, "pid": 2, "bang-bang": 3}[controller] + (10 if mix is RARE else 0)
    events = random_four_wheel_events(seed, 2000, mix)
    ticks, mismatch = compare_four_wheel_apps(
        events, EcuApp(FourWheelCore(controller=controller)),
        CFourWheelEcuApp(controller=controller))
    assert mismatch is None, mismatch.describe()
    assert ticks > 1900


class _Tap:
    def __init__(self, app: EcuApp[FourWheelCore]) -> None:
        self.app = app
        self.inputs: list[Frame] = []

    def on_frame(self, frame: Frame) -> list[Frame]:
        self.inputs.append(frame)
        return self.app.on_frame(frame)


@pytest.mark.parametrize(("surface", "controller"), [
    ("cobblestone", "flc-vzlc"), ("dry_asphalt", "pid"), ("wet_asphalt,snow@20", "flc-vzlc"),
])
def test_quarter_car_adaptive_slip_target_closed_loop(surface: str, controller: str) -> None:
    scenario = Scenario(road=SurfaceProfile.parse(surface), end_time_s=2.0,
                        wheel_speed_noise_rad_s=0.05, vehicle_speed_noise_m_s=0.01, noise_seed=7)

    def python() -> EcuApp[FourWheelCore]:
        return EcuApp(EcuCore(controller=controller, slip_target="adaptive"))

    tap = _Tap(python())
    python_run = run_inprocess(scenario, tap)
    _count, ticks, mismatch = compare_apps(
        tap.inputs, python(), CEcuApp(controller=controller, slip_target="adaptive"))
    assert mismatch is None, mismatch.describe()
    c_run = run_inprocess(scenario, CEcuApp(controller=controller, slip_target="adaptive"))
    assert ticks > 1000 and python_run.trace.tobytes() == c_run.trace.tobytes()
    # The target did move (else this would test the fixed one again).
    assert tap.app.core.slip_target is not None
    assert tap.app.core.slip_target.state.surface_class != 0
