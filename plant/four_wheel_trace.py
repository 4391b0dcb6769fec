"""Per-tick record of a four-wheel run: a numpy structured array, written as CSV like the quarter's.

Row k holds the truth and the sensor values at tick k, the pedal's axle demands, the four
commands the plant then held over [t_k, t_k+1) (NaN in the final row), and what the ECU said
of itself on the bus by then: its reference speed and state (from ``AbsStatus4W``) and its
slip targets (``AbsWheelStatus4W``), with the tick at which that status arrived
(``ecu_status_tick``, −1 before the first), so the estimation error is taken only where the
estimate is fresh. The plant leaves those columns empty (−1, NaN, 0, NaN): the ECU's view is the
bench's, which fills them from the frames it sees (:data:`ECU_VIEW`, read by
:mod:`abs_bench.runs.ecu_view`). Per-wheel columns end in ``_fl``, ``_fr``, ``_rl``, ``_rr``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from abs_plant.four_wheel_car import FourWheelPlant

SUFFIXES = ("fl", "fr", "rl", "rr")

_SCALARS: tuple[tuple[str, type], ...] = (
    ("tick", np.int64),
    ("t_s", np.float64),
    ("vehicle_speed_m_s", np.float64),
    ("lateral_speed_m_s", np.float64),
    ("yaw_rate_rad_s", np.float64),
    ("heading_rad", np.float64),
    ("distance_m", np.float64),
    ("lateral_offset_m", np.float64),
    ("accel_x_m_s2", np.float64),
    ("steering_wheel_deg", np.float64),
    ("pedal_front_nm", np.float64),
    ("pedal_rear_nm", np.float64),
    ("measured_accel_x_m_s2", np.float64),
    ("measured_yaw_rate_rad_s", np.float64),
    ("ecu_status_tick", np.int64),
    ("ecu_ref_speed_m_s", np.float64),
    ("ecu_ref_state", np.int8),
)
_PER_WHEEL: tuple[tuple[str, type], ...] = (
    ("wheel_speed_rad_s", np.float64),
    ("slip", np.float64),
    ("friction", np.float64),
    ("normal_load_n", np.float64),
    ("torque_cmd_nm", np.float64),
    ("applied_torque_nm", np.float64),
    ("wheel_locked", np.int8),
    ("surface_index", np.int16),
    ("measured_wheel_speed_rad_s", np.float64),
    ("ecu_slip_target", np.float64),
)

#: Columns of a four-wheel trace, in file order.
FOUR_WHEEL_TRACE_DTYPE = np.dtype(
    [*_SCALARS, *((f"{name}_{s}", kind) for name, kind in _PER_WHEEL for s in SUFFIXES)]
)


#: The ECU's view in the trace: (column, status message, signal); the first dates the view.
ECU_VIEW = (
    ("ecu_status_tick", "AbsStatus4W", ""),
    ("ecu_ref_speed_m_s", "AbsStatus4W", "RefSpeed"),
    ("ecu_ref_state", "AbsStatus4W", "RefSpeedState"),
    *((f"ecu_slip_target_{s}", "AbsWheelStatus4W", f"SlipTarget{s.upper()}") for s in SUFFIXES),
)


def wheel_columns(name: str) -> tuple[str, str, str, str]:
    """The four column names of a per-wheel quantity, e.g. ``slip`` → ``slip_fl`` …"""
    return (f"{name}_fl", f"{name}_fr", f"{name}_rl", f"{name}_rr")


#: The ECU's view in a row the plant writes: none yet (the bench fills it from the bus).
_NO_ECU_VIEW = (-1, math.nan, 0)
_NO_SLIP_TARGETS = (math.nan,) * 4
_NO_COMMANDS = (math.nan,) * 4


def four_wheel_row(plant: FourWheelPlant, command: Sequence[float] | None) -> tuple[object, ...]:
    """The four-wheel car's row of the current tick (:data:`FOUR_WHEEL_TRACE_DTYPE`).

    Parameters
    ----------
    plant : FourWheelPlant
    command : 4 float [N·m] or None
        The commands held over the following tick; None for the final row (NaN).
    """
    state = plant.state
    measurement = plant.measure()
    front, rear = plant.axle_demands_nm()
    per_wheel = (
        state.wheel_speed_rad_s, state.slip, state.friction, state.normal_load_n,
        _NO_COMMANDS if command is None else tuple(float(c) for c in command),
        state.applied_torque_nm, tuple(int(locked) for locked in state.wheel_locked),
        state.surface_index, measurement.wheel_speeds_rad_s, _NO_SLIP_TARGETS,
    )
    return (
        state.tick, state.t_s, state.speed_m_s, state.lateral_speed_m_s,
        state.yaw_rate_rad_s, state.heading_rad, state.distance_m, state.lateral_offset_m,
        state.accel_x_m_s2, state.steering_wheel_deg, front, rear, measurement.accel_x_m_s2,
        measurement.yaw_rate_rad_s, *_NO_ECU_VIEW,
        *(value for quad in per_wheel for value in quad),
    )
