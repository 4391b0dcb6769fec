"""The fault model of the plant-ECU link: what each frame becomes on its way, tick by tick.

:class:`FaultModel` takes the frames each node sends, in the order it sends them, and says
what reaches the other side: nothing (dropped), the frame, a changed frame, several frames
(duplicated, babbled), or a frame held back for a later tick. It is a pure function of the
frame sequence, the specs (:mod:`abs_link.fault_spec`) and their seeds — no clock, no I/O —
so the same model gives the same run wherever the frames flow:

* in-process, :class:`FaultyLink` puts it in front of the ECU application (an
  :class:`~abs_link.transports.EcuLike` for the direct transport);
* over a bus, the bench's gateway process (``abs_bench.faults.gateway``) runs it between the
  plant's interface and the ECU's, and the kernel's CAN gateway and netem do the faults they
  can (``abs_bench.faults.kernel``) with the same outcome, frame by frame.

Time is counted in control ticks from the frames themselves: tick k begins with the plant's
first frame of tick k. Which frames those are comes from the vehicle's wire map
(:mod:`abs_dbc.vehicles`), so the model serves any vehicle's link: the plant sends its pedal
(and inertial) frames before the wheel speeds of the same tick and its truth frames after them
(:meth:`abs_plant.app.PlantApp.tick_frames`). The ECU's frames are dated by what they carry, not
by when they arrive: a command belongs to the latest tick whose wheel speeds had its counter,
and the ECU's other frames to the tick of its last command (it sends them after that
command). So the two directions can interleave in any order at a gateway process without
changing what the model does. Held frames (``delay``) and
babble go out at the start of their tick, before that tick's first frame. Before the plant's
first frame the run has not begun and nothing is faulted (the ECU's start-up frames reach a
plant that waits for them).

With SecOC on (``--secoc on``), the wheel speeds and the command travel inside their secured
frames (``WheelSpeedSecured``, ``BrakeTorqueCmdSecured``; the four-wheel car's
``WheelSpeeds4WSecured``, ``BrakeTorqueCmd4WSecured``; each carries the plain PDU unchanged in
its first bytes): a fault on the plain message hits the secured frame that carries it, the
ticks are dated from the secured frames alike, and ``crc=fixed`` recomputes the E2E CRC of the
carried PDU only — the MAC it cannot forge, so such a frame is rejected by the receiver's
SecOC layer. A babbled ``spoof`` is a plain frame, which a SecOC receiver rejects unheard.

Each fault has its own :class:`~abs_link.netem_random.NetemRandom`, drawn once per frame it
looks at (inside its window), so a fault with a rate decides exactly as a netem qdisc with the
same seed would, and faults do not disturb each other's patterns. Faults apply in the order
given; a frame one fault removed is not seen by the next.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any, Protocol

from abs_dbc import Codec, Frame, default_codec, e2e
from abs_dbc.secoc import secured_message_names, secured_pdu_spec
from abs_dbc.vehicles import DEFAULT_VEHICLE
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_link.fault_spec import FaultSpec
from abs_link.netem_random import NetemRandom, probability_u32

PLANT = "PLANT"
ECU = "ECU"
#: The roles of the messages the plant sends before the wheel-speed frame of the same tick.
SENT_BEFORE_WHEEL_SPEED = ("pedal", "inertial")

#: (receiving node, frame).
Delivery = tuple[str, Frame]


def carrier_ids(codec: Codec) -> dict[int, int]:
    """The identifier of the secured frame that carries each plain message's identifier."""
    carriers: dict[int, int] = {}
    for name in secured_message_names(codec):  # every vehicle's (SecOCAuthenticPdu)
        secured = secured_pdu_spec(codec, name)
        carriers[secured.authentic_id] = secured.frame_id
    return carriers


def ticks_of(time_s: float, tick_s: float) -> int:
    """A time as whole control ticks, rounded up (a window edge or a delay)."""
    return max(0, math.ceil(time_s / tick_s - 1e-9))


def unanswerable_windows(specs: Iterable[FaultSpec], tick_s: float
                         ) -> list[tuple[int, int | None]]:
    """The [from, to) tick windows (``to`` None: to the end of the run) in which the link lets
    no answer to a tick through: a ``silence`` of the plant (the ECU never sees the tick) or of
    the ECU (its answer is lost), and a ``down`` of the ECU's segment (neither way). They are
    dated as the model dates its windows, so a tick in one is unanswered whatever the wall
    clock does; the lockstep plant need not wait out its reply timeout for it
    (:class:`abs_link.ticks.Lockstep`)."""
    return [(ticks_of(spec.from_s, tick_s),
             None if spec.to_s is None else ticks_of(spec.to_s, tick_s))
            for spec in specs
            if spec.kind == "down" or (spec.kind == "silence" and spec.target in (PLANT, ECU))]


@dataclass
class FaultCounts:
    """What one fault did over a run.

    Attributes
    ----------
    seen : int
        Frames the fault looked at (matching, inside its window).
    hit : int
        Frames it changed, removed, held, repeated or added.
    first_hit_tick : int or None
        The tick of its first hit.
    """

    seen: int = 0
    hit: int = 0
    first_hit_tick: int | None = None

    def record_hit(self, tick: int, frames: int = 1) -> None:
        self.hit += frames
        if self.first_hit_tick is None:
            self.first_hit_tick = tick


class _Fault:
    """One spec at work: window, generator, counts; subclasses say what a hit does."""

    def __init__(self, spec: FaultSpec, tick_s: float, codec: Codec) -> None:
        self.spec = spec
        self.rng = NetemRandom(spec.seed)
        self.probability = probability_u32(spec.rate)
        self.from_tick = ticks_of(spec.from_s, tick_s)
        self.to_tick = None if spec.to_s is None else ticks_of(spec.to_s, tick_s)
        self.counts = FaultCounts()
        self.codec = codec
        self.frame_id: int | None = None
        #: The identifiers this fault hits: the message's, and its SecOC carrier's.
        self.frame_ids: frozenset[int] = frozenset()
        self.sender: str | None = None
        self.data_ids: bytes | None = None
        #: The E2E-protected PDU's length [bytes] (the first bytes of a secured carrier).
        self.pdu_length = 8
        if spec.babble_id is not None:
            self.frame_id = spec.babble_id
            self.frame_ids = frozenset({spec.babble_id})
        elif spec.target in codec.message_names:
            message = codec.spec(str(spec.target))
            self.frame_id = message.frame_id
            carrier = carrier_ids(codec).get(message.frame_id)
            self.frame_ids = frozenset({message.frame_id} if carrier is None
                                       else {message.frame_id, carrier})
            self.sender = message.senders[0] if message.senders else None
            self.pdu_length = message.length
            if message.e2e_data_ids is not None:
                self.data_ids = e2e.data_id_list(message.e2e_data_ids)

    def in_window(self, tick: int) -> bool:
        return tick >= self.from_tick and (self.to_tick is None or tick < self.to_tick)

    def matches(self, sender: str, frame_id: int) -> bool:
        return frame_id in self.frame_ids and sender == self.sender

    def observe(self, frame: Frame, tick: int) -> None:
        """Every matching frame, in the window or not, before any fault has touched it."""

    def apply(self, frame: Frame, tick: int) -> list[Frame]:
        """What becomes of one frame inside the window."""
        return [frame]

    def at_tick_start(self, tick: int, ws_counter: int) -> list[Frame]:
        """Frames this fault sends at the start of ``tick`` (toward the frames' receiver);
        ``ws_counter`` is the counter this tick's WheelSpeed carries."""
        return []

    def hits(self) -> bool:
        """One draw: whether this frame is hit."""
        self.counts.seen += 1
        return self.rng.event(self.probability)

    def fix_crc(self, data: bytearray) -> None:
        """A valid E2E CRC again, over the message's PDU (a secured frame's MAC stays)."""
        if self.data_ids is not None and len(data) >= 2:
            pdu = data[: self.pdu_length]
            e2e.protect(pdu, self.data_ids)
            data[: len(pdu)] = pdu


class _Drop(_Fault):
    def apply(self, frame: Frame, tick: int) -> list[Frame]:
        if self.hits():
            self.counts.record_hit(tick)
            return []
        return [frame]


class _Duplicate(_Fault):
    def apply(self, frame: Frame, tick: int) -> list[Frame]:
        if self.hits():
            self.counts.record_hit(tick)
            return [frame, frame]
        return [frame]


class _Corrupt(_Fault):
    def apply(self, frame: Frame, tick: int) -> list[Frame]:
        if not self.hits():
            return [frame]
        data = bytearray(frame.data)
        spec = self.spec
        if spec.xor is not None:
            for i, mask in enumerate(spec.xor[: len(data)]):
                data[i] ^= mask
        elif data:
            flips: set[int] = set()
            n_bits = 8 * len(data)
            while len(flips) < min(spec.bits, n_bits):
                flips.add(self.rng.below(n_bits))
            for bit in sorted(flips):
                data[bit // 8] ^= 1 << (bit % 8)
        if spec.crc == "fixed":
            self.fix_crc(data)
        self.counts.record_hit(tick)
        return [Frame(frame.arbitration_id, bytes(data))]


class _Delay(_Fault):
    def __init__(self, spec: FaultSpec, tick_s: float, codec: Codec) -> None:
        super().__init__(spec, tick_s, codec)
        self.by_ticks = max(1, ticks_of(spec.by_s, tick_s))
        self.held: deque[tuple[int, Frame]] = deque()

    def apply(self, frame: Frame, tick: int) -> list[Frame]:
        if not self.hits():
            return [frame]
        self.counts.record_hit(tick)
        self.held.append((tick + self.by_ticks, frame))
        return []

    def at_tick_start(self, tick: int, ws_counter: int) -> list[Frame]:
        released = []
        while self.held and self.held[0][0] <= tick:
            released.append(self.held.popleft()[1])
        return released


class _Replay(_Fault):
    def __init__(self, spec: FaultSpec, tick_s: float, codec: Codec) -> None:
        super().__init__(spec, tick_s, codec)
        self.age_ticks = max(1, ticks_of(spec.age_s, tick_s))
        self.history: deque[tuple[int, Frame]] = deque()

    def observe(self, frame: Frame, tick: int) -> None:
        self.history.append((tick, frame))
        # Keep the newest frame at least age_ticks old, and everything younger.
        while len(self.history) > 1 and self.history[1][0] <= tick - self.age_ticks:
            self.history.popleft()

    def apply(self, frame: Frame, tick: int) -> list[Frame]:
        old_tick, old = self.history[0]
        if old_tick > tick - self.age_ticks or not self.hits():
            return [frame]
        self.counts.record_hit(tick)
        return [old] if self.spec.mode == "replace" else [frame, old]


class _Freeze(_Fault):
    def __init__(self, spec: FaultSpec, tick_s: float, codec: Codec) -> None:
        super().__init__(spec, tick_s, codec)
        self.frozen: Frame | None = None

    def apply(self, frame: Frame, tick: int) -> list[Frame]:
        self.counts.seen += 1
        if self.frozen is None:
            self.frozen = frame  # the value it sticks at
            return [frame]
        self.counts.record_hit(tick)
        if self.spec.hold == "frame" or self.data_ids is None or len(frame.data) < 2:
            return [self.frozen]
        data = bytearray(self.frozen.data)
        counter = e2e.counter_of(frame.data)
        assert counter is not None
        data[1] = (data[1] & ~e2e.COUNTER_MASK & 0xFF) | counter
        self.fix_crc(data)
        return [Frame(frame.arbitration_id, bytes(data))]


class _Babble(_Fault):
    def __init__(self, spec: FaultSpec, tick_s: float, codec: Codec) -> None:
        super().__init__(spec, tick_s, codec)
        self.last: Frame | None = None
        self.length = 8
        self.raw: Any = None
        if spec.babble_id is None and spec.target is not None:
            self.length = codec.spec(spec.target).length
            self.raw = codec.message(spec.target, scaling=False)

    def matches(self, sender: str, frame_id: int) -> bool:
        return frame_id in self.frame_ids

    def observe(self, frame: Frame, tick: int) -> None:
        self.last = frame

    def apply(self, frame: Frame, tick: int) -> list[Frame]:
        return [frame]

    def _spoof(self, ws_counter: int) -> Frame:
        """A forged frame with valid E2E and the counter its receiver accepts next: an ECU
        message answers this tick's WheelSpeed (its counter); a plant message counts on from
        the plant's last one. Both come from the plant's own frames, so the counter does not
        depend on when the ECU's frames reach the link."""
        message = self.raw.spec
        if self.sender == ECU:
            counter = ws_counter
        else:
            last = None if self.last is None else e2e.counter_of(self.last.data)
            counter = 0 if last is None else e2e.next_counter(last)
        values: dict[str, int] = {}
        for name in self.raw.signal_names:
            signal = message.signals[name]
            if name == message.counter_signal:
                values[name] = counter
            else:
                span = signal.raw_maximum - signal.raw_minimum + 1
                values[name] = signal.raw_minimum + self.rng.below(min(span, 1 << 32))
        return Frame(self.raw.frame_id, self.raw.pack(**values))

    def at_tick_start(self, tick: int, ws_counter: int) -> list[Frame]:
        if not self.in_window(tick):
            return []
        assert self.frame_id is not None
        frames: list[Frame] = []
        for _ in range(self.spec.count):
            if self.spec.data == "copy":
                if self.last is None:
                    break
                frames.append(self.last)
            elif self.spec.data == "spoof":
                frames.append(self._spoof(ws_counter))
            else:
                payload = bytes(self.rng.below(256) for _ in range(self.length))
                frames.append(Frame(self.frame_id, payload))
        if frames:
            self.counts.record_hit(tick, len(frames))
        return frames


class _Silence(_Fault):
    def matches(self, sender: str, frame_id: int) -> bool:
        return sender == self.spec.target

    def apply(self, frame: Frame, tick: int) -> list[Frame]:
        self.counts.seen += 1
        self.counts.record_hit(tick)
        return []


class _Down(_Silence):
    def matches(self, sender: str, frame_id: int) -> bool:
        return True


_KINDS: dict[str, type[_Fault]] = {
    "drop": _Drop, "duplicate": _Duplicate, "corrupt": _Corrupt, "delay": _Delay,
    "replay": _Replay, "freeze": _Freeze, "babble": _Babble, "silence": _Silence,
    "down": _Down,
}


class FaultModel:
    """The link with its faults (module docstring).

    Parameters
    ----------
    specs : iterable of FaultSpec
    tick_s : float > 0 [s]
        The control tick, to turn the specs' times into ticks.
    codec : Codec, optional
    vehicle : str, optional
        The vehicle whose link it is (:mod:`abs_dbc.vehicles`): its wire map says which frame
        begins a tick (``wheel_speeds``), which answers one (``command``) and which go before
        the wheel speeds (:data:`SENT_BEFORE_WHEEL_SPEED`). The default vehicle's by default.

    Attributes
    ----------
    tick_ids : frozenset of int
        The identifiers of the frame that begins a tick (plain and SecOC-secured).
    tick : int
        The tick of the plant's last frame (-1 before any).
    sent : dict of str -> int
        Frames each node sent into the link.
    delivered : dict of str -> int
        Frames the link delivered to each node.
    """

    def __init__(self, specs: Iterable[FaultSpec], tick_s: float,
                 codec: Codec | None = None, vehicle: str = DEFAULT_VEHICLE) -> None:
        c = codec or default_codec()
        wire = vehicle_description(vehicle).wire
        self.specs = tuple(specs)
        self.tick_s = tick_s
        self._faults = [_KINDS[spec.kind](spec, tick_s, c) for spec in self.specs]
        carriers = carrier_ids(c)
        ws_id, cmd_id = c.frame_id(wire.tick_message()), c.frame_id(wire.message("command"))
        self.tick_ids = self._ws_ids = frozenset({ws_id, carriers.get(ws_id, ws_id)})
        self._cmd_ids = frozenset({cmd_id, carriers.get(cmd_id, cmd_id)})
        self._tick_of_ws_counter: dict[int, int] = {}
        self._ecu_tick = 0
        self._before_ws = c.frame_ids(name for role in SENT_BEFORE_WHEEL_SPEED
                                      for name in wire.messages(role))
        self._receiver_of_id = {c.frame_id(name): ECU if PLANT in c.spec(name).senders else PLANT
                                for name in c.message_names}
        self._ws_seen = 0
        self._last_ws_counter = e2e.COUNTER_MASK  # the plant's first WheelSpeed counts 0
        self._started = -1
        self.tick = -1
        self.sent = {PLANT: 0, ECU: 0}
        self.delivered = {PLANT: 0, ECU: 0}

    # -- results ---------------------------------------------------------------------------

    def counts(self) -> list[FaultCounts]:
        """Each fault's counts, in the order of the specs."""
        return [fault.counts for fault in self._faults]

    @property
    def first_hit_tick(self) -> int | None:
        """The tick of the first frame any fault hit (None if none did)."""
        ticks = [f.counts.first_hit_tick for f in self._faults
                 if f.counts.first_hit_tick is not None]
        return min(ticks) if ticks else None

    def down_windows(self) -> list[tuple[int, int | None]]:
        """The ``down`` faults' windows as [from, to) ticks (the bus gateway acts on them)."""
        return [(f.from_tick, f.to_tick) for f in self._faults if f.spec.kind == "down"]

    def segment_down(self, tick: int) -> bool:
        """Whether the ECU's bus segment is down at ``tick``."""
        return any(f.in_window(tick) for f in self._faults if f.spec.kind == "down")

    def summary(self) -> list[dict[str, Any]]:
        """Per fault: the spec and what it did (for ``summary.json``)."""
        return [{"fault": f.spec.text, "seen": f.counts.seen, "hit": f.counts.hit,
                 "first_hit_s": None if f.counts.first_hit_tick is None
                 else round(f.counts.first_hit_tick * self.tick_s, 9)}
                for f in self._faults]

    # -- frames ----------------------------------------------------------------------------

    def _tick_of(self, sender: str, frame: Frame) -> int:
        frame_id = frame.arbitration_id
        if sender != PLANT:
            if frame_id in self._cmd_ids:
                counter = e2e.counter_of(frame.data)
                if counter is not None:
                    self._ecu_tick = self._tick_of_ws_counter.get(counter, self._ecu_tick)
            return self._ecu_tick
        if frame_id in self._ws_ids:
            self._ws_seen += 1
            counter = e2e.counter_of(frame.data)
            if counter is not None:
                self._tick_of_ws_counter[counter] = self._ws_seen - 1
                self._last_ws_counter = counter
            return self._ws_seen - 1
        if frame_id in self._before_ws:
            return self._ws_seen
        return max(0, self._ws_seen - 1)

    def _receiver(self, sender: str) -> str:
        return ECU if sender == PLANT else PLANT

    def _start_ticks(self, tick: int, next_ws_counter: int) -> list[Delivery]:
        """Begin every tick up to ``tick``, whose WheelSpeed carries ``next_ws_counter``."""
        out: list[Delivery] = []
        while self._started < tick:
            self._started += 1
            ws_counter = (next_ws_counter - (tick - self._started)) & e2e.COUNTER_MASK
            for fault in self._faults:
                for frame in fault.at_tick_start(self._started, ws_counter):
                    if fault.spec.kind == "babble" and frame.arbitration_id not in (
                            self._receiver_of_id):
                        out += [(ECU, frame), (PLANT, frame)]
                    elif fault.spec.kind == "babble":
                        out.append((self._receiver_of_id[frame.arbitration_id], frame))
                    else:
                        out.append((self._receiver(str(fault.sender)), frame))
        return out

    def on_frame(self, sender: str, frame: Frame) -> list[Delivery]:
        """One frame ``sender`` put on the link; returns what the link delivers now, in order.

        Parameters
        ----------
        sender : {"PLANT", "ECU"}
        frame : Frame
        """
        self.sent[sender] += 1
        frame_id = frame.arbitration_id
        if sender != PLANT and self.tick < 0:
            self.delivered[PLANT] += 1
            return [(PLANT, frame)]
        if (sender == PLANT and self._ws_seen == 0 and frame_id not in self._ws_ids
                and frame_id not in self._before_ws):
            # Before the plant's first tick (its SecOC synchronisation answer): not begun.
            self.delivered[ECU] += 1
            return [(ECU, frame)]
        next_ws_counter = e2e.next_counter(self._last_ws_counter)
        tick = self._tick_of(sender, frame)
        if sender == PLANT:
            self.tick = tick
        out = self._start_ticks(tick, next_ws_counter) if sender == PLANT else []
        frames = [frame]
        for fault in self._faults:
            if not fault.matches(sender, frame_id):
                continue
            fault.observe(frame, tick)
            if not frames or not fault.in_window(tick):
                continue
            frames = [result for f in frames for result in fault.apply(f, tick)]
        receiver = self._receiver(sender)
        out += [(receiver, f) for f in frames]
        for node, _frame in out:
            self.delivered[node] += 1
        return out


class EcuApplication(Protocol):
    """What :class:`FaultyLink` needs of the ECU application (``on_watchdog`` is optional)."""

    def on_frame(self, frame: Frame) -> list[Frame]: ...


#: Sees a frame on the ECU's side of the link: (simulated time [s], frame, sender node).
EcuSideListener = Callable[[float, Frame, str], None]


@dataclass
class FaultyLink:
    """The fault model in front of an ECU application, for the direct transport.

    The plant's transport hands each frame to :meth:`on_frame` as if this were the ECU; the
    model decides what the ECU gets, the ECU's replies go back through the model, and what
    reaches the plant is returned. ``ecu_listener`` sees the ECU's side of the link (what the
    ECU received and what it sent), as a logger on the ECU's interface does on a real bus.

    The ECU node's wall-clock watchdog has no wall clock here: with ``watchdog_s`` it runs in
    simulated time instead — once no WheelSpeed frame has reached the ECU for ``watchdog_s``
    (after the first one), the ECU is told (``on_watchdog``), and again every ``watchdog_s``
    while the silence lasts, as ``abs-ecu`` does in a real-time run. None (a lockstep run,
    whose bus run has no watchdog either) leaves it out.

    Parameters
    ----------
    ecu : EcuApplication
    model : FaultModel
    clock : callable, optional
        Simulated time [s] for the listener's stamps (required with one).
    ecu_listener : EcuSideListener, optional
    watchdog_s : float > 0 [s], optional
    """

    ecu: EcuApplication
    model: FaultModel
    clock: Callable[[], float] | None = None
    ecu_listener: EcuSideListener | None = None
    watchdog_s: float | None = None
    watchdog_expiries: int = 0
    _last_ws_tick: int | None = field(default=None, init=False)
    _watchdog_ticks: int = field(default=0, init=False)

    def __post_init__(self) -> None:
        if self.ecu_listener is not None and self.clock is None:
            raise ValueError("Expected a clock for the ECU-side listener's time stamps")
        if self.watchdog_s is not None:
            self._watchdog_ticks = max(1, ticks_of(self.watchdog_s, self.model.tick_s))

    def _now(self) -> float:
        return self.clock() if self.clock is not None else 0.0

    def _from_ecu(self, replies: list[Frame], to_plant: list[Frame]) -> None:
        listen = self.ecu_listener
        for reply in replies:
            if listen is not None:
                listen(self._now(), reply, ECU)
            self._deliver(self.model.on_frame(ECU, reply), to_plant)

    def _to_ecu(self, frame: Frame, to_plant: list[Frame]) -> None:
        if self.ecu_listener is not None:
            self.ecu_listener(self._now(), frame, PLANT)
        if frame.arbitration_id in self.model.tick_ids:
            self._last_ws_tick = self.model.tick
        self._from_ecu(self.ecu.on_frame(frame), to_plant)

    def _deliver(self, deliveries: list[Delivery], to_plant: list[Frame]) -> None:
        for node, frame in deliveries:
            if node == ECU:
                self._to_ecu(frame, to_plant)
            else:
                to_plant.append(frame)

    def _watchdog(self, tick: int, to_plant: list[Frame]) -> None:
        on_watchdog = getattr(self.ecu, "on_watchdog", None)
        last = self._last_ws_tick
        if self.watchdog_s is None or last is None or on_watchdog is None:
            return
        while tick - last >= self._watchdog_ticks:
            last += self._watchdog_ticks
            self.watchdog_expiries += 1
            self._from_ecu(on_watchdog(), to_plant)
        self._last_ws_tick = last

    def hello(self) -> list[Frame]:
        """The ECU's start-up frames (its SecOC synchronisation request), through the link;
        returns what reaches the plant (the model faults nothing before the run begins)."""
        hello: Callable[[], list[Frame]] | None = getattr(self.ecu, "hello", None)
        if hello is None:
            raise ValueError("Expected an ECU application that says hello() for a run with "
                             "SecOC")
        to_plant: list[Frame] = []
        self._from_ecu(hello(), to_plant)
        return to_plant

    def on_frame(self, frame: Frame) -> list[Frame]:
        """A frame from the plant; returns the frames that reach the plant meanwhile."""
        to_plant: list[Frame] = []
        deliveries = self.model.on_frame(PLANT, frame)
        self._watchdog(self.model.tick, to_plant)
        self._deliver(deliveries, to_plant)
        return to_plant
