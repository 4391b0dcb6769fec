"""Frames over a real SocketCAN vcan0: between OS processes, and to and from can-utils.

These are ``bus`` tests: they run directly where vcan0 is up and inside the User-Mode Linux
sandbox where the kernel has no CAN (see :mod:`abs_bench.sandbox.pytest_plugin`). They exercise the
kernel path every bench node relies on, with plain python-can, before any DBC is involved.
"""

from __future__ import annotations

import json
import queue
import shutil
import subprocess
import sys
import threading
import time
from collections.abc import Iterator

import can
import pytest

from abs_dbc.bus import RECEIVE_BUFFER_BYTES, enlarge_receive_buffer

pytestmark = pytest.mark.bus

CHANNEL = "vcan0"
# Generous: inside the sandbox a Python start-up alone takes about 0.3 s.
TIMEOUT_S = 20.0

# A receiver in its own process: opens the bus, says "ready", collects ``count`` frames (or gives
# up after a quiet second), prints them as JSON.
_RECEIVER = """
import json, sys
import can
from abs_dbc.bus import enlarge_receive_buffer
count = int(sys.argv[1])
with can.Bus(interface="socketcan", channel=sys.argv[2]) as bus:
    enlarge_receive_buffer(bus)
    print("ready", flush=True)
    got = []
    while len(got) < count:
        msg = bus.recv(timeout=3.0)
        if msg is None:
            break
        got.append([msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame, msg.data.hex()])
print(json.dumps(got), flush=True)
"""

# A sender in its own process: sends the frames given as JSON [[id, extended, hex data], ...].
_SENDER = """
import json, sys
import can
frames = json.loads(sys.argv[1])
with can.Bus(interface="socketcan", channel=sys.argv[2]) as bus:
    for arbitration_id, extended, data in frames:
        bus.send(can.Message(
            arbitration_id=arbitration_id, is_extended_id=extended, data=bytes.fromhex(data)
        ))
"""


def _start_receiver(count: int) -> subprocess.Popen[str]:
    receiver = subprocess.Popen(
        [sys.executable, "-c", _RECEIVER, str(count), CHANNEL],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert receiver.stdout is not None
    ready = receiver.stdout.readline().strip()
    if ready != "ready":
        receiver.kill()
        _, err = receiver.communicate(timeout=TIMEOUT_S)
        pytest.fail(f"receiver process did not start: {ready!r} {err}")
    return receiver


def _exchange(frames: list[list[object]]) -> list[list[object]]:
    """Send ``frames`` from one process to another over vcan0; what the receiver got."""
    receiver = _start_receiver(len(frames))
    try:
        subprocess.run(
            [sys.executable, "-c", _SENDER, json.dumps(frames), CHANNEL],
            check=True,
            timeout=TIMEOUT_S,
            capture_output=True,
        )
        out, err = receiver.communicate(timeout=TIMEOUT_S)
    finally:
        if receiver.poll() is None:
            receiver.kill()
            receiver.wait()
    assert receiver.returncode == 0, err
    got: list[list[object]] = json.loads(out.strip().splitlines()[-1])
    return got


def test_two_processes_exchange_frames() -> None:
    frames: list[list[object]] = [
        [0x123, False, "deadbeef01020304"],
        [0x1ABCDE01, True, ""],
        [0x7FF, False, "a5"],
        [0x000, False, "0000000000000000"],
    ]
    got = _exchange(frames)
    assert got == [[i, ext, False, data] for i, ext, data in frames]


def test_burst_arrives_complete_and_in_order() -> None:
    # 2000 back-to-back frames: more than a default-sized receive buffer holds while a Python
    # receiver falls behind (vcan drops silently); the bench's buffers must lose none.
    frames: list[list[object]] = [
        [0x100 + (k % 16), False, k.to_bytes(4, "little").hex()] for k in range(2000)
    ]
    got = _exchange(frames)
    assert len(got) == len(frames)
    assert [int.from_bytes(bytes.fromhex(str(g[3])), "little") for g in got] == list(range(2000))


def test_receive_buffer_is_enlarged() -> None:
    with can.Bus(interface="socketcan", channel=CHANNEL) as bus:
        effective = enlarge_receive_buffer(bus)
    # Linux reports twice the size asked for (bookkeeping overhead); never less than asked.
    assert effective is not None
    assert effective >= RECEIVE_BUFFER_BYTES


@pytest.fixture
def candump() -> Iterator[queue.Queue[str]]:
    """``candump -L vcan0`` running; its output lines arrive on the queue."""
    if shutil.which("candump") is None:
        pytest.skip("needs candump: install can-utils (apt-get install can-utils)")
    proc = subprocess.Popen(
        ["candump", "-L", CHANNEL], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    lines: queue.Queue[str] = queue.Queue()

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            lines.put(line.strip())

    threading.Thread(target=pump, daemon=True).start()
    try:
        yield lines
    finally:
        proc.terminate()
        proc.wait(TIMEOUT_S)


def _wait_for(lines: queue.Queue[str], suffix: str, deadline: float) -> str:
    while True:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            pytest.fail(f"candump never printed a line ending in {suffix!r}")
        try:
            line = lines.get(timeout=remaining)
        except queue.Empty:
            continue
        if line.endswith(suffix):
            return line


def test_candump_captures_what_python_can_sends(candump: queue.Queue[str]) -> None:
    deadline = time.monotonic() + TIMEOUT_S
    with can.Bus(interface="socketcan", channel=CHANNEL) as bus:
        # candump gives no sign that it is listening: send a probe until it shows up.
        probe = can.Message(arbitration_id=0x7EE, is_extended_id=False, data=b"\x01")
        while True:
            bus.send(probe)
            try:
                if candump.get(timeout=0.1).endswith(f"{CHANNEL} 7EE#01"):
                    break
            except queue.Empty:
                pass
            if time.monotonic() > deadline:
                pytest.fail("candump printed nothing for the probe frames")
        bus.send(can.Message(arbitration_id=0x123, is_extended_id=False, data=b"\xde\xad\xbe\xef"))
        bus.send(can.Message(arbitration_id=0x1ABCDE01, is_extended_id=True, data=b"\x00\xff"))
        standard = _wait_for(candump, f"{CHANNEL} 123#DEADBEEF", deadline)
        extended = _wait_for(candump, f"{CHANNEL} 1ABCDE01#00FF", deadline)
    # -L lines start with the receive time in seconds since the epoch, in parentheses.
    for line in (standard, extended):
        stamp = float(line.split(")", 1)[0].lstrip("("))
        assert abs(stamp - time.time()) < 60


@pytest.mark.parametrize(
    ("frame_text", "arbitration_id", "extended", "remote", "data"),
    [
        ("123#DEADBEEF", 0x123, False, False, b"\xde\xad\xbe\xef"),
        ("1ABCDE01#0102", 0x1ABCDE01, True, False, b"\x01\x02"),
        ("7FF#", 0x7FF, False, False, b""),
        ("321#R", 0x321, False, True, b""),
    ],
    ids=["standard", "extended", "empty", "remote"],
)
def test_python_can_receives_what_cansend_injects(
    frame_text: str, arbitration_id: int, extended: bool, remote: bool, data: bytes
) -> None:
    if shutil.which("cansend") is None:
        pytest.skip("needs cansend: install can-utils (apt-get install can-utils)")
    with can.Bus(interface="socketcan", channel=CHANNEL) as bus:
        subprocess.run(["cansend", CHANNEL, frame_text], check=True, timeout=TIMEOUT_S)
        msg = bus.recv(timeout=TIMEOUT_S)
    assert msg is not None, f"nothing arrived after cansend {frame_text}"
    assert (msg.arbitration_id, msg.is_extended_id, msg.is_remote_frame) == (
        arbitration_id,
        extended,
        remote,
    )
    assert bytes(msg.data) == data


def test_round_trip_measurement_between_two_processes() -> None:
    from abs_bench.bench.measure_bus import measure_round_trip

    stats = measure_round_trip(count=200, warmup=20, interface="socketcan", channel=CHANNEL)
    # Every ping came back (a lost one raises after its 2 s timeout); the figures are ordered.
    # Their size depends on the host, so it is printed by the bench, never asserted here.
    assert stats.count == 200
    assert 0 < stats.p50_us <= stats.p99_us <= stats.max_us


# ---------------------------------------------------------------------------------------------
# The same paths with the project's DBC frames: what the bench sends, can-utils and cantools
# read; what can-utils injects, the project's codec decodes.

_WHEEL_SPEED = {"WheelSpeed_Counter": 3, "WheelAngularSpeed": 41.5, "VehicleSpeed": 12.25}


def test_candump_piped_through_cantools_decode_shows_project_frames(
    candump: queue.Queue[str],
) -> None:
    from abs_dbc import DBC_PATH, default_codec
    from abs_dbc.bus import open_bus

    codec = default_codec()
    frame_id = codec.frame_id("WheelSpeed")
    data = codec.encode("WheelSpeed", _WHEEL_SPEED)
    deadline = time.monotonic() + TIMEOUT_S
    suffix = f"{CHANNEL} {frame_id:03X}#{data.hex().upper()}"
    with open_bus("socketcan", CHANNEL) as bus:
        # candump gives no sign that it is listening: send until it prints the frame.
        while True:
            bus.send(can.Message(arbitration_id=frame_id, is_extended_id=False, data=data))
            try:
                line = candump.get(timeout=0.1)
            except queue.Empty:
                line = ""
            if line.endswith(suffix):
                break
            if time.monotonic() > deadline:
                pytest.fail(f"candump never printed {suffix!r}")
    decoded = subprocess.run(
        [sys.executable, "-m", "cantools", "decode", str(DBC_PATH)],
        input=line + "\n",
        capture_output=True,
        text=True,
        timeout=TIMEOUT_S,
        check=True,
    ).stdout
    assert "WheelSpeed(" in decoded, decoded
    assert "WheelAngularSpeed: 41.5 rad/s" in decoded, decoded
    assert "VehicleSpeed: 12.25 m/s" in decoded, decoded


def test_project_codec_decodes_a_frame_cansend_injects() -> None:
    if shutil.which("cansend") is None:
        pytest.skip("needs cansend: install can-utils (apt-get install can-utils)")
    from abs_dbc import default_codec
    from abs_dbc.bus import open_bus

    codec = default_codec()
    frame_id = codec.frame_id("WheelSpeed")
    text = f"{frame_id:03X}#{codec.encode('WheelSpeed', _WHEEL_SPEED).hex().upper()}"
    with open_bus("socketcan", CHANNEL) as bus:
        subprocess.run(["cansend", CHANNEL, text], check=True, timeout=TIMEOUT_S)
        msg = bus.recv(timeout=TIMEOUT_S)
    assert msg is not None, f"nothing arrived after cansend {text}"
    rx = codec.decode(msg.arbitration_id, bytes(msg.data))
    assert rx.ok, rx
    assert rx.name == "WheelSpeed"
    assert rx.counter == 3
    assert rx.signals["WheelAngularSpeed"] == pytest.approx(41.5, abs=0.0005)
    assert rx.signals["VehicleSpeed"] == pytest.approx(12.25, abs=0.0005)
