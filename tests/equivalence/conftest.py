"""What the fused ≡ Python-driven loop tests of both vehicles share: a run each way, and the
comparison of everything a run leaves."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

from abs_bench.runs import closed_loop
from abs_bench.runs.controllers import ecu_spec, make_ecu_app
from abs_bench.runs.inprocess import RunResult, run_inprocess
from abs_bench.runs.orchestrate import run_inprocess_logged
from abs_dbc import Frame
from abs_ecu.c_core import CEcuApp
from abs_plant.trace import write_trace_csv
from abs_plant.vehicle import entry_of

#: The summary keys the two loops differ in on purpose.
LOOP_KEYS = ("inprocess_loop", "inprocess_loop_fallback")

LoopRun = tuple[RunResult, list[tuple[float, Frame, str]], CEcuApp]


def run_loop(scenario: Any, loop: str, controller: str = "flc-vzlc") -> LoopRun:
    """One run of ``scenario``'s vehicle with the C firmware through ``loop``; every frame with
    its time stamp and sender, and the ECU (its state afterwards)."""
    frames: list[tuple[float, Frame, str]] = []
    ecu = make_ecu_app(controller, scenario.control_tick_s, "c", vehicle=entry_of(scenario).name)
    assert isinstance(ecu, CEcuApp)

    def listen(t_s: float, frame: Frame, sender: str) -> None:
        frames.append((t_s, frame, sender))

    return run_inprocess(scenario, ecu, listener=listen, loop=loop), frames, ecu


def plain(summary: dict[str, Any]) -> dict[str, Any]:
    """A summary without :data:`LOOP_KEYS`."""
    return {k: v for k, v in summary.items() if k not in LOOP_KEYS}


@pytest.fixture
def loop_run() -> Callable[..., LoopRun]:
    """:func:`run_loop`."""
    return run_loop


@pytest.fixture
def plain_summary() -> Callable[[dict[str, Any]], dict[str, Any]]:
    """:func:`plain`."""
    return plain


@pytest.fixture
def fused_identical(tmp_path: Path) -> Callable[..., RunResult]:
    """``(scenario, controller="flc-vzlc") -> the fused run``, once it has been found equal to
    the Python-driven one: the trace (and its CSV), every frame, the summary but
    :data:`LOOP_KEYS`, the frame count and the firmware's state afterwards."""

    def check(scenario: Any, controller: str = "flc-vzlc") -> RunResult:
        python, python_frames, python_ecu = run_loop(scenario, "python", controller)
        fused, fused_frames, fused_ecu = run_loop(scenario, "fused", controller)
        assert python.summary["inprocess_loop"] == "python"
        assert fused.loop == fused.summary["inprocess_loop"] == "fused", fused.summary.get(
            "inprocess_loop_fallback")
        assert fused.trace.dtype == python.trace.dtype
        assert fused.trace.tobytes() == python.trace.tobytes()
        write_trace_csv(python.trace, tmp_path / "python.csv")
        write_trace_csv(fused.trace, tmp_path / "fused.csv")
        assert (tmp_path / "python.csv").read_bytes() == (tmp_path / "fused.csv").read_bytes()
        first = next((i for i, (a, b) in enumerate(zip(python_frames, fused_frames,
                                                       strict=False)) if a != b), None)
        assert first is None, f"frame {first}: {python_frames[first]} != {fused_frames[first]}"
        assert len(fused_frames) == len(python_frames)
        assert plain(fused.summary) == plain(python.summary)
        assert fused.frames == python.frames
        # The firmware goes on from the same state either way.
        assert fused_ecu.snapshot() == python_ecu.snapshot()
        assert fused_ecu.ticks == python_ecu.ticks
        if "ecu_status_tick" in (fused.trace.dtype.names or ()):
            # The ECU's view is in the trace (filled from its status frames), not left empty.
            assert int(fused.trace["ecu_status_tick"].max()) >= 0
        return fused

    return check


@pytest.fixture
def logs_identical(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Callable[..., None]:
    """``(scenario, controller)``: the bus logs of a logged run each way are the same bytes."""

    def check(scenario: Any, controller: str) -> None:
        spec = ecu_spec(controller, "c", vehicle=entry_of(scenario).name)
        assert spec is not None
        monkeypatch.setenv(closed_loop.LOOP_ENV, "python")
        python = run_inprocess_logged(scenario, spec, tmp_path / "python.log")
        monkeypatch.setenv(closed_loop.LOOP_ENV, "fused")
        fused = run_inprocess_logged(scenario, spec, tmp_path / "fused.log")
        assert (python.summary["inprocess_loop"], fused.summary["inprocess_loop"]) == (
            "python", "fused")
        assert (tmp_path / "python.log").read_bytes() == (tmp_path / "fused.log").read_bytes()
        assert python.frames_logged == fused.frames_logged > 0
        assert python.ecu_status == fused.ecu_status

    return check
