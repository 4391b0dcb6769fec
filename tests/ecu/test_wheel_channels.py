"""Per-wheel plausibility of WheelSpeeds4W (:mod:`abs_ecu.wheel_channels`) in the supervisor.

The four-wheel car's supervisor on its own: one sensor dropping to 0, stuck or dead from the
start degrades only its wheel (its partner's value stands in, the frame is used); two at once
refuse the frame as before; a degraded wheel heals after its heal time within the band. The
closed loop (the robustness campaign's dead sensor) is ``tests/tools/reports/test_robustness.py``;
Python ≡ C ``tests/equivalence/test_apps.py``.
"""

from __future__ import annotations

from abs_ecu.calibration import default_calibration
from abs_ecu.codes import RxCode
from abs_ecu.four_wheel_calibration import default_four_wheel_calibration
from abs_ecu.four_wheel_ecu import four_wheel_streams
from abs_ecu.reference_speed import ReferenceSpeedEstimator
from abs_ecu.supervision import Sample, Supervisor

TICK_US = 1000
FW = default_four_wheel_calibration()
#: 30 m/s at r = 0.3 m in the DBC's 1/64 rad/s.
ROLLING = 6400


class Feed:
    """A four-wheel supervisor fed wheel-speed frames in sequence."""

    def __init__(self) -> None:
        cal = default_calibration()
        self.supervisor = Supervisor(cal, four_wheel_streams(cal, FW, TICK_US), TICK_US)
        self.counter = 0

    def frame(self, values: tuple[int, int, int, int], braking: bool = True) -> bool:
        accepted = self.supervisor.step(Sample(RxCode.OK, self.counter, values), braking)
        self.counter = (self.counter + 1) % 16
        return accepted

    @property
    def stored(self) -> list[int]:
        return self.supervisor.values("wheel_speeds")


def test_a_sensor_dropping_to_0_degrades_only_its_wheel() -> None:
    feed = Feed()
    for _ in range(5):
        assert feed.frame((ROLLING, ROLLING, ROLLING, ROLLING))
    # Debounce 4 up, 1 down, limit 12: degraded on the 3rd bad sample; the frame is used.
    for tick in range(3):
        assert feed.frame((0, ROLLING - 10, ROLLING - 20, ROLLING - 30))
        assert feed.supervisor.degraded_wheels == (1 if tick == 2 else 0)
    assert feed.stored == [ROLLING - 10, ROLLING - 10, ROLLING - 20, ROLLING - 30]
    assert feed.supervisor.counters.streams[0].implausible == 3
    assert feed.supervisor.qualified_fault() == 0
    # Degraded, it is not counted again, and the partner stands in every tick.
    assert feed.frame((0, ROLLING - 40, ROLLING - 20, ROLLING - 30))
    assert feed.stored[0] == ROLLING - 40
    assert feed.supervisor.counters.streams[0].implausible == 3


def test_two_bad_wheels_refuse_the_frame_as_before() -> None:
    feed = Feed()
    for _ in range(5):
        feed.frame((ROLLING, ROLLING, ROLLING, ROLLING))
    for _ in range(3):
        assert not feed.frame((0, 0, ROLLING, ROLLING))
    assert feed.supervisor.qualified_fault() != 0
    assert feed.supervisor.degraded_wheels == 0


def test_a_second_bad_wheel_beside_a_degraded_one_refuses_the_frame() -> None:
    feed = Feed()
    for _ in range(5):
        feed.frame((ROLLING, ROLLING, ROLLING, ROLLING))
    for _ in range(3):
        feed.frame((0, ROLLING, ROLLING, ROLLING))
    assert feed.supervisor.degraded_wheels == 1
    assert not feed.frame((0, ROLLING, 0, ROLLING))


def test_a_degraded_wheel_heals_after_its_heal_time_within_the_band() -> None:
    feed = Feed()
    heal_ticks = FW.ticks(FW.wheel_heal_ms * 1000, TICK_US)
    for _ in range(5):
        feed.frame((ROLLING, ROLLING, ROLLING, ROLLING))
    for _ in range(3):
        feed.frame((0, ROLLING, ROLLING, ROLLING))
    assert feed.supervisor.degraded_wheels == 1
    for tick in range(heal_ticks):
        assert feed.supervisor.degraded_wheels == 1, tick
        # Within the band of the others, though slipping more than them.
        feed.frame((ROLLING * 4 // 5, ROLLING, ROLLING, ROLLING))
    assert feed.supervisor.degraded_wheels == 0
    assert feed.stored[0] == ROLLING * 4 // 5
    # A value out of the band restarts the count.
    feed2 = Feed()
    for _ in range(5):
        feed2.frame((ROLLING, ROLLING, ROLLING, ROLLING))
    for _ in range(3):
        feed2.frame((0, ROLLING, ROLLING, ROLLING))
    for _ in range(heal_ticks - 1):
        feed2.frame((ROLLING, ROLLING, ROLLING, ROLLING))
    feed2.frame((0, ROLLING, ROLLING, ROLLING))
    for _ in range(heal_ticks - 1):
        feed2.frame((ROLLING, ROLLING, ROLLING, ROLLING))
    assert feed2.supervisor.degraded_wheels == 1


def test_a_sensor_dead_from_the_start_is_caught_while_rolling_free() -> None:
    feed = Feed()
    for _ in range(3):
        assert feed.frame((ROLLING, ROLLING, 0, ROLLING), braking=False)
    assert feed.supervisor.degraded_wheels == 0b0100
    assert feed.stored[2] == ROLLING  # RR stands in for RL


def test_a_stuck_sensor_is_caught_once_the_braked_car_has_halved_its_speed() -> None:
    feed = Feed()
    stuck = ROLLING
    speed = ROLLING
    while feed.supervisor.degraded_wheels == 0 and speed > 0:
        feed.frame((speed, stuck, speed, speed))
        speed -= 20  # 20/64 rad/s per ms: 94 m/s² at the wheel, well within the rate limit
    assert feed.supervisor.degraded_wheels == 0b0010
    # Its first bad frame, 3 frames back, was the first with it above twice the others.
    first_bad = speed + 3 * 20
    margin = FW.wheel_band_margin_raw
    assert 2 * first_bad + margin < stuck <= 2 * (first_bad + 20) + margin


def test_the_reference_speed_ignores_a_degraded_wheel() -> None:
    estimator = ReferenceSpeedEstimator(FW, TICK_US)
    wheels = (ROLLING, ROLLING, ROLLING, ROLLING)
    estimator.step(wheels, 0, 0, braking=True)
    start = estimator.v_mm_s
    # A wheel far faster than the estimate would pull it up; ignored, it does not.
    for _ in range(50):
        estimator.step((ROLLING, 8000, ROLLING, ROLLING), 0, 0, True, 1, ignored=0b0010)
    assert estimator.v_mm_s == start
    for _ in range(50):
        estimator.step((ROLLING, 8000, ROLLING, ROLLING), 0, 0, True, 1)
    # Taken, it does, at the pull-up's bound (ref_pullup_max_mm_s2 × 50 ms).
    assert estimator.v_mm_s >= start + FW.ref_pullup_max_mm_s2 * 50 * TICK_US // 1_000_000 - 1
