"""The offline generator: regeneration is exact, the check catches drift, the design is Table II."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from abs_bench import cli
from abs_bench.generators import lutgen
from abs_ecu.fuzzy_table import default_fuzzy_table, parse_fuzzy_table


@pytest.mark.slow
def test_regeneration_is_bit_exact() -> None:
    assert lutgen.check_table() is None
    regenerated = lutgen.render_document(lutgen.table_document())
    assert regenerated == lutgen.default_table_path().read_text("utf-8")
    assert parse_fuzzy_table(regenerated).sha256 == default_fuzzy_table().sha256


@pytest.mark.slow
def test_check_reports_a_changed_entry(tmp_path: Path) -> None:
    doc = json.loads(lutgen.default_table_path().read_text("utf-8"))
    doc["table_q15"][16][16] = 1
    target = tmp_path / "fuzzy_table.json"
    target.write_text(lutgen.render_document(doc), "utf-8")
    problem = lutgen.check_table(target)
    assert problem is not None and "table entries" in problem


@pytest.mark.slow
def test_cli_check_and_write(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    target = tmp_path / "t.json"
    assert cli.main(["lutgen", "--out", str(target)]) == 0
    assert target.read_text("utf-8") == lutgen.default_table_path().read_text("utf-8")
    assert cli.main(["lutgen", "--check", "--out", str(target)]) == 0
    text = target.read_text("utf-8")
    target.write_text(text.replace('"format_version": 1', '"format_version":1'), "utf-8")
    capsys.readouterr()
    assert cli.main(["lutgen", "--check", "--out", str(target)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "metadata or formatting" in err[0]


def test_metadata_records_the_generator() -> None:
    doc = json.loads(lutgen.default_table_path().read_text("utf-8"))
    design = doc["generator"]["design"]
    assert design == json.loads(json.dumps(dataclasses.asdict(lutgen.DEFAULT_DESIGN)))
    assert doc["generator"]["scikit_fuzzy_version"] == "0.5.0"
    assert doc["grid"]["n_e"] == doc["grid"]["n_ce"] == 33
    assert doc["entry_q_format"] == doc["grid"]["axis_q_format"] == "Q15"
    assert doc["table_bytes"] == 2178


def test_rules_are_table_ii() -> None:
    paper = """NL NL NL NS ZE
               NL NL NS ZE PS
               NL NS ZE PS PL
               NS ZE PS PL PL
               ZE PS PL PL PL"""
    assert tuple(tuple(r.split()) for r in paper.splitlines()) == lutgen.RULE_TABLE_II
    assert lutgen.DEFAULT_DESIGN.rules == lutgen.RULE_TABLE_II


def test_design_is_frozen_and_validated() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        lutgen.DEFAULT_DESIGN.n_e = 9  # type: ignore[misc]
    off_grid = dataclasses.replace(
        lutgen.DEFAULT_DESIGN, e_mfs=((-1.0, -1.0, -0.5003), *lutgen.DEFAULT_DESIGN.e_mfs[1:])
    )
    with pytest.raises(ValueError, match="universe grid"):
        lutgen.build_control_system(off_grid)


def test_array_evaluation_equals_scalar_compute() -> None:
    surface = lutgen.FuzzySurface()
    pts = [(0.3, -0.2), (-0.91, 0.47), (0.5, 0.5), (0.0, 0.0), (1.0, -1.0)]
    arr = surface(np.array([p[0] for p in pts]), np.array([p[1] for p in pts]))
    for (e, ce), v in zip(pts, arr, strict=True):
        assert surface.compute_one(e, ce) == pytest.approx(v, abs=1e-12)


def test_bilinear_float_reproduces_knots_and_midpoints() -> None:
    table = np.arange(9, dtype=np.float64).reshape(3, 3)
    assert lutgen.bilinear_float(table, [-1.0, 0.0, 1.0], [-1.0, 0.0, 1.0]).tolist() == [0, 4, 8]
    assert lutgen.bilinear_float(table, [-0.5], [0.5]).tolist() == [3.0]  # rows 0–1, cols 1–2


@pytest.mark.slow
def test_grid_measurement_on_small_grids() -> None:
    rng = np.random.default_rng(3)
    pts = (rng.uniform(-1, 1, 400), rng.uniform(-1, 1, 400))
    rows = lutgen.measure_grid_sizes(sizes=(9, 17), points=pts)
    assert [r.table_bytes for r in rows] == [162, 578]
    assert rows[0].max_err_lsb > rows[1].max_err_lsb > 0  # finer grid, smaller error
    assert "<- chosen" not in lutgen.format_grid_errors(rows)
