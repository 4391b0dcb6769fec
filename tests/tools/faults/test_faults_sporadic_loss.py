"""Sporadic loss is not a failure: frames of the wheel-speed stream lost now and then (seeded,
uniform) or in a short burst leave ABS working, and the stop as short as without the loss.

The failure mode these tests were written against: every lost frame counted toward the same
debounce as a corrupt one, so 3 % of WheelSpeed frames lost on wet asphalt qualified
WHEEL_SPEED_COUNTER within a quarter of a second and ABS stayed off for the rest of the stop
(the wheel locked, issue 21). Real loss still fails safe:
``tests/tools/faults/test_faults_inprocess.py`` and the conformance checks hold the bounds of
silence and persistent corruption.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import pytest

from abs_bench.runs.inprocess import run_inprocess

if TYPE_CHECKING:
    from conftest import Car

#: Long enough for either car to stop from 30 m/s on wet asphalt with ABS working.
END_TIME_S = 8.0
#: How much longer than the undisturbed stop a stop with sporadic loss may be.
DISTANCE_TOLERANCE = 1.02


def stop(car: Car, faults: list[str], core: str = "python") -> tuple[dict[str, Any], set[str]]:
    """The run's summary and every ABS state the ECU was in at a tick."""
    scenario = car.entry.scenario_type.from_mapping(
        {"surface": "wet_asphalt", "end_time_s": END_TIME_S, "faults": faults})
    app = car.ecu(core=core)
    states: set[str] = set()

    def note(_plant: Any) -> None:
        states.add(app.core.outputs.state.name)

    summary: dict[str, Any] = run_inprocess(scenario, app, on_tick=note).summary
    return summary, states


@pytest.mark.slow
@pytest.mark.parametrize("loss", [
    "drop:{message}:rate=0.03:seed=11",
    "drop:{message}:rate=0.2:from=0.5:seed=11",
    "drop:{message}:from=0.5:for=50ms",
], ids=["3 %", "20 %", "burst 50 ms"])
def test_sporadic_wheel_speed_loss_keeps_abs_and_the_stopping_distance(
        car: Car, loss: str) -> None:
    undisturbed, _ = stop(car, [])
    lossy, states = stop(car, [loss.format(message=car.tick_message)])
    assert lossy["faults"][0]["hit"] > 0
    assert "ACTIVE" in states and "FAULT" not in states
    assert lossy["end_reason"] != "end_time"
    bound_m = DISTANCE_TOLERANCE * undisturbed["stopping_distance_m"]
    assert lossy["stopping_distance_m"] <= bound_m


def test_the_c_firmware_keeps_abs_through_sporadic_loss_too(car: Car) -> None:
    lossy, states = stop(car, [f"drop:{car.tick_message}:rate=0.03:seed=11"], core="c")
    assert lossy["faults"][0]["hit"] > 0
    assert "ACTIVE" in states and "FAULT" not in states


def test_heavy_loss_degrades_then_fails_safe_within_the_hold(car: Car) -> None:
    """Nine frames in ten lost from 0.5 s: the window goes INVALID, the degraded mode lasts at
    most its hold (counted in expected frames), then the counter fault and conventional
    braking."""
    scenario = car.entry.scenario_type.from_mapping(
        {"surface": "wet_asphalt", "end_time_s": 1.0,
         "faults": [f"drop:{car.tick_message}:rate=0.9:from=0.5:seed=3"]})
    app = car.ecu()
    hold = app.core.supervisor.streams[0].window  # the thresholds
    seen: list[tuple[str, str, bool]] = []  # per plant tick: state, fault code, degraded

    def note(_plant: Any) -> None:
        out = app.core.outputs
        seen.append((out.state.name, out.fault_code.name, app.core.supervisor.degraded))

    run_inprocess(scenario, app, on_tick=note)
    first_fault = next(i for i, (state, _code, _d) in enumerate(seen) if state == "FAULT")
    assert seen[first_fault][1].endswith("COUNTER")
    assert any(degraded for _s, _c, degraded in seen[:first_fault])
    # From the loss's start: the errors that make it INVALID, then the hold, in 1 ms frames
    # (plus the frame received that shows it).
    bound_ticks = hold.max_error_valid + 1 + hold.hold_frames + 16
    assert 500 < first_fault <= 500 + bound_ticks
