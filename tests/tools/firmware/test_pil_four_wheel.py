"""The four-wheel firmware as a Cortex-M4 image (PIL replay): its own image, built from the same
harness as the quarter car's, gives the frames of the C firmware on the host (``--core c``, SIL)
bit for bit over a recorded four-wheel run; each vehicle's image links that vehicle's firmware
alone, and both meet the stack goal with the runtime helpers counted.
"""

from __future__ import annotations

import re
import subprocess

import pytest

from abs_bench.errors import BenchError
from abs_bench.firmware import pil
from abs_bench.runs.controllers import make_ecu_app, tick_us_of
from abs_bench.runs.inprocess import run_inprocess
from abs_dbc import Frame
from abs_plant.four_wheel_scenario import FourWheelScenario, parse_sides

pil_missing = pil.pil_unavailable_reason()
pytestmark = pytest.mark.skipif(pil_missing is not None, reason=f"PIL: {pil_missing}")

FOUR_WHEEL = "four-wheel"


def sil_run(scenario: FourWheelScenario, controller: str, slip_target: str | None,
            rear_axle: str | None) -> tuple[list[Frame], list[Frame]]:
    """(plant frames, ECU frames) of an in-process run of the C firmware on the host."""
    sent: list[tuple[str, Frame]] = []
    app = make_ecu_app(controller, scenario.control_tick_s, "c", vehicle=FOUR_WHEEL,
                       slip_target=slip_target, rear_axle=rear_axle)
    run_inprocess(scenario, app, listener=lambda _t, frame, who: sent.append((who, frame)))
    return [f for who, f in sent if who == "PLANT"], [f for who, f in sent if who == "ECU"]


@pytest.mark.slow
@pytest.mark.parametrize(("controller", "surfaces", "slip_target", "rear_axle"), [
    ("flc-vzlc", "dry_asphalt/snow", None, None),  # split-μ, the vehicle's defaults
    ("pid", "dry_asphalt,snow@30", "fixed", "individual"),
])
def test_four_wheel_replay_on_the_target_equals_the_sil(controller: str, surfaces: str,
                                                        slip_target: str | None,
                                                        rear_axle: str | None) -> None:
    left, right = parse_sides(surfaces)
    scenario = FourWheelScenario(road_left=left, road_right=right, end_time_s=0.6,
                                 wheel_speed_noise_rad_s=0.05, accel_noise_m_s2=0.05,
                                 yaw_rate_noise_rad_s=0.002, noise_seed=3)
    plant, sil = sil_run(scenario, controller, slip_target, rear_axle)
    target, result = pil.replay_frames(plant, controller, tick_us_of(scenario.control_tick_s),
                                       vehicle_name=FOUR_WHEEL, slip_target=slip_target,
                                       rear_axle=rear_axle)
    assert len(sil) > 600 and target == sil
    # Every wheel-speed frame is a control tick the target timed.
    ticks = [c for c, frames in zip(result.counts, result.frames, strict=True) if frames]
    assert ticks and all(c > 0 for c in ticks)
    assert 0 < result.stack_bytes <= 512


def test_each_vehicle_image_links_its_own_firmware_alone() -> None:
    """The quarter car's image has none of the four-wheel car's parts and the four-wheel car's
    none of the quarter car's: each flash figure is that firmware's."""
    quarter = pil.build_image(pil.REPLAY, "quarter-car")
    four = pil.build_image(pil.REPLAY, FOUR_WHEEL)
    assert quarter.elf != four.elf
    flash_q, flash_4 = pil.flash_bytes(quarter), pil.flash_bytes(four)
    assert flash_q["abs_four_wheel"] == 0 and flash_q["abs_quarter_car"] > 0
    assert flash_4["abs_quarter_car"] == 0 and flash_4["abs_four_wheel"] > 0
    assert flash_4["abs_reference_speed"] > 0 and flash_4["abs_native_calibration_gen"] > 0
    symbols = subprocess.run(["arm-none-eabi-nm", str(four.elf)], capture_output=True,
                             text=True, check=True).stdout
    assert re.search(r"\babs_vehicle_four_wheel\b", symbols)
    assert not re.search(r"\babs_vehicle_quarter_car\b", symbols)
    assert not re.search(r"__aeabi_(d|f)\w+", symbols)  # no float on the target


@pytest.mark.slow
def test_worst_stack_of_the_four_wheel_image_is_within_512_bytes() -> None:
    image = pil.build_image(pil.REPLAY, FOUR_WHEEL)
    worst, path = pil.worst_stack_bytes(image)
    assert 0 < worst <= 512, f"{worst} bytes along {' > '.join(path)}"
    assert path[0] in pil.ENTRY_POINTS


def test_a_stream_for_another_vehicle_is_refused_by_the_image() -> None:
    """The quarter car's image takes no four-wheel stream (exit 3), nor the adaptive slip target
    (its block is the four-wheel car's, not in the image)."""
    image = pil.build_image(pil.REPLAY, "quarter-car")
    for stream in (pil.encode_events([], "flc-vzlc", 1000, vehicle_name=FOUR_WHEEL),
                   pil.encode_events([], "flc-vzlc", 1000, slip_target="adaptive")):
        with pytest.raises(BenchError, match="exited 3"):
            pil.run_image(image, stream)
    with pytest.raises(BenchError, match="Expected a vehicle among"):
        pil.build_image(pil.REPLAY, "six-wheel")
