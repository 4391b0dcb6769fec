"""Damaged bus logs are found, located and kept apart from firmware differences.

A recorded run's log is damaged in the ways a file gets damaged — lines deleted (one of each
message, blocks, exactly 16 ticks so the alive counters wrap), duplicated, moved, cut short,
garbage inserted, a bit flipped — and for each, ``decode`` and ``replay`` must say the log is
damaged, where (line and time within the damaged span), exit 3 (not 0, and not replay's 1,
which blames the firmware), write one line to stderr, and keep the trace no longer than the
frames the log holds. Files that are no log at all are one line, too; random byte damage to a
log and a BLF never raises anything but the bench's own error. The four-wheel car's logs are
damaged the same ways (:data:`FOUR_WHEEL_DAMAGES`), its own streams too (the inertial sensor,
its six truth frames).
"""

from __future__ import annotations

import json
import random
import re
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import can
import pytest

from abs_bench.cli import main
from abs_bench.errors import BenchError
from abs_bench.logs.buslog import decode_log, read_log_records
from abs_bench.logs.candump import read_candump_log
from abs_bench.logs.integrity import EXIT_LOG_DAMAGED
from abs_bench.logs.replay import compare_rows, replay_inprocess, vouched_recording
from abs_bench.runs.controllers import make_ecu_app
from abs_dbc import Frame, default_codec
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_plant.four_wheel_trace import FOUR_WHEEL_TRACE_DTYPE
from abs_plant.trace import read_trace_csv

if TYPE_CHECKING:
    from conftest import Car

CODEC = default_codec()
WS_ID = f"{CODEC.frame_id('WheelSpeed'):03X}#"
CMD_ID = f"{CODEC.frame_id('BrakeTorqueCmd'):03X}#"
PEDAL_ID = f"{CODEC.frame_id('DriverBrakeDemand'):03X}#"
KIN_ID = f"{CODEC.frame_id('PlantTruthKinematics'):03X}#"
TICKS = 600  # the fixture's run: 0.6 s of 1 ms ticks


def _id(role: str, vehicle: str = "four-wheel", index: int = 0) -> str:
    """The candump ID of ``vehicle``'s ``index``-th message of ``role``."""
    return f"{CODEC.frame_id(vehicle_description(vehicle).wire.messages(role)[index]):03X}#"


WS4_ID, CMD4_ID, PEDAL4_ID, INERTIAL4_ID = (_id("wheel_speeds"), _id("command"), _id("pedal"),
                                            _id("inertial"))
CLOCK4_ID, RUN_STATE4_ID, TORQUE4_ID = _id("truth", index=0), _id("truth", index=1), _id(
    "truth", index=5)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An intact in-process run of 0.6 s (600 ticks) with its candump log."""
    out = tmp_path_factory.mktemp("intact")
    assert main(["run", "--bus", "inprocess", "--end-time", "0.6", "--quiet", "--no-plots",
                 "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def lines(run_dir: Path) -> list[str]:
    return (run_dir / "bus.log").read_text().splitlines(keepends=True)


@pytest.fixture(scope="module")
def four_wheel_lines(tmp_path_factory: pytest.TempPathFactory) -> list[str]:
    """An intact in-process run of the four-wheel car of 0.6 s (600 ticks): its log's lines."""
    out = tmp_path_factory.mktemp("intact-4w")
    assert main(["run", "--vehicle", "four-wheel", "--bus", "inprocess", "--end-time", "0.6",
                 "--quiet", "--no-plots", "--out", str(out)]) == 0
    return (out / "bus.log").read_text().splitlines(keepends=True)


def line_of(lines: list[str], frame_id: str, tick: int) -> int:
    """Index (0-based) of the line of message ``frame_id`` sent in ``tick``."""
    stamp = f"({tick / 1000:.6f}) "
    return next(i for i, line in enumerate(lines) if line.startswith(stamp) and frame_id in line)


def flip_data_bit(line: str, bit: int) -> str:
    """The line with bit ``bit`` of its frame's data (little-endian, as the DBC) inverted."""
    head, data = line.split("#")
    payload = bytearray.fromhex(data.split()[0])
    word = int.from_bytes(payload, "little") ^ (1 << bit)
    return f"{head}#{word.to_bytes(len(payload), 'little').hex().upper()} R\n"


def flip_sim_time_bit(line: str, bit: int) -> str:
    """SimTime is bits 0–23 of PlantTruthKinematics."""
    return flip_data_bit(line, bit)


def flip_distance_bit(line: str, bit: int) -> str:
    """Distance is bits 24–47."""
    return flip_data_bit(line, 24 + bit)


Damage = Callable[[list[str]], tuple[list[str], int, int]]
"""A damage: the log's lines → (damaged lines, first damaged line number, tick it concerns)."""


def deleted(frame_id: str, tick: int) -> Damage:
    def damage(lines: list[str]) -> tuple[list[str], int, int]:
        i = line_of(lines, frame_id, tick)
        return lines[:i] + lines[i + 1:], i + 1, tick
    return damage


def deleted_ticks(first: int, count: int, ws_id: str = WS_ID, pedal_id: str = PEDAL_ID
                  ) -> Damage:
    """Every line of ticks first … first + count − 1 (a tick's first line: its wheel speeds,
    every 10th its pedal)."""
    def damage(lines: list[str]) -> tuple[list[str], int, int]:
        start = line_of(lines, pedal_id if first % 10 == 0 else ws_id, first)
        end = line_of(lines, pedal_id if (first + count) % 10 == 0 else ws_id, first + count)
        return lines[:start] + lines[end:], start + 1, first
    return damage


def duplicated(frame_id: str, tick: int) -> Damage:
    def damage(lines: list[str]) -> tuple[list[str], int, int]:
        i = line_of(lines, frame_id, tick)
        return [*lines[:i + 1], lines[i], *lines[i + 1:]], i + 2, tick
    return damage


def moved(frame_id: str, tick: int, by: int) -> Damage:
    def damage(lines: list[str]) -> tuple[list[str], int, int]:
        i = line_of(lines, frame_id, tick)
        rest = lines[:i] + lines[i + 1:]
        return [*rest[:i + by], lines[i], *rest[i + by:]], i + 1, tick
    return damage


def cut(at_tick: int, keep_chars: int, ws_id: str = WS_ID) -> Damage:
    """The log ends inside (or after, keep_chars = -1) the WheelSpeed line of ``at_tick``."""
    def damage(lines: list[str]) -> tuple[list[str], int, int]:
        i = line_of(lines, ws_id, at_tick)
        last = lines[i] if keep_chars < 0 else lines[i][:keep_chars]
        return [*lines[:i], last], i + 1, at_tick
    return damage


def replaced(frame_id: str, tick: int, change: Callable[[str], str]) -> Damage:
    def damage(lines: list[str]) -> tuple[list[str], int, int]:
        i = line_of(lines, frame_id, tick)
        return [*lines[:i], change(lines[i]), *lines[i + 1:]], i + 1, tick
    return damage


def inserted(tick: int, text: str, ws_id: str = WS_ID) -> Damage:
    def damage(lines: list[str]) -> tuple[list[str], int, int]:
        i = line_of(lines, ws_id, tick)
        return [*lines[:i], text, *lines[i:]], i + 1, tick
    return damage


DAMAGES: dict[str, Damage] = {
    "WheelSpeed line deleted": deleted(WS_ID, 123),
    "BrakeTorqueCmd line deleted": deleted(CMD_ID, 321),
    "DriverBrakeDemand line deleted": deleted(PEDAL_ID, 200),
    "PlantTruthKinematics line deleted": deleted(KIN_ID, 350),
    "block of 7 ticks deleted": deleted_ticks(401, 7),
    "exactly 16 ticks deleted (the counters wrap)": deleted_ticks(233, 16),
    "exactly 32 ticks deleted": deleted_ticks(100, 32),
    "WheelSpeed line duplicated": duplicated(WS_ID, 77),
    "BrakeTorqueCmd line duplicated": duplicated(CMD_ID, 500),
    "WheelSpeed line moved 5 lines on": moved(WS_ID, 150, 5),
    "cut inside a line": cut(444, 20),
    "cut after a whole line": cut(444, -1),
    "garbage line": inserted(250, "this is not a frame\n"),
    "binary junk line": inserted(260, "\x00\x01\x02\xfe\n"),
    "SimTime bit 23 flipped (8389 s)": replaced(KIN_ID, 150, lambda s: flip_sim_time_bit(s, 23)),
    "SimTime bit 4 flipped (16 ticks)": replaced(KIN_ID, 150, lambda s: flip_sim_time_bit(s, 4)),
    "SimTime bit 0 flipped": replaced(KIN_ID, 150, lambda s: flip_sim_time_bit(s, 0)),
    "SimTime flipped in the run's first frame": replaced(
        KIN_ID, 0, lambda s: flip_sim_time_bit(s, 20)),
    "SimTime flipped in the run's last frame": replaced(
        KIN_ID, TICKS, lambda s: flip_sim_time_bit(s, 22)),
    "Distance bit 20 flipped": replaced(KIN_ID, 300, lambda s: flip_distance_bit(s, 20)),
    "WheelSpeed bit flipped (its CRC fails)": replaced(WS_ID, 99, lambda s: flip_data_bit(s, 30)),
}


#: The four-wheel car's log damaged the same ways, and its own streams: (damage, whether the
#: wheel speeds lose their clock there, so the trace stops before the damaged tick).
FOUR_WHEEL_DAMAGES: dict[str, tuple[Damage, bool]] = {
    "WheelSpeeds4W line deleted": (deleted(WS4_ID, 123), True),
    "BrakeTorqueCmd4W line deleted": (deleted(CMD4_ID, 321), False),
    "DriverBrakeDemand4W line deleted": (deleted(PEDAL4_ID, 200), False),
    "InertialSensor line deleted": (deleted(INERTIAL4_ID, 210), False),
    "PlantTruthVehicle line deleted": (deleted(CLOCK4_ID, 350), False),
    "PlantTruthMotion line deleted": (deleted(RUN_STATE4_ID, 350), False),
    "PlantTruthWheelTorque line deleted": (deleted(TORQUE4_ID, 350), False),
    "block of 7 ticks deleted": (deleted_ticks(401, 7, WS4_ID, PEDAL4_ID), True),
    "exactly 16 ticks deleted (the counters wrap)": (
        deleted_ticks(233, 16, WS4_ID, PEDAL4_ID), True),
    "WheelSpeeds4W line duplicated": (duplicated(WS4_ID, 77), False),
    "BrakeTorqueCmd4W line duplicated": (duplicated(CMD4_ID, 500), False),
    "cut inside a line": (cut(444, 20, WS4_ID), False),
    "garbage line": (inserted(250, "this is not a frame\n", WS4_ID), False),
    "SimTime4W bit 4 flipped (16 ticks)": (
        replaced(CLOCK4_ID, 150, lambda s: flip_sim_time_bit(s, 4)), False),
    "Distance4W bit 20 flipped": (
        replaced(CLOCK4_ID, 300, lambda s: flip_distance_bit(s, 20)), False),
    "WheelSpeeds4W bit flipped (its CRC fails)": (
        replaced(WS4_ID, 99, lambda s: flip_data_bit(s, 30)), True),
    "the run's last PlantTruthMotion deleted (no frame ends the run)": (
        deleted(RUN_STATE4_ID, TICKS), False),
}


def _write(path: Path, lines: list[str]) -> Path:
    path.write_text("".join(lines), encoding="latin-1")
    return path


def _decode_damaged(damaged: list[str], tmp_path: Path) -> tuple[str, re.Match[str]]:
    """``abs-bench decode`` of the damaged lines: exit 3, one stderr line naming a line and a
    time (returned, with the match of both); the decode's files in ``tmp_path / "decoded"``."""
    log = _write(tmp_path / "bus.log", damaged)
    done = subprocess.run(
        [sys.executable, "-m", "abs_bench.cli", "decode", str(log), "--no-plots",
         "--out", str(tmp_path / "decoded")], capture_output=True, text=True, timeout=120)
    assert done.returncode == EXIT_LOG_DAMAGED, done.stdout + done.stderr
    assert "Traceback" not in done.stderr
    [message] = [row for row in done.stderr.splitlines() if row.strip()]
    found = re.search(r"line (\d+) \(t = ([0-9.]+) s\)", message)
    assert found is not None, message
    return message, found


@pytest.mark.slow
@pytest.mark.parametrize("name", DAMAGES)
def test_decode_finds_the_damage_says_where_and_exits_3(
    name: str, lines: list[str], tmp_path: Path
) -> None:
    damaged, line, tick = DAMAGES[name](lines)
    message, found = _decode_damaged(damaged, tmp_path)
    # Where: within a truth cycle (10 ticks, 25 lines) of the damage; SimTime finds 16 lost
    # ticks at the next truth frame.
    assert line - 2 <= int(found[1]) <= line + 30, message
    assert abs(float(found[2]) - tick / 1000) <= 0.0105, message
    summary = json.loads((tmp_path / "decoded" / "summary.json").read_text())
    assert summary["log_intact"] is False
    assert summary["log_damage_count"] >= 1 and summary["log_damage"]
    assert summary["ticks"] <= TICKS  # never longer than the run the log holds


@pytest.mark.parametrize("name", DAMAGES)
def test_replay_of_a_damaged_log_blames_the_log_not_the_firmware(
    name: str, lines: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    damaged, _line, _tick = DAMAGES[name](lines)
    log = _write(tmp_path / "bus.log", damaged)
    assert main(["replay", str(log), "--bus", "inprocess",
                 "--controller", "flc-vzlc"]) == EXIT_LOG_DAMAGED
    err = capsys.readouterr().err
    assert len([row for row in err.splitlines() if row.strip()]) == 1, err
    assert "damaged log" in err and "compared only what it vouches for" in err


@pytest.mark.slow
@pytest.mark.parametrize("name", FOUR_WHEEL_DAMAGES)
def test_decode_of_a_damaged_four_wheel_log_says_where_and_exits_3(
    name: str, four_wheel_lines: list[str], tmp_path: Path
) -> None:
    damage, stops = FOUR_WHEEL_DAMAGES[name]
    damaged, line, tick = damage(four_wheel_lines)
    message, found = _decode_damaged(damaged, tmp_path)
    # Where: within a truth cycle of the damage (10 ticks, 32 lines of the four-wheel car's);
    # a lost truth frame is named at its tick's first truth frame, up to 5 lines before it.
    assert line - 6 <= int(found[1]) <= line + 40, message
    assert abs(float(found[2]) - tick / 1000) <= 0.0105, message
    summary = json.loads((tmp_path / "decoded" / "summary.json").read_text())
    assert summary["vehicle"] == "four-wheel"
    assert summary["log_intact"] is False
    assert summary["log_damage_count"] >= 1 and summary["log_damage"]
    assert summary["ticks"] <= TICKS  # never longer than the run the log holds
    trace = read_trace_csv(tmp_path / "decoded" / "trace.csv", FOUR_WHEEL_TRACE_DTYPE)
    if stops:  # the trace stops before the first gap in the wheel speeds, and says so
        # (16 lost ticks only SimTime shows: from the last truth frame before them on)
        assert tick / 1000 - 0.0105 <= summary["trace_stops_at_s"] <= tick / 1000
        assert len(trace) == round(summary["trace_stops_at_s"] * 1000) <= tick
        assert "before the first gap in the WheelSpeeds4W frames" in message
    else:
        assert summary["trace_stops_at_s"] is None
        assert len(trace) >= tick  # every tick up to the damage (and on, where there are)


@pytest.mark.parametrize("name", FOUR_WHEEL_DAMAGES)
def test_replay_of_a_damaged_four_wheel_log_blames_the_log_not_the_firmware(
    name: str, four_wheel_lines: list[str], tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    damage, _stops = FOUR_WHEEL_DAMAGES[name]
    damaged, _line, _tick = damage(four_wheel_lines)
    log = _write(tmp_path / "bus.log", damaged)
    assert main(["replay", str(log), "--bus", "inprocess", "--controller", "flc-vzlc",
                 "--vehicle", "four-wheel", "--slip-target", "adaptive"]) == EXIT_LOG_DAMAGED
    err = capsys.readouterr().err
    assert len([row for row in err.splitlines() if row.strip()]) == 1, err
    assert "damaged log" in err and "compared only what it vouches for" in err


def test_a_four_wheel_firmware_difference_is_told_apart_from_damage(
    four_wheel_lines: list[str], tmp_path: Path, capsys: pytest.CaptureFixture[str],
) -> None:
    """A command changed before a damage in the ECU's input: the firmware differs (exit 1)."""
    i = line_of(four_wheel_lines, CMD4_ID, 42)
    data = bytes.fromhex(four_wheel_lines[i].split("#")[1].split()[0])
    rx = CODEC.decode(CODEC.frame_id("BrakeTorqueCmd4W"), data)
    signals = {k: v for k, v in rx.signals.items() if k != "BrakeTorqueCmd4W" + "_CRC"}
    signals["TorqueFL"] = float(signals["TorqueFL"]) + 1.0
    new = CODEC.encode("BrakeTorqueCmd4W", signals).hex().upper()
    changed = [*four_wheel_lines[:i], f"{four_wheel_lines[i].split('#')[0]}#{new} R\n",
               *four_wheel_lines[i + 1:]]
    damaged, _line, _tick = FOUR_WHEEL_DAMAGES["block of 7 ticks deleted"][0](changed)
    log = _write(tmp_path / "bus.log", damaged)
    assert main(["replay", str(log), "--bus", "inprocess", "--controller", "flc-vzlc",
                 "--vehicle", "four-wheel", "--slip-target", "adaptive"]) == 1
    assert "first difference at command 42" in capsys.readouterr().out


def test_a_trace_from_a_flipped_sim_time_is_no_longer_than_the_log(lines: list[str]) -> None:
    """The issue's case: one flipped bit once made an 8390 s, 588 MB trace."""
    damaged, _line, _tick = DAMAGES["SimTime bit 23 flipped (8389 s)"](lines)
    log_frames = [frame for frame in _frames(damaged)]
    decoded = decode_log(log_frames)
    assert len(decoded.trace) == TICKS + 1
    assert decoded.stats.audit.row_limit is None  # a truth frame's damage costs only its cells


def _frames(lines: list[str]) -> list[tuple[float, Frame]]:
    frames = []
    for line in lines:
        stamp, _channel, frame = line.split()[:3]
        frame_id, data = frame.split("#")
        frames.append((float(stamp[1:-1]), Frame(int(frame_id, 16), bytes.fromhex(data))))
    return frames


def test_an_intact_log_is_intact_in_every_format(run_dir: Path, tmp_path: Path) -> None:
    decoded = {}
    for suffix in (".log", ".asc", ".blf"):
        path = tmp_path / f"bus{suffix}"
        with can.Logger(str(path)) as writer:
            for stamp, frame in _frames((run_dir / "bus.log").read_text().splitlines()):
                message = frame.to_message()
                message.timestamp, message.channel = stamp, "vcan0"
                writer.on_message_received(message)
        decoded[suffix] = decode_log(read_log_records(path))
        assert decoded[suffix].stats.audit.intact, decoded[suffix].stats.audit.findings
        assert main(["replay", str(path), "--bus", "inprocess",
                     "--controller", "flc-vzlc"]) == 0
    assert len(decoded[".log"].trace) == TICKS + 1
    for suffix in (".asc", ".blf"):
        assert decoded[suffix].trace.tobytes() == decoded[".log"].trace.tobytes(), suffix


def test_the_strict_reader_reads_what_python_can_reads(run_dir: Path, tmp_path: Path) -> None:
    extra = ["(1.000000) vcan0 1F334455#R\n",            # remote frame: skipped by both
             "(1.000001) vcan0 20000080#0000000000000000\n",  # error frame: skipped by both
             "(1.000002) vcan0 123##1AABBCC R\n",          # CAN FD
             "(1.000003) vcan0 7FF# T\n"]                  # no data, transmitted
    log = _write(tmp_path / "bus.log", (run_dir / "bus.log").read_text().splitlines(True) + extra)
    ours = [(r.timestamp_s, r.frame) for r in read_candump_log(log)]
    theirs = [(m.timestamp, Frame.from_message(m)) for m in can.LogReader(str(log))
              if not (m.is_error_frame or m.is_remote_frame)]
    assert ours == theirs


# ----- firmware differences stay apart from log damage ---------------------------------------

def _with_changed_command(lines: list[str], tick: int) -> list[str]:
    """The log with the command of ``tick`` 1 N·m higher, validly encoded (a real regression)."""
    i = line_of(lines, CMD_ID, tick)
    data = bytes.fromhex(lines[i].split("#")[1].split()[0])
    rx = CODEC.decode(CODEC.frame_id("BrakeTorqueCmd"), data)
    signals = {k: v for k, v in rx.signals.items() if k != "BrakeTorqueCmd" + "_CRC"}
    signals["TorqueRequest"] = (
        float(signals["TorqueRequest"]) + 1.0)
    new = CODEC.encode("BrakeTorqueCmd", signals).hex().upper()
    return [*lines[:i], f"{lines[i].split('#')[0]}#{new} R\n", *lines[i + 1:]]


@pytest.mark.parametrize("changed_tick, expected", [
    (42, 1),                     # before the damage: the firmware differs, whatever comes later
    (450, EXIT_LOG_DAMAGED),     # past the damage: not compared, so only the damage is said
])
def test_a_firmware_difference_is_told_apart_from_damage(
    changed_tick: int, expected: int, lines: list[str], tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:
    damaged, _line, _tick = DAMAGES["block of 7 ticks deleted"](_with_changed_command(
        lines, changed_tick))
    log = _write(tmp_path / "bus.log", damaged)
    assert main(["replay", str(log), "--bus", "inprocess", "--controller", "flc-vzlc"]) == expected
    out = capsys.readouterr().out
    assert ("first difference at command 42" in out) == (expected == 1)


def test_replay_compares_the_ticks_before_the_first_input_damage(lines: list[str]) -> None:
    damaged, _line, tick = DAMAGES["WheelSpeed line deleted"](lines)
    from abs_bench.logs.candump import LogRecord

    records = [LogRecord(stamp, frame, i + 1) for i, (stamp, frame) in enumerate(_frames(damaged))]
    decoded = decode_log(records)
    vouched = vouched_recording(records, decoded)
    assert vouched.limit_row == tick
    assert sorted(vouched.recorded_by_row) == list(range(tick))
    replayed = replay_inprocess(vouched.recording, make_ecu_app("flc-vzlc", 0.001))
    assert compare_rows(vouched.recorded_by_row, replayed, 0.001) is None


# ----- files that are no log -----------------------------------------------------------------

def _blf(run_dir: Path, tmp_path: Path) -> bytes:
    path = tmp_path / "whole.blf"
    with can.Logger(str(path)) as writer:
        for stamp, frame in _frames((run_dir / "bus.log").read_text().splitlines()):
            message = frame.to_message()
            message.timestamp, message.channel = stamp, "vcan0"
            writer.on_message_received(message)
    return path.read_bytes()


NOT_LOGS: dict[str, tuple[str, Callable[[bytes], bytes]]] = {
    "empty .log": (".log", lambda _blf: b""),
    "empty .blf": (".blf", lambda _blf: b""),
    "empty .asc": (".asc", lambda _blf: b""),
    "binary named .log": (".log", lambda _blf: bytes(range(256)) * 40),
    "binary named .blf": (".blf", lambda _blf: bytes(range(256)) * 40),
    "binary named .asc": (".asc", lambda _blf: bytes(range(256)) * 40),
    "text that is no candump log": (".log", lambda _blf: b"hello\nworld\n" * 200),
    "one endless line": (".log", lambda _blf: b"x" * 100_000),
    "a BLF header only": (".blf", lambda blf: blf[:144]),
    "a BLF cut in half": (".blf", lambda blf: blf[:len(blf) // 2]),
    "a BLF with a damaged container": (
        ".blf", lambda blf: blf[:len(blf) // 2] + bytes(64) + blf[len(blf) // 2 + 64:]),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", NOT_LOGS)
@pytest.mark.parametrize("command", ["decode", "replay"])
def test_a_file_that_is_no_intact_log_is_one_line(
    command: str, name: str, run_dir: Path, tmp_path: Path
) -> None:
    suffix, content = NOT_LOGS[name]
    log = tmp_path / f"bus{suffix}"
    log.write_bytes(content(_blf(run_dir, tmp_path)))
    argv = [command, str(log)] + (["--bus", "inprocess", "--controller", "flc-vzlc"]
                                   if command == "replay" else ["--no-plots"])
    done = subprocess.run([sys.executable, "-m", "abs_bench.cli", *argv],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode in (2, EXIT_LOG_DAMAGED), done.stdout + done.stderr
    assert "Traceback" not in done.stderr
    assert len([row for row in done.stderr.splitlines() if row.strip()]) == 1, done.stderr


@pytest.mark.slow
@pytest.mark.parametrize("suffix", [".log", ".blf"])
def test_random_byte_damage_never_escapes_as_anything_but_one_error(
    suffix: str, run_dir: Path, tmp_path: Path
) -> None:
    """Seeded byte flips, cuts and splices: decode returns or raises BenchError, bounded."""
    original = (run_dir / "bus.log").read_bytes() if suffix == ".log" else _blf(run_dir, tmp_path)
    rng = random.Random(8)
    log = tmp_path / f"fuzz{suffix}"
    for _case in range(40):
        data = bytearray(original)
        for _ in range(rng.randint(1, 6)):
            kind = rng.choice(("flip", "cut", "splice"))
            at = rng.randrange(len(data))
            if kind == "flip":
                data[at] ^= 1 << rng.randrange(8)
            elif kind == "cut":
                del data[at:at + rng.randint(1, 200)]
            else:
                data[at:at] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 50)))
        log.write_bytes(bytes(data))
        try:
            decoded = decode_log(read_log_records(log))
        except BenchError:
            continue
        assert len(decoded.trace) <= TICKS + 1


# ----- a real bus log ------------------------------------------------------------------------

@pytest.mark.bus
def test_a_log_recorded_over_vcan0_is_intact_and_its_damage_is_found(car: Car,
                                                                     tmp_path: Path) -> None:
    from abs_bench.runs.buses import BusSpec
    from abs_bench.runs.controllers import ecu_spec
    from abs_bench.runs.orchestrate import run_over_bus

    spec = ecu_spec("flc-vzlc", vehicle=car.name)
    assert spec is not None
    run = run_over_bus(car.scenario(end_time_s=0.3), spec, BusSpec("socketcan", "vcan0"),
                       tmp_path, tmp_path / "bus.log")
    decoded = decode_log(read_log_records(run.log_path))
    assert decoded.vehicle == car.name
    assert decoded.stats.audit.intact, decoded.stats.audit.findings
    assert len(decoded.trace) == len(run.trace)
    ws_id = f"{CODEC.frame_id(car.tick_message):03X}#"
    bus_lines = run.log_path.read_text().splitlines(keepends=True)
    ws_lines = [i for i, line in enumerate(bus_lines) if ws_id in line]
    gap = bus_lines[:ws_lines[100]] + bus_lines[ws_lines[100] + 1:]
    damaged = decode_log(read_log_records(_write(tmp_path / "gap.log", gap)))
    assert damaged.stats.audit.row_limit == 100
    assert len(damaged.trace) == 100


@pytest.mark.slow
def test_a_stop_on_a_tick_of_the_truth_cycle_decodes_intact(tmp_path: Path) -> None:
    """The frames that end a run follow the same wheel-speed frames as the truth cycle's of the
    last tick when the car stops on a tick of that cycle (the four-wheel car on dry asphalt
    stops on one of its 10 ms cycle from some initial speeds: 30 m/s did with the firmware of
    stop 32, 28 and 25 m/s do with stop 33's): they are the run's end, not a second set. The
    test looks for such a speed, so that a firmware change that moves the stop by a tick does
    not take the case away."""
    wire = vehicle_description("four-wheel").wire
    clock_id = f"{CODEC.frame_id('PlantTruthVehicle'):03X}#"
    tick_id = f"{CODEC.frame_id(wire.message('wheel_speeds')):03X}#"

    def stops_on_the_cycle(speed: str) -> Path | None:
        out = tmp_path / f"stop-{speed}"
        assert main(["run", "--vehicle", "four-wheel", "--bus", "inprocess", "--quiet",
                     "--no-plots", "--speed", speed, "--out", str(out)]) == 0
        assert json.loads((out / "summary.json").read_text())["end_reason"] == "stopped"
        # The case: no wheel-speed frame between the last cycle's clock frame and the ending
        # one.
        lines = (out / "bus.log").read_text().splitlines()
        clocks = [i for i, line in enumerate(lines) if clock_id in line]
        return None if any(tick_id in line for line in lines[clocks[-2]:clocks[-1]]) else out

    found = next((out for speed in ("30", "28", "25", "29", "31", "27", "26", "32")
                  if (out := stops_on_the_cycle(speed)) is not None), None)
    assert found is not None, "no initial speed stopped the car on a tick of the truth cycle"
    out = found
    decoded = decode_log(read_log_records(out / "bus.log"))
    assert decoded.stats.audit.intact, decoded.stats.audit.findings
    assert main(["decode", str(out / "bus.log"), "--no-plots", "--out", str(tmp_path / "d")]) == 0
    assert json.loads((tmp_path / "d" / "summary.json").read_text())["end_reason"] == "stopped"
    assert main(["replay", str(out / "bus.log"), "--bus", "inprocess"]) == 0
