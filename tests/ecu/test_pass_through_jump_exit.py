"""The pass-through's exit on a μ-jump (abs_ecu.pass_through.PassThroughEntry._jump_shown): a
channel that has not dumped, whose wheels' torque balance shows far more friction than its
class's curve gives at their slip, exits after exit_jump_ms instead of exit_ms, and its rebuild
climbs at the first cycle's rate up to the grippiest class's hold; a wheel held on its own road
still exits on its slip's count, to the rebuild share's ramp."""

from __future__ import annotations

import numpy as np
import pytest

from abs_bench.reports import robustness
from abs_bench.reports.four_wheel import complete_four_wheel_summary
from abs_bench.runs.controllers import make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_ecu.four_wheel_calibration import default_four_wheel_calibration

FW = default_four_wheel_calibration()


def _run(key: str, core: str) -> tuple[robustness.RobustnessCase, np.ndarray, dict[str, object]]:
    case = next(c for c in robustness.cases() if c.key == key)
    app = make_ecu_app("flc-vzlc", case.scenario.control_tick_s, core, vehicle="four-wheel")
    result = run_inprocess(case.scenario, app)
    return case, result.trace, result.summary


@pytest.mark.slow
@pytest.mark.parametrize("core", ["python", "c"])
def test_snow_to_dry_asphalt_brakes_the_front_wheels_on_the_asphalt_at_once(core: str) -> None:
    # The robustness campaign's snow → dry asphalt from 60 km/h. At the crossing the front
    # wheels, at snow's torque (≈ 280 N·m), roll at a slip of 0.005 where snow's curve gives
    # 0.03: their torque balance reads 0.19. Before, they waited exit_ms (30 ms) on the slip,
    # then rebuilt at the rebuild share (20 N·m/ms): 1500 N·m only 90 ms after the crossing,
    # 1.155 × the bound from the jump (bar 1.10).
    case, trace, summary = _run("jump-low-high-60", core)
    tick_s = case.scenario.control_tick_s
    crossing = int(np.flatnonzero(trace["surface_index_fl"] > 0)[0])
    command = trace["torque_cmd_nm_fl"]
    built = int(np.flatnonzero(command[crossing:] >= 1500.0)[0])
    assert built * tick_s < 0.05
    # No overshoot into a lock: the cap at the grippiest class's hold bounds the pipeline.
    assert float(trace["slip_fl"][crossing:].max()) < 0.2
    row = robustness.judge(case, complete_four_wheel_summary(summary, trace, case.scenario),
                           trace)
    assert row["passed"], row["failed"]
    assert row["after_jump_over_bound"] < 1.10


@pytest.mark.slow
@pytest.mark.parametrize("core", ["python", "c"])
def test_a_wheel_on_its_own_road_still_rebuilds_at_the_rebuild_share(core: str) -> None:
    # Issue 21's snow stop: after the first cycle the front wheels slip 0.004–0.014 against
    # snow's 0.052 and exit at 0.3 s (the slip's count). On its own road a wheel reads at most
    # 0.09 above its class at such slips: not a μ-jump, so the rebuild climbs at the rebuild
    # share (20 N·m/ms, not the first cycle's 80), as before.
    case, trace, _ = _run("offset-0.3-snow", core)
    tick_s = case.scenario.control_tick_s
    default_target = FW.wheel_calibration().slip_target_q15 / 32768  # an exit restarts it
    target = trace["ecu_slip_target_fl"]
    exits = np.flatnonzero((np.abs(target[1:] - default_target) < 1e-3)
                           & (np.abs(target[:-1] - default_target) >= 1e-3)) + 1
    assert exits.size > 0, "the snow stop no longer exits after its first cycle"
    rebuild = FW.pass_build_dnm_per_ms * FW.rebuild_share_q15 / 32768 / 10  # N·m per ms
    for start in exits:
        span = int(0.01 / tick_s)
        command = trace["torque_cmd_nm_fl"][start:start + span + 1]
        rate = float(command[-1] - command[0]) / (span * tick_s * 1000.0)
        assert rate <= 1.25 * rebuild, (start, rate)
