"""The vehicle as a campaign axis, and ``abs-bench robustness``'s cases as a campaign file.

* ``examples/robustness.toml`` is what :mod:`abs_bench.campaigns.robustness_file` makes, and its
  runs are the robustness cases, scenario for scenario, in the cases' order; how each case's
  distance is judged follows from its scenario alone;
* ``abs-bench sweep`` runs a few of those cases on Dask, and each row's verdict is the one
  ``abs-bench robustness`` gives the same case; ``sweep report`` shows them;
* a field that does not apply to a vehicle of the campaign, and what the bench does not offer
  the four-wheel car in a campaign, are refused in one line before any run; SecOC it offers;
* ``--vehicle`` is an axis of ``abs-bench sweep``'s command line as ``--surface`` is.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from abs_bench.campaigns import CampaignError
from abs_bench.campaigns.dataset import read_rows
from abs_bench.campaigns.execute import make_task, run_point
from abs_bench.campaigns.keys import run_key, this_code
from abs_bench.campaigns.robustness_file import PATH, campaign_text
from abs_bench.campaigns.spec import campaign_from_mapping, load_campaign_file
from abs_bench.cli import build_parser, main
from abs_bench.cli.sweep import campaign_mapping
from abs_bench.reports import robustness

#: Short stops (dry asphalt) of three kinds: judged against the bound, after a grade change,
#: and not judged (the driver pumps the pedal).
FEW = ("offset-0.3-dry", "grade-change-dry", "pump-dry")


def test_the_campaign_file_is_generated_and_holds_the_cases() -> None:
    assert PATH.read_text(encoding="utf-8") == campaign_text(), (
        "run python -m abs_bench.campaigns.robustness_file")
    campaign = campaign_from_mapping(load_campaign_file(PATH))
    cases = robustness.cases()
    assert [run.scenario for run in campaign.runs] == [case.scenario for case in cases]
    assert {run.vehicle for run in campaign.runs} == {"four-wheel"}
    assert all(robustness.distance_judgement(c.scenario) == c.distance for c in cases)


@pytest.mark.slow
def test_a_sweep_of_the_cases_gives_the_robustness_verdicts(tmp_path: Path) -> None:
    mapping = load_campaign_file(PATH)
    keys = [case.key for case in robustness.cases()]
    mapping["points"] = [mapping["points"][keys.index(key)] for key in FEW]
    path = tmp_path / "few.json"
    path.write_text(json.dumps(mapping))
    assert main(["sweep", "-f", str(path), "--out", str(tmp_path / "ds"), "--workers", "2",
                 "--quiet"]) == 0
    rows = {row["run_key"]: row for row in read_rows(tmp_path / "ds", "robustness")}
    code = this_code()
    keyed = [run_key(run.parameters(), code) for run in campaign_from_mapping(mapping).runs]
    assert sorted(rows) == sorted(keyed)
    by_case = {key: rows[k] for key, k in zip(FEW, keyed, strict=True)}
    cases = {case.key: case for case in robustness.cases()}
    for key in FEW:
        alone = robustness.run_case(cases[key], "c")
        row = by_case[key]
        assert row["status"] == "ok" and row["vehicle"] == "four-wheel"
        assert row["robustness_passed"] == alone["passed"], key
        assert json.loads(row["robustness_failed"]) == alone["failed"], key
        assert row["robustness_distance_judged"] == alone["distance_judged"]
        assert row["stopping_distance_m"] == alone["distance_m"]
        assert row["robustness_over_bound"] == alone["over_bound"]
    assert main(["sweep", "report", str(tmp_path / "ds"), "--out", str(tmp_path / "r")]) == 0
    report = (tmp_path / "r" / "report.md").read_text(encoding="utf-8")
    passed = sum(1 for row in by_case.values() if row["robustness_passed"])
    assert f"**{passed} of {len(FEW)}** runs pass" in report


@pytest.mark.parametrize(("change", "words"), [
    ({"axes": {"vehicle": ["quarter-car", "four-wheel"], "grade_pct": [0.0, 4.0]}},
     "grade_pct (on an axis) is a field of the four-wheel car only, and the campaign runs "
     "the quarter-car car too"),
    ({"axes": {"vehicle": ["four-wheel"]}, "scenario": {"vehicle_speed_noise_m_s": 0.05}},
     "vehicle_speed_noise_m_s (on the base scenario) is a field of the quarter-car car only"),
    ({"axes": {"vehicle": ["four-wheel"], "bus": ["netns"]}},
     "Expected bus inprocess for the four-wheel car's runs"),
    ({"axes": {"vehicle": ["lorry"]}}, "Expected axis vehicle values among quarter-car, "
     "four-wheel, but got 'lorry'"),
    ({"axes": {"accel_bias_m_s2": [0.1]}, "points": [{"accel_bias_m_s2": 0.2}]},
     "accel_bias_m_s2 on an axis or on points, not both"),
])
def test_what_does_not_apply_to_a_vehicle_is_refused_in_one_line(
        change: dict[str, object], words: str) -> None:
    with pytest.raises(CampaignError) as caught:
        campaign_from_mapping({"name": "refused", **change})
    assert words in str(caught.value)
    assert "\n" not in str(caught.value)


def test_a_quarter_car_run_has_no_vehicle_in_its_parameters() -> None:
    """So its key is the one it had before the vehicle axis."""
    campaign = campaign_from_mapping({"name": "s", "sample": 5, "axes": {
        "initial_speed_m_s": {"min": 10.0, "max": 40.0}, "surface": ["snow", "dry_asphalt"]}})
    assert all("vehicle" not in run.parameters() for run in campaign.runs)


def test_the_vehicle_is_an_axis_of_the_command_line_as_the_others_are(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    args = build_parser().parse_args(
        ["sweep", "--vehicle", "quarter-car", "four-wheel", "--surface", "dry_asphalt", "snow",
         "--controller", "pid"])
    campaign = campaign_from_mapping(campaign_mapping(args))
    assert sorted((run.vehicle, run.scenario.road_string) for run in campaign.runs) == [
        ("four-wheel", "dry_asphalt"), ("four-wheel", "snow"),
        ("quarter-car", "dry_asphalt"), ("quarter-car", "snow")]
    # Beside a file, the option replaces the file's axis.
    path = tmp_path / "cars.toml"
    path.write_text('[axes]\nvehicle = ["quarter-car"]\nsurface = ["snow"]\n')
    args = build_parser().parse_args(["sweep", "-f", str(path), "--vehicle", "four-wheel"])
    assert {run.vehicle for run in campaign_from_mapping(campaign_mapping(args)).runs} == {
        "four-wheel"}
    # A vehicle the bench does not know, or what it does not offer, is one line.
    with pytest.raises(SystemExit) as refused:
        main(["sweep", "--vehicle", "tricycle", "--out", str(tmp_path / "ds")])
    assert refused.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "tricycle" in err and "\n" not in err
    assert main(["sweep", "--vehicle", "four-wheel", "--bus", "netns", "--out",
                 str(tmp_path / "ds")]) == 2
    err = capsys.readouterr().err.strip()
    assert "inprocess" in err and "four-wheel" in err and "\n" not in err
    assert not (tmp_path / "ds").exists()


def test_a_four_wheel_campaign_with_secoc_on_runs_both_layers_and_computes_the_same() -> None:
    """SecOC is the four-wheel car's too: its campaign runs take the secured frames
    (``abs-bench run --vehicle four-wheel --bus inprocess --secoc on``), every command
    authentic, one session, and the stop is the one SecOC off computes."""
    rows = {}
    for secoc in ("off", "on"):
        campaign = campaign_from_mapping({"name": "fw-secoc", "scenario": {"end_time_s": 0.3},
                                          "axes": {"vehicle": ["four-wheel"],
                                                   "secoc": [secoc]}})
        (spec,) = campaign.runs
        assert spec.vehicle == "four-wheel" and spec.secoc == secoc
        code = this_code()
        rows[secoc] = run_point(make_task("t", run_key(spec.parameters(), code), spec, code))
    on, off = rows["on"], rows["off"]
    assert on["status"] == "ok", on["error"]
    assert on["secoc_mode"] == "on" and on["ticks"] > 0
    assert on["secoc_commands_authentic"] == on["ticks"]
    assert on["secoc_commands_rejected"] == 0 and on["secoc_sessions"] == 1
    assert "secoc_commands_authentic" not in off
    assert on["stopping_distance_m"] == off["stopping_distance_m"]
    assert on["robustness_passed"] == off["robustness_passed"]


@pytest.mark.slow
def test_a_sweep_over_both_vehicles_gives_a_row_of_each(tmp_path: Path) -> None:
    assert main(["sweep", "--name", "cars", "--vehicle", "quarter-car", "four-wheel",
                 "--surface", "dry_asphalt", "--end-time", "0.3", "--workers", "2", "--quiet",
                 "--out", str(tmp_path / "ds")]) == 0
    rows = read_rows(tmp_path / "ds", "cars")
    assert sorted(row["vehicle"] or "quarter-car" for row in rows) == [
        "four-wheel", "quarter-car"]
    assert all(row["status"] == "ok" and row["stopping_distance_m"] > 0 for row in rows)
