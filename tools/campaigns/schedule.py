"""Running a campaign's runs in parallel: Dask's scheduler, retries and result transport.

Every campaign runs through one code path, a :class:`distributed.Client`:

* by default on a **local pool**: a :class:`distributed.LocalCluster` of single-threaded worker
  processes, one per core this process may use (``--workers N`` to choose);
* ``--dask local``: the same local cluster, announced (its scheduler's address, and its
  dashboard where ``bokeh`` is installed) so it can be watched;
* ``--dask tcp://HOST:8786``: an existing cluster's scheduler.

Each run is one task (:func:`abs_bench.campaigns.execute.run_point`), keyed ``abs-run-<run
key>``; its row comes back through Dask and is written by this process
(:class:`~abs_bench.campaigns.dataset.DatasetWriter`) as it arrives. Failures are Dask's:

* a task that raises is retried once (``retries=1``), then its row records the error;
* a worker that dies under a task (killed, out of memory) loses that task only: the scheduler
  runs it again elsewhere, and after a second death (``allowed-failures = 1``) gives up with
  :class:`distributed.KilledWorker`, which the row records. The local cluster is configured so;
  an existing cluster follows its scheduler's configuration (start it with
  ``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=1`` and ``…__WORKER_SATURATION=1.0`` to get
  the same). ``worker-saturation = 1.0`` sends a worker one task at a time, so that a death
  blames only the task it was running, not one merely queued there.

Ctrl-C (or SIGTERM) cancels what has not finished and keeps what has: the rows already
returned are written before the command exits, and the same command resumes.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from tqdm import tqdm

from abs_bench.campaigns import CampaignError
from abs_bench.campaigns.dataset import DatasetWriter, existing_runs
from abs_bench.campaigns.execute import failed_row, make_task, run_point
from abs_bench.campaigns.keys import CodeIdentity, run_key, this_code
from abs_bench.campaigns.spec import Campaign
from abs_bench.errors import TerminatedError

#: The task a worker runs: task mapping → row.
Task = Callable[[Mapping[str, Any]], dict[str, Any]]

LOCAL = "local"
#: Scheduler settings of the local cluster (module docstring).
_LOCAL_SCHEDULER_CONFIG = {
    "distributed.scheduler.allowed-failures": 1,
    "distributed.scheduler.worker-saturation": 1.0,
}


@dataclass(frozen=True)
class ClusterChoice:
    """Where the runs go.

    Attributes
    ----------
    address : str or None
        None for the local pool, ``local`` for an announced local cluster, else a scheduler's
        address (``tcp://HOST:8786``).
    workers : int or None
        Worker processes of a local cluster (default: one per usable core).
    """

    address: str | None = None
    workers: int | None = None

    @property
    def local(self) -> bool:
        return self.address in (None, LOCAL)


def usable_cores() -> int:
    return len(os.sched_getaffinity(0))


@contextlib.contextmanager
def _ignoring_sigint() -> Iterator[None]:
    """SIGINT ignored while the local workers start: they inherit it, so a Ctrl-C in the
    terminal reaches this process only, which then stops them in order."""
    try:
        before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, before)


@contextlib.contextmanager
def dask_client(choice: ClusterChoice, say: Callable[[str], None]) -> Iterator[Any]:
    """A connected :class:`distributed.Client` (the local cluster started and stopped here).

    Raises
    ------
    CampaignError
        The scheduler cannot be reached.
    """
    import dask

    distributed = dask_distributed()
    # Dask's own log lines (a worker restarted, a task cancelled) are not the user's news: the
    # rows say what happened. DASK_LOGGING__DISTRIBUTED brings them back.
    level = os.environ.get("DASK_LOGGING__DISTRIBUTED", "error").upper()
    logging.getLogger("distributed").setLevel(level)
    if not choice.local:
        try:
            client = distributed.Client(choice.address, timeout="20s")
        except (OSError, TimeoutError, ValueError) as err:
            raise CampaignError(f"Expected a Dask scheduler at {choice.address}, but cannot "
                                f"connect: {err}") from err
        with client:
            yield client
        return
    workers = choice.workers or usable_cores()
    with dask.config.set(_LOCAL_SCHEDULER_CONFIG), _ignoring_sigint():
        cluster = distributed.LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True,
            dashboard_address=":0" if choice.address == LOCAL and _has_bokeh() else None,
            silence_logs=getattr(logging, level, logging.ERROR))
    with cluster, distributed.Client(cluster) as client:
        if choice.address == LOCAL:
            board = cluster.dashboard_link if _has_bokeh() else "none (install bokeh)"
            say(f"local Dask cluster: scheduler {cluster.scheduler_address}, {workers} worker "
                f"processes, dashboard {board}")
        yield client


def dask_distributed() -> Any:
    """``dask.distributed``, imported when first needed (it takes a while; it has no types)."""
    import distributed

    return distributed


def _has_bokeh() -> bool:
    try:
        import bokeh  # noqa: F401
    except ImportError:
        return False
    return True


def worker_count(client: Any) -> int:
    """Threads across the cluster's workers: how many runs go at once."""
    return int(sum(client.nthreads().values()))


@dataclass(frozen=True)
class Plan:
    """A campaign's runs against the dataset: which to run, which are there already.

    Attributes
    ----------
    campaign : Campaign
    code : CodeIdentity
        The code the keys name.
    todo : list of task mappings
        The runs to make (:func:`~abs_bench.campaigns.execute.make_task`).
    skipped : int
        Runs already in the dataset.
    kept_failed : int
        Of those, runs whose row says they failed (skipped unless ``retry_failed``).
    """

    campaign: Campaign
    code: CodeIdentity
    todo: list[dict[str, Any]]
    skipped: int
    kept_failed: int

    def lines(self, root: Path) -> list[str]:
        """What the command is about to do, for the terminal."""
        campaign = self.campaign
        size = "" if campaign.sample is None else (
            " (a sample" + ("" if campaign.product_size is None
                            else f" of a product of {campaign.product_size}") + ")")
        lines = [f"campaign {campaign.name}: {len(campaign.runs)} runs{size}; {self.skipped} "
                 f"already in {root}, {len(self.todo)} to run"]
        if self.kept_failed:
            lines.append(f"  {self.kept_failed} of those already there failed "
                         "(--retry-failed runs them again)")
        return lines


def plan(campaign: Campaign, root: Path, *, retry_failed: bool = False,
         code: CodeIdentity | None = None) -> Plan:
    """Key every run and leave out those the dataset has (failed ones too, unless
    ``retry_failed``)."""
    code = code or this_code()
    tasks = [make_task(campaign.name, run_key(spec.parameters(), code), spec, code)
             for spec in campaign.runs]
    have = existing_runs(root, campaign.name)
    todo = [t for t in tasks
            if t["run_key"] not in have or (retry_failed and not have[t["run_key"]])]
    kept_failed = 0 if retry_failed else sum(
        1 for t in tasks if have.get(t["run_key"]) is False)
    return Plan(campaign, code, todo, len(tasks) - len(todo), kept_failed)


@dataclass
class CampaignOutcome:
    """What a campaign run did, for the closing lines and the exit status."""

    planned: int
    done: int = 0
    failed: int = 0
    interrupted: bool = False
    elapsed_s: float = 0.0
    workers: int = 0
    #: Per finished run, the columns the closing figures need (:data:`_TALLIED`), not the row.
    rows: list[dict[str, Any]] = field(default_factory=list)

    @property
    def not_run(self) -> int:
        return self.planned - self.done - self.failed


def run_plan(
    todo: Plan,
    root: Path,
    choice: ClusterChoice,
    *,
    quiet: bool = False,
    say: Callable[[str], None] = lambda line: print(line, file=sys.stderr),
    task: Task = run_point,
    outcome: CampaignOutcome | None = None,
) -> CampaignOutcome:
    """Make the plan's runs on the cluster; write their rows as they arrive.

    Parameters
    ----------
    todo : Plan
    root : Path
        The dataset's directory.
    choice : ClusterChoice
    quiet : bool
        No progress bar.
    say : callable
        Receives the lines that are not the bar.
    task : callable
        What a worker runs for each run (default :func:`run_point`).
    outcome : CampaignOutcome, optional
        Filled in as the runs finish, also when interrupted (the caller keeps it).

    Raises
    ------
    KeyboardInterrupt, TerminatedError
        Passed on once the unfinished runs are cancelled and the finished ones written.
    """
    outcome = outcome or CampaignOutcome(planned=len(todo.todo))
    if not todo.todo:
        return outcome
    by_key = {f"abs-run-{t['run_key']}": t for t in todo.todo}
    with DatasetWriter(root, todo.campaign.name) as writer, dask_client(choice, say) as client:
        outcome.workers = worker_count(client)
        _gather(client, by_key, task, writer, outcome, quiet=quiet, label=todo.campaign.name)
    return outcome


def _gather(client: Any, by_key: Mapping[str, Mapping[str, Any]], task: Task,
            writer: DatasetWriter, outcome: CampaignOutcome, *, quiet: bool, label: str) -> None:
    as_completed = dask_distributed().as_completed
    start = time.perf_counter()
    futures = [client.submit(task, t, key=key, retries=1, pure=False)
               for key, t in by_key.items()]
    bar = tqdm(total=len(futures), unit="run", desc=label, disable=quiet or None,
               file=sys.stderr, smoothing=0.05, dynamic_ncols=True)
    try:
        for future in as_completed(futures):
            row = _row_of(future, by_key[future.key])
            future.release()
            writer.add(row)
            outcome.rows.append({k: row.get(k) for k in _TALLIED})
            if row["status"] == "ok":
                outcome.done += 1
            else:
                outcome.failed += 1
            bar.update(1)
    except (KeyboardInterrupt, TerminatedError):
        outcome.interrupted = True
        client.cancel(futures)
        raise
    finally:
        outcome.elapsed_s = time.perf_counter() - start
        bar.close()


#: What a campaign keeps of each row in memory (the dataset has the rest).
_TALLIED = ("run_key", "status", "error", "core", "bus_mode", "wall_time_s", "task_wall_s",
            "task_cpu_s",
            "ticks")


def _row_of(future: Any, task: Mapping[str, Any]) -> dict[str, Any]:
    """The task's row, or a failed row saying what Dask said (after its retries)."""
    try:
        row: dict[str, Any] = future.result()
    except Exception as err:  # whatever the task raised after its retry, or KilledWorker
        first = str(err).split(". ")[0] if str(err) else ""
        return failed_row(task, f"{type(err).__name__}: {first}" if first
                          else type(err).__name__)
    return row


def throughput_lines(outcome: CampaignOutcome) -> list[str]:
    """The measured figures of a campaign run: runs per second overall, per worker, per core.

    * overall: runs finished over the wall time from the first submission to the last row;
    * per firmware core and bus: one CPU core's rate, 1 / the mean wall time of the run itself
      (in-process: the loop of plant, codec and firmware), the time per control tick, and what
      a worker spent per run in all (the task: its set-up, a sandbox's boot, the row), and the
      CPU time of that task: what a run costs a core of its own, where the wall times also
      count the other work of a shared machine;
    * the rest of a worker's time per run (scheduling, transport, start-up, idle workers at the
      end): workers × wall time minus the tasks' own time, per run.
    """
    ok = [r for r in outcome.rows if r.get("status") == "ok"]
    if not outcome.rows or outcome.elapsed_s <= 0:
        return []
    count = len(outcome.rows)
    rate = count / outcome.elapsed_s
    lines = [f"{count} runs in {outcome.elapsed_s:.1f} s on {outcome.workers} workers: "
             f"{rate:.2f} runs/s, {rate / max(1, outcome.workers):.2f} runs/s per worker"]
    for core, bus in sorted({(str(r.get("core")), str(r.get("bus_mode"))) for r in ok}):
        mine = [r for r in ok if (str(r.get("core")), str(r.get("bus_mode"))) == (core, bus)]
        wall = sum(float(r.get("wall_time_s") or 0.0) for r in mine)
        task = sum(float(r.get("task_wall_s") or 0.0) for r in mine)
        cpu = sum(float(r.get("task_cpu_s") or 0.0) for r in mine)
        ticks = sum(int(r.get("ticks") or 0) for r in mine)
        if wall <= 0 or ticks <= 0:
            continue
        lines.append(
            f"  core {core}, bus {bus}: {len(mine)} runs, {wall / len(mine):.3f} s per run = "
            f"{len(mine) / wall:.2f} runs/s per CPU core, {wall / ticks * 1e6:.1f} µs per "
            f"control tick ({ticks / len(mine):.0f} ticks a run); {task / len(mine):.3f} s "
            f"per task, of which {cpu / len(mine):.3f} s CPU time"
            + (f" = {len(mine) / cpu:.2f} runs/s per core had it a core to itself"
               if cpu > 0 else ""))
    task_s = sum(float(r.get("task_wall_s") or 0.0) for r in ok)
    if ok and outcome.workers:
        spare = (outcome.elapsed_s * outcome.workers - task_s) / count
        lines.append(f"  besides its task, each run cost {spare * 1e3:.1f} ms of a worker "
                     "(scheduling, transport, start-up and idle workers at the end)")
    return lines
