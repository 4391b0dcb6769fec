"""``abs-bench bench``: the bench's speed, measured in one run, against its goals.

Prints:

* **in-process real-time factor** at a 1 kHz control tick (the paper's dry stop, FLC-VZLC):
  simulated time over wall time; goal ≥ 200. A cProfile of the same run says where the time
  goes.
* **lockstep over the bus**: wall time per tick (median gap between consecutive WheelSpeed
  frames at the logger, so process start-up is not counted) over a plain python-can ping-pong
  between two processes on the same bus; goal ≤ 1.3. With the nodes' page faults per tick
  (``getrusage`` of the children), which is where the time goes inside User-Mode Linux. Runs on
  vcan0, inside the sandbox where the kernel has no CAN (this part is re-run there and its
  figures brought back); ``--no-bus`` skips it.
* **ECU step** in µs: :meth:`EcuApp.on_frame` for a WheelSpeed frame (codec and core) and the
  core's step alone, over the frames of a recorded run.
* **fuzzy table lookup vs scikit-fuzzy** per evaluation (:mod:`abs_bench.bench_ecu_dsp`).

Where a goal is missed the output says by how much.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import pstats
import resource
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from abs_bench import sandbox
from abs_bench.cmd_run import choose_bus
from abs_bench.controllers import ecu_spec, make_ecu_app
from abs_bench.errors import BenchError
from abs_bench.orchestrate import BusSpec, run_over_bus
from abs_bench.replay import split_recording
from abs_bench.runner import run_inprocess
from abs_dbc import Frame, default_codec, names
from abs_plant.scenario import Scenario

RTF_GOAL = 200.0
LOCKSTEP_GOAL = 1.3
CONTROLLER = "flc-vzlc"


def _goal_line(value: float, goal: float, *, at_least: bool) -> str:
    met = value >= goal if at_least else value <= goal
    if met:
        return "goal met"
    factor = goal / value if at_least else value / goal
    return f"GOAL MISSED by {factor:.1f}x"


def _profile_top(profiler: cProfile.Profile, count: int = 8) -> str:
    stream = io.StringIO()
    stats = pstats.Stats(profiler, stream=stream)
    stats.sort_stats("tottime").print_stats(count)
    lines = [line for line in stream.getvalue().splitlines() if line.strip()]
    start = next((i for i, line in enumerate(lines) if line.lstrip().startswith("ncalls")), 0)
    return "\n".join("    " + line for line in lines[start:start + count + 1])


def measure_inprocess(end_time_s: float) -> dict[str, Any]:
    """Real-time factor of the fast path, and a profile of one run."""
    scenario = Scenario(end_time_s=end_time_s)
    run_inprocess(scenario, make_ecu_app(CONTROLLER, scenario.control_tick_s))  # warm-up
    start = time.perf_counter()
    result = run_inprocess(scenario, make_ecu_app(CONTROLLER, scenario.control_tick_s))
    wall = time.perf_counter() - start
    sim = float(result.summary["end_time_s"])
    profiler = cProfile.Profile()
    profiler.enable()
    run_inprocess(scenario, make_ecu_app(CONTROLLER, scenario.control_tick_s))
    profiler.disable()
    ticks = int(result.summary["ticks"])
    return {"sim_s": sim, "wall_s": wall, "ticks": ticks, "rtf": sim / wall,
            "us_per_tick": wall / ticks * 1e6, "profile": _profile_top(profiler)}


def measure_ecu_step(repeats: int = 3) -> dict[str, float]:
    """Median µs per WheelSpeed frame through EcuApp.on_frame, and EcuCore.step alone."""
    scenario = Scenario()
    frames: list[tuple[float, Frame]] = []
    run_inprocess(scenario, make_ecu_app(CONTROLLER, scenario.control_tick_s),
                  listener=lambda t, f, _s: frames.append((t, f)))
    recording = split_recording(frames)
    ws_id = default_codec().frame_id(names.WheelSpeed.MESSAGE)
    app_us: list[float] = []
    for _ in range(repeats):
        app = make_ecu_app(CONTROLLER, scenario.control_tick_s)
        for frame in recording.plant_frames:
            if frame.arbitration_id != ws_id:
                app.on_frame(frame)
                continue
            start = time.perf_counter()
            app.on_frame(frame)
            app_us.append((time.perf_counter() - start) * 1e6)
    # The core alone: the same samples the app decoded, stepped again in a fresh core.
    core_us: list[float] = []
    from abs_ecu.codes import RxCode
    from abs_ecu.supervision import PedalSample, WheelSpeedSample

    codec = default_codec()
    pedal_id = codec.frame_id(names.DriverBrakeDemand.MESSAGE)
    decoded: list[tuple[str, Any]] = []
    for frame in recording.plant_frames:
        rx = codec.decode(frame.arbitration_id, frame.data, scaling=False)
        if frame.arbitration_id == ws_id:
            decoded.append(("ws", WheelSpeedSample(
                rx=RxCode.OK, counter=int(rx.counter or 0),
                omega_mrad_s=int(rx.signals[names.WheelSpeed.WHEEL_ANGULAR_SPEED]),
                v_mm_s=int(rx.signals[names.WheelSpeed.VEHICLE_SPEED]))))
        elif frame.arbitration_id == pedal_id:
            decoded.append(("pedal", PedalSample(
                rx=RxCode.OK, counter=int(rx.counter or 0),
                applied=int(rx.signals[names.DriverBrakeDemand.PEDAL_APPLIED]),
                demand_dnm=int(rx.signals[names.DriverBrakeDemand.PEDAL_TORQUE_DEMAND]))))
    for _ in range(repeats):
        core = make_ecu_app(CONTROLLER, scenario.control_tick_s).core
        for kind, sample in decoded:
            if kind == "pedal":
                core.pedal(sample)
                continue
            start = time.perf_counter()
            core.step(sample)
            core_us.append((time.perf_counter() - start) * 1e6)
    return {"app_on_frame_us": statistics.median(app_us),
            "core_step_us": statistics.median(core_us),
            "app_on_frame_p99_us": float(np.percentile(app_us, 99))}


def measure_bus(bus: BusSpec, work: Path, end_time_s: float) -> dict[str, Any]:
    """Ping-pong floor and lockstep tick time on ``bus`` (both here, one after the other)."""
    from abs_bench.measure_bus import measure_round_trip

    floor = measure_round_trip(2000, 100, bus.interface, bus.channel)
    spec = ecu_spec(CONTROLLER)
    scenario = Scenario(end_time_s=end_time_s)
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    outcome = run_over_bus(scenario, spec, bus, work, work / "bus.log")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    ws_id = default_codec().frame_id(names.WheelSpeed.MESSAGE)
    from abs_bench.logs import read_log

    logged = list(read_log(work / "bus.log"))
    stamps = [t for t, f in logged if f.arbitration_id == ws_id]
    gaps_us = np.diff(stamps) * 1e6
    ticks = len(stamps)
    return {
        "ping_p50_us": floor.p50_us, "ping_p99_us": floor.p99_us,
        "tick_p50_us": float(np.median(gaps_us)), "tick_p99_us": float(np.percentile(gaps_us, 99)),
        "tick_mean_us": float(np.mean(gaps_us)), "ticks": ticks,
        "node_cpu_s": (after.ru_utime + after.ru_stime) - (before.ru_utime + before.ru_stime),
        "node_minflt_per_tick": (after.ru_minflt - before.ru_minflt) / max(1, ticks),
        "frames_per_tick": len(logged) / max(1, ticks),
        "missed_commands": outcome.summary.get("missed_commands"),
        "inside_sandbox": sandbox.inside_sandbox(),
    }


def _bus_part(args: argparse.Namespace) -> dict[str, Any] | None:
    """The bus figures: here, inside the sandbox, or None with the reason printed."""
    choice = choose_bus(args.bus)
    if choice.kind == "inprocess":
        print("lockstep over the bus: skipped (no bus; see the line above)")
        return None
    with tempfile.TemporaryDirectory(prefix="abs-bench-", dir=Path.home()) as tmp:
        out = Path(tmp) / "bus.json"
        if choice.kind == "sandbox":
            argv = [sys.executable, "-m", "abs_bench.cli", "bench", "--bus-only",
                    "--bus", "socketcan:vcan0", "--end-time", repr(args.end_time),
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


def _print_bus(figures: dict[str, Any]) -> None:
    ratio = figures["tick_p50_us"] / figures["ping_p50_us"]
    where = "inside the UML sandbox" if figures.get("inside_sandbox", True) else "on the host"
    print(f"lockstep over the bus ({where}): {figures['tick_p50_us']:.0f} µs per tick p50 "
          f"(p99 {figures['tick_p99_us']:.0f}, mean {figures['tick_mean_us']:.0f}) over "
          f"{figures['ticks']} ticks; plain python-can ping-pong p50 "
          f"{figures['ping_p50_us']:.0f} µs (p99 {figures['ping_p99_us']:.0f})")
    print(f"  ratio {ratio:.2f} (goal ≤ {LOCKSTEP_GOAL:g}): "
          f"{_goal_line(ratio, LOCKSTEP_GOAL, at_least=False)}")
    cpu_us = figures["node_cpu_s"] / max(1, figures["ticks"]) * 1e6
    print(f"  where the time goes: a tick carries {figures['frames_per_tick']:.2f} frames (the "
          "ping-pong 2), each received by the peer node and by the bench's logger on the same "
          f"CPU; the two nodes used {cpu_us:.0f} µs of CPU per tick including their start-up "
          f"(imports), with {figures['node_minflt_per_tick']:.0f} minor page faults per tick; "
          "the in-process profile above is the nodes' own per-tick work")


def _do_bench(args: argparse.Namespace) -> int:
    if args.end_time <= 0:
        raise BenchError(f"Expected --end-time > 0 s, but got {args.end_time:g}.")
    if args.bus_only:
        parsed = choose_bus(args.bus)
        if parsed.bus is None:
            raise BenchError("--bus-only needs a bus (e.g. --bus socketcan:vcan0)")
        with tempfile.TemporaryDirectory(prefix="abs-bench-", dir=Path.home()) as tmp:
            figures = measure_bus(parsed.bus, Path(tmp), args.end_time)
        if args.bus_json:
            Path(args.bus_json).write_text(json.dumps(figures), encoding="utf-8")
        else:
            _print_bus(figures)
        return 0
    inproc = measure_inprocess(5.0)
    print(f"in-process, 1 kHz tick, dry asphalt, {CONTROLLER}: {inproc['sim_s']:.3f} s simulated "
          f"in {inproc['wall_s']:.3f} s wall ({inproc['ticks']} ticks, "
          f"{inproc['us_per_tick']:.0f} µs per tick): real-time factor {inproc['rtf']:.1f} "
          f"(goal ≥ {RTF_GOAL:g}): {_goal_line(inproc['rtf'], RTF_GOAL, at_least=True)}")
    print(f"  to meet it a tick must take {1e6 / (1000 * RTF_GOAL):.0f} µs; where the time "
          "goes (cProfile, top functions by own time):")
    print(inproc["profile"])
    step = measure_ecu_step()
    print(f"ECU step: EcuApp.on_frame(WheelSpeed) {step['app_on_frame_us']:.1f} µs median "
          f"(p99 {step['app_on_frame_p99_us']:.1f}), EcuCore.step alone "
          f"{step['core_step_us']:.1f} µs")
    from abs_bench.bench_ecu_dsp import run_benchmark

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


def add_subparser(subparsers: Any) -> None:
    """Register ``bench`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "bench",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help="measure in-process and lockstep speed, the ECU step and the fuzzy table",
    )
    parser.add_argument("--bus", default="auto", metavar="BUS",
                        help="where the lockstep part runs: auto (default) or "
                             "<interface>:<channel>")
    parser.add_argument("--no-bus", action="store_true", help="skip the bus part")
    parser.add_argument("--end-time", type=float, default=1.0, metavar="S",
                        help="simulated seconds of the lockstep run (default 1)")
    parser.add_argument("--bus-only", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--bus-json", metavar="PATH", help=argparse.SUPPRESS)
    parser.set_defaults(func=_do_bench)
