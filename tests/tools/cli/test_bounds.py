"""Values past what the program can hold are refused by the commands when they are read, in
one line, before anything is written.

The hostile pass found each of these getting through validation and failing (or, worse,
wrapping silently) later: fault times of 1e308 (``OverflowError`` in ``run``; every row of a
sweep failed after the spec had passed its up-front check), a road of more segments than the
traces' int16 ``surface_index`` holds (the Python loop died, the fused C loop wrapped the index
to -32501 and exited 0), and sub-step counts that allocate gigabytes per run. The limits in the
assertions come from the DBC, the trace dtypes and the modules' own constants, never written
here. The parsers' and scenarios' own refusals are in ``tests/link/test_fault_bounds.py`` and
``tests/plant/test_bounds.py``.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from abs_bench.campaigns import CampaignError
from abs_bench.campaigns.faults import check_fault_schedule
from abs_bench.cli import main
from abs_dbc import default_codec
from abs_link.fault_spec import FaultSpecError, parse_fault
from abs_plant.road import MAX_SEGMENTS

CODEC = default_codec()
SIM_TIME_MAX_S = CODEC.spec("PlantTruthKinematics").signals["SimTime"].maximum


def one_error_line(stderr: str) -> str:
    assert "Traceback" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    return lines[0]


# -- fault times --------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("text", [
    "drop:WheelSpeed:from=1e308", "drop:WheelSpeed:to=1e308", "drop:WheelSpeed:for=1e308",
    "drop:WheelSpeed:from=16000:for=1000", "delay:WheelSpeed:by=1e308",
    "replay:WheelSpeed:age=1e308", "drop:WheelSpeed:from=1e308ms",
])
def test_a_fault_time_past_the_longest_run_is_one_line_in_run_and_up_front_in_sweep(
    text: str, tmp_path: Path
) -> None:
    with pytest.raises(FaultSpecError, match=r"within \[0, 16777.215\] s"):
        parse_fault(text)
    with pytest.raises(CampaignError, match="SimTime"):
        check_fault_schedule([text])
    out = tmp_path / "out"
    run = subprocess.run([sys.executable, "-m", "abs_bench.cli", "run", "--bus", "inprocess",
                          "--end-time", "0.1", "--fault", text, "--out", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 2
    assert "SimTime" in one_error_line(run.stderr)
    assert not out.exists()
    sweep = subprocess.run([sys.executable, "-m", "abs_bench.cli", "sweep", "--end-time", "0.1",
                            "--fault", text, "--out", str(tmp_path / "sweeps"), "--dry-run"],
                           capture_output=True, text=True, timeout=120)
    assert sweep.returncode == 2 and "SimTime" in one_error_line(sweep.stderr)


# -- road segments ------------------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize("core", ["python", "c"])
def test_a_scenario_file_of_too_many_segments_is_one_line_before_anything_is_written(
    core: str, tmp_path: Path
) -> None:
    """60 000 μ-jumps fit the 1 MiB file limit: refused at once (the fused loop used to run it
    to the end and wrap the index)."""
    road = ",".join(["dry_asphalt"] + [f"{'snow' if k % 2 else 'dry_asphalt'}@{k * 0.0005:.4f}"
                                       for k in range(1, 60_000)])
    path = tmp_path / "jumps.json"
    path.write_text(json.dumps({"surface": road, "end_time_s": 1.0}), encoding="utf-8")
    assert path.stat().st_size < 1 << 20
    out = tmp_path / "out"
    done = subprocess.run([sys.executable, "-m", "abs_bench.cli", "run", "--bus", "inprocess",
                           "--core", core, "--scenario", str(path), "--out", str(out)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    assert f"at most {MAX_SEGMENTS} surface segments" in one_error_line(done.stderr)
    assert not out.exists()


# -- sub-steps ----------------------------------------------------------------------------------


def test_substeps_of_two_to_the_31_are_one_line_not_gigabytes(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    """A 2 ms run with 2³¹ sub-steps had reached 13 GB when it was stopped."""
    code = main(["run", "--bus", "inprocess", "--end-time", "0.002", "--substeps",
                 str(2**31), "--out", str(tmp_path / "out")])
    assert code == 2
    assert "substeps within" in one_error_line(capsys.readouterr().err)


# -- processes ----------------------------------------------------------------------------------


@pytest.mark.parametrize("argv", [
    ["sweep", "--workers", "100000", "--dry-run"],
    ["r13", "--jobs", "100000", "--tests", "x"],
])
def test_process_counts_past_what_the_machine_can_run_are_refused(
        argv: list[str], capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    assert "within [1, " in one_error_line(capsys.readouterr().err)
