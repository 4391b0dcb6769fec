"""Offline generator of the firmware's fuzzy lookup table from a scikit-fuzzy Mamdani controller.

The controller is the paper's FLC (section G, Table II): inputs E (slip error λ_d − λ) and CE (its
change per tick), output ΔU (the change of the control variable; the ECU integrates it, so the
FLC with its integrator is a fuzzy PI, (14)). All three universes are normalised to [−1, 1]; the
ECU's scaling gains map physical slip error, its change and the torque increment onto them, so
surface-specific tuning lives in calibration, not in this table.

Membership functions (the paper shows them only as figures, Fig. 3; these are our choice):

- Inputs E and CE: five triangles with apexes at −1, −0.5, 0, 0.5, 1 and feet at the
  neighbouring apexes (NL and PL are right triangles whose apex sits on the universe edge). This
  is a Ruspini partition: memberships sum to 1 everywhere, so at most four rules fire, every
  point of the plane fires at least one rule (no holes, no dead zone), and the surface passes
  exactly through the rule consequents' centroids at the 25 apex pairs. Uniform spacing keeps the
  table neutral; a finer ZE would bake one road surface's tuning into it.
- Output ΔU: NS, ZE, PS triangles with apexes −0.5, 0, 0.5 and feet at the neighbouring apexes,
  like the inputs; NL and PL trapezoids (−1, −1, −0.75, −0.5) and (0.5, 0.75, 1, 1), as the paper
  says (trapezoids at the ends): the plateau on the outer quarter makes a "large" decision
  saturate decisively, and it sets the surface's reach, ±0.806 (the centroid of PL alone).
- Min for AND, max for aggregation, min (clipping) for implication, centroid defuzzification.
  The output universe is sampled every 0.002: scikit-fuzzy adds the clipping points to the
  universe but not the crossings between clipped sets, so the centroid depends weakly on the
  resolution; 0.002 is within 0.1 LSB of 0.0005 (measured) at a third of the cost.

Grid size, chosen by measurement (``abs-bench lutgen --measure``): the Q15 table is interpolated
bilinearly and compared with scikit-fuzzy's surface at 16641 points of a 129 × 129 grid plus 3000
seeded random points; error in Q15 LSB (1 LSB = 2⁻¹⁵ of the normalised ΔU)::

    knots    entries  bytes  max err  rms err   (float bilinear of the Q15 table)
     9 ×  9      81     162   3254.3   1049.8
    17 × 17     289     578   1653.3    316.8
    33 × 33    1089    2178    786.6     89.7   <- chosen
    45 × 45    2025    4050    506.1     62.2
    65 × 65    4225    8450    366.1     26.1   (over the 4 KiB budget)

The error falls only as 1/n, not 1/n²: the Mamdani surface has ridges (where the min of two input
memberships switches, and along the input partition's knots) that no bilinear cell resolves; the
worst points sit in the cells next to E, CE = ±0.5. 33 × 33 is chosen over 45 × 45 because its
knot spacing is 2¹¹ Q15 LSB: every knot is an exact Q15 value, the cell index is the input's top
bits and the in-cell fraction is exact, and it uses half of the 4 KiB budget; 45 × 45 would cut
the worst error by a third for 99 % of the budget and knots that fall between Q15 values.
"""

from __future__ import annotations

import hashlib
import json
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import skfuzzy
import skfuzzy.control as ctrl
from numpy.typing import ArrayLike, NDArray

from abs_ecu.fuzzy_table import (
    FUZZY_TABLE_FILENAME,
    FUZZY_TABLE_FORMAT_VERSION,
    FuzzyTableQ15,
    canonical_table_bytes,
    parse_fuzzy_table,
)
from abs_ecu.q15 import Q15_MIN, Q15_ONE
from abs_ecu.qconvert import q15_from_float as fixed_q15_from_float
from abs_plant.output_paths import write_text_replacing

TERM_NAMES: tuple[str, ...] = ("NL", "NS", "ZE", "PS", "PL")

RULE_TABLE_II: tuple[tuple[str, ...], ...] = (
    # CE:  NL    NS    ZE    PS    PL        E:
    ("NL", "NL", "NL", "NS", "ZE"),  # NL
    ("NL", "NL", "NS", "ZE", "PS"),  # NS
    ("NL", "NS", "ZE", "PS", "PL"),  # ZE
    ("NS", "ZE", "PS", "PL", "PL"),  # PS
    ("ZE", "PS", "PL", "PL", "PL"),  # PL
)
"""The paper's Table II, rows E, columns CE, entries ΔU."""

_INPUT_TRIANGLES: tuple[tuple[float, ...], ...] = (
    (-1.0, -1.0, -0.5),
    (-1.0, -0.5, 0.0),
    (-0.5, 0.0, 0.5),
    (0.0, 0.5, 1.0),
    (0.5, 1.0, 1.0),
)
_OUTPUT_SETS: tuple[tuple[float, ...], ...] = (
    (-1.0, -1.0, -0.75, -0.5),
    (-1.0, -0.5, 0.0),
    (-0.5, 0.0, 0.5),
    (0.0, 0.5, 1.0),
    (0.5, 0.75, 1.0, 1.0),
)


@dataclass(frozen=True)
class FuzzyDesign:
    """Every parameter of the generator; it is written into the table file as its provenance.

    Attributes
    ----------
    e_mfs, ce_mfs : tuple of (a, b, c) per term NL … PL, within [-1, 1]
        Triangular membership functions of E and CE (``skfuzzy.trimf`` breakpoints).
    du_mfs : tuple per term NL … PL of 3 or 4 breakpoints, within [-1, 1]
        Output sets: 3 points → ``trimf``, 4 points → ``trapmf``.
    universe_step : float > 0
        Sampling step of all three universes; every breakpoint must be a multiple of it.
    n_e, n_ce : int >= 2
        Knots of the table along E and CE, uniform over [-1, 1].
    rules : tuple of tuple of str
        Rule table, rows E, columns CE (Table II).
    and_method, aggregation, implication, defuzzify : str
        Inference operators, recorded for provenance (scikit-fuzzy's Mamdani defaults: min, max,
        min clipping; centroid).
    """

    e_mfs: tuple[tuple[float, ...], ...] = _INPUT_TRIANGLES
    ce_mfs: tuple[tuple[float, ...], ...] = _INPUT_TRIANGLES
    du_mfs: tuple[tuple[float, ...], ...] = _OUTPUT_SETS
    universe_step: float = 0.002
    n_e: int = 33
    n_ce: int = 33
    rules: tuple[tuple[str, ...], ...] = field(default=RULE_TABLE_II)
    and_method: str = "min"
    aggregation: str = "max"
    implication: str = "min"
    defuzzify: str = "centroid"


DEFAULT_DESIGN = FuzzyDesign()


# --- float <-> Q15 conversions (the rule is abs_ecu.qconvert's; never in the control path) -------


def q15_from_float(x: ArrayLike) -> NDArray[np.int16]:
    """Convert floats to Q15, element by element with the firmware's one conversion rule.

    Parameters
    ----------
    x : array_like of float
        Values in [-1, 1) map into range; others saturate.

    Returns
    -------
    ndarray of int16, the shape of ``x``
        :func:`abs_ecu.qconvert.q15_from_float` of each element:
        ``clip(floor(x · 2¹⁵ + 0.5), −32768, 32767)``.

    Raises
    ------
    FloatConversionError
        An element is NaN (also a ``ValueError``).

    Notes
    -----
    Scaling and overflow: float → 1.15; the rounding matches :func:`abs_ecu.q15.rshift_round`
    (ties towards +inf), so a value that is exactly k + ½ LSB converts as an integer shift would.
    CMSIS's ``arm_float_to_q15`` truncates towards zero instead (its non-``ARM_MATH_ROUNDING``
    build); the tests show the difference. One scalar rule rather than a second, vectorised
    copy of it: the tables are at most a few thousand entries, converted once.
    """
    a = np.asarray(x, dtype=np.float64)
    out = np.fromiter((fixed_q15_from_float(float(v)) for v in a.ravel()), dtype=np.int16,
                      count=a.size)
    return out.reshape(a.shape)


def q15_to_float(x: ArrayLike) -> NDArray[np.float64]:
    """Convert Q15 integers to floats, exactly (x / 2¹⁵).

    Parameters
    ----------
    x : array_like of int
        Q15 values.

    Returns
    -------
    ndarray of float64
        ``x / 32768``; exact, since float64 holds every int16 over a power of two.
    """
    return np.asarray(x, dtype=np.float64) / Q15_ONE


# --- the Mamdani controller --------------------------------------------------------------------


def _membership(universe: NDArray[np.float64], points: tuple[float, ...]) -> NDArray[np.float64]:
    if len(points) == 3:
        return np.asarray(skfuzzy.trimf(universe, list(points)), dtype=np.float64)
    if len(points) == 4:
        return np.asarray(skfuzzy.trapmf(universe, list(points)), dtype=np.float64)
    raise ValueError(f"Expected 3 (triangle) or 4 (trapezoid) breakpoints, but got {points}.")


def _universe(design: FuzzyDesign) -> NDArray[np.float64]:
    count = round(2.0 / design.universe_step) + 1
    universe = np.linspace(-1.0, 1.0, count)
    for points in (*design.e_mfs, *design.ce_mfs, *design.du_mfs):
        for p in points:
            if abs(p / design.universe_step - round(p / design.universe_step)) > 1e-9:
                raise ValueError(
                    f"Expected breakpoint {p} to lie on the universe grid of step "
                    f"{design.universe_step}, but it does not."
                )
    return universe


def build_control_system(design: FuzzyDesign = DEFAULT_DESIGN) -> Any:
    """Build the scikit-fuzzy Mamdani controller of ``design``.

    Parameters
    ----------
    design : FuzzyDesign
        The generator's parameters.

    Returns
    -------
    skfuzzy.control.ControlSystem
        Antecedents ``E``, ``CE``, consequent ``DU``, the 25 rules of ``design.rules``.
    """
    for name, methods in (
        ("and_method", design.and_method),
        ("aggregation", design.aggregation),
        ("implication", design.implication),
    ):
        expected = "max" if name == "aggregation" else "min"
        if methods != expected:
            raise ValueError(f"Expected {name} {expected!r} (Mamdani), but got {methods!r}.")
    universe = _universe(design)
    e_var = ctrl.Antecedent(universe, "E")
    ce_var = ctrl.Antecedent(universe, "CE")
    du_var = ctrl.Consequent(universe, "DU", defuzzify_method=design.defuzzify)
    for var, mfs in ((e_var, design.e_mfs), (ce_var, design.ce_mfs), (du_var, design.du_mfs)):
        for term, points in zip(TERM_NAMES, mfs, strict=True):
            var[term] = _membership(universe, points)
    rules = [
        ctrl.Rule(e_var[e_term] & ce_var[ce_term], du_var[out])
        for e_term, row in zip(TERM_NAMES, design.rules, strict=True)
        for ce_term, out in zip(TERM_NAMES, row, strict=True)
    ]
    return ctrl.ControlSystem(rules)


class FuzzySurface:
    """The float reference: scikit-fuzzy's surface, evaluated exactly at any (E, CE).

    Parameters
    ----------
    design : FuzzyDesign
        The generator's parameters.
    """

    def __init__(self, design: FuzzyDesign = DEFAULT_DESIGN) -> None:
        self.design = design
        self._system = build_control_system(design)

    def __call__(self, e: ArrayLike, ce: ArrayLike) -> NDArray[np.float64]:
        """ΔU at the points (e, ce), by scikit-fuzzy's array evaluation.

        Parameters
        ----------
        e, ce : array_like of float within [-1, 1]
            Normalised inputs, same shape (outside values are clipped, as scikit-fuzzy does).

        Returns
        -------
        ndarray of float64
            Normalised ΔU, same shape as the inputs.
        """
        e_arr = np.atleast_1d(np.asarray(e, dtype=np.float64))
        ce_arr = np.atleast_1d(np.asarray(ce, dtype=np.float64))
        if e_arr.shape != ce_arr.shape:
            raise ValueError(
                f"Expected e and ce of one shape, but got {e_arr.shape} and {ce_arr.shape}."
            )
        # A fresh simulation per call: scikit-fuzzy keys its state on the array shape.
        du = self._compute(e_arr, ce_arr)
        return np.asarray(du, dtype=np.float64).reshape(e_arr.shape)

    def compute_one(self, e: float, ce: float) -> float:
        """ΔU at one point through ``ControlSystemSimulation.compute()`` with scalar inputs."""
        return float(self._compute(e, ce))

    def _compute(self, e: Any, ce: Any) -> Any:
        """One fresh ``ControlSystemSimulation.compute()`` on E, CE (scalars or arrays) → ΔU."""
        sim = ctrl.ControlSystemSimulation(self._system, cache=False)
        sim.input["E"] = e
        sim.input["CE"] = ce
        with warnings.catch_warnings():
            # scikit-fuzzy 0.5.0 calls np.maximum(a, b, out) positionally, which numpy 2.4
            # deprecates once per point; the result is unaffected.
            warnings.filterwarnings("ignore", category=DeprecationWarning, module="skfuzzy")
            sim.compute()
        return sim.output["DU"]


def grid_axis(n: int) -> NDArray[np.float64]:
    """The n knots of a table axis, uniform over [-1, 1] (knot i at −1 + 2i/(n − 1))."""
    return np.linspace(-1.0, 1.0, n)


def surface_on_grid(surface: FuzzySurface, n_e: int, n_ce: int) -> NDArray[np.float64]:
    """The float surface at the table's knots, shape (n_e, n_ce), rows E."""
    ee, cc = np.meshgrid(grid_axis(n_e), grid_axis(n_ce), indexing="ij")
    return surface(ee, cc)


def bilinear_float(table: NDArray[Any], e: ArrayLike, ce: ArrayLike) -> NDArray[np.float64]:
    """Float bilinear interpolation of a table on uniform knots over [-1, 1]², edges clamped.

    Parameters
    ----------
    table : ndarray, shape (n_e, n_ce)
        Knot values (any scaling; the result has the same).
    e, ce : array_like of float
        Query points.

    Returns
    -------
    ndarray of float64
        Interpolated values, shape of the inputs.
    """
    t = np.asarray(table, dtype=np.float64)
    n_e, n_ce = t.shape
    pe = (np.clip(np.asarray(e, dtype=np.float64), -1.0, 1.0) + 1.0) * (n_e - 1) / 2.0
    pc = (np.clip(np.asarray(ce, dtype=np.float64), -1.0, 1.0) + 1.0) * (n_ce - 1) / 2.0
    ie = np.minimum(np.floor(pe).astype(np.intp), n_e - 2)
    ic = np.minimum(np.floor(pc).astype(np.intp), n_ce - 2)
    fe = pe - ie
    fc = pc - ic
    row0 = t[ie, ic] * (1.0 - fc) + t[ie, ic + 1] * fc
    row1 = t[ie + 1, ic] * (1.0 - fc) + t[ie + 1, ic + 1] * fc
    return np.asarray(row0 * (1.0 - fe) + row1 * fe, dtype=np.float64)


# --- the table document ------------------------------------------------------------------------


def generate_table_q15(
    design: FuzzyDesign = DEFAULT_DESIGN, surface: FuzzySurface | None = None
) -> NDArray[np.int16]:
    """The Q15 table: the float surface at the knots, rounded to nearest and saturated."""
    surf = FuzzySurface(design) if surface is None else surface
    return q15_from_float(surface_on_grid(surf, design.n_e, design.n_ce))


def _design_metadata(design: FuzzyDesign) -> dict[str, Any]:
    meta = asdict(design)
    # Tuples become lists in JSON anyway; make it explicit so the round-trip compares equal.
    roundtrip: dict[str, Any] = json.loads(json.dumps(meta))
    return roundtrip


def table_document(design: FuzzyDesign = DEFAULT_DESIGN) -> dict[str, Any]:
    """Build the versioned table document (what ``fuzzy_table.json`` holds).

    Parameters
    ----------
    design : FuzzyDesign
        The generator's parameters.

    Returns
    -------
    dict
        JSON-ready document: format version, generator parameters, scikit-fuzzy version, grid,
        entry format, sha256 of the canonical int16 bytes, and the table rows.
    """
    table = generate_table_q15(design)
    entries = [int(v) for v in table.ravel()]
    return {
        "format_version": FUZZY_TABLE_FORMAT_VERSION,
        "description": (
            "Mamdani FLC of Table II (Agwah & Eze) as a Q15 grid: rows E, columns CE, entries dU; "
            "generated by abs_bench.generators.lutgen, do not edit."
        ),
        "generator": {
            "module": "abs_bench.generators.lutgen",
            "scikit_fuzzy_version": skfuzzy.__version__,
            "design": _design_metadata(design),
        },
        "grid": {
            "n_e": design.n_e,
            "n_ce": design.n_ce,
            "axis_min": -1.0,
            "axis_max": 1.0,
            "axis_q_format": "Q15",
            "axis_min_q15": Q15_MIN,
            "axis_max_q15": Q15_ONE,
            "layout": "row-major, rows E (index i_e), columns CE (index i_ce)",
        },
        "entry_q_format": "Q15",
        "entry_bytes": "int16 little-endian, row-major",
        "table_bytes": 2 * len(entries),
        "sha256": hashlib.sha256(canonical_table_bytes(entries)).hexdigest(),
        "table_q15": [[int(v) for v in row] for row in table],
    }


def _render(value: Any, indent: int) -> str:
    # Lists that hold no dicts go on one line (breakpoints, rule rows, table rows): the file
    # diffs row by row and stays readable, and the rendering is canonical for --check.
    pad = " " * indent
    if isinstance(value, dict):
        items = [
            f'{pad}  {json.dumps(k)}: {_render(v, indent + 2).lstrip()}' for k, v in value.items()
        ]
        return pad + "{\n" + ",\n".join(items) + "\n" + pad + "}"
    if isinstance(value, list) and any(isinstance(v, list) for v in value):
        items = [_render(v, indent + 2) for v in value]
        return pad + "[\n" + ",\n".join(items) + "\n" + pad + "]"
    return pad + json.dumps(value, separators=(",", ":"))


def render_document(doc: dict[str, Any]) -> str:
    """Canonical text of a table document: indented objects, one short list per line."""
    return _render(doc, 0) + "\n"


def default_table_path() -> Path:
    """Where the packaged table lives: ``ecu/fuzzy_table.json`` (``abs_ecu`` package dir)."""
    import abs_ecu

    return Path(abs_ecu.__file__).resolve().parent / FUZZY_TABLE_FILENAME


def write_table(path: Path | None = None, design: FuzzyDesign = DEFAULT_DESIGN) -> FuzzyTableQ15:
    """Generate, verify by parsing back with the firmware's loader, and write the table file."""
    text = render_document(table_document(design))
    table = parse_fuzzy_table(text, "generated table")
    write_text_replacing(default_table_path() if path is None else path, text)
    return table


def check_table(path: Path | None = None, design: FuzzyDesign = DEFAULT_DESIGN) -> str | None:
    """Regenerate and compare with the file byte for byte; None if equal, else what differs."""
    target = default_table_path() if path is None else path
    expected = render_document(table_document(design))
    try:
        actual = target.read_text("utf-8")
    except (OSError, ValueError) as err:  # ValueError: not UTF-8 text
        return f"Expected a table file at {target}, but got: {err}"
    if actual == expected:
        return None
    exp_hash = json.loads(expected)["sha256"]
    try:
        rows = json.loads(actual)["table_q15"]
        # Hash what the file holds, not what it states: an edited entry with a stale hash shows.
        act_hash = hashlib.sha256(canonical_table_bytes([v for r in rows for v in r])).hexdigest()
    except (ValueError, RecursionError, KeyError, TypeError, AttributeError, OverflowError):
        act_hash = "unreadable"
    part = "table entries" if exp_hash != act_hash else "metadata or formatting"
    return (
        f"Expected {target} to equal the regenerated table (sha256 {exp_hash}), but its {part} "
        f"differ (file sha256 {act_hash}); run 'abs-bench lutgen' to regenerate."
    )


# --- grid-size measurement ---------------------------------------------------------------------


@dataclass(frozen=True)
class GridErrorRow:
    """Interpolation error of one grid size against the float surface, in Q15 LSB."""

    n: int
    entries: int
    table_bytes: int
    max_err_lsb: float
    rms_err_lsb: float


def evaluation_points(seed: int = 20240501) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The measurement's points: a 129 × 129 grid over [-1, 1]² plus 3000 seeded random ones."""
    axis = np.linspace(-1.0, 1.0, 129)
    ee, cc = np.meshgrid(axis, axis, indexing="ij")
    rng = np.random.default_rng(seed)
    e = np.concatenate([ee.ravel(), rng.uniform(-1.0, 1.0, 3000)])
    ce = np.concatenate([cc.ravel(), rng.uniform(-1.0, 1.0, 3000)])
    return e, ce


def measure_grid_sizes(
    sizes: tuple[int, ...] = (9, 17, 33, 45, 65),
    design: FuzzyDesign = DEFAULT_DESIGN,
    points: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> list[GridErrorRow]:
    """Measure bilinear interpolation error of the Q15 table against the surface per grid size.

    Parameters
    ----------
    sizes : tuple of int
        Knots per axis to try (square grids).
    design : FuzzyDesign
        The generator's parameters (its own n_e, n_ce are ignored here).
    points : (e, ce) arrays or None
        Evaluation points; None uses :func:`evaluation_points` (19641 points, ~20 s).

    Returns
    -------
    list of GridErrorRow
        One row per size, errors in Q15 LSB of the float bilinear value of the Q15 table.
    """
    surface = FuzzySurface(design)
    e, ce = evaluation_points() if points is None else points
    reference = surface(e, ce)
    rows: list[GridErrorRow] = []
    for n in sizes:
        table = q15_from_float(surface_on_grid(surface, n, n))
        err = (bilinear_float(table, e, ce) - reference * Q15_ONE).astype(np.float64)
        rows.append(
            GridErrorRow(
                n=n,
                entries=n * n,
                table_bytes=2 * n * n,
                max_err_lsb=float(np.max(np.abs(err))),
                rms_err_lsb=float(np.sqrt(np.mean(err**2))),
            )
        )
    return rows


def format_grid_errors(rows: list[GridErrorRow], chosen: int = DEFAULT_DESIGN.n_e) -> str:
    """The measurement as the text table kept in this module's docstring."""
    lines = ["knots    entries  bytes  max err  rms err   (Q15 LSB)"]
    for r in rows:
        mark = "   <- chosen" if r.n == chosen else ""
        over = "   (over 4 KiB)" if r.table_bytes > 4096 else ""
        lines.append(
            f"{r.n:2d} × {r.n:2d}  {r.entries:6d}  {r.table_bytes:6d}  {r.max_err_lsb:7.1f}  "
            f"{r.rms_err_lsb:7.1f}{mark}{over}"
        )
    return "\n".join(lines)


def timed(fn: Any, *args: Any) -> tuple[Any, float]:
    """Call ``fn(*args)``; return its result and the wall time in seconds (for CLI reporting)."""
    start = time.perf_counter()
    result = fn(*args)
    return result, time.perf_counter() - start
