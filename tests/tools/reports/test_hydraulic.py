"""``abs-bench run --vehicle four-wheel --actuator hydraulic``: the ECU commands the valves,
the car runs on them, the summary and the table carry the modulator's measured figures; what
the hydraulic car does not take is refused in one line."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from abs_bench.cli import main
from abs_bench.reports.hydraulics import hydraulic_table

RUN = ["run", "--bus", "inprocess", "--quiet", "--no-plots", "--vehicle", "four-wheel"]


@pytest.mark.slow
def test_a_hydraulic_stop_measures_its_figures_and_prints_them(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code = main([*RUN, "--actuator", "hydraulic", "--surface", "wet_asphalt", "--speed", "15",
                 "--out", str(out)])
    printed = capsys.readouterr().out
    assert code == 0
    summary = json.loads((out / "summary.json").read_text())
    assert json.loads((out / "scenario.json").read_text())["actuator"] == "hydraulic"
    assert summary["valve_commands"]["missed"] == 0
    assert summary["valve_commands"]["received"] == summary["received_commands"]
    h = summary["hydraulics"]
    assert h["valve_switchings_total"] > 0 and h["abs_cycles"]["FL"] > 0  # it regulated
    assert 0.0 < h["pump_duty"] <= 1.0 and h["pedal_feedback_cm3"] > 0.0
    assert all(h["dump_bar_s"][c] > 0.0 for c in ("FL", "FR", "RL", "RR"))
    assert "hydraulic modulator" in printed and "wet_asphalt" in printed.split(
        "hydraulic modulator")[1]


@pytest.mark.slow
def test_the_c_firmware_commands_the_valves_as_the_python_does(tmp_path: Path) -> None:
    """``--core c``: the C app's valve control (``abs_app_use_valves``) sends ValveCmd4W
    before each command, as the Python app: the same bus log, trace and figures."""
    runs = {}
    for core in ("python", "c"):
        out = tmp_path / core
        assert main([*RUN, "--actuator", "hydraulic", "--surface", "snow", "--speed", "12",
                     "--core", core, "--out", str(out)]) == 0
        runs[core] = out
    for name in ("bus.log", "trace.csv"):
        assert (runs["c"] / name).read_bytes() == (runs["python"] / name).read_bytes(), name
    python, c = (json.loads((runs[k] / "summary.json").read_text()) for k in ("python", "c"))
    assert c["valve_commands"] == python["valve_commands"]
    assert c["valve_commands"]["received"] == c["received_commands"] > 100
    assert c["hydraulics"] == python["hydraulics"]
    assert c["hydraulics"]["valve_switchings_total"] > 0
    assert "actuator" in c["inprocess_loop_fallback"]  # the fused loop models torques only


@pytest.mark.slow
def test_r13_runs_every_ecu_on_the_hydraulic_car(tmp_path: Path) -> None:
    """``r13 --actuator hydraulic``: each of the suite's ECUs commands the valves (no valve
    command missed)."""
    main(["r13", "--actuator", "hydraulic", "--tests", "sudden-high-40", "--load", "unladen",
          "--no-plots", "--out", str(tmp_path)])
    ran = json.loads((tmp_path / "r13.json").read_text())["unladen"]["sudden-high-40"]
    assert len(ran) == 3
    for record in ran.values():
        valves = record["summary"]["valve_commands"]
        assert valves["missed"] == 0 and valves["received"] == record["summary"][
            "received_commands"] > 100
        assert record["summary"]["hydraulics"]["valve_switchings_total"] > 0


def test_the_torque_car_has_no_hydraulic_figures() -> None:
    assert hydraulic_table({"dry": {"stopping_distance_m": 40.0}}) is None


@pytest.mark.parametrize(("argv", "message"), [
    (["--actuator", "hydraulic", "--core", "pil"], "Expected the torque actuator with --core pil"),
    (["--actuator", "hydraulic", "--channels", "3"], "Expected channels 4 with actuator"),
])
def test_what_the_hydraulic_car_does_not_take_is_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str],
        message: str) -> None:
    assert main([*RUN, *argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_the_quarter_car_refuses_the_actuator_option(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["run", "--bus", "inprocess", "--quiet", "--actuator", "hydraulic",
                 "--out", str(tmp_path / "out")]) == 2
    assert "--actuator" in capsys.readouterr().err


@pytest.mark.slow
def test_r13_shows_the_modulators_figures_of_its_stops_from_30_m_s(tmp_path: Path) -> None:
    """``abs-bench r13 --actuator hydraulic``: beside the distances from 30 m/s, the figures
    the plant measured in those stops (the r13 report's table), and no table for a car
    without the modulator."""
    from abs_bench.cli.r13 import hydraulic_distance_table

    summaries = {}
    for actuator in ("hydraulic", "torque"):
        out = tmp_path / actuator
        assert main([*RUN, "--actuator", actuator, "--surface", "wet_asphalt", "--speed", "15",
                     "--out", str(out)]) == 0
        summaries[actuator] = json.loads((out / "summary.json").read_text())
    label = "four-wheel ECU"
    table = hydraulic_distance_table(
        {"wet_asphalt": {label: {"summary": summaries["hydraulic"]}}}, label)
    assert table is not None
    h = summaries["hydraulic"]["hydraulics"]
    row = next(line for line in table.splitlines() if line.startswith("| wet_asphalt"))
    assert f"{h['build_bar_s']['FL']:.0f}\\|{h['build_bar_s']['RL']:.0f}" in row
    # Every row has the headers' cells: the pipes inside them are escaped.
    cells = [line.replace("\\|", "").count("|") for line in table.splitlines()
             if line.startswith("|")]
    assert len(set(cells)) == 1 and cells[0] == 11
    assert str(h["valve_switchings_total"]) in row
    assert "1000–2000 bar/s" in table
    assert hydraulic_distance_table(
        {"wet_asphalt": {label: {"summary": summaries["torque"]}}}, label) is None
