"""A braking run of the four-wheel car, fully described: :class:`FourWheelScenario`.

The four-wheel counterpart of :class:`abs_plant.scenario.Scenario`, with what only a car with
two sides has: a road per side (μ-split, μ-jumps along the distance, per side), the inertial
sensor's noise and bias, the brake's channel layout and whether the driver steers. Its plain
form is a flat table with ``vehicle = "four-wheel"``, so a scenario file says which car it is
for; the road is one profile string for both sides or ``LEFT/RIGHT``::

    vehicle = "four-wheel"
    initial_speed_m_s = 13.89
    surface = "dry_asphalt/snow"          # μ-split: left dry, right snow
    # surface = "dry_asphalt,snow@20"     # μ-jump on both sides 20 m after the start
    accel_noise_m_s2 = 0.05
    [params]
    mass_kg = 1573.0

The pedal profile is the driver's demand in N·m, as for the quarter car; the car's brake
proportioning (:class:`~abs_plant.four_wheel_params.VehicleParams`) turns it into per-wheel
demands per axle.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

from abs_link.fault_spec import FaultSpec
from abs_plant._checks import non_negative, positive, positive_int
from abs_plant.accelerometer import AccelerometerParams
from abs_plant.cli_args import OPTIONS, build_scenario
from abs_plant.driver import PedalProfile
from abs_plant.errors import ParameterError, ScenarioError
from abs_plant.four_wheel_load import LOAD_STATES, with_load_state
from abs_plant.four_wheel_params import VehicleParams
from abs_plant.grade import GradeProfile
from abs_plant.hydraulics_params import HydraulicParams
from abs_plant.lane import MIN_LANE_RADIUS_M
from abs_plant.param_tables import from_table, to_table
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import (
    check_dead_time,
    check_substeps,
    parse_fault_list,
    read_scenario_file,
)
from abs_plant.suspension import SuspensionParams
from abs_plant.tone_wheel_fault import ToneWheelFault
from abs_plant.tyre_laws import TYRE_LAWS, TyreParams, tyre_law_by_name
from abs_plant.wheel_dropout import WheelDropout

#: The ``vehicle`` field's value (and ``--vehicle`` choice) of this car.
FOUR_WHEEL = "four-wheel"
#: Brake channel layouts: one per wheel, or the rear axle on one channel.
CHANNEL_LAYOUTS = (4, 3)
#: What turns the ECU's commands into brake torque: the paper's torque lag (10), or the
#: hydraulic modulator (:mod:`abs_plant.hydraulics`) driven by the ECU's valve command.
ACTUATORS = ("torque", "hydraulic")
#: The body: rigid (load transfer at once, the default) or on its suspension.
BODIES = ("rigid", "sprung")
#: The accelerometer: the body's specific force plus bias and noise (the default), or as
#: mounted (:mod:`abs_plant.accelerometer`: pitch, misalignment, Gauss–Markov bias, LSB).
ACCELEROMETERS = ("ideal", "mounted")
#: What ``accelerometer_params`` may set (the bias, its drift and the noise are the scenario's).
MOUNTING_FIELDS = ("misalignment_rad", "bias_instability_m_s2", "bias_correlation_s",
                   "lsb_m_s2", "range_m_s2")
#: Separates the left and the right side's profile in a road string.
SIDE_SEPARATOR = "/"


@dataclass(frozen=True, slots=True)
class OptionalField:
    """A field of :class:`FourWheelScenario` that its plain form leaves out at its default.

    Declared once, in :data:`OPTIONAL_FIELDS`, so that a new feature of the car is named in one
    place: :meth:`FourWheelScenario.from_mapping` accepts its key, a campaign may give it
    (:mod:`abs_bench.campaigns.spec`), and the fused C loop
    (:mod:`abs_bench.runs.closed_loop_four_wheel`) knows whether it models it, all from here.

    Attributes
    ----------
    name : str
        The dataclass field.
    key : str or None
        Its key in plain data (a scenario file, a campaign); None: it has no plain form (set
        from Python only).
    campaign : bool
        A campaign may give it (base scenario, axis or point).
    fused : bool
        The fused C loop models it at any value; False (the safe side for a new feature): only
        at its default, and a run with another value falls back to the Python loop.
    """

    name: str
    key: str | None
    campaign: bool = False
    fused: bool = False


#: The scenario's optional fields (:class:`OptionalField`); the campaign ones in the order a
#: campaign's axes take them (another order would change a campaign's runs and samples).
OPTIONAL_FIELDS: tuple[OptionalField, ...] = (
    OptionalField("load_state", "load_state", campaign=True, fused=True),
    OptionalField("faults", "faults", fused=True),  # a campaign's faults axis gives them
    OptionalField("grade", "grade_pct", campaign=True, fused=True),
    OptionalField("accel_bias_drift_m_s3", "accel_bias_drift_m_s3", campaign=True, fused=True),
    OptionalField("wheel_dropout", "wheel_dropout", campaign=True, fused=True),
    OptionalField("tone_wheel_fault", "tone_wheel_fault", campaign=True),
    OptionalField("lane_radius_m", "lane_radius_m", campaign=True),
    OptionalField("actuator", "actuator"),
    OptionalField("hydraulics", None),
    OptionalField("tyre", "tyre"),
    OptionalField("tyre_params", "tyre_params"),
    OptionalField("body", "body"),
    OptionalField("suspension_params", "suspension_params"),
    OptionalField("accelerometer", "accelerometer"),
    OptionalField("accelerometer_params", "accelerometer_params"),
)
#: The keys of :data:`OPTIONAL_FIELDS` a campaign may give, in their order.
CAMPAIGN_FIELDS: tuple[str, ...] = tuple(
    item.key for item in OPTIONAL_FIELDS if item.campaign and item.key is not None)


def _dry() -> SurfaceProfile:
    return SurfaceProfile.uniform("dry_asphalt")


def parse_sides(text: str) -> tuple[SurfaceProfile, SurfaceProfile]:
    """``"PROFILE"`` (both sides) or ``"LEFT/RIGHT"`` → the two sides' profiles.

    Raises
    ------
    ParameterError
        More than one ``/``, or a bad profile on either side.
    """
    parts = text.split(SIDE_SEPARATOR)
    if len(parts) > 2:
        raise ParameterError(f"Expected a road as PROFILE or LEFT/RIGHT, but got {text!r}")
    left = SurfaceProfile.parse(parts[0])
    right = SurfaceProfile.parse(parts[1]) if len(parts) == 2 else left
    return left, right


def sides_to_string(left: SurfaceProfile, right: SurfaceProfile) -> str:
    """The inverse of :func:`parse_sides` (one profile when both sides are the same)."""
    a, b = left.to_string(), right.to_string()
    return a if a == b else f"{a}{SIDE_SEPARATOR}{b}"


@dataclass(frozen=True, slots=True)
class FourWheelScenario:
    """Everything that defines one braking run of the four-wheel car.

    Parameters
    ----------
    initial_speed_m_s : float > 0 [m/s]
        Longitudinal speed at t = 0, all wheels rolling freely, straight ahead.
    end_time_s : float > 0 [s]
    stop_speed_m_s : float >= 0 [m/s], < initial_speed_m_s
        The run ends at the first tick with the car's speed at or below this.
    road_left, road_right : SurfaceProfile
        Surface along the distance under the left and the right wheels (each wheel looks it up
        at its own position, so the front axle meets a μ-jump before the rear).
    pedal : PedalProfile
        The driver's demand over time [N·m]; per wheel it is the car's pedal share of it.
    control_tick_s : float > 0 [s]
    substeps : int >= 1
        RK4 sub-steps per control tick.
    wheel_speed_noise_rad_s : float >= 0 [rad/s]
        White noise on each measured wheel speed (standard deviation).
    accel_noise_m_s2, accel_bias_m_s2 : float [m/s²]
        White noise (≥ 0, standard deviation) and constant bias of the longitudinal
        accelerometer.
    yaw_rate_noise_rad_s, yaw_rate_bias_rad_s : float [rad/s]
        The same for the yaw-rate sensor.
    noise_seed : int >= 0
    channels : int in {4, 3}
        4: one hydraulic channel per wheel; 3: the rear axle shares one, which applies the
        lower of the two rear commands to both rear wheels.
    driver_steers : bool
        The driver model holds the lane; False: the steering wheel stays straight.
    lane_radius_m : float or None [m]
        The lane is a curve of this radius, positive turning left (:mod:`abs_plant.lane`): the
        car enters it in steady cornering and the driver follows it; None (default) a straight
        lane (written only when curved).
    params : VehicleParams
    load_state : {"unladen", "laden"} or None
        The car's load (:mod:`abs_plant.four_wheel_load`): sets the mass, centre of gravity
        and yaw inertia of ``params`` to the bench car's figures in that state; None leaves
        ``params`` as given.
    faults : tuple of FaultSpec
        Faults on the plant-ECU link (:mod:`abs_link.fault_spec`), on the car's messages, as
        the quarter car's :attr:`abs_plant.scenario.Scenario.faults`.
    grade : GradeProfile
        The road's grade along the distance [%, positive uphill] (:mod:`abs_plant.grade`);
        flat by default. In plain data ``grade_pct``: a number (a constant grade) or a
        profile string such as ``"0,-8@40"`` (written only when the road is not flat).
    accel_bias_drift_m_s3 : float [m/s³]
        The accelerometer's bias grows by this per second from t = 0 (warming up); 0 by
        default (written only when not 0).
    wheel_dropout : WheelDropout or None
        A wheel-speed sensor that reads 0 for a while (:mod:`abs_plant.wheel_dropout`); in
        plain data ``wheel_dropout = "FL@2:0.5"`` (written only when there is one).
    tone_wheel_fault : ToneWheelFault or None
        A wheel-speed sensor whose tone wheel misses a tooth or whose air gap is too wide from
        a time on (:mod:`abs_plant.tone_wheel_fault`); in plain data
        ``tone_wheel_fault = "FL@2:missing-tooth"`` (written only when there is one).
    actuator : {"torque", "hydraulic"}
        ``torque``: each channel a first-order torque lag with dead time (the paper's (10)),
        driven by the torque command. ``hydraulic``: the four-channel hydraulic modulator
        (:mod:`abs_plant.hydraulics`, its constants :attr:`hydraulics`), driven by the ECU's
        valve command and the pedal; the torque command is then only recorded. Written only
        when not ``torque``; ``hydraulic`` needs 4 channels.
    hydraulics : HydraulicParams
        The modulator's constants (default: :class:`~abs_plant.hydraulics_params.HydraulicParams`).
    tyre : {"paper", "burckhardt"}
        The friction law (:mod:`abs_plant.tyre_laws`): the paper's (11), or Burckhardt's own
        law with its speed term, load degressivity and relaxation length; ``paper`` by default
        (written, with ``tyre_params``, only when not the default).
    tyre_params : TyreParams
        c4, c5 and the relaxation of Burckhardt's tyre (unused with the paper's); in plain data
        a ``[tyre_params]`` table.
    body : {"rigid", "sprung"}
        ``sprung``: pitch and heave on the suspension, lateral load transfer and rolling
        resistance (:mod:`abs_plant.suspension`, ``suspension_params``); ``rigid`` by default
        (both written only when not the default).
    suspension_params : SuspensionParams
    accelerometer : {"ideal", "mounted"}
        ``mounted``: the sensor of :mod:`abs_plant.accelerometer` (it sees the sprung body's
        pitch, its misalignment, a Gauss–Markov bias on top of ``accel_bias_m_s2`` and
        ``accel_bias_drift_m_s3``, its LSB and range), with ``accelerometer_params`` (a table of
        :data:`MOUNTING_FIELDS`); ``ideal`` by default.
    accelerometer_params : tuple of (str, float)
        Sorted pairs (a table in plain data).
    """

    #: The vehicle it is for (:mod:`abs_plant.vehicle`).
    vehicle: ClassVar[str] = FOUR_WHEEL
    initial_speed_m_s: float = 30.0
    end_time_s: float = 5.0
    stop_speed_m_s: float = 1.11
    road_left: SurfaceProfile = field(default_factory=_dry)
    road_right: SurfaceProfile = field(default_factory=_dry)
    pedal: PedalProfile = field(default_factory=PedalProfile)
    control_tick_s: float = 0.001
    substeps: int = 10
    wheel_speed_noise_rad_s: float = 0.0
    accel_noise_m_s2: float = 0.0
    accel_bias_m_s2: float = 0.0
    yaw_rate_noise_rad_s: float = 0.0
    yaw_rate_bias_rad_s: float = 0.0
    noise_seed: int = 0
    channels: int = 4
    driver_steers: bool = True
    params: VehicleParams = field(default_factory=VehicleParams)
    load_state: str | None = None
    faults: tuple[FaultSpec, ...] = ()
    grade: GradeProfile = field(default_factory=GradeProfile.flat)
    accel_bias_drift_m_s3: float = 0.0
    wheel_dropout: WheelDropout | None = None
    tone_wheel_fault: ToneWheelFault | None = None
    lane_radius_m: float | None = None
    actuator: str = "torque"
    hydraulics: HydraulicParams = field(default_factory=HydraulicParams)
    tyre: str = "paper"
    tyre_params: TyreParams = field(default_factory=TyreParams)
    body: str = "rigid"
    suspension_params: SuspensionParams = field(default_factory=SuspensionParams)
    accelerometer: str = "ideal"
    accelerometer_params: tuple[tuple[str, float], ...] = ()

    def __post_init__(self) -> None:
        err = ScenarioError
        set_ = object.__setattr__
        set_(self, "initial_speed_m_s",
             positive("initial_speed_m_s", self.initial_speed_m_s, err, "m/s"))
        set_(self, "end_time_s", positive("end_time_s", self.end_time_s, err, "s"))
        stop = non_negative("stop_speed_m_s", self.stop_speed_m_s, err, "m/s")
        if stop >= self.initial_speed_m_s:
            raise err(f"Expected stop_speed_m_s < initial_speed_m_s = "
                      f"{self.initial_speed_m_s!r}, but got {self.stop_speed_m_s!r}")
        set_(self, "stop_speed_m_s", stop)
        set_(self, "control_tick_s", positive("control_tick_s", self.control_tick_s, err, "s"))
        if not math.isfinite(self.end_time_s / self.control_tick_s):
            raise err(f"Expected end_time_s / control_tick_s to be a finite number of ticks, "
                      f"but got {self.end_time_s!r} / {self.control_tick_s!r}")
        set_(self, "substeps", positive_int("substeps", self.substeps, err))
        check_substeps(self.substeps, err)
        for name, unit in (("wheel_speed_noise_rad_s", "rad/s"), ("accel_noise_m_s2", "m/s²"),
                           ("yaw_rate_noise_rad_s", "rad/s")):
            set_(self, name, non_negative(name, getattr(self, name), err, unit))
        for name in ("accel_bias_m_s2", "yaw_rate_bias_rad_s", "accel_bias_drift_m_s3"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(
                    value):
                raise err(f"Expected {name} to be a finite number, but got {value!r}")
            set_(self, name, float(value))
        seed = self.noise_seed
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise err(f"Expected noise_seed to be an integer >= 0, but got {seed!r}")
        if self.channels not in CHANNEL_LAYOUTS or isinstance(self.channels, bool):
            raise err(f"Expected channels 4 or 3, but got {self.channels!r}")
        if not isinstance(self.driver_steers, bool):
            raise err(f"Expected driver_steers true or false, but got {self.driver_steers!r}")
        for name, kind in (("road_left", SurfaceProfile), ("road_right", SurfaceProfile),
                           ("pedal", PedalProfile), ("params", VehicleParams)):
            if not isinstance(getattr(self, name), kind):
                raise err(f"Expected {name} to be a {kind.__name__}, but got "
                          f"{getattr(self, name)!r}")
        if self.load_state is not None:
            if not isinstance(self.load_state, str) or self.load_state not in LOAD_STATES:
                raise err(f"Expected load_state among {', '.join(LOAD_STATES)}, but got "
                          f"{self.load_state!r}")
            set_(self, "params", with_load_state(self.params, self.load_state))
        set_(self, "faults", tuple(self.faults))
        if not all(isinstance(fault, FaultSpec) for fault in self.faults):
            raise err(f"Expected faults to be FaultSpec values, but got {self.faults!r}")
        check_dead_time(self.params.hydraulic_dead_time_s, self.control_tick_s, err)
        if not isinstance(self.grade, GradeProfile):
            raise err(f"Expected grade to be a GradeProfile, but got {self.grade!r}")
        if self.actuator not in ACTUATORS:
            raise err(f"Expected actuator among {', '.join(ACTUATORS)}, but got "
                      f"{self.actuator!r}")
        if self.actuator == "hydraulic" and self.channels != 4:
            raise err(f"Expected channels 4 with actuator hydraulic (the modulator has a valve "
                      f"pair per wheel), but got {self.channels!r}")
        if not isinstance(self.hydraulics, HydraulicParams):
            raise err(f"Expected hydraulics to be HydraulicParams, but got {self.hydraulics!r}")
        if self.wheel_dropout is not None and not isinstance(self.wheel_dropout, WheelDropout):
            raise err(f"Expected wheel_dropout to be a WheelDropout, but got "
                      f"{self.wheel_dropout!r}")
        if self.lane_radius_m is not None:
            radius = self.lane_radius_m
            if isinstance(radius, bool) or not isinstance(radius, (int, float)) \
                    or not math.isfinite(radius) or abs(radius) < MIN_LANE_RADIUS_M:
                raise err(f"Expected lane_radius_m a number of at least {MIN_LANE_RADIUS_M:g} m "
                          f"either way (positive: a left turn), but got {radius!r}")
            set_(self, "lane_radius_m", float(radius))
        if self.tone_wheel_fault is not None and not isinstance(self.tone_wheel_fault,
                                                                ToneWheelFault):
            raise err(f"Expected tone_wheel_fault to be a ToneWheelFault, but got "
                      f"{self.tone_wheel_fault!r}")
        if not isinstance(self.tyre, str) or self.tyre not in TYRE_LAWS:
            raise err(f"Expected tyre among {', '.join(TYRE_LAWS)}, but got {self.tyre!r}")
        if not isinstance(self.tyre_params, TyreParams):
            raise err(f"Expected tyre_params to be a TyreParams, but got {self.tyre_params!r}")
        if not isinstance(self.body, str) or self.body not in BODIES:
            raise err(f"Expected body among {', '.join(BODIES)}, but got {self.body!r}")
        if not isinstance(self.suspension_params, SuspensionParams):
            raise err(f"Expected suspension_params to be a SuspensionParams, but got "
                      f"{self.suspension_params!r}")
        if not isinstance(self.accelerometer, str) or self.accelerometer not in ACCELEROMETERS:
            raise err(f"Expected accelerometer among {', '.join(ACCELEROMETERS)}, but got "
                      f"{self.accelerometer!r}")
        set_(self, "accelerometer_params", tuple(sorted(dict(self.accelerometer_params).items())))
        unknown = sorted(set(dict(self.accelerometer_params)) - set(MOUNTING_FIELDS))
        if unknown:
            raise err(f"Expected accelerometer_params among {list(MOUNTING_FIELDS)}, but got "
                      f"unknown {unknown}")
        try:
            self.accelerometer_model()
        except ParameterError as error:
            raise err(f"accelerometer_params: {error}") from error
        law = tyre_law_by_name(self.tyre)
        for road in (self.road_left, self.road_right):
            for _start, surface in road.segments:
                if surface.name not in law.surfaces:
                    raise err(f"Expected road surfaces of the {self.tyre} tyre among "
                              f"{', '.join(law.surfaces)}, but got {surface.name!r}")

    def accelerometer_model(self) -> AccelerometerParams:
        """The mounted accelerometer's constants: the scenario's bias, drift and noise, the
        mounting table's fields, the car's gravity."""
        return AccelerometerParams(
            initial_bias_m_s2=self.accel_bias_m_s2, bias_drift_m_s3=self.accel_bias_drift_m_s3,
            noise_m_s2=self.accel_noise_m_s2, gravity_m_s2=self.params.gravity_m_s2,
            **dict(self.accelerometer_params))

    @property
    def flat(self) -> bool:
        """No grade anywhere along the road."""
        return all(segment.grade_pct == 0.0 for segment in self.grade.segments)

    @property
    def end_tick(self) -> int:
        """Index of the first tick at or after ``end_time_s``."""
        ticks = self.end_time_s / self.control_tick_s
        nearest = round(ticks)
        return nearest if abs(ticks - nearest) < 1e-9 * max(1.0, ticks) else int(ticks) + 1

    @property
    def road_string(self) -> str:
        return sides_to_string(self.road_left, self.road_right)

    def replace(self, **changes: Any) -> FourWheelScenario:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # -- plain data ----------------------------------------------------------------------------

    def to_mapping(self) -> dict[str, Any]:
        """Plain-data form (files, summaries), the inverse of :meth:`from_mapping`
        (``load_state`` and ``faults`` only when given)."""
        mapping: dict[str, Any] = {
            "vehicle": FOUR_WHEEL,
            "initial_speed_m_s": self.initial_speed_m_s,
            "end_time_s": self.end_time_s,
            "stop_speed_m_s": self.stop_speed_m_s,
            "surface": self.road_string,
            "pedal": self.pedal.to_string(),
            "control_tick_s": self.control_tick_s,
            "substeps": self.substeps,
            "wheel_speed_noise_rad_s": self.wheel_speed_noise_rad_s,
            "accel_noise_m_s2": self.accel_noise_m_s2,
            "accel_bias_m_s2": self.accel_bias_m_s2,
            "yaw_rate_noise_rad_s": self.yaw_rate_noise_rad_s,
            "yaw_rate_bias_rad_s": self.yaw_rate_bias_rad_s,
            "noise_seed": self.noise_seed,
            "channels": self.channels,
            "driver_steers": self.driver_steers,
            "params": self.params.to_mapping(),
        }
        if self.load_state is not None:
            mapping["load_state"] = self.load_state
        if self.faults:
            mapping["faults"] = [fault.text for fault in self.faults]
        if not self.flat:
            mapping["grade_pct"] = self.grade.to_string()
        if self.accel_bias_drift_m_s3:
            mapping["accel_bias_drift_m_s3"] = self.accel_bias_drift_m_s3
        if self.wheel_dropout is not None:
            mapping["wheel_dropout"] = self.wheel_dropout.to_string()
        if self.tone_wheel_fault is not None:
            mapping["tone_wheel_fault"] = self.tone_wheel_fault.to_string()
        if self.lane_radius_m is not None:
            mapping["lane_radius_m"] = self.lane_radius_m
        if self.actuator != "torque":
            mapping["actuator"] = self.actuator
        if self.tyre != "paper":
            mapping["tyre"] = self.tyre
            mapping["tyre_params"] = self.tyre_params.to_mapping()
        if self.body != "rigid":
            mapping["body"] = self.body
            mapping["suspension_params"] = to_table(self.suspension_params)
        if self.accelerometer != "ideal":
            mapping["accelerometer"] = self.accelerometer
            mapping["accelerometer_params"] = dict(self.accelerometer_params)
        return mapping

    @classmethod
    def from_mapping(cls, mapping: Mapping[str, Any]) -> FourWheelScenario:
        """Build from plain data; ``vehicle`` must be ``"four-wheel"`` if given.

        Raises
        ------
        ScenarioError
            Unknown field, wrong type or value; the message names the field.
        """
        if not isinstance(mapping, Mapping):
            raise ScenarioError(f"Expected a table of scenario fields, but got {mapping!r}")
        vehicle = mapping.get("vehicle", FOUR_WHEEL)
        if vehicle != FOUR_WHEEL:
            raise ScenarioError(f"Expected vehicle {FOUR_WHEEL!r} in a four-wheel scenario, "
                                f"but got {vehicle!r}")
        known = {*_SCALAR_FIELDS, "vehicle", "surface", "pedal", "params",
                 *(item.key for item in OPTIONAL_FIELDS if item.key is not None)}
        unknown = sorted(set(mapping) - known)
        if unknown:
            raise ScenarioError(f"Expected four-wheel scenario fields among {sorted(known)}, "
                                f"but got unknown {unknown}")
        kwargs: dict[str, Any] = {k: mapping[k] for k in _SCALAR_FIELDS if k in mapping}
        if "accel_bias_drift_m_s3" in mapping:
            kwargs["accel_bias_drift_m_s3"] = mapping["accel_bias_drift_m_s3"]
        if "lane_radius_m" in mapping:
            kwargs["lane_radius_m"] = mapping["lane_radius_m"]
        for name in ("tyre", "body", "accelerometer"):
            if name in mapping:
                kwargs[name] = mapping[name]
        try:
            if "surface" in mapping:
                if not isinstance(mapping["surface"], str):
                    raise ScenarioError(f"Expected surface as a string like 'dry_asphalt' or "
                                        f"'dry_asphalt/snow', but got {mapping['surface']!r}")
                kwargs["road_left"], kwargs["road_right"] = parse_sides(mapping["surface"])
            if "pedal" in mapping:
                pedal = mapping["pedal"]
                kwargs["pedal"] = (PedalProfile.parse(pedal) if isinstance(pedal, str)
                                   else PedalProfile.constant(pedal))
            if "params" in mapping:
                if not isinstance(mapping["params"], Mapping):
                    raise ScenarioError(f"Expected params as a table of vehicle parameters, "
                                        f"but got {mapping['params']!r}")
                kwargs["params"] = VehicleParams.from_mapping(mapping["params"])
            if "faults" in mapping:
                kwargs["faults"] = parse_fault_list(mapping["faults"])
            if "grade_pct" in mapping:
                kwargs["grade"] = parse_grade(mapping["grade_pct"])
            if "wheel_dropout" in mapping:
                if not isinstance(mapping["wheel_dropout"], str):
                    raise ScenarioError(f"Expected wheel_dropout as a string like 'FL@2:0.5', "
                                        f"but got {mapping['wheel_dropout']!r}")
                kwargs["wheel_dropout"] = WheelDropout.parse(mapping["wheel_dropout"])
            if "tone_wheel_fault" in mapping:
                if not isinstance(mapping["tone_wheel_fault"], str):
                    raise ScenarioError(f"Expected tone_wheel_fault as a string like "
                                        f"'FL@2:missing-tooth', but got "
                                        f"{mapping['tone_wheel_fault']!r}")
                kwargs["tone_wheel_fault"] = ToneWheelFault.parse(mapping["tone_wheel_fault"])
            if "tyre_params" in mapping:
                kwargs["tyre_params"] = TyreParams.from_mapping(mapping["tyre_params"])
            if "suspension_params" in mapping:
                kwargs["suspension_params"] = from_table(
                    SuspensionParams, mapping["suspension_params"], "suspension_params")
            if "accelerometer_params" in mapping:
                if not isinstance(mapping["accelerometer_params"], Mapping):
                    raise ScenarioError(f"Expected accelerometer_params as a table of "
                                        f"{list(MOUNTING_FIELDS)}, but got "
                                        f"{mapping['accelerometer_params']!r}")
                kwargs["accelerometer_params"] = tuple(mapping["accelerometer_params"].items())
        except (ParameterError, TypeError, ValueError) as err:
            if isinstance(err, ScenarioError):
                raise
            raise ScenarioError(f"four-wheel scenario: {err}") from err
        return cls(**kwargs)

    @classmethod
    def from_file(cls, path: str | Path) -> FourWheelScenario:
        """Load a ``.json`` or ``.toml`` four-wheel scenario file.

        Raises
        ------
        ScenarioError
        """
        data = read_scenario_file(path)
        try:
            return cls.from_mapping(data)
        except ScenarioError as err:
            raise ScenarioError(f"{path}: {err}") from err


def parse_grade(value: Any) -> GradeProfile:
    """``grade_pct`` of plain data: a number (one grade throughout) or a profile string.

    Raises
    ------
    ScenarioError
        Neither, or a profile :class:`~abs_plant.grade.GradeProfile` refuses.
    """
    if isinstance(value, str):
        text = value
    elif isinstance(value, int | float) and not isinstance(value, bool):
        text = repr(float(value))
    else:
        raise ScenarioError(f"Expected grade_pct as a number or a profile like '0,-8@40' "
                            f"[%], but got {value!r}")
    try:
        return GradeProfile.parse(text)
    except ParameterError as err:
        raise ScenarioError(f"grade_pct: {err}") from err


_SCALAR_FIELDS = (
    "initial_speed_m_s",
    "end_time_s",
    "stop_speed_m_s",
    "control_tick_s",
    "substeps",
    "wheel_speed_noise_rad_s",
    "accel_noise_m_s2",
    "accel_bias_m_s2",
    "yaw_rate_noise_rad_s",
    "yaw_rate_bias_rad_s",
    "noise_seed",
    "channels",
    "driver_steers",
    "load_state",
    "actuator",
)


# -- command line ------------------------------------------------------------------------------

#: The car's own options (:func:`add_four_wheel_arguments`): dest → field, scale.
_OWN_OPTIONS: tuple[tuple[str, str, float], ...] = (
    ("accel_noise", "accel_noise_m_s2", 1.0),
    ("accel_bias", "accel_bias_m_s2", 1.0),
    ("yaw_noise", "yaw_rate_noise_rad_s", 1.0),
    ("yaw_bias", "yaw_rate_bias_rad_s", 1.0),
    ("channels", "channels", 1.0),
    ("accel_bias_drift", "accel_bias_drift_m_s3", 1.0),
    ("actuator", "actuator", 1.0),
    ("tyre", "tyre", 1.0),
    ("body", "body", 1.0),
    ("accelerometer", "accelerometer", 1.0),
)
#: Option dest → field, as :data:`abs_plant.cli_args.OPTIONS` (the shared ones, then the car's).
_OPTIONS: tuple[tuple[str, str, float], ...] = (
    *(option for option in OPTIONS if option[0] != "vehicle_noise"),
    *_OWN_OPTIONS,
)


def add_four_wheel_arguments(parser: Any) -> None:
    """Add the four-wheel car's own scenario options to ``parser``."""
    group = parser.add_argument_group(
        "four-wheel car", "with --vehicle four-wheel, --surface takes a profile for both sides or "
        "LEFT/RIGHT (e.g. dry_asphalt/snow, a μ-split); --vehicle-noise does not apply (the car "
        "has no speed sensor)")
    group.add_argument("--accel-noise", type=float, metavar="M_S2",
                       help="accelerometer noise, std [m/s²] (0)")
    group.add_argument("--accel-bias", type=float, metavar="M_S2",
                       help="accelerometer bias [m/s²] (0)")
    group.add_argument("--accel-bias-drift", type=float, metavar="M_S3",
                       help="accelerometer bias drift from t = 0 [m/s³] (0)")
    group.add_argument("--yaw-noise", type=float, metavar="RAD_S",
                       help="yaw-rate sensor noise, std [rad/s] (0)")
    group.add_argument("--yaw-bias", type=float, metavar="RAD_S",
                       help="yaw-rate sensor bias [rad/s] (0)")
    group.add_argument("--channels", type=int, choices=CHANNEL_LAYOUTS,
                       help="brake channels: 4 (one per wheel, default) or 3 (rear axle shared)")
    group.add_argument("--actuator", choices=ACTUATORS,
                       help="torque: each channel a torque lag with dead time (default); "
                       "hydraulic: the hydraulic modulator, the ECU commanding its valves")
    group.add_argument("--tyre", choices=tuple(TYRE_LAWS),
                       help="friction law: paper (the paper's (11), default) or burckhardt "
                       "(Burckhardt's own law with speed term, load degressivity and relaxation "
                       "length)")
    group.add_argument("--body", choices=BODIES,
                       help="rigid (load transfer at once, default) or sprung (pitch and heave "
                       "on the suspension, lateral load transfer, rolling resistance)")
    group.add_argument("--accelerometer", choices=ACCELEROMETERS,
                       help="ideal (specific force + bias + noise, default) or mounted (sees "
                       "pitch, misalignment, bias instability, LSB; accelerometer_params in a "
                       "scenario file)")
    group.add_argument("--no-driver", action="store_true",
                       help="the steering wheel stays straight (no lane-keeping driver)")
    group.add_argument("--wheel-dropout", metavar="WHEEL@S[:FOR_S]",
                       help="a wheel-speed sensor reads 0 from S s (for FOR_S s), e.g. FL@2:0.5")
    group.add_argument("--lane-radius", type=float, metavar="M",
                       help="brake in a curve of this radius [m], positive turning left "
                       "(default: a straight lane)")
    group.add_argument("--tone-wheel-fault", metavar="WHEEL@S:KIND",
                       help="a wheel's tone wheel misses a tooth or its sensor's air gap is too "
                       "wide from S s on: FL@2:missing-tooth, FL@2:air-gap=1.5 (mm)")
    group.add_argument("--grade", metavar="PROFILE",
                       help="road grade along the distance [%%, positive uphill]: 5, or a "
                       "profile such as '0,-8@40' (steps to -8 %% at 40 m) or '0,6@30:10' "
                       "(ramps over 10 m) (default: flat)")


def four_wheel_options_given(args: Any) -> list[str]:
    """The four-wheel car's own options (:func:`add_four_wheel_arguments`) given in ``args``, as
    written on the command line: for another vehicle's run to refuse, since it would ignore
    them."""
    given = [f"--{dest.replace('_', '-')}" for dest, _name, _scale in _OWN_OPTIONS
             if getattr(args, dest, None) is not None]
    if getattr(args, "no_driver", False):
        given.append("--no-driver")
    if getattr(args, "grade", None) is not None:
        given.append("--grade")
    if getattr(args, "wheel_dropout", None) is not None:
        given.append("--wheel-dropout")
    if getattr(args, "tone_wheel_fault", None) is not None:
        given.append("--tone-wheel-fault")
    if getattr(args, "lane_radius", None) is not None:
        given.append("--lane-radius")
    return given


def four_wheel_scenario_from_args(args: Any, *, surface: str | None = None) -> FourWheelScenario:
    """The four-wheel scenario the options describe (a ``--scenario`` file, then the options).

    Raises
    ------
    ScenarioError
        A bad file or value, or an option the four-wheel car does not take.
    """
    if getattr(args, "vehicle_noise", None) is not None:
        raise ScenarioError("Expected no --vehicle-noise with --vehicle four-wheel: the car has "
                            "no vehicle-speed sensor (see --accel-noise, --wheel-noise)")
    extra: dict[str, Any] = {"driver_steers": False} if getattr(args, "no_driver", False) \
        else {}
    if getattr(args, "grade", None) is not None:
        extra["grade_pct"] = args.grade
    if getattr(args, "wheel_dropout", None) is not None:
        extra["wheel_dropout"] = args.wheel_dropout
    if getattr(args, "tone_wheel_fault", None) is not None:
        extra["tone_wheel_fault"] = args.tone_wheel_fault
    if getattr(args, "lane_radius", None) is not None:
        extra["lane_radius_m"] = args.lane_radius
    scenario: FourWheelScenario = build_scenario(args, FourWheelScenario, _OPTIONS,
                                                 surface=surface, extra=extra)
    return scenario
