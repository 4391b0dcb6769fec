"""The fast path: plant and ECU applications in one process, frames handed over without a bus.

The same tick protocol as every run (:func:`abs_plant.ticks.run_ticks`, lockstep), over a
direct hand-over (:class:`abs_plant.transports.DirectTransport`): every frame still goes
through the DBC codec on both sides, in the order a lockstep run over a bus delivers them. A
lockstep run over vcan0 therefore reproduces this run bit for bit;
``tests/test_bench_lockstep.py`` holds that claim to account.

A listener, if given, sees every frame with its simulated time stamp, which is how an
in-process run still writes a ``bus.log`` that candump, cantools and ``abs-bench decode`` read.

With SecOC (a :class:`~abs_dbc.secoc_nodes.PlantSecOC` for the plant, the ECU app built with
its own layer) the run starts as on a bus: the ECU's hello, with its freshness
synchronisation request, goes to the plant, and the plant's answer to the ECU, before tick 0.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from abs_dbc import Frame
from abs_dbc.secoc_nodes import PlantSecOC
from abs_plant.app import PlantApp
from abs_plant.four_wheel_app import FourWheelPlantApp
from abs_plant.four_wheel_scenario import FourWheelScenario
from abs_plant.open_loop import torque_law
from abs_plant.scenario import Scenario
from abs_plant.ticks import Lockstep, OpenLoop, Pacing, run_ticks
from abs_plant.transports import DirectTransport, EcuLike, FrameListener

__all__ = ["EcuLike", "FrameListener", "RunResult", "run_inprocess"]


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
    scenario: Scenario | FourWheelScenario,
    ecu: EcuLike | Callable[[Any], EcuLike] | None,
    *,
    open_loop_torque_nm: float | Callable[[float], float] | None = None,
    listener: FrameListener | None = None,
    on_tick: Callable[[Any], None] | None = None,
    secoc: PlantSecOC | None = None,
) -> RunResult:
    """Run ``scenario`` to its end against ``ecu``, or open loop without one.

    Parameters
    ----------
    scenario : Scenario or FourWheelScenario
        The quarter car's, or the four-wheel car's (then its plant application and frames).
    ecu : EcuLike, callable or None
        The ECU application; or a factory that builds it from the plant application (a bench
        harness that is handed the plant's truth, :mod:`abs_bench.runs.oracles`); None for an
        open-loop run.
    open_loop_torque_nm : float [N·m] or callable t_s -> float, optional
        The command when ``ecu`` is None.
    listener : FrameListener, optional
        Sees every frame with its simulated time.
    on_tick : callable, optional
        Called after every tick (progress bars).
    secoc : PlantSecOC, optional
        The plant's SecOC layer (the ECU app must have its own).
    """
    if (ecu is None) == (open_loop_torque_nm is None):
        raise ValueError("Expected exactly one of an ECU and an open-loop torque")
    app: PlantApp | FourWheelPlantApp
    if isinstance(scenario, FourWheelScenario):
        if secoc is not None:
            raise ValueError("Expected no SecOC layer on the four-wheel car (it covers the "
                             "quarter car's frames)")
        app = FourWheelPlantApp(scenario)
    else:
        app = PlantApp(scenario, secoc=secoc)
    # A factory is called with the plant application; an application is used as it is.
    node = cast(EcuLike | None, ecu) if ecu is None or hasattr(ecu, "on_frame") else ecu(app)
    transport = DirectTransport(node, listener, lambda: app.plant.t_s)
    if secoc is not None and node is not None and isinstance(app, PlantApp):
        _introduce(app, node, secoc, transport, listener)
    pacing: Pacing
    if open_loop_torque_nm is not None:
        law = torque_law(open_loop_torque_nm)
        pacing = OpenLoop(lambda side: law(side.plant.t_s))
    else:
        # Nothing waits on a direct hand-over; an ECU that does not answer is a missed tick.
        pacing = Lockstep(reply_timeout_s=0.0, max_consecutive_misses=sys.maxsize)
    run_ticks(app, transport, pacing,
              on_tick=None if on_tick is None else (lambda: on_tick(app)))
    return RunResult(app.trace(), app.summary(), transport.frames)


def _introduce(app: PlantApp, ecu: EcuLike, secoc: PlantSecOC, transport: DirectTransport,
               listener: FrameListener | None) -> None:
    """Before tick 0, as on a bus: the ECU's hello to the plant, the plant's answer back."""
    hello: Callable[[], list[Frame]] | None = getattr(ecu, "hello", None)
    if hello is None:
        raise ValueError("Expected an ECU application that says hello() for a run with SecOC")
    for frame in hello():
        if listener is not None:
            listener(app.plant.t_s, frame, "ECU")
        app.on_frame(frame)
    transport.send(secoc.take_pending())
