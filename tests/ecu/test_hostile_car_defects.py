"""Firmware defects the hostile car exposed (issue 20: Burckhardt's tyres with their relaxation
length, the sprung body, the mounted accelerometer, the hydraulic modulator), each fixed in the
firmware, on both cores where a stop shows it:

* a re-dump of a wheel still locking put its command back up to the slipperiest class's hold,
  more than a locked wheel on Burckhardt's snow keeps (:meth:`abs_ecu.pass_through
  .PassThroughEntry._dump`);
* the fastest wheel pulled the reference speed up at any rate, so a wheel overshooting the car
  as it spun back up took the estimate above the car (``ref_pullup_max_mm_s2``);
* the inertial check took the whole car's tyre force reversing within a frame for a broken
  accelerometer (``accel_step_max_mm_s2``);
* a dumped channel whose wheels' friction windows then classified a grippier road than the one in
  force at the dump stayed at the slipperiest class's torque, rebuilt at the controller's crawl
  (:meth:`abs_ecu.pass_through.PassThroughEntry._reclassified`).
"""

from __future__ import annotations

import numpy as np
import pytest

from abs_bench.reports import r13
from abs_bench.runs.controllers import make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_ecu.calibration import default_calibration
from abs_ecu.four_wheel_calibration import default_four_wheel_calibration
from abs_ecu.four_wheel_ecu import four_wheel_streams
from abs_ecu.reference_speed import REF_FRAC_BITS, ReferenceSpeedEstimator
from abs_ecu.supervision import StreamState
from abs_plant.four_wheel_load import UNLADEN

FW = default_four_wheel_calibration()
TICK_US = 1000
HOSTILE: r13.CarOptions = (("tyre", "burckhardt"), ("body", "sprung"),
                           ("accelerometer", "mounted"), ("actuator", "hydraulic"))


def _raw(speed_mm_s: int) -> int:
    """A wheel speed [mm/s] in the DBC's 1/64 rad/s."""
    return round(speed_mm_s * 64 / FW.wheel_radius_mm)


@pytest.mark.slow
@pytest.mark.parametrize("core", ["python", "c"])
def test_a_locked_wheel_re_dumped_on_snow_is_not_braked_back_up(core: str) -> None:
    # r13's dry → snow at 40 km/h on the hostile car: a locked front wheel on Burckhardt's snow
    # keeps μ 0.10 (≈ 150 N·m), the slipperiest class's hold is ≈ 250 N·m. Each re-dump put
    # the command back up to it (145 → 254 N·m every 80 ms): both front wheels stood for
    # 3.82 s above 15 km/h. Now no lock lasts 0.1 s.
    test = next(t for t in r13.tests(UNLADEN, HOSTILE) if t.key == "jump-high-low-slow")
    tick_s = test.scenario.control_tick_s

    def app() -> object:
        return make_ecu_app("flc-vzlc", tick_s, core, vehicle="four-wheel",
                            actuator=test.scenario.actuator)

    scenario = r13.place_jump(test, run_inprocess(r13.high_surface_run(test), app()).trace)
    trace = run_inprocess(scenario, app()).trace
    locks = r13.lock_durations_s(trace, scenario)
    longest = max((max(v) for v in locks.values() if v), default=0.0)
    # The stop still meets snow with its front wheels locking (else this proves nothing).
    assert locks["fl"] and locks["fr"]
    assert longest < 0.1, locks


@pytest.mark.slow
@pytest.mark.parametrize("core", ["python", "c"])
def test_a_dump_on_dry_asphalt_is_rebuilt_once_the_road_is_classified_grippier(core: str) -> None:
    # r13's adhesion test on dry asphalt, unladen, on the hostile car: the front wheels dump at
    # 8.5 m/s, their re-entry reads snow in the wheels' oscillation at the dump's torque and
    # dumps again to snow's hold (≈ 250 N·m); the friction windows then vote dry asphalt, but
    # the slip exit (a quarter of the target) never came and the controller, its integrator
    # held in the front axle's yaw window, took 1.8 s to climb to 1100 N·m: z_AL 0.462 over
    # 40 → 20 km/h. The channel now rebuilds at the first cycle's rate once the windows show the
    # grippier road: z_AL 0.668.
    test = next(t for t in r13.tests(UNLADEN, HOSTILE) if t.key == "adhesion-dry_asphalt")
    app = make_ecu_app("flc-vzlc", test.scenario.control_tick_s, core, vehicle="four-wheel",
                       actuator=test.scenario.actuator)
    trace = run_inprocess(test.scenario, app).trace
    v, t = trace["vehicle_speed_m_s"], trace["t_s"]
    t_m = float(t[np.argmax(v <= 20 / 3.6)] - t[np.argmax(v <= 40 / 3.6)])
    z_al = 0.566 / t_m
    braking = t >= r13.BRAKE_AT_S + 0.1
    # The front wheels did dump to the slipperiest class's torque (else this proves nothing).
    assert np.nanmin(trace["torque_cmd_nm_fl"][braking]) < 300.0
    assert z_al > 0.6, z_al


def test_the_fastest_wheel_pulls_the_estimate_up_no_faster_than_its_bound() -> None:
    # Braking, the estimate at 12.6 m/s and a wheel spinning back up past the car to 16 m/s
    # (Burckhardt's wet asphalt: a slip of −0.29): 40 ms of it took the estimate 3.5 m/s up
    # before the bound; now at most ref_pullup_max·t (2 m/s² × 20 ms = 40 mm/s here) and
    # rounding.
    est = ReferenceSpeedEstimator(FW, TICK_US)
    car = 12_600
    est.step((_raw(car),) * 4, 0, 0, braking=False)
    for _ in range(200):
        est.step((_raw(car),) * 4, 0, 0, braking=False)
    start = est.v_mm_s
    assert abs(start - car) < 30
    ticks = 20
    for _ in range(ticks):
        est.step((_raw(16_000), _raw(car - 600), _raw(car - 600), _raw(car - 600)), 0, 0,
                 braking=True)
    risen = est.v_mm_s - start
    bound = FW.ref_pullup_max_mm_s2 * ticks * TICK_US / 1e6
    assert 0.5 * bound < risen <= bound + 1, (risen, bound)
    # What it pulled up is counted for the next re-measurement's drift.
    assert est.state.pullup_q8 >> REF_FRAC_BITS == pytest.approx(risen, abs=2)


def test_the_whole_cars_force_reversing_within_a_frame_is_a_plausible_acceleration() -> None:
    # Four wheels spinning back up together overshoot the car and drive it for a moment: the
    # body's a_x went from −6.1 to +3.1 m/s² in 12 ms on Burckhardt's wet asphalt. The old
    # bound (8000 mm/s² per frame) latched that as a broken accelerometer, the anti-lock off
    # for the rest of the stop. A step no car makes is still refused.
    inertial = four_wheel_streams(default_calibration(), FW, TICK_US)[1].check
    state = StreamState()
    state.values = [-6100, 0, 0, 0]
    assert inertial.plausible((3100, 0), state, first=False)
    assert not inertial.plausible((3100 + FW.accel_step_max_mm_s2 + 6100 + 1, 0), state,
                                  first=False)
