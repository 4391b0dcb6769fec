"""Results that are what they claim: replay runs the run's own ECU, a fault that never acted says
so, an option that would be ignored is refused, and a campaign's rows count each run once.

The hostile pass found ``replay`` of an adaptive-target or a ``--pid-kp 3000`` run reporting
"420 commands differ" (a regression that was none: the summary did not record the settings,
and replay ignored those it did), the same hole on the PIL core, a corrupt ``summary.json``
silently ignored; ``faults --end-time 0.01`` calling faults that never fired "not noticed";
``--mode realtime`` and ``--fault-path`` accepted and ignored in-process; ``sweep`` refusing
the ``none`` controller ``run`` offers; two sweeps of one campaign both running every run.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time
from pathlib import Path

import duckdb
import pytest

from abs_bench.campaigns.dataset import DatasetWriter, partition_lock
from abs_bench.faults.campaign import NEVER_ACTIVE, campaign_cases, run_campaign
from abs_bench.runs.controllers import calibration_sha256

README = Path(__file__).resolve().parents[3] / "README.md"


def cli(*argv: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "abs_bench.cli", *argv], capture_output=True,
                          text=True, timeout=900, cwd=cwd)


def one_error_line(stderr: str) -> str:
    assert "Traceback" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    return lines[0]


def record(tmp_path: Path, name: str, *options: str) -> Path:
    out = tmp_path / name
    done = cli("run", "--bus", "inprocess", "--quiet", "--no-plots", "--out", str(out),
               *options)
    assert done.returncode == 0, done.stderr
    return out


# -- replay runs the run's ECU ------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(("options", "other"), [
    (("--surface", "cobblestone", "--slip-target", "adaptive"), {"slip_target": "fixed"}),
    (("--controller", "pid", "--pid-kp", "3000"), {"kp_dnm": 60000}),
    (("--controller", "flc-vzlc-fixed", "--z0", "0.9", "--surface", "snow", "--end-time", "1"),
     {"z0_q15": 30000}),
    (("--surface", "dry_asphalt,snow@20,wet_asphalt@40", "--wheel-noise", "0.05",
      "--vehicle-noise", "0.05", "--slip-target", "adaptive", "--core", "c"),
     {"slip_target": "fixed"}),
], ids=["adaptive", "pid-kp", "fixed-zero", "three-segments-noise-adaptive-c"])
@pytest.mark.parametrize("core", ["python", "c"])
def test_replay_of_a_run_with_its_own_settings_matches_byte_for_byte(
        tmp_path: Path, options: tuple[str, ...], other: dict[str, object], core: str) -> None:
    run = record(tmp_path, "run", *options)
    summary = json.loads((run / "summary.json").read_text())
    assert summary["calibration_sha256"] == calibration_sha256()
    assert summary["ecu_settings"] and summary["rear_axle"] is None
    done = cli("replay", str(run / "bus.log"), "--bus", "inprocess", "--core", core)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "identical: every command matches" in done.stdout
    # What the summary records does make the commands: with another value the same log
    # differs (so replay used the recorded one).
    changed = {**summary, "ecu_settings": dict(summary["ecu_settings"])}
    for key, value in other.items():
        if key in changed["ecu_settings"]:
            changed["ecu_settings"][key] = value
        else:
            changed[key] = value
    (run / "summary.json").write_text(json.dumps(changed))
    differs = cli("replay", str(run / "bus.log"), "--bus", "inprocess", "--core", core)
    assert differs.returncode == 1, differs.stdout + differs.stderr
    assert "commands differ" in differs.stdout


@pytest.fixture(scope="module")
def adaptive_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return record(tmp_path_factory.mktemp("adaptive"), "run", "--surface", "snow",
                  "--end-time", "0.5", "--slip-target", "adaptive")


@pytest.mark.slow
@pytest.mark.parametrize(("content", "words"), [
    (b"{not json", "is not"),
    (b"[1, 2, 3]", "summary of an abs-bench run"),
    (b'{"source_log": "bus.log", "surfaces": ["snow"]}', "summary of an abs-bench run"),
    # Another car's summary beside the log: its ECU is not the one the frames were sent to.
    (json.dumps({"controller": "flc-vzlc", "vehicle": "four-wheel", "ecu_settings": {},
                 "slip_target": "adaptive", "rear_axle": "select-low",
                 "calibration_sha256": calibration_sha256("four-wheel")}).encode(),
     "but its frames are the quarter-car vehicle's"),
    (b'{"controller": "flc-vzlc"}', "lacks ecu_settings, slip_target, rear_axle"),
    (b"\xff\xfe" * 10, "is not"),
])
def test_a_corrupt_or_foreign_summary_beside_the_log_is_refused_in_one_line(
        adaptive_run: Path, tmp_path: Path, content: bytes, words: str) -> None:
    log = tmp_path / "bus.log"
    log.write_bytes((adaptive_run / "bus.log").read_bytes())
    (tmp_path / "summary.json").write_bytes(content)
    done = cli("replay", str(log), "--bus", "inprocess")
    assert done.returncode == 2
    assert words in one_error_line(done.stderr)
    if "lacks" in words:  # named as options, the ECU replaces what the summary cannot give
        given = cli("replay", str(log), "--bus", "inprocess", "--controller", "flc-vzlc",
                    "--slip-target", "adaptive")
        assert given.returncode == 0, given.stderr


@pytest.mark.slow
def test_no_summary_another_calibration_or_settings_without_a_controller_are_refused(
        adaptive_run: Path, tmp_path: Path) -> None:
    log = tmp_path / "bus.log"
    log.write_bytes((adaptive_run / "bus.log").read_bytes())
    done = cli("replay", str(log), "--bus", "inprocess")
    assert done.returncode == 2 and "there is none" in one_error_line(done.stderr)
    assert cli("replay", str(log), "--bus", "inprocess", "--controller", "flc-vzlc",
               "--slip-target", "adaptive").returncode == 0
    summary = json.loads((adaptive_run / "summary.json").read_text())
    (tmp_path / "summary.json").write_text(json.dumps({**summary,
                                                      "calibration_sha256": "0" * 64}))
    done = cli("replay", str(log), "--bus", "inprocess")
    assert done.returncode == 2 and "calibration" in one_error_line(done.stderr)
    done = cli("replay", str(log), "--bus", "inprocess", "--pid-kp", "3000")
    assert done.returncode == 2 and "Expected --controller with --pid-kp" in one_error_line(
        done.stderr)


@pytest.mark.slow
def test_replay_on_the_pil_core_refuses_what_its_harness_cannot_carry(
        adaptive_run: Path, tmp_path: Path) -> None:
    done = cli("replay", str(adaptive_run / "bus.log"), "--core", "pil")
    assert done.returncode == 2 and "fixed slip target" in one_error_line(done.stderr)
    pid = record(tmp_path, "pid", "--controller", "pid", "--pid-kp", "3000", "--end-time",
                 "0.2")
    done = cli("replay", str(pid / "bus.log"), "--core", "pil")
    assert done.returncode == 2 and "kp_dnm=30000" in one_error_line(done.stderr)
    done = cli("replay", str(pid / "bus.log"), "--core", "pil", "--bus", "inprocess")
    assert done.returncode == 2 and "no --bus with --core pil" in one_error_line(done.stderr)


# -- faults that never acted ----------------------------------------------------------------------


@pytest.mark.slow
def test_faults_that_never_became_active_are_said_to_be_so_not_unnoticed() -> None:
    """``faults --end-time 0.01``: every fault starts at 0.5 s, after the run."""
    cases = campaign_cases(("WheelSpeed",), quick=True)
    short = run_campaign(["snow"], cases=cases, end_time_s=0.01)
    assert {r.detected for r in short.results} == {NEVER_ACTIVE}
    assert all(r.facts is not None and r.facts.hits == 0 for r in short.results)
    long = run_campaign(["snow"], cases=cases, end_time_s=0.7)
    assert NEVER_ACTIVE not in {r.detected for r in long.results}


@pytest.mark.slow
def test_run_says_a_fault_never_became_active(tmp_path: Path) -> None:
    done = cli("run", "--bus", "inprocess", "--quiet", "--no-plots", "--end-time", "0.2",
               "--fault", "drop:WheelSpeed:from=1", "--out", str(tmp_path / "out"))
    assert done.returncode == 0
    assert "drop:WheelSpeed:from=1 never became active" in done.stderr


# -- options that would be ignored ----------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(("argv", "words"), [
    (["run", "--bus", "inprocess", "--mode", "realtime"], "--mode lockstep with --bus inprocess"),
    (["run", "--bus", "inprocess", "--fault", "drop:WheelSpeed:rate=0.1", "--fault-path",
      "kernel"], "--fault-path only over a bus"),
    (["run", "--bus", "socketcan:vcan0", "--fault-path", "process"], "--fault-path only with"),
    (["run", "--bus", "inprocess", "--sim-watchdog-ms", "20"], "--sim-watchdog-ms only with"),
    (["run", "--bus", "socketcan:vcan0", "--fault", "drop:WheelSpeed:rate=0.1",
      "--sim-watchdog-ms", "20"], "--sim-watchdog-ms only with --bus inprocess"),
    (["run", "--bus", "inprocess", "--accel-noise", "0.1"], "--accel-noise only with"),
    (["run", "--bus", "inprocess", "--channels", "3"], "--channels only with"),
    (["run", "--bus", "inprocess", "--no-driver"], "--no-driver only with"),
    (["run", "--bus", "inprocess", "--controller", "none", "--torque-nm", "100", "--secoc",
      "on"], "--secoc off with --controller none"),
    (["run", "--vehicle", "four-wheel", "--vehicle-noise", "0.1", "--bus", "socketcan:vcan0"],
     "Expected no --vehicle-noise with --vehicle four-wheel"),
    (["faults", "--bus", "socketcan:vcan0", "--no-watchdog"], "only with --bus inprocess"),
    (["faults", "--fault-path", "kernel"], "--fault-path only over a bus"),
    (["faults", "--watchdog-ms", "20", "--no-watchdog"], "either --watchdog-ms"),
    (["replay", "bus.log", "--bus", "inprocess", "--work-dir", "w"], "--work-dir only"),
])
def test_an_option_that_would_be_ignored_is_refused_before_anything_is_written(
        tmp_path: Path, argv: list[str], words: str) -> None:
    (tmp_path / "bus.log").write_text("(0.000000) vcan0 100#00\n")
    out = ["--out", str(tmp_path / "out")] if argv[0] in ("run", "faults") else []
    done = cli(*argv, *out, cwd=tmp_path)
    assert done.returncode == 2
    assert words in one_error_line(done.stderr)
    assert not (tmp_path / "out").exists()


@pytest.mark.slow
def test_sweep_takes_every_controller_run_offers(tmp_path: Path) -> None:
    dataset = tmp_path / "sweeps"
    done = cli("sweep", "--controller", "none", "flc", "--setting", "none:torque_dnm=8000",
               "--end-time", "0.3", "--out", str(dataset), "--workers", "1", "--quiet")
    assert done.returncode == 0, done.stderr
    rows = duckdb.sql(f"SELECT controller, status, scenario_end_time_s FROM read_parquet("
                      f"'{dataset}/*/*.parquet', hive_partitioning=true) ORDER BY 1").fetchall()
    assert rows == [("flc", "ok", 0.3), ("none", "ok", 0.3)]
    # The same open-loop run by `run`: the same stop.
    single = cli("run", "--bus", "inprocess", "--controller", "none", "--torque-nm", "800",
                 "--end-time", "0.3", "--quiet", "--no-plots", "--out", str(tmp_path / "one"))
    assert single.returncode == 0
    summary = json.loads((tmp_path / "one" / "summary.json").read_text())
    (distance,), = duckdb.sql(f"SELECT stopping_distance_m FROM read_parquet('{dataset}/*/"
                              "*.parquet') WHERE controller = 'none'").fetchall()
    assert distance == summary["stopping_distance_m"]
    for bad, words in ((["--controller", "none"], "torque_dnm"),
                       (["--controller", "none", "--setting", "none:torque_dnm=8000",
                         "--fault", "drop:WheelSpeed:rate=0.1"], "no faults")):
        refused = cli("sweep", *bad, "--out", str(dataset), "--dry-run")
        assert refused.returncode == 2 and words in one_error_line(refused.stderr)


# -- a campaign's rows ----------------------------------------------------------------------------


@pytest.mark.slow
def test_a_second_sweep_of_a_campaign_while_one_runs_is_refused_naming_it(
        tmp_path: Path) -> None:
    dataset = tmp_path / "sweeps"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from pathlib import Path; "
         "from abs_bench.campaigns.dataset import partition_lock; "
         f"lock = partition_lock(Path({str(dataset)!r}), 'c'); lock.__enter__(); "
         "print('held', flush=True); time.sleep(600)"], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        done = cli("sweep", "--name", "c", "--end-time", "0.2", "--out", str(dataset),
                   "--workers", "1", "--quiet")
        assert done.returncode == 2
        line = one_error_line(done.stderr)
        assert f"pid {holder.pid} on" in line and "another sweep is writing it" in line
        assert not list(dataset.glob("campaign=c/*.parquet"))
    finally:
        holder.kill()
        holder.wait(timeout=30)
    # Its holder gone (killed: flock ends with it), the campaign is free again.
    done = cli("sweep", "--name", "c", "--end-time", "0.2", "--out", str(dataset), "--workers",
               "1", "--quiet")
    assert done.returncode == 0, done.stderr
    with partition_lock(dataset, "c"):
        pass


@pytest.mark.slow
def test_two_sweeps_at_once_run_each_run_once(tmp_path: Path) -> None:
    dataset = tmp_path / "sweeps"
    argv = [sys.executable, "-m", "abs_bench.cli", "sweep", "--name", "twice", "--speed", "20",
            "25", "30", "--end-time", "1", "--out", str(dataset), "--workers", "1", "--quiet"]
    first = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.5)
    second = subprocess.run(argv, capture_output=True, text=True, timeout=900)
    _out, first_err = first.communicate(timeout=900)
    codes = sorted((first.returncode, second.returncode))
    assert codes in ([0, 0], [0, 2]), (first_err, second.stderr)
    (rows, keys), = duckdb.sql(f"SELECT count(*), count(DISTINCT run_key) FROM read_parquet("
                               f"'{dataset}/campaign=twice/*.parquet')").fetchall()
    assert rows == keys == 3


def test_the_readmes_duckdb_example_counts_each_run_once(tmp_path: Path) -> None:
    """A run failed once and run again with --retry-failed has two rows: the README's query
    counts it once (as the report does)."""
    match = re.search(r'duckdb -c "(SELECT controller.*?GROUP BY 1)"', README.read_text(),
                      re.S)
    assert match is not None, "the README's DuckDB example is gone"
    with DatasetWriter(tmp_path, "c", batch_rows=1) as writer:
        for status, at, distance in (("failed", "2026-01-01T00:00:00", None),
                                     ("ok", "2026-01-01T00:01:00", 1.02)):
            writer.add({"campaign": "c", "run_key": "k1", "status": status,
                        "recorded_at": at, "controller": "pid",
                        "distance_over_constant_slip": distance})
        writer.add({"campaign": "c", "run_key": "k2", "status": "ok",
                    "recorded_at": "2026-01-01T00:02:00", "controller": "pid",
                    "distance_over_constant_slip": 1.04})
    query = match.group(1).replace("sweeps/", f"{tmp_path}/")
    (controller, runs, mean), = duckdb.sql(query).fetchall()
    assert (controller, runs) == ("pid", 2) and mean == pytest.approx(1.03)
