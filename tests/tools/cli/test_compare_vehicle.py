"""``abs-bench compare --vehicle``: every controller on the four surfaces on another car.

Each cell of the four-wheel car's table is the run ``abs-bench run --vehicle four-wheel`` makes of
the same controller and surface (the same summary figures); the quarter car keeps the paper's
stop, and bad input is one line that writes nothing.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from abs_bench.cli import main
from abs_bench.cli.compare import CONTENDERS
from abs_bench.reports.paper import SURFACE_ORDER

BENCH = [sys.executable, "-m", "abs_bench.cli"]
#: Figures of the plant and of the bench's report, which a compare cell shares with a run.
FIGURES = ("stopping_distance_m", "end_time_s", "final_vehicle_speed_m_s", "lock_ticks",
           "mean_braking_rate", "ref_speed_error_max_m_s", "steering_correction_deg")


@pytest.mark.slow
def test_every_controller_on_every_surface_of_the_four_wheel_car(tmp_path: Path) -> None:
    out = tmp_path / "compare"
    assert main(["compare", "--vehicle", "four-wheel", "--core", "c", "--end-time", "0.4",
                 "--out", str(out)]) == 0
    data = json.loads((out / "compare.json").read_text())
    assert data["vehicle"] == "four-wheel"
    controllers = [c.label for c in CONTENDERS if c.controller is not None]
    assert sorted(data["results"]) == sorted(controllers)
    for label in controllers:
        assert sorted(data["results"][label]) == sorted(SURFACE_ORDER)
        assert all(data["results"][label][s]["vehicle"] == "four-wheel" for s in SURFACE_ORDER)
    report = (out / "compare.md").read_text()
    assert "the four-wheel car" in report
    assert report.count("\n| ") == len(controllers) * len(SURFACE_ORDER) + 1
    assert (out / "compare.png").stat().st_size > 0
    assert (out / "compare_distance.png").stat().st_size > 0
    run = tmp_path / "run"
    done = subprocess.run(
        [*BENCH, "run", "--vehicle", "four-wheel", "--bus", "inprocess", "--quiet",
         "--no-plots", "--surface", "snow", "--controller", "pid", "--core", "c", "--end-time",
         "0.4", "--out", str(run)], capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    alone = json.loads((run / "summary.json").read_text())
    cell = data["results"]["pid"]["snow"]
    assert {k: cell[k] for k in FIGURES} == {k: alone[k] for k in FIGURES}


@pytest.mark.parametrize(("options", "said"), [
    (["--vehicle", "four-wheel", "--ecu-cmd", "abs-ecu"],
     "Expected --ecu-cmd, --bus and --core pil only with --vehicle quarter-car"),
    (["--vehicle", "four-wheel", "--core", "pil"],
     "Expected --ecu-cmd, --bus and --core pil only with --vehicle quarter-car"),
    (["--vehicle", "four-wheel", "--end-time", "0"], "Expected --end-time > 0"),
])
def test_bad_input_is_one_line(options: list[str], said: str, tmp_path: Path,
                               capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "compare"
    assert main(["compare", "--out", str(out), *options]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0], err
    assert not out.exists()
