"""The link's exception root: every error ``abs_link`` raises derives from :class:`LinkError`.

Each subclass also inherits the builtin it refines, so callers that know only Python's own
types still catch them (``FaultSpecError`` is a ``ValueError``).
"""

from abs_dbc.errors import AbsBenchError


class LinkError(AbsBenchError):
    """Base of every error raised by the link (tick protocol, transports, fault model)."""


class EcuSilentError(LinkError, TimeoutError):
    """Lockstep: the ECU left so many ticks in a row unanswered that it is taken to be gone."""
