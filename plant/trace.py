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
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_plant.quarter_car import QuarterCarPlant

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

class TraceRecorder:
    """Collects one row per tick of any vehicle's trace; cheap to append (a tuple), converted
    to numpy at the end.

    Parameters
    ----------
    dtype : numpy dtype, optional
        The trace's columns (the vehicle's :attr:`~abs_plant.vehicle.VehicleEntry.trace_dtype`;
        the quarter car's :data:`TRACE_DTYPE` by default).
    """

    def __init__(self, dtype: np.dtype[Any] = TRACE_DTYPE) -> None:
        self.dtype = dtype
        self._rows: list[tuple[Any, ...]] = []

    def __len__(self) -> int:
        return len(self._rows)

    def record(self, row: tuple[Any, ...]) -> None:
        """Append one row (the vehicle's :attr:`~abs_plant.vehicle.VehicleEntry.trace_row`)."""
        self._rows.append(row)

    def to_array(self) -> NDArray[np.void]:
        """All rows as a structured array of :attr:`dtype`."""
        return np.array(self._rows, dtype=self.dtype)


def quarter_car_row(plant: QuarterCarPlant, command: Sequence[float] | None) -> tuple[Any, ...]:
    """The quarter car's row of the current tick (:data:`TRACE_DTYPE`'s columns).

    Parameters
    ----------
    plant : QuarterCarPlant
        Its truth, its sensors and the pedal demand at the tick.
    command : 1 float [N·m] or None
        The command held over the following tick; None for the final row (NaN).
    """
    state = plant.state
    measurement = plant.measure()
    return (state.tick, state.t_s, state.vehicle_speed_m_s, state.wheel_speed_rad_s,
            state.wheel_speed_m_s, state.distance_m, state.slip, state.friction,
            math.nan if command is None else float(command[0]), state.applied_torque_nm,
            plant.pedal_demand_nm(), int(state.wheel_locked), state.surface_index,
            measurement.vehicle_speed_m_s, measurement.wheel_speed_rad_s)


def write_trace_csv(trace: NDArray[np.void], path: str | Path) -> None:
    """Write ``trace`` as CSV with a header line of column names (deterministic bytes)."""
    names = trace.dtype.names or ()
    lines = [",".join(names)]
    # tolist() yields Python ints and floats, whose repr is exact and platform-independent.
    lines.extend(",".join(map(repr, row)) for row in trace.tolist())
    Path(path).write_text("\n".join(lines) + "\n", encoding="ascii")


def write_trace_npz(trace: NDArray[np.void], path: str | Path) -> None:
    """Write ``trace`` as a compressed ``.npz`` with one array per column."""
    names = trace.dtype.names or ()
    columns: dict[str, Any] = {name: trace[name] for name in names}
    np.savez_compressed(Path(path), **columns)


def read_trace_npz(path: str | Path, dtype: np.dtype[Any] = TRACE_DTYPE) -> NDArray[np.void]:
    """Read a trace written by :func:`write_trace_npz` back, exactly, as ``dtype``'s columns.

    Raises
    ------
    OSError
        Not readable, or not a trace of these columns.
    """
    with np.load(Path(path)) as columns:
        missing = set(dtype.names or ()) - set(columns.files)
        if missing:
            raise OSError(f"Expected a trace with the columns {', '.join(dtype.names or ())} "
                          f"in {path}, but it lacks {', '.join(sorted(missing))}")
        names = dtype.names or ()
        result = np.empty(len(columns[names[0]]), dtype=dtype)
        for name in names:
            result[name] = columns[name]
    return result


def read_trace_csv(path: str | Path, dtype: np.dtype[Any] = TRACE_DTYPE) -> NDArray[np.void]:
    """Read a trace CSV back into a structured array of ``dtype`` (the quarter car's
    :data:`TRACE_DTYPE` by default)."""
    loaded = np.genfromtxt(Path(path), delimiter=",", names=True, dtype=None, encoding="ascii")
    # A trace of one row (a run stopped at its first tick) loads as a 0-d array.
    loaded = np.atleast_1d(loaded)
    result = np.empty(loaded.shape, dtype=dtype)
    for name in dtype.names or ():
        result[name] = loaded[name]
    return result
