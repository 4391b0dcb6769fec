"""What the bench reports about a run: the plant's summary completed with the metrics, as tables.

``summary.json`` is the plant's summary (:func:`abs_plant.summary.summarize`, the plant issue's
keys) plus the keys of :class:`abs_bench.reports.metrics.RunMetrics` and ``deadline_misses``. Where
a key exists in both (``steady_slip``), the definitions agree: the mean over the last 20 % of the
ticks. The terminal tables are plain text, so they survive logs and CI output.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_bench.reports.figure_files import FIGURE_FILES
from abs_bench.reports.metrics import (
    ADHESION_THRESHOLD,
    TARGET_SLIP,
    peak_friction_per_sample,
    run_metrics,
)
from abs_bench.reports.vehicles import VehicleReport
from abs_bench.runs.ecu_status import fault_cell
from abs_plant.output_paths import write_text_replacing
from abs_plant.road import SurfaceProfile
from abs_plant.tyre import surface_by_name


def segment_peaks(road: SurfaceProfile) -> list[float]:
    """k_M of each segment of a surface profile (peak μ of its surface)."""
    return [surface.peak_friction for _, surface in road.segments]


def complete_summary(
    summary: Mapping[str, Any],
    trace: NDArray[np.void],
    peaks_by_segment: Sequence[float],
    *,
    target_slip: float = TARGET_SLIP,
) -> dict[str, Any]:
    """The plant's summary with the bench's metrics added (see the module docstring).

    Parameters
    ----------
    summary : mapping
        The plant's summary (or :func:`abs_bench.logs.buslog.decoded_summary` for a log).
    trace : structured array of TRACE_DTYPE
    peaks_by_segment : sequence of float [1]
        k_M of each surface-profile segment, indexed by the trace's ``surface_index``.
    target_slip : float within (0, 1) [1]
    """
    k_m = peak_friction_per_sample(trace["surface_index"], peaks_by_segment)
    metrics = run_metrics(trace["t_s"], trace["slip"], trace["friction"], k_m,
                          target_slip=target_slip)
    result = dict(summary)
    result.update(metrics.to_mapping())
    # Over the bus in real time the plant counts deadline misses; lockstep and in-process runs
    # wait for every command, so they have none by construction.
    result.setdefault("deadline_misses", 0)
    return result


def peaks_for_surface_names(names: Sequence[str]) -> list[float]:
    """k_M for surface registry names (an unknown name gives NaN: no figure, not a guess)."""
    peaks = []
    for name in names:
        try:
            peaks.append(surface_by_name(name).peak_friction)
        except ValueError:
            peaks.append(math.nan)
    return peaks


def write_json(data: Mapping[str, Any], path: str | Path) -> Path:
    """Sorted, indented JSON with NaN written as null (strict JSON readers reject NaN)."""
    def clean(value: Any) -> Any:
        if isinstance(value, float) and not math.isfinite(value):
            return None
        if isinstance(value, Mapping):
            return {str(k): clean(v) for k, v in value.items()}
        if isinstance(value, list | tuple):
            return [clean(v) for v in value]
        if isinstance(value, np.generic):
            return clean(value.item())
        return value

    return write_text_replacing(path, json.dumps(clean(data), indent=2, sort_keys=True) + "\n")


def fmt(value: Any, digits: int = 3) -> str:
    """A table cell: numbers to ``digits`` decimals, None as an en dash."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return f"{value:.{digits}f}"
    return str(value)


def text_table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A plain-text table with right-aligned columns (the first column left-aligned)."""
    widths = [len(h) for h in headers]
    for row in rows:
        widths = [max(w, len(cell)) for w, cell in zip(widths, row, strict=True)]

    def line(cells: Sequence[str]) -> str:
        parts = [
            cell.ljust(width) if i == 0 else cell.rjust(width)
            for i, (cell, width) in enumerate(zip(cells, widths, strict=True))
        ]
        return "  ".join(parts).rstrip()

    rule = "  ".join("-" * w for w in widths)
    return "\n".join([line(headers), rule, *(line(row) for row in rows)])


def md_cell(text: str) -> str:
    """``text`` as one cell of a Markdown table: its pipes escaped (r13's gradients are
    "front|rear", a MISRA reason or a check's detail may hold one)."""
    return text.replace("|", "\\|")


def markdown_table(
    headers: Sequence[str], rows: Sequence[Sequence[str]], align: str | None = None
) -> str:
    """The same table as GitHub-flavoured Markdown.

    Parameters
    ----------
    align : str, optional
        One letter per column, ``l`` or ``r``; default: the first left, the rest right.
    """
    letters = align or "l" + "r" * (len(headers) - 1)
    head = "| " + " | ".join(headers) + " |"
    rule = "|" + "|".join("---" if a == "l" else "---:" for a in letters) + "|"
    return "\n".join([head, rule, *("| " + " | ".join(row) + " |" for row in rows)])


RUN_TABLE_HEADERS = (
    "run", "distance m", "stop s", "v_end m/s", "steady λ", "rise s", "settle s",
    "overshoot %", f"ε (≥{ADHESION_THRESHOLD:g})", "steady T N·m", "misses", "ECU fault",
    "valid",
)


def run_validity(summary: Mapping[str, Any]) -> str:
    """``yes``, or why the run's numbers do not stand: a broken contract, a lost bus, or (for a
    decoded log) a damaged log."""
    if summary.get("log_intact") is False:
        return "LOG DAMAGED"
    if summary.get("end_reason") == "bus_lost":
        return "BUS LOST"
    contract = summary.get("contract")
    if isinstance(contract, Mapping) and not contract.get("met", True):
        if summary.get("faults"):
            return "FAULTED"  # the faults injected broke the exchange, as they were asked to
        return "NO: " + ("real time" if contract.get("mode") == "realtime" else "lockstep")
    return "yes"


#: Marks a settling time that a 5 % narrower or wider band moves by more than 10 %.
SENSITIVE_MARK = "*"
_SENSITIVE_NOTE = (
    f"{SENSITIVE_MARK} settling time sensitive: the slip lingers at the ±2 % band's edge, and a "
    "band 5 % narrower or wider moves it by more than 10 % (settling_time_tight_s / "
    "settling_time_loose_s in summary.json)"
)


def run_table(headers: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """:func:`text_table` of run rows, with a note under it when a settling time is marked."""
    table = text_table(headers, rows)
    settle = list(headers).index("settle s") if "settle s" in headers else None
    if settle is not None and any(row[settle].endswith(SENSITIVE_MARK) for row in rows):
        table += "\n" + _SENSITIVE_NOTE
    return table


def run_table_row(label: str, summary: Mapping[str, Any]) -> list[str]:
    """One row of the terminal summary table of ``abs-bench run``."""
    epsilon = summary.get("adhesion_utilisation")
    eps_cell = "–" if epsilon is None else (
        f"{epsilon:.3f} {'ok' if epsilon >= ADHESION_THRESHOLD else 'LOW'}"
    )
    # Ticks that had no command of their own: in real time the plant counts each such tick both
    # as a missed command and as a deadline miss, so the two are one count, not two.
    misses = max(summary.get("missed_commands") or 0, summary.get("deadline_misses") or 0)
    return [
        label,
        fmt(summary.get("stopping_distance_m"), 2),
        fmt(summary.get("stop_time_s"), 3),
        fmt(summary.get("final_vehicle_speed_m_s"), 2),
        fmt(summary.get("steady_slip"), 4),
        fmt(summary.get("rise_time_s"), 3),
        fmt(summary.get("settling_time_s"), 3) + (
            SENSITIVE_MARK if summary.get("settling_time_sensitive") else ""),
        fmt(summary.get("overshoot_pct"), 1),
        eps_cell,
        fmt(summary.get("steady_torque_nm"), 1),
        str(misses),
        fault_cell(summary) if "ecu_first_fault" in summary else "–",
        run_validity(summary),
    ]


def _complete(summary: Mapping[str, Any], trace: NDArray[np.void], scenario: Any) -> dict[str, Any]:
    return complete_summary(summary, trace, segment_peaks(scenario.road))


def _figures(label: str, trace: NDArray[np.void], directory: Path, title: str,
             _scenario: Any) -> None:
    _overview({label: trace}, directory, title)


def _overview(traces: Mapping[str, NDArray[np.void]], directory: Path, title: str) -> None:
    from abs_bench.reports.plots import write_run_figures  # matplotlib only when drawing

    write_run_figures(traces, directory, title=title)


#: The quarter car's report (:mod:`abs_bench.reports.vehicles`).
REPORT = VehicleReport(complete_summary=_complete, table_headers=RUN_TABLE_HEADERS,
                       table_row=run_table_row, write_figures=_figures,
                       figure_files=tuple(FIGURE_FILES.values()), write_overview=_overview)
