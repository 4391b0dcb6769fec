"""Campaign runs over a real bus: each worker on a bus of its own, the in-process figures.

* ``netns`` (marked ``bus``, so inside the sandbox where the host has no CAN): every worker
  thread gets a network namespace with a vcan0 of its own — a frame sent on one is heard there
  and nowhere else — and a campaign's runs on those buses, two workers at once, give the rows
  of the same runs in-process;
* ``sandbox``: a run in a sandbox booted for it alone gives the in-process row too (run on the
  host, since a sandbox does not nest);
* the campaign's slip target reaches the ``abs-ecu`` process on either bus: the row is that slip
  target's in-process row;
* core ``pil`` runs the live Cortex-M4 image on the bus: its row is the C core's in-process row.
"""

from __future__ import annotations

import socket
import struct
import threading
from pathlib import Path
from typing import Any

import pytest

from abs_bench import sandbox
from abs_bench.campaigns.dataset import read_rows
from abs_bench.campaigns.execute import make_task, run_point
from abs_bench.campaigns.keys import run_key, this_code
from abs_bench.campaigns.netns import CHANNEL, enter_private_bus, namespace_id
from abs_bench.campaigns.schedule import ClusterChoice, plan, run_plan
from abs_bench.campaigns.spec import RunSpec, campaign_from_mapping
from abs_bench.firmware import pil
from abs_plant.scenario import Scenario

#: Columns that say where, when and how a run ran (bus, its mode and contract, the machine;
#: the plant node's own accounting of a bus run), not what it computed; the key, which names
#: the bus.
WHERE = {"run_key", "bus_mode", "bus", "mode", "contract_mode", "contract_rule", "wall_time_s",
         "task_wall_s", "task_cpu_s", "frames_logged", "late_commands", "received_commands",
         "worker", "recorded_at", "environment_can", "environment_kernel", "environment_syscall_us",
         "environment_clock_read_us", "environment_cpus", "fast_path", "lockstep_ticks",
         "lockstep_wall_s", "inprocess_loop", "inprocess_loop_fallback"}


def _figures(row: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in row.items() if k not in WHERE}


_FRAME = struct.Struct("=IB3x8s")


def _probe_thread(results: dict[str, Any], name: str, ready: threading.Barrier,
                  sent: threading.Barrier) -> None:
    """In a thread of its own bus: send a frame with its name, and see what arrives."""
    enter_private_bus()
    results[f"{name}_ns"] = namespace_id()
    with socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as rx, \
            socket.socket(socket.AF_CAN, socket.SOCK_RAW, socket.CAN_RAW) as tx:
        rx.bind((CHANNEL,))
        tx.bind((CHANNEL,))
        rx.settimeout(0.5)
        ready.wait(5)
        tx.send(_FRAME.pack(0x123, 1, name[:1].encode().ljust(8, b"\0")))
        sent.wait(5)
        heard = []
        try:
            while True:
                _id, _dlc, data = _FRAME.unpack(rx.recv(16))
                heard.append(data[:1].decode())
        except TimeoutError:
            pass
        results[f"{name}_heard"] = heard


@pytest.mark.bus
def test_every_worker_thread_has_a_vcan0_of_its_own() -> None:
    results: dict[str, Any] = {}
    ready, sent = threading.Barrier(2), threading.Barrier(2)
    threads = [threading.Thread(target=_probe_thread, args=(results, name, ready, sent))
               for name in ("a", "b")]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(20)
    assert results["a_ns"] != results["b_ns"] != namespace_id()
    assert results["a_heard"] == ["a"] and results["b_heard"] == ["b"]


@pytest.mark.bus
def test_netns_runs_of_two_workers_give_the_inprocess_rows(tmp_path: Path) -> None:
    campaign = campaign_from_mapping({
        "name": "buses", "scenario": {"end_time_s": 0.3},
        "axes": {"initial_speed_m_s": [20.0, 30.0], "controller": ["flc-vzlc", "pid"],
                 "bus": ["inprocess", "netns"], "core": ["c"]}})
    outcome = run_plan(plan(campaign, tmp_path), tmp_path, ClusterChoice(workers=2), quiet=True)
    assert (outcome.done, outcome.failed) == (8, 0), outcome.errors
    rows = read_rows(tmp_path, "buses")
    by_bus: dict[str, dict[tuple[float, str], dict[str, Any]]] = {}
    for row in rows:
        by_bus.setdefault(row["bus_mode"], {})[
            (row["scenario_initial_speed_m_s"], row["controller"])] = row
    assert set(by_bus["netns"]) == set(by_bus["inprocess"]) and len(by_bus["netns"]) == 4
    for point, row in by_bus["netns"].items():
        assert row["bus"] == "socketcan:vcan0" and row["contract_met"]
        assert _figures(row) == _figures(by_bus["inprocess"][point])


@pytest.mark.slow
def test_a_run_in_a_sandbox_of_its_own_gives_the_inprocess_row() -> None:
    reason = sandbox.unavailable_reason()
    if reason is not None:
        pytest.skip(f"bus sandbox needs the sandbox, and here {reason}")
    code = this_code()
    rows = {}
    for bus in ("sandbox", "inprocess"):
        spec = RunSpec(Scenario(end_time_s=0.3), "flc-vzlc", core="c", bus=bus)
        rows[bus] = run_point(make_task("t", run_key(spec.parameters(), code), spec, code))
    assert rows["sandbox"]["status"] == "ok", rows["sandbox"]["error"]
    assert rows["sandbox"]["environment_can"] == "sandbox"
    assert _figures(rows["sandbox"]) == _figures(rows["inprocess"])


@pytest.mark.bus
def test_netns_runs_take_the_slip_target_of_the_campaign() -> None:
    """The axis reaches the ``abs-ecu`` process (its ``--slip-target``): each slip target's
    netns row is its in-process row, and the two slip targets' rows differ."""
    campaign = campaign_from_mapping({
        "name": "slip-buses", "scenario": {"end_time_s": 0.5, "surface": "snow"},
        "axes": {"slip_target": ["fixed", "adaptive"], "bus": ["inprocess", "netns"],
                 "core": ["c"]}})
    code = this_code()
    rows = {}
    for spec in campaign.runs:
        row = run_point(make_task("t", run_key(spec.parameters(), code), spec, code))
        assert row["status"] == "ok", row["error"]
        rows[spec.bus, row["slip_target"]] = row
    assert sorted(rows) == [(b, s) for b in ("inprocess", "netns") for s in ("adaptive", "fixed")]
    for mode in ("fixed", "adaptive"):
        assert rows["netns", mode]["contract_met"]
        assert _figures(rows["netns", mode]) == _figures(rows["inprocess", mode])
    assert (rows["netns", "fixed"]["stopping_distance_m"]
            != rows["netns", "adaptive"]["stopping_distance_m"])


@pytest.mark.slow
def test_a_run_in_a_sandbox_of_its_own_takes_its_slip_target() -> None:
    reason = sandbox.unavailable_reason()
    if reason is not None:
        pytest.skip(f"bus sandbox needs the sandbox, and here {reason}")
    code = this_code()
    rows = {}
    for bus in ("sandbox", "inprocess"):
        spec = RunSpec(Scenario.from_mapping({"end_time_s": 0.5, "surface": "snow"}), "flc-vzlc",
                       core="c", bus=bus, slip_target="adaptive")
        rows[bus] = run_point(make_task("t", run_key(spec.parameters(), code), spec, code))
    assert rows["sandbox"]["status"] == "ok", rows["sandbox"]["error"]
    assert rows["sandbox"]["slip_target"] == "adaptive"
    assert _figures(rows["sandbox"]) == _figures(rows["inprocess"])


@pytest.mark.bus
@pytest.mark.skipif(pil.pil_unavailable_reason() is not None,
                    reason=f"PIL: {pil.pil_unavailable_reason()}")
def test_a_netns_run_on_the_live_image_gives_the_c_cores_inprocess_row() -> None:
    """Core ``pil`` on a campaign's bus: ``abs-pil-ecu`` (QEMU) with the plant's longer waits;
    in lockstep its row is the C firmware's in-process row but for the core."""
    code = this_code()
    rows = {}
    for core, bus in (("pil", "netns"), ("c", "inprocess")):
        spec = RunSpec(Scenario(end_time_s=0.2), "flc-vzlc", core=core, bus=bus)
        rows[core] = run_point(make_task("t", run_key(spec.parameters(), code), spec, code))
    assert rows["pil"]["status"] == "ok", rows["pil"]["error"]
    assert rows["pil"]["core"] == "pil" and rows["pil"]["contract_met"]
    assert ({k: v for k, v in _figures(rows["pil"]).items()
             if k != "core" and not k.startswith("pil_")}
            == {k: v for k, v in _figures(rows["c"]).items() if k != "core"})
    # What the target measured is in the row: its figures, not the per-tick list.
    assert rows["pil"]["pil_wheel_ticks"] == rows["pil"]["contract_ticks"]
    assert 0 < rows["pil"]["pil_instructions_per_tick_median"] \
        <= rows["pil"]["pil_instructions_per_tick_max"]
    assert not any(k.startswith("pil_tick_instructions") for k in rows["pil"])
    assert not any(k.startswith("pil_") for k in rows["c"])
