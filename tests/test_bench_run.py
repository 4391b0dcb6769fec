"""``abs-bench run``/``decode``/``replay`` end to end, in-process, and the CLI's one-line errors.

Runs are kept short (``--end-time``) so the suite stays cheap on a shared machine; a short run
still exercises every output and every frame type.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from abs_bench.cli import main
from abs_bench.logs.buslog import decode_log, read_log
from abs_bench.logs.replay import compare_commands, replay_inprocess, split_recording
from abs_bench.runs.controllers import make_ecu_app
from abs_dbc import Frame, default_codec
from abs_plant.trace import read_trace_csv

RUN_KEYS = {
    "stopping_distance_m", "stop_time_s", "final_vehicle_speed_m_s", "final_wheel_speed_m_s",
    "steady_torque_nm", "missed_commands", "invalid_commands", "rise_time_s",
    "settling_time_s", "overshoot_pct", "steady_slip", "adhesion_utilisation", "deadline_misses",
}


@pytest.fixture(scope="module")
def recorded_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One in-process run of 0.6 s on dry asphalt with every output written."""
    out = tmp_path_factory.mktemp("run")
    assert main(["run", "--bus", "inprocess", "--end-time", "0.6", "--out", str(out),
                 "--quiet"]) == 0
    return out


def test_run_inprocess_writes_every_output(recorded_run: Path) -> None:
    for name in ("bus.log", "trace.csv", "summary.json", "scenario.json", "slip.png",
                 "speed.png", "torque.png", "distance.png", "overview.png"):
        assert (recorded_run / name).stat().st_size > 0, name
    summary = json.loads((recorded_run / "summary.json").read_text())
    assert set(summary) >= RUN_KEYS
    assert summary["bus"] == "inprocess"
    assert summary["ticks"] == 600


def test_decode_of_the_log_reproduces_the_trace(recorded_run: Path) -> None:
    trace = read_trace_csv(recorded_run / "trace.csv")
    decoded = decode_log(read_log(recorded_run / "bus.log")).trace
    assert len(decoded) == len(trace)
    # Every tick's wheel-speed frame: the values to the DBC's resolution (0.001).
    ticks = len(trace) - 1  # the final state goes out as truth frames only
    for column, lsb in (("vehicle_speed_m_s", 1e-3), ("wheel_speed_rad_s", 1e-3),
                        ("torque_cmd_nm", 0.1)):
        np.testing.assert_allclose(decoded[column][:ticks], trace[column][:ticks],
                                   atol=lsb / 2 + 1e-9, err_msg=column)
    # The plant-truth frames, every 10 ms, at the rows of their SimTime.
    rows = np.flatnonzero(np.isfinite(decoded["distance_m"]))
    assert rows.tolist() == [*range(0, 600, 10), 600]
    for column, lsb in (("distance_m", 1e-3), ("friction", 1e-4), ("applied_torque_nm", 0.1)):
        np.testing.assert_allclose(decoded[column][rows], trace[column][rows],
                                   atol=lsb / 2 + 1e-9, err_msg=column)


def test_cli_decode_writes_trace_summary_and_plots(recorded_run: Path, tmp_path: Path) -> None:
    assert main(["decode", str(recorded_run / "bus.log"), "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    original = json.loads((recorded_run / "summary.json").read_text())
    assert summary["stopping_distance_m"] == pytest.approx(original["stopping_distance_m"],
                                                           abs=1e-3)
    assert (tmp_path / "overview.png").stat().st_size > 0


def test_replay_matches_its_own_recording(recorded_run: Path) -> None:
    assert main(["replay", str(recorded_run / "bus.log"), "--bus", "inprocess"]) == 0


def _with_injected_difference(frames: list[tuple[float, Frame]], index: int
                              ) -> list[tuple[float, Frame]]:
    """The log with command ``index`` re-encoded 1 N·m higher (valid CRC: a real regression)."""
    codec = default_codec()
    cmd_id = codec.frame_id("BrakeTorqueCmd")
    seen = -1
    result = []
    for stamp, frame in frames:
        if frame.arbitration_id == cmd_id:
            seen += 1
            if seen == index:
                rx = codec.decode(frame.arbitration_id, frame.data)
                signals = {k: v for k, v in rx.signals.items()
                           if k != "BrakeTorqueCmd" + "_CRC"}
                signals["TorqueRequest"] = (
                    float(signals["TorqueRequest"]) + 1.0)
                frame = Frame(cmd_id, codec.encode("BrakeTorqueCmd", signals))
        result.append((stamp, frame))
    return result


@pytest.mark.parametrize("index", [0, 137, 599])
def test_replay_finds_an_injected_difference_at_its_frame(recorded_run: Path, index: int) -> None:
    frames = _with_injected_difference(list(read_log(recorded_run / "bus.log")), index)
    recording = split_recording(frames)
    replayed = replay_inprocess(recording, make_ecu_app("flc-vzlc", 0.001))
    difference = compare_commands(recording.commands, replayed, 0.001)
    assert difference is not None
    assert difference.index == index
    assert difference.count == 1
    assert f"t = {index / 1000:.3f} s" in difference.describe()


def test_cli_replay_exits_non_zero_on_a_difference(recorded_run: Path, tmp_path: Path) -> None:
    import can

    frames = _with_injected_difference(list(read_log(recorded_run / "bus.log")), 42)
    log = tmp_path / "bus.log"
    with can.Logger(str(log)) as writer:
        for stamp, frame in frames:
            message = frame.to_message()
            message.timestamp, message.channel = stamp, "vcan0"
            writer.on_message_received(message)
    # The run's own summary beside the altered log: the replay takes its ECU from it.
    (tmp_path / "summary.json").write_bytes((recorded_run / "summary.json").read_bytes())
    assert main(["replay", str(log), "--bus", "inprocess"]) == 1


def test_cantools_decode_shows_the_signals_of_bus_log(recorded_run: Path) -> None:
    from abs_dbc import DBC_PATH

    head = "\n".join((recorded_run / "bus.log").read_text().splitlines()[:6]) + "\n"
    done = subprocess.run([sys.executable, "-m", "cantools", "decode", str(DBC_PATH)],
                          input=head, capture_output=True, text=True, check=True)
    for text in ("WheelSpeed(", "VehicleSpeed: 30.0 m/s", "BrakeTorqueCmd(", "TorqueRequest:",
                 "PlantTruthKinematics(", "SimTime: 0.0 s"):
        assert text in done.stdout, text


@pytest.mark.parametrize("argv, expected", [
    (["run", "--bus", "nonsense"], "Expected --bus auto, inprocess or <interface>:<channel>"),
    (["run", "--bus", "inprocess", "--surface", "ice"], "Expected a surface among"),
    (["run", "--bus", "inprocess", "--controller", "magic"], "Expected --controller among"),
    (["run", "--bus", "inprocess", "--controller", "none"], "Expected --torque-nm"),
    (["run", "--bus", "inprocess", "--speed", "-3"], "initial_speed_m_s"),
    (["decode", "missing.log"], "does not exist"),
    (["decode", "trace.csv"], "Expected a bus log ending in"),
    (["replay", "missing.blf"], "does not exist"),
])
def test_bad_cli_input_is_one_line_and_a_non_zero_exit(
    argv: list[str], expected: str, tmp_path: Path
) -> None:
    done = subprocess.run([sys.executable, "-m", "abs_bench.cli", *argv, *(
        ["--out", str(tmp_path)] if argv[0] == "run" else [])],
        capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert done.returncode != 0
    assert "Traceback" not in done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, done.stderr
    assert expected in lines[0]
