"""A frame the ECU rejects is never answered with a command for a tick it has not seen.

A WheelSpeed frame too short to carry its E2E counter names no tick: the ECU counts its length
error and supervises the tick (it is one), but sends no command, where it used to send one with
the previous reply's counter + 1 — a valid command for an upcoming tick, which an attacker could
have the ECU emit at will with empty frames (issue 19 §5). Both vehicles, both cores.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest

from abs_dbc import Frame, default_codec
from abs_dbc.vehicles import VEHICLES, vehicle
from abs_ecu.app import EcuApp
from abs_ecu.c_core import CEcuApp
from abs_ecu.c_four_wheel import CFourWheelEcuApp
from abs_ecu.four_wheel_core import FourWheelCore

CODEC = default_codec()
APPS: dict[tuple[str, str], Callable[[], Any]] = {
    ("quarter-car", "python"): EcuApp, ("quarter-car", "c"): CEcuApp,
    ("four-wheel", "python"): lambda: EcuApp(FourWheelCore()),
    ("four-wheel", "c"): CFourWheelEcuApp,
}


def _wheel_speeds(name: str, counter: int) -> Frame:
    wire = vehicle(name).wire
    message = wire.message("wheel_speeds")
    values = {f"{message}_Counter": counter}
    spec = CODEC.message(message, scaling=False).spec
    for signal in spec.signals:
        if signal not in values and "Crc" not in signal and "CRC" not in signal:
            values[signal] = 0
    return Frame(CODEC.frame_id(message), CODEC.encode(message, values, scaling=False))


def _commands(name: str, frames: list[Frame]) -> list[int]:
    """The counters of the commands among ``frames``."""
    message = vehicle(name).wire.message("command")
    frame_id = CODEC.frame_id(message)
    out = []
    for frame in frames:
        if frame.arbitration_id == frame_id:
            rx = CODEC.decode(frame_id, frame.data, scaling=False)
            assert rx.ok, rx
            out.append(int(rx.signals[f"{message}_Counter"]))
    return out


@pytest.mark.parametrize("core", ["python", "c"])
@pytest.mark.parametrize("name", list(VEHICLES))
def test_a_frame_too_short_for_a_counter_gets_no_command(name: str, core: str) -> None:
    app = APPS[name, core]()
    frame_id = CODEC.frame_id(vehicle(name).wire.message("wheel_speeds"))
    assert _commands(name, app.on_frame(_wheel_speeds(name, 3))) == [3]
    ticks_before = app.ticks
    for data in (b"", b"\x5a"):
        # Status frames may still go (they name no tick); a command may not.
        assert _commands(name, app.on_frame(Frame(frame_id, data))) == []
    # Both were control ticks of the firmware, and the next real frame is answered as its own.
    assert app.ticks == ticks_before + 2
    assert _commands(name, app.on_frame(_wheel_speeds(name, 4))) == [4]
    assert _error_total(name, app.hello()) == 2  # the two length errors, counted


def _error_total(name: str, frames: list[Frame]) -> int:
    """The ErrorCountTotal the status frames among ``frames`` report."""
    for message in vehicle(name).wire.messages("status"):
        frame_id = CODEC.frame_id(message)
        for frame in frames:
            if frame.arbitration_id == frame_id:
                rx = CODEC.decode(frame_id, frame.data, scaling=False)
                for signal, value in rx.signals.items():
                    if signal.startswith("ErrorCountTotal"):
                        return int(value)
    raise AssertionError(f"no ErrorCountTotal among {frames}")


@pytest.mark.parametrize("core", ["python", "c"])
@pytest.mark.parametrize("name", list(VEHICLES))
def test_a_two_byte_frame_is_answered_with_the_tick_it_names(name: str, core: str) -> None:
    """Long enough to carry a counter: answered with that nibble (the plant matches by it)."""
    app = APPS[name, core]()
    frame_id = CODEC.frame_id(vehicle(name).wire.message("wheel_speeds"))
    assert _commands(name, app.on_frame(Frame(frame_id, b"\x00\x07"))) == [7]
