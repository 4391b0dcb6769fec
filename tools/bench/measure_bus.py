"""Bus figures: round-trip time between two processes over a CAN bus, and sandbox boot time.

A pinger sends a frame, an echo process in another OS process sends it back, and the pinger
times the round trip, many times; the report gives p50/p99/max in µs. That is the floor any
lockstep run over the bus pays per tick. Buses open through :func:`abs_dbc.bus.open_bus`
(python-can's conventions, large receive buffers) but frames are plain python-can messages, so
the figure excludes the codec; the bench can pass its own ``ping``/``echo`` to compare.

Run ``python -m abs_bench.bench.measure_bus``: where vcan0 is not up it reruns itself inside
``abs-bench sandbox`` and also reports the sandbox's boot time.
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass

import can

from abs_bench import sandbox
from abs_bench.errors import BenchError
from abs_dbc import default_codec
from abs_dbc.bus import open_bus
from abs_dbc.errors import AbsBenchError

# Identifiers outside the DBC's range, so a measurement never looks like bench traffic.
PING_ID = 0x7A0
PONG_ID = 0x7A1
STOP_ID = 0x7A2
_REPLY_TIMEOUT_S = 2.0


@dataclass(frozen=True)
class RoundTripStats:
    """Round-trip figures over ``count`` exchanges.

    Attributes
    ----------
    count : int
    p50_us, p99_us, max_us : float [µs]
    """

    count: int
    p50_us: float
    p99_us: float
    max_us: float

    def __str__(self) -> str:
        return (
            f"{self.count} round trips: p50 {self.p50_us:.0f} µs, p99 {self.p99_us:.0f} µs, "
            f"max {self.max_us:.0f} µs"
        )


def summarize(samples_s: Sequence[float]) -> RoundTripStats:
    """p50/p99/max of round-trip times given in seconds."""
    if len(samples_s) < 2:
        raise BenchError(f"Expected at least 2 round trips to summarize, but got {len(samples_s)}")
    cuts = statistics.quantiles(samples_s, n=100, method="inclusive")
    return RoundTripStats(
        count=len(samples_s), p50_us=cuts[49] * 1e6, p99_us=cuts[98] * 1e6,
        max_us=max(samples_s) * 1e6,
    )


def echo(bus: can.BusABC) -> int:
    """Send every ping back as a pong until a stop frame arrives; returns how many it echoed."""
    echoed = 0
    while True:
        msg = bus.recv(timeout=30.0)
        if msg is None or msg.arbitration_id == STOP_ID:
            return echoed
        if msg.arbitration_id == PING_ID:
            bus.send(can.Message(arbitration_id=PONG_ID, is_extended_id=False, data=msg.data))
            echoed += 1


def ping(bus: can.BusABC, count: int, warmup: int = 100) -> list[float]:
    """Time ``count`` ping → pong round trips [s] after ``warmup`` untimed ones."""
    samples: list[float] = []
    for seq in range(warmup + count):
        payload = seq.to_bytes(4, "little")
        start = time.perf_counter()
        bus.send(can.Message(arbitration_id=PING_ID, is_extended_id=False, data=payload))
        while True:
            reply = bus.recv(timeout=_REPLY_TIMEOUT_S)
            if reply is None:
                raise BenchError(f"no pong for ping {seq} within {_REPLY_TIMEOUT_S:g} s")
            if reply.arbitration_id == PONG_ID and bytes(reply.data) == payload:
                break
        if seq >= warmup:
            samples.append(time.perf_counter() - start)
    bus.send(can.Message(arbitration_id=STOP_ID, is_extended_id=False))
    return samples


def codec_echo(bus: can.BusABC) -> int:
    """The ECU's half of a lockstep tick through the codec: WheelSpeed in, BrakeTorqueCmd out.

    Each WheelSpeed frame is checked and decoded (raw, as the firmware does) and answered with
    an encoded, E2E-protected command carrying its counter; a stop frame ends it.
    """
    codec = default_codec()
    ws_id = codec.frame_id("WheelSpeed")
    cmd_id = codec.frame_id("BrakeTorqueCmd")
    echoed = 0
    while True:
        msg = bus.recv(timeout=30.0)
        if msg is None or msg.arbitration_id == STOP_ID:
            return echoed
        if msg.arbitration_id != ws_id:
            continue
        rx = codec.decode(ws_id, bytes(msg.data), scaling=False)
        if not rx.ok or rx.counter is None:
            continue
        payload = codec.encode(
            "BrakeTorqueCmd",
            {
                "BrakeTorqueCmd_Counter": rx.counter,
                "AbsActive": 1,
                "TorqueRequest": int(rx.signals["VehicleSpeed"]) % 40000,
            },
            scaling=False,
        )
        bus.send(can.Message(arbitration_id=cmd_id, is_extended_id=False, data=payload))
        echoed += 1


def codec_ping(bus: can.BusABC, count: int, warmup: int = 100) -> list[float]:
    """Time the plant's half: encode WheelSpeed, send, await and decode the matching command."""
    codec = default_codec()
    ws_id = codec.frame_id("WheelSpeed")
    cmd_id = codec.frame_id("BrakeTorqueCmd")
    samples: list[float] = []
    for seq in range(warmup + count):
        counter = seq % 16
        start = time.perf_counter()
        payload = codec.encode(
            "WheelSpeed",
            {
                "WheelSpeed_Counter": counter,
                "WheelAngularSpeed": 90.0 - seq * 1e-3,
                "VehicleSpeed": 30.0 - seq * 1e-4,
            },
        )
        bus.send(can.Message(arbitration_id=ws_id, is_extended_id=False, data=payload))
        while True:
            reply = bus.recv(timeout=_REPLY_TIMEOUT_S)
            if reply is None:
                raise BenchError(f"no command for tick {seq} within {_REPLY_TIMEOUT_S:g} s")
            if reply.arbitration_id != cmd_id:
                continue
            rx = codec.decode(cmd_id, bytes(reply.data))
            if rx.ok and rx.counter == counter:
                break
        if seq >= warmup:
            samples.append(time.perf_counter() - start)
    bus.send(can.Message(arbitration_id=STOP_ID, is_extended_id=False))
    return samples


def measure_round_trip(
    count: int = 2000,
    warmup: int = 100,
    interface: str | None = None,
    channel: str | None = None,
    *,
    through_codec: bool = False,
) -> RoundTripStats:
    """Ping-pong between this process and an echo process started here (both open the bus).

    With ``through_codec`` both ends encode, E2E-protect, check and decode the bench's own
    WheelSpeed and BrakeTorqueCmd frames, as a lockstep tick does.
    """
    bus_args = [*(["--interface", interface] if interface else [])]
    bus_args += ["--channel", channel] if channel else []
    bus_args += ["--codec"] if through_codec else []
    echo_proc = subprocess.Popen(
        [sys.executable, "-m", "abs_bench.bench.measure_bus", "--echo", *bus_args],
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert echo_proc.stdout is not None
        if echo_proc.stdout.readline().strip() != "ready":
            raise BenchError("the echo process did not start (see its error above)")
        with open_bus(interface, channel) as bus:
            samples = (codec_ping if through_codec else ping)(bus, count, warmup)
        echo_proc.wait(timeout=30)
    finally:
        if echo_proc.poll() is None:
            echo_proc.kill()
            echo_proc.wait()
    return summarize(samples)


def measure_boot(boots: int = 5) -> list[float]:
    """Boot the sandbox ``boots`` times with a no-op command; each time to vcan0 up [s]."""
    kernel = sandbox.provision()
    return [sandbox.run(["true"], kernel=kernel).boot_s for _ in range(boots)]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m abs_bench.bench.measure_bus", description=__doc__.split("\n\n", 1)[0]
    )
    parser.add_argument("--count", type=int, default=2000, help="timed round trips")
    parser.add_argument("--warmup", type=int, default=100, help="untimed round trips first")
    parser.add_argument("--boots", type=int, default=5, help="sandbox boots to time")
    parser.add_argument("--interface", default=None, help="python-can interface")
    parser.add_argument("--channel", default=None, help="python-can channel")
    parser.add_argument("--echo", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--codec", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    try:
        if args.echo:
            with open_bus(args.interface, args.channel) as bus:
                print("ready", flush=True)
                (codec_echo if args.codec else echo)(bus)
            return 0
        if args.count < 2 or args.warmup < 0 or args.boots < 0:
            raise BenchError("expected --count >= 2, --warmup >= 0 and --boots >= 0")
        socketcan = args.interface in (None, "socketcan")
        if socketcan and not sandbox.inside_sandbox() and not sandbox.vcan_available(
            args.channel or "vcan0"
        ):
            boots = measure_boot(args.boots) if args.boots else []
            if boots:
                print(
                    f"sandbox boot to vcan0 up, {len(boots)} boots: median "
                    f"{statistics.median(boots):.3f} s, min {min(boots):.3f} s, "
                    f"max {max(boots):.3f} s"
                )
            inner = [sys.executable, "-m", "abs_bench.bench.measure_bus", "--boots", "0",
                     "--count", str(args.count), "--warmup", str(args.warmup)]
            inner += ["--channel", args.channel] if args.channel else []
            result = sandbox.run(inner)
            print(f"(inside the sandbox; its boot took {result.boot_s:.3f} s)")
            return result.returncode
        where = "inside the UML sandbox" if sandbox.inside_sandbox() else "on this host"
        plain = measure_round_trip(args.count, args.warmup, args.interface, args.channel)
        print(f"plain python-can ping-pong between two processes {where}: {plain}")
        coded = measure_round_trip(
            args.count, args.warmup, args.interface, args.channel, through_codec=True
        )
        print(f"through the codec (WheelSpeed -> BrakeTorqueCmd, E2E) {where}: {coded}")
        print(f"codec / plain, p50: {coded.p50_us / plain.p50_us:.2f}x")
        return 0
    except (AbsBenchError, OSError, can.CanError) as err:
        print(f"measure_bus: error: {err}", file=sys.stderr)
        return 2

if __name__ == "__main__":
    sys.exit(main())
