"""The fault model of the plant-ECU link: the spec syntax, netem's generator, each fault kind.

No bus here: the model is a pure function of the frames that reach it (their order per
direction) and its seeds. The bus tests (``tests/tools/faults/test_faults_bus.py``) hold it to
the kernel.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from abs_bench.runs.controllers import make_ecu_app
from abs_dbc import Frame, RxStatus, default_codec, e2e
from abs_ecu.codes import AbsState, FaultCode
from abs_link import fault_spec
from abs_link.errors import LinkError
from abs_link.fault_spec import KINDS, FaultSpecError, parse_fault, parse_faults
from abs_link.faults import (
    ECU,
    PLANT,
    SENT_BEFORE_WHEEL_SPEED,
    FaultModel,
    FaultyLink,
    unanswerable_windows,
)
from abs_link.netem_random import NetemRandom, probability_u32
from abs_plant.app import PlantApp
from abs_plant.errors import ScenarioError
from abs_plant.scenario import Scenario

CODEC = default_codec()
WS = CODEC.message("WheelSpeed")
PEDAL = CODEC.message("DriverBrakeDemand")
CMD = CODEC.message("BrakeTorqueCmd")
TICK_S = 0.001


def ws_frame(counter: int, omega: float = 90.0, v: float = 30.0) -> Frame:
    return WS.frame(WheelSpeed_Counter=counter % 16, WheelAngularSpeed=omega, VehicleSpeed=v)


def cmd_frame(counter: int, torque: float = 1000.0) -> Frame:
    return CMD.frame(BrakeTorqueCmd_Counter=counter % 16, AbsActive=1, TorqueRequest=torque)


def pass_ticks(model: FaultModel, ticks: int, *, answer: bool = True,
               omega: float = 90.0) -> list[list[tuple[str, Frame]]]:
    """Drive ``ticks`` ticks of WheelSpeed (and the ECU's answer); deliveries per tick."""
    out = []
    for k in range(ticks):
        tick = model.on_frame(PLANT, ws_frame(k, omega))
        if answer:
            tick += model.on_frame(ECU, cmd_frame(k))
        out.append(tick)
    return out


# -- the spec ----------------------------------------------------------------------------------

DOC_EXAMPLES = [
    "drop:WheelSpeed:rate=0.05:from=0.5",
    "corrupt:BrakeTorqueCmd:xor=00000080:crc=fixed",
    "corrupt:WheelSpeed:bits=2:rate=0.1:seed=7",
    "delay:WheelSpeed:by=5ms:from=1:for=100ms",
    "duplicate:DriverBrakeDemand:rate=0.5",
    "replay:WheelSpeed:age=16ms:from=1",
    "freeze:WheelSpeed:from=1:for=200ms",
    "babble:BrakeTorqueCmd:count=4:data=spoof",
    "silence:ECU:from=1:for=50ms",
    "down:from=1:for=20ms",
]


@pytest.mark.parametrize("text", DOC_EXAMPLES)
def test_every_example_of_the_syntax_parses_to_what_it_says(text: str) -> None:
    spec = parse_fault(text)
    assert spec.kind == text.split(":")[0] and spec.text == text
    assert spec.kind in KINDS


def test_every_kind_has_a_model_and_campaign_cases_and_no_list_names_another() -> None:
    """fault_spec.FAULT_KINDS is the one registry of the kinds: the model's classes are held
    to it, and the campaign (``abs-bench faults`` claims every kind) runs each at its levels,
    a missing kind named."""
    from abs_bench.faults.campaign import campaign_cases, control_messages
    from abs_dbc.vehicles import VEHICLES
    from abs_link import faults

    assert tuple(fault_spec.FAULT_KINDS) == KINDS
    assert all(kind.levels for kind in fault_spec.FAULT_KINDS.values())
    unmodelled = [kind for kind in KINDS if kind not in faults._KINDS]
    assert unmodelled == [], "kinds without their class in abs_link.faults._KINDS"
    assert [kind for kind in faults._KINDS if kind not in KINDS] == [], "classes of no kind"
    for name in VEHICLES:
        for quick in (False, True):
            covered = {parse_fault(case.spec).kind
                       for case in campaign_cases(control_messages(name), quick=quick)}
            missing = [kind for kind in KINDS if kind not in covered]
            assert missing == [], (f"abs-bench faults ({name}, quick={quick}) has no case "
                                   f"of {missing}: give it levels in FAULT_KINDS")


def test_times_rates_and_windows_are_read_as_written() -> None:
    spec = parse_fault("delay:WheelSpeed:by=5ms:from=1:for=100ms:rate=0.25:seed=9")
    assert (spec.by_s, spec.from_s, spec.to_s, spec.rate, spec.seed) == (
        pytest.approx(0.005), 1.0, pytest.approx(1.1), 0.25, 9)
    assert parse_fault("drop:WheelSpeed").whole_run
    assert parse_fault("corrupt:WheelSpeed:xor=0000000800").xor == bytes.fromhex("0000000800")
    assert parse_fault("babble:0x123:count=3").babble_id == 0x123
    assert parse_fault("babble:0x100").target == "WheelSpeed"  # a known ID is its message
    assert parse_fault("silence:plant").target == "PLANT"


@pytest.mark.parametrize(("text", "words"), [
    ("", "empty"),
    ("smash:WheelSpeed", "fault kind among"),
    ("drop:WheelSped", "message among"),
    ("drop:rate=0.5", "message after drop"),
    ("drop:WheelSpeed:rate=0", "probability within (0, 1]"),
    ("drop:WheelSpeed:rate=abc", "probability"),
    ("drop:WheelSpeed:speed=3", "keys among"),
    ("drop:WheelSpeed:rate", "key=value"),
    ("drop:WheelSpeed:from=1:to=0.5", "to= after from="),
    ("drop:WheelSpeed:to=1:for=1", "either to= or for="),
    ("drop:WheelSpeed:from=soon", "a time such as"),
    ("corrupt:WheelSpeed:xor=zz", "in hex"),
    ("corrupt:BrakeTorqueCmd:xor=0000000001", "up to 4 bytes"),
    ("corrupt:WheelSpeed:xor=00", "a bit set"),
    ("corrupt:WheelSpeed:bits=99", "within [1, 64]"),
    ("corrupt:AbsStatus:crc=fixed", "E2E-protected"),
    ("corrupt:WheelSpeed:crc=good", "one of stale, fixed"),
    ("delay:WheelSpeed", "by="),
    ("replay:WheelSpeed", "age="),
    ("silence:GATEWAY", "node among"),
    ("babble:0x900", "0x000..0x7FF"),
    ("babble:PlantTruthTyre:data=spoof", "E2E-protected"),
    ("drop:WheelSpeed:rate=0.5:rate=0.6", "once"),
])
def test_a_bad_spec_is_one_line_naming_what_is_wrong(text: str, words: str) -> None:
    with pytest.raises(FaultSpecError) as caught:
        parse_fault(text)
    message = str(caught.value)
    assert words in message and "\n" not in message
    # Every command prints the link's errors as one line; a bad spec is a ValueError too.
    assert isinstance(caught.value, LinkError) and isinstance(caught.value, ValueError)


def test_a_scenario_carries_its_faults_and_a_fault_free_one_is_unchanged() -> None:
    assert "faults" not in Scenario().to_mapping()
    faulted = Scenario.from_mapping({"faults": ["drop:WheelSpeed:rate=0.05:from=0.5"]})
    assert faulted.faults == parse_faults(["drop:WheelSpeed:rate=0.05:from=0.5"])
    assert Scenario.from_mapping(faulted.to_mapping()) == faulted
    with pytest.raises(ScenarioError, match="scenario field faults: Expected a fault kind"):
        Scenario.from_mapping({"faults": ["smash:WheelSpeed"]})
    with pytest.raises(ScenarioError, match="list of fault specs"):
        Scenario.from_mapping({"faults": "drop:WheelSpeed"})


@pytest.mark.slow
def test_the_run_command_refuses_a_bad_fault_in_one_line(tmp_path: object) -> None:
    done = subprocess.run(
        [sys.executable, "-m", "abs_bench.cli", "run", "--bus", "inprocess", "--fault",
         "drop:WheelSpeed:rate=2", "--out", str(tmp_path)],
        capture_output=True, text=True, check=False)
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "Traceback" not in done.stderr
    assert "rate=" in done.stderr


# -- netem's generator -------------------------------------------------------------------------


def test_netem_probabilities_hold_their_edges_and_their_rate() -> None:
    assert probability_u32(1.0) == 0xFFFFFFFF
    rng = NetemRandom(3)
    assert all(rng.event(probability_u32(1.0)) for _ in range(1000))
    rng = NetemRandom(5)
    hits = sum(rng.event(probability_u32(0.1)) for _ in range(100_000))
    assert 9_000 < hits < 11_000
    assert [NetemRandom(42).next_u32() for _ in range(3)] == [
        NetemRandom(42).next_u32() for _ in range(3)]
    assert NetemRandom(42).next_u32() != NetemRandom(43).next_u32()


# -- each kind ---------------------------------------------------------------------------------


def test_drop_in_a_window_removes_exactly_those_ticks() -> None:
    model = FaultModel(parse_faults(["drop:WheelSpeed:from=5ms:for=3ms"]), TICK_S)
    delivered = pass_ticks(model, 12)
    reached = [k for k, tick in enumerate(delivered) if any(n == ECU for n, _f in tick)]
    assert reached == [0, 1, 2, 3, 4, 8, 9, 10, 11]
    assert model.counts()[0].hit == 3 and model.first_hit_tick == 5


def test_a_rate_draws_once_per_frame_in_the_window_as_netem_would() -> None:
    model = FaultModel(parse_faults(["drop:WheelSpeed:rate=0.3:seed=11"]), TICK_S)
    delivered = pass_ticks(model, 500, answer=False)
    rng = NetemRandom(11)
    expected = [not rng.event(probability_u32(0.3)) for _ in range(500)]
    assert [bool(tick) for tick in delivered] == expected


def test_corrupt_with_a_fixed_crc_is_a_valid_frame_with_a_wrong_value() -> None:
    fixed = FaultModel(parse_faults(["corrupt:WheelSpeed:xor=0000000800:crc=fixed"]), TICK_S)
    stale = FaultModel(parse_faults(["corrupt:WheelSpeed:xor=0000000800"]), TICK_S)
    original = ws_frame(3)
    (_n, good_crc), = fixed.on_frame(PLANT, original)
    (_n, bad_crc), = stale.on_frame(PLANT, original)
    status, counter, values = WS.decode(good_crc.data)
    assert status is RxStatus.OK and counter == 3
    assert abs(values.WheelAngularSpeed - 90.0) == pytest.approx(2.048)  # bit 3 of byte 3
    assert WS.decode(bad_crc.data)[0] is RxStatus.CRC_ERROR
    assert bad_crc.data[1:] == good_crc.data[1:]


def test_random_bit_flips_flip_exactly_that_many_bits() -> None:
    model = FaultModel(parse_faults(["corrupt:WheelSpeed:bits=3:seed=4"]), TICK_S)
    for k in range(50):
        original = ws_frame(k)
        (_n, flipped), = model.on_frame(PLANT, original)
        changed = int.from_bytes(original.data, "little") ^ int.from_bytes(flipped.data, "little")
        assert bin(changed).count("1") == 3


def test_a_delay_holds_frames_for_whole_ticks_and_releases_them_at_a_tick_start() -> None:
    model = FaultModel(parse_faults(["delay:WheelSpeed:by=2ms:from=3ms:for=2ms"]), TICK_S)
    delivered = pass_ticks(model, 8, answer=False)
    counters = [[e2e.counter_of(f.data) for _n, f in tick] for tick in delivered]
    assert counters == [[0], [1], [2], [], [], [3, 5], [4, 6], [7]]


def test_duplicate_and_silence_and_down() -> None:
    model = FaultModel(parse_faults(["duplicate:WheelSpeed:from=1ms:for=1ms"]), TICK_S)
    assert [len(t) for t in pass_ticks(model, 3, answer=False)] == [1, 2, 1]
    model = FaultModel(parse_faults(["silence:ECU:from=1ms:for=2ms"]), TICK_S)
    to_plant = [sum(n == PLANT for n, _f in t) for t in pass_ticks(model, 4)]
    assert to_plant == [1, 0, 0, 1]
    model = FaultModel(parse_faults(["down:from=1ms:for=1ms"]), TICK_S)
    assert [len(t) for t in pass_ticks(model, 3)] == [2, 0, 2]
    assert model.down_windows() == [(1, 2)] and model.segment_down(1)


@pytest.mark.parametrize("text", ["silence:PLANT:from=2ms:for=3ms", "silence:ECU:from=2ms:for=3ms",
                                  "down:from=2ms:for=3ms", "silence:ECU:from=6ms"])
def test_the_unanswerable_windows_are_the_ticks_whose_answer_the_model_loses(text: str) -> None:
    """The lockstep plant paces these ticks without waiting for an answer: they must be
    exactly the ticks whose command never reaches the plant, dated as the model dates them."""
    specs = parse_faults([text])
    model = FaultModel(specs, TICK_S)
    cmd_id = default_codec().frame_id("BrakeTorqueCmd")
    answered = []
    for k in range(9):  # an ECU answers a tick whose wheel speeds it got
        tick = model.on_frame(PLANT, ws_frame(k, 90.0))
        if any(n == ECU for n, _f in tick):
            tick += model.on_frame(ECU, cmd_frame(k))
        answered.append(any(n == PLANT and f.arbitration_id == cmd_id for n, f in tick))
    windows = unanswerable_windows(specs, TICK_S)
    in_window = [any(k >= a and (b is None or k < b) for a, b in windows) for k in range(9)]
    assert in_window == [not a for a in answered]
    assert any(in_window)


def test_faults_that_let_answers_through_have_no_unanswerable_window() -> None:
    specs = parse_faults(["drop:WheelSpeed:rate=1:from=2ms:for=3ms", "delay:WheelSpeed:by=2ms",
                          "freeze:WheelSpeed:from=1ms"])
    assert unanswerable_windows(specs, TICK_S) == []


def test_a_replay_sixteen_ticks_old_carries_the_counter_the_receiver_expects() -> None:
    model = FaultModel(parse_faults(["replay:WheelSpeed:age=16ms:from=20ms"]), TICK_S)
    delivered = pass_ticks(model, 24, answer=False, omega=0.0)
    for k, tick in enumerate(delivered):
        (_n, frame), = tick
        expected = ws_frame(k - 16 if k >= 20 else k, 0.0)
        assert frame == expected  # same counter value: the alive counter cannot tell


def test_freeze_keeps_the_value_with_a_live_counter_and_a_valid_crc() -> None:
    model = FaultModel(parse_faults(["freeze:WheelSpeed:from=2ms"]), TICK_S)
    out = []
    for k in range(6):
        (_n, frame), = model.on_frame(PLANT, ws_frame(k, omega=90.0 - k))
        out.append(WS.decode(frame.data))
    assert all(status is RxStatus.OK for status, _c, _v in out)
    assert [c for _s, c, _v in out] == [0, 1, 2, 3, 4, 5]
    assert [v.WheelAngularSpeed for _s, _c, v in out] == pytest.approx(
        [90.0, 89.0, 88.0, 88.0, 88.0, 88.0])
    frozen = FaultModel(parse_faults(["freeze:WheelSpeed:from=2ms:hold=frame"]), TICK_S)
    counters = [WS.decode(frozen.on_frame(PLANT, ws_frame(k))[0][1].data)[1] for k in range(5)]
    assert counters == [0, 1, 2, 2, 2]


def test_babble_adds_its_frames_at_each_tick_start_toward_the_receiver() -> None:
    model = FaultModel(parse_faults(["babble:BrakeTorqueCmd:count=3:data=spoof:from=2ms"]),
                       TICK_S)
    delivered = pass_ticks(model, 5)
    for k, tick in enumerate(delivered):
        spoofs = [f for n, f in tick if n == PLANT][:-1]  # the ECU's own answer comes last
        assert len(spoofs) == (3 if k >= 2 else 0)
        for frame in spoofs:
            status, counter, _values = CMD.decode(frame.data)
            # Valid E2E, and the counter the plant accepts for this tick.
            assert status is RxStatus.OK and counter == k % 16
    random_ids = FaultModel(parse_faults(["babble:0x123:count=2"]), TICK_S)
    tick = random_ids.on_frame(PLANT, ws_frame(0))
    assert sorted(n for n, f in tick if f.arbitration_id == 0x123) == [ECU, ECU, PLANT, PLANT]


def test_the_ecu_frames_are_dated_by_their_counter_not_by_their_arrival() -> None:
    specs = parse_faults(["silence:ECU:from=3ms:for=1ms"])
    early, late = FaultModel(specs, TICK_S), FaultModel(specs, TICK_S)
    for k in range(3):
        early.on_frame(PLANT, ws_frame(k))
        late.on_frame(PLANT, ws_frame(k))
        early.on_frame(ECU, cmd_frame(k))
        late.on_frame(ECU, cmd_frame(k))
    late.on_frame(PLANT, ws_frame(3))
    early.on_frame(PLANT, ws_frame(3))
    # The answer to tick 2 arrives after tick 3 began in one, before in the other: same fate.
    assert early.on_frame(ECU, cmd_frame(2)) == late.on_frame(ECU, cmd_frame(2)) != []
    assert early.on_frame(ECU, cmd_frame(3)) == late.on_frame(ECU, cmd_frame(3)) == []


def test_the_plant_sends_the_frames_the_model_dates_before_wheel_speed_first() -> None:
    app = PlantApp(Scenario())
    names = [CODEC.spec_by_id(f.arbitration_id).name for f in app.tick_frames()]
    ws_index = names.index(app.wire.tick_message())
    assert set(names[:ws_index]) == {name for role in SENT_BEFORE_WHEEL_SPEED
                                     for name in app.wire.messages(role)}


def test_the_watchdog_in_simulated_time_faults_a_silent_stream_as_abs_ecu_does() -> None:
    app = make_ecu_app("flc-vzlc", TICK_S, "python")
    tick = [0]
    link = FaultyLink(app, FaultModel(parse_faults(["silence:PLANT:from=50ms:for=45ms"]),
                                      TICK_S), clock=lambda: tick[0] * TICK_S, watchdog_s=0.02)
    for k in range(120):
        tick[0] = k
        if k % 10 == 0:
            link.on_frame(PEDAL.frame(DriverBrakeDemand_Counter=(k // 10) % 16, PedalApplied=1,
                                      PedalTorqueDemand=3000.0))
        link.on_frame(ws_frame(k, omega=93.75 - 0.002 * k, v=30.0 - 0.0006 * k))
        if k == 94:  # the silence's last tick: the watchdog has put the ECU into FAULT
            assert app.core.outputs.state is AbsState.FAULT
            assert app.core.outputs.fault_code is FaultCode.WHEEL_SPEED_TIMEOUT
        if k == 60:  # a silence shorter than the watchdog is not a fault yet
            assert app.core.outputs.state is not AbsState.FAULT
    assert link.watchdog_expiries == 2  # at 20 and 40 ms into the 45 ms silence
    counters = app.snapshot()
    assert counters["core.state.supervisor.counters.streams[0].timeouts"] == 2
