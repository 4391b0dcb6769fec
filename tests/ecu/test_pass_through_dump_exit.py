"""The exit after a dump below ``exit_min_speed_mm_s`` (abs_ecu.pass_through): a channel that
dumped goes back to the pass-through's rebuild ramp on a grippier road at any speed, since below
that speed nothing else takes the slipperiest class's torque the dump left back up."""

from __future__ import annotations

import pytest

from abs_bench.reports import robustness
from abs_bench.reports.four_wheel import complete_four_wheel_summary
from abs_bench.runs.controllers import make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_ecu.four_wheel_calibration import default_four_wheel_calibration

FW = default_four_wheel_calibration()


@pytest.mark.slow
@pytest.mark.parametrize("core", ["python", "c"])
def test_a_front_wheel_dumped_at_low_speed_on_dry_asphalt_is_braked_again(core: str) -> None:
    # The robustness campaign's 8 % downhill on dry asphalt: the grade reads as an accelerometer
    # offset of g·sin θ, the speed estimate runs 0.17 m/s low at 3.5 m/s, the front wheels slip
    # past the peak, lock at 3.1 m/s and dump to the slipperiest class's torque (≈ 250 N·m).
    # Before, the exit was barred below 5 m/s: the front-left command stayed at 244–461 N·m
    # (μ 0.19–0.28 on a road of 1.15) for the last 0.7 s, 57.99 m against a bound of 52.52 m
    # (1.104, over the campaign's 1.10).
    case = next(c for c in robustness.cases() if c.key == "grade-8-dry")
    scenario = case.scenario
    app = make_ecu_app("flc-vzlc", scenario.control_tick_s, core, vehicle="four-wheel")
    result = run_inprocess(scenario, app)
    trace = result.trace
    speed = trace["vehicle_speed_m_s"]
    low = FW.exit_min_speed_mm_s / 1000
    locked = [i for i in range(len(trace))
              if 1.5 < speed[i] < low and float(trace["slip_fl"][i]) >= 0.9]
    assert locked, "the case no longer dumps a front wheel below exit_min_speed"
    after = int(0.25 / scenario.control_tick_s)
    command = trace["torque_cmd_nm_fl"][locked[0]:locked[0] + after]
    assert float(command.max()) > 1500.0
    row = robustness.judge(case, complete_four_wheel_summary(
        result.summary, trace, scenario), trace)
    assert row["passed"], row["failed"]
