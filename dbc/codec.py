"""Typed encode/decode of the bench's frames, with strict ranges and AUTOSAR E2E profile 2.

The DBC file beside this module is the only place where IDs, layouts, scaling, ranges, cycle
times and value tables live; everything here is derived from it through cantools when the
database is loaded. A message whose ``E2EProfile`` attribute is ``P02`` is end-to-end protected
(:mod:`abs_dbc.e2e`: CRC in byte 0, alive counter in the low nibble of byte 1, data IDs from
its ``E2EDataIDList``).

One :class:`MessageCodec` per message and view is the whole encoder and decoder; it is built
once from the message's :class:`SignalSpec` (the one description of a field: where it sits, its
range, cantools' scaling functions) and fetched with :meth:`Codec.message`. Its values are named
as the DBC names the signals (``codec.message("WheelSpeed").pack(WheelSpeed_Counter=3,
WheelAngularSpeed=85.1, VehicleSpeed=29.5)``; decoding gives a named tuple with those fields),
so code that sends or reads a message names the signals it produces or consumes and nothing
else: a new message in the DBC needs code only where it is sent and where it is read.

Two views of every signal: physical (floats in the DBC's units, ``scaling=True``) for the plant
and the tools, raw (the integers on the wire, ``scaling=False``) for the firmware, which works
on integers only. Decoding never raises on bad input from the bus: a wrong length, an unknown
ID, a bad CRC or a value outside the DBC's range is a status (:mod:`abs_dbc.rx`).

:meth:`Codec.encode` and :meth:`Codec.decode` are the same codec spoken with mappings and
:class:`~abs_dbc.rx.RxFrame` (with a human-readable detail), for tools and tests.
"""

from __future__ import annotations

import functools
import math
from collections import namedtuple
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, NoReturn

import cantools
from cantools.database.can import Database, Message

from abs_dbc import e2e
from abs_dbc.errors import DatabaseError, SignalValueError, UnknownMessageError
from abs_dbc.frame import Frame
from abs_dbc.packer import compile_packer
from abs_dbc.rx import EMPTY_SIGNALS, RxFrame, RxStatus

#: The contract, shipped inside the package so installed tools find it.
DBC_PATH = Path(__file__).with_name("abs_bench.dbc")

E2E_PROFILE_2 = "P02"

#: What :meth:`MessageCodec.decode` gives: status, E2E counter (None unless the CRC matched, as
#: :attr:`RxFrame.counter`) and the values (None unless the status is OK or OUT_OF_RANGE).
RawRx = tuple[RxStatus, int | None, Any]


@dataclass(frozen=True)
class SignalSpec:
    """One signal as the DBC defines it: the one description of a field the codec works from.

    Attributes
    ----------
    name : str
    start_bit, length : int
        DBC start bit and length [bit] (little-endian: the field is bits start..start+length-1
        of the payload read as one little-endian integer).
    scale, offset : float
        physical = raw · scale + offset.
    minimum, maximum : float
        Physical range [unit].
    raw_minimum, raw_maximum : int
        The same range on the wire.
    unit : str
    is_signed : bool
    to_raw, to_scaled : callable
        cantools' own conversions, so rounding and scaling are exactly cantools'.
    """

    name: str
    start_bit: int
    length: int
    scale: float
    offset: float
    minimum: float
    maximum: float
    raw_minimum: int
    raw_maximum: int
    unit: str
    is_signed: bool
    to_raw: Callable[[float], int | float] = field(repr=False, compare=False)
    to_scaled: Callable[..., Any] = field(repr=False, compare=False)

    @property
    def mask(self) -> int:
        return (1 << self.length) - 1

    @property
    def sign_bit(self) -> int:
        """The field's sign bit (0 for an unsigned signal)."""
        return 1 << (self.length - 1) if self.is_signed else 0

    @property
    def scaled_open_range(self) -> tuple[float, float]:
        """Physical values that round into the range: half a step beyond it on each side."""
        half_step = 0.5 * abs(self.scale)
        return self.minimum - half_step, self.maximum + half_step

    @property
    def covers_its_field(self) -> bool:
        """Whether the raw range is every value the field's bits can hold."""
        if self.is_signed:
            return self.raw_minimum <= -self.sign_bit and self.raw_maximum >= self.sign_bit - 1
        return self.raw_minimum <= 0 and self.raw_maximum >= self.mask

    def raw_of(self, word: int) -> int:
        """This field's raw value in a payload read as one little-endian integer."""
        raw = (word >> self.start_bit) & self.mask
        return raw - (self.sign_bit << 1) if raw & self.sign_bit else raw

    def describe_range(self, scaling: bool) -> str:
        if scaling:
            unit = f" {self.unit}" if self.unit else ""
            return f"{self.minimum:.10g}..{self.maximum:.10g}{unit}"
        return f"{self.raw_minimum}..{self.raw_maximum} (raw)"


@dataclass(frozen=True)
class MessageSpec:
    """One message as the DBC defines it, with its E2E settings."""

    name: str
    frame_id: int
    length: int
    cycle_time_ms: int | None
    senders: tuple[str, ...]
    signals: Mapping[str, SignalSpec]
    e2e_data_ids: tuple[int, ...] | None
    crc_signal: str | None
    counter_signal: str | None

    @property
    def is_e2e_protected(self) -> bool:
        return self.e2e_data_ids is not None

    @property
    def payload_signals(self) -> tuple[str, ...]:
        """Signals a sender fills in: all but the CRC, which the codec computes."""
        return tuple(name for name in self.signals if name != self.crc_signal)


@functools.cache
def load_database(path: Path = DBC_PATH) -> Database:
    """Load a DBC file once per process (cantools parsing takes milliseconds).

    Raises
    ------
    DatabaseError
        If the file is missing or cantools cannot parse it.
    """
    try:
        db = cantools.database.load_file(str(path), strict=True)
    except (OSError, UnicodeDecodeError, cantools.database.errors.Error) as err:
        raise DatabaseError(f"Cannot load the DBC file {path}: {err}") from err
    if not isinstance(db, Database):
        raise DatabaseError(f"Expected a CAN database in {path}, but got {type(db).__name__}.")
    return db


def _attribute(message: Message, name: str) -> str | int | float | None:
    attributes = message.dbc.attributes if message.dbc is not None else {}
    attribute = attributes.get(name)
    return None if attribute is None else attribute.value


def _parse_data_ids(message: Message, text: str) -> tuple[int, ...]:
    try:
        ids = tuple(int(item.strip(), 0) for item in text.split(","))
    except ValueError as err:
        raise DatabaseError(
            f'Expected E2EDataIDList of message "{message.name}" to be 16 comma-separated '
            f"integers, but got {text!r}."
        ) from err
    if len(ids) != e2e.COUNTER_MODULO or not all(0 <= i <= 0xFF for i in ids):
        raise DatabaseError(
            f'Expected E2EDataIDList of message "{message.name}" to hold 16 data IDs within '
            f"0..255, but got {text!r}."
        )
    return ids


def _signal_spec(message: Message, signal: cantools.database.can.Signal) -> SignalSpec:
    if signal.byte_order != "little_endian" or signal.is_float or signal.multiplexer_ids:
        raise DatabaseError(
            f'Expected signal "{signal.name}" in message "{message.name}" to be a plain '
            "little-endian integer signal (the contract's layout rule)"
        )
    if signal.minimum is None or signal.maximum is None:
        raise DatabaseError(
            f'Expected signal "{signal.name}" in message "{message.name}" to have a range.'
        )
    raw_min = int(signal.conversion.numeric_scaled_to_raw(signal.minimum))
    raw_max = int(signal.conversion.numeric_scaled_to_raw(signal.maximum))
    field_min = -(1 << (signal.length - 1)) if signal.is_signed else 0
    field_max = (1 << (signal.length - 1)) - 1 if signal.is_signed else (1 << signal.length) - 1
    if raw_min < field_min or raw_max > field_max:
        raise DatabaseError(
            f'Expected the range of signal "{signal.name}" in message "{message.name}" to fit '
            f"its {signal.length}-bit field, but raw {raw_min}..{raw_max} does not."
        )
    return SignalSpec(
        name=signal.name,
        start_bit=signal.start,
        length=signal.length,
        scale=float(signal.scale),
        offset=float(signal.offset),
        minimum=float(signal.minimum),
        maximum=float(signal.maximum),
        raw_minimum=raw_min,
        raw_maximum=raw_max,
        unit=signal.unit or "",
        is_signed=signal.is_signed,
        to_raw=signal.conversion.numeric_scaled_to_raw,
        to_scaled=signal.conversion.raw_to_scaled,
    )


def _message_spec(message: Message) -> MessageSpec:
    signals = {s.name: _signal_spec(message, s) for s in message.signals}
    cycle = message.cycle_time
    profile = _attribute(message, "E2EProfile")
    data_ids: tuple[int, ...] | None = None
    crc_signal = counter_signal = None
    if profile == E2E_PROFILE_2:
        data_ids = _parse_data_ids(message, str(_attribute(message, "E2EDataIDList") or ""))
        crc_signal, counter_signal = f"{message.name}_CRC", f"{message.name}_Counter"
        crc, counter = signals.get(crc_signal), signals.get(counter_signal)
        # Profile 2 fixes the layout (abs_dbc.e2e): CRC in byte 0, counter in bits 8..11.
        if crc is None or (crc.start_bit, crc.length) != (e2e.CRC_START_BIT, e2e.CRC_BITS):
            raise DatabaseError(f'Expected signal "{crc_signal}" at bits 0..7 of "{message.name}".')
        if counter is None or (counter.start_bit, counter.length) != (
            e2e.COUNTER_START_BIT, e2e.COUNTER_BITS
        ):
            raise DatabaseError(
                f'Expected signal "{counter_signal}" at bits 8..11 of "{message.name}".'
            )
    elif profile:
        raise DatabaseError(
            f'Expected E2EProfile of message "{message.name}" to be "{E2E_PROFILE_2}" or empty, '
            f"but got {profile!r}."
        )
    # A Frame carries no FD flag: CAN FD is what a payload longer than 8 bytes needs
    # (abs_dbc.frame), so the DBC must say FD exactly for those messages.
    if bool(message.is_fd) != (message.length > 8):
        raise DatabaseError(
            f'Expected message "{message.name}" to be a CAN FD frame (VFrameFormat '
            f'"StandardCAN_FD") exactly if it is longer than 8 bytes, but it has '
            f"{message.length} bytes and is_fd={bool(message.is_fd)}."
        )
    return MessageSpec(
        name=message.name,
        frame_id=message.frame_id,
        length=message.length,
        cycle_time_ms=int(cycle) if cycle else None,
        senders=tuple(message.senders),
        signals=MappingProxyType(signals),
        e2e_data_ids=data_ids,
        crc_signal=crc_signal,
        counter_signal=counter_signal,
    )


class MessageCodec:
    """One message's encoder and decoder, in one view (physical or raw): the per-frame API.

    Built once per message and view by :meth:`Codec.message`, from the message's
    :class:`SignalSpec`: its pack and unpack functions are written out field by field
    (:mod:`abs_dbc.packer`, which says why and shows what they look like). Values go in by
    name — ``pack(WheelSpeed_Counter=3, WheelAngularSpeed=85.1, VehicleSpeed=29.5)``, or a
    :attr:`Values` named tuple to :meth:`encode` — and come out as :attr:`Values`: every signal
    but the CRC, in the DBC's order. A value the straight path does not take as it is (not of
    type int or float, or int for raw values; outside its range; NaN) sends the frame through
    the careful path, which encodes it if it is a number in range after all or raises the first
    bad value's one-line error.

    Attributes
    ----------
    name : str
    frame_id : int
    spec : MessageSpec
    scaling : bool
        Physical values (True) or raw integers (False).
    signal_names : tuple of str
        The order of the values: every signal but the CRC.
    Values : type
        The named tuple of the values, generated from the DBC.
    pack : callable
        ``pack(<signal>=value, …)`` → payload bytes, E2E CRC included.
    frame : callable
        The same as a :class:`~abs_dbc.frame.Frame` of this message.
    decode : callable
        ``decode(data)`` → (status, counter, Values or None); never raises for bad bus input.
    source : str
        The generated text of the three.
    """

    __slots__ = ("Values", "decode", "frame", "frame_id", "name", "pack", "scaling",
                 "signal_names", "source", "spec")

    def __init__(self, spec: MessageSpec, scaling: bool) -> None:
        names = spec.payload_signals
        try:
            values_type: Any = namedtuple(f"{spec.name}Values", names)  # type: ignore[misc]
        except ValueError as err:
            raise DatabaseError(
                f'Expected signal names of message "{spec.name}" that are identifiers: {err}'
            ) from err
        # Its fields are the DBC's, known only at run time: to a type checker it is Any.
        self.Values: Any = values_type
        self.name = spec.name
        self.frame_id = spec.frame_id
        self.spec = spec
        self.scaling = scaling
        self.signal_names = names
        packer = compile_packer(spec, scaling, values_type, self._encode_carefully)
        self.pack: Callable[..., bytes] = packer.pack
        self.frame: Callable[..., Frame] = packer.pack_frame
        self.decode: Callable[[bytes | bytearray], RawRx] = packer.unpack
        self.source = packer.source

    # -- encoding ----------------------------------------------------------------------------

    def values(self, **signals: float | int) -> Any:
        """The :attr:`Values` of ``signals`` by name (all of them, each once)."""
        try:
            return self.Values(**signals)
        except TypeError:
            self._raise_signal_set(signals)

    def encode(self, values: Sequence[float | int]) -> bytes:
        """The payload for ``values`` (in :attr:`signal_names` order, e.g. a :attr:`Values`).

        Raises
        ------
        SignalValueError
            The wrong number of values, or one that is not a number, not finite or outside its
            DBC range, e.g. ``Expected signal "VehicleSpeed" in message "WheelSpeed" within
            0..100 m/s, but got 700.0.``
        """
        if len(values) != len(self.signal_names):
            raise SignalValueError(
                f'Expected {len(self.signal_names)} values ({", ".join(self.signal_names)}) for '
                f'message "{self.name}", but got {len(values)}.'
            )
        return self.pack(*values)

    def encode_signals(self, signals: Mapping[str, float | int]) -> bytes:
        """The payload for ``signals`` by name: every signal but the CRC, each once."""
        if signals.keys() != set(self.signal_names):
            self._raise_signal_set(signals)
        return self.pack(**signals)

    def _encode_carefully(self, *values: object) -> bytes:
        """The slow path the straight one hands a value it does not take as it is.

        Field by field in order: a number of another type (a numpy float) is taken if it is in
        range; the first value that is not a finite number in range raises its one-line error.
        """
        word = 0
        for name, value in zip(self.signal_names, values, strict=True):
            signal = self.spec.signals[name]
            if self.scaling:
                low, high = signal.scaled_open_range
                if (isinstance(value, bool) or not isinstance(value, int | float)
                        or not low < value < high):  # False for NaN
                    self._raise_bad_value(name, value)
                raw = signal.to_raw(value)
            elif type(value) is int:
                raw = value
            else:
                self._raise_bad_value(name, value)
            if not signal.raw_minimum <= raw <= signal.raw_maximum:
                self._raise_bad_value(name, value)
            word |= (int(raw) & signal.mask) << signal.start_bit
        payload = bytearray(word.to_bytes(self.spec.length, "little"))
        if self.spec.e2e_data_ids is not None:
            e2e.protect(payload, e2e.data_id_list(self.spec.e2e_data_ids))
        return bytes(payload)

    def _raise_signal_set(self, signals: Mapping[str, Any]) -> NoReturn:
        expected = self.signal_names
        missing = [s for s in expected if s not in signals]
        unknown = [s for s in signals if s not in expected]
        parts = []
        if missing:
            parts.append(f"missing {', '.join(missing)}")
        if unknown:
            parts.append(f"unknown {', '.join(unknown)}")
        raise SignalValueError(
            f'Expected signals {", ".join(expected)} in message "{self.name}", but got '
            f"{'; '.join(parts)}."
        )

    def _raise_bad_value(self, name: str, value: object) -> NoReturn:
        where = f'signal "{name}" in message "{self.name}"'
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise SignalValueError(f"Expected a number for {where}, but got {value!r}.")
        if not self.scaling and not isinstance(value, int):
            raise SignalValueError(f"Expected a raw integer for {where}, but got {value!r}.")
        if not math.isfinite(value):
            raise SignalValueError(f"Expected a finite value for {where}, but got {value!r}.")
        range_text = self.spec.signals[name].describe_range(self.scaling)
        raise SignalValueError(f"Expected {where} within {range_text}, but got {value!r}.")

    # -- decoding ----------------------------------------------------------------------------

    def decode_frame(self, data: bytes | bytearray) -> RxFrame:
        """:meth:`decode` as an :class:`RxFrame`: every signal by name, CRC included, and a detail.

        The diagnostic view, for tools and tests; the checks and values are :meth:`decode`'s.
        """
        status, counter, values = self.decode(data)
        spec = self.spec
        if status is RxStatus.WRONG_LENGTH:
            return RxFrame(status, self.frame_id, self.name, EMPTY_SIGNALS,
                           detail=f"expected {spec.length} bytes, got {len(data)}")
        if status is RxStatus.CRC_ERROR:
            return RxFrame(status, self.frame_id, self.name, EMPTY_SIGNALS,
                           detail=f"crc 0x{data[0]:02X}")
        word = int.from_bytes(data, "little")
        by_name = dict(zip(self.signal_names, values, strict=True))
        signals: dict[str, float | int] = {}
        bad: SignalSpec | None = None
        for name, signal in spec.signals.items():  # the DBC's order
            raw = signal.raw_of(word)
            if bad is None and not signal.raw_minimum <= raw <= signal.raw_maximum:
                bad = signal
            signals[name] = by_name[name] if name in by_name else (
                signal.to_scaled(raw, False) if self.scaling else raw)
        detail = ""
        if bad is not None:
            detail = (f'expected signal "{bad.name}" within '
                      f"{bad.describe_range(self.scaling)}, got {signals[bad.name]!r}")
        return RxFrame(status, self.frame_id, self.name, MappingProxyType(signals), counter,
                       detail=detail)


class Codec:
    """Every message of the DBC (see the module docstring).

    Parameters
    ----------
    path : Path
        The DBC file; the bench's own by default.
    """

    def __init__(self, path: Path = DBC_PATH) -> None:
        self.database = load_database(path)
        self._specs = {m.name: _message_spec(m) for m in self.database.messages}
        self._names_by_id = {spec.frame_id: name for name, spec in self._specs.items()}
        self._codecs: dict[tuple[str, bool], MessageCodec] = {}

    # -- the contract, derived -------------------------------------------------------------

    @property
    def message_names(self) -> tuple[str, ...]:
        return tuple(self._specs)

    def spec(self, name: str) -> MessageSpec:
        """The message called ``name``; raises :class:`UnknownMessageError` if there is none."""
        try:
            return self._specs[name]
        except KeyError:
            raise UnknownMessageError(
                f'Expected a message of the DBC ({", ".join(self._specs)}), but got "{name}".'
            ) from None

    def spec_by_id(self, frame_id: int) -> MessageSpec | None:
        name = self._names_by_id.get(frame_id)
        return None if name is None else self._specs[name]

    def frame_id(self, name: str) -> int:
        return self.spec(name).frame_id

    def frame_ids(self, names: Iterable[str]) -> frozenset[int]:
        """The identifiers of the messages called ``names``."""
        return frozenset(self.frame_id(name) for name in names)

    def sent_by(self, node: str) -> tuple[str, ...]:
        """Names of the messages the DBC says ``node`` (``ECU``, ``PLANT``) sends."""
        return tuple(name for name, spec in self._specs.items() if node in spec.senders)

    def value_table(self, message: str, signal: str) -> Mapping[int, str]:
        """The DBC's ``VAL_`` table of a signal: raw value → name (empty if it has none).

        Raises
        ------
        UnknownMessageError
            No such message, or no such signal in it.
        """
        self.spec(message)  # raises the unknown-message error
        try:
            found = self.database.get_message_by_name(message).get_signal_by_name(signal)
        except KeyError:
            raise UnknownMessageError(
                f'Expected a signal of message "{message}", but got "{signal}".'
            ) from None
        return MappingProxyType({int(k): str(v) for k, v in (found.choices or {}).items()})

    def value_of(self, message: str, signal: str, name: str) -> int:
        """The raw value the DBC's ``VAL_`` table gives ``name`` for a signal.

        Raises
        ------
        UnknownMessageError
            No such message, signal or value name.
        """
        for value, value_name in self.value_table(message, signal).items():
            if value_name == name:
                return value
        raise UnknownMessageError(
            f'Expected a value name of signal "{signal}" in message "{message}" '
            f'({", ".join(self.value_table(message, signal).values())}), but got "{name}".'
        )

    def message(self, name: str, *, scaling: bool = True) -> MessageCodec:
        """The encoder and decoder of message ``name`` in one view, built once.

        Raises
        ------
        UnknownMessageError
            No message is called ``name``.
        """
        key = (name, scaling)
        codec = self._codecs.get(key)
        if codec is None:
            codec = self._codecs[key] = MessageCodec(self.spec(name), scaling)
        return codec

    # -- by mapping, for tools and tests -------------------------------------------------------

    def encode(
        self, name: str, signals: Mapping[str, float | int], *, scaling: bool = True
    ) -> bytes:
        """Encode one frame from its signals by name (:meth:`MessageCodec.encode_signals`)."""
        return self.message(name, scaling=scaling).encode_signals(signals)

    def decode(self, frame_id: int, data: bytes | bytearray, *, scaling: bool = True) -> RxFrame:
        """Check and decode one received frame of any message; never raises for bad input."""
        name = self._names_by_id.get(frame_id)
        if name is None:
            return RxFrame(RxStatus.UNKNOWN_ID, frame_id, None, EMPTY_SIGNALS,
                           detail=f"id 0x{frame_id:X}")
        return self.message(name, scaling=scaling).decode_frame(data)


@functools.cache
def default_codec() -> Codec:
    """The bench's codec, built once per process."""
    return Codec()
