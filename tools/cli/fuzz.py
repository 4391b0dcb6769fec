"""``abs-bench fuzz``: random and structured frames into the ECU and the plant, every one judged.

In-process (always): ``--frames`` seeded random and structured frames into each target (the
Python firmware, the C firmware, the plant) and ``--examples`` hypothesis-generated frame
sequences through the same checks (:mod:`abs_bench.faults.fuzz`: no crash, every WheelSpeed
answered by one valid command, the command never above the demand given, every bad frame
counted). With ``--bus`` also on a real bus: ``cangen`` and structured frames into a running
``abs-ecu``, and into a real-time run of ``abs-ecu`` with ``abs-plant``
(:mod:`abs_bench.faults.fuzz_bus`); ``--bus auto`` re-runs the command inside ``abs-bench
sandbox`` where there is no vcan0.

Prints the counts. Exit status: 0 every check held; 1 one did not (named); 2 bad input.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

from abs_bench import sandbox
from abs_bench.errors import BenchError
from abs_bench.faults.fuzz import FuzzCheckError, FuzzCounts, fuzz_random, hypothesis_sequences
from abs_bench.runs.buses import choose_bus
from abs_bench.runs.controllers import CORES


def _say(line: str) -> None:
    print(f"abs-bench fuzz: {line}", file=sys.stderr, flush=True)


def _print_counts(what: str, counts: FuzzCounts, wall_s: float) -> None:
    print(f"{what}: {counts.total_frames} frames in {wall_s:.1f} s "
          f"(slowest frame {counts.slowest_frame_us / 1000:.1f} ms)")
    for target in sorted(counts.frames):
        print(f"  {target:<11} {counts.frames[target]:>8} frames, "
              f"{counts.bad_frames.get(target, 0):>8} bad, "
              f"{counts.counted.get(target, 0):>8} of them counted")
    print(f"  commands checked: {counts.commands}; crashes: {counts.crashes}; "
          f"failed checks: {len(counts.failures)}")


def _do_fuzz(args: argparse.Namespace) -> int:
    cores = tuple(c.strip() for c in args.cores.split(",") if c.strip())
    if not cores or any(c not in CORES for c in cores):
        raise BenchError(f"Expected --cores among {', '.join(CORES)}, but got {args.cores!r}.")
    if args.frames < 0 or args.examples < 0:
        raise BenchError(f"Expected --frames and --examples >= 0, but got {args.frames} and "
                         f"{args.examples}.")
    bus = None
    if args.bus != "inprocess":
        choice = choose_bus(args.bus, _say)
        if choice.kind == "sandbox":
            return sandbox.rerun_inside(args.command_line, timeout_s=args.sandbox_timeout,
                                        log=_say)
        bus = choice.bus
    failures: list[str] = []
    start = time.perf_counter()
    counts = fuzz_random(args.frames, args.seed, cores=cores)
    _print_counts("random and structured frames", counts, time.perf_counter() - start)
    failures += counts.failures
    if counts.crashes:
        failures.append(f"{counts.crashes} crashes")
    if args.examples:
        start = time.perf_counter()
        try:
            sequences = hypothesis_sequences(args.examples, cores=cores)
        except FuzzCheckError as err:
            failures.append(f"hypothesis found a failing sequence: {err}")
        else:
            _print_counts(f"hypothesis: {args.examples} sequences", sequences,
                          time.perf_counter() - start)
    if bus is not None:
        from abs_bench.faults.fuzz_bus import fuzz_on_bus

        start = time.perf_counter()
        result = fuzz_on_bus(args.bus_frames, Path(args.out), args.seed, say=_say)
        print(f"on the bus: {result.total_sent} frames sent in "
              f"{time.perf_counter() - start:.1f} s")
        for name, sent in result.frames_sent.items():
            print(f"  {name:<40} {sent:>8}")
        print(f"  abs-ecu answered {result.commands} of {result.wheel_speed_frames} WheelSpeed "
              f"frames; abs-plant counted {result.plant_counted} of "
              f"{result.plant_command_frames} BrakeTorqueCmd frames; logger lost "
              f"{result.logger_dropped}")
        failures += result.failures
    for failure in failures:
        _say(f"check failed: {failure}")
    print("every check held" if not failures else f"{len(failures)} checks failed")
    return 0 if not failures else 1


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``fuzz`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "fuzz", description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help=help_line)
    parser.add_argument("--frames", type=int, default=100_000, metavar="N",
                        help="in-process frames per target (default 100000)")
    parser.add_argument("--examples", type=int, default=300, metavar="N",
                        help="hypothesis sequences (default 300)")
    parser.add_argument("--seed", type=int, default=0, metavar="N")
    parser.add_argument("--cores", default=",".join(CORES), metavar="LIST",
                        help="ECU cores to fuzz (default python,c)")
    parser.add_argument("--bus", default="inprocess", metavar="BUS",
                        help="inprocess (default), auto or socketcan:<channel> for the bus "
                             "fuzz as well (a fresh vcan is made for it)")
    parser.add_argument("--bus-frames", type=int, default=100_000, metavar="N",
                        help="frames into abs-ecu on the bus (a tenth as many into the plant)")
    parser.add_argument("--out", default="fuzz-out", metavar="DIR",
                        help="where the bus fuzz leaves its logs (default fuzz-out)")
    parser.add_argument("--sandbox-timeout", type=float, default=3600.0, metavar="S")
    parser.set_defaults(func=_do_fuzz)
