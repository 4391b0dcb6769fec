"""A channel locking while the reference axle is released (abs_ecu.pass_through.PassThroughEntry):
the release holds off every front channel's dump and exit, except a wheel whose slip still rises
past the locking slip, which dumps at once."""

from __future__ import annotations

import numpy as np
import pytest

from abs_bench.reports import r13, robustness
from abs_bench.reports.four_wheel import complete_four_wheel_summary
from abs_bench.runs.controllers import make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_plant.four_wheel_load import LADEN


@pytest.mark.slow
@pytest.mark.parametrize("core", ["python", "c"])
def test_a_front_wheel_locking_during_the_release_dumps_at_once(core: str) -> None:
    # Cobblestone → snow from 100 km/h: the rear axle is released as the front axle meets the
    # snow, the fronts at cobblestone's torque (≈ 1630 N·m) lock within 30 ms. Before, the
    # release's hold kept that torque for the whole release and its re-entry hold: the dump
    # came 190 ms after the crossing and both front wheels stood 0.208 s above 15 km/h.
    case = next(c for c in robustness.cases() if c.key == "jump-cobble-snow-100")
    app = make_ecu_app("flc-vzlc", case.scenario.control_tick_s, core, vehicle="four-wheel")
    result = run_inprocess(case.scenario, app)
    trace = result.trace
    tick_s = case.scenario.control_tick_s
    crossing = int(np.flatnonzero(trace["surface_index_fl"] > 0)[0])
    span = range(crossing, crossing + int(0.05 / tick_s))
    # The case still meets the release it was found with (else this test proves nothing).
    assert all(trace["torque_cmd_nm_rl"][i] == 0.0 for i in span)
    before = float(trace["torque_cmd_nm_fl"][crossing])
    assert min(float(trace["torque_cmd_nm_fl"][i]) for i in span) < 0.25 * before
    row = robustness.judge(case, complete_four_wheel_summary(result.summary, trace,
                                                             case.scenario), trace)
    assert row["longest_lock_s"] < 0.1, row["locks"]
    assert row["passed"], row["failed"]


def test_r13s_laden_sudden_application_at_120_km_h_keeps_its_fronts_turning() -> None:
    # The same hold found by r13: laden, dry asphalt from 120 km/h, a probe at 5.5 m/s
    # released the rear axle, the fronts locked during the release and, held off, stood 0.228 s
    # above 15 km/h (7c7a723). Two fixes meet here: the probe now measures within 42 ticks
    # (abs_ecu.reference_axle: a pre-rise peak moved on with the car), so the release is short,
    # and a front that locks during one dumps at once (above). What is left is a lock of
    # 0.073 s after the release, under the bar.
    test = next(t for t in r13.tests(LADEN) if t.key == "sudden-high-120")
    scenario = test.scenario
    app = make_ecu_app("flc-vzlc", scenario.control_tick_s, "c", vehicle="four-wheel")
    result = run_inprocess(scenario, app)
    trace = result.trace
    passed, figures = r13.lock_figures(trace, scenario)
    assert passed, figures
    verdict = test.judge(result.summary, trace, scenario)
    assert verdict.passed, verdict.figures
