"""The fused in-process closed loop: whole stops of the quarter car and the C firmware in C.

:func:`abs_bench.runs.inprocess.run_inprocess` runs a stop through the tick protocol in Python
(:mod:`abs_link.ticks`: :class:`~abs_plant.app.PlantApp` on one side, the ECU application on
the other, every frame handed over by a :class:`~abs_link.transports.DirectTransport`). With
the C firmware (:class:`~abs_ecu.c_core.CEcuApp`) most of such a tick is the crossing between
Python and C, not the work. This module runs the same tick, the same work in the same order, in
one C function (``tools/runs/c/closed_loop.c``, which names the Python each part mirrors) for
many ticks at a time, and hands back the trace columns, the counts and (for a listener) every
frame with its simulated time once. The artefacts are the same bytes: trace, bus log, every
summary value (``tests/equivalence/test_closed_loop_fused.py`` runs both ways and compares).

The four-wheel car's fused loop is :mod:`abs_bench.runs.closed_loop_four_wheel`, which shares
this module's build and its :class:`Driver` (as its C shares ``closed_loop_drive``).

What it covers, and what falls back: :func:`unavailable_reason` says why a run cannot be fused,
and the run then goes the Python way (``run_inprocess`` records which in the summary's
``inprocess_loop``). Fused: a lockstep closed loop of the release C firmware without SecOC and
the compiled plant stepper. Python: the Python firmware, any other ECU application (scripted,
recording, fault-injecting wrappers), SecOC, open loop, the Python plant stepper
(``ABS_PLANT_STEPPER=python``), a C firmware build other than release, a trace or DBC the loop
was not written for, or ``ABS_BENCH_INPROCESS_LOOP=python``. A run whose value the DBC cannot
carry stops in C and is run again the Python way, which raises the error (or sends the value
through the codec's careful path) exactly as before.

Binding: cffi in API mode, as :mod:`abs_ecu.c_core` and :mod:`abs_plant.c_stepper`; the module
is built by :mod:`abs_bench.runs.closed_loop_build`. The ECU's state is the C app's own: its
``abs_app_t`` bytes are copied in before the run and back after it (the calibration and table it
points to stay where the app keeps them), so the app goes on as after a Python-driven run.
"""

from __future__ import annotations

import importlib.machinery
import importlib.util
import os
import tempfile
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from abs_bench.errors import BenchError
from abs_bench.runs.closed_loop_build import MODULE_NAME, ClosedLoopBuildError, build
from abs_dbc import Frame, default_codec
from abs_dbc.codec import SignalSpec
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_ecu.app import EcuApp
from abs_ecu.c_core import CEcuApp
from abs_link.transports import FrameListener
from abs_plant.actuator import HydraulicActuator
from abs_plant.app import (
    RUN_STATE_NAMES,
    CommandStats,
    check_scenario_fits_the_wire,
    cycle_in_ticks,
    run_summary,
)
from abs_plant.c_stepper import actuator_fields, params_fields, resolve_stepper
from abs_plant.dynamics import QuarterCarParams
from abs_plant.errors import PlantError
from abs_plant.quarter_car import EndReason, QuarterCarPlant, sensor_noise_generator
from abs_plant.quarter_car_wire import surface_code
from abs_plant.scenario import Scenario
from abs_plant.trace import CHUNK_ROWS, TRACE_DTYPE, TraceRecorder
from abs_plant.tyre import Surface
from abs_plant.vehicle import VehicleEntry, plant_vehicle

#: This module's car (the four-wheel car's loop is :mod:`abs_bench.runs.closed_loop_four_wheel`).
FUSED_VEHICLE = "quarter-car"
#: Environment variable: ``python`` runs every in-process stop the Python way.
LOOP_ENV = "ABS_BENCH_INPROCESS_LOOP"
#: Its values: ``fused`` (the default: wherever the run allows) and ``python``.
LOOPS = ("fused", "python")
#: Ticks per call into C when a progress callback wants to hear between them.
CHUNK_TICKS = 250
#: Ticks per call into C otherwise: the size of the loop's trace and frame buffers.
FUSED_CHUNK_TICKS = 4096

_SENDERS = ("PLANT", "ECU")


@runtime_checkable
class FrameBlockListener(Protocol):
    """A listener that can take a fused run's frames a block at a time, as arrays.

    The fused run hands it :meth:`take_frames` blocks instead of one call per frame: a stop
    has thousands of frames, and a listener that wants only a few of them (a campaign row
    counts the frames and reads the ECU's status) would spend more time being called than the
    loop spent making them. A block is a structured array with the fields ``t_s`` (simulated
    time [s]), ``id`` (arbitration id), ``len`` (data length), ``data`` (the bytes, padded to
    the longest frame) and ``sender`` (an index into ``("PLANT", "ECU")``), in bus order.
    Called one frame at a time (the Python loop), it is an ordinary listener.
    """

    def __call__(self, t_s: float, frame: Frame, sender: str) -> None: ...

    def take_frames(self, block: NDArray[np.void]) -> None: ...
_END_REASONS = {1: EndReason.STOPPED, 2: EndReason.END_TIME}
#: closed_loop_wire_t's physical signals: (field, message, signal).
_WIRE_SIGNALS = (
    ("pedal_torque_demand", "DriverBrakeDemand", "PedalTorqueDemand"),
    ("wheel_angular_speed", "WheelSpeed", "WheelAngularSpeed"),
    ("vehicle_speed", "WheelSpeed", "VehicleSpeed"),
    ("sim_time", "PlantTruthKinematics", "SimTime"),
    ("distance", "PlantTruthKinematics", "Distance"),
    ("surface", "PlantTruthKinematics", "Surface"),
    ("run_state", "PlantTruthKinematics", "RunState"),
    ("true_slip", "PlantTruthTyre", "TrueSlip"),
    ("applied_torque", "PlantTruthTyre", "AppliedTorque"),
    ("friction", "PlantTruthTyre", "Friction"),
    ("vehicle_decel", "PlantTruthTyre", "VehicleDecel"),
    ("torque_request", "BrakeTorqueCmd", "TorqueRequest"),
)
#: The frames the loop's C writes and reads, with the signals it fills in or decodes.
_FRAMES = {
    "DriverBrakeDemand": {"DriverBrakeDemand_CRC", "DriverBrakeDemand_Counter", "PedalApplied",
                          "PedalTorqueDemand"},
    "WheelSpeed": {"WheelSpeed_CRC", "WheelSpeed_Counter", "WheelAngularSpeed", "VehicleSpeed"},
    "PlantTruthKinematics": {"SimTime", "Distance", "Surface", "RunState"},
    "PlantTruthTyre": {"TrueSlip", "AppliedTorque", "Friction", "VehicleDecel"},
    "BrakeTorqueCmd": {"BrakeTorqueCmd_CRC", "BrakeTorqueCmd_Counter", "AbsActive",
                       "TorqueRequest"},
}


@cache
def load() -> tuple[Any, Any]:
    """(ffi, lib) of the fused loop's module, built first if missing or stale.

    Raises
    ------
    ClosedLoopBuildError
        It cannot be built or loaded.
    """
    built = build()
    loader = importlib.machinery.ExtensionFileLoader(MODULE_NAME, str(built.artefact))
    spec = importlib.util.spec_from_file_location(MODULE_NAME, str(built.artefact),
                                                  loader=loader)
    if spec is None:  # pragma: no cover - only for a broken file system
        raise ClosedLoopBuildError(f"Expected to load {built.artefact}, but could not.")
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module.ffi, module.lib


@cache
def build_failure() -> str | None:
    """Why the fused loops' module cannot be built or loaded (None when it can)."""
    try:
        load()
    except (ClosedLoopBuildError, OSError, ImportError) as err:
        return f"the fused loop did not build ({str(err).splitlines()[0]})"
    return None


@cache
def _module_mismatch() -> str | None:
    """Why the built module does not fit this Python's quarter car (None when it does)."""
    failure = build_failure()
    if failure is not None:
        return failure
    ffi, _lib = load()
    columns = {name: field.type for name, field in ffi.typeof("closed_loop_trace_t").fields
               if name not in ("capacity", "rows")}
    if set(columns) != set(TRACE_DTYPE.names or ()) or any(
            ffi.sizeof(ctype.item) != TRACE_DTYPE[name].itemsize
            or (ctype.item.cname == "double") != (TRACE_DTYPE[name].kind == "f")
            for name, ctype in columns.items()):
        return "the trace's columns are not the ones the fused loop writes"
    codec = default_codec()
    for message, signals in _FRAMES.items():
        spec = codec.spec(message)
        if set(spec.signals) != signals:
            return f"the DBC's {message} has signals the fused loop does not know"
    # A frame the quarter car's plant sends and this loop does not would be missing from its
    # log (SecOC's go only with SecOC, which is never fused; the four-wheel car's are its own).
    wire = vehicle_description(FUSED_VEHICLE).wire
    plant_sends = {name for role in ("pedal", "inertial", "wheel_speeds", "truth")
                   for name in wire.messages(role)}
    if plant_sends != set(_FRAMES) - {wire.message("command")}:
        return "the quarter car's plant sends frames the fused loop does not"
    if not plant_sends <= set(codec.sent_by("PLANT")):
        return "the DBC's plant does not send the frames the fused loop does"
    cmd = codec.spec("BrakeTorqueCmd")
    if any(not s.covers_its_field for n, s in cmd.signals.items() if n != "TorqueRequest"):
        return "a BrakeTorqueCmd signal other than TorqueRequest has a narrower range"
    return None


def unavailable_reason(ecu: object, *, open_loop: bool = False, secoc: bool = False,
                       loop: str | None = None, stepper: str | None = None,
                       vehicle_mismatch: Callable[[], str | None] | None = None) -> str | None:
    """Why a run of ``ecu`` cannot go through the fused loop, or None when it can.

    Parameters
    ----------
    ecu : object
        The in-process ECU application (None for open loop).
    open_loop, secoc : bool
        Whether the run is open loop, or runs with SecOC.
    loop : {"fused", "python"}, optional
        The loop asked for; by default ``ABS_BENCH_INPROCESS_LOOP``'s, else ``fused``.
    stepper : {"c", "python"}, optional
        The plant stepper asked for (:func:`abs_plant.c_stepper.resolve_stepper`); the fused
        loop is the compiled one's.
    vehicle_mismatch : callable, optional
        Why the built module does not fit the run's vehicle (None when it does); by default
        the quarter car's check (:mod:`abs_bench.runs.closed_loop_four_wheel` has the other).

    Raises
    ------
    BenchError
        ``loop`` or ``ABS_BENCH_INPROCESS_LOOP`` is neither ``fused`` nor ``python``.
    """
    if loop is not None and loop not in LOOPS:
        raise BenchError(f"Expected an in-process loop among {', '.join(LOOPS)}, but got "
                         f"{loop!r}.")
    from_env = os.environ.get(LOOP_ENV) or None
    if loop is None and from_env is not None and from_env not in LOOPS:
        raise BenchError(f"Expected {LOOP_ENV} among {', '.join(LOOPS)}, but got {from_env!r}.")
    chosen = loop or from_env or "fused"
    if chosen == "python":
        return "the Python loop was asked for" if loop else f"{LOOP_ENV}=python"
    if open_loop or ecu is None:
        return "an open-loop run"
    if isinstance(ecu, EcuApp):
        return "the Python firmware core"
    if type(ecu) is not CEcuApp:
        return f"the ECU application ({type(ecu).__name__}) is not the C firmware's CEcuApp"
    if secoc or ecu.secoc is not None:
        return "SecOC"
    if ecu.variant != "release":
        return f"the C firmware's {ecu.variant} build"
    try:
        resolved = resolve_stepper(stepper)
    except PlantError:
        resolved = "unknown"  # the Python run raises the plant's own error
    if resolved != "c":
        return "the Python plant stepper"
    mismatch = (vehicle_mismatch or _module_mismatch)()
    if mismatch is not None:
        return mismatch
    ffi, _lib = load()
    if ffi.sizeof("abs_app_t") != ecu.ffi.sizeof("abs_app_t"):
        return "the fused loop's abs_app_t differs from the SIL library's"
    return None


@dataclass(frozen=True)
class FusedRun:
    """What a fused run hands back (:class:`abs_bench.runs.inprocess.RunResult`'s content)."""

    trace: NDArray[np.void]
    summary: dict[str, Any]
    frames: int
    costs: dict[str, Any] | None = None
    """A timed run's nanoseconds by part (:meth:`CostSamples.result`), else None."""


def signal_fields(spec: SignalSpec) -> dict[str, Any]:
    """A ``closed_loop_signal_t``'s fields from the codec's description of the signal."""
    low, high = spec.scaled_open_range
    return {"scale": spec.scale, "offset": spec.offset, "low": low, "high": high,
            "minimum": spec.minimum, "maximum": spec.maximum,
            "raw_min": spec.raw_minimum, "raw_max": spec.raw_maximum}


@cache
def _wire(tick_s: float) -> dict[str, Any]:
    """closed_loop_wire_t from the DBC, as PlantApp reads it (built once per control tick)."""
    codec = default_codec()
    fields: dict[str, Any] = {
        name: signal_fields(codec.spec(message).signals[signal])
        for name, message, signal in _WIRE_SIGNALS}
    ws = codec.spec("WheelSpeed").signals
    fields.update(
        wheel_speed_max_rad_s=ws["WheelAngularSpeed"].maximum,
        vehicle_speed_max_m_s=ws["VehicleSpeed"].maximum,
        pedal_every_ticks=cycle_in_ticks(codec, "DriverBrakeDemand", tick_s),
        truth_every_ticks=cycle_in_ticks(codec, "PlantTruthKinematics", tick_s),
        run_state_code=[codec.value_of("PlantTruthKinematics", "RunState", RUN_STATE_NAMES[r])
                        for r in (None, EndReason.STOPPED, EndReason.END_TIME)],
    )
    return fields


def _frame_capacity(wire: dict[str, Any], end_tick: int, max_replies: int) -> int:
    """Frames a run can exchange at most: the plant's (a WheelSpeed every tick, a pedal frame
    every pedal cycle, two truth frames every truth cycle and at the end), each answered by at
    most ``max_replies`` frames (a run that needs more falls back: it never loses one)."""
    ticks = end_tick + 1
    plant = (ticks + (end_tick // wire["pedal_every_ticks"] + 1)
             + 2 * (end_tick // wire["truth_every_ticks"] + 2))
    return int(plant * (1 + max_replies))


def run_fused(
    scenario: Scenario,
    ecu: CEcuApp,
    *,
    listener: FrameListener | None = None,
    on_tick: Callable[[Any], None] | None = None,
    timed: bool = False,
) -> FusedRun | None:
    """Run ``scenario`` against ``ecu`` in the fused loop (check :func:`unavailable_reason`).

    Parameters
    ----------
    scenario : Scenario
    ecu : CEcuApp
        Goes on from where the run ended, as after a Python-driven run.
    listener : FrameListener, optional
        Sees every frame with its simulated time, in the bus's order, after the run.
    on_tick : callable, optional
        Called every :data:`CHUNK_TICKS` ticks and at the end with an object whose ``tick``
        is the tick reached (progress bars).
    timed : bool
        Read the clock around the loop's parts (:class:`CostSamples`; the bench's breakdown).

    Returns
    -------
    FusedRun or None
        None when a value the DBC cannot carry stopped the run: nothing was changed, and the
        caller runs it the Python way (which says what the value was).

    Raises
    ------
    ScenarioError
        The scenario does not fit the wire (as :class:`~abs_plant.app.PlantApp` refuses it).
    """
    ffi, lib = load()
    codec = default_codec()
    check_scenario_fits_the_wire(scenario, codec)
    tick_s = scenario.control_tick_s
    end_tick = scenario.end_tick
    segments = scenario.road.segments
    plant = QuarterCarPlant(scenario)  # the initial truth, exactly as the Python run has it
    truth = plant.state
    actuator = HydraulicActuator(scenario.params, tick_s, scenario.substeps)
    driver = Driver(ffi, lib, ecu, listener=listener, on_tick=on_tick, timed=timed)
    new = driver.new
    generator = sensor_noise_generator(scenario)
    normals = (None if generator is None
               else np.ascontiguousarray(generator.standard_normal(2 * (end_tick + 1))))
    pedal = scenario.pedal.breakpoints
    c_scenario = new("closed_loop_scenario_t *", {
        "tick_s": tick_s, "substeps": scenario.substeps, "end_tick": end_tick,
        "stop_speed_m_s": scenario.stop_speed_m_s,
        "road": driver.road(segments, [surface_code(codec, s.name) for _, s in segments]),
        "pedal_t_s": new("double[]", [t for t, _ in pedal]),
        "pedal_nm": new("double[]", [q for _, q in pedal]),
        "pedal_points": len(pedal),
        "normals": ffi.NULL if normals is None else ffi.from_buffer("double[]", normals),
        "vehicle_noise_m_s": scenario.vehicle_speed_noise_m_s,
        "wheel_noise_rad_s": scenario.wheel_speed_noise_rad_s,
    })
    wire_fields = _wire(tick_s)
    wire = new("closed_loop_wire_t *", wire_fields)
    chunk = driver.chunk
    rows = chunk + 2
    columns = {name: np.zeros(rows, dtype=TRACE_DTYPE[name]) for name in TRACE_DTYPE.names or ()}
    pointers = dict(ffi.typeof("closed_loop_trace_t").fields)
    # The numpy columns (kept alive by ``columns``) are the C arrays the loop writes into.
    trace_fields: dict[str, Any] = {
        name: ffi.cast(pointers[name].type, ffi.from_buffer(column))
        for name, column in columns.items()}
    loop = new("closed_loop_t *", {
        "truth": {"vehicle_speed_m_s": truth.vehicle_speed_m_s,
                  "wheel_speed_rad_s": truth.wheel_speed_rad_s,
                  "distance_m": truth.distance_m, "wheel_locked": truth.wheel_locked},
        "params": params_fields(QuarterCarParams.from_params(scenario.params, segments[0][1])),
        "actuator": actuator_fields(actuator, new("double[]", actuator.lag_ticks[0] + 1),
                                    new("int[]", list(actuator.lag_ticks))),
        "starts_nm": new("double[]", scenario.substeps),
        "targets_nm": new("double[]", scenario.substeps),
        "trace": {**trace_fields, "capacity": rows, "rows": 0},
        "exchange": driver.exchange_fields(_frame_capacity(wire_fields, chunk,
                                                           lib.ABS_APP_MAX_OUT)),
    })
    lib.closed_loop_begin(loop, c_scenario)
    recorder = TraceRecorder(TRACE_DTYPE)
    block = np.empty(rows, dtype=TRACE_DTYPE)

    def drain() -> None:
        count = int(loop.trace.rows)
        for name, column in columns.items():
            block[name][:count] = column[:count]
        recorder.extend(block[:count])
        loop.trace.rows = 0

    return driver.run(loop, lambda: lib.closed_loop_run(loop, c_scenario, wire, chunk), drain,
                      recorder, plant_vehicle(FUSED_VEHICLE), scenario)


class Driver:
    """What a fused run of either vehicle does around its C loop: the ECU's state copied into
    the loop's ``closed_loop_exchange_t`` and back once the run is whole; the loop run a chunk
    of ticks at a time into buffers of a chunk's size (memory stays bounded whatever the run's
    length), after each the vehicle's buffers drained, the costs and frames taken and
    ``on_tick`` told (with this object: its ``tick`` is the tick reached); at the end the frames
    handed to the listener. ``ecu``, ``listener``, ``on_tick``, ``timed``: :func:`run_fused`'s.
    """

    def __init__(self, ffi: Any, lib: Any, ecu: CEcuApp, *, listener: FrameListener | None,
                 on_tick: Callable[[Any], None] | None, timed: bool) -> None:
        self._ffi, self._lib, self._ecu = ffi, lib, ecu
        self._listener, self._on_tick = listener, on_tick
        self.chunk = CHUNK_TICKS if on_tick is not None else FUSED_CHUNK_TICKS
        self.tick = 0
        self.costs = CostSamples(ffi, timed, self.chunk)
        self._frames = ffi.NULL
        self._spill = None if listener is None else FrameSpill(ffi, lib)
        self._keep: list[Any] = []  # C arrays the structs point into, alive as long as this

    def new(self, ctype: str, init: Any) -> Any:
        """``ffi.new``, kept alive for the run."""
        self._keep.append(self._ffi.new(ctype, init))
        return self._keep[-1]

    def road(self, segments: Sequence[tuple[float, Surface]], codes: list[int]
             ) -> dict[str, Any]:
        """A ``closed_loop_road_t`` of ``segments`` with each one's code on the wire."""
        return {"start_m": self.new("double[]", [start for start, _ in segments]),
                "surface": self.new("plant_surface_t[]",
                                    [{"a": s.a, "b": s.b, "c": s.c} for _, s in segments]),
                "code": self.new("int32_t[]", codes), "segments": len(segments)}

    def exchange_fields(self, frame_capacity: int) -> dict[str, Any]:
        """The initial ``closed_loop_exchange_t``, room for ``frame_capacity`` frames a chunk
        (both ways) when there is a listener."""
        if self._listener is None:
            frame_capacity = 0
        else:
            self._frames = self.new("closed_loop_frame_t[]", frame_capacity)
        return {"frames": self._frames, "frame_capacity": frame_capacity,
                "costs": self.costs.fields()}

    def run(self, loop: Any, run_chunk: Callable[[], int], drain: Callable[[], None],
            recorder: TraceRecorder, entry: VehicleEntry, scenario: Any,
            clamped: Callable[[], Counter[str]] = Counter) -> FusedRun | None:
        """Run ``loop`` to its end (``run_chunk`` calls the C, ``drain`` empties the vehicle's
        buffers into ``recorder``); None when a value the DBC cannot carry stopped it (the ECU's
        own state was not touched: the caller starts afresh). ``clamped``: the truth values the
        loop clamped, read at the end."""
        ffi, exchange, size = self._ffi, loop.exchange, self._ffi.sizeof("abs_app_t")
        ecu_state = ffi.addressof(loop, "exchange", "ecu")
        ffi.memmove(ecu_state, self._ecu.ffi.buffer(self._ecu.app_struct, size), size)
        while True:
            status = run_chunk()
            if status < 0:
                return None
            drain()
            self.costs.take(exchange.costs)
            if self._spill is not None:
                self._spill.extend(self._frames, int(exchange.frames_recorded))
                exchange.frames_recorded = 0
            if self._on_tick is not None:
                self.tick = int(loop.tick)
                self._on_tick(self)
            if status == self._lib.CLOSED_LOOP_DONE:
                break
        # The run is whole: the ECU app goes on from its end, as after a Python-driven run.
        self._ecu.ffi.memmove(self._ecu.app_struct, ffi.buffer(ecu_state, size), size)
        self._ecu.ticks += int(exchange.ecu_ticks)
        c = exchange.commands
        stats = CommandStats(received=int(c.received), invalid=int(c.invalid), late=int(c.late),
                             missed=int(c.missed), foreign=int(c.foreign))
        trace = recorder.to_array()
        summary = run_summary(entry, trace, _END_REASONS[int(loop.end_reason)], scenario, stats,
                              clamped())
        if self._spill is not None and self._listener is not None:
            self._spill.replay(self._listener)
        return FusedRun(trace, summary, int(exchange.frames_exchanged),
                        self.costs.result(exchange.costs))


class CostSamples:
    """A timed run's ``closed_loop_costs_t``: its per-tick samples, taken after each call.

    Parameters
    ----------
    ffi : the module's FFI
    timed : bool
        False: no clock is read (:meth:`fields` says so to the C).
    chunk : int
        Ticks per call into C.
    """

    def __init__(self, ffi: Any, timed: bool, chunk: int) -> None:
        self._ffi = ffi
        self.timed = timed
        self._chunk = chunk
        self._buffer = ffi.new("int64_t[]", 3 * chunk) if timed else ffi.NULL
        self._taken: list[NDArray[np.int64]] = []

    def fields(self) -> dict[str, Any]:
        """The initial ``closed_loop_costs_t``."""
        return {"timed": self.timed, "samples": self._buffer,
                "sample_capacity": self._chunk if self.timed else 0}

    def take(self, costs: Any) -> None:
        """Keep the samples of the last call, and empty the C's buffer."""
        count = int(costs.sampled)
        if self.timed and count:
            self._taken.append(np.frombuffer(self._ffi.buffer(self._buffer, 3 * 8 * count),
                                             dtype=np.int64).reshape(count, 3).copy())
        costs.sampled = 0

    def result(self, costs: Any) -> dict[str, Any] | None:
        """The totals [ns] and ``per_tick_ns`` (ticks × (whole, plant, firmware)), or None."""
        if not self.timed:
            return None
        return {"total_ns": int(costs.total_ns), "plant_ns": int(costs.plant_ns),
                "firmware_ns": int(costs.firmware_ns), "cpu_ns": int(costs.cpu_ns),
                "per_tick_ns": (np.concatenate(self._taken) if self._taken
                                else np.zeros((0, 3), dtype=np.int64))}


class FrameSpill:
    """The frames of a fused run, kept in a scratch file until the run is whole (a run that
    falls back to Python has handed none out), then handed to the listener in their order."""

    def __init__(self, ffi: Any, lib: Any) -> None:
        frame = ffi.offsetof("closed_loop_frame_t", "frame")
        self._ffi = ffi
        self._size = ffi.sizeof("closed_loop_frame_t")
        self.dtype = np.dtype({
            "names": ["t_s", "id", "len", "data", "sender"],
            "formats": ["<f8", "<u4", "u1", ("u1", (int(lib.ABS_FRAME_MAX_LEN),)), "u1"],
            "offsets": [ffi.offsetof("closed_loop_frame_t", "t_s"),
                        frame + ffi.offsetof("abs_frame_t", "id"),
                        frame + ffi.offsetof("abs_frame_t", "len"),
                        frame + ffi.offsetof("abs_frame_t", "data"),
                        ffi.offsetof("closed_loop_frame_t", "sender")],
            "itemsize": self._size})
        self._file = tempfile.TemporaryFile(prefix="abs-fused-frames-")  # noqa: SIM115
        self._count = 0

    def extend(self, frames: Any, count: int) -> None:
        self._file.write(self._ffi.buffer(frames, count * self._size))
        self._count += count

    def replay(self, listener: FrameListener) -> None:
        """Hand every frame to ``listener`` in the order it was exchanged, a chunk at a time
        (as whole blocks to a :class:`FrameBlockListener`)."""
        self._file.seek(0)
        left = self._count
        while left:
            block = np.fromfile(self._file, dtype=self.dtype, count=min(left, CHUNK_ROWS))
            left -= len(block)
            if isinstance(listener, FrameBlockListener):
                listener.take_frames(block)
                continue
            for t_s, frame_id, length, data, sender in block.tolist():
                listener(t_s, Frame(frame_id, bytes(data[:length])), _SENDERS[sender])
        self._file.close()
