"""The bench's exception root: every error a bench command reports to the user derives from it."""


class BenchError(Exception):
    """Base of all bench errors; the CLI prints its message as one line and exits non-zero."""
