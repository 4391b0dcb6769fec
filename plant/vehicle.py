"""The vehicles the plant simulates: one interface every car implements, and a registry by name.

A vehicle is a registered description, not a copy of the plant. The one plant application
(:class:`abs_plant.app.PlantApp`) drives any :class:`Vehicle` through the same protocol per
control tick::

    m = vehicle.measure()                  # the sensors at t_k
    vehicle.step((T_1, …, T_n))            # one command per corner, held over [t_k, t_k+1)
    if vehicle.finished: ...               # why the run ended, or None

and everything else it needs of a car comes from the car's :class:`VehicleEntry`: its scenario
(type, file and command-line form), its model, what its frames carry
(:class:`VehicleSignals`), its trace record, its summary. The names are the wire contract's
(:data:`abs_dbc.vehicles.VEHICLES`); the entries are imported when first asked for, as
python-can's backend table imports an interface (:data:`ENTRY_MODULES`), so a new vehicle's
plant side is its own modules and one line here.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cache
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from abs_dbc import Codec
from abs_dbc.vehicles import DEFAULT_VEHICLE, VEHICLES, registered
from abs_plant.quarter_car import EndReason


class Vehicle(Protocol):
    """A car the plant simulates, tick by tick (module docstring): ``corners`` wheels, in the
    wire map's corner order; ``state`` is the truth the truth frames and the trace report,
    ``measure()`` what the sensors send; ``tick``, ``t_s`` [s] and ``finished`` (an
    :class:`~abs_plant.quarter_car.EndReason`, None while the run goes on) as the quarter car's.
    """

    corners: int
    scenario: Any

    @property
    def tick(self) -> int: ...

    @property
    def t_s(self) -> float: ...

    @property
    def finished(self) -> EndReason | None: ...

    @property
    def state(self) -> Any: ...

    def measure(self) -> Any: ...

    def step(self, torque_cmd_nm: Sequence[float]) -> None: ...


class VehicleSignals(Protocol):
    """What a vehicle's frames carry: each message's values by the DBC's signal names, counters
    left out (``truth`` gives every truth message's, in the wire map's order, for the DBC's
    RunState name ``run_state``; ``inertial`` is asked only of a vehicle that has one).

    Built per run from the codec and the scenario (it refuses, in one line, a surface the
    value tables do not know). The plant application adds the E2E counters, sends each
    message at its cycle, saturates the sensor values at their signals' ranges, as a sensor's
    output stage does, and clamps and counts a truth value outside its range.
    """

    def pedal(self, vehicle: Any) -> dict[str, float]: ...

    def inertial(self, vehicle: Any) -> dict[str, float]: ...

    def wheel_speeds(self, vehicle: Any) -> dict[str, float]: ...

    def truth(self, vehicle: Any, run_state: str) -> list[dict[str, float]]: ...


@dataclass(frozen=True)
class VehicleEntry:
    """One vehicle on the plant's side: what the one plant application reads of it.

    Attributes
    ----------
    name : str
        As :data:`abs_dbc.vehicles.VEHICLES` names it.
    scenario_type : type
        Its scenario (``from_mapping``, ``from_file``, ``to_mapping``, ``control_tick_s``,
        ``end_tick``, ``stop_speed_m_s``, ``faults``).
    scenario_from_args : callable (args, surface=None) -> scenario
        The scenario the command-line options describe.
    worst_cases : callable scenario -> iterable of (message, signal, value, what, why)
        The largest value of each signal a run of the scenario can send, named (``what``,
        with a hint ``why``), for :func:`abs_plant.app.check_scenario_fits_the_wire`.
    model : callable (scenario, stepper=None) -> Vehicle
        The car; ``stepper`` as :func:`abs_plant.c_stepper.resolve_stepper` takes it.
    signals : callable (codec, scenario) -> VehicleSignals
    trace_dtype : numpy dtype
        Its trace's columns, in file order.
    trace_row : callable (vehicle, commands or None) -> tuple
        One row of :attr:`trace_dtype` for the current tick: the truth, the sensors, the
        driver and the commands held over the tick (None: the final row, NaN commands).
    summarize : callable (trace, end_reason, scenario) -> dict
        The plant's summary of a trace (without the command counts the app adds).
    add_arguments : callable parser -> None, optional
        Adds the vehicle's own scenario options (beside the shared ones of
        :func:`abs_plant.cli_args.add_scenario_arguments`).
    options_given : callable args -> list of str, optional
        Which of those options ``args`` holds, as written on the command line (for a run of
        another vehicle to refuse: it would ignore them).
    ecu_view : tuple of (column, message, signal)
        Trace columns the bench fills from the ECU's status frames, as it sees them on the bus
        (:mod:`abs_bench.runs.ecu_view`); the first names the column that dates the view, the
        tick of its message. Empty: the trace has none.
    campaign_fields : tuple of str
        Scenario fields a campaign may give besides those of the default scenario's plain
        form (fields that form leaves out at their defaults), in the order of a campaign's
        axes. Empty: none.
    """

    name: str
    scenario_type: type
    scenario_from_args: Callable[..., Any]
    worst_cases: Callable[[Any], Iterable[tuple[str, str, float, str, str]]]
    model: Callable[..., Vehicle]
    signals: Callable[[Codec, Any], VehicleSignals]
    trace_dtype: np.dtype[Any]
    trace_row: Callable[[Any, Sequence[float] | None], tuple[Any, ...]]
    summarize: Callable[[NDArray[np.void], EndReason | None, Any], dict[str, Any]]
    ecu_view: tuple[tuple[str, str, str], ...] = ()
    campaign_fields: tuple[str, ...] = ()
    add_arguments: Callable[[Any], None] | None = None
    options_given: Callable[[Any], list[str]] | None = None


#: The module that holds each vehicle's entry (as ``ENTRY``), imported when first asked for.
ENTRY_MODULES: Mapping[str, str] = {
    "quarter-car": "abs_plant.quarter_car_wire",
    "four-wheel": "abs_plant.four_wheel_wire",
}


@cache
def plant_vehicle(name: str) -> VehicleEntry:
    """The entry of the vehicle called ``name`` (:func:`abs_dbc.vehicles.registered`)."""
    entry: VehicleEntry = registered(ENTRY_MODULES, name, "ENTRY")
    return entry


def entry_of(scenario: object) -> VehicleEntry:
    """The entry of the vehicle a scenario is for (its ``vehicle`` class attribute)."""
    return plant_vehicle(str(getattr(scenario, "vehicle")))  # noqa: B009 - a class attribute


def add_vehicle_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--vehicle`` (the wire contract's names) and every vehicle's own options."""
    parser.add_argument("--vehicle", choices=tuple(VEHICLES), default=DEFAULT_VEHICLE,
                        help="; ".join(f"{v.name}: {v.summary}" for v in VEHICLES.values())
                        + f" (default {DEFAULT_VEHICLE})")
    for name in VEHICLES:
        add_arguments = plant_vehicle(name).add_arguments
        if add_arguments is not None:
            add_arguments(parser)


def scenario_from_args(args: argparse.Namespace, *, surface: str | None = None) -> Any:
    """The scenario of ``--vehicle`` (default the quarter car) the options describe."""
    name = getattr(args, "vehicle", None) or DEFAULT_VEHICLE
    return plant_vehicle(name).scenario_from_args(args, surface=surface)


def other_vehicles_options(args: argparse.Namespace) -> list[tuple[str, str]]:
    """(option, vehicle) for every option of a vehicle other than ``--vehicle`` given in
    ``args``: a run of ``--vehicle`` would ignore them."""
    chosen = getattr(args, "vehicle", None) or DEFAULT_VEHICLE
    given: list[tuple[str, str]] = []
    for name in VEHICLES:
        options_given = plant_vehicle(name).options_given
        if name != chosen and options_given is not None:
            given.extend((option, name) for option in options_given(args))
    return given
