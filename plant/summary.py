"""Scalar results of a run, as in the paper's Tables IV and V, computed from its trace.

Definitions (all from the trace's rows, so any trace — in-process or over the bus — summarises
the same way):

* ``stopping_distance_m``: distance travelled when the run ended, whether the car reached the stop
  speed or the end time. This is the paper's convention: its unassisted "stopping distance" of
  135.2 m is the distance after 5 s.
* ``stop_time_s``: time at which v first reached the stop speed; ``None`` if it never did.
* ``end_time_s``, ``end_reason``: when and why the run ended.
* ``final_vehicle_speed_m_s``, ``final_wheel_speed_m_s`` (r·ω, as the paper's tables),
  ``final_slip``.
* ``steady_torque_nm``, ``steady_slip``: mean applied torque and slip over the last
  ``steady_fraction`` (default 20 %) of the run's ticks. This stands in for the paper's
  "stabilised" torque of Table V without having to detect settling.
* ``first_lock_time_s``: first tick with the wheel locked; ``None`` if it never locked.
* ``missed_commands``, ``invalid_commands``: filled in by the bus node (0 in-process).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_plant.errors import PlantError
from abs_plant.output_paths import write_text_replacing
from abs_plant.quarter_car import EndReason


def summarize(
    trace: NDArray[np.void],
    end_reason: EndReason | None,
    stop_speed_m_s: float,
    *,
    steady_fraction: float = 0.2,
    missed_commands: int = 0,
    invalid_commands: int = 0,
) -> dict[str, Any]:
    """Summarise a trace (see the module docstring for each key's definition).

    Parameters
    ----------
    trace : structured array of TRACE_DTYPE, at least one row
    end_reason : EndReason or None
        ``None`` for a run interrupted before its end.
    stop_speed_m_s : float >= 0 [m/s]
        The scenario's stop speed, to find ``stop_time_s``.
    steady_fraction : float within (0, 1]
        Trailing share of ticks averaged for the steady values.
    missed_commands, invalid_commands : int >= 0
        Counts kept by the bus node.
    """
    if len(trace) == 0:
        raise PlantError("Expected a trace with at least one row, but got an empty one")
    if not 0.0 < steady_fraction <= 1.0:
        raise PlantError(f"Expected steady_fraction within (0, 1], but got {steady_fraction!r}")
    last = trace[-1]
    stopped = np.flatnonzero(trace["vehicle_speed_m_s"] <= stop_speed_m_s)
    locked = np.flatnonzero(trace["wheel_locked"] != 0)
    tail = trace[len(trace) - max(1, math.ceil(steady_fraction * len(trace))):]
    return {
        "stopping_distance_m": float(last["distance_m"]),
        "stop_time_s": float(trace["t_s"][stopped[0]]) if stopped.size else None,
        "end_time_s": float(last["t_s"]),
        "end_reason": end_reason.value if end_reason is not None else "interrupted",
        "final_vehicle_speed_m_s": float(last["vehicle_speed_m_s"]),
        "final_wheel_speed_m_s": float(last["wheel_speed_m_s"]),
        "final_slip": float(last["slip"]),
        "steady_torque_nm": float(np.mean(tail["applied_torque_nm"])),
        "steady_slip": float(np.mean(tail["slip"])),
        "steady_fraction": steady_fraction,
        "first_lock_time_s": float(trace["t_s"][locked[0]]) if locked.size else None,
        "ticks": int(last["tick"]),
        "missed_commands": missed_commands,
        "invalid_commands": invalid_commands,
    }


def write_summary_json(summary: dict[str, Any], path: str | Path) -> None:
    """Write a summary as sorted, indented JSON (deterministic bytes)."""
    write_text_replacing(path, json.dumps(summary, indent=2, sort_keys=True) + "\n")
