"""Per-tick record of a run: a numpy structured array, written as CSV (or .npy, or .npz).

Row k holds the truth and the sensor values at tick k (t_k = k·control_tick_s), the pedal demand
at t_k and the command the plant then held over [t_k, t_k+1). The last row is the final state,
with no command after it (``torque_cmd_nm`` = NaN). CSV floats are written with ``repr``, the
shortest string that reads back to the same double. A file is therefore byte-identical for the
same scenario and loads bit-exactly with ``numpy.genfromtxt(path, delimiter=",", names=True)``
or ``pandas.read_csv(path)``.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from numpy.typing import NDArray

from abs_plant.output_paths import replacing_file, replacing_path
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

#: Rows a trace is written and processed in: what a recorder holds before it writes them out,
#: and the step of every pass over a trace (CSV, .npy, the ECU's view), so memory stays bounded
#: whatever the run's length.
CHUNK_ROWS = 1 << 14


class TraceRecorder:
    """Collects one row per tick of any vehicle's trace, in bounded memory.

    Appending is cheap (a tuple). Every :data:`CHUNK_ROWS` rows become one numpy chunk; a
    trace that outgrows one chunk is written to a scratch file as it grows (unlinked at once,
    so nothing stays behind), and :meth:`to_array` maps that file rather than loading it.

    Parameters
    ----------
    dtype : numpy dtype, optional
        The trace's columns (the vehicle's :attr:`~abs_plant.vehicle.VehicleEntry.trace_dtype`;
        the quarter car's :data:`TRACE_DTYPE` by default).

    Attributes
    ----------
    on_chunk : callable, optional
        Sees every chunk, in order and once, before it is kept, and may fill columns of it (the
        bench fills the ECU's view so).
    """

    def __init__(self, dtype: np.dtype[Any] = TRACE_DTYPE, chunk_rows: int = CHUNK_ROWS) -> None:
        self.dtype = dtype
        self.on_chunk: Callable[[NDArray[np.void]], None] | None = None
        self._chunk_rows = chunk_rows
        self._rows: list[tuple[Any, ...]] = []
        self._held: NDArray[np.void] | None = None  # the first chunk, while there is one
        self._spill: BinaryIO | None = None
        self._spilled = 0

    def __len__(self) -> int:
        held = 0 if self._held is None else len(self._held)
        return self._spilled + held + len(self._rows)

    def record(self, row: tuple[Any, ...]) -> None:
        """Append one row (the vehicle's :attr:`~abs_plant.vehicle.VehicleEntry.trace_row`)."""
        self._rows.append(row)
        if len(self._rows) >= self._chunk_rows:
            self._keep(np.array(self._rows, dtype=self.dtype))
            self._rows.clear()

    def extend(self, rows: NDArray[np.void]) -> None:
        """Append a block of rows of :attr:`dtype` (copied)."""
        if self._rows:
            self._keep(np.array(self._rows, dtype=self.dtype))
            self._rows.clear()
        self._keep(np.array(rows, dtype=self.dtype))

    def _keep(self, chunk: NDArray[np.void]) -> None:
        if self.on_chunk is not None:
            self.on_chunk(chunk)
        if self._spill is None and self._held is None:
            self._held = chunk
            return
        if self._spill is None:
            # Open as long as the recorder (and a map of it) lives; unlinked already.
            self._spill = tempfile.TemporaryFile(prefix="abs-trace-")  # noqa: SIM115
            self._write(self._held)
            self._held = None
        self._write(chunk)

    def _write(self, chunk: NDArray[np.void] | None) -> None:
        assert self._spill is not None and chunk is not None
        self._spill.write(chunk.tobytes())
        self._spilled += len(chunk)

    def to_array(self) -> NDArray[np.void]:
        """Every row so far as a structured array of :attr:`dtype` (a read-write map of the
        scratch file when the trace outgrew one chunk)."""
        if self._rows:
            self._keep(np.array(self._rows, dtype=self.dtype))
            self._rows.clear()
        if self._spill is None:
            return np.empty(0, self.dtype) if self._held is None else self._held
        self._spill.flush()
        trace: NDArray[np.void] = np.memmap(self._spill, dtype=self.dtype, mode="r+",
                                            shape=(self._spilled,))
        return trace


def chunks(trace: NDArray[np.void]) -> Iterator[NDArray[np.void]]:
    """``trace`` in consecutive views of :data:`CHUNK_ROWS` rows."""
    for start in range(0, len(trace), CHUNK_ROWS):
        yield trace[start:start + CHUNK_ROWS]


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
    """Write ``trace`` as CSV with a header line of column names (deterministic bytes), chunk by
    chunk."""
    names = trace.dtype.names or ()
    with replacing_file(path, "w", encoding="ascii", newline="") as out:
        out.write(",".join(names) + "\n")
        for chunk in chunks(trace):
            # tolist() yields Python ints and floats, whose repr is exact and
            # platform-independent.
            out.writelines(",".join(map(repr, row)) + "\n" for row in chunk.tolist())


def write_trace_npy(trace: NDArray[np.void], path: str | Path) -> None:
    """Write ``trace`` as one ``.npy`` structured array (exact, typed), chunk by chunk."""
    header = {"descr": np.lib.format.dtype_to_descr(trace.dtype), "fortran_order": False,
              "shape": (len(trace),)}
    with replacing_file(path, "wb") as out:
        np.lib.format.write_array_header_2_0(out, header)
        for chunk in chunks(trace):
            out.write(np.ascontiguousarray(chunk).tobytes())


def read_trace_npy(path: str | Path, dtype: np.dtype[Any] = TRACE_DTYPE) -> NDArray[np.void]:
    """A trace written by :func:`write_trace_npy`, mapped (not loaded) read-write.

    Raises
    ------
    OSError
        Not readable, or not a trace of ``dtype``'s columns.
    """
    try:
        trace: NDArray[np.void] = np.load(Path(path), mmap_mode="r+", allow_pickle=False)
    except ValueError as err:
        raise OSError(f"Expected a trace in {path}, but: {err}") from err
    if trace.dtype != dtype:
        raise OSError(f"Expected a trace with the columns {', '.join(dtype.names or ())} in "
                      f"{path}, but it has {', '.join(trace.dtype.names or ())}")
    return trace


def write_trace_npz(trace: NDArray[np.void], path: str | Path) -> None:
    """Write ``trace`` as a compressed ``.npz`` with one array per column."""
    names = trace.dtype.names or ()
    columns: dict[str, Any] = {name: trace[name] for name in names}
    with replacing_path(path) as partial:
        np.savez_compressed(partial, **columns)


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
