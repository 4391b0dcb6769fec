"""Open-loop runs without an ECU: a constant or scripted torque command, for physics checks.

:func:`run_open_loop` is the in-process reference loop the bus node mirrors: measure, decide,
record, step, until the plant says it has finished.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_plant.quarter_car import PlantState, QuarterCarPlant
from abs_plant.scenario import Scenario
from abs_plant.summary import summarize
from abs_plant.trace import TraceRecorder

#: A torque law: the command [N·m] to hold over the next tick, from the truth at this tick.
TorqueLaw = Callable[[PlantState], float]


def run_open_loop(
    scenario: Scenario, torque_law: float | TorqueLaw
) -> tuple[NDArray[np.void], dict[str, Any]]:
    """Run ``scenario`` to its end with a torque law instead of an ECU.

    Parameters
    ----------
    scenario : Scenario
    torque_law : float [N·m] or callable PlantState -> float [N·m]
        A constant command, or a function of the truth state at each tick.

    Returns
    -------
    trace : structured array of :data:`abs_plant.trace.TRACE_DTYPE`
        One row per tick plus the final state.
    summary : dict
        :func:`abs_plant.summary.summarize` of the trace.
    """
    plant = QuarterCarPlant(scenario)
    recorder = TraceRecorder()
    law: TorqueLaw
    if callable(torque_law):
        law = torque_law
    else:
        constant = float(torque_law)

        def law(_state: PlantState) -> float:
            return constant

    while plant.finished is None:
        state = plant.state
        command = law(state)
        recorder.record(state, plant.measure(), plant.pedal_demand_nm(), command)
        plant.step(command)
    recorder.record(plant.state, plant.measure(), plant.pedal_demand_nm())
    trace = recorder.to_array()
    return trace, summarize(trace, plant.finished, scenario.stop_speed_m_s)
