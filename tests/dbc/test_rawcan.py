"""FrameIO (direct socket path and python-can fallback) and the batched bus logger.

On python-can's virtual bus FrameIO falls back to ``bus.recv``/``bus.send``; on vcan0 (bus
tests, inside the UML sandbox here) both paths run and must hand over the same frames, and the
batched logger's ``bus.log`` must read back, through python-can's LogReader, as exactly the
frames sent, with the python-can logger's line format.
"""

from __future__ import annotations

import socket
import struct
import time
from pathlib import Path

import can
import pytest
from can.interfaces.socketcan.socketcan import build_can_frame

from abs_bench.logs.buslog import read_log
from abs_bench.runs.buslogger import BusLogger
from abs_dbc import Frame
from abs_dbc.bus import open_bus
from abs_dbc.rawcan import COARSE_TIMEOUT_S, FAST_PATH_ENV, FrameIO, pack_frame

FRAMES = [Frame(0x100, bytes(range(8))), Frame(0x0A0, b"\x01\x02\x03\x04"), Frame(0x7FF, b"")]


def test_virtual_bus_uses_python_can_and_round_trips() -> None:
    with can.Bus(interface="virtual", channel="rawcan-t") as a, can.Bus(
        interface="virtual", channel="rawcan-t"
    ) as b:
        tx, rx = FrameIO(a), FrameIO(b, timestamps=True)
        assert not tx.fast and not rx.fast
        for frame in FRAMES:
            tx.send(frame)
        got = [rx.recv(1.0) for _ in FRAMES]
        assert got == FRAMES and not rx.special
        assert abs(rx.timestamp - time.time()) < 5.0
        assert rx.recv(0.01) is None
        a.send(can.Message(arbitration_id=0x1234567, is_extended_id=True, data=b"\x01"))
        assert rx.recv(1.0) == Frame(0x1234567, b"\x01") and rx.special


def test_packed_frames_equal_python_cans() -> None:
    for frame in FRAMES:
        assert pack_frame(frame) == build_can_frame(frame.to_message())


@pytest.mark.bus
@pytest.mark.parametrize("fast", [True, False])
def test_vcan0_paths_hand_over_the_same_frames(fast: bool, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(FAST_PATH_ENV, "1" if fast else "0")
    with open_bus("socketcan", "vcan0") as a, open_bus("socketcan", "vcan0") as b:
        tx, rx = FrameIO(a), FrameIO(b, timestamps=True)
        assert tx.fast is fast and rx.fast is fast
        assert rx.recv(0.0) is None and rx.recv(0.02) is None
        sent = time.time()
        for frame in FRAMES:
            tx.send(frame)
        got = [rx.recv(1.0) for _ in FRAMES]
        assert got == FRAMES and not rx.special
        assert sent - 0.01 <= rx.timestamp <= time.time() + 0.01
        a.send(can.Message(arbitration_id=0x1234567, is_extended_id=True, data=b"\x01"))
        assert rx.recv(1.0) == Frame(0x1234567, b"\x01") and rx.special


@pytest.mark.bus
@pytest.mark.parametrize("batched", [True, False])
def test_logger_writes_what_was_sent(batched: bool, tmp_path: Path) -> None:
    path = tmp_path / "bus.log"
    with open_bus("socketcan", "vcan0") as log_bus, open_bus("socketcan", "vcan0") as tx_bus:
        logger = BusLogger(log_bus, path, channel="vcan0", wheel_speed_id=0x100, batched=batched,
                           batch_s=0.005)
        assert logger.batched is batched
        tx = FrameIO(tx_bus)
        for _ in range(200):
            for frame in FRAMES:
                tx.send(frame)
        time.sleep(0.2)
        logger.stop()
    logged = list(read_log(path))
    assert [f for _t, f in logged] == FRAMES * 200
    assert logger.count == 600 and logger.ticks == 200 and logger.dropped == 0
    stamps = [t for t, _f in logged]
    assert stamps == sorted(stamps) and abs(stamps[-1] - time.time()) < 5.0
    first = path.read_text(encoding="ascii").splitlines()[0]
    assert first.endswith(" vcan0 100#0001020304050607 T") and first.startswith("(")


def _rcvtimeo_s(sock: socket.socket) -> float:
    seconds, microseconds = struct.unpack("@ll", sock.getsockopt(
        socket.SOL_SOCKET, socket.SO_RCVTIMEO, struct.calcsize("@ll")))
    return seconds + microseconds * 1e-6


@pytest.mark.bus
@pytest.mark.parametrize("timeout_s", [0.0005, 0.002, 0.02])
def test_short_receive_timeouts_do_not_use_the_sockets_coarse_timeout(timeout_s: float) -> None:
    # SO_RCVTIMEO is rounded up to scheduler ticks (20 ms in the sandbox): a real-time tick or a
    # 20 ms watchdog built on it would overrun by up to a whole tick. So a short wait must be a
    # select() with the socket's own timeout left alone, and a long one may use SO_RCVTIMEO. The
    # mechanism is what is tested; how long a wait really takes depends on the host.
    with open_bus("socketcan", "vcan0") as bus:
        io = FrameIO(bus)
        assert io.fast
        sock = bus.socket
        before = _rcvtimeo_s(sock)
        for _ in range(3):
            start = time.perf_counter()
            assert io.recv(timeout_s) is None
            # No frame came, so the wait cannot have ended before its timeout.
            assert time.perf_counter() - start >= timeout_s * 0.999
        assert _rcvtimeo_s(sock) == before
        assert io.recv(COARSE_TIMEOUT_S) is None
        assert _rcvtimeo_s(sock) == pytest.approx(COARSE_TIMEOUT_S, abs=1e-6)
