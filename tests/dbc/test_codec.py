"""The wire contract: DBC round trip, ranges enforced, E2E right, decode never crashes."""

from __future__ import annotations

import math

import cantools
import crccheck
import numpy as np
import pytest
from cantools.autosar.end_to_end import apply_profile2_crc
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_dbc import (
    DBC_PATH,
    Codec,
    CounterMonitor,
    RxStatus,
    SignalValueError,
    UnknownMessageError,
    default_codec,
)
from abs_dbc.codec import SignalSpec, load_database

WHEEL_RADIUS_M = 0.32  # Table III; the slip-resolution proof needs it


@pytest.fixture(scope="module")
def codec() -> Codec:
    return default_codec()


def mid_values(codec: Codec, message: str, *, scaling: bool = True) -> dict[str, float | int]:
    spec = codec.spec(message)
    values: dict[str, float | int] = {}
    for name in spec.payload_signals:
        s = spec.signals[name]
        if scaling:
            raw_mid = (s.raw_minimum + s.raw_maximum) // 2
            values[name] = raw_mid * s.scale + s.offset
        else:
            values[name] = (s.raw_minimum + s.raw_maximum) // 2
    return values


def test_every_message_has_values_named_by_the_dbc(codec: Codec) -> None:
    db = load_database()
    assert set(codec.message_names) == {m.name for m in db.messages}
    for message in db.messages:
        for scaling in (True, False):
            mc = codec.message(message.name, scaling=scaling)
            crc = f"{message.name}_CRC"
            assert mc.Values._fields == tuple(s.name for s in message.signals if s.name != crc)
            assert mc.signal_names == mc.Values._fields == mc.spec.payload_signals


def test_round_trip_load_dump_reload_compare(tmp_path) -> None:  # type: ignore[no-untyped-def]
    db = load_database()
    dumped = tmp_path / "dumped.dbc"
    dumped.write_text(db.as_dbc_string())
    reloaded = cantools.database.load_file(str(dumped), strict=True)
    assert [m.name for m in reloaded.messages] == [m.name for m in db.messages]
    for original in db.messages:
        again = reloaded.get_message_by_name(original.name)
        assert (again.frame_id, again.length, again.cycle_time, again.senders) == (
            original.frame_id,
            original.length,
            original.cycle_time,
            original.senders,
        )
        for s in original.signals:
            t = again.get_signal_by_name(s.name)
            assert (t.start, t.length, t.byte_order, t.is_signed) == (
                s.start,
                s.length,
                s.byte_order,
                s.is_signed,
            )
            assert (t.scale, t.offset, t.minimum, t.maximum, t.unit) == (
                s.scale,
                s.offset,
                s.minimum,
                s.maximum,
                s.unit,
            )
            assert t.choices == s.choices
            assert t.comment == s.comment
        assert again.dbc.attributes.keys() == original.dbc.attributes.keys()
    # The reloaded file encodes the same bytes as the original.
    codec = Codec(dumped)
    for name in codec.message_names:
        values = mid_values(codec, name)
        assert codec.encode(name, values) == default_codec().encode(name, values)


@pytest.mark.parametrize("message", default_codec().message_names)
def test_encode_decode_round_trip_physical_and_raw(codec: Codec, message: str) -> None:
    values = mid_values(codec, message)
    frame = codec.decode(codec.frame_id(message), codec.encode(message, values))
    assert frame.status is RxStatus.OK
    for name, value in values.items():
        assert frame.signals[name] == pytest.approx(value, abs=1e-9)
    raw = mid_values(codec, message, scaling=False)
    payload = codec.encode(message, raw, scaling=False)
    frame = codec.decode(codec.frame_id(message), payload, scaling=False)
    assert frame.status is RxStatus.OK
    assert {k: frame.signals[k] for k in raw} == raw


def _signal_cases() -> list[tuple[str, str]]:
    codec = default_codec()
    return [(m, s) for m in codec.message_names for s in codec.spec(m).payload_signals]


@pytest.mark.parametrize(("message", "signal"), _signal_cases())
def test_every_signal_at_both_ends_and_one_step_past(
    codec: Codec, message: str, signal: str
) -> None:
    spec = codec.spec(message)
    s = spec.signals[signal]
    for end in (s.minimum, s.maximum):
        values = mid_values(codec, message)
        values[signal] = end
        frame = codec.decode(spec.frame_id, codec.encode(message, values))
        assert frame.status is RxStatus.OK
        assert frame.signals[signal] == pytest.approx(end, abs=1e-9)
    for past in (s.minimum - s.scale, s.maximum + s.scale):
        values = mid_values(codec, message)
        values[signal] = past
        with pytest.raises(SignalValueError, match=rf'"{signal}" in message "{message}" within'):
            codec.encode(message, values)
    for past_raw in (s.raw_minimum - 1, s.raw_maximum + 1):
        raw = mid_values(codec, message, scaling=False)
        raw[signal] = past_raw
        with pytest.raises(SignalValueError, match=r"\(raw\), but got"):
            codec.encode(message, raw, scaling=False)


def test_out_of_range_raw_on_the_wire_decodes_as_out_of_range(codec: Codec) -> None:
    # 0xFFFFF in the 20-bit VehicleSpeed field is 1048.575 m/s, beyond the DBC's 0..100 m/s.
    spec = codec.spec("WheelSpeed")
    raw = mid_values(codec, spec.name, scaling=False)
    db_message = load_database().get_message_by_name(spec.name)
    raw["VehicleSpeed"] = (1 << 20) - 1
    payload = bytearray(
        db_message.encode({**raw, "WheelSpeed_CRC": 0}, scaling=False, strict=False)
    )
    counter = payload[1] & 0x0F
    assert spec.e2e_data_ids is not None
    payload[0] = _reference_profile2_crc(bytes(payload), spec.e2e_data_ids[counter])
    frame = codec.decode(spec.frame_id, bytes(payload))
    assert frame.status is RxStatus.OUT_OF_RANGE
    assert "VehicleSpeed" in frame.detail


def test_encode_rejects_missing_unknown_and_non_finite(codec: Codec) -> None:
    values = mid_values(codec, "WheelSpeed")
    del values["VehicleSpeed"]
    with pytest.raises(SignalValueError, match="missing VehicleSpeed"):
        codec.encode("WheelSpeed", values)
    with pytest.raises(SignalValueError, match="unknown Bogus"):
        codec.encode("WheelSpeed", {**mid_values(codec, "WheelSpeed"), "Bogus": 1})
    with pytest.raises(SignalValueError, match="finite"):
        codec.encode("WheelSpeed", {**mid_values(codec, "WheelSpeed"), "VehicleSpeed": math.nan})
    with pytest.raises(SignalValueError, match="raw integer"):
        codec.encode("WheelSpeed", mid_values(codec, "WheelSpeed"), scaling=False)


def test_unknown_message_name_is_a_clear_error(codec: Codec) -> None:
    with pytest.raises(KeyError, match='but got "Nope"'):
        codec.spec("Nope")


# -- E2E profile 2 -----------------------------------------------------------------------------


def _reference_crc8_autosar(data: bytes) -> int:
    """Bitwise CRC-8/AUTOSAR (poly 0x2F, init 0xFF, xorout 0xFF), written from the spec."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x2F) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc ^ 0xFF


def _reference_profile2_crc(payload: bytes, data_id: int) -> int:
    return _reference_crc8_autosar(payload[1:] + bytes([data_id]))


def test_crc8_autosar_known_answer() -> None:
    # The catalogue check value of CRC-8/AUTOSAR over "123456789".
    assert crccheck.crc.Crc8Autosar().calc(b"123456789") == 0xDF
    assert _reference_crc8_autosar(b"123456789") == 0xDF


@pytest.mark.parametrize("message", ["WheelSpeed", "DriverBrakeDemand", "BrakeTorqueCmd"])
@pytest.mark.parametrize("counter", [0, 1, 7, 15])
def test_e2e_crc_matches_an_independent_reference(codec: Codec, message: str, counter: int) -> None:
    spec = codec.spec(message)
    assert spec.e2e_data_ids is not None and spec.counter_signal is not None
    values = mid_values(codec, message)
    values[spec.counter_signal] = counter
    payload = codec.encode(message, values)
    assert payload[1] & 0x0F == counter
    assert payload[0] == _reference_profile2_crc(payload, spec.e2e_data_ids[counter])


def test_e2e_known_answer_frame(codec: Codec) -> None:
    # A fixed frame, so a change of layout, data ID or CRC shows up as a changed byte string.
    payload = codec.encode(
        "WheelSpeed", {"WheelSpeed_Counter": 3, "WheelAngularSpeed": 85.123, "VehicleSpeed": 29.5}
    )
    assert payload.hex() == "3d03834cc1330700"


def test_e2e_messages_are_exactly_the_control_frames(codec: Codec) -> None:
    protected = {n for n in codec.message_names if codec.spec(n).is_e2e_protected}
    assert protected == {"WheelSpeed", "DriverBrakeDemand", "BrakeTorqueCmd",
                         # the four-wheel car's control frames
                         "WheelSpeeds4W", "InertialSensor", "DriverBrakeDemand4W",
                         "BrakeTorqueCmd4W",
                         # the hydraulic modulator's valve command
                         "ValveCmd4W"}
    assert len({codec.spec(n).e2e_data_ids for n in protected}) == 8  # distinct data IDs


def test_every_single_bit_flip_is_caught(codec: Codec) -> None:
    payload = codec.encode("WheelSpeed", mid_values(codec, "WheelSpeed"))
    for bit in range(8 * len(payload)):
        corrupted = bytearray(payload)
        corrupted[bit // 8] ^= 1 << (bit % 8)
        assert codec.decode(0x100, bytes(corrupted)).status is RxStatus.CRC_ERROR, bit


def test_decode_distinguishes_length_id_and_crc(codec: Codec) -> None:
    payload = codec.encode("BrakeTorqueCmd", mid_values(codec, "BrakeTorqueCmd"))
    frame_id = codec.frame_id("BrakeTorqueCmd")
    assert codec.decode(frame_id, payload[:-1]).status is RxStatus.WRONG_LENGTH
    assert codec.decode(frame_id, payload + b"\0").status is RxStatus.WRONG_LENGTH
    assert codec.decode(0x7FF, payload).status is RxStatus.UNKNOWN_ID
    bad = bytes([payload[0] ^ 0xFF]) + payload[1:]
    assert codec.decode(frame_id, bad).status is RxStatus.CRC_ERROR


def test_counter_monitor_repeat_jump_wrap_and_reset() -> None:
    monitor = CounterMonitor()
    assert [monitor.check(c) for c in (14, 15, 0, 1)] == [RxStatus.OK] * 4
    assert monitor.check(1) is RxStatus.COUNTER_REPEATED
    assert monitor.check(3) is RxStatus.COUNTER_JUMP
    assert monitor.check(4) is RxStatus.OK  # one lost frame gives one error
    monitor.reset()
    assert monitor.check(9) is RxStatus.OK
    tolerant = CounterMonitor(max_delta=2)
    assert [tolerant.check(c) for c in (0, 2, 5)] == [
        RxStatus.OK,
        RxStatus.OK,
        RxStatus.COUNTER_JUMP,
    ]
    with pytest.raises(ValueError, match="max_delta"):
        CounterMonitor(0)


# -- resolution and properties --------------------------------------------------------------


def test_slip_from_decoded_values_within_0_001_for_v_at_least_5(codec: Codec) -> None:
    """The wheel-speed resolutions bound the slip error: checked analytically and on a grid.

    λ = 1 − rω/v, so half-LSB rounding errors dω, dv move it by at most
    r·dω/v + (rω/v²)·dv ≤ (r·dω + dv)/v, since rω ≤ v for a braked wheel.
    """
    spec = codec.spec("WheelSpeed")
    d_omega = spec.signals["WheelAngularSpeed"].scale / 2
    d_v = spec.signals["VehicleSpeed"].scale / 2
    assert (WHEEL_RADIUS_M * d_omega + d_v) / 5.0 < 0.001
    worst = 0.0
    for v in (5.0, 5.0004, 5.4321, 7.77777, 12.3456, 29.9995, 30.0, 55.5555, 99.9994):
        for true_slip in (0.0, 0.0005, 0.05, 0.1, 0.1234567, 0.3, 0.77, 0.99, 1.0):
            omega = (1 - true_slip) * v / WHEEL_RADIUS_M
            frame = codec.decode(
                spec.frame_id,
                codec.encode(
                    "WheelSpeed",
                    {"WheelSpeed_Counter": 0, "WheelAngularSpeed": omega, "VehicleSpeed": v},
                ),
            )
            v_d, w_d = frame.signals["VehicleSpeed"], frame.signals["WheelAngularSpeed"]
            worst = max(worst, abs((v_d - WHEEL_RADIUS_M * w_d) / v_d - true_slip))
    assert worst < 0.001


@settings(max_examples=300, deadline=None)
@given(
    v=st.floats(5.0, 100.0),
    slip=st.floats(0.0, 1.0),
    counter=st.integers(0, 15),
)
def test_slip_resolution_property(v: float, slip: float, counter: int) -> None:
    codec = default_codec()
    omega = (1 - slip) * v / WHEEL_RADIUS_M
    frame = codec.decode(
        0x100,
        codec.encode(
            "WheelSpeed",
            {"WheelSpeed_Counter": counter, "WheelAngularSpeed": omega, "VehicleSpeed": v},
        ),
    )
    assert frame.ok and frame.counter == counter
    v_d, w_d = frame.signals["VehicleSpeed"], frame.signals["WheelAngularSpeed"]
    assert abs((v_d - WHEEL_RADIUS_M * w_d) / v_d - slip) < 0.001


@st.composite
def _message_and_raw_values(draw: st.DrawFn) -> tuple[str, dict[str, float | int]]:
    codec = default_codec()
    message = draw(st.sampled_from(codec.message_names))
    spec = codec.spec(message)
    raw = {
        n: draw(st.integers(spec.signals[n].raw_minimum, spec.signals[n].raw_maximum))
        for n in spec.payload_signals
    }
    return message, raw


@settings(max_examples=300, deadline=None)
@given(_message_and_raw_values())
def test_any_in_range_raw_value_round_trips_exactly(
    case: tuple[str, dict[str, float | int]],
) -> None:
    message, raw = case
    codec = default_codec()
    frame = codec.decode(
        codec.frame_id(message), codec.encode(message, raw, scaling=False), scaling=False
    )
    assert frame.ok
    assert {k: frame.signals[k] for k in raw} == raw


@settings(max_examples=500, deadline=None)
@given(
    frame_id=st.sampled_from([0xA0, 0x100, 0x110, 0x300, 0x301, 0x400, 0x401, 0x123]),
    data=st.binary(min_size=0, max_size=8),
)
def test_decode_of_arbitrary_bytes_never_raises(frame_id: int, data: bytes) -> None:
    frame = default_codec().decode(frame_id, data)
    assert isinstance(frame.status, RxStatus)
    assert frame.ok == (frame.status is RxStatus.OK)


def test_dbc_path_is_shipped_with_the_package() -> None:
    assert DBC_PATH.is_file() and DBC_PATH.suffix == ".dbc"


# -- the fast path is cantools, exactly -------------------------------------------------------


def _cantools_encode(message: str, values: dict[str, float | int], *, scaling: bool) -> bytes:
    spec = default_codec().spec(message)
    db_message = load_database().get_message_by_name(message)
    data = dict(values)
    if spec.crc_signal is not None:
        data[spec.crc_signal] = 0
    payload = db_message.encode(data, scaling=scaling, strict=False)
    if spec.e2e_data_ids is not None:
        protected = apply_profile2_crc(payload, spec.e2e_data_ids[payload[1] & 0x0F])
        assert protected is not None
        payload = protected
    return bytes(payload)


@settings(max_examples=400, deadline=None)
@given(_message_and_raw_values())
def test_raw_encoding_equals_cantools(case: tuple[str, dict[str, float | int]]) -> None:
    message, raw = case
    assert default_codec().encode(message, raw, scaling=False) == _cantools_encode(
        message, raw, scaling=False
    )


@st.composite
def _message_and_physical_values(draw: st.DrawFn) -> tuple[str, dict[str, float | int]]:
    codec = default_codec()
    message = draw(st.sampled_from(codec.message_names))
    spec = codec.spec(message)
    values: dict[str, float | int] = {
        n: draw(st.floats(spec.signals[n].minimum, spec.signals[n].maximum))
        for n in spec.payload_signals
    }
    return message, values


@settings(max_examples=400, deadline=None)
@given(_message_and_physical_values())
def test_physical_encoding_equals_cantools(case: tuple[str, dict[str, float | int]]) -> None:
    message, values = case
    assert default_codec().encode(message, values) == _cantools_encode(
        message, values, scaling=True
    )


@settings(max_examples=400, deadline=None)
@given(
    message=st.sampled_from(default_codec().message_names),
    data=st.data(),
    scaling=st.booleans(),
)
def test_decoding_equals_cantools(message: str, data: st.DataObject, scaling: bool) -> None:
    codec = default_codec()
    spec = codec.spec(message)
    payload = bytearray(data.draw(st.binary(min_size=spec.length, max_size=spec.length)))
    if spec.e2e_data_ids is not None:  # make the CRC right, so decoding goes past it
        payload[0] = _reference_profile2_crc(bytes(payload), spec.e2e_data_ids[payload[1] & 0xF])
    frame = codec.decode(spec.frame_id, bytes(payload), scaling=scaling)
    expected = load_database().get_message_by_name(message).decode(
        bytes(payload), scaling=scaling, decode_choices=False
    )
    assert frame.status in (RxStatus.OK, RxStatus.OUT_OF_RANGE)
    assert dict(frame.signals) == expected


# -- values in, values out: the per-frame API -------------------------------------------------


@settings(max_examples=400, deadline=None)
@given(case=_message_and_raw_values())
def test_values_encode_as_the_signals_by_name(case: tuple[str, dict[str, float | int]]) -> None:
    message, raw = case
    codec = default_codec()
    mc = codec.message(message, scaling=False)
    expected = codec.encode(message, raw, scaling=False)
    assert mc.encode(mc.values(**raw)) == expected
    assert mc.pack(**raw) == expected
    assert mc.frame(**raw) == (mc.frame_id, expected)
    assert mc.encode([raw[name] for name in mc.signal_names]) == expected


@pytest.mark.slow
@settings(max_examples=400, deadline=None)
@given(case=_message_and_physical_values(), data=st.data())
def test_physical_values_with_ints_encode_as_cantools(
    case: tuple[str, dict[str, float | int]], data: st.DataObject
) -> None:
    message, values = case
    codec = default_codec()
    spec = codec.spec(message)
    # Ints are physical values too (counters, value tables): draw some as such.
    for name in spec.payload_signals:
        s = spec.signals[name]
        if data.draw(st.booleans()) and math.ceil(s.minimum) <= math.floor(s.maximum):
            values[name] = data.draw(st.integers(math.ceil(s.minimum), math.floor(s.maximum)))
    mc = codec.message(message)
    assert mc.encode(mc.values(**values)) == _cantools_encode(message, values, scaling=True)


_ODD_VALUES = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(1 << 24), 1 << 24),
    st.booleans(),
    st.none(),
    st.text(max_size=2),
    st.floats(-1e6, 1e6).map(np.float64),
    st.integers(-100, 5000).map(np.int64),
)


def _acceptable(signal: SignalSpec, value: object, scaling: bool) -> bool:
    """What the contract takes: a finite number that rounds into the range (raw: a plain int)."""
    if not scaling:
        return type(value) is int and signal.raw_minimum <= value <= signal.raw_maximum
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        return False
    low, high = signal.scaled_open_range
    return low < value < high and (
        signal.raw_minimum <= signal.to_raw(value) <= signal.raw_maximum)


@pytest.mark.slow
@settings(max_examples=600, deadline=None)
@given(
    message=st.sampled_from(default_codec().message_names),
    scaling=st.booleans(),
    data=st.data(),
)
def test_encode_takes_exactly_finite_numbers_in_range(
    message: str, scaling: bool, data: st.DataObject
) -> None:
    codec = default_codec()
    spec = codec.spec(message)
    values = mid_values(codec, message, scaling=scaling)
    for name in data.draw(st.lists(st.sampled_from(spec.payload_signals), max_size=3)):
        values[name] = data.draw(_ODD_VALUES)
    mc = codec.message(message, scaling=scaling)
    if all(_acceptable(spec.signals[n], v, scaling) for n, v in values.items()):
        expected = _cantools_encode(message, values, scaling=scaling)
        assert mc.encode(mc.values(**values)) == expected
        assert mc.frame(**values).data == expected
        assert codec.encode(message, values, scaling=scaling) == expected
    else:
        for attempt in (lambda: mc.encode(mc.values(**values)), lambda: mc.frame(**values),
                        lambda: codec.encode(message, values, scaling=scaling)):
            with pytest.raises(SignalValueError, match=rf'in message "{message}"'):
                attempt()


@pytest.mark.slow
@settings(max_examples=600, deadline=None)
@given(
    message=st.sampled_from(default_codec().message_names),
    scaling=st.booleans(),
    fix_crc=st.booleans(),
    data=st.data(),
)
def test_decode_values_are_the_frames_signals(
    message: str, scaling: bool, fix_crc: bool, data: st.DataObject
) -> None:
    codec = default_codec()
    spec = codec.spec(message)
    length = data.draw(st.sampled_from([spec.length, spec.length, 0, 1, 2, spec.length + 1]))
    payload = bytearray(data.draw(st.binary(min_size=length, max_size=length)))
    if fix_crc and spec.e2e_data_ids is not None and length == spec.length:
        payload[0] = _reference_profile2_crc(bytes(payload), spec.e2e_data_ids[payload[1] & 0xF])
    mc = codec.message(message, scaling=scaling)
    for raw in (bytes(payload), payload):
        status, counter, values = mc.decode(raw)
        frame = codec.decode(spec.frame_id, raw, scaling=scaling)
        assert (status, counter) == (frame.status, frame.counter)
        if frame.signals:
            assert values == tuple(frame.signals[n] for n in mc.signal_names)
            assert values._asdict() == {n: frame.signals[n] for n in mc.signal_names}
        else:
            assert values is None
        assert values is None or all(type(v) is int for v in values) or scaling


def test_message_codecs_are_built_once_and_check_their_arguments(codec: Codec) -> None:
    ws = codec.message("WheelSpeed", scaling=False)
    assert "def pack(WheelSpeed_Counter, WheelAngularSpeed, VehicleSpeed):" in ws.source
    assert codec.message("WheelSpeed", scaling=False) is ws
    assert codec.message("WheelSpeed") is not ws
    assert ws.frame_id == codec.frame_id("WheelSpeed")
    values = ws.values(WheelSpeed_Counter=1, WheelAngularSpeed=2, VehicleSpeed=3)
    assert (values.VehicleSpeed, values[2]) == (3, 3)
    with pytest.raises(SignalValueError, match="missing VehicleSpeed; unknown Bogus"):
        ws.values(WheelSpeed_Counter=1, WheelAngularSpeed=2, Bogus=3)
    with pytest.raises(SignalValueError, match=r'Expected 3 values .* "WheelSpeed", but got 2'):
        ws.encode((1, 2))
    with pytest.raises(UnknownMessageError, match='but got "Nope"'):
        codec.message("Nope")


def test_value_tables_come_from_the_dbc(codec: Codec) -> None:
    assert codec.value_table("PlantTruthKinematics", "Surface")[4] == "SNOW"
    assert codec.value_of("AbsStatus", "FaultCode", "PEDAL_TIMEOUT") == 6
    assert codec.value_table("WheelSpeed", "VehicleSpeed") == {}
    with pytest.raises(UnknownMessageError, match='but got "ICE"'):
        codec.value_of("PlantTruthKinematics", "Surface", "ICE")
    with pytest.raises(UnknownMessageError, match='but got "Bogus"'):
        codec.value_table("AbsStatus", "Bogus")


def test_a_new_message_needs_code_only_where_it_is_sent_and_read(tmp_path) -> None:  # type: ignore[no-untyped-def]
    # The contract grows by its DBC alone: a new message is packed by name where it is produced
    # and read by name where it is consumed, with nothing else to register (no names module, no
    # order tuple, no index lookups).
    text = DBC_PATH.read_text()
    new_message = (
        'BO_ 1026 BrakeTemperature: 2 PLANT\n'
        ' SG_ DiscTemperature : 0|12@1+ (0.25,-40) [-40|983.75] "degC" ECU\n'
        ' SG_ PadWorn : 12|1@1+ (1,0) [0|1] "" ECU\n\n'
    )
    grown = tmp_path / "grown.dbc"
    grown.write_text(text.replace("\n\n\nCM_ ", "\n\n" + new_message + "\nCM_ ", 1))
    codec = Codec(grown)
    frame = codec.message("BrakeTemperature").frame(DiscTemperature=312.5, PadWorn=1)
    status, counter, values = codec.message("BrakeTemperature").decode(frame.data)
    assert (status, counter) == (RxStatus.OK, None)
    assert (values.DiscTemperature, values.PadWorn) == (312.5, 1)
    assert codec.decode(frame.arbitration_id, frame.data).signals == {
        "DiscTemperature": 312.5, "PadWorn": 1}
