"""The controllers the bench can run, by name, each as an ``abs-ecu`` process and in-process.

The firmware's variants come from :data:`abs_ecu.variants.CONTROLLERS`: ``flc-vzlc`` with the
scheduled zero, ``flc-vzlc-fixed``, ``flc``, and the baselines ``bang-bang`` and ``pid``. All of
them run inside the same :class:`abs_ecu.core.EcuCore` (supervision, state machine, friction
estimate), so a comparison changes only the control law.

``none`` is no ECU at all: the plant runs open loop with a constant ``--torque-nm``.

With a SecOC key (``secoc_key``) the ECU runs with its SecOC layer, in-process
(:class:`abs_dbc.secoc_nodes.EcuSecOC`) and as ``abs-ecu --secoc on --secoc-key``.

A variant's settings (:mod:`abs_ecu.settings`) can be given as a mapping of its setting names to
firmware integers, e.g. ``{"kp_dnm": 50000}`` for ``pid``: the in-process app is built with them
and the ``abs-ecu`` command line carries them as the options the variant declares.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, overload

from abs_bench.errors import BenchError
from abs_bench.runs.inprocess import EcuLike
from abs_bench.runs.orchestrate import EcuSpec
from abs_dbc.secoc_nodes import EcuSecOC
from abs_ecu.app import EcuApp
from abs_ecu.c_core import CEcuApp
from abs_ecu.c_four_wheel import CFourWheelEcuApp
from abs_ecu.calibration import default_calibration
from abs_ecu.core import EcuCore
from abs_ecu.errors import EcuError
from abs_ecu.four_wheel_app import FourWheelEcuApp
from abs_ecu.four_wheel_calibration import default_four_wheel_calibration
from abs_ecu.four_wheel_core import INDIVIDUAL, SELECT_LOW, FourWheelCore
from abs_ecu.settings_cli import SettingsOptions
from abs_ecu.slip_target import ADAPTIVE, FIXED
from abs_ecu.variants import CONTROLLERS, controller_settings, settings_types

_SETTINGS_OPTIONS = SettingsOptions(settings_types())

#: Open loop, no ECU.
NONE = "none"
DEFAULT_CONTROLLER = "flc-vzlc"


def controller_names() -> tuple[str, ...]:
    """Every name ``--controller`` takes, ``none`` last."""
    return (*CONTROLLERS, NONE)


def tick_us_of(tick_s: float) -> int:
    """The control tick in whole µs, as the firmware takes it."""
    tick_us = round(tick_s * 1e6)
    if tick_us <= 0 or abs(tick_us - tick_s * 1e6) > 1e-6:
        raise BenchError(f"Expected a control tick of whole µs, but got {tick_s * 1e3:g} ms.")
    return tick_us


#: Firmware cores: the Python model, or the C firmware on the host (SIL).
CORES = ("python", "c")
DEFAULT_CORE = "python"


#: The cars ``--vehicle`` names.
QUARTER_CAR = "quarter-car"
FOUR_WHEEL = "four-wheel"


def default_slip_target(vehicle: str) -> str:
    """The slip-target mode a car's ECU runs by default: fixed (the paper's) or adaptive."""
    return ADAPTIVE if vehicle == FOUR_WHEEL else FIXED


def calibration_sha256(vehicle: str = QUARTER_CAR) -> str:
    """SHA-256 (hex) of the calibration values the car's ECU runs with (without their source):
    two runs with the same digest ran the same calibration."""
    calibrations: list[Any] = [default_calibration()]
    if vehicle == FOUR_WHEEL:
        calibrations.append(default_four_wheel_calibration())
    values = [{k: v for k, v in dataclasses.asdict(c).items() if k != "source"}
              for c in calibrations]
    return hashlib.sha256(json.dumps(values, sort_keys=True, default=list).encode()).hexdigest()


def ecu_identity(name: str, settings: Mapping[str, int] | None = None, *,
                 vehicle: str = QUARTER_CAR, rear_axle: str | None = None) -> dict[str, Any]:
    """What besides its input frames determines the commands of ``name``'s ECU, as
    ``summary.json`` records it for ``abs-bench replay``: every setting of the variant as it
    ran (defaults, the calibration's section, then ``settings``; a setting the calibration
    supplies elsewhere left out), the rear axle as it ran, and the calibration's digest.
    Empty for ``none`` (open loop).

    Raises
    ------
    BenchError
        Settings the variant refuses.
    """
    if name == NONE:
        return {}
    try:
        resolved = controller_settings(name, default_calibration(), settings).values()
    except EcuError as err:
        raise BenchError(str(err)) from err
    if vehicle == FOUR_WHEEL and rear_axle is None:
        rear_axle = (SELECT_LOW if default_four_wheel_calibration().rear_select_low
                     else INDIVIDUAL)
    return {"ecu_settings": {k: v for k, v in resolved.items() if v is not None},
            "rear_axle": rear_axle, "calibration_sha256": calibration_sha256(vehicle)}


@overload
def make_ecu_app(name: str, tick_s: float, core: str = DEFAULT_CORE,
                 settings: Mapping[str, int] | None = None,
                 secoc: EcuSecOC | None = None, *,
                 vehicle: Literal["quarter-car"] = ..., slip_target: str | None = None,
                 rear_axle: None = None) -> EcuApp | CEcuApp: ...


@overload
def make_ecu_app(name: str, tick_s: float, core: str = DEFAULT_CORE,
                 settings: Mapping[str, int] | None = None,
                 secoc: EcuSecOC | None = None, *, vehicle: str,
                 slip_target: str | None = None, rear_axle: str | None = None
                 ) -> EcuApp | CEcuApp | FourWheelEcuApp | CFourWheelEcuApp: ...


def make_ecu_app(name: str, tick_s: float, core: str = DEFAULT_CORE,
                 settings: Mapping[str, int] | None = None,
                 secoc: EcuSecOC | None = None, *, vehicle: str = QUARTER_CAR,
                 slip_target: str | None = None,
                 rear_axle: str | None = None
                 ) -> EcuApp | CEcuApp | FourWheelEcuApp | CFourWheelEcuApp:
    """A fresh in-process ECU application running controller ``name`` on ``core`` (with the
    SecOC layer ``secoc``, if given: the quarter car only).

    Parameters
    ----------
    vehicle : {"quarter-car", "four-wheel"}
    slip_target : {"fixed", "adaptive"} or None
        None: the car's default (:func:`default_slip_target`).
    rear_axle : {"select-low", "individual"} or None
        Four-wheel only; None: the calibration's.

    Raises
    ------
    BenchError
        Unknown controller or core, settings the variant refuses, or a combination this build
        does not offer.
    """
    tick_us = tick_us_of(tick_s)
    if core not in CORES:
        raise BenchError(f"Expected a core among {', '.join(CORES)}, but got {core!r}.")
    if name not in CONTROLLERS:
        raise BenchError(f"Expected a controller among {', '.join(controller_names())}, but got "
                         f"{name!r}.")
    mode = slip_target or default_slip_target(vehicle)
    try:
        if vehicle == FOUR_WHEEL:
            if secoc is not None:
                raise BenchError("Expected --secoc off with --vehicle four-wheel (SecOC covers "
                                 "the quarter car's frames).")
            options: dict[str, Any] = {
                "calibration": default_calibration(), "tick_us": tick_us, "controller": name,
                "settings": settings, "slip_target": mode, "rear_axle": rear_axle}
            if core == "c":
                return CFourWheelEcuApp(**options)
            return FourWheelEcuApp(FourWheelCore(**options))
        if rear_axle is not None:
            raise BenchError("Expected --rear-axle only with --vehicle four-wheel.")
        if core == "c":
            return CEcuApp(None, tick_us, name, settings, slip_target=mode, secoc=secoc)
        return EcuApp(EcuCore(default_calibration(), tick_us, name, settings, slip_target=mode),
                      secoc=secoc)
    except EcuError as err:
        raise BenchError(str(err)) from err


def ecu_spec(name: str, core: str = DEFAULT_CORE,
             settings: Mapping[str, int] | None = None,
             secoc_key: Path | None = None, *, vehicle: str = QUARTER_CAR,
             slip_target: str | None = None, rear_axle: str | None = None) -> EcuSpec | None:
    """How to run ``name`` on ``core`` (with ``settings``, and SecOC with the key file
    ``secoc_key`` if given); None for ``none`` (open loop).

    ``vehicle``, ``slip_target`` and ``rear_axle`` as :func:`make_ecu_app`; the ``abs-ecu``
    command carries them as its options.
    """
    if name == NONE:
        return None
    if name not in controller_names():
        raise BenchError(f"Expected a controller among {', '.join(controller_names())}, but got "
                         f"{name!r}.")
    if core not in CORES:
        raise BenchError(f"Expected a core among {', '.join(CORES)}, but got {core!r}.")
    if secoc_key is not None and vehicle != QUARTER_CAR:
        raise BenchError("Expected --secoc off with --vehicle four-wheel (SecOC covers the "
                         "quarter car's frames).")
    command = ["abs-ecu", "--controller", name, "--core", core]
    if vehicle != QUARTER_CAR:
        command += ["--vehicle", vehicle]
    if slip_target is not None:
        command += ["--slip-target", slip_target]
    if rear_axle is not None:
        command += ["--rear-axle", rear_axle]
    if settings:
        try:
            command += _SETTINGS_OPTIONS.arguments(name, settings)
        except EcuError as err:
            raise BenchError(str(err)) from err
    if secoc_key is not None:
        command += ["--secoc", "on", "--secoc-key", str(secoc_key)]

    def make_app(tick_s: float) -> EcuLike:
        layer = None if secoc_key is None else EcuSecOC.from_key_file(secoc_key)
        return make_ecu_app(name, tick_s, core, settings, layer, vehicle=vehicle,
                            slip_target=slip_target, rear_axle=rear_axle)

    return EcuSpec(name=name, node_command=command, make_app=make_app, secoc_key=secoc_key)
