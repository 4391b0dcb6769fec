"""``abs-bench bench``: the bench's speed, measured in one run, against its goals.

Prints:

* **in-process real-time factor** at a 1 kHz control tick (the paper's dry stop, FLC-VZLC),
  with the Python and with the C firmware core: simulated time over wall time; goal ≥ 200. The
  tick's parts are timed each on its own (:mod:`abs_bench.bench.inprocess`).
* **fused closed loop** of each vehicle (:mod:`abs_bench.runs.closed_loop`,
  :mod:`abs_bench.runs.closed_loop_four_wheel`: plant, wire and C firmware in one C loop), its
  dry stop, with whether its trace, frames and summary equal the Python-driven loop's: µs per
  tick and × real time by wall time (median and best of 21 runs: a run takes milliseconds, so
  on a shared machine the best is the nearest to the loop's own cost) and by the thread's CPU
  time, against the vehicle's goal (quarter car ≥ 1000×, four-wheel car ≥ 200×), and beside it
  each part's cost per tick, measured inside timed runs (plant, firmware, wire and trace, the
  Python binding), naming the largest.
* **lockstep over the bus**: wall time per tick (median gap between consecutive WheelSpeed
  frames at the logger, so process start-up is not counted) over a plain python-can ping-pong
  between two processes on the same bus; goal ≤ 1.3. With the nodes' page faults per tick
  (``getrusage`` of the children), which is where the time goes inside User-Mode Linux. Runs on
  vcan0, inside the sandbox where the kernel has no CAN (this part is re-run there and its
  figures brought back); ``--no-bus`` skips it.
* **ECU step** in µs: the firmware application's ``on_frame`` for a WheelSpeed frame, Python
  core against the C core (SIL), over the frames of a recorded run.
* **fuzzy table lookup vs scikit-fuzzy** per evaluation (:mod:`abs_bench.bench.ecu_dsp`).

Where a goal is missed the output says by how much.
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import sys
from pathlib import Path
from typing import Any

import numpy as np

from abs_bench import sandbox
from abs_bench.bench.inprocess import (
    CONTROLLER,
    FUSED_STOPS,
    FusedSpeed,
    ecu_step_us,
    measure_all,
    measure_fused,
)
from abs_bench.errors import BenchError
from abs_bench.runs.buses import BusSpec, choose_bus
from abs_bench.runs.controllers import CORES, ecu_spec, make_ecu_app
from abs_bench.runs.inprocess import run_inprocess
from abs_bench.runs.orchestrate import run_over_bus
from abs_bench.sandbox.hostinfo import run_environment
from abs_bench.scratch import scratch_directory
from abs_dbc import default_codec
from abs_dbc.rawcan import FAST_PATH_ENV
from abs_plant.output_paths import write_text_replacing
from abs_plant.scenario import Scenario

RTF_GOAL = 200.0
#: Runs of the fused loop timed (each a few milliseconds: the median and the best are printed).
FUSED_REPEATS = 21


def _say(line: str) -> None:
    print(f"abs-bench bench: {line}", file=sys.stderr, flush=True)

LOCKSTEP_GOAL = 1.3


def _goal_line(value: float, goal: float, *, at_least: bool) -> str:
    met = value >= goal if at_least else value <= goal
    if met:
        return "goal met"
    factor = goal / value if at_least else value / goal
    return f"GOAL MISSED by {factor:.1f}x"


#: The lockstep runs the bench makes on the bus: (key, logger, nodes on the direct path).
LOCKSTEP_VARIANTS = (
    ("main", "batched", True),        # what ``abs-bench run`` does
    ("no_logger", "none", True),      # the same without a third receiver on the bus
    ("python_can", "python-can", False),  # nodes and logger all through python-can
)
_VARIANT_TEXT = {
    "main": "direct socket path, batched logger (as abs-bench run)",
    "no_logger": "direct socket path, no logger on the bus",
    "python_can": "python-can recv/send in the nodes, Notifier logger",
}


def _same_trace(a: Any, b: Any) -> bool:
    if a.shape != b.shape or a.dtype.names != b.dtype.names:
        return False
    return all(np.array_equal(a[name], b[name], equal_nan=True) for name in a.dtype.names)


def _stats_us(samples_s: Any) -> dict[str, float]:
    values = np.asarray(samples_s) * 1e6
    return {"p50_us": float(np.median(values)), "p99_us": float(np.percentile(values, 99)),
            "mean_us": float(np.mean(values)), "count": int(values.size)}


def measure_bus(bus: BusSpec, work: Path, end_time_s: float) -> dict[str, Any]:
    """Ping-pong floors and lockstep tick times on ``bus``, one after the other, here.

    Lockstep tick: p50/p99 of the gaps between consecutive WheelSpeed frames as the logger's
    socket stamped them (kernel receive time, so logging adds no clock read to the nodes), and
    the mean, the plant's own loop wall time over its ticks (the only figure a run without a
    logger has). Every variant's trace is compared with the in-process run's.
    """
    from abs_bench.bench.bus import round_trips
    from abs_bench.logs.buslog import read_log

    figures: dict[str, Any] = {"inside_sandbox": sandbox.inside_sandbox(),
                               "environment": run_environment(on_bus=True).to_mapping()}
    for kind in ("python-can", "raw"):
        key = "ping" if kind == "python-can" else "raw_ping"
        figures[key] = _stats_us(round_trips(kind, 2000, 100, bus.interface, bus.channel))
    spec = ecu_spec(CONTROLLER)
    scenario = Scenario(end_time_s=end_time_s)
    reference = run_inprocess(scenario, make_ecu_app(CONTROLLER, scenario.control_tick_s))
    ws_id = default_codec().frame_id("WheelSpeed")
    for key, logger, fast in LOCKSTEP_VARIANTS:
        run_dir = work / key
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        # The nodes' socket path: the direct one, or python-can's recv/send.
        outcome = run_over_bus(scenario, spec, bus, run_dir, run_dir / "bus.log",
                               logger=logger, node_env={FAST_PATH_ENV: "1" if fast else "0"})
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        summary = outcome.summary
        ticks = int(summary["lockstep_ticks"])
        result: dict[str, Any] = {
            "ticks": ticks,
            "mean_us": float(summary["lockstep_wall_s"]) / max(1, ticks) * 1e6,
            "fast_path": bool(summary["fast_path"]),
            "missed_commands": summary.get("missed_commands"),
            "identical": _same_trace(outcome.trace, reference.trace),
            "node_cpu_s": (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime),
            "warnings": outcome.warnings,
        }
        if logger != "none":
            logged = list(read_log(run_dir / "bus.log"))
            stamps = [t for t, f in logged if f.arbitration_id == ws_id]
            gaps = _stats_us(np.diff(stamps))
            result.update(p50_us=gaps["p50_us"], p99_us=gaps["p99_us"],
                          frames_per_tick=len(logged) / max(1, len(stamps)))
        figures[key] = result
    # Real time at the 1 kHz tick, forced (the trial's verdict is part of the figures).
    outcome = run_over_bus(scenario, spec, bus, work / "realtime", work / "realtime" / "bus.log",
                           mode="realtime", force=True)
    trial = outcome.realtime_trial
    figures["realtime"] = {
        "ticks": int(outcome.summary["ticks"]),
        "deadline_misses": int(outcome.summary["deadline_misses"]),
        "latency_p50_us": outcome.summary.get("command_latency_us_p50"),
        "latency_p99_us": outcome.summary.get("command_latency_us_p99"),
        "trial_p99_us": None if trial is None else trial.latency_p99_us,
        "trial_holds": None if trial is None else trial.holds,
    }
    return figures


def _bus_part(args: argparse.Namespace) -> dict[str, Any] | None:
    """The bus figures: here, inside the sandbox, or None with the reason printed."""
    choice = choose_bus(args.bus, _say)
    if choice.kind == "inprocess":
        print("lockstep over the bus: skipped (no bus; see the line above)")
        return None
    with scratch_directory("abs-bench-", Path.home()) as tmp:
        out = Path(tmp) / "bus.json"
        if choice.kind == "sandbox":
            argv = [sys.executable, "-m", "abs_bench.cli", "bench", "--bus-only",
                    "--bus", sandbox.SANDBOX_BUS, "--end-time", repr(args.end_time),
                    "--bus-json", str(out)]
            result = sandbox.run(argv, log=lambda line: print(line, file=sys.stderr))
            if result.returncode != 0:
                raise BenchError(f"the bus part inside the sandbox failed (status "
                                 f"{result.returncode})")
            figures: dict[str, Any] = json.loads(out.read_text(encoding="utf-8"))
            figures["sandbox_boot_s"] = result.boot_s
            return figures
        assert choice.bus is not None
        return measure_bus(choice.bus, Path(tmp), args.end_time)


#: What --compare-seccomp reports: (label, path into the bus figures).
_SECCOMP_FIGURES = (
    ("python-can ping-pong p50 µs", ("ping", "p50_us")),
    ("python-can ping-pong p99 µs", ("ping", "p99_us")),
    ("raw ping-pong p50 µs", ("raw_ping", "p50_us")),
    ("raw ping-pong p99 µs", ("raw_ping", "p99_us")),
    ("lockstep tick p50 µs", ("main", "p50_us")),
    ("lockstep tick mean µs", ("main", "mean_us")),
    ("real time 1 ms: deadline misses", ("realtime", "deadline_misses")),
    ("real time 1 ms: latency p99 µs", ("realtime", "latency_p99_us")),
    ("system call µs", ("environment", "syscall_us")),
    ("sandbox boot s", ("sandbox_boot_s",)),
)


def compare_seccomp(rounds: int, end_time_s: float) -> None:
    """Boot the sandbox alternately with ptrace (default) and ``seccomp=on``; same figures each.

    The two settings alternate within each round, so a change in the machine's load over the
    minutes this takes falls on both alike; the medians over the rounds are compared.
    """
    if sandbox.inside_sandbox():
        raise BenchError("--compare-seccomp boots sandboxes itself: run it outside one")
    results: dict[str, list[dict[str, Any]]] = {"off": [], "on": []}
    with scratch_directory("abs-bench-", Path.home()) as tmp:
        for round_index in range(rounds):
            for setting in ("off", "on"):
                out = Path(tmp) / f"bus-{setting}-{round_index}.json"
                argv = [sys.executable, "-m", "abs_bench.cli", "bench", "--bus-only",
                        "--bus", sandbox.SANDBOX_BUS, "--end-time", repr(end_time_s),
                        "--bus-json", str(out)]
                result = sandbox.run(argv, seccomp=setting == "on",
                                     log=lambda line: print(line, file=sys.stderr))
                if result.returncode != 0:
                    raise BenchError(f"the bus part inside the sandbox (seccomp {setting}) "
                                     f"failed (status {result.returncode})")
                figures = json.loads(out.read_text(encoding="utf-8"))
                figures["sandbox_boot_s"] = result.boot_s
                results[setting].append(figures)
                print(f"  round {round_index + 1}/{rounds}, seccomp {setting}: done",
                      file=sys.stderr)

    def value(figures: dict[str, Any], path: tuple[str, ...]) -> float:
        item: Any = figures
        for key in path:
            item = item[key]
        return float(item)

    print(f"UML sandbox, system-call interception by ptrace (default) against seccomp=on: "
          f"median of {rounds} rounds, the two alternating within each round")
    print(f"  {'figure':34} {'ptrace':>9} {'seccomp':>9} {'seccomp/ptrace':>15}  per round "
          "(ptrace | seccomp)")
    for label, path in _SECCOMP_FIGURES:
        off = [value(f, path) for f in results["off"]]
        on = [value(f, path) for f in results["on"]]
        m_off, m_on = statistics.median(off), statistics.median(on)
        ratio = f"{m_on / m_off:.2f}" if m_off else "–"
        rounds_text = (" ".join(f"{v:.0f}" for v in off) + " | "
                       + " ".join(f"{v:.0f}" for v in on))
        print(f"  {label:34} {m_off:9.1f} {m_on:9.1f} {ratio:>15}  {rounds_text}")


def _print_bus(figures: dict[str, Any]) -> None:
    ping, raw = figures["ping"], figures["raw_ping"]
    main = figures["main"]
    where = "inside the UML sandbox" if figures.get("inside_sandbox", True) else "on the host"
    ratio = main["p50_us"] / ping["p50_us"]
    print(f"lockstep over the bus ({where}), {main['ticks']} ticks, "
          f"{main['frames_per_tick']:.2f} frames per tick:")
    print(f"  floor: plain python-can ping-pong p50 {ping['p50_us']:.0f} µs (p99 "
          f"{ping['p99_us']:.0f}, mean {ping['mean_us']:.0f}; {ping['count']} round trips after "
          f"100 warm-up); raw-socket ping-pong p50 {raw['p50_us']:.0f} µs (mean "
          f"{raw['mean_us']:.0f})")
    print(f"  lockstep tick p50 {main['p50_us']:.0f} µs (p99 {main['p99_us']:.0f}, mean "
          f"{main['mean_us']:.0f}): ratio to the python-can ping-pong, p50/p50, {ratio:.2f} "
          f"(goal ≤ {LOCKSTEP_GOAL:g}): {_goal_line(ratio, LOCKSTEP_GOAL, at_least=False)}; "
          f"mean/mean {main['mean_us'] / ping['mean_us']:.2f}; to the raw ping-pong, p50/p50, "
          f"{main['p50_us'] / raw['p50_us']:.2f}")
    print("  variants (p50 from the logger's kernel stamps; mean = plant loop wall / ticks):")
    for key, _logger, _fast in LOCKSTEP_VARIANTS:
        v = figures[key]
        if "p50_us" in v:
            p50, ratio_text = f"p50 {v['p50_us']:4.0f} µs, ", f"{v['p50_us'] / ping['p50_us']:.2f}"
        else:
            p50, ratio_text = "", f"{v['mean_us'] / ping['mean_us']:.2f} (mean/mean)"
        print(f"    {_VARIANT_TEXT[key]}: {p50}mean {v['mean_us']:4.0f} µs, ratio {ratio_text}"
              f"; trace {'identical to' if v['identical'] else 'DIFFERS from'} in-process, "
              f"{v['missed_commands']} missed")
        for warning in v.get("warnings", []):
            print(f"      warning: {warning}")
    rt = figures["realtime"]
    print(f"  real time at the same tick (forced): {rt['deadline_misses']} of {rt['ticks']} "
          f"ticks missed their deadline; command latency p50 {rt['latency_p50_us']:.0f} µs, p99 "
          f"{rt['latency_p99_us']:.0f} µs (the trial before it: p99 {rt['trial_p99_us']:.0f} "
          f"µs, {'would run' if rt['trial_holds'] else 'would refuse'})")
    logger_us = main["mean_us"] - figures["no_logger"]["mean_us"]
    node_us = figures["no_logger"]["mean_us"] - raw["mean_us"]
    syscall_us = figures["environment"]["syscall_us"]
    print(f"  {where}: one system call costs {syscall_us:.1f} µs and one clock read "
          f"{figures['environment']['clock_read_us']:.1f} µs (measured in this run)")
    print(f"  where a tick's time goes (means): the raw round trip {raw['mean_us']:.0f} µs "
          f"(two context switches, one send and one recv system call each way); the nodes' own "
          f"work over it {node_us:.0f} µs (plant RK4 + ECU core + 4 codec operations + frame "
          f"handling, see the in-process breakdown); the batched logger {logger_us:.0f} µs (one "
          f"recvmsg per frame, drained every 10 ms: those bursts are the p99); python-can's path "
          f"instead costs {figures['python_can']['mean_us'] - main['mean_us']:.0f} µs more "
          "per tick (three system calls per frame each way, a can.Message per frame, and a "
          "logger woken for every frame)")


def _print_fused(fused: FusedSpeed) -> None:
    """A vehicle's fused loop against its goal, with its parts and the one that stops it."""
    same = ("trace, frames and summary identical to the Python-driven loop's" if fused.identical
            else "its trace, frames or summary DIFFER from the Python-driven loop's")
    ran = "" if fused.loop == "fused" else f" (it fell back to the {fused.loop} loop)"
    goal = fused.goal
    print(f"fused closed loop, {fused.vehicle}{ran}, 1 kHz tick, dry asphalt, {CONTROLLER}, c "
          f"firmware core: {fused.simulated_s:.3f} s simulated, {fused.ticks} ticks, median of "
          f"{FUSED_REPEATS} runs: wall {fused.wall_s:.4f} s ({fused.us_per_tick:.2f} µs per "
          f"tick, {fused.real_time_factor:.0f}x real time), best {fused.best_wall_s:.4f} s "
          f"({fused.best_wall_s / fused.ticks * 1e6:.2f} µs per tick, "
          f"{fused.best_real_time_factor:.0f}x), thread CPU {fused.cpu_s:.4f} s "
          f"({fused.cpu_s / fused.ticks * 1e6:.2f} µs per tick, "
          f"{fused.cpu_real_time_factor:.0f}x); {same}")
    print(f"  goal ≥ {goal:g}x real time ({1e6 / (1000 * goal):.2f} µs per tick): median wall "
          f"{_goal_line(fused.real_time_factor, goal, at_least=True)}, best "
          f"{_goal_line(fused.best_real_time_factor, goal, at_least=True)}, CPU "
          f"{_goal_line(fused.cpu_real_time_factor, goal, at_least=True)}")
    if fused.parts_us:
        parts = "; ".join(f"{part} {us:.2f} µs" for part, us in fused.parts_us.items())
        largest = max(fused.parts_us, key=fused.parts_us.__getitem__)
        print(f"  a tick's parts (monotonic clock around each inside a timed run, medians): "
              f"{parts} (sum {sum(fused.parts_us.values()):.2f} µs); the largest: {largest}")
        budget_us = 1e6 / (1000 * goal)
        if fused.cpu_real_time_factor < goal:
            alone = ("alone takes more than the whole tick may"
                     if fused.parts_us[largest] > budget_us else "is the largest share of it")
            print(f"  what stops it: the {largest} ({fused.parts_us[largest]:.2f} µs a tick of "
                  f"the {budget_us:.2f} µs the goal allows) {alone}")


def _do_bench(args: argparse.Namespace) -> int:
    if args.end_time <= 0:
        raise BenchError(f"Expected --end-time > 0 s, but got {args.end_time:g}.")
    if args.compare_seccomp is not None:
        if args.compare_seccomp < 1:
            raise BenchError(f"Expected --compare-seccomp >= 1, but got {args.compare_seccomp}.")
        compare_seccomp(args.compare_seccomp, args.end_time)
        return 0
    if args.bus_only:
        parsed = choose_bus(args.bus, _say)
        if parsed.bus is None:
            raise BenchError("--bus-only needs a bus (e.g. --bus socketcan:vcan0)")
        with scratch_directory("abs-bench-", Path.home()) as tmp:
            figures = measure_bus(parsed.bus, Path(tmp), args.end_time)
        if args.bus_json:
            write_text_replacing(args.bus_json, json.dumps(figures))
        else:
            _print_bus(figures)
        return 0
    speeds = measure_all()
    for speed in speeds:
        print(f"in-process, 1 kHz tick, dry asphalt, {CONTROLLER}, {speed.core} firmware core: "
              f"{speed.simulated_s:.3f} s simulated in {speed.wall_s:.3f} s wall "
              f"({speed.ticks} ticks, {speed.us_per_tick:.1f} µs per tick): real-time factor "
              f"{speed.real_time_factor:.1f} (goal ≥ {RTF_GOAL:g}): "
              f"{_goal_line(speed.real_time_factor, RTF_GOAL, at_least=True)}")
        parts = "; ".join(f"{part} {us:.1f} µs" for part, us in speed.parts_us.items())
        print(f"  a tick's parts, each timed on its own on the run's own inputs: {parts} "
              f"(sum {sum(speed.parts_us.values()):.1f} µs)")
    for vehicle in FUSED_STOPS:
        _print_fused(measure_fused(vehicle, repeats=FUSED_REPEATS))
    steps = {core: ecu_step_us(core) for core in CORES}
    py, c = steps["python"], steps["c"]
    print(f"ECU step (on_frame of a WheelSpeed frame: decode, firmware tick, replies encoded): "
          f"Python core {py['median_us']:.1f} µs median (p99 {py['p99_us']:.1f}), C core (SIL, "
          f"cffi) {c['median_us']:.2f} µs median (p99 {c['p99_us']:.2f}): "
          f"{py['median_us'] / c['median_us']:.1f}x")
    from abs_bench.bench.ecu_dsp import run_benchmark

    dsp = run_benchmark(lookups=20_000, computes=50)
    print(f"fuzzy controller: Q15 table lookup {dsp.table_lookup_us:.2f} µs per evaluation, "
          f"scikit-fuzzy ControlSystemSimulation.compute {dsp.skfuzzy_compute_us:.0f} µs "
          f"({dsp.skfuzzy_compute_us / dsp.table_lookup_us:.0f}x slower); table "
          f"{dsp.table_bytes} bytes")
    if not args.no_bus:
        bus_figures = _bus_part(args)
        if bus_figures is not None:
            _print_bus(bus_figures)
    return 0


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``bench`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "bench",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help=help_line,
    )
    parser.add_argument("--bus", default="auto", metavar="BUS",
                        help="where the lockstep part runs: auto (default) or "
                             "<interface>:<channel>")
    parser.add_argument("--no-bus", action="store_true", help="skip the bus part")
    parser.add_argument("--end-time", type=float, default=1.0, metavar="S",
                        help="simulated seconds of the lockstep run (default 1)")
    parser.add_argument("--compare-seccomp", type=int, metavar="ROUNDS",
                        help="only compare the sandbox's ptrace and seccomp=on modes on the bus "
                             "figures, over ROUNDS alternating rounds")
    parser.add_argument("--bus-only", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--bus-json", metavar="PATH", help=argparse.SUPPRESS)
    parser.set_defaults(func=_do_bench)
