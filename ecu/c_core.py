"""The C firmware on the host (SIL): :class:`CEcuApp` and :class:`CEcuCore`, drop-in for Python's.

One binding for every vehicle: :class:`CEcuApp` has :class:`~abs_ecu.app.EcuApp`'s interface
(``on_frame(Frame) -> list[Frame]``, ``on_watchdog()``, ``hello()``, ``status_frames(outputs)``,
``core.outputs``, ``ticks``, ``frames_ignored``), so the bench and the tests swap it in for the
Python one; :class:`CEcuCore` has :class:`~abs_ecu.core.EcuCore`'s (``receive``, ``pedal``,
``step``, ``watchdog``, ``outputs``) and takes the same options. The vehicle is a name: the C
firmware's own table (``abs_vehicle_by_name``) gives its ECU side, and the Python channel set
(:meth:`~abs_ecu.channel_sets.ChannelSet.calibrations`) the calibrations it runs on. Both give
``snapshot()``: every field of the C state the vehicle uses (its union members, its corners,
channels and streams) as ints, by the same names as :meth:`abs_ecu.core.EcuCore.snapshot`, so a
differential test compares them with ``==``.

Binding: cffi in API mode, chosen by measurement over ctypes (``python -m
abs_ecu.c_core --measure-binding`` prints both, in one run). API mode compiles a CPython
extension that calls the C functions directly with the argument conversions generated at build
time; ctypes converts every argument at run time through libffi. On one ``on_frame`` (call,
conversions, the C tick, building the reply frames) cffi API mode measures the faster of the
two (the command prints this machine's figures). API mode also checks the
declarations against the headers when it compiles, where ctypes would trust a hand-written
mirror of every struct, and it reads the state structs by field name, which is what
:meth:`CEcuCore.snapshot` walks.

The library is built on first use if missing or stale (:func:`abs_ecu.c_build.build_sil`;
``scripts/setup`` builds it once), in the variant named by ``variant`` (``release`` by
default; the tests also load ``coverage``, ``broken`` and ``ubsan``).
"""

from __future__ import annotations

import enum
import importlib.machinery
import importlib.util
import struct
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import cache
from types import MappingProxyType
from typing import Any

from abs_dbc import Frame
from abs_dbc.secoc_nodes import EcuSecOC
from abs_ecu import c_build
from abs_ecu.c_calibration import c_calibration_values, c_four_wheel_calibration_values
from abs_ecu.calibration import Calibration, default_calibration
from abs_ecu.channel_sets import SELECT_LOW, EcuOptions, channel_set
from abs_ecu.codes import AbsState
from abs_ecu.controller import FlcVzlcFixedSettings
from abs_ecu.core import CoreOutputs
from abs_ecu.errors import EcuError
from abs_ecu.four_wheel_calibration import FourWheelCalibration
from abs_ecu.settings import ControllerSettings
from abs_ecu.slip_target import ADAPTIVE, FIXED
from abs_ecu.supervision import ErrorCounters, Sample, StreamCounters
from abs_ecu.valve_calibration import ValveCalibration
from abs_ecu.variants import CONTROLLERS, controller_settings


@dataclass(frozen=True)
class CController:
    """A controller of the C firmware's ``ABS_CONTROLLER_LIST`` (``ecu/c/abs_controllers.h``).

    Attributes
    ----------
    id : int
        Its index in the table: what the C inits take.
    state_member : str
        Its member of ``abs_controller_state_t`` (the state a snapshot reads).
    """

    id: int
    state_member: str


@cache
def c_controllers(variant: str = "release") -> Mapping[str, CController]:
    """The C firmware's controllers by ``--controller`` name, read from its table."""
    ffi, lib = load_sil(variant)
    found: dict[str, CController] = {}
    index = 0
    while (api := lib.abs_controller_by_id(index)) != ffi.NULL:
        found[ffi.string(api.name).decode()] = CController(
            index, ffi.string(api.state_member).decode())
        index += 1
    return MappingProxyType(found)


def c_controller(name: str, variant: str = "release") -> CController:
    """The C controller called ``name``.

    Raises
    ------
    CCoreError
        The Python firmware or the C table has no controller of that name.
    """
    table = c_controllers(variant)
    if name not in CONTROLLERS or name not in table:
        raise CCoreError(f"Expected a controller among {', '.join(table)}, but got {name!r}.")
    return table[name]

_INIT_ERRORS = {
    1: "a control tick within [1, 10000] µs",
    2: "a calibration inside the C core's domain (torque_max_dnm <= 65535, debounce_limit "
       "<= 255, at most 8 schedule points, first_build_rate_shift <= 8, schedule switches 0 or 1)",
    3: "per-tick rate limits that fit an int32",
    4: "a friction window of at most 255 ticks",
    5: "a zero within [22643, 31038] (0.691 … 0.9472)",
    6: "PID gains whose A0..A2 fit 2^28 and a speed reference <= 2^17",
    7: "a bang-bang rate within [1, 2^20]",
    8: "a known controller variant",
    9: "T_max equal to the DBC's command torque maximum and a tick dividing the status cycle",
    10: "a four-wheel calibration inside the C domain (curves of 2..24 points, shifts within "
        "[0, 8], a dead time of at most 32 ticks)",
    11: "the vehicle calibration an adaptive slip target needs",
    12: "a vehicle whose wire has a valve command and a control tick of whole valve steps, no "
        "more than its on-time signals carry",
}


class CCoreError(EcuError, ValueError):
    """The C firmware refused its configuration (the message says which check)."""


@cache
def load_sil(variant: str = "release") -> tuple[Any, Any]:
    """(ffi, lib) of the SIL library variant, built if needed."""
    build = c_build.build_sil(variant)
    name = c_build.module_name(variant)
    loader = importlib.machinery.ExtensionFileLoader(name, str(build.artefact))
    spec = importlib.util.spec_from_file_location(name, str(build.artefact), loader=loader)
    if spec is None:  # pragma: no cover - only for a broken file system
        raise c_build.CBuildError(f"Cannot load {build.artefact}")
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return module.ffi, module.lib


def calibration_struct(ffi: Any, cal: Calibration,
                       settings: Mapping[str, ControllerSettings] | None = None) -> Any:
    """A new ``abs_calibration_t`` holding ``cal`` and the variants' settings (the generator's
    mapping, :func:`abs_ecu.c_calibration.c_calibration_values`)."""
    struct = ffi.new("abs_calibration_t *")
    for name, value in c_calibration_values(cal, settings).items():
        if name in ("z0_schedule", "gain_schedule"):
            for i, point in enumerate(value):
                for key, item in point.items():
                    setattr(getattr(struct, name)[i], key, item)
        elif name == "surface_mu_q14":
            for i, item in enumerate(value):
                struct.surface_mu_q14[i] = item
        else:
            setattr(struct, name, value)
    return struct


def vehicle_calibration_struct(ffi: Any, fw: FourWheelCalibration) -> Any:
    """A new ``abs_fw_calibration_t`` holding ``fw``, the vehicle's own calibration
    (:attr:`~abs_ecu.channel_sets.Calibrations.vehicle`)."""
    struct = ffi.new("abs_fw_calibration_t *")
    values = c_four_wheel_calibration_values(fw)
    for name, value in values.items():
        if name != "classes":
            setattr(struct, name, value)
    for c, cls_values in enumerate(values["classes"]):
        cls = struct.classes[c]
        cls.count, cls.target_q15 = cls_values["count"], cls_values["target_q15"]
        for i, (slip, mu) in enumerate(zip(cls_values["slip_q15"], cls_values["mu_q14"],
                                           strict=True)):
            cls.slip_q15[i] = slip
            cls.mu_q14[i] = mu
    return struct


_PRIMITIVE_FORMATS = {
    "uint8_t": "B", "int8_t": "b", "uint16_t": "H", "int16_t": "h", "uint32_t": "I",
    "int32_t": "i", "_Bool": "?",
}
#: The state's arrays sized for the largest vehicle, by field name, and what their entries
#: count: a vehicle uses the first ``corners``, ``channels``, ``streams`` or ``wheels`` (the
#: driving stream's wheels judged one by one: none where the frame is one value) of them.
_SIZED_BY = {"streams": "streams", "targets": "corners", "slips_q15": "corners",
             "torque_dnm": "corners", "slip_q15": "corners", "controllers": "channels",
             "commands_dnm": "channels", "first_build": "channels", "channels": "channels",
             "wheels": "wheels"}


@dataclass(frozen=True)
class _Shape:
    """What of ``abs_core_state_t`` a configured core uses: its union members and counts."""

    members: tuple[tuple[str, str], ...]  # union field → member ("" : none)
    counts: tuple[tuple[str, int], ...]  # corners, channels, streams


def _leaves(ffi: Any, ctype: Any, base: int, prefix: str, shape: _Shape,
            out: list[tuple[str, int, str]]) -> None:
    """(name, byte offset, struct format) of every primitive field below ``ctype`` that the
    core of ``shape`` uses."""
    name = prefix[:-1].rsplit(".", 1)[-1]
    if ctype.kind == "array":
        item = ctype.item
        step = ffi.sizeof(item)
        length = dict(shape.counts).get(_SIZED_BY.get(name, ""), ctype.length)
        for i in range(length):
            _leaves(ffi, item, base + i * step, f"{prefix[:-1]}[{i}].", shape, out)
        return
    if ctype.kind in ("struct", "union"):
        member = dict(shape.members).get(name.split("[")[0])
        for field_name, field in ctype.fields:
            if ctype.kind == "union" and field_name != member:
                continue
            _leaves(ffi, field.type, base + field.offset, f"{prefix}{field_name}.", shape, out)
        return
    out.append((prefix[:-1], base, _PRIMITIVE_FORMATS[ctype.cname]))


@cache
def _state_layout(ffi: Any, shape: _Shape) -> tuple[tuple[str, ...], struct.Struct]:
    """Field names and one precompiled unpacker of the ``abs_core_state_t`` of ``shape``."""
    leaves: list[tuple[str, int, str]] = []
    _leaves(ffi, ffi.typeof("abs_core_state_t"), 0, "", shape, leaves)
    leaves.sort(key=lambda leaf: leaf[1])
    fmt, position = "<", 0
    for _name, offset, code in leaves:
        fmt += "x" * (offset - position) + code
        position = offset + struct.calcsize("<" + code)
    return tuple(name for name, _, _ in leaves), struct.Struct(fmt)


def state_leaf_bytes(ffi: Any, core: Any) -> dict[str, int]:
    """Bytes (C widths, no padding) of each used field of a C core's state, by name."""
    leaves: list[tuple[str, int, str]] = []
    _leaves(ffi, ffi.typeof("abs_core_state_t"), 0, "", _shape(ffi, core), leaves)
    return {name: struct.calcsize("<" + code) for name, _, code in leaves}


def _shape(ffi: Any, core: Any) -> _Shape:
    cfg = core.config
    members = (("controllers", ffi.string(cfg.controller_api.state_member).decode()),
               ("speed", ffi.string(cfg.speed_api.state_member).decode()),
               ("entry", ffi.string(cfg.entry_api.state_member).decode()),
               ("observer", ffi.string(cfg.observer_api.state_member).decode()))
    return _Shape(members, (("corners", cfg.corners), ("channels", cfg.channels),
                            ("streams", cfg.supervisor.count),
                            ("wheels", cfg.supervisor.wheels.count)))


def error_counters(k: Any, streams: int) -> ErrorCounters:
    """An ``abs_error_counters_t`` of ``streams`` streams as the Python record."""
    return ErrorCounters(
        [StreamCounters(s.crc, s.counter, s.length, s.implausible, s.timeouts)
         for s in k.streams[0:streams]], k.fault_entries, k.total)


def c_sample(struct: Any, sample: Sample) -> Any:
    """``struct`` (an ``abs_sample_t *``) holding ``sample``, the unused values 0."""
    struct.rx, struct.counter = int(sample.rx), sample.counter
    values = (*sample.values, 0, 0, 0, 0)
    for i in range(4):
        struct.values[i] = values[i]
    return struct


class _Configuration:
    """The C structs a core is initialised from (kept alive as long as the core: it points to
    them), built from the options as the Python channel set builds its parts."""

    def __init__(self, ffi: Any, lib: Any, vehicle: str, options: EcuOptions) -> None:
        if not isinstance(options.controller, str):
            raise CCoreError("Expected a controller name for the C firmware, but got a ready "
                             "Python controller.")
        channels = channel_set(vehicle)
        channels.check(options)
        self.vehicle = lib.abs_vehicle_by_name(vehicle.encode())
        if self.vehicle == ffi.NULL:
            raise CCoreError(f"Expected a vehicle of the C firmware, but got {vehicle!r}.")
        self.fault_codes = channels.fault_codes
        controller = options.controller
        chosen_id = c_controller(controller).id
        cals = channels.calibrations(options)
        front, rear = cals.front, cals.rear
        slip_target = options.slip_target or channels.default_slip_target
        chosen = (options.settings if isinstance(options.settings, ControllerSettings)
                  else controller_settings(controller, front, options.settings))
        z0 = -1
        if isinstance(chosen, FlcVzlcFixedSettings) and chosen.z0_q15 is not None:
            z0 = chosen.z0_q15
        # The packaged const block when it holds the configuration, else a struct filled here.
        packaged = front == default_calibration() and chosen.changed(
            {"z0_q15": None} if z0 != -1 else {}, "the fixed zero") == controller_settings(
            controller, front)
        self.cal = (ffi.addressof(lib.abs_calibration_default) if packaged
                    else calibration_struct(ffi, front, {controller: chosen}))
        self.rear = self.cal if rear is front else calibration_struct(ffi, rear,
                                                                      {controller: chosen})
        self.fw = (ffi.NULL if cals.vehicle is None
                   else vehicle_calibration_struct(ffi, cals.vehicle))
        self.cals = ffi.new("abs_core_calibrations_t *", {
            "cal": [self.cal, self.rear], "fw": self.fw,
            "table": ffi.addressof(lib.abs_fuzzy_table_default)})
        self.options = ffi.new("abs_core_options_t *", {
            "tick_us": options.tick_us, "controller": chosen_id, "z0_fixed_q15": z0,
            "adaptive": {ADAPTIVE: 1, FIXED: 0}[slip_target],
            "rear_axle": {None: -1, SELECT_LOW: 1}.get(options.rear_axle, 0)})
        self.calibration = front


def _check_init(status: int, what: str) -> None:
    if status != 0:
        raise CCoreError(f"Expected {_INIT_ERRORS.get(status, 'a valid configuration')} for "
                         f"the C {what}, but its init refused the configuration "
                         f"(code {status}).")


class CEcuCore:
    """The C core with :class:`~abs_ecu.core.EcuCore`'s interface (module docstring).

    Parameters are :class:`~abs_ecu.core.EcuCore`'s, and ``variant``: the SIL build variant
    (:data:`abs_ecu.c_build.VARIANTS`). The settings reach the C through the calibration
    struct and, for ``flc-vzlc-fixed``'s zero, the options.
    """

    def __init__(
        self,
        calibration: Calibration | None = None,
        tick_us: int = 1000,
        controller: str = "flc-vzlc",
        settings: ControllerSettings | Mapping[str, int] | None = None,
        slip_target: str | None = None,
        *,
        vehicle: str = "quarter-car",
        rear_axle: str | None = None,
        vehicle_calibration: Any = None,
        variant: str = "release",
        core_pointer: Any = None,
        configuration: _Configuration | None = None,
    ) -> None:
        self.ffi, self.lib = ffi, lib = load_sil(variant)
        self.vehicle = vehicle
        self.tick_us = tick_us
        self.controller_name = controller
        if configuration is None:
            configuration = _Configuration(ffi, lib, vehicle, EcuOptions(
                calibration, tick_us, controller, settings, slip_target, rear_axle,
                vehicle_calibration))
        self._configuration = configuration
        self.calibration = configuration.calibration
        self.fault_codes = configuration.fault_codes
        if core_pointer is not None:
            self._core = core_pointer
        else:
            self._core = ffi.new("abs_core_t *")
            v = configuration.vehicle
            _check_init(lib.abs_core_init(self._core, v.core_parts, v.input_count,
                                          configuration.cals, configuration.options), "core")
        self._roles = {role: i for i, role in enumerate(channel_set(vehicle).streams)}
        self._sample = ffi.new("abs_sample_t *")
        self._out = ffi.new("abs_core_outputs_t *")

    def receive(self, role: str, sample: Sample) -> None:
        """Take a frame of a stream other than the wheel speeds (between ticks)."""
        self.lib.abs_core_receive(self._core, self._roles[role], c_sample(self._sample, sample))

    def pedal(self, sample: Sample) -> None:
        """Take a driver demand sample (between ticks)."""
        self.receive("pedal", sample)

    def step(self, sample: Sample) -> CoreOutputs:
        """One control tick."""
        self.lib.abs_core_step(self._core, c_sample(self._sample, sample), self._out)
        return self._outputs()

    def watchdog(self) -> CoreOutputs:
        """The node's watchdog expired."""
        self.lib.abs_core_watchdog(self._core, self._out)
        return self._outputs()

    @property
    def outputs(self) -> CoreOutputs:
        """The latest outputs."""
        self.lib.abs_core_outputs(self._core, self._out)
        return self._outputs()

    def _outputs(self) -> CoreOutputs:
        c = self._out
        cfg = self._core.config
        corners = cfg.corners
        return CoreOutputs(
            torque_dnm=tuple(c.torque_dnm[0:corners]), active_mask=c.active_mask,
            state=AbsState(c.state), fault_code=self.fault_codes(c.fault_code),
            slip_q15=tuple(c.slip_q15[0:corners]),
            slip_target_q15=tuple(c.slip_target_q15[0:corners]),
            surface_class=tuple(c.surface_class[0:corners]),
            wheel_mu_q14=tuple(c.wheel_mu_q14[0:corners]), vehicle_mu_q14=c.vehicle_mu_q14,
            vehicle_surface_class=c.vehicle_surface_class, z0_q15=c.z0_q15,
            ref_speed_mm_s=c.ref_speed_mm_s, ref_state=c.ref_state,
            ref_age_ticks=c.ref_age_ticks, ref_decel_mm_s2=c.ref_decel_mm_s2,
            mu_split=c.mu_split, counters=error_counters(c.counters, cfg.supervisor.count))

    def c_outputs(self, outputs: CoreOutputs) -> Any:
        """A new ``abs_core_outputs_t *`` holding ``outputs`` (the Python record)."""
        c = self.ffi.new("abs_core_outputs_t *")
        for name in ("torque_dnm", "slip_q15", "slip_target_q15", "surface_class",
                     "wheel_mu_q14"):
            for i, value in enumerate(getattr(outputs, name)):
                getattr(c, name)[i] = value
        for name in ("active_mask", "state", "fault_code", "vehicle_mu_q14",
                     "vehicle_surface_class", "z0_q15", "ref_speed_mm_s", "ref_state",
                     "ref_age_ticks", "ref_decel_mm_s2", "mu_split"):
            setattr(c, name, int(getattr(outputs, name)))
        k = outputs.counters
        for i, record in enumerate(k.streams):
            for name in record.__dataclass_fields__:
                setattr(c.counters.streams[i], name, getattr(record, name))
        c.counters.fault_entries, c.counters.total = k.fault_entries, k.total
        return c

    @property
    def fault_code(self) -> enum.IntEnum:
        return self.outputs.fault_code

    def snapshot(self) -> dict[str, int]:
        """Every used field of the C state (``abs_core_state_t``) as ints, by the Python's
        names (:meth:`abs_ecu.core.EcuCore.snapshot`)."""
        names, unpacker = _state_layout(self.ffi, _shape(self.ffi, self._core))
        raw = self.ffi.buffer(self.ffi.addressof(self._core.state))
        return dict(zip(names, unpacker.unpack_from(raw), strict=True))

    def state_leaf_bytes(self) -> dict[str, int]:
        """Bytes of each used field of the state (``tests/ecu/test_state_size.py``)."""
        return state_leaf_bytes(self.ffi, self._core)


class CEcuApp:
    """The C app with :class:`~abs_ecu.app.EcuApp`'s interface (module docstring).

    Parameters are :class:`CEcuCore`'s, ``secoc``: the SecOC layer
    (:class:`abs_dbc.secoc_nodes.EcuSecOC`) or None, as :class:`~abs_ecu.app.EcuApp` takes it,
    and ``valves``: the calibration of the C app's valve control (``abs_app_use_valves``: each
    tick's command preceded by the valve command, as :class:`~abs_ecu.app.EcuApp` does with a
    :class:`~abs_ecu.valve_control.ValveControl`), None: torque commands only.
    The SecOC layer lives in this Python binding, around the C app: the C firmware itself does
    not know SecOC (it sees the plain frames an authentic secured frame carries), so SIL runs
    with SecOC on and off drive the very same C code.
    """

    def __init__(
        self,
        calibration: Calibration | None = None,
        tick_us: int = 1000,
        controller: str = "flc-vzlc",
        settings: ControllerSettings | Mapping[str, int] | None = None,
        slip_target: str | None = None,
        *,
        vehicle: str = "quarter-car",
        rear_axle: str | None = None,
        vehicle_calibration: Any = None,
        variant: str = "release",
        secoc: EcuSecOC | None = None,
        valves: ValveCalibration | None = None,
    ) -> None:
        self.secoc = secoc
        #: The SIL build variant this app runs (:data:`abs_ecu.c_build.VARIANTS`).
        self.variant = variant
        self.vehicle = vehicle
        ffi, lib = self.ffi, self.lib = load_sil(variant)
        configuration = _Configuration(ffi, lib, vehicle, EcuOptions(
            calibration, tick_us, controller, settings, slip_target, rear_axle,
            vehicle_calibration))
        self._app = ffi.new("abs_app_t *")
        _check_init(lib.abs_app_init(self._app, configuration.vehicle, configuration.cals,
                                     configuration.options), "app")
        if valves is not None:
            from abs_ecu.c_valve_control import valve_calibration_struct

            _check_init(lib.abs_app_use_valves(self._app, valve_calibration_struct(ffi, valves)),
                        "app's valve control")
        self.core = CEcuCore(tick_us=tick_us, controller=controller, vehicle=vehicle,
                             variant=variant, core_pointer=ffi.addressof(self._app.core),
                             configuration=configuration)
        self._out = ffi.new(f"abs_frame_t[{lib.ABS_APP_MAX_OUT}]")
        self._buffer = ffi.buffer
        self._on_frame = lib.abs_app_on_frame
        self.ticks = 0
        self._ws_id = int(configuration.vehicle.inputs[0].frame_id)

    @property
    def status_every(self) -> int:
        return int(self._app.status_every)

    @property
    def app_struct(self) -> Any:
        """The ``abs_app_t *`` this app runs on: every byte of the C app's state.

        The fused closed loop (:mod:`abs_bench.runs.closed_loop`) runs the same firmware on a
        copy of it and writes the copy back, so this app goes on from where the run ended.
        """
        return self._app

    @property
    def frames_ignored(self) -> int:
        return int(self._app.frames_ignored)

    @frames_ignored.setter
    def frames_ignored(self, value: int) -> None:
        # The node counts frames it drops before the app (error frames) here, as for EcuApp.
        self._app.frames_ignored = value

    def _frames(self, count: int) -> list[Frame]:
        out, buf = self._out, self._buffer
        return [Frame(out[i].id, buf(out[i].data, out[i].len)[:]) for i in range(count)]

    def on_frame(self, frame: Frame) -> list[Frame]:
        """Handle one received frame; returns the frames to send (possibly none)."""
        if self.secoc is not None:
            return self.secoc.around(frame, self._on_plain_frame)
        return self._on_plain_frame(frame)

    def _on_plain_frame(self, frame: Frame) -> list[Frame]:
        frame_id, data = frame
        count = self._on_frame(self._app, frame_id, data, len(data), self._out)
        if frame_id == self._ws_id:
            self.ticks += 1
        return self._frames(count) if count else []

    def on_watchdog(self) -> list[Frame]:
        """The node's watchdog expired: status frames."""
        frames = self._frames(self.lib.abs_app_on_watchdog(self._app, self._out))
        return frames if self.secoc is None else self.secoc.idle(frames)

    def hello(self) -> list[Frame]:
        """Status frames for start-up."""
        frames = self._frames(self.lib.abs_app_hello(self._app, self._out))
        return frames if self.secoc is None else self.secoc.idle(frames)

    def status_frames(self, outputs: CoreOutputs) -> list[Frame]:
        """The status frames for the given outputs."""
        return self._frames(self.lib.abs_app_status_frames(self._app, self.core.c_outputs(outputs),
                                                           self._out))

    def snapshot(self) -> dict[str, int]:
        """Every field of ``abs_app_t``'s state as ints, by the Python's names."""
        out = {f"core.state.{k}": v for k, v in self.core.snapshot().items()}
        out["frames_ignored"] = self.frames_ignored
        out["status_every"] = self.status_every
        out["status_phase"] = int(self._app.status_phase)
        if self._app.valves_on:
            v = self._app.valves
            for name in ("pressure_mbar", "inlet_opening", "outlet_opening"):
                out.update((f"valves.{name}[{i}]", int(x))
                           for i, x in enumerate(getattr(v, name)))
            out["valves.pump_ticks"] = int(v.pump_ticks)
        return out


# -- the binding measurement -------------------------------------------------------------------


def _median_us(call: Callable[[], object], count: int, repeats: int = 5) -> float:
    best = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(count):
            call()
        best.append((time.perf_counter() - start) / count * 1e6)
    return sorted(best)[len(best) // 2]


def measure_bindings(count: int = 20000) -> dict[str, float]:
    """Median µs per WheelSpeed ``on_frame`` through cffi (API mode), ctypes and Python."""
    import ctypes

    from abs_dbc import default_codec
    from abs_ecu.app import EcuApp

    codec = default_codec()
    frame = Frame(codec.frame_id("WheelSpeed"), codec.encode(
        "WheelSpeed", {"WheelSpeed_Counter": 0, "WheelAngularSpeed": 93750,
                       "VehicleSpeed": 30000}, scaling=False))
    cffi_app = CEcuApp()
    python_app = EcuApp()

    lib_path = c_build.build_ctypes_library().artefact
    clib = ctypes.CDLL(str(lib_path))

    class CFrame(ctypes.Structure):
        _fields_ = [("id", ctypes.c_uint32), ("len", ctypes.c_uint8),
                    ("data", ctypes.c_uint8 * 8)]

    class CCalibrations(ctypes.Structure):
        _fields_ = [("cal", ctypes.c_void_p * 2), ("fw", ctypes.c_void_p),
                    ("table", ctypes.c_void_p)]

    class COptions(ctypes.Structure):
        _fields_ = [(name, ctypes.c_int32) for name in ("tick_us", "controller", "z0_fixed_q15",
                                                        "adaptive", "rear_axle")]

    ffi, _lib = load_sil("release")
    app_buffer = ctypes.create_string_buffer(ffi.sizeof("abs_app_t"))
    clib.abs_app_init.argtypes = [ctypes.c_void_p] * 4
    clib.abs_app_on_frame.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.c_char_p,
                                      ctypes.c_uint32, ctypes.POINTER(CFrame)]
    clib.abs_app_on_frame.restype = ctypes.c_uint32
    cal = ctypes.addressof(ctypes.c_void_p.in_dll(clib, "abs_calibration_default"))
    cals = CCalibrations((ctypes.c_void_p * 2)(cal, cal), None, ctypes.addressof(
        ctypes.c_void_p.in_dll(clib, "abs_fuzzy_table_default")))
    vehicle = ctypes.addressof(ctypes.c_void_p.in_dll(clib, "abs_vehicle_quarter_car"))
    status = clib.abs_app_init(app_buffer, vehicle, ctypes.byref(cals),
                               ctypes.byref(COptions(1000, 0, -1, 0, -1)))
    if status != 0:
        raise CCoreError(f"ctypes abs_app_init failed ({status})")
    out = (CFrame * _lib.ABS_APP_MAX_OUT)()
    on_frame = clib.abs_app_on_frame

    def via_ctypes() -> list[Frame]:
        k = on_frame(app_buffer, frame.arbitration_id, frame.data, len(frame.data), out)
        return [Frame(out[i].id, bytes(out[i].data[:out[i].len])) for i in range(k)]

    return {
        "cffi (API mode)": _median_us(lambda: cffi_app.on_frame(frame), count),
        "ctypes": _median_us(via_ctypes, count),
        "Python EcuApp": _median_us(lambda: python_app.on_frame(frame), count // 4),
    }


def main(argv: list[str] | None = None) -> int:
    """``python -m abs_ecu.c_core --measure-binding``: print the binding measurement."""
    args = sys.argv[1:] if argv is None else argv
    if args != ["--measure-binding"]:
        print("usage: python -m abs_ecu.c_core --measure-binding", file=sys.stderr)
        return 2
    for name, us in measure_bindings().items():
        print(f"{name:>16}: {us:6.2f} µs per WheelSpeed on_frame (median of 5)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
