"""Faults with SecOC on, in-process: a fault on the wheel speeds or the command (WheelSpeed and
BrakeTorqueCmd, WheelSpeeds4W and BrakeTorqueCmd4W) hits the secured frame that carries it, and
what SecOC is for holds under it (a spoof, a re-signed E2E CRC and a replay are rejected and
counted; the control is then the fault-free run's), for every vehicle that offers SecOC."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from abs_bench.logs.buslog import read_log
from abs_bench.runs.controllers import ecu_spec
from abs_bench.runs.orchestrate import RunOutcome, run_inprocess_logged
from abs_dbc import default_codec
from abs_dbc.secoc_keys import generate_key
from abs_dbc.vehicles import VEHICLES, Capability, vehicle
from abs_link.fault_spec import parse_faults
from abs_plant.vehicle import plant_vehicle

CODEC = default_codec()
END_S = 0.6
#: Every vehicle with SecOC: the tests below run for each.
SECOC_VEHICLES = [name for name, v in VEHICLES.items() if v.offers(Capability.SECOC)]


@pytest.fixture
def key_file(tmp_path: Path) -> Path:
    path = tmp_path / "secoc.key"
    generate_key(path)
    return path


def _run(tmp_path: Path, name: str, faults: list[str], key: Path | None,
         car: str) -> RunOutcome:
    spec = ecu_spec("flc-vzlc", secoc_key=key, vehicle=car)
    assert spec is not None
    scenario = plant_vehicle(car).scenario_type(end_time_s=END_S, faults=parse_faults(faults))
    return run_inprocess_logged(scenario, spec, tmp_path / f"{name}.log", secoc_key=key)


def _names(car: str) -> tuple[str, str]:
    """The vehicle's (wheel-speed, command) messages, as its faults name them."""
    wire = vehicle(car).wire
    return wire.message("wheel_speeds"), wire.message("command")


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return len(a) == len(b) and all(
        np.array_equal(a[c], b[c], equal_nan=a[c].dtype.kind == "f") for c in a.dtype.names or ())


@pytest.mark.slow
@pytest.mark.parametrize("car", SECOC_VEHICLES)
def test_a_spoofed_command_flood_brakes_the_car_without_secoc_and_is_rejected_with_it(
        car: str, key_file: Path, tmp_path: Path) -> None:
    _ws, command = _names(car)
    spoof = f"babble:{command}:count=4:data=spoof:from=0.1"
    clean_off = _run(tmp_path, "clean-off", [], None, car)
    spoofed_off = _run(tmp_path, "spoofed-off", [spoof], None, car)
    clean_on = _run(tmp_path, "clean-on", [], key_file, car)
    spoofed_on = _run(tmp_path, "spoofed-on", [spoof], key_file, car)
    # Off: valid-E2E forgeries reach the plant and change the stop.
    assert spoofed_off.summary["foreign_commands"] > 0
    assert not _same(spoofed_off.trace, clean_off.trace)
    # On: every forgery is a plain frame, rejected unheard; the run is the fault-free one.
    hits = spoofed_on.summary["faults"][0]["hit"]
    assert hits == 4 * (round(END_S / 0.001) - 100)
    secoc = spoofed_on.summary["secoc"]
    assert secoc["commands_unauthenticated"] == hits
    assert secoc["commands_authentic"] == spoofed_on.summary["ticks"]
    assert spoofed_on.summary["foreign_commands"] == 0
    assert _same(spoofed_on.trace, clean_on.trace)
    # The plant's log has the forgeries; they arrived and were counted.
    cmd_id = CODEC.frame_id(command)
    logged = [f for _t, f in read_log(spoofed_on.log_path) if f.arbitration_id == cmd_id]
    assert len(logged) == hits


@pytest.mark.slow
@pytest.mark.parametrize("car", SECOC_VEHICLES)
def test_a_re_signed_e2e_crc_fails_the_mac_and_a_replay_is_a_replay(car: str, key_file: Path,
                                                                   tmp_path: Path) -> None:
    ws, command = _names(car)
    window = ":from=0.2:for=5ms"
    fixed = _run(tmp_path, "fixed", [f"corrupt:{ws}:xor=00000008:crc=fixed{window}"],
                 key_file, car)
    ecu = fixed.ecu_status["ecu_secoc"]
    assert fixed.summary["faults"][0]["hit"] == 5
    assert ecu["SecOCMacFailures"] == 5 and ecu["SecOCReplays"] == 0
    # The carried PDU's E2E is intact (the kernel's kind of re-signing), so only SecOC sees it:
    # the wrong value never reaches the control, which misses those ticks' frames instead.
    assert fixed.summary["missed_commands"] == 5
    replayed = _run(tmp_path, "replayed", [f"replay:{ws}:age=100ms{window}"], key_file, car)
    assert replayed.summary["faults"][0]["hit"] == 5
    assert replayed.ecu_status["ecu_secoc"]["SecOCReplays"] == 5
    # Commands: a copy of the ECU's last secured command is a replay at the plant.
    copied = _run(tmp_path, "copied", [f"babble:{command}:data=copy" + window], key_file, car)
    assert copied.summary["secoc"]["commands_replayed"] == 5


def test_over_a_bus_secoc_faults_go_through_the_gateway_process(tmp_path: Path) -> None:
    from abs_bench.errors import BenchError
    from abs_bench.faults.link import FaultBus

    # A whole-run XOR the kernel could do on the plain frame; with SecOC the frames are the
    # secured ones, which the kernel plan does not rule: asking for the kernel is one line.
    faults = parse_faults(["corrupt:WheelSpeed:xor=0000000800:crc=fixed"])
    with pytest.raises(BenchError, match="SecOC is on"):
        FaultBus(faults, 0.001, tmp_path, "kernel", secoc=True)
