"""Every command that needs a bus where the kernel has no CAN runs itself again in the sandbox.

The commands share one way of doing it (:func:`abs_bench.sandbox.rerun_inside`): the command
line exactly as the user gave it, then ``--bus socketcan:vcan0``, and the exit status of the run
inside is the command's. Here the sandbox is not booted: :func:`abs_bench.sandbox.run` is
replaced by a recorder, and each command is told (through its ``choose_bus``) that the bus is
the sandbox's, so what is checked is only the hand-over, for each of the commands.
"""

from __future__ import annotations

import importlib
import sys
from pathlib import Path
from typing import Any

import pytest

from abs_bench import sandbox
from abs_bench.cli import main
from abs_bench.runs.buses import BusChoice
from abs_bench.sandbox import SandboxResult

#: An ECU command the bench accepts without starting it (it is only started inside).
_CMD = f"{sys.executable} -c pass {{channel}}"


_BUS_CHOSEN_IN = {"r13": "abs_bench.runs.ecu_under_test",
                  "robustness": "abs_bench.runs.ecu_under_test"}


def _recorded_run(calls: list[list[str]]) -> Any:
    def fake_run(command: list[str], **_kwargs: Any) -> SandboxResult:
        calls.append(list(command))
        return SandboxResult(returncode=7, boot_s=0.0, command_s=0.0, total_s=0.0)
    return fake_run


def _command_lines(tmp_path: Path) -> dict[str, list[str]]:
    out = str(tmp_path / "out")
    return {
        "run": ["run", "--out", out, "--end-time", "0.1"],
        "compare": ["compare", "--ecu-cmd", _CMD, "--out", out],
        "conformance": ["conformance", "--ecu-cmd", _CMD, "--out", out],
        "faults": ["faults", "--quick", "--bus", "auto", "--out", out],
        "fuzz": ["fuzz", "--bus", "auto"],
        "r13": ["r13", "--ecu-cmd", _CMD, "--tests", "jump-low-high", "--out", out],
        "robustness": ["robustness", "--ecu-cmd", _CMD, "--out", out],
    }


@pytest.mark.slow
@pytest.mark.parametrize("command", ["run", "compare", "conformance", "faults", "fuzz", "r13",
                                     "robustness", "replay"])
def test_a_command_runs_itself_again_inside_with_the_sandbox_bus(
        command: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    if command == "replay":
        # replay needs a recorded log to reach the bus: record a short one in-process.
        log_dir = tmp_path / "recorded"
        assert main(["run", "--bus", "inprocess", "--out", str(log_dir), "--end-time",
                     "0.1"]) == 0
        line = ["replay", str(log_dir / "bus.log")]
    else:
        line = _command_lines(tmp_path)[command]
    # Where the command chooses its bus: r13's and robustness' ECU process, in ecu_under_test.
    module = importlib.import_module(_BUS_CHOSEN_IN.get(command, f"abs_bench.cli.{command}"))
    monkeypatch.setattr(module, "choose_bus", lambda _text, _say: BusChoice("sandbox"))
    calls: list[list[str]] = []
    monkeypatch.setattr(sandbox, "run", _recorded_run(calls))

    assert main(line) == 7  # the status of the run inside is the command's
    assert calls == [[sys.executable, "-m", "abs_bench.cli", *line, "--bus",
                      "socketcan:vcan0"]]


def test_the_bus_added_last_is_the_one_the_command_inside_takes() -> None:
    """argparse keeps an option's last value, which is what rerun_inside relies on."""
    from abs_bench.cli import build_parser

    line = ["fuzz", "--bus", "socketcan:can7", "--bus", sandbox.SANDBOX_BUS]
    assert build_parser(line).parse_args(line).bus == "socketcan:vcan0"
