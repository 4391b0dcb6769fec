"""The plant's exception root and its few specific errors.

Every error the plant raises derives from :class:`PlantError` (itself under the project's one
root, :class:`abs_dbc.errors.AbsBenchError`), so a node or a command-line tool can turn any of
them into one line on stderr; each also inherits the matching builtin so that
callers who only know Python's own types still catch them. Messages say what was expected and
what came, in the project's wording: ``Expected mass_kg > 0 [kg], but got -450.0``.
"""

from __future__ import annotations

from abs_dbc.errors import AbsBenchError


class PlantError(AbsBenchError):
    """Base of every error raised by ``abs_plant``."""


class ParameterError(PlantError, ValueError):
    """A physical parameter or a surface is out of its valid range or unknown."""


class ScenarioError(PlantError, ValueError):
    """A scenario file, field or command-line string cannot be used as given."""


class CommandError(PlantError, ValueError):
    """A torque command the plant cannot apply at all (not a finite number).

    Finite commands outside 0..T_max are *not* errors: the hydraulic unit saturates them, as a
    real one would. Counting implausible commands is the node's job, not the physics'.
    """


class RunFinishedError(PlantError, RuntimeError):
    """``step()`` was called after the run had already ended."""


class OutputPathError(PlantError, OSError):
    """An output file or directory that cannot be written (checked before the work starts)."""
