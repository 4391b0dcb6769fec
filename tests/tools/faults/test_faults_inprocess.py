"""Faulted runs in-process: reproducible, logged on both sides, judged; the campaign; foreign
commands counted in every mode."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pytest

from abs_bench.faults.campaign import Case, campaign_cases, control_messages, run_campaign
from abs_bench.faults.report import FIGURE_NAME, REPORT_NAME, write_report
from abs_bench.logs.buslog import read_log
from abs_bench.runs.buses import BusSpec
from abs_bench.runs.controllers import ecu_spec, make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_bench.runs.orchestrate import run_over_bus
from abs_dbc import default_codec
from abs_dbc.vehicles import VEHICLES, Capability, CapabilityError
from abs_link.fault_spec import KINDS, parse_faults
from abs_link.run_contract import describe_broken, realtime_contract
from abs_plant.app import PlantApp
from abs_plant.scenario import Scenario

if TYPE_CHECKING:
    from conftest import Car

CODEC = default_codec()
BENCH = [sys.executable, "-m", "abs_bench.cli"]


def faulted_run(car: Car, specs: list[str], end_time_s: float = 1.0
                ) -> tuple[np.ndarray, dict]:
    scenario = car.scenario(end_time_s=end_time_s, faults=parse_faults(specs))
    result = run_inprocess(scenario, car.ecu())
    return result.trace, result.summary


@pytest.mark.slow
def test_a_seeded_fault_run_is_reproducible_and_its_seed_matters(car: Car) -> None:
    spec = f"corrupt:{car.tick_message}:bits=1:rate=0.2:from=0.3:seed={{}}"
    first, summary = faulted_run(car, [spec.format(1)])
    again, _ = faulted_run(car, [spec.format(1)])
    other, _ = faulted_run(car, [spec.format(2)])
    assert first.tobytes() == again.tobytes()
    assert first.tobytes() != other.tobytes()
    assert summary["faults"][0]["hit"] > 0 and summary["faults"][0]["first_hit_s"] >= 0.3


def test_a_burst_of_stale_crcs_faults_the_ecu_within_its_debounce() -> None:
    tick_s = 0.001
    scenario = Scenario(end_time_s=1.0, faults=parse_faults(
        ["corrupt:WheelSpeed:bits=1:from=0.5:for=50ms"]))
    app = make_ecu_app("flc-vzlc", tick_s)
    states = []

    def note(_plant: PlantApp) -> None:
        states.append(app.core.outputs.state.name)

    run_inprocess(scenario, app, on_tick=note)
    first_fault = states.index("FAULT")
    assert 500 <= first_fault <= 502  # the 3rd bad frame qualifies (supervision's table)
    assert app.core.outputs.counters.streams[0].crc == 50


@pytest.mark.slow
def test_faults_on_the_command_stream_are_counted_by_the_plant(car: Car) -> None:
    command = car.command_message
    _, summary = faulted_run(car, [f"duplicate:{command}:from=0.2:for=100ms"])
    assert summary["foreign_commands"] == 100 == summary["late_commands"]
    _, summary = faulted_run(car, [f"corrupt:{command}:bits=1:from=0.2:for=100ms"])
    assert summary["invalid_commands"] + summary["late_commands"] >= 100
    _, summary = faulted_run(car, [f"drop:{command}:from=0.2:for=10ms"])
    assert summary["missed_commands"] == 10


def test_a_second_sender_is_foreign_in_any_mode_and_breaks_a_realtime_contract(
        car: Car) -> None:
    app = PlantApp(car.scenario())
    for _tick in range(20):
        counter = app.wheel_speed_counter
        app.tick_frames()
        app.on_frame(car.command(counter, 123.0))   # the attacker's, first: applied
        app.on_frame(car.command(counter, 1000.0))  # the ECU's: a second answer
        for other in range(16):           # one for every counter value, as the tester did
            if other != counter:
                app.on_frame(car.command(other, 4000.0))
        assert app.command_for_tick() == (123.0,) * app.plant.corners
        app.advance()
    stats = app.stats
    assert stats.received == 20 and stats.foreign == 20 * 16 and stats.late == 20 * 16
    contract = realtime_contract(ticks=20, deadline_misses=0, foreign_commands=stats.foreign)
    assert contract["met"] is False
    assert "320 foreign commands" in describe_broken(contract)
    assert realtime_contract(ticks=20, deadline_misses=0)["met"] is True


def test_a_late_answer_of_a_slow_ecu_is_late_but_not_foreign(car: Car) -> None:
    app = PlantApp(car.scenario())
    previous = None
    for _tick in range(10):
        counter = app.wheel_speed_counter
        app.tick_frames()
        if previous is not None:  # the answer to the previous tick, one tick late
            app.on_frame(car.command(previous, 500.0))
        previous = counter
        app.advance()
    assert app.stats.late == 9 and app.stats.foreign == 0 and app.stats.missed == 10


@pytest.mark.slow
def test_run_with_faults_logs_both_sides_of_the_link_and_says_what_happened(
        tmp_path: Path, car: Car) -> None:
    out = tmp_path / "run"
    ws = car.tick_message
    done = subprocess.run(
        [*BENCH, "run", "--bus", "inprocess", "--vehicle", car.name, "--end-time", "1",
         "--no-plots", "--quiet", "--fault", f"drop:{ws}:rate=0.1:from=0.5:seed=3", "--fault",
         "babble:0x7A5:count=2:from=0.8", "--out", str(out)],
        capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    assert "FAULTED" in done.stdout and "as the faults injected made it" in done.stderr
    summary = json.loads((out / "summary.json").read_text())
    link = summary["fault_link"]
    assert link["via"] == "inprocess" and [f["fault"] for f in summary["faults"]] == [
        f"drop:{ws}:rate=0.1:from=0.5:seed=3", "babble:0x7A5:count=2:from=0.8"]
    plant_side = list(read_log(out / "bus.log"))
    ecu_side = list(read_log(out / "bus-ecu.log"))
    # Every frame each node sent, and every one the link delivered, is in its side's log.
    assert len(plant_side) == link["sent"]["PLANT"] + link["delivered"]["PLANT"]
    assert len(ecu_side) == link["sent"]["ECU"] + link["delivered"]["ECU"]
    ws_id = CODEC.frame_id(ws)
    dropped = summary["faults"][0]["hit"]
    assert (sum(f.arbitration_id == ws_id for _t, f in plant_side)
            - sum(f.arbitration_id == ws_id for _t, f in ecu_side)) == dropped > 0
    # Babble on an identifier outside the DBC reaches both sides.
    babbled = summary["faults"][1]["hit"]
    assert babbled == 2 * 200  # two a tick from 0.8 s to the end at 1.0 s
    for side in (plant_side, ecu_side):
        assert sum(f.arbitration_id == 0x7A5 for _t, f in side) == babbled


@pytest.mark.slow
def test_an_open_loop_run_has_no_link_to_fault(tmp_path: Path) -> None:
    done = subprocess.run(
        [*BENCH, "run", "--bus", "inprocess", "--controller", "none", "--torque-nm", "100",
         "--fault", "drop:WheelSpeed", "--out", str(tmp_path / "x")],
        capture_output=True, text=True, check=False)
    assert done.returncode == 2 and "open-loop run has no link" in done.stderr
    assert not (tmp_path / "x").exists()


@pytest.mark.slow
def test_the_campaign_covers_every_kind_and_holds_on_a_sample(tmp_path: Path, car: Car) -> None:
    messages = control_messages(car.name)
    cases = campaign_cases(messages)
    kinds = {case.kind.split(",")[0] for case in cases}
    assert kinds == set(KINDS)
    ws, pedal, cmd = (car.wire.message(role) for role in ("wheel_speeds", "pedal", "command"))
    assert {case.target for case in cases} >= {ws, pedal, cmd, *car.wire.messages("inertial")}
    sample = [
        Case("corrupt, stale CRC", ws, "burst", f"corrupt:{ws}:bits=1:from=0.5:for=50ms"),
        Case("corrupt, valid CRC", pedal, "burst",
             f"corrupt:{pedal}:xor=00000040:crc=fixed:from=0.5:for=100ms"),
        Case("babble", cmd, "burst", f"babble:{cmd}:count=2:data=spoof:from=0.5:for=100ms"),
        Case("silence", "PLANT", "100 ms", "silence:PLANT:from=0.5:for=100ms"),
    ]
    campaign = run_campaign(["dry_asphalt"], cases=sample, end_time_s=1.5, vehicle=car.name)
    assert campaign.settings["vehicle"] == car.name
    assert campaign.crashes == 0 and campaign.torque_violations == 0
    assert campaign.frames_lost == 0
    by_spec = {r.case.spec: r for r in campaign.results}
    crc = by_spec[sample[0].spec]
    assert crc.detected == "FAULT" and crc.facts is not None
    assert crc.facts.fault_code == "WHEEL_SPEED_CRC" and crc.time_to_fault_ms == 2.0
    # A forged pedal frame (valid CRC) raises the demand the ECU may follow: the bound moves.
    forged = by_spec[sample[1].spec].facts
    assert forged is not None and forged.max_cmd_share <= 1.0
    # Forged commands with valid E2E reach the plant; only the counts show them.
    spoofed = by_spec[sample[2].spec]
    assert spoofed.detected == "counted" and spoofed.facts is not None
    assert spoofed.facts.plant_bad_commands > 0
    silence = by_spec[sample[3].spec]
    assert silence.facts is not None and silence.facts.fault_code == "WHEEL_SPEED_TIMEOUT"
    # The watchdog, in simulated time: 20 ms after the last frame that came, 19 after the first
    # one that did not.
    assert silence.time_to_fault_ms == 19.0
    paths = write_report(campaign, tmp_path)
    report = (tmp_path / REPORT_NAME).read_text()
    assert report.count("\n| ") == len(sample) + 1  # header and one row per case
    assert "FAULT WHEEL_SPEED_CRC +2 ms" in report
    assert (tmp_path / FIGURE_NAME).stat().st_size > 0 and paths["results"].is_file()


@pytest.mark.slow
def test_the_fault_campaign_of_the_four_wheel_car_faults_its_own_messages(
        tmp_path: Path) -> None:
    out = tmp_path / "faults"
    wire = VEHICLES["four-wheel"].wire
    ws = wire.tick_message()
    done = subprocess.run(
        [*BENCH, "faults", "--vehicle", "four-wheel", "--quick", "--quiet", "--surfaces",
         "dry_asphalt", "--messages", ws, "--end-time", "0.6", "--out", str(out)],
        capture_output=True, text=True, check=False)
    assert done.returncode == 0, done.stderr
    results = json.loads((out / "faults.json").read_text())
    assert results["settings"]["vehicle"] == "four-wheel"
    runs = results["runs"]
    assert {run["target"] for run in runs} == {ws, "PLANT", "ECU", "ECU segment"}
    assert results["crashes"] == 0 and results["torque_violations"] == 0
    # Every fault hit frames of the four-wheel car's link, and the ECU saw the tick stream go.
    assert all(run["frames_hit"] > 0 for run in runs)
    by_fault = {run["fault"]: run for run in runs}
    assert by_fault[f"corrupt:{ws}:bits=1:from=0.5:for=50ms"]["fault_code"] == "WHEEL_SPEED_CRC"
    assert "the four-wheel car" in (out / "faults.md").read_text()
    # Another car's message is refused in one line, before anything runs.
    refused = subprocess.run(
        [*BENCH, "faults", "--vehicle", "four-wheel", "--messages", "WheelSpeed", "--out",
         str(tmp_path / "refused")], capture_output=True, text=True, check=False)
    assert refused.returncode == 2 and "four-wheel car's control messages" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1 and not (tmp_path / "refused").exists()


def test_a_capability_a_vehicle_lacks_is_refused_in_one_line_before_the_bus(
        tmp_path: Path, car: Car, monkeypatch: pytest.MonkeyPatch) -> None:
    # Every vehicle offers faults over a bus today: a description without them is refused.
    import abs_bench.runs.orchestrate as orchestrate

    description = VEHICLES[car.name]
    lacking = dataclasses.replace(
        description, capabilities=description.capabilities - {Capability.FAULTS_ON_BUS})
    monkeypatch.setattr(orchestrate, "vehicle_description", lambda _name: lacking)
    scenario = car.scenario(faults=parse_faults([f"drop:{car.tick_message}"]))
    ecu = ecu_spec("flc-vzlc", vehicle=car.name)
    with pytest.raises(CapabilityError, match=r"faults over a bus .* does not offer it"):
        run_over_bus(scenario, ecu, BusSpec("virtual", "nowhere"), tmp_path,
                     tmp_path / "x.log")
    assert not (tmp_path / "x.log").exists()
