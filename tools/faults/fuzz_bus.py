"""Fuzzing over a real bus: ``cangen`` and structured frames into ``abs-ecu`` and ``abs-plant``.

Runs on a SocketCAN interface of its own (a fresh vcan, created and removed here; root and a
kernel with CAN, i.e. inside ``abs-bench sandbox``), with the bench's logger recording every
frame. Two phases:

* **the ECU**: ``abs-ecu`` alone, and batches of frames from ``cangen`` — random identifiers,
  lengths and bytes; random payloads on WheelSpeed's and DriverBrakeDemand's identifiers and
  wrong lengths there; extended-identifier, remote and mixed frames (``-m``, CAN FD among them,
  which the nodes' classic sockets never receive) — and of structured frames (valid E2E with
  any counter and values, bit flips; :class:`~abs_bench.faults.fuzz.FrameMaker`) sent from
  here. Each batch is followed by a quiet moment, so no receive buffer can overflow. Checks:
  the ECU is alive until stopped and exits 0, its standard error holds no traceback, it
  answered every standard WheelSpeed data frame in the log with exactly one BrakeTorqueCmd
  (counted in the log: it is the only sender), every command passes its checks and stays at or
  below the largest valid pedal demand the log shows before it, and the logger lost nothing.
* **the plant**: a lockstep run on snow (``abs-ecu`` and ``abs-plant``) while ``cangen`` floods
  BrakeTorqueCmd's identifier with random payloads, and random identifiers besides, for the
  first half of the run (a lockstep tick reads every frame that came before its command, so
  the second half leaves nothing unread). Checks: both nodes exit 0 without a traceback, and
  the plant's received, late and invalid commands add up to every standard BrakeTorqueCmd data
  frame in the log (the ECU's and the fuzzer's: every one counted).
"""

from __future__ import annotations

import json
import re
import select
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from abs_bench.errors import BenchError
from abs_bench.faults.fuzz import FrameMaker
from abs_bench.runs.buslogger import DEFAULT_BATCH_S, BusLogger
from abs_bench.runs.orchestrate import console_script
from abs_bench.runs.supervise import Supervisor
from abs_dbc import Frame, RxStatus, default_codec, e2e
from abs_dbc.bus import open_bus
from abs_dbc.rawcan import pack_frame
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario
from abs_plant.summary import write_summary_json

#: Frames per cangen batch. Batches of 2000 (``cangen -g 0``) left some WheelSpeed frames
#: unanswered in the sandbox under load (647 of 29254 in one 10^5 run, none in the logger's
#: log lost): the kernel dropped them at abs-ecu's socket, which counts no receive overflow.
#: At 500 a batch, every one was answered.
BATCH_FRAMES = 500
_QUIET_S = 0.3
_LINE = re.compile(r"^\(\S+\) \S+ ([0-9A-F]{3}|[0-9A-F]{8})#(R|[0-9A-F]*)")
#: A frame as ``cangen -v`` prints it: ``  vcan0  123#11.22.33`` (remote: ``123#R3``).
_VERBOSE = re.compile(r"^\s*\S+\s+([0-9A-F]{3}|[0-9A-F]{8})#((?:[0-9A-F]{2}\.?)*)\s*$")


@dataclass
class BusFuzzResult:
    """What the bus fuzz sent and found."""

    frames_sent: dict[str, int] = field(default_factory=dict)
    wheel_speed_frames: int = 0
    """WheelSpeed frames that name a tick (long enough to carry an E2E counter)."""
    commands: int = 0
    plant_command_frames: int = 0
    plant_counted: int = 0
    logger_dropped: int = 0
    failures: list[str] = field(default_factory=list)

    @property
    def total_sent(self) -> int:
        return sum(self.frames_sent.values())


def _standard_frames(log: Path) -> list[Frame]:
    """The standard-identifier data frames of a candump log (extended and remote left out)."""
    frames = []
    for line in log.read_text(encoding="ascii", errors="replace").splitlines():
        match = _LINE.match(line)
        if match is None or len(match.group(1)) != 3 or match.group(2) == "R":
            continue
        frames.append(Frame(int(match.group(1), 16), bytes.fromhex(match.group(2))))
    return frames


def _no_traceback(supervisor: Supervisor, name: str, result: BusFuzzResult) -> None:
    text = supervisor.children[name].stderr_path.read_text(errors="replace")
    if "Traceback" in text:
        result.failures.append(f"{name} printed a traceback: {text.strip().splitlines()[-1]}")


def _wait_quiet(logger: BusLogger, timeout_s: float = 30.0) -> None:
    """Until the logger has seen no frame for ``_QUIET_S`` (every node has answered)."""
    # The logger's thread must first have drained what was just sent (it wakes every 10 ms).
    time.sleep(5 * DEFAULT_BATCH_S)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() - logger.last_frame_s < _QUIET_S and time.monotonic() < deadline:
        time.sleep(0.05)


def _cangen(interface: str, count: int, *options: str) -> list[Frame]:
    """Run one cangen batch; returns the standard data frames it sent (from ``-v``)."""
    done = subprocess.run(["cangen", interface, "-g", "0", "-p", "10", "-n", str(count), "-v",
                           *options], capture_output=True, text=True, check=False, timeout=600)
    if done.returncode != 0:
        raise BenchError(f"cangen {' '.join(options)} failed: "
                         f"{(done.stderr or done.stdout).strip()}")
    sent = []
    for line in done.stdout.splitlines():
        match = _VERBOSE.match(line)
        if match is not None and len(match.group(1)) == 3:
            sent.append(Frame(int(match.group(1), 16),
                              bytes.fromhex(match.group(2).replace(".", ""))))
    return sent


#: The cangen batches of the ECU phase: (name, options).
CANGEN_MIXES = (
    ("random", ("-I", "r", "-L", "r", "-D", "r")),
    ("WheelSpeed random payload", ("-I", "100", "-L", "8", "-D", "r")),
    ("WheelSpeed random length", ("-I", "100", "-L", "r", "-D", "r")),
    ("DriverBrakeDemand random payload", ("-I", "110", "-L", "4", "-D", "r")),
    ("extended", ("-e", "-I", "r", "-L", "r")),
    ("remote", ("-R", "-I", "100")),
    ("mixed, FD included", ("-m",)),
)


def _await_answer(raw: socket.socket, supervisor: Supervisor, timeout_s: float = 60.0) -> None:
    """Send valid WheelSpeed frames until the ECU answers one: it is up and reading."""
    codec = default_codec()
    ws = codec.message("WheelSpeed")
    cmd_id = codec.frame_id("BrakeTorqueCmd")
    deadline = time.monotonic() + timeout_s
    counter = 0
    while time.monotonic() < deadline:
        supervisor.check_alive("abs-ecu")
        frame = ws.frame(WheelSpeed_Counter=counter, WheelAngularSpeed=90.0, VehicleSpeed=30.0)
        raw.send(pack_frame(frame))
        counter = (counter + 1) % 16
        # Its hello frames keep coming: wait a fixed time for the answer, not for quiet.
        answer_by = time.monotonic() + 0.2
        while (left := answer_by - time.monotonic()) > 0:
            if not select.select([raw], [], [], left)[0]:
                break
            if int.from_bytes(raw.recv(16)[:4], "little") == cmd_id:
                return
    raise BenchError(f"abs-ecu did not answer a WheelSpeed frame within {timeout_s:g} s")


def fuzz_ecu_on_bus(interface: str, frames: int, out_dir: Path, seed: int,
                    say: Callable[[str], None]) -> BusFuzzResult:
    """The ECU phase (module docstring): about ``frames`` frames in all."""
    codec = default_codec()
    ws_id, pedal = codec.frame_id("WheelSpeed"), codec.message("DriverBrakeDemand")
    cmd = codec.message("BrakeTorqueCmd")
    result = BusFuzzResult()
    log_path = out_dir / "fuzz-ecu.log"
    mixes = [*CANGEN_MIXES, ("structured", ())]
    per_mix = max(1, frames // len(mixes))
    maker = FrameMaker(seed)
    out_dir = out_dir / "ecu"
    # Commands the fuzzer itself sent (cangen's random identifiers hit 0x0A0 too): the log's
    # other commands are the ECU's.
    foreign_commands: dict[bytes, int] = {}
    with Supervisor(out_dir) as supervisor, \
            socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as raw:
        raw.bind((interface,))
        # No watchdog status frames in the pauses between batches (they would never be quiet).
        supervisor.start("abs-ecu", [console_script("abs-ecu"), "--interface", "socketcan",
                                     "--channel", interface, "--partner-timeout-s", "0",
                                     "--watchdog-ms", "600000"])
        # Before the log opens: frames sent while the ECU starts up never reach it.
        _await_answer(raw, supervisor)
        with open_bus("socketcan", interface) as bus, BusLogger(
                bus, log_path, channel=interface, wheel_speed_id=ws_id) as logger:
            for name, options in mixes:
                left = per_mix
                while left > 0:
                    batch = min(BATCH_FRAMES, left)
                    sent = (_cangen(interface, batch, *options) if options
                            else list(maker.frames(batch, structured_share=1.0)))
                    for frame in sent:
                        if not options:
                            raw.send(pack_frame(frame))
                        if frame.arbitration_id == cmd.frame_id:
                            foreign_commands[frame.data] = foreign_commands.get(frame.data, 0) + 1
                    left -= batch
                    _wait_quiet(logger)
                    supervisor.check_alive("abs-ecu")
                result.frames_sent[name] = per_mix
                say(f"ECU: {name}: {per_mix} frames")
            code = supervisor.stop("abs-ecu")
            if code != 0:
                result.failures.append(f"abs-ecu exited with status {code} when stopped")
            _no_traceback(supervisor, "abs-ecu", result)
            logger.stop()
            result.logger_dropped = logger.dropped
    log = _standard_frames(log_path)
    demand_max = 0.0
    torque_max = cmd.spec.signals["TorqueRequest"].maximum
    for frame in log:
        if frame.arbitration_id == ws_id:
            # Only a frame long enough to carry a counter names a tick the ECU answers.
            result.wheel_speed_frames += e2e.counter_of(frame.data) is not None
        elif frame.arbitration_id == pedal.frame_id:
            status, _c, values = pedal.decode(frame.data)
            if status is RxStatus.OK and values is not None:
                demand_max = max(demand_max, float(values.PedalTorqueDemand))
        elif frame.arbitration_id == cmd.frame_id:
            if foreign_commands.get(frame.data, 0) > 0:
                foreign_commands[frame.data] -= 1  # the fuzzer's, not the ECU's
                continue
            result.commands += 1
            status, _c, values = cmd.decode(frame.data)
            if status is not RxStatus.OK or values is None:
                result.failures.append(f"abs-ecu sent a command that fails its checks: {frame}")
            elif values.TorqueRequest > min(demand_max, torque_max) + 1e-9:
                result.failures.append(f"abs-ecu commanded {values.TorqueRequest} N·m above the "
                                       f"largest demand on the bus ({demand_max} N·m)")
    if result.commands != result.wheel_speed_frames:
        result.failures.append(f"abs-ecu sent {result.commands} commands for "
                               f"{result.wheel_speed_frames} WheelSpeed frames")
    if result.logger_dropped:
        result.failures.append(f"the logger lost {result.logger_dropped} frames")
    return result


def fuzz_plant_on_bus(interface: str, frames: int, out_dir: Path,
                      say: Callable[[str], None]) -> BusFuzzResult:
    """The plant phase (module docstring): up to ``frames`` frames during a lockstep run."""
    codec = default_codec()
    cmd_id = codec.frame_id("BrakeTorqueCmd")
    result = BusFuzzResult()
    out_dir = out_dir / "plant"
    out_dir.mkdir(parents=True, exist_ok=True)
    # A long stop (snow: about 7.7 s of its 10): the fuzzers stop at half the end time, well
    # before the car does, however late the logger sees the ticks.
    scenario = Scenario(end_time_s=10.0, road=SurfaceProfile.uniform("snow"))
    scenario_path = out_dir / "scenario.json"
    write_summary_json(scenario.to_mapping(), scenario_path)
    summary_path = out_dir / "summary.json"
    summary_path.unlink(missing_ok=True)
    log_path = out_dir / "fuzz-plant.log"
    bus_args = ["--interface", "socketcan", "--channel", interface]
    half = max(1, frames // 2)
    with open_bus("socketcan", interface) as bus, BusLogger(
            bus, log_path, channel=interface,
            wheel_speed_id=codec.frame_id("WheelSpeed")) as logger, \
            Supervisor(out_dir) as supervisor:
        supervisor.start("abs-ecu", [console_script("abs-ecu"), *bus_args,
                                     "--watchdog-ms", "10000"])
        supervisor.start("abs-plant", [console_script("abs-plant"), "--scenario",
                                       str(scenario_path), "--summary", str(summary_path),
                                       "--mode", "lockstep", *bus_args])
        supervisor.wait_until(lambda: logger.ticks > 0, 60.0, "the plant's first tick",
                              watch=["abs-plant", "abs-ecu"])
        fuzzers = {"cangen-commands": ("-I", "0A0", "-L", "4", "-D", "r"),
                   "cangen-random": ("-I", "r", "-L", "r", "-D", "r")}
        for name, options in fuzzers.items():
            supervisor.start(name, ["cangen", interface, "-g", "1", "-p", "10", "-n",
                                    str(half), "-v", *options])
        # The first half of the run only: the second half leaves nothing unread. A plant that
        # ends first is no crash here (its exit status is judged below); frames it could not
        # read then show as uncounted.
        supervisor.wait_until(
            lambda: logger.ticks >= scenario.end_tick // 2 or all(
                supervisor.children[n].returncode is not None for n in fuzzers)
            or supervisor.children["abs-plant"].returncode is not None,
            600.0, "the first half of the run", watch=["abs-ecu"])
        for name in fuzzers:
            supervisor.stop(name)
        code = supervisor.wait_exit("abs-plant", 600.0, watch=["abs-ecu"])
        if code != 0:
            result.failures.append(f"abs-plant exited with status {code}")
        _wait_quiet(logger)
        if supervisor.stop("abs-ecu") not in (0, -15):
            result.failures.append("abs-ecu did not exit cleanly when stopped")
        for name in ("abs-plant", "abs-ecu"):
            _no_traceback(supervisor, name, result)
        logger.stop()
        result.logger_dropped = logger.dropped
    summary = json.loads(summary_path.read_text(encoding="utf-8"))
    log = _standard_frames(log_path)
    result.plant_command_frames = sum(frame.arbitration_id == cmd_id for frame in log)
    ticks = int(summary.get("ticks") or 0)
    for name, label in (("cangen-commands", "BrakeTorqueCmd random payload"),
                        ("cangen-random", "random")):
        printed = (out_dir / f"{name}.stdout").read_text(errors="replace").splitlines()
        result.frames_sent[label] = sum(_VERBOSE.match(line) is not None for line in printed)
    say(f"plant: {sum(result.frames_sent.values())} frames during a {ticks}-tick lockstep run")
    result.plant_counted = sum(int(summary.get(key) or 0) for key in (
        "received_commands", "late_commands", "invalid_commands"))
    if result.plant_counted != result.plant_command_frames:
        result.failures.append(
            f"abs-plant counted {result.plant_counted} commands (received + late + invalid) for "
            f"{result.plant_command_frames} BrakeTorqueCmd frames on the bus")
    if result.logger_dropped:
        result.failures.append(f"the logger lost {result.logger_dropped} frames")
    return result


def fresh_vcan() -> str:
    """A new vcan interface, up (removed by :func:`remove_interface`)."""
    for index in range(100):
        name = f"fz{index}"
        if not Path(f"/sys/class/net/{name}").exists():
            # MTU 72: CAN FD frames may be sent (cangen -m); the nodes' sockets are classic.
            for argv in (["ip", "link", "add", "dev", name, "type", "vcan"],
                         ["ip", "link", "set", name, "mtu", "72"],
                         ["ip", "link", "set", "up", name]):
                done = subprocess.run(argv, capture_output=True, text=True, check=False)
                if done.returncode != 0:
                    raise BenchError(f"{' '.join(argv)} failed: {done.stderr.strip()} (the bus "
                                     "fuzz needs root and vcan: run it inside abs-bench "
                                     "sandbox)")
            return name
    raise BenchError("Expected a free fz<N> interface name, but fz0…fz99 are all taken.")


def remove_interface(name: str) -> None:
    subprocess.run(["ip", "link", "del", name], capture_output=True, check=False)


def fuzz_on_bus(frames: int, out_dir: Path, seed: int = 0,
                say: Callable[[str], None] = lambda _line: None) -> BusFuzzResult:
    """Both phases on a fresh vcan: ``frames`` into the ECU, a tenth as many into the plant."""
    out_dir.mkdir(parents=True, exist_ok=True)
    interface = fresh_vcan()
    try:
        ecu = fuzz_ecu_on_bus(interface, frames, out_dir, seed, say)
        plant = fuzz_plant_on_bus(interface, max(200, frames // 10), out_dir, say)
    finally:
        remove_interface(interface)
    ecu.frames_sent.update({f"plant: {k}": v for k, v in plant.frames_sent.items()})
    ecu.plant_command_frames, ecu.plant_counted = plant.plant_command_frames, plant.plant_counted
    ecu.logger_dropped += plant.logger_dropped
    ecu.failures += plant.failures
    return ecu


if __name__ == "__main__":  # pragma: no cover - a manual entry point
    print(fuzz_on_bus(int(sys.argv[1]), Path(sys.argv[2]), say=print))
