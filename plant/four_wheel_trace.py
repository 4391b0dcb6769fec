"""Per-tick record of a four-wheel run: a numpy structured array, written as CSV like the quarter's.

Row k holds the truth and the sensor values at tick k, the pedal's axle demands, the four
commands the plant then held over [t_k, t_k+1) (NaN in the final row), and what the ECU said
of itself on the bus by then: its reference speed and state (from ``AbsStatus4W``) and its
slip targets (``AbsWheelStatus4W``), with the tick at which that status arrived
(``ecu_status_tick``, −1 before the first), so the estimation error is taken only where the
estimate is fresh. Per-wheel columns end in ``_fl``, ``_fr``, ``_rl``, ``_rr``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from abs_plant.four_wheel_car import FourWheelMeasurement, FourWheelState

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


def wheel_columns(name: str) -> tuple[str, str, str, str]:
    """The four column names of a per-wheel quantity, e.g. ``slip`` → ``slip_fl`` …"""
    return (f"{name}_fl", f"{name}_fr", f"{name}_rl", f"{name}_rr")


@dataclass
class EcuView:
    """What the ECU said of itself on the bus, as of the latest status frames (bench side).

    Attributes
    ----------
    status_tick : int
        Plant tick at which the latest ``AbsStatus4W`` arrived (−1: none yet).
    ref_speed_m_s : float [m/s]
    ref_state : int
        The DBC's RefSpeedState value.
    slip_targets : list of 4 float [1]
    """

    status_tick: int = -1
    ref_speed_m_s: float = math.nan
    ref_state: int = 0
    slip_targets: tuple[float, float, float, float] = (math.nan,) * 4


class FourWheelTraceRecorder:
    """Collects one row per tick (a tuple), converted to numpy at the end."""

    def __init__(self) -> None:
        self._rows: list[tuple[object, ...]] = []

    def __len__(self) -> int:
        return len(self._rows)

    def record(
        self,
        state: FourWheelState,
        measurement: FourWheelMeasurement,
        axle_demands_nm: tuple[float, float],
        ecu: EcuView,
        torque_cmd_nm: tuple[float, float, float, float] = (math.nan,) * 4,
    ) -> None:
        """Append tick ``state.tick`` (commands NaN for the final row)."""
        per_wheel = (
            state.wheel_speed_rad_s, state.slip, state.friction, state.normal_load_n,
            tuple(float(c) for c in torque_cmd_nm), state.applied_torque_nm,
            tuple(int(locked) for locked in state.wheel_locked), state.surface_index,
            measurement.wheel_speeds_rad_s, ecu.slip_targets,
        )
        self._rows.append((
            state.tick, state.t_s, state.speed_m_s, state.lateral_speed_m_s,
            state.yaw_rate_rad_s, state.heading_rad, state.distance_m, state.lateral_offset_m,
            state.accel_x_m_s2, state.steering_wheel_deg, axle_demands_nm[0],
            axle_demands_nm[1], measurement.accel_x_m_s2, measurement.yaw_rate_rad_s,
            ecu.status_tick, ecu.ref_speed_m_s, ecu.ref_state,
            *(value for quad in per_wheel for value in quad),
        ))

    def to_array(self) -> NDArray[np.void]:
        return np.array(self._rows, dtype=FOUR_WHEEL_TRACE_DTYPE)


def read_four_wheel_trace_csv(path: str | Path) -> NDArray[np.void]:
    """Read a four-wheel trace CSV back into a structured array of its dtype."""
    loaded = np.atleast_1d(np.genfromtxt(Path(path), delimiter=",", names=True, dtype=None,
                                         encoding="ascii"))
    result = np.empty(loaded.shape, dtype=FOUR_WHEEL_TRACE_DTYPE)
    for name in FOUR_WHEEL_TRACE_DTYPE.names or ():
        result[name] = loaded[name]
    return result
