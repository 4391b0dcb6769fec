"""Campaign benchmarks that print their figures: ``python -m abs_bench.campaigns.benchmark``.

Three measurements, each printed by the program that made it (never asserted: the machine is
shared, and its load average, printed beside every figure, changes the wall times several-fold):

* ``stops --runs N``: N quarter-car stops (the C core's fused loop, a seeded sample of
  surfaces, μ-jumps, speeds and noise seeds) through ``abs-bench sweep``'s own code path on
  the local pool, into a Parquet dataset: the wall time, runs per second, the batch size the
  campaign chose, the peak resident memory of the client and of the largest worker, and what
  100 000 stops would take at the rate measured (said as such when N is smaller);
* ``scaling --runs N --workers 1 2``: the same stops on a Dask cluster started apart — a
  ``dask scheduler`` process and ``dask worker`` processes reached by the scheduler's address,
  as a user would start them — once per worker count: runs per second against workers;
* ``report --rows N``: a dataset of N synthetic rows (one real run's row, its scenario and
  outcome varied row by row, written as row groups), then ``abs-bench sweep report`` over it as
  a process of its own: its wall time and peak resident memory.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from abs_bench.campaigns.schedule import (
    CampaignOutcome,
    ClusterChoice,
    dask_distributed,
    plan,
    run_plan,
)
from abs_bench.campaigns.spec import Campaign, campaign_from_mapping

#: The stops' surfaces: every uniform road and two μ-jumps.
_SURFACES = ["dry_asphalt", "wet_asphalt", "cobblestone", "snow", "dry_asphalt,snow@20",
             "snow,dry_asphalt@20"]
#: Dask's scheduler settings a campaign's cluster should have (abs_bench.campaigns.schedule).
_SCHEDULER_ENV = {"DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1",
                  "DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION": "1.0"}
_HUNDRED_THOUSAND = 100_000


def stops_campaign(runs: int, name: str) -> Campaign:
    """``runs`` distinct quarter-car stops on the C core (module docstring)."""
    return campaign_from_mapping({
        "name": name, "sample": runs, "sample_seed": 1,
        "axes": {"surface": _SURFACES, "initial_speed_m_s": {"min": 10.0, "max": 40.0},
                 "noise_seed": {"min": 0, "max": 10**9}, "vehicle_speed_noise_m_s": [0.02],
                 "core": ["c"]}})


def _load() -> str:
    one, five, fifteen = os.getloadavg()
    return f"load average {one:.2f} {five:.2f} {fifteen:.2f}"


def _peak_mib(who: int) -> float:
    return resource.getrusage(who).ru_maxrss / 1024.0  # KiB on Linux


def _campaign_figures(outcome: CampaignOutcome) -> str:
    count = outcome.done + outcome.failed
    tally = outcome.tallies.get(("c", "inprocess"))
    cpu = f", {tally.task_cpu_s / tally.runs * 1e3:.1f} ms of CPU a run" if tally else ""
    return (f"{count} runs ({outcome.failed} failed) in {outcome.elapsed_s:.1f} s on "
            f"{outcome.workers} workers = {count / outcome.elapsed_s:.1f} runs/s{cpu}; "
            f"{outcome.tasks} tasks, {outcome.batch_reason}")


def _every_run_finished(outcome: CampaignOutcome, what: str) -> None:
    """A rate of failed runs measures nothing: the benchmark stops with the first error."""
    if outcome.failed or outcome.interrupted:
        first = outcome.errors[0] if outcome.errors else "interrupted"
        raise SystemExit(f"Expected every run of {what} to finish, but {outcome.failed} of "
                         f"{outcome.planned} failed (the first: {first}); no figure is "
                         "printed for it")


def _do_stops(args: argparse.Namespace, say: Callable[[str], None]) -> None:
    campaign = stops_campaign(args.runs, f"stops-{args.runs}")
    with tempfile.TemporaryDirectory(prefix="abs-bench-stops-") as scratch:
        root = Path(args.out) if args.out else Path(scratch)
        print(f"{args.runs} quarter-car stops, C core, local pool of {args.workers} workers; "
              f"before: {_load()}")
        start = time.perf_counter()
        todo = plan(campaign, root)
        planned_s = time.perf_counter() - start
        outcome = run_plan(todo, root, ClusterChoice(workers=args.workers), quiet=True,
                           say=say)
        total_s = time.perf_counter() - start
        dataset_mib = sum(p.stat().st_size for p in root.rglob("*.parquet")) / 2**20
    _every_run_finished(outcome, f"the {args.runs} stops")
    print(f"  {_campaign_figures(outcome)}")
    print(f"  whole campaign {total_s:.1f} s (planning and keying {planned_s:.1f} s, cluster "
          f"start and stop included); dataset {dataset_mib:.1f} MiB")
    print(f"  peak resident memory: client {_peak_mib(resource.RUSAGE_SELF):.0f} MiB, the "
          f"largest worker process {_peak_mib(resource.RUSAGE_CHILDREN):.0f} MiB")
    if args.runs < _HUNDRED_THOUSAND:
        rate = (outcome.done + outcome.failed) / outcome.elapsed_s
        print(f"  at this rate, {_HUNDRED_THOUSAND} stops would take "
              f"{_HUNDRED_THOUSAND / rate / 60:.1f} min (runs scale linearly: one batch after "
              "the other; the client holds the plan, a bounded window of tasks and one row "
              "group)")
    print(f"  after: {_load()}")


def _wait_for_file(path: Path, process: subprocess.Popen[bytes], within_s: float) -> None:
    deadline = time.monotonic() + within_s
    while not path.is_file():
        if process.poll() is not None or time.monotonic() > deadline:
            raise SystemExit(f"Expected the scheduler to write {path}, but it did not "
                             f"(exit status {process.poll()})")
        time.sleep(0.1)


def _start(argv: Sequence[str], log: Path) -> subprocess.Popen[bytes]:
    env = {**os.environ, **_SCHEDULER_ENV}
    with log.open("ab") as out:
        return subprocess.Popen(list(argv), stdout=out, stderr=subprocess.STDOUT, env=env,
                                start_new_session=True)


def _stop(process: subprocess.Popen[bytes]) -> None:
    process.terminate()
    try:
        process.wait(timeout=30)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait()


def _do_scaling(args: argparse.Namespace, say: Callable[[str], None]) -> None:
    client_type = dask_distributed().Client
    dask = shutil.which("dask", path=str(Path(sys.executable).parent)) or shutil.which("dask")
    if dask is None:
        raise SystemExit("Expected the dask command beside this Python (dask[distributed])")
    print(f"runs/s against workers: {args.runs} quarter-car stops a row, C core, on a Dask "
          "cluster started apart (dask scheduler, dask worker --nthreads 1 by address)")
    table = []
    with tempfile.TemporaryDirectory(prefix="abs-bench-scaling-") as scratch:
        here = Path(scratch)
        for workers in args.workers:
            info = here / f"scheduler-{workers}.json"
            log = here / "dask.log"
            scheduler = _start([dask, "scheduler", "--scheduler-file", str(info), "--port", "0",
                                "--no-dashboard"], log)
            worker = None
            try:
                _wait_for_file(info, scheduler, 60.0)
                worker = _start([dask, "worker", "--scheduler-file", str(info), "--nworkers",
                                 str(workers), "--nthreads", "1", "--no-dashboard"], log)
                with client_type(scheduler_file=str(info), timeout="60s") as client:
                    client.wait_for_workers(workers, timeout=120)
                    address = client.scheduler.address
                load = _load()
                campaign = stops_campaign(args.runs, f"scaling-{workers}")
                outcome = run_plan(plan(campaign, here / f"ds-{workers}"),
                                   here / f"ds-{workers}", ClusterChoice(address=address),
                                   quiet=True, say=say)
            finally:
                if worker is not None:
                    _stop(worker)
                _stop(scheduler)
            _every_run_finished(outcome, f"the cluster of {workers} worker processes")
            rate = (outcome.done + outcome.failed) / outcome.elapsed_s
            table.append((workers, outcome, rate, load))
            print(f"  {workers} worker processes at {address}: {_campaign_figures(outcome)}; "
                  f"{load} at the start")
    base = table[0][2]
    print("| worker processes | runs | s | runs/s | × the first | runs/s per worker | load at "
          "the start |")
    print("|---|---|---|---|---|---|---|")
    for workers, outcome, rate, load in table:
        print(f"| {workers} | {outcome.done + outcome.failed} | {outcome.elapsed_s:.1f} | "
              f"{rate:.1f} | {rate / base:.2f} | {rate / workers:.1f} | "
              f"{load.removeprefix('load average ')} |")


def _synthetic_dataset(root: Path, rows: int, say: Callable[[str], None]) -> None:
    """``rows`` rows in one campaign: a real run's row, varied (module docstring)."""
    import numpy as np
    import pyarrow as pa
    import pyarrow.parquet as pq

    from abs_bench.campaigns.dataset import partition_dir, rows_table
    from abs_bench.campaigns.execute import make_task, run_point
    from abs_bench.campaigns.keys import run_key, this_code

    code = this_code()
    spec = stops_campaign(1, "one").runs[0]
    template = run_point(make_task("synthetic", run_key(spec.parameters(), code), spec, code))
    if template["status"] != "ok":
        raise SystemExit(f"Expected the template run to finish, but: {template['error']}")
    schema = rows_table([template]).schema
    rng = np.random.default_rng(7)
    directory = partition_dir(root, "synthetic")
    directory.mkdir(parents=True)
    group = 50_000
    surfaces = np.array(_SURFACES[:4])
    with pq.ParquetWriter(directory / "part-synthetic.parquet", schema) as writer:
        for first in range(0, rows, group):
            n = min(group, rows - first)
            varied: dict[str, Any] = {
                "run_key": [f"{i:032x}" for i in range(first, first + n)],
                "scenario_surface": surfaces[rng.integers(0, len(surfaces), n)],
                "scenario_initial_speed_m_s": np.round(rng.uniform(10.0, 40.0, n), 3),
                "scenario_noise_seed": rng.integers(0, 10**9, n),
                "stopping_distance_m": rng.uniform(5.0, 200.0, n),
                "distance_over_constant_slip": rng.uniform(0.95, 1.3, n),
                "adhesion_utilisation": rng.uniform(0.6, 1.0, n),
            }
            columns = []
            for field in schema:
                if field.name in varied:
                    columns.append(pa.array(varied[field.name]).cast(field.type))
                else:
                    columns.append(pa.repeat(pa.scalar(template[field.name], field.type), n)
                                   if template[field.name] is not None
                                   else pa.nulls(n, field.type))
            writer.write_table(pa.Table.from_arrays(columns, schema=schema))
    say(f"wrote {rows} synthetic rows of {len(schema)} columns")


def _do_report(args: argparse.Namespace, say: Callable[[str], None]) -> None:
    with tempfile.TemporaryDirectory(prefix="abs-bench-report-") as scratch:
        root = Path(scratch) / "ds"
        start = time.perf_counter()
        _synthetic_dataset(root, args.rows, say)
        made_s = time.perf_counter() - start
        size_mib = sum(p.stat().st_size for p in root.rglob("*.parquet")) / 2**20
        print(f"a dataset of {args.rows} synthetic rows: {size_mib:.1f} MiB of Parquet, made "
              f"in {made_s:.1f} s; {_load()}")
        abs_bench = Path(sys.executable).parent / "abs-bench"
        command = ([str(abs_bench)] if abs_bench.is_file()
                   else [sys.executable, "-m", "abs_bench.cli"])
        before = _peak_mib(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        done = subprocess.run([*command, "sweep", "report", str(root), "--out",
                               str(Path(scratch) / "report")], capture_output=True, text=True)
        report_s = time.perf_counter() - start
        peak = _peak_mib(resource.RUSAGE_CHILDREN)
        if done.returncode != 0:
            raise SystemExit(f"Expected sweep report to succeed, but: {done.stderr.strip()}")
    print(f"  sweep report: {report_s:.1f} s, peak resident memory {peak:.0f} MiB"
          + (" (as large as the earlier largest child: read it as at most that)"
             if peak == before else "") + f"; {done.stdout.strip()}; after: {_load()}")


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m abs_bench.campaigns.benchmark",
                                     description=__doc__.split("\n\n", 1)[0] if __doc__ else None)
    commands = parser.add_subparsers(dest="what", required=True)
    stops = commands.add_parser("stops", help="N quarter-car stops on the local pool")
    stops.add_argument("--runs", type=int, default=_HUNDRED_THOUSAND)
    stops.add_argument("--workers", type=int, default=len(os.sched_getaffinity(0)))
    stops.add_argument("--out", metavar="DATASET", help="keep the dataset here (default: none)")
    scaling = commands.add_parser("scaling", help="runs/s against workers, a cluster apart")
    scaling.add_argument("--runs", type=int, default=2000)
    scaling.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    report = commands.add_parser("report", help="sweep report over N synthetic rows")
    report.add_argument("--rows", type=int, default=1_000_000)
    args = parser.parse_args(argv)
    for name in ("runs", "rows"):
        if getattr(args, name, 1) < 1:
            parser.error(f"Expected --{name} >= 1")
    if args.what == "scaling" and any(w < 1 for w in args.workers):
        parser.error("Expected --workers >= 1")

    def say(line: str) -> None:
        print(f"  ({line})", file=sys.stderr, flush=True)

    {"stops": _do_stops, "scaling": _do_scaling, "report": _do_report}[args.what](args, say)
    return 0


if __name__ == "__main__":
    sys.exit(main())
