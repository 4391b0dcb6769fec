"""The ECU's communication layer around the core, for every vehicle: frames in, frames out.

:class:`EcuApp` is what the ``abs-ecu`` process and the in-process runner both drive, whatever
the vehicle: the frames it takes and sends are the vehicle's wire map's
(:mod:`abs_dbc.vehicles`), and what differs beyond the names is the vehicle's channel set
(:mod:`abs_ecu.channel_sets`). It decodes every received frame with the DBC codec in raw mode
(``scaling=False``), so the core only ever sees the integers on the wire, and encodes the core's
outputs the same way. Per frame:

* **wheel speeds** (the ``wheel_speeds`` role) → one control tick → exactly one command (the
  ``command`` role) carrying the frame's E2E counter, whatever the frame's checks said: the plant
  matches replies by counter, and a faulty input is answered with the driver's demand, ABS
  passive. A frame too short to carry a counter is still a control tick (its length error
  counted, its tick supervised) but gets no command: a reply names the tick it answers, and such
  a frame names none (answering it with a guessed counter would be a command for a tick the ECU
  has not seen). Every status cycle (the first status message's cycle time over the tick) the
  tick also sends the status frames, after the command or before it as the channel set says
  (:attr:`~abs_ecu.channel_sets.ChannelSet.status_first`).
* the other supervised streams (pedal, inertial) → into the core (supervised there); no reply.
* anything else → ignored.

The command carries one torque per corner (the wire map's corner signals), in the signal's raw
unit: the core's 0.1 N·m truncated to it, so the command never exceeds the driver's demand.

With a valve control (``valves``, :class:`abs_ecu.valve_control.ValveControl`; ``abs-ecu
--actuator hydraulic``) each tick's command is preceded by the ``valve_command`` frame of the
same counter: the valve control's inlet and outlet on-times for the core's torques (the wire
map's two corner groups) and the pump. The torque command still goes out: it is the
controller's request, what a log and a replay compare.

:meth:`EcuApp.on_watchdog` is the node's wall-clock watchdog: no wheel-speed frame came for its
timeout. It returns the status frames, so a silent ECU still says on the bus that it is there
(and, once a stream was lost, that it is in FAULT).

No input can make the app raise: the codec reports bad frames through their status, the core
never raises on input, and every encoded value is within its DBC range by construction.

With a SecOC layer (``secoc``, :class:`abs_dbc.secoc_nodes.EcuSecOC`; ``abs-ecu --secoc on``)
every frame passes through it first: only an authentic wheel-speed frame reaches the handling
above (as the plain frame), and the replies leave through it (the command secured). The app and
the core are otherwise the same.
"""

from __future__ import annotations

from typing import Any

from abs_dbc import Codec, Frame, RxStatus, default_codec, e2e
from abs_dbc.secoc_nodes import EcuSecOC
from abs_dbc.vehicles import vehicle
from abs_ecu.channel_sets import channel_set
from abs_ecu.codes import RxCode
from abs_ecu.core import EcuCore
from abs_ecu.errors import EcuError
from abs_ecu.q15 import sat_range
from abs_ecu.snapshot import app_snapshot
from abs_ecu.valve_control import ValveCommand, ValveControl

_RX_CODES = {
    RxStatus.OK: RxCode.OK,
    RxStatus.CRC_ERROR: RxCode.CRC,
    RxStatus.WRONG_LENGTH: RxCode.LENGTH,
    RxStatus.OUT_OF_RANGE: RxCode.RANGE,
}


class EcuApp:
    """The ECU node's logic (see the module docstring).

    Parameters
    ----------
    core : EcuCore or None
        The firmware core (its ``vehicle`` names its channel set); a default quarter-car one
        (packaged calibration, ``flc-vzlc``) if None.
    codec : Codec or None
        The bench's codec by default.
    secoc : EcuSecOC or None
        The SecOC layer between the bus and the app (module docstring); None: none.
    valves : ValveControl or None
        The valve control whose command precedes each torque command (module docstring);
        None: torque commands only.

    Raises
    ------
    EcuError
        The calibration's T_max differs from the DBC's command torque range, or the tick does
        not divide the status cycle.
    """

    def __init__(self, core: EcuCore | None = None, codec: Codec | None = None,
                 secoc: EcuSecOC | None = None, valves: ValveControl | None = None) -> None:
        self.codec = c = codec or default_codec()
        self.secoc = secoc
        self.valves = valves
        self.core = core if core is not None else EcuCore()
        self.channel_set = channels = channel_set(self.core.vehicle)
        wire = vehicle(channels.vehicle).wire
        tick_us = self.core.tick_us
        # Raw views: the firmware only ever sees the integers on the wire.
        ws = wire.message("wheel_speeds")
        self._ws_rx = c.message(ws, scaling=False)
        self._ws_id = self._ws_rx.frame_id
        self._ws_corners = wire.signals(ws)
        #: Frame ID → (the stream's role, its raw codec).
        self._inputs: dict[int, tuple[str, Any]] = {}
        for role in channels.streams:
            if role != "wheel_speeds":
                rx = c.message(wire.message(role), scaling=False)
                self._inputs[rx.frame_id] = (role, rx)
        command = wire.message("command")
        self._cmd_tx = c.message(command, scaling=False)
        self._cmd_counter = self._cmd_tx.spec.counter_signal or f"{command}_Counter"
        self._cmd_corners = wire.signals(command)
        torque = self._cmd_tx.spec.signals[self._cmd_corners[0]]
        t_max = self.core.calibration.torque_max_dnm
        # Configuration time, outside the control path: the DBC's torque step in 0.1 N·m.
        self._dnm_per_raw = round(torque.scale * 10)
        self._torque_raw_max = torque.raw_maximum
        if torque.raw_maximum * self._dnm_per_raw != t_max:
            raise EcuError(
                f"Expected the calibration's torque_max_dnm to equal the DBC's "
                f"{self._cmd_corners[0]} maximum {torque.raw_maximum} (raw), but got {t_max}.")
        self._valve_tx: Any = None
        if valves is not None:
            valve = wire.message("valve_command")
            self._valve_tx = c.message(valve, scaling=False)
            self._valve_counter = self._valve_tx.spec.counter_signal or f"{valve}_Counter"
            self._valve_groups = wire.signal_groups(valve)
            on_max = self._valve_tx.spec.signals[self._valve_groups[0][0]].raw_maximum
            if valves.steps > on_max:
                raise EcuError(f"Expected a tick of at most {on_max} valve steps (the DBC's "
                               f"{self._valve_groups[0][0]}), but got {valves.steps}.")
            extra = [s for s in self._valve_tx.signal_names
                     if s not in (*self._valve_groups[0], *self._valve_groups[1],
                                  self._valve_counter, f"{valve}_CRC")]
            if len(extra) != 1:
                raise EcuError(f"Expected one pump signal in {valve} besides the valves, but "
                               f"got {extra}.")
            self._pump_signal = extra[0]
        status = [c.message(name, scaling=False) for name in wire.messages("status")]
        cycle_us = (status[0].spec.cycle_time_ms or 10) * 1000
        if cycle_us % tick_us:
            raise EcuError(
                f"Expected a control tick that divides the {cycle_us // 1000} ms "
                f"{status[0].name} cycle, but got {tick_us} µs.")
        #: Control ticks per status cycle.
        self.status_every = cycle_us // tick_us
        self._status = channels.status_encoder(status, tick_us)
        self._status_first = channels.status_first
        self.ticks = 0
        self.frames_ignored = 0

    # -- frames in -------------------------------------------------------------------------

    def on_frame(self, frame: Frame) -> list[Frame]:
        """Handle one received frame; returns the frames to send (possibly none)."""
        if self.secoc is not None:
            return self.secoc.around(frame, self._on_plain_frame)
        return self._on_plain_frame(frame)

    def _on_plain_frame(self, frame: Frame) -> list[Frame]:
        frame_id, data = frame
        if frame_id == self._ws_id:
            return self._on_wheel_speeds(data)
        stream = self._inputs.get(frame_id)
        if stream is None:
            self.frames_ignored += 1
            return []
        role, rx = stream
        status, counter, values = rx.decode(data)
        self.core.receive(role, self.channel_set.sample(
            role, _RX_CODES.get(status, RxCode.CRC), counter if counter is not None else -1,
            values, ()))
        return []

    def _on_wheel_speeds(self, data: bytes) -> list[Frame]:
        status, counter, values = self._ws_rx.decode(data)
        code = _RX_CODES.get(status, RxCode.CRC)
        if code is RxCode.OK and values is not None:
            corners = tuple(getattr(values, name) for name in self._ws_corners)
        else:
            corners = (0,) * len(self._ws_corners)
        outputs = self.core.step(self.channel_set.sample(
            "wheel_speeds", code, counter if counter is not None else -1, values, corners))
        # The reply's counter is the frame's nibble even when its CRC failed: the plant matches
        # commands to ticks by it, and a corrupt nibble simply makes the reply "late" there.
        if counter is None:
            counter = e2e.counter_of(data)
        reply = [] if counter is None else [self._command_frame(outputs, counter)]
        if self.valves is not None:
            # A channel under slip control follows its request; the others rest de-energised
            # (the driver's brake).
            valves = self.valves.step(self.channel_set.torques_dnm(outputs),
                                      outputs.active_mask, self.core.demands_dnm()[0])
            # The pressure model knows the torque each caliper applies better than the core's
            # actuator model of its commands (valve_control's module docstring).
            self.core.take_applied_torques(self.valves.applied_torques_dnm())
            if counter is not None:
                reply.insert(0, self._valve_frame(valves, counter))
        ticks = self.ticks
        self.ticks = ticks + 1
        if ticks % self.status_every:
            return reply
        if self._status_first:
            return [*self._status(outputs), *reply]
        return [*reply, *self._status(outputs)]

    def on_watchdog(self) -> list[Frame]:
        """The node's watchdog expired (no wheel-speed frame for its timeout): status frames."""
        frames = self._status(self.core.watchdog())
        return frames if self.secoc is None else self.secoc.idle(frames)

    def hello(self) -> list[Frame]:
        """Status frames for start-up, so a waiting plant sees the ECU on the bus."""
        frames = self._status(self.core.outputs)
        return frames if self.secoc is None else self.secoc.idle(frames)

    def snapshot(self) -> dict[str, int]:
        """Every state field as an int, named as the C firmware's (:mod:`abs_ecu.snapshot`)."""
        return app_snapshot(self)

    # -- frames out ------------------------------------------------------------------------

    def _command_frame(self, outputs: Any, counter: int) -> Frame:
        per_raw, top = self._dnm_per_raw, self._torque_raw_max
        channels = self.channel_set
        signals = {name: sat_range(torque // per_raw, 0, top) for name, torque in
                   zip(self._cmd_corners, channels.torques_dnm(outputs), strict=True)}
        return self._cmd_tx.frame(**{self._cmd_counter: counter},
                                  **channels.command_flags(outputs), **signals)

    def _valve_frame(self, valves: ValveCommand, counter: int) -> Frame:
        inlets, outlets = self._valve_groups
        signals = {**dict(zip(inlets, valves.inlet_on, strict=True)),
                   **dict(zip(outlets, valves.outlet_on, strict=True))}
        frame: Frame = self._valve_tx.frame(**{self._valve_counter: counter,
                                               self._pump_signal: valves.pump}, **signals)
        return frame

    def status_frames(self, outputs: Any) -> list[Frame]:
        """The status frames for the given outputs."""
        return self._status(outputs)
