"""The file names of the quarter car's run figures (:mod:`abs_bench.reports.plots`).

Apart from the drawing, so that what only needs the names (a run clearing its directory,
``decode`` naming its artefacts) does not import matplotlib.
"""

from __future__ import annotations

from collections.abc import Mapping

#: The file names written by :func:`abs_bench.reports.plots.write_run_figures`, by figure.
FIGURE_FILES: Mapping[str, str] = {
    "slip": "slip.png",
    "distance": "distance.png",
    "speed": "speed.png",
    "torque": "torque.png",
    "overview": "overview.png",
}
