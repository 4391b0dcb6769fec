"""The fast path: plant and ECU applications in one process, frames handed over without a bus.

The same tick protocol as every run (:func:`abs_link.ticks.run_ticks`, lockstep), over a
direct hand-over (:class:`abs_link.transports.DirectTransport`): every frame still goes
through the DBC codec on both sides, in the order a lockstep run over a bus delivers them. A
lockstep run over vcan0 therefore reproduces this run bit for bit;
``tests/tools/runs/test_lockstep.py`` holds that claim to account.

A listener, if given, sees every frame with its simulated time stamp, which is how an
in-process run still writes a ``bus.log`` that candump, cantools and ``abs-bench decode`` read.

A scenario with faults (:attr:`~abs_plant.scenario.Scenario.faults`) puts the fault model in
front of the ECU (:class:`abs_link.faults.FaultyLink`): the listener then sees the plant's side
of the link (what the plant sent, what reached it), ``ecu_listener`` the ECU's side. Such a
run always goes through the tick protocol in Python (the fault model is Python).

With the C firmware, a lockstep closed loop runs *fused* where it can: the same tick, plant,
wire and firmware, in one C loop for many ticks at a time (:mod:`abs_bench.runs.closed_loop`),
with the same trace, frames and summary. Where it cannot (the Python firmware, SecOC, open
loop, any other ECU application, ``ABS_BENCH_INPROCESS_LOOP=python``, …) the run goes through
the tick protocol in Python as ever. The summary says which ran: ``inprocess_loop`` is
``fused`` or ``python``, and ``inprocess_loop_fallback`` gives the reason for ``python``.

With SecOC (a :class:`~abs_dbc.secoc_nodes.PlantSecOC` for the plant, the ECU app built with
its own layer) the run starts as on a bus: the ECU's hello, with its session request, goes
to the plant, and the plant's answer to the ECU, before tick 0
(through the fault model, which faults nothing before the run begins).
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol, cast

import numpy as np
from numpy.typing import NDArray

from abs_bench.runs import closed_loop_four_wheel
from abs_bench.runs.closed_loop import FusedRun, run_fused, unavailable_reason
from abs_bench.runs.ecu_view import EcuView
from abs_dbc import Frame
from abs_dbc.secoc_nodes import PlantSecOC
from abs_dbc.vehicles import Capability
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_ecu.c_core import CEcuApp
from abs_link.faults import FaultModel, FaultyLink
from abs_link.ticks import Lockstep, OpenLoop, Pacing, run_ticks
from abs_link.transports import DirectTransport, EcuLike, FrameListener
from abs_plant.app import PlantApp
from abs_plant.open_loop import torque_law
from abs_plant.vehicle import entry_of

__all__ = ["EcuLike", "FrameListener", "RunResult", "TickReached", "run_inprocess"]


@dataclass(frozen=True)
class FusedLoop:
    """One vehicle's fused loop: why a scenario of it cannot run there (None: it can), why the
    built module does not fit the vehicle (None: the quarter car's own check), and the run."""

    scenario_reason: Callable[[Any], str | None]
    module_mismatch: Callable[[], str | None] | None
    run: Callable[..., FusedRun | None]


#: The fused loops by vehicle name (the vehicles that offer ``Capability.FUSED``).
FUSED_LOOPS = {
    "quarter-car": FusedLoop(lambda scenario: None, None, run_fused),
    "four-wheel": FusedLoop(closed_loop_four_wheel.scenario_reason,
                             closed_loop_four_wheel.module_mismatch,
                             closed_loop_four_wheel.run_fused),
}


class TickReached(Protocol):
    """What ``on_tick`` is given: the plant application, or the fused loop's progress."""

    @property
    def tick(self) -> int: ...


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
    link : FaultyLink or None
        The faulty link of a run with faults (its model holds what each fault did).
    loop : {"fused", "python"}
        Which loop ran (module docstring).
    """

    trace: NDArray[np.void]
    summary: dict[str, Any]
    frames: int
    link: FaultyLink | None = None
    loop: str = "python"


def run_inprocess(
    scenario: Any,
    ecu: EcuLike | Callable[[Any], EcuLike] | None,
    *,
    open_loop_torque_nm: float | Callable[[float], float] | None = None,
    listener: FrameListener | None = None,
    on_tick: Callable[[TickReached], None] | None = None,
    ecu_listener: FrameListener | None = None,
    watchdog_s: float | None = None,
    secoc: PlantSecOC | None = None,
    loop: str | None = None,
    stepper: str | None = None,
) -> RunResult:
    """Run ``scenario`` to its end against ``ecu``, or open loop without one.

    Parameters
    ----------
    scenario : a vehicle's scenario
        Any vehicle's (:mod:`abs_plant.vehicle`): the one plant application runs it.
    ecu : EcuLike, callable or None
        The ECU application; or a factory that builds it from the plant application (a bench
        harness that is handed the plant's truth, :mod:`abs_bench.runs.oracles`); None for an
        open-loop run.
    open_loop_torque_nm : float [N·m] or callable t_s -> float, optional
        The command when ``ecu`` is None.
    listener : FrameListener, optional
        Sees every frame with its simulated time.
    on_tick : callable, optional
        Called with what has a ``tick`` after every tick (progress bars; the fused loop calls
        it every few hundred ticks).
    ecu_listener : FrameListener, optional
        With faults: sees the ECU's side of the link.
    watchdog_s : float > 0 [s], optional
        With faults: the ECU node's watchdog, in simulated time (:class:`FaultyLink`).
    secoc : PlantSecOC, optional
        The plant's SecOC layer (the ECU app must have its own).
    loop : {"fused", "python"}, optional
        ``python`` runs the tick protocol in Python whatever the ECU; ``fused`` (the default,
        unless ``ABS_BENCH_INPROCESS_LOOP`` says ``python``) runs fused where it can.
    stepper : {"c", "python"}, optional
        The plant stepper (:func:`abs_plant.c_stepper.resolve_stepper`; by default
        ``ABS_PLANT_STEPPER``'s, else the compiled one where it builds).
    """
    if (ecu is None) == (open_loop_torque_nm is None):
        raise ValueError("Expected exactly one of an ECU and an open-loop torque")
    fallback: str | None
    faults = scenario.faults
    description = vehicle_description(entry_of(scenario).name)
    if faults:
        fallback = "faults on the link (the fault model runs in Python)"
    elif not description.offers(Capability.FUSED) or description.name not in FUSED_LOOPS:
        fallback = f"the {description.name} car (it has no fused loop)"
    elif ecu is not None and not hasattr(ecu, "on_frame"):
        fallback = "an ECU built by a factory from the plant application (a bench harness)"
    else:
        fused_loop = FUSED_LOOPS[description.name]
        fallback = unavailable_reason(ecu, open_loop=open_loop_torque_nm is not None,
                                      secoc=secoc is not None, loop=loop, stepper=stepper,
                                      vehicle_mismatch=fused_loop.module_mismatch) \
            or fused_loop.scenario_reason(scenario)
    if fallback is None:
        assert isinstance(ecu, CEcuApp)
        fused = FUSED_LOOPS[description.name].run(scenario, ecu, listener=listener,
                                                    on_tick=on_tick)
        if fused is not None:
            return RunResult(fused.trace, {**fused.summary, "inprocess_loop": "fused"},
                             fused.frames, loop="fused")
        fallback = "a value the DBC cannot carry (the Python run says which)"
    if secoc is not None:
        description.require(Capability.SECOC, "a run with SecOC")
    app = PlantApp(scenario, secoc=secoc, stepper=stepper)
    view = EcuView(app.entry)
    if not view.empty:
        listener = _seen_by(view, listener)
        app.recorder.on_chunk = view.fill  # each chunk once its ticks are over
    # A factory is called with the plant application; an application is used as it is.
    node = cast(EcuLike | None, ecu) if ecu is None or hasattr(ecu, "on_frame") else ecu(app)
    clock = lambda: app.plant.t_s  # noqa: E731 - the plant's simulated time
    link = None
    if faults:
        if node is None:
            raise ValueError("Expected an ECU for a run with faults (they are on its link)")
        link = FaultyLink(node, FaultModel(faults, scenario.control_tick_s,
                                           vehicle=app.entry.name),
                          clock, ecu_listener, watchdog_s)
    transport = DirectTransport(node if link is None else link, listener, clock)
    if secoc is not None and node is not None:
        _introduce(app, node if link is None else link, secoc, transport, listener)
    pacing: Pacing
    if open_loop_torque_nm is not None:
        law = torque_law(open_loop_torque_nm)
        pacing = OpenLoop(lambda side: law(side.plant.t_s))
    else:
        # Nothing waits on a direct hand-over; an ECU that does not answer is a missed tick.
        pacing = Lockstep(reply_timeout_s=0.0, max_consecutive_misses=sys.maxsize)
    run_ticks(app, transport, pacing,
              on_tick=None if on_tick is None else (lambda: on_tick(app)))
    trace = app.trace()
    summary = {**app.summary(), "inprocess_loop": "python", "inprocess_loop_fallback": fallback}
    if link is not None:
        summary["faults"] = link.model.summary()
        summary["fault_link"] = {"sent": dict(link.model.sent),
                                 "delivered": dict(link.model.delivered),
                                 "watchdog_expiries": link.watchdog_expiries}
    return RunResult(trace, summary, transport.frames, link)


def _seen_by(view: EcuView, listener: FrameListener | None) -> FrameListener:
    """``listener``, with ``view`` seeing every frame first (the plant's side of the link)."""

    def listen(t_s: float, frame: Frame, sender: str) -> None:
        view.feed(frame)
        if listener is not None:
            listener(t_s, frame, sender)

    return listen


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
