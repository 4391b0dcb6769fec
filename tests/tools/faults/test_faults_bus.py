"""The hostile bus is real: the kernel's CAN gateway and netem, and the bench's gateway process,
do to the frames what the fault model says, so a faulted lockstep run over the bus is the
in-process run bit for bit; a real-time run with a second sender is reported; fuzzing on the
bus leaves the nodes alive, answering and counting.

These run inside the sandbox (root, a CAN kernel, the modules the sandbox loads). What is
asserted is behaviour and accounting, never speed.
"""

from __future__ import annotations

import contextlib
import json
import select
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pytest

from abs_bench.faults.fuzz_bus import fuzz_on_bus
from abs_bench.faults.kernel import install_netem, kernel_plan
from abs_bench.faults.link import FaultBus
from abs_bench.logs.buslog import read_log
from abs_dbc import Frame, default_codec
from abs_dbc.rawcan import pack_frame
from abs_dbc.secoc_keys import generate_key
from abs_dbc.vehicles import DEFAULT_VEHICLE, VEHICLES, Capability
from abs_link.fault_spec import parse_faults
from abs_link.faults import PLANT, FaultModel
from abs_link.netem_random import NetemRandom, probability_u32
from abs_plant.vehicle import plant_vehicle

if TYPE_CHECKING:
    from conftest import Car

CODEC = default_codec()
WS = CODEC.message("WheelSpeed")
BENCH = [sys.executable, "-m", "abs_bench.cli"]
pytestmark = pytest.mark.bus


def _raw(interface: str) -> socket.socket:
    sock = socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
    sock.bind((interface,))
    return sock


def _receive_all(sock: socket.socket, quiet_s: float = 0.3) -> list[Frame]:
    frames = []
    while select.select([sock], [], [], quiet_s)[0]:
        raw = sock.recv(16)
        frames.append(Frame(int.from_bytes(raw[:4], "little"), raw[8:8 + raw[4]]))
    return frames


@pytest.fixture
def vxcan_pair() -> Iterator[tuple[str, str]]:
    """A fresh vxcan pair, up; removed afterwards."""
    names = (f"fxt{time.monotonic_ns() % 10000}a", f"fxt{time.monotonic_ns() % 10000}b")
    subprocess.run(["ip", "link", "add", names[0], "type", "vxcan", "peer", "name", names[1]],
                   check=True)
    for name in names:
        subprocess.run(["ip", "link", "set", name, "up"], check=True)
    try:
        yield names
    finally:
        subprocess.run(["ip", "link", "del", names[0]], check=False)


@pytest.mark.parametrize(("loss", "duplicate", "seed"), [(0.1, 0.0, 42), (0.0, 0.2, 7)])
def test_seeded_netem_decides_every_frame_as_the_model_does(
        vxcan_pair: tuple[str, str], loss: float, duplicate: float, seed: int) -> None:
    a, b = vxcan_pair
    plan = kernel_plan(parse_faults([f"{'drop' if loss else 'duplicate'}:WheelSpeed:"
                                     f"rate={loss or duplicate}:seed={seed}"]))
    assert not isinstance(plan, str)
    (band,) = plan.netem["ECU"]
    install_netem(a, [band])
    tx, rx = _raw(a), _raw(b)
    frames = [WS.frame(WheelSpeed_Counter=k % 16, WheelAngularSpeed=k * 0.5, VehicleSpeed=30.0)
              for k in range(1000)]
    received: list[Frame] = []
    for frame in frames:
        tx.send(pack_frame(frame))
        received += _receive_all(rx, 0.002)
    received += _receive_all(rx)
    model = FaultModel(parse_faults([f"{'drop' if loss else 'duplicate'}:WheelSpeed:"
                                     f"rate={loss or duplicate}:seed={seed}"]), 0.001)
    expected = [f for frame in frames for _n, f in model.on_frame(PLANT, frame)]
    assert received == expected
    assert len(received) != len(frames)  # the fault did something
    # The model is netem's own generator: the same decisions from the seed alone.
    rng = NetemRandom(seed)
    threshold = probability_u32(loss or duplicate)
    decisions = [rng.event(threshold) for _ in frames]
    assert len(received) == len(frames) + (-1 if loss else 1) * sum(decisions)


def test_the_kernel_gateway_recomputes_the_e2e_crc_as_the_model_does(tmp_path: Path) -> None:
    specs = parse_faults(["corrupt:WheelSpeed:xor=0000000800:crc=fixed",
                          "duplicate:DriverBrakeDemand"])
    with FaultBus(specs, 0.001, tmp_path) as bus:
        assert bus.via == "kernel"
        names = bus.summary()["interfaces"]
        tx, rx = _raw(names["p"]), _raw(names["e"])
        model = FaultModel(specs, 0.001)
        pedal = CODEC.message("DriverBrakeDemand")
        expected: list[Frame] = []
        for k in range(64):
            frames = [WS.frame(WheelSpeed_Counter=k % 16, WheelAngularSpeed=90.0 - k * 0.01,
                               VehicleSpeed=30.0 - k * 0.003)]
            if k % 8 == 0:
                frames.insert(0, pedal.frame(DriverBrakeDemand_Counter=k // 8, PedalApplied=1,
                                             PedalTorqueDemand=3000.0))
            for frame in frames:
                tx.send(pack_frame(frame))
                expected += [f for _n, f in model.on_frame(PLANT, frame)]
            time.sleep(0.001)
        assert _receive_all(rx) == expected


def _run(tmp_path: Path, name: str, bus: str, *faults: str, path: str = "auto",
         secoc_key: Path | None = None, vehicle: str = DEFAULT_VEHICLE) -> tuple[bytes, dict]:
    out = tmp_path / name
    argv = [*BENCH, "run", "--vehicle", vehicle, "--bus", bus, "--end-time", "1", "--no-plots",
            "--quiet", "--out", str(out), "--fault-path", path]
    if secoc_key is not None:
        argv += ["--secoc", "on", "--secoc-key", str(secoc_key)]
    for fault in faults:
        argv += ["--fault", fault]
    done = subprocess.run(argv, capture_output=True, text=True, check=False, timeout=900)
    assert done.returncode == 0, done.stderr
    return (out / "trace.csv").read_bytes(), json.loads((out / "summary.json").read_text())


def _on(vehicle: str, *templates: str) -> tuple[str, ...]:
    """Fault specs with ``{role}`` filled in by the vehicle's message of that role."""
    wire = VEHICLES[vehicle].wire
    roles = {role: wire.message(role) for role in ("wheel_speeds", "pedal", "command")}
    return tuple(template.format(**roles) for template in templates)


def _split_view(trace: bytes, vehicle: str) -> tuple[list[list[str]], list[list[str]]]:
    """A trace's rows as text cells: without the vehicle's ECU-view columns, and only them."""
    rows = [line.split(",") for line in trace.decode().splitlines()]
    viewed = {column for column, _message, _signal in plant_vehicle(vehicle).ecu_view}
    inside = [i for i, name in enumerate(rows[0]) if name in viewed]
    outside = [i for i, name in enumerate(rows[0]) if name not in viewed]
    return ([[row[i] for i in outside] for row in rows], [[row[i] for i in inside] for row in rows])


def _first_difference(over_bus: bytes, inprocess: bytes, bus_summary: dict[str, Any],
                      in_summary: dict[str, Any]) -> str:
    """Where two traces part, and what each run counted: what a failure needs to be read
    (a whole-trace diff shows only its tail)."""
    bus_rows, in_rows = over_bus.decode().splitlines(), inprocess.decode().splitlines()
    first = next((i for i, (a, b) in enumerate(zip(bus_rows, in_rows, strict=False)) if a != b),
                 min(len(bus_rows), len(in_rows)))
    counts = {key: (bus_summary.get(key), in_summary.get(key)) for key in (
        "missed_commands", "late_commands", "invalid_commands", "foreign_commands")}
    return (f"first different row {first} of {len(bus_rows)}/{len(in_rows)}:\n"
            f"  header  {bus_rows[0]}\n"
            f"  bus     {bus_rows[first] if first < len(bus_rows) else '(none)'}\n"
            f"  inproc  {in_rows[first] if first < len(in_rows) else '(none)'}\n"
            f"  (bus, in-process) counts {counts}; gateway "
            f"{bus_summary.get('fault_link', {}).get('gateway', {}).get('link_changes')}")


def _first_spoof_tick(templates: tuple[str, ...], tick_s: float = 0.001) -> int | None:
    """The trace row (header = row 0) of the first tick a babble fault may forge an answer in."""
    starts = [float(part.removeprefix("from=")) for template in templates
              if template.startswith("babble:") for part in template.split(":")
              if part.startswith("from=")]
    return None if not starts else 1 + round(min(starts) / tick_s)


#: (faults as templates over roles, the gateway that carries them, SecOC on).
_LOCKSTEP_CASES = [
    (("corrupt:{wheel_speeds}:xor=0000000800:crc=fixed", "drop:{command}:rate=0.02:seed=3"),
     "kernel", False),
    (("drop:{wheel_speeds}:rate=0.05:from=0.4:for=0.2s:seed=5",
      "replay:{pedal}:age=30ms:from=0.6:for=100ms",
      # Under 16 ticks of spoofs: a forged answer lets the plant run ahead of the ECU, and
      # over a bus an ECU 16 ticks behind would have its late answers alias onto the E2E
      # counter of the plant's current tick (taken as that tick's command) — timing, not the
      # model, which the in-process run cannot show.
      "babble:{command}:count=1:data=spoof:from=0.7:for=10ms:seed=1",
      "down:from=0.8:for=15ms"), "process", False),
    # SecOC on: the spoofs are rejected unheard, the re-signed E2E CRC fails the MAC.
    (("babble:{command}:count=2:data=spoof:from=0.5:for=50ms:seed=2",
      "corrupt:{wheel_speeds}:xor=0000000800:crc=fixed:from=0.7:for=5ms"), "process", True),
]


@pytest.mark.parametrize(("vehicle", "templates", "via", "secoc"), [
    (vehicle, templates, via, secoc) for vehicle, description in VEHICLES.items()
    for templates, via, secoc in _LOCKSTEP_CASES
    if description.offers(Capability.FAULTS_ON_BUS)
    and (not secoc or description.offers(Capability.SECOC))])
def test_a_faulted_lockstep_run_over_the_bus_is_the_in_process_run(
        tmp_path: Path, vehicle: str, templates: tuple[str, ...], via: str,
        secoc: bool) -> None:
    faults = _on(vehicle, *templates)
    key = None
    if secoc:
        key = tmp_path / "secoc.key"
        generate_key(key)
    inprocess, in_summary = _run(tmp_path, "inprocess", "inprocess", *faults, secoc_key=key,
                                 vehicle=vehicle)
    over_bus, bus_summary = _run(tmp_path, "bus", "socketcan:vcan0", *faults, secoc_key=key,
                                 vehicle=vehicle)
    assert bus_summary["fault_link"]["via"] == via
    if not plant_vehicle(vehicle).ecu_view:
        assert over_bus == inprocess, _first_difference(over_bus, inprocess, bus_summary,
                                                        in_summary)
    # The ECU view (abs_bench.runs.ecu_view) dates a status frame by the tick frames before it
    # on the bus. A forged answer lets the plant run ahead of the ECU (see the babble above):
    # tick k+1's wheel speeds can then reach the bus before the ECU's status of tick k, which
    # is dated k+1 — timing, not the model (found: ecu_status_tick 698 against 708 at tick 709
    # in one run of two). Every other column is the same on every row; the view, up to the
    # first spoof.
    plain_bus, view_bus = _split_view(over_bus, vehicle)
    plain_inprocess, view_inprocess = _split_view(inprocess, vehicle)
    assert plain_bus == plain_inprocess
    spoofed = _first_spoof_tick(templates)
    assert view_bus[:spoofed] == view_inprocess[:spoofed]
    for key_name in ("missed_commands", "late_commands", "invalid_commands",
                     "foreign_commands"):
        assert bus_summary[key_name] == in_summary[key_name], key_name
    if secoc:
        assert "SecOC is on" in bus_summary["fault_link"]["why_process"]
        # What each side accepted and rejected is the same (the ECU's start-up requests are
        # not: on a bus it repeats its hello until the plant is there).
        for side, names in (("secoc", ("commands_authentic", "commands_unauthenticated",
                                       "commands_mac_failed", "commands_replayed")),
                            ("ecu_secoc", ("SecOCMacFailures", "SecOCReplays",
                                           "SecOCUnauthenticated", "SecOCNotSynchronised",
                                           "SecOCSyncs"))):
            for name in names:
                assert bus_summary[side][name] == in_summary[side][name], name
        assert bus_summary["secoc"]["commands_unauthenticated"] == 100
        assert bus_summary["ecu_secoc"]["SecOCMacFailures"] == 5
        assert bus_summary["faults"] == in_summary["faults"]
        return
    if via == "kernel":
        # The kernel rules the vehicle's own messages, none of another vehicle's.
        others = {name for other, d in VEHICLES.items() if other != vehicle
                  for role in ("wheel_speeds", "command") for name in d.wire.messages(role)}
        rules = " ".join(bus_summary["fault_link"]["kernel"])
        assert all(f"cangw {name} " not in rules for name in others)
        assert f"cangw {VEHICLES[vehicle].wire.message('command')} ECU->PLANT" in rules
    if via == "process":
        # The gateway process ran the very model: the same hits, the same first hit.
        assert bus_summary["faults"] == in_summary["faults"]
        assert all(f["hit"] > 0 for f in bus_summary["faults"])
        gateway = bus_summary["fault_link"]["gateway"]
        assert gateway["link_changes"] == [{"tick": 800, "state": "down"},
                                           {"tick": 815, "state": "up"}]
        # Both logs hold every frame the gateway took in and gave out.
        plant_log = list(read_log(tmp_path / "bus" / "bus.log"))
        ecu_log = list(read_log(tmp_path / "bus" / "bus-ecu.log"))
        assert len(plant_log) == gateway["sent"]["PLANT"] + gateway["delivered"]["PLANT"]
        assert len(ecu_log) == gateway["sent"]["ECU"] + gateway["delivered"]["ECU"]
        assert bus_summary["frames_lost_by_loggers"] == 0


def test_the_same_faults_through_the_kernel_and_the_process_give_one_run(
        tmp_path: Path, car: Car) -> None:
    # With duplicated tick frames the four-wheel trace's ECU-view columns (ecu_status_tick,
    # ecu_ref_speed_m_s) differ between the two paths, the plant physics not: its status frames
    # are dated by when they arrive, which is timing (open in issue 18). Drops there instead.
    second = {"four-wheel": "drop:{wheel_speeds}:rate=0.05:seed=4"}.get(
        car.name, "duplicate:{wheel_speeds}:rate=0.05")
    faults = _on(car.name, "corrupt:{command}:xor=00000040:crc=fixed", second)
    kernel, kernel_summary = _run(tmp_path, "kernel", "socketcan:vcan0", *faults, path="kernel",
                                  vehicle=car.name)
    process, process_summary = _run(tmp_path, "process", "socketcan:vcan0", *faults,
                                    path="process", vehicle=car.name)
    assert kernel_summary["fault_link"]["via"] == "kernel"
    assert process_summary["fault_link"]["via"] == "process"
    assert kernel == process


def test_a_realtime_run_with_a_second_sender_says_so(tmp_path: Path) -> None:
    """The hostile tester's attack: valid E2E commands from another sender, in real time.

    The other sender repeats the ECU's newest command at once (valid CRC and counter, as
    ``cansend`` would send it). Whether the ECU keeps up with the real time or not, a repeat
    answers the very tick its original answered (the plant maps a counter to a tick the same
    way for both) as long as it comes within the counter's 16 ticks of it, so such a repeat is
    foreign: the verdict does not depend on this host's speed. Only the newest command of
    those waiting is repeated: a sender working off a backlog under load would repeat
    commands more than 16 ticks old, which the counter cannot tell from a newer tick's.
    """
    out = tmp_path / "rt"
    run = subprocess.Popen(
        [*BENCH, "run", "--bus", "socketcan:vcan0", "--mode", "realtime", "--force",
         "--end-time", "3", "--no-plots", "--quiet", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    cmd_id = CODEC.frame_id("BrakeTorqueCmd")
    sock = _raw("vcan0")
    sock.setblocking(False)
    injected = 0
    while run.poll() is None:
        if not select.select([sock], [], [], 0.5)[0]:
            continue
        newest = None
        with contextlib.suppress(BlockingIOError):
            while True:
                raw = sock.recv(16)
                if int.from_bytes(raw[:4], "little") == cmd_id:
                    newest = raw
        if newest is None:
            continue
        # A raw socket does not receive its own frames (CAN_RAW_RECV_OWN_MSGS is off), so
        # the repeat is not read back.
        sock.send(newest)
        injected += 1
    _stdout, stderr = run.communicate(timeout=600)
    assert injected > 16
    summary = json.loads((out / "summary.json").read_text())
    contract = summary["contract"]
    assert contract["mode"] == "realtime" and contract["met"] is False
    assert summary["foreign_commands"] == contract["foreign_commands"] > 0
    assert "foreign commands" in stderr and "another sender" in stderr
    # --force: the run exits 0, but it says its figures do not stand.
    assert run.returncode == 0 and "do not stand" in stderr


def test_fuzzing_on_the_bus_leaves_the_nodes_alive_answering_and_counting(
        tmp_path: Path) -> None:
    result = fuzz_on_bus(3000, tmp_path)
    assert result.failures == []
    assert result.wheel_speed_frames > 0 and result.commands == result.wheel_speed_frames
    assert result.plant_command_frames > 0
    assert result.plant_counted == result.plant_command_frames
    assert result.total_sent >= 3000
