"""The nodes' SecOC layers, in-process: the same control with SecOC on, and what is rejected.

The attacks of the hostile tester (a command with a correct E2E CRC and counter but no valid
MAC, a replayed frame, a restarted ECU that must not take an old frame) are played here at the
applications' interface, frame by frame, with every outcome counted;
``tests/tools/bench/test_secoc_bus.py`` plays them on vcan0 between the processes.
"""

from __future__ import annotations

import itertools
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from abs_bench.runs.controllers import ecu_spec, make_ecu_app
from abs_bench.runs.orchestrate import run_inprocess_logged
from abs_dbc import Frame, default_codec
from abs_dbc.secoc_keys import generate_key
from abs_dbc.secoc_nodes import (
    RESYNC_AFTER_FAILURES,
    EcuSecOC,
    PlantSecOC,
    Verdict,
)
from abs_dbc.vehicles import VEHICLES, Capability, vehicle
from abs_ecu.app import EcuApp
from abs_plant.app import PlantApp
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario
from abs_plant.vehicle import plant_vehicle

CODEC = default_codec()
KEY = bytes(range(16))
IDS = {name: CODEC.frame_id(name) for name in CODEC.message_names}


def _same_trace(a: np.ndarray, b: np.ndarray) -> bool:  # type: ignore[type-arg]
    return len(a) == len(b) and all(
        np.array_equal(a[c], b[c], equal_nan=a[c].dtype.kind == "f") for c in a.dtype.names or ()
    )


@pytest.fixture
def key_file(tmp_path: Path) -> Path:
    path = tmp_path / "secoc.key"
    generate_key(path)
    return path


# -- the control is the same -------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("core", ["python", "c"])
@pytest.mark.parametrize("car", [n for n, v in VEHICLES.items() if v.offers(Capability.SECOC)])
def test_a_run_with_secoc_computes_what_it_computes_without(car: str, core: str, key_file: Path,
                                                            tmp_path: Path) -> None:
    wet = SurfaceProfile.uniform("wet_asphalt")
    roads = {"road": wet} if car == "quarter-car" else {"road_left": wet, "road_right": wet}
    scenario = plant_vehicle(car).scenario_type(end_time_s=0.6, **roads)
    wire = vehicle(car).wire
    ws, command = wire.message("wheel_speeds"), wire.message("command")
    plain = ecu_spec("flc-vzlc", core, vehicle=car)
    secured = ecu_spec("flc-vzlc", core, secoc_key=key_file, vehicle=car)
    assert plain is not None and secured is not None
    off = run_inprocess_logged(scenario, plain, tmp_path / "off.log")
    on = run_inprocess_logged(scenario, secured, tmp_path / "on.log", secoc_key=key_file)
    assert _same_trace(off.trace, on.trace)
    ticks = off.summary["ticks"]
    assert on.summary["missed_commands"] == on.summary["invalid_commands"] == 0
    secoc = on.summary["secoc"]
    assert secoc["commands_authentic"] == ticks and secoc["commands_rejected"] == 0
    assert (secoc["sync_requests"], secoc["sync_responses"], secoc["sessions"]) == (1, 1, 1)
    assert on.ecu_status["ecu_secoc"]["SecOCSyncs"] == 1
    assert on.ecu_status["ecu_secoc"]["SecOCState"] == CODEC.value_of(
        "AbsSecOCStatus", "SecOCState", "SYNCHRONISED")
    assert "secoc" not in off.summary and "ecu_secoc" not in off.ecu_status
    # On the wire: no plain control frame, every tick one secured WheelSpeed and command.
    from abs_bench.logs.buslog import read_log

    on_ids = [frame.arbitration_id for _t, frame in read_log(on.log_path)]
    assert IDS[ws] not in on_ids and IDS[command] not in on_ids
    assert on_ids.count(IDS[wire.secured[ws]]) == on_ids.count(
        IDS[wire.secured[command]]) == ticks
    # A second run of the key is a session of its own: the same freshness values, the same
    # plain frames, and not one secured frame in common (its key is another).
    again = run_inprocess_logged(scenario, secured, tmp_path / "again.log", secoc_key=key_file)
    assert again.summary["secoc"]["freshness_last"] == secoc["freshness_last"] == ticks
    assert _same_trace(again.trace, off.trace)
    secured_ids = {IDS[wire.secured[ws]], IDS[wire.secured[command]]}

    def secured_frames(path: Path) -> set[Frame]:
        return {frame for _t, frame in read_log(path) if frame.arbitration_id in secured_ids}

    assert on.log_path is not None and again.log_path is not None
    assert not secured_frames(on.log_path) & secured_frames(again.log_path)


def test_the_ecu_and_the_plant_must_agree_on_secoc(key_file: Path, tmp_path: Path) -> None:
    from abs_bench.errors import BenchError

    spec = ecu_spec("flc-vzlc")
    assert spec is not None
    with pytest.raises(BenchError, match="same SecOC setting"):
        run_inprocess_logged(Scenario(end_time_s=0.01), spec, tmp_path / "x.log",
                             secoc_key=key_file)


# -- a pair of applications, driven frame by frame ---------------------------------------------


class Pair:
    """A plant app and an ECU app with their layers, the bus between them in this object."""

    def __init__(self, ecu: EcuSecOC | None = None) -> None:
        scenario = Scenario(end_time_s=2.0, road=SurfaceProfile.uniform("snow"))
        self.plant_layer = PlantSecOC(KEY)
        self.plant = PlantApp(scenario, secoc=self.plant_layer)
        self.ecu = EcuApp(make_ecu_app("flc-vzlc", 0.001).core,  # type: ignore[arg-type]
                          secoc=ecu or EcuSecOC(KEY, nonce_source=itertools.count(7).__next__))
        self.recorded: list[Frame] = []

    @property
    def ecu_layer(self) -> EcuSecOC:
        assert self.ecu.secoc is not None
        return self.ecu.secoc

    def to_ecu(self, frames: list[Frame]) -> None:
        for frame in frames:
            self.recorded.append(frame)
            self.to_plant(self.ecu.on_frame(frame))

    def to_plant(self, frames: list[Frame]) -> None:
        for frame in frames:
            self.recorded.append(frame)
            self.plant.on_frame(frame)

    def hello(self) -> None:
        self.to_plant(self.ecu.hello())
        self.to_ecu(self.plant_layer.take_pending())

    def tick(self) -> bool:
        """One lockstep tick; whether it was answered."""
        self.to_ecu(self.plant.tick_frames())
        answered = self.plant.command_received()
        self.plant.advance()
        return answered


def _last(pair: Pair, name: str) -> Frame:
    return next(f for f in reversed(pair.recorded) if f.arbitration_id == IDS[name])


def _valid_e2e_command(counter: int, torque_nm: float) -> bytes:
    return CODEC.message("BrakeTorqueCmd").pack(BrakeTorqueCmd_Counter=counter, AbsActive=1,
                                                 TorqueRequest=torque_nm)


def test_an_e2e_valid_command_without_a_valid_mac_is_rejected_and_counted() -> None:
    pair = Pair()
    pair.hello()
    assert all(pair.tick() for _ in range(50))
    invalid = pair.plant.stats.invalid
    counter = pair.plant.wheel_speed_counter
    pair.to_ecu(pair.plant.tick_frames())  # the ECU answers this tick ...
    own_nm = pair.plant.command_for_tick()[0]
    # ... and after its answer the attacker's frames come, E2E-correct for the tick, asking for
    # another torque: the plain message, and the secured one with a made-up MAC (all 2^24 of
    # them but one fail).
    spoofed = _valid_e2e_command(counter, 0.0 if own_nm > 0.0 else 4000.0)
    for frame in (Frame(IDS["BrakeTorqueCmd"], spoofed),
                  Frame(IDS["BrakeTorqueCmdSecured"], spoofed + bytes([0, 0, 0, 0])),
                  Frame(IDS["BrakeTorqueCmdSecured"], spoofed[:3])):
        pair.plant.on_frame(frame)
    assert pair.plant.command_for_tick()[0] == own_nm  # still the ECU's own command
    counters = pair.plant_layer.counters
    assert (counters.commands_unauthenticated, counters.commands_mac_failed) == (1, 2)
    assert pair.plant.stats.invalid == invalid + 3 and pair.plant.stats.late == 0
    summary = pair.plant.summary()
    assert summary["secoc"]["commands_rejected"] == 3
    assert summary["invalid_commands"] == invalid + 3


def test_a_replayed_command_is_rejected_and_counted() -> None:
    pair = Pair()
    pair.hello()
    for _ in range(30):
        pair.tick()
    recorded = _last(pair, "BrakeTorqueCmdSecured")
    recent_and_old = [recorded]
    for _ in range(600):  # two windows of the 8 freshness bits and more
        pair.tick()
    recent = _last(pair, "BrakeTorqueCmdSecured")
    recent_and_old.append(recent)
    pair.to_ecu(pair.plant.tick_frames())  # this tick's own command, then the replays
    answered = pair.plant.command_for_tick()[0]
    verdicts = [pair.plant_layer.receive(frame)[0] for frame in recent_and_old]
    assert verdicts == [Verdict.REJECTED, Verdict.REJECTED]
    # A second copy of this tick's own command is a replay too.
    assert pair.plant_layer.receive(_last(pair, "BrakeTorqueCmdSecured"))[0] is Verdict.REJECTED
    counters = pair.plant_layer.counters
    # The 600-tick-old one verifies neither at the freshness the plant reconstructs nor one
    # window before: a MAC failure (a replay all the same, and rejected).
    assert (counters.commands_replayed, counters.commands_mac_failed) == (2, 1)
    assert pair.plant.command_for_tick()[0] == answered


def test_a_replayed_or_forged_wheel_speed_makes_no_tick() -> None:
    pair = Pair()
    pair.hello()
    for _ in range(20):
        pair.tick()
    recorded = _last(pair, "WheelSpeedSecured")
    ticks = pair.ecu.ticks
    layer = pair.ecu_layer
    assert pair.ecu.on_frame(recorded) == []
    forged = Frame(recorded.arbitration_id, recorded.data[:-3] + bytes(3))
    assert pair.ecu.on_frame(forged) == []
    plain = Frame(IDS["WheelSpeed"], recorded.data[:8])
    assert pair.ecu.on_frame(plain) == []
    assert pair.ecu.ticks == ticks
    assert (layer.counters.replays, layer.counters.mac_failures,
            layer.counters.unauthenticated) == (1, 1, 1)
    assert all(pair.tick() for _ in range(5))  # the plant's frames still go through


def test_a_restarted_ecu_synchronises_without_taking_a_replay() -> None:
    pair = Pair()
    pair.hello()
    for _ in range(100):
        pair.tick()
    old_wheel_speed = [f for f in pair.recorded if f.arbitration_id == IDS["WheelSpeedSecured"]]
    old_response = _last(pair, "SecOCSyncResponse")
    # The ECU restarts: a fresh app and layer (a new random nonce), knowing no freshness.
    pair.ecu = Pair(ecu=EcuSecOC(KEY, nonce_source=itertools.count(1000).__next__)).ecu
    layer = pair.ecu_layer
    # Before it is synchronised a recorded frame is refused, and the ECU asks for the freshness;
    # the recorded synchronisation response answers another nonce: refused too.
    replies = pair.ecu.on_frame(old_wheel_speed[-1])
    assert [f.arbitration_id for f in replies] == [IDS["SecOCSyncRequest"]]
    assert pair.ecu.on_frame(old_response) == []
    assert layer.freshness is None and pair.ecu.ticks == 0
    assert (layer.counters.not_synchronised, layer.counters.sync_rejected) == (1, 1)
    # The plant answers the request before its next tick, which the ECU answers again.
    pair.to_plant(replies)
    assert pair.tick() is True
    assert layer.counters.syncs == 1 and layer.freshness == pair.plant_layer.freshness
    # The current response replayed, its nonce spent: refused; the freshness holds.
    before = layer.freshness
    pair.ecu.on_frame(_last(pair, "SecOCSyncResponse"))
    assert layer.counters.sync_rejected == 2 and layer.freshness == before
    # Frames recorded before the restart, replayed after the synchronisation: refused.
    ticks = pair.ecu.ticks
    for frame in (old_wheel_speed[-1], old_wheel_speed[0]):
        assert pair.ecu.on_frame(frame) == []
    assert pair.ecu.ticks == ticks
    # Of the session before the restart, so under another key: they verify at no freshness,
    # not even one window back (which a replay of this session's would).
    assert (layer.counters.replays, layer.counters.mac_failures) == (0, 2)
    assert pair.plant_layer.counters.sessions == 2
    assert all(pair.tick() for _ in range(10))
    assert pair.plant_layer.counters.commands_rejected == 0


def test_frames_of_an_earlier_run_of_the_key_never_verify_again() -> None:
    """An earlier run's recording, played to a later run at the very freshness values it
    carries — what deleting a stored freshness counter would have allowed — verifies nowhere:
    each run is a session with a key of its own."""
    earlier = Pair()
    earlier.hello()
    for _ in range(300):
        earlier.tick()
    old_ws = [f for f in earlier.recorded if f.arbitration_id == IDS["WheelSpeedSecured"]]
    old_cmd = [f for f in earlier.recorded if f.arbitration_id == IDS["BrakeTorqueCmdSecured"]]
    assert len(old_ws) == len(old_cmd) == 300
    later = Pair()
    later.hello()
    for k in range(200):
        # Tick k of the later run, then the earlier run's frames for its next tick (the next
        # freshness value, so the very one its ECU expects) and for this tick (the command
        # its plant expects): neither makes a tick or an answer.
        later.to_ecu(later.plant.tick_frames())
        answered = later.plant.command_for_tick()
        ticks = later.ecu.ticks
        replies = later.ecu.on_frame(old_ws[k + 1])
        assert {r.arbitration_id for r in replies} <= {IDS["SecOCSyncRequest"]}
        assert later.ecu.ticks == ticks
        assert later.plant_layer.receive(old_cmd[k])[0] is Verdict.REJECTED
        assert later.plant.command_for_tick() == answered
        later.plant.advance()
    assert later.plant_layer.freshness == 200  # the later run's values are the earlier run's
    ecu = later.ecu_layer.counters
    assert (ecu.mac_failures, ecu.replays, ecu.verified) == (200, 0, 200)
    plant = later.plant_layer.counters
    assert (plant.commands_mac_failed, plant.commands_replayed) == (200, 0)
    assert plant.commands_authentic == 200
    assert all(later.tick() for _ in range(5))


def test_after_many_lost_frames_the_ecu_resynchronises_and_never_goes_back() -> None:
    pair = Pair()
    pair.hello()
    for _ in range(10):
        pair.tick()
    for _ in range(300):  # lost on the way: more than the 8 freshness bits can bridge
        pair.plant.tick_frames()
        pair.plant.advance()
    layer = pair.ecu_layer
    answered = [pair.tick() for _ in range(RESYNC_AFTER_FAILURES + 2)]
    assert layer.counters.mac_failures >= RESYNC_AFTER_FAILURES and layer.counters.syncs == 2
    assert answered[-1] is True
    assert pair.plant_layer.counters.sessions == 2
    # A response for the outstanding nonce that was not made with the key: refused, and the
    # ECU stays in its session.
    nonce = 99
    layer._nonce = nonce  # a resynchronisation outstanding
    stranger = PlantSecOC(bytes(reversed(range(16))))
    stranger.receive(pair.ecu_layer._sync.request(nonce))
    forged = stranger.take_pending()
    now = layer.freshness
    pair.ecu.on_frame(forged[0])
    assert layer.freshness == now and layer.counters.syncs == 2
    assert layer.counters.sync_rejected == 1


def test_status_and_hello_say_what_the_layer_did() -> None:
    layer = EcuSecOC(KEY, nonce_source=lambda: 5)
    ecu = EcuApp(secoc=layer)
    hello = ecu.hello()
    ids = [f.arbitration_id for f in hello]
    assert ids == [IDS["AbsStatus"], IDS["AbsErrorCounters"], IDS["AbsSecOCStatus"],
                   IDS["SecOCSyncRequest"]]
    status = CODEC.message("AbsSecOCStatus", scaling=False).decode(hello[2].data)[2]
    assert status.SecOCSyncRequests == 1 and status.SecOCState == CODEC.value_of(
        "AbsSecOCStatus", "SecOCState", "NOT_SYNCHRONISED")
    assert layer._sync.nonce_of(hello[3].data) == 5
    # The request repeats with the same nonce until it is answered.
    assert ecu.on_watchdog()[-1] == hello[3]


@pytest.mark.slow
def test_bad_secoc_options_are_one_line_and_exit_2(tmp_path: Path) -> None:
    missing = str(tmp_path / "none.key")
    commands = [
        [sys.executable, "-m", "abs_ecu.node", "--secoc", "on", "--secoc-key", missing],
        [sys.executable, "-m", "abs_plant.node", "--secoc", "on", "--secoc-key", missing],
        [sys.executable, "-m", "abs_bench.cli", "run", "--bus", "inprocess", "--secoc", "on",
         "--secoc-key", missing, "--out", str(tmp_path / "out")],
        [sys.executable, "-m", "abs_ecu.node", "--secoc", "maybe"],
    ]
    for command in commands:
        done = subprocess.run(command, capture_output=True, text=True, timeout=120)
        assert done.returncode == 2, (command, done.stderr)
        assert "Traceback" not in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert not (tmp_path / "out").exists()


def test_a_secured_log_decodes_and_replays_as_the_plain_one(key_file: Path,
                                                           tmp_path: Path) -> None:
    from abs_bench.logs.buslog import authentic_records, decode_log, read_log_records
    from abs_bench.logs.replay import compare_rows, replay_inprocess, vouched_recording

    scenario = Scenario(end_time_s=0.3)
    plain, secured = ecu_spec("flc-vzlc"), ecu_spec("flc-vzlc", secoc_key=key_file)
    assert plain is not None and secured is not None
    off = run_inprocess_logged(scenario, plain, tmp_path / "off.log")
    on = run_inprocess_logged(scenario, secured, tmp_path / "on.log", secoc_key=key_file)
    decoded = {}
    for name, outcome in (("off", off), ("on", on)):
        records = list(authentic_records(read_log_records(outcome.log_path)))
        decoded[name] = decode_log(records)
        assert not decoded[name].stats.audit.findings
        vouched = vouched_recording(records, decoded[name])
        replayed = replay_inprocess(vouched.recording, plain.make_app(0.001))
        assert compare_rows(vouched.recorded_by_row, replayed, 0.001) is None
    assert _same_trace(decoded["off"].trace, decoded["on"].trace)
