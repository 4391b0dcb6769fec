"""Reading the firmware's versioned data files: the packaged copy, or one the caller names.

The fuzzy table and the calibration are generated offline and shipped inside ``abs_ecu`` as
JSON; both loaders read them the same way and verify their own content afterwards.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def read_data_file(packaged_name: str, path: Path | None) -> tuple[str, str]:
    """The text of ``path``, or of the packaged file ``packaged_name`` when ``path`` is None.

    Returns
    -------
    text : str
    source : str
        What was read, for error messages.

    Raises
    ------
    OSError
        The file cannot be read (the loaders turn it into their own error).
    """
    if path is None:
        return resources.files("abs_ecu").joinpath(packaged_name).read_text("utf-8"), packaged_name
    return path.read_text("utf-8"), str(path)
