"""The pass-through's exit on friction (abs_ecu.pass_through.PassThroughEntry._grippier): a
channel whose wheels' torque balance shows more friction than their class can give goes back to
the pass-through ramp, as one whose slip stays far below its target does."""

from __future__ import annotations

import pytest

from abs_bench.reports import r13
from abs_bench.runs.controllers import make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_ecu.four_wheel_calibration import default_four_wheel_calibration
from abs_ecu.pass_through import PassThroughEntry

FW = default_four_wheel_calibration()
SNOW = 4


def test_each_class_top_is_the_highest_point_of_its_curve() -> None:
    entry = PassThroughEntry(FW, FW.wheel_calibration(), 1000, 3)
    for top, surface in zip(entry.class_tops_q14, FW.surface_classes(), strict=True):
        assert top == max(mu for _, mu in surface.curve)
        assert top > 0


@pytest.mark.slow
def test_the_rear_axle_leaves_snows_class_soon_after_it_meets_dry_asphalt() -> None:
    # r13's unladen low → high stop (snow → dry asphalt from 60 km/h), the Python core. Held at
    # snow's torque on dry asphalt, the rear wheels slip 0.010–0.014 against an exit threshold
    # of 0.013: by its slip alone the rear channel stayed in control on snow's class (λ_d
    # 0.052) for 430 ms after its axle's crossing, until the reference axle's probe released it
    # and the speed estimate drifted 2 m/s above the car (46.81 m instead of 34 m). Its torque
    # balance reads 0.25–0.37 against snow's highest 0.19: it exits on that.
    test = next(t for t in r13.tests(r13.UNLADEN) if t.key == "jump-low-high")
    scenario = test.scenario
    app = make_ecu_app("flc-vzlc", scenario.control_tick_s, "python", vehicle="four-wheel")
    result = run_inprocess(scenario, app, loop="python")
    trace = result.trace
    tick_s = scenario.control_tick_s
    rear_cross = int(next(i for i, s in enumerate(trace["surface_index_rl"]) if s > 0))
    snow_target = FW.surface_classes()[SNOW - 1].target_q15 / 32768
    assert abs(float(trace["ecu_slip_target_rl"][rear_cross]) - snow_target) < 0.002
    left = next(i for i in range(rear_cross, len(trace))
                if float(trace["ecu_slip_target_rl"][i]) > snow_target + 0.01)
    assert (left - rear_cross) * tick_s < 0.15
    assert result.summary["stopping_distance_m"] < 34.0
    verdict = test.judge(result.summary, trace, scenario)
    assert verdict.passed, verdict.figures
    assert "locks >15 km/h: none" in verdict.figures
