"""``abs-bench sweep report DATASET``: DuckDB over the campaigns' Parquet, into Markdown and PNGs.

Every figure in the report is a query over the dataset (one row per run,
:data:`abs_bench.campaigns.dataset.LATEST_ROWS_SQL`). A campaign run again after the code
changed holds rows of several code identities (firmware hash, source hash, commit); the report
takes the newest identity of each campaign and says how many rows of older ones it left out.

Per campaign:

* what ran: runs, failed runs and why, the axes' values;
* **stopping distance over the constant-slip bound** (:mod:`abs_bench.campaigns.bounds`: the
  point mass held at λ_d on each surface, as ``abs-bench paper`` draws it), by surface ×
  initial speed × controller, the mean over the other axes: a heatmap and its table;
* **adhesion utilisation ε** (ECE R13's measure) against its 0.75 threshold, the same way, and
  the runs below it;
* the **worst cases** — the highest distance ratios, the lowest ε — each with the
  ``abs-bench run`` command that makes it again alone (:mod:`abs_bench.campaigns.commands`);
* the measured cost of a run per firmware core (one CPU core's runs per second);
* for the runs of another vehicle than the quarter car (the four-wheel car: the campaign's
  vehicle axis), ``abs-bench robustness``'s verdict on each run instead of the quarter car's
  yardsticks: passed or not and why, the distance over the bound on that road.

A run's figures stand when it kept its contract, or when it ran with faults: as with
``abs-bench run --fault``, a faulted run's contract shows what the faults did to the exchange
and does not fail the run (:data:`_STANDS`). A run that broke its contract without faults is
counted and left out.
"""

from __future__ import annotations

import json
import math
import re
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import duckdb
import numpy as np

from abs_bench.campaigns import CampaignError
from abs_bench.campaigns.commands import reproduce_command
from abs_bench.campaigns.dataset import PARTITION, latest_rows_sql, require_dataset
from abs_bench.campaigns.heatmaps import Grid, draw_heatmap
from abs_bench.reports.metrics import ADHESION_THRESHOLD, TARGET_SLIP
from abs_bench.reports.results import fmt, markdown_table, md_cell
from abs_bench.runs.controllers import default_slip_target
from abs_dbc.vehicles import DEFAULT_VEHICLE
from abs_plant.errors import OutputPathError
from abs_plant.output_paths import partial_names, write_text_replacing
from abs_plant.scenario import Scenario
from abs_plant.tyre import SURFACES

REPORT_NAME = "report.md"
#: More distinct speeds than this are shown as bands.
_MAX_SPEED_COLUMNS = 12
_SPEED_BANDS = 8
#: The identity of the code a row was made with.
_CODE = "firmware_hash || '/' || source_hash || '/' || project_commit"
#: The rows whose figures stand (module docstring); ``faults`` is the schedule, JSON text.
_STANDS = "(contract_met OR faults <> '[]')"


@dataclass(frozen=True)
class ReportOutcome:
    """What the report wrote."""

    path: Path
    figures: list[Path]
    campaigns: list[str]


def write_report(root: Path, out_dir: Path, *, campaign: str | None = None, worst: int = 10,
                 all_code: bool = False) -> ReportOutcome:
    """Query the dataset at ``root`` and write ``out_dir/report.md`` with its heatmaps.

    Parameters
    ----------
    root : Path
        The dataset (``abs-bench sweep --out``).
    out_dir : Path
        Receives ``report.md``, the PNGs and the scenario files of worst cases that need one.
    campaign : str, optional
        Only this campaign (default: every campaign in the dataset).
    worst : int >= 0
        Worst cases listed per measure.
    all_code : bool
        Keep the rows of every code identity, not only each campaign's newest.

    Raises
    ------
    CampaignError
        No dataset there, or it cannot be read or written.
    """
    require_dataset(root, campaign)
    resolved = out_dir.resolve()
    if resolved == root.resolve() or (resolved.parent == root.resolve()
                                       and resolved.name.startswith(f"{PARTITION}=")):
        raise CampaignError(f"Expected the report's --out to be a directory other than the "
                            f"dataset's own or a campaign's partition, but got {str(out_dir)!r} "
                            f"(default: {str(root / 'report')!r}).")
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        _clear_earlier_report(out_dir)
    except OSError as err:
        raise CampaignError(f"Expected to make the report directory {str(out_dir)!r} and clear "
                            f"an earlier report there, but cannot: {err.strerror or err}"
                            ) from err
    with tempfile.TemporaryDirectory(prefix=".report-db-", dir=out_dir) as scratch:
        return _query_and_write(root, out_dir, Path(scratch), campaign=campaign, worst=worst,
                                all_code=all_code)


#: What DuckDB may hold in memory while the report reads the dataset; beyond it, it spills to
#: its database file and temporary directory (a campaign of millions of rows fits any machine).
MEMORY_LIMIT = "512MB"


def _query_and_write(root: Path, out_dir: Path, scratch: Path, *, campaign: str | None,
                     worst: int, all_code: bool) -> ReportOutcome:
    # On disk, with a memory limit: the tables below are as large as the dataset.
    database = scratch / "report.duckdb"
    try:
        con = duckdb.connect(str(database))
    except duckdb.IOException as err:  # the disk full, a file size limit
        raise OutputPathError(f"Cannot write {str(database)!r}: {err}") from err
    try:
        con.execute(f"SET memory_limit = '{MEMORY_LIMIT}'")
        spill = str(scratch / "spill").replace("'", "''")
        con.execute(f"SET temp_directory = '{spill}'")
        con.execute("SET preserve_insertion_order = false")
        # Read the Parquet files once into tables: every query below runs on them.
        con.execute(f"CREATE TABLE latest AS SELECT *, {_CODE} AS code_identity FROM "
                    f"({latest_rows_sql(root, campaign)})")
        if all_code:
            con.execute("CREATE TABLE runs AS SELECT * FROM latest")
        else:
            con.execute("""
                CREATE TABLE runs AS SELECT latest.* FROM latest JOIN (
                    SELECT campaign, arg_max(code_identity, recorded_at) AS newest FROM latest
                    GROUP BY campaign) newest USING (campaign)
                WHERE latest.code_identity = newest.newest""")
        return _write(con, root, out_dir, worst=worst, all_code=all_code)
    except duckdb.IOException as err:  # its database or spill files cannot grow
        raise OutputPathError(f"Cannot write {str(scratch)!r}: {err}") from err
    except duckdb.Error as err:
        raise CampaignError(f"Expected the dataset in {str(root)!r} to hold campaign rows, "
                            f"but a query over it failed: {err}") from err
    finally:
        con.close()


#: What a report writes besides report.md: its heatmaps, and the worst cases' scenario files.
_REPORT_GLOBS = ("distance-over-bound-*.png", "adhesion-*.png")
_SCENARIO_DIR = "scenarios"
_RUN_KEY_NAME = re.compile(r"[0-9a-f]{32}\.json\Z")


def _clear_earlier_report(out_dir: Path) -> None:
    """Remove an earlier report's files from ``out_dir`` (only those: what else is there stays),
    so a report of fewer campaigns keeps no figure of a campaign it no longer shows."""
    stale = [out_dir / REPORT_NAME, *out_dir.glob(partial_names(REPORT_NAME))]
    for pattern in _REPORT_GLOBS:
        stale += out_dir.glob(pattern)
        stale += out_dir.glob(partial_names(pattern))
    scenarios = out_dir / _SCENARIO_DIR
    if scenarios.is_dir():
        stale += [p for p in scenarios.iterdir() if _RUN_KEY_NAME.match(p.name)]
    for path in stale:
        path.unlink(missing_ok=True)


def _write(con: duckdb.DuckDBPyConnection, root: Path, out_dir: Path, *, worst: int,
           all_code: bool) -> ReportOutcome:
    columns = {row[0] for row in con.execute("DESCRIBE runs").fetchall()}
    campaigns = [row[0] for row in con.execute(
        "SELECT DISTINCT campaign FROM runs ORDER BY campaign").fetchall()]
    lines = [
        "# Campaign report",
        "",
        f"Dataset `{root}`, written by `abs-bench sweep report` on "
        f"{datetime.now(UTC).strftime('%Y-%m-%d %H:%M UTC')}. Every figure below is a DuckDB "
        "query over the dataset's Parquet files (one row per run).",
        "",
        *_overview(con, all_code),
    ]
    figures: list[Path] = []
    for name in campaigns:
        section, drawn = _campaign_section(con, name, columns, out_dir, worst)
        lines += ["", *section]
        figures += drawn
    path = out_dir / REPORT_NAME
    write_text_replacing(path, "\n".join(lines) + "\n")
    return ReportOutcome(path, figures, campaigns)


def _overview(con: duckdb.DuckDBPyConnection, all_code: bool) -> list[str]:
    rows = con.execute("""
        SELECT campaign, count(*), count(*) FILTER (WHERE status = 'ok'),
               count(*) FILTER (WHERE status = 'failed'),
               any_value(firmware_hash), any_value(project_commit), max(recorded_at)
        FROM runs GROUP BY campaign ORDER BY campaign""").fetchall()
    left_out = dict(con.execute("""
        SELECT campaign, count(*) FROM latest
        WHERE code_identity NOT IN (SELECT code_identity FROM runs r
                                    WHERE r.campaign = latest.campaign)
        GROUP BY campaign""").fetchall()) if not all_code else {}
    table = [[str(c), str(n), str(ok), str(bad), f"`{fw[:12]}`", f"`{commit[:12]}`"
              + ("+dirty" if commit.endswith("+dirty") else ""), str(last)[:19],
              str(left_out.get(c, 0))]
             for c, n, ok, bad, fw, commit, last in rows]
    return [
        "## Campaigns",
        "",
        markdown_table(["campaign", "runs", "ok", "failed", "firmware", "commit",
                        "last row (UTC)", "older code, left out"], table, "lrrrllrr"),
        "",
        "A run's key is its parameters, its seed, the firmware hash (table, calibration, "
        "Python and C core sources), the source hash and the commit; `abs-bench sweep` skips "
        "the keys a campaign has. Rows made by older code are left out of what follows"
        + (" (all kept: --all-code)." if all_code else " (--all-code keeps them)."),
    ]


def _campaign_section(con: duckdb.DuckDBPyConnection, name: str, columns: set[str],
                      out_dir: Path, worst: int) -> tuple[list[str], list[Path]]:
    lines = [f"## Campaign `{name}`", ""]
    axes = _axes(con, name, columns)
    lines += [markdown_table(["axis", "values"], axes, "ll"), ""]
    lines += _failures(con, name)
    figures: list[Path] = []
    if _OTHER_VEHICLE_COLUMN in columns:
        lines += _verdicts(con, name)
        quarter = con.execute(f"SELECT count(*) FROM runs WHERE campaign = ? AND "
                              f"{_OTHER_VEHICLE_COLUMN} IS NULL", [name]).fetchone()
        if not quarter or not quarter[0]:
            return [*lines, *_cost(con, name)], figures
    if "stopping_distance_m" not in columns:
        lines.append("No run of this campaign finished: there is nothing to show.")
        return lines, figures
    if "contract_met" in columns:
        broken = con.execute("SELECT count(*) FROM runs WHERE campaign = ? AND status = 'ok' "
                             f"AND NOT {_STANDS}", [name]).fetchone()
        if broken and broken[0]:
            lines += [f"**{broken[0]} runs broke their contract** (a run without faults "
                      "whose lockstep exchange failed): their figures do not stand, and they "
                      "are left out below.", ""]
    speed_label = _speed_bands(con, name)
    ratio = _grid(con, name, "distance_over_constant_slip", speed_label)
    epsilon = _grid(con, name, "adhesion_utilisation", speed_label)
    slug = "".join(ch if ch.isalnum() or ch in "-_" else "_" for ch in name)
    if ratio.values:
        path = draw_heatmap(
            ratio, out_dir / f"distance-over-bound-{slug}.png",
            title=f"{name}: stopping distance / constant-slip bound (mean)",
            colour_label="distance / bound", digits=3, reverse=True)
        figures.append(path)
        lines += [
            "### Stopping distance over the constant-slip bound",
            "",
            f"The bound is the point mass held at λ_d = {TARGET_SLIP:g} on every surface from "
            "t = 0, with the paper's drag, ended as the run's scenario ends it (stop speed or "
            "end time; a μ-jump road segment by segment): what a perfect tracker of the "
            "target slip achieves. 1.00 is that; above it is distance the controller lost. "
            "Each cell is the mean over the campaign's other axes.",
            "",
            f"![stopping distance over the constant-slip bound]({path.name})",
            "",
            *_grid_table(ratio, 3),
            "",
        ]
    if epsilon.values:
        path = draw_heatmap(
            epsilon, out_dir / f"adhesion-{slug}.png",
            title=f"{name}: adhesion utilisation ε (mean; threshold {ADHESION_THRESHOLD:g})",
            colour_label="ε", digits=3, centre=ADHESION_THRESHOLD)
        figures.append(path)
        label = _controller_group(con, name, "adhesion_utilisation")
        below = con.execute(f"""
            SELECT {label} AS label, count(*) FILTER (WHERE adhesion_utilisation
                   < {ADHESION_THRESHOLD}), count(*), min(adhesion_utilisation)
            FROM runs WHERE campaign = ? AND status = 'ok' AND {_STANDS}
            GROUP BY label ORDER BY label""", [name]).fetchall()
        lines += [
            f"### Adhesion utilisation ε against {ADHESION_THRESHOLD:g}",
            "",
            "ε is the mean friction used over the mean friction the road offered at its peak "
            f"(ECE R13 asks for at least {ADHESION_THRESHOLD:g}); green above the threshold, "
            "red below.",
            "",
            f"![adhesion utilisation]({path.name})",
            "",
            *_grid_table(epsilon, 3),
            "",
            markdown_table(["controller", f"runs with ε < {ADHESION_THRESHOLD:g}", "runs",
                            "lowest ε"],
                           [[str(c), str(n), str(t), fmt(m, 3)] for c, n, t, m in below]),
            "",
        ]
    lines += _worst_cases(con, name, out_dir, worst)
    lines += _cost(con, name)
    return lines, figures


#: A row of another vehicle than the quarter car names it here (the quarter car's rows, made
#: before the vehicle axis, have no such column; in a dataset with both, theirs is null).
_OTHER_VEHICLE_COLUMN = "scenario_vehicle"


def _verdicts(con: duckdb.DuckDBPyConnection, name: str) -> list[str]:
    """``abs-bench robustness``'s verdicts on the campaign's runs of another vehicle."""
    rows = con.execute(f"""
        SELECT {_OTHER_VEHICLE_COLUMN}, scenario_surface, scenario_initial_speed_m_s,
               controller_label, core, robustness_passed, robustness_failed,
               robustness_distance_judged, stopping_distance_m, robustness_bound_m,
               robustness_over_bound, robustness_after_jump_over_bound, run_key
        FROM runs WHERE campaign = ? AND status = 'ok' AND {_OTHER_VEHICLE_COLUMN} IS NOT NULL
        ORDER BY robustness_passed, run_key""", [name]).fetchall()
    if not rows:
        return []
    passed = sum(1 for r in rows if r[5])
    table = [[str(v), f"`{surface}`", fmt(speed, 2), str(label), str(core),
              "yes" if ok else "**no**", fmt(distance, 2), fmt(bound, 2),
              fmt(after if judged == "from the jump" else ratio, 3) + f" ({judged})",
              "; ".join(json.loads(failed or "[]")), f"`{key[:12]}`"]
             for (v, surface, speed, label, core, ok, failed, judged, distance, bound, ratio,
                  after, key) in rows]
    return ["### Verdicts (`abs-bench robustness`'s judge)", "",
            f"**{passed} of {len(rows)}** runs pass: stopped, no lock, the distance within its "
            "bound on that road (from the jump on across a μ-jump; r13's split bar on a "
            "μ-split; not judged where the driver releases the pedal), steering within r13's "
            "bounds.", "",
            markdown_table(["vehicle", "surface", "v0 m/s", "controller", "core", "pass",
                            "distance m", "bound m", "/bound (judged as)", "why not",
                            "run key"], table, "llrllrrrrll"), ""]


def _axes(con: duckdb.DuckDBPyConnection, name: str, columns: set[str]) -> list[list[str]]:
    out = []
    for label, column in (("surface", "scenario_surface"),
                          ("initial speed [m/s]", "scenario_initial_speed_m_s"),
                          ("pedal [N·m@s]", "scenario_pedal"),
                          ("controller", "controller_label"), ("core", "core"),
                          ("bus", "bus_mode"), ("tick [s]", "scenario_control_tick_s"),
                          ("noise seed", "scenario_noise_seed"),
                          ("wheel noise [rad/s]", "scenario_wheel_speed_noise_rad_s"),
                          ("vehicle noise [m/s]", "scenario_vehicle_speed_noise_m_s"),
                          ("end time [s]", "scenario_end_time_s"), ("faults", "faults"),
                          ("slip target", "slip_target")):
        if column not in columns:  # a campaign of another vehicle only
            continue
        values = [row[0] for row in con.execute(
            f"SELECT DISTINCT {column} FROM runs WHERE campaign = ? ORDER BY 1",
            [name]).fetchall()]
        shown = ", ".join(f"`{v}`" for v in values[:8])
        if len(values) > 8:
            shown += f" … ({len(values)} values, {values[0]} to {values[-1]})"
        out.append([label, shown])
    return out


def _failures(con: duckdb.DuckDBPyConnection, name: str) -> list[str]:
    rows = con.execute("""
        SELECT error, count(*), any_value(run_key) FROM runs
        WHERE campaign = ? AND status = 'failed' GROUP BY error ORDER BY 2 DESC, 1""",
                       [name]).fetchall()
    if not rows:
        return ["Every run finished.", ""]
    total = sum(n for _e, n, _k in rows)
    return [f"### Failed runs: {total}", "",
            markdown_table(["reason", "runs", "e.g. run key"],
                           [[md_cell(str(e)), str(n), f"`{k}`"]
                            for e, n, k in rows], "lrl"), ""]


def _speed_bands(con: duckdb.DuckDBPyConnection, name: str) -> str:
    """The SQL expression that labels a run's speed column (a value, or a band)."""
    speeds = [row[0] for row in con.execute(
        "SELECT DISTINCT scenario_initial_speed_m_s FROM runs WHERE campaign = ? "
        "AND status = 'ok' ORDER BY 1", [name]).fetchall()]
    if len(speeds) <= _MAX_SPEED_COLUMNS:
        return "printf('%g', scenario_initial_speed_m_s)"
    low, high = float(speeds[0]), float(speeds[-1])
    width = (high - low) / _SPEED_BANDS
    index = (f"least({_SPEED_BANDS - 1}, floor((scenario_initial_speed_m_s - {low!r}) / "
             f"{width!r}))")
    return (f"printf('%.1f–%.1f', {low!r} + {index} * {width!r}, "
            f"{low!r} + ({index} + 1) * {width!r})")


def _surface_order(names: Sequence[str]) -> list[str]:
    known = [s for s in SURFACES if s in names]
    return known + sorted(n for n in names if n not in SURFACES)


def _controller_group(con: duckdb.DuckDBPyConnection, name: str, metric: str) -> str:
    """The SQL expression a controller's rows are grouped by: its label, and the slip target
    when the campaign's runs with ``metric`` ran more than one (the slip_target axis), so a
    cell never averages the two modes."""
    columns = {str(c[0]) for c in con.execute("DESCRIBE runs").fetchall()}
    if "slip_target" not in columns:  # rows made before summaries recorded it
        return "controller_label"
    found = con.execute(f"SELECT count(DISTINCT slip_target) FROM runs WHERE campaign = ? "
                        f"AND status = 'ok' AND {metric} IS NOT NULL", [name]).fetchone()
    if not found or found[0] <= 1:
        return "controller_label"
    return "controller_label || ', slip target ' || coalesce(slip_target, '?')"


def _grid(con: duckdb.DuckDBPyConnection, name: str, metric: str, speed_label: str) -> Grid:
    rows = con.execute(f"""
        SELECT {_controller_group(con, name, metric)}, scenario_surface, {speed_label} AS speed,
               min(scenario_initial_speed_m_s) AS speed_order, avg({metric})
        FROM runs WHERE campaign = ? AND status = 'ok' AND {_STANDS}
              AND {metric} IS NOT NULL
        GROUP BY ALL""", [name]).fetchall()
    surfaces = _surface_order(sorted({str(r[1]) for r in rows}))
    order: dict[str, float] = {}
    for r in rows:
        order[str(r[2])] = min(order.get(str(r[2]), math.inf), float(r[3]))
    speeds = sorted(order, key=order.__getitem__)
    values: dict[str, np.ndarray] = {}
    for controller in sorted({str(r[0]) for r in rows}):
        grid = np.full((len(surfaces), len(speeds)), np.nan)
        for r in rows:
            if str(r[0]) == controller:
                grid[surfaces.index(str(r[1])), speeds.index(str(r[2]))] = float(r[4])
        values[controller] = grid
    return Grid(surfaces, speeds, values)


def _grid_table(grid: Grid, digits: int) -> list[str]:
    rows = []
    for controller, values in grid.values.items():
        for i, surface in enumerate(grid.surfaces):
            rows.append([controller, surface, *(fmt(float(v), digits) for v in values[i])])
    return [markdown_table(["controller", "surface", *(f"{s} m/s" for s in grid.speeds)], rows,
                           "ll" + "r" * len(grid.speeds))]


_WORST_COLUMNS = ("run_key", "distance_over_constant_slip", "adhesion_utilisation",
                  "stopping_distance_m", "constant_slip_distance_m", "scenario_surface",
                  "scenario_initial_speed_m_s", "scenario_pedal", "controller_label", "core",
                  "bus_mode", "scenario_noise_seed", "ecu_first_fault_fault")


def _worst_cases(con: duckdb.DuckDBPyConnection, name: str, out_dir: Path, count: int
                 ) -> list[str]:
    if count <= 0:
        return []
    columns = {str(c[0]) for c in con.execute("DESCRIBE runs").fetchall()}
    quarter_car = (f" AND {_OTHER_VEHICLE_COLUMN} IS NULL" if _OTHER_VEHICLE_COLUMN in columns
                   else "")
    lines = ["### Worst cases", "",
             "Each with the command that makes the run again, alone (`abs-bench run`; its "
             "summary.json has this row's figures).", ""]
    for title, order in (("highest stopping distance over the bound",
                          "distance_over_constant_slip DESC"),
                         ("lowest adhesion utilisation ε", "adhesion_utilisation ASC")):
        picked = con.execute(f"""
            SELECT {', '.join(_WORST_COLUMNS)}, scenario_control_tick_s, scenario_end_time_s,
                   scenario_stop_speed_m_s, scenario_substeps,
                   scenario_wheel_speed_noise_rad_s, scenario_vehicle_speed_noise_m_s,
                   scenario_initial_slip, controller, settings, faults, bus_mode
            FROM runs WHERE campaign = ? AND status = 'ok' AND {_STANDS}{quarter_car}
            ORDER BY {order} NULLS LAST, run_key LIMIT {int(count)}""", [name]).fetchall()
        if not picked:
            continue
        table, commands = [], []
        for rank, row in enumerate(picked, 1):
            (key, ratio, eps, distance, bound, surface, speed, pedal, label, core, bus, seed,
             fault, *_rest) = row
            table.append([str(rank), fmt(ratio, 3), fmt(eps, 3), fmt(distance, 2),
                          fmt(bound, 2), f"`{surface}`", fmt(speed, 2), f"`{pedal}`",
                          str(label), str(core), str(bus), str(seed), str(fault or "none")])
            parameters = _parameters_of(con, name, key)
            command = reproduce_command(parameters, f"runs/{name}-{key[:12]}",
                                        out_dir / _SCENARIO_DIR, key)
            commands.append(f"{rank}. `{key[:12]}`: `{command}`")
        lines += [f"#### {title.capitalize()}", "",
                  markdown_table(["#", "distance / bound", "ε", "distance m", "bound m",
                                  "surface", "v0 m/s", "pedal", "controller", "core", "bus",
                                  "seed", "ECU fault"], table, "rrrrrlrllllrl"),
                  "", *commands, ""]
    return lines


def _parameters_of(con: duckdb.DuckDBPyConnection, name: str, key: str) -> dict[str, Any]:
    """A run's parameters back from its row (the inverse of the identity columns)."""
    cursor = con.execute("SELECT * FROM runs WHERE campaign = ? AND run_key = ?", [name, key])
    names = [d[0] for d in cursor.description]
    row = dict(zip(names, cursor.fetchone() or (), strict=True))
    fields = Scenario().to_mapping()
    scenario: dict[str, Any] = {k: row[f"scenario_{k}"] for k in fields if k != "params"}
    scenario["params"] = {k: row[f"scenario_params_{k}"] for k in fields["params"]}
    parameters = {"scenario": scenario, "controller": row["controller"],
                  "settings": json.loads(row["settings"]), "core": row["core"],
                  "bus": row["bus_mode"], "faults": json.loads(row["faults"]),
                  # Rows made before the secoc axis have no such column: SecOC was off.
                  "secoc": row.get("secoc_mode") or "off"}
    # Only another ECU's rows have the column (and older datasets none).
    if row.get("ecu_cmd") is not None:
        parameters["ecu_cmd"] = row["ecu_cmd"]
    # The parameters name a slip target only when it is not the car's default (RunSpec); rows
    # made before summaries recorded it have none: the default ran.
    slip_target = row.get("slip_target")
    if slip_target is not None and slip_target != default_slip_target(DEFAULT_VEHICLE):
        parameters["slip_target"] = slip_target
    return parameters


def _cost(con: duckdb.DuckDBPyConnection, name: str) -> list[str]:
    columns = {str(c[0]) for c in con.execute("DESCRIBE runs").fetchall()}
    # Rows made before task_cpu_s was recorded have no such column.
    cpu = "avg(task_cpu_s)" if "task_cpu_s" in columns else "NULL"
    rows = con.execute(f"""
        SELECT core, bus_mode, count(*), avg(wall_time_s), sum(wall_time_s) / sum(ticks),
               {cpu}
        FROM runs WHERE campaign = ? AND status = 'ok' GROUP BY ALL ORDER BY 1, 2""",
                       [name]).fetchall()
    table = [[str(core), str(bus), str(n), fmt(wall, 3), fmt(1.0 / wall if wall else None, 2),
              fmt(per_tick * 1e6 if per_tick else None, 1), fmt(cpu_s, 3),
              fmt(1.0 / cpu_s if cpu_s else None, 2)]
             for core, bus, n, wall, per_tick, cpu_s in rows]
    return ["### Cost of a run (measured)", "",
            "The wall time of each run itself (plant, codec and firmware in-process; the nodes "
            "and the bus over a bus), as the workers measured it: one CPU core's rate while "
            "the machine ran whatever else it ran. The CPU time of each task (set-up "
            "included; the node processes and a sandbox's kernel counted too) is what a run "
            "costs a core of its own.", "",
            markdown_table(["core", "bus", "runs", "s per run", "runs/s per core",
                            "µs per tick", "CPU s per task", "runs/s per free core"], table,
                           "llrrrrrr"), ""]
