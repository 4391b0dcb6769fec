"""Campaigns as data: the product and the sample of axes, the keys, the rows, the bounds.

Pure functions, no runs: a campaign's points follow from its file (product order, a seeded
sample without repeats, ranges drawn within their ends), bad input is one line naming the field,
a fault schedule is checked by the fault model's parser (and needs the inprocess bus), the key
of a fault-free run is what it was before faults could run, a key changes with any parameter
and with the code, the flattened row keeps every key of a summary, and the μ-jump bound is the
paper's closed form on one surface and lies between the two surfaces' bounds on a jump.
"""

from __future__ import annotations

import json
import math
import shlex
from pathlib import Path
from typing import Any

import pytest

from abs_bench.campaigns import CampaignError
from abs_bench.campaigns.bounds import constant_slip_run, peak_friction_run
from abs_bench.campaigns.commands import reproduce_command
from abs_bench.campaigns.execute import make_task, run_point
from abs_bench.campaigns.keys import CodeIdentity, firmware_files, run_key
from abs_bench.campaigns.rows import RowError, flatten
from abs_bench.campaigns.spec import RunSpec, campaign_from_mapping, load_campaign_file
from abs_bench.cli import main
from abs_bench.reports.kinematics import peak_friction_run as paper_peak_run
from abs_bench.reports.kinematics import target_slip_run
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario
from abs_plant.tyre import SURFACES, surface_by_name

CODE = CodeIdentity("f" * 64, "s" * 64, "c" * 40)


def _campaign(**axes: Any) -> dict[str, Any]:
    return {"name": "t", "axes": axes}


# -- product and sample -------------------------------------------------------------------------


def test_the_runs_are_the_product_of_the_axes_in_order() -> None:
    campaign = campaign_from_mapping(_campaign(
        surface=["dry_asphalt", "snow"], initial_speed_m_s=[20.0, 30.0, 25.0],
        controller=["flc", {"name": "pid", "settings": {"kp_dnm": [40000, 60000]}}]))
    assert campaign.product_size == 2 * 3 * 3 == len(campaign.runs)
    points = [(r.scenario.road.to_string(), r.scenario.initial_speed_m_s, r.controller_label)
              for r in campaign.runs]
    assert points[:3] == [("dry_asphalt", 20.0, "flc"), ("dry_asphalt", 20.0, "pid kp_dnm=40000"),
                          ("dry_asphalt", 20.0, "pid kp_dnm=60000")]
    assert points[-1] == ("snow", 25.0, "pid kp_dnm=60000")
    assert len(set(points)) == len(points)


def test_an_axis_left_out_keeps_the_base_scenario_and_the_defaults() -> None:
    campaign = campaign_from_mapping({"name": "t", "scenario": {"end_time_s": 0.7, "pedal": "3000"},
                                      "axes": {"noise_seed": [1, 2]}})
    assert [r.scenario.noise_seed for r in campaign.runs] == [1, 2]
    for run in campaign.runs:
        assert run.scenario.end_time_s == 0.7
        assert run.scenario.pedal.to_string() == "3000.0@0.0"
        assert (run.controller, run.core, run.bus, run.faults) == ("flc-vzlc", "python",
                                                                   "inprocess", ())


def test_a_sample_is_seeded_without_repeats_and_a_subset_of_the_product() -> None:
    axes = {"initial_speed_m_s": [10.0, 15.0, 20.0, 25.0, 30.0], "noise_seed": list(range(20)),
            "surface": list(SURFACES)}
    product = {json.dumps(r.parameters(), sort_keys=True)
               for r in campaign_from_mapping(_campaign(**axes)).runs}
    first = campaign_from_mapping({"name": "t", "sample": 30, "sample_seed": 4, "axes": axes})
    again = campaign_from_mapping({"name": "t", "sample": 30, "sample_seed": 4, "axes": axes})
    other = campaign_from_mapping({"name": "t", "sample": 30, "sample_seed": 5, "axes": axes})
    ids = [json.dumps(r.parameters(), sort_keys=True) for r in first.runs]
    assert len(ids) == len(set(ids)) == 30
    assert set(ids) <= product
    assert first.runs == again.runs
    assert first.runs != other.runs
    assert first.product_size == 400


def test_ranges_are_drawn_within_their_ends() -> None:
    campaign = campaign_from_mapping({
        "name": "t", "sample": 50, "axes": {
            "initial_speed_m_s": {"min": 12.0, "max": 18.0}, "noise_seed": {"min": 3, "max": 5},
            "vehicle_speed_noise_m_s": {"min": 0.0, "max": 0.1}}})
    speeds = [r.scenario.initial_speed_m_s for r in campaign.runs]
    seeds = {r.scenario.noise_seed for r in campaign.runs}
    assert all(12.0 <= v <= 18.0 for v in speeds)
    assert len(set(speeds)) > 40  # drawn, not taken from a few values
    assert seeds <= {3, 4, 5} and len(seeds) > 1
    assert campaign.product_size is None


@pytest.mark.parametrize(("mapping", "words"), [
    ({"axes": {"speed": [1.0]}}, "unknown ['speed']"),
    ({"axes": {"initial_speed_m_s": []}}, "non-empty list"),
    ({"axes": {"initial_speed_m_s": [-3.0]}}, "initial_speed_m_s > 0"),
    ({"axes": {"initial_speed_m_s": {"min": 1.0, "max": 2.0}}}, "only with sample"),
    ({"axes": {"surface": ["ice"]}}, "surface"),
    ({"axes": {"controller": ["fuzzy"]}}, "Expected a controller among"),
    ({"axes": {"controller": [{"name": "pid", "settings": {"z0_q15": 27000}}]}}, "z0_q15"),
    ({"axes": {"controller": [{"name": "pid", "settings": {"kp_dnm": -1}}]}}, "kp_dnm"),
    ({"axes": {"core": ["rust"]}}, "core"),
    ({"axes": {"bus": ["vcan0"]}}, "inprocess, netns, sandbox"),
    ({"axes": {"secoc": [True]}}, "secoc values among off, on"),
    ({"axes": {"control_tick_s": [0.0013]}}, "tick"),
    ({"axes": {"initial_speed_m_s": [400.0]}}, "VehicleSpeed"),
    ({"name": "a b"}, "name"),
    ({"sample": 0}, "sample"),
    ({"sample_seed": 3}, "only with sample"),
    ({"colour": "red"}, "unknown ['colour']"),
])
def test_bad_campaigns_are_one_line_naming_what_is_wrong(mapping: dict[str, Any],
                                                          words: str) -> None:
    with pytest.raises(CampaignError) as caught:
        campaign_from_mapping({"name": "t", **mapping})
    assert words in str(caught.value)
    assert "\n" not in str(caught.value)


def test_fault_schedules_are_an_axis_checked_by_the_fault_parser() -> None:
    drop, delay = "drop:WheelSpeed:rate=0.1", "delay:BrakeTorqueCmd:by=2ms:from=0.1"
    campaign = campaign_from_mapping(_campaign(faults=[[], [drop], [drop, delay]],
                                               core=["python", "c"]))
    # The faults axis is the last one: it varies fastest.
    assert [(r.core, r.faults) for r in campaign.runs] == [
        (core, schedule) for core in ("python", "c") for schedule in ((), (drop,), (drop, delay))]
    assert campaign.runs[2].parameters()["faults"] == [drop, delay]
    for schedule, words in (([drop, "drop:WheelSpeed:rat=0.1"], "'drop:WheelSpeed:rat=0.1'"),
                            (["bogus"], "fault kind among drop"),
                            (["drop:Nope"], "'drop:Nope'")):
        with pytest.raises(CampaignError) as caught:
            campaign_from_mapping(_campaign(faults=[[], schedule]))
        assert words in str(caught.value) and "\n" not in str(caught.value)
    for bad, words in (({"faults": ["drop:WheelSpeed"]}, "a list of fault spec strings"),
                       ({"faults": [[drop]], "bus": ["inprocess", "netns"]},
                        "Expected bus inprocess for a run with faults")):
        with pytest.raises(CampaignError, match=words):
            campaign_from_mapping(_campaign(**bad))
    with pytest.raises(CampaignError, match="on the faults axis"):
        campaign_from_mapping({"name": "t", "scenario": {"faults": [drop]}})


def test_the_key_of_a_fault_free_run_is_what_it_was_before_faults_ran() -> None:
    """Pinned: the key of this point as the code before the faults axis made it (8ef6a3c)."""
    for axes in ({"surface": ["snow"]}, {"surface": ["snow"], "faults": [[]]}):
        run = campaign_from_mapping(_campaign(**axes)).runs[0]
        assert run.parameters()["faults"] == []
        assert run_key(run.parameters(), CODE) == "9c79c5d59df0b2a4fc908dcaf828e62a"


def test_the_command_line_refuses_bad_input_in_one_line_before_any_run(
        capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    for argv, words in ((["--fault", "drop:WheelSpeed:rate=0.1", "--fault", "drop:Nope"],
                         "the fault spec 'drop:Nope'"),
                        (["--fault", "drop:WheelSpeed:rate=0.1", "--bus", "netns"],
                         "bus inprocess"),
                        (["--setting", "pid:kp_dnm=1"], "pid is not one"),
                        (["--setting", "pid:kp"], "CONTROLLER:NAME=VALUE"),
                        (["--dask", "not an address"], "--dask"),
                        (["--dask", "tcp://h:8786", "--workers", "2"], "--workers only"),
                        (["-f", str(tmp_path / "none.toml")], "readable campaign file")):
        assert main(["sweep", "--out", str(tmp_path / "ds"), *argv]) == 2
        err = capsys.readouterr().err.strip()
        assert words in err and "\n" not in err, err
    assert not (tmp_path / "ds").exists()


def test_a_campaign_file_and_options_make_one_campaign(tmp_path: Path) -> None:
    path = tmp_path / "speeds.toml"
    path.write_text('[scenario]\nend_time_s = 0.5\n[axes]\ninitial_speed_m_s = [20.0, 30.0]\n'
                    'controller = ["flc", {name = "pid", settings = {kp_dnm = 50000}}]\n')
    mapping = load_campaign_file(path)
    campaign = campaign_from_mapping(mapping)
    assert campaign.name == "speeds"
    assert len(campaign.runs) == 4
    assert {r.controller_label for r in campaign.runs} == {"flc", "pid kp_dnm=50000"}
    json_path = tmp_path / "same.json"
    json_path.write_text(json.dumps({**mapping, "name": "speeds"}))
    assert campaign_from_mapping(load_campaign_file(json_path)).runs == campaign.runs


# -- keys ---------------------------------------------------------------------------------------


def test_a_key_changes_with_every_parameter_and_with_the_code() -> None:
    base = RunSpec(Scenario(), "flc-vzlc")
    changed = [
        RunSpec(Scenario(noise_seed=1), "flc-vzlc"),
        RunSpec(Scenario(initial_speed_m_s=29.0), "flc-vzlc"),
        RunSpec(Scenario(), "flc"),
        RunSpec(Scenario(), "flc-vzlc", settings=(("z0_schedule", 0),)),
        RunSpec(Scenario(), "flc-vzlc", core="c"),
        RunSpec(Scenario(), "flc-vzlc", bus="netns"),
        RunSpec(Scenario(), "flc-vzlc", faults=("x",)),
        RunSpec(Scenario(), "flc-vzlc", secoc="on"),
    ]
    key = run_key(base.parameters(), CODE)
    keys = {run_key(r.parameters(), CODE) for r in changed}
    assert key not in keys and len(keys) == len(changed)
    assert run_key(RunSpec(Scenario(), "flc-vzlc").parameters(), CODE) == key
    for code in (CodeIdentity("0" * 64, CODE.source_hash, CODE.project_commit),
                 CodeIdentity(CODE.firmware_hash, "0" * 64, CODE.project_commit),
                 CodeIdentity(CODE.firmware_hash, CODE.source_hash, "0" * 40)):
        assert run_key(base.parameters(), code) != key


def test_a_worker_with_other_code_runs_nothing_and_says_so() -> None:
    spec = RunSpec(Scenario(), "flc-vzlc")
    row = run_point(make_task("t", run_key(spec.parameters(), CODE), spec, CODE))
    assert row["status"] == "failed" and "stopping_distance_m" not in row  # no run was made
    assert "the worker's code differs from the client's (firmware_hash" in row["error"]
    assert row["firmware_hash"] == CODE.firmware_hash  # the row names what was asked


def test_the_firmware_hash_covers_table_calibration_and_both_cores() -> None:
    names = {p.name for p in firmware_files()}
    assert {"fuzzy_table.json", "calibration.json", "core.py", "lag.py", "abs_core.c",
            "abs_lag.h"} <= names
    assert not {n for n in names if n.endswith((".so", ".o"))}


def test_parameters_round_trip() -> None:
    run = RunSpec(Scenario(road=SurfaceProfile.parse("dry_asphalt,snow@20"), noise_seed=4),
                  "pid", settings=(("kp_dnm", 5000),), core="c", bus="sandbox", secoc="on")
    assert RunSpec.from_parameters(json.loads(json.dumps(run.parameters()))) == run


# -- rows ---------------------------------------------------------------------------------------


def test_flattening_keeps_every_key_and_gives_stable_columns() -> None:
    summary = {"a": 1.5, "contract": {"met": True, "violations": {"missed": 2}},
               "ecu_first_fault": None, "ecu_faults": [{"t_s": 0.1, "fault": "X"}],
               "scenario": {"params": {"mass_kg": 450.0}}, "nan": math.nan}
    row = flatten(summary)
    assert row == {"a": 1.5, "contract_met": True, "contract_violations": '{"missed": 2}',
                   "ecu_first_fault_t_s": None, "ecu_first_fault_fault": None,
                   "ecu_faults": '[{"fault": "X", "t_s": 0.1}]',
                   "scenario_params_mass_kg": 450.0, "nan": None}
    with_fault = flatten({**summary, "ecu_first_fault": {"t_s": 0.2, "fault": "Y"}})
    assert set(with_fault) == set(row)
    with pytest.raises(RowError):
        flatten({"a_b": 1, "a": {"b": 2}})


# -- bounds -------------------------------------------------------------------------------------


@pytest.mark.parametrize("surface", list(SURFACES))
@pytest.mark.parametrize("speed", [12.0, 30.0])
def test_on_one_surface_the_bounds_are_the_papers_closed_form(surface: str, speed: float) -> None:
    scenario = Scenario(initial_speed_m_s=speed, road=SurfaceProfile.uniform(surface))
    mine, paper = constant_slip_run(scenario), target_slip_run(
        surface_by_name(surface), 0.1, scenario.params, speed)
    assert mine.distance_m == pytest.approx(paper.distance_m, rel=1e-12)
    assert mine.stop_time_s == (None if paper.stop_time_s is None
                                else pytest.approx(paper.stop_time_s, rel=1e-12))
    assert peak_friction_run(scenario).distance_m == pytest.approx(
        paper_peak_run(surface_by_name(surface), scenario.params, speed).distance_m, rel=1e-12)


def test_a_mu_jump_bound_lies_between_its_surfaces_and_follows_the_jump() -> None:
    dry, snow = (constant_slip_run(Scenario(road=SurfaceProfile.uniform(s)))
                 for s in ("dry_asphalt", "snow"))
    jumps = [constant_slip_run(Scenario(road=SurfaceProfile.parse(f"dry_asphalt,snow@{x}")))
             for x in (5.0, 20.0, 35.0)]
    for jump in jumps:
        assert dry.distance_m < jump.distance_m < snow.distance_m
    # The later the car reaches snow, the shorter the stop.
    assert jumps[0].distance_m > jumps[1].distance_m > jumps[2].distance_m
    # A jump beyond where the dry stop ends changes nothing.
    beyond = constant_slip_run(Scenario(road=SurfaceProfile.parse("dry_asphalt,snow@60")))
    assert beyond.distance_m == pytest.approx(dry.distance_m, rel=1e-12)


def test_a_reproduce_command_rebuilds_the_scenario_or_names_a_file(tmp_path: Path) -> None:
    plain = RunSpec(Scenario(noise_seed=3, control_tick_s=0.002), "pid",
                    settings=(("kp_dnm", 5000),), core="c")
    command = reproduce_command(plain.parameters(), "out", tmp_path, "k1")
    assert "--pid-kp 500.0" in command and "--seed 3" in command and "--tick-ms 2.0" in command
    assert "--scenario" not in command and not (tmp_path / "k1.json").exists()
    heavy = RunSpec(Scenario().replace(params=Scenario().params.replace(mass_kg=500.0)), "flc")
    command = reproduce_command(heavy.parameters(), "out", tmp_path, "k2")
    assert f"--scenario {tmp_path / 'k2.json'}" in command and "--speed" not in command
    assert Scenario.from_file(tmp_path / "k2.json") == heavy.scenario
    faulted = RunSpec(Scenario(), "pid", faults=("drop:WheelSpeed:rate=0.1", "freeze:WheelSpeed"))
    words = shlex.split(reproduce_command(faulted.parameters(), "out", tmp_path, "k3"))
    at = [i for i, word in enumerate(words) if word == "--fault"]
    assert [words[i + 1] for i in at] == list(faulted.faults)
    assert "--fault" not in reproduce_command(plain.parameters(), "out", tmp_path, "k1")
