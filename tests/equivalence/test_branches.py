"""Python firmware ≡ C firmware on the targeted streams, and the proofs behind the allow-list.

Every (stream, setup) of :func:`abs_bench.firmware.cbranches.plan` runs through both apps with
every output frame and every state field compared after every event, and is then checked for
reaching what it is written for (a stream that drifted off its condition would still compare
equal, and cover nothing). The rest holds the coverage allow-list
(:data:`abs_bench.firmware.ccoverage.UNREACHABLE`) to its reasons and its checker to both
directions of the rule. Sizes: the short streams are a few hundred to a few thousand events,
run on every controller variant; the two that run past 65535 ticks (about 66 000 events each,
once) take most of the file's time.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from itertools import pairwise
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_bench.firmware import cbranches, ccoverage, cdiff
from abs_dbc import Frame, default_codec
from abs_dbc.rx import RxStatus
from abs_ecu import c_build
from abs_ecu.app import EcuApp
from abs_ecu.c_core import CCoreError, CEcuCore
from abs_ecu.calibration import default_calibration
from abs_ecu.codes import AbsState, FaultCode, RxCode
from abs_ecu.controller import FuzzyPi
from abs_ecu.core import EcuCore
from abs_ecu.e2e_window import E2EState
from abs_ecu.first_build import FIRST_BUILD_DONE
from abs_ecu.intmath import div_round
from abs_ecu.lag import lag_step_q15
from abs_ecu.quarter_car_ecu import quarter_car_streams
from abs_ecu.supervision import Sample, Supervisor

Check = Callable[[cbranches.Outcome], None]
REACHES: dict[str, Check] = {}
CAL = default_calibration()
PEDAL_ID = default_codec().frame_id("DriverBrakeDemand")
WS_ID = default_codec().frame_id("WheelSpeed")


def reaches(name: str) -> Callable[[Check], Check]:
    """Register the check of what stream ``name`` must have driven the firmware into."""
    def register(check: Check) -> Check:
        REACHES[name] = check
        return check
    return register


def recovery_ticks(o: cbranches.Outcome) -> int:
    return o.python.core.supervisor.recovery_ticks


def pedal_timeout_ticks(o: cbranches.Outcome) -> int:
    timeout = o.python.core.supervisor.streams[1].spec.timeout_ticks
    assert timeout is not None
    return timeout


def wheel_ticks_between(o: cbranches.Outcome, start: int, stop: int) -> int:
    """WheelSpeed frames among the events start..stop-1."""
    return sum(isinstance(e, Frame) and e.arbitration_id == WS_ID for e in o.inputs[start:stop])


def watchdogs(o: cbranches.Outcome) -> list[tuple[AbsState, AbsState, FaultCode]]:
    """(state before, state after, fault code after) of each watchdog event."""
    return [(o.outputs[i - 1].state if i else AbsState.STANDBY, o.outputs[i].state,
             o.outputs[i].fault_code)
            for i, e in enumerate(o.inputs) if e == cdiff.WATCHDOG]


def first(o: cbranches.Outcome, state: AbsState, after: int = 0) -> int:
    return next(i for i in range(after, len(o.outputs)) if o.outputs[i].state is state)


def pedal_applied(frame: object) -> int | None:
    if not isinstance(frame, Frame) or frame.arbitration_id != PEDAL_ID:
        return None
    _status, _counter, values = default_codec().message("DriverBrakeDemand",
                                                        scaling=False).decode(frame.data)
    return None if values is None else int(values.PedalApplied)


@reaches("wheel-speed-beyond-dbc-range")
def _(o: cbranches.Outcome) -> None:
    # Four single values beyond the range and a run of three: each a range error.
    assert o.outputs[-1].counters.streams[0].implausible == 7
    assert o.entered([AbsState.ACTIVE, AbsState.FAULT])
    assert o.states[-1] == (AbsState.FAULT, FaultCode.WHEEL_SPEED_IMPLAUSIBLE)


@reaches("pedal-demand-beyond-dbc-range")
def _(o: cbranches.Outcome) -> None:
    # Four demands beyond the range, each counted once (the good frame after a run of them is
    # not a counter jump too).
    assert o.outputs[-1].counters.streams[1].errors == 4
    assert (AbsState.FAULT, FaultCode.PEDAL_IMPLAUSIBLE) in o.states


@reaches("pedal-applied-without-demand")
def _(o: cbranches.Outcome) -> None:
    assert o.outputs[-1].counters.streams[1].errors == 3
    assert o.states[-1] == (AbsState.FAULT, FaultCode.PEDAL_IMPLAUSIBLE)


@reaches("loss-degrades-and-heals")
def _(o: cbranches.Outcome) -> None:
    assert any(o.probes) and not o.probes[-1]
    assert AbsState.FAULT not in {state for state, _code in o.states}
    assert o.outputs[-1].state is AbsState.ACTIVE


@reaches("loss-expires-into-a-fault")
def _(o: cbranches.Outcome) -> None:
    assert (AbsState.FAULT, FaultCode.WHEEL_SPEED_COUNTER) in o.states


@reaches("errors-before-the-first-frame")
def _(o: cbranches.Outcome) -> None:
    window = o.python.core.supervisor.streams[0].state.window
    assert o.outputs[-1].counters.streams[0].crc == 10
    assert window.state == E2EState.VALID


@reaches("watchdog-before-first-frame")
def _(o: cbranches.Outcome) -> None:
    assert watchdogs(o) == [(AbsState.STANDBY, AbsState.STANDBY, FaultCode.NONE)] * 2
    assert o.outputs[-1].counters.streams[0].timeouts == 0
    assert o.outputs[-1].state is AbsState.ACTIVE


def _watchdog_faults_in(state: AbsState) -> Check:
    def check(o: cbranches.Outcome) -> None:
        assert watchdogs(o) == [(state, AbsState.FAULT, FaultCode.WHEEL_SPEED_TIMEOUT)]
        assert o.outputs[-1].counters.streams[0].timeouts == 1
        assert o.outputs[-1].counters.fault_entries == 1
    return check


reaches("watchdog-in-standby")(_watchdog_faults_in(AbsState.STANDBY))
reaches("watchdog-in-active")(_watchdog_faults_in(AbsState.ACTIVE))
reaches("watchdog-in-low-speed-off")(_watchdog_faults_in(AbsState.LOW_SPEED_OFF))
reaches("watchdog-in-fault")(_watchdog_faults_in(AbsState.FAULT))


@reaches("recovery-waits-for-release")
def _(o: cbranches.Outcome) -> None:
    fault = first(o, AbsState.FAULT)
    standby = first(o, AbsState.STANDBY, fault)
    assert wheel_ticks_between(o, fault, standby) > recovery_ticks(o)  # held while braking
    assert pedal_applied(o.inputs[standby - 1]) == 0  # left at the release
    assert o.entered([AbsState.ACTIVE, AbsState.FAULT, AbsState.STANDBY, AbsState.ACTIVE])


@reaches("pedal-timeout-during-recovery")
def _(o: cbranches.Outcome) -> None:
    assert o.outputs[-1].counters.streams[1].timeouts == 2  # two silences, each counted once
    assert (AbsState.FAULT, FaultCode.PEDAL_TIMEOUT) in o.states
    pedal_frames = [i for i, e in enumerate(o.inputs) if pedal_applied(e) is not None]
    resumed = max(b for a, b in pairwise(pedal_frames)
                  if wheel_ticks_between(o, a, b) > pedal_timeout_ticks(o))
    standby = first(o, AbsState.STANDBY, first(o, AbsState.FAULT))
    # The recovery time counts again from the pedal's return: STANDBY on its last tick.
    assert wheel_ticks_between(o, resumed, standby + 1) == recovery_ticks(o)


@reaches("pedal-silence-while-active")
def _(o: cbranches.Outcome) -> None:
    fault = first(o, AbsState.FAULT)
    assert o.states[fault] == (AbsState.FAULT, FaultCode.PEDAL_TIMEOUT)
    last_pedal = max(i for i in range(fault) if pedal_applied(o.inputs[i]) is not None)
    timeout = pedal_timeout_ticks(o)
    assert wheel_ticks_between(o, last_pedal, fault + 1) == timeout + 1
    assert o.outputs[-1].counters.streams[1].timeouts == 1


@reaches("repeat-after-corrupt-frame")
def _(o: cbranches.Outcome) -> None:
    counters = o.outputs[-1].counters
    assert counters.streams[0].crc == 16 and counters.streams[0].counter == 0


@reaches("corrupt-frames-past-255")
def _(o: cbranches.Outcome) -> None:
    assert o.peaks["wheel_bad_frames"] == 255
    counters = o.outputs[-1].counters
    assert counters.streams[0].crc == 255 and counters.streams[0].counter == 0
    assert o.python.core.supervisor.streams[0].state.ticks_since == 0  # accepted again


@reaches("bad-pedal-frames-past-top")
def _(o: cbranches.Outcome) -> None:
    assert o.peaks["pedal_debounce"] == 255
    assert o.outputs[-1].counters.streams[1].errors == 255  # each kind's sum saturates too


@reaches("isolated-pedal-errors")
def _(o: cbranches.Outcome) -> None:
    assert o.outputs[-1].counters.streams[1].errors == 1 + cbranches.ISOLATED_PEDAL_CYCLES
    assert all(out.state is not AbsState.FAULT for out in o.outputs)
    assert o.outputs[-1].state is AbsState.ACTIVE


@reaches("no-accepted-sample-nor-pedal-past-u16")
def _(o: cbranches.Outcome) -> None:
    assert o.peaks["ticks_since_accepted"] == cbranches.U16_TOP
    assert o.peaks["ticks_since_pedal"] == cbranches.U16_TOP
    assert o.python.core.supervisor.streams[0].state.ticks_since == 0  # accepted again


@reaches("valid-inputs-past-u16")
def _(o: cbranches.Outcome) -> None:
    assert o.peaks["good_ticks"] == cbranches.U16_TOP
    assert o.outputs[-1].state is AbsState.ACTIVE


@reaches("stop-without-input-lowpass")
def _(o: cbranches.Outcome) -> None:
    fuzzy = o.python.core.controllers[0].fuzzy  # type: ignore[attr-defined]
    assert fuzzy.slip_lpf_shift == 0 and fuzzy.ce_lpf_shift == 0
    assert all(out.state is AbsState.ACTIVE for out in o.outputs[2:])


@reaches("stop-with-ce-gain-below-one-per-tick")
def _(o: cbranches.Outcome) -> None:
    tick_us = o.python.core.tick_us
    assert div_round(1 * 1000, tick_us) == 0  # rounds to 0 per tick, held at 1:
    assert o.python.core.controllers[0].fuzzy.ce_gain_q8 == 1  # type: ignore[attr-defined]
    assert o.outputs[-1].vehicle_mu_q14 > 0  # the scheduled gains were in force too


def _active(o: cbranches.Outcome) -> list[int]:
    """Indices of the events after which the Python core was ACTIVE."""
    return [i for i, out in enumerate(o.outputs) if out.state is AbsState.ACTIVE]


@reaches("stop-with-first-build-off")
def _(o: cbranches.Outcome) -> None:
    cal = o.python.core.calibration
    assert cal.first_build_max_ms == 0 and not o.python.core.entry.builds[0].enabled
    active = _active(o)
    assert active and active[0] == 1 and active[-1] == len(o.outputs) - 1
    # The slip went past the re-entry slip while regulating (rearm was called) and the phase
    # never ran: its tick count stayed at the DONE marker throughout.
    assert any(o.outputs[i].slip_q15[0] >= cal.first_build_rearm_slip_q15 for i in active)
    assert set(o.probes) == {FIRST_BUILD_DONE}


@reaches("stop-without-prefill")
def _(o: cbranches.Outcome) -> None:
    cal = o.python.core.calibration
    assert cal.prefill_dnm == 0
    entry = _active(o)[0]
    # The phase's first tick: the brake model and the slip rate at 0 (reset, first tick), so
    # the hold torque max(m_c - spin, pre-fill) is 0, with the slip in the secant's range.
    assert o.probes[entry - 1] == FIRST_BUILD_DONE and o.probes[entry] == 1
    assert cal.first_build_secant_min_slip_q15 <= o.outputs[entry].slip_q15[0] \
        < cal.slip_target_q15


@reaches("stop-with-empty-gain-schedule")
def _(o: cbranches.Outcome) -> None:
    cal = o.python.core.calibration
    controller = o.python.core.controllers[0]
    assert cal.gain_schedule == () and controller.gains_scheduled  # type: ignore[attr-defined]
    assert any(o.outputs[i].vehicle_mu_q14 > 0 for i in _active(o))  # a valid estimate
    assert controller.gains == (  # type: ignore[attr-defined]
        cal.e_gain_q8, cal.ce_gain_q8, cal.du_gain_dnm_per_ms)


@reaches("stop-with-moving-zero")
def _(o: cbranches.Outcome) -> None:
    assert o.python.core.controllers[0].z0_scheduled  # type: ignore[attr-defined]
    active = _active(o)
    # The zero changed between two ticks of one ABS cycle (ACTIVE throughout).
    assert active == list(range(active[0], len(o.outputs)))
    assert any(o.probes[i] != o.probes[i + 1] for i in active[:-1])


@reaches("pedal-drop-while-regulating")
def _(o: cbranches.Outcome) -> None:
    clamped = 0
    for i in _active(o)[1:]:
        before, after = o.probes[i - 1], o.probes[i]
        assert isinstance(before, cbranches.LagSnapshot)
        assert isinstance(after, cbranches.LagSnapshot)
        event = o.inputs[i]
        if before.first_build_running or after.first_build_running \
                or not isinstance(event, Frame) or event.arbitration_id != WS_ID:
            continue
        # The tick's lag step re-run unclamped from the state before it: a different output
        # means the clamp to the window acted.
        unclamped = lag_step_q15(copy.copy(before.lag), after.integrator_dnm)
        if unclamped != after.output_dnm:
            clamped += 1
            assert after.output_dnm == cbranches.PEDAL_EASED_DNM < unclamped
    assert clamped >= 1
    assert o.outputs[-1].state is AbsState.ACTIVE


def test_bang_bang_never_hands_over_from_a_first_build(monkeypatch: pytest.MonkeyPatch) -> None:
    """abs_controller_bangbang.c bangbang_start_from: no core calls it (no first build)."""
    app = EcuApp(EcuCore(controller="bang-bang"))
    calls: list[tuple[int, int]] = []
    monkeypatch.setattr(app.core.controllers[0], "start_from",
                        lambda limit, torque: calls.append((limit, torque)))
    writer = cbranches.StreamWriter()
    for k in range(1000):
        phase = k % 200  # the slip swept 0.02 ... 0.32 and back every 200 ms
        writer.slip_q15 = 655 + min(phase, 200 - phase) * 100
        writer.ticks(1)
    for event in writer.events:
        assert isinstance(event, Frame)
        app.on_frame(event)
    assert not type(app.core.controllers[0]).uses_first_build
    assert app.core.outputs.state is AbsState.ACTIVE and calls == []


def _plan_id(stream: cbranches.Stream, setup: cbranches.Setup) -> str:
    calibration = "" if setup.calibration is None else f"-cal{stream.setups.index(setup)}"
    return f"{stream.name}-{setup.controller}-{setup.tick_us}us{calibration}"


@pytest.mark.slow
@pytest.mark.parametrize(("stream", "setup"), [
    pytest.param(stream, setup, id=_plan_id(stream, setup)) for stream, setup in cbranches.plan()])
def test_targeted_stream_equal_in_python_and_c_and_reaching_its_condition(
        stream: cbranches.Stream, setup: cbranches.Setup) -> None:
    outcome = cbranches.run(stream, setup)
    assert outcome.mismatch is None, outcome.mismatch.describe()
    assert outcome.events == len(outcome.inputs) == len(outcome.outputs)
    REACHES[stream.name](outcome)


def test_every_stream_has_its_check_and_the_plan_covers_every_variant() -> None:
    assert set(REACHES) == {s.name for s in cbranches.STREAMS}
    planned = {setup.controller for _s, setup in cbranches.plan()}
    assert planned == set(cbranches.VARIANTS)


def test_sealed_frames_carry_out_of_range_values_behind_an_intact_crc() -> None:
    codec = default_codec()
    omega = codec.spec("WheelSpeed").signals["WheelAngularSpeed"]
    frame = cbranches.StreamWriter().wheel_frame(omega_mrad_s=omega.raw_maximum + 1)
    assert codec.decode(frame.arbitration_id, frame.data, scaling=False).status \
        is RxStatus.OUT_OF_RANGE
    bad = cbranches.corrupted(frame)
    assert codec.decode(bad.arbitration_id, bad.data).status is RxStatus.CRC_ERROR


# -- the allow-list's reasons -------------------------------------------------------------------


@pytest.mark.parametrize(("message", "signal", "covers"), [
    ("WheelSpeed", "WheelSpeed_CRC", True),
    ("WheelSpeed", "WheelSpeed_Counter", True),
    ("DriverBrakeDemand", "DriverBrakeDemand_CRC", True),
    ("DriverBrakeDemand", "DriverBrakeDemand_Counter", True),
    ("DriverBrakeDemand", "PedalApplied", True),
    ("WheelSpeed", "WheelAngularSpeed", False),  # these three can be out of range: reached
    ("WheelSpeed", "VehicleSpeed", False),
    ("DriverBrakeDemand", "PedalTorqueDemand", False),
    *(("WheelSpeeds4W", f"WheelSpeed{corner}", True) for corner in ("FL", "FR", "RL", "RR")),
    ("InertialSensor", "LongitudinalAccel", True),
    ("InertialSensor", "YawRate", True),
    ("DriverBrakeDemand4W", "PedalApplied4W", True),
    ("DriverBrakeDemand4W", "FrontTorqueDemand", False),  # reached by the random streams
    ("DriverBrakeDemand4W", "RearTorqueDemand", False),
])
def test_range_checks_on_the_allow_list_are_those_whose_range_covers_the_field(
        message: str, signal: str, covers: bool) -> None:
    assert default_codec().spec(message).signals[signal].covers_its_field is covers


@settings(max_examples=200, deadline=None, derandomize=True, database=None)
@given(st.lists(st.builds(Sample, rx=st.sampled_from(list(RxCode)),
                          counter=st.integers(-1, 15),
                          values=st.tuples(st.integers(0, 1), st.sampled_from([0, 1, 200, 40_000])
                                           | st.integers(0, 65535))),
                max_size=60))
def test_the_supervisor_never_keeps_pedal_applied_with_zero_demand(samples: list[Sample]) -> None:
    """abs_core.c transition: PedalApplied 1 implies a demand above 0 (allow-list entry)."""
    supervisor = Supervisor(CAL, quarter_car_streams(CAL, 1000), 1000)
    for sample in samples:
        supervisor.take(1, sample)
        applied, demand = supervisor.values("pedal")[:2]
        assert not (applied == 1 and demand == 0)


def test_the_smallest_tick_the_c_core_takes_keeps_the_torque_gain_at_one_lsb_or_more() -> None:
    """abs_controller_flc.c abs_fuzzy_pi_gains: du >= 1 over the C core's domain (allow-list)."""
    shortest_window = CAL.replace(friction_window_ms=1, du_gain_dnm_per_ms=1,
                                  gain_schedule=((CAL.gain_schedule[0][0], 2560, 256000, 1),))
    with pytest.raises(CCoreError):
        CEcuCore(shortest_window, 3)  # a 1 ms window of 334 ticks: refused
    CEcuCore(shortest_window, 4)
    for tick_us in range(4, 10_001):
        assert div_round(1 * tick_us << 8, 1000) >= 1
    assert FuzzyPi(shortest_window, 4).du_gain_q8 == 1


# -- the checker of the rule --------------------------------------------------------------------


def _figures(counts: dict[tuple[int, int], int]) -> dict[str, ccoverage.Coverage]:
    cov = ccoverage.Coverage()
    cov.control = {ccoverage.Branch("abs_x.c", line, index, "f"): n
                   for (line, index), n in counts.items()}
    return {"abs_x.c": cov}


@pytest.fixture()
def source(tmp_path: Path) -> Path:
    (tmp_path / "abs_x.c").write_text("int f(int a)\n{\n    return a > 0 ? a : 0;\n}\n",
                                      encoding="utf-8")
    return tmp_path


ENTRY = ccoverage.Unreachable("abs_x.c", "a > 0 ? a : 0", 1, "a is positive")


def test_the_checker_passes_taken_and_listed_branches(source: Path) -> None:
    assert ccoverage.verdict(_figures({(3, 0): 5, (3, 1): 0}), source, [ENTRY], []) == []


def test_the_checker_fails_an_untaken_branch_not_listed(source: Path) -> None:
    problems = ccoverage.verdict(_figures({(3, 0): 0, (3, 1): 0}), source, [ENTRY], [])
    assert problems == ["not taken and not on the allow-list: abs_x.c:3 branch 0 (f)"]


def test_the_checker_fails_a_listed_branch_that_was_taken(source: Path) -> None:
    problems = ccoverage.verdict(_figures({(3, 0): 5, (3, 1): 2}), source, [ENTRY], [])
    assert len(problems) == 1 and "was taken 2 times" in problems[0]


def test_an_entry_follows_its_line_when_edits_move_it(source: Path) -> None:
    (source / "abs_x.c").write_text("/* moved */\nint f(int a)\n{\n    return a > 0 ? a : 0;\n}\n",
                                    encoding="utf-8")
    assert ccoverage.verdict(_figures({(4, 0): 5, (4, 1): 0}), source, [ENTRY],
                             [("abs_x.c", "a > 0 ? a : 0", 0)]) == [
        "abs_x.c:4 branch 0 is driven now: remove it from NOT_YET_DRIVEN"]


@pytest.mark.parametrize("code, says", [
    ("a < 0 ? 0 : a", "but got none"),
    ("a", "but got lines 1, 3"),
])
def test_the_checker_fails_an_anchor_found_nowhere_or_twice(source: Path, code: str,
                                                            says: str) -> None:
    figures = _figures({(3, 0): 5, (3, 1): 0})
    entry = ccoverage.Unreachable("abs_x.c", code, 1, "a is positive")
    problems = ccoverage.verdict(figures, source, [entry], [])
    assert problems[0] == (f"allow-list entry abs_x.c {code!r} branch 1: Expected exactly one "
                           f"line of abs_x.c to hold {code!r}, {says}.")
    assert problems[1:] == ["not taken and not on the allow-list: abs_x.c:3 branch 1 (f)"]
    gap = ccoverage.verdict(figures, source, [ENTRY], [("abs_x.c", code, 0)])
    assert gap == [f"NOT_YET_DRIVEN entry abs_x.c {code!r} branch 0: Expected exactly one line "
                   f"of abs_x.c to hold {code!r}, {says}."]


def test_the_checker_fails_two_entries_naming_one_branch_or_a_branch_that_is_not(
        source: Path) -> None:
    twice = ccoverage.Unreachable("abs_x.c", "return a > 0", 1, "a is positive")
    assert ccoverage.verdict(_figures({(3, 0): 5, (3, 1): 0}), source, [ENTRY, twice], []) == [
        "allow-list entry abs_x.c 'return a > 0' branch 1: another entry names it"]
    gone = ccoverage.Unreachable("abs_x.c", "a > 0 ? a : 0", 7, "a is positive")
    assert ccoverage.verdict(_figures({(3, 0): 5}), source, [gone], []) == [
        "allow-list entry abs_x.c:3 branch 7: no such control-path branch"]


def test_every_anchor_of_the_firmware_holds() -> None:
    """The real lists' anchors each name one line of today's C (the coverage run checks the
    branches themselves)."""
    src = c_build.source_dir()
    for file, code, _index in [*((e.file, e.code, e.index) for e in ccoverage.UNREACHABLE),
                               *ccoverage.NOT_YET_DRIVEN]:
        assert isinstance(ccoverage.anchor_line(src, file, code), int), (file, code)


def test_every_allow_list_entry_has_a_reason_and_a_comment_at_its_branch() -> None:
    src = c_build.source_dir()
    for entry in ccoverage.UNREACHABLE:
        assert len(entry.reason) > 40, entry
        line = ccoverage.anchor_line(src, entry.file, entry.code)
        assert isinstance(line, int), line
        lines = (src / entry.file).read_text(encoding="utf-8").splitlines()
        near = lines[max(0, line - 8):line + 4]
        assert any("UNREACHABLE" in text for text in near), f"no comment near {entry}"
