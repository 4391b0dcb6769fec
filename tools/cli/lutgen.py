"""``abs-bench lutgen``: generate, check or measure the firmware's fuzzy lookup table."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from abs_bench.generators import lutgen
from abs_plant.output_paths import writable_file


def _do_lutgen(args: argparse.Namespace) -> int:
    path: Path | None = args.out
    if args.measure:
        rows, seconds = lutgen.timed(lutgen.measure_grid_sizes)
        print(lutgen.format_grid_errors(rows))
        print(f"(measured against scikit-fuzzy at {lutgen.evaluation_points()[0].size} points "
              f"in {seconds:.1f} s)")
        return 0
    if args.check:
        problem, seconds = lutgen.timed(lutgen.check_table, path)
        if problem is not None:
            print(f"abs-bench lutgen: {problem}", file=sys.stderr)
            return 1
        target = lutgen.default_table_path() if path is None else path
        print(f"{target}: up to date (regenerated in {seconds:.1f} s)")
        return 0
    writable_file(lutgen.default_table_path() if path is None else path, "--out")
    table, seconds = lutgen.timed(lutgen.write_table, path)
    target = lutgen.default_table_path() if path is None else path
    print(
        f"wrote {target}: {table.n_e} × {table.n_ce} Q15, {table.size_bytes} bytes, "
        f"sha256 {table.sha256} ({seconds:.1f} s)"
    )
    return 0


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``lutgen`` on the ``abs-bench`` command line."""
    parser = subparsers.add_parser(
        "lutgen",
        help=help_line,
        description=(
            "Generate the Q15 fuzzy lookup table from the scikit-fuzzy Mamdani controller of "
            "Table II, check that the versioned file is up to date, or measure the interpolation "
            "error per grid size."
        ),
    )
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--check",
        action="store_true",
        help="regenerate and compare with the file exactly; exit 1 if they differ",
    )
    mode.add_argument(
        "--measure",
        action="store_true",
        help="print the interpolation error (Q15 LSB) against table size for several grids",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="PATH",
        help="table file to write or check (default: the packaged ecu/fuzzy_table.json)",
    )
    parser.set_defaults(func=_do_lutgen)
