"""The wire contract's exception root and its subclasses.

Every error raised by :mod:`abs_dbc` derives from :class:`AbsDbcError`; each subclass also
inherits the builtin it refines (as python-can's ``CanTimeoutError(CanError, TimeoutError)``
does), so callers may catch either.
"""


class AbsDbcError(Exception):
    """Base of every error raised by the wire contract."""


class DatabaseError(AbsDbcError, ValueError):
    """The DBC file is missing, malformed or breaks one of the contract's own rules."""


class UnknownMessageError(AbsDbcError, KeyError):
    """A message or signal name that the DBC does not define."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0]) if self.args else ""


class SignalValueError(AbsDbcError, ValueError):
    """A value to encode is outside its signal's range, not finite, or missing."""


class BusOpenError(AbsDbcError, OSError):
    """A CAN bus could not be opened with the given or configured interface and channel."""


class SecOCError(AbsDbcError, ValueError):
    """A SecOC key that cannot be used, or a freshness counter that cannot go on."""
