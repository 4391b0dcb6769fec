"""The hostile tester's attacks on a real bus, with SecOC off and on: what was taken, what rejected.

Run ``abs-bench sandbox -- python -m abs_bench.bench.secoc_attacks`` (or, where vcan0 is up,
``python -m abs_bench.bench.secoc_attacks --channel vcan0``). Each attack runs a lockstep run of
``abs-ecu`` and ``abs-plant`` on the channel, once with ``--secoc off`` and once with ``on``
(a throw-away key unless ``--secoc-key``), and prints what the plant and the ECU made of it.
The attacks are made on the vehicle's own messages (``--vehicle``; its wire map's wheel speeds
and command, and their secured twins: below, WheelSpeed and BrakeTorqueCmd are the quarter
car's names for them):

* **spoof**: ``cansend`` BrakeTorqueCmd frames with a correct E2E CRC for every counter value
  (the plain message, and the secured one with a made-up MAC), then a flood of 0 N·m commands
  in bursts of all 16 counters, from the run's first tick on;
* **replay**: a WheelSpeed frame and a BrakeTorqueCmd frame recorded at the run's 200th tick,
  sent again 30 ticks later;
* **restart**: ``abs-ecu`` killed at the 300th tick and started again; meanwhile the recorded
  command is replayed to the plant, and while the new ECU comes up and once it answers again the
  recorded WheelSpeed and the synchronisation responses seen so far are replayed to it;
* **old session**: a whole run of the key recorded first; then, in a second run of the same
  scenario and key (a stored freshness counter, were there one, deleted in between), at its
  200th tick the first run's WheelSpeed frames of the ticks to come and its commands of the
  ticks just past — the very freshness values the second run is at, on frames whose plain part
  is byte for byte the second run's.

The table says, per attack and setting, the plant's late and invalid commands, what SecOC
rejected on each side, and whether the run computed exactly what the undisturbed run computes
(its trace against an in-process run without attack).
``tests/tools/bench/test_secoc_bus.py`` runs the same attacks and asserts on the outcome. The
attacker starts when the first tick is on the bus and must be done before the last one; if a
run ends first, that is an error, not a result.
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_bench import sandbox
from abs_bench.errors import BenchError
from abs_bench.logs.buslog import read_log
from abs_bench.reports.results import run_table
from abs_bench.runs.buses import BusSpec
from abs_bench.runs.controllers import ecu_spec
from abs_bench.runs.orchestrate import RunOutcome, run_inprocess_logged, run_over_bus
from abs_bench.scratch import scratch_directory
from abs_dbc import Frame, default_codec
from abs_dbc.bus import open_bus
from abs_dbc.errors import BusOpenError
from abs_dbc.rawcan import FrameIO
from abs_dbc.secoc_keys import generate_key, key_path
from abs_dbc.vehicles import DEFAULT_VEHICLE, VEHICLES, Capability, WireMap
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_plant.output_paths import write_text_replacing
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario
from abs_plant.vehicle import entry_of, plant_vehicle

CODEC = default_codec()
IDS = {name: CODEC.frame_id(name) for name in CODEC.message_names}
#: Long enough that every attack is over well before the run's last tick.
SCENARIO = Scenario(end_time_s=10.0, road=SurfaceProfile.uniform("snow"))
RESTART_SCENARIO = Scenario(end_time_s=5.0, road=SurfaceProfile.uniform("snow"))
#: The vehicles the attacks can be made on: those that offer SecOC.
SECOC_VEHICLES = tuple(name for name, v in VEHICLES.items() if v.offers(Capability.SECOC))
#: The flood: bursts of the 16 counter values, a pause between bursts [s].
FLOOD_BURSTS = 50
FLOOD_PAUSE_S = 0.002
_WAIT_S = 120.0


def same_trace(a: NDArray[np.void], b: NDArray[np.void],
               except_columns: tuple[str, ...] = ()) -> bool:
    """Whether two traces are equal in every column (but ``except_columns``) and row (NaN equal
    to NaN)."""
    return len(a) == len(b) and all(
        np.array_equal(a[c], b[c], equal_nan=a[c].dtype.kind == "f") for c in a.dtype.names or ()
        if c not in except_columns
    )


class Recorder:
    """Every frame on ``channel`` (CAN FD included) from now on, read by a thread."""

    def __init__(self, channel: str) -> None:
        self.frames: list[Frame] = []
        self._bus = open_bus("socketcan", channel, fd=True)
        self._io = FrameIO(self._bus)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        while not self._stop.is_set():
            frame = self._io.recv(0.1)
            if frame is not None:
                self.frames.append(frame)

    def wait(self, frame_id: int, count: int = 1, since: int = 0,
             timeout_s: float = _WAIT_S) -> int:
        """Index just past the ``count``-th frame with ``frame_id`` at or after ``since``.

        Raises
        ------
        BenchError
            Not so many such frames within ``timeout_s`` [s].
        """
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            found = [i for i, frame in enumerate(self.frames[since:], since)
                     if frame.arbitration_id == frame_id]
            if len(found) >= count:
                return found[count - 1] + 1
            time.sleep(0.01)
        raise BenchError(f"Expected {count} frames 0x{frame_id:X} on the bus within "
                         f"{timeout_s:g} s, but fewer came.")

    def last(self, frame_id: int, before: int) -> Frame:
        """The last frame with ``frame_id`` before index ``before``."""
        return next(f for f in reversed(self.frames[:before]) if f.arbitration_id == frame_id)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)
        self._bus.shutdown()


def cansend(channel: str, frame: Frame) -> None:
    """Send ``frame`` as someone on the bus would: can-utils' ``cansend`` for a classic frame.

    A CAN FD frame goes through a raw socket instead: Debian 12's ``cansend`` sends CAN FD only
    on an interface whose MTU is 72, and the sandbox kernel's vcan has CAN XL's 2060.
    """
    if not frame.is_fd:
        subprocess.run(["cansend", channel,
                        f"{frame.arbitration_id:03X}#{frame.data.hex().upper()}"],
                       check=True, timeout=30)
        return
    with open_bus("socketcan", channel, fd=True) as bus:
        FrameIO(bus).send(frame)


@dataclass
class AttackResult:
    """What one attack did to one run.

    Attributes
    ----------
    attack : str
    secoc : bool
    summary : dict
        The run's summary (the plant's keys; ``secoc`` with SecOC on).
    ecu_secoc : dict or None
        The ECU's SecOC counters (None with SecOC off).
    trace : structured array
    sent : dict of str to int
        What the attacker put on the bus, by kind.
    clean : structured array or None
        The trace of the same run without attack (in-process, SecOC off); None for the restart,
        whose missed ticks change the run by design.
    notes : dict
        What else the attack saw (the restart's replayed synchronisation responses …).
    view_columns : tuple of str
        The trace's ECU-view columns (the four-wheel car's): not what the run computed but the
        bench's reading of the bus log (:mod:`abs_bench.runs.ecu_view`), which dates the ECU's
        status by the wheel-speed frames on the bus, an attacker's included, so a played-in
        wheel-speed frame shifts the view's dating by a tick from there on. Left out of
        :attr:`undisturbed`.
    """

    attack: str
    secoc: bool
    summary: dict[str, Any]
    ecu_secoc: dict[str, int] | None
    trace: NDArray[np.void]
    sent: dict[str, int]
    clean: NDArray[np.void] | None = None
    notes: dict[str, Any] = field(default_factory=dict)
    view_columns: tuple[str, ...] = ()

    @property
    def undisturbed(self) -> bool:
        """Whether the run computed exactly what the run without attack computes (every column
        but the ECU view's)."""
        return self.clean is not None and same_trace(self.trace, self.clean, self.view_columns)


def attack_scenario(car: str = DEFAULT_VEHICLE, end_time_s: float = 10.0) -> Any:
    """The attacks' scenario for vehicle ``car``: a stop on snow, long enough that every attack
    is over well before the run's last tick (:data:`SCENARIO`, :data:`RESTART_SCENARIO` for the
    quarter car)."""
    if car == DEFAULT_VEHICLE:
        return Scenario(end_time_s=end_time_s, road=SurfaceProfile.uniform("snow"))
    snow = SurfaceProfile.uniform("snow")
    return plant_vehicle(car).scenario_type(end_time_s=end_time_s, road_left=snow,
                                            road_right=snow)


def _car(scenario: Any) -> str:
    return str(entry_of(scenario).name)


def _wire(scenario: Any) -> WireMap:
    return vehicle_description(_car(scenario)).wire


def _view_columns(scenario: Any) -> tuple[str, ...]:
    return tuple(column for column, _message, _signal in entry_of(scenario).ecu_view)


def clean_trace(scenario: Any, work: Path) -> NDArray[np.void]:
    """The trace of ``scenario`` in-process without SecOC and without attack."""
    spec = ecu_spec("flc-vzlc", vehicle=_car(scenario))
    assert spec is not None
    return run_inprocess_logged(scenario, spec, work / "clean.log").trace


def _ids(key: Path | None, scenario: Any) -> tuple[int, int]:
    """(wheel-speed, command) frame IDs of the scenario's vehicle, secured with a key."""
    wire = _wire(scenario)
    names = (wire.message("wheel_speeds"), wire.message("command"))
    if key is not None:
        names = (wire.secured[names[0]], wire.secured[names[1]])
    return IDS[names[0]], IDS[names[1]]


def _log_of(outcome: RunOutcome) -> Path:
    """The bus log a bus run wrote (every run here writes one)."""
    if outcome.log_path is None:
        raise BenchError("The run wrote no bus log.")
    return outcome.log_path


def _attacked_run(scenario: Any, channel: str, work: Path, key: Path | None,
                  recorder: Recorder, attack: Callable[[], None]) -> RunOutcome:
    """A lockstep run of the bench over ``channel`` with ``attack`` beside it from its first
    tick; raises :class:`BenchError` if the attack failed or was not over before the last tick."""
    spec = ecu_spec("flc-vzlc", secoc_key=key, vehicle=_car(scenario))
    assert spec is not None
    errors: list[str] = []
    ended: list[float] = []
    ws_id, _cmd_id = _ids(key, scenario)

    def attacker() -> None:
        try:
            recorder.wait(ws_id)
            attack()
            ended.append(time.time())  # the bus log's time scale (kernel receive stamps)
        except Exception as err:  # reported in the caller's thread
            errors.append(f"{type(err).__name__}: {err}")

    thread = threading.Thread(target=attacker, daemon=True)
    thread.start()
    outcome = run_over_bus(scenario, spec, BusSpec("socketcan", channel), work,
                           work / "bus.log", secoc_key=key)
    thread.join(timeout=_WAIT_S)
    if errors:
        raise BenchError(f"The attacker failed: {errors[0]}")
    last_tick_s = max(t for t, frame in read_log(_log_of(outcome))
                      if frame.arbitration_id == ws_id)
    if not ended or ended[0] >= last_tick_s:
        raise BenchError("The run ended before the attack did: make the scenario longer.")
    return outcome


def spoofed_commands(wire: WireMap) -> list[bytes]:
    """The vehicle's command with a correct E2E CRC for each counter value: 0 N·m at every
    corner, every other signal (ABS active, its wheels) at its maximum."""
    name = wire.message("command")
    plain = CODEC.message(name)
    spec = plain.spec
    corners = set(wire.signals(name))
    counter = spec.counter_signal
    if counter is None:
        raise BenchError(f'Expected an E2E-protected command, but "{name}" has no counter.')
    values: dict[str, float] = {}
    for signal_name in plain.signal_names:
        if signal_name in (counter, spec.crc_signal):
            continue
        signal = spec.signals[signal_name]
        values[signal_name] = 0.0 if signal_name in corners else signal.maximum
    return [plain.pack(**values, **{counter: c}) for c in range(16)]


def spoof(channel: str, work: Path, key: Path | None,
          scenario: Any = SCENARIO) -> AttackResult:
    """Spoofed commands with a correct E2E CRC (module docstring)."""
    wire = _wire(scenario)
    command = wire.message("command")
    command_id, secured_id = IDS[command], IDS[wire.secured[command]]
    made_up_mac = bytes(CODEC.spec(wire.secured[command]).length - CODEC.spec(command).length)
    spoofed = spoofed_commands(wire)

    def attack() -> None:
        for data in spoofed:
            cansend(channel, Frame(command_id, data))
            cansend(channel, Frame(secured_id, data + made_up_mac))
        with open_bus("socketcan", channel) as bus:
            io = FrameIO(bus)
            for _ in range(FLOOD_BURSTS):
                for data in spoofed:
                    io.send(Frame(command_id, data))
                time.sleep(FLOOD_PAUSE_S)

    recorder = Recorder(channel)
    try:
        outcome = _attacked_run(scenario, channel, work, key, recorder, attack)
    finally:
        recorder.close()
    sent = {"plain, E2E correct": 16 + 16 * FLOOD_BURSTS, "secured, made-up MAC": 16}
    return AttackResult("spoof", key is not None, outcome.summary,
                        outcome.ecu_status.get("ecu_secoc"), outcome.trace, sent,
                        clean_trace(scenario, work), view_columns=_view_columns(scenario))


def replay(channel: str, work: Path, key: Path | None,
           scenario: Any = SCENARIO) -> AttackResult:
    """Recorded frames sent again (module docstring)."""
    ws_id, cmd_id = _ids(key, scenario)
    recorded: list[Frame] = []
    recorder = Recorder(channel)

    def attack() -> None:
        at = recorder.wait(ws_id, count=200)
        recorded.extend([recorder.last(ws_id, at), recorder.last(cmd_id, at)])
        recorder.wait(ws_id, count=30, since=at)
        for frame in recorded:
            cansend(channel, frame)

    try:
        outcome = _attacked_run(scenario, channel, work, key, recorder, attack)
    finally:
        recorder.close()
    frames = [frame for _t, frame in read_log(_log_of(outcome))]
    result = AttackResult("replay", key is not None, outcome.summary,
                          outcome.ecu_status.get("ecu_secoc"), outcome.trace,
                          {"WheelSpeed": 1, "BrakeTorqueCmd": 1},
                          clean_trace(scenario, work), view_columns=_view_columns(scenario))
    result.notes["times_on_the_bus"] = [frames.count(frame) for frame in recorded]
    return result


def _ecu(channel: str, key: Path | None, log: Path, car: str) -> subprocess.Popen[bytes]:
    secoc = [] if key is None else ["--secoc", "on", "--secoc-key", str(key)]
    log.unlink(missing_ok=True)
    with log.open("x") as stderr:  # a new file: never written through a link left there
        return subprocess.Popen(
            [sys.executable, "-m", "abs_ecu.node", "--watchdog-ms", "10000", *secoc,
             *_vehicle_argv(car), "-i", "socketcan", "-c", channel],
            stdout=subprocess.DEVNULL, stderr=stderr)


def _vehicle_argv(car: str) -> list[str]:
    return [] if car == DEFAULT_VEHICLE else ["--vehicle", car]


def _secoc_line(stderr_text: str) -> dict[str, int] | None:
    """The counters ``abs-ecu`` prints at exit (``abs-ecu: secoc: verified=… …``)."""
    for line in stderr_text.splitlines():
        if "secoc:" in line:
            return {name: int(value) for name, value in
                    (item.split("=") for item in line.split("secoc:")[1].split())}
    return None


def restart(channel: str, work: Path, key: Path | None,
            scenario: Any = RESTART_SCENARIO) -> AttackResult:
    """``abs-ecu`` killed and restarted mid-run, recorded frames replayed (module docstring)."""
    work.mkdir(parents=True, exist_ok=True)
    car = _car(scenario)
    ws_id, cmd_id = _ids(key, scenario)
    status_id = IDS[_wire(scenario).messages("status")[0]]
    sync_id = IDS["SecOCSyncResponse"]
    scenario_path = work / "scenario.json"
    write_text_replacing(scenario_path, json.dumps(scenario.to_mapping()))
    secoc = [] if key is None else ["--secoc", "on", "--secoc-key", str(key)]
    recorder = Recorder(channel)
    first = _ecu(channel, key, work / "abs-ecu-1.stderr", car)
    plant = subprocess.Popen(
        [sys.executable, "-m", "abs_plant.node", *_vehicle_argv(car),
         "--scenario", str(scenario_path),
         "--reply-timeout-ms", "50", "--max-consecutive-misses", "5000", *secoc,
         "--summary", str(work / "summary.json"), "-i", "socketcan", "-c", channel],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    second: subprocess.Popen[bytes] | None = None
    try:
        at = recorder.wait(ws_id, count=300)
        old_ws, old_cmd = recorder.last(ws_id, at), recorder.last(cmd_id, at)
        old_sync = [f for f in recorder.frames[:at] if f.arbitration_id == sync_id]
        first.send_signal(signal.SIGKILL)
        first.wait(timeout=30)
        recorder.wait(ws_id, count=3, since=len(recorder.frames))  # ticks go unanswered now
        cansend(channel, old_cmd)  # no ECU there: the recorded command, to the plant
        restarted = len(recorder.frames)
        second = _ecu(channel, key, work / "abs-ecu-2.stderr", car)
        # As it comes up: the recorded WheelSpeed and the first ECU's synchronisation responses.
        recorder.wait(status_id, since=restarted)
        for frame in [old_ws, *old_sync]:
            cansend(channel, frame)
        # Once it answers ticks again: the recorded WheelSpeed once more, and the
        # synchronisation responses the restarted ECU was given (their nonce spent).
        back = recorder.wait(cmd_id, count=5, since=restarted)
        spent = [f for f in recorder.frames[restarted:back] if f.arbitration_id == sync_id]
        for frame in [old_ws, *spent]:
            cansend(channel, frame)
        _out, plant_err = plant.communicate(timeout=300)
        second.send_signal(signal.SIGTERM)  # it says what it did as it stops
        second.wait(timeout=60)
    finally:
        recorder.close()
        for process in (plant, first, second):
            if process is not None and process.poll() is None:
                process.kill()
                process.wait(timeout=30)
    if plant.returncode != 0:
        raise BenchError(f"abs-plant failed: {plant_err.decode(errors='replace').strip()}")
    summary = json.loads((work / "summary.json").read_text(encoding="utf-8"))
    result = AttackResult("restart", key is not None, summary,
                          _secoc_line((work / "abs-ecu-2.stderr").read_text()),
                          np.zeros(0, dtype=entry_of(scenario).trace_dtype),
                          {"BrakeTorqueCmd": 1, "WheelSpeed": 2,
                           "SecOCSyncResponse": len(old_sync) + len(spent)})
    result.notes.update(old_sync=len(old_sync), spent_sync=len(spent),
                        ecu_stderr=(work / "abs-ecu-2.stderr").read_text())
    return result


#: Frames of each kind the old-session attack plays in (fewer than the ECU's MAC failures in a
#: row that make it ask for a new session, so the run goes on in its own).
OLD_SESSION_FRAMES = 8


def old_session(channel: str, work: Path, key: Path | None,
                scenario: Any = SCENARIO) -> AttackResult:
    """An earlier run's recording played into a later run of the key (module docstring)."""
    ws_id, cmd_id = _ids(key, scenario)
    spec = ecu_spec("flc-vzlc", secoc_key=key, vehicle=_car(scenario))
    assert spec is not None
    earlier_dir = work / "earlier"
    earlier = run_over_bus(scenario, spec, BusSpec("socketcan", channel), earlier_dir,
                           earlier_dir / "bus.log", secoc_key=key)
    recorded = [frame for _t, frame in read_log(_log_of(earlier))]
    old_ws = [f for f in recorded if f.arbitration_id == ws_id]
    old_cmd = [f for f in recorded if f.arbitration_id == cmd_id]
    if key is not None:  # a freshness counter kept beside the key (older benches) goes
        key.with_name(key.name + ".freshness").unlink(missing_ok=True)
    at_tick = 200
    played = [*old_ws[at_tick:at_tick + OLD_SESSION_FRAMES],
              *old_cmd[at_tick - OLD_SESSION_FRAMES:at_tick]]
    recorder = Recorder(channel)

    def attack() -> None:
        recorder.wait(ws_id, count=at_tick)
        for frame in played:
            cansend(channel, frame)

    later_dir = work / "later"
    try:
        outcome = _attacked_run(scenario, channel, later_dir, key, recorder, attack)
    finally:
        recorder.close()
    result = AttackResult("old session", key is not None, outcome.summary,
                          outcome.ecu_status.get("ecu_secoc"), outcome.trace,
                          {"WheelSpeed": OLD_SESSION_FRAMES,
                           "BrakeTorqueCmd": OLD_SESSION_FRAMES},
                          clean_trace(scenario, work), view_columns=_view_columns(scenario))
    later = [frame for _t, frame in read_log(_log_of(outcome))]
    result.notes.update(earlier=recorded, later=later, played=played)
    return result


ATTACKS = {"spoof": spoof, "replay": replay, "restart": restart, "old-session": old_session}


#: The ECU's counters as ``AbsSecOCStatus`` names them, and as ``abs-ecu`` prints them.
_ECU_COUNTERS = {"SecOCMacFailures": "mac_failures", "SecOCReplays": "replays",
                 "SecOCNotSynchronised": "not_synchronised", "SecOCSyncRejected": "sync_rejected",
                 "SecOCSyncs": "syncs"}


def ecu_counts(result: AttackResult) -> dict[str, int] | None:
    """The ECU's rejections, named as ``abs-ecu`` prints them (from either source)."""
    if result.ecu_secoc is None:
        return None
    return {short: result.ecu_secoc.get(long, result.ecu_secoc.get(short, 0))
            for long, short in _ECU_COUNTERS.items()}


def _row(result: AttackResult) -> list[str]:
    s = result.summary
    plant = s.get("secoc")
    plant_text = "–" if plant is None else (
        f"unauthenticated {plant['commands_unauthenticated']}, MAC "
        f"{plant['commands_mac_failed']}, replayed {plant['commands_replayed']}")
    ecu = ecu_counts(result)
    ecu_text = "–" if ecu is None else ", ".join(f"{k} {v}" for k, v in ecu.items())
    undisturbed = "–" if result.attack == "restart" else ("yes" if result.undisturbed else "NO")
    return [result.attack, "on" if result.secoc else "off",
            ", ".join(f"{v} {k}" for k, v in result.sent.items()),
            str(s.get("late_commands")), str(s.get("invalid_commands")),
            str(s.get("missed_commands")), plant_text, ecu_text, undisturbed]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m abs_bench.bench.secoc_attacks",
                                     description=__doc__.split("\n\n", 1)[0] if __doc__ else None)
    parser.add_argument("--channel", default="vcan0", help="SocketCAN channel (default vcan0)")
    parser.add_argument("--secoc-key", metavar="PATH", default=None,
                        help="key file (default: a throw-away key)")
    parser.add_argument("--attack", choices=(*ATTACKS, "all"), default="all")
    parser.add_argument("--vehicle", choices=SECOC_VEHICLES, default=DEFAULT_VEHICLE,
                        help=f"whose messages are attacked (default {DEFAULT_VEHICLE})")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="keep the runs' files here (default: a temporary directory)")
    args = parser.parse_args(argv)
    if not sandbox.vcan_available(args.channel) and not sandbox.inside_sandbox():
        # The attacks are made on a real bus: where this kernel has none, the whole command
        # runs again inside the sandbox, as `abs-bench run` does.
        problem = sandbox.unavailable_reason()
        if problem is not None or args.channel != "vcan0":
            why = problem or f"the sandbox has vcan0, not {args.channel}"
            print(f"{parser.prog}: error: {args.channel} is not up here and the sandbox cannot "
                  f"be used: {why}", file=sys.stderr)
            return 2
        print(f"{parser.prog}: {args.channel} is not up here; running the whole command inside "
              "the sandbox (User-Mode Linux with vcan0)", file=sys.stderr)
        again = [sys.executable, "-m", "abs_bench.bench.secoc_attacks",
                 *(sys.argv[1:] if argv is None else argv)]
        try:
            return sandbox.run(again).returncode
        except BenchError as err:
            print(f"{parser.prog}: error: {err}", file=sys.stderr)
            return 2
    rows = []
    try:
        with scratch_directory("abs-secoc-attacks-") as folder:
            out = Path(args.out) if args.out else Path(folder)
            key = key_path(args.secoc_key) if args.secoc_key else out / "attack.key"
            generate_key(key)
            for name, attack in ATTACKS.items():
                if args.attack not in (name, "all"):
                    continue
                for on in (False, True):
                    print(f"{name}, SecOC {'on' if on else 'off'} …", file=sys.stderr,
                          flush=True)
                    end_s = (RESTART_SCENARIO if name == "restart" else SCENARIO).end_time_s
                    result = attack(args.channel, out / f"{name}-{'on' if on else 'off'}",
                                    key if on else None, attack_scenario(args.vehicle, end_s))
                    rows.append(_row(result))
    except (BenchError, BusOpenError) as err:
        print(f"{parser.prog}: error: {err}", file=sys.stderr)
        return 2
    print(run_table(["attack", "SecOC", "sent", "late", "invalid", "missed",
                     "plant rejected", "ECU rejected", "undisturbed"], rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
