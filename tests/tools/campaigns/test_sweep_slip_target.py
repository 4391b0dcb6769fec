"""The ECU's slip target as a campaign axis (``[axes] slip_target``, ``sweep --slip-target``).

* a campaign over both vehicles and both slip targets, in-process, gives the rows of
  ``abs-bench run --vehicle V --bus inprocess --slip-target S``: the same stopping distance, run
  by run, and the row's ``slip_target`` says which ran; a campaign file's axis is the command
  line's;
* the report tells the two modes apart, and a worst case's command names ``--slip-target`` when
  the run's is not the car's default, and makes that run;
* a bad value is one line and exit status 2, before any run;
* without the axis a run's key is the one it had before the axis (keys computed at the commit
  before it, with a fixed code identity), and a run at its car's default slip target has that
  same key.
"""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from typing import Any

import pytest

from abs_bench.campaigns import CampaignError
from abs_bench.campaigns.dataset import read_rows
from abs_bench.campaigns.keys import CodeIdentity, run_key
from abs_bench.campaigns.report import write_report
from abs_bench.campaigns.spec import campaign_from_mapping
from abs_bench.cli import build_parser, main
from abs_bench.cli.sweep import campaign_mapping

VEHICLES = ("quarter-car", "four-wheel")
MODES = ("fixed", "adaptive")
#: Long enough on snow for the two modes' stops to part (by a few millimetres at 0.5 s).
SCENARIO = ["--surface", "snow", "--end-time", "0.5"]


def _single_run(tmp_path: Path, vehicle: str, mode: str) -> dict[str, Any]:
    out = tmp_path / f"run-{vehicle}-{mode}"
    assert main(["run", "--vehicle", vehicle, "--bus", "inprocess", "--slip-target", mode,
                 *SCENARIO, "--out", str(out), "--no-plots", "--quiet"]) == 0
    summary: dict[str, Any] = json.loads((out / "summary.json").read_text())
    return summary


@pytest.fixture(scope="module")
def dataset(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The four runs (both vehicles × both slip targets) swept on the local pool."""
    where = tmp_path_factory.mktemp("slip")
    assert main(["sweep", "--name", "slip", "--vehicle", *VEHICLES, "--slip-target", *MODES,
                 *SCENARIO, "--workers", "2", "--quiet", "--out", str(where / "ds")]) == 0
    return where / "ds"


@pytest.mark.slow
def test_each_row_is_abs_bench_run_with_that_slip_target(dataset: Path, tmp_path: Path) -> None:
    rows = read_rows(dataset, "slip")
    assert len(rows) == 4 and all(r["status"] == "ok" for r in rows), [r["error"] for r in rows]
    by_run = {(r["vehicle"], r["slip_target"]): r["stopping_distance_m"] for r in rows}
    assert sorted(by_run) == sorted((v, m) for v in VEHICLES for m in MODES)
    for vehicle in VEHICLES:
        single = {mode: _single_run(tmp_path, vehicle, mode) for mode in MODES}
        for mode in MODES:
            assert single[mode]["slip_target"] == mode
            assert by_run[vehicle, mode] == single[mode]["stopping_distance_m"], (vehicle, mode)
        # Otherwise the rows would match whichever mode the runs ignored the axis for.
        assert by_run[vehicle, "fixed"] != by_run[vehicle, "adaptive"], vehicle


def test_the_campaign_files_axis_is_the_command_lines(tmp_path: Path) -> None:
    path = tmp_path / "slip.toml"
    path.write_text('[scenario]\nend_time_s = 0.5\n[axes]\nsurface = ["snow"]\n'
                    'vehicle = ["quarter-car", "four-wheel"]\n'
                    'slip_target = ["fixed", "adaptive"]\n')
    from_file = campaign_from_mapping(campaign_mapping(build_parser().parse_args(
        ["sweep", "-f", str(path)])))
    from_options = campaign_from_mapping({**campaign_mapping(build_parser().parse_args(
        ["sweep", "--vehicle", *VEHICLES, "--slip-target", *MODES, *SCENARIO])),
        "name": "slip"})
    assert [r.parameters() for r in from_file.runs] == [r.parameters()
                                                         for r in from_options.runs]
    assert sorted((r.vehicle, r.slip_target_mode) for r in from_file.runs) == sorted(
        (v, m) for v in VEHICLES for m in MODES)
    # Beside a file, the option replaces the file's axis.
    only = campaign_from_mapping(campaign_mapping(build_parser().parse_args(
        ["sweep", "-f", str(path), "--slip-target", "adaptive"])))
    assert {r.slip_target_mode for r in only.runs} == {"adaptive"}


@pytest.mark.slow
def test_the_report_tells_the_modes_apart_and_its_command_makes_the_run(
        dataset: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    done = write_report(dataset, tmp_path / "report", worst=2)
    text = done.path.read_text()
    assert "| slip target | `adaptive`, `fixed` |" in text
    assert "| flc-vzlc, slip target adaptive | snow |" in text
    assert "| flc-vzlc, slip target fixed | snow |" in text
    commands = [shlex.split(line.split(": `", 1)[1].rstrip("`")) for line in text.splitlines()
                if line.startswith(("1. `", "2. `"))]
    # The worst cases are the quarter car's two runs: only the adaptive one names the option.
    named = [words for words in commands if "--slip-target" in words]
    assert named and all(w[w.index("--slip-target") + 1] == "adaptive" for w in named)
    assert any("--slip-target" not in words for words in commands)
    words = named[0]
    monkeypatch.chdir(tmp_path)
    assert main([*words[1:], "--no-plots", "--quiet"]) == 0
    summary = json.loads((tmp_path / words[words.index("--out") + 1] / "summary.json")
                         .read_text())
    (row,) = [r for r in read_rows(dataset, "slip")
              if r["vehicle"] == "quarter-car" and r["slip_target"] == "adaptive"]
    assert summary["slip_target"] == "adaptive"
    assert summary["stopping_distance_m"] == row["stopping_distance_m"]


@pytest.mark.parametrize(("axes", "said"), [
    ({"slip_target": ["sticky"]}, "Expected axis slip_target values among fixed, adaptive, but "
                                  "got 'sticky'."),
    ({"slip_target": "fixed"}, "Expected axis slip_target to be a non-empty list, but got "
                               "'fixed'."),
    ({"slip_target": []}, "Expected axis slip_target to be a non-empty list"),
    ({"slip_target": ["adaptive"], "controller": [{"name": "none",
                                                   "settings": {"torque_dnm": [8000]}}]},
     "Expected no slip_target with controller none"),
])
def test_a_bad_slip_target_is_refused_in_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str], axes: dict[str, Any],
        said: str) -> None:
    with pytest.raises(CampaignError, match=said.replace("(", r"\(").replace(")", r"\)")):
        campaign_from_mapping({"name": "bad", "axes": axes})
    path = tmp_path / "bad.json"
    path.write_text(json.dumps({"axes": axes}))
    assert main(["sweep", "-f", str(path), "--out", str(tmp_path / "ds")]) == 2
    err = capsys.readouterr().err.strip()
    assert said in err and "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "ds").exists()


def test_a_bad_slip_target_option_is_refused_in_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as refused:
        main(["sweep", "--slip-target", "sticky", "--out", str(tmp_path / "ds")])
    assert refused.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "sticky" in err[-1] and "--slip-target" in err[-1]
    assert not any("Traceback" in line for line in err)
    assert not (tmp_path / "ds").exists()


def test_a_slip_target_with_another_ecu_is_refused_in_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["sweep", "--bus", "netns", "--slip-target", "adaptive", "--ecu-cmd",
                 "abs-ecu --interface {interface} --channel {channel}", "--out",
                 str(tmp_path / "ds")]) == 2
    err = capsys.readouterr().err.strip()
    assert "slip_target" in err and "--ecu-cmd" in err and "\n" not in err


#: Keys of runs without the axis, computed at 0720163 (before it) with :data:`CODE`: the code's
#: hashes are fixed so that only the parameters can move them.
CODE = CodeIdentity("f" * 64, "s" * 64, "c" * 40)
KEYS_BEFORE = {
    ("quarter-car", "dry_asphalt", "python"): "27270fe7319250d22068e63fa8c6f52d",
    ("four-wheel", "dry_asphalt", "python"): "b1270f322c8f1f1eb58bbeb19ae8b195",
    ("quarter-car", "dry_asphalt", "c"): "0f17d6d969f4e38379003a69fe52ae90",
    ("four-wheel", "dry_asphalt", "c"): "d77c353cd81cb922a4b9d4c6693bb0d8",
    ("quarter-car", "snow", "python"): "b8ad0a91ae55494acd54db02c2a8d498",
    ("four-wheel", "snow", "python"): "e0132fae8c8d2e7c1e2f3f217e5893b0",
    ("quarter-car", "snow", "c"): "f6309c1705def8457f05945e4c853da9",
    ("four-wheel", "snow", "c"): "769ec575001d623fa8a4fc3d265f9722",
}
BEFORE = {"name": "k", "scenario": {"end_time_s": 0.4},
          "axes": {"surface": ["dry_asphalt", "snow"], "core": ["python", "c"],
                   "vehicle": list(VEHICLES)}}
#: A sampled campaign with a range (its draws must not move either), at 0720163.
SAMPLED_BEFORE = [(38.681, "f3dd79c3b736d12d57549ae7bf8adf5d"),
                  (37.0362, "911bb27473da39667d436b58ffb81ad0"),
                  (25.305, "ea2afcd12cbf6c876679dfa0d2aec0c4")]


def _keys(mapping: dict[str, Any]) -> dict[tuple[str, str, str], str]:
    return {(r.vehicle, r.scenario.road_string, r.core): run_key(r.parameters(), CODE)
            for r in campaign_from_mapping(mapping).runs}


def test_a_run_without_the_axis_keeps_its_key() -> None:
    campaign = campaign_from_mapping(BEFORE)
    assert [(r.vehicle, r.scenario.road_string, r.core) for r in campaign.runs] == list(
        KEYS_BEFORE)
    assert all("slip_target" not in r.parameters() for r in campaign.runs)
    assert _keys(BEFORE) == KEYS_BEFORE
    sampled = campaign_from_mapping({
        "name": "s", "sample": 3, "sample_seed": 2, "axes": {
            "initial_speed_m_s": {"min": 10.0, "max": 40.0}, "surface": ["snow", "dry_asphalt"]}})
    assert [(r.scenario.initial_speed_m_s, run_key(r.parameters(), CODE))
            for r in sampled.runs] == SAMPLED_BEFORE


def test_a_run_at_its_cars_default_slip_target_is_the_run_without_the_axis() -> None:
    defaults = {**BEFORE, "axes": {**BEFORE["axes"], "slip_target": ["fixed", "adaptive"]}}
    keyed = {(r.vehicle, r.scenario.road_string, r.core, r.slip_target_mode):
             run_key(r.parameters(), CODE) for r in campaign_from_mapping(defaults).runs}
    assert len(keyed) == 2 * len(KEYS_BEFORE)
    default = {"quarter-car": "fixed", "four-wheel": "adaptive"}
    other = {"quarter-car": "adaptive", "four-wheel": "fixed"}
    for (vehicle, road, core), key in KEYS_BEFORE.items():
        assert keyed[vehicle, road, core, default[vehicle]] == key
        assert keyed[vehicle, road, core, other[vehicle]] not in KEYS_BEFORE.values()
