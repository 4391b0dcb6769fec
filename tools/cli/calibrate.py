"""``abs-bench calibrate``: generate or check the ECU's calibration (ecu/calibration.json)."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from abs_bench.generators import calibrate
from abs_plant.output_paths import writable_file


def _do_calibrate(args: argparse.Namespace) -> int:
    if args.jobs < 1:
        print(f"abs-bench calibrate: error: expected --jobs >= 1, but got {args.jobs}",
              file=sys.stderr)
        return 2
    if not args.check:
        # Minutes of closed-loop sweeps must not end in a write that fails.
        writable_file(args.out or calibrate.default_path(), "--out")
    start = time.perf_counter()
    if args.check:
        problem = calibrate.check(args.out, workers=args.jobs)
        if problem is not None:
            print(f"abs-bench calibrate: {problem}", file=sys.stderr)
            return 1
        target = args.out or calibrate.default_path()
        print(f"{target}: up to date (regenerated in {time.perf_counter() - start:.1f} s)")
        return 0

    def say(text: str) -> None:
        print(text, file=sys.stderr)

    target, values = calibrate.write(args.out, workers=args.jobs, progress=say)
    doc = json.loads(target.read_text(encoding="utf-8"))
    if args.show:
        print(calibrate.format_sweep(doc["provenance"]))
    schedule = ", ".join(f"mu {mu / 16384:.3f} -> z0 {z0 / 32768:.4f}"
                         for mu, z0 in values["z0_schedule"])
    print(f"wrote {target} in {time.perf_counter() - start:.1f} s: schedule {schedule}; "
          f"default z0 {values['z0_default_q15'] / 32768:.4f}; "
          f"prefill {values['prefill_dnm'] / 10:.1f} N·m; first build: approach "
          f"{values['first_build_approach_ms']} ms, secant share "
          f"{values['first_build_secant_share_q8'] / 256:.3f}")
    return 0


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``calibrate`` on the ``abs-bench`` command line."""
    parser = subparsers.add_parser(
        "calibrate",
        help=help_line,
        description=(
            "Sweep fixed lag-compensator zeros per road surface closed loop against the plant "
            "model in-process, pick the best by a stated cost, and write the z0 schedule with "
            "the surface friction table, drag and pre-fill to ecu/calibration.json."
        ),
    )
    parser.add_argument("--check", action="store_true",
                        help="regenerate and compare with the file; exit 1 if they differ")
    parser.add_argument("--out", type=Path, default=None,
                        help="file to write or check (default: ecu/calibration.json)")
    parser.add_argument("--jobs", type=int, default=2, help="worker processes (default 2)")
    parser.add_argument("--show", action="store_true", help="print the sweep's table")
    parser.set_defaults(func=_do_calibrate)
