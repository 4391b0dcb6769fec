"""Heatmaps of a campaign: one metric over surface × initial speed, one panel per controller.

Drawn with matplotlib's Agg backend (no display needed). Each cell holds the aggregate the
report asks for (the mean over the campaign's other axes: seeds, pedals, ticks, cores …) and is
labelled with its value; a cell with no run is blank.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.colors import Normalize, TwoSlopeNorm

from abs_bench.reports.plots import save_figure

_DPI = 110
_PANELS_PER_ROW = 3


@dataclass(frozen=True)
class Grid:
    """One metric over surface (rows) × speed (columns), per controller.

    Attributes
    ----------
    surfaces : sequence of str
        Row labels.
    speeds : sequence of str
        Column labels (a speed, or a band of speeds when a campaign sampled many).
    values : mapping of str to 2-D array
        Controller label → values, NaN where no run fell.
    """

    surfaces: Sequence[str]
    speeds: Sequence[str]
    values: Mapping[str, np.ndarray]


def draw_heatmap(grid: Grid, path: Path, *, title: str, colour_label: str, digits: int,
                 centre: float | None = None, reverse: bool = False) -> Path:
    """Write ``grid`` as one PNG with a panel per controller.

    Parameters
    ----------
    grid : Grid
    path : Path
        The PNG to write.
    title : str
    colour_label : str
        The colour bar's label (the metric and its unit).
    digits : int
        Decimals of the cell labels.
    centre : float, optional
        A value the colours diverge around (ε's threshold); else a plain scale.
    reverse : bool
        Dark for high values (a ratio where higher is worse) rather than for low.
    """
    labels = list(grid.values)
    finite = np.concatenate([v[np.isfinite(v)] for v in grid.values.values()] or [np.zeros(0)])
    low = float(finite.min()) if finite.size else 0.0
    high = float(finite.max()) if finite.size else 1.0
    if centre is not None:
        span = max(abs(high - centre), abs(centre - low), 1e-9)
        norm: Normalize = TwoSlopeNorm(vcenter=centre, vmin=centre - span, vmax=centre + span)
        cmap = plt.get_cmap("RdYlGn")
    else:
        norm = Normalize(vmin=low, vmax=high if high > low else low + 1e-9)
        cmap = plt.get_cmap("magma_r" if reverse else "magma")
    columns = min(_PANELS_PER_ROW, len(labels))
    rows = math.ceil(len(labels) / columns)
    width = 2.5 + columns * (0.4 + 0.7 * len(grid.speeds))
    height = 1.0 + rows * (0.8 + 0.45 * len(grid.surfaces))
    # One set of surface labels, on the left; constrained layout keeps titles off the panels
    # above.
    fig, axes = plt.subplots(rows, columns, figsize=(width, height), squeeze=False,
                             sharey=True, layout="constrained")
    image = None
    for index, label in enumerate(labels):
        ax = axes[index // columns][index % columns]
        values = grid.values[label]
        image = ax.imshow(np.ma.masked_invalid(values), cmap=cmap, norm=norm, aspect="auto")
        ax.set_title(label, fontsize=9)
        ax.set_xticks(range(len(grid.speeds)), grid.speeds, fontsize=8)
        ax.set_yticks(range(len(grid.surfaces)), grid.surfaces, fontsize=8)
        ax.tick_params(axis="y", labelleft=index % columns == 0)
        ax.set_xlabel("initial speed [m/s]", fontsize=8)
        for (i, j), value in np.ndenumerate(values):
            if math.isfinite(value):
                # White on magma's dark end (low values; high ones with reverse), else black.
                shade = float(norm(value))
                dark = centre is None and (shade > 0.6 if reverse else shade < 0.4)
                ax.text(j, i, f"{value:.{digits}f}", ha="center", va="center", fontsize=7,
                        color="white" if dark else "black")
    for index in range(len(labels), rows * columns):
        axes[index // columns][index % columns].set_visible(False)
    if image is not None:
        fig.colorbar(image, ax=axes.ravel().tolist(), label=colour_label, shrink=0.9)
    fig.suptitle(title, fontsize=10)
    return save_figure(fig, path, dpi=_DPI, bbox_inches="tight")
