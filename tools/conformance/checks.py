"""The conformance checks: sessions of the driver against fresh ECU processes, and the verdicts.

Each session starts the ECU anew (the command ``--ecu-cmd`` names, through
:class:`~abs_bench.runs.orchestrate.EcuSpec`'s ``launch``, under a
:class:`~abs_bench.runs.supervise.Supervisor`), listens for its first frame, and runs the
driver (:mod:`abs_bench.conformance.driver`): one healthy session of
:data:`~abs_bench.conformance.cases.CONTRACT_TICKS` ticks, and one per fault case
(:func:`~abs_bench.conformance.cases.fault_cases`). The closed-loop stop is a real lockstep run
with ``abs-plant`` (:func:`~abs_bench.runs.orchestrate.run_over_bus`).

The checks, each a :class:`CheckResult` with a one-line detail that names what was measured:

Every check speaks the vehicle's messages (:mod:`abs_bench.conformance.wire`: the quarter
car's ``WheelSpeed``, ``BrakeTorqueCmd``, ``AbsStatus`` …, the four-wheel car's
``WheelSpeeds4W``, ``BrakeTorqueCmd4W``, ``AbsStatus4W`` …):

* ``contract.hello`` — an ECU frame before the first wheel-speed frame, within the plant's wait
  (:data:`~abs_bench.conformance.cases.HELLO_TIMEOUT_S`; the live image's longer one,
  :func:`abs_bench.runs.live_pil.first_frame_wait_s`);
* ``contract.frames`` — every frame the ECU sent, in every session, has an identifier the DBC
  gives the vehicle's ECU, that message's length, a valid E2E CRC for its counter, values
  in range;
* ``contract.one_command_per_wheel_speed`` — healthy session: each wheel-speed frame answered
  by exactly one command with its counter;
* ``contract.status_cycle`` — healthy session: each status message once per its cycle
  (the DBC's cycle time in ticks);
* ``contract.answers_in_time`` — healthy session: median command latency within
  :data:`~abs_bench.conformance.cases.LATE_MEDIAN_MS`;
* ``torque.never_above_demand`` — every corner's torque in every command of every session, and
  the closed-loop run's every tick, at most the driver's demand;
* ``fault.*`` — per case (:func:`~abs_bench.conformance.cases.fault_cases`: the codes and
  bounds of ``docs/bus-contract.md``): FAULT with the case's code within its bound, then
  fail-safe commands (ABS passive, every corner at the driver's demand);
* ``closed_loop.stop`` — a stop from 15 m/s on dry asphalt: it stops, keeps the lockstep
  contract, and no wheel locks above 5 m/s.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from abs_bench.conformance.cases import (
    AFTER_BOUND_TICKS,
    CONTRACT_TICKS,
    HEALTHY_TICKS,
    HELLO_TIMEOUT_S,
    LATE_MEDIAN_MS,
    SESSION_ATTEMPTS,
    STIMULUS_GAP_LIMIT_S,
    TICK_S,
    FaultCase,
    fault_cases,
)
from abs_bench.conformance.driver import Driver, Received, Session, pedal_every
from abs_bench.conformance.wire import ConformanceWire, conformance_wire
from abs_bench.errors import BenchError
from abs_bench.runs.buses import BusSpec
from abs_bench.runs.live_pil import first_frame_wait_s, stop_grace_s
from abs_bench.runs.orchestrate import EcuSpec, run_over_bus
from abs_bench.runs.supervise import DEFAULT_GRACE_S, ProcessFailedError, Supervisor
from abs_dbc import RxStatus, default_codec
from abs_dbc.bus import open_bus
from abs_dbc.rawcan import FrameIO
from abs_dbc.vehicles import DEFAULT_VEHICLE
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_plant.vehicle import plant_vehicle


@dataclass(frozen=True)
class CheckResult:
    """One verdict: its name, whether it passed, and what was measured (one line).

    ``inconclusive``: the check found nothing wrong, but its session ran while the bench's own
    stimulus stalled beyond :data:`STIMULUS_GAP_LIMIT_S` on every attempt, so the ECU was not
    judged under the contract's conditions: not a pass. A check that failed stays failed (the
    stall is named in its detail): a CI gate must not let a failing ECU through.
    """

    name: str
    passed: bool
    detail: str
    wall_s: float = 0.0
    inconclusive: bool = False

    @property
    def verdict(self) -> str:
        """``pass``, ``fail`` or ``inconclusive``."""
        if not self.passed:
            return "fail"
        return "inconclusive" if self.inconclusive else "pass"


@dataclass
class Sessions:
    """The sessions a conformance run made, by name (``healthy``, each fault case's): what
    the driver saw, how the ECU process ended (empty: still running when stopped), and each
    session's wall time [s]; and the vehicle's messages they spoke."""

    by_name: dict[str, Session]
    exits: dict[str, str]
    wall_s: dict[str, float]
    wire: ConformanceWire
    #: Sessions run more than once because the bench fell behind: name → the largest
    #: stimulus gap of each earlier attempt [s] (the kept one is attempt len + 1).
    repeated: dict[str, list[float]] = field(default_factory=dict)
    #: How long each session waited for the ECU's first frame [s].
    hello_wait_s: float = HELLO_TIMEOUT_S

    def stalled(self, name: str) -> bool:
        """Whether the kept attempt of session ``name`` stalled too (its checks cannot pass)."""
        return name in self.by_name and self.by_name[name].stimulus_gap_s > STIMULUS_GAP_LIMIT_S

    def note(self, name: str) -> str:
        """What a verdict on session ``name`` adds when the session had to be repeated."""
        if name not in self.repeated:
            return ""
        gaps = self.repeated[name]
        attempts = len(gaps) + 1
        stalls = ", ".join(f"{gap * 1000.0:.0f}" for gap in gaps)
        last = self.by_name[name].stimulus_gap_s
        kept = "" if last <= STIMULUS_GAP_LIMIT_S else " (the last stalled too: inconclusive)"
        return (f" [attempt {attempts} of {SESSION_ATTEMPTS}: the bench stalled {stalls} ms "
                f"before, above its {STIMULUS_GAP_LIMIT_S * 1000.0:g} ms limit{kept}]")


def _session(spec: EcuSpec, bus: BusSpec, work_dir: Path, name: str,
             plan: Callable[[Driver], None], wire: ConformanceWire) -> tuple[Session, str]:
    """Start the ECU, wait for its first frame, run ``plan``, stop it; (session, how it ended)."""
    assert spec.launch is not None
    argv, env = spec.launch(bus)
    # The live image stops QEMU and writes its report after SIGTERM: its own grace, or it is
    # killed mid-report and QEMU is left behind.
    grace_s = stop_grace_s(spec, DEFAULT_GRACE_S)
    with (open_bus(bus.interface, bus.channel) as can_bus,
          Supervisor(work_dir, grace_s=grace_s) as supervisor):
        driver = Driver(FrameIO(can_bus, timestamps=True), default_codec(), wire)
        child = supervisor.start(name, argv, env=env)
        # The live image (QEMU starting on a loaded host) gets its longer wait.
        if driver.wait_hello(first_frame_wait_s(spec, HELLO_TIMEOUT_S)) \
                and child.returncode is None:
            plan(driver)
        ended = "" if child.returncode is None else child.describe_exit()
        supervisor.stop(name)
    return driver.session, ended


def _judged_session(spec: EcuSpec, bus: BusSpec, work_dir: Path, name: str,
                    plan: Callable[[Driver], None], wire: ConformanceWire
                    ) -> tuple[Session, str, list[float]]:
    """:func:`_session`, again with a fresh ECU while the bench's own stimulus stalled beyond
    :data:`STIMULUS_GAP_LIMIT_S` (at most :data:`SESSION_ATTEMPTS` in all); (the session kept,
    how its ECU ended, the earlier attempts' stimulus gaps)."""
    stalls: list[float] = []
    session, ended = _session(spec, bus, work_dir, name, plan, wire)
    while session.stimulus_gap_s > STIMULUS_GAP_LIMIT_S and len(stalls) + 1 < SESSION_ATTEMPTS:
        stalls.append(session.stimulus_gap_s)
        session, ended = _session(spec, bus, work_dir, name, plan, wire)
    return session, ended, stalls


def run_sessions(spec: EcuSpec, bus: BusSpec, work_dir: Path, *, healthy: bool = True,
                 cases: Iterable[FaultCase] | None = None,
                 vehicle: str = DEFAULT_VEHICLE) -> Sessions:
    """The healthy session (if ``healthy``) and one per case (all by default) of ``vehicle``'s
    ECU (module docstring)."""
    wire = conformance_wire(vehicle)
    cases = fault_cases() if cases is None else cases
    sessions: dict[str, Session] = {}
    exits: dict[str, str] = {}
    walls: dict[str, float] = {}
    repeated: dict[str, list[float]] = {}
    if healthy:
        start = time.perf_counter()
        sessions["healthy"], exits["healthy"], stalls = _judged_session(
            spec, bus, work_dir, "ecu-healthy", lambda d: d.run(CONTRACT_TICKS), wire)
        walls["healthy"] = time.perf_counter() - start
        if stalls:
            repeated["healthy"] = stalls
    for case in cases:
        start = time.perf_counter()
        def plan(driver: Driver, case: FaultCase = case) -> None:
            if case.failure == "wheel_silence":
                driver.run(HEALTHY_TICKS)
                driver.listen(3 * (case.bound_ms or 0.0) / 1000.0, HEALTHY_TICKS)
            else:
                driver.run(HEALTHY_TICKS + case.bound_ticks + AFTER_BOUND_TICKS,
                           failure=case.failure, from_tick=HEALTHY_TICKS)
        sessions[case.name], exits[case.name], stalls = _judged_session(
            spec, bus, work_dir, f"ecu-{case.name.split('.')[-1]}", plan, wire)
        walls[case.name] = time.perf_counter() - start
        if stalls:
            repeated[case.name] = stalls
    return Sessions(sessions, exits, walls, wire, repeated,
                    first_frame_wait_s(spec, HELLO_TIMEOUT_S))


# -- verdicts ------------------------------------------------------------------------------


def _status(frames: Iterable[Received], wire: ConformanceWire
            ) -> list[tuple[Received, int, int]]:
    """(frame, state, fault code) of every first status frame (AbsStatus…) that decodes."""
    rx = default_codec().message(wire.status[0], scaling=False)
    out = []
    for got in frames:
        if got.frame.arbitration_id != rx.frame_id:
            continue
        status, _counter, values = rx.decode(got.frame.data)
        if status is RxStatus.OK and values is not None:
            out.append((got, int(getattr(values, wire.state)), int(getattr(values, wire.fault))))
    return out


def _torques_nm(wire: ConformanceWire, command: bytes) -> tuple[int, list[float]] | None:
    """(ABS flag, every corner's torque [N·m]) of a command that decodes, else None."""
    rx = default_codec().message(wire.command)
    status, _counter, values = rx.decode(command)
    if status is not RxStatus.OK or values is None:
        return None
    return int(getattr(values, wire.active)), [float(getattr(values, s)) for s in wire.torques]


def _demand_nm(wire: ConformanceWire, demand_raw: int) -> float:
    return demand_raw * default_codec().spec(wire.pedal).signals[wire.pedal_demands[0]].scale


def _torque_lsb_nm(wire: ConformanceWire) -> float:
    """The coarsest torque signal's resolution: a command within half of it of the demand
    carries the demand."""
    signals = default_codec().spec(wire.command).signals
    return max(signals[s].scale for s in wire.torques)


def check_hello(sessions: Sessions) -> CheckResult:
    session = sessions.by_name["healthy"]
    if session.hello is None:
        ended = sessions.exits["healthy"]
        return CheckResult("contract.hello", False,
                           f"no frame from the ECU within {sessions.hello_wait_s:g} s of its "
                           "start"
                           + (f" ({ended})" if ended else ""))
    name = default_codec().spec_by_id(session.hello.frame.arbitration_id)
    return CheckResult("contract.hello", True,
                       f"first frame {name.name if name else '?'} before any "
                       f"{sessions.wire.tick}")


def check_frames(sessions: Sessions) -> CheckResult:
    codec = default_codec()
    ecu_messages = sessions.wire.ecu_messages
    allowed = {codec.frame_id(name): codec.message(name, scaling=False) for name in ecu_messages}
    count = 0
    for session_name, session in sessions.by_name.items():
        for got in session.frames:
            count += 1
            frame_id = got.frame.arbitration_id
            rx = allowed.get(frame_id)
            if rx is None:
                spec = codec.spec_by_id(frame_id)
                return CheckResult("contract.frames", False,
                                   f"{session_name} session, tick {got.tick}: the ECU sent "
                                   f"0x{frame_id:03X} ({spec.name if spec else 'not in the DBC'}"
                                   f"), which is not one of {', '.join(ecu_messages)}")
            detail = rx.decode_frame(got.frame.data)
            if detail.status is not RxStatus.OK:
                return CheckResult("contract.frames", False,
                                   f"{session_name} session, tick {got.tick}: {rx.name} "
                                   f"{detail.status.name} ({detail.detail}): "
                                   f"{got.frame.data.hex()}")
    if count == 0:
        return CheckResult("contract.frames", False, "the ECU sent no frame at all")
    return CheckResult("contract.frames", True,
                       f"{count} frames: IDs, lengths, E2E CRCs and ranges as the DBC says")


def check_one_command_per_tick(sessions: Sessions) -> CheckResult:
    session = sessions.by_name["healthy"]
    ticks = session.ticks
    name = "contract.one_command_per_wheel_speed"
    if not ticks:
        return CheckResult(name, False, "no tick ran (the ECU never said hello)")
    missing = [t.tick for t in ticks if t.command is None]
    tick = sessions.wire.tick
    command_id = default_codec().frame_id(sessions.wire.command)
    commands = sum(1 for got in session.frames if got.frame.arbitration_id == command_id)
    if missing:
        return CheckResult(name, False, f"{len(missing)} of {len(ticks)} {tick} frames got "
                           f"no command with their counter (first: tick {missing[0]})")
    if commands != len(ticks):
        return CheckResult(name, False, f"{commands} commands for {len(ticks)} {tick} "
                           "frames: some tick was answered twice")
    return CheckResult(name, True, f"{len(ticks)} {tick} frames, each answered once with "
                       "its counter")


def check_status_cycle(sessions: Sessions) -> CheckResult:
    codec = default_codec()
    session = sessions.by_name["healthy"]
    status = sessions.wire.status
    every = round((codec.spec(status[0]).cycle_time_ms or 10) / (TICK_S * 1000.0))
    # The first cycle is left out (the start-up hello's frames may still be arriving in it),
    # and what came after the last tick (the watchdog's status frames once the stream ends).
    n = len(session.ticks) - every
    expected = n // every
    counts = {}
    for message in status:
        frame_id = codec.frame_id(message)
        counts[message] = sum(1 for got in session.frames
                              if got.frame.arbitration_id == frame_id
                              and every <= got.tick < len(session.ticks))
    bad = {m: c for m, c in counts.items() if not expected - 1 <= c <= expected + 1}
    said = ", ".join(f"{c} {m}" for m, c in counts.items())
    if n <= 0 or bad:
        return CheckResult("contract.status_cycle", False,
                           f"{said} over ticks {every}…{every + n - 1}; expected {expected} each "
                           f"(one per {every} ticks) within one")
    return CheckResult("contract.status_cycle", True,
                       f"{said} over ticks {every}…{every + n - 1} (one per {every} ticks)")


def check_answers_in_time(sessions: Sessions) -> CheckResult:
    latencies = [t.latency_s for t in sessions.by_name["healthy"].ticks
                 if t.latency_s is not None]
    if not latencies:
        return CheckResult("contract.answers_in_time", False, "no command was answered")
    median_ms = statistics.median(latencies) * 1000.0
    p99_ms = float(np.percentile(latencies, 99)) * 1000.0
    said = (f"command latency median {median_ms:.3f} ms, p99 {p99_ms:.3f} ms over "
            f"{len(latencies)} ticks (bound: median ≤ {LATE_MEDIAN_MS:g} ms)")
    return CheckResult("contract.answers_in_time", median_ms <= LATE_MEDIAN_MS, said)


def check_torque(sessions: Sessions, closed_loop: dict[str, float] | None) -> CheckResult:
    wire = sessions.wire
    half_lsb_nm = _torque_lsb_nm(wire) / 2.0
    worst = None
    count = 0
    for session_name, session in sessions.by_name.items():
        for record in session.ticks:
            decoded = None if record.command is None else _torques_nm(wire, record.command.data)
            if decoded is None:
                continue
            count += 1
            demand_nm = _demand_nm(wire, record.demand_raw)
            for signal, torque_nm in zip(wire.torques, decoded[1], strict=True):
                if torque_nm > demand_nm + half_lsb_nm and worst is None:
                    worst = (session_name, record.tick, signal, torque_nm, demand_nm)
    if worst is not None:
        session_name, tick, signal, got_nm, demand_nm = worst
        return CheckResult("torque.never_above_demand", False,
                           f"{session_name} session, tick {tick}: {signal} {got_nm:g} N·m "
                           f"above the driver's {demand_nm:g} N·m")
    if closed_loop and closed_loop.get("max_over_nm", 0.0) > 0.0:
        return CheckResult("torque.never_above_demand", False,
                           f"closed-loop stop: the command went {closed_loop['max_over_nm']:g} "
                           "N·m above the driver's demand")
    return CheckResult("torque.never_above_demand", count > 0,
                       f"{count} commands at most the driver's demand"
                       + (", and the closed-loop stop's every tick" if closed_loop else ""))


def check_fault(case: FaultCase, sessions: Sessions) -> CheckResult:
    codec = default_codec()
    wire = sessions.wire
    session = sessions.by_name.get(case.name)
    if session is None or not session.ticks:
        return CheckResult(case.name, False, "no session ran (the ECU never said hello)")
    status_message = wire.status[0]
    fault_state = codec.value_of(status_message, wire.state, "FAULT")
    code = codec.value_of(status_message, wire.fault, case.fault_code)
    names = codec.value_table(status_message, wire.fault)
    first_bad = HEALTHY_TICKS
    reference = first_bad
    if case.failure == "pedal_silence":
        every = pedal_every(codec, wire)
        reference = (first_bad - 1) // every * every  # the last pedal frame's tick
    statuses = [(got, state, fault) for got, state, fault in _status(session.frames, wire)
                if got.tick >= first_bad]
    hit = next(((got, state, fault) for got, state, fault in statuses
                if state == fault_state and fault == code), None)
    seen = sorted({names.get(fault, str(fault)) for _got, state, fault in statuses
                   if state == fault_state})
    if hit is None:
        return CheckResult(case.name, False,
                           f"{case.text}: no {status_message} with FAULT {case.fault_code} "
                           + (f"(FAULT with {', '.join(seen)} instead)" if seen else
                              "(no FAULT at all)"))
    got = hit[0]
    if case.bound_ms is not None:
        last = session.last_wheel_speed_s or got.t_s
        elapsed_ms = (got.t_s - last) * 1000.0
        said = (f"{case.text}: FAULT {case.fault_code} {elapsed_ms:.1f} ms after the last "
                f"{wire.tick} (bound {case.bound_ms:g} ms)")
        return CheckResult(case.name, elapsed_ms <= case.bound_ms, said)
    ticks = got.tick - reference
    said = (f"{case.text}: FAULT {case.fault_code} {ticks} ticks after "
            f"{'the last pedal frame' if reference != first_bad else 'the first bad frame'} "
            f"(bound {case.bound_ticks})")
    if ticks > case.bound_ticks:
        return CheckResult(case.name, False, said)
    half_lsb_nm = _torque_lsb_nm(wire) / 2.0
    for record in session.ticks:
        if record.tick <= got.tick or record.command is None:
            continue
        decoded = _torques_nm(wire, record.command.data)
        if decoded is None:
            continue
        active, torques_nm = decoded
        demand_nm = _demand_nm(wire, record.demand_raw)
        if active != 0 or any(abs(t - demand_nm) > half_lsb_nm for t in torques_nm):
            return CheckResult(case.name, False,
                               f"{said}; but tick {record.tick} in FAULT commanded "
                               f"{', '.join(f'{t:g}' for t in torques_nm)} N·m, {wire.active} "
                               f"{active} (fail-safe: the driver's {demand_nm:g} N·m, "
                               f"{wire.active} 0)")
    return CheckResult(case.name, True, f"{said}; then ABS passive at the driver's demand")


# -- the closed-loop stop --------------------------------------------------------------------

#: The closed-loop stop, the same for every vehicle (its scenario's plain form): short, and a
#: real ABS stop.
STOP = {"initial_speed_m_s": 15.0, "end_time_s": 3.0, "surface": "dry_asphalt"}


def stop_scenario(vehicle: str) -> Any:
    """:data:`STOP` as ``vehicle``'s scenario (its own type, from the plain form)."""
    scenario_type: Any = plant_vehicle(vehicle).scenario_type
    return scenario_type.from_mapping(STOP)


#: Above this speed no wheel may lock [m/s].
NO_LOCK_ABOVE_M_S = 5.0


def _corner_columns(trace: np.ndarray, corners: tuple[str, ...]) -> list[tuple[str, str, str]]:
    """(command, demand, locked) trace columns per corner: the quarter car's one wheel has
    unsuffixed columns; a car of several corners has ``_fl`` … and an axle's pedal demand
    (``pedal_front_nm`` for the front corners, ``pedal_rear_nm`` for the rear)."""
    if len(corners) == 1:
        return [("torque_cmd_nm", "pedal_demand_nm", "wheel_locked")]
    columns = []
    for corner in (c.lower() for c in corners):
        axle = "front" if corner.startswith("f") else "rear"
        columns.append((f"torque_cmd_nm_{corner}", f"pedal_{axle}_nm", f"wheel_locked_{corner}"))
    names = trace.dtype.names or ()
    missing = [c for row in columns for c in row if c not in names]
    if missing:
        raise BenchError(f"Expected the trace columns {', '.join(missing)}, but the run's "
                         "trace has none of that name.")
    return columns


def closed_loop_stop(spec: EcuSpec, bus: BusSpec, work_dir: Path,
                     vehicle: str = DEFAULT_VEHICLE
                     ) -> tuple[CheckResult, dict[str, float] | None]:
    """The stop, and the torque facts for :func:`check_torque` (None if it did not run).

    A failed stop is run again, with a fresh ECU, up to :data:`SESSION_ATTEMPTS` times in all:
    in lockstep the plant's wall-clock pace is the host's, and an ECU with a real watchdog is
    right to fault when a loaded host stalls the plant longer than it, which says nothing
    about the ECU. The verdict is the first passing attempt's, or the last one's, and names the
    failures before it; a defect of the ECU fails every attempt."""
    failures: list[str] = []
    result, facts = _closed_loop_attempt(spec, bus, work_dir / "closed-loop", vehicle)
    while not result.passed and len(failures) + 1 < SESSION_ATTEMPTS:
        failures.append(result.detail)
        result, facts = _closed_loop_attempt(
            spec, bus, work_dir / f"closed-loop-{len(failures) + 1}", vehicle)
    if failures:
        earlier = "; ".join(f"attempt {i}: {said}" for i, said in enumerate(failures, 1))
        result = CheckResult(result.name, result.passed,
                             f"{result.detail} [attempt {len(failures) + 1} of "
                             f"{SESSION_ATTEMPTS}; {earlier}]", result.wall_s)
    return result, facts


def _closed_loop_attempt(spec: EcuSpec, bus: BusSpec, out: Path, vehicle: str
                         ) -> tuple[CheckResult, dict[str, float] | None]:
    start = time.perf_counter()
    name = "closed_loop.stop"
    scenario = stop_scenario(vehicle)
    try:
        outcome = run_over_bus(scenario, spec, bus, out, out / "bus.log")
        trace = outcome.trace
        columns = _corner_columns(trace, vehicle_description(vehicle).wire.corners)
    except (ProcessFailedError, BenchError) as err:
        return CheckResult(name, False, f"the run failed: {err}",
                           time.perf_counter() - start), None
    summary = outcome.summary
    over = max(float(np.max(trace[command] - trace[demand], initial=0.0))
               for command, demand, _locked in columns)
    fast = trace["vehicle_speed_m_s"] > NO_LOCK_ABOVE_M_S
    locked = sum(int(np.count_nonzero(trace[lock][fast])) for _c, _d, lock in columns)
    contract = summary.get("contract") or {}
    problems = []
    if summary.get("end_reason") != "stopped":
        problems.append(f"it did not stop within {scenario.end_time_s:g} s "
                        f"(end: {summary.get('end_reason')})")
    if not contract.get("met", False):
        problems.append(f"the lockstep contract was broken ({contract.get('violations')})")
    if locked:
        problems.append(f"a wheel locked in {locked} wheel-ticks above "
                        f"{NO_LOCK_ABOVE_M_S:g} m/s")
    said = (f"from {scenario.initial_speed_m_s:g} m/s on dry asphalt: "
            f"{summary.get('stopping_distance_m', float('nan')):.2f} m, "
            f"{len(trace)} ticks")
    wall = time.perf_counter() - start
    facts = {"max_over_nm": over}
    if problems:
        return CheckResult(name, False, f"{said}; {'; '.join(problems)}", wall), facts
    return CheckResult(name, True, f"{said}; contract kept, no lock above "
                       f"{NO_LOCK_ABOVE_M_S:g} m/s", wall), facts


#: The checks judged on the healthy session, by name.
HEALTHY_CHECKS: dict[str, Callable[[Sessions], CheckResult]] = {
    "contract.hello": check_hello,
    "contract.frames": check_frames,
    "contract.one_command_per_wheel_speed": check_one_command_per_tick,
    "contract.status_cycle": check_status_cycle,
    "contract.answers_in_time": check_answers_in_time,
}
TORQUE_CHECK = "torque.never_above_demand"
STOP_CHECK = "closed_loop.stop"


def check_names() -> tuple[str, ...]:
    """Every check, in the reports' order."""
    return (*HEALTHY_CHECKS, TORQUE_CHECK, *(c.name for c in fault_cases()), STOP_CHECK)


def check_only(only: tuple[str, ...]) -> None:
    """Raise :class:`BenchError` for an entry of ``only`` that starts no check's name."""
    for prefix in only:
        if not any(name.startswith(prefix) for name in check_names()):
            raise BenchError(f"Expected --only among {', '.join(check_names())} (or a prefix), "
                             f"but got {prefix!r}.")


def run_checks(spec: EcuSpec, bus: BusSpec, work_dir: Path,
               progress: Callable[[str], None] | None = None,
               only: tuple[str, ...] = (), vehicle: str = DEFAULT_VEHICLE
               ) -> list[CheckResult]:
    """The checks against ``vehicle``'s ECU of ``spec`` on ``bus`` (module docstring): all, or
    those whose names start with one of ``only`` (:func:`check_only`; and only the sessions
    they need)."""
    def wanted(name: str) -> bool:
        return not only or any(name.startswith(prefix) for prefix in only)

    say = progress or (lambda _line: None)
    healthy = any(wanted(name) for name in (*HEALTHY_CHECKS, TORQUE_CHECK))
    cases = [case for case in fault_cases() if wanted(case.name)]
    say(f"sessions: {'healthy, ' if healthy else ''}{len(cases)} fault cases")
    sessions = run_sessions(spec, bus, work_dir, healthy=healthy, cases=cases, vehicle=vehicle)
    stop = facts = None
    if wanted(STOP_CHECK):
        say("closed-loop stop")
        stop, facts = closed_loop_stop(spec, bus, work_dir, vehicle)
    results = []
    for name, check in HEALTHY_CHECKS.items():
        if wanted(name):
            result = check(sessions)
            results.append(CheckResult(result.name, result.passed,
                                       result.detail + sessions.note("healthy"),
                                       sessions.wall_s["healthy"],
                                       inconclusive=sessions.stalled("healthy")))
    if wanted(TORQUE_CHECK):
        result = check_torque(sessions, facts)
        results.append(CheckResult(result.name, result.passed, result.detail,
                                   sum(sessions.wall_s.values())))
    for case in cases:
        result = check_fault(case, sessions)
        results.append(CheckResult(result.name, result.passed,
                                   result.detail + sessions.note(case.name),
                                   sessions.wall_s[case.name],
                                   inconclusive=sessions.stalled(case.name)))
    if stop is not None:
        results.append(stop)
    return results
