"""The C firmware's builds: sanitizers, a deliberately broken rounding, coverage, no float,
and the Cortex-M4 image under QEMU (the committed PIL subset).

The PIL subset (chosen for CI time, seconds under QEMU): a noisy 30 m/s dry stop of
``flc-vzlc`` closed around the plant (about 2700 ticks), and a seeded 3000-tick random frame
stream (garbage, corrupt frames, counter jumps, silences) for every variant.
"""

from __future__ import annotations

import re

import pytest

from abs_bench.firmware import ccoverage, cdiff, pil
from abs_bench.runs.inprocess import run_inprocess
from abs_dbc import Frame
from abs_ecu import c_build
from abs_ecu.app import EcuApp
from abs_ecu.c_core import load_sil
from abs_ecu.core import EcuCore
from abs_ecu.variants import CONTROLLER_TABLE
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario

VARIANTS = tuple(CONTROLLER_TABLE)  # every controller of the table: a new one is held too


def python_frames(events: list[cdiff.Event], controller: str) -> list[list[Frame]]:
    app = EcuApp(EcuCore(controller=controller))
    out = []
    for event in events:
        if event == cdiff.WATCHDOG:
            out.append(app.on_watchdog())
        elif event == cdiff.HELLO:
            out.append(app.hello())
        else:
            assert isinstance(event, Frame)
            out.append(app.on_frame(event))
    return out


def harness_events(events: list[cdiff.Event]) -> list[cdiff.Event]:
    """The events a classic-CAN harness can take (frames of at most 8 bytes)."""
    return [e for e in events if not isinstance(e, Frame) or len(e.data) <= 8]


def stop_events() -> list[cdiff.Event]:
    sent: list[cdiff.Event] = []
    scenario = Scenario(road=SurfaceProfile.uniform("dry_asphalt"),
                        wheel_speed_noise_rad_s=0.05, vehicle_speed_noise_m_s=0.01,
                        noise_seed=2)
    run_inprocess(scenario, EcuApp(EcuCore()),
                  listener=lambda _t, f, who: sent.append(f) if who == "PLANT" else None)
    return list(pil.ecu_input_events([e for e in sent if isinstance(e, Frame)]))


@pytest.mark.slow
def test_sanitizer_build_of_the_harness_runs_clean_and_equal() -> None:
    """-Wall -Wextra -Werror -fsanitize=undefined,address: built, run, and no report."""
    build = c_build.build_host_harness()
    streams = [("flc-vzlc", stop_events())]
    streams += [(v, harness_events(cdiff.random_events(17 + i, 3000))) for i, v in
                enumerate(VARIANTS)]
    for controller, events in streams:
        status, output, stderr = pil.run_host_harness(
            build.artefact, pil.encode_events(events, controller, 1000))
        assert status == 0 and "runtime error" not in stderr and "Sanitizer" not in stderr, stderr
        assert pil.decode_output(output).frames == python_frames(events, controller)


@pytest.mark.slow
def test_a_deliberately_broken_rounding_is_caught_with_its_first_tick(
        capsys: pytest.CaptureFixture[str]) -> None:
    """ABS_BREAK_ROUNDING truncates the fuzzy lookup's last shift instead of rounding."""
    scenario = Scenario(road=SurfaceProfile.uniform("dry_asphalt"), end_time_s=1.0)
    _events, _ticks, mismatch, same_trace = cdiff.closed_loop(scenario, "flc-vzlc", "broken")
    assert mismatch is not None and not same_trace
    tick = sum(1 for e in events_before(mismatch.index, scenario) if is_wheel_speed(e))
    with capsys.disabled():
        print(f"\nbroken build caught: {mismatch.describe()[:160]}… (control tick {tick})")
    assert mismatch.what.startswith(("frames", "state field"))
    good = cdiff.closed_loop(scenario, "flc-vzlc", "release")
    assert good[2] is None and good[3]


def events_before(index: int, scenario: Scenario) -> list[Frame]:
    sent: list[Frame] = []
    run_inprocess(scenario, EcuApp(EcuCore()),
                  listener=lambda _t, f, who: sent.append(f) if who == "PLANT" else None)
    return sent[:index + 1]


def is_wheel_speed(frame: Frame) -> bool:
    return frame.arbitration_id == 0x100


def test_firmware_sources_hold_no_float_and_only_freestanding_headers() -> None:
    src = c_build.source_dir()
    for path in [*src.glob("abs_*.[ch]")]:
        text = re.sub(r"/\*.*?\*/", "", path.read_text(encoding="utf-8"), flags=re.DOTALL)
        assert not re.search(r"\b(float|double)\b", text), path.name
        for header in re.findall(r"#include <([^>]+)>", text):
            assert header in ("stdint.h", "stddef.h", "string.h"), (path.name, header)


@pytest.mark.slow
def test_control_path_coverage_is_reported_and_held(capsys: pytest.CaptureFixture[str]) -> None:
    figures = ccoverage.measure()
    with capsys.disabled():
        print("\n" + ccoverage.format_report(figures))
    control = sum(c.control_branches for c in figures.values())
    assert control > 200
    # Every control-path branch taken by the differential workload (random and targeted
    # streams), or on the reviewed allow-list of unreachable ones; and no listed one taken.
    assert ccoverage.verdict(figures) == []


pil_missing = pil.pil_unavailable_reason()


@pytest.mark.slow
@pytest.mark.skipif(pil_missing is not None, reason=f"PIL: {pil_missing}")
def test_pil_stop_equals_python_and_image_has_no_float() -> None:
    events = stop_events()
    result = pil.run_image(pil.build_image(), pil.encode_events(events, "flc-vzlc", 1000))
    assert result.frames == python_frames(events, "flc-vzlc")
    # The state is the host's (the same struct in the same widths) and the stack within budget.
    assert result.state_bytes == load_sil()[0].sizeof("abs_core_state_t")
    assert 0 < result.stack_bytes <= 512
    import subprocess

    symbols = subprocess.run(["arm-none-eabi-nm", str(pil.build_image().elf)],
                             capture_output=True, text=True, check=True).stdout
    assert not re.search(r"__aeabi_(d|f)\w+|phys_range", symbols)


@pytest.mark.slow
@pytest.mark.skipif(pil_missing is not None, reason=f"PIL: {pil_missing}")
@pytest.mark.parametrize("variant", VARIANTS)
def test_pil_random_streams_equal_python(variant: str) -> None:
    events = harness_events(cdiff.random_events(99, 3000))
    result = pil.run_image(pil.build_image(), pil.encode_events(events, variant, 1000))
    assert result.frames == python_frames(events, variant)


@pytest.mark.skipif(pil_missing is not None, reason=f"PIL: {pil_missing}")
def test_pil_flash_counts_only_what_the_image_links() -> None:
    """The link map lists what --gc-sections dropped before the memory map; only the memory map
    counts. The quarter car's harness builds the quarter car's app (abs_vehicle_quarter_car), so
    the four-wheel car's own objects are 0 and none of its parts is in the ELF, while the
    quarter car's own modules are counted."""
    import subprocess

    image = pil.build_image()
    flash = pil.flash_bytes(image)
    symbols = subprocess.run(["arm-none-eabi-nm", str(image.elf)],
                             capture_output=True, text=True, check=True).stdout
    for four_wheel in ("abs_four_wheel", "abs_pass_through", "abs_reference_speed",
                       "abs_reference_axle", "abs_wheel_friction"):
        assert flash[four_wheel] == 0, four_wheel
    assert not re.search(r"\b(abs_vehicle_four_wheel|abs_entry_pass_through|"
                         r"abs_observer_torque_balance|abs_speed_estimated)\b", symbols)
    assert flash["abs_core"] > 0 and flash["abs_controller_flc"] > 0
    assert re.search(r"\babs_core_step\b", symbols)
