"""The fused in-process closed loop ≡ the Python-driven one: the same bytes, or a fallback.

Each scenario runs twice with the C firmware, through the tick protocol in Python
(``loop="python"``) and fused (``tools/runs/c/closed_loop.c``), and everything a run leaves is
compared byte for byte: the trace (and its CSV), every frame with its time stamp and sender (what
``bus.log`` is written from; one case writes both logs), every summary value but the deliberately
different ``inprocess_loop`` keys, the frame count, and the firmware's state afterwards. The
scenarios cover the four surfaces, sensor noise, a surface change mid-stop, every controller
variant, a pedal ramp and step, a run that ends on time and a start in slip. Runs that must not
be fused (the Python firmware, another ECU application, SecOC, open loop, a value off the wire)
are shown to take the Python path and to say so.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from abs_bench.errors import BenchError
from abs_bench.runs import closed_loop
from abs_bench.runs.controllers import make_ecu_app
from abs_bench.runs.inprocess import RunResult, TickReached, run_inprocess
from abs_dbc import Frame
from abs_ecu.c_core import CEcuApp
from abs_ecu.variants import CONTROLLER_TABLE
from abs_plant.app import PlantApp
from abs_plant.c_stepper import STEPPER_ENV
from abs_plant.driver import PedalProfile
from abs_plant.four_wheel_scenario import FourWheelScenario
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario

VARIANTS = tuple(CONTROLLER_TABLE)  # every controller of the table: a new one is held too


@pytest.mark.parametrize("surface", ["dry_asphalt", "wet_asphalt", "cobblestone", "snow"])
def test_every_surface(surface: str, fused_identical: Callable[..., RunResult]) -> None:
    fused_identical(Scenario(road=SurfaceProfile.uniform(surface)))


@pytest.mark.parametrize("controller", VARIANTS)
def test_every_variant_on_a_split_surface_with_noise(
        controller: str, fused_identical: Callable[..., RunResult]) -> None:
    scenario = Scenario(road=SurfaceProfile.parse("dry_asphalt,snow@20,wet_asphalt@45"),
                        wheel_speed_noise_rad_s=0.05, vehicle_speed_noise_m_s=0.01,
                        noise_seed=3)
    fused = fused_identical(scenario, controller)
    assert set(fused.trace["surface_index"].tolist()) == {0, 1, 2}


@pytest.mark.parametrize("scenario", [
    # a pedal ramp then a release and a step: pedal frames and the firmware's pedal handling
    Scenario(pedal=PedalProfile.parse("0@0,4000@0.2,4000@0.6,500@0.6,3000@0.9"),
             end_time_s=1.5),
    # ends on time, not at the stop speed; a start in slip
    Scenario(end_time_s=0.8, initial_slip=0.3, initial_speed_m_s=20.0),
    # a coarser tick and fewer sub-steps
    Scenario(control_tick_s=0.002, substeps=4, noise_seed=9, vehicle_speed_noise_m_s=0.2),
], ids=["pedal-profile", "end-time-initial-slip", "tick-2ms"])
def test_other_scenarios(scenario: Scenario, fused_identical: Callable[..., RunResult]) -> None:
    fused_identical(scenario)


def test_bus_logs_are_the_same_bytes(logs_identical: Callable[..., None]) -> None:
    logs_identical(Scenario(road=SurfaceProfile.parse("dry_asphalt,snow@20")), "pid")


def test_progress_is_reported_between_chunks() -> None:
    scenario = Scenario()
    seen: list[int] = []

    def on_tick(reached: TickReached) -> None:
        seen.append(reached.tick)

    result = run_inprocess(scenario, make_ecu_app("flc-vzlc", scenario.control_tick_s, "c"),
                           on_tick=on_tick)
    assert result.loop == "fused"
    assert seen == sorted(seen) and len(seen) > 1
    assert seen[-1] == result.summary["ticks"]


class _Wrapper:
    """Another ECU application around the C one (as a recorder or a fault injector is)."""

    def __init__(self, app: CEcuApp) -> None:
        self.app = app

    def on_frame(self, frame: Frame) -> list[Frame]:
        return self.app.on_frame(frame)


@pytest.mark.parametrize(("make", "reason"), [
    (lambda: make_ecu_app("flc-vzlc", 0.001, "python"), "the Python firmware core"),
    (lambda: _Wrapper(CEcuApp()), "_Wrapper"),
], ids=["python-core", "wrapped"])
def test_what_cannot_be_fused_runs_the_python_way(make: Any, reason: str) -> None:
    result = run_inprocess(Scenario(end_time_s=0.3), make())
    assert result.loop == result.summary["inprocess_loop"] == "python"
    assert reason in result.summary["inprocess_loop_fallback"]


def test_open_loop_and_the_environment_choose_python(monkeypatch: pytest.MonkeyPatch) -> None:
    open_loop = run_inprocess(Scenario(end_time_s=0.2), None, open_loop_torque_nm=100.0)
    assert open_loop.summary["inprocess_loop_fallback"] == "an open-loop run"
    monkeypatch.setenv(closed_loop.LOOP_ENV, "python")
    asked = run_inprocess(Scenario(end_time_s=0.2), CEcuApp())
    assert asked.summary["inprocess_loop_fallback"] == f"{closed_loop.LOOP_ENV}=python"
    monkeypatch.setenv(closed_loop.LOOP_ENV, "sideways")
    with pytest.raises(BenchError, match="ABS_BENCH_INPROCESS_LOOP"):
        run_inprocess(Scenario(end_time_s=0.2), CEcuApp())


def test_the_plant_stepper_asked_for_is_the_one_that_runs(monkeypatch: pytest.MonkeyPatch
                                                            ) -> None:
    """The stepper is a parameter, not the environment: whatever ``ABS_PLANT_STEPPER`` says,
    the Python stepper asked for runs the Python loop, the compiled one the fused loop, and
    both give the same bytes."""
    monkeypatch.delenv(closed_loop.LOOP_ENV, raising=False)
    scenario = Scenario(end_time_s=0.3)
    by_stepper = {}
    for stepper, other in (("python", "c"), ("c", "python")):
        monkeypatch.setenv(STEPPER_ENV, other)
        by_stepper[stepper] = run_inprocess(scenario, CEcuApp(), stepper=stepper)
    assert by_stepper["python"].summary["inprocess_loop_fallback"] == "the Python plant stepper"
    assert by_stepper["c"].loop == "fused"
    assert by_stepper["c"].trace.tobytes() == by_stepper["python"].trace.tobytes()
    for make in (Scenario, FourWheelScenario):
        monkeypatch.setenv(STEPPER_ENV, "c")
        assert PlantApp(make(end_time_s=0.1), stepper="python").plant.stepper == "python"
        monkeypatch.setenv(STEPPER_ENV, "python")
        assert PlantApp(make(end_time_s=0.1), stepper="c").plant.stepper == "c"


def test_secoc_is_not_fused() -> None:
    assert closed_loop.unavailable_reason(CEcuApp(), secoc=True) == "SecOC"


def test_a_value_off_the_wire_falls_back_untouched(monkeypatch: pytest.MonkeyPatch,
                                                   loop_run: Callable[..., Any]) -> None:
    """Where the C refuses a value (here: a wheel speed range narrowed to 50 rad/s, below the
    run's first), the run starts again the Python way with the ECU as it was: same result."""
    scenario = Scenario(end_time_s=0.5)
    narrowed = dict(closed_loop._wire(scenario.control_tick_s))
    narrowed["wheel_angular_speed"] = {**narrowed["wheel_angular_speed"], "high": 50.0}
    monkeypatch.setattr(closed_loop, "_wire", lambda tick_s: narrowed)
    fallback, frames, ecu = loop_run(scenario, "fused")
    assert fallback.loop == "python"
    assert "DBC cannot carry" in fallback.summary["inprocess_loop_fallback"]
    monkeypatch.undo()
    python, python_frames, python_ecu = loop_run(scenario, "python")
    assert fallback.trace.tobytes() == python.trace.tobytes() and frames == python_frames
    assert ecu.snapshot() == python_ecu.snapshot() and ecu.ticks == python_ecu.ticks


@pytest.mark.slow
def test_a_road_of_the_most_segments_the_index_holds_runs_the_same_both_ways(
        fused_identical: Callable[..., RunResult]) -> None:
    """32 768 segments a millimetre apart: the stop crosses them all, the index reaches 32 767
    and the fused loop writes the very bytes the Python loop does."""
    from abs_plant.road import MAX_SEGMENTS

    road = SurfaceProfile.from_pairs([(k * 0.001, "dry_asphalt" if k % 2 else "wet_asphalt")
                                      for k in range(MAX_SEGMENTS)])
    fused = fused_identical(Scenario(road=road, end_time_s=3.0))
    assert int(fused.trace["surface_index"].max()) == MAX_SEGMENTS - 1


def test_the_c_loop_refuses_a_road_past_the_int16_index_by_itself() -> None:
    """Even a profile that slipped past its own check (built here without it) is refused by
    the C loop, not wrapped: the run is handed back untouched for the Python path to refuse."""
    from abs_plant.road import MAX_SEGMENTS

    road = object.__new__(SurfaceProfile)
    segments = tuple((k * 0.001, SurfaceProfile.uniform("snow").segments[0][1])
                     for k in range(MAX_SEGMENTS + 1))
    object.__setattr__(road, "segments", segments)
    ecu = make_ecu_app("flc-vzlc", 0.001, "c")
    assert isinstance(ecu, CEcuApp)
    before = ecu.snapshot()
    assert closed_loop.run_fused(Scenario(road=road, end_time_s=0.01), ecu) is None
    assert ecu.snapshot() == before and ecu.ticks == 0


def test_the_c_loops_counts_are_as_wide_as_its_tick() -> None:
    """The Python loop's counts are unbounded; the C loop's must not wrap before its tick does
    (uint32 counters wrapped at 2³² ticks, which a 1 µs tick reaches within the DBC's SimTime)."""
    ffi, _lib = closed_loop.load()
    tick = min(ffi.sizeof(dict(ffi.typeof(loop).fields)["tick"].type)
               for loop in ("closed_loop_t", "closed_loop_four_wheel_t"))
    exchange = dict(ffi.typeof("closed_loop_exchange_t").fields)
    commands = dict(ffi.typeof("closed_loop_commands_t").fields)
    for name in ("received", "invalid", "late", "missed", "foreign"):
        assert ffi.sizeof(commands[name].type) >= tick, name
    for name in ("ecu_ticks", "frames_recorded", "frames_exchanged"):
        assert ffi.sizeof(exchange[name].type) >= tick, name
