"""The four-wheel C firmware on the host (SIL): :class:`CFourWheelEcuApp`, drop-in for Python's.

:class:`CFourWheelEcuApp` has :class:`~abs_ecu.app.EcuApp`'s interface
(``on_frame(Frame) -> list[Frame]``, ``on_watchdog()``, ``hello()``, ``ticks``,
``frames_ignored``) over ``ecu/c/abs_fw_app.c`` in the SIL library (:mod:`abs_ecu.c_core`'s
:func:`~abs_ecu.c_core.load_sil`). Its calibrations are filled at run time from the Python ones:
the four-wheel block field by field, the wheels' quarter-car calibrations (front and rear, as
:meth:`~abs_ecu.four_wheel_calibration.FourWheelCalibration.wheel_calibration` derives them)
through :func:`~abs_ecu.c_core.calibration_struct`. ``snapshot()`` gives every field of the C
state (``abs_fw_core_state_t``) by name, and :func:`python_snapshot` the Python core's under
the same names, so a differential test compares them with ``==``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from abs_dbc import Frame
from abs_ecu.c_core import CCoreError, c_controller, calibration_struct, load_sil
from abs_ecu.calibration import Calibration, default_calibration
from abs_ecu.controller import FlcVzlcFixedSettings
from abs_ecu.four_wheel_calibration import FourWheelCalibration, default_four_wheel_calibration
from abs_ecu.four_wheel_core import FourWheelCore
from abs_ecu.settings import ControllerSettings
from abs_ecu.slip_target import ADAPTIVE
from abs_ecu.snapshot import controller_snapshot
from abs_ecu.variants import controller_settings

_INIT_ERRORS = {1: "a tick within [1, 10000] µs", 2: "a calibration inside the C domain",
                4: "a friction window of at most 255 ticks", 5: "a zero within the paper's range",
                6: "PID gains that fit", 7: "a bang-bang rate that fits",
                8: "a known controller variant",
                9: "T_max equal to the DBC's TorqueFL maximum and a tick dividing the status "
                   "cycle",
                10: "a four-wheel calibration inside the C domain (curves of 2..24 points, "
                    "shifts within [0, 8], a dead time of at most 32 ticks)"}


def four_wheel_struct(ffi: Any, fw: FourWheelCalibration) -> Any:
    """A new ``abs_fw_calibration_t`` holding ``fw``."""
    struct = ffi.new("abs_fw_calibration_t *")
    for f in dataclasses.fields(fw):
        if f.name in ("source", "surface_curves", "surface_targets_q15"):
            continue
        setattr(struct, f.name, int(getattr(fw, f.name)))
    for c, (curve, target) in enumerate(zip(fw.surface_curves, fw.surface_targets_q15,
                                            strict=True)):
        cls = struct.classes[c]
        cls.count = len(curve)
        for i, (slip, mu) in enumerate(curve):
            cls.slip_q15[i] = slip
            cls.mu_q14[i] = mu
        cls.target_q15 = target
    return struct


class _CoreView:
    """``core`` of :class:`CFourWheelEcuApp`: what the bench reads of the core."""

    def __init__(self, app: CFourWheelEcuApp) -> None:
        self._app = app
        self.tick_us = app.tick_us

    def snapshot(self) -> dict[str, int]:
        return self._app.snapshot()


class CFourWheelEcuApp:
    """The four-wheel C app with :class:`~abs_ecu.app.EcuApp`'s interface (module docstring).

    Parameters are :class:`~abs_ecu.four_wheel_core.FourWheelCore`'s, and ``variant`` the SIL
    build (:data:`abs_ecu.c_build.VARIANTS`).

    Raises
    ------
    CCoreError
        The C init refused the configuration (the message says which check).
    """

    def __init__(
        self,
        four_wheel: FourWheelCalibration | None = None,
        calibration: Calibration | None = None,
        tick_us: int = 1000,
        controller: str = "flc-vzlc",
        settings: ControllerSettings | Mapping[str, int] | None = None,
        slip_target: str = ADAPTIVE,
        rear_axle: str | None = None,
        *,
        variant: str = "release",
    ) -> None:
        chosen_controller = c_controller(controller, variant)
        ffi, lib = self.ffi, self.lib = load_sil(variant)
        fw = four_wheel if four_wheel is not None else default_four_wheel_calibration()
        base = calibration if calibration is not None else default_calibration()
        front, rear = fw.wheel_calibration(base), fw.wheel_calibration(base, rear=True)
        chosen = (settings if isinstance(settings, ControllerSettings)
                  else controller_settings(controller, front, settings))
        z0 = -1
        if isinstance(chosen, FlcVzlcFixedSettings) and chosen.z0_q15 is not None:
            z0 = chosen.z0_q15
        self.tick_us = tick_us
        self.variant_id = chosen_controller.id
        self._state_member = chosen_controller.state_member
        self._fw = four_wheel_struct(ffi, fw)
        self._front = calibration_struct(ffi, front, {controller: chosen})
        self._rear = calibration_struct(ffi, rear, {controller: chosen})
        self._app = ffi.new("abs_fw_app_t *")
        rear_code = -1 if rear_axle is None else (1 if rear_axle == "select-low" else 0)
        status = lib.abs_fw_app_init(self._app, self._fw, self._front, self._rear,
                                     ffi.addressof(lib.abs_fuzzy_table_default), tick_us,
                                     self.variant_id, z0, 1 if slip_target == ADAPTIVE else 0,
                                     rear_code)
        if status != 0:
            raise CCoreError(f"Expected {_INIT_ERRORS.get(status, 'a valid configuration')} for "
                             f"the four-wheel C app, but its init refused the configuration "
                             f"(code {status}).")
        self._out = ffi.new("abs_frame_t[5]")
        self._buffer = ffi.buffer
        self._on_frame = lib.abs_fw_app_on_frame
        self.ticks = 0
        self._ws_id = 0x120
        #: SecOC covers the quarter car's frames only (the node reads this to report it).
        self.secoc: None = None
        self.core = _CoreView(self)

    @property
    def frames_ignored(self) -> int:
        return int(self._app.frames_ignored)

    @frames_ignored.setter
    def frames_ignored(self, value: int) -> None:
        self._app.frames_ignored = value

    @property
    def status_every(self) -> int:
        return int(self._app.status_every)

    def _frames(self, count: int) -> list[Frame]:
        out, buf = self._out, self._buffer
        return [Frame(out[i].id, buf(out[i].data, out[i].len)[:]) for i in range(count)]

    def on_frame(self, frame: Frame) -> list[Frame]:
        frame_id, data = frame
        count = self._on_frame(self._app, frame_id, data, len(data), self._out)
        if frame_id == self._ws_id:
            self.ticks += 1
        return self._frames(count) if count else []

    def on_watchdog(self) -> list[Frame]:
        return self._frames(self.lib.abs_fw_app_on_watchdog(self._app, self._out))

    def hello(self) -> list[Frame]:
        return self._frames(self.lib.abs_fw_app_hello(self._app, self._out))

    def snapshot(self) -> dict[str, int]:
        """Every field of the C core's state, by the names :func:`python_snapshot` uses."""
        out: dict[str, int] = {}
        member = self._state_member
        _walk(self.ffi, self._app.core.state, self.ffi.typeof("abs_fw_core_state_t"), "", member,
              out)
        return out


def _walk(ffi: Any, value: Any, ctype: Any, prefix: str, member: str,
          out: dict[str, int]) -> None:
    """Every primitive field below ``value`` (of ``ctype``), named by its path."""
    if ctype.kind == "array":
        for i in range(ctype.length):
            _walk(ffi, value[i], ctype.item, f"{prefix}[{i}]", member, out)
        return
    if ctype.kind in ("struct", "union"):
        for name, field in ctype.fields:
            if ctype.kind == "union" and name != member:
                continue
            path = f"{prefix}.{name}" if prefix else name
            _walk(ffi, getattr(value, name), field.type, path, member, out)
        return
    out[prefix] = int(value)


def _fields(prefix: str, record: Any, skip: tuple[str, ...] = ()) -> dict[str, int]:
    out: dict[str, int] = {}
    for f in dataclasses.fields(record):
        if f.name in skip:
            continue
        value = getattr(record, f.name)
        if isinstance(value, list):
            for i, item in enumerate(value):
                out[f"{prefix}{f.name}[{i}]"] = int(item)
        else:
            out[f"{prefix}{f.name}"] = int(value)
    return out


def python_snapshot(core: FourWheelCore) -> dict[str, int]:
    """Every state field of the Python four-wheel core under the C struct's names."""
    sup = core.supervisor
    out: dict[str, int] = {}
    for name, stream in (("wheels", sup.wheels), ("inertial", sup.inertial),
                         ("pedal", sup.pedal)):
        out.update(_fields(f"supervisor.{name}.", stream.state))
    out.update(_fields("supervisor.", sup.state, skip=("counters",)))
    out.update(_fields("supervisor.counters.", sup.state.counters))
    out.update(_fields("mode.", core.modes.mode))
    out.update(_fields("reference.", core.reference.state))
    out.update(_fields("friction.", core.friction.state))
    for i in range(4):
        for key, value in controller_snapshot(core.controllers[i]).items():
            out[key.replace("controller.", f"controllers[{i}].", 1)] = value
        out.update(_fields(f"targets[{i}].", core.targets[i].state))
        out.update(_fields(f"wheel_friction[{i}].", core.wheel_friction[i].state))
        out.update(_fields(f"actuators[{i}].", core.actuators[i].state))
        out.update(_fields(f"channels[{i}].", core.channels[i]))
        for k in range(len(core.omega_history[i])):
            out[f"omega_history[{i}][{k}]"] = core.omega_history[i][k]
            out[f"torque_history[{i}][{k}]"] = core.torque_history[i][k]
        out[f"span_torque_sum[{i}]"] = core.span_torque_sum[i]
        out[f"slips[{i}]"] = core.slips[i]
        out[f"span_ago[{i}]"] = core.span_ago[i]
    out["gma_allowance_dnm"] = core.gma_allowance_dnm
    out["omega_history_index"] = core.omega_history_index
    outputs = core.outputs
    for i in range(4):
        out[f"last_torque_dnm[{i}]"] = outputs.torque_dnm[i]
        out[f"last_slips[{i}]"] = outputs.slip_q15[i]
    out["last_active_mask"] = outputs.active_mask
    out["last_mu_split"] = outputs.mu_split
    out.update(_fields("last_counters.", outputs.counters))
    return out
