"""Scalar results of a four-wheel run, computed from its trace (any trace, in-process or bus).

Definitions:

* ``brake_start_s``: the first tick with a pedal demand (front or rear) above 0; distances and
  times of a stop count from there, as a braking test measures them;
* ``stopping_distance_m``: distance travelled from ``brake_start_s`` to the end of the run;
  ``stop_time_s``: time from ``brake_start_s`` until the speed first reached the stop speed
  (``None`` if it never did); ``end_time_s``, ``end_reason``, ``final_vehicle_speed_m_s``;
* ``first_lock_time_s``: the first tick any wheel was held at ω = 0; ``lock_ticks``: per wheel,
  ticks held so;
* ``max_lateral_offset_m``, ``max_yaw_rate_rad_s``, ``max_steering_wheel_deg``: largest
  magnitudes over the run.

What the ECU said of itself (its reference speed's error) is the bench's to judge, from the
frames it saw (:mod:`abs_bench.reports.four_wheel`).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_plant.four_wheel_trace import SUFFIXES, wheel_columns
from abs_plant.quarter_car import EndReason


def brake_start_index(trace: NDArray[np.void]) -> int:
    """Row of the first pedal demand above 0 (0 if there is none)."""
    applied = np.flatnonzero((trace["pedal_front_nm"] > 0) | (trace["pedal_rear_nm"] > 0))
    return int(applied[0]) if applied.size else 0


def summarize_four_wheel(
    trace: NDArray[np.void],
    end_reason: EndReason | None,
    stop_speed_m_s: float,
) -> dict[str, Any]:
    """Summarise a four-wheel trace (module docstring)."""
    last = trace[-1]
    start = brake_start_index(trace)
    t0 = float(trace["t_s"][start])
    stopped = np.flatnonzero(trace["vehicle_speed_m_s"] <= stop_speed_m_s)
    locked_any = np.zeros(len(trace), dtype=bool)
    lock_ticks = {}
    for suffix, column in zip(SUFFIXES, wheel_columns("wheel_locked"), strict=True):
        locked = trace[column] != 0
        locked_any |= locked
        lock_ticks[suffix] = int(np.count_nonzero(locked))
    first_lock = np.flatnonzero(locked_any)
    summary: dict[str, Any] = {
        "vehicle": "four-wheel",
        "brake_start_s": t0,
        "stopping_distance_m": float(last["distance_m"] - trace["distance_m"][start]),
        "stop_time_s": float(trace["t_s"][stopped[0]] - t0) if stopped.size else None,
        "end_time_s": float(last["t_s"]),
        "end_reason": end_reason.value if end_reason is not None else "interrupted",
        "final_vehicle_speed_m_s": float(last["vehicle_speed_m_s"]),
        "first_lock_time_s": float(trace["t_s"][first_lock[0]]) if first_lock.size else None,
        "lock_ticks": lock_ticks,
        "max_lateral_offset_m": float(np.max(np.abs(trace["lateral_offset_m"]))),
        "max_yaw_rate_rad_s": float(np.max(np.abs(trace["yaw_rate_rad_s"]))),
        "max_steering_wheel_deg": float(np.max(np.abs(trace["steering_wheel_deg"]))),
        "ticks": int(last["tick"]),
    }
    return summary
