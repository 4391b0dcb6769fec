"""The pass-through's exit on a μ-jump after a dump (abs_ecu.pass_through.PassThroughEntry
._dump_outgripped): a dumped channel whose slip falls far below its target, while the least μ its
wheels read past the target since the dump lies above all the slipperiest class can give, skips
the rest of the dump's hold-off, exits after exit_jump_ms, and rebuilds at the first cycle's rate
up to the torque that holds that least μ (not up to the grippiest class's hold)."""

from __future__ import annotations

import numpy as np
import pytest

from abs_bench.reports import r13, robustness
from abs_bench.reports.four_wheel import complete_four_wheel_summary
from abs_bench.runs.controllers import make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_plant.four_wheel_load import LADEN


def _run(key: str, core: str) -> tuple[robustness.RobustnessCase, np.ndarray, dict[str, object]]:
    case = next(c for c in robustness.cases() if c.key == key)
    app = make_ecu_app("flc-vzlc", case.scenario.control_tick_s, core, vehicle="four-wheel")
    result = run_inprocess(case.scenario, app)
    row = robustness.judge(case, complete_four_wheel_summary(result.summary, result.trace,
                                                             case.scenario), result.trace)
    return case, result.trace, row


@pytest.mark.slow
@pytest.mark.parametrize("core", ["python", "c"])
def test_dry_to_wet_asphalt_rebuilds_the_dumped_front_wheels_at_once(core: str) -> None:
    # The robustness campaign's dry → wet asphalt from 100 km/h. At the crossing (12.6 m/s)
    # the front wheels, at dry asphalt's torque (≈ 2200 N·m), run away and dump to snow's
    # (≈ 250 N·m); 80 ms later they roll at a slip of 0.006 on a road that holds ≈ 1400 N·m.
    # Without the rule they waited out the dump's hold-off and exit_ms, then rebuilt at the
    # rebuild share: 1000 N·m again only 154 ms after the crossing, 1.152 × the bound from the
    # jump (bar 1.10). With the rebuild capped at the grippiest class's hold instead of what
    # the road showed, the pipeline overshot wet asphalt's hold by 600 N·m: the slip reached
    # 0.39, the channel dumped again, 1.104.
    case, trace, row = _run("jump-dry-wet-100", core)
    tick_s = case.scenario.control_tick_s
    crossing = int(np.flatnonzero(trace["surface_index_fl"] > 0)[0])
    command = trace["torque_cmd_nm_fl"][crossing:]
    dumped = int(np.flatnonzero(command < 500.0)[0])
    # The case still meets the dump it was found with (else this test proves nothing).
    assert dumped * tick_s < 0.02
    rebuilt = dumped + int(np.flatnonzero(command[dumped:] >= 1000.0)[0])
    assert rebuilt * tick_s < 0.12, rebuilt * tick_s
    slip = trace["slip_fl"][crossing + int(0.1 / tick_s):crossing + int(0.3 / tick_s)]
    assert float(slip.max()) < 0.2
    assert row["passed"], row["failed"]
    assert row["after_jump_over_bound"] < 1.10


@pytest.mark.slow
@pytest.mark.parametrize("core", ["python", "c"])
def test_snow_to_wet_asphalt_passes(core: str) -> None:
    # Snow → wet asphalt from 80 km/h: after the jump the front wheels' target walks toward
    # cobblestone's, they run away and dump on the wet asphalt 0.67 s after the crossing. The
    # rebuild after that dump was the rebuild share's: 1.120 × the bound from the jump without
    # the rule.
    _, _, row = _run("jump-snow-wet-80", core)
    assert row["passed"], row["failed"]
    assert row["after_jump_over_bound"] < 1.10


@pytest.mark.slow
@pytest.mark.parametrize("core", ["python", "c"])
def test_a_laden_car_on_snow_does_not_exit_its_dumps_as_on_a_grippier_road(core: str) -> None:
    # The torque balance divides by the calibrated car's load: r13's laden adhesion test on
    # snow read a least μ of 0.244–0.252 past the target after its dumps, above snow's highest
    # 0.189 by more than the grippier exit's margin (0.05). With that margin the rule exited the
    # dumps on snow itself: the rear wheels locked (0.008 s above 15 km/h) and z_AL fell from
    # 0.188 to 0.180. The rule takes the μ-jump's margin (0.10): a dry → wet asphalt dump reads
    # 0.61, far above either.
    test = next(t for t in r13.tests(LADEN) if t.key == "adhesion-snow")
    app = make_ecu_app("flc-vzlc", test.scenario.control_tick_s, core, vehicle="four-wheel")
    result = run_inprocess(test.scenario, app)
    summary = complete_four_wheel_summary(result.summary, result.trace, test.scenario)
    assert all(not locks for locks in r13.lock_durations_s(result.trace, test.scenario).values())
    assert summary["z_al"] is not None and summary["z_al"] > 0.185, summary["z_al"]
