"""The ``abs-ecu`` node: on python-can's virtual bus in-process, and as its own OS process on vcan0.

The virtual-bus test runs the node's receive loop in a thread (no kernel CAN needed). The ``bus``
test starts ``abs-ecu`` as a separate process on vcan0 (inside the UML sandbox where the kernel
has no CAN), sends it WheelSpeed frames, garbage, then silence, and checks its answers: one
correctly countered BrakeTorqueCmd per WheelSpeed frame, no crash on garbage, and FAULT with
WHEEL_SPEED_TIMEOUT on AbsStatus once the wheel speed stops.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import threading
import time

import can
import pytest

from abs_dbc import Frame, default_codec
from abs_dbc.bus import open_bus
from abs_ecu import node
from abs_ecu.app import EcuApp
from abs_ecu.codes import AbsState, FaultCode

CODEC = default_codec()
WS_ID = CODEC.frame_id("WheelSpeed")
CMD_ID = CODEC.frame_id("BrakeTorqueCmd")
STATUS_ID = CODEC.frame_id("AbsStatus")
PEDAL_ID = CODEC.frame_id("DriverBrakeDemand")


def ws_message(counter: int) -> can.Message:
    data = CODEC.encode("WheelSpeed", {
        "WheelSpeed_Counter": counter, "WheelAngularSpeed": 93_750,
        "VehicleSpeed": 30_000}, scaling=False)
    return Frame(WS_ID, data).to_message()


def pedal_message(counter: int) -> can.Message:
    data = CODEC.encode("DriverBrakeDemand", {
        "DriverBrakeDemand_Counter": counter, "PedalApplied": 1,
        "PedalTorqueDemand": 40_000}, scaling=False)
    return Frame(PEDAL_ID, data).to_message()


def exchange(bus: can.BusABC, frames: int) -> list[int]:
    """Send pedal + WheelSpeed frames one by one; return the counters of the commands."""
    counters = []
    for k in range(frames):
        if k % 10 == 0:
            bus.send(pedal_message(k // 10 % 16))
        bus.send(ws_message(k % 16))
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            msg = bus.recv(timeout=0.5)
            if msg is not None and msg.arbitration_id == CMD_ID:
                rx = CODEC.decode(msg.arbitration_id, bytes(msg.data), scaling=False)
                assert rx.ok
                counters.append(int(rx.signals["BrakeTorqueCmd_Counter"]))
                break
    return counters


def wait_status(bus: can.BusABC, timeout_s: float) -> dict[str, float | int]:
    deadline = time.monotonic() + timeout_s
    last: dict[str, float | int] = {}
    while time.monotonic() < deadline:
        msg = bus.recv(timeout=0.2)
        if msg is not None and msg.arbitration_id == STATUS_ID:
            last = dict(CODEC.decode(msg.arbitration_id, bytes(msg.data), scaling=False).signals)
            if last["AbsState"] == AbsState.FAULT:
                return last
    return last


def test_node_loop_on_a_virtual_bus() -> None:
    channel = f"abs-ecu-test-{time.monotonic_ns()}"
    args = argparse.Namespace(watchdog_ms=30.0, exit_after_idle_s=1.5, log_status=False)
    stop = node._Stop()
    with can.Bus(interface="virtual", channel=channel) as ecu_bus, \
            can.Bus(interface="virtual", channel=channel) as test_bus:
        codes: list[int] = []
        thread = threading.Thread(
            target=lambda: codes.append(node.run(ecu_bus, EcuApp(), args, stop)), daemon=True)
        thread.start()
        assert exchange(test_bus, 30) == [k % 16 for k in range(30)]
        test_bus.send(can.Message(arbitration_id=WS_ID, data=b"\x01\x02", is_extended_id=False))
        test_bus.send(can.Message(arbitration_id=0x7FF, data=b"junk", is_extended_id=False))
        status = wait_status(test_bus, 2.0)
        assert status["AbsState"] == AbsState.FAULT
        assert status["FaultCode"] == FaultCode.WHEEL_SPEED_TIMEOUT
        stop.requested = True
        thread.join(timeout=5)
        assert not thread.is_alive() and codes == [0]


def test_bad_command_line_is_one_line_and_exit_2() -> None:
    result = subprocess.run([sys.executable, "-m", "abs_ecu.node", "--z0", "0.5"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "--z0" in result.stderr
    assert "Traceback" not in result.stderr


@pytest.mark.bus
def test_abs_ecu_process_on_vcan0() -> None:
    with open_bus("socketcan", "vcan0") as bus:
        proc = subprocess.Popen(
            [sys.executable, "-m", "abs_ecu.node", "-i", "socketcan", "-c", "vcan0",
             "--watchdog-ms", "200"],
            stderr=subprocess.PIPE, text=True)
        try:
            # Its start-up status frames say it is there.
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:
                msg = bus.recv(timeout=0.5)
                if msg is not None and msg.arbitration_id == STATUS_ID:
                    break
            else:
                pytest.fail("abs-ecu sent no status frame within 30 s")
            assert exchange(bus, 50) == [k % 16 for k in range(50)]
            # The wheel speed stops: FAULT with the timeout code, on AbsStatus.
            status = wait_status(bus, 10.0)
            assert status.get("AbsState") == AbsState.FAULT
            assert status.get("FaultCode") == FaultCode.WHEEL_SPEED_TIMEOUT
            # Garbage: one command per WheelSpeed-id frame that names a tick (long enough to
            # carry a counter), none for the two that name none; never a crash.
            for junk in (b"", b"\xff", b"\x00" * 8, bytes(range(8))):
                bus.send(can.Message(arbitration_id=WS_ID, data=junk, is_extended_id=False))
            bus.send(can.Message(arbitration_id=0x123, data=b"\x00", is_extended_id=False))
            answered = 0
            deadline = time.monotonic() + 3
            while time.monotonic() < deadline:
                msg = bus.recv(timeout=0.5)
                answered += msg is not None and msg.arbitration_id == CMD_ID
            assert answered == 2
            assert proc.poll() is None  # still alive after silence and garbage
        finally:
            proc.terminate()
            _, err = proc.communicate(timeout=20)
        assert proc.returncode == 0, err
