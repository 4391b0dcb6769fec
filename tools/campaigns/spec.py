"""A campaign: a name, a base scenario, and the axes whose product (or a sample) are its runs.

A campaign file is TOML or JSON; ``abs-bench sweep`` builds the same mapping from its options::

    name = "surfaces-by-speed"     # the dataset's partition; default: the file's stem
    sample = 200                   # optional: a random sample of this many runs ...
    sample_seed = 1                # ... drawn with this seed (default 0)

    [scenario]                     # the base scenario: any field of a scenario file
    end_time_s = 5.0

    [axes]                         # each a list; the runs are the product of all of them
    surface = ["dry_asphalt", "snow", "dry_asphalt,snow@20"]   # a profile is a μ-jump
    initial_speed_m_s = [15.0, 30.0]
    pedal = ["4000", "0@0,4000@0.2"]
    control_tick_s = [0.001]
    noise_seed = [0, 1, 2]
    vehicle_speed_noise_m_s = [0.0, 0.05]
    controller = ["flc-vzlc", {name = "pid", settings = {kp_dnm = [40000, 60000]}}]
    core = ["c"]                   # python (default), c, or pil (the live image; on a bus)
    bus = ["inprocess"]            # inprocess (default), netns or sandbox
    secoc = ["off"]                # off (default) or on: authenticated control frames
    faults = [[], ["drop:WheelSpeed:rate=0.05:from=0.5"]]   # fault schedules (inprocess)
    slip_target = ["fixed", "adaptive"]   # the ECU's slip target (default: the vehicle's)

The vehicle axis: ``vehicle = ["quarter-car", "four-wheel"]`` (default the quarter car). The
four-wheel car's own scenario fields are axes too (``accel_bias_m_s2``, ``accel_noise_m_s2``,
``yaw_rate_noise_rad_s``, ``yaw_rate_bias_rad_s``, ``channels``, ``driver_steers``,
``load_state``, ``grade_pct``, ``accel_bias_drift_m_s3``, ``wheel_dropout``,
``tone_wheel_fault``, ``lane_radius_m``; its ``surface``
takes ``LEFT/RIGHT`` for a μ-split), and the quarter car's ``initial_slip`` and
``vehicle_speed_noise_m_s`` are its own: a field given (base scenario, axis or point) for a
vehicle of the campaign that has no such field is refused once, naming the field and the
vehicles it applies to. A four-wheel run starts from the four-wheel car's defaults with the
fields the campaign gives; its faults (the faults axis) go into its scenario, as ``abs-bench run
--vehicle four-wheel --fault`` puts them; it runs in-process (what :mod:`abs_dbc.vehicles`
offers that car), SecOC off or on, and its row carries ``abs-bench robustness``'s
verdict on it (``robustness_*`` columns: :mod:`abs_bench.reports.robustness`).

Points: ``points = [{accel_bias_m_s2 = -0.3}, {grade_pct = 4.0, end_time_s = 45.0}, …]`` lists
runs that are not a product: each point is a table of axis values (scenario fields, and
``faults``), and the campaign's runs are the points times the other axes (``abs-bench
robustness``'s cases are such a list: ``examples/robustness.toml``). A field may be on a point
or an axis, not both.

Every scalar field of a scenario, ``surface`` and ``pedal`` can be an axis (an axis replaces the
base scenario's value). A controller is its name or a table with its ``settings`` (the
variant's own setting names and firmware integers, as :mod:`abs_ecu.settings` declares them,
each a value or a list: the lists multiply). ``none`` is no ECU, as ``abs-bench run
--controller none``: an open-loop run whose one setting, ``torque_dnm``, is the constant torque
command in the DBC's 0.1 N·m (``{name = "none", settings = {torque_dnm = [8000, 12000]}}``);
it takes no faults and no SecOC (there is no link to an ECU). With ``sample``, a numeric
scenario axis may also be a range ``{min = 10.0, max = 40.0}`` (uniform; ``noise_seed`` and
``substeps`` as whole numbers, both ends included): then every run draws each axis on its own;
with lists only, the sample is drawn from the product without repeats.

The bus axis: ``inprocess`` hands the frames over in one process (the fast path); ``netns``
runs ``abs-ecu`` and ``abs-plant`` as processes on a vcan0 of the worker's own, in a network
namespace of its own (:mod:`abs_bench.campaigns.netns`); ``sandbox`` the same in a sandbox
kernel of the run's own (:mod:`abs_bench.sandbox`).

The faults axis: each entry a fault schedule, a list of ``abs-bench run --fault`` specs
(:mod:`abs_link.fault_spec`; ``[]`` is no faults, the default), each parsed by the fault model's
parser before any run; a run with faults is ``abs-bench run --bus inprocess --fault …``'s run
(:mod:`abs_bench.campaigns.faults`). Faults go on this axis, not in the base scenario, and
take the inprocess bus only.

The secoc axis: ``on`` runs both nodes with SecOC-style authenticated wheel speeds and command
(the quarter car's and the four-wheel car's alike), as ``abs-bench run --secoc on`` does, with
the worker's key file (``ABS_BENCH_SECOC_KEY`` or the development key ``scripts/setup`` makes);
the key is not part of a run's key (the control is the same whatever the key). Each run is a
SecOC session of its own (a session key from fresh nonces), so two runs of one point give the
same row here too.

The slip_target axis: the ECU's slip-target mode (:mod:`abs_ecu.slip_target`), ``fixed`` or
``adaptive``, as ``abs-bench run --slip-target`` chooses it, for either vehicle; without the axis
each vehicle's ECU runs its own default (the quarter car's ``fixed``, the four-wheel car's
``adaptive``: :func:`abs_bench.runs.controllers.default_slip_target`). A run whose slip target is
its vehicle's default is the run without the axis, key and all: a run's parameters name the
slip target only when it is not the default, so the campaigns and datasets from before the axis
keep their keys. Controller ``none`` takes no slip target (an open-loop run has no ECU).

Everything is checked before any run starts; a problem is one :class:`CampaignError` line that
names the field, the value and what was expected.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import random
import re
import tomllib
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from abs_bench.campaigns import CampaignError
from abs_bench.campaigns.faults import check_fault_bus, check_fault_schedule
from abs_bench.errors import BenchError
from abs_bench.runs.controllers import (
    CORES,
    DEFAULT_CONTROLLER,
    DEFAULT_CORE,
    NONE,
    PIL_CORE,
    default_slip_target,
    make_ecu_app,
)
from abs_dbc import default_codec
from abs_dbc.errors import AbsDbcError
from abs_dbc.vehicles import DEFAULT_VEHICLE, VEHICLES, Capability
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_ecu.slip_target import SLIP_TARGET_MODES
from abs_ecu.variants import CONTROLLERS
from abs_plant.app import check_scenario_fits_the_wire
from abs_plant.errors import PlantError
from abs_plant.scenario import MAX_SCENARIO_FILE_BYTES, Scenario
from abs_plant.vehicle import plant_vehicle

#: Scenario fields that can be axes: every field of a scenario file but the plant parameters
#: (those go into the base scenario).
SCENARIO_AXES: tuple[str, ...] = tuple(k for k in Scenario().to_mapping() if k != "params")
#: Scenario axes whose values are whole numbers (a range draws integers).
_INTEGER_AXES = ("noise_seed", "substeps")
#: Axes of a run besides its scenario, in the order the product takes them.
RUN_AXES = ("controller", "core", "bus", "secoc", "faults")
AXES = (*SCENARIO_AXES, *RUN_AXES)
#: Axes of a run that take part in the product only when given (as :data:`EXTRA_AXES`), so the
#: runs, their order and a sample of a campaign without them are what they were before them.
OPTIONAL_RUN_AXES = ("slip_target",)


def vehicle_fields(name: str) -> tuple[str, ...]:
    """The scenario fields a campaign may give the vehicle ``name``: its default scenario's
    plain form's, but ``vehicle``, ``params`` and ``faults`` (faults go on their axis), then
    the fields that form leaves out at their defaults which the vehicle offers campaigns
    (:attr:`abs_plant.vehicle.VehicleEntry.campaign_fields`)."""
    entry = plant_vehicle(name)
    fields = [k for k in entry.scenario_type().to_mapping()
              if k not in ("vehicle", "params", "faults")]
    return (*fields, *(k for k in entry.campaign_fields if k not in fields))


#: Axes besides :data:`AXES`: the vehicle, and the other vehicles' own scenario fields. They
#: take part in a campaign's product only when given, so a quarter-car campaign's runs, and
#: their order and sample, are what they were before the vehicle axis.
EXTRA_AXES: tuple[str, ...] = ("vehicle", *dict.fromkeys(
    k for name in VEHICLES for k in vehicle_fields(name) if k not in SCENARIO_AXES))

#: How a run's frames travel (module docstring).
BUS_MODES = ("inprocess", "netns", "sandbox")
DEFAULT_BUS = "inprocess"
#: SecOC off or on (module docstring).
SECOC_MODES = ("off", "on")
DEFAULT_SECOC = "off"

#: Most runs one campaign may hold: beyond it, sample.
MAX_RUNS = 200_000
#: A campaign's name is a directory name in the dataset (``campaign=<name>``).
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}\Z")
_KNOWN_KEYS = ("name", "sample", "sample_seed", "scenario", "axes", "points")


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign: everything the run depends on besides the code.

    Attributes
    ----------
    scenario : Scenario
    controller : str
        A variant of :data:`abs_ecu.variants.CONTROLLERS`.
    settings : tuple of (str, int)
        The variant's settings given by the campaign (name, firmware integer), sorted; the
        others are the variant's defaults and the calibration's.
    core : str
        ``python`` or ``c``.
    bus : str
        One of :data:`BUS_MODES`.
    faults : tuple of str
        The fault schedule: fault spec strings (empty: no faults).
    secoc : str
        ``off`` or ``on`` (authenticated control frames).
    ecu_cmd : str or None
        Another ECU than the bench's (``abs-bench sweep --ecu-cmd``, a bus run): its command
        as given, ``{interface}``/``{channel}`` unreplaced; None: ``controller`` on ``core``.
    vehicle : str
        A vehicle of :data:`abs_dbc.vehicles.VEHICLES`; ``scenario`` is its scenario type.
    slip_target : str or None
        The ECU's slip-target mode when it is not the vehicle's default; None: the default
        (a campaign gives None for the default, so the run keeps the key it had before the
        slip_target axis).
    """

    scenario: Any
    controller: str
    settings: tuple[tuple[str, int], ...] = ()
    core: str = DEFAULT_CORE
    bus: str = DEFAULT_BUS
    faults: tuple[str, ...] = ()
    secoc: str = DEFAULT_SECOC
    ecu_cmd: str | None = None
    vehicle: str = DEFAULT_VEHICLE
    slip_target: str | None = None

    def parameters(self) -> dict[str, Any]:
        """Plain data that determines the run (with the code's hashes: its key); ``ecu_cmd``
        only when set, ``vehicle`` only for another than the quarter car and ``slip_target``
        only when set, so the quarter car's runs with the bench's ECU keep their keys."""
        extra: dict[str, Any] = {} if self.ecu_cmd is None else {"ecu_cmd": self.ecu_cmd}
        if self.vehicle != DEFAULT_VEHICLE:
            extra["vehicle"] = self.vehicle
        if self.slip_target is not None:
            extra["slip_target"] = self.slip_target
        return {
            "scenario": self.scenario.to_mapping(),
            "controller": self.controller,
            "settings": dict(self.settings),
            "core": self.core,
            "bus": self.bus,
            "faults": list(self.faults),
            "secoc": self.secoc,
            **extra,
        }

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, Any]) -> RunSpec:
        """The inverse of :meth:`parameters`."""
        vehicle = str(parameters.get("vehicle", DEFAULT_VEHICLE))
        scenario_type: Any = plant_vehicle(vehicle).scenario_type
        return cls(
            scenario=scenario_type.from_mapping(parameters["scenario"]),
            controller=str(parameters["controller"]),
            settings=tuple(sorted((str(k), int(v)) for k, v in
                                  dict(parameters["settings"]).items())),
            core=str(parameters["core"]),
            bus=str(parameters["bus"]),
            faults=tuple(str(f) for f in parameters["faults"]),
            secoc=str(parameters.get("secoc", DEFAULT_SECOC)),
            ecu_cmd=None if parameters.get("ecu_cmd") is None else str(parameters["ecu_cmd"]),
            vehicle=vehicle,
            slip_target=None if parameters.get("slip_target") is None
            else str(parameters["slip_target"]),
        )

    @property
    def slip_target_mode(self) -> str:
        """The slip-target mode the run's ECU runs: the given one, or its vehicle's default."""
        return self.slip_target or default_slip_target(self.vehicle)

    def describe(self) -> str:
        """One line for the terminal: what varies in campaigns, compactly."""
        sc = self.scenario
        if self.vehicle != DEFAULT_VEHICLE:
            return (f"{self.vehicle} {sc.road_string} {sc.initial_speed_m_s:g} m/s pedal "
                    f"{sc.pedal.to_string()} seed {sc.noise_seed}, {self.controller_label}, "
                    f"core {self.core}" + (f", faults {list(self.faults)}" if self.faults
                                           else "")
                    + (f", slip target {self.slip_target}" if self.slip_target else ""))
        noise = (f" noise {sc.wheel_speed_noise_rad_s:g} rad/s {sc.vehicle_speed_noise_m_s:g} "
                 f"m/s seed {sc.noise_seed}" if sc.wheel_speed_noise_rad_s
                 or sc.vehicle_speed_noise_m_s else f" seed {sc.noise_seed}")
        return (f"{sc.road.to_string()} {sc.initial_speed_m_s:g} m/s pedal "
                f"{sc.pedal.to_string()} tick {sc.control_tick_s * 1e3:g} ms{noise}, "
                f"{self.controller_label}, core {self.core}, bus {self.bus}"
                + (f", secoc {self.secoc}" if self.secoc != DEFAULT_SECOC else "")
                + (f", faults {list(self.faults)}" if self.faults else "")
                + (f", slip target {self.slip_target}" if self.slip_target else "")
                + (f", ecu-cmd {self.ecu_cmd!r}" if self.ecu_cmd else ""))

    @property
    def open_loop_torque_nm(self) -> float | None:
        """The constant torque command of an open-loop run [N·m] (None with an ECU)."""
        if self.controller != NONE:
            return None
        return dict(self.settings)[OPEN_LOOP_SETTING] * _torque_scale_nm()

    @property
    def controller_label(self) -> str:
        """The controller with its campaign settings, e.g. ``pid kp_dnm=40000``."""
        return " ".join([self.controller, *(f"{k}={v}" for k, v in self.settings)])


@dataclass(frozen=True)
class Campaign:
    """A named set of runs.

    Attributes
    ----------
    name : str
        The dataset partition the runs go to.
    runs : tuple of RunSpec
        Distinct runs, in product order (or in the sample's order).
    product_size : int or None
        How many runs the product of the axes holds; None when an axis is a range.
    sample : int or None
        The sample's size asked for; None for the whole product.
    """

    name: str
    runs: tuple[RunSpec, ...]
    product_size: int | None
    sample: int | None = None


# -- reading ------------------------------------------------------------------------------------


def load_campaign_file(path: str | Path) -> dict[str, Any]:
    """A campaign file's mapping, with ``name`` defaulting to the file's stem.

    Raises
    ------
    CampaignError
        Unreadable, not ``.toml``/``.json``, too big, or not valid TOML/JSON.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".toml", ".json"):
        raise CampaignError(f"Expected a campaign file ending in .toml or .json, but got "
                            f"{str(path)!r}.")
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_SCENARIO_FILE_BYTES + 1)
    except OSError as err:
        raise CampaignError(f"Expected a readable campaign file, but got {str(path)!r}: "
                            f"{err.strerror or err}") from err
    if len(raw) > MAX_SCENARIO_FILE_BYTES:
        raise CampaignError(f"Expected a campaign file of at most {MAX_SCENARIO_FILE_BYTES} "
                            f"bytes, but {str(path)!r} holds more.")
    try:
        text = raw.decode("utf-8")
        data = json.loads(text) if suffix == ".json" else tomllib.loads(text)
    except (UnicodeDecodeError, ValueError, RecursionError) as err:
        raise CampaignError(f"Expected valid {suffix[1:].upper()} in {str(path)!r}, but got: "
                            f"{err}") from err
    if not isinstance(data, dict):
        raise CampaignError(f"Expected a table of campaign fields in {str(path)!r}, but got "
                            f"{type(data).__name__}.")
    data.setdefault("name", path.stem)
    return data


def default_name(mapping: Mapping[str, Any]) -> str:
    """A name for a campaign given without one: ``sweep-`` and a hash of what it asks for, so
    the same options resume the same campaign and other options never mix with it."""
    text = json.dumps({k: v for k, v in mapping.items() if k != "name"}, sort_keys=True,
                      default=str)
    return "sweep-" + hashlib.sha256(text.encode()).hexdigest()[:10]


def campaign_from_mapping(mapping: Mapping[str, Any]) -> Campaign:
    """Build and check a campaign (module docstring) from plain data.

    Raises
    ------
    CampaignError
        Any field, axis or value that cannot run, named.
    """
    unknown = sorted(set(mapping) - set(_KNOWN_KEYS))
    if unknown:
        raise CampaignError(f"Expected campaign fields among {list(_KNOWN_KEYS)}, but got "
                            f"unknown {unknown}.")
    name = mapping.get("name")
    if name is None:
        name = default_name(mapping)
    if not isinstance(name, str) or not _NAME.match(name):
        raise CampaignError("Expected the campaign's name to be letters, digits, '.', '_' or "
                            f"'-' (at most 100, starting with a letter or digit), but got "
                            f"{name!r}.")
    base = _table(mapping.get("scenario", {}), "scenario")
    axes = _table(mapping.get("axes", {}), "axes")
    unknown_axes = sorted(set(axes) - set(AXES) - set(EXTRA_AXES) - set(OPTIONAL_RUN_AXES))
    if unknown_axes:
        raise CampaignError(f"Expected axes among {[*AXES, *EXTRA_AXES, *OPTIONAL_RUN_AXES]}, "
                            f"but got unknown "
                            f"{unknown_axes}.")
    sample = mapping.get("sample")
    if sample is not None and (isinstance(sample, bool) or not isinstance(sample, int)
                               or not 1 <= sample <= MAX_RUNS):
        raise CampaignError(f"Expected sample to be a whole number within [1, {MAX_RUNS}], "
                            f"but got {sample!r}.")
    seed = mapping.get("sample_seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise CampaignError(f"Expected sample_seed to be a whole number >= 0, but got "
                            f"{seed!r}.")
    if sample is None and "sample_seed" in mapping:
        raise CampaignError("Expected sample_seed only with sample (a random sample).")
    if "faults" in base:
        raise CampaignError("Expected faults on the faults axis (a list of schedules), not in "
                            f"the campaign's base scenario, but got faults = {base['faults']!r}.")
    points = _points(mapping.get("points"), axes)
    vehicles = _vehicles(axes)
    _check_fields_apply(vehicles, base, axes, points)
    try:
        # The quarter car's base scenario gives the default of every axis not given (for a
        # campaign without the quarter car, the defaults are never used: _build_runs).
        base_scenario = Scenario.from_mapping(base if DEFAULT_VEHICLE in vehicles else {})
    except PlantError as err:
        raise CampaignError(f"the campaign's base scenario: {err}") from err
    levels = _axis_levels(axes, base_scenario, sampling=sample is not None)
    if points is not None:
        levels[_POINT] = points
    runs, product_size = _expand(levels, sample, seed)
    given = [a for a in axes if a not in (*RUN_AXES, *OPTIONAL_RUN_AXES, "vehicle")]
    built = _build_runs(base_scenario.to_mapping(), runs, base, given)
    _check_firmware(built)
    return Campaign(name=name, runs=tuple(built), product_size=product_size, sample=sample)


def _table(value: Any, what: str) -> dict[str, Any]:
    if not isinstance(value, Mapping):
        raise CampaignError(f"Expected {what} to be a table, but got {value!r}.")
    return dict(value)


# -- axes ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Range:
    """A numeric axis drawn uniformly from [low, high] (sampling only)."""

    low: float
    high: float
    integer: bool

    def draw(self, rng: random.Random) -> float | int:
        if self.integer:
            return rng.randint(int(self.low), int(self.high))
        # Six significant digits: a command line that reproduces the run stays readable, and
        # the value it gives is the very value the run had.
        return float(f"{rng.uniform(self.low, self.high):.6g}")


#: An axis: its values (a list), or a range to draw from.
_Levels = list[Any] | _Range


def _axis_levels(axes: Mapping[str, Any], base: Scenario, *, sampling: bool
                 ) -> dict[str, _Levels]:
    """Every axis's values, in :data:`AXES` order; an axis not given has the base's one."""
    base_values = base.to_mapping()
    out: dict[str, _Levels] = {}
    for axis in AXES:
        if axis not in axes:
            out[axis] = _default_levels(axis, base_values)
            continue
        value = axes[axis]
        if isinstance(value, Mapping) and axis in SCENARIO_AXES:
            out[axis] = _range(axis, value, sampling=sampling)
            continue
        if not isinstance(value, list) or not value:
            raise CampaignError(f"Expected axis {axis} to be a non-empty list, but got "
                                f"{value!r}.")
        if axis == "controller":
            out[axis] = [variant for entry in value for variant in _controller_variants(entry)]
        elif axis == "faults":
            out[axis] = [_fault_schedule(entry) for entry in value]
        elif axis == "core":
            out[axis] = [_choice("core", entry, (*CORES, PIL_CORE)) for entry in value]
        elif axis == "bus":
            out[axis] = [_choice("bus", entry, BUS_MODES) for entry in value]
        elif axis == "secoc":
            out[axis] = [_choice("secoc", entry, SECOC_MODES) for entry in value]
        else:
            out[axis] = list(value)
    for axis in EXTRA_AXES:  # only when given (EXTRA_AXES)
        if axis not in axes:
            continue
        value = axes[axis]
        if isinstance(value, Mapping) and axis != "vehicle":
            out[axis] = _range(axis, value, sampling=sampling)
        elif not isinstance(value, list) or not value:
            raise CampaignError(f"Expected axis {axis} to be a non-empty list, but got "
                                f"{value!r}.")
        else:
            out[axis] = list(value)
    for axis in OPTIONAL_RUN_AXES:  # only when given (OPTIONAL_RUN_AXES)
        if axis not in axes:
            continue
        value = axes[axis]
        if not isinstance(value, list) or not value:
            raise CampaignError(f"Expected axis {axis} to be a non-empty list, but got "
                                f"{value!r}.")
        out[axis] = [_choice(axis, entry, SLIP_TARGET_MODES) for entry in value]
    return out


#: The levels of a campaign's points (:func:`_points`), the last axis of its product.
_POINT = "points"


def _points(value: Any, axes: Mapping[str, Any]) -> list[dict[str, Any]] | None:
    """A campaign's points (module docstring), each checked; None when it has none.

    Raises
    ------
    CampaignError
        Not a non-empty list of tables of known axes, or a field also given as an axis.
    """
    if value is None:
        return None
    if not isinstance(value, list) or not value:
        raise CampaignError(f"Expected points to be a non-empty list of tables, but got "
                            f"{value!r}.")
    scenario_fields = {*SCENARIO_AXES, *EXTRA_AXES} - {"vehicle"}
    out = []
    for entry in value:
        if not isinstance(entry, Mapping) or not entry:
            raise CampaignError(f"Expected each point as a table of axis values, but got "
                                f"{entry!r}.")
        unknown = sorted(set(entry) - scenario_fields - {"faults"})
        if unknown:
            raise CampaignError(f"Expected a point's fields among the scenario fields and "
                                f"faults, but got unknown {unknown} in {dict(entry)!r}.")
        both = sorted(set(entry) & set(axes))
        if both:
            raise CampaignError(f"Expected {', '.join(both)} on an axis or on points, not "
                                f"both, but the point {dict(entry)!r} has it too.")
        point = dict(entry)
        if "faults" in point:
            point["faults"] = _fault_schedule(point["faults"])
        out.append(point)
    return out


def _vehicles(axes: Mapping[str, Any]) -> list[str]:
    """The campaign's vehicles (the vehicle axis, default the quarter car), each one that
    campaigns are offered for.

    Raises
    ------
    CampaignError
        An unknown vehicle, or one whose description does not offer campaigns.
    """
    value = axes.get("vehicle", [DEFAULT_VEHICLE])
    if not isinstance(value, list) or not value:
        raise CampaignError(f"Expected axis vehicle to be a non-empty list, but got {value!r}.")
    names = [_choice("vehicle", entry, tuple(VEHICLES)) for entry in value]
    for name in names:
        try:
            vehicle_description(name).require(Capability.CAMPAIGN, "abs-bench sweep")
        except AbsDbcError as err:
            raise CampaignError(str(err)) from err
    return names


def _check_fields_apply(vehicles: Sequence[str], base: Mapping[str, Any],
                        axes: Mapping[str, Any], points: Sequence[Mapping[str, Any]] | None
                        ) -> None:
    """Refuse, once, a scenario field given for a vehicle of the campaign that has none.

    Raises
    ------
    CampaignError
        Naming the field, where it was given and the vehicles it applies to.
    """
    given = {**{k: "the base scenario" for k in base},
             **{k: "the points" for p in points or () for k in p if k != "faults"},
             **{k: "an axis" for k in axes
                if k not in (*RUN_AXES, *OPTIONAL_RUN_AXES, "vehicle")}}
    for name in vehicles:
        fields = {*vehicle_fields(name), "params"}
        wrong = sorted(set(given) - fields)
        if wrong:
            field = wrong[0]
            owners = [v for v in VEHICLES if field in vehicle_fields(v)]
            raise CampaignError(
                f"Expected scenario fields of every vehicle of the campaign, but {field} (on "
                f"{given[field]}) is a field of the {', '.join(owners)} car only, and the "
                f"campaign runs the {name} car too" + (f" (and {', '.join(wrong[1:])})"
                                                       if wrong[1:] else "")
                + ": give that vehicle a campaign of its own.")


def _default_levels(axis: str, base_values: Mapping[str, Any]) -> list[Any]:
    if axis == "controller":
        return [(DEFAULT_CONTROLLER, ())]
    if axis == "core":
        return [DEFAULT_CORE]
    if axis == "bus":
        return [DEFAULT_BUS]
    if axis == "secoc":
        return [DEFAULT_SECOC]
    if axis == "faults":
        return [()]
    return [base_values[axis]]


def _range(axis: str, value: Mapping[str, Any], *, sampling: bool) -> _Range:
    if not sampling:
        raise CampaignError(f"Expected axis {axis} as a list (a range {{min, max}} only with "
                            "sample), but got a table.")
    if set(value) != {"min", "max"}:
        raise CampaignError(f"Expected axis {axis} as a range {{min = …, max = …}}, but got "
                            f"{dict(value)!r}.")
    low, high = value["min"], value["max"]
    integer = axis in _INTEGER_AXES
    numbers = (int,) if integer else (int, float)
    for end in (low, high):
        if isinstance(end, bool) or not isinstance(end, numbers) or not math.isfinite(end):
            kind = "whole numbers" if integer else "finite numbers"
            raise CampaignError(f"Expected the range of axis {axis} to be {kind}, but got "
                                f"{dict(value)!r}.")
    if low > high:
        raise CampaignError(f"Expected min <= max in the range of axis {axis}, but got "
                            f"{low!r} > {high!r}.")
    return _Range(float(low), float(high), integer)


def _choice(axis: str, value: Any, allowed: Sequence[str]) -> str:
    if value not in allowed:
        raise CampaignError(f"Expected axis {axis} values among {', '.join(allowed)}, but got "
                            f"{value!r}.")
    return str(value)


def _controller_variants(entry: Any) -> list[tuple[str, tuple[tuple[str, int], ...]]]:
    """A controller entry: a name, or ``{name, settings}`` whose lists multiply."""
    if isinstance(entry, str):
        entry = {"name": entry}
    if not isinstance(entry, Mapping) or "name" not in entry or set(entry) - {"name",
                                                                              "settings"}:
        raise CampaignError("Expected each controller as a name or a table {name = …, "
                            f"settings = {{…}}}}, but got {entry!r}.")
    name = entry["name"]
    if name not in (*CONTROLLERS, NONE):
        raise CampaignError(f"Expected a controller among {', '.join((*CONTROLLERS, NONE))}, "
                            f"but got {name!r}.")
    settings = _table(entry.get("settings", {}), f"the settings of controller {name}")
    if name == NONE and set(settings) != {OPEN_LOOP_SETTING}:
        raise CampaignError(f"Expected controller none with settings = {{{OPEN_LOOP_SETTING} = "
                            f"…}} only (the open-loop torque command, 0.1 N·m; --setting "
                            f"none:{OPEN_LOOP_SETTING}=N), but got {dict(settings)!r}.")
    names = sorted(settings)
    choices: list[list[int]] = []
    for key in names:
        values = settings[key] if isinstance(settings[key], list) else [settings[key]]
        if not values or any(isinstance(v, bool) or not isinstance(v, int) for v in values):
            raise CampaignError(f"Expected setting {key} of controller {name} to be a firmware "
                                f"integer or a non-empty list of them, but got "
                                f"{settings[key]!r}.")
        choices.append(values)
    return [(name, tuple(zip(names, combo, strict=True)))
            for combo in itertools.product(*choices)]


def _fault_schedule(entry: Any) -> tuple[str, ...]:
    if not isinstance(entry, list) or any(not isinstance(s, str) for s in entry):
        raise CampaignError(f"Expected each fault schedule as a list of fault spec strings, "
                            f"but got {entry!r}.")
    schedule = tuple(entry)
    check_fault_schedule(schedule)
    return schedule


# -- product and sample -------------------------------------------------------------------------


def _expand(levels: Mapping[str, _Levels], sample: int | None, seed: int
            ) -> tuple[list[dict[str, Any]], int | None]:
    """The points (axis → value) and the size of the product (None with a range axis)."""
    ranged = [axis for axis, lv in levels.items() if isinstance(lv, _Range)]
    lists = {axis: lv for axis, lv in levels.items() if isinstance(lv, list)}
    size = math.prod(len(v) for v in lists.values())
    if ranged:
        assert sample is not None  # _range refuses a range without sample
        rng = random.Random(seed)
        points = []
        for _ in range(sample):
            point: dict[str, Any] = {}
            for axis, lv in levels.items():
                point[axis] = lv.draw(rng) if isinstance(lv, _Range) else rng.choice(lv)
            points.append(point)
        return points, None
    axes = list(lists)
    if sample is None:
        if size > MAX_RUNS:
            raise CampaignError(f"Expected at most {MAX_RUNS} runs, but the axes multiply to "
                                f"{size}: give sample = N for a random sample.")
        indices: Iterable[int] = range(size)
    elif sample >= size:
        indices = range(size)
    else:
        indices = sorted(random.Random(seed).sample(range(size), sample))
    radices = [len(lists[a]) for a in axes]
    points = []
    for index in indices:
        point = {}
        for axis, radix in zip(reversed(axes), reversed(radices), strict=True):
            index, digit = divmod(index, radix)
            point[axis] = lists[axis][digit]
        points.append({axis: point[axis] for axis in axes})
    return points, size


def _build_runs(base: Mapping[str, Any], points: Sequence[Mapping[str, Any]],
                raw_base: Mapping[str, Any], given_axes: Sequence[str]) -> list[RunSpec]:
    """RunSpecs of the points, each scenario checked, duplicates dropped (first kept).

    A quarter-car run is the base scenario (``base``, every field) with the point's scenario
    axes; another vehicle's run is that vehicle's defaults with what the campaign gives:
    ``raw_base``, the axes in ``given_axes``, the point's own fields, and its faults in the
    scenario.
    """
    runs: list[RunSpec] = []
    seen: set[str] = set()
    for point in points:
        vehicle = str(point.get("vehicle", DEFAULT_VEHICLE))
        own = dict(point.get(_POINT, {}))
        faults = tuple(own.pop("faults", point["faults"]))
        if vehicle == DEFAULT_VEHICLE:
            mapping = dict(base)
            mapping.update({axis: point[axis] for axis in SCENARIO_AXES})
        else:
            mapping = dict(raw_base)
            mapping.update({axis: point[axis] for axis in given_axes})
            if faults:
                mapping["faults"] = list(faults)
        mapping.update(own)
        try:
            scenario_type: Any = plant_vehicle(vehicle).scenario_type
            scenario = scenario_type.from_mapping(mapping)
            check_scenario_fits_the_wire(scenario)
        except PlantError as err:
            where = ", ".join(f"{a}={mapping[a]!r}" for a in (*SCENARIO_AXES, *EXTRA_AXES)
                              if a in mapping and (a in point or a in own))
            raise CampaignError(f"the run with {where}: {err}") from err
        check_fault_bus(faults, point["bus"])
        if point["core"] == PIL_CORE:
            _check_live_image_run(point)
        if vehicle != DEFAULT_VEHICLE:
            _check_vehicle_run(vehicle, point)
        controller, settings = point["controller"]
        if controller == NONE:
            _check_open_loop(dict(settings), {**point, "faults": faults})
        slip_target = point.get("slip_target")
        if slip_target == default_slip_target(vehicle):
            slip_target = None  # the run without the axis: its key (module docstring)
        run = RunSpec(scenario=scenario, controller=controller, settings=tuple(sorted(settings)),
                      core=point["core"], bus=point["bus"], faults=faults,
                      secoc=point["secoc"], vehicle=vehicle, slip_target=slip_target)
        identity = json.dumps(run.parameters(), sort_keys=True)
        if identity not in seen:
            seen.add(identity)
            runs.append(run)
    return runs


def _check_vehicle_run(vehicle: str, point: Mapping[str, Any]) -> None:
    """What a campaign offers a vehicle other than the quarter car (module docstring).

    Raises
    ------
    CampaignError
    """
    if point["bus"] != DEFAULT_BUS:
        raise CampaignError(f"Expected bus {DEFAULT_BUS} for the {vehicle} car's runs (a "
                            f"campaign's netns and sandbox runs are the quarter car's nodes), "
                            f"but got bus {point['bus']}.")
    if point["secoc"] != DEFAULT_SECOC:
        try:
            vehicle_description(vehicle).require(Capability.SECOC, "a campaign with secoc on")
        except AbsDbcError as err:
            raise CampaignError(str(err)) from err


def _check_live_image_run(point: Mapping[str, Any]) -> None:
    """A run with core ``pil``: the Cortex-M4 image live on the bus (``abs-pil-ecu``), as
    ``abs-bench run --core pil`` takes it.

    Raises
    ------
    CampaignError
    """
    controller, settings = point["controller"]
    if point["bus"] == DEFAULT_BUS:
        raise CampaignError(f"Expected bus netns or sandbox with core {PIL_CORE} (the image "
                            f"runs under QEMU as a process on the bus), but got bus "
                            f"{DEFAULT_BUS}.")
    if settings and controller != NONE:
        raise CampaignError(f"Expected no controller settings with core {PIL_CORE} (the image "
                            f"carries the packaged calibration), but got {controller} with "
                            f"{dict(settings)}.")
    if point["secoc"] != DEFAULT_SECOC:
        raise CampaignError(f"Expected secoc off with core {PIL_CORE} (the image has no SecOC).")


#: Controller ``none``'s one setting: the open-loop torque command [0.1 N·m].
OPEN_LOOP_SETTING = "torque_dnm"


def _torque_scale_nm() -> float:
    """N·m per unit of the open-loop setting: the DBC's TorqueRequest scale."""
    return float(default_codec().spec("BrakeTorqueCmd").signals["TorqueRequest"].scale)


def _check_open_loop(settings: Mapping[str, int], point: Mapping[str, Any]) -> None:
    """An open-loop run: a torque the wire carries, and nothing that needs an ECU."""
    torque = default_codec().spec("BrakeTorqueCmd").signals["TorqueRequest"]
    low, high = round(torque.minimum / torque.scale), round(torque.maximum / torque.scale)
    value = settings[OPEN_LOOP_SETTING]
    if not low <= value <= high:
        raise CampaignError(f"Expected controller none's {OPEN_LOOP_SETTING} within [{low}, "
                            f"{high}] (the DBC's TorqueRequest in 0.1 N·m), but got {value}.")
    if point["faults"]:
        raise CampaignError("Expected no faults with controller none (an open-loop run has no "
                            "link to an ECU to fault).")
    if point.get("slip_target") is not None:
        raise CampaignError("Expected no slip_target with controller none (the slip target is "
                            "the ECU's; an open-loop run has none).")
    if point["secoc"] != DEFAULT_SECOC:
        raise CampaignError("Expected secoc off with controller none (SecOC authenticates the "
                            "link to an ECU; an open-loop run has none).")


def _check_firmware(runs: Sequence[RunSpec]) -> None:
    """Build each distinct firmware once (variant, settings, tick, core): what it refuses is
    refused now, before any run."""
    for controller, settings, tick_s, core, vehicle, slip_target in sorted(
            {(r.controller, r.settings, r.scenario.control_tick_s, r.core, r.vehicle,
              r.slip_target_mode) for r in runs if r.controller != NONE}):
        try:
            # Core pil: the C firmware the image is built from (it checks what the image does).
            make_ecu_app(controller, tick_s, "c" if core == PIL_CORE else core, dict(settings),
                         vehicle=vehicle, slip_target=slip_target)
        except BenchError as err:
            car = "" if vehicle == DEFAULT_VEHICLE else f" of the {vehicle} car"
            raise CampaignError(f"controller {controller}{car} on the {core} core at "
                                f"{tick_s * 1e3:g} ms: {err}") from err
