"""Campaigns run for real, on tiny campaigns: Dask and the local pool agree, and nothing is lost.

* the local pool and an existing Dask cluster (a LocalCluster of two worker processes, reached
  by its scheduler's address) give the same dataset: the same rows with the same values, but
  for the columns that measure the machine;
* a row carries ``abs-bench run``'s ``summary.json`` for the same run, key by key, with faults
  too (``abs-bench run --bus inprocess --fault …``'s);
* a campaign run again skips what the dataset has, and runs only what is new;
* a worker killed under a run loses that run only: the run is retried once, and recorded as
  failed (KilledWorker) when the retry dies too; a task that raises is retried once the same way;
* Ctrl-C stops the campaign with what finished kept, and the same command resumes;
* the report is written from the dataset, and a worst case's command makes that run again,
  a faulted one with its ``--fault`` options.
"""

from __future__ import annotations

import argparse
import functools
import json
import os
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

import cloudpickle
import pytest

from abs_bench.campaigns.dataset import DatasetWriter, read_rows
from abs_bench.campaigns.execute import FAULT_HITS_COLUMN, make_task, run_point
from abs_bench.campaigns.keys import run_key, this_code
from abs_bench.campaigns.report import write_report
from abs_bench.campaigns.rows import flatten
from abs_bench.campaigns.schedule import ClusterChoice, plan, run_plan
from abs_bench.campaigns.spec import RunSpec, campaign_from_mapping
from abs_bench.cli import main
from abs_bench.cli.run import run_one
from abs_bench.runs.buses import BusChoice
from abs_plant.scenario import Scenario

# The worker processes cannot import this test module: its task wrappers travel by value.
cloudpickle.register_pickle_by_value(sys.modules[__name__])

#: Columns that measure the machine or name where and when a run ran: they differ between two
#: runs of the same point on the same code. Everything else must be equal.
MACHINE_COLUMNS = {"wall_time_s", "task_wall_s", "task_cpu_s", "environment_syscall_us",
                   "environment_clock_read_us", "worker", "recorded_at"}

TINY = {
    "name": "tiny",
    "scenario": {"end_time_s": 0.4},
    "axes": {
        "surface": ["dry_asphalt", "dry_asphalt,snow@5"],
        "initial_speed_m_s": [25.0],
        "controller": ["flc-vzlc", {"name": "pid", "settings": {"kp_dnm": [50000]}}],
        "core": ["python", "c"],
    },
}


def _write(path: Path, mapping: Mapping[str, Any]) -> Path:
    path.write_text(json.dumps(mapping))
    return path


def _comparable(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return sorted(({k: v for k, v in r.items() if k not in MACHINE_COLUMNS} for r in rows),
                  key=lambda r: str(r["run_key"]))


@pytest.fixture(scope="module")
def local_dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny campaign on the default local pool (two worker processes here)."""
    where = tmp_path_factory.mktemp("local")
    assert main(["sweep", "-f", str(_write(where / "tiny.json", TINY)), "--out",
                 str(where / "ds"), "--workers", "2", "--quiet"]) == 0
    return where / "ds"


@pytest.mark.slow
def test_a_dask_cluster_gives_the_same_dataset_as_the_local_pool(
        local_dataset: Path, tmp_path: Path) -> None:
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        assert len(client.nthreads()) == 2
        assert main(["sweep", "-f", str(_write(tmp_path / "tiny.json", TINY)), "--out",
                     str(tmp_path / "ds"), "--dask", cluster.scheduler_address,
                     "--quiet"]) == 0
    here, there = read_rows(local_dataset, "tiny"), read_rows(tmp_path / "ds", "tiny")
    assert len(here) == len(there) == 8
    assert all(r["status"] == "ok" for r in here + there)
    assert _comparable(here) == _comparable(there)
    compared = set(_comparable(here)[0])
    assert {"stopping_distance_m", "adhesion_utilisation", "rise_time_s", "frames_logged",
            "distance_over_constant_slip", "scenario_surface", "ecu_final_state"} <= compared
    # The two cores are one firmware: the same figures, run by run.
    by_point: dict[tuple[str, str], set[float]] = {}
    for row in here:
        point = (row["scenario_surface"], row["controller_label"])
        by_point.setdefault(point, set()).add(row["stopping_distance_m"])
    assert all(len(distances) == 1 for distances in by_point.values())


@pytest.mark.parametrize("secoc", ["off", "on"])
def test_a_row_carries_the_summary_json_of_the_same_run(tmp_path: Path, secoc: str) -> None:
    spec = RunSpec(Scenario(end_time_s=0.3), "pid", settings=(("kp_dnm", 50000),), core="c",
                   secoc=secoc)
    code = this_code()
    row = run_point(make_task("t", run_key(spec.parameters(), code), spec, code))
    args = argparse.Namespace(controller="pid", core="c", torque_nm=None, mode="lockstep",
                              log_format="log", quiet=True, no_plots=True, setting_pid_kp=5000.0,
                              secoc=secoc, secoc_key=None)
    run_one("dry", spec.scenario, BusChoice("inprocess"), args, tmp_path)
    summary = flatten(json.loads((tmp_path / "summary.json").read_text()))
    # Each run is a SecOC session of its own, whose freshness starts afresh: nothing differs.
    differing = {k: (v, row.get(k)) for k, v in summary.items()
                 if k not in MACHINE_COLUMNS and row.get(k) != v}
    assert not differing
    assert row["status"] == "ok" and row["error"] is None and row["secoc_mode"] == secoc
    assert row["firmware_hash"] == code.firmware_hash
    assert (row.get("secoc_commands_authentic") or 0) > 0 if secoc == "on" else (
        "secoc_commands_authentic" not in row)


#: A schedule whose faults hit frames within a 0.3 s run, on both directions of the link.
FAULTS = ("drop:WheelSpeed:rate=0.3:from=0.05:seed=2", "delay:BrakeTorqueCmd:by=2ms:from=0.1")


def test_a_faulted_row_carries_the_summary_json_of_abs_bench_run_with_faults(
        tmp_path: Path) -> None:
    spec = RunSpec(Scenario(end_time_s=0.3), "pid", core="c", faults=FAULTS)
    code = this_code()
    row = run_point(make_task("t", run_key(spec.parameters(), code), spec, code))
    fault_options = [word for text in FAULTS for word in ("--fault", text)]
    assert main(["run", "--bus", "inprocess", "--controller", "pid", "--core", "c",
                 "--end-time", "0.3", *fault_options, "--out", str(tmp_path), "--no-plots",
                 "--quiet"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    # The summary's per-fault records are the row's fault_hits: faults names the schedule.
    assert row[FAULT_HITS_COLUMN] == flatten({"f": summary.pop("faults")})["f"]
    assert json.loads(row["faults"]) == list(FAULTS)
    flat = flatten(summary)
    differing = {k: (v, row.get(k)) for k, v in flat.items()
                 if k not in MACHINE_COLUMNS and row.get(k) != v}
    assert not differing
    assert {"fault_link_via", "fault_link_sent_PLANT", "ecu_frames_logged",
            "frames_lost_by_loggers", "scenario_faults"} <= set(flat)
    assert row["status"] == "ok" and row["fault_link_via"] == "inprocess"
    hits = json.loads(row[FAULT_HITS_COLUMN])
    assert [h["fault"] for h in hits] == list(FAULTS) and all(h["hit"] > 0 for h in hits)
    # The fault-free run of the same point is another run, with other figures.
    clean = RunSpec(Scenario(end_time_s=0.3), "pid", core="c")
    clean_row = run_point(make_task("t", run_key(clean.parameters(), code), clean, code))
    assert clean_row["run_key"] != row["run_key"] and clean_row["faults"] == "[]"
    assert FAULT_HITS_COLUMN not in clean_row and "fault_link_via" not in clean_row
    assert clean_row["received_commands"] != row["received_commands"]


def test_a_campaign_run_again_skips_what_the_dataset_has(local_dataset: Path, tmp_path: Path,
                                                          capsys: pytest.CaptureFixture[str]
                                                          ) -> None:
    files = sorted(local_dataset.rglob("*.parquet"))
    path = _write(tmp_path / "tiny.json", TINY)
    assert main(["sweep", "-f", str(path), "--out", str(local_dataset), "--quiet"]) == 0
    assert "8 already in" in capsys.readouterr().out
    assert sorted(local_dataset.rglob("*.parquet")) == files
    grown = {**TINY, "axes": {**TINY["axes"], "initial_speed_m_s": [25.0, 20.0]}}
    todo = plan(campaign_from_mapping(grown), local_dataset)
    assert (todo.skipped, len(todo.todo)) == (8, 8)
    assert {t["parameters"]["scenario"]["initial_speed_m_s"] for t in todo.todo} == {20.0}


# -- failures -----------------------------------------------------------------------------------


def _deaths(markers: Path, key: str) -> int:
    return len(list(markers.glob(f"{key}-*")))


def dying_task(markers: str, dies: Mapping[str, int], task: Mapping[str, Any]
               ) -> dict[str, Any]:
    """``run_point``, but the worker running a victim kills itself ``dies[key]`` times."""
    key = task["run_key"]
    done = _deaths(Path(markers), key)
    if done < dies.get(key, 0):
        (Path(markers) / f"{key}-{done}").touch()
        os.kill(os.getpid(), signal.SIGKILL)
    return run_point(task)


def raising_task(markers: str, raises: Mapping[str, int], task: Mapping[str, Any]
                 ) -> dict[str, Any]:
    """``run_point``, but a victim raises ``raises[key]`` times first."""
    key = task["run_key"]
    done = _deaths(Path(markers), key)
    if done < raises.get(key, 0):
        (Path(markers) / f"{key}-{done}").touch()
        raise RuntimeError(f"simulated failure {done + 1}")
    return run_point(task)


@pytest.fixture(scope="module")
def small_plan(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Any]:
    campaign = campaign_from_mapping({"name": "small", "scenario": {"end_time_s": 0.3},
                                      "axes": {"initial_speed_m_s": [20.0, 24.0, 28.0, 32.0],
                                               "core": ["c"]}})
    yield plan(campaign, tmp_path_factory.mktemp("empty"))


@pytest.mark.slow
@pytest.mark.parametrize("wrapper", [dying_task, raising_task], ids=["killed", "raising"])
def test_a_failing_run_is_retried_once_then_recorded_as_failed(
        wrapper: Any, small_plan: Any, tmp_path: Path) -> None:
    once, twice = (t["run_key"] for t in small_plan.todo[:2])
    markers = tmp_path / "markers"
    markers.mkdir()
    task = functools.partial(wrapper, str(markers), {once: 1, twice: 2})
    outcome = run_plan(small_plan, tmp_path / "ds", ClusterChoice(workers=2), quiet=True,
                       task=task)
    rows = {r["run_key"]: r for r in read_rows(tmp_path / "ds", "small")}
    assert len(rows) == 4 and (outcome.done, outcome.failed) == (3, 1)
    assert _deaths(markers, once) == 1 and rows[once]["status"] == "ok"
    assert _deaths(markers, twice) == 2, "the run was tried twice: retried once"
    assert rows[twice]["status"] == "failed"
    expected = "KilledWorker" if wrapper is dying_task else "simulated failure 2"
    assert expected in rows[twice]["error"]
    assert rows[twice]["stopping_distance_m"] is None
    assert rows[twice]["scenario_initial_speed_m_s"] == 24.0  # a failed row names its run
    others = [r for k, r in rows.items() if k != twice]
    assert all(r["status"] == "ok" and r["stopping_distance_m"] > 0 for r in others)
    # A run again leaves the failed run alone, unless asked.
    assert plan(small_plan.campaign, tmp_path / "ds").todo == []
    again = plan(small_plan.campaign, tmp_path / "ds", retry_failed=True)
    assert [t["run_key"] for t in again.todo] == [twice]


def _group_gone(pgid: int, within_s: float) -> bool:
    """Whether every process of the group has ended (zombies reaped) within ``within_s``."""
    deadline = time.monotonic() + within_s
    while time.monotonic() < deadline:
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return True
        time.sleep(0.2)
    return False


@pytest.mark.slow
def test_ctrl_c_keeps_what_finished_and_the_same_command_resumes(tmp_path: Path) -> None:
    argv = [sys.executable, "-m", "abs_bench.cli", "sweep", "--name", "long", "--out",
            str(tmp_path / "ds"), "--end-time", "1.0", "--speed", *map(str, range(10, 30)),
            "--seed", *map(str, range(200)), "--vehicle-noise", "0.05", "--quiet"]
    # SIGINT at its default in the campaign, as in a terminal's foreground job: a disposition
    # of SIG_IGN inherited from the test process would make the Ctrl-C below do nothing (in two
    # whole-suite runs the campaign ran to its end, exit 0, ignoring it).
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    # The first file is renamed into place after DatasetWriter's file_s (30 s) of rows, or
    # when the campaign ends: 800 runs (76 ms each, two workers) ended inside those 30 s on
    # one CI machine, and the Ctrl-C then hit a finished process. 4000 runs take minutes on
    # any machine, so the Ctrl-C lands mid-campaign.
    deadline = time.monotonic() + 120
    while not list((tmp_path / "ds").rglob("*.parquet")) and time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.2)
    assert proc.poll() is None, ("the campaign ended before the Ctrl-C", proc.communicate())
    os.killpg(proc.pid, signal.SIGINT)  # as a terminal's Ctrl-C: the whole process group
    # Generous: on a machine slowed by CPU hogs beside the suite a run cost 330 ms (20× a quiet
    # one) and stopping the cluster took longer than 60 s; the test holds what Ctrl-C keeps,
    # not how fast it stops.
    try:
        out, err = proc.communicate(timeout=300)
    except subprocess.TimeoutExpired as late:
        # Not left running for the rest of the suite: once (hogs and the sandbox's bus tests
        # beside it, a run 347 ms) the campaign had not stopped after 300 s, and its cluster
        # still held the dashboard's port for the tests after it.
        os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
        pytest.fail(f"the campaign had not stopped 300 s after the Ctrl-C: {late.stdout!r}, "
                    f"{late.stderr!r}")
    assert proc.returncode == 130, (out, err)
    kept = len(read_rows(tmp_path / "ds", "long"))
    assert f"interrupted: {kept} runs kept" in out
    assert 0 < kept < 4000
    assert _group_gone(proc.pid, within_s=60.0), "a worker was left behind"
    again = subprocess.run([*argv, "--dry-run"], capture_output=True, text=True, check=True)
    assert f"{kept} already in" in again.stdout and f"{4000 - kept} to run" in again.stdout


# -- report -------------------------------------------------------------------------------------


@pytest.mark.slow
def test_the_report_is_written_and_a_worst_case_command_makes_that_run(
        local_dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    done = write_report(local_dataset, tmp_path / "report", worst=3)
    text = done.path.read_text()
    assert done.campaigns == ["tiny"] and len(done.figures) == 2
    for figure in done.figures:
        assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"]({figure.name})" in text
    assert "| flc-vzlc | dry_asphalt,snow@5.0 |" in text
    assert "### Worst cases" in text and "Every run finished." in text
    command = next(line.split(": `", 1)[1].rstrip("`") for line in text.splitlines()
                   if line.startswith("1. `"))
    words = shlex.split(command)
    assert words[:2] == ["abs-bench", "run"]
    monkeypatch.chdir(tmp_path)
    assert main([*words[1:], "--no-plots", "--quiet"]) == 0
    summary = json.loads((tmp_path / words[words.index("--out") + 1] / "summary.json")
                         .read_text())
    # The report's order: the highest ratio first, ties by run key.
    worst = min(read_rows(local_dataset, "tiny"),
                key=lambda r: (-r["distance_over_constant_slip"], r["run_key"]))
    assert summary["stopping_distance_m"] == worst["stopping_distance_m"]
    assert summary["scenario"]["surface"] == worst["scenario_surface"]


@pytest.mark.slow
def test_a_worst_case_command_of_a_faulted_campaign_makes_the_faulted_run(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    campaign = {"name": "faulted", "scenario": {"end_time_s": 0.3},
                "axes": {"controller": ["pid"], "faults": [[], list(FAULTS)]}}
    assert main(["sweep", "-f", str(_write(tmp_path / "f.json", campaign)), "--out",
                 str(tmp_path / "ds"), "--workers", "1", "--quiet"]) == 0
    rows = {r["faults"]: r for r in read_rows(tmp_path / "ds", "faulted")}
    assert set(rows) == {"[]", json.dumps(list(FAULTS))}
    faulted = rows[json.dumps(list(FAULTS))]
    # The faults broke the lockstep exchange; the run still stands, as abs-bench run says.
    assert faulted["contract_met"] is False
    text = write_report(tmp_path / "ds", tmp_path / "report", worst=2).path.read_text()
    assert "broke their contract" not in text
    commands = [line.split(": `", 1)[1].rstrip("`") for line in text.splitlines()
                if line[:1].isdigit() and ". `" in line and f"`{faulted['run_key'][:12]}`" in line]
    assert commands, text
    words = shlex.split(commands[0])
    at = [i for i, word in enumerate(words) if word == "--fault"]
    assert [words[i + 1] for i in at] == list(FAULTS)
    monkeypatch.chdir(tmp_path)
    assert main([*words[1:], "--no-plots", "--quiet"]) == 0
    summary = json.loads((tmp_path / words[words.index("--out") + 1] / "summary.json")
                         .read_text())
    assert summary["stopping_distance_m"] == faulted["stopping_distance_m"]
    assert summary["received_commands"] == faulted["received_commands"]
    assert flatten({"f": summary["faults"]})["f"] == faulted[FAULT_HITS_COLUMN]


@pytest.mark.slow
def test_a_report_of_a_sampled_campaign_bands_its_speeds(tmp_path: Path) -> None:
    """Rows made one by one (no cluster needed), many distinct speeds: shown as bands."""
    campaign = campaign_from_mapping({
        "name": "sampled", "sample": 16, "sample_seed": 2, "scenario": {"end_time_s": 0.2},
        "axes": {"initial_speed_m_s": {"min": 10.0, "max": 30.0}, "core": ["c"],
                 "surface": ["wet_asphalt", "snow"]}})
    with DatasetWriter(tmp_path / "ds", campaign.name) as writer:
        for task in plan(campaign, tmp_path / "ds").todo:
            writer.add(run_point(task))
    done = write_report(tmp_path / "ds", tmp_path / "report")
    text = done.path.read_text()
    header = next(line for line in text.splitlines() if line.startswith("| controller | surface |"))
    bands = header.split("|")[3:-1]
    assert 2 <= len(bands) <= 8 and all("–" in band for band in bands), header
    assert "| flc-vzlc | wet_asphalt |" in text and "| flc-vzlc | snow |" in text
