"""The hydraulic modulator's figures of a set of runs, as a table a braking engineer reads.

Every figure is the one the plant measured and put in the run's summary (``hydraulics``,
:mod:`abs_plant.hydraulic_run_figures`); the table only lays them out, one row per run, beside
the literature's bands (build and dump gradients 1000–2000 bar/s, ABS cycles 4–10 Hz) and the
stop's distance against the μ_peak bound. Runs without a modulator have no row.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from abs_bench.reports.results import run_table

#: The literature's bands the issue quotes (build/dump gradient, ABS cycle frequency).
GRADIENT_BAND_BAR_S = (1000.0, 2000.0)
CYCLE_BAND_HZ = (4.0, 10.0)

HEADERS = ("run", "distance m", "/bound", "build bar/s F|R", "first build F|R",
           "dump bar/s F|R", "cycles Hz FL FR RL RR", "switchings", "pump duty",
           "pedal cm³ (pushback)")


def _pair(values: Mapping[str, float]) -> str:
    return f"{values['FL']:.0f}|{values['RL']:.0f}"


def hydraulic_row(label: str, summary: Mapping[str, Any]) -> list[str] | None:
    """One run's row, None if it ran without the modulator."""
    h = summary.get("hydraulics")
    if not h:
        return None
    ratio = summary.get("distance_over_bound")
    bound = "" if ratio is None else f"{ratio:.3f}"
    cycles = " ".join(f"{h['cycle_hz'][c]:.1f}" for c in ("FL", "FR", "RL", "RR"))
    return [label, f"{summary.get('stopping_distance_m', float('nan')):.2f}", bound,
            _pair(h["build_bar_s"]), _pair(h["first_build_bar_s"]), _pair(h["dump_bar_s"]),
            cycles, str(h["valve_switchings_total"]), f"{h['pump_duty']:.2f}",
            f"{h['pedal_feedback_cm3']:.1f} ({h['pedal_pushback_cm3']:.1f})"]


def hydraulic_rows(summaries: Mapping[str, Mapping[str, Any]]) -> list[list[str]]:
    """The rows of the runs that had the modulator, by label."""
    return [row for label, summary in summaries.items()
            if (row := hydraulic_row(label, summary)) is not None]


def hydraulic_table(summaries: Mapping[str, Mapping[str, Any]]) -> str | None:
    """The table of the runs that had the modulator (None if none had), with the bands."""
    rows = hydraulic_rows(summaries)
    if not rows:
        return None
    lo, hi = GRADIENT_BAND_BAR_S
    flo, fhi = CYCLE_BAND_HZ
    return (f"hydraulic modulator (mean gradients between pressure turning points, F = FL, "
            f"R = RL; literature: {lo:.0f}–{hi:.0f} bar/s, ABS cycles {flo:g}–{fhi:g} Hz)\n"
            + run_table(HEADERS, rows))
