"""``abs-bench robustness``: the robustness campaign on the four-wheel car, in one report.

Runs the cases of :mod:`abs_bench.reports.robustness` (issue 21's stop on snow from 120 km/h,
braking from t = 0, with unlearned accelerometer offsets, grades, bias drift, a pumping
driver, μ-jumps, a μ-split, lost wheel speeds) in-process and judges each with r13's measures.
Writes ``robustness.md`` and ``robustness.json`` into ``--out``. ``--tyre``, ``--body``,
``--accelerometer`` and ``--actuator`` run every case on that car instead of the four-wheel
car's defaults (as ``abs-bench r13`` takes them; the bounds then take the tyre's own μ_peak).

``--ecu-cmd 'CMD …'`` judges another four-wheel ECU program instead (as ``abs-bench r13
--ecu-cmd`` takes it; ``docs/bus-contract.md`` says what it must do): each case starts CMD
afresh and runs it in lockstep with ``abs-plant`` over the bus (``--bus``: vcan0 where the
kernel has CAN, else the UML sandbox), one case after the other; each run's trace, summary
and ``bus.log`` are in ``--out``/``ecu-cmd/<case>``. ``--core pil`` does the same with the
four-wheel firmware as the Cortex-M4 image live under QEMU (``abs-pil-ecu --vehicle
four-wheel``, as ``abs-bench run --core pil`` starts it), its runs (with the target's
``pil.json``) in ``--out``/``pil/<case>``: the PIL verdict of every case.

Exit status: 0 when every case run passes, 1 when one fails (the report says which and why), 2
for bad input.
"""

from __future__ import annotations

import argparse
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from tqdm import tqdm

from abs_bench.errors import BenchError
from abs_bench.reports import r13, robustness
from abs_bench.reports.results import write_json
from abs_bench.runs import ecu_under_test
from abs_bench.runs.controllers import CORES, PIL_CORE
from abs_bench.runs.run_dir import clear_artefacts
from abs_plant.output_paths import writable_directory, write_text_replacing

#: Where the runs of ``--ecu-cmd`` and of ``--core pil`` go, in ``--out``.
ECU_CMD_RUNS = "ecu-cmd"
PIL_RUNS = "pil"


def run_job(job: tuple[str, str, r13.CarOptions]) -> dict[str, Any]:
    """One case by key on a core, on the car with the options (a process pool's job)."""
    key, core, car = job
    return robustness.run_case(_case(key, car), core)


def _case(key: str, car: r13.CarOptions) -> robustness.RobustnessCase:
    return next(c for c in robustness.cases(car) if c.key == key)


def _say(line: str) -> None:
    print(f"abs-bench robustness: {line}", file=sys.stderr)


def _do_robustness(args: argparse.Namespace) -> int:
    most = 8 * (os.cpu_count() or 1)  # processes a CPU: more only contend for it
    if not 1 <= args.jobs <= most:
        raise BenchError(f"Expected --jobs within [1, {most}], but got {args.jobs}.")
    keys = [c.key for c in robustness.cases()]
    chosen = keys if args.cases is None else [k.strip() for k in args.cases.split(",")]
    unknown = [k for k in chosen if k not in keys]
    if unknown or not chosen:
        raise BenchError(f"Expected --cases among {', '.join(keys)}, but got {unknown or ''}.")
    if args.ecu == ecu_under_test.EXTERNAL:
        raise BenchError("Expected --ecu-cmd, not --ecu external, with robustness (every case "
                         "starts the ECU afresh).")
    live = args.core == PIL_CORE
    if live and args.ecu_cmd is not None:
        raise BenchError("Expected --core pil or --ecu-cmd, not both (each names the ECU "
                         "under test).")
    if args.bus is not None and args.ecu_cmd is None and not live:
        raise BenchError(f"Expected --bus only with --ecu-cmd or --core pil (the bench's ECU "
                         f"runs in-process), but got --bus {args.bus}.")
    bus = None
    if args.ecu_cmd is not None or live:
        if args.ecu_cmd is not None:
            ecu_under_test.command_ecu_spec(args.ecu_cmd)  # a bad CMD is one line, now
        on = ecu_under_test.process_bus(args, live, _say)
        if isinstance(on, int):
            return on  # the exit status of the command re-run inside the sandbox
        bus = on
    car = r13.car_from_args(args)
    out = writable_directory(args.out)
    clear_artefacts(out, ["robustness.json", "robustness.md"])
    if bus is not None and live:
        # One bus, one target at a time.
        rows = [robustness.run_case_live(_case(key, car), bus, out / PIL_RUNS)
                for key in tqdm(chosen, desc="robustness pil", unit="run", file=sys.stderr,
                                delay=1.0, disable=None)]
    elif bus is not None:
        # One bus: CMD's runs one after the other.
        runs = out / ECU_CMD_RUNS
        rows = [robustness.run_case_over_bus(_case(key, car), args.ecu_cmd, bus, runs)
                for key in tqdm(chosen, desc="robustness", unit="run", file=sys.stderr,
                                delay=1.0, disable=None)]
    else:
        jobs = [(key, args.core, car) for key in chosen]
        with ProcessPoolExecutor(max_workers=args.jobs) as pool:
            rows = list(tqdm(pool.map(run_job, jobs), total=len(jobs), desc="robustness",
                             unit="run", file=sys.stderr, delay=1.0, disable=None))
    document: dict[str, Any] = {"cases": rows, "not_covered": [
        {"what": what, "why": why} for what, why in robustness.NOT_COVERED]}
    if car:
        document["car"] = dict(car)
    write_json(document, out / "robustness.json")
    write_text_replacing(out / "robustness.md", robustness.build_report(rows, car))
    width = max(len(row["key"]) for row in rows)
    for row in rows:
        verdict = "PASS" if row["passed"] else "FAIL: " + "; ".join(row["failed"])
        print(f"{row['key']:{width}s} {verdict}")
    print(f"report and JSON in {out.absolute()}")
    return 0 if all(row["passed"] for row in rows) else 1


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``robustness`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "robustness",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help=help_line,
    )
    parser.add_argument("--out", default="bench-out/robustness", metavar="DIR",
                        help="output directory (default: bench-out/robustness)")
    parser.add_argument("--core", choices=(*CORES, PIL_CORE), default="c",
                        help="the firmware core (default c, the faster), or pil: the "
                             "Cortex-M4 image live under QEMU on the bus, each case in "
                             "lockstep with abs-plant")
    parser.add_argument("--cases", metavar="KEYS",
                        help="comma-separated case keys (default: all)")
    parser.add_argument("--jobs", type=int, default=1, metavar="N",
                        help="runs in parallel processes (default 1; --ecu-cmd's run one "
                             "after the other on the one bus)")
    r13.add_car_arguments(parser)
    ecu_under_test.add_ecu_arguments(parser)
    parser.add_argument("--bus", metavar="BUS",
                        help="with --ecu-cmd or --core pil: auto (default: vcan0, else the "
                             "sandbox) or <interface>:<channel>")
    parser.add_argument("--sandbox-timeout", type=float, default=7200.0, metavar="S",
                        help="with --ecu-cmd or --core pil in the sandbox: stop it after S "
                             "seconds")
    parser.set_defaults(func=_do_robustness)
