"""What SecOC costs (printed, not a timed test): per frame, per in-process tick, per bus tick.

Run ``python -m abs_bench.bench.secoc`` (add ``--bus socketcan:vcan0`` inside ``abs-bench
sandbox -- …`` or where vcan0 is up, for the lockstep tick over the bus). With a throw-away key
it measures, on this machine:

* **per frame**: each of the four SecOC operations of a control tick through the nodes' layers
  (:mod:`abs_dbc.secoc_nodes`) — the plant securing WheelSpeed, the ECU verifying it, the ECU
  securing its command, the plant verifying that — per call over many calls
  (:func:`per_frame_us`), and the CMAC alone, with its keyed context copied (what the layers
  do) and built afresh;
* **in-process**: wall time per tick of the same run with SecOC off and on, best of
  ``--repeat`` with the two alternating, and the difference;
* **over a bus** (``--bus``): the same for a lockstep run of ``abs-ecu`` and ``abs-plant``.

The figures depend on the machine and its load; nothing here is asserted.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from abs_bench.errors import BenchError
from abs_bench.runs.buses import BusSpec, parse_bus
from abs_bench.runs.controllers import ecu_spec
from abs_bench.runs.orchestrate import run_inprocess_logged, run_over_bus
from abs_bench.scratch import scratch_directory
from abs_dbc import default_codec
from abs_dbc.errors import BusOpenError
from abs_dbc.secoc import Authenticator, cmac_aes128
from abs_dbc.secoc_keys import generate_key, load_key
from abs_dbc.secoc_nodes import EcuSecOC, PlantSecOC
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario

#: Calls timed between two clock reads.
_CHUNK = 128


def per_frame_us(ticks: int = 20000) -> dict[str, float]:
    """µs per call of each SecOC operation of a tick, each timed over ``ticks`` calls in a row.

    Timed in bulk, :data:`_CHUNK` calls between two clock reads: inside the UML sandbox a
    clock read is a system call of several µs, more than an operation costs. Chunk by chunk, in
    tick order: the plant secures each tick's WheelSpeed, the ECU verifies them in turn and
    secures each tick's command at that tick's freshness (as its verification left it), and
    the plant verifies those (a chunk stays within the 256 ticks its freshness bits reach).
    """
    codec = default_codec()
    key = bytes(range(16))
    plant = PlantSecOC(key)
    ecu = EcuSecOC(key)
    for frame in ecu.idle([]):  # the synchronisation, as at a start
        plant.receive(frame)
    for frame in plant.take_pending():
        ecu.receive(frame)
    ws = codec.message("WheelSpeed", scaling=False)
    cmd = codec.message("BrakeTorqueCmd", scaling=False)
    plain_ws = [[ws.frame(WheelSpeed_Counter=k % 16, WheelAngularSpeed=93750 - k,
                          VehicleSpeed=30000 - k)] for k in range(ticks)]
    plain_cmd = [[cmd.frame(BrakeTorqueCmd_Counter=k % 16, AbsActive=1, TorqueRequest=k % 40000)]
                 for k in range(ticks)]
    clock = time.perf_counter
    names = ("plant secures WheelSpeed", "ECU verifies WheelSpeed", "ECU secures BrakeTorqueCmd",
             "plant verifies BrakeTorqueCmd")
    result = dict.fromkeys(names, 0.0)
    first = 1  # a session's first freshness value
    for chunk in range(0, ticks, _CHUNK):
        ticks_in_chunk = range(chunk, min(chunk + _CHUNK, ticks))
        start = clock()
        secured_ws = [plant.outgoing(plain_ws[k])[0] for k in ticks_in_chunk]
        result[names[0]] += clock() - start
        start = clock()
        for frame in secured_ws:
            ecu.receive(frame)
        result[names[1]] += clock() - start
        start = clock()
        secured_cmd = []
        for k in ticks_in_chunk:
            ecu.freshness = first + k  # as verifying tick k's WheelSpeed left it
            secured_cmd.append(ecu.outgoing(plain_cmd[k])[0])
        result[names[2]] += clock() - start
        start = clock()
        for frame in secured_cmd:
            plant.receive(frame)
        result[names[3]] += clock() - start
    if plant.counters.commands_authentic != ticks or ecu.counters.verified != ticks:
        raise BenchError("Expected every frame of the measurement to verify, but some did not.")
    message = bytes(15)
    authenticator = Authenticator(key)
    start = clock()
    for _ in range(ticks):
        authenticator.mac(message)
    result["CMAC, keyed context copied"] = clock() - start
    start = clock()
    for _ in range(ticks):
        cmac_aes128(key, message)
    result["CMAC, context built afresh"] = clock() - start
    return {name: total / ticks * 1e6 for name, total in result.items()}


def _compare(run: Callable[[bool], tuple[float, int]], repeat: int) -> tuple[float, float]:
    """Best µs per tick with SecOC off and on, the two alternating (load drifts alike)."""
    best = {False: float("inf"), True: float("inf")}
    for _ in range(repeat):
        for on in (False, True):
            wall_s, ticks = run(on)
            best[on] = min(best[on], wall_s / ticks * 1e6)
    return best[False], best[True]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m abs_bench.bench.secoc",
                                     description=__doc__.split("\n\n", 1)[0] if __doc__ else None)
    parser.add_argument("--ticks", type=int, default=20000,
                        help="ticks of the per-frame measurement (default 20000)")
    parser.add_argument("--repeat", type=int, default=3, help="runs per case (default 3)")
    parser.add_argument("--end-time", type=float, default=1.0, metavar="S",
                        help="simulated time of each run [s] (default 1)")
    parser.add_argument("--bus", default=None, metavar="BUS",
                        help="also a lockstep run over <interface>:<channel>, e.g. "
                             "socketcan:vcan0")
    args = parser.parse_args(argv)
    try:
        bus = None if args.bus is None else parse_bus(args.bus)
        if bus is not None and not isinstance(bus, BusSpec):
            raise BenchError(f"Expected --bus <interface>:<channel>, but got {args.bus!r}.")
        if args.ticks < 1 or args.repeat < 1 or not args.end_time > 0:
            raise BenchError("Expected --ticks and --repeat >= 1 and --end-time > 0.")
        print(f"SecOC per frame (µs per call, {args.ticks} calls in a row):")
        for name, us in per_frame_us(args.ticks).items():
            print(f"  {name:<32} {us:7.2f}")
        scenario = Scenario(end_time_s=args.end_time, road=SurfaceProfile.uniform("snow"))
        # A throw-away key: the measurement needs none of the user's.
        with scratch_directory("abs-secoc-bench-") as folder:
            key_file = Path(folder) / "bench.key"
            generate_key(key_file)
            load_key(key_file)
            plain, secured = ecu_spec("flc-vzlc"), ecu_spec("flc-vzlc", secoc_key=key_file)
            assert plain is not None and secured is not None

            def inprocess(on: bool) -> tuple[float, int]:
                outcome = run_inprocess_logged(scenario, secured if on else plain,
                                               Path(folder) / "run.log",
                                               secoc_key=key_file if on else None)
                return outcome.wall_s, int(outcome.summary["ticks"])

            off_us, on_us = _compare(inprocess, args.repeat)
            print(f"in-process run, µs per tick (best of {args.repeat}, {scenario.end_tick} "
                  f"ticks, bus log written): off {off_us:.1f}, on {on_us:.1f}, "
                  f"SecOC +{on_us - off_us:.1f}")
            if bus is not None:
                def over_bus(on: bool) -> tuple[float, int]:
                    out = Path(folder) / ("on" if on else "off")
                    outcome = run_over_bus(scenario, secured if on else plain, bus, out,
                                           out / "bus.log", secoc_key=key_file if on else None)
                    summary = outcome.summary
                    return float(summary["lockstep_wall_s"]), int(summary["lockstep_ticks"])

                off_us, on_us = _compare(over_bus, args.repeat)
                print(f"lockstep over {bus}, µs per tick (best of {args.repeat}): off "
                      f"{off_us:.1f}, on {on_us:.1f}, SecOC +{on_us - off_us:.1f}")
    except (BenchError, BusOpenError) as err:
        print(f"{parser.prog}: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
