"""Several runs a Dask task: the dataset is the same whatever the batch size, and a failure in a
batch costs that run only.

* the same campaign with one run a task, three, and the measured batch size writes the same
  rows (every value but those that measure the machine) in the same order, the plan's;
* the batch size chosen from the measured costs keeps the scheduling under its share, and
  never leaves workers without work at the end;
* in a batch, a run that raises is tried once more and then recorded as failed, and a run
  that kills its worker is found (its batch is run again one run a task) while the others of
  its batch finish.
"""

from __future__ import annotations

import functools
import os
import signal
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import cloudpickle
import pyarrow.parquet as pq
import pytest

from abs_bench.campaigns.execute import run_point
from abs_bench.campaigns.schedule import (
    SCHEDULING_SHARE_MAX,
    ClusterChoice,
    batch_size,
    plan,
    run_plan,
)
from abs_bench.campaigns.spec import campaign_from_mapping

cloudpickle.register_pickle_by_value(sys.modules[__name__])

#: As in tests/tools/campaigns/test_sweep_runs.py: the columns that measure the machine, or say
#: where and when.
MACHINE_COLUMNS = {"wall_time_s", "task_wall_s", "task_cpu_s", "environment_syscall_us",
                   "environment_clock_read_us", "worker", "recorded_at"}

SEVEN = {"name": "seven", "scenario": {"end_time_s": 0.3},
         "axes": {"initial_speed_m_s": [18.0, 21.0, 24.0, 27.0, 30.0, 33.0, 36.0],
                  "vehicle_speed_noise_m_s": [0.05], "core": ["c"]}}


def _dataset_rows(root: Path) -> list[dict[str, Any]]:
    """Every row of the dataset in file order, then row order: the dataset's order."""
    rows: list[dict[str, Any]] = []
    for path in sorted(root.glob("campaign=*/*.parquet")):
        rows += pq.read_table(path).to_pylist()
    return [{k: v for k, v in r.items() if k not in MACHINE_COLUMNS} for r in rows]


@pytest.fixture(scope="module")
def seven_plan(tmp_path_factory: pytest.TempPathFactory) -> Any:
    return plan(campaign_from_mapping(SEVEN), tmp_path_factory.mktemp("empty"))


@pytest.mark.slow
def test_the_rows_and_their_order_do_not_depend_on_the_batch_size(
        seven_plan: Any, tmp_path: Path) -> None:
    datasets = {}
    for batch in (1, 3, None):
        root = tmp_path / f"batch-{batch}"
        outcome = run_plan(seven_plan, root, ClusterChoice(workers=2), quiet=True, batch=batch)
        assert (outcome.done, outcome.failed) == (7, 0)
        datasets[batch] = _dataset_rows(root)
    one = datasets[1]
    assert [r["run_key"] for r in one] == [t["run_key"] for t in seven_plan.todo]
    assert len({r["stopping_distance_m"] for r in one}) == 7  # seven different runs
    assert datasets[3] == one
    assert datasets[None] == one


def test_the_measured_batch_keeps_scheduling_under_its_share() -> None:
    # 20 ms a run, 14 ms a task: one run a task is 41 % scheduling; 14 runs make it 4.8 %.
    batch, why = batch_size(0.020, 0.014, remaining=100_000, workers=2)
    assert batch == 14 and "14 runs a task" in why
    assert 0.014 / (0.014 + batch * 0.020) < SCHEDULING_SHARE_MAX
    assert 0.014 / (0.014 + (batch - 1) * 0.020) >= SCHEDULING_SHARE_MAX
    # Few runs left: smaller batches, so that both workers have some to the end.
    small, why = batch_size(0.020, 0.014, remaining=40, workers=2)
    assert small == 5 and "every worker has work" in why
    # A run dearer than its scheduling: one a task.
    assert batch_size(2.0, 0.014, remaining=1000, workers=2)[0] == 1


def _failing(markers: str, fails: Mapping[str, tuple[str, int]], task: Mapping[str, Any]
             ) -> dict[str, Any]:
    """``run_point``, but a victim raises, or kills its worker, a given number of times."""
    how, times = fails.get(task["run_key"], ("", 0))
    done = len(list(Path(markers).glob(f"{task['run_key']}-*")))
    if done < times:
        (Path(markers) / f"{task['run_key']}-{done}").touch()
        if how == "kill":
            os.kill(os.getpid(), signal.SIGKILL)
        raise RuntimeError(f"simulated failure {done + 1}")
    return run_point(task)


@pytest.mark.slow
def test_a_run_that_fails_in_a_batch_costs_that_run_only(seven_plan: Any, tmp_path: Path
                                                         ) -> None:
    keys = [t["run_key"] for t in seven_plan.todo]
    markers = tmp_path / "markers"
    markers.mkdir()
    # keys[2] raises every time it is tried, not just twice: a worker killed by keys[5] may
    # hold the finished rows of another batch, which Dask then computes again; a victim that
    # raised only twice would then be made on its third try (seen in CI under load).
    fails = {keys[1]: ("raise", 1), keys[2]: ("raise", 99), keys[5]: ("kill", 9)}
    task = functools.partial(_failing, str(markers), fails)
    outcome = run_plan(seven_plan, tmp_path / "ds", ClusterChoice(workers=2), quiet=True,
                       task=task, batch=4)
    rows = _dataset_rows(tmp_path / "ds")
    assert [r["run_key"] for r in rows] == keys, "every run once, in the plan's order"
    status = {r["run_key"]: (r["status"], r["error"]) for r in rows}
    assert status[keys[1]] == ("ok", None), "raised once, then made on its second try"
    tries = len(list(markers.glob(f"{keys[2]}-*")))
    assert tries % 2 == 0 and tries >= 2, "each time its batch ran: tried, then once more"
    assert status[keys[2]] == ("failed", f"RuntimeError: simulated failure {tries}")
    assert status[keys[5]][0] == "failed" and "KilledWorker" in str(status[keys[5]][1])
    assert all(status[k] == ("ok", None) for k in (keys[0], keys[3], keys[4], keys[6]))
    assert (outcome.done, outcome.failed) == (5, 2)
    # The batch of the killer (runs 4 to 6) was run again one run a task.
    assert outcome.tasks == 2 + 3
