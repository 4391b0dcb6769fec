"""AUTOSAR E2E profile 2 as the contract uses it: the CRC, the alive counter and its supervision.

Profile 2 fixes the layout: byte 0 is a CRC-8/AUTOSAR (SAE J1850, polynomial 0x2F, init 0xFF,
final XOR 0xFF) over bytes 1..n−1 followed by a data ID, and the low nibble of byte 1 is a 4-bit
alive counter that picks the data ID out of a list of 16 (the DBC gives each message's list in
its ``E2EDataIDList`` attribute). Everything about the counter — where it sits, its modulus, how
it advances and how a receiver judges its steps — is here and nowhere else.

The CRC is the well-kept ``autosar-e2e`` package's (a C extension): on this project's frames its
``e2e_p02_check`` took 0.21 µs and protecting a frame (copy included) 0.46 µs, against 0.45 µs
for a table-driven CRC in Python, and cantools' ``compute_profile2_crc`` about 7 µs; four CRCs
run per control tick. ``tests/dbc/test_e2e.py`` holds it to cantools' profile 2 helpers, an
independent implementation, on every byte value and on random payloads.
"""

from __future__ import annotations

from typing import Final

from e2e.p02 import e2e_p02_check, e2e_p02_protect

from abs_dbc.errors import SignalValueError
from abs_dbc.rx import RxStatus

#: The alive counter's field: 4 bits in the low nibble of byte 1.
COUNTER_BITS: Final = 4
COUNTER_MODULO: Final = 1 << COUNTER_BITS
COUNTER_MASK: Final = COUNTER_MODULO - 1
#: Bit positions of the CRC (byte 0) and of the counter, as DBC start bits.
CRC_START_BIT: Final = 0
CRC_BITS: Final = 8
COUNTER_START_BIT: Final = 8


def counter_of(data: bytes | bytearray) -> int | None:
    """The alive counter a payload carries (None if it is too short to carry one)."""
    return data[1] & COUNTER_MASK if len(data) >= 2 else None


def next_counter(counter: int) -> int:
    """The counter after ``counter`` (it wraps after 15)."""
    return (counter + 1) & COUNTER_MASK


def data_id_list(ids: tuple[int, ...]) -> bytes:
    """The 16 data IDs (one per counter value) as the bytes the CRC functions take."""
    if len(ids) != COUNTER_MODULO or not all(0 <= i <= 0xFF for i in ids):
        raise SignalValueError(
            f"Expected {COUNTER_MODULO} data IDs within 0..255, but got {list(ids)}."
        )
    return bytes(ids)


def protect(payload: bytearray, data_ids: bytes) -> None:
    """Write the profile 2 CRC into byte 0 of ``payload`` for its counter's data ID."""
    e2e_p02_protect(payload, data_ids, increment_counter=False)


def crc_is_intact(data: bytes | bytearray, data_ids: bytes) -> bool:
    """Whether byte 0 of ``data`` is the profile 2 CRC of the rest (and the counter's data ID)."""
    return bool(e2e_p02_check(data, data_ids, length=0))


class CounterMonitor:
    """Supervises the alive counter of one E2E-protected message stream.

    The first frame is accepted as is; after that the counter must advance by 1 to
    ``max_delta`` (mod 16). 0 is a repeated frame; a larger step means frames were lost.
    A rejected counter still becomes the reference, so one lost frame gives one error, not a
    run of them.

    Parameters
    ----------
    max_delta : int within [1, 15]
        Largest accepted counter step (AUTOSAR's MaxDeltaCounter).
    """

    def __init__(self, max_delta: int = 1) -> None:
        if not 1 <= max_delta < COUNTER_MODULO:
            raise SignalValueError(f"Expected max_delta within 1..15, but got {max_delta}.")
        self.max_delta = max_delta
        self._last: int | None = None

    def reset(self) -> None:
        """Forget the reference, e.g. after a timeout: the next counter is accepted as is."""
        self._last = None

    def check(self, counter: int) -> RxStatus:
        last, self._last = self._last, counter
        if last is None:
            return RxStatus.OK
        delta = (counter - last) % COUNTER_MODULO
        if delta == 0:
            return RxStatus.COUNTER_REPEATED
        if delta > self.max_delta:
            return RxStatus.COUNTER_JUMP
        return RxStatus.OK
