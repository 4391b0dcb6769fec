"""The peak guard's rising-estimate rule (abs_ecu.slip_target.PeakGuard.rise_q14): a friction
window whose μ̂ is still climbing toward the class in force votes nothing, so a jump to a
grippier road does not pass through the classes between on its way up; a climb above the class
in force still votes; and the stop that found it."""

from __future__ import annotations

import pytest

from abs_bench.reports import robustness
from abs_bench.runs.controllers import make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_ecu.four_wheel_calibration import default_four_wheel_calibration
from abs_ecu.slip_target import PeakGuard, SlipTargetSelector, nearest_class

FW = default_four_wheel_calibration()
CLASSES = FW.surface_classes()
DRY = 1
SNOW = 4
SLIP = 4424  # λ 0.135, dry asphalt's target, where the votes of the stop below were cast


def _selector(rise_q14: int) -> SlipTargetSelector:
    guard = PeakGuard(FW.slip_guard_trial_windows, FW.slip_guard_margin_q14,
                      FW.slip_guard_lift_q14, FW.slip_guard_floor_q15,
                      FW.slip_guard_road_change_q14, rise_q14)
    selector = SlipTargetSelector(CLASSES, 3277, 8, FW.slip_target_votes,
                                  True, guard=guard)
    selector.force_class(DRY)
    return selector


def _climb(selector: SlipTargetSelector, mus: list[int]) -> list[int]:
    classes = []
    for mu in mus:
        selector.observe(mu, selector.state.target_q15)
        classes.append(selector.state.surface_class)
    return classes


def test_a_climbing_estimate_does_not_vote_for_the_classes_it_passes() -> None:
    # The stop's wheel μ̂ after the jump, window by window: 0.42, 0.60, 0.72 (then on up).
    climb = [6930, 9748, 11862, 13500, 15000, 16200, 17000, 17400, 17600, 17700]
    assert nearest_class(9748, SLIP, CLASSES) != DRY  # the classes between vote otherwise
    assert nearest_class(11862, SLIP, CLASSES) != DRY
    assert set(_climb(_selector(FW.slip_guard_rise_q14), climb)) == {DRY}
    # Without the rule (a rise no window reaches) the climb takes a class past dry's peak.
    assert set(_climb(_selector(1 << 15), climb)) != {DRY}


def test_a_climb_above_the_class_in_force_still_votes() -> None:
    # A rear wheel braked lightly after snow → dry asphalt: on snow's class, its μ̂ climbs
    # slowly, window by window by more than the rise, but above snow's curve at its slip. That
    # is the road showing more grip than the class (not a filter catching up with it), so the
    # class must change; a rule that silenced every rise kept the rear on snow for the whole
    # stop (r13's unladen low → high test: 34 m became 47 m).
    slip = 600  # λ 0.018, the rear's slip in that stop
    snow_mu = next(mu for mu in range(0, 16384, 8)
                   if nearest_class(mu, slip, CLASSES) != SNOW)
    climb = [snow_mu + 900 * (i + 1) for i in range(12)]
    selector = _selector(FW.slip_guard_rise_q14)
    selector.force_class(SNOW)
    seen = []
    for mu in climb:
        selector.observe(mu, slip)
        seen.append(selector.state.surface_class)
    assert seen[0] == SNOW and seen[-1] != SNOW


def test_a_settled_estimate_still_votes() -> None:
    # The same μ̂ window after window is not climbing: the class changes as before the rule.
    settled = [11862] * (FW.slip_target_votes + 2)
    classes = _climb(_selector(FW.slip_guard_rise_q14), settled)
    assert classes[-1] == nearest_class(11862, SLIP, CLASSES) != DRY


@pytest.mark.slow
def test_snow_to_dry_asphalt_keeps_the_front_wheels_on_dry_asphalts_class() -> None:
    # Before the rule: the front wheels took cobblestone's class 246 ms after the crossing, its
    # target ramped to 0.313, the wheels locked (slip 0.94) and the dump cost the stop 1.318 ×
    # the bound from the jump; with it 1.156 (then still over the 1.10 bar on its rebuild, until
    # the μ-jump exit: tests/ecu/test_pass_through_jump_exit.py).
    case = next(c for c in robustness.cases() if c.key == "jump-low-high-60")
    app = make_ecu_app("flc-vzlc", case.scenario.control_tick_s, "python", vehicle="four-wheel")
    classes: list[tuple[int, ...]] = []
    slips: list[tuple[int, ...]] = []
    step = app.core.step

    def recording(sample: object) -> object:
        out = step(sample)  # type: ignore[arg-type]
        classes.append(out.surface_class)
        slips.append(out.slip_q15)
        return out

    app.core.step = recording  # type: ignore[method-assign]
    result = run_inprocess(case.scenario, app, loop="python")
    surface_fl = result.trace["surface_index_fl"]
    crossing = int(next(i for i, s in enumerate(surface_fl) if s > 0))
    after = range(crossing, len(classes))
    # Snow's class until the channel restarts, then none, then dry asphalt's: nothing between.
    taken = {classes[i][w] for i in after for w in (0, 1)}
    assert taken <= {0, DRY, SNOW} and DRY in taken
    assert max(max(slips[i][:2]) for i in after) < 0.3 * 32768
