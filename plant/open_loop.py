"""Open loop: the command from a torque law instead of an ECU, for physics checks.

:func:`torque_law` turns a constant or a profile over time into the one law the tick protocol's
:class:`~abs_link.ticks.OpenLoop` pacing takes, wherever the run goes (in-process, ``abs-plant
--mode open-loop`` on a bus). :func:`run_open_loop` is the physics-only loop (no frames, no DBC
ranges) the plant's tests use: measure, decide, record, step, until the plant says it has
finished; its law may read the truth state (an ideal slip-holding law does).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_plant.quarter_car import PlantState, QuarterCarPlant
from abs_plant.scenario import Scenario
from abs_plant.summary import summarize
from abs_plant.trace import TraceRecorder, quarter_car_row

#: A torque law of the truth: the command [N·m] to hold over the next tick.
TorqueLaw = Callable[[PlantState], float]


def torque_law(torque_nm: float | Callable[[float], float]) -> Callable[[float], float]:
    """A command [N·m] as a function of time [s]: a constant, or a profile's ``demand_nm``."""
    if callable(torque_nm):
        return torque_nm
    constant = float(torque_nm)

    def law(_t_s: float) -> float:
        return constant

    return law


def run_open_loop(
    scenario: Scenario, law: float | TorqueLaw, *, stepper: str | None = None
) -> tuple[NDArray[np.void], dict[str, Any]]:
    """Run ``scenario`` to its end with a torque law instead of an ECU (physics only).

    Parameters
    ----------
    scenario : Scenario
    law : float [N·m] or callable PlantState -> float [N·m]
        A constant command, or a function of the truth state at each tick.
    stepper : {"c", "python"}, optional
        The plant stepper (:func:`abs_plant.c_stepper.resolve_stepper`).

    Returns
    -------
    trace : structured array of :data:`abs_plant.trace.TRACE_DTYPE`
        One row per tick plus the final state.
    summary : dict
        :func:`abs_plant.summary.summarize` of the trace.
    """
    plant = QuarterCarPlant(scenario, stepper=stepper)
    recorder = TraceRecorder()
    command_of: TorqueLaw
    if callable(law):
        command_of = law
    else:
        constant = torque_law(law)

        def command_of(state: PlantState) -> float:
            return constant(state.t_s)

    while plant.finished is None:
        state = plant.state
        command = command_of(state)
        recorder.record(quarter_car_row(plant, (command,)))
        plant.step((command,))
    recorder.record(quarter_car_row(plant, None))
    trace = recorder.to_array()
    return trace, summarize(trace, plant.finished, scenario.stop_speed_m_s)
