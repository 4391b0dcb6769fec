"""Each message's pack and unpack functions, written out from its signals when the DBC loads.

The codec's hot path runs four times per control tick (two frames, each encoded and decoded), so
it is written out per message, field by field, the way the standard library writes out a
``namedtuple``'s ``__new__``: as source text generated from the description (here the DBC's
:class:`~abs_dbc.codec.SignalSpec`), compiled once. What that buys, measured on WheelSpeed with
keyword arguments (``python -m timeit``-style, this project's 2-core machine): 1.5 µs to pack a
frame, against 3.3 µs through a loop over the fields with a named tuple built first, and 2.1 µs
with a plain tuple; decoding gains alike. The generated text is kept (:attr:`Packer.source`) so
it can be read, and ``tests/dbc/test_codec.py`` holds every function to cantools' own
``Message.encode``/``decode``.

For a WheelSpeed frame in the physical view, ``pack`` reads::

    def pack(WheelSpeed_Counter, WheelAngularSpeed, VehicleSpeed):
        _word = 0
        _x = WheelSpeed_Counter
        if (_type(_x) is not _float and _type(_x) is not _int) or not -0.5 < _x < 15.5:
            return _careful(WheelSpeed_Counter, WheelAngularSpeed, VehicleSpeed)
        _r = _to_raw_0(_x)
        if not 0 <= _r <= 15:
            return _careful(WheelSpeed_Counter, WheelAngularSpeed, VehicleSpeed)
        _word |= (_int(_r) & 15) << 8
        ...
        _payload = _bytearray(_word.to_bytes(8, "little"))
        _protect(_payload, _data_ids)
        _payload = _bytes(_payload)
        return _payload

(``_type``, ``_int`` … are the builtins, under names no signal can take.) ``_to_raw_i`` and
``_to_scaled_i`` are cantools' own conversion functions of each signal, so rounding
and scaling are exactly cantools'. Anything the straight path does not take as it is goes to
``_careful``, the codec's one slow path, which takes a number of another type if it is in range
or raises the first bad value's one-line error.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from abs_dbc import e2e
from abs_dbc.frame import Frame
from abs_dbc.rx import RxStatus

if TYPE_CHECKING:
    from abs_dbc.codec import MessageSpec


@dataclass(frozen=True)
class Packer:
    """The compiled functions of one message and view.

    Attributes
    ----------
    pack : callable
        ``pack(<signal>=value, …)`` (or positionally, in the DBC's order) → payload bytes.
    pack_frame : callable
        The same, as a :class:`~abs_dbc.frame.Frame`.
    unpack : callable
        ``unpack(data)`` → (status, counter, Values or None).
    source : str
        The generated text of all three.
    """

    pack: Callable[..., bytes]
    pack_frame: Callable[..., Frame]
    unpack: Callable[[bytes | bytearray], tuple[RxStatus, int | None, Any]]
    source: str


def _pack_body(spec: MessageSpec, scaling: bool, names: tuple[str, ...]) -> list[str]:
    careful = f"        return _careful({', '.join(names)})"
    lines = ["    _word = 0"]
    for index, name in enumerate(names):
        signal = spec.signals[name]
        lines.append(f"    _x = {name}")
        if scaling:
            low, high = signal.scaled_open_range
            # The comparison is False for NaN; rounding may still land past an end.
            lines += [
                "    if (_type(_x) is not _float and _type(_x) is not _int) "
                f"or not {low!r} < _x < {high!r}:",
                careful,
                f"    _r = _to_raw_{index}(_x)",
                f"    if not {signal.raw_minimum} <= _r <= {signal.raw_maximum}:",
                careful,
                f"    _word |= (_int(_r) & {signal.mask}) << {signal.start_bit}",
            ]
        else:
            lines += [
                "    if _type(_x) is not _int or not "
                f"{signal.raw_minimum} <= _x <= {signal.raw_maximum}:",
                careful,
                f"    _word |= (_x & {signal.mask}) << {signal.start_bit}",
            ]
    little = '"little"'
    if spec.e2e_data_ids is None:
        lines.append(f"    _payload = _word.to_bytes({spec.length}, {little})")
    else:
        lines += [
            f"    _payload = _bytearray(_word.to_bytes({spec.length}, {little}))",
            "    _protect(_payload, _data_ids)",
            "    _payload = _bytes(_payload)",
        ]
    return lines


def _unpack_lines(spec: MessageSpec, scaling: bool, names: tuple[str, ...]) -> list[str]:
    lines = [
        "def unpack(_data):",
        f"    if _len(_data) != {spec.length}:",
        "        return _WRONG_LENGTH, None, None",
    ]
    if spec.e2e_data_ids is not None:
        lines += [
            "    if not _crc_is_intact(_data, _data_ids):",
            "        return _CRC_ERROR, None, None",
            f"    _counter = _data[1] & {e2e.COUNTER_MASK}",
        ]
    else:
        lines.append("    _counter = None")
    lines += ['    _word = _from_bytes(_data, "little")', "    _ok = True"]
    for name, signal in spec.signals.items():  # the DBC's order
        is_value = name in names
        if not is_value and signal.covers_its_field:
            continue  # not a value (the CRC), and no raw value can be out of its range
        lines.append(f"    _r = (_word >> {signal.start_bit}) & {signal.mask}")
        if signal.is_signed:
            lines += [f"    if _r & {signal.sign_bit}:", f"        _r -= {signal.sign_bit << 1}"]
        if not signal.covers_its_field:
            lines += [f"    if not {signal.raw_minimum} <= _r <= {signal.raw_maximum}:",
                      "        _ok = False"]
        if is_value:
            index = names.index(name)
            lines.append(f"    _v{index} = _to_scaled_{index}(_r, False)" if scaling
                         else f"    _v{index} = _r")
    values = ", ".join(f"_v{index}" for index in range(len(names)))
    lines.append(f"    return (_OK if _ok else _OUT_OF_RANGE), _counter, "
                 f"_tuple_new(_Values, ({values},))")
    return lines


def compile_packer(
    spec: MessageSpec, scaling: bool, values_type: Any, careful: Callable[..., bytes]
) -> Packer:
    """Write out and compile ``spec``'s pack and unpack functions (module docstring).

    Parameters
    ----------
    spec : MessageSpec
    scaling : bool
        Physical values (True) or raw integers (False).
    values_type : type
        The named tuple of the values (every signal but the CRC, in the DBC's order).
    careful : callable
        The slow path: takes the values positionally, returns the payload or raises.
    """
    names = spec.payload_signals
    signature = ", ".join(names)
    body = _pack_body(spec, scaling, names)
    source = "\n".join([
        f"def pack({signature}):", *body, "    return _payload", "",
        f"def pack_frame({signature}):",
        *(line.replace("_careful(", "_careful_frame(") for line in body),
        "    return _Frame(_ID, _payload)", "",
        *_unpack_lines(spec, scaling, names), "",
    ])
    namespace: dict[str, Any] = {
        "_careful": careful,
        "_careful_frame": lambda *values: Frame(spec.frame_id, careful(*values)),
        "_protect": e2e.protect, "_crc_is_intact": e2e.crc_is_intact,
        "_data_ids": None if spec.e2e_data_ids is None else e2e.data_id_list(spec.e2e_data_ids),
        "_from_bytes": int.from_bytes, "_tuple_new": tuple.__new__, "_Values": values_type,
        "_Frame": Frame, "_ID": spec.frame_id,
        # Builtins under names no signal can have (the DBC could name one "type").
        "_type": type, "_int": int, "_float": float, "_bytes": bytes, "_bytearray": bytearray,
        "_len": len,
        "_OK": RxStatus.OK, "_OUT_OF_RANGE": RxStatus.OUT_OF_RANGE,
        "_WRONG_LENGTH": RxStatus.WRONG_LENGTH, "_CRC_ERROR": RxStatus.CRC_ERROR,
    }
    for index, name in enumerate(names):
        namespace[f"_to_raw_{index}"] = spec.signals[name].to_raw
        namespace[f"_to_scaled_{index}"] = spec.signals[name].to_scaled
    exec(compile(source, f"<abs_dbc packer of {spec.name}>", "exec"), namespace)
    return Packer(namespace["pack"], namespace["pack_frame"], namespace["unpack"], source)
