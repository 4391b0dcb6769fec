"""Plant speed in-process: control ticks per second and µs per tick (a printed figure, not a test).

Run ``python -m abs_bench.bench_plant``. It times :meth:`QuarterCarPlant.step` alone (what the
node pays per tick) on a rolling wheel and on a locked one, and a whole
:func:`~abs_plant.run_open_loop` including the trace recorder, and prints each as ticks per
second, µs per tick and the multiple of real time at the scenario's control tick.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from abs_plant import QuarterCarPlant, Scenario, run_open_loop


def _time_steps(scenario: Scenario, torque_nm: float, ticks: int) -> float:
    """Seconds per ``step()`` over ``ticks`` steps (best of three)."""
    best = float("inf")
    for _ in range(3):
        plant = QuarterCarPlant(scenario.replace(end_time_s=ticks * scenario.control_tick_s + 1))
        step = plant.step
        start = time.perf_counter()
        for _ in range(ticks):
            step(torque_nm)
        best = min(best, (time.perf_counter() - start) / ticks)
    return best


def _report(label: str, seconds_per_tick: float, control_tick_s: float) -> None:
    speed_up = control_tick_s / seconds_per_tick
    print(
        f"{label:<44s} {1.0 / seconds_per_tick:>10,.0f} ticks/s  "
        f"{seconds_per_tick * 1e6:>6.1f} µs/tick  {speed_up:>6.0f}× real time"
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m abs_bench.bench_plant", description=__doc__)
    parser.add_argument("--ticks", type=int, default=2000, help="ticks per timing (default 2000)")
    parser.add_argument("--substeps", type=int, default=10, help="RK4 sub-steps per tick")
    args = parser.parse_args(argv)
    scenario = Scenario(substeps=args.substeps)
    dt = scenario.control_tick_s
    print(f"plant at {dt * 1e3:g} ms control tick, {scenario.substeps} RK4 sub-steps per tick")
    # 300 N·m keeps the wheel rolling at low slip; 4000 N·m locks it within 0.09 s.
    _report("step(), rolling wheel (300 N·m)", _time_steps(scenario, 300.0, args.ticks), dt)
    # A full lock from 30 m/s reaches the 1.11 m/s stop after 4453 ticks: time fewer.
    locked_ticks = min(args.ticks, 4000)
    _report("step(), locked wheel (4000 N·m)", _time_steps(scenario, 4000.0, locked_ticks), dt)
    start = time.perf_counter()
    trace, _ = run_open_loop(scenario.replace(end_time_s=args.ticks * dt), 0.1)
    _report("run_open_loop(0.1 N·m) incl. trace, rolling",
            (time.perf_counter() - start) / (len(trace) - 1), dt)
    return 0


if __name__ == "__main__":
    sys.exit(main())
