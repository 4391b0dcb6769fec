"""Bad input to every command line is one line on stderr and a non-zero exit, found before the work.

The classes, each over every command it concerns:

* output paths that cannot be written (a file where a directory is expected, a directory where a
  file is, ``/proc``, a path under ``/sys``): refused before any computation — the work is
  replaced by a function that fails the test if it is reached;
* input files that are not what their name claims (binary, empty, nested past the parser's
  stack, an integer past Python's digit limit) for scenarios, calibrations and bus logs;
* scenario values the DBC cannot carry, refused before ``--out`` is touched, so the previous
  run's files stay as they were; a run that starts clears the previous run's files first;
* an :class:`OSError` that no check foresaw still becomes one line.

The limits in the assertions come from the DBC through the codec, never written here.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest

from abs_bench.cli import compare as cmd_compare
from abs_bench.cli import decode as cmd_decode
from abs_bench.cli import main
from abs_bench.cli import paper as cmd_paper
from abs_bench.cli import run as cmd_run
from abs_bench.generators import calibrate as calibrate_module
from abs_bench.generators import lutgen
from abs_dbc import default_codec
from abs_ecu import node as ecu_node
from abs_plant import node as plant_node
from abs_plant.app import check_scenario_fits_the_wire
from abs_plant.errors import OutputPathError, ScenarioError
from abs_plant.output_paths import writable_directory, writable_file
from abs_plant.scenario import Scenario

CODEC = default_codec()


def signal_range(message: str, signal: str) -> tuple[float, float]:
    spec = CODEC.spec(message).signals[signal]
    return spec.minimum, spec.maximum


def one_error_line(stderr: str) -> str:
    """The single non-empty line of ``stderr`` (and no traceback)."""
    assert "Traceback" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    return lines[0]


@pytest.fixture(scope="module")
def small_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A real bus log of a 0.1 s in-process run."""
    out = tmp_path_factory.mktemp("small-run")
    assert main(["run", "--bus", "inprocess", "--end-time", "0.1", "--no-plots", "--quiet",
                 "--out", str(out)]) == 0
    return out / "bus.log"


def _never(what: str) -> Callable[..., Any]:
    def fail(*_args: Any, **_kwargs: Any) -> Any:
        raise AssertionError(f"{what} ran before the output path was checked")
    return fail


# ----- output paths --------------------------------------------------------------------------

#: Directory-valued --out that cannot work: (name, path under tmp_path or absolute).
BAD_DIRS = {
    "existing file": "a-file",
    "below a file": "a-file/sub",
    "unwritable /proc": "/proc",
    "uncreatable under /sys": "/sys/abs-bench-test/out",
}
#: File-valued --out that cannot work.
BAD_FILES = {
    "existing directory": "a-dir",
    "below a file": "a-file/table.json",
    "uncreatable under /proc": "/proc/abs-bench-test.json",
}


def _bad_path(tmp_path: Path, text: str) -> str:
    (tmp_path / "a-file").write_text("not a directory\n")
    (tmp_path / "a-dir").mkdir(exist_ok=True)
    return text if text.startswith("/") else str(tmp_path / text)


@pytest.mark.parametrize("bad", BAD_DIRS.values(), ids=BAD_DIRS.keys())
@pytest.mark.parametrize("command", ["run", "decode", "paper", "compare"])
def test_unwritable_out_directory_is_refused_before_the_work(
    command: str, bad: str, tmp_path: Path, small_log: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setattr(cmd_run, "run_inprocess_logged", _never("the run"))
    monkeypatch.setattr(cmd_decode, "decode_log", _never("the decode"))
    monkeypatch.setattr(cmd_paper, "_run", _never("the paper's runs"))
    monkeypatch.setattr(cmd_compare, "run_contender", _never("the comparison"))
    argv = {
        "run": ["run", "--bus", "inprocess", "--quiet"],
        "decode": ["decode", str(small_log)],
        "paper": ["paper"],
        "compare": ["compare"],
    }[command]
    code = main([*argv, "--out", _bad_path(tmp_path, bad)])
    assert code != 0
    assert "--out" in one_error_line(capsys.readouterr().err)


@pytest.mark.parametrize("bad", BAD_FILES.values(), ids=BAD_FILES.keys())
@pytest.mark.parametrize("command", ["calibrate", "lutgen"])
def test_unwritable_out_file_is_refused_before_the_work(
    command: str, bad: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setattr(calibrate_module, "calibrate", _never("the calibration sweep"))
    monkeypatch.setattr(lutgen, "write_table", _never("the table generation"))
    code = main([command, "--out", _bad_path(tmp_path, bad)])
    assert code != 0
    assert "--out" in one_error_line(capsys.readouterr().err)


@pytest.mark.slow
@pytest.mark.parametrize("bad", BAD_FILES.values(), ids=BAD_FILES.keys())
@pytest.mark.parametrize("option", ["--trace", "--summary"])
def test_abs_plant_refuses_an_unwritable_output_before_the_run(
    option: str, bad: str, tmp_path: Path
) -> None:
    # Lockstep with no ECU on the bus: a check made after the start would first wait for the
    # ECU and fail with that message instead.
    done = subprocess.run(
        [sys.executable, "-m", "abs_plant.node", "--mode", "lockstep", "--ecu-wait-s", "30",
         option, _bad_path(tmp_path, bad), "-i", "virtual", "-c", "abs-plant-bad-out"],
        capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 2
    assert option in one_error_line(done.stderr)


def test_writable_paths_are_accepted_and_left_as_they_were(tmp_path: Path) -> None:
    existing = tmp_path / "kept.json"
    existing.write_text("content")
    assert writable_file(existing, "--out") == existing
    assert existing.read_text() == "content"
    new = tmp_path / "new" / "file.csv"
    assert writable_file(new, "--trace") == new
    assert not new.exists() and new.parent.is_dir()
    directory = writable_directory(tmp_path / "d" / "e")
    assert directory.is_dir() and list(directory.iterdir()) == []
    with pytest.raises(OutputPathError, match="is a file"):
        writable_directory(existing)


# ----- input files that are not what they claim ---------------------------------------------

#: Content of files that claim to be JSON or TOML: (name, bytes).
NOT_JSON_OR_TOML = {
    "binary": bytes(range(256)) * 4,
    "empty": b"",
    "nested past the parser's stack": b"[" * 100_000 + b"]" * 100_000,
    "integer past the digit limit": b'{"noise_seed": ' + b"9" * 5000 + b"}",
    "a list, not a table": b"[1, 2, 3]",
}


@pytest.mark.slow
@pytest.mark.parametrize("content", NOT_JSON_OR_TOML.values(), ids=NOT_JSON_OR_TOML.keys())
@pytest.mark.parametrize("suffix", [".json", ".toml"])
@pytest.mark.parametrize("program", ["abs-bench run", "abs-plant"])
def test_a_scenario_file_that_is_not_one_is_one_line(
    program: str, suffix: str, content: bytes, tmp_path: Path
) -> None:
    scenario = tmp_path / f"scenario{suffix}"
    scenario.write_bytes(content)
    out = tmp_path / "out"
    argv = ([sys.executable, "-m", "abs_bench.cli", "run", "--bus", "inprocess", "--quiet",
             "--out", str(out)] if program == "abs-bench run"
            else [sys.executable, "-m", "abs_plant.node", "--mode", "open-loop",
                  "--torque-nm", "0", "-i", "virtual", "-c", "abs-plant-bad-scenario"])
    done = subprocess.run([*argv, "--scenario", str(scenario)], capture_output=True, text=True,
                          timeout=120)
    if content == b"" and suffix == ".toml":
        # An empty TOML file is a valid, empty table: the paper's default scenario.
        assert done.returncode == 0, done.stderr
        return
    assert done.returncode == 2
    assert "scenario" in one_error_line(done.stderr)
    assert not out.exists()


@pytest.mark.parametrize("content", [*NOT_JSON_OR_TOML.values(), None],
                         ids=[*NOT_JSON_OR_TOML.keys(), "a directory"])
def test_abs_ecu_refuses_a_calibration_that_is_not_one_in_one_line(
    content: bytes | None, tmp_path: Path
) -> None:
    calibration = tmp_path / "calibration.json"
    if content is None:
        calibration.mkdir()
    else:
        calibration.write_bytes(content)
    done = subprocess.run(
        [sys.executable, "-m", "abs_ecu.node", "--calibration", str(calibration),
         "-i", "virtual", "-c", "abs-ecu-bad-calibration", "--exit-after-idle-s", "1"],
        capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 2
    assert "calibration" in one_error_line(done.stderr)


# ----- scenario values past the DBC's range -------------------------------------------------

def _over(message: str, signal: str) -> float:
    return signal_range(message, signal)[1] * 1.01


PEDAL_OVER = _over("DriverBrakeDemand", "PedalTorqueDemand")


@pytest.mark.slow
@pytest.mark.parametrize("options", [
    ["--end-time", "1e308"],
    ["--end-time", repr(_over("PlantTruthKinematics",
                              "SimTime"))],
    # Distance, worst case v0 · t_end: 30 m/s for slightly longer than Distance can carry.
    ["--end-time", repr(_over("PlantTruthKinematics",
                              "Distance") / 30.0)],
    ["--pedal", f"{PEDAL_OVER!r}@0"],
    ["--pedal", f"0@0,{PEDAL_OVER!r}@3"],
    ["--speed", repr(_over("WheelSpeed", "VehicleSpeed"))],
    ["--controller", "none", "--torque-nm",
     repr(_over("BrakeTorqueCmd", "TorqueRequest"))],
    ["--tick-ms", "3"],
], ids=["end time overflows", "SimTime", "Distance", "pedal at 0", "pedal later", "speed",
        "open-loop torque", "tick not dividing the cycles"])
def test_a_value_the_dbc_cannot_carry_is_refused_and_the_last_run_kept(
    options: list[str], tmp_path: Path
) -> None:
    out = tmp_path / "out"
    assert main(["run", "--bus", "inprocess", "--end-time", "0.05", "--quiet", "--no-plots",
                 "--out", str(out)]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    done = subprocess.run(
        [sys.executable, "-m", "abs_bench.cli", "run", "--bus", "inprocess", "--quiet",
         "--out", str(out), *options],
        capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 2
    one_error_line(done.stderr)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.parametrize("field, value, signal", [
    ("params", {"wheel_radius_m": 0.01}, "WheelAngularSpeed"),
    ("params", {"max_brake_torque_nm": 4000.5}, "AppliedTorque"),
    ("end_time_s", 16777.3, "SimTime"),
])
def test_scenario_file_values_past_the_dbc_are_named(
    field: str, value: Any, signal: str
) -> None:
    mapping: dict[str, Any] = {field: value}
    if field == "end_time_s":
        # Slow enough for Distance to stay within its range.
        mapping.update(initial_speed_m_s=0.5, stop_speed_m_s=0.0)
    with pytest.raises(ScenarioError, match=signal):
        check_scenario_fits_the_wire(Scenario.from_mapping(mapping))


def test_the_dbc_limits_themselves_are_accepted() -> None:
    sim_max = signal_range("PlantTruthKinematics",
                           "SimTime")[1]
    distance_max = signal_range("PlantTruthKinematics",
                                "Distance")[1]
    pedal_max = signal_range("DriverBrakeDemand",
                             "PedalTorqueDemand")[1]
    speed = distance_max / sim_max  # exactly the largest distance at the last tick
    check_scenario_fits_the_wire(Scenario(initial_speed_m_s=speed, end_time_s=sim_max,
                                          stop_speed_m_s=0.0))
    check_scenario_fits_the_wire(Scenario.from_mapping({"pedal": f"0@0,{pedal_max!r}@1"}))


def test_sensor_noise_saturates_at_the_wire_instead_of_failing(tmp_path: Path) -> None:
    """Noise is unbounded, so it cannot be refused up front: the sensor saturates instead."""
    v_max = signal_range("WheelSpeed", "VehicleSpeed")[1]
    out = tmp_path / "out"
    assert main(["run", "--bus", "inprocess", "--quiet", "--no-plots", "--out", str(out),
                 "--speed", repr(v_max), "--vehicle-noise", "5", "--end-time", "0.05"]) == 0
    from abs_bench.logs.buslog import read_log

    ws_id = CODEC.frame_id("WheelSpeed")
    speeds = [CODEC.decode(f.arbitration_id, f.data).signals["VehicleSpeed"]
              for _, f in read_log(out / "bus.log") if f.arbitration_id == ws_id]
    assert max(speeds) == pytest.approx(v_max)  # about half the samples are above v_max
    assert min(speeds) < v_max


@pytest.mark.slow
def test_a_new_run_clears_the_previous_runs_files_first(tmp_path: Path) -> None:
    out = tmp_path / "out"
    assert main(["run", "--bus", "inprocess", "--surface", "all", "--end-time", "0.05",
                 "--quiet", "--out", str(out)]) == 0
    assert (out / "slip.png").exists() and (out / "snow" / "trace.csv").exists()
    (out / "notes.txt").write_text("mine")
    assert main(["run", "--bus", "inprocess", "--end-time", "0.05", "--quiet", "--no-plots",
                 "--log-format", "asc", "--out", str(out)]) == 0
    names_now = sorted(p.name for p in out.iterdir() if p.is_file())
    assert names_now == ["bus.asc", "notes.txt", "scenario.json", "summary.json", "trace.csv"]
    assert not any((out / "snow").iterdir())  # the old per-surface run is gone too


# ----- OSError that no check foresaw --------------------------------------------------------

def test_an_unforeseen_os_error_is_one_line(
    tmp_path: Path, small_log: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    def disk_full(*_args: Any, **_kwargs: Any) -> None:
        raise OSError(28, "No space left on device", str(tmp_path / "trace.csv"))

    monkeypatch.setattr(cmd_decode, "write_trace_csv", disk_full)
    assert main(["decode", str(small_log), "--no-plots", "--out", str(tmp_path)]) == 2
    assert "No space left on device" in one_error_line(capsys.readouterr().err)


@pytest.fixture
def signal_handlers_restored() -> Iterator[None]:
    """abs-plant's main() installs SIGINT/SIGTERM handlers: give pytest its own back."""
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGINT, signal.SIGTERM)}
    yield
    for sig, handler in saved.items():
        signal.signal(sig, handler)


@pytest.mark.usefixtures("signal_handlers_restored")
def test_abs_plant_turns_a_failed_write_into_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    summary = tmp_path / "summary.json"

    def disk_full(*_args: Any, **_kwargs: Any) -> None:
        raise OSError(28, "No space left on device", str(summary))

    monkeypatch.setattr(plant_node, "write_summary_json", disk_full)
    code = plant_node.main(["--mode", "open-loop", "--torque-nm", "0", "--end-time", "0.05",
                            "--summary", str(summary), "-i", "virtual", "-c", "abs-plant-full"])
    assert code == 2
    assert "No space left on device" in one_error_line(capsys.readouterr().err)


def test_abs_ecu_turns_an_os_error_into_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    def no_bus(*_args: Any, **_kwargs: Any) -> None:
        raise OSError(19, "No such device", "vcan9")

    monkeypatch.setattr(ecu_node, "open_bus_from_args", no_bus)
    assert ecu_node.main(["-i", "socketcan", "-c", "vcan9"]) == 2
    assert "No such device" in one_error_line(capsys.readouterr().err)


# ----- numbers that are no numbers, and argparse's own errors ---------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("argv", [
    ["abs_ecu.node", "--tick-ms", "inf"],
    ["abs_ecu.node", "--tick-ms", "nan"],
    ["abs_ecu.node", "--z0", "nan"],
    ["abs_ecu.node", "--z0", "inf"],
    ["abs_ecu.node", "--watchdog-ms", "inf"],
    ["abs_ecu.node", "--exit-after-idle-s", "nan"],
    ["abs_plant.node", "--reply-timeout-ms", "nan"],
    ["abs_plant.node", "--reply-timeout-ms", "inf"],
    ["abs_plant.node", "--ecu-wait-s", "nan"],
    ["abs_plant.node", "--max-consecutive-misses", "0"],
    ["abs_plant.node", "--silent-window", "10"],
    ["abs_plant.node", "--silent-window", "10:5"],
    ["abs_plant.node", "--silent-window", "-1:5"],
    ["abs_plant.node", "--silent-window", "1:2", "--mode", "realtime"],
    ["abs_plant.node", "--speed", "fast"],
    ["abs_bench.cli", "run", "--speed", "fast"],
    ["abs_bench.cli", "run", "--bus", "inprocess", "--tick-ms", "nan"],
    ["abs_bench.cli", "paper", "--tick-ms", "nan"],
    ["abs_bench.cli", "compare", "--tick-ms", "inf"],
    ["abs_bench.cli", "nonsense"],
    ["abs_bench.cli"],
], ids=lambda argv: " ".join(argv))
def test_a_bad_option_value_is_one_line(argv: list[str], tmp_path: Path) -> None:
    done = subprocess.run([sys.executable, "-m", *argv, "-i", "virtual", "-c", "bad-option"]
                          if argv[0] != "abs_bench.cli" else [sys.executable, "-m", *argv],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 2
    one_error_line(done.stderr)
    assert list(tmp_path.iterdir()) == []  # refused before any output directory was made
