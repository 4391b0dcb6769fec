"""``--core pil`` beyond ``run``: ``compare``'s controller rows, a robustness case and the fault
campaign's runs on the Cortex-M4 image live under QEMU (``abs-pil-ecu``), in lockstep with
``abs-plant`` over the bus.

Lockstep makes the target's answers the C firmware's, so a compare row on the image is the
in-process ``--core c`` row, and a campaign's faulted run the ``--core c`` run through the same
gateway; every run leaves what the target measured. (Short runs, one
contender or case at a time: each live run boots the image.) What the live image cannot do is
refused in one line.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from abs_bench.cli import main
from abs_bench.cli.compare import Contender, run_contender
from abs_bench.faults.campaign import campaign_cases, run_case_bus
from abs_bench.firmware import pil
from abs_bench.runs.buses import BusSpec

pil_missing = pil.pil_unavailable_reason()
needs_pil = pytest.mark.skipif(pil_missing is not None, reason=f"PIL: {pil_missing}")

#: Short stops: each live run boots the image and crosses the sandbox's bus.
END_TIME_S = 0.1
#: A burst of stale-CRC wheel speeds from 0.5 s, inside a run that ends 60 ms later.
CORRUPT_BURST = "corrupt:WheelSpeed:bits=1:from=0.5:for=50ms"


@pytest.mark.bus
@needs_pil
@pytest.mark.parametrize(("label", "controller", "slip_target", "surface"), [
    ("flc-vzlc", "flc-vzlc", "fixed", "snow"),
    ("pid, adaptive λ_d", "pid", "adaptive", "dry_asphalt"),
])
def test_a_compare_row_on_the_live_image_is_the_c_core_row(
        tmp_path: Path, label: str, controller: str, slip_target: str, surface: str) -> None:
    pil.build_image(pil.LIVE)
    contender = Contender(label, controller=controller, slip_target=slip_target)
    sil = run_contender(contender, surface, 0.001, "c", end_time_s=END_TIME_S)
    live = run_contender(contender, surface, 0.001, "pil", end_time_s=END_TIME_S,
                         pil_bus=(BusSpec("socketcan", "vcan0"), tmp_path))
    for column in ("stopping_distance_m", "stop_time_s", "steady_slip", "adhesion_utilisation",
                   "final_vehicle_speed_m_s", "steady_torque_nm"):
        assert live[column] == sil[column], column
    assert live["contract"]["met"] is True
    assert live["pil"]["wheel_ticks"] == live["contract"]["ticks"] == round(END_TIME_S / 0.001)
    assert live["pil"]["instructions_per_tick"]["max"] > 0
    assert (tmp_path / f"{controller}-{slip_target}" / surface / "pil.json").is_file()


@pytest.mark.bus
@needs_pil
def test_a_robustness_case_on_the_live_image_is_the_c_core_row(tmp_path: Path) -> None:
    """``robustness --core pil``: a whole case (the shortest, a μ-jump stop from 60 km/h,
    about 2.5 s simulated) judged as the in-process C core's row, field for field."""
    case = "jump-low-high-60"
    pil.build_image(pil.LIVE)
    codes = {core: main(["robustness", "--core", core, "--cases", case, "--out",
                         str(tmp_path / core), *(["--bus", "socketcan:vcan0"]
                                                 if core == "pil" else [])])
             for core in ("c", "pil")}
    assert codes["pil"] == codes["c"] and codes["c"] in (0, 1)  # 1: the case fails, judged
    rows = {core: json.loads((tmp_path / core / "robustness.json").read_text())["cases"][0]
            for core in codes}
    live = rows["pil"]
    assert live["core"] == "pil" and live["pil_instructions_per_tick_max"] > 0
    assert live["ecu_final_state"] is not None  # read from the image's status frames
    bus_only = {"core", "pil_instructions_per_tick_max", "ecu_final_state"}
    assert {k: v for k, v in live.items() if k not in bus_only} == {
        k: v for k, v in rows["c"].items() if k not in bus_only}
    assert (tmp_path / "pil" / "pil" / case / "pil.json").is_file()


@pytest.mark.bus
@needs_pil
def test_a_campaign_run_on_the_live_image_is_the_c_core_run_on_the_same_bus(
        tmp_path: Path) -> None:
    """The same fault through the same gateway: the image does with the faulted stream what
    ``abs-ecu --core c`` does (the gateway's corruption is its own, not the in-process model's
    bit for bit, so the comparison is on the bus)."""
    pil.build_image(pil.LIVE)
    (case,) = [c for c in campaign_cases(("WheelSpeed",), quick=True) if c.spec == CORRUPT_BURST]
    bus = BusSpec("socketcan", "vcan0")
    facts = {}
    for core in ("c", "pil"):
        out = tmp_path / core
        facts[core], _trace, lost = run_case_bus(case, "dry_asphalt", controller="flc-vzlc",
                                                 core=core, bus=bus, end_time_s=0.56,
                                                 out_dir=out, fault_path="auto")
        assert lost == 0
    assert facts["pil"] == facts["c"]
    assert facts["pil"].hits > 0 and facts["pil"].fault_code is not None  # the ECU noticed
    measured = json.loads((tmp_path / "pil" / "pil.json").read_text())
    assert measured["wheel_ticks"] > 0 and measured["bad_lines"] == 0
    assert not (tmp_path / "c" / "pil.json").exists()


@pytest.mark.parametrize(("argv", "words"), [
    (["faults", "--core", "pil"], "Expected a bus with --core pil"),
    (["faults", "--core", "pil", "--bus", "socketcan:vcan0", "--ecu-cmd", "true"],
     "--core pil or --ecu-cmd, not both"),
    (["compare", "--core", "pil", "--bus", "inprocess"], "Expected a bus for --core pil"),
    (["compare", "--bus", "socketcan:vcan0"], "only with --ecu-cmd or --core pil"),
    (["compare", "--end-time", "0"], "Expected --end-time > 0"),
])
def test_what_the_live_image_cannot_do_is_one_line(
        argv: list[str], words: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and words in err, err
    assert not (tmp_path / "out").exists()
