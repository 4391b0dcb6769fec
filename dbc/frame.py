"""The unit the pure cores exchange: one classic CAN frame, without any bus object.

The ECU and plant applications take and return :class:`Frame` values; the processes turn
them into :class:`can.Message` and back, and the in-process runner hands them over directly.
Both paths therefore carry the very same bytes, which is what makes a lockstep run over the
bus reproduce an in-process run bit for bit.
"""

from __future__ import annotations

from typing import NamedTuple

import can


class Frame(NamedTuple):
    """A classic CAN frame with a standard 11-bit identifier."""

    arbitration_id: int
    data: bytes

    def to_message(self) -> can.Message:
        return can.Message(arbitration_id=self.arbitration_id, data=self.data, is_extended_id=False)

    @classmethod
    def from_message(cls, message: can.Message) -> Frame:
        return cls(message.arbitration_id, bytes(message.data))
