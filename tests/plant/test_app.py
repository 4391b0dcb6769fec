"""The one plant application, over every vehicle: the tick's frames, commands per corner, the
command accounting, abort and final frames, sensor saturation, truth clamped and counted."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pytest

from abs_bench.runs.controllers import make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_dbc import RxStatus, default_codec
from abs_plant.app import PlantApp, cycle_in_ticks
from abs_plant.four_wheel_scenario import FourWheelScenario, parse_sides

if TYPE_CHECKING:
    from conftest import Car

CODEC = default_codec()


def _names(frames: list[Any]) -> list[str]:
    return [CODEC.spec_by_id(f.arbitration_id).name for f in frames]


def test_a_tick_sends_pedal_inertial_wheel_speeds_and_truth_at_their_cycles(car: Car) -> None:
    app = PlantApp(car.scenario())
    wire = car.wire
    pedal, truth = wire.message("pedal"), wire.messages("truth")
    inertial = list(wire.messages("inertial"))
    every = cycle_in_ticks(CODEC, pedal, 0.001)
    first = _names(app.tick_frames())
    assert first == [pedal, *inertial, car.tick_message, *truth]
    app.inject_command(0.0)
    app.advance()
    assert _names(app.tick_frames()) == [car.tick_message]  # between the cycles: only it
    counters = []
    for _ in range(2 * every):
        app.inject_command(0.0)
        app.advance()
        frames = app.tick_frames()
        rx = CODEC.message(car.tick_message)
        counters.append(rx.decode(frames[_names(frames).index(car.tick_message)].data)[1])
    assert counters == [(k + 2) % 16 for k in range(2 * every)]  # the tick's own counter


def test_a_command_carries_one_torque_per_corner_and_is_counted(car: Car) -> None:
    app = PlantApp(car.scenario())
    corners = app.plant.corners
    assert corners == len(car.wire.corners)
    app.tick_frames()
    app.on_frame(car.command(app.wheel_speed_counter, 1500.0))
    assert app.command_received() and app.command_for_tick() == (1500.0,) * corners
    app.advance()
    app.tick_frames()
    bad = car.command(app.wheel_speed_counter, 1500.0)
    app.on_frame(type(bad)(bad.arbitration_id, bytes([bad.data[0] ^ 1, *bad.data[1:]])))
    app.advance()  # no valid command: the last one held, a miss counted
    assert app.stats.invalid == 1 and app.stats.missed == 1 and app.stats.received == 1
    trace = app.trace()
    held = [name for name in trace.dtype.names or () if name.startswith("torque_cmd_nm")]
    assert all(trace[name][1] == 1500.0 for name in held)


def test_abort_records_the_state_and_says_so_on_the_bus(car: Car) -> None:
    app = PlantApp(car.scenario())
    for _ in range(3):
        app.tick_frames()
        app.inject_command(100.0)
        app.advance()
    frames = app.abort("bus_lost")
    assert _names(frames) == list(car.wire.messages("truth"))
    decoded = [CODEC.decode(f.arbitration_id, f.data) for f in frames]
    run_state = next(value for rx in decoded for name, value in rx.signals.items()
                     if name.startswith("RunState"))
    table = next(CODEC.value_table(rx.name, name) for rx in decoded for name in rx.signals
                 if name.startswith("RunState"))
    assert table[int(run_state)] == "ABORTED"
    summary = app.summary()
    assert summary["end_reason"] == "bus_lost" and len(app.trace()) == 4
    assert summary["received_commands"] == 3 and summary["foreign_commands"] == 0


def test_a_truth_value_outside_its_range_is_clamped_and_counted_never_fatal(car: Car) -> None:
    app = PlantApp(car.scenario())
    honest = app.signals.truth

    def beyond(plant: Any, run_state: str) -> list[dict[str, float]]:
        values = honest(plant, run_state)
        for frame in values:
            for name in frame:
                if name.startswith(("TrueSlip", "Friction", "TrueFriction")):
                    frame[name] = -5.0  # what no DBC range of these holds
        return values

    app.signals.truth = beyond  # type: ignore[method-assign]
    frames = app.tick_frames()
    clamped = app.truth_clamped
    assert sum(clamped.values()) >= 2 and all(
        name.startswith(("TrueSlip", "Friction", "TrueFriction")) for name in clamped)
    for frame in frames:
        rx = CODEC.decode(frame.arbitration_id, frame.data)
        assert rx.status is RxStatus.OK
        for name in clamped:
            if name in rx.signals:
                assert rx.signals[name] == CODEC.spec(rx.name).signals[name].minimum
    app.inject_command(0.0)
    app.advance()
    summary = app.summary()
    assert summary["truth_clamped"] == sum(clamped.values())
    assert summary["truth_clamped_signals"] == sorted(clamped)


def test_a_sensor_saturates_at_its_range_as_its_output_stage_does(car: Car) -> None:
    app = PlantApp(car.scenario())
    app.signals.wheel_speeds = lambda plant: {  # type: ignore[method-assign]
        name: 1e9 if name in car.wire.signals(car.tick_message) else value
        for name, value in type(app.signals).wheel_speeds(app.signals, plant).items()}
    frames = app.tick_frames()
    ws = next(f for f in frames if _names([f]) == [car.tick_message])
    rx = CODEC.decode(ws.arbitration_id, ws.data)
    spec = CODEC.spec(car.tick_message).signals
    assert all(rx.signals[name] == spec[name].maximum
               for name in car.wire.signals(car.tick_message))
    assert sum(app.truth_clamped.values()) == 0  # a sensor's saturation is no truth clamped


@pytest.mark.parametrize(("signal", "maximum"), [("TrueSlipFL", 1.0), ("TrueFrictionRR", 2.0)])
def test_a_widened_truth_signal_keeps_the_bytes_of_every_non_negative_value(
        signal: str, maximum: float) -> None:
    message = next(name for name in CODEC.message_names
                   if signal in CODEC.spec(name).signals)
    spec = CODEC.spec(message).signals[signal]
    assert spec.is_signed and spec.minimum == -maximum
    rx = CODEC.message(message)
    for value in np.linspace(0.0, maximum, 37):
        values = dict.fromkeys(rx.signal_names, 0.0)
        values[signal] = float(value)
        word = int.from_bytes(rx.pack(**values), "little")
        raw = (word >> spec.start_bit) & 0xFFFF
        assert raw == round(value / spec.scale)  # the unsigned field's bits, unchanged


@pytest.mark.slow
def test_a_re_accelerating_wheel_of_the_four_wheel_car_ends_its_run_normally() -> None:
    # Snow, then dry asphalt from 40 m, from 60 km/h on Burckhardt's tyre: a wheel the ECU
    # releases on the dry road spins up past the car, its force lagging the slip by the
    # relaxation length, so it ends up with negative slip and friction (friction_fl −0.27),
    # which the widened truth frames carry (it was a fatal range error). Found by a sweep of
    # roads, tyres and speeds: since the slip target's peak guard, none of 30 μ-splits on the
    # paper's tyre (dry or wet asphalt beside snow, 80–120 km/h, biases 0 and ±0.1 m/s²) gives
    # a wheel negative friction.
    left, right = parse_sides("snow,dry_asphalt@40")
    scenario = FourWheelScenario(initial_speed_m_s=16.67, road_left=left, road_right=right,
                                 accel_bias_m_s2=0.0, wheel_speed_noise_rad_s=0.05,
                                 accel_noise_m_s2=0.05, yaw_rate_noise_rad_s=0.002,
                                 end_time_s=12.0, tyre="burckhardt")
    frames: list[Any] = []
    result = run_inprocess(scenario, make_ecu_app("flc-vzlc", 0.001, vehicle="four-wheel"),
                           listener=lambda _t, frame, _s: frames.append(frame))
    assert result.summary["end_reason"] == "stopped"
    trace = result.trace
    negative = [name for name in trace.dtype.names or ()
                if name.startswith("friction_") and float(np.min(trace[name])) < 0.0]
    assert negative
    friction_id = CODEC.frame_id("PlantTruthWheelFriction")
    carried = [CODEC.decode(f.arbitration_id, f.data).signals for f in frames
               if f.arbitration_id == friction_id]
    assert min(min(s.values()) for s in carried) < 0.0  # on the wire, signed
    assert not any(name.startswith(("TrueSlip", "TrueFriction"))
                   for name in result.summary["truth_clamped_signals"])
    assert math.isfinite(result.summary["stopping_distance_m"])
