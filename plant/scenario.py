"""A braking run, fully described: :class:`Scenario`, loadable from JSON, TOML or strings.

A scenario fixes everything a run depends on (initial speed, end conditions, road, driver,
timing, sensor noise and seed, plant parameters), so the same scenario gives byte-identical
traces. Files are flat tables; the road and the pedal take the compact strings of
:mod:`abs_plant.road` and :mod:`abs_plant.driver` or lists of pairs::

    # scenario.toml
    initial_speed_m_s = 30.0
    surface = "dry_asphalt,snow@20"        # or [[0, "dry_asphalt"], [20, "snow"]]
    pedal = "0@0,4000@0.2"                 # or [[0, 0], [0.2, 4000]]
    vehicle_speed_noise_m_s = 0.05
    noise_seed = 7
    faults = ["drop:WheelSpeed:rate=0.05:from=0.5"]   # optional: faults on the link
    [params]
    mass_kg = 450.0

Every problem becomes one :class:`~abs_plant.errors.ScenarioError` line naming the field, the
value and what was expected.
"""

from __future__ import annotations

import dataclasses
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from abs_link.fault_spec import FaultSpec, FaultSpecError, parse_faults
from abs_plant._checks import non_negative, positive, positive_int, within
from abs_plant.driver import PedalProfile
from abs_plant.errors import ParameterError, ScenarioError
from abs_plant.params import PlantParams
from abs_plant.road import SurfaceProfile


def _default_road() -> SurfaceProfile:
    return SurfaceProfile.uniform("dry_asphalt")


@dataclass(frozen=True, slots=True)
class Scenario:
    """Everything that defines one braking run of the quarter car (the vehicle of its name).

    Parameters
    ----------
    initial_speed_m_s : float > 0 [m/s]
        Vehicle speed at t = 0 (the paper's v0 = 30 m/s).
    initial_slip : float within [0, 1) [1]
        Wheel slip at t = 0, i.e. ω0 = (1 − λ0)·v0 / r. 0 is a free-rolling wheel (the paper);
        other values serve physics checks that start in a steady slip.
    end_time_s : float > 0 [s]
        The run ends at the first tick at or after this time (paper: 5 s).
    stop_speed_m_s : float >= 0 [m/s], < initial_speed_m_s
        The run ends at the first tick with v ≤ this (paper: 1.11 m/s, where ABS disengages).
    road : SurfaceProfile
        Surface along the travelled distance (default: dry asphalt throughout).
    pedal : PedalProfile
        Driver's demand over time (default: 4000 N·m from t = 0).
    control_tick_s : float > 0 [s]
        Control period: one measurement out and one command in per tick (default 1 ms).
    substeps : int >= 1
        RK4 sub-steps per control tick (default 10, i.e. 0.1 ms).
    wheel_speed_noise_rad_s : float >= 0 [rad/s]
        Standard deviation of white Gaussian noise on the *measured* wheel speed.
    vehicle_speed_noise_m_s : float >= 0 [m/s]
        Standard deviation of white Gaussian noise on the *measured* vehicle speed.
    noise_seed : int >= 0
        Seed of the noise generator (numpy PCG64).
    params : PlantParams
        Physical constants (default: Table III).
    faults : tuple of FaultSpec
        Faults on the link between the plant and the ECU (:mod:`abs_link.fault_spec`; none by
        default). They belong to the link, not to the plant: the in-process run puts them in
        front of the ECU (:class:`abs_link.faults.FaultyLink`), a bus run in the gateway
        between the two interfaces; ``abs-plant`` itself never applies them.
    """

    #: The vehicle it is for (:mod:`abs_plant.vehicle`).
    vehicle: ClassVar[str] = "quarter-car"
    initial_speed_m_s: float = 30.0
    initial_slip: float = 0.0
    end_time_s: float = 5.0
    stop_speed_m_s: float = 1.11
    road: SurfaceProfile = field(default_factory=_default_road)
    pedal: PedalProfile = field(default_factory=PedalProfile)
    control_tick_s: float = 0.001
    substeps: int = 10
    wheel_speed_noise_rad_s: float = 0.0
    vehicle_speed_noise_m_s: float = 0.0
    noise_seed: int = 0
    params: PlantParams = field(default_factory=PlantParams)
    faults: tuple[FaultSpec, ...] = ()

    def __post_init__(self) -> None:
        err = ScenarioError
        set_ = object.__setattr__  # frozen: normalise values once, here
        set_(self, "initial_speed_m_s",
             positive("initial_speed_m_s", self.initial_speed_m_s, err, "m/s"))
        slip = within("initial_slip", self.initial_slip, 0.0, 1.0, err)
        if slip == 1.0:
            raise err("Expected initial_slip < 1 (a rolling wheel), but got 1.0")
        set_(self, "initial_slip", slip)
        set_(self, "end_time_s", positive("end_time_s", self.end_time_s, err, "s"))
        stop = non_negative("stop_speed_m_s", self.stop_speed_m_s, err, "m/s")
        if stop >= self.initial_speed_m_s:
            raise err(
                f"Expected stop_speed_m_s < initial_speed_m_s = {self.initial_speed_m_s!r}, "
                f"but got {self.stop_speed_m_s!r}"
            )
        set_(self, "stop_speed_m_s", stop)
        set_(self, "control_tick_s", positive("control_tick_s", self.control_tick_s, err, "s"))
        if not math.isfinite(self.end_time_s / self.control_tick_s):
            raise err(
                f"Expected end_time_s / control_tick_s to be a finite number of ticks, but got "
                f"{self.end_time_s!r} / {self.control_tick_s!r}"
            )
        set_(self, "substeps", positive_int("substeps", self.substeps, err))
        check_substeps(self.substeps, err)
        set_(self, "wheel_speed_noise_rad_s",
             non_negative("wheel_speed_noise_rad_s", self.wheel_speed_noise_rad_s, err, "rad/s"))
        set_(self, "vehicle_speed_noise_m_s",
             non_negative("vehicle_speed_noise_m_s", self.vehicle_speed_noise_m_s, err, "m/s"))
        seed = self.noise_seed
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise err(f"Expected noise_seed to be an integer >= 0, but got {seed!r}")
        for name, kind in (("road", SurfaceProfile), ("pedal", PedalProfile),
                           ("params", PlantParams)):
            if not isinstance(getattr(self, name), kind):
                raise err(f"Expected {name} to be a {kind.__name__}, but got "
                          f"{getattr(self, name)!r}")
        check_dead_time(self.params.hydraulic_dead_time_s, self.control_tick_s, err)
        set_(self, "faults", tuple(self.faults))
        if not all(isinstance(fault, FaultSpec) for fault in self.faults):
            raise err(f"Expected faults to be FaultSpec values, but got {self.faults!r}")

    @property
    def road_string(self) -> str:
        """The road as its profile string (``dry_asphalt,snow@20``)."""
        return self.road.to_string()

    @property
    def end_tick(self) -> int:
        """Index of the first tick at or after ``end_time_s``."""
        ticks = self.end_time_s / self.control_tick_s
        # Tolerate the rounding of e.g. 5.0 / 0.001 = 4999.999... without skipping a tick.
        nearest = round(ticks)
        return nearest if abs(ticks - nearest) < 1e-9 * max(1.0, ticks) else int(ticks) + 1

    def replace(self, **changes: Any) -> Scenario:
        """Return a copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # ----- files and strings -------------------------------------------------------------

    def to_mapping(self) -> dict[str, Any]:
        """Plain-data form, the inverse of :meth:`from_mapping` (for files and summaries).

        ``faults`` appears only when there are some (a fault-free scenario's form is unchanged).
        """
        mapping: dict[str, Any] = {
            "initial_speed_m_s": self.initial_speed_m_s,
            "initial_slip": self.initial_slip,
            "end_time_s": self.end_time_s,
            "stop_speed_m_s": self.stop_speed_m_s,
            "surface": self.road.to_string(),
            "pedal": self.pedal.to_string(),
            "control_tick_s": self.control_tick_s,
            "substeps": self.substeps,
            "wheel_speed_noise_rad_s": self.wheel_speed_noise_rad_s,
            "vehicle_speed_noise_m_s": self.vehicle_speed_noise_m_s,
            "noise_seed": self.noise_seed,
            "params": self.params.to_mapping(),
        }
        if self.faults:
            mapping["faults"] = [fault.text for fault in self.faults]
        return mapping

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> Scenario:
        """Build from plain data (a parsed JSON/TOML table).

        Raises
        ------
        ScenarioError
            Unknown field, wrong type, or out-of-range value; the message names the field.
        """
        if not isinstance(mapping, Mapping):
            raise ScenarioError(f"Expected a table of scenario fields, but got {mapping!r}")
        known = set(_SCALAR_FIELDS) | {"surface", "pedal", "params", "faults"}
        unknown = sorted(set(mapping) - known)
        if unknown:
            raise ScenarioError(
                f"Expected scenario fields among {sorted(known)}, but got unknown {unknown}"
            )
        kwargs: dict[str, Any] = {k: mapping[k] for k in _SCALAR_FIELDS if k in mapping}
        if "surface" in mapping:
            kwargs["road"] = _field("surface", mapping["surface"], _parse_road)
        if "pedal" in mapping:
            kwargs["pedal"] = _field("pedal", mapping["pedal"], _parse_pedal)
        if "params" in mapping:
            kwargs["params"] = _field("params", mapping["params"], _parse_params)
        if "faults" in mapping:
            kwargs["faults"] = parse_fault_list(mapping["faults"])
        return cls(**kwargs)

    @classmethod
    def from_file(cls, path: str | Path) -> Scenario:
        """Load a ``.json`` or ``.toml`` scenario file.

        Raises
        ------
        ScenarioError
            Unreadable file, unknown extension, syntax error, or a bad field.
        """
        path = Path(path)
        data = read_scenario_file(path)
        try:
            return cls.from_mapping(data)
        except ScenarioError as err:
            raise ScenarioError(f"{path}: {err}") from err


def read_scenario_file(path: str | Path) -> Any:
    """The parsed table of a ``.json`` or ``.toml`` scenario file (any vehicle's).

    Raises
    ------
    ScenarioError
        Unreadable file, unknown extension, too large, not UTF-8, or a syntax error.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".json", ".toml"):
        raise ScenarioError(
            f"Expected a scenario file ending in .json or .toml, but got {str(path)!r}"
        )
    try:
        with path.open("rb") as handle:
            raw = handle.read(MAX_SCENARIO_FILE_BYTES + 1)
    except OSError as err:
        raise ScenarioError(
            f"Expected a readable scenario file, but got {str(path)!r}: {err.strerror or err}"
        ) from err
    if len(raw) > MAX_SCENARIO_FILE_BYTES:
        raise ScenarioError(
            f"Expected a scenario file of at most {MAX_SCENARIO_FILE_BYTES} bytes, but "
            f"{str(path)!r} holds more"
        )
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as err:
        raise ScenarioError(
            f"Expected UTF-8 text in the scenario file {str(path)!r}, but byte "
            f"0x{raw[err.start]:02X} at offset {err.start} is not (a binary file?)"
        ) from err
    try:
        data = json.loads(text) if suffix == ".json" else tomllib.loads(text)
    except (ValueError, RecursionError) as err:
        # ValueError: the decoders' own errors, and an integer beyond Python's digit limit;
        # RecursionError: nesting deeper than the parser's stack.
        raise ScenarioError(
            f"Expected valid {suffix[1:].upper()} in {str(path)!r}, but got: "
            f"{err if str(err) else type(err).__name__}"
        ) from err
    return data


#: Most RK4 sub-steps a tick may have: the steppers keep a tick's sub-step torques in arrays of
#: this length, allocated per run (a step of 0.1 µs at the 1 ms tick, far finer than needed).
MAX_SUBSTEPS = 10_000
def check_substeps(substeps: int, err: type[Exception]) -> None:
    """Refuse more sub-steps than :data:`MAX_SUBSTEPS` (with ``err``, the caller's error)."""
    if substeps > MAX_SUBSTEPS:
        raise err(f"Expected substeps within [1, {MAX_SUBSTEPS}] (the stepper keeps a tick's "
                  f"sub-step torques in arrays of that length), but got {substeps}")


#: Longest hydraulic dead time in control ticks: the actuator keeps the commands of its dead
#: time, one a tick (in the compiled stepper an int-sized ring), allocated per run.
MAX_DEAD_TIME_TICKS = 100_000


def check_dead_time(dead_time_s: float, tick_s: float, err: type[Exception]) -> None:
    """Refuse a hydraulic dead time of more than :data:`MAX_DEAD_TIME_TICKS` ticks."""
    if dead_time_s / tick_s > MAX_DEAD_TIME_TICKS:
        raise err(f"Expected params.hydraulic_dead_time_s within [0, "
                  f"{MAX_DEAD_TIME_TICKS * tick_s:g}] s ({MAX_DEAD_TIME_TICKS} control ticks: "
                  f"the actuator keeps a command a tick of it), but got {dead_time_s:g}")


#: Largest scenario file read [bytes]: a scenario is a few hundred bytes; this refuses a log or
#: a device named by mistake without reading it all.
MAX_SCENARIO_FILE_BYTES = 1 << 20

_SCALAR_FIELDS = (
    "initial_speed_m_s",
    "initial_slip",
    "end_time_s",
    "stop_speed_m_s",
    "control_tick_s",
    "substeps",
    "wheel_speed_noise_rad_s",
    "vehicle_speed_noise_m_s",
    "noise_seed",
)


def _field(name: str, value: Any, parse: Any) -> Any:
    """Run ``parse(value)``, rewording any plant error as a ScenarioError on field ``name``."""
    try:
        return parse(value)
    except (ParameterError, TypeError, ValueError) as err:
        raise ScenarioError(f"scenario field {name}: {err}") from err


def _parse_road(value: Any) -> SurfaceProfile:
    if isinstance(value, str):
        return SurfaceProfile.parse(value)
    if isinstance(value, list):
        return SurfaceProfile.from_pairs((start, name) for start, name in value)
    raise ScenarioError(
        f"Expected surface as a string like 'dry_asphalt,snow@20' or a list of "
        f"[from_m, name] pairs, but got {value!r}"
    )


def _parse_pedal(value: Any) -> PedalProfile:
    if isinstance(value, str):
        return PedalProfile.parse(value)
    if isinstance(value, int | float) and not isinstance(value, bool):
        return PedalProfile.constant(value)
    if isinstance(value, list):
        return PedalProfile.from_pairs((t, q) for t, q in value)
    raise ScenarioError(
        f"Expected pedal as a string like '0@0,4000@0.2', a number, or a list of "
        f"[t_s, torque_nm] pairs, but got {value!r}"
    )


def parse_fault_list(value: Any) -> tuple[FaultSpec, ...]:
    """A scenario file's ``faults`` (a list of fault specs), parsed (any vehicle's)."""
    if not isinstance(value, list) or not all(isinstance(item, str) for item in value):
        raise ScenarioError(
            f"Expected faults as a list of fault specs such as "
            f"['drop:WheelSpeed:rate=0.05:from=0.5'], but got {value!r}"
        )
    try:
        return parse_faults(value)
    except FaultSpecError as err:
        raise ScenarioError(f"scenario field faults: {err}") from err


def _parse_params(value: Any) -> PlantParams:
    if not isinstance(value, Mapping):
        raise ScenarioError(f"Expected params as a table of plant parameters, but got {value!r}")
    return PlantParams.from_mapping(value)
