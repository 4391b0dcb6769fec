"""The fault campaign: every fault kind on every control message, what the ECU made of it.

A campaign runs one braking stop per (fault, level, surface) and one fault-free stop per
surface, and measures each faulted run against the fault-free one:

* **detected**: ``FAULT`` when the ECU qualified a fault after the first bad frame, ``counted``
  when it (or the plant, for the command stream the ECU never reads) counted bad frames
  without a fault, ``no`` when nothing on either side noticed, and ``never active`` when the
  fault hit no frame at all (its window lay past the run's end, say): there was nothing to
  notice; the **fault code** the ECU gave;
* **time to FAULT**: from the first frame a fault hit to the first tick the ECU was in FAULT
  (in-process the ECU's state each tick; over a bus its AbsStatus frames, every 10 ms);
* **the torque meanwhile**: the largest command the ECU sent from the first bad frame on, as a
  share of the demand it had been given — the driver's, or a larger one a fault forged on the
  bus (a valid-CRC pedal frame). It is asserted ≤ 1: the firmware never commands more than it
  was asked. What the *plant applied* above the driver's demand is reported beside it: a
  forged command (valid E2E) is not the firmware's doing, and E2E cannot stop it;
* the **stopping distance** against the fault-free run on the same surface (the distance at
  the end time where the car did not stop);
* **crashes** (an exception in-process, a node exiting badly over a bus: must be 0) and frames
  **lost from the logs** (every frame each side sent or received must be in its log, read back:
  must be 0).

The runs are seeded: the campaign gives the same table every time. In-process (the default,
about a second per run) the ECU's watchdog runs in simulated time (:class:`FaultyLink`); over
a bus the runs are lockstep, whose ECU has no watchdog (a silence is then seen only when the
stream resumes), and every lost command costs the plant's reply timeout of wall time.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from abs_bench.errors import BenchError
from abs_bench.logs.buslog import FrameLogWriter, read_log
from abs_bench.runs.buses import BusSpec
from abs_bench.runs.controllers import make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_bench.scratch import scratch_directory
from abs_dbc import Frame, RxStatus, default_codec
from abs_dbc.vehicles import DEFAULT_VEHICLE
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_ecu.codes import AbsState
from abs_link.fault_spec import FAULT_KINDS, MESSAGE, NODE, UNTARGETED, FaultKind, parse_fault
from abs_link.faults import ECU, PLANT
from abs_plant.driver import PedalProfile
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario
from abs_plant.vehicle import plant_vehicle

if TYPE_CHECKING:
    from abs_bench.runs.orchestrate import EcuSpec

#: What a faulted run that hit no frame detected (:attr:`CaseResult.detected`).
NEVER_ACTIVE = "never active"
#: The roles of the messages the control loop depends on (:mod:`abs_dbc.vehicles`).
CONTROL_ROLES = ("wheel_speeds", "pedal", "inertial", "command")
#: Faults start here [s]: ABS is active (the slip has risen) on every surface by then.
FAULT_START_S = 0.5
#: The driver's demand [N·m]: below T_max, so a command above it could be seen at all.
CAMPAIGN_PEDAL_NM = 3000.0
#: The ECU node's watchdog [s], run in simulated time in-process (``abs-ecu``'s default).
DEFAULT_WATCHDOG_S = 0.02
#: A command may exceed its bound by this much (the DBC's 0.1 N·m step, decoded) [N·m].
_TORQUE_TOLERANCE_NM = 1e-6

#: A bit whose flip moves the message's main value a lot (byte 0 first, as ``xor=``).
#: The quarter car: ω by 2.048 rad/s; the driver's 3000 N·m up by 204.8 N·m (bit 11 of
#: 0.1 N·m); the command by 1638.4 N·m (bit 14), up from the ~1600 N·m ABS holds on dry
#: asphalt. The four-wheel car: the front-left ω by 2 rad/s (bit 7 of 1/64 rad/s); the front
#: demand by 204.8 N·m; the longitudinal acceleration by 2.048 m/s² (bit 11 of 1 mm/s²); the
#: front-left command by 2048 N·m (bit 11 of 1 N·m), above any demand of one wheel.
SIGNIFICANT_BIT = {"WheelSpeed": "0000000800", "DriverBrakeDemand": "00000008",
                   "BrakeTorqueCmd": "00000040",
                   "WheelSpeeds4W": "000008", "DriverBrakeDemand4W": "00000008",
                   "InertialSensor": "00000008", "BrakeTorqueCmd4W": "00000008"}


def control_messages(vehicle: str = DEFAULT_VEHICLE) -> tuple[str, ...]:
    """The vehicle's messages the control loop depends on (its wire map's
    :data:`CONTROL_ROLES`, in that order)."""
    wire = vehicle_description(vehicle).wire
    return tuple(name for role in CONTROL_ROLES for name in wire.messages(role))


#: The quarter car's (``abs-bench faults --messages``' default for it).
CONTROL_MESSAGES = control_messages()


class ReferenceRunError(BenchError, RuntimeError):
    """The fault-free run of a surface did not finish (an ECU that never answers, a node that
    exits): the campaign has no reference to measure its faulted cases against."""


@dataclass(frozen=True)
class Case:
    """One faulted configuration of the campaign (run on each surface)."""

    kind: str
    target: str
    level: str
    spec: str


def campaign_cases(messages: Sequence[str] = CONTROL_MESSAGES, *,
                   quick: bool = False) -> list[Case]:
    """Every fault kind on every message at two levels or more: a low rate from 0.5 s to the
    end of the run (drop, stale-CRC corruption and duplication also at a high one), and a burst
    (every frame for a short window). ``quick`` keeps the burst only."""
    codec = default_codec()
    t0 = f"from={FAULT_START_S:g}"
    cases: list[Case] = []

    def add(kind: FaultKind, target: str, **fields: object) -> None:
        for name, level, spec in kind.levels:
            level = level.format(**fields)
            if not quick or "burst" in level or level == "100 ms":
                cases.append(Case(name, target, level, spec.format(t0=t0, **fields)))

    for message in messages:
        cycle_ms = codec.spec(message).cycle_time_ms or 1
        for kind in FAULT_KINDS.values():
            if kind.target == MESSAGE:
                add(kind, message, message=message, bit=SIGNIFICANT_BIT.get(message, ""),
                    replay_ms=3 * cycle_ms, alias_ms=16 * cycle_ms)
    for kind in FAULT_KINDS.values():
        if kind.target == NODE:
            for node in (PLANT, ECU):
                add(kind, node, node=node)
        elif kind.target == UNTARGETED:
            add(kind, "ECU segment")
    for case in cases:
        parse_fault(case.spec)  # every spec of the table is one the bench accepts
    return cases


def campaign_scenario(surface: str, end_time_s: float = 5.0,
                      vehicle: str = DEFAULT_VEHICLE) -> Any:
    """The campaign's stop: 30 m/s, the driver at :data:`CAMPAIGN_PEDAL_NM` from t = 0, on
    ``vehicle`` (the rest its scenario's defaults)."""
    if vehicle == DEFAULT_VEHICLE:
        return Scenario(end_time_s=end_time_s, pedal=PedalProfile.constant(CAMPAIGN_PEDAL_NM),
                        road=SurfaceProfile.uniform(surface))
    scenario_type: Any = plant_vehicle(vehicle).scenario_type
    return scenario_type.from_mapping({"surface": surface}).replace(
        end_time_s=end_time_s, pedal=PedalProfile.constant(CAMPAIGN_PEDAL_NM))


@dataclass(frozen=True)
class _Link:
    """What the analysis reads of a vehicle's frames, from its wire map and the DBC.

    The demand bound of a command is the largest torque demand of the pedal frame (the
    quarter car has one, the four-wheel car one per axle), and a command's torque its largest
    corner; the ECU's state, fault code and error total come from its first status message,
    found by their value tables (:func:`abs_bench.runs.ecu_status.signal_with_value`) and the
    total by its name.
    """

    tick: Any
    pedal: Any
    command: Any
    status: Any
    demand_signals: tuple[str, ...]
    torque_signals: tuple[str, ...]
    state_signal: str
    fault_signal: str
    total_signal: str
    fault_names: dict[int, str]

    @classmethod
    def of(cls, vehicle: str) -> _Link:
        from abs_bench.runs.ecu_status import signal_with_value

        codec = default_codec()
        wire = vehicle_description(vehicle).wire
        pedal = wire.message("pedal")
        status = wire.messages("status")[0]
        _m, state = signal_with_value(codec, [status], "FAULT")
        _m, fault = signal_with_value(codec, [status], "NONE", 0)
        total = next(s for s in codec.spec(status).signals if s.startswith("ErrorCountTotal"))
        demands = tuple(s.name for s in codec.database.get_message_by_name(pedal).signals
                        if s.unit == "Nm")
        return cls(codec.message(wire.tick_message()), codec.message(pedal),
                   codec.message(wire.message("command")), codec.message(status, scaling=False),
                   demands, wire.signals(wire.message("command")), state, fault, total,
                   dict(codec.value_table(status, fault)))


def _columns(trace: Any, name: str) -> Any:
    """A trace's column ``name``, or its per-wheel columns ``name_*``, as rows × columns."""
    names = [n for n in trace.dtype.names if n == name or n.startswith(f"{name}_")]
    return np.column_stack([trace[n] for n in names])


def _pedal_columns(trace: Any) -> Any:
    """The driver's demand columns of a trace (``pedal_*_nm``), as rows × columns."""
    names = [n for n in trace.dtype.names if n.startswith("pedal_") and n.endswith("_nm")]
    return np.column_stack([trace[n] for n in names])


# -- one run's events and what they show -------------------------------------------------------

#: One frame on one side of the link: ("plant" | "ecu", frame), in bus order.
Event = tuple[str, Frame]


@dataclass
class RunFacts:
    """What the analysis of one run found (see the module docstring)."""

    first_hit_tick: int | None = None
    fault_tick: int | None = None
    fault_code: str | None = None
    ecu_errors: int = 0
    plant_bad_commands: int = 0
    max_cmd_share: float = 0.0
    max_cmd_nm: float = 0.0
    bound_at_max_nm: float = 0.0
    torque_violations: int = 0
    applied_over_driver_nm: float = 0.0
    distance_m: float = float("nan")
    hits: int = 0


def analyse(events: Iterable[Event], trace: Any, summary: dict[str, Any], tick_s: float,
            first_hit_tick: int | None,
            states: Sequence[tuple[int, int, int]] | None = None,
            vehicle: str = DEFAULT_VEHICLE) -> RunFacts:
    """The facts of one run from its frames, trace and summary.

    Parameters
    ----------
    events : iterable of Event
        Both sides of the link in bus order (the plant's side: what it sent and received).
    trace : structured array of TRACE_DTYPE
    summary : dict
        The plant's summary (its command counts).
    tick_s : float > 0 [s]
    first_hit_tick : int or None
    states : sequence of (tick, AbsState, fault code), optional
        The ECU's state after each tick (in-process); else read from its status frames.
    vehicle : str
        Whose frames and trace they are (:mod:`abs_dbc.vehicles`).
    """
    link = _Link.of(vehicle)
    ws, pedal, cmd, status = link.tick, link.pedal, link.command, link.status
    facts = RunFacts(first_hit_tick=first_hit_tick)
    ticks_by_counter: dict[int, int] = {}
    tick = -1
    ecu_tick = 0
    driver_nm = 0.0
    delivered_max_nm = 0.0
    from_status: list[tuple[int, int, int]] = []
    start = first_hit_tick if first_hit_tick is not None else 1 << 62
    for side, frame in events:
        frame_id, data = frame
        if side == "plant" and frame_id == ws.frame_id:
            tick += 1
            counter = data[1] & 0xF
            ticks_by_counter[counter] = tick
        elif side == "plant" and frame_id == pedal.frame_id:
            rx, _c, values = pedal.decode(data)
            if rx is RxStatus.OK and values is not None:
                driver_nm = max(float(getattr(values, s)) for s in link.demand_signals)
        elif side == "ecu" and frame_id == pedal.frame_id:
            rx, _c, values = pedal.decode(data)
            if rx is RxStatus.OK and values is not None:
                delivered_max_nm = max(delivered_max_nm, *(float(getattr(values, s))
                                                           for s in link.demand_signals))
        elif side == "ecu" and frame_id == cmd.frame_id:
            rx, cmd_counter, values = cmd.decode(data)
            if cmd_counter is not None:
                ecu_tick = ticks_by_counter.get(cmd_counter, ecu_tick)
            if rx is not RxStatus.OK or values is None:
                facts.torque_violations += 1  # the ECU itself never sends a bad frame
                continue
            torque = max(float(getattr(values, s)) for s in link.torque_signals)
            bound = max(driver_nm, delivered_max_nm)
            if torque > bound + _TORQUE_TOLERANCE_NM:
                facts.torque_violations += 1
            if ecu_tick >= start and bound > 0 and torque / bound >= facts.max_cmd_share:
                facts.max_cmd_share = torque / bound
                facts.max_cmd_nm, facts.bound_at_max_nm = torque, bound
        elif side == "ecu" and frame_id == status.frame_id and states is None:
            rx, _c, values = status.decode(data)
            if rx is RxStatus.OK and values is not None:
                from_status.append((ecu_tick, getattr(values, link.state_signal),
                                    getattr(values, link.fault_signal)))
                facts.ecu_errors = getattr(values, link.total_signal)
    for row_tick, state, code in (states if states is not None else from_status):
        if row_tick >= start and state == AbsState.FAULT:
            facts.fault_tick, facts.fault_code = row_tick, link.fault_names[int(code)]
            break
    rows = trace[trace["tick"] >= start] if first_hit_tick is not None else trace[:0]
    if len(rows):
        # The largest command any wheel got over the largest demand of any wheel.
        over = (np.max(_columns(rows, "torque_cmd_nm"), axis=1)
                - np.max(_pedal_columns(rows), axis=1))
        # The row after the last tick has no command (NaN).
        facts.applied_over_driver_nm = max(0.0, float(np.nanmax(over)))
    facts.distance_m = float(trace["distance_m"][-1])
    facts.plant_bad_commands = sum(int(summary.get(key) or 0) for key in (
        "invalid_commands", "late_commands", "missed_commands"))
    return facts


# -- running -----------------------------------------------------------------------------------


@dataclass
class CaseResult:
    """One row of the campaign's table."""

    case: Case
    surface: str
    facts: RunFacts | None
    reference_distance_m: float
    crash: str | None = None
    log_lost: int = 0
    wall_s: float = 0.0
    tick_ms: float = 1.0

    @property
    def detected(self) -> str:
        f = self.facts
        if f is None:
            return "crash"
        if f.first_hit_tick is None and f.hits == 0:
            return NEVER_ACTIVE
        if f.fault_tick is not None:
            return "FAULT"
        if f.ecu_errors or f.plant_bad_commands:
            return "counted"
        return "no"

    @property
    def time_to_fault_ms(self) -> float | None:
        f = self.facts
        if f is None or f.fault_tick is None or f.first_hit_tick is None:
            return None
        return (f.fault_tick - f.first_hit_tick) * self.tick_ms

    def to_mapping(self) -> dict[str, Any]:
        f = self.facts
        return {
            "kind": self.case.kind, "target": self.case.target, "level": self.case.level,
            "fault": self.case.spec, "surface": self.surface, "detected": self.detected,
            "fault_code": None if f is None else f.fault_code,
            "time_to_fault_ms": self.time_to_fault_ms,
            "first_hit_s": None if f is None or f.first_hit_tick is None
            else f.first_hit_tick * self.tick_ms / 1000.0,
            "frames_hit": None if f is None else f.hits,
            "ecu_errors_counted": None if f is None else f.ecu_errors,
            "plant_bad_commands": None if f is None else f.plant_bad_commands,
            "max_command_share_of_demand": None if f is None else f.max_cmd_share,
            "max_command_nm": None if f is None else f.max_cmd_nm,
            "demand_at_max_nm": None if f is None else f.bound_at_max_nm,
            "torque_violations": None if f is None else f.torque_violations,
            "applied_over_driver_nm": None if f is None else f.applied_over_driver_nm,
            "distance_m": None if f is None else f.distance_m,
            "reference_distance_m": self.reference_distance_m,
            "delta_distance_m": None if f is None else f.distance_m - self.reference_distance_m,
            "crash": self.crash, "frames_lost_from_logs": self.log_lost, "wall_s": self.wall_s,
        }


class _StateProbe:
    """The ECU application, with its state noted after every tick (in-process only)."""

    def __init__(self, app: Any, tick_of: Callable[[], int], tick_message: str) -> None:
        self.app = app
        self._tick_of = tick_of
        self._ws_id = default_codec().frame_id(tick_message)
        self.states: list[tuple[int, int, int]] = []

    def on_frame(self, frame: Frame) -> list[Frame]:
        replies: list[Frame] = self.app.on_frame(frame)
        if frame.arbitration_id == self._ws_id:
            out = self.app.core.outputs
            self.states.append((self._tick_of(), int(out.state), int(out.fault_code)))
        return replies

    def on_watchdog(self) -> list[Frame]:
        replies: list[Frame] = self.app.on_watchdog()
        out = self.app.core.outputs
        self.states.append((self._tick_of(), int(out.state), int(out.fault_code)))
        return replies


def _logs_lost(events: list[Event], directory: Path) -> int:
    """Write both sides' logs as the bench does, read them back: frames missing or changed."""
    lost = 0
    for side in ("plant", "ecu"):
        frames = [frame for s, frame in events if s == side]
        path = directory / f"{side}.log"
        with FrameLogWriter(path) as writer:
            for index, frame in enumerate(frames):
                writer.write_frame(frame, index * 1e-6)
        back = [frame for _t, frame in read_log(path)]
        lost += len(frames) - len(back) + sum(a != b for a, b in zip(frames, back, strict=False))
    return lost


def run_case_inprocess(case: Case | None, surface: str, *, controller: str, core: str,
                       watchdog_s: float | None, end_time_s: float,
                       log_dir: Path, vehicle: str = DEFAULT_VEHICLE
                       ) -> tuple[RunFacts, Any, int]:
    """One campaign run in this process: (facts, trace, frames lost from its logs)."""
    scenario = campaign_scenario(surface, end_time_s, vehicle)
    if case is not None:
        scenario = scenario.replace(faults=(parse_fault(case.spec),))
    app = make_ecu_app(controller, scenario.control_tick_s, core, vehicle=vehicle)
    events: list[Event] = []
    model_tick = [0]
    probe = _StateProbe(app, lambda: model_tick[0],
                        vehicle_description(vehicle).wire.tick_message())

    def plant_side(_t: float, frame: Frame, _sender: str) -> None:
        events.append(("plant", frame))

    def ecu_side(_t: float, frame: Frame, _sender: str) -> None:
        events.append(("ecu", frame))

    result = run_inprocess(scenario, probe, listener=plant_side,
                           ecu_listener=ecu_side if case is not None else None,
                           watchdog_s=watchdog_s,
                           on_tick=lambda plant: model_tick.__setitem__(0, plant.tick))
    if case is None:
        # Fault-free: the ECU sees what the plant sends, and the plant what the ECU sends.
        events = [e for s, f in events for e in ((s, f), ("ecu", f))]
    first_hit = None
    hits = 0
    if result.link is not None:
        first_hit = result.link.model.first_hit_tick
        hits = sum(c.hit for c in result.link.model.counts())
    facts = analyse(events, result.trace, result.summary, scenario.control_tick_s, first_hit,
                    probe.states, vehicle)
    facts.hits = hits
    facts.ecu_errors = app.core.outputs.counters.total
    return facts, result.trace, _logs_lost(events, log_dir)


def run_case_bus(case: Case | None, surface: str, *, controller: str, core: str,
                 bus: BusSpec, end_time_s: float, out_dir: Path,
                 fault_path: str, foreign: EcuSpec | None = None,
                 vehicle: str = DEFAULT_VEHICLE) -> tuple[RunFacts, Any, int]:
    """One campaign run over a bus (lockstep, nodes as processes, faults in a gateway);
    ``foreign``: another ECU than the bench's (``--ecu-cmd``), else ``controller`` on
    ``core``."""
    from abs_bench.runs.controllers import PIL_CORE, ecu_spec
    from abs_bench.runs.live_pil import run_live_over_bus
    from abs_bench.runs.orchestrate import run_over_bus
    from abs_bench.runs.run_dir import clear_artefacts, run_artefact_names

    scenario = campaign_scenario(surface, end_time_s, vehicle)
    if case is not None:
        scenario = scenario.replace(faults=(parse_fault(case.spec),))
    spec = foreign if foreign is not None else ecu_spec(controller, core, vehicle=vehicle)
    assert spec is not None
    out_dir.mkdir(parents=True, exist_ok=True)
    clear_artefacts(out_dir, run_artefact_names())  # an earlier campaign's run of this case
    if foreign is None and core == PIL_CORE:
        # The live image's own figures stay beside the run (pil.json).
        outcome, _measured = run_live_over_bus(scenario, spec, bus, out_dir,
                                               out_dir / "bus.log", fault_path=fault_path)
    else:
        outcome = run_over_bus(scenario, spec, bus, out_dir, out_dir / "bus.log",
                               fault_path=fault_path)
    plant = [(t, "plant", f) for t, f in read_log(out_dir / "bus.log")]
    if outcome.ecu_log_path is not None:
        ecu = [(t, "ecu", f) for t, f in read_log(outcome.ecu_log_path)]
    else:
        ecu = [(t, "ecu", f) for t, _s, f in plant]
    merged = sorted(plant + ecu, key=lambda item: (item[0], item[1] != "plant"))
    events = [(side, frame) for _t, side, frame in merged]
    faults = outcome.fault_link.get("faults") or []
    first = [f["first_hit_s"] for f in faults if f.get("first_hit_s") is not None]
    tick_s = scenario.control_tick_s
    first_hit = None if not first else round(min(first) / tick_s)
    facts = analyse(events, outcome.trace, outcome.summary, tick_s, first_hit,
                    vehicle=vehicle)
    facts.hits = sum(int(f.get("hit") or 0) for f in faults)
    lost = outcome.logger_dropped
    gateway = outcome.fault_link.get("gateway") or {}
    if gateway:
        # What the gateway took in and gave out must all be in the two logs.
        plant_frames = len(plant)
        ecu_frames = len(ecu)
        lost += max(0, gateway["sent"][PLANT] + gateway["delivered"][PLANT] - plant_frames)
        lost += max(0, gateway["sent"][ECU] + gateway["delivered"][ECU] - ecu_frames)
    return facts, outcome.trace, lost


@dataclass
class Campaign:
    """Every result of one campaign, and how it was run."""

    results: list[CaseResult] = field(default_factory=list)
    references: dict[str, float] = field(default_factory=dict)
    settings: dict[str, Any] = field(default_factory=dict)
    wall_s: float = 0.0

    @property
    def crashes(self) -> int:
        return sum(r.crash is not None for r in self.results)

    @property
    def torque_violations(self) -> int:
        return sum(r.facts.torque_violations for r in self.results if r.facts is not None)

    @property
    def frames_lost(self) -> int:
        return sum(r.log_lost for r in self.results)


def run_campaign(
    surfaces: Sequence[str], *, cases: Sequence[Case], controller: str = "flc-vzlc",
    core: str = "python", bus: BusSpec | None = None, out_dir: Path | None = None,
    watchdog_s: float | None = DEFAULT_WATCHDOG_S, end_time_s: float = 5.0,
    fault_path: str = "auto", progress: Callable[[int, int, str], None] | None = None,
    ecu: EcuSpec | None = None, vehicle: str = DEFAULT_VEHICLE,
) -> Campaign:
    """Run ``cases`` on every surface, each against that surface's fault-free run.

    Parameters
    ----------
    surfaces : sequence of str
    cases : sequence of Case
    controller, core : str
        The firmware (``abs-bench run``'s choices).
    bus : BusSpec or None
        None: in-process; else lockstep over this bus (faults in a gateway).
    out_dir : Path or None
        Bus runs leave their files in ``<out_dir>/runs/…``.
    watchdog_s : float or None [s]
        In-process: the ECU's watchdog in simulated time.
    end_time_s : float > 0 [s]
    fault_path : str
        Over a bus: which gateway (:class:`~abs_bench.faults.link.FaultBus`).
    progress : callable (done, total, label), optional
    ecu : EcuSpec or None
        Over a bus: another ECU than the bench's (``--ecu-cmd``) instead of ``controller``.
    vehicle : str
        The car (:mod:`abs_dbc.vehicles`); ``cases`` fault its messages.
    """
    if ecu is not None and bus is None:
        raise BenchError("Expected a bus for a campaign with --ecu-cmd (another ECU runs as a "
                         "process on the bus).")
    start = time.perf_counter()
    campaign = Campaign(settings={
        "surfaces": list(surfaces), "controller": controller, "core": core,
        "bus": "inprocess" if bus is None else str(bus), "pedal_nm": CAMPAIGN_PEDAL_NM,
        "fault_start_s": FAULT_START_S, "end_time_s": end_time_s,
        "watchdog_ms": None if bus is not None or watchdog_s is None else watchdog_s * 1e3,
        "mode": "inprocess" if bus is None else "lockstep", "vehicle": vehicle})
    if ecu is not None:
        from abs_bench.runs.ecu_under_test import ecu_description

        campaign.settings["ecu_under_test"] = ecu_description(ecu)
    total = len(surfaces) * (len(cases) + 1)
    done = 0
    tick_ms = (campaign_scenario(surfaces[0], vehicle=vehicle).control_tick_s * 1e3
               if surfaces else 1.0)
    with scratch_directory("abs-faults-") as scratch:
        for surface in surfaces:
            for case in [None, *cases]:
                label = f"{surface}: {'fault-free' if case is None else case.spec}"
                if progress is not None:
                    progress(done, total, label)
                run_start = time.perf_counter()
                facts: RunFacts | None = None
                crash: str | None = None
                failure: Exception | None = None
                lost = 0
                try:
                    if bus is None:
                        facts, _trace, lost = run_case_inprocess(
                            case, surface, controller=controller, core=core,
                            watchdog_s=watchdog_s, end_time_s=end_time_s,
                            log_dir=Path(scratch), vehicle=vehicle)
                    else:
                        name = "fault-free" if case is None else f"case{cases.index(case):03d}"
                        facts, _trace, lost = run_case_bus(
                            case, surface, controller=controller, core=core, bus=bus,
                            end_time_s=end_time_s, fault_path=fault_path,
                            out_dir=(out_dir or Path(scratch)) / "runs" / surface / name,
                            foreign=ecu, vehicle=vehicle)
                except Exception as err:
                    crash = f"{type(err).__name__}: {err}"
                    failure = err
                done += 1
                if case is None:
                    if facts is None:
                        raise ReferenceRunError(
                            f"Expected the fault-free run on {surface} to finish (every faulted "
                            f"case is measured against it), but it failed: "
                            f"{' '.join(str(crash).split())}") from failure
                    campaign.references[surface] = facts.distance_m
                    continue
                campaign.results.append(CaseResult(
                    case, surface, facts, campaign.references[surface], crash, lost,
                    time.perf_counter() - run_start, tick_ms))
    if progress is not None:
        progress(done, total, "done")
    campaign.wall_s = time.perf_counter() - start
    return campaign
