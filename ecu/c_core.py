"""The C firmware on the host (SIL): :class:`CEcuApp` and :class:`CEcuCore`, drop-in for Python's.

:class:`CEcuApp` has :class:`~abs_ecu.app.EcuApp`'s interface (``on_frame(Frame) ->
list[Frame]``, ``on_watchdog()``, ``hello()``, ``status_frames(outputs)``, ``core.outputs``,
``ticks``, ``frames_ignored``), so the bench and the tests swap it in for the Python one;
:class:`CEcuCore` has :class:`~abs_ecu.core.EcuCore`'s (``pedal``, ``step``, ``watchdog``,
``outputs``). Both give ``snapshot()``: every field of the C state structs as ints, by the
same names as the Python's :mod:`abs_ecu.snapshot`, so a differential test compares them with
``==``.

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
from abs_ecu.c_calibration import c_calibration_values
from abs_ecu.calibration import Calibration, default_calibration
from abs_ecu.codes import AbsState, FaultCode
from abs_ecu.controller import FlcVzlcFixedSettings
from abs_ecu.core import CoreOutputs
from abs_ecu.errors import EcuError
from abs_ecu.settings import ControllerSettings
from abs_ecu.supervision import ErrorCounters, PedalSample, WheelSpeedSample
from abs_ecu.variants import CONTROLLERS, controller_settings


@dataclass(frozen=True)
class CController:
    """A controller of the C firmware's table (``ecu/c/abs_controllers.c``).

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
    9: "T_max equal to the DBC's TorqueRequest maximum and a tick dividing the AbsStatus cycle",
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


_PRIMITIVE_FORMATS = {
    "uint8_t": "B", "int8_t": "b", "uint16_t": "H", "int16_t": "h", "uint32_t": "I",
    "int32_t": "i", "_Bool": "?",
}


def _leaves(ffi: Any, ctype: Any, base: int, prefix: str, union_member: str,
            out: list[tuple[str, int, str]]) -> None:
    """(name, byte offset, struct format) of every primitive field below ``ctype``."""
    if ctype.kind == "array":
        item = ctype.item
        step = ffi.sizeof(item)
        for i in range(ctype.length):
            _leaves(ffi, item, base + i * step, f"{prefix[:-1]}[{i}].", union_member, out)
        return
    if ctype.kind in ("struct", "union"):
        for name, field in ctype.fields:
            if ctype.kind == "union" and name != union_member:
                continue
            _leaves(ffi, field.type, base + field.offset, f"{prefix}{name}.", union_member, out)
        return
    out.append((prefix[:-1], base, _PRIMITIVE_FORMATS[ctype.cname]))


@cache
def _state_layout(ffi: Any, union_member: str) -> tuple[tuple[str, ...], struct.Struct]:
    """Field names and one precompiled unpacker of ``abs_core_state_t`` for a variant."""
    leaves: list[tuple[str, int, str]] = []
    _leaves(ffi, ffi.typeof("abs_core_state_t"), 0, "", union_member, leaves)
    leaves.sort(key=lambda leaf: leaf[1])
    fmt, position = "<", 0
    for _name, offset, code in leaves:
        fmt += "x" * (offset - position) + code
        position = offset + struct.calcsize("<" + code)
    return tuple(name for name, _, _ in leaves), struct.Struct(fmt)


def _outputs(c: Any) -> CoreOutputs:
    k = c.counters
    return CoreOutputs(
        torque_dnm=c.torque_dnm, abs_active=c.abs_active, state=AbsState(c.state),
        fault_code=FaultCode(c.fault_code), surface_class=c.surface_class,
        slip_q15=c.slip_q15, z0_q15=c.z0_q15, friction_q14=c.friction_q14,
        counters=ErrorCounters(k.wheel_speed_crc, k.wheel_speed_counter, k.wheel_speed_length,
                               k.wheel_speed_timeouts, k.wheel_speed_implausible,
                               k.pedal_errors, k.pedal_timeouts, k.fault_entries, k.total),
    )


def _variant_config(
    controller: str, calibration: Calibration | None,
    settings: ControllerSettings | Mapping[str, int] | None,
) -> tuple[int, int, ControllerSettings, bool]:
    """(ABS_VARIANT_*, fixed zero or ABS_Z0_NONE, the variant's settings, whether the packaged
    const calibration block holds them)."""
    chosen_id = c_controller(controller).id
    cal = calibration if calibration is not None else default_calibration()
    chosen = (settings if isinstance(settings, ControllerSettings)
              else controller_settings(controller, cal, settings))
    z0 = -1
    if isinstance(chosen, FlcVzlcFixedSettings) and chosen.z0_q15 is not None:
        z0 = chosen.z0_q15
    packaged = calibration is None and chosen.changed(
        {"z0_q15": None} if z0 != -1 else {}, "the fixed zero") == controller_settings(
            controller, cal)
    return chosen_id, z0, chosen, packaged


def _calibration_pointer(ffi: Any, lib: Any, controller: str, calibration: Calibration | None,
                         settings: ControllerSettings, packaged: bool) -> Any:
    """The packaged const block when it holds the configuration, else a struct filled here."""
    if packaged:
        return ffi.addressof(lib.abs_calibration_default)
    cal = calibration if calibration is not None else default_calibration()
    return calibration_struct(ffi, cal, {controller: settings})


def _check_init(status: int, what: str) -> None:
    if status != 0:
        raise CCoreError(f"Expected {_INIT_ERRORS.get(status, 'a valid configuration')} for "
                         f"the C {what}, but its init refused the configuration "
                         f"(code {status}).")


def set_slip_target(ffi: Any, lib: Any, core: Any, slip_target: str, tick_us: int) -> Any:
    """Switch a C core to the adaptive slip target (fixed: leave it); returns the classes'
    struct, which must live as long as the core (it is kept by pointer)."""
    if slip_target == "fixed":
        return None
    if slip_target != "adaptive":
        raise CCoreError(f"Expected a slip target fixed or adaptive, but got {slip_target!r}.")
    from abs_ecu.c_four_wheel import four_wheel_struct
    from abs_ecu.core import (
        QUARTER_CAR_SLIP_TARGET_RATE_Q15_PER_MS,
        QUARTER_CAR_SLIP_TARGET_SETTLE_WINDOWS,
        QUARTER_CAR_SLIP_TARGET_VOTES,
    )
    from abs_ecu.four_wheel_calibration import default_four_wheel_calibration

    fw = default_four_wheel_calibration()
    block = four_wheel_struct(ffi, fw)
    lib.abs_core_set_adaptive(core, block.classes,
                              max(1, QUARTER_CAR_SLIP_TARGET_RATE_Q15_PER_MS * tick_us // 1000),
                              QUARTER_CAR_SLIP_TARGET_VOTES, fw.wheel_friction_band_q15,
                              QUARTER_CAR_SLIP_TARGET_SETTLE_WINDOWS)
    return block


class CEcuCore:
    """The C core with :class:`~abs_ecu.core.EcuCore`'s interface (module docstring).

    Parameters
    ----------
    calibration : Calibration or None
        The packaged calibration by default (then the generated ``const`` block is used).
    tick_us : int within [1, 10000] [µs]
    controller : str
        A variant name.
    settings : ControllerSettings or mapping of str to int or None
        The variant's settings, or overrides of the calibration's (as
        :class:`~abs_ecu.core.EcuCore` takes them); they reach the C through the calibration
        struct and, for ``flc-vzlc-fixed``'s zero, ``abs_core_init``'s argument.
    slip_target : {"fixed", "adaptive"}
        As :class:`~abs_ecu.core.EcuCore`'s (``abs_core_set_adaptive``, with the four-wheel
        calibration's surface classes).
    variant : str
        The SIL build variant (:data:`abs_ecu.c_build.VARIANTS`).
    core_pointer : cdata or None
        Internal: view onto the core inside a :class:`CEcuApp`'s ``abs_app_t``.
    """

    def __init__(
        self,
        calibration: Calibration | None = None,
        tick_us: int = 1000,
        controller: str = "flc-vzlc",
        settings: ControllerSettings | Mapping[str, int] | None = None,
        *,
        slip_target: str = "fixed",
        variant: str = "release",
        core_pointer: Any = None,
        keepalive: tuple[Any, ...] = (),
    ) -> None:
        self.ffi, self.lib = load_sil(variant)
        self.calibration = calibration if calibration is not None else default_calibration()
        self.tick_us = tick_us
        self.controller_name = controller
        self._keepalive = keepalive
        if core_pointer is not None:
            self._core = core_pointer
        else:
            variant_id, z0, chosen, packaged = _variant_config(controller, calibration, settings)
            self._cal = _calibration_pointer(self.ffi, self.lib, controller, calibration,
                                             chosen, packaged)
            self._core = self.ffi.new("abs_core_t *")
            _check_init(self.lib.abs_core_init(self._core, self._cal,
                                               self.ffi.addressof(self.lib.abs_fuzzy_table_default),
                                               tick_us, variant_id, z0), "core")
            self._classes = set_slip_target(self.ffi, self.lib, self._core, slip_target,
                                            tick_us)
        self._ws = self.ffi.new("abs_wheel_speed_sample_t *")
        self._pedal = self.ffi.new("abs_pedal_sample_t *")
        self._out = self.ffi.new("abs_core_outputs_t *")

    def pedal(self, sample: PedalSample) -> None:
        """Take a DriverBrakeDemand sample (between ticks)."""
        p = self._pedal
        p.rx, p.counter, p.applied, p.demand_dnm = (
            int(sample.rx), sample.counter, sample.applied, sample.demand_dnm)
        self.lib.abs_core_pedal(self._core, p)

    def step(self, sample: WheelSpeedSample) -> CoreOutputs:
        """One control tick."""
        w = self._ws
        w.rx, w.counter, w.omega_mrad_s, w.v_mm_s = (
            int(sample.rx), sample.counter, sample.omega_mrad_s, sample.v_mm_s)
        self.lib.abs_core_step(self._core, w, self._out)
        return _outputs(self._out)

    def watchdog(self) -> CoreOutputs:
        """The node's watchdog expired."""
        self.lib.abs_core_watchdog(self._core, self._out)
        return _outputs(self._out)

    @property
    def outputs(self) -> CoreOutputs:
        """The latest outputs."""
        self.lib.abs_core_outputs(self._core, self._out)
        return _outputs(self._out)

    @property
    def fault_code(self) -> FaultCode:
        return self.outputs.fault_code

    def snapshot(self) -> dict[str, int]:
        """Every field of the C state (``abs_core_state_t``) as ints, by the Python's names."""
        member = self.ffi.string(self._core.config.controller_api.state_member).decode()
        names, unpacker = _state_layout(self.ffi, member)
        raw = self.ffi.buffer(self.ffi.addressof(self._core.state))
        return dict(zip(names, unpacker.unpack_from(raw), strict=True))


class CEcuApp:
    """The C app with :class:`~abs_ecu.app.EcuApp`'s interface (module docstring).

    Parameters are :class:`CEcuCore`'s, and ``secoc``: the SecOC layer
    (:class:`abs_dbc.secoc_nodes.EcuSecOC`) or None, as :class:`~abs_ecu.app.EcuApp` takes it.
    The layer lives in this Python binding, around the C app: the C firmware itself does not
    know SecOC (it sees the plain frames an authentic secured frame carries), so SIL runs with
    SecOC on and off drive the very same C code.
    """

    def __init__(
        self,
        calibration: Calibration | None = None,
        tick_us: int = 1000,
        controller: str = "flc-vzlc",
        settings: ControllerSettings | Mapping[str, int] | None = None,
        *,
        slip_target: str = "fixed",
        variant: str = "release",
        secoc: EcuSecOC | None = None,
    ) -> None:
        self.secoc = secoc
        #: The SIL build variant this app runs (:data:`abs_ecu.c_build.VARIANTS`).
        self.variant = variant
        ffi, lib = self.ffi, self.lib = load_sil(variant)
        variant_id, z0, chosen, packaged = _variant_config(controller, calibration, settings)
        cal_pointer = _calibration_pointer(ffi, lib, controller, calibration, chosen, packaged)
        self._app = ffi.new("abs_app_t *")
        _check_init(lib.abs_app_init(self._app, cal_pointer,
                                     ffi.addressof(lib.abs_fuzzy_table_default), tick_us,
                                     variant_id, z0), "app")
        classes = set_slip_target(ffi, lib, ffi.addressof(self._app.core), slip_target, tick_us)
        self.core = CEcuCore(calibration, tick_us, controller, chosen, variant=variant,
                             core_pointer=ffi.addressof(self._app.core),
                             keepalive=(cal_pointer, self._app, classes))
        self._cal_pointer = cal_pointer
        self._out = ffi.new("abs_frame_t[3]")
        self._buffer = ffi.buffer
        self._on_frame = lib.abs_app_on_frame
        self.ticks = 0
        self._ws_id = 0x100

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
        if count:
            self.ticks += 1
            return self._frames(count)
        if frame_id == self._ws_id:  # pragma: no cover - a WheelSpeed is always answered
            self.ticks += 1
        return []

    def on_watchdog(self) -> list[Frame]:
        """The node's watchdog expired: status frames."""
        frames = self._frames(self.lib.abs_app_on_watchdog(self._app, self._out))
        return frames if self.secoc is None else self.secoc.idle(frames)

    def hello(self) -> list[Frame]:
        """Status frames for start-up."""
        frames = self._frames(self.lib.abs_app_hello(self._app, self._out))
        return frames if self.secoc is None else self.secoc.idle(frames)

    def status_frames(self, outputs: CoreOutputs) -> list[Frame]:
        """AbsStatus and AbsErrorCounters for the given outputs."""
        c = self.ffi.new("abs_core_outputs_t *")
        c.torque_dnm, c.abs_active, c.state, c.fault_code = (
            outputs.torque_dnm, outputs.abs_active, int(outputs.state), int(outputs.fault_code))
        c.surface_class, c.slip_q15, c.z0_q15, c.friction_q14 = (
            outputs.surface_class, outputs.slip_q15, outputs.z0_q15, outputs.friction_q14)
        for name in ("wheel_speed_crc", "wheel_speed_counter", "wheel_speed_length",
                     "wheel_speed_timeouts", "wheel_speed_implausible", "pedal_errors",
                     "pedal_timeouts", "fault_entries", "total"):
            setattr(c.counters, name, getattr(outputs.counters, name))
        return self._frames(self.lib.abs_app_status_frames(c, self._out))

    def snapshot(self) -> dict[str, int]:
        """Every field of ``abs_app_t``'s state as ints, by the Python's names."""
        out = {f"core.state.{k}": v for k, v in self.core.snapshot().items()}
        out["frames_ignored"] = self.frames_ignored
        out["status_every"] = self.status_every
        out["status_phase"] = int(self._app.status_phase)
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

    ffi, _lib = load_sil("release")
    app_size = ffi.sizeof("abs_app_t")
    app_buffer = ctypes.create_string_buffer(app_size)
    clib.abs_app_init.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
                                  ctypes.c_int32, ctypes.c_int32, ctypes.c_int32]
    clib.abs_app_on_frame.argtypes = [ctypes.c_void_p, ctypes.c_uint32, ctypes.c_char_p,
                                      ctypes.c_uint32, ctypes.POINTER(CFrame)]
    clib.abs_app_on_frame.restype = ctypes.c_uint32
    cal = ctypes.c_void_p.in_dll(clib, "abs_calibration_default")
    table = ctypes.c_void_p.in_dll(clib, "abs_fuzzy_table_default")
    status = clib.abs_app_init(app_buffer, ctypes.addressof(cal), ctypes.addressof(table), 1000,
                               0, -1)
    if status != 0:
        raise CCoreError(f"ctypes abs_app_init failed ({status})")
    out = (CFrame * 3)()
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
