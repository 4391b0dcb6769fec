"""The fused in-process closed loop of the four-wheel car: whole stops of the car and the C
firmware in C.

The four-wheel counterpart of :mod:`abs_bench.runs.closed_loop` (whose docstring says why a
fused loop exists and how the binding works): ``tools/runs/c/closed_loop_four_wheel.c`` runs
:class:`~abs_plant.app.PlantApp`'s tick for the four-wheel car — the pedal, inertial, wheel-speed
and truth frames, the command handling, the trace row, the car's step with its driver and
sensors — against the C firmware, calling the compiled plant's own step functions
(``plant/c/plant_four_wheel.c``, ``plant_actuator.c``, ``plant_sensors.c``) and the firmware's
``abs_app_on_frame``. The sensor noise is the plant's generator, drawn here a chunk at a time in
the plant's order. The trace's ECU view (:data:`abs_plant.four_wheel_trace.ECU_VIEW`) is filled
here by :class:`~abs_bench.runs.ecu_view.EcuView` from the status frames the C hands back with
their tick, as the Python-driven run fills it from the frames it sees.

What falls back to the Python loop, besides what
:func:`abs_bench.runs.closed_loop.unavailable_reason` names: a scenario with fields or
vehicle parameters this loop was not written for (:func:`scenario_reason`; a new feature of
the car runs the Python way until the loop has it), and a DBC or trace whose four-wheel
messages or columns are not the ones the C writes (:func:`module_mismatch`).
``tests/equivalence/test_closed_loop_four_wheel.py`` runs both ways and compares.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable
from dataclasses import MISSING
from dataclasses import fields as dataclass_fields
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_bench.runs.closed_loop import (
    Driver,
    FusedRun,
    build_failure,
    load,
    signal_fields,
)
from abs_bench.runs.ecu_view import EcuView
from abs_dbc import Frame, default_codec
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_ecu.c_core import CEcuApp
from abs_link.transports import FrameListener
from abs_plant.actuator import HydraulicActuator
from abs_plant.app import (
    RUN_STATE_NAMES,
    check_scenario_fits_the_wire,
    cycle_in_ticks,
    value_code,
)
from abs_plant.c_stepper import actuator_fields, four_wheel_car_fields
from abs_plant.four_wheel_dynamics import CarConstants
from abs_plant.four_wheel_params import VehicleParams
from abs_plant.four_wheel_scenario import FOUR_WHEEL, OPTIONAL_FIELDS, FourWheelScenario
from abs_plant.four_wheel_trace import FOUR_WHEEL_TRACE_DTYPE, SUFFIXES
from abs_plant.quarter_car import EndReason
from abs_plant.trace import TraceRecorder
from abs_plant.vehicle import plant_vehicle
from abs_plant.wheel_dropout import EDGE_S

#: The messages in the C's slot order, each with its slot constant and the signals the C
#: fills in or decodes (the E2E CRC and counter are the C's own; the command's AbsActiveMask
#: covers its field and is not read).
_MESSAGES = (
    ("DriverBrakeDemand4W", "CL4_PEDAL",
     ("PedalApplied4W", "FrontTorqueDemand", "RearTorqueDemand")),
    ("InertialSensor", "CL4_INERTIAL", ("LongitudinalAccel", "YawRate")),
    ("WheelSpeeds4W", "CL4_WHEEL_SPEEDS",
     ("WheelSpeedFL", "WheelSpeedFR", "WheelSpeedRL", "WheelSpeedRR")),
    ("PlantTruthVehicle", "CL4_TRUTH_VEHICLE", ("SimTime4W", "Distance4W", "TrueVehicleSpeed")),
    ("PlantTruthMotion", "CL4_TRUTH_MOTION",
     ("TrueYawRate", "LateralOffset", "SteeringWheelAngle", "RunState4W", "SurfaceFL",
      "SurfaceFR", "SurfaceRL", "SurfaceRR")),
    ("PlantTruthWheelSlip", "CL4_TRUTH_SLIP", tuple(f"TrueSlip{s.upper()}" for s in SUFFIXES)),
    ("PlantTruthWheelFriction", "CL4_TRUTH_FRICTION",
     tuple(f"TrueFriction{s.upper()}" for s in SUFFIXES)),
    ("PlantTruthWheelLoad", "CL4_TRUTH_LOAD", tuple(f"NormalLoad{s.upper()}" for s in SUFFIXES)),
    ("PlantTruthWheelTorque", "CL4_TRUTH_TORQUE",
     tuple(f"AppliedTorque{s.upper()}" for s in SUFFIXES)),
    ("BrakeTorqueCmd4W", "CL4_COMMAND", tuple(f"Torque{s.upper()}" for s in SUFFIXES)),
)
#: Signals of those messages the C leaves to the generated code's zero or does not read.
_NOT_SLOTS = {"DriverBrakeDemand4W_CRC", "DriverBrakeDemand4W_Counter", "InertialSensor_CRC",
              "InertialSensor_Counter", "WheelSpeeds4W_CRC", "WheelSpeeds4W_Counter",
              "BrakeTorqueCmd4W_CRC", "BrakeTorqueCmd4W_Counter", "AbsActiveMask"}
#: The scenario fields and vehicle parameters the C loop was written for: a run with any
#: other (a feature added to the car since) falls back to the Python loop. Of the optional
#: fields, those the scenario declares the loop models
#: (:data:`~abs_plant.four_wheel_scenario.OPTIONAL_FIELDS`).
KNOWN_SCENARIO_FIELDS = frozenset({
    "initial_speed_m_s", "end_time_s", "stop_speed_m_s", "road_left", "road_right", "pedal",
    "control_tick_s", "substeps", "wheel_speed_noise_rad_s", "accel_noise_m_s2",
    "accel_bias_m_s2", "yaw_rate_noise_rad_s", "yaw_rate_bias_rad_s", "noise_seed", "channels",
    "driver_steers", "params", *(item.name for item in OPTIONAL_FIELDS if item.fused)})
KNOWN_PARAMS = frozenset({
    "mass_kg", "yaw_inertia_kg_m2", "cog_to_front_axle_m", "cog_to_rear_axle_m", "cog_height_m",
    "track_width_m", "frontal_area_m2", "drag_coefficient", "air_density_kg_m3", "gravity_m_s2",
    "wheel_radius_m", "wheel_inertia_kg_m2", "wheel_viscous_friction_nm_s_rad",
    "slip_speed_floor_m_s", "lateral_slip_weight", "hydraulic_time_constant_s",
    "hydraulic_dead_time_s", "hydraulic_gain", "max_brake_torque_nm", "pedal_front_share",
    "pedal_rear_share", "steering_ratio", "driver_preview_time_s", "driver_min_preview_m",
    "driver_reaction_time_s", "driver_steering_rate_deg_s"})


#: Features of the car the C loop does not model: a run may be fused while each holds its
#: default (the car is then the one the loop models: the torque actuator, the paper's tyre, the
#: rigid body, the ideal accelerometer, no tone-wheel fault, a straight lane), and falls back to
#: the Python loop otherwise: the optional fields the scenario declares so
#: (:data:`~abs_plant.four_wheel_scenario.OPTIONAL_FIELDS`).
AT_DEFAULT_ONLY = frozenset(item.name for item in OPTIONAL_FIELDS if not item.fused)


def _default_of(item: Any) -> Any:
    if item.default is not MISSING:
        return item.default
    if item.default_factory is not MISSING:
        return item.default_factory()
    return MISSING


def scenario_reason(scenario: FourWheelScenario) -> str | None:
    """Why ``scenario`` cannot be fused (a field the C loop does not model), or None."""
    unknown: list[str] = []
    for item in dataclass_fields(scenario):
        if item.name in KNOWN_SCENARIO_FIELDS:
            continue
        if item.name in AT_DEFAULT_ONLY and getattr(scenario, item.name) == _default_of(item):
            continue
        unknown.append(item.name)
    unknown += sorted({f.name for f in dataclass_fields(scenario.params)} - KNOWN_PARAMS)
    if unknown:
        return (f"the four-wheel scenario's {', '.join(sorted(unknown))} (not in the four-wheel "
                "fused loop yet)")
    return None


def _row_dtype(ffi: Any) -> np.dtype[Any] | None:
    """closed_loop_four_wheel_row_t as a numpy dtype with the trace's column names, or None
    when its fields are not the trace's columns, in their order and kinds."""
    names: list[str] = []
    formats: list[str] = []
    offsets: list[int] = []
    for name, field in ffi.typeof("closed_loop_four_wheel_row_t").fields:
        ctype = field.type
        if ctype.kind == "array":
            item = ctype.item
            columns = [f"{name}_{suffix}" for suffix in SUFFIXES]
            if ctype.length != len(SUFFIXES):
                return None
        else:
            item = ctype
            columns = [name]
        for index, column in enumerate(columns):
            if column not in (FOUR_WHEEL_TRACE_DTYPE.names or ()):
                return None
            expected = FOUR_WHEEL_TRACE_DTYPE[column]
            if (ffi.sizeof(item) != expected.itemsize
                    or (item.cname == "double") != (expected.kind == "f")):
                return None
            names.append(column)
            formats.append(expected.str)
            offsets.append(field.offset + index * ffi.sizeof(item))
    if tuple(names) != FOUR_WHEEL_TRACE_DTYPE.names:
        return None
    return np.dtype({"names": names, "formats": formats, "offsets": offsets,
                     "itemsize": ffi.sizeof("closed_loop_four_wheel_row_t")})


@cache
def module_mismatch() -> str | None:
    """Why the built module does not fit this Python's four-wheel car (None when it does)."""
    failure = build_failure()
    if failure is not None:
        return failure
    ffi, lib = load()
    if _row_dtype(ffi) is None:
        return "the four-wheel trace's columns are not the ones the fused loop writes"
    codec = default_codec()
    slot = 0
    for message, constant, signals in _MESSAGES:
        if getattr(lib, constant) != slot:
            return f"the fused loop's slots of {message} are not the binding's"
        spec = codec.spec(message)
        if set(spec.signals) - _NOT_SLOTS != set(signals) or tuple(
                n for n in spec.signals if n not in _NOT_SLOTS) != signals:
            return f"the DBC's {message} has signals the four-wheel fused loop does not know"
        slot += len(signals)
    if slot != lib.CL4_SIGNALS:
        return "the fused loop's signal slots are not the binding's"
    wire = vehicle_description(FOUR_WHEEL).wire
    sent = [*wire.messages("pedal"), *wire.messages("inertial"), *wire.messages("wheel_speeds"),
            *wire.messages("truth")]
    if sent != [message for message, _c, _s in _MESSAGES[:-1]] or wire.message(
            "command") != _MESSAGES[-1][0]:
        return "the four-wheel car's wire map is not the one the fused loop sends"
    command = codec.spec("BrakeTorqueCmd4W")
    if not command.signals["AbsActiveMask"].covers_its_field:
        return "BrakeTorqueCmd4W's AbsActiveMask has a narrower range than its field"
    view = EcuView(plant_vehicle(FOUR_WHEEL))
    if len(view.message_ids) > lib.CL4_VIEW_IDS_MAX:
        return "the four-wheel trace's ECU view reads more messages than the fused loop keeps"
    return None


def unavailable_reason(scenario: FourWheelScenario) -> str | None:
    """What of the four-wheel car keeps ``scenario`` from the fused loop (None: nothing);
    the ECU's side is :func:`abs_bench.runs.closed_loop.unavailable_reason`'s."""
    return scenario_reason(scenario) or module_mismatch()


@cache
def _wire(tick_s: float) -> dict[str, Any]:
    """closed_loop_four_wheel_wire_t from the DBC, as PlantApp reads it."""
    codec = default_codec()
    wire = vehicle_description(FOUR_WHEEL).wire
    signals = [signal_fields(codec.spec(message).signals[name])
               for message, _constant, names in _MESSAGES for name in names]
    view_ids = sorted(EcuView(plant_vehicle(FOUR_WHEEL)).message_ids)
    return {
        "signals": signals,
        "pedal_every_ticks": cycle_in_ticks(codec, wire.message("pedal"), tick_s),
        "inertial_every_ticks": cycle_in_ticks(codec, wire.message("inertial"), tick_s),
        "truth_every_ticks": [cycle_in_ticks(codec, name, tick_s)
                              for name in wire.messages("truth")],
        "run_state_code": [codec.value_of("PlantTruthMotion", "RunState4W", RUN_STATE_NAMES[r])
                           for r in (None, EndReason.STOPPED, EndReason.END_TIME)],
        "view_ids": view_ids, "view_id_count": len(view_ids),
    }


def _slot_names() -> list[str]:
    return [name for _message, _constant, names in _MESSAGES for name in names]


def run_fused(
    scenario: FourWheelScenario,
    ecu: CEcuApp,
    *,
    listener: FrameListener | None = None,
    on_tick: Callable[[Any], None] | None = None,
    timed: bool = False,
) -> FusedRun | None:
    """Run ``scenario`` against ``ecu`` in the fused loop (check :func:`unavailable_reason`
    and :func:`abs_bench.runs.closed_loop.unavailable_reason` first); as
    :func:`abs_bench.runs.closed_loop.run_fused`, whose parameters and result these are.
    """
    ffi, lib = load()
    codec = default_codec()
    check_scenario_fits_the_wire(scenario, codec)
    p: VehicleParams = scenario.params
    tick_s = scenario.control_tick_s
    n = scenario.substeps
    end_tick = scenario.end_tick
    driver = Driver(ffi, lib, ecu, listener=listener, on_tick=on_tick, timed=timed)
    new = driver.new

    def road(profile: Any) -> dict[str, Any]:
        return driver.road(profile.segments, [value_code(codec, "PlantTruthMotion", "SurfaceFL",
                                                         s.name) for _, s in profile.segments])

    pedal = scenario.pedal.breakpoints
    grade = scenario.grade.segments
    dropout = scenario.wheel_dropout
    reaction_ticks = round(p.driver_reaction_time_s / tick_s)  # LaneKeepingDriver's delay
    c_scenario = new("closed_loop_four_wheel_scenario_t *", {
        "tick_s": tick_s, "substeps": n, "end_tick": end_tick,
        "stop_speed_m_s": scenario.stop_speed_m_s, "channels": scenario.channels,
        "roads": [road(scenario.road_left), road(scenario.road_right)],
        "pedal_t_s": new("double[]", [t for t, _ in pedal]),
        "pedal_nm": new("double[]", [q for _, q in pedal]), "pedal_points": len(pedal),
        "pedal_front_share": p.pedal_front_share, "pedal_rear_share": p.pedal_rear_share,
        "flat": scenario.flat,
        "grade_start_m": new("double[]", [g.start_m for g in grade]),
        "grade_pct": new("double[]", [g.grade_pct for g in grade]),
        "grade_ramp_m": new("double[]", [g.ramp_m for g in grade]),
        "grade_segments": len(grade), "gravity_m_s2": p.gravity_m_s2,
        "wheel_noise_rad_s": scenario.wheel_speed_noise_rad_s,
        "accel_noise_m_s2": scenario.accel_noise_m_s2,
        "accel_bias_m_s2": scenario.accel_bias_m_s2,
        "accel_bias_drift_m_s3": scenario.accel_bias_drift_m_s3,
        "yaw_noise_rad_s": scenario.yaw_rate_noise_rad_s,
        "yaw_bias_rad_s": scenario.yaw_rate_bias_rad_s,
        "dropout_wheel": -1 if dropout is None else dropout.wheel,
        # WheelDropout.active's two ends, computed as it computes them
        "dropout_from_s": 0.0 if dropout is None else dropout.from_s - EDGE_S,
        "dropout_ends": dropout is not None and dropout.for_s is not None,
        "dropout_until_s": (0.0 if dropout is None or dropout.for_s is None
                            else dropout.from_s + dropout.for_s - EDGE_S),
        "driver_steers": scenario.driver_steers, "steering_ratio": p.steering_ratio,
        "wheelbase_m": p.wheelbase_m, "preview_s": p.driver_preview_time_s,
        "min_preview_m": p.driver_min_preview_m,
        "max_step_deg": p.driver_steering_rate_deg_s * tick_s,
    })
    wire = new("closed_loop_four_wheel_wire_t *", _wire(tick_s))
    chunk = driver.chunk
    rows = chunk + 2
    row_buffer = new("closed_loop_four_wheel_row_t[]", rows)
    row_dtype = _row_dtype(ffi)
    assert row_dtype is not None  # module_mismatch said so before the run
    views_capacity = (chunk + 1) * lib.ABS_APP_MAX_OUT
    views = new("closed_loop_view_frame_t[]", views_capacity)
    actuator_params = p.actuator_params()
    actuators = []
    for _ in range(4):
        reference = HydraulicActuator(actuator_params, tick_s, n)
        actuators.append(actuator_fields(reference,
                                         new("double[]", reference.lag_ticks[0] + 1),
                                         new("int[]", list(reference.lag_ticks))))
    v0 = scenario.initial_speed_m_s
    omega0 = v0 / p.wheel_radius_m
    noisy = (scenario.wheel_speed_noise_rad_s > 0 or scenario.accel_noise_m_s2 > 0
             or scenario.yaw_rate_noise_rad_s > 0)  # FourWheelPlant draws only then
    generator = np.random.default_rng(scenario.noise_seed) if noisy else None
    per = lib.CL4_NORMALS_PER_MEASUREMENT
    normals = np.zeros(per * (chunk + 1))
    loop = new("closed_loop_four_wheel_t *", {
        "car": {"x": [v0, 0.0, 0.0, 0.0, 0.0, 0.0, omega0, omega0, omega0, omega0]},
        "params": {"car": four_wheel_car_fields(CarConstants.from_params(p))},
        "actuators": actuators,
        "starts_nm": new("double[]", 4 * n), "targets_nm": new("double[]", 4 * n),
        "normals": ffi.NULL if generator is None else ffi.from_buffer("double[]", normals),
        "seen": new("double[]", 3 * (reaction_ticks + 1)),
        "seen_capacity": reaction_ticks + 1,
        "rows": row_buffer, "row_capacity": rows,
        "views": views, "view_capacity": views_capacity,
        "exchange": driver.exchange_fields((chunk + 1) * (3 + 6 + 1) * (1 + lib.ABS_APP_MAX_OUT)),
    })

    def draw(first: int, count: int) -> None:
        """The normals of measurements first .. first + count - 1, in the plant's order."""
        if generator is not None:
            normals[:per * count] = generator.standard_normal(per * count)
            loop.normals_first = first
            loop.normals_count = count

    draw(0, 1)
    if lib.closed_loop_four_wheel_begin(loop, c_scenario) != lib.CLOSED_LOOP_MORE:
        return None
    entry = plant_vehicle(FOUR_WHEEL)
    recorder = TraceRecorder(entry.trace_dtype)
    view = EcuView(entry, codec)
    recorder.on_chunk = view.fill

    def run_chunk() -> int:
        # Each tick takes one measurement: this chunk's ticks need at most ``chunk`` more.
        draw(int(loop.measurements), chunk)
        return int(lib.closed_loop_four_wheel_run(loop, c_scenario, wire, chunk))

    def drain() -> None:
        for item in ffi.unpack(views, int(loop.views_recorded)):
            frame = item.frame
            view.feed_at(int(item.tick), Frame(frame.id, bytes(ffi.unpack(frame.data,
                                                                           frame.len))))
        loop.views_recorded = 0
        count = int(loop.rows_written)
        block = np.frombuffer(ffi.buffer(row_buffer, count * row_dtype.itemsize),
                              dtype=row_dtype)
        recorder.extend(_as_trace(block))
        loop.rows_written = 0

    return driver.run(loop, run_chunk, drain, recorder, entry, scenario, lambda: Counter(
        {name: int(loop.truth_clamped[slot])
         for slot, name in enumerate(_slot_names()) if loop.truth_clamped[slot]}))


def _as_trace(block: NDArray[np.void]) -> NDArray[np.void]:
    """Rows of the C's layout as the trace's: the same columns in the same order (checked by
    :func:`module_mismatch`), so numpy's structured cast, field by position, packs them."""
    return block.astype(FOUR_WHEEL_TRACE_DTYPE)
