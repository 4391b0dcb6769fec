"""EcuApp: the frame layer (one reply per WheelSpeed with its counter, status cycle, bad frames)
and the integer codes mirrored from the DBC's value tables."""

from __future__ import annotations

import random

import pytest

from abs_dbc import Frame, default_codec
from abs_dbc import names as n
from abs_ecu.app import EcuApp
from abs_ecu.codes import AbsState, FaultCode, SurfaceClass

CODEC = default_codec()
WS_ID = CODEC.frame_id(n.WheelSpeed.MESSAGE)
CMD_ID = CODEC.frame_id(n.BrakeTorqueCmd.MESSAGE)
STATUS_ID = CODEC.frame_id(n.AbsStatus.MESSAGE)
COUNTERS_ID = CODEC.frame_id(n.AbsErrorCounters.MESSAGE)
PEDAL_ID = CODEC.frame_id(n.DriverBrakeDemand.MESSAGE)


def ws(counter: int, omega: int = 93_750, v: int = 30_000) -> Frame:
    return Frame(WS_ID, CODEC.encode(n.WheelSpeed.MESSAGE, {
        n.WheelSpeed.COUNTER: counter, n.WheelSpeed.WHEEL_ANGULAR_SPEED: omega,
        n.WheelSpeed.VEHICLE_SPEED: v}, scaling=False))


def pedal(counter: int, demand: int = 40_000) -> Frame:
    return Frame(PEDAL_ID, CODEC.encode(n.DriverBrakeDemand.MESSAGE, {
        n.DriverBrakeDemand.COUNTER: counter, n.DriverBrakeDemand.PEDAL_APPLIED: int(demand > 0),
        n.DriverBrakeDemand.PEDAL_TORQUE_DEMAND: demand}, scaling=False))


def decode(frame: Frame) -> dict[str, float | int]:
    rx = CODEC.decode(frame.arbitration_id, frame.data, scaling=False)
    assert rx.ok, rx
    return dict(rx.signals)


@pytest.mark.parametrize(("enum", "signal"), [
    (AbsState, n.AbsStatus.ABS_STATE), (FaultCode, n.AbsStatus.FAULT_CODE),
    (SurfaceClass, n.AbsStatus.SURFACE_CLASS)])
def test_codes_equal_the_dbc_value_tables(enum: type, signal: str) -> None:
    message = CODEC.database.get_message_by_name(n.AbsStatus.MESSAGE)
    choices = message.get_signal_by_name(signal).choices
    assert {int(k): str(v) for k, v in choices.items()} == {m.value: m.name for m in enum}


def test_each_wheel_speed_frame_gets_one_command_with_its_counter_and_status_every_10() -> None:
    app = EcuApp()
    cmd_counters, status_ticks = [], []
    for k in range(40):
        replies = ([] if k % 10 else app.on_frame(pedal(k // 10 % 16))) + app.on_frame(ws(k % 16))
        cmds = [r for r in replies if r.arbitration_id == CMD_ID]
        assert len(cmds) == 1
        cmd_counters.append(decode(cmds[0])[n.BrakeTorqueCmd.COUNTER])
        if any(r.arbitration_id == STATUS_ID for r in replies):
            assert any(r.arbitration_id == COUNTERS_ID for r in replies)
            status_ticks.append(k)
    assert cmd_counters == [k % 16 for k in range(40)]
    assert status_ticks == [0, 10, 20, 30]
    last = decode(cmds[0])
    assert last[n.BrakeTorqueCmd.ABS_ACTIVE] == 1
    assert 0 < last[n.BrakeTorqueCmd.TORQUE_REQUEST] <= 40_000


def test_garbage_never_crashes_and_is_counted() -> None:
    app = EcuApp()
    rng = random.Random(1234)
    app.on_frame(pedal(0))
    for k in range(3000):
        kind = rng.randrange(4)
        if kind == 0:
            data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
            replies = app.on_frame(Frame(WS_ID, data))
            assert sum(r.arbitration_id == CMD_ID for r in replies) == 1
        elif kind == 1:
            junk = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
            app.on_frame(Frame(PEDAL_ID, junk))
        elif kind == 2:
            assert app.on_frame(Frame(rng.randrange(0x800), b"\x00" * rng.randrange(9))) is not None
        else:
            app.on_frame(ws(k % 16))
    assert app.core.outputs.counters.total > 0
    assert app.core.outputs.state is AbsState.FAULT


def test_corrupt_crc_is_answered_passively_and_reaches_fault() -> None:
    app = EcuApp()
    app.on_frame(pedal(0))
    app.on_frame(ws(0))
    states = []
    for k in range(1, 5):
        good = bytearray(ws(k).data)
        good[0] ^= 0xFF
        replies = app.on_frame(Frame(WS_ID, bytes(good)))
        cmd = decode(next(r for r in replies if r.arbitration_id == CMD_ID))
        assert cmd[n.BrakeTorqueCmd.COUNTER] == k  # the nibble of the frame it answers
        states.append(app.core.outputs.state)
    assert states[:3] == [AbsState.ACTIVE, AbsState.ACTIVE, AbsState.FAULT]
    assert app.core.outputs.fault_code is FaultCode.WHEEL_SPEED_CRC
    assert cmd[n.BrakeTorqueCmd.TORQUE_REQUEST] == 40_000  # driver's demand passes
    assert cmd[n.BrakeTorqueCmd.ABS_ACTIVE] == 0


def test_watchdog_gives_status_frames_with_fault() -> None:
    app = EcuApp()
    assert decode(app.on_watchdog()[0])[n.AbsStatus.ABS_STATE] == AbsState.STANDBY
    app.on_frame(pedal(0))
    app.on_frame(ws(0))
    status = decode(app.on_watchdog()[0])
    assert status[n.AbsStatus.ABS_STATE] == AbsState.FAULT
    assert status[n.AbsStatus.FAULT_CODE] == FaultCode.WHEEL_SPEED_TIMEOUT
