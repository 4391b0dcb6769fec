"""The ECU side of each vehicle: its channel set, found by the names of :mod:`abs_dbc.vehicles`.

One app (:class:`abs_ecu.app.EcuApp`) runs every vehicle; what differs between vehicles is a
:class:`ChannelSet`, one module per vehicle, listed by name in :data:`CHANNEL_SET_TABLE` and
imported when first asked for (as the controllers are, :mod:`abs_ecu.variants`). A channel set
says

* which **streams** the ECU supervises (the wire map's roles: wheel speeds, pedal, inertial…)
  and how a decoded frame of each becomes the core's sample;
* its **speed source** (``measured``: a signal of the wheel-speed frame; ``estimated``: the
  reference-speed estimator from the wheels and the accelerometer), its **entry policy**
  (``first-build``: the ECU builds the torque itself; ``pass-through``: the driver's demand
  passes until a wheel shows the road's limit) and its **channel layouts** (1; 4, or 3 with the
  rear axle select-low);
* how the core is built from the options every vehicle takes (:class:`EcuOptions`), in Python
  and in C;
* what its command's flag signals and its status frames carry (the frames' and per-corner
  signals' names come from the wire map), and in which order a status tick sends status and
  command (:attr:`ChannelSet.status_first`).

Adding a vehicle's ECU side is its module and one entry in :data:`CHANNEL_SET_TABLE`.
"""

from __future__ import annotations

import importlib
from abc import ABC, abstractmethod
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any, ClassVar

from abs_dbc import Frame, MessageCodec
from abs_dbc.secoc_nodes import EcuSecOC
from abs_dbc.vehicles import UnknownVehicleError, vehicle
from abs_ecu.calibration import Calibration, default_calibration
from abs_ecu.codes import RxCode
from abs_ecu.errors import ConfigurationError
from abs_ecu.settings import ControllerSettings

#: Each vehicle's channel set, by the vehicle's name: the module and object that describe it.
CHANNEL_SET_TABLE: dict[str, str] = {
    "quarter-car": "abs_ecu.quarter_car_ecu:CHANNEL_SET",
    "four-wheel": "abs_ecu.four_wheel_ecu:CHANNEL_SET",
}

MEASURED = "measured"
ESTIMATED = "estimated"
FIRST_BUILD = "first-build"
PASS_THROUGH = "pass-through"


@dataclass(frozen=True)
class EcuOptions:
    """What every vehicle's ECU is built from (``abs-ecu``'s options).

    Attributes
    ----------
    calibration : Calibration or None
        None: the packaged one.
    tick_us : int > 0 [µs]
    controller : str
        A name of :data:`abs_ecu.variants.CONTROLLERS`.
    settings : ControllerSettings or mapping of str to int or None
    slip_target : {"fixed", "adaptive"} or None
        None: the vehicle's default (:attr:`ChannelSet.default_slip_target`).
    rear_axle : {"select-low", "individual"} or None
        The rear channels' layout, for a vehicle that has a choice (None: its calibration's).
    """

    calibration: Calibration | None = None
    tick_us: int = 1000
    controller: str = "flc-vzlc"
    settings: ControllerSettings | Mapping[str, int] | None = None
    slip_target: str | None = None
    rear_axle: str | None = None


class ChannelSet(ABC):
    """A vehicle's ECU description (module docstring)."""

    vehicle: ClassVar[str]
    #: The roles of the wire map the ECU takes frames of (``wheel_speeds`` drives the tick).
    streams: ClassVar[tuple[str, ...]]
    speed_source: ClassVar[str]
    entry_policy: ClassVar[str]
    #: The channel layouts the vehicle's brake may have (the first is the default).
    layouts: ClassVar[tuple[int, ...]]
    default_slip_target: ClassVar[str]
    #: On a status tick: the status frames before the command (True) or after it.
    status_first: ClassVar[bool]

    # -- building ---------------------------------------------------------------------------

    def check(self, options: EcuOptions) -> None:
        """Refuse options this vehicle does not take (one line)."""
        if options.rear_axle is not None and len(self.layouts) < 2:
            choosing = [name for name in CHANNEL_SET_TABLE if len(_load(name).layouts) > 1]
            raise ConfigurationError(
                f"Expected --rear-axle only with --vehicle {' or '.join(choosing)} (a brake "
                f"with a choice of rear layouts), but the {self.vehicle} car has "
                f"{self.layouts[0]} channel.")

    def calibrations(self, options: EcuOptions) -> tuple[Any, ...]:
        """The calibration records the ECU runs with for ``options`` (what ``abs-bench
        replay`` checks a digest of): the quarter-car calibration by default."""
        return (options.calibration or default_calibration(),)

    def rear_axle_as_run(self, options: EcuOptions) -> str | None:
        """The rear axle as the ECU runs it for ``options`` (None: no choice of rear
        layouts)."""
        return None

    @abstractmethod
    def core(self, options: EcuOptions) -> Any:
        """The Python core for ``options``."""

    @abstractmethod
    def c_app(self, options: EcuOptions, secoc: EcuSecOC | None, build: str) -> Any:
        """The C firmware's app (SIL build ``build``) for ``options``."""

    # -- frames in --------------------------------------------------------------------------

    @abstractmethod
    def sample(self, role: str, rx: RxCode, counter: int, values: Any,
               corners: Sequence[int]) -> Any:
        """The core's sample of one decoded frame of ``role``.

        ``values`` are the frame's raw values (None unless its checks left values: OK or
        OUT_OF_RANGE), ``corners`` its per-corner values in corner order (zeros unless OK).
        """

    # -- frames out -------------------------------------------------------------------------

    @abstractmethod
    def torques_dnm(self, outputs: Any) -> Sequence[int]:
        """The command's torque per corner [0.1 N·m] from the core's outputs."""

    @abstractmethod
    def command_flags(self, outputs: Any) -> dict[str, int]:
        """The command's signals besides the counter and the torques."""

    @abstractmethod
    def status_encoder(self, status: Sequence[MessageCodec],
                       tick_us: int) -> Callable[[Any], list[Frame]]:
        """What makes the status frames (the wire map's ``status`` messages, in order) of the
        core's outputs; built once per app (the DBC's scales read at configuration time)."""

    @abstractmethod
    def log_line(self, outputs: Any) -> str:
        """One line of status for ``abs-ecu --log-status``."""


def channel_set(name: str) -> ChannelSet:
    """The channel set of vehicle ``name``.

    Raises
    ------
    UnknownVehicleError
        Not a vehicle of :mod:`abs_dbc.vehicles`, or one without an ECU side here.
    """
    vehicle(name)  # refuses an unknown name in its own words
    if name not in CHANNEL_SET_TABLE:
        raise UnknownVehicleError(f"Expected a vehicle with an ECU channel set among "
                                  f"{', '.join(CHANNEL_SET_TABLE)}, but got {name!r}.")
    return _load(name)


@cache
def _load(name: str) -> ChannelSet:
    module_name, _, attribute = CHANNEL_SET_TABLE[name].partition(":")
    found: ChannelSet = getattr(importlib.import_module(module_name), attribute)
    return found


def make_app(vehicle_name: str, options: EcuOptions, *, core: str = "python",
             secoc: EcuSecOC | None = None, build: str = "release") -> Any:
    """The ECU app of ``vehicle_name`` on ``core`` ("python" or "c") for ``options``.

    Raises
    ------
    CapabilityError
        SecOC asked of a vehicle that does not offer it.
    ConfigurationError
        Options the vehicle refuses.
    """
    from abs_dbc.vehicles import Capability
    from abs_ecu.app import EcuApp

    description = vehicle(vehicle_name)
    if secoc is not None:
        description.require(Capability.SECOC, "--secoc on")
    chosen = channel_set(vehicle_name)
    chosen.check(options)
    if core == "c":
        return chosen.c_app(options, secoc, build)
    return EcuApp(chosen.core(options), secoc=secoc)
