"""``abs-bench replay LOG``: a firmware regression check against a recorded run.

Plays the plant's frames of LOG, in their recorded order, into a fresh ECU — an ``abs-ecu``
process on the bus (``--bus auto``, the default, as ``abs-bench run`` chooses it, or
``<interface>:<channel>``), or the ECU application in this process (``--bus inprocess``) — and
compares its BrakeTorqueCmd frames with the recorded ones, byte for byte, tick by tick. The log
is read as a stream, twice (:mod:`abs_bench.logs.replay`): memory stays a few bytes a tick, and
a log that is not the bench's is refused after its first frames.

Exit status: 0 when every compared command is identical and the log is intact; 1 when the
firmware answers a tick differently (the first difference: tick, time, both commands); 3 when
the log is damaged (:mod:`abs_bench.logs.integrity`) and the part it vouches for matched; 2 bad
input. A damaged log is compared only as far as it vouches for the ECU's input: the plant's
frames up to the first lost, repeated or damaged WheelSpeed or DriverBrakeDemand frame, and of
those ticks only the ones whose recorded command is in the log once. The damage and what was
left out go to stderr in one line.

The ECU is the run's: the ``summary.json`` beside the log records every setting that determines
its commands (``controller``, ``ecu_settings``: every setting of the variant as it ran,
``slip_target``, ``rear_axle``, ``calibration_sha256``, and the tick in ``scenario``), and the
replay runs the ECU with them. A ``summary.json`` that is not a run's summary (not JSON, not an
object, no controller, a vehicle's that does not offer replay, another car's than the log's) is
refused in one line, and so is one that lacks a setting, or records a calibration other than
this build's (the firmware's data changed: record the run again). Without a summary, or to
replay with another ECU, give it as options: ``--controller`` with its settings (``--pid-kp``
…) and ``--slip-target``. ``--core`` picks the
firmware: the Python model (default), the C firmware on the host (``c``, SIL), or the C
firmware as a Cortex-M4 image under QEMU (``pil``: the log's WheelSpeed and DriverBrakeDemand
frames go to the target through its harness, and its AbsStatus frames are compared too, where
the log is intact). The harness carries the controller and ``flc-vzlc-fixed``'s zero only: a run
with other settings than the variant's own, or the adaptive slip target, is refused for it.

The log's frames say which car ran (:mod:`abs_bench.logs.buslog`); a four-wheel log is played
into a fresh four-wheel ECU (its summary records its rear axle and, with the hydraulic
modulator, its actuator; options give them otherwise: ``--vehicle``, ``--rear-axle``,
``--actuator``), and its command frames (BrakeTorqueCmd4W) are compared; its valve commands are
not compared yet, nor is it replayed on ``--core pil``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from abs_bench import sandbox
from abs_bench.errors import BenchError
from abs_bench.firmware import pil
from abs_bench.logs.buslog import (
    DecodedLog,
    authentic_records,
    existing_log,
    position_word,
    read_log_records,
    scan_log,
)
from abs_bench.logs.candump import LogRecord
from abs_bench.logs.integrity import EXIT_LOG_DAMAGED
from abs_bench.logs.replay import (
    CommandComparison,
    ComparedRows,
    Difference,
    compare_commands,
    compared_rows,
    plant_frames,
    play_inprocess,
    play_over_bus,
    statuses_with_commands,
)
from abs_bench.runs.buses import choose_bus
from abs_bench.runs.controllers import (
    CORES,
    NONE,
    calibration_sha256,
    controller_names,
    ecu_identity,
    ecu_spec,
    tick_us_of,
)
from abs_bench.runs.run_dir import check_inputs_outside
from abs_dbc import default_codec
from abs_dbc.errors import AbsDbcError
from abs_dbc.vehicles import DEFAULT_VEHICLE, VEHICLES, Capability, vehicle
from abs_ecu.channel_sets import ACTUATORS, REAR_AXLE_MODES
from abs_ecu.settings_cli import SettingsOptions
from abs_ecu.slip_target import FIXED, SLIP_TARGET_MODES
from abs_ecu.variants import settings_types
from abs_plant.output_paths import writable_directory

#: The controller variants' settings as options (``--pid-kp`` …), as ``abs-ecu`` has them.
_SETTINGS_OPTIONS = SettingsOptions(settings_types())
#: Largest summary.json read beside a log [bytes] (a run's is a few kB).
MAX_SUMMARY_BYTES = 1 << 20
#: What a run's summary must record for a replay to run its ECU.
RECORDED_KEYS = ("controller", "ecu_settings", "slip_target", "rear_axle",
                 "calibration_sha256")
#: flc-vzlc-fixed's zero, the one setting the PIL harness carries.
_PIL_SETTING = "z0_q15"


def _say(line: str) -> None:
    print(f"abs-bench replay: {line}", file=sys.stderr)


@dataclass(frozen=True)
class ReplayEcu:
    """The ECU a replay runs, and where it came from.

    Attributes
    ----------
    controller : str
    settings : dict of str to int
        The controller's settings, firmware integers (the summary's: all of them).
    slip_target : str or None
        None: the vehicle's default.
    tick_s : float or None [s]
        The run's tick, where the summary records it.
    vehicle : str
        The car the ECU is for.
    rear_axle : str or None
        As the four-wheel ECU ran it (None: the calibration's, or a car without a choice).
    actuator : str or None
        What the ECU commands (None: torques).
    """

    controller: str
    settings: dict[str, int]
    slip_target: str | None
    tick_s: float | None
    vehicle: str = DEFAULT_VEHICLE
    rear_axle: str | None = None
    actuator: str | None = None


def _read_summary(log_path: Path) -> dict[str, Any] | None:
    """The run's summary beside the log, None if there is none.

    Raises
    ------
    BenchError
        It cannot be read, or is not a run's summary.
    """
    path = log_path.parent / "summary.json"
    if not path.exists():
        return None
    what = f"{str(path)!r} (beside the log)"
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_SUMMARY_BYTES + 1)
    except OSError as err:
        raise BenchError(f"Cannot read {what}: {err.strerror or err}") from err
    if len(raw) > MAX_SUMMARY_BYTES:
        raise BenchError(f"Expected {what} to be a run's summary of at most "
                         f"{MAX_SUMMARY_BYTES} bytes, but it is larger.")
    try:
        summary = json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, ValueError, RecursionError) as err:
        raise BenchError(f"Expected {what} to be a run's summary (JSON), but it is not: "
                         f"{err}") from err
    if not isinstance(summary, dict) or not isinstance(summary.get("controller"), str):
        raise BenchError(f"Expected {what} to be the summary of an abs-bench run (an object "
                         "with its controller), but it is not; move it away, or give "
                         "--controller to replay with the ECU given")
    recorded = summary.get("vehicle", DEFAULT_VEHICLE)
    try:
        vehicle(str(recorded)).require(Capability.REPLAY, f"abs-bench replay of {what}")
    except AbsDbcError as err:
        raise BenchError(str(err)) from err
    return summary


def _recorded_tick_s(summary: dict[str, Any] | None) -> float | None:
    scenario = summary.get("scenario") if summary else None
    tick = scenario.get("control_tick_s") if isinstance(scenario, dict) else None
    if isinstance(tick, int | float) and not isinstance(tick, bool) and math.isfinite(tick) \
            and tick > 0:
        return float(tick)
    return None


def replay_ecu(log_path: Path, args: argparse.Namespace) -> ReplayEcu:
    """The ECU to replay the log into (module docstring).

    Raises
    ------
    BenchError
        A foreign or incomplete summary, another calibration, settings options without
        ``--controller``, or no summary and no ``--controller``.
    """
    summary = _read_summary(log_path)
    if args.controller is not None:
        if args.controller not in controller_names() or args.controller == NONE:
            raise BenchError(f"Expected --controller among "
                             f"{', '.join(n for n in controller_names() if n != NONE)}, but "
                             f"got {args.controller!r}.")
        settings = _SETTINGS_OPTIONS.overrides(args, args.controller)
        return ReplayEcu(args.controller, settings, args.slip_target, _recorded_tick_s(summary),
                         args.vehicle, args.rear_axle, args.actuator)
    given = [*(["--slip-target"] if args.slip_target is not None else []),
             *([f"--{name.replace('_', '-')}" for name in ("vehicle", "rear_axle", "actuator")
                if getattr(args, name) is not None]),
             *_SETTINGS_OPTIONS.given(args)]
    if given:
        raise BenchError(f"Expected --controller with {', '.join(given)} (they replace the "
                         "run's ECU), but it was not given.")
    if summary is None:
        raise BenchError(f"Expected the run's summary.json beside {str(log_path)!r} (it records "
                         f"the run's controller and settings), but there is none; {_HINT}.")
    return _recorded_ecu(summary, log_path)


#: How to replay a log whose summary cannot say its ECU.
_HINT = ("give the ECU as options (--controller NAME, its settings such as --pid-kp, "
         "--slip-target) to replay with it")


def _recorded_ecu(summary: dict[str, Any], log_path: Path) -> ReplayEcu:
    """The ECU a run's summary records, checked (:func:`replay_ecu`)."""
    missing = [key for key in RECORDED_KEYS if key not in summary]
    if missing:
        raise BenchError(f"Expected the summary.json beside {str(log_path)!r} to record the "
                         f"run's {', '.join(RECORDED_KEYS)}, but it lacks {', '.join(missing)} "
                         f"(a run of an older bench?); {_HINT}.")
    controller = summary["controller"]
    if controller == NONE:
        raise BenchError("Expected a closed-loop run, but the summary says it ran open loop "
                         "(controller none): there are no ECU commands to compare.")
    if controller not in controller_names():
        raise BenchError(f"Expected the summary's controller among "
                         f"{', '.join(n for n in controller_names() if n != NONE)}, but it is "
                         f"{controller!r}.")
    settings = summary["ecu_settings"]
    if not isinstance(settings, dict) or not all(
            isinstance(k, str) and isinstance(v, int) and not isinstance(v, bool)
            for k, v in settings.items()):
        raise BenchError(f"Expected the summary's ecu_settings as setting names and firmware "
                         f"integers, but got {settings!r}.")
    slip_target = summary["slip_target"]
    if slip_target not in SLIP_TARGET_MODES:
        raise BenchError(f"Expected the summary's slip_target among "
                         f"{', '.join(SLIP_TARGET_MODES)}, but got {slip_target!r}.")
    recorded = str(summary.get("vehicle", DEFAULT_VEHICLE))
    rear_axle = summary["rear_axle"]
    if recorded == DEFAULT_VEHICLE and rear_axle is not None:
        raise BenchError(f"Expected no rear_axle in a quarter car's summary, but got "
                         f"{rear_axle!r}.")
    if rear_axle is not None and rear_axle not in REAR_AXLE_MODES:
        raise BenchError(f"Expected the summary's rear_axle among "
                         f"{', '.join(REAR_AXLE_MODES)}, but got {rear_axle!r}.")
    scenario = summary.get("scenario")
    actuator = scenario.get("actuator") if isinstance(scenario, dict) else None
    if actuator is not None and actuator not in ACTUATORS:
        raise BenchError(f"Expected the summary's actuator among {', '.join(ACTUATORS)}, but "
                         f"got {actuator!r}.")
    here = calibration_sha256(recorded)
    if summary["calibration_sha256"] != here:
        raise BenchError(f"Expected the run's calibration to be this build's (sha256 "
                         f"{here[:12]}…), but the summary records "
                         f"{str(summary['calibration_sha256'])[:12]}…: the firmware's data "
                         "changed since the run; record it again, or give the ECU as options")
    return ReplayEcu(controller, dict(settings), slip_target, _recorded_tick_s(summary),
                     recorded, rear_axle, actuator)


def _check_vehicle(ecu: ReplayEcu, decoded: DecodedLog) -> None:
    """The ECU is for the car whose frames the log holds."""
    if ecu.vehicle != decoded.vehicle:
        raise BenchError(f"Expected a log of the {ecu.vehicle} vehicle (the ECU replayed "
                         f"into), but its frames are the {decoded.vehicle} vehicle's; give "
                         f"--vehicle {decoded.vehicle}.")
    try:
        vehicle(decoded.vehicle).require(Capability.REPLAY, "abs-bench replay")
    except AbsDbcError as err:
        raise BenchError(str(err)) from err


def _say_damage(log_path: Path, decoded: DecodedLog, rows: ComparedRows) -> None:
    """One line on stderr: where the log is damaged, and what was compared of it."""
    stats = decoded.stats
    first = stats.audit.first_finding(position_word(log_path), stats.time_at_row_s)
    until = ("" if rows.limit_row is None else
             f" before t = {stats.time_at_row_s(rows.limit_row):.3f} s")
    unanswered = (f" ({rows.unanswered_rows} ticks there without a recorded command)"
                  if rows.unanswered_rows else "")
    _say(f"damaged log: {first}; compared only what it vouches for: the {rows.compared} "
         f"recorded commands{until}{unanswered}")


def _check_options(args: argparse.Namespace, log_path: Path) -> None:
    """Refuse the options the chosen core or bus would ignore."""
    if args.tick_ms is not None and not (math.isfinite(args.tick_ms) and args.tick_ms > 0):
        raise BenchError(f"Expected --tick-ms > 0 and finite, but got {args.tick_ms:g}.")
    if args.core == "pil" and args.bus != "auto":
        raise BenchError(f"Expected no --bus with --core pil (the image under QEMU takes the "
                         f"frames through its harness), but got --bus {args.bus}.")
    if args.work_dir is not None and (args.core == "pil" or args.bus == "inprocess"):
        raise BenchError("Expected --work-dir only with an abs-ecu process on a bus (it holds "
                         "that process's output).")
    if args.work_dir is not None:
        check_inputs_outside(args.work_dir, [log_path], "--work-dir")
    if args.controller is None:
        return
    if args.vehicle is None:
        args.vehicle = DEFAULT_VEHICLE
    if args.vehicle == DEFAULT_VEHICLE and (args.rear_axle or args.actuator):
        raise BenchError("Expected --rear-axle and --actuator only with --vehicle four-wheel "
                         "(the quarter car has neither choice).")


def _do_replay(args: argparse.Namespace) -> int:
    log_path = existing_log(args.log)
    _check_options(args, log_path)
    ecu = replay_ecu(log_path, args)
    tick_s = args.tick_ms / 1000.0 if args.tick_ms else ecu.tick_s

    def records() -> Iterator[LogRecord]:
        return authentic_records(read_log_records(log_path))

    decoded = scan_log(records(), tick_s=tick_s)  # first pass: the checks, the recorded rows
    _check_vehicle(ecu, decoded)
    tick_s = decoded.stats.tick_s
    rows = compared_rows(decoded)
    if args.core == "pil":
        if ecu.vehicle != DEFAULT_VEHICLE:
            raise BenchError(f"Expected a quarter car's log for --core pil (replaying the "
                             f"{ecu.vehicle} car on the image is not offered yet; --core c "
                             "runs the same C firmware on the host).")
        return _replay_pil(log_path, decoded, rows, records, ecu, tick_s)
    spec = ecu_spec(ecu.controller, args.core, ecu.settings, slip_target=ecu.slip_target,
                    vehicle=ecu.vehicle, rear_axle=ecu.rear_axle, actuator=ecu.actuator)
    assert spec is not None
    choice = choose_bus(args.bus, _say)
    if choice.kind == "sandbox":
        return sandbox.rerun_inside(args.command_line,
                                    log=lambda line: print(line, file=sys.stderr))
    comparison = CommandComparison(rows.recorded, rows.rows, tick_s)
    frames = plant_frames(records(), rows.limit_position)  # second pass: played as it is read
    if choice.bus is None:
        played = play_inprocess(frames, spec.make_app(tick_s), comparison)
        where = "in-process EcuApp" if args.core == "python" else "in-process C firmware (SIL)"
    else:
        work = writable_directory(args.work_dir or log_path.parent / "replay", "--work-dir")
        played = play_over_bus(frames, spec, choice.bus, tick_s, work, comparison)
        where = f"abs-ecu on {choice.bus}"
    difference = comparison.difference()
    if ecu.vehicle != DEFAULT_VEHICLE:
        where = f"{where} for the {ecu.vehicle} car"
    print(f"replayed {played} plant frames into a fresh {where} ({ecu.controller}, tick "
          f"{tick_s * 1000:g} ms): compared {rows.compared} recorded commands with the "
          f"{comparison.replayed} replayed")
    return _verdict(log_path, decoded, rows, difference)


def _verdict(log_path: Path, decoded: DecodedLog, rows: ComparedRows,
             difference: Difference | None) -> int:
    """Print the outcome; the exit status (module docstring)."""
    intact = decoded.stats.audit.intact
    if not intact:
        _say_damage(log_path, decoded, rows)
    if difference is not None:
        print(difference.describe())
        return 1
    if not intact:
        print("identical where the log vouches for the run; the log is damaged (see stderr)")
        return EXIT_LOG_DAMAGED
    print("identical: every command matches the recording byte for byte")
    return 0


def _check_pil_carries(ecu: ReplayEcu) -> int | None:
    """The fixed zero the harness is given; refuses what it cannot carry (module docstring)."""
    if (ecu.slip_target or FIXED) != FIXED:
        raise BenchError(f"Expected the fixed slip target for --core pil (the harness carries "
                         f"no other), but the run's is {ecu.slip_target}.")
    own = ecu_identity(ecu.controller)["ecu_settings"]
    other = {k: v for k, v in ecu.settings.items() if k != _PIL_SETTING and own.get(k) != v}
    if other:
        raise BenchError(f"Expected {ecu.controller}'s own settings for --core pil (the harness "
                         f"carries the controller and flc-vzlc-fixed's zero only), but the run "
                         f"has {', '.join(f'{k}={v}' for k, v in sorted(other.items()))}.")
    return ecu.settings.get(_PIL_SETTING)


def _replay_pil(log_path: Path, decoded: DecodedLog, rows: ComparedRows,
                records: Callable[[], Iterator[LogRecord]], ecu: ReplayEcu,
                tick_s: float) -> int:
    """The recording's ECU input through the Cortex-M4 image; commands and AbsStatus compared.

    AbsStatus frames are compared only for an intact log: they are paired with the commands
    they follow, which a damaged log cannot vouch for.
    """
    z0_q15 = _check_pil_carries(ecu)
    if pil.pil_unavailable_reason() is not None:
        raise BenchError(f"Expected the PIL tools, but {pil.pil_unavailable_reason()}.")
    inputs = pil.ecu_input_events(plant_frames(records(), rows.limit_position))
    target, _run = pil.replay_frames(inputs, ecu.controller, tick_us_of(tick_s), z0_q15)
    cmd_id = default_codec().frame_id("BrakeTorqueCmd")
    comparison = CommandComparison(rows.recorded, rows.rows, tick_s)
    for frame in target:
        if frame.arbitration_id == cmd_id:
            comparison(frame)
    print(f"replayed {len(inputs)} ECU input frames into the Cortex-M4 image under QEMU "
          f"({ecu.controller}, tick {tick_s * 1000:g} ms): compared {rows.compared} recorded "
          f"commands with the {comparison.replayed} replayed")
    difference = comparison.difference()
    if difference is not None or not decoded.stats.audit.intact:
        return _verdict(log_path, decoded, rows, difference)
    recorded_status = statuses_with_commands(
        record.frame for record in records() if record.frame is not None)
    target_status = statuses_with_commands(target)
    status_difference = compare_commands(recorded_status, target_status, tick_s)
    if status_difference is not None:
        print("AbsStatus " + status_difference.describe().replace("command", "status frame"))
        return 1
    print(f"identical: every command and all {len(target_status)} AbsStatus frames match the "
          "recording byte for byte")
    return 0


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``replay`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "replay",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help=help_line,
    )
    parser.add_argument("log", metavar="LOG", help="bus log of a run (.log, .asc or .blf)")
    parser.add_argument("--bus", default="auto", metavar="BUS",
                        help="auto (default), inprocess, or <interface>:<channel>")
    parser.add_argument("--controller", metavar="NAME",
                        help="replay with this controller (and the settings options given) "
                             "instead of the run's, which summary.json beside the log records")
    parser.add_argument("--slip-target", choices=SLIP_TARGET_MODES, default=None,
                        help="with --controller: the ECU's slip target (default: the "
                             "vehicle's)")
    parser.add_argument("--vehicle", choices=tuple(VEHICLES), default=None,
                        help=f"with --controller: the car the ECU is for (default "
                             f"{DEFAULT_VEHICLE}; it must be the log's)")
    parser.add_argument("--rear-axle", choices=REAR_AXLE_MODES, default=None,
                        help="with --controller, a four-wheel ECU: its rear axle (default: the "
                             "calibration's)")
    parser.add_argument("--actuator", choices=ACTUATORS, default=None,
                        help="with --controller, a four-wheel ECU: what it commands (default "
                             "torque)")
    parser.add_argument("--tick-ms", type=float, metavar="MS",
                        help="control tick (default: the run's, else from the log's SimTime)")
    parser.add_argument("--core", choices=(*CORES, "pil"), default="python",
                        help="firmware: python (default), c (host SIL) or pil (Cortex-M4 image "
                        "under QEMU)")
    parser.add_argument("--work-dir", metavar="DIR",
                        help="over a bus: where abs-ecu's output goes (default: replay/ beside "
                             "the log)")
    _SETTINGS_OPTIONS.add_to(parser)
    parser.set_defaults(func=_do_replay)
