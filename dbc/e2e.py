"""AUTOSAR E2E profile 2 CRC: CRC-8/AUTOSAR (SAE J1850, poly 0x2F) over a frame and its data ID.

This computes exactly what cantools' ``cantools.autosar.end_to_end.compute_profile2_crc`` does
for an integer data ID — CRC-8/AUTOSAR (init 0xFF, final XOR 0xFF, not reflected) over bytes
1..n−1 of the payload followed by the data ID — and ``tests/test_dbc_e2e.py`` holds it to that
helper, and to its ``apply_``/``check_profile2_crc``, on every single byte value and on random
payloads and IDs. It exists because that helper builds a generic crccheck engine on every call
and costs about 7 µs per frame, a third of a whole control tick; a table lookup per byte costs
0.2 µs. Four CRCs run every tick (two frames, each encoded and checked), so this is what lets
the bench run many times faster than real time.
"""

from __future__ import annotations

from typing import Final

CRC8_AUTOSAR_POLY: Final = 0x2F
CRC8_AUTOSAR_INIT: Final = 0xFF
CRC8_AUTOSAR_XOR_OUT: Final = 0xFF


def _table(poly: int) -> tuple[int, ...]:
    """Register value after shifting each byte value through the (MSB-first) CRC divider."""
    table = []
    for byte in range(256):
        crc = byte
        for _ in range(8):
            crc = ((crc << 1) ^ poly) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
        table.append(crc)
    return tuple(table)


_TABLE: Final = _table(CRC8_AUTOSAR_POLY)


def crc8_autosar(data: bytes | bytearray) -> int:
    """CRC-8/AUTOSAR of ``data`` (check value over b"123456789": 0xDF)."""
    crc = CRC8_AUTOSAR_INIT
    table = _TABLE
    for byte in data:
        crc = table[crc ^ byte]
    return crc ^ CRC8_AUTOSAR_XOR_OUT


def profile2_crc(payload: bytes | bytearray, data_id: int) -> int:
    """The profile 2 CRC of ``payload`` (whose byte 0 is the CRC field itself) and ``data_id``.

    Parameters
    ----------
    payload : bytes, at least 2 long
    data_id : int within [0, 255]
        The data ID for the frame's counter value (profile 2 picks one of 16 per counter).
    """
    crc = CRC8_AUTOSAR_INIT
    table = _TABLE
    for byte in memoryview(payload)[1:]:
        crc = table[crc ^ byte]
    crc = table[crc ^ data_id]
    return crc ^ CRC8_AUTOSAR_XOR_OUT
