"""The bench's exception root: every error a bench command reports to the user derives from it."""

from abs_dbc.errors import AbsBenchError


class BenchError(AbsBenchError):
    """Base of all bench errors; the CLI prints its message as one line and exits non-zero."""


class TerminatedError(BaseException):
    """SIGTERM or SIGHUP arrived: unwind like Ctrl-C, so every ``with`` stops what it started.

    A :class:`BaseException`, as :class:`KeyboardInterrupt` is, so that no ``except Exception``
    on the way swallows it; the CLI turns it into one line and exit status 128 + the signal.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum
