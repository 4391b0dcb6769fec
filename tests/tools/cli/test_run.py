"""``abs-bench run``/``decode``/``replay`` end to end, in-process, and the CLI's one-line errors.

Runs are kept short (``--end-time``) so the suite stays cheap on a shared machine; a short run
still exercises every output and every frame type. Decode and replay are run for every vehicle
(:data:`VEHICLE_RUNS`): the four-wheel car's run is split-μ with sensor noise, so the ECU
regulates, the driver steers and every truth column moves.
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
from abs_dbc.vehicles import VEHICLES
from abs_plant.trace import read_trace_csv
from abs_plant.vehicle import plant_vehicle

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


#: The run each vehicle's decode and replay tests record.
VEHICLE_RUNS = {
    "quarter-car": ["run", "--bus", "inprocess", "--end-time", "0.6", "--quiet"],
    "four-wheel": ["run", "--vehicle", "four-wheel", "--bus", "inprocess", "--end-time", "0.6",
                   "--surface", "dry_asphalt/snow", "--wheel-noise", "0.02",
                   "--accel-noise", "0.05", "--seed", "3", "--quiet", "--no-plots"],
}

#: Per vehicle, the columns every tick's frames carry and the truth frames' (every 10 ms):
#: (column, the DBC's resolution).
EVERY_TICK = {
    "quarter-car": [("vehicle_speed_m_s", 1e-3), ("wheel_speed_rad_s", 1e-3),
                    ("torque_cmd_nm", 0.1)],
    "four-wheel": [*((f"measured_wheel_speed_rad_s_{s}", 1 / 64) for s in ("fl", "fr", "rl",
                                                                            "rr")),
                   *((f"torque_cmd_nm_{s}", 1.0) for s in ("fl", "fr", "rl", "rr"))],
}
AT_TRUTH = {
    "quarter-car": [("distance_m", 1e-3), ("friction", 1e-4), ("applied_torque_nm", 0.1)],
    "four-wheel": [("distance_m", 1e-3), ("vehicle_speed_m_s", 1e-3), ("yaw_rate_rad_s", 1e-4),
                   ("lateral_offset_m", 1e-3), ("steering_wheel_deg", 0.02),
                   ("pedal_front_nm", 0.1), ("pedal_rear_nm", 0.1),
                   *((f"{name}_{s}", lsb) for name, lsb in (
                       ("slip", 1e-4), ("friction", 1e-4), ("normal_load_n", 1.0),
                       ("applied_torque_nm", 0.1)) for s in ("fl", "fr", "rl", "rr"))],
}
#: Columns of the frames the plant sends every 10 ms before the tick's (the inertial sensor).
AT_FRAME = {
    "quarter-car": [],
    "four-wheel": [("measured_accel_x_m_s2", 1e-3), ("measured_yaw_rate_rad_s", 1e-4)],
}


@pytest.fixture(scope="module", params=tuple(VEHICLES))
def vehicle_run(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory
                ) -> tuple[str, Path]:
    """One in-process run of 0.6 s of each vehicle, with its bus log, trace and summary."""
    name: str = request.param
    out = tmp_path_factory.mktemp(name)
    assert main([*VEHICLE_RUNS[name], "--out", str(out)]) == 0
    return name, out


@pytest.mark.slow
def test_run_inprocess_writes_every_output(recorded_run: Path) -> None:
    for name in ("bus.log", "trace.csv", "summary.json", "scenario.json", "slip.png",
                 "speed.png", "torque.png", "distance.png", "overview.png"):
        assert (recorded_run / name).stat().st_size > 0, name
    summary = json.loads((recorded_run / "summary.json").read_text())
    assert set(summary) >= RUN_KEYS
    assert summary["bus"] == "inprocess"
    assert summary["ticks"] == 600


@pytest.mark.slow
def test_decode_of_the_log_reproduces_the_trace(vehicle_run: tuple[str, Path]) -> None:
    name, recorded_run = vehicle_run
    check_decoded_trace(name, recorded_run)


@pytest.mark.bus
@pytest.mark.parametrize("name", tuple(VEHICLES))
def test_a_run_over_vcan0_decodes_to_its_trace_and_replays(name: str, tmp_path: Path) -> None:
    """``abs-bench run --bus socketcan:vcan0``'s bus.log: decode gives the run's trace, replay
    the recorded commands (both cores in-process, and a fresh abs-ecu on the bus)."""
    argv = [*VEHICLE_RUNS[name]]
    argv[argv.index("inprocess")] = "socketcan:vcan0"
    assert main([*argv, "--no-plots", "--out", str(tmp_path)]) == 0
    check_decoded_trace(name, tmp_path)
    log = str(tmp_path / "bus.log")
    for core in ("python", "c"):
        assert main(["replay", log, "--bus", "inprocess", "--core", core]) == 0, core
    assert main(["replay", log, "--bus", "socketcan:vcan0",
                 "--work-dir", str(tmp_path / "replay")]) == 0


def check_decoded_trace(name: str, recorded_run: Path) -> None:
    """The decode of a run's bus.log against its trace.csv: every column the bus carries."""
    entry = plant_vehicle(name)
    trace = read_trace_csv(recorded_run / "trace.csv", entry.trace_dtype)
    decoded_log = decode_log(read_log(recorded_run / "bus.log"))
    decoded = decoded_log.trace
    assert decoded_log.vehicle == name  # the frames say which car ran
    assert decoded.dtype == trace.dtype
    assert len(decoded) == len(trace)
    # Every tick's wheel-speed frame and command: the values to the DBC's resolution.
    ticks = len(trace) - 1  # the final state goes out as truth frames only
    for column, lsb in EVERY_TICK[name]:
        assert np.ptp(trace[column][:ticks]) > 10 * lsb, column  # the column moves
        np.testing.assert_allclose(decoded[column][:ticks], trace[column][:ticks],
                                   atol=lsb / 2 + 1e-9, err_msg=column)
    # The plant-truth frames, every 10 ms, at the rows of their SimTime.
    rows = np.flatnonzero(np.isfinite(decoded["distance_m"]))
    assert rows.tolist() == [*range(0, 600, 10), 600]
    for column, lsb in AT_TRUTH[name]:
        np.testing.assert_allclose(decoded[column][rows], trace[column][rows],
                                   atol=lsb / 2 + 1e-9, err_msg=column)
    for column, lsb in AT_FRAME[name]:
        at = np.flatnonzero(np.isfinite(decoded[column]))
        assert at.tolist() == list(range(0, 600, 10)), column
        np.testing.assert_allclose(decoded[column][at], trace[column][at],
                                   atol=lsb / 2 + 1e-9, err_msg=column)
    # What the ECU said of itself, from its status frames as a run fills it: exactly.
    for column, _message, _signal in entry.ecu_view:
        np.testing.assert_array_equal(decoded[column], trace[column], err_msg=column)


#: Per vehicle, the summary values a decode gives as the run's (key, tolerance), the surfaces
#: it names and the figures it draws.
DECODED_SUMMARY = {
    "quarter-car": ([("stopping_distance_m", 1e-3)], ["dry_asphalt"], ["overview.png"]),
    "four-wheel": ([("stopping_distance_m", 2e-3), ("final_vehicle_speed_m_s", 1e-3),
                    ("max_yaw_rate_rad_s", 1e-4), ("max_lateral_offset_m", 1e-3)],
                   ["dry_asphalt", "snow"], []),
}


@pytest.mark.slow
def test_cli_decode_writes_trace_summary_and_plots(vehicle_run: tuple[str, Path],
                                                   tmp_path: Path) -> None:
    name, recorded_run = vehicle_run
    assert main(["decode", str(recorded_run / "bus.log"), "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    original = json.loads((recorded_run / "summary.json").read_text())
    values, surfaces, figures = DECODED_SUMMARY[name]
    for key, tolerance in values:
        assert summary[key] == pytest.approx(original[key], abs=tolerance), key
    assert summary["surfaces"] == surfaces
    assert summary["log_intact"] is True
    assert summary["end_reason"] == original["end_reason"]
    assert summary["ticks"] == original["ticks"]
    assert read_trace_csv(tmp_path / "trace.csv", plant_vehicle(name).trace_dtype).size == 601
    for figure in figures:
        assert (tmp_path / figure).stat().st_size > 0


@pytest.mark.parametrize("core", ["python", "c"])
def test_replay_matches_its_own_recording(vehicle_run: tuple[str, Path], core: str) -> None:
    _name, recorded_run = vehicle_run
    assert main(["replay", str(recorded_run / "bus.log"), "--bus", "inprocess",
                 "--core", core]) == 0


def _with_injected_difference(frames: list[tuple[float, Frame]], index: int
                              ) -> list[tuple[float, Frame]]:
    """The log with command ``index`` re-encoded 1 N·m higher on its first corner (valid CRC: a
    real regression), whichever vehicle's it is."""
    codec = default_codec()
    commands = {codec.frame_id(car.wire.message("command")): car.wire for car in VEHICLES.values()}
    seen = -1
    result = []
    for stamp, frame in frames:
        wire = commands.get(frame.arbitration_id)
        if wire is not None:
            seen += 1
            if seen == index:
                name = wire.message("command")
                rx = codec.decode(frame.arbitration_id, frame.data)
                signals = {k: v for k, v in rx.signals.items()
                           if k != codec.spec(name).crc_signal}
                corner = wire.signals(name)[0]
                signals[corner] = float(signals[corner]) + 1.0
                frame = Frame(frame.arbitration_id, codec.encode(name, signals))
        result.append((stamp, frame))
    return result


@pytest.mark.parametrize("index", [0, 137, 599])
def test_replay_finds_an_injected_difference_at_its_frame(vehicle_run: tuple[str, Path],
                                                          index: int) -> None:
    name, recorded_run = vehicle_run
    summary = json.loads((recorded_run / "summary.json").read_text())
    frames = _with_injected_difference(list(read_log(recorded_run / "bus.log")), index)
    recording = split_recording(frames)
    replayed = replay_inprocess(recording, make_ecu_app(
        "flc-vzlc", 0.001, vehicle=name, slip_target=summary["slip_target"]))
    difference = compare_commands(recording.commands, replayed, 0.001)
    assert difference is not None
    assert difference.index == index
    assert difference.count == 1
    assert f"t = {index / 1000:.3f} s" in difference.describe()


@pytest.mark.parametrize("core", ["python", "c"])
def test_replay_with_another_firmware_setting_differs(vehicle_run: tuple[str, Path],
                                                      core: str,
                                                      capsys: pytest.CaptureFixture[str]) -> None:
    """The same log into an ECU of other settings (a calibration change): exit 1, the first
    difference named."""
    name, recorded_run = vehicle_run
    summary = json.loads((recorded_run / "summary.json").read_text())
    assert main(["replay", str(recorded_run / "bus.log"), "--bus", "inprocess", "--core", core,
                 "--controller", "pid", "--vehicle", name,
                 "--slip-target", summary["slip_target"]]) == 1
    assert "first difference at command" in capsys.readouterr().out


def test_cli_replay_exits_non_zero_on_a_difference(vehicle_run: tuple[str, Path],
                                                   tmp_path: Path) -> None:
    import can

    _name, recorded_run = vehicle_run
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


@pytest.mark.slow
def test_cantools_decode_shows_the_signals_of_bus_log(recorded_run: Path) -> None:
    from abs_dbc import DBC_PATH

    head = "\n".join((recorded_run / "bus.log").read_text().splitlines()[:6]) + "\n"
    done = subprocess.run([sys.executable, "-m", "cantools", "decode", str(DBC_PATH)],
                          input=head, capture_output=True, text=True, check=True)
    for text in ("WheelSpeed(", "VehicleSpeed: 30.0 m/s", "BrakeTorqueCmd(", "TorqueRequest:",
                 "PlantTruthKinematics(", "SimTime: 0.0 s"):
        assert text in done.stdout, text


@pytest.mark.slow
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


@pytest.mark.parametrize("command", ["decode", "replay"])
def test_a_vehicle_without_decode_or_replay_is_refused_in_one_line(
        vehicle_run: tuple[str, Path], command: str, tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]) -> None:
    """Every vehicle offers both today; one whose description lacks them is refused from
    abs_dbc.vehicles, naming the vehicle and the capability."""
    import dataclasses
    from types import MappingProxyType

    from abs_dbc import vehicles
    from abs_dbc.vehicles import Capability

    name, recorded_run = vehicle_run
    lacking = dataclasses.replace(vehicles.VEHICLES[name], capabilities=frozenset(
        vehicles.VEHICLES[name].capabilities - {Capability.DECODE, Capability.REPLAY}))
    monkeypatch.setattr(vehicles, "VEHICLES", MappingProxyType(
        {**vehicles.VEHICLES, name: lacking}))
    argv = ([command, str(recorded_run / "bus.log"), "--out", str(tmp_path), "--no-plots"]
            if command == "decode" else [command, str(recorded_run / "bus.log"), "--bus",
                                         "inprocess"])
    assert main(argv) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and f"the {name} car does not offer it" in err[0], err
    assert ("decoding its bus logs" if command == "decode" else "replaying") in err[0]
