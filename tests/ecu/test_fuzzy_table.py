"""The firmware's fuzzy table: loading and verification, and its error in LSB against scikit-fuzzy.

Error bounds (Q15 LSB of the normalised ΔU), against
:class:`abs_bench.generators.lutgen.FuzzySurface`:

- at the knots: ≤ 0.5 LSB (the table is the surface rounded to nearest);
- arithmetic: ≤ 0.5 + 2⁻⁵ LSB against the exact bilinear value of the stored integers;
- between the knots: ≤ 790 LSB max (measured 786.3 near E, CE = ±0.47, next to the input
  partition's ridge at ±0.5) and ≤ 100 LSB RMS (measured 86–90). The bilinear cell cannot follow
  the Mamdani surface's ridges; see the grid-size table in :mod:`abs_bench.generators.lutgen`.
"""

from __future__ import annotations

import ast
import json
import subprocess
import sys
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from abs_bench.generators.lutgen import FuzzySurface, default_table_path
from abs_ecu.errors import EcuError, FuzzyTableError
from abs_ecu.fuzzy_table import (
    FuzzyTableQ15,
    default_fuzzy_table,
    fuzzy_lookup_q15,
    load_fuzzy_table,
    parse_fuzzy_table,
)
from abs_ecu.q15 import Q15_MAX, Q15_MIN

BETWEEN_KNOTS_MAX_LSB = 790.0
BETWEEN_KNOTS_RMS_LSB = 100.0
ARITHMETIC_BOUND_LSB = Fraction(1, 2) + Fraction(1, 32)

int16s = st.integers(Q15_MIN, Q15_MAX)


@pytest.fixture(scope="module")
def table() -> FuzzyTableQ15:
    return default_fuzzy_table()


@pytest.fixture(scope="module")
def surface() -> FuzzySurface:
    return FuzzySurface()


def _entry(t: FuzzyTableQ15, i: int, j: int) -> int:
    return t.entries_q15[i * t.n_ce + j]


def _exact_bilinear(t: FuzzyTableQ15, e_q15: int, ce_q15: int) -> Fraction:
    """Bilinear value of the stored integers at the exact input position (rational arithmetic)."""
    pe = Fraction((e_q15 + 32768) * (t.n_e - 1), 65536)
    pc = Fraction((ce_q15 + 32768) * (t.n_ce - 1), 65536)
    i, j = int(pe), int(pc)
    fe, fc = pe - i, pc - j
    r0 = _entry(t, i, j) * (1 - fc) + _entry(t, i, j + 1) * fc
    r1 = _entry(t, i + 1, j) * (1 - fc) + _entry(t, i + 1, j + 1) * fc
    return r0 * (1 - fe) + r1 * fe


def test_packaged_table_shape_and_size(table: FuzzyTableQ15) -> None:
    assert (table.n_e, table.n_ce) == (33, 33)
    assert len(table.entries_q15) == 33 * 33
    assert table.size_bytes == 2178 <= 4096
    assert all(Q15_MIN <= v <= Q15_MAX for v in table.entries_q15)


@pytest.mark.slow
def test_knots_are_the_surface_rounded(table: FuzzyTableQ15, surface: FuzzySurface) -> None:
    axis = np.linspace(-1.0, 1.0, 33)
    ee, cc = np.meshgrid(axis, axis, indexing="ij")
    reference = surface(ee, cc) * 32768
    stored = np.array(table.entries_q15, dtype=np.float64).reshape(33, 33)
    assert np.abs(stored - reference).max() <= 0.5


def test_lookup_at_reachable_knots_returns_the_entry(table: FuzzyTableQ15) -> None:
    # Knot i sits at Q15 value −32768 + 2048·i; the knot at +1.0 (i = 32) is not an int16.
    for i in range(32):
        for j in range(32):
            assert fuzzy_lookup_q15(-32768 + 2048 * i, -32768 + 2048 * j) == _entry(table, i, j)


@given(int16s, int16s)
@example(Q15_MAX, Q15_MAX)
@example(Q15_MIN, Q15_MAX)
@example(2047, -1)
def test_lookup_arithmetic_is_within_bound_of_exact_bilinear(e_q15: int, ce_q15: int) -> None:
    t = default_fuzzy_table()
    out = fuzzy_lookup_q15(e_q15, ce_q15)
    assert Q15_MIN <= out <= Q15_MAX
    assert abs(out - _exact_bilinear(t, e_q15, ce_q15)) <= ARITHMETIC_BOUND_LSB


@pytest.mark.slow
def test_error_between_knots_is_within_measured_bound(surface: FuzzySurface) -> None:
    rng = np.random.default_rng(2024)
    e = rng.integers(Q15_MIN, Q15_MAX + 1, 1500)
    ce = rng.integers(Q15_MIN, Q15_MAX + 1, 1500)
    # plus the cell centres around the worst ridge (E, CE = ±0.5 ± half a cell)
    worst = [(s1 * v1, s2 * v2) for v1 in (15360, 17408) for v2 in (15360, 17408)
             for s1 in (1, -1) for s2 in (1, -1)]
    e = np.concatenate([e, [w[0] for w in worst]])
    ce = np.concatenate([ce, [w[1] for w in worst]])
    reference = surface(e / 32768, ce / 32768) * 32768
    out = np.array(
        [fuzzy_lookup_q15(int(a), int(b)) for a, b in zip(e, ce, strict=True)], dtype=np.float64
    )
    err = out - reference
    assert np.abs(err).max() <= BETWEEN_KNOTS_MAX_LSB
    assert np.sqrt(np.mean(err**2)) <= BETWEEN_KNOTS_RMS_LSB
    # The ridge really is where the worst error is: these cells exceed 700 LSB, random points less.
    assert np.abs(err[-len(worst):]).max() > 700


def test_inputs_beyond_int16_clamp_to_the_edge() -> None:
    for ce in (Q15_MIN, -1234, 0, 5000, Q15_MAX):
        assert fuzzy_lookup_q15(10**6, ce) == fuzzy_lookup_q15(Q15_MAX, ce)
        assert fuzzy_lookup_q15(-(10**6), ce) == fuzzy_lookup_q15(Q15_MIN, ce)
        assert fuzzy_lookup_q15(ce, 1 << 40) == fuzzy_lookup_q15(ce, Q15_MAX)


def test_surface_facts_from_table_ii(table: FuzzyTableQ15) -> None:
    # ZE/ZE → ZE; PL/PL → PL alone, whose centroid is 0.806; odd symmetry of Table II.
    assert fuzzy_lookup_q15(0, 0) == 0
    assert abs(_entry(table, 32, 32) - round(0.80555 * 32768)) <= 2
    assert _entry(table, 0, 0) == -_entry(table, 32, 32)
    for i in range(33):
        for j in range(33):
            assert abs(_entry(table, i, j) + _entry(table, 32 - i, 32 - j)) <= 1
    # Slip below target and falling further (E > 0, CE > 0) asks for more torque.
    assert fuzzy_lookup_q15(8000, 4000) > 0 > fuzzy_lookup_q15(-8000, -4000)


def _doc() -> Any:
    return json.loads(default_table_path().read_text("utf-8"))


def test_corrupt_entry_fails_the_hash() -> None:
    doc = _doc()
    rows = doc["table_q15"]
    assert isinstance(rows, list)
    rows[3][4] += 1
    with pytest.raises(FuzzyTableError, match="sha256"):
        parse_fuzzy_table(json.dumps(doc))


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d["table_q15"].pop(), "Expected 33 table rows"),
        (lambda d: d["table_q15"][0].pop(), "Expected row 0"),
        (lambda d: d["table_q15"][1].__setitem__(2, 0.5), "to be an integer"),
        (lambda d: d["table_q15"][1].__setitem__(2, True), "to be an integer"),
        (lambda d: d["table_q15"][1].__setitem__(2, 40000), "within \\[-32768, 32767\\]"),
        (lambda d: d.__setitem__("format_version", 2), "format_version"),
        (lambda d: d.__setitem__("entry_q_format", "Q31"), "entry_q_format"),
        (lambda d: d["grid"].__setitem__("n_e", 1), "grid.n_e within"),
    ],
)
def test_malformed_tables_are_refused(mutate: object, message: str) -> None:
    doc = _doc()
    mutate(doc)  # type: ignore[operator]
    with pytest.raises(FuzzyTableError, match=message):
        parse_fuzzy_table(json.dumps(doc))


def test_unreadable_and_non_json_files(tmp_path: Path) -> None:
    with pytest.raises(EcuError, match="readable"):
        load_fuzzy_table(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json", "utf-8")
    with pytest.raises(FuzzyTableError, match="to be JSON"):
        load_fuzzy_table(bad)


FIRMWARE_MODULES = ("q15.py", "fuzzy_table.py", "lag.py")


def test_firmware_modules_import_no_float_maths() -> None:
    # The stdlib the loader needs (json, hashlib, importlib.resources) pulls in ``math`` on its
    # own, so compare with a baseline of those: the firmware modules must add none of the list.
    code = (
        "import sys, json, hashlib, importlib.resources, dataclasses, functools, pathlib\n"
        "before = set(sys.modules)\n"
        "import abs_ecu.q15, abs_ecu.fuzzy_table, abs_ecu.lag\n"
        "abs_ecu.fuzzy_table.default_fuzzy_table()\n"
        "new = set(sys.modules) - before\n"
        "bad = [m for m in ('numpy', 'scipy', 'skfuzzy', 'math', 'cmath', 'decimal', 'fractions')"
        " if m in new]\n"
        "print(','.join(bad) or 'clean', len(new))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split()[0] == "clean", out.stdout
    assert int(out.stdout.split()[1]) > 0  # the probe did import the firmware modules


@pytest.mark.parametrize("name", FIRMWARE_MODULES)
def test_firmware_code_has_no_float_operations(name: str) -> None:
    # No float literal, no true division, no float()/round() call outside docstrings.
    tree = ast.parse((default_table_path().parent / name).read_text("utf-8"))
    for node in ast.walk(tree):
        assert not (isinstance(node, ast.Constant) and isinstance(node.value, float)), node.lineno
        assert not (isinstance(node, ast.BinOp | ast.AugAssign) and isinstance(node.op, ast.Div))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            assert node.func.id not in {"float", "round", "pow", "complex"}, node.lineno
