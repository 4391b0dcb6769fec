"""Live PIL: the Cortex-M4 image under QEMU in closed loop on the bus (``run --core pil``).

The image's control task runs from its own SysTick; ``abs-pil-ecu`` carries frames between the
board's UART (SLCAN lines) and vcan0. A lockstep run gives the in-process run of the C firmware
(``--bus inprocess --core c``) byte for byte, and its summary carries the instructions the
target counted for every control tick. SLCAN lines round-trip; the bridge rides out a link that
goes down (a bus-off) and carries frames again once it is back; what the live image cannot do
is refused in one line.
"""

from __future__ import annotations

import errno
import json
import socket
import subprocess
import sys
from pathlib import Path
from typing import cast

import can
import pytest

from abs_bench.cli import main
from abs_bench.firmware import pil
from abs_bench.firmware.pil_node import _bus_to_uart, slcan_frame, slcan_line
from abs_bench.runs import live_pil
from abs_bench.runs.controllers import PIL_CORE, ecu_spec
from abs_bench.runs.ecu_under_test import command_ecu_spec
from abs_dbc import Frame
from abs_dbc.rawcan import FrameIO
from abs_plant.scenario import Scenario

SCENARIO = ["--surface", "dry_asphalt,snow@150", "--end-time", "0.25", "--no-plots", "--quiet"]
pil_missing = pil.pil_unavailable_reason()


#: The four-wheel car's run is short: its frames cost the sandbox's QEMU more per tick.
FOUR_WHEEL = ["--vehicle", "four-wheel", "--end-time", "0.1", "--no-plots", "--quiet"]


@pytest.mark.bus
@pytest.mark.skipif(pil_missing is not None, reason=f"PIL: {pil_missing}")
@pytest.mark.parametrize("scenario", [SCENARIO, FOUR_WHEEL], ids=["quarter-car", "four-wheel"])
def test_live_pil_in_lockstep_equals_the_c_core_inprocess(scenario: list[str],
                                                          tmp_path: Path) -> None:
    pil.build_image(pil.LIVE)
    assert main(["run", "--bus", "inprocess", "--core", "c", *scenario,
                 "--out", str(tmp_path / "inprocess")]) == 0
    assert main(["run", "--bus", "socketcan:vcan0", "--core", "pil", *scenario,
                 "--out", str(tmp_path / "pil")]) == 0
    assert (tmp_path / "pil" / "trace.csv").read_bytes() == (
        tmp_path / "inprocess" / "trace.csv").read_bytes()
    summary = json.loads((tmp_path / "pil" / "summary.json").read_text())
    assert summary["core"] == "pil"
    live = summary["pil"]
    assert summary["contract"]["met"] is True
    assert live["wheel_ticks"] == len(live["tick_instructions"]) == summary["contract"]["ticks"]
    assert all(n > 0 for n in live["tick_instructions"])
    assert live["instructions_per_tick"]["max"] == max(live["tick_instructions"])
    assert live["tasks"] >= live["wheel_ticks"]  # one task per SysTick, not per frame
    assert live["bad_lines"] == 0 and live["uart_overflows"] == 0
    assert isinstance(live["kept_real_time"], bool)


def test_live_pil_refuses_an_inprocess_run(tmp_path: Path,
                                           capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--bus", "inprocess", "--core", "pil", *SCENARIO,
                 "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    assert "Expected a bus with --core pil" in err


@pytest.mark.parametrize("data", [b"", b"\x01", bytes(range(8)), b"\xff" * 8])
def test_slcan_lines_round_trip(data: bytes) -> None:
    frame = Frame(0x1A5, data)
    line = slcan_line(frame)
    assert line.endswith(b"\r") and line.startswith(b"t1A5")
    assert slcan_frame(line[:-1]) == frame


@pytest.mark.parametrize("line", [b"", b"\r", b"t1009", b"t10020", b"t1002001", b"T12345678000",
                                  b"t10G0", b"tzzz0"])
def test_slcan_lines_that_are_not_frames(line: bytes) -> None:
    assert slcan_frame(line) is None


@pytest.mark.slow
@pytest.mark.skipif(pil_missing is not None, reason=f"PIL: {pil_missing}")
def test_stack_bound_counts_the_runtime_helpers_frames() -> None:
    """The 64-bit division GCC calls from the scheduled gains is libgcc's __aeabi_ldivmod
    (``strd ip, lr, [sp, #-16]!``) and __udivmoddi4 (eight registers pushed): their frames are
    read off the image's disassembly and on the worst path; their bytes are in the flash."""
    image = pil.build_image()
    frames, calls = pil.disassembled_calls(image)
    assert frames["__aeabi_ldivmod"] == 16 and frames["__udivmoddi4"] == 32
    assert "__udivmoddi4" in calls["__aeabi_ldivmod"]
    worst, path = pil.worst_stack_bytes(image)
    assert path[0] in pil.ENTRY_POINTS and path[-2:] == ["__aeabi_ldivmod", "__udivmoddi4"]
    helpers = pil.runtime_helpers(image)
    assert helpers["__udivmoddi4"] > 0 and helpers["__aeabi_ldivmod"] > 0
    assert worst >= frames["__aeabi_ldivmod"] + frames["__udivmoddi4"]


@pytest.mark.slow
@pytest.mark.skipif(pil_missing is not None, reason=f"PIL: {pil_missing}")
@pytest.mark.parametrize("kind", [pil.REPLAY, pil.LIVE])
def test_worst_stack_of_both_firmwares_is_within_512_bytes(kind: str) -> None:
    """The goal pil-report states, from the build's own figures: GCC's -fstack-usage per
    function over its call graph, with the runtime helpers' frames from the disassembly. The
    replay image links the quarter car's firmware, the live image both cars'."""
    image = pil.build_image(kind)
    worst, path = pil.worst_stack_bytes(image)
    assert 0 < worst <= 512, f"{worst} bytes along {' > '.join(path)}"
    if kind == pil.LIVE:  # both vehicles are in it
        symbols = subprocess.run(["arm-none-eabi-nm", str(image.elf)], capture_output=True,
                                 text=True, check=True).stdout
        assert "abs_vehicle_four_wheel" in symbols and "abs_vehicle_quarter_car" in symbols


class _LinkThatGoesDown:
    """A FrameIO stand-in: ``events`` in turn (a frame, None for a timeout, an exception to
    raise), then timeouts."""

    special = False

    def __init__(self, events: list[Frame | Exception | None]) -> None:
        self.events = events

    def recv(self, timeout: float) -> Frame | None:
        if not self.events:
            return None
        event = self.events.pop(0)
        if isinstance(event, Exception):
            raise event
        return event


def test_the_bridge_rides_out_a_link_that_goes_down(capsys: pytest.CaptureFixture[str]) -> None:
    # The fault gateway's bus-off: the ECU's socket says ENETDOWN for a while, then frames
    # come again; the bridge must keep carrying them to the target, not die.
    down = can.CanOperationError("Failed to receive: Network is down", errno.ENETDOWN)
    before, after = Frame(0x100, b"\x01\x02"), Frame(0x100, b"\x03\x04")
    link = _LinkThatGoesDown([before, down, down, None, after])
    bridge_end, target_end = socket.socketpair()
    with bridge_end, target_end:
        _bus_to_uart(cast(FrameIO, link), bridge_end, lambda: not link.events, None)
        target_end.settimeout(5)
        received = b""
        while received.count(b"\r") < 2:
            received += target_end.recv(4096)
    assert received == slcan_line(before) + slcan_line(after)
    err = capsys.readouterr().err
    assert err.count("the bus went down") == 1 and "the bus is back" in err


def test_the_bridge_stops_on_a_bus_error_that_is_not_a_link_down() -> None:
    broken = can.CanOperationError("Failed to receive: Bad file descriptor", errno.EBADF)
    bridge_end, target_end = socket.socketpair()
    with bridge_end, target_end, pytest.raises(can.CanOperationError):
        _bus_to_uart(cast(FrameIO, _LinkThatGoesDown([broken])), bridge_end, lambda: False,
                     None)


def test_every_way_of_naming_the_live_image_gets_its_waits() -> None:
    # --core pil (ecu_spec) and --ecu-cmd 'abs-pil-ecu …' are one ECU: run_over_bus gives both
    # the live image's waits; abs-ecu (bench or named by its command) gets none of them.
    assert live_pil.live_ecu_cmd("flc-vzlc", "four-wheel") == (
        "abs-pil-ecu --controller flc-vzlc --vehicle four-wheel -i '{interface}' "
        "-c '{channel}'")
    named = command_ecu_spec(live_pil.live_ecu_cmd("flc-vzlc", "quarter-car"))
    bench = ecu_spec("flc-vzlc", PIL_CORE)
    assert bench is not None and bench.live_image and named.live_image
    assert not command_ecu_spec("abs-ecu -c {channel}").live_image
    by_path = Path(sys.executable).parent / "abs-pil-ecu"
    assert command_ecu_spec(f"{by_path} -c {{channel}}").live_image
    python = ecu_spec("flc-vzlc", "python")
    assert python is not None and not python.live_image
    assert live_pil.first_frame_wait_s(named, 10.0) == live_pil.FIRST_FRAME_WAIT_S
    assert live_pil.first_frame_wait_s(python, 10.0) == 10.0
    waits = live_pil.plant_waits(Scenario(end_time_s=1.0))
    assert waits.plant_extra == ("--reply-timeout-ms", str(live_pil.REPLY_TIMEOUT_MS),
                                 "--ecu-wait-s", f"{live_pil.FIRST_FRAME_WAIT_S:g}")
    assert waits.plant_timeout_s > live_pil.START_BUDGET_S


@pytest.mark.parametrize(("argv", "said"), [
    (["sweep", "--surface", "dry_asphalt", "--core", "pil"], "Expected bus netns or sandbox"),
    (["sweep", "--bus", "sandbox", "--core", "pil", "--secoc", "on"], "Expected secoc off"),
    (["r13", "--tests", "jump-low-high", "--core", "pil", "--ecu-cmd", "x -c {channel}"],
     "Expected --core pil or --ecu-cmd, not both"),
    (["r13", "--tests", "jump-low-high", "--core", "pil", "--actuator", "hydraulic"],
     "Expected the torque actuator with --core pil"),
    (["robustness", "--core", "pil", "--ecu-cmd", "x -c {channel}"],
     "Expected --core pil or --ecu-cmd, not both"),
    (["conformance", "--core", "pil", "--ecu-cmd", "x -c {channel}"],
     "Expected one of --ecu-cmd, --fw-src and --core pil"),
])
def test_what_the_live_image_cannot_do_is_refused_in_one_line(
        argv: list[str], said: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and said in err and len(err.strip().splitlines()) == 1
