"""The yardsticks of a campaign's runs: the point mass of ``abs-bench paper``, over a μ-jump road.

:mod:`abs_bench.reports.kinematics` gives the closed-form point mass braking at one constant
friction. A campaign's road may change surface along the way (``dry_asphalt,snow@20``), so here
the point mass runs segment by segment: on each one at that surface's friction, from the speed
it arrived with, until the next segment starts, the speed falls to the scenario's stop speed,
or the end time comes — whichever is first, as the scenario ends a run. Two frictions:

* **constant slip**: μ(λ_d) of each surface, the car held at the target slip from t = 0 —
  what a perfect tracker of λ_d achieves (``abs-bench paper``'s "held at λ_d"); a run's
  distance over this one says what the controller lost to the ideal of its own target;
* **peak friction**: μ_peak of each surface, which no controller can beat.

On a single surface both equal :func:`~abs_bench.reports.kinematics.target_slip_run` and
:func:`~abs_bench.reports.kinematics.peak_friction_run`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

from abs_bench.reports.kinematics import BrakingRun, PointMass
from abs_bench.reports.metrics import TARGET_SLIP
from abs_plant.scenario import Scenario
from abs_plant.tyre import Surface


def point_mass_over_road(scenario: Scenario, friction_of: Callable[[Surface], float]
                         ) -> BrakingRun:
    """The point mass along ``scenario``'s road, ended as the scenario ends a run.

    Parameters
    ----------
    scenario : Scenario
        Road, initial speed, stop speed, end time and plant parameters (mass, drag).
    friction_of : callable Surface -> float > 0 [1]
        The constant friction the point mass has on each surface.

    Returns
    -------
    BrakingRun
        Distance [m], final speed [m/s] and stop time [s] (None when the end time came first).
    """
    stop_m_s = scenario.stop_speed_m_s
    end_s = scenario.end_time_s
    segments = scenario.road.segments
    x_m, t_s, v_m_s = 0.0, 0.0, scenario.initial_speed_m_s
    for index, (_start, surface) in enumerate(segments):
        mass = PointMass(friction_of(surface), scenario.params, v_m_s)
        to_stop_s = mass.time_to_speed_s(stop_m_s)
        left_s = end_s - t_s
        length_m = segments[index + 1][0] - x_m if index + 1 < len(segments) else math.inf
        if mass.distance_to_speed_m(stop_m_s) <= length_m and to_stop_s <= left_s:
            return BrakingRun(x_m + mass.distance_to_speed_m(stop_m_s), stop_m_s,
                              t_s + to_stop_s)
        if mass.distance_at_m(left_s) <= length_m:
            return BrakingRun(x_m + mass.distance_at_m(left_s), mass.speed_at_m_s(left_s), None)
        # The segment ends first: carry on from its end with the speed reached there.
        v_end = _speed_after_m(mass, length_m)
        t_s += mass.time_to_speed_s(v_end)
        x_m += length_m
        v_m_s = v_end
    raise AssertionError("the last segment never ends")  # pragma: no cover


def _speed_after_m(mass: PointMass, distance_m: float) -> float:
    """Speed [m/s] after ``distance_m`` (inverts x(v) = ln((a + b·v₀²) / (a + b·v²)) / 2b)."""
    a, b, v0 = mass.a_m_s2, mass.b_per_m, mass.initial_speed_m_s
    squared = ((a + b * v0 * v0) * math.exp(-2.0 * b * distance_m) - a) / b
    return math.sqrt(max(0.0, squared))


def constant_slip_run(scenario: Scenario, target_slip: float = TARGET_SLIP) -> BrakingRun:
    """The point mass held at ``target_slip`` on every surface (module docstring)."""
    return point_mass_over_road(scenario, lambda surface: surface.friction(target_slip))


def peak_friction_run(scenario: Scenario) -> BrakingRun:
    """The point mass at each surface's peak friction: no controller stops shorter."""
    return point_mass_over_road(scenario, lambda surface: surface.peak_friction)
