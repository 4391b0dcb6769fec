"""The project's exception root, and the wire contract's errors beneath it.

:class:`AbsBenchError` is the one root of every error the project raises: each package's own
root derives from it (:class:`AbsDbcError` here, ``abs_link.errors.LinkError``,
``abs_ecu.errors.EcuError``, ``abs_plant.errors.PlantError``, ``abs_bench.errors.BenchError``),
so a command-line tool turns any of them into one line by catching it alone. It lives here, at
the bottom layer, so that every package can import it. Every error raised by :mod:`abs_dbc`
derives from :class:`AbsDbcError`; each subclass also inherits the builtin it refines (as
python-can's ``CanTimeoutError(CanError, TimeoutError)`` does), so callers may catch either.
"""


class AbsBenchError(Exception):
    """Root of every error the project raises (each package's root derives from it)."""


class AbsDbcError(AbsBenchError):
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
