"""Differential checks of the four-wheel firmware: Python against C, tick by tick, field by field.

The four-wheel counterpart of :mod:`abs_bench.firmware.cdiff` (same rules: absolute tolerance 0,
stop at the first difference and name it):

* :func:`compare_four_wheel_apps` — :class:`~abs_ecu.app.EcuApp` and
  :class:`~abs_ecu.c_four_wheel.CFourWheelEcuApp` over a list of events (frames, watchdog,
  hello): the frames each returns and every state field
  (:func:`~abs_ecu.c_four_wheel.python_snapshot` against the C struct) after every event;
* :func:`closed_loop_four_wheel` — the Python app closed around the four-wheel car, the C app fed
  the frames of that run, and a second closed loop with the C app whose trace must be the same
  bytes;
* :func:`random_four_wheel_events` — seeded streams of the three inputs the four-wheel ECU
  supervises (WheelSpeeds4W every tick, InertialSensor and DriverBrakeDemand4W every 10 ms) with
  every disturbance each one's supervision handles: corrupt CRCs, wrong lengths, counter repeats
  and jumps, implausible steps, missing frames (timeouts), silences (watchdog), garbage IDs,
  hellos.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from abs_bench.firmware.cdiff import HELLO, WATCHDOG, Event, Mismatch
from abs_bench.runs.inprocess import run_inprocess
from abs_dbc import Frame, default_codec, e2e
from abs_ecu.app import EcuApp
from abs_ecu.c_four_wheel import CFourWheelEcuApp, python_snapshot
from abs_ecu.four_wheel_core import FourWheelCore
from abs_plant.four_wheel_scenario import FourWheelScenario


def _first_difference(a: dict[str, int], b: dict[str, int]) -> tuple[str, object, object]:
    for key in sorted(set(a) | set(b)):
        if a.get(key) != b.get(key):
            return f"state field {key}", a.get(key), b.get(key)
    raise AssertionError("unreachable: the snapshots differ")  # pragma: no cover


def compare_four_wheel_apps(events: Sequence[Event], python: EcuApp[FourWheelCore],
                            c: CFourWheelEcuApp) -> tuple[int, Mismatch | None]:
    """Feed both apps every event; returns (WheelSpeeds4W ticks, first mismatch or None)."""
    ws_id = default_codec().frame_id("WheelSpeeds4W")
    ticks = 0
    for index, event in enumerate(events):
        if event == WATCHDOG:
            a, b = python.on_watchdog(), c.on_watchdog()
        elif event == HELLO:
            a, b = python.hello(), c.hello()
        else:
            assert isinstance(event, Frame)
            a, b = python.on_frame(event), c.on_frame(event)
            ticks += event.arbitration_id == ws_id
        if a != b:
            return ticks, Mismatch(index, event, "frames", a, b)
        sa, sb = python_snapshot(python.core), c.snapshot()
        if sa != sb:
            what, va, vb = _first_difference(sa, sb)
            return ticks, Mismatch(index, event, what, va, vb)
    return ticks, None


def _python_app(options: dict[str, Any]) -> EcuApp[FourWheelCore]:
    return EcuApp(FourWheelCore(**options))


class _Tap:
    """Records the frames the plant hands an app."""

    def __init__(self, app: EcuApp[FourWheelCore]) -> None:
        self.app = app
        self.inputs: list[Event] = []

    def on_frame(self, frame: Frame) -> list[Frame]:
        self.inputs.append(frame)
        return self.app.on_frame(frame)


def closed_loop_four_wheel(scenario: FourWheelScenario, controller: str = "flc-vzlc",
                           slip_target: str = "adaptive", rear_axle: str | None = None
                           ) -> tuple[int, Mismatch | None, bool]:
    """The Python app closed around the car, the C app fed the same frames and compared.

    Returns (ticks compared, first mismatch or None, whether the closed loop with the C app
    gives the same trace bytes).
    """
    options: dict[str, Any] = {"tick_us": round(scenario.control_tick_s * 1e6),
                               "controller": controller, "slip_target": slip_target,
                               "rear_axle": rear_axle}
    tap = _Tap(_python_app(options))
    python_run = run_inprocess(scenario, tap)
    ticks, mismatch = compare_four_wheel_apps(tap.inputs, _python_app(options),
                                              CFourWheelEcuApp(**options))
    c_run = run_inprocess(scenario, CFourWheelEcuApp(**options))
    return ticks, mismatch, python_run.trace.tobytes() == c_run.trace.tobytes()


@dataclass(frozen=True)
class FourWheelStreamMix:
    """Probabilities of each disturbance in :func:`random_four_wheel_events` (per frame)."""

    crc: float = 0.01
    length: float = 0.005
    counter_repeat: float = 0.005
    counter_jump: float = 0.005
    implausible: float = 0.003
    missing: float = 0.02
    garbage: float = 0.01
    silence: float = 0.002
    hello: float = 0.002
    pedal_change: float = 0.01


def random_four_wheel_events(seed: int, ticks: int,
                             mix: FourWheelStreamMix = FourWheelStreamMix()) -> list[Event]:
    """A seeded stream of ``ticks`` WheelSpeeds4W frames and the inertial and pedal frames.

    A braking car in raw DBC units: the speed falls by up to about 1 g, each wheel's slip
    wanders (and sometimes jumps), the accelerometer follows the deceleration, the demand
    sometimes changes (front and rear alike, PedalApplied consistent with it unless disturbed).
    """
    rng = random.Random(seed)
    codec = default_codec()
    ids = {name: codec.frame_id(name)
           for name in ("WheelSpeeds4W", "InertialSensor", "DriverBrakeDemand4W")}
    counters = {name: rng.randrange(16) for name in ids}
    events: list[Event] = []
    v_mm_s = rng.randrange(2_000, 40_000)
    slips = [rng.random() * 0.3 for _ in range(4)]
    demand = rng.choice((0, 40_000, rng.randrange(0, 40_001)))
    radius_mm = 320

    def corrupt(data: bytes) -> bytes:
        raw = bytearray(data)
        raw[rng.randrange(len(raw))] ^= 1 << rng.randrange(8)
        return bytes(raw)

    def counter_of(name: str) -> int:
        counter = counters[name]
        if rng.random() < mix.counter_repeat:
            counter = (counter - 1) % 16
        elif rng.random() < mix.counter_jump:
            counter = (counter + rng.randrange(1, 15)) % 16
        counters[name] = e2e.next_counter(counter)
        return counter

    def disturbed(data: bytes) -> bytes:
        if rng.random() < mix.crc:
            return corrupt(data)
        if rng.random() < mix.length:
            return data[:rng.randrange(len(data))] if rng.random() < 0.8 else data + b"\x00"
        return data

    decel_mm_s2 = 0
    for k in range(ticks):
        if k % 10 == 0 and rng.random() >= mix.missing:
            if rng.random() < mix.pedal_change:
                demand = rng.choice((0, 40_000, rng.randrange(0, 40_001)))
            applied = 1 if demand > 0 else 0
            if rng.random() < mix.implausible:
                applied = 1 - applied
            data = codec.encode("DriverBrakeDemand4W", {
                "DriverBrakeDemand4W_Counter": counter_of("DriverBrakeDemand4W"),
                "PedalApplied4W": applied, "FrontTorqueDemand": demand,
                "RearTorqueDemand": demand // 2}, scaling=False)
            events.append(Frame(ids["DriverBrakeDemand4W"], disturbed(data)))
        if k % 10 == 5 and rng.random() >= mix.missing:
            accel = -decel_mm_s2 + rng.randrange(-200, 201)
            if rng.random() < mix.implausible:
                accel = rng.randrange(-32_768, 32_768)
            data = codec.encode("InertialSensor", {
                "InertialSensor_Counter": counter_of("InertialSensor"),
                "LongitudinalAccel": accel, "YawRate": rng.randrange(-500, 501)}, scaling=False)
            events.append(Frame(ids["InertialSensor"], disturbed(data)))
        if rng.random() < mix.garbage:
            events.append(Frame(rng.randrange(0x800),
                                bytes(rng.randrange(256) for _ in range(rng.randrange(9)))))
        if rng.random() < mix.silence:
            events.append(WATCHDOG)
        if rng.random() < mix.hello:
            events.append(HELLO)
        step = rng.randrange(0, 11)
        decel_mm_s2 = step * 1000
        v_mm_s = max(0, min(60_000, v_mm_s - step + rng.randrange(-3, 4)))
        if rng.random() < 0.0005:
            v_mm_s = rng.randrange(0, 40_000)
        raw = []
        for i in range(4):
            slips[i] = min(1.0, max(-0.05, slips[i] + rng.gauss(0.0, 0.01)))
            if rng.random() < 0.002:
                slips[i] = rng.random()
            omega_raw = round(v_mm_s * (1.0 - slips[i]) / radius_mm * 64)
            if rng.random() < mix.implausible:
                omega_raw += rng.randrange(500, 4000)
            raw.append(max(0, min(8191, omega_raw)))
        if k % 10 != 0 or rng.random() >= mix.missing:
            data = codec.encode("WheelSpeeds4W", {
                "WheelSpeeds4W_Counter": counter_of("WheelSpeeds4W"), "WheelSpeedFL": raw[0],
                "WheelSpeedFR": raw[1], "WheelSpeedRL": raw[2], "WheelSpeedRR": raw[3]},
                scaling=False)
            events.append(Frame(ids["WheelSpeeds4W"], disturbed(data)))
    return events
