"""Plant speed in-process: control ticks per second and µs per tick (a printed figure, not a test).

Run ``python -m abs_bench.bench.plant``. It times :meth:`QuarterCarPlant.step` alone (what the
node pays per tick) on a rolling wheel and on a locked one, and a whole
:func:`~abs_plant.run_open_loop` including the trace recorder, with each plant stepper (the
compiled one and the Python reference, :mod:`abs_plant.c_stepper`), and prints each as ticks
per second, µs per tick and the multiple of real time at the scenario's control tick. Then the
in-process closed loop (:func:`abs_bench.runs.inprocess.run_inprocess`, the paper's dry stop,
FLC-VZLC) for each plant stepper with each ECU core: its real-time factor, simulated over wall
time, and which loop ran (the compiled stepper with the C core runs fused:
:mod:`abs_bench.runs.closed_loop`).
Every figure is the best of ``--repeats`` timings, since this is a shared machine.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from abs_bench.runs.controllers import make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_plant import QuarterCarPlant, Scenario, run_open_loop
from abs_plant.c_stepper import STEPPERS

ECU_CORES = ("c", "python")
CLOSED_LOOP_CONTROLLER = "flc-vzlc"


def _time_steps(scenario: Scenario, torque_nm: float, ticks: int, stepper: str,
                repeats: int) -> float:
    """Seconds per ``step()`` over ``ticks`` steps (best of ``repeats``)."""
    best = float("inf")
    for _ in range(repeats):
        plant = QuarterCarPlant(scenario.replace(end_time_s=ticks * scenario.control_tick_s + 1),
                                stepper=stepper)
        step = plant.step
        command = (torque_nm,)
        start = time.perf_counter()
        for _ in range(ticks):
            step(command)
        best = min(best, (time.perf_counter() - start) / ticks)
    return best


def _time_open_loop(scenario: Scenario, ticks: int, stepper: str, repeats: int) -> float:
    """Seconds per tick of a whole open-loop run with its trace (best of ``repeats``)."""
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        trace, _ = run_open_loop(
            scenario.replace(end_time_s=ticks * scenario.control_tick_s), 0.1, stepper=stepper)
        best = min(best, (time.perf_counter() - start) / (len(trace) - 1))
    return best


def _time_closed_loop(scenario: Scenario, stepper: str, core: str, repeats: int
                      ) -> tuple[float, float, str]:
    """(simulated s, best wall s, the loop that ran: fused or python) of the in-process closed
    loop."""
    best = float("inf")
    simulated = 0.0
    loop = ""
    for _ in range(repeats):
        ecu = make_ecu_app(CLOSED_LOOP_CONTROLLER, scenario.control_tick_s, core)
        start = time.perf_counter()
        result = run_inprocess(scenario, ecu, stepper=stepper)
        best = min(best, time.perf_counter() - start)
        simulated = float(result.summary["end_time_s"])
        loop = result.loop
    return simulated, best, loop


def _report(label: str, seconds_per_tick: float, control_tick_s: float) -> None:
    speed_up = control_tick_s / seconds_per_tick
    print(
        f"{label:<52s} {1.0 / seconds_per_tick:>10,.0f} ticks/s  "
        f"{seconds_per_tick * 1e6:>6.1f} µs/tick  {speed_up:>6.0f}× real time"
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m abs_bench.bench.plant", description=__doc__)
    parser.add_argument("--ticks", type=int, default=2000, help="ticks per timing (default 2000)")
    parser.add_argument("--substeps", type=int, default=10, help="RK4 sub-steps per tick")
    parser.add_argument("--repeats", type=int, default=3,
                        help="timings per figure, the best printed (default 3)")
    parser.add_argument("--no-closed-loop", action="store_true",
                        help="skip the in-process closed loop")
    args = parser.parse_args(argv)
    if args.ticks < 1 or args.substeps < 1 or args.repeats < 1:
        parser.error("Expected --ticks, --substeps and --repeats >= 1")
    scenario = Scenario(substeps=args.substeps)
    dt = scenario.control_tick_s
    print(f"plant at {dt * 1e3:g} ms control tick, {scenario.substeps} RK4 sub-steps per tick, "
          f"best of {args.repeats}")
    for stepper in STEPPERS:
        # 300 N·m keeps the wheel rolling at low slip; 4000 N·m locks it within 0.09 s.
        _report(f"[{stepper}] step(), rolling wheel (300 N·m)",
                _time_steps(scenario, 300.0, args.ticks, stepper, args.repeats), dt)
        # A full lock from 30 m/s reaches the 1.11 m/s stop after 4453 ticks: time fewer.
        _report(f"[{stepper}] step(), locked wheel (4000 N·m)",
                _time_steps(scenario, 4000.0, min(args.ticks, 4000), stepper, args.repeats), dt)
        _report(f"[{stepper}] run_open_loop(0.1 N·m) incl. trace, rolling",
                _time_open_loop(scenario, args.ticks, stepper, args.repeats), dt)
    if args.no_closed_loop:
        return 0
    print(f"in-process closed loop, {CLOSED_LOOP_CONTROLLER}, dry asphalt from "
          f"{scenario.initial_speed_m_s:g} m/s (run_inprocess):")
    for core in ECU_CORES:
        for stepper in STEPPERS:
            simulated, wall, loop = _time_closed_loop(scenario, stepper, core, args.repeats)
            ticks = round(simulated / dt)
            print(f"  plant stepper {stepper:<6s} ECU core {core:<6s} {loop:<6s} loop "
                  f"{simulated:.3f} s simulated "
                  f"in {wall:.3f} s wall ({wall / ticks * 1e6:.1f} µs/tick): "
                  f"{simulated / wall:.1f}× real time")
    return 0


if __name__ == "__main__":
    sys.exit(main())
