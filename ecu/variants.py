"""Every control law the firmware can run, by name: what ``abs-ecu --controller`` chooses from.

Each variant is a :class:`~abs_ecu.controller_interface.SlipController` subclass that names its
settings type; all run inside the same :class:`~abs_ecu.core.EcuCore` (supervision, state
machine, friction estimate), so choosing one changes only the control law:

=================  ==================================================================
``flc-vzlc``       the paper's fuzzy PI with the lag compensator, z_0 and the gains
                   scheduled from μ̂ (``--no-z0-schedule``, ``--no-gain-schedule``)
``flc-vzlc-fixed`` the same with a fixed z_0 (``--z0``; the paper's per-surface tuning)
``flc``            the fuzzy PI without the compensator
``bang-bang``      torque ramps down above the target slip and up below it
``pid``            a fixed-point PID on the slip error (``--pid-kp`` …)
=================  ==================================================================

A variant's settings come from its defaults, then the calibration's ``"controllers"`` section
of that name, then whatever the caller passes (the command line): :func:`controller_settings`.

Variants are found by name, as python-can finds its interfaces: :data:`CONTROLLER_TABLE` maps
each name to ``"module:Class"``, and the module is imported the first time the variant is asked
for (:data:`CONTROLLERS` is that table seen as name → class). Adding a variant is its module
and one entry in the table; ``abs-ecu`` generates its options from the settings it declares.
The C firmware has the same table: ``ABS_CONTROLLER_LIST`` in ``ecu/c/abs_controllers.h``.
"""

from __future__ import annotations

import importlib
from collections.abc import Iterator, KeysView, Mapping
from typing import Any

from abs_ecu.calibration import Calibration
from abs_ecu.controller_interface import SlipController
from abs_ecu.errors import SettingsError, UnknownControllerError
from abs_ecu.settings import ControllerSettings

#: Variants by their ``--controller`` name: the module and class that implement each.
CONTROLLER_TABLE: dict[str, str] = {
    "flc-vzlc": "abs_ecu.controller:FlcVzlcController",
    "flc-vzlc-fixed": "abs_ecu.controller:FlcVzlcFixedController",
    "flc": "abs_ecu.controller:FlcController",
    "bang-bang": "abs_ecu.controller_bangbang:BangBangController",
    "pid": "abs_ecu.controller_pid:PidController",
}


class _Controllers(dict[str, type[SlipController[Any]]]):
    """:data:`CONTROLLER_TABLE` as name → class, each module imported on first use.

    A ``dict`` (what callers have always been handed) whose keys are the table's from the
    start and whose values are filled when first asked for.
    """

    def __getitem__(self, name: str) -> type[SlipController[Any]]:
        if dict.__contains__(self, name) and name in CONTROLLER_TABLE:
            return dict.__getitem__(self, name)
        module_name, _, class_name = CONTROLLER_TABLE[name].partition(":")
        cls: type[SlipController[Any]] = getattr(importlib.import_module(module_name),
                                                 class_name)
        if cls.name != name:
            raise UnknownControllerError(
                f'Expected the class {CONTROLLER_TABLE[name]} to be named "{name}" as its '
                f"table entry, but it is named {cls.name!r}.")
        dict.__setitem__(self, name, cls)
        return cls

    def __iter__(self) -> Iterator[str]:
        return iter(list(CONTROLLER_TABLE))

    def __len__(self) -> int:
        return len(CONTROLLER_TABLE)

    def __contains__(self, name: object) -> bool:
        return name in CONTROLLER_TABLE

    def keys(self) -> KeysView[str]:  # type: ignore[override]
        return CONTROLLER_TABLE.keys()

    def values(self) -> list[type[SlipController[Any]]]:  # type: ignore[override]
        return [self[name] for name in CONTROLLER_TABLE]

    def items(self) -> list[tuple[str, type[SlipController[Any]]]]:  # type: ignore[override]
        return [(name, self[name]) for name in CONTROLLER_TABLE]

    def get(self, name: str, default: Any = None) -> Any:
        return self[name] if name in CONTROLLER_TABLE else default


#: Variants by their ``--controller`` name (a view of :data:`CONTROLLER_TABLE`).
CONTROLLERS: dict[str, type[SlipController[Any]]] = _Controllers()


def controller_class(name: str) -> type[SlipController[Any]]:
    """The variant called ``name``.

    Raises
    ------
    UnknownControllerError
        No variant has that name (also a ``KeyError``).
    """
    try:
        return CONTROLLERS[name]
    except KeyError:
        raise UnknownControllerError(
            f"Expected a controller among {', '.join(CONTROLLERS)}, but got {name!r}.") from None


def settings_types() -> dict[str, type[ControllerSettings]]:
    """Variant name → its settings type (what the command line is generated from)."""
    return {name: cls.settings_type for name, cls in CONTROLLERS.items()}


def check_controller_sections(calibration: Calibration) -> None:
    """Refuse a calibration whose ``"controllers"`` object names an unknown variant.

    Raises
    ------
    SettingsError
    """
    unknown = sorted(set(dict(calibration.controllers)) - set(CONTROLLERS))
    if unknown:
        raise SettingsError(
            f"Expected the calibration's controllers sections among {list(CONTROLLERS)} in "
            f"{calibration.source}, but got unknown {unknown}.")


def controller_settings(
    name: str, calibration: Calibration, overrides: Mapping[str, int] | None = None
) -> ControllerSettings:
    """The settings variant ``name`` runs with: defaults ← calibration section ← ``overrides``.

    Raises
    ------
    UnknownControllerError
        Unknown variant.
    SettingsError
        An unknown section or setting, or a value outside its range.
    """
    settings_type = controller_class(name).settings_type
    check_controller_sections(calibration)
    section = calibration.controller_section(name)
    settings = settings_type.from_values(
        section, f'the calibration section "controllers.{name}" of {calibration.source}')
    if overrides:
        settings = settings.changed(overrides, f"the settings given for {name}")
    return settings


def make_controller(
    name: str,
    calibration: Calibration,
    tick_us: int,
    settings: ControllerSettings | Mapping[str, int] | None = None,
) -> SlipController[Any]:
    """Build a variant by name.

    Parameters
    ----------
    name : str
        A key of :data:`CONTROLLERS`.
    calibration : Calibration
    tick_us : int > 0 [µs]
    settings : ControllerSettings or mapping of str to int or None
        The variant's settings ready made, or overrides of the calibration's (see
        :func:`controller_settings`).

    Raises
    ------
    UnknownControllerError
        Unknown name (the node turns it into a one-line CLI error).
    SettingsError
        Settings the variant refuses.
    """
    cls = controller_class(name)
    if not isinstance(settings, ControllerSettings):
        settings = controller_settings(name, calibration, settings)
    return cls(calibration, tick_us, settings)
