"""The firmware's exception root: every error ``abs_ecu`` raises derives from :class:`EcuError`.

Errors are raised only at configuration time (loading the fuzzy table, initialising a filter with
out-of-range coefficients). The per-tick control path never raises: it saturates, clamps and
reports faults through its outputs, as firmware must.
"""


class EcuError(Exception):
    """Base of all firmware errors; the CLI prints its message as one line and exits non-zero."""


class FuzzyTableError(EcuError, ValueError):
    """The fuzzy lookup table file is missing, malformed, or fails its shape or hash check."""


class LagConfigError(EcuError, ValueError):
    """A lag compensator was initialised with a coefficient outside its proven-safe range."""
