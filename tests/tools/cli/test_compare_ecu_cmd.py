"""``abs-bench compare --ecu-cmd``: another ECU's row beside ours, from real bus runs.

The native C ECU (``ecu/c/native/``) started by ``--ecu-cmd`` runs the paper's stop on every
surface in lockstep over the sandbox's vcan0; since it is the C firmware bit for bit, its row
must carry the very figures of the in-process ``flc-vzlc`` row of ``--core c``. Bad input is one
line and writes nothing.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from abs_bench.cli import main
from abs_bench.reports.paper import SURFACE_ORDER
from abs_ecu.c_native import build_native

FIGURES = ("stopping_distance_m", "stop_time_s", "steady_slip", "adhesion_utilisation")


@pytest.mark.bus
@pytest.mark.slow
def test_the_native_ecus_row_is_the_c_cores(tmp_path: Path) -> None:
    cmd = f"{build_native().artefact} -c {{channel}} --watchdog-ms 10000"
    assert main(["compare", "--core", "c", "--bus", "socketcan:vcan0", "--ecu-cmd", cmd,
                 "--out", str(tmp_path)]) == 0
    results = json.loads((tmp_path / "compare.json").read_text())
    ours = results["flc-vzlc"]
    theirs = results["ecu-cmd (abs-ecu-native)"]
    for surface in SURFACE_ORDER:
        assert {k: theirs[surface][k] for k in FIGURES} == {k: ours[surface][k] for k in FIGURES}
        assert (tmp_path / "ecu-cmd" / surface / "trace.csv").is_file()
    assert "ecu-cmd (abs-ecu-native)" in (tmp_path / "compare.md").read_text()


@pytest.mark.parametrize(("options", "said"), [
    (["--bus", "socketcan:vcan0"], "Expected --bus only with --ecu-cmd"),
    (["--ecu", "external"], "not --ecu external"),
    (["--ecu-cmd", "no-such-ecu-program"], "on the PATH"),
    (["--ecu-cmd", "abs-ecu", "--bus", "inprocess"], "Expected a bus for --ecu-cmd"),
])
def test_bad_input_is_one_line(options: list[str], said: str, tmp_path: Path,
                               capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "compare"
    assert main(["compare", "--out", str(out), *options]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and said in err[0], err
    assert not out.exists()
