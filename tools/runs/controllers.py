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
from typing import Any

from abs_bench.errors import BenchError
from abs_bench.runs.inprocess import EcuLike
from abs_bench.runs.orchestrate import EcuSpec
from abs_dbc.errors import AbsDbcError
from abs_dbc.secoc_nodes import EcuSecOC
from abs_dbc.vehicles import DEFAULT_VEHICLE, Capability
from abs_dbc.vehicles import vehicle as description
from abs_ecu.calibration import default_calibration
from abs_ecu.channel_sets import EcuOptions, channel_set, make_app
from abs_ecu.errors import EcuError
from abs_ecu.settings_cli import SettingsOptions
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
#: The C firmware as the Cortex-M4 image live under QEMU (``abs-pil-ecu``): a bus run only.
PIL_CORE = "pil"


#: The default ``--vehicle``.
QUARTER_CAR = DEFAULT_VEHICLE


def default_slip_target(vehicle: str) -> str:
    """The slip-target mode a vehicle's ECU runs by default (its channel set's)."""
    return channel_set(vehicle).default_slip_target


def calibration_sha256(vehicle: str = QUARTER_CAR) -> str:
    """SHA-256 (hex) of the calibration values the vehicle's ECU runs with (without their
    source, :attr:`~abs_ecu.channel_sets.Calibrations.sources`): two runs with the same
    digest ran the same calibration."""
    sources = channel_set(vehicle).calibrations(EcuOptions()).sources
    kept = _CALIBRATION_DIGESTS.get(vehicle)
    if kept is not None and len(kept[0]) == len(sources) and all(
            a is b for a, b in zip(kept[0], sources, strict=True)):
        return kept[1]
    values = [{k: v for k, v in dataclasses.asdict(c).items() if k != "source"}
              for c in sources]
    digest = hashlib.sha256(json.dumps(values, sort_keys=True, default=list).encode()
                            ).hexdigest()
    _CALIBRATION_DIGESTS[vehicle] = (sources, digest)
    return digest


#: The last digest per vehicle, with the (frozen) records it was computed of: a campaign's
#: every run asks again, and the records are the same objects until they are loaded anew.
_CALIBRATION_DIGESTS: dict[str, tuple[tuple[Any, ...], str]] = {}


def ecu_identity(name: str, settings: Mapping[str, int] | None = None, *,
                 vehicle: str = QUARTER_CAR, rear_axle: str | None = None) -> dict[str, Any]:
    """What besides its input frames determines the commands of ``name``'s ECU, as
    ``summary.json`` records it for ``abs-bench replay``: every setting of the variant as it
    ran (defaults, the calibration's section, then ``settings``; a setting the calibration
    supplies elsewhere left out), the rear axle as it ran (None for a vehicle without a choice
    of rear layouts), and the calibration's digest. Empty for ``none`` (open loop).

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
    as_run = channel_set(vehicle).rear_axle_as_run(EcuOptions(rear_axle=rear_axle))
    return {"ecu_settings": {k: v for k, v in resolved.items() if v is not None},
            "rear_axle": as_run, "calibration_sha256": calibration_sha256(vehicle)}


def make_ecu_app(name: str, tick_s: float, core: str = DEFAULT_CORE,
                 settings: Mapping[str, int] | None = None,
                 secoc: EcuSecOC | None = None, *, vehicle: str = QUARTER_CAR,
                 slip_target: str | None = None,
                 rear_axle: str | None = None, actuator: str | None = None) -> Any:
    """A fresh in-process ECU application of ``vehicle`` running controller ``name`` on
    ``core`` (with the SecOC layer ``secoc``, if given and the vehicle offers it).

    Parameters
    ----------
    vehicle : str
        A name of :mod:`abs_dbc.vehicles`; its ECU channel set (:mod:`abs_ecu.channel_sets`)
        builds the app.
    slip_target : {"fixed", "adaptive"} or None
        None: the vehicle's default.
    rear_axle : {"select-low", "individual"} or None
        For a vehicle with a choice of rear layouts; None: the calibration's.
    actuator : {"torque", "hydraulic"} or None
        What the ECU commands (:attr:`abs_ecu.channel_sets.EcuOptions.actuator`); None:
        torques.

    Raises
    ------
    BenchError
        Unknown controller or core, settings the variant refuses, or a combination the vehicle
        does not offer.
    """
    tick_us = tick_us_of(tick_s)
    if core not in CORES:
        raise BenchError(f"Expected a core among {', '.join(CORES)}, but got {core!r}.")
    if name not in CONTROLLERS:
        raise BenchError(f"Expected a controller among {', '.join(controller_names())}, but got "
                         f"{name!r}.")
    options = EcuOptions(tick_us=tick_us, controller=name, settings=settings,
                         slip_target=slip_target, rear_axle=rear_axle,
                         actuator=actuator or "torque")
    try:
        app: Any = make_app(vehicle, options, core=core, secoc=secoc)
    except (EcuError, AbsDbcError) as err:
        raise BenchError(str(err)) from err
    return app


def ecu_spec(name: str, core: str = DEFAULT_CORE,
             settings: Mapping[str, int] | None = None,
             secoc_key: Path | None = None, *, vehicle: str = QUARTER_CAR,
             slip_target: str | None = None, rear_axle: str | None = None,
             actuator: str | None = None) -> EcuSpec | None:
    """How to run ``name`` on ``core`` (with ``settings``, and SecOC with the key file
    ``secoc_key`` if given); None for ``none`` (open loop).

    ``vehicle``, ``slip_target``, ``rear_axle`` and ``actuator`` as :func:`make_ecu_app`; the
    ``abs-ecu``
    command carries them as its options.
    """
    if name == NONE:
        return None
    if name not in controller_names():
        raise BenchError(f"Expected a controller among {', '.join(controller_names())}, but got "
                         f"{name!r}.")
    if core not in (*CORES, PIL_CORE):
        raise BenchError(f"Expected a core among {', '.join((*CORES, PIL_CORE))}, but got "
                         f"{core!r}.")
    if core == PIL_CORE and (settings or secoc_key is not None):
        raise BenchError("Expected neither controller settings nor SecOC with --core pil (the "
                         "live image carries the packaged calibration, without SecOC).")
    if core == PIL_CORE and actuator not in (None, "torque"):
        raise BenchError("Expected the torque actuator with --core pil (the PIL image does not "
                         "turn the C app's valve control on yet; --core c does), but got "
                         f"--actuator {actuator}.")
    if secoc_key is not None:
        try:
            description(vehicle).require(Capability.SECOC, "--secoc on")
        except AbsDbcError as err:
            raise BenchError(str(err)) from err
    command = (["abs-pil-ecu", "--controller", name] if core == PIL_CORE
               else ["abs-ecu", "--controller", name, "--core", core])
    if vehicle != QUARTER_CAR:
        command += ["--vehicle", vehicle]
    if slip_target is not None:
        command += ["--slip-target", slip_target]
    if rear_axle is not None:
        command += ["--rear-axle", rear_axle]
    if actuator is not None and actuator != "torque":
        command += ["--actuator", actuator]
    if settings:
        try:
            command += _SETTINGS_OPTIONS.arguments(name, settings)
        except EcuError as err:
            raise BenchError(str(err)) from err
    if secoc_key is not None:
        command += ["--secoc", "on", "--secoc-key", str(secoc_key)]

    def make_app(tick_s: float) -> EcuLike:
        # --core pil: the C firmware the image is built from (its checks are the image's; an
        # in-process run with --core pil is refused before it gets here).
        layer = (None if secoc_key is None
                 else EcuSecOC.from_key_file(secoc_key, vehicle=vehicle))
        app: EcuLike = make_ecu_app(name, tick_s, "c" if core == PIL_CORE else core, settings,
                                    layer, vehicle=vehicle, slip_target=slip_target,
                                    rear_axle=rear_axle, actuator=actuator)
        return app

    return EcuSpec(name=name, node_command=command, make_app=make_app, secoc_key=secoc_key,
                   live_image=core == PIL_CORE)
