"""The firmware's exception root: every error ``abs_ecu`` raises derives from :class:`EcuError`.

Errors are raised only at configuration time (loading the fuzzy table or the calibration,
choosing a controller and its settings, initialising a filter with out-of-range coefficients)
or for a helper called outside its domain, which is a programming error. The per-tick control
path never raises on input: it saturates, clamps and reports faults through its outputs, as
firmware must.

As python-can does with its exceptions, each subclass also inherits the builtin it stands for
(``ValueError``, ``KeyError``), so a caller may catch either; the command line catches
:class:`EcuError` and prints its message as one line.
"""

from abs_dbc.errors import AbsBenchError


class EcuError(AbsBenchError):
    """Base of all firmware errors; the CLI prints its message as one line and exits non-zero."""


class FuzzyTableError(EcuError, ValueError):
    """The fuzzy lookup table file is missing, malformed, or fails its shape or hash check."""


class LagConfigError(EcuError, ValueError):
    """A lag compensator was initialised with a coefficient outside its proven-safe range."""


class FixedPointDomainError(EcuError, ValueError):
    """An integer helper was called outside its domain (a divisor <= 0, a negative shift)."""


class FloatConversionError(EcuError, ValueError):
    """A float given at configuration time cannot become an integer (NaN, or infinite)."""


class ConfigurationError(EcuError, ValueError):
    """A firmware module was built with a configuration outside its domain (e.g. a tick <= 0)."""


class SettingsError(EcuError, ValueError):
    """A controller variant's setting is unknown, not an integer, or outside its range."""


class UnknownControllerError(EcuError, KeyError):
    """No controller variant has the requested name."""

    def __str__(self) -> str:
        # KeyError quotes its argument; the message is meant to be read as a sentence.
        return str(self.args[0]) if self.args else ""


class NoCMirrorError(EcuError, TypeError):
    """A Python controller has no counterpart in the C firmware (nothing to compare it with)."""
