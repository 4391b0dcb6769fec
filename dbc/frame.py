"""The unit the pure cores exchange: one CAN frame, without any bus object.

The ECU and plant applications take and return :class:`Frame` values; the processes turn
them into :class:`can.Message` and back, and the in-process runner hands them over directly.
Both paths therefore carry the very same bytes, which is what makes a lockstep run over the
bus reproduce an in-process run bit for bit.

A frame is classic CAN up to 8 data bytes and CAN FD above (the secured WheelSpeed of SecOC,
:mod:`abs_dbc.secoc`): the length says which, and the codec holds the DBC to that rule.
"""

from __future__ import annotations

from typing import NamedTuple

import can

#: Most data bytes a classic CAN frame carries; a longer payload is a CAN FD frame.
CLASSIC_MAX_BYTES = 8


class Frame(NamedTuple):
    """A CAN frame with a standard 11-bit identifier (CAN FD when longer than 8 bytes)."""

    arbitration_id: int
    data: bytes

    def to_message(self) -> can.Message:
        return can.Message(arbitration_id=self.arbitration_id, data=self.data, is_extended_id=False,
                           is_fd=self.is_fd)

    @property
    def is_fd(self) -> bool:
        """Whether this is a CAN FD frame (more than 8 data bytes)."""
        return len(self.data) > CLASSIC_MAX_BYTES

    @classmethod
    def from_message(cls, message: can.Message) -> Frame:
        return cls(message.arbitration_id, bytes(message.data))
