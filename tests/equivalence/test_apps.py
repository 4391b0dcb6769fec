"""Python firmware ≡ C firmware on the host: every output and every state field at every tick.

For every vehicle, every controller and every layout: closed loops around the car (the quarter
car on four surfaces, noise-free and with sensor noise; the four-wheel car on μ-split, μ-jump
and cobblestone with its sensors' noise and bias, the 4-channel brake and the 3-channel one
with the rear axle select-low or individual, the adaptive and the fixed slip target) and
seeded random streams of each vehicle's supervised inputs (every disturbance the supervision
handles). For the quarter car besides: the fault scenarios of ``tests/ecu/test_core.py`` and
``tests/ecu/test_app.py`` on the core and the app; hypothesis-generated frame streams (garbage,
counter jumps, silences, pedal changes) of at least 10⁵ ticks per controller; and core-level
hypothesis inputs on the calibrations the ECU tests use.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import cast

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_bench.firmware import cdiff
from abs_bench.reports.accel_offsets import offset_scenario
from abs_bench.reports.r13 import SENSORS
from abs_bench.runs.inprocess import run_inprocess
from abs_ecu.app import EcuApp
from abs_ecu.c_core import CEcuApp
from abs_ecu.calibration import Calibration, default_calibration
from abs_ecu.codes import AbsState, RxCode
from abs_ecu.core import EcuCore
from abs_ecu.q15 import Q15_MAX
from abs_ecu.speed_source import EstimatedSpeed
from abs_ecu.supervision import Sample
from abs_ecu.variants import CONTROLLER_TABLE
from abs_plant.driver import PedalProfile
from abs_plant.four_wheel_scenario import FourWheelScenario, parse_sides
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario, parse_fault_list
from abs_plant.wheel_dropout import WHEEL_NAMES, WheelDropout

VARIANTS = tuple(CONTROLLER_TABLE)  # every controller of the table: a new one is held too
SURFACES = ("dry_asphalt", "wet_asphalt", "cobblestone", "snow")
STREAM_TICKS = 2500
STREAM_EXAMPLES = 40
TICKS_DONE: dict[str, int] = {}


@pytest.fixture(scope="module", autouse=True)
def _ticks_per_variant_reached() -> Iterator[None]:
    """Accounting: every variant whose stream test ran saw at least 10⁵ ticks."""
    yield
    for variant, ticks in TICKS_DONE.items():
        assert ticks >= 100_000, f"{variant}: only {ticks} random-stream ticks"


# -- closed loop ------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("surface", SURFACES)
@pytest.mark.parametrize("noisy", [False, True])
def test_closed_loop_flc_vzlc_on_every_surface(surface: str, noisy: bool) -> None:
    scenario = Scenario(road=SurfaceProfile.uniform(surface),
                        wheel_speed_noise_rad_s=0.05 if noisy else 0.0,
                        vehicle_speed_noise_m_s=0.01 if noisy else 0.0, noise_seed=11)
    _events, ticks, mismatch, same_trace = cdiff.closed_loop(scenario, "flc-vzlc")
    assert mismatch is None, mismatch.describe()
    assert ticks > 1000 and same_trace


@pytest.mark.slow
@pytest.mark.parametrize("variant", VARIANTS[1:])
@pytest.mark.parametrize("surface", ["dry_asphalt", "snow"])
def test_closed_loop_other_variants(variant: str, surface: str) -> None:
    scenario = Scenario(road=SurfaceProfile.parse("dry_asphalt,snow@20") if surface == "snow"
                        else SurfaceProfile.uniform(surface),
                        wheel_speed_noise_rad_s=0.05, vehicle_speed_noise_m_s=0.01, noise_seed=5)
    _events, ticks, mismatch, same_trace = cdiff.closed_loop(scenario, variant)
    assert mismatch is None, mismatch.describe()
    assert ticks > 1000 and same_trace


@pytest.mark.slow
def test_closed_loop_with_a_pedal_release_and_reapply() -> None:
    scenario = Scenario(pedal=PedalProfile.parse("4000@0,0@0.6,2500@1.0,4000@1.5"),
                        end_time_s=2.5)
    _events, _ticks, mismatch, same_trace = cdiff.closed_loop(scenario, "flc-vzlc")
    assert mismatch is None, mismatch.describe()
    assert same_trace


# -- fault scenarios of the ECU tests, on the core ------------------------------------------

V_MM_S = cdiff.V_MM_S
OMEGA_ROLLING = V_MM_S * 1000 // cdiff.RADIUS_MM
Driver = cdiff.Driver


def active(controller: str = "flc-vzlc") -> Driver:
    drv = Driver(cdiff.TwinCore(controller=controller))
    assert drv.tick().state is AbsState.ACTIVE
    return drv


@pytest.mark.parametrize("rx", [RxCode.CRC, RxCode.LENGTH, RxCode.RANGE])
def test_wheel_speed_frame_errors_to_fault(rx: RxCode) -> None:
    drv = active()
    states = [drv.tick(rx=rx).state for _ in range(5)]
    assert states[2] is AbsState.FAULT


def test_counter_repeats_jumps_implausible_steps_and_overspeed() -> None:
    drv = active()
    for _ in range(4):
        drv.tick(counter=(drv.ws_counter - 1) % 16)
    drv = active()
    drv.tick(counter=(drv.ws_counter + 2) % 16)
    drv.tick(counter=(drv.ws_counter + 3) % 16)
    drv = active()
    for _ in range(4):
        drv.tick(omega=OMEGA_ROLLING + 50_000)
    drv = active()
    for _ in range(4):
        drv.tick(omega=OMEGA_ROLLING * 2)


def test_isolated_errors_and_counter_saturation() -> None:
    drv = active()
    for k in range(1500):
        drv.tick(rx=RxCode.CRC if k % 5 == 0 else RxCode.OK)


def test_watchdog_before_and_after_the_first_frame() -> None:
    twin = cdiff.TwinCore()
    assert twin.watchdog().state is AbsState.STANDBY
    drv = active()
    assert drv.core.watchdog().state is AbsState.FAULT
    for _ in range(20):
        drv.tick()


@pytest.mark.parametrize("rx", [RxCode.CRC, RxCode.LENGTH, RxCode.RANGE])
def test_pedal_errors_counter_plausibility_and_timeout(rx: RxCode) -> None:
    drv = active()
    for _ in range(3):
        drv.pedal(rx=rx)
        drv.tick(pedal=False)
    drv = active()
    for _ in range(3):
        drv.pedal(counter=(drv.pedal_counter - 1) % 16)
    drv.tick(pedal=False)
    drv = active()
    for _ in range(3):
        drv.pedal(applied=0)
    drv.tick(pedal=False)
    drv = active()
    for _ in range(60):
        drv.tick(pedal=False)


@pytest.mark.slow
@pytest.mark.parametrize("controller", VARIANTS)
def test_recovery_after_one_second_and_latched_faults(controller: str) -> None:
    drv = active(controller)
    for _ in range(3):
        drv.tick(rx=RxCode.CRC)
    for _ in range(1100):
        drv.tick()
    drv.pedal_dnm = 0
    for _ in range(1100):
        drv.tick()
    drv.pedal_dnm = 40_000
    states = [drv.tick().state for _ in range(30)]
    assert AbsState.ACTIVE in states
    for _ in range(3):
        drv.tick(omega=OMEGA_ROLLING * 2)
    drv.pedal_dnm = 0
    for _ in range(1200):
        drv.tick()


def test_slow_speed_and_low_speed_off() -> None:
    drv = Driver(cdiff.TwinCore())
    v = 3000
    for _ in range(200):
        v -= 15
        drv.v, drv.omega = v, v * 1000 // cdiff.RADIUS_MM
        drv.tick()


# -- app level: the frame tests of tests/ecu/test_app.py -----------------------------------


@pytest.mark.slow
def test_garbage_and_corrupt_frames_at_the_app() -> None:
    events = cdiff.random_events(1234, 3000, cdiff.StreamMix(crc=0.2, length=0.1, garbage=0.3))
    _count, _ticks, mismatch = cdiff.compare_apps(events, EcuApp(), CEcuApp())
    assert mismatch is None, mismatch.describe()


def test_status_frames_of_given_outputs_and_hello() -> None:
    python, c = EcuApp(), CEcuApp()
    assert python.hello() == c.hello()
    events = cdiff.random_events(7, 300)
    cdiff.compare_apps(events, python, c)
    assert python.status_frames(python.core.outputs) == c.status_frames(c.core.outputs)
    assert python.ticks == c.ticks and python.core.outputs == c.core.outputs


# -- hypothesis-generated frame streams, ≥ 10⁵ ticks per variant ------------------------------

probability = st.one_of(st.just(0.0), st.floats(0.0005, 0.05))
mixes = st.builds(cdiff.StreamMix, crc=probability, length=probability,
                  out_of_range=probability, counter_repeat=probability,
                  counter_jump=probability, implausible=st.one_of(st.just(0.0),
                                                                 st.floats(0.0001, 0.002)),
                  garbage=probability, silence=st.one_of(st.just(0.0),
                                                         st.floats(0.0001, 0.005)),
                  hello=probability, pedal_change=st.floats(0.0, 0.2), pedal_bad=probability,
                  pedal_missing=probability)


@pytest.mark.slow
@pytest.mark.parametrize("variant", VARIANTS)
@settings(max_examples=STREAM_EXAMPLES, deadline=None, derandomize=True, database=None)
@given(seed=st.integers(0, 2**32 - 1), mix=mixes)
def test_random_frame_streams(variant: str, seed: int, mix: cdiff.StreamMix) -> None:
    events = cdiff.random_events(seed, STREAM_TICKS, mix)
    _count, ticks, mismatch = cdiff.compare_apps(events, EcuApp(EcuCore(controller=variant)),
                                                 CEcuApp(controller=variant))
    assert mismatch is None, mismatch.describe()
    TICKS_DONE[variant] = TICKS_DONE.get(variant, 0) + ticks


# -- core level on the calibrations the ECU tests use ---------------------------------------

WIDE: Calibration = default_calibration().replace(
    omega_noise_mrad_s=1 << 29, vehicle_noise_mm_s=1 << 29, wheel_overspeed_mm_s=1 << 29)
#: The first build at its extremes: it runs for the whole sequence (10 s, a band of 1 LSB), with
#: the fastest approach, the largest secant share and no slip-rate filter.
FIRST_BUILD = WIDE.replace(first_build_max_ms=10_000, first_build_exit_band_q15=1,
                           first_build_approach_ms=1, first_build_secant_share_q8=1023,
                           first_build_rate_shift=0)
NO_SCHEDULE = default_calibration().replace(gain_schedule=(), prefill_dnm=0,
                                            first_build_max_ms=0)


@pytest.mark.parametrize("calibration", [WIDE, FIRST_BUILD, NO_SCHEDULE],
                         ids=["wide", "first-build", "no-schedule-no-first-build"])
@pytest.mark.parametrize("variant", VARIANTS)
@settings(max_examples=15, deadline=None, derandomize=True, database=None)
@given(st.lists(st.tuples(st.integers(0, 40_000), st.integers(0, 32767),
                          st.integers(0, 40_000)), min_size=1, max_size=400))
def test_core_over_arbitrary_slip_and_demand(calibration: Calibration, variant: str,
                                             steps: list[tuple[int, int, int]]) -> None:
    twin = cdiff.TwinCore(calibration, variant)
    for k, (demand, slip, v) in enumerate(steps):
        if k % 10 == 0:
            twin.pedal(Sample(RxCode.OK, (k // 10) % 16, (1 if demand else 0, demand)))
        omega = (v * (32768 - slip) >> 15) * 1000 // cdiff.RADIUS_MM
        twin.step(Sample(RxCode.OK, k % 16, (omega, v)))


sample = st.builds(Sample, rx=st.sampled_from(list(RxCode)), counter=st.integers(-1, 15),
                   values=st.tuples(st.integers(0, 1_000_000), st.integers(0, 100_000)))
pedal = st.builds(Sample, rx=st.sampled_from(list(RxCode)), counter=st.integers(-1, 15),
                  values=st.tuples(st.integers(0, 1), st.integers(0, 40_000)))


@pytest.mark.parametrize("variant", VARIANTS)
@settings(max_examples=30, deadline=None, derandomize=True, database=None)
@given(st.lists(st.tuples(st.one_of(st.none(), pedal), sample, st.booleans()),
                min_size=1, max_size=300))
def test_core_over_arbitrary_samples(variant: str,
                                     steps: list[tuple[Sample | None, Sample, bool]]) -> None:
    twin = cdiff.TwinCore(controller=variant)
    for maybe_pedal, ws, watchdog in steps:
        if maybe_pedal is not None:
            twin.pedal(maybe_pedal)
        twin.step(ws)
        if watchdog:
            twin.watchdog()


def test_fixed_zero_variants() -> None:
    for z0 in (22643, 27000, 31038):
        drv = Driver(cdiff.TwinCore(controller="flc-vzlc-fixed", settings={"z0_q15": z0}))
        for _ in range(300):
            drv.tick()
        drv = Driver(cdiff.TwinCore(controller="flc-vzlc-fixed",
                                    settings={"z0_q15": z0, "gain_schedule": 1}))
        for _ in range(300):
            drv.tick()


@pytest.mark.slow
@pytest.mark.parametrize(("controller", "values"), [
    ("flc-vzlc", {"z0_schedule": 0}),
    ("flc-vzlc", {"gain_schedule": 0}),
    ("flc-vzlc", {"z0_schedule": 0, "gain_schedule": 0}),
    ("flc-vzlc-fixed", {"gain_schedule": 1}),
    ("pid", {"kp_dnm": 40000, "kd_dnm_us": 0, "speed_min_mm_s": 5000}),
    ("bang-bang", {"rate_dnm_per_ms": 120}),
])
def test_variant_settings_reach_the_c_core(controller: str, values: dict[str, int]) -> None:
    """Each declared setting changes the C core as it changes the Python one, closed loop.

    On zero and gain schedules that move with μ̂ (the packaged ones may hold one zero and the
    hand-set gains throughout, which would make their switches change nothing).
    """
    cal = default_calibration().replace(
        z0_schedule=((5000, 29491), (16000, 26214)),
        gain_schedule=((5000, 2560, 256000, 30), (16000, 3584, 179200, 50)))
    scenario = Scenario(road=SurfaceProfile.uniform("wet_asphalt"))
    python_run = run_inprocess(scenario, EcuApp(EcuCore(cal, controller=controller,
                                                        settings=values)))
    c_run = run_inprocess(scenario, CEcuApp(cal, controller=controller, settings=values))
    assert python_run.trace.tobytes() == c_run.trace.tobytes()
    default_run = run_inprocess(scenario, EcuApp(EcuCore(cal, controller=controller)))
    assert python_run.trace.tobytes() != default_run.trace.tobytes()  # the setting mattered
    drv = Driver(cdiff.TwinCore(controller=controller, settings=values))
    for _ in range(300):
        drv.tick()


# -- every vehicle, every controller, every layout --------------------------------------------

VEHICLES = ("quarter-car", "four-wheel")
PEDAL_STEP = PedalProfile.parse("0@0,0@0.2,4000@0.2")


def four_wheel_scenario(road: str, channels: int = 4) -> FourWheelScenario:
    left, right = parse_sides(road)
    return FourWheelScenario(initial_speed_m_s=13.9, road_left=left, road_right=right,
                             end_time_s=1.5, pedal=PEDAL_STEP, channels=channels, **SENSORS)


@pytest.mark.slow
@pytest.mark.parametrize("controller", VARIANTS)
@pytest.mark.parametrize("vehicle", VEHICLES)
def test_every_controller_on_every_vehicle(vehicle: str, controller: str) -> None:
    scenario = (four_wheel_scenario("dry_asphalt/snow") if vehicle == "four-wheel" else
                Scenario(road=SurfaceProfile.parse("wet_asphalt,snow@15"), end_time_s=2.0,
                         wheel_speed_noise_rad_s=0.05, vehicle_speed_noise_m_s=0.01,
                         noise_seed=3))
    _events, ticks, mismatch, same_trace = cdiff.closed_loop(scenario, controller,
                                                             vehicle=vehicle)
    assert mismatch is None, mismatch.describe()
    assert ticks > 1000 and same_trace


@pytest.mark.slow
@pytest.mark.parametrize(("road", "controller", "slip_target", "rear_axle", "channels"), [
    ("dry_asphalt/snow", "flc-vzlc", "adaptive", "individual", 4),
    ("dry_asphalt,snow@8", "pid", "fixed", "individual", 3),
    ("dry_asphalt,snow@8", "flc-vzlc", "adaptive", "select-low", 3),
    ("cobblestone", "flc-vzlc", "fixed", None, 4),
])
def test_four_wheel_layouts_and_slip_targets(road: str, controller: str, slip_target: str,
                                             rear_axle: str | None, channels: int) -> None:
    _events, ticks, mismatch, same_trace = cdiff.closed_loop(
        four_wheel_scenario(road, channels), controller, vehicle="four-wheel",
        slip_target=slip_target, rear_axle=rear_axle)
    assert mismatch is None, mismatch.describe()
    assert ticks == 1500 and same_trace


@pytest.mark.slow
@pytest.mark.parametrize("road", ["wet_asphalt", "cobblestone"])
def test_four_wheel_peak_guard_on_burckhardts_tyre(road: str) -> None:
    # On Burckhardt's tyre the slip target's peak guard acts (abs_ecu.slip_target): on wet
    # asphalt dumps set the ceiling, on cobblestone class changes go on trial and are banned.
    left, right = parse_sides(road)
    scenario = FourWheelScenario(road_left=left, road_right=right, end_time_s=2.0,
                                 tyre="burckhardt")
    python = EcuCore(tick_us=round(scenario.control_tick_s * 1e6), vehicle="four-wheel")
    acted = {"ceiling": 0, "trial": 0, "banned": 0}

    def count(_tick: object) -> None:
        for selector in python.targets:
            s = selector.state
            acted["ceiling"] += s.ceiling_q15 < Q15_MAX
            acted["trial"] += s.trial > 0
            acted["banned"] += s.banned != 0

    run_inprocess(scenario, EcuApp(python), on_tick=count)
    assert acted["trial"] > 0
    assert acted["ceiling" if road == "wet_asphalt" else "banned"] > 0
    _events, ticks, mismatch, same_trace = cdiff.closed_loop(scenario, "flc-vzlc",
                                                             vehicle="four-wheel")
    assert mismatch is None, mismatch.describe()
    assert ticks > 1000 and same_trace


@pytest.mark.slow
def test_four_wheel_while_the_reference_axle_probes() -> None:
    # Issue 21's stop on snow with an unlearned +0.3 m/s² offset: the rear axle is released
    # and the estimate re-measured (tests/ecu/test_reference_offsets.py) within these 4 s.
    scenario = offset_scenario("snow", 0.3).replace(end_time_s=4.0)
    python = EcuCore(tick_us=round(scenario.control_tick_s * 1e6), vehicle="four-wheel")
    run_inprocess(scenario, EcuApp(python))
    speed = cast(EstimatedSpeed, python.speed)
    assert speed.reference_axle.state.count >= 2  # the probes this comparison is written for
    _events, ticks, mismatch, same_trace = cdiff.closed_loop(scenario, "flc-vzlc",
                                                             vehicle="four-wheel")
    assert mismatch is None, mismatch.describe()
    assert ticks == 4000 and same_trace


@pytest.mark.slow
@pytest.mark.parametrize(("surface", "controller"), [
    ("cobblestone", "flc-vzlc"), ("dry_asphalt", "pid"), ("wet_asphalt,snow@20", "flc-vzlc"),
])
def test_quarter_car_adaptive_slip_target(surface: str, controller: str) -> None:
    scenario = Scenario(road=SurfaceProfile.parse(surface), end_time_s=2.0,
                        wheel_speed_noise_rad_s=0.05, vehicle_speed_noise_m_s=0.01, noise_seed=7)
    python = EcuApp(EcuCore(controller=controller, slip_target="adaptive"))
    run_inprocess(scenario, python)
    _events, ticks, mismatch, same_trace = cdiff.closed_loop(scenario, controller,
                                                             slip_target="adaptive")
    assert mismatch is None, mismatch.describe()
    assert ticks > 1000 and same_trace
    # The target did move (else this would test the fixed one again).
    assert python.core.targets[0].surface_class != 0


#: Rare disturbances: the stream stays in ACTIVE long enough to exercise the control path.
RARE = cdiff.FourWheelStreamMix(crc=0.001, length=0.0005, counter_repeat=0.0005,
                                counter_jump=0.0005, implausible=0.0003, missing=0.002,
                                garbage=0.005, silence=0.0002, hello=0.001)


@pytest.mark.slow
@pytest.mark.parametrize("rear_axle", [None, "individual"])
@pytest.mark.parametrize("controller", ["flc-vzlc", "pid", "bang-bang"])
@pytest.mark.parametrize("mix", [cdiff.FourWheelStreamMix(), RARE], ids=["frequent", "rare"])
def test_four_wheel_random_frame_streams(controller: str, mix: cdiff.FourWheelStreamMix,
                                         rear_axle: str | None) -> None:
    seed = ({"flc-vzlc": 1, "pid": 2, "bang-bang": 3}[controller] + (10 if mix is RARE else 0)
            + (20 if rear_axle else 0))
    events = cdiff.random_four_wheel_events(seed, 2000, mix)
    options = {"controller": controller, "vehicle": "four-wheel", "rear_axle": rear_axle}
    _count, ticks, mismatch = cdiff.compare_apps(events, EcuApp(EcuCore(**options)),
                                                 CEcuApp(**options))
    assert mismatch is None, mismatch.describe()
    assert ticks > 1900


@pytest.mark.slow
def test_four_wheel_while_wheel_speed_frames_are_lost() -> None:
    # 20 % of WheelSpeeds4W lost while the rear axle probes: the estimator and the axle step
    # by the ticks the counter says elapsed, in both firmwares alike.
    scenario = offset_scenario("snow", 0.3).replace(
        end_time_s=4.0, faults=parse_fault_list(["drop:WheelSpeeds4W:rate=0.2:seed=11"]))
    python = EcuCore(tick_us=round(scenario.control_tick_s * 1e6), vehicle="four-wheel")
    run_inprocess(scenario, EcuApp(python))
    assert python.supervisor.counters.streams[0].counter > 0  # frames were lost
    assert cast(EstimatedSpeed, python.speed).reference_axle.state.count >= 1
    _events, ticks, mismatch, same_trace = cdiff.closed_loop(scenario, "flc-vzlc",
                                                             vehicle="four-wheel")
    assert mismatch is None, mismatch.describe()
    assert ticks > 3000 and same_trace


@pytest.mark.slow
@pytest.mark.parametrize("dropout", ["FL@1", "RR@1:0.05"], ids=["dead", "glitch"])
@pytest.mark.parametrize("rear_axle", [None, "individual"])
def test_four_wheel_with_a_dead_wheel_speed_channel(dropout: str, rear_axle: str | None) -> None:
    # One sensor reading 0 during ABS on snow: the wheel is degraded (its partner's value and
    # torque stand in) and, for the glitch, heals; in both firmwares alike.
    scenario = offset_scenario("snow", 0.0).replace(
        end_time_s=2.5, wheel_dropout=WheelDropout.parse(dropout))
    options = {"vehicle": "four-wheel", "rear_axle": rear_axle}
    python = EcuCore(tick_us=round(scenario.control_tick_s * 1e6), **options)
    seen: set[int] = set()
    run_inprocess(scenario, EcuApp(python), on_tick=lambda _t: seen.add(
        python.outputs.degraded_wheels))
    wheel = 1 << WHEEL_NAMES.index(dropout[:2])
    assert wheel in seen  # the comparison below is written for a degraded wheel
    assert python.outputs.state is AbsState.ACTIVE
    assert python.outputs.degraded_wheels == (0 if ":" in dropout else wheel)
    _events, ticks, mismatch, same_trace = cdiff.closed_loop(scenario, "flc-vzlc",
                                                             vehicle="four-wheel",
                                                             rear_axle=rear_axle)
    assert mismatch is None, mismatch.describe()
    assert ticks == 2500 and same_trace
