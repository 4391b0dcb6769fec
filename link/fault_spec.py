"""Bus faults as text: ``KIND:TARGET[:key=value]…``, parsed into :class:`FaultSpec`.

A fault says what happens to which frames, when, and with which seed. It is a property of the
link between the plant and the ECU (:mod:`abs_link.faults` models it; over a real bus the
kernel's CAN gateway or the bench's gateway process does it), never a mode of either node.
The same text is accepted by ``abs-bench run --fault`` (repeatable) and in a scenario file's
``faults`` list::

    drop:WheelSpeed:rate=0.05:from=0.5           5 % of WheelSpeed frames lost from t = 0.5 s
    corrupt:BrakeTorqueCmd:xor=00000080:crc=fixed a bit flipped, the E2E CRC made valid again
    corrupt:WheelSpeed:bits=2:rate=0.1:seed=7    2 random bit flips in 10 % of the frames
    delay:WheelSpeed:by=5ms:from=1:for=100ms     held back 5 ticks for 100 ms
    duplicate:DriverBrakeDemand:rate=0.5         every other frame (on average) twice
    replay:WheelSpeed:age=16ms:from=1            the frame sent 16 ms earlier instead
    freeze:WheelSpeed:from=1:for=200ms           the value stuck, counter and CRC still alive
    babble:BrakeTorqueCmd:count=4:data=spoof     4 forged commands a tick (valid E2E)
    silence:ECU:from=1:for=50ms                  nothing the ECU sends gets through
    down:from=1:for=20ms                         the ECU's bus segment down, then up again

Keys every kind takes: ``from`` and ``to`` (simulated time [s]; ``ms`` or ``s`` may follow the
number; the window is ``[from, to)``), or ``for`` instead of ``to`` (a duration), and
``seed`` (an integer ≥ 0, default 0). What each kind takes besides is in :data:`FAULT_KINDS`.
A spec that cannot be used is one :class:`FaultSpecError` line naming the part that is wrong.

Time is the plant's simulated time: a window and a delay are whole control ticks (a window
edge or a delay is rounded up to the next tick), so a fault hits the same frames whatever the
wall clock does. Every time (``from``, ``to``, the end ``from`` + ``for``, ``by``, ``age``) lies
within the longest run there can be, the range of the DBC's ``SimTime``
(:func:`max_fault_time_s`): a run cannot reach a later time, and a time past it would not fit
the tick counts the fault model keeps.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

from abs_dbc import Codec, default_codec
from abs_link.errors import LinkError

#: Keys every kind takes.
COMMON_KEYS = ("from", "to", "for", "seed")
#: What a kind's spec names: a message, a node (``PLANT``/``ECU``) or nothing (the ECU's
#: segment).
MESSAGE, NODE, UNTARGETED = "message", "node", "none"


@dataclass(frozen=True)
class FaultKind:
    """A kind of fault as a spec names it: its keys, its target and the campaign's levels.

    Attributes
    ----------
    keys : tuple of str
        The keys it takes besides :data:`COMMON_KEYS`.
    target : str
        :data:`MESSAGE`, :data:`NODE` or :data:`UNTARGETED`.
    levels : tuple of (str, str, str)
        The fault campaign's cases of this kind (:func:`abs_bench.faults.campaign
        .campaign_cases`): the kind as its table names it, the level and the spec, the last two
        as :meth:`str.format` templates of ``message``, ``node``, ``t0`` (``from=…``, the
        campaign's fault start), ``bit`` (the message's most significant bit as ``xor=``),
        ``replay_ms`` (3 cycles of the message) and ``alias_ms`` (16 cycles: a replay this old
        carries the counter the receiver expects).
    """

    keys: tuple[str, ...]
    target: str = MESSAGE
    levels: tuple[tuple[str, str, str], ...] = ()


#: The registry of the kinds, in the order ``--help`` and the campaign list them: a new kind
#: is its entry here and its class in :mod:`abs_link.faults` (the tests hold that one to this).
FAULT_KINDS: dict[str, FaultKind] = {
    "drop": FaultKind(("rate",), levels=(
        ("drop", "5 %", "drop:{message}:rate=0.05:{t0}:seed=1"),
        ("drop", "20 %", "drop:{message}:rate=0.2:{t0}:seed=11"),
        ("drop", "burst 50 ms", "drop:{message}:{t0}:for=50ms"))),
    "corrupt": FaultKind(("rate", "xor", "bits", "crc"), levels=(
        ("corrupt, stale CRC", "5 %", "corrupt:{message}:bits=1:rate=0.05:{t0}:seed=2"),
        ("corrupt, stale CRC", "20 %", "corrupt:{message}:bits=1:rate=0.2:{t0}:seed=12"),
        ("corrupt, stale CRC", "burst 50 ms", "corrupt:{message}:bits=1:{t0}:for=50ms"),
        ("corrupt, valid CRC", "5 %", "corrupt:{message}:bits=1:crc=fixed:rate=0.05:{t0}:seed=3"),
        ("corrupt, valid CRC", "burst 100 ms",
         "corrupt:{message}:xor={bit}:crc=fixed:{t0}:for=100ms"))),
    "delay": FaultKind(("rate", "by"), levels=(
        ("delay", "10 % by 2 ms", "delay:{message}:by=2ms:rate=0.1:{t0}:seed=4"),
        ("delay", "burst 50 ms by 5 ms", "delay:{message}:by=5ms:{t0}:for=50ms"))),
    "duplicate": FaultKind(("rate",), levels=(
        ("duplicate", "5 %", "duplicate:{message}:rate=0.05:{t0}:seed=5"),
        ("duplicate", "20 %", "duplicate:{message}:rate=0.2:{t0}:seed=15"),
        ("duplicate", "burst 50 ms", "duplicate:{message}:{t0}:for=50ms"))),
    "replay": FaultKind(("rate", "age", "mode"), levels=(
        ("replay", "5 %, {replay_ms} ms old",
         "replay:{message}:age={replay_ms}ms:rate=0.05:{t0}:seed=6"),
        ("replay", "burst 100 ms, {alias_ms} ms old",
         "replay:{message}:age={alias_ms}ms:{t0}:for=100ms"))),
    "freeze": FaultKind(("hold",), levels=(
        ("freeze", "100 ms", "freeze:{message}:{t0}:for=100ms"),
        ("freeze", "1 s", "freeze:{message}:{t0}:for=1s"))),
    "babble": FaultKind(("count", "data"), levels=(
        ("babble", "1 random frame a tick", "babble:{message}:count=1:{t0}:seed=7"),
        ("babble", "burst 100 ms, 2 forged a tick",
         "babble:{message}:count=2:data=spoof:{t0}:for=100ms:seed=8"))),
    "silence": FaultKind((), NODE, levels=(
        ("silence", "10 ms", "silence:{node}:{t0}:for=10ms"),
        ("silence", "100 ms", "silence:{node}:{t0}:for=100ms"))),
    "down": FaultKind((), UNTARGETED, levels=(
        ("down", "10 ms", "down:{t0}:for=10ms"),
        ("down", "100 ms", "down:{t0}:for=100ms"))),
}
#: The built-in kinds, in :data:`FAULT_KINDS`' order (as ``--help`` lists them).
KINDS = tuple(FAULT_KINDS)
#: The choices of the keys that take words (the first is the default).
CHOICES: dict[str, tuple[str, ...]] = {
    "crc": ("stale", "fixed"),
    "mode": ("replace", "insert"),
    "hold": ("value", "frame"),
    "data": ("random", "copy", "spoof"),
}
#: Largest babble per tick: more would only measure Python, not the firmware.
MAX_BABBLE_COUNT = 1000
EXAMPLE = "drop:WheelSpeed:rate=0.05:from=0.5"


class FaultSpecError(LinkError, ValueError):
    """A fault spec that cannot be used as given (one line, naming the part)."""


@dataclass(frozen=True, slots=True)
class FaultSpec:
    """One fault on the plant-ECU link (see the module docstring for the text form).

    Attributes
    ----------
    kind : str
        One of :data:`FAULT_KINDS`.
    target : str or None
        A DBC message name; a node name for ``silence``; for ``babble`` also an identifier
        (``0x123``) outside the DBC; None for ``down``.
    babble_id : int or None
        ``babble`` on an identifier the DBC does not know: that identifier.
    rate : float within (0, 1]
        Probability that a frame in the window is hit (one draw per frame).
    from_s : float >= 0 [s]
    to_s : float > from_s [s], or None (to the end of the run)
    seed : int >= 0
    xor : bytes or None
        ``corrupt``: mask XORed onto the frame's data, byte 0 first (as ``cangw -m XOR``).
    bits : int >= 0
        ``corrupt``: random bits flipped per frame (0 when ``xor`` is given).
    crc : {"stale", "fixed"}
        ``corrupt``: leave the E2E CRC as it was, or recompute it (a valid-CRC wrong value).
    by_s : float > 0 [s]
        ``delay``: how long a frame is held back.
    age_s : float > 0 [s]
        ``replay``: how old the replayed frame is.
    mode : {"replace", "insert"}
        ``replay``: the old frame instead of the new one, or after it.
    hold : {"value", "frame"}
        ``freeze``: the signals stuck but counter and CRC alive (a stuck sensor behind a
        healthy sender), or the whole frame repeated (a stuck sender).
    count : int >= 1
        ``babble``: frames added per control tick.
    data : {"random", "copy", "spoof"}
        ``babble``: random bytes, a copy of the message's last frame, or a forged frame with
        valid E2E (the next counter, random in-range values).
    text : str
        The spec as given.
    """

    kind: str
    target: str | None
    babble_id: int | None = None
    rate: float = 1.0
    from_s: float = 0.0
    to_s: float | None = None
    seed: int = 0
    xor: bytes | None = None
    bits: int = 0
    crc: str = "stale"
    by_s: float = 0.0
    age_s: float = 0.0
    mode: str = "replace"
    hold: str = "value"
    count: int = 1
    data: str = "random"
    text: str = ""

    @property
    def whole_run(self) -> bool:
        """Whether the fault is on from the first frame to the last."""
        return self.from_s == 0.0 and self.to_s is None

    def __str__(self) -> str:
        return self.text


_TIME = re.compile(r"\A([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*(ms|s)?\Z")
_HEX_ID = re.compile(r"\A0[xX][0-9A-Fa-f]{1,3}\Z")


def max_fault_time_s(codec: Codec | None = None) -> float:
    """The latest time a fault may name [s]: the end of the longest run, the DBC's SimTime
    maximum (the plant refuses a scenario whose last tick it could not send)."""
    c = codec or default_codec()
    return float(c.spec(_SIM_TIME[0]).signals[_SIM_TIME[1]].maximum)


#: The truth signal that says the simulated time: its range bounds every run.
_SIM_TIME = ("PlantTruthKinematics", "SimTime")


def _time_s(key: str, value: str, spec: str, limit_s: float) -> float:
    match = _TIME.match(value)
    if match is None:
        raise FaultSpecError(
            f"Expected {key}= a time such as 0.5, 0.5s or 500ms, but got {value!r} in {spec!r}")
    number = float(match.group(1)) * (1e-3 if match.group(2) == "ms" else 1.0)
    if not (math.isfinite(number) and number <= limit_s):
        raise FaultSpecError(f"Expected {key}= a time within [0, {limit_s:.10g}] s (the longest "
                             f"run: the DBC's SimTime), but got {value!r} in {spec!r}")
    return number


def _rate(value: str, spec: str) -> float:
    try:
        rate = float(value)
    except ValueError:
        rate = math.nan
    if not 0.0 < rate <= 1.0:
        raise FaultSpecError(
            f"Expected rate= a probability within (0, 1], but got {value!r} in {spec!r}")
    return rate


def _integer(key: str, value: str, low: int, high: int, spec: str) -> int:
    if not re.fullmatch(r"[0-9]+", value) or not low <= int(value) <= high:
        raise FaultSpecError(
            f"Expected {key}= an integer within [{low}, {high}], but got {value!r} in {spec!r}")
    return int(value)


def _xor_mask(value: str, length: int, spec: str) -> bytes:
    if not re.fullmatch(r"(?:[0-9A-Fa-f]{2})+", value) or len(value) // 2 > length:
        raise FaultSpecError(
            f"Expected xor= up to {length} bytes in hex (byte 0 first, e.g. "
            f"{'00' * (length - 1)}08), but got {value!r} in {spec!r}")
    mask = bytes.fromhex(value)
    if not any(mask):
        raise FaultSpecError(f"Expected xor= a mask with a bit set, but got {value!r} in {spec!r}")
    return mask


def _nodes(codec: Codec) -> tuple[str, ...]:
    return tuple(sorted({sender for name in codec.message_names
                         for sender in codec.spec(name).senders}))


def _target(kind: str, word: str, codec: Codec, spec: str) -> tuple[str, int | None]:
    """(target name, babble identifier outside the DBC or None)."""
    if FAULT_KINDS[kind].target == NODE:
        nodes = _nodes(codec)
        if word.upper() not in nodes:
            raise FaultSpecError(
                f"Expected {kind} of a node among {', '.join(nodes)}, but got {word!r} in "
                f"{spec!r}")
        return word.upper(), None
    names = codec.message_names
    if word in names:
        return word, None
    if kind == "babble" and _HEX_ID.match(word):
        frame_id = int(word, 16)
        if frame_id > 0x7FF:
            raise FaultSpecError(
                f"Expected a standard identifier 0x000..0x7FF, but got {word!r} in {spec!r}")
        known = codec.spec_by_id(frame_id)
        return (known.name, None) if known is not None else (word.lower(), frame_id)
    raise FaultSpecError(
        f"Expected {kind} on a message among {', '.join(names)}"
        + (" (or an identifier such as 0x123)" if kind == "babble" else "")
        + f", but got {word!r} in {spec!r}")


def parse_fault(text: str, codec: Codec | None = None) -> FaultSpec:
    """Parse one fault spec (module docstring).

    Raises
    ------
    FaultSpecError
        One line naming the part of ``text`` that cannot be used.
    """
    c = codec or default_codec()
    spec = text.strip()
    if not spec:
        raise FaultSpecError(f"Expected a fault such as {EXAMPLE}, but got an empty spec")
    kind, *parts = spec.split(":")
    if kind not in FAULT_KINDS:
        raise FaultSpecError(
            f"Expected a fault kind among {', '.join(FAULT_KINDS)} (e.g. {EXAMPLE}), but got "
            f"{kind!r} in {spec!r}")
    target: str | None = None
    babble_id: int | None = None
    aims = FAULT_KINDS[kind].target
    if aims != UNTARGETED:
        if not parts or "=" in parts[0] or not parts[0]:
            what = "a node" if aims == NODE else "a message"
            raise FaultSpecError(
                f"Expected {what} after {kind}: (e.g. {kind}:"
                f"{'ECU' if aims == NODE else 'WheelSpeed'}), but got {spec!r}")
        target, babble_id = _target(kind, parts[0], c, spec)
        parts = parts[1:]
    allowed = (*FAULT_KINDS[kind].keys, *COMMON_KEYS)
    values: dict[str, str] = {}
    for part in parts:
        key, sep, value = part.partition("=")
        if not sep or not key or not value:
            raise FaultSpecError(f"Expected key=value, but got {part!r} in {spec!r}")
        if key not in allowed:
            raise FaultSpecError(
                f"Expected keys among {', '.join(allowed)} for {kind}, but got {key!r} in "
                f"{spec!r}")
        if key in values:
            raise FaultSpecError(f"Expected {key}= once, but got it twice in {spec!r}")
        choices = CHOICES.get(key)
        if choices is not None and value not in choices:
            raise FaultSpecError(
                f"Expected {key}= one of {', '.join(choices)}, but got {value!r} in {spec!r}")
        values[key] = value
    if "to" in values and "for" in values:
        raise FaultSpecError(f"Expected either to= or for=, not both, in {spec!r}")
    limit_s = max_fault_time_s(c)
    from_s = _time_s("from", values["from"], spec, limit_s) if "from" in values else 0.0
    to_s: float | None = None
    if "to" in values:
        to_s = _time_s("to", values["to"], spec, limit_s)
    elif "for" in values:
        duration = _time_s("for", values["for"], spec, limit_s)
        if duration <= 0:
            raise FaultSpecError(f"Expected for= a duration > 0, but got {values['for']!r} in "
                                 f"{spec!r}")
        to_s = from_s + duration
        if to_s > limit_s:
            raise FaultSpecError(f"Expected from= + for= within [0, {limit_s:.10g}] s (the longest "
                                 f"run: the DBC's SimTime), but got {to_s:g} s in {spec!r}")
    if to_s is not None and to_s <= from_s:
        raise FaultSpecError(f"Expected to= after from= ({from_s:g} s), but got {to_s:g} s in "
                             f"{spec!r}")
    length = c.spec(target).length if target in c.message_names and target else 8
    fields: dict[str, object] = {
        "kind": kind, "target": target, "babble_id": babble_id, "from_s": from_s,
        "to_s": to_s, "text": spec,
        "seed": _integer("seed", values["seed"], 0, 2**64 - 1, spec) if "seed" in values else 0,
    }
    if "rate" in values:
        fields["rate"] = _rate(values["rate"], spec)
    for key in ("crc", "mode", "hold", "data"):
        if key in values:
            fields[key] = values[key]
    if kind == "corrupt":
        if "xor" in values and "bits" in values:
            raise FaultSpecError(f"Expected either xor= or bits=, not both, in {spec!r}")
        if "xor" in values:
            fields["xor"] = _xor_mask(values["xor"], length, spec)
        else:
            fields["bits"] = (_integer("bits", values["bits"], 1, 8 * length, spec)
                              if "bits" in values else 1)
    if kind == "delay":
        if "by" not in values:
            raise FaultSpecError(f"Expected by= (how long, e.g. by=5ms) for delay in {spec!r}")
        fields["by_s"] = _time_s("by", values["by"], spec, limit_s)
        if fields["by_s"] == 0.0:
            raise FaultSpecError(f"Expected by= > 0, but got {values['by']!r} in {spec!r}")
    if kind == "replay":
        if "age" not in values:
            raise FaultSpecError(f"Expected age= (how old, e.g. age=16ms) for replay in "
                                 f"{spec!r}")
        fields["age_s"] = _time_s("age", values["age"], spec, limit_s)
        if fields["age_s"] == 0.0:
            raise FaultSpecError(f"Expected age= > 0, but got {values['age']!r} in {spec!r}")
    if kind == "babble" and "count" in values:
        fields["count"] = _integer("count", values["count"], 1, MAX_BABBLE_COUNT, spec)
    e2e_target = target in c.message_names and c.spec(str(target)).is_e2e_protected
    if fields.get("crc") == "fixed" and not e2e_target:
        raise FaultSpecError(f"Expected crc=fixed only on an E2E-protected message, but "
                             f"{target} has no E2E CRC, in {spec!r}")
    if fields.get("data") == "spoof" and not e2e_target:
        raise FaultSpecError(f"Expected data=spoof only on an E2E-protected message, but "
                             f"{target} is not, in {spec!r}")
    return FaultSpec(**fields)  # type: ignore[arg-type]


def parse_faults(texts: list[str] | tuple[str, ...], codec: Codec | None = None
                 ) -> tuple[FaultSpec, ...]:
    """Parse several specs (each as :func:`parse_fault`), in order."""
    return tuple(parse_fault(text, codec) for text in texts)
