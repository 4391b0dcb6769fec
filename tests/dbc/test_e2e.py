"""E2E profile 2 (abs_dbc.e2e, on the autosar-e2e package) computes what cantools' helpers do.

cantools' ``compute_/apply_/check_profile2_crc`` are an independent implementation of the same
profile; crccheck's CRC-8/AUTOSAR an independent CRC. The counter's modulus and field agree with
the DBC's counter signals.
"""

from __future__ import annotations

import pytest
from cantools.autosar.end_to_end import (
    apply_profile2_crc,
    check_profile2_crc,
    compute_profile2_crc,
)
from crccheck.crc import Crc8Autosar
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_dbc import default_codec, e2e

DATA_IDS = st.lists(st.integers(0, 255), min_size=16, max_size=16).map(tuple)


def test_catalogue_check_value() -> None:
    # CRC-8/AUTOSAR's check value over "123456789"; profile 2 is that CRC over bytes 1.. and the
    # data ID, so a payload of "?123456789"-less-its-last-byte with data ID '9' gives it too.
    assert Crc8Autosar().calc(b"123456789") == 0xDF
    payload = bytearray(b"\x0012345678")
    ids = e2e.data_id_list(tuple([ord("9")] * 16))
    e2e.protect(payload, ids)
    assert payload[0] == 0xDF


def test_every_data_id_at_every_counter_matches_cantools() -> None:
    for counter in range(16):
        payload = bytearray(bytes.fromhex("003d834cc1330700"))
        payload[1] = (payload[1] & 0xF0) | counter
        for data_id in range(256):
            ids = [0] * 16
            ids[counter] = data_id
            protected = bytearray(payload)
            e2e.protect(protected, e2e.data_id_list(tuple(ids)))
            assert protected[0] == compute_profile2_crc(bytes(payload), data_id)


@pytest.mark.slow
@settings(max_examples=2000, deadline=None)
@given(payload=st.binary(min_size=2, max_size=8), ids=DATA_IDS)
def test_protect_and_check_match_cantools_helpers(payload: bytes, ids: tuple[int, ...]) -> None:
    data_id = ids[payload[1] & 0x0F]
    protected = bytearray(payload)
    e2e.protect(protected, e2e.data_id_list(ids))
    assert protected == apply_profile2_crc(payload, data_id)
    assert e2e.crc_is_intact(protected, bytes(ids)) is True
    assert check_profile2_crc(bytes(protected), data_id) is True
    # Any byte string is judged as cantools judges it.
    assert e2e.crc_is_intact(payload, bytes(ids)) is check_profile2_crc(payload, data_id)


def test_a_flipped_bit_outside_the_counter_is_always_caught() -> None:
    ids = e2e.data_id_list(tuple(range(0x10, 0x20)))
    for counter in range(16):
        frame = bytearray([0, counter, 0x12, 0x34, 0x56, 0x78, 0x9A, 0xBC])
        e2e.protect(frame, ids)
        for bit in range(64):
            if 8 <= bit < 12:  # the counter itself picks another data ID
                continue
            damaged = bytearray(frame)
            damaged[bit // 8] ^= 1 << (bit % 8)
            assert not e2e.crc_is_intact(damaged, ids)


def test_counter_helpers_and_the_dbc_agree() -> None:
    assert [e2e.next_counter(c) for c in (0, 7, 14, 15)] == [1, 8, 15, 0]
    assert e2e.counter_of(b"\x00\xa7") == 7 and e2e.counter_of(b"\x00") is None
    codec = default_codec()
    protected = [name for name in codec.message_names if codec.spec(name).is_e2e_protected]
    assert protected
    for name in protected:
        spec = codec.spec(name)
        assert spec.counter_signal is not None
        counter = spec.signals[spec.counter_signal]
        assert 1 << counter.length == e2e.COUNTER_MODULO
        assert counter.raw_maximum == e2e.COUNTER_MASK
