"""The live image gets its own waits from run_over_bus and its stop grace from conformance.

The Cortex-M4 image under QEMU starts in seconds and answers a tick in about a millisecond of
wall time (more in the sandbox): with ``abs-ecu``'s waits the plant would give up on it. What
:func:`abs_bench.runs.live_pil.plant_waits` says must reach the plant's command line, the
plant's budget and the supervisor's stop grace; a conformance session must give it the time
to stop QEMU and write its report. Here the supervisor is a recorder that stops the
run once the plant is started, so no process runs and no image is built: the bus is python-can's
``virtual`` one.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any, ClassVar

import pytest

from abs_bench.runs import live_pil, orchestrate
from abs_bench.runs.buses import BusSpec
from abs_bench.runs.orchestrate import EcuSpec, run_over_bus
from abs_plant.scenario import Scenario


class _StopRunError(Exception):
    """Raised by the recorder once the plant would be waited for: the run ends there."""


class _Recorder:
    seen: ClassVar[dict[str, Any]] = {}

    def __init__(self, out_dir: Path, grace_s: float | None = None) -> None:
        _Recorder.seen = {"grace_s": grace_s, "started": {}}

    def __enter__(self) -> _Recorder:
        return self

    def __exit__(self, *_exc: object) -> None:
        return None

    def start(self, name: str, argv: list[str], env: Any = None) -> None:
        _Recorder.seen["started"][name] = list(argv)

    def wait_exit(self, name: str, timeout_s: float, **_kwargs: Any) -> int:
        _Recorder.seen["plant_timeout_s"] = timeout_s
        raise _StopRunError


def _spec(live_image: bool) -> EcuSpec:
    # An ECU started by its command (the --ecu-cmd way): nothing of abs-ecu's is added.
    return EcuSpec("under-test", [sys.executable, "-c", "pass"], make_app=lambda _tick: None,
                   launch=lambda bus: ([sys.executable, "-c", "pass"], {}),
                   live_image=live_image)


def _recorded(live_image: bool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
              ) -> dict[str, Any]:
    monkeypatch.setattr(orchestrate, "Supervisor", _Recorder)
    scenario = Scenario(end_time_s=0.5)
    with pytest.raises(_StopRunError):
        run_over_bus(scenario, _spec(live_image), BusSpec("virtual", f"waits-{live_image}"),
                     tmp_path / "out", tmp_path / "bus.log")
    return _Recorder.seen


def _option(argv: list[str], name: str) -> str | None:
    """The last value of ``name`` on ``argv`` (what argparse takes), or None."""
    values = [argv[i + 1] for i, word in enumerate(argv[:-1]) if word == name]
    return values[-1] if values else None


def test_the_live_image_gets_its_waits(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    seen = _recorded(True, tmp_path, monkeypatch)
    waits = live_pil.plant_waits(Scenario(end_time_s=0.5))
    plant = seen["started"]["abs-plant"]
    assert _option(plant, "--reply-timeout-ms") == str(live_pil.REPLY_TIMEOUT_MS)
    assert _option(plant, "--ecu-wait-s") == f"{live_pil.FIRST_FRAME_WAIT_S:g}"
    assert seen["plant_timeout_s"] == waits.plant_timeout_s
    assert seen["grace_s"] == waits.stop_grace_s


def test_another_ecu_keeps_the_plants_own_waits(tmp_path: Path,
                                                monkeypatch: pytest.MonkeyPatch) -> None:
    seen = _recorded(False, tmp_path, monkeypatch)
    plant = seen["started"]["abs-plant"]
    assert _option(plant, "--reply-timeout-ms") != str(live_pil.REPLY_TIMEOUT_MS)
    assert _option(plant, "--ecu-wait-s") is None
    assert seen["plant_timeout_s"] < live_pil.plant_waits(Scenario(end_time_s=0.5)).plant_timeout_s
    assert seen["grace_s"] is None


class _StartRecorder(_Recorder):
    """The conformance session's supervisor: the run ends at the ECU's start."""

    def start(self, name: str, argv: list[str], env: Any = None) -> None:
        raise _StopRunError


@pytest.mark.parametrize("live_image", [True, False])
def test_a_conformance_session_gives_the_live_image_its_stop_grace(
        live_image: bool, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from abs_bench.conformance import checks
    from abs_bench.conformance.wire import conformance_wire
    from abs_bench.runs.supervise import DEFAULT_GRACE_S

    monkeypatch.setattr(checks, "Supervisor", _StartRecorder)
    with pytest.raises(_StopRunError):
        checks._session(_spec(live_image), BusSpec("virtual", f"grace-{live_image}"), tmp_path,
                        "ecu-healthy", lambda _driver: None, conformance_wire("quarter-car"))
    expected = live_pil.STOP_GRACE_S if live_image else DEFAULT_GRACE_S
    assert _Recorder.seen["grace_s"] == expected
    assert live_pil.STOP_GRACE_S > DEFAULT_GRACE_S  # or the two cases would not differ
