"""One braking run, in-process or as two node processes on a CAN bus, with its bus log.

:func:`run_over_bus` is what ``abs-bench run`` does on a real bus: it opens the bus itself and logs
every frame on it (:class:`~abs_bench.runs.buslogger.BusLogger`: batched socket reads on SocketCAN,
python-can's :class:`can.Notifier` and :class:`can.Logger` elsewhere), starts ``abs-ecu`` (unless
the run is open loop) and ``abs-plant`` as separate processes under a
:class:`~abs_bench.runs.supervise.Supervisor`, waits for the plant to finish its scenario, then
stops the ECU and closes the log. The scenario goes to the plant as a JSON file written from the
very :class:`~abs_plant.scenario.Scenario` object the caller holds, so both paths run the same
scenario. :func:`run_inprocess_logged` is the fast path: the same applications, no bus, and a log
written from the frames they exchange.

The logger is opened before either node starts, so it sees the first frame; after the plant has
exited it waits until the bus has been quiet for a moment, so the ECU's last replies are in the
log too. Before that, the bus must be quiet (no other node sending the contract's frames, see
:mod:`abs_bench.runs.bus_checks`), and a real-time run first makes a short real-time trial against a
real ``abs-ecu`` and is refused (unless forced) when the tick cannot hold it. What the ECU said
of itself (faults, final state) is read from the run's frames on both paths
(:class:`~abs_bench.runs.ecu_status.EcuStatusWatch`).

A scenario with faults runs on a hostile bus: in-process, the fault model sits in front of the
ECU; over a bus, :class:`~abs_bench.faults.link.FaultBus` puts each node on an interface of its
own with a gateway between, and a second log (``bus-ecu.log``) records the ECU's side of it.

With a SecOC key (``secoc_key``; the ECU's :class:`EcuSpec` must carry the same) both nodes run
their SecOC layers (:mod:`abs_dbc.secoc_nodes`): in-process the plant's layer is built here, on
a bus both processes get ``--secoc on --secoc-key`` and the logger opens the bus for CAN FD. The
ECU's SecOC counters (its last ``AbsSecOCStatus`` frame) go into ``ecu_status`` as
``ecu_secoc``. Faults compose with SecOC: a fault on WheelSpeed or BrakeTorqueCmd hits the
secured frame that carries it, and on a bus the gateway process carries such a run (the
secured WheelSpeed is a CAN FD frame).
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_bench.errors import BenchError
from abs_bench.faults.link import FaultBus
from abs_bench.logs.buslog import FrameLogWriter, read_log
from abs_bench.runs.bus_checks import RealtimeTrial, check_bus_is_ours, realtime_trial
from abs_bench.runs.buses import BusSpec
from abs_bench.runs.buslogger import BusLogger
from abs_bench.runs.ecu_status import EcuStatusWatch
from abs_bench.runs.ecu_view import EcuView
from abs_bench.runs.inprocess import EcuLike, run_inprocess
from abs_bench.runs.supervise import ProcessFailedError, Supervisor
from abs_dbc import Frame, default_codec
from abs_dbc.bus import open_bus
from abs_dbc.secoc_nodes import ECU_STATUS, PlantSecOC, ecu_status_summary
from abs_dbc.vehicles import Capability
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_link.fault_spec import FaultSpec
from abs_link.faults import unanswerable_windows
from abs_plant.summary import write_summary_json
from abs_plant.trace import read_trace_npy, write_trace_csv
from abs_plant.vehicle import entry_of

#: Any vehicle's scenario (:mod:`abs_plant.vehicle`).
AnyScenario = Any

#: Called with the number of control ticks done so far (drives a progress bar).
Progress = Callable[[int], None]

#: Time the bus must stay quiet after the plant has exited before the log is closed [s].
_QUIET_S = 0.15
_QUIET_MAX_S = 3.0
#: ``abs-plant``'s exit status for a run the bus was lost under (its outputs are written).
PLANT_EXIT_BUS_LOST = 4
#: ``abs-plant`` options of a run with faults: a tick whose command the gateway held or lost
#: waits this long (longer than any healthy answer, so the outcome does not depend on the
#: wall clock), and no number of unanswered ticks ends the run.
FAULTED_REPLY_TIMEOUT_MS = 100
FAULTED_PLANT_OPTIONS = ["--reply-timeout-ms", str(FAULTED_REPLY_TIMEOUT_MS),
                         "--max-consecutive-misses", "1000000000"]


class RealtimeRefusedError(BenchError, RuntimeError):
    """The bus round trip is too slow for a real-time run at the chosen tick."""


@dataclass(frozen=True)
class EcuSpec:
    """How to run one controller: as the ``abs-ecu`` process and as an in-process application.

    Attributes
    ----------
    name : str
        The controller's name on the command line.
    node_command : list of str
        The ECU process's command without bus and tick options, e.g. ``["abs-ecu",
        "--controller", "flc-vzlc"]``; a first word without "/" is one of the project's
        console commands, found next to this Python.
    make_app : callable
        Builds a fresh in-process ECU application for a control tick [s].
    secoc_key : Path or None
        The SecOC key file both the command and the application use; None: SecOC off.
    launch : callable or None
        Another ECU than the bench's (``--ecu-cmd``, :mod:`abs_bench.runs.ecu_under_test`): the
        process's command and environment for the bus the ECU is on, started as they are (none
        of ``abs-ecu``'s options added). None: ``node_command`` is ``abs-ecu``'s.
    external : bool
        An ECU already running on the run's bus (``--ecu external``): no process is started.
    live_image : bool
        The Cortex-M4 image under QEMU (``abs-pil-ecu``, ``--core pil`` or ``--ecu-cmd
        'abs-pil-ecu …'``): slower to start and to answer than ``abs-ecu``, so
        :func:`run_over_bus` gives the plant the waits of :mod:`abs_bench.runs.live_pil`.
    """

    name: str
    node_command: list[str]
    make_app: Callable[[float], EcuLike]
    secoc_key: Path | None = None
    launch: Callable[[BusSpec], tuple[list[str], dict[str, str]]] | None = None
    external: bool = False
    live_image: bool = False

    @property
    def is_bench_ecu(self) -> bool:
        """Whether this is the bench's own ``abs-ecu`` (which takes the bench's options)."""
        return self.launch is None and not self.external

    @property
    def process_name(self) -> str:
        """The supervised process's name (its output files are named after it)."""
        return "abs-ecu" if self.is_bench_ecu else "ecu"


@dataclass
class RunOutcome:
    """What a run left: trace, the plant's summary, and where the files are.

    Attributes
    ----------
    trace : structured array of TRACE_DTYPE
    summary : dict
        The plant's summary (bus runs: as the plant process wrote it).
    log_path : Path or None
        None when no log was written (a campaign's run counts the frames, and keeps none).
    frames_logged : int
    wall_s : float [s]
        Wall time of the run itself (without writing plots).
    ecu_status : dict
        :meth:`EcuStatusWatch.summary` (empty for an open-loop run, which has no ECU).
    warnings : list of str
        Things the user should know that did not invalidate the run.
    realtime_trial : RealtimeTrial or None
        The real-time trial a real-time run started with.
    ecu_log_path : Path or None
        A run with faults: the log of the ECU's side of the link.
    ecu_frames_logged : int
    logger_dropped : int
        Frames the loggers' receive buffers lost (the kernel says so; 0 in-process).
    fault_link : dict
        A run with faults: what carried them and what they did.
    """

    trace: NDArray[np.void]
    summary: dict[str, Any]
    log_path: Path | None
    frames_logged: int
    wall_s: float
    ecu_status: dict[str, Any] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    realtime_trial: RealtimeTrial | None = None
    ecu_log_path: Path | None = None
    ecu_frames_logged: int = 0
    logger_dropped: int = 0
    fault_link: dict[str, Any] = field(default_factory=dict)


#: The plant process's trace, handed to the bench (and removed once read).
PLANT_TRACE_NAME = "plant-trace.npy"
#: The ECU side's log of a run with faults, beside ``bus.log``.
ECU_LOG_STEM = "bus-ecu"
#: Channel name of the ECU side in an in-process run's ``bus-ecu.log``.
INPROCESS_ECU_CHANNEL = "vcan1"


def ecu_log_path_for(log_path: Path) -> Path:
    """``bus-ecu.<suffix>`` beside ``log_path``."""
    return log_path.with_name(f"{ECU_LOG_STEM}{log_path.suffix}")


def console_script(name: str) -> str:
    """The path of one of the project's console commands, next to this Python if possible."""
    beside = Path(sys.executable).parent / name
    if beside.is_file():
        return str(beside)
    found = shutil.which(name)
    if found is None:
        raise BenchError(f"Cannot find the {name} command (is the project installed?).")
    return found


def _check_secoc(ecu: EcuSpec | None, secoc_key: Path | None) -> None:
    if ecu is not None and ecu.secoc_key != secoc_key:
        raise BenchError(f"Expected the ECU and the plant to run with the same SecOC setting, "
                         f"but the ECU has {ecu.secoc_key} and the plant {secoc_key}.")


def _plant_secoc(scenario: AnyScenario, secoc_key: Path | None) -> PlantSecOC | None:
    """The in-process plant's SecOC layer, for a run of one freshness value per tick."""
    if secoc_key is None:
        return None
    return PlantSecOC.from_key_file(secoc_key, scenario.end_tick + 1,
                                    vehicle=entry_of(scenario).name)


def run_inprocess_logged(
    scenario: AnyScenario,
    ecu: EcuSpec | None,
    log_path: Path,
    *,
    open_loop_torque_nm: float | None = None,
    progress: Progress | None = None,
    watchdog_s: float | None = None,
    secoc_key: Path | None = None,
) -> RunOutcome:
    """The fast path, with a bus log written from the exchanged frames (simulated time stamps).

    With faults in the scenario, ``bus.log`` is the plant's side of the link and
    ``bus-ecu.log`` beside it the ECU's (:func:`ecu_log_path_for`).

    Parameters
    ----------
    scenario : a vehicle's scenario
    ecu : EcuSpec or None
        None for an open-loop run with ``open_loop_torque_nm``.
    log_path : Path
        ``.log``, ``.asc`` or ``.blf``.
    open_loop_torque_nm : float [N·m], optional
    progress : callable, optional
        Called with the tick count as the run goes.
    watchdog_s : float > 0 [s], optional
        With faults: the ECU's watchdog in simulated time (:class:`abs_link.faults.FaultyLink`).
    secoc_key : Path, optional
        SecOC on with this key file (module docstring).
    """
    _check_secoc(ecu, secoc_key)
    start = time.perf_counter()
    plant_secoc = _plant_secoc(scenario, secoc_key)
    app = None if ecu is None else ecu.make_app(scenario.control_tick_s)
    watch = EcuStatusWatch(scenario.control_tick_s, vehicle_description(entry_of(scenario).name))
    secoc_status_id = default_codec().frame_id(ECU_STATUS)
    secoc_status: list[Frame] = []

    def listen(t_s: float, frame: Frame, _sender: str) -> None:
        writer.write_frame(frame, t_s)
        watch.feed(frame)
        if frame.arbitration_id == secoc_status_id:
            secoc_status[:] = [frame]

    faulted = bool(scenario.faults) and ecu is not None
    ecu_log = ecu_log_path_for(log_path) if faulted else None
    with FrameLogWriter(log_path) as writer, contextlib.ExitStack() as stack:
        ecu_writer = (None if ecu_log is None else stack.enter_context(
            FrameLogWriter(ecu_log, channel=INPROCESS_ECU_CHANNEL)))
        result = run_inprocess(
            scenario, app, open_loop_torque_nm=open_loop_torque_nm, listener=listen,
            on_tick=None if progress is None else (lambda plant: progress(plant.tick)),
            ecu_listener=None if ecu_writer is None
            else (lambda t_s, frame, _s: ecu_writer.write_frame(frame, t_s)),
            watchdog_s=watchdog_s,
            secoc=plant_secoc,
        )
        count = writer.count
        ecu_count = 0 if ecu_writer is None else ecu_writer.count
    fault_link: dict[str, Any] = {}
    if result.link is not None:
        fault_link = {"via": "inprocess", "watchdog_s": watchdog_s,
                      **result.summary.get("fault_link", {})}
    ecu_status = watch.summary() if ecu is not None else {}
    if ecu is not None and secoc_key is not None:
        ecu_status["ecu_secoc"] = ecu_status_summary(secoc_status)
    return RunOutcome(result.trace, dict(result.summary), log_path, count,
                      time.perf_counter() - start, ecu_status=ecu_status,
                      ecu_log_path=ecu_log, ecu_frames_logged=ecu_count, fault_link=fault_link)


def _plant_timeout_s(scenario: AnyScenario, mode: str, faulted: bool = False) -> float:
    """Wall-clock deadline for the plant process: generous, yet a hang is caught."""
    ticks = int(scenario.end_tick)
    if mode == "realtime":
        return 30.0 + float(scenario.end_time_s) * 1.5
    if faulted:
        # Any tick may wait out the reply timeout (its command lost or held by a fault), and
        # the gateway process's hop is slow on a loaded host: no tick is a hang below that.
        return 30.0 + FAULTED_REPLY_TIMEOUT_MS / 1000.0 * ticks
    # Lockstep in the sandbox runs at roughly 0.3–1 ms per tick; allow 10 ms.
    return 30.0 + 0.01 * ticks


def run_over_bus(
    scenario: AnyScenario,
    ecu: EcuSpec | None,
    bus: BusSpec,
    out_dir: Path,
    log_path: Path,
    *,
    mode: str = "lockstep",
    open_loop_torque_nm: float | None = None,
    progress: Progress | None = None,
    ecu_extra: list[str] | None = None,
    logger: str = "batched",
    force: bool = False,
    fault_path: str = "auto",
    secoc_key: Path | None = None,
    node_env: Mapping[str, str] | None = None,
    plant_extra: Sequence[str] = (),
    plant_timeout_s: float | None = None,
    stop_grace_s: float | None = None,
) -> RunOutcome:
    """Run ``scenario`` with ``abs-ecu`` and ``abs-plant`` as processes on ``bus``.

    Parameters
    ----------
    scenario : a vehicle's scenario
        Any vehicle's (``abs-plant --vehicle``); what the vehicle does not offer (real time,
        SecOC, faults over a bus) is refused (:mod:`abs_dbc.vehicles`).
    ecu : EcuSpec or None
        None: open loop (``abs-plant --mode open-loop --torque-nm``), no ECU process.
    bus : BusSpec
    out_dir : Path
        Receives ``scenario.json``, ``trace.csv``, ``summary.json`` and the nodes' output
        (``abs-ecu.stderr`` …).
    log_path : Path
        The bus log to write.
    mode : {"lockstep", "realtime"}
    open_loop_torque_nm : float [N·m], optional
    progress : callable, optional
    ecu_extra : list of str, optional
        More ``abs-ecu`` options.
    logger : {"batched", "python-can", "none"}
        How ``bus.log`` is written: :class:`~abs_bench.runs.buslogger.BusLogger` (batched socket
        reads on SocketCAN, python-can's Notifier elsewhere; the default), python-can's Notifier
        and Logger always, or not at all (``abs-bench bench`` measures the logger's cost so).
    force : bool
        Run in real time even when the real-time trial made first says the tick cannot hold.
    fault_path : {"auto", "kernel", "process"}
        A scenario with faults: which gateway carries them (:class:`FaultBus`).
    secoc_key : Path, optional
        SecOC on with this key file (module docstring).
    node_env : mapping of str to str, optional
        Environment variables the two nodes get beside this process's own (``abs-bench
        bench`` chooses their socket path so, :data:`abs_dbc.rawcan.FAST_PATH_ENV`).
    plant_extra : sequence of str
        More ``abs-plant`` options (after those a faulted run adds: they win).
    plant_timeout_s : float [s], optional
        How long the plant may take before it is taken to hang (default: a budget for
        ``abs-ecu``; for the live image, ``ecu.live_image``, its own).
    stop_grace_s : float [s], optional
        How long a node may take to end after SIGTERM before SIGKILL (default: the
        supervisor's; for the live image, which writes its report after it is told to stop,
        its own).

    With ``ecu.live_image`` the plant also waits longer for the ECU's first frame and for each
    answer (:func:`abs_bench.runs.live_pil.plant_waits`; ``plant_extra`` comes after and wins).

    Raises
    ------
    ProcessFailedError
        A node failed to start, exited with an error, died, or hung; the other was stopped.
    RealtimeRefusedError
        Real time asked for on a bus too slow for the tick (and not forced).
    BenchError
        The bus cannot be opened, or another node already sends the contract's frames on it.
    """
    if mode not in ("lockstep", "realtime"):
        raise BenchError(f"Expected --mode lockstep or realtime, but got {mode!r}.")
    if (ecu is None) == (open_loop_torque_nm is None):
        raise BenchError("Expected either a controller or an open-loop torque, not both.")
    if logger not in ("batched", "python-can", "none"):
        raise BenchError(f"Expected logger batched, python-can or none, but got {logger!r}.")
    entry = entry_of(scenario)
    description = vehicle_description(entry.name)
    if mode == "realtime":
        description.require(Capability.REALTIME, "--mode realtime")
    if secoc_key is not None:
        description.require(Capability.SECOC, "--secoc on")
    if scenario.faults:
        description.require(Capability.FAULTS_ON_BUS, "--fault over a bus")
    _check_secoc(ecu, secoc_key)
    if ecu is not None and ecu.live_image:
        from abs_bench.runs import live_pil  # it builds on this module

        waits = live_pil.plant_waits(scenario)
        plant_extra = [*waits.plant_extra, *plant_extra]
        plant_timeout_s = waits.plant_timeout_s if plant_timeout_s is None else plant_timeout_s
        stop_grace_s = waits.stop_grace_s if stop_grace_s is None else stop_grace_s
    secoc_argv = [] if secoc_key is None else ["--secoc", "on", "--secoc-key", str(secoc_key)]
    # WheelSpeedSecured is a CAN FD frame: a socket sees it only when opened for FD.
    fd: dict[str, Any] = {} if secoc_key is None else {"fd": True}
    out_dir.mkdir(parents=True, exist_ok=True)
    specs: tuple[FaultSpec, ...] = scenario.faults
    if specs and ecu is None:
        raise BenchError("Expected a controller for a run with faults (an open-loop run has no "
                         "link to the ECU to fault).")
    faults = (FaultBus(specs, scenario.control_tick_s, out_dir, fault_path,
                       secoc=secoc_key is not None, vehicle=entry.name) if specs else None)
    plant_bus = bus if faults is None else faults.plant_bus
    ecu_bus = bus if faults is None else faults.ecu_bus
    tick_ms = f"{scenario.control_tick_s * 1000.0!r}"
    if ecu is not None and ecu.external and specs:
        raise BenchError("Expected no faults with --ecu external (the fault gateway needs the "
                         "ECU on an interface of its own; give --ecu-cmd instead).")
    ecu_argv: list[str] = []
    ecu_program: list[str] = []
    ecu_env: dict[str, str] | None = None
    started = ecu is not None and not ecu.external
    if ecu is not None and ecu.launch is not None:
        ecu_argv, ecu_env = ecu.launch(ecu_bus)
    elif ecu is not None and started:
        program, *rest = ecu.node_command
        if "/" not in program:
            program = console_script(program)
        ecu_program = [program, *rest, "--tick-ms", tick_ms]
        ecu_argv = [*ecu_program, *ecu_bus.node_arguments()]
    check_bus_is_ours(bus.interface, bus.channel,
                      allow_ecu=ecu is not None and ecu.external)
    trial: RealtimeTrial | None = None
    if ecu is not None and mode == "realtime":
        trial_argv: list[str] | None = None
        if ecu.launch is not None:
            trial_argv = ecu.launch(bus)[0]
        elif started:
            trial_argv = [*ecu_program, *bus.node_arguments(), *(ecu_extra or [])]
        trial = realtime_trial(bus.interface, bus.channel, trial_argv,
                               scenario, out_dir, secoc_key=secoc_key,
                               env=None if ecu.launch is None else ecu.launch(bus)[1])
        if not trial.holds and not force:
            answered = ("the external ECU" if ecu.external
                        else "the --ecu-cmd program" if ecu.launch is not None else "abs-ecu")
            raise RealtimeRefusedError(trial.refusal(str(bus), answered))
    scenario_path = out_dir / "scenario.json"
    write_summary_json(scenario.to_mapping(), scenario_path)
    # The plant's trace comes as it recorded it (typed, exact); trace.csv is the bench's.
    trace_path = out_dir / PLANT_TRACE_NAME
    summary_path = out_dir / "summary.json"
    for stale in (trace_path, out_dir / "trace.csv", summary_path):
        stale.unlink(missing_ok=True)
    plant_argv = [
        console_script("abs-plant"), "--vehicle", entry.name, "--scenario", str(scenario_path),
        "--trace", str(trace_path), "--summary", str(summary_path),
        *plant_bus.node_arguments(), *secoc_argv,
    ]
    if ecu is None:
        plant_argv += ["--mode", "open-loop", "--torque-nm", repr(open_loop_torque_nm)]
    else:
        plant_argv += ["--mode", mode]
    if faults is not None and mode == "lockstep":
        plant_argv += FAULTED_PLANT_OPTIONS
        # A silence or a bus-down no answer crosses: paced at the control tick, not waited out
        # tick by tick, or an ECU on its own clock sees 100 simulated ms as 10 s of wall time.
        for first, end in unanswerable_windows(specs, scenario.control_tick_s):
            plant_argv += ["--silent-window", f"{first}:{'' if end is None else end}"]
    plant_argv += plant_extra
    if ecu is not None and ecu.is_bench_ecu and mode == "lockstep":
        # In lockstep simulated time waits for the bus, so wall-clock gaps between ticks mean
        # nothing; the ECU's 20 ms wheel-speed watchdog must not mistake a slow tick for a lost
        # stream (a realtime run keeps it: there a late frame *is* a fault).
        # With faults, each lost frame costs the plant's reply timeout of wall time (a silence
        # window one control tick a tick): the bench's ECU stays the in-process run's, whose
        # watchdog is off, so neither its watchdog nor its partner timeout may act on wall
        # time (the supervisor stops the ECU with the run).
        watchdog_ms = "10000" if faults is None else "3600000"
        ecu_extra = ["--watchdog-ms", watchdog_ms, *(ecu_extra or [])]
    if faults is not None and ecu is not None and ecu.is_bench_ecu:
        ecu_extra = [*(ecu_extra or []), "--partner-timeout-s", "0"]
    warnings: list[str] = []
    start = time.perf_counter()
    ecu_log_path = None if faults is None else ecu_log_path_for(log_path)
    with contextlib.ExitStack() as stack:
        if faults is not None:
            stack.enter_context(faults)
        log: BusLogger | None = None
        ecu_log: BusLogger | None = None
        if logger != "none":
            wheel_speed_id = default_codec().frame_id(
                description.wire.tick_message(secured=secoc_key is not None))
            log_bus = stack.enter_context(open_bus(plant_bus.interface, plant_bus.channel, **fd))
            log = stack.enter_context(BusLogger(
                log_bus, log_path, channel=plant_bus.channel, wheel_speed_id=wheel_speed_id,
                batched=logger == "batched"))
            if ecu_log_path is not None:
                ecu_log_bus = stack.enter_context(
                    open_bus(ecu_bus.interface, ecu_bus.channel, **fd))
                ecu_log = stack.enter_context(BusLogger(
                    ecu_log_bus, ecu_log_path, channel=ecu_bus.channel,
                    wheel_speed_id=wheel_speed_id, batched=logger == "batched"))
        with (Supervisor(out_dir) if stop_grace_s is None
              else Supervisor(out_dir, grace_s=stop_grace_s)) as supervisor:
            watch: list[str] = []
            if faults is not None:
                faults.start(supervisor)
            env = None if node_env is None else {**os.environ, **node_env}
            if ecu is not None and started:
                extra = (ecu_extra or []) if ecu.is_bench_ecu else []
                ecu_process_env = env if ecu_env is None else {**ecu_env, **(node_env or {})}
                supervisor.start(ecu.process_name, [*ecu_argv, *extra], env=ecu_process_env)
                watch.append(ecu.process_name)
            supervisor.start("abs-plant", plant_argv, env=env)
            plant_code = supervisor.wait_exit(
                "abs-plant",
                (_plant_timeout_s(scenario, mode, faults is not None) if plant_timeout_s is None
                 else plant_timeout_s),
                watch=watch,
                tick=None if progress is None or log is None
                else (lambda: progress(log.ticks)),
                accept=(0, PLANT_EXIT_BUS_LOST),
            )
            wall_s = time.perf_counter() - start
            if plant_code == PLANT_EXIT_BUS_LOST:
                warnings.append(supervisor.children["abs-plant"].describe_exit())
            # Let the last replies reach the log before the ECU goes.
            deadline = time.monotonic() + _QUIET_MAX_S
            while (log is not None and time.monotonic() - max(
                    log.last_frame_s, 0.0 if ecu_log is None else ecu_log.last_frame_s) < _QUIET_S
                   and time.monotonic() < deadline):
                time.sleep(0.02)
            if ecu is not None and started:
                code = supervisor.stop(ecu.process_name)
                if code not in (0, 130, -15):
                    warnings.append(
                        f"{supervisor.children[ecu.process_name].describe_exit()} when stopped"
                    )
            if faults is not None:
                faults.stop(supervisor)
        ecu_frames = dropped = 0
        if ecu_log is not None:
            ecu_log.stop()
            ecu_frames, dropped = ecu_log.count, ecu_log.dropped
            if ecu_log.dropped:
                warnings.append(f"the ECU side's logger lost {ecu_log.dropped} frames")
        if log is not None:
            log.stop()
            frames = log.count
            ticks = log.ticks
            dropped += log.dropped
            if log.dropped:
                warnings.append(f"the logger's receive buffer overflowed: {log.dropped} frames "
                                "are missing from the bus log")
            if log.failure:
                warnings.append(f"while logging, {log.failure}")
        else:
            frames = ticks = 0
    if progress is not None and logger != "none":
        progress(ticks)
    if not trace_path.is_file() or not summary_path.is_file():
        raise ProcessFailedError(f"abs-plant exited without writing {trace_path.name} and "
                                 f"{summary_path.name} into {out_dir}")
    summary = json.loads(summary_path.read_text(encoding="utf-8"))
    trace = read_trace_npy(trace_path, entry.trace_dtype)
    trace_path.unlink()  # the map holds it until the trace goes
    ecu_status: dict[str, Any] = {}
    if ecu is not None and logger != "none":
        watcher = EcuStatusWatch(scenario.control_tick_s, description)
        EcuView(entry).fill_along(trace, (frame for _t, frame in read_log(log_path)),
                                  also=watcher.feed)
        ecu_status = watcher.summary()
        if secoc_key is not None:
            ecu_status["ecu_secoc"] = ecu_status_summary(
                frame for _t, frame in read_log(log_path))
    write_trace_csv(trace, out_dir / "trace.csv")
    return RunOutcome(trace, summary, log_path, frames, wall_s,
                      ecu_status=ecu_status, warnings=warnings, realtime_trial=trial,
                      ecu_log_path=ecu_log_path, ecu_frames_logged=ecu_frames,
                      logger_dropped=dropped,
                      fault_link={} if faults is None else faults.summary())
