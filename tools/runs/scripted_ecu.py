"""A stand-in ECU that answers each wheel-speed frame with a scripted torque, for physics checks.

It plays the ECU's part of the protocol and nothing else, for any vehicle (its wire map,
:mod:`abs_dbc.vehicles`): one command per wheel-speed frame, carrying that frame's E2E counter,
with the torque a breakpoint profile gives at the answered tick's time (tick index × control
tick) on every corner. It runs in-process (:class:`ScriptedTorqueEcu`) or as its own process on
a bus (``python -m abs_bench.runs.scripted_ecu``), so a plant process can be driven in lockstep
without the firmware and compared with the in-process run.
"""

from __future__ import annotations

import argparse
import signal
import sys
from collections.abc import Sequence
from types import FrameType

from abs_dbc import Frame, RxStatus, default_codec
from abs_dbc.bus import add_bus_arguments, open_bus_from_args
from abs_dbc.vehicles import DEFAULT_VEHICLE, VEHICLES
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_plant.driver import PedalProfile


class ScriptedTorqueEcu:
    """Answers wheel-speed frames with ``profile.demand_nm(tick · tick_s)`` on every corner.

    Parameters
    ----------
    profile : PedalProfile
        Torque breakpoints over time (the driver-profile format: ``torque_nm@time_s``).
    tick_s : float > 0 [s]
        Control tick, to turn the count of answered frames into time.
    vehicle : str, optional
        Whose frames (:data:`abs_dbc.vehicles.VEHICLES`); the default vehicle's by default.
    """

    def __init__(self, profile: PedalProfile, tick_s: float,
                 vehicle: str = DEFAULT_VEHICLE) -> None:
        self.codec = default_codec()
        self.profile = profile
        self.tick_s = tick_s
        self.ticks = 0
        wire = vehicle_description(vehicle).wire
        self._ws_id = self.codec.frame_id(wire.tick_message())
        command = wire.message("command")
        self._cmd_tx = self.codec.message(command)
        self._corners = set(wire.signals(command))
        self._status = wire.messages("status")[0]

    def hello(self) -> Frame:
        """A status frame of all zeros (STANDBY), so a waiting plant knows someone is there."""
        spec = self.codec.spec(self._status)
        zero = {name: 0 for name in spec.payload_signals}
        return Frame(spec.frame_id, self.codec.encode(spec.name, zero, scaling=False))

    def on_frame(self, frame: Frame) -> list[Frame]:
        if frame.arbitration_id != self._ws_id:
            return []
        rx = self.codec.decode(frame.arbitration_id, frame.data)
        if rx.status is not RxStatus.OK or rx.counter is None:
            return []
        torque = self.profile.demand_nm(self.ticks * self.tick_s)
        self.ticks += 1
        tx = self._cmd_tx
        values = {name: (torque if name in self._corners else 0) for name in tx.signal_names}
        values[str(tx.spec.counter_signal)] = rx.counter
        return [tx.frame(**values)]


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m abs_bench.runs.scripted_ecu",
        description="Answer WheelSpeed frames with a scripted brake torque.",
    )
    parser.add_argument(
        "--torque-profile", required=True, metavar="PROFILE", help="torque_nm@time_s, …"
    )
    parser.add_argument("--tick-ms", type=float, default=1.0, help="control tick [ms] (1)")
    parser.add_argument("--frames", type=int, help="exit after answering this many frames")
    parser.add_argument("--vehicle", choices=tuple(VEHICLES), default=DEFAULT_VEHICLE,
                        help="whose frames to answer (default: %(default)s)")
    add_bus_arguments(parser)
    args = parser.parse_args(argv)
    try:
        ecu = ScriptedTorqueEcu(PedalProfile.parse(args.torque_profile), args.tick_ms / 1000.0,
                                args.vehicle)
    except ValueError as err:
        parser.error(str(err))
    stopping = []

    def stop(_signum: int, _frame: FrameType | None) -> None:
        stopping.append(True)

    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    with open_bus_from_args(args) as bus:
        bus.send(ecu.hello().to_message())
        print("ready", flush=True)  # for a caller that must know it is on the bus
        while not stopping and (args.frames is None or ecu.ticks < args.frames):
            message = bus.recv(timeout=0.1)
            if message is None:
                if ecu.ticks == 0:
                    # Until the plant starts, keep saying hello: it may open the bus after us.
                    bus.send(ecu.hello().to_message())
                continue
            for reply in ecu.on_frame(Frame.from_message(message)):
                bus.send(reply.to_message())
    return 0


if __name__ == "__main__":
    sys.exit(main())
