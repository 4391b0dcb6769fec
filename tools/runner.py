"""The fast path: plant and ECU applications in one process, frames handed over without a bus.

Every frame still goes through the DBC codec on both sides (the applications only speak
frames), in the order a lockstep run over a bus delivers them: the plant's frames of tick k,
each answered at once by whatever the ECU sends back, then the plant integrates. A lockstep
run over vcan0 therefore reproduces this run bit for bit; ``tests/test_bench_lockstep.py``
holds that claim to account.

A listener, if given, sees every frame with its simulated time stamp, which is how an
in-process run still writes a ``bus.log`` that candump, cantools and ``abs-bench decode`` read.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
from numpy.typing import NDArray

from abs_dbc import Frame
from abs_plant.app import PlantApp
from abs_plant.scenario import Scenario

#: Sees each frame: (simulated time [s], frame, sender node name "PLANT" or "ECU").
FrameListener = Callable[[float, Frame, str], None]


class EcuLike(Protocol):
    """What the runner needs of an ECU application: frames in, frames out."""

    def on_frame(self, frame: Frame) -> list[Frame]: ...


@dataclass(frozen=True)
class RunResult:
    """The outcome of one run.

    Attributes
    ----------
    trace : structured array of ``abs_plant.trace.TRACE_DTYPE``
    summary : dict
        The plant's summary (see :func:`abs_plant.summary.summarize`).
    frames : int
        Frames exchanged.
    """

    trace: NDArray[np.void]
    summary: dict[str, Any]
    frames: int


def run_inprocess(
    scenario: Scenario,
    ecu: EcuLike | None,
    *,
    open_loop_torque_nm: float | Callable[[float], float] | None = None,
    listener: FrameListener | None = None,
    on_tick: Callable[[PlantApp], None] | None = None,
) -> RunResult:
    """Run ``scenario`` to its end against ``ecu``, or open loop without one.

    Parameters
    ----------
    scenario : Scenario
    ecu : EcuLike or None
        The ECU application; None for an open-loop run.
    open_loop_torque_nm : float [N·m] or callable t_s -> float, optional
        The command when ``ecu`` is None.
    listener : FrameListener, optional
        Sees every frame with its simulated time.
    on_tick : callable, optional
        Called after every tick (progress bars).
    """
    if (ecu is None) == (open_loop_torque_nm is None):
        raise ValueError("Expected exactly one of an ECU and an open-loop torque")
    app = PlantApp(scenario)
    law: Callable[[float], float] | None = None
    if open_loop_torque_nm is not None:
        if callable(open_loop_torque_nm):
            law = open_loop_torque_nm
        else:
            constant = float(open_loop_torque_nm)

            def law(_t_s: float) -> float:
                return constant

    plant = app.plant
    tick_frames, plant_on_frame, advance = app.tick_frames, app.on_frame, app.advance
    ecu_on_frame = ecu.on_frame if ecu is not None else None
    frames = 0
    while plant.finished is None:
        sent = tick_frames()
        frames += len(sent)
        if listener is None:
            if ecu_on_frame is not None:
                for frame in sent:
                    replies = ecu_on_frame(frame)
                    frames += len(replies)
                    for reply in replies:
                        plant_on_frame(reply)
        else:
            t_s = plant.t_s
            for frame in sent:
                listener(t_s, frame, "PLANT")
                if ecu_on_frame is None:
                    continue
                for reply in ecu_on_frame(frame):
                    frames += 1
                    listener(t_s, reply, "ECU")
                    plant_on_frame(reply)
        if law is not None:
            app.inject_command(law(plant.t_s))
        advance()
        if on_tick is not None:
            on_tick(app)
    t_end = app.plant.t_s
    for frame in app.final_frames():
        frames += 1
        if listener is not None:
            listener(t_end, frame, "PLANT")
        if ecu is not None:
            for reply in ecu.on_frame(frame):
                frames += 1
                if listener is not None:
                    listener(t_end, reply, "ECU")
    return RunResult(app.trace(), app.summary(), frames)
