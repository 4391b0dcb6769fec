"""``abs-bench replay LOG``: a firmware regression check against a recorded run.

Plays the plant's frames of LOG, in their recorded order, into a fresh ECU — an ``abs-ecu``
process on the bus (``--bus auto``, the default, as ``abs-bench run`` chooses it, or
``<interface>:<channel>``), or the ECU application in this process (``--bus inprocess``) — and
compares its BrakeTorqueCmd frames with the recorded ones, byte for byte, tick by tick.

Exit status: 0 when every compared command is identical and the log is intact; 1 when the
firmware answers a tick differently (the first difference: tick, time, both commands); 3 when
the log is damaged (:mod:`abs_bench.logs.integrity`) and the part it vouches for matched. A
damaged log is compared only as far as it vouches for the ECU's input: the plant's frames up to
the first lost, repeated or damaged WheelSpeed or DriverBrakeDemand frame, and of those ticks
only the ones whose recorded command is in the log once. The damage and what was left out go
to stderr in one line.

The controller is the run's: ``--controller``, else the ``controller`` of the ``summary.json``
beside the log, else ``flc-vzlc``. ``--core`` picks the firmware: the Python model (default),
the C firmware on the host (``c``, SIL), or the C firmware as a Cortex-M4 image under QEMU
(``pil``: the log's WheelSpeed and DriverBrakeDemand frames go to the target through its
harness, and its AbsStatus frames are compared too, where the log is intact).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

from abs_bench import sandbox
from abs_bench.errors import BenchError
from abs_bench.firmware import pil
from abs_bench.logs.buslog import (
    DecodedLog,
    authentic_records,
    check_log_path,
    decode_log,
    position_word,
    read_log_records,
)
from abs_bench.logs.integrity import EXIT_LOG_DAMAGED
from abs_bench.logs.replay import (
    VouchedRecording,
    compare_commands,
    compare_rows,
    replay_inprocess,
    replay_over_bus,
    statuses_with_commands,
    vouched_recording,
)
from abs_bench.runs.buses import choose_bus
from abs_bench.runs.controllers import (
    CORES,
    DEFAULT_CONTROLLER,
    NONE,
    controller_names,
    ecu_spec,
    tick_us_of,
)
from abs_dbc import Frame, default_codec
from abs_plant.output_paths import writable_directory


def _controller_for(log_path: Path, given: str | None) -> str:
    if given is not None:
        return given
    summary = log_path.parent / "summary.json"
    try:
        recorded = json.loads(summary.read_text(encoding="utf-8")).get("controller")
    except (OSError, ValueError, AttributeError, RecursionError):
        recorded = None
    return recorded if isinstance(recorded, str) else DEFAULT_CONTROLLER


def _say_damage(log_path: Path, decoded: DecodedLog, vouched: VouchedRecording) -> None:
    """One line on stderr: where the log is damaged, and what was compared of it."""
    stats = decoded.stats
    first = stats.audit.first_finding(position_word(log_path), stats.time_at_row_s)
    until = ("" if vouched.limit_row is None else
             f" before t = {stats.time_at_row_s(vouched.limit_row):.3f} s")
    unanswered = (f" ({vouched.unanswered_rows} ticks there without a recorded command)"
                  if vouched.unanswered_rows else "")
    print(f"abs-bench replay: damaged log: {first}; compared only what it vouches for: the "
          f"{len(vouched.recorded_by_row)} recorded commands{until}{unanswered}",
          file=sys.stderr)


def _do_replay(args: argparse.Namespace) -> int:
    log_path = check_log_path(args.log)
    controller = _controller_for(log_path, args.controller)
    if controller not in controller_names() or controller == NONE:
        raise BenchError(f"Expected a controller among "
                         f"{', '.join(n for n in controller_names() if n != NONE)}, but got "
                         f"{controller!r}.")
    if args.tick_ms is not None and not (math.isfinite(args.tick_ms) and args.tick_ms > 0):
        raise BenchError(f"Expected --tick-ms > 0 and finite, but got {args.tick_ms:g}.")
    records = list(authentic_records(read_log_records(log_path)))
    decoded = decode_log(records, tick_s=args.tick_ms / 1000.0 if args.tick_ms else None)
    tick_s = decoded.stats.tick_s
    vouched = vouched_recording(records, decoded)
    if args.core == "pil":
        frames = [r.frame for r in records if r.frame is not None]
        return _replay_pil(log_path, decoded, vouched, frames, controller, tick_s)
    spec = ecu_spec(controller, args.core)
    assert spec is not None
    choice = choose_bus(args.bus,
                        lambda line: print(f"abs-bench replay: {line}", file=sys.stderr))
    if choice.kind == "sandbox":
        argv = [sys.executable, "-m", "abs_bench.cli", "replay", str(log_path.absolute()),
                "--controller", controller, "--core", args.core,
                "--tick-ms", repr(tick_s * 1000.0),
                "--bus", "socketcan:vcan0"]
        return sandbox.run(argv, log=lambda line: print(line, file=sys.stderr)).returncode
    if choice.bus is None:
        replayed = replay_inprocess(vouched.recording, spec.make_app(tick_s))
        where = "in-process EcuApp" if args.core == "python" else "in-process C firmware (SIL)"
    else:
        work = writable_directory(args.work_dir or log_path.parent / "replay", "--work-dir")
        replayed = replay_over_bus(vouched.recording, spec, choice.bus, tick_s, work)
        where = f"abs-ecu on {choice.bus}"
    difference = compare_rows(vouched.recorded_by_row, replayed, tick_s)
    print(f"replayed {len(vouched.recording.plant_frames)} plant frames into a fresh {where} "
          f"({controller}, tick {tick_s * 1000:g} ms): compared {len(vouched.recorded_by_row)} "
          f"recorded commands with the {len(replayed)} replayed")
    return _verdict(log_path, decoded, vouched, difference)


def _verdict(log_path: Path, decoded: DecodedLog, vouched: VouchedRecording,
             difference: Any) -> int:
    """Print the outcome; the exit status (module docstring)."""
    intact = decoded.stats.audit.intact
    if not intact:
        _say_damage(log_path, decoded, vouched)
    if difference is not None:
        print(difference.describe())
        return 1
    if not intact:
        print("identical where the log vouches for the run; the log is damaged (see stderr)")
        return EXIT_LOG_DAMAGED
    print("identical: every command matches the recording byte for byte")
    return 0


def _replay_pil(log_path: Path, decoded: DecodedLog, vouched: VouchedRecording,
                frames: list[Frame], controller: str, tick_s: float) -> int:
    """The recording's ECU input through the Cortex-M4 image; commands and AbsStatus compared.

    AbsStatus frames are compared only for an intact log: they are paired with the commands
    they follow, which a damaged log cannot vouch for.
    """
    if pil.pil_unavailable_reason() is not None:
        raise BenchError(f"Expected the PIL tools, but {pil.pil_unavailable_reason()}.")
    plant_frames = vouched.recording.plant_frames
    target, _run = pil.replay_frames(plant_frames, controller, tick_us_of(tick_s))
    cmd_id = default_codec().frame_id("BrakeTorqueCmd")
    replayed = [f for f in target if f.arbitration_id == cmd_id]
    print(f"replayed {len(pil.ecu_input_events(plant_frames))} ECU input frames into "
          f"the Cortex-M4 image under QEMU ({controller}, tick {tick_s * 1000:g} ms): "
          f"compared {len(vouched.recorded_by_row)} recorded commands with the "
          f"{len(replayed)} replayed")
    difference = compare_rows(vouched.recorded_by_row, replayed, tick_s)
    if difference is not None or not decoded.stats.audit.intact:
        return _verdict(log_path, decoded, vouched, difference)
    recorded_status = statuses_with_commands(frames)
    target_status = statuses_with_commands(target)
    status_difference = compare_commands(recorded_status, target_status, tick_s)
    if status_difference is not None:
        print("AbsStatus " + status_difference.describe().replace("command", "status frame"))
        return 1
    print(f"identical: every command and all {len(target_status)} AbsStatus frames match the "
          "recording byte for byte")
    return 0


def add_subparser(subparsers: Any) -> None:
    """Register ``replay`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "replay",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help="play a recorded log's plant frames into a fresh ECU and compare its commands",
    )
    parser.add_argument("log", metavar="LOG", help="bus log of a run (.log, .asc or .blf)")
    parser.add_argument("--bus", default="auto", metavar="BUS",
                        help="auto (default), inprocess, or <interface>:<channel>")
    parser.add_argument("--controller", metavar="NAME",
                        help="the run's controller (default: from summary.json beside the log)")
    parser.add_argument("--tick-ms", type=float, metavar="MS",
                        help="control tick (default: from the log's SimTime)")
    parser.add_argument("--core", choices=(*CORES, "pil"), default="python",
                        help="firmware: python (default), c (host SIL) or pil (Cortex-M4 image "
                        "under QEMU)")
    parser.add_argument("--work-dir", metavar="DIR",
                        help="where abs-ecu's output goes (default: replay/ beside the log)")
    parser.set_defaults(func=_do_replay)
