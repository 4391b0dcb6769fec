"""Figures of braking runs in the manner of the paper's Figs 10–13, drawn with matplotlib (Agg).

Each figure shows one quantity against time for one or more runs (one line per run, e.g. per
surface, as the paper overlays its four surfaces): wheel slip (Fig. 10), stopping distance
(Fig. 11), vehicle and wheel speed (Fig. 12), brake torque (Fig. 13); plus an overview with all
four panels. Input is the bench's trace layout (``abs_plant.trace.TRACE_DTYPE`` field names);
columns may hold NaN where they were not sampled — a trace decoded from a bus log carries the
plant's truth only every 10 ms — and only the finite samples are drawn.

The Agg backend is selected before pyplot is imported, so plotting works without a display (CI,
the sandbox) and never opens a window.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from numpy.typing import NDArray

from abs_bench.errors import BenchError
from abs_bench.reports.figure_files import FIGURE_FILES
from abs_bench.reports.metrics import TARGET_SLIP
from abs_plant.output_paths import replacing_path

_DPI = 110


def _finite(
    trace: NDArray[np.void], column: str
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Time and values of ``column`` where both are finite."""
    if trace.dtype.names is None or column not in trace.dtype.names:
        raise BenchError(f'Expected a trace with a column "{column}", but it has none.')
    t = np.asarray(trace["t_s"], dtype=np.float64)
    y = np.asarray(trace[column], dtype=np.float64)
    keep = np.isfinite(t) & np.isfinite(y)
    return t[keep], y[keep]


def _colours(count: int) -> list[tuple[float, float, float, float]]:
    cmap = plt.get_cmap("tab10")
    return [cmap(i % 10) for i in range(count)]


def _draw_slip(ax: Axes, runs: Mapping[str, NDArray[np.void]], target_slip: float) -> None:
    for (label, trace), colour in zip(runs.items(), _colours(len(runs)), strict=True):
        ax.plot(*_finite(trace, "slip"), color=colour, lw=1.0, label=label)
    ax.axhline(target_slip, color="0.3", ls=":", lw=0.8, label=f"target λ_d = {target_slip:g}")
    ax.set_ylabel("wheel slip λ [1]")
    ax.set_title("Wheel slip")


def _draw_distance(ax: Axes, runs: Mapping[str, NDArray[np.void]]) -> None:
    for (label, trace), colour in zip(runs.items(), _colours(len(runs)), strict=True):
        ax.plot(*_finite(trace, "distance_m"), color=colour, lw=1.0, label=label)
    ax.set_ylabel("distance [m]")
    ax.set_title("Stopping distance")


def _draw_speed(ax: Axes, runs: Mapping[str, NDArray[np.void]]) -> None:
    single = len(runs) == 1
    for (label, trace), colour in zip(runs.items(), _colours(len(runs)), strict=True):
        vehicle_label = "vehicle speed v" if single else f"{label}: vehicle"
        wheel_label = "wheel speed r·ω" if single else f"{label}: wheel"
        ax.plot(*_finite(trace, "vehicle_speed_m_s"), color=colour, lw=1.0, label=vehicle_label)
        ax.plot(*_finite(trace, "wheel_speed_m_s"), color=colour, lw=0.8, ls="--",
                label=wheel_label)
    ax.set_ylabel("speed [m/s]")
    ax.set_title("Vehicle (solid) and wheel (dashed) speed")


def _draw_torque(ax: Axes, runs: Mapping[str, NDArray[np.void]]) -> None:
    single = len(runs) == 1
    for (label, trace), colour in zip(runs.items(), _colours(len(runs)), strict=True):
        ax.plot(*_finite(trace, "applied_torque_nm"), color=colour, lw=1.0,
                label="applied" if single else label)
        if single:
            # The command shows what the ECU asked; the applied torque lags it through (10).
            ax.plot(*_finite(trace, "torque_cmd_nm"), color="0.5", lw=0.6, alpha=0.8,
                    label="commanded")
    ax.set_ylabel("brake torque [N·m]")
    ax.set_title("Brake torque")


def _finish(ax: Axes) -> None:
    ax.set_xlabel("time [s]")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7, loc="best")


def save_figure(fig: Figure, path: Path, **options: Any) -> Path:
    """Write ``fig`` to ``path`` whole or not at all (:func:`abs_plant.output_paths.replacing_path`:
    a link at ``path`` is replaced, not followed), then close it."""
    try:
        with replacing_path(path) as partial:
            fig.savefig(partial, **options)
    finally:
        plt.close(fig)
    return path


def _save(fig: Figure, path: Path) -> Path:
    fig.tight_layout()
    return save_figure(fig, path, dpi=_DPI)


def write_run_figures(
    runs: Mapping[str, NDArray[np.void]],
    directory: str | Path,
    *,
    title: str = "",
    target_slip: float = TARGET_SLIP,
    figures: Sequence[str] = tuple(FIGURE_FILES),
) -> dict[str, Path]:
    """Write the run figures as PNG files into ``directory``.

    Parameters
    ----------
    runs : mapping of label -> trace
        One or more traces (``TRACE_DTYPE`` columns ``t_s``, ``slip``, ``distance_m``,
        ``vehicle_speed_m_s``, ``wheel_speed_m_s``, ``applied_torque_nm``, ``torque_cmd_nm``).
    directory : path
        Created if missing.
    title : str
        Figure super-title (e.g. the scenario and controller).
    target_slip : float within (0, 1) [1]
        Drawn as a dotted line on the slip figure.
    figures : sequence of str
        Which of :data:`FIGURE_FILES` to write.

    Returns
    -------
    dict of figure name -> path
    """
    if not runs:
        raise BenchError("Expected at least one run to plot, but got none.")
    unknown = [name for name in figures if name not in FIGURE_FILES]
    if unknown:
        raise BenchError(f"Expected figures among {', '.join(FIGURE_FILES)}, but got {unknown}.")
    out = Path(directory)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    drawers = {
        "slip": lambda ax: _draw_slip(ax, runs, target_slip),
        "distance": lambda ax: _draw_distance(ax, runs),
        "speed": lambda ax: _draw_speed(ax, runs),
        "torque": lambda ax: _draw_torque(ax, runs),
    }
    for name in figures:
        if name == "overview":
            fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
            for ax, key in zip(axes.flat, ("slip", "speed", "torque", "distance"), strict=True):
                drawers[key](ax)
                _finish(ax)
        else:
            fig, ax = plt.subplots(figsize=(7, 4.2))
            drawers[name](ax)
            _finish(ax)
        if title:
            fig.suptitle(title, fontsize=10)
        written[name] = _save(fig, out / FIGURE_FILES[name])
    return written


def write_bar_figure(
    values: Mapping[str, Mapping[str, float | None]],
    path: str | Path,
    *,
    ylabel: str,
    title: str = "",
    threshold: float | None = None,
    threshold_label: str = "",
) -> Path:
    """A grouped bar chart: one group per outer key (e.g. surface), one bar per inner key.

    Parameters
    ----------
    values : mapping of group -> (mapping of series -> value or None)
        None draws no bar (e.g. a figure that does not exist for that run).
    path : path
    ylabel, title : str
    threshold : float, optional
        Drawn as a dashed horizontal line (e.g. ECE R13's ε = 0.75).
    """
    groups = list(values)
    series: list[str] = []
    for group in groups:
        series.extend(s for s in values[group] if s not in series)
    if not groups or not series:
        raise BenchError("Expected values to plot, but got none.")
    fig, ax = plt.subplots(figsize=(max(7.0, 1.6 * len(groups) * len(series) / 3), 4.5))
    width = 0.8 / len(series)
    x = np.arange(len(groups))
    for i, (name, colour) in enumerate(zip(series, _colours(len(series)), strict=True)):
        heights = [values[g].get(name) for g in groups]
        ax.bar(x + (i - (len(series) - 1) / 2) * width,
               [np.nan if h is None else h for h in heights], width, label=name, color=colour)
    if threshold is not None:
        ax.axhline(threshold, color="k", ls="--", lw=0.9, label=threshold_label or None)
    ax.set_xticks(x, groups)
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.grid(True, axis="y", lw=0.3)
    # Below the axes: inside, the legend would hide bars of whichever group it lands on.
    ax.legend(fontsize=7, ncol=min(4, len(series) + 1), loc="upper center",
              bbox_to_anchor=(0.5, -0.08), frameon=False)
    return _save(fig, Path(path))
