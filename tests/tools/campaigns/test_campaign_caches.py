"""What a campaign keeps from one run to the next changes nothing: runs in one batch give the
rows they give alone, and the calibration's digest follows the calibration.

A worker runs a batch of runs one after the other in one process, and keeps what a run would
otherwise compute again (the calibration's digest: :func:`abs_bench.runs.controllers
.calibration_sha256`). Held here: two different runs in one batch, either way round, give the
rows each gives alone; a calibration loaded anew with another value gives another digest, the
digest of its own values, and the old one comes back with the old records.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import pytest

from abs_bench.campaigns.execute import make_task, run_point
from abs_bench.campaigns.keys import run_key, this_code
from abs_bench.campaigns.schedule import run_batch
from abs_bench.campaigns.spec import campaign_from_mapping
from abs_bench.runs import controllers
from abs_ecu import quarter_car_ecu
from abs_ecu.calibration import default_calibration

#: Columns a machine measures, and where and when a run ran.
MEASURED = ("wall_time_s", "task_wall_s", "task_cpu_s", "environment_syscall_us",
            "environment_clock_read_us", "worker", "recorded_at")


def _plain(row: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in row.items() if k not in MEASURED}


def _tasks() -> list[dict[str, Any]]:
    campaign = campaign_from_mapping({"name": "caches", "axes": {
        "surface": ["snow", "dry_asphalt,snow@20"], "initial_speed_m_s": [15.0, 30.0],
        "noise_seed": [1, 2], "vehicle_speed_noise_m_s": [0.02], "core": ["c"],
        "controller": ["flc-vzlc", "bang-bang"]}})
    code = this_code()
    specs = [campaign.runs[0], campaign.runs[-1]]
    assert specs[0].parameters() != specs[1].parameters()
    return [make_task(campaign.name, run_key(s.parameters(), code), s, code) for s in specs]


def test_runs_in_one_batch_give_the_rows_they_give_alone() -> None:
    tasks = _tasks()
    alone = [_plain(run_point(task)) for task in tasks]
    assert all(row["status"] == "ok" for row in alone)
    assert alone[0]["stopping_distance_m"] != alone[1]["stopping_distance_m"]
    for order in (tasks, tasks[::-1], [tasks[0], tasks[1], tasks[0]]):
        batch = [_plain(row) for row in run_batch(order)]
        assert batch == [alone[tasks.index(task)] for task in order]


def test_the_calibration_digest_follows_the_calibration(monkeypatch: pytest.MonkeyPatch) -> None:
    before = controllers.calibration_sha256()
    assert controllers.calibration_sha256() == before
    base = default_calibration()
    other = dataclasses.replace(base, slip_target_q15=base.slip_target_q15 + 1)
    monkeypatch.setattr(quarter_car_ecu, "default_calibration", lambda: other)
    changed = controllers.calibration_sha256()
    assert changed != before
    controllers._CALIBRATION_DIGESTS.clear()  # computed afresh from the records: the same
    assert controllers.calibration_sha256() == changed
    monkeypatch.setattr(quarter_car_ecu, "default_calibration", lambda: base)
    assert controllers.calibration_sha256() == before
