"""Per-tick record of a run: a numpy structured array, written as CSV (and optionally .npz).

Row k holds the truth and the sensor values at tick k (t_k = k·control_tick_s), the pedal demand
at t_k and the command the plant then held over [t_k, t_k+1). The last row is the final state,
with no command after it (``torque_cmd_nm`` = NaN). CSV floats are written with ``repr``, the
shortest string that reads back to the same double. A file is therefore byte-identical for the
same scenario and loads bit-exactly with ``numpy.genfromtxt(path, delimiter=",", names=True)``
or ``pandas.read_csv(path)``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_plant.output_paths import replacing_path, write_text_replacing
from abs_plant.quarter_car import Measurement, PlantState

#: Columns of a trace, in file order, with their numpy types.
TRACE_DTYPE = np.dtype(
    [
        ("tick", np.int64),
        ("t_s", np.float64),
        ("vehicle_speed_m_s", np.float64),
        ("wheel_speed_rad_s", np.float64),
        ("wheel_speed_m_s", np.float64),
        ("distance_m", np.float64),
        ("slip", np.float64),
        ("friction", np.float64),
        ("torque_cmd_nm", np.float64),
        ("applied_torque_nm", np.float64),
        ("pedal_demand_nm", np.float64),
        ("wheel_locked", np.int8),
        ("surface_index", np.int16),
        ("measured_vehicle_speed_m_s", np.float64),
        ("measured_wheel_speed_rad_s", np.float64),
    ]
)

_Row = tuple[int, float, float, float, float, float, float, float, float, float, float, int,
             int, float, float]


class TraceRecorder:
    """Collects one row per tick; cheap to append (a tuple), converted to numpy at the end."""

    def __init__(self) -> None:
        self._rows: list[_Row] = []

    def __len__(self) -> int:
        return len(self._rows)

    def record(
        self,
        state: PlantState,
        measurement: Measurement,
        pedal_demand_nm: float,
        torque_cmd_nm: float = math.nan,
    ) -> None:
        """Append tick ``state.tick``.

        Parameters
        ----------
        state : PlantState
            Truth at the tick.
        measurement : Measurement
            What the sensors sent at the tick.
        pedal_demand_nm : float >= 0 [N·m]
        torque_cmd_nm : float [N·m]
            Command held over the following tick; NaN for the final row.
        """
        self._rows.append(
            (
                state.tick,
                state.t_s,
                state.vehicle_speed_m_s,
                state.wheel_speed_rad_s,
                state.wheel_speed_m_s,
                state.distance_m,
                state.slip,
                state.friction,
                float(torque_cmd_nm),
                state.applied_torque_nm,
                pedal_demand_nm,
                int(state.wheel_locked),
                state.surface_index,
                measurement.vehicle_speed_m_s,
                measurement.wheel_speed_rad_s,
            )
        )

    def to_array(self) -> NDArray[np.void]:
        """All rows as a structured array of :data:`TRACE_DTYPE`."""
        return np.array(self._rows, dtype=TRACE_DTYPE)


def write_trace_csv(trace: NDArray[np.void], path: str | Path) -> None:
    """Write ``trace`` as CSV with a header line of column names (deterministic bytes)."""
    names = trace.dtype.names or ()
    lines = [",".join(names)]
    # tolist() yields Python ints and floats, whose repr is exact and platform-independent.
    lines.extend(",".join(map(repr, row)) for row in trace.tolist())
    write_text_replacing(path, "\n".join(lines) + "\n", encoding="ascii")


def write_trace_npz(trace: NDArray[np.void], path: str | Path) -> None:
    """Write ``trace`` as a compressed ``.npz`` with one array per column."""
    names = trace.dtype.names or ()
    columns: dict[str, Any] = {name: trace[name] for name in names}
    with replacing_path(path) as partial:
        np.savez_compressed(partial, **columns)


def read_trace_csv(path: str | Path) -> NDArray[np.void]:
    """Read a trace CSV back into a structured array of :data:`TRACE_DTYPE`."""
    loaded = np.genfromtxt(Path(path), delimiter=",", names=True, dtype=None, encoding="ascii")
    # A trace of one row (a run stopped at its first tick) loads as a 0-d array.
    loaded = np.atleast_1d(loaded)
    result = np.empty(loaded.shape, dtype=TRACE_DTYPE)
    for name in TRACE_DTYPE.names or ():
        result[name] = loaded[name]
    return result
