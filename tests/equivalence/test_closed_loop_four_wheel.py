"""The four-wheel car's fused closed loop ≡ the Python-driven one: the same bytes, or a fallback.

Each scenario runs twice with the C firmware, through the tick protocol in Python
(``loop="python"``) and fused (``tools/runs/c/closed_loop_four_wheel.c``); the trace (with the
ECU view the bench fills), every frame with its time stamp and sender, every summary value but
the ``inprocess_loop`` keys, the frame count and the firmware's state afterwards must be equal.
The cases: the four surfaces, a μ-jump (with the three-channel layout), a μ-split, a grade, an
accelerometer bias (with its drift, and noise on every sensor), both load states, a wheel-speed
sensor that drops out, a driver who does not steer, another controller. A run with faults, or
a scenario field the C does not model, takes the Python path and says why.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import pytest

from abs_bench.runs import closed_loop, closed_loop_four_wheel
from abs_bench.runs.controllers import ecu_spec, make_ecu_app
from abs_bench.runs.inprocess import RunResult, run_inprocess
from abs_bench.runs.orchestrate import run_inprocess_logged
from abs_dbc import Frame
from abs_ecu.c_core import CEcuApp
from abs_link.fault_spec import parse_fault
from abs_plant.four_wheel_scenario import FourWheelScenario, parse_sides
from abs_plant.grade import GradeProfile
from abs_plant.trace import write_trace_csv
from abs_plant.wheel_dropout import WheelDropout

LOOP_KEYS = ("inprocess_loop", "inprocess_loop_fallback")


def _road(text: str) -> dict[str, Any]:
    left, right = parse_sides(text)
    return {"road_left": left, "road_right": right}


def _run(scenario: FourWheelScenario, loop: str, controller: str = "flc-vzlc"
         ) -> tuple[RunResult, list[tuple[float, Frame, str]], CEcuApp]:
    frames: list[tuple[float, Frame, str]] = []
    ecu = make_ecu_app(controller, scenario.control_tick_s, "c", vehicle="four-wheel")
    assert isinstance(ecu, CEcuApp)

    def listen(t_s: float, frame: Frame, sender: str) -> None:
        frames.append((t_s, frame, sender))

    return run_inprocess(scenario, ecu, listener=listen, loop=loop), frames, ecu


def _plain(summary: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in summary.items() if k not in LOOP_KEYS}


def _assert_identical(scenario: FourWheelScenario, tmp_path: Path,
                      controller: str = "flc-vzlc") -> RunResult:
    python, python_frames, python_ecu = _run(scenario, "python", controller)
    fused, fused_frames, fused_ecu = _run(scenario, "fused", controller)
    assert python.summary["inprocess_loop"] == "python"
    assert fused.loop == fused.summary["inprocess_loop"] == "fused", fused.summary.get(
        "inprocess_loop_fallback")
    assert fused.trace.dtype == python.trace.dtype
    assert fused.trace.tobytes() == python.trace.tobytes()
    write_trace_csv(python.trace, tmp_path / "python.csv")
    write_trace_csv(fused.trace, tmp_path / "fused.csv")
    assert (tmp_path / "python.csv").read_bytes() == (tmp_path / "fused.csv").read_bytes()
    first = next((i for i, (a, b) in enumerate(zip(python_frames, fused_frames, strict=False))
                  if a != b), None)
    assert first is None, f"frame {first}: {python_frames[first]} != {fused_frames[first]}"
    assert len(fused_frames) == len(python_frames)
    assert _plain(fused.summary) == _plain(python.summary)
    assert fused.frames == python.frames
    assert fused_ecu.snapshot() == python_ecu.snapshot()
    assert fused_ecu.ticks == python_ecu.ticks
    # The ECU's view is in the trace (filled from its status frames), not left empty.
    assert int(fused.trace["ecu_status_tick"].max()) >= 0
    return fused


@pytest.mark.parametrize("surface", ["dry_asphalt", "wet_asphalt", "cobblestone", "snow"])
def test_every_surface(surface: str, tmp_path: Path) -> None:
    _assert_identical(FourWheelScenario(**_road(surface)), tmp_path)


@pytest.mark.parametrize("scenario", [
    FourWheelScenario(**_road("dry_asphalt,snow@20"), channels=3),
    FourWheelScenario(**_road("dry_asphalt/snow")),
    FourWheelScenario(**_road("wet_asphalt"), grade=GradeProfile.parse("0,-8@20:10")),
    FourWheelScenario(**_road("wet_asphalt"), accel_bias_m_s2=0.05, accel_bias_drift_m_s3=0.02,
                      wheel_speed_noise_rad_s=0.02, accel_noise_m_s2=0.05,
                      yaw_rate_noise_rad_s=0.002, yaw_rate_bias_rad_s=0.005, noise_seed=2),
    FourWheelScenario(load_state="laden", **_road("snow")),
    FourWheelScenario(load_state="unladen", **_road("cobblestone")),
    FourWheelScenario(wheel_dropout=WheelDropout(1, 0.5, 0.3), end_time_s=2.0),
    FourWheelScenario(driver_steers=False, **_road("dry_asphalt/wet_asphalt"), end_time_s=1.5),
], ids=["mu-jump-3-channels", "mu-split", "grade", "accel-bias-noise", "laden", "unladen",
        "wheel-dropout", "no-driver"])
def test_hostile_conditions(scenario: FourWheelScenario, tmp_path: Path) -> None:
    _assert_identical(scenario, tmp_path)


def test_another_controller(tmp_path: Path) -> None:
    _assert_identical(FourWheelScenario(**_road("snow"), end_time_s=1.0), tmp_path, "pid")


def test_bus_logs_are_the_same_bytes(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    scenario = FourWheelScenario(**_road("dry_asphalt,snow@20"), end_time_s=1.5)
    spec = ecu_spec("flc-vzlc", "c", vehicle="four-wheel")
    assert spec is not None
    monkeypatch.setenv(closed_loop.LOOP_ENV, "python")
    python = run_inprocess_logged(scenario, spec, tmp_path / "python.log")
    monkeypatch.setenv(closed_loop.LOOP_ENV, "fused")
    fused = run_inprocess_logged(scenario, spec, tmp_path / "fused.log")
    assert (python.summary["inprocess_loop"], fused.summary["inprocess_loop"]) == (
        "python", "fused")
    assert (tmp_path / "python.log").read_bytes() == (tmp_path / "fused.log").read_bytes()
    assert python.frames_logged == fused.frames_logged > 0
    assert python.ecu_status == fused.ecu_status


def test_faults_fall_back_and_say_why() -> None:
    scenario = FourWheelScenario(end_time_s=0.3,
                                 faults=(parse_fault("drop:WheelSpeeds4W:rate=0.1:seed=1"),))
    result, _frames, _ecu = _run(scenario, "fused")
    assert result.loop == "python"
    assert "faults" in result.summary["inprocess_loop_fallback"]


def test_a_field_the_loop_does_not_model_falls_back(monkeypatch: pytest.MonkeyPatch) -> None:
    """A feature added to the car (a scenario field the C does not know) runs the Python way,
    and the summary names the field."""
    known = closed_loop_four_wheel.KNOWN_SCENARIO_FIELDS - {"wheel_dropout"}
    monkeypatch.setattr(closed_loop_four_wheel, "KNOWN_SCENARIO_FIELDS", known)
    result, _frames, _ecu = _run(FourWheelScenario(end_time_s=0.2), "fused")
    assert result.loop == "python"
    assert "wheel_dropout" in result.summary["inprocess_loop_fallback"]


@pytest.mark.parametrize("change", [{"tyre": "burckhardt"}, {"body": "sprung"},
                                    {"accelerometer": "mounted"}, {"actuator": "hydraulic"}])
def test_a_feature_away_from_its_default_falls_back(change: dict[str, str]) -> None:
    """The car's features the C loop does not model fuse only at their defaults."""
    scenario = dataclasses.replace(FourWheelScenario(end_time_s=0.2), **change)
    reason = closed_loop_four_wheel.unavailable_reason(scenario)
    assert reason is not None and next(iter(change)) in reason


def test_the_loop_knows_every_field_of_the_car_today() -> None:
    """Every scenario field and vehicle parameter is one the C loop models: a new one must be
    added to the loop (or left to fall back) on purpose."""
    scenario = FourWheelScenario()
    assert {f.name for f in dataclasses.fields(scenario)} == \
        closed_loop_four_wheel.KNOWN_SCENARIO_FIELDS | closed_loop_four_wheel.AT_DEFAULT_ONLY
    assert {f.name for f in dataclasses.fields(scenario.params)} == \
        closed_loop_four_wheel.KNOWN_PARAMS
    assert closed_loop_four_wheel.unavailable_reason(scenario) is None
