"""Nothing written where it should not be: every output whole under its name, or not there.

The hostile pass found ``run`` leaving an older faulted run's ``bus-ecu.log`` in a new run's
directory and writing through a link planted under that name; ``decode --out``, ``sweep report
--out`` and ``faults --out`` writing through links too (run as root in a shared directory, a
local user could have any file overwritten); ``decode --out`` into the run's own directory
replacing its ``summary.json`` and ``trace.csv``; a full disk leaving a ``trace.csv`` cut
mid-line and an error naming no file; SIGKILL leaving sweep scratch directories behind. The
class is tested here through the bench's commands, with links planted under every name each
writes, a real write limit (``RLIMIT_FSIZE``: the kernel refuses the write as a full disk does)
and a killed sweep; the write helper itself (:mod:`abs_plant.output_paths`) and ``abs-plant``
in ``tests/plant/test_output_paths.py``.
"""

from __future__ import annotations

import os
import resource
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

from abs_bench.campaigns.dataset import DatasetWriter
from abs_bench.runs.run_dir import run_artefact_names
from abs_bench.scratch import make_scratch_directory, reclaim_stale, scratch_directory

SECRET = "the victim's own content\n"


def cli(*argv: str, cwd: Path | None = None,
        preexec: Callable[[], None] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "abs_bench.cli", *argv], capture_output=True,
                          text=True, timeout=900, cwd=cwd, preexec_fn=preexec)


def one_error_line(stderr: str) -> str:
    assert "Traceback" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    return lines[0]


def plant_links(directory: Path, names: list[str], victims: Path) -> list[Path]:
    """A link under each name in ``directory`` to a victim file of its own elsewhere."""
    directory.mkdir(parents=True, exist_ok=True)
    victims.mkdir(parents=True, exist_ok=True)
    planted = []
    for name in names:
        victim = victims / f"{name}.victim"
        victim.write_text(SECRET, encoding="utf-8")
        link = directory / name
        link.unlink(missing_ok=True)
        link.symlink_to(victim)
        planted.append(victim)
    return planted


def assert_untouched(victims: list[Path], directory: Path) -> None:
    for victim in victims:
        assert victim.read_text(encoding="utf-8") == SECRET, victim
    for entry in directory.iterdir():
        assert not entry.is_symlink(), f"{entry} is still a link"
        assert ".partial-" not in entry.name, f"{entry} left half-written"


def limited_writes(max_bytes: int) -> Callable[[], None]:
    """In the child: no file grows past ``max_bytes`` (the kernel refuses the write, EFBIG, as
    a full disk refuses it with ENOSPC)."""
    def apply() -> None:
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (max_bytes, max_bytes))
    return apply


# -- the commands -------------------------------------------------------------------------------


@pytest.mark.slow
def test_run_never_writes_through_a_link_and_clears_an_older_faulted_runs_ecu_log(
        tmp_path: Path) -> None:
    out = tmp_path / "shared"
    faulted = cli("run", "--bus", "inprocess", "--end-time", "0.2", "--quiet", "--out", str(out),
                  "--fault", "drop:WheelSpeed:rate=0.2")
    assert faulted.returncode == 0, faulted.stderr
    assert (out / "bus-ecu.log").is_file()
    plain = cli("run", "--bus", "inprocess", "--end-time", "0.2", "--quiet", "--no-plots",
                "--out", str(out))
    assert plain.returncode == 0, plain.stderr
    assert not (out / "bus-ecu.log").exists()  # no older run's file beside this run's
    assert not (out / "slip.png").exists()  # --no-plots: no older figures either
    # Links under every name a run writes, planted by another user in a shared directory.
    victims = plant_links(out, list(run_artefact_names()), tmp_path / "victims")
    again = cli("run", "--bus", "inprocess", "--end-time", "0.2", "--quiet", "--out", str(out),
                "--fault", "drop:WheelSpeed:rate=0.2")
    assert again.returncode == 0, again.stderr
    assert_untouched(victims, out)
    assert (out / "bus-ecu.log").is_file() and (out / "trace.csv").is_file()


@pytest.mark.slow
def test_run_refuses_an_out_that_would_clear_its_scenario_file(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    scenario = out / "scenario.json"
    scenario.write_text('{"end_time_s": 0.1}\n', encoding="utf-8")
    done = cli("run", "--bus", "inprocess", "--scenario", str(scenario), "--out", str(out))
    assert done.returncode == 2 and "holding the input" in one_error_line(done.stderr)
    assert scenario.read_text(encoding="utf-8") == '{"end_time_s": 0.1}\n'
    # Kept beside it under a name of its own, it is the user's: the run goes ahead.
    mine = out / "my-scenario.json"
    scenario.rename(mine)
    assert cli("run", "--bus", "inprocess", "--scenario", str(mine), "--no-plots", "--quiet",
               "--out", str(out)).returncode == 0
    assert mine.is_file()


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("recorded")
    done = cli("run", "--bus", "inprocess", "--end-time", "0.3", "--quiet", "--no-plots",
               "--out", str(out))
    assert done.returncode == 0, done.stderr
    return out


@pytest.mark.slow
def test_decode_refuses_the_logs_own_directory_and_never_follows_a_link(
        recorded: Path, tmp_path: Path) -> None:
    before = {name: (recorded / name).read_bytes() for name in ("summary.json", "trace.csv")}
    done = cli("decode", str(recorded / "bus.log"), "--out", str(recorded))
    assert done.returncode == 2 and "holding the input" in one_error_line(done.stderr)
    assert {name: (recorded / name).read_bytes() for name in before} == before
    out = tmp_path / "decoded"
    victims = plant_links(out, ["trace.csv", "summary.json", "slip.png", "overview.png"],
                          tmp_path / "victims")
    done = cli("decode", str(recorded / "bus.log"), "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert_untouched(victims, out)
    # Again without figures: the earlier decode's are gone, not left beside the new ones.
    assert cli("decode", str(recorded / "bus.log"), "--out", str(out), "--no-plots"
               ).returncode == 0
    assert sorted(p.name for p in out.iterdir()) == ["summary.json", "trace.csv"]


@pytest.mark.slow
def test_sweep_report_refuses_the_dataset_itself_and_never_follows_a_link(
        tmp_path: Path) -> None:
    dataset = tmp_path / "sweeps"
    done = cli("sweep", "--end-time", "0.2", "--controller", "pid", "--out", str(dataset),
               "--workers", "1", "--quiet")
    assert done.returncode == 0, done.stderr
    refused = cli("sweep", "report", str(dataset), "--out", str(dataset))
    assert refused.returncode == 2 and "dataset's own" in one_error_line(refused.stderr)
    report = tmp_path / "report"
    victims = plant_links(report, ["report.md"], tmp_path / "victims")
    assert cli("sweep", "report", str(dataset), "--out", str(report)).returncode == 0
    assert_untouched(victims, report)
    assert (report / "report.md").is_file()


@pytest.mark.slow
def test_the_fault_campaign_never_writes_through_a_link(tmp_path: Path) -> None:
    out = tmp_path / "faults"
    victims = plant_links(out, ["faults.md", "faults.json", "faults.png"], tmp_path / "victims")
    done = cli("faults", "--quick", "--messages", "DriverBrakeDemand", "--surfaces", "snow",
               "--end-time", "0.6", "--quiet", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert_untouched(victims, out)
    assert (out / "faults.md").stat().st_size > 0


@pytest.mark.slow
@pytest.mark.parametrize(("log_format", "max_bytes", "fails"), [
    ("log", 100_000, "bus.log"),     # the log itself does not fit
    ("blf", 300_000, "trace.csv"),   # the log fits (Vector's BLF compresses), the trace not
])
def test_a_full_disk_is_one_line_naming_the_file_and_nothing_half_written(
        tmp_path: Path, log_format: str, max_bytes: int, fails: str) -> None:
    out = tmp_path / "out"
    done = cli("run", "--bus", "inprocess", "--quiet", "--log-format", log_format, "--out",
               str(out), preexec=limited_writes(max_bytes))
    assert done.returncode == 2
    line = one_error_line(done.stderr)
    assert f"Cannot write {str(out / fails)!r}" in line, line
    assert not (out / fails).exists()
    for entry in out.iterdir():
        assert ".partial-" not in entry.name
        assert entry.stat().st_size <= max_bytes


@pytest.mark.slow
def test_a_full_disk_in_decode_and_in_the_sweep_report(recorded: Path, tmp_path: Path) -> None:
    decoded = tmp_path / "decoded"
    done = cli("decode", str(recorded / "bus.log"), "--out", str(decoded),
               preexec=limited_writes(20_000))
    assert done.returncode == 2 and "Cannot write" in one_error_line(done.stderr)
    assert not [p for p in decoded.iterdir() if ".partial-" in p.name]
    dataset = tmp_path / "sweeps"
    assert cli("sweep", "--end-time", "0.2", "--out", str(dataset), "--workers", "1",
               "--quiet").returncode == 0
    report = tmp_path / "report"
    done = cli("sweep", "report", str(dataset), "--out", str(report),
               preexec=limited_writes(4_000))
    assert done.returncode == 2 and "Cannot write" in one_error_line(done.stderr)
    assert not [p for p in report.iterdir() if ".partial-" in p.name]


def test_the_dataset_never_shows_a_half_written_file(tmp_path: Path) -> None:
    with DatasetWriter(tmp_path, "c", batch_rows=1) as writer:
        writer.add({"campaign": "c", "run_key": "k", "status": "ok"})
    files = list((tmp_path / "campaign=c").iterdir())
    assert len(files) == 1 and files[0].suffix == ".parquet"


# -- scratch space ------------------------------------------------------------------------------


def _holder(parent: Path, prefix: str) -> subprocess.Popen[str]:
    """A process that makes a scratch directory, says where, and sleeps."""
    code = ("import sys, time; from abs_bench.scratch import make_scratch_directory; "
            f"print(make_scratch_directory({prefix!r}, {str(parent)!r}), flush=True); "
            "time.sleep(600)")
    return subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)


def test_a_killed_owners_scratch_is_reclaimed_and_a_live_ones_kept(tmp_path: Path) -> None:
    live, dead = _holder(tmp_path, "abs-x-"), _holder(tmp_path, "abs-x-")
    assert live.stdout is not None and dead.stdout is not None
    kept, stale = Path(live.stdout.readline().strip()), Path(dead.stdout.readline().strip())
    (stale / "bus.log").write_text("left by a killed run\n")
    dead.send_signal(signal.SIGKILL)
    dead.wait(timeout=30)
    other = tmp_path / "abs-x-not-ours"  # no owner in its name: not touched
    other.mkdir()
    # Made in another scope (the sandbox's kernel, a container): its process IDs are not ours
    # to judge, so it stays, though no process here has its ID.
    scope = kept.name.split("-")[4]
    elsewhere = tmp_path / f"abs-x-{dead.pid}-1-{'0' * 8 if scope != '0' * 8 else '1' * 8}-zz"
    elsewhere.mkdir()
    try:
        with scratch_directory("abs-x-", tmp_path) as mine:
            assert mine.is_dir() and kept.is_dir() and other.is_dir() and elsewhere.is_dir()
            assert not stale.exists()
        assert not mine.exists()
        assert reclaim_stale(tmp_path, "abs-x-") == []  # the live one stays
    finally:
        live.kill()
        live.wait(timeout=30)
    assert reclaim_stale(tmp_path, "abs-x-") == [kept]


@pytest.mark.slow
def test_a_sigkilled_faulted_sweep_leaves_scratch_the_next_sweep_reclaims(
        tmp_path: Path) -> None:
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    env = {**os.environ, "TMPDIR": str(scratch)}
    argv = [sys.executable, "-m", "abs_bench.cli", "sweep", "--surface", "snow",
            "--speed", "20", "25", "30", "--end-time", "5", "--workers", "1", "--quiet",
            "--fault", "drop:WheelSpeed:rate=0.05", "--out", str(tmp_path / "sweeps")]
    sweep = subprocess.Popen(argv, env=env, start_new_session=True,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 300
    while not list(scratch.glob("abs-sweep-run-*")):
        assert sweep.poll() is None and time.monotonic() < deadline, "no faulted run started"
        time.sleep(0.02)
    os.killpg(sweep.pid, signal.SIGKILL)
    sweep.wait(timeout=60)
    left = list(scratch.glob("abs-sweep-run-*"))
    assert left, "the kill came after the run's own clean-up"
    again = subprocess.run([*argv[:-2], "--out", str(tmp_path / "again")], env=env,
                           capture_output=True, text=True, timeout=900)
    assert again.returncode == 0, again.stderr
    assert not [p for p in left if p.exists()]
    assert make_scratch_directory("abs-sweep-run-", scratch).is_dir()
