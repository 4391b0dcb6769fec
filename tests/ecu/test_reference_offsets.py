"""Issue 21's defect: an accelerometer offset the ECU never had a chance to learn.

The four-wheel car on snow from 120 km/h with ``abs-bench r13``'s sensors, braking from t = 0
(:mod:`abs_bench.reports.accel_offsets`, which prints the whole campaign). Before the reference
axle (:mod:`abs_ecu.reference_axle`) a +0.05 m/s² offset left the car moving at 24 s: nothing
pulled the drifting estimate down while all four wheels slipped. These are the decisive cases,
in-process, on both cores; the pure tests below hold the re-measurement and the probe to what
their docstrings say; ``tests/equivalence/test_apps.py``'s comparison at every tick covers them
in C on the same case.
"""

from __future__ import annotations

import dataclasses

import pytest

from abs_bench.reports import r13
from abs_bench.reports.accel_offsets import BOUND_SHARE_MAX, CONTROLLER, run_case
from abs_bench.reports.four_wheel import complete_four_wheel_summary
from abs_bench.runs.controllers import make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_ecu.codes import RefSpeedState
from abs_ecu.four_wheel_calibration import default_four_wheel_calibration
from abs_ecu.reference_axle import RELEASE, ReferenceAxle
from abs_ecu.reference_speed import REF_FRAC_BITS, ReferenceSpeedEstimator
from abs_plant.four_wheel_load import LADEN, UNLADEN

FW = default_four_wheel_calibration()
TICK_US = 1000


@pytest.mark.slow
@pytest.mark.parametrize(("core", "offset_m_s2"), [
    ("c", -0.3), ("c", 0.05), ("c", 0.3), ("python", -0.3), ("python", 0.05)])
def test_the_car_stops_on_snow_with_an_unlearned_offset(core: str, offset_m_s2: float) -> None:
    row = run_case("snow", offset_m_s2, core)
    assert row["stopped"], f"still moving at {row['final_speed_m_s']:.2f} m/s"
    assert row["over_bound"] <= BOUND_SHARE_MAX, row
    # The estimate is re-measured: its error stays a fraction of the slip the ABS holds (before
    # the fix its RMS was 0.34 m/s at -0.3 m/s², 0.71 m/s at +0.05 m/s²).
    assert row["ref_error_rms_m_s"] < 0.3, row


@pytest.mark.parametrize("offset_m_s2", [-0.3, 0.3])
def test_the_car_stops_on_dry_asphalt_with_an_unlearned_offset(offset_m_s2: float) -> None:
    # Where the probe costs the most (the fronts' load falls with the rear's braking) and the
    # offset mattered least: before the fix +0.3 m/s² gave 1.102 × the bound.
    row = run_case("dry_asphalt", offset_m_s2, "c")
    assert row["stopped"] and row["over_bound"] <= BOUND_SHARE_MAX, row


@pytest.mark.slow
@pytest.mark.parametrize(("core", "load_state"), [
    ("c", UNLADEN), ("c", LADEN), ("python", LADEN)])
def test_the_split_50_stop_brakes_at_the_split_bar(core: str, load_state: str) -> None:
    """R13-H's μ-split from 50 km/h (left dry, right snow): before the fix the rear axle's
    second probe (≈ 3.7 s, v̂ ≈ 6 m/s) never measured, and the released rear wheels, free
    above the car's speed, pulled the estimate 0.6–0.8 m/s high for the rest of the stop:
    z = 0.252 unladen, 0.247 laden, against the true-speed ECU's 0.348 and 0.322."""
    test = next(t for t in r13.tests(load_state) if t.key == "split-50")
    scenario = test.scenario
    ecu = make_ecu_app(CONTROLLER, scenario.control_tick_s, core, vehicle="four-wheel")
    result = run_inprocess(scenario, ecu)
    summary = complete_four_wheel_summary(result.summary, result.trace, scenario)
    # Judged on μ_peak (no App. 2 measurement in this run): a bar of 0.285, above the
    # measured k_M's 0.276 that abs-bench r13 applies.
    verdict = r13.judge_split(summary, result.trace, scenario)
    assert verdict.passed, verdict.figures
    assert summary["ref_speed_error_max_m_s"] < 0.1, summary["ref_speed_error_max_m_s"]


# -- the pure parts ------------------------------------------------------------------------

#: The rear axle's slip target in the pure tests (0.1).
TARGET_Q15 = 3277


def _rolling_estimator(speed_mm_s: int) -> ReferenceSpeedEstimator:
    """An estimator that has seen the four wheels roll at ``speed_mm_s`` once."""
    est = ReferenceSpeedEstimator(FW, TICK_US)
    raw = _raw(speed_mm_s)
    est.step((raw, raw, raw, raw), 0, 0, braking=False)
    return est


def _raw(speed_mm_s: int) -> int:
    return speed_mm_s * 64 // FW.wheel_radius_mm


@pytest.mark.parametrize("offset_mm_s2", [-300, 300])
def test_remeasure_takes_the_speed_and_learns_the_share_of_the_offset(offset_mm_s2: int) -> None:
    # The car decelerates at 2000 mm/s² for 1 s; the accelerometer reads that plus the offset.
    est = _rolling_estimator(20_000)
    true_mm_s = est.v_mm_s - 2000
    for _ in range(1000):
        est.step(None, -2000 + offset_mm_s2, 0, braking=True)
    assert est.v_mm_s - true_mm_s == pytest.approx(offset_mm_s2, abs=2)
    residual = est.remeasure(true_mm_s)
    assert est.v_mm_s == true_mm_s
    assert est.state.fix_ticks == 0 and est.state.pullup_q8 == 0
    share = FW.ref_remeasure_bias_share_q15 / 32768
    assert est.state.bias_q8 / (1 << REF_FRAC_BITS) == pytest.approx(share * offset_mm_s2, abs=2)
    assert residual == pytest.approx((1 - share) * -offset_mm_s2, abs=2)


def test_remeasure_counts_what_the_fastest_wheel_pulled_up_as_drift() -> None:
    # The car holds its speed, the accelerometer reads -300 mm/s², the fastest wheel pulls the
    # sinking estimate up each tick: the drift the accelerometer made is the error left plus
    # what the pull-ups took away.
    est = _rolling_estimator(20_000)
    raw = _raw(20_000)
    for _ in range(500):
        est.step((raw, raw, raw, raw), -300, 0, braking=True)
    assert est.state.pullup_q8 > 0
    est.remeasure(est.v_mm_s)
    share = FW.ref_remeasure_bias_share_q15 / 32768
    assert est.state.bias_q8 / (1 << REF_FRAC_BITS) == pytest.approx(-300 * share, abs=3)


def test_remeasure_before_any_wheel_speed_does_nothing() -> None:
    est = ReferenceSpeedEstimator(FW, TICK_US)
    assert est.remeasure(10_000) == 0
    assert est.state.state == RefSpeedState.INVALID and est.v_mm_s == 0


def _tick(est: ReferenceSpeedEstimator, axle: ReferenceAxle, rear_mm_s: int | None,
          *, active: bool = True, rear_controlled: bool = True) -> None:
    """One tick of both at -2000 mm/s², the rear wheels at ``rear_mm_s`` (fronts stopped)."""
    wheels = None if rear_mm_s is None else (0, 0, _raw(rear_mm_s), _raw(rear_mm_s))
    est.step(wheels, -2000, 0, braking=True)
    axle.step(est, wheels, active, rear_controlled, TARGET_Q15)


def _until_released(est: ReferenceSpeedEstimator, axle: ReferenceAxle) -> int:
    for k in range(20_000):
        if axle.released:
            return k
        _tick(est, axle, None)
    raise AssertionError("the axle was never released")


def test_the_axle_is_released_when_due_and_measures_the_peak() -> None:
    est = _rolling_estimator(20_000)
    axle = ReferenceAxle(FW, TICK_US)
    ticks = _until_released(est, axle)
    # Due: the assumed drift (the bias range, before a first measurement, growing by the drift
    # growth) reaches a quarter of λ_d·v̂ (the tick before it, it had not).
    tolerated = est.v_mm_s * TARGET_Q15 * FW.ref_probe_slip_share_q15 / 2 ** 30
    t_s = ticks * TICK_US / 1e6
    assumed = FW.ref_bias_max_mm_s2 * t_s + FW.ref_probe_drift_growth_mm_s3 * t_s ** 2 / 2
    assert assumed == pytest.approx(tolerated, abs=1.5)
    # The rear wheels sit at a slip for the dead time, spin up to the car's speed (500 mm/s
    # below the drifted estimate), then follow the car down.
    car = est.v_mm_s - 500
    speeds = ([car - 2000] * 15 + [car - 2000 + 200 * k for k in range(1, 11)]
              + [car - 2 * k for k in range(1, 40)])
    for speed in speeds:
        _tick(est, axle, speed)
    assert not axle.released and axle.state.count == 1
    assert abs(est.v_mm_s - (car - 2 * 39)) <= 30  # the settled speed: the peak, moved on
    assert axle.state.drift_mm_s2 >= FW.ref_probe_drift_floor_mm_s2


def test_a_wheel_that_overshoots_the_car_is_measured_once_settled_not_at_its_peak() -> None:
    """A relaxing tyre's force lags its slip: the released wheel spins up past the car's speed
    (here by 1500 mm/s), then comes back to follow it. The measurement is the settled speed."""
    est = _rolling_estimator(20_000)
    axle = ReferenceAxle(FW, TICK_US)
    _until_released(est, axle)
    car = est.v_mm_s - 500
    rise = [car - 2000] * 15 + [car - 2000 + 350 * k for k in range(1, 11)]  # to car + 1500
    back = [car + 1500 - 150 * k for k in range(1, 11)]  # back to the car within 10 ms
    speeds = rise + back + [car - 2 * k for k in range(1, 40)]
    for speed in speeds:
        _tick(est, axle, speed)
        if axle.state.count:
            break
    assert axle.state.count == 1
    # Taken the tick the settle time after the peak ended: the axle's speed then, not the peak
    # (which would read 1500 mm/s high).
    taken = speeds[len(rise) + FW.ref_probe_settle_ms - 1]
    assert abs(est.v_mm_s - taken) <= 30 and abs(est.v_mm_s - car) <= 100


def test_a_peak_before_the_release_acted_is_no_measurement() -> None:
    est = _rolling_estimator(20_000)
    axle = ReferenceAxle(FW, TICK_US)
    _until_released(est, axle)
    start = est.v_mm_s
    # The wheels never rise above their first speed: no peak after the rise time.
    for k in range(axle.max_ticks):
        _tick(est, axle, start - 3000 - 2 * k)
    assert axle.state.phase != RELEASE and axle.state.count == 0
    assert est.state.fix_ticks > axle.max_ticks  # not re-measured


def test_an_axle_that_barely_slipped_is_measured_though_it_never_rises_above_its_start(
        ) -> None:
    """On a μ-split the select-low rear's high-μ wheel rolls almost free: released, the axle
    loses its small slip (120 mm/s, 3 mm/s per tick) more slowly than the car decelerates
    (4 mm/s per tick), so its speed never rises above its first speed of the probe. It gains
    on the car, unlike a wheel the brake still holds (the test above): it is measured."""
    est = _rolling_estimator(20_000)
    axle = ReferenceAxle(FW, TICK_US)
    _until_released(est, axle)
    drift = 400  # the estimate this much above the car's speed when the probe starts
    car = est.v_mm_s - drift
    first = car - 120
    for k in range(axle.max_ticks):
        car_now = car - 4 * k
        speed = car_now - max(0, 120 - 3 * k)
        assert speed <= first
        wheels = (0, 0, _raw(speed), _raw(speed))
        est.step(wheels, -4000, 0, braking=True)
        axle.step(est, wheels, True, True, TARGET_Q15)
        if axle.state.count:
            break
    assert axle.state.count == 1 and axle.state.phase != RELEASE
    # Taken once the axle had set no new peak for the settle time after the rise time: the
    # high estimate comes down to within the slip left then (≤ 60 mm/s) of the car's speed.
    assert k < FW.ref_probe_rise_ms + 2 * FW.ref_probe_settle_ms
    assert car_now - 60 <= est.v_mm_s <= car_now + 10
    assert est.state.fix_ticks == 0


@pytest.mark.parametrize("rolled_ms", [FW.ref_probe_learned_ms - 100, FW.ref_probe_learned_ms])
def test_a_stop_after_free_rolling_trusts_the_offset_the_observer_learned(rolled_ms: int
                                                                          ) -> None:
    est = _rolling_estimator(20_000)
    axle = ReferenceAxle(FW, TICK_US)
    raw = _raw(20_000)
    for _ in range(rolled_ms - 1):
        est.step((raw, raw, raw, raw), 0, 0, braking=False)
        axle.step(est, (raw, raw, raw, raw), False, False, TARGET_Q15)
    learned = rolled_ms >= FW.ref_probe_learned_ms
    assert axle.state.drift_mm_s2 == (FW.ref_probe_drift_floor_mm_s2 if learned
                                      else FW.ref_bias_max_mm_s2)
    ticks = _until_released(est, axle)
    # The tolerated drift (a quarter of λ_d·v̂) at the assumed rate: 40× later when learned.
    assert (ticks > 10 * axle.interval_ticks) == learned


def test_no_probe_without_slip_control_or_below_the_minimum_speed() -> None:
    est = _rolling_estimator(20_000)
    axle = ReferenceAxle(FW, TICK_US)
    for _ in range(3000):
        _tick(est, axle, None, rear_controlled=False)
        assert not axle.released
    est = _rolling_estimator(FW.ref_probe_min_speed_mm_s - 100)
    for _ in range(3000):
        _tick(est, axle, None)
        assert not axle.released


def test_a_drift_is_assumed_to_grow_with_the_time_since_the_last_measurement() -> None:
    # After a measurement that found the floor's rate, the next probe is due when
    # rate·t + growth·t²/2 reaches the tolerated drift: sooner than the rate alone says (a
    # drifting offset is a ramp: issue 21's drift+0.03-snow ran 1.246 × its bound without it).
    est = _rolling_estimator(20_000)
    tolerated = est.v_mm_s * TARGET_Q15 * FW.ref_probe_slip_share_q15 / 2 ** 30
    dues = {}
    for growth in (0, FW.ref_probe_drift_growth_mm_s3):
        axle = ReferenceAxle(dataclasses.replace(FW, ref_probe_drift_growth_mm_s3=growth),
                             TICK_US)
        axle.state.drift_mm_s2 = FW.ref_probe_drift_floor_mm_s2
        est.state.fix_ticks = 1
        while not axle.due(est, TARGET_Q15):
            est.state.fix_ticks += 1
        dues[growth] = est.state.fix_ticks
    rate = FW.ref_probe_drift_floor_mm_s2
    assert rate * dues[0] / 1000 == pytest.approx(tolerated, abs=0.1)
    g = FW.ref_probe_drift_growth_mm_s3
    t_s = dues[g] / 1000
    assert g > 0 and dues[g] < dues[0]
    assert rate * t_s + g * t_s ** 2 / 2 == pytest.approx(tolerated, abs=0.1)
