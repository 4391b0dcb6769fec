"""The table CRC of abs_dbc.e2e computes exactly what cantools' own profile 2 helpers compute."""

from __future__ import annotations

import crccheck
from cantools.autosar.end_to_end import (
    apply_profile2_crc,
    check_profile2_crc,
    compute_profile2_crc,
)
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_dbc.e2e import crc8_autosar, profile2_crc


def test_catalogue_check_value() -> None:
    assert crc8_autosar(b"123456789") == 0xDF


def test_every_single_byte_matches_crccheck() -> None:
    for byte in range(256):
        assert crc8_autosar(bytes([byte])) == crccheck.crc.Crc8Autosar().calc(bytes([byte]))


def test_every_data_id_matches_cantools_on_a_fixed_frame() -> None:
    payload = bytes.fromhex("003d834cc1330700")
    for data_id in range(256):
        assert profile2_crc(payload, data_id) == compute_profile2_crc(payload, data_id)


@settings(max_examples=2000, deadline=None)
@given(payload=st.binary(min_size=2, max_size=8), data_id=st.integers(0, 255))
def test_profile2_matches_cantools_helpers(payload: bytes, data_id: int) -> None:
    crc = profile2_crc(payload, data_id)
    assert crc == compute_profile2_crc(payload, data_id)
    protected = bytes([crc]) + payload[1:]
    assert apply_profile2_crc(payload, data_id) == bytearray(protected)
    assert check_profile2_crc(protected, data_id) is True
    assert check_profile2_crc(bytes([crc ^ 0x01]) + payload[1:], data_id) is False
