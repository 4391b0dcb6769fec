"""The bench's Python ECU with one deliberate defect, for the conformance suite's tests.

``python broken_ecu.py DEFECT [abs-ecu options…]`` runs ``abs-ecu`` with DEFECT patched into the
firmware or the node, each the kind of mistake a firmware team makes and the conformance suite
must name:

* ``no-watchdog``: the node's watchdog never fires (a silent WheelSpeed stream is not a fault);
* ``counter-unchecked``: the WheelSpeed alive counter is never compared (stale data accepted);
* ``torque-above-demand``: every command 50 N·m more than the firmware computed;
* ``wrong-crc``: the command's E2E CRC off by one bit;
* ``late``: every command sent 20 ms after its WheelSpeed frame.
"""

from __future__ import annotations

import sys
import time
from typing import Any

from abs_dbc import Frame, default_codec
from abs_ecu import node
from abs_ecu.app import EcuApp
from abs_ecu.supervision import StreamMonitor

DEFECTS = ("no-watchdog", "counter-unchecked", "torque-above-demand", "wrong-crc", "late")
#: What torque-above-demand adds [0.1 N·m].
EXTRA_DNM = 500
#: How late ``late`` answers [s].
LATE_S = 0.02


def _patch(defect: str) -> list[str]:
    """Patch ``defect`` in; returns options to add to abs-ecu's."""
    if defect == "no-watchdog":
        return ["--watchdog-ms", "3600000"]
    if defect == "counter-unchecked":
        judge = StreamMonitor.counter

        def unchecked(self: StreamMonitor, counter: int) -> int | None:
            self.state.last_counter = -1  # no previous counter: nothing to compare
            return judge(self, counter)

        StreamMonitor.counter = unchecked  # type: ignore[method-assign]
        return []
    command_frame = EcuApp._command_frame
    if defect == "torque-above-demand":
        def more(self: EcuApp, outputs: Any, counter: int) -> Frame:
            frame = command_frame(self, outputs, counter)
            _status, _counter, values = self._cmd_tx.decode(frame.data)
            torque = min(values.TorqueRequest + EXTRA_DNM, self._torque_raw_max)
            return self._cmd_tx.frame(**{**values._asdict(), "TorqueRequest": torque})

        EcuApp._command_frame = more  # type: ignore[method-assign]
        return []
    if defect == "wrong-crc":
        def bad_crc(self: EcuApp, outputs: Any, counter: int) -> Frame:
            frame = command_frame(self, outputs, counter)
            return Frame(frame.arbitration_id, bytes([frame.data[0] ^ 0x01]) + frame.data[1:])

        EcuApp._command_frame = bad_crc  # type: ignore[method-assign]
        return []
    if defect == "late":
        send = node._send
        command_id = default_codec().frame_id("BrakeTorqueCmd")

        def late(io: Any, frames: Any, errors: list[int]) -> None:
            if any(frame.arbitration_id == command_id for frame in frames):
                time.sleep(LATE_S)
            send(io, frames, errors)

        node._send = late
        return []
    raise SystemExit(f"broken_ecu.py: error: Expected a defect among {', '.join(DEFECTS)}, but "
                     f"got {defect!r}")


if __name__ == "__main__":
    if len(sys.argv) < 2:
        raise SystemExit(f"usage: broken_ecu.py {{{'|'.join(DEFECTS)}}} [abs-ecu options…]")
    extra = _patch(sys.argv[1])
    sys.exit(node.main([*sys.argv[2:], *extra]))
