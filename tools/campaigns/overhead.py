"""What Dask costs per run, measured: ``python -m abs_bench.campaigns.overhead [--dask ADDRESS]``.

Submits ``--tasks`` tasks that do nothing but return a row-sized mapping, through the same
client, submission and ``as_completed`` loop a campaign uses (:mod:`abs_bench.campaigns.schedule`),
and prints the wall time per task: the scheduler's and the transport's share of a run, which a
campaign's runs pay on top of their own time. Printed, never asserted (a shared machine).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Mapping, Sequence
from typing import Any

from abs_bench.campaigns.schedule import ClusterChoice, dask_client, dask_distributed, worker_count

#: Columns of a typical row (about 90 in a campaign's row).
_ROW_COLUMNS = 90


def empty_run(task: Mapping[str, Any]) -> dict[str, Any]:
    """A task that makes no run: its row, of the usual width, at once."""
    return {f"column_{i}": float(i) for i in range(_ROW_COLUMNS)} | {"run_key": task["run_key"]}


def measure(choice: ClusterChoice, tasks: int) -> tuple[float, int]:
    """(wall seconds per task, workers) for ``tasks`` empty tasks on ``choice``'s cluster."""
    as_completed = dask_distributed().as_completed
    with dask_client(choice, lambda line: print(line, file=sys.stderr)) as client:
        workers = worker_count(client)
        # Warm the workers up (imports, first deserialisation) outside the timing.
        client.gather(client.map(empty_run, [{"run_key": f"warm-{i}"} for i in range(workers)],
                                 pure=False))
        start = time.perf_counter()
        futures = [client.submit(empty_run, {"run_key": f"k{i}"}, key=f"abs-empty-{i}",
                                 retries=1, pure=False) for i in range(tasks)]
        for future in as_completed(futures):
            future.result()
            future.release()
        elapsed = time.perf_counter() - start
    return elapsed / tasks, workers


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m abs_bench.campaigns.overhead",
                                     description=__doc__)
    parser.add_argument("--dask", metavar="ADDRESS", help="a scheduler (default: local pool)")
    parser.add_argument("--workers", type=int, help="local pool size (default: cores)")
    parser.add_argument("--tasks", type=int, default=2000, help="tasks to time (2000)")
    args = parser.parse_args(argv)
    if args.tasks < 1:
        parser.error("Expected --tasks >= 1")
    per_task_s, workers = measure(ClusterChoice(args.dask, args.workers), args.tasks)
    print(f"{args.tasks} empty tasks on {workers} workers: {per_task_s * 1e3:.2f} ms of wall "
          f"time per task ({1.0 / per_task_s:.0f} tasks/s), i.e. "
          f"{per_task_s * workers * 1e3:.2f} ms of a worker per run")
    return 0


if __name__ == "__main__":
    sys.exit(main())
