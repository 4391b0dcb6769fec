"""A firmware tree of the porting interface as a Cortex-M4 image (``pil-report --fw-src DIR``).

The bang-bang example (``examples/firmware/bang-bang``) built with the port harness
(``ecu/c/harness/abs_port_harness.c``) sends, frame for frame, what the tree's own SIL run
(:class:`~abs_ecu.c_port.PortEcuApp`) sends over the same stop, and the report gives its flash,
static RAM, stack and instructions per tick; its stack walk starts from the interface's entry
points. A tree that is no directory, does not compile (on the host or only for the target),
lacks an entry point (in SIL or only in the image) or refuses the vehicle is one line and exit
status 2.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from abs_bench.cli import main
from abs_bench.errors import BenchError
from abs_bench.firmware import pil
from abs_bench.runs.inprocess import run_inprocess
from abs_dbc import Frame
from abs_ecu.c_port import ENTRY_POINTS, PortEcuApp, example_tree
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario

pil_missing = pil.pil_unavailable_reason()
pytestmark = pytest.mark.skipif(pil_missing is not None, reason=f"PIL: {pil_missing}")

REPO = Path(__file__).resolve().parents[3]
BANG_BANG = REPO / "examples" / "firmware" / "bang-bang"
#: A tree with the four entry points, its watchdog call only off the target: SIL links it, the
#: Cortex-M4 image does not.
HOST_ONLY_WATCHDOG = """#include "abs_port.h"
int32_t abs_port_init(const char *vehicle, uint32_t tick_us)
{ (void)vehicle; (void)tick_us; return 0; }
uint32_t abs_port_hello(abs_port_frame_t out[]) { (void)out; return 0u; }
uint32_t abs_port_on_frame(const abs_port_frame_t *frame, abs_port_frame_t out[])
{ (void)frame; (void)out; return 0u; }
#ifndef __arm__
uint32_t abs_port_on_watchdog(abs_port_frame_t out[]) { (void)out; return 0u; }
#endif
"""


@pytest.mark.slow
def test_the_bang_bang_image_sends_the_frames_of_its_sil_run() -> None:
    """A noisy stop on snow (not pil-report's dry asphalt): the tree releases and applies."""
    scenario = Scenario(road=SurfaceProfile.uniform("snow"), end_time_s=1.5,
                        wheel_speed_noise_rad_s=0.05, vehicle_speed_noise_m_s=0.01, noise_seed=5)
    sent: list[tuple[str, Frame]] = []
    run_inprocess(scenario, PortEcuApp(BANG_BANG, "quarter-car", 1000),
                  listener=lambda _t, frame, who: sent.append((who, frame)))
    plant = [f for who, f in sent if who == "PLANT"]
    sil = [f for who, f in sent if who == "ECU"]
    target, result = pil.replay_port_frames(plant, BANG_BANG, 1000)
    assert len(sil) > 1000 and target == sil
    # The stop released the brake at some tick (a torque below the demand): not a pass-through.
    assert len({f.data for f in sil}) > 10
    assert result.counts and max(result.counts) > 0 and result.stack_bytes > 0


@pytest.mark.slow
def test_our_firmware_as_a_tree_gives_the_frames_of_our_own_image() -> None:
    """``ecu/c`` through its adapter, in the port image, against our quarter car's replay image
    (the flc-vzlc controller, the packaged calibration: what the adapter starts)."""
    scenario = Scenario(road=SurfaceProfile.uniform("wet_asphalt"), end_time_s=0.8,
                        wheel_speed_noise_rad_s=0.05, vehicle_speed_noise_m_s=0.01, noise_seed=2)
    sent: list[tuple[str, Frame]] = []
    run_inprocess(scenario, PortEcuApp(example_tree(), "quarter-car", 1000),
                  listener=lambda _t, frame, who: sent.append((who, frame)))
    plant = [f for who, f in sent if who == "PLANT"]
    sil = [f for who, f in sent if who == "ECU"]
    ported, _ = pil.replay_port_frames(plant, example_tree(), 1000)
    ours, _ = pil.replay_frames(plant, "flc-vzlc", 1000)
    assert len(sil) > 500 and ported == sil == ours


def test_pil_report_of_the_bang_bang_tree_prints_its_figures(
        capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["pil-report", "--fw-src", str(BANG_BANG)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"all \d+ frames equal the tree's SIL run's", out), out
    for name in ("bang_bang", "e2e_p02", "abs_dbc"):
        assert re.search(rf"^  {name} +\d+$", out, re.MULTILINE), out
    total = re.search(r"^  total +(\d+)  \(meets the 16384 goal", out, re.MULTILINE)
    ram = re.search(r"RAM: static storage \(.data \+ .bss of the tree and abs_dbc\) (\d+) bytes",
                    out)
    stack = re.search(r"stack: (\d+) bytes worst static call path \((\w+)", out)
    ticks = re.search(r"abs_port_on_frame of a wheel-speed frame\): max (\d+), p99 (\d+), "
                      r"median (\d+)", out)
    assert total and ram and stack and ticks, out
    assert 0 < int(ram.group(1)) < 1024 and 0 < int(stack.group(1)) <= 512
    assert stack.group(2) in ENTRY_POINTS
    assert 0 < int(ticks.group(3)) <= int(ticks.group(1))
    # Our firmware's entry points and modules are not in the tree's image.
    image = pil.build_port_image(BANG_BANG)
    assert set(pil.flash_bytes(image)) == {"bang_bang", "e2e_p02", "abs_dbc"}
    assert image.entry_points == ENTRY_POINTS and "abs_app_on_frame" not in out


def _tree(tmp_path: Path, source: str) -> Path:
    tree = tmp_path / "tree"
    tree.mkdir()
    (tree / "fw.c").write_text(source)
    return tree


@pytest.mark.slow
@pytest.mark.parametrize(("make", "said"), [
    (lambda tmp: tmp / "none", "is not a directory"),
    (lambda tmp: _tree(tmp, '#include "abs_port.h"\nint x = ;\n'),
     "gcc says: {tree}/fw.c:2:9: error: expected"),
    (lambda tmp: _tree(tmp, HOST_ONLY_WATCHDOG.replace("#ifndef __arm__\n", "#if 0\n")),
     "undefined reference to `abs_port_on_watchdog'"),
    # Only the cross build fails: the image's own compile and link lines.
    (lambda tmp: _tree(tmp, HOST_ONLY_WATCHDOG + '#ifdef __arm__\n#error "not here"\n#endif\n'),
     "for the Cortex-M4 to compile, but gcc says: {tree}/fw.c:11:2: error: #error"),
    (lambda tmp: _tree(tmp, HOST_ONLY_WATCHDOG),
     "to link into the Cortex-M4 image with the porting interface's entry points"),
])
def test_a_bad_tree_is_one_line(make: object, said: str, tmp_path: Path,
                                capsys: pytest.CaptureFixture[str]) -> None:
    assert callable(make)
    tree = make(tmp_path)
    assert main(["pil-report", "--fw-src", str(tree)]) == 2
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and captured.out == "", captured
    assert said.format(tree=tree) in err[0], err


@pytest.mark.slow
def test_a_call_the_stack_walk_cannot_resolve_is_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A call through a table of functions: no ``.member = function`` names its targets, so the
    static walk cannot bound it and says where, rather than leave the call out."""
    tree = tmp_path / "table"
    tree.mkdir()
    for source in BANG_BANG.iterdir():
        (tree / source.name).write_bytes(source.read_bytes())
    fw = tree / "bang_bang.c"
    entry = "uint32_t abs_port_on_watchdog(abs_port_frame_t out[])\n{\n"
    assert entry in fw.read_text()
    fw.write_text(fw.read_text().replace(entry, (
        "static uint32_t none(abs_port_frame_t out[]) { (void)out; return 0u; }\n"
        "static uint32_t (*const calls[2])(abs_port_frame_t out[]) = {status_frames, none};\n"
        + entry + "    volatile uint32_t pick = 0u;\n    (void)calls[pick](out);\n")))
    assert main(["pil-report", "--fw-src", str(tree)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Expected a call through an interface's member at" in err[0], err
    assert "(void)calls[pick](out);" in err[0], err


@pytest.mark.slow
def test_the_cross_link_names_the_missing_entry_point(tmp_path: Path) -> None:
    with pytest.raises(BenchError, match="undefined reference to `abs_port_on_watchdog'"):
        pil.build_port_image(_tree(tmp_path, HOST_ONLY_WATCHDOG))


def test_a_refused_vehicle_or_a_bench_option_is_one_line(
        capsys: pytest.CaptureFixture[str]) -> None:
    for options, said in ((["--vehicle", "four-wheel"], "returned 1"),
                          (["--controller", "pid"], "Expected no --controller with --fw-src")):
        assert main(["pil-report", "--fw-src", str(BANG_BANG), *options]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and said in err[0], err


def test_the_port_harness_refuses_an_unknown_vehicle_with_exit_3() -> None:
    """The image's own check (SIL refuses first in pil-report): abs_port_init's refusal."""
    with pytest.raises(BenchError, match="exited 3: the firmware tree's abs_port_init refused "
                                         "the four-wheel"):
        pil.replay_port_frames([], BANG_BANG, 1000, "four-wheel")
