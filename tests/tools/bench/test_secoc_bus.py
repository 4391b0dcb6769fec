"""SecOC on the bus: abs-ecu and abs-plant on a vcan of their own, attacked, with SecOC off and on.

What the hostile tester did, done again (:mod:`abs_bench.bench.secoc_attacks`, which prints the
same as a table): ``cansend`` BrakeTorqueCmd frames with a correct E2E CRC and counter (and
secured ones with a made-up MAC), a flood of 0 N·m commands, replays of recorded frames, and an
ECU killed and restarted in the middle of a run, with recorded frames replayed before and after
it is back. With SecOC off the plant takes what E2E lets through; with it on every such frame is
rejected and counted, and the run computes exactly what the undisturbed run computes. Each test
runs for every vehicle that offers SecOC, on its own messages (the quarter car's WheelSpeed and
BrakeTorqueCmd, the four-wheel car's WheelSpeeds4W and BrakeTorqueCmd4W). Marked ``bus``:
inside the UML sandbox where the host has no vcan. What is asserted is behaviour and
accounting, never a speed.
"""

from __future__ import annotations

import itertools
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from abs_bench.bench import secoc_attacks
from abs_bench.bench.secoc_attacks import (
    IDS,
    RESTART_SCENARIO,
    SECOC_VEHICLES,
    attack_scenario,
    ecu_counts,
    same_trace,
)
from abs_bench.logs.buslog import read_log
from abs_bench.runs.buses import BusSpec
from abs_bench.runs.controllers import ecu_spec
from abs_bench.runs.orchestrate import run_inprocess_logged, run_over_bus
from abs_dbc import default_codec
from abs_dbc.secoc import secured_pdu_spec
from abs_dbc.secoc_keys import generate_key
from abs_dbc.vehicles import vehicle
from abs_plant.road import SurfaceProfile
from abs_plant.vehicle import plant_vehicle

_NAMES = itertools.count()
#: Keys that say where and how a run ran, or what SecOC did, not what the run computed.
VOLATILE = {"bus", "mode", "wall_time_s", "frames_logged", "late_commands", "received_commands",
            "inprocess_loop", "inprocess_loop_fallback",
            "contract", "environment", "secoc", "invalid_commands", "lockstep_wall_s",
            "lockstep_ticks", "fast_path"}


@pytest.fixture
def vcan() -> Iterator[str]:
    """A fresh vcan interface (CAN FD capable, as the kernel makes it), up, removed afterwards."""
    name = f"vcans{os.getpid() % 1000}{next(_NAMES)}"
    subprocess.run(["ip", "link", "add", "dev", name, "type", "vcan"], check=True)
    subprocess.run(["ip", "link", "set", "up", name], check=True)
    try:
        yield name
    finally:
        subprocess.run(["ip", "link", "del", name], check=False)


@pytest.fixture
def key_file(tmp_path: Path) -> Path:
    path = tmp_path / "secoc.key"
    generate_key(path)
    return path


# -- the same run ------------------------------------------------------------------------------


def _wet(car: str, end_time_s: float) -> object:
    wet = SurfaceProfile.uniform("wet_asphalt")
    roads = {"road": wet} if car == "quarter-car" else {"road_left": wet, "road_right": wet}
    return plant_vehicle(car).scenario_type(end_time_s=end_time_s, **roads)


@pytest.mark.bus
@pytest.mark.parametrize("core", ["python", "c"])
@pytest.mark.parametrize("car", SECOC_VEHICLES)
def test_lockstep_with_secoc_over_the_bus_equals_the_run_without(
    car: str, core: str, vcan: str, key_file: Path, tmp_path: Path
) -> None:
    scenario = _wet(car, 0.5)
    wire = vehicle(car).wire
    ws, command = wire.message("wheel_speeds"), wire.message("command")
    spec = ecu_spec("flc-vzlc", core, secoc_key=key_file, vehicle=car)
    assert spec is not None
    bus = run_over_bus(scenario, spec, BusSpec("socketcan", vcan), tmp_path / "bus",
                       tmp_path / "bus" / "bus.log", secoc_key=key_file)
    plain = ecu_spec("flc-vzlc", core, vehicle=car)
    assert plain is not None
    clean = run_inprocess_logged(scenario, plain, tmp_path / "clean.log")
    assert same_trace(bus.trace, clean.trace)
    differing = {k for k in clean.summary if bus.summary.get(k) != clean.summary[k]} - VOLATILE
    assert not differing, {k: (bus.summary.get(k), clean.summary[k]) for k in differing}
    assert bus.summary["contract"]["met"] is True
    secoc = bus.summary["secoc"]
    assert secoc["commands_authentic"] == bus.summary["ticks"] and secoc["commands_rejected"] == 0
    assert bus.ecu_status["ecu_secoc"]["SecOCSyncs"] == 1
    ids = [frame.arbitration_id for _t, frame in read_log(bus.log_path)]
    assert ids.count(IDS[wire.secured[ws]]) == bus.summary["ticks"]  # FD frames logged
    assert ids.count(IDS[wire.secured[command]]) == bus.summary["ticks"]
    assert IDS[ws] not in ids and IDS[command] not in ids


# -- spoofed commands --------------------------------------------------------------------------


def _torque_commands(trace: np.ndarray) -> np.ndarray:
    """The commanded torque of every channel, a column each (one for the quarter car)."""
    names = [c for c in trace.dtype.names or () if c.startswith("torque_cmd_nm")]
    assert names
    return np.stack([trace[c] for c in names], axis=1)


@pytest.mark.bus
@pytest.mark.parametrize("secoc", ["off", "on"])
@pytest.mark.parametrize("car", SECOC_VEHICLES)
def test_spoofed_commands_with_a_correct_e2e_crc(car: str, secoc: str, vcan: str,
                                                 key_file: Path, tmp_path: Path) -> None:
    result = secoc_attacks.spoof(vcan, tmp_path, key_file if secoc == "on" else None,
                                 attack_scenario(car))
    summary = result.summary
    assert summary["missed_commands"] == 0
    if secoc == "off":
        # E2E lets them through: a spoof with the tick's counter takes the tick, the ECU's own
        # answer then comes late (and a burst of all 16 counters can take 16 ticks in a row,
        # leaving the ECU's answers queued behind to be taken for later ticks that share their
        # counter: the lockstep pairing stays shifted). Nothing is invalid to E2E.
        assert summary["late_commands"] > 0 and summary["invalid_commands"] == 0
        assert not result.undisturbed
        clean = result.clean
        assert clean is not None
        n = min(len(clean), len(result.trace))
        attacked, undisturbed = _torque_commands(result.trace)[:n], _torque_commands(clean)[:n]
        differ = np.flatnonzero(np.any(attacked != undisturbed, axis=1))
        # Up to the first difference the runs are the same; there the attacker's 0 N·m ruled.
        first = differ[0]
        assert np.all(attacked[first] == 0.0) and np.any(undisturbed[first] > 0.0)
    else:
        counts = summary["secoc"]
        sent_plain = result.sent["plain, E2E correct"]
        assert counts["commands_unauthenticated"] == sent_plain
        assert counts["commands_mac_failed"] == result.sent["secured, made-up MAC"]
        assert summary["invalid_commands"] == counts["commands_rejected"] == (
            sent_plain + result.sent["secured, made-up MAC"])
        assert summary["late_commands"] == 0
        assert counts["commands_authentic"] == summary["ticks"]
        assert result.undisturbed  # the control is untouched
        assert summary["contract"]["met"] is False  # someone else is on the bus: said so


# -- replays -----------------------------------------------------------------------------------


@pytest.mark.bus
@pytest.mark.parametrize("secoc", ["off", "on"])
@pytest.mark.parametrize("car", SECOC_VEHICLES)
def test_replayed_frames(car: str, secoc: str, vcan: str, key_file: Path,
                         tmp_path: Path) -> None:
    result = secoc_attacks.replay(vcan, tmp_path, key_file if secoc == "on" else None,
                                  attack_scenario(car))
    summary = result.summary
    if secoc == "off":
        # (A plain command may repeat by itself: the same torque, the counter come round.)
        assert all(times >= 2 for times in result.notes["times_on_the_bus"])
        # The replayed command, and the ECU's answer to the replayed WheelSpeed, are both taken
        # as answers by E2E: at least one of them came late (or took a tick's place).
        assert summary["late_commands"] >= 1 and summary["invalid_commands"] == 0
        assert result.ecu_secoc is None
    else:
        assert result.notes["times_on_the_bus"] == [2, 2]  # sent, and replayed
        assert summary["secoc"]["commands_replayed"] == 1
        assert summary["late_commands"] == 0 and summary["missed_commands"] == 0
        assert result.ecu_secoc is not None and result.ecu_secoc["SecOCReplays"] == 1
        assert result.undisturbed


# -- an ECU restarting mid-run -----------------------------------------------------------------


@pytest.mark.bus
@pytest.mark.parametrize("secoc", ["off", "on"])
@pytest.mark.parametrize("car", SECOC_VEHICLES)
def test_an_ecu_restarting_mid_run_takes_no_replay(car: str, secoc: str, vcan: str,
                                                   key_file: Path, tmp_path: Path) -> None:
    result = secoc_attacks.restart(vcan, tmp_path, key_file if secoc == "on" else None,
                                   attack_scenario(car, RESTART_SCENARIO.end_time_s))
    summary = result.summary
    assert summary["end_reason"] in ("end_time", "stopped")  # the run went on to its end
    assert summary["missed_commands"] > 0 and summary["received_commands"] > 300
    assert "Traceback" not in result.notes["ecu_stderr"]
    if secoc == "off":
        # The restarted ECU answered the recorded WheelSpeed like any other: a command for an
        # old tick (late, or in a tick's place), as was the recorded command.
        assert summary["late_commands"] >= 1
        return
    assert result.notes["spent_sync"] >= 1, "the restarted ECU was given no freshness"
    counts = summary["secoc"]
    assert counts["commands_replayed"] == 1  # the recorded command, and nothing else:
    assert counts["commands_mac_failed"] == 0 and summary["late_commands"] == 0  # no answer
    assert counts["sync_requests"] >= 2 and counts["sync_responses"] >= 2  # to a replay
    assert result.ecu_secoc is not None and result.ecu_secoc["syncs"] == 1
    ecu = ecu_counts(result)
    assert ecu is not None
    assert ecu["sync_rejected"] >= result.notes["old_sync"] + result.notes["spent_sync"]
    # The recorded WheelSpeed, before and after the synchronisation: refused both times.
    assert ecu["not_synchronised"] + ecu["replays"] + ecu["mac_failures"] >= 2
    assert ecu["replays"] + ecu["mac_failures"] >= 1 and result.ecu_secoc["verified"] > 0


# -- an earlier session's recording ------------------------------------------------------------


@pytest.mark.bus
@pytest.mark.parametrize("secoc", ["off", "on"])
@pytest.mark.parametrize("car", SECOC_VEHICLES)
def test_an_earlier_sessions_recording_never_verifies_in_a_later_one(
    car: str, secoc: str, vcan: str, key_file: Path, tmp_path: Path
) -> None:
    """Deleting a stored freshness counter made a new run emit the very secured frames of an
    old recording, so the recording verified again. Now each run is a session with a key of
    its own: the earlier run's frames, played in at the freshness values the later run is at,
    verify at no freshness, and the run computes what the undisturbed run computes."""
    result = secoc_attacks.old_session(vcan, tmp_path, key_file if secoc == "on" else None,
                                       attack_scenario(car))
    wire = vehicle(car).wire
    ws = wire.message("wheel_speeds")
    ws_id = IDS[ws if secoc == "off" else wire.secured[ws]]
    earlier = [f for f in result.notes["earlier"] if f.arbitration_id == ws_id]
    later = [f for f in result.notes["later"] if f.arbitration_id == ws_id]
    played = set(result.notes["played"])
    if secoc == "off":
        # Without SecOC nothing tells the recording from the run: the same frames, byte for
        # byte, and each frame played in is valid to E2E.
        assert later[:200] == earlier[:200]
        codec = default_codec()
        assert all(codec.decode(f.arbitration_id, f.data).ok for f in played)
        return
    own = [f for f in later if f not in played]
    n = min(len(earlier), len(own))
    assert n > 1000
    # The same plain frames and the same freshness values, tick by tick (what a run with the
    # counter deleted would also have sent) ...
    mac_at = secured_pdu_spec(default_codec(), wire.secured[ws]).authentic_length + 1
    assert [f.data[:mac_at] for f in own[:n]] == [f.data[:mac_at] for f in earlier[:n]]
    # ... under another key: the MACs agree only by chance (a 24-bit MAC, once in 2**24).
    assert sum(a.data[mac_at:] == b.data[mac_at:] for a, b in zip(own[:n], earlier[:n],
                                                                   strict=True)) <= 3
    summary = result.summary
    counts = summary["secoc"]
    assert (counts["commands_mac_failed"], counts["commands_replayed"]) == (
        secoc_attacks.OLD_SESSION_FRAMES, 0)
    assert counts["sessions"] == 1 and counts["commands_authentic"] == summary["ticks"]
    ecu = result.ecu_secoc
    assert ecu is not None
    assert (ecu["SecOCMacFailures"], ecu["SecOCReplays"]) == (secoc_attacks.OLD_SESSION_FRAMES,
                                                              0)
    assert summary["late_commands"] == summary["missed_commands"] == 0
    assert result.undisturbed
