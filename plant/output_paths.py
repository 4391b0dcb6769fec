"""Output files: checked before the work starts, and written so that nothing half-done stays.

A run, a log decode or a table generator may compute for minutes before it writes anything; an
``--out`` that names a file, a read-only place or a pseudo-filesystem such as ``/sys`` must be
refused at once, in one line, not found by a traceback at the end. The checks *try* what the
work will do (create the directory, create a file in it): permission bits say nothing for root
or on ``/sys``, a real attempt does.

Every file the project's commands write goes through :class:`PendingFile` (or its shorthands
:func:`replacing_file`, :func:`replacing_path`, :func:`write_text_replacing`): it is written under
a temporary name in its own directory (created with ``O_EXCL``, so never through a link planted
under that name), flushed to the disk, and renamed over the destination. So

* a symbolic link at the destination is replaced, never followed: run as root in a shared
  directory, a command cannot be made to overwrite a file elsewhere;
* a file is either whole under its name or absent: a full disk, a signal or a crash leaves the
  previous file (or none), never one cut mid-line, and the temporary file is removed;
* a failure is one :class:`~abs_plant.errors.OutputPathError` line naming the file.

A destination that exists and is neither a regular file nor a link (a directory, a device such
as ``/dev/null``, a FIFO) is refused: renaming over it would replace what is not ours.

``abs-plant`` (``--trace``, ``--summary``) and the bench's commands share these functions.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import IO, Any

from abs_plant.errors import OutputPathError

#: Prefix of the probe file created (and removed at once) in a directory to prove it writable.
_PROBE_PREFIX = ".abs-write-check-"
#: Infix of a file being written (``.trace.csv.partial-1a2b3c4d.csv``); see
#: :func:`partial_names`.
_PARTIAL_INFIX = ".partial-"


def writable_directory(path: str | Path, option: str = "--out") -> Path:
    """Create ``path`` (with its parents) if need be and prove that files can be written in it.

    Parameters
    ----------
    path : path
        The output directory.
    option : str
        What the user called it, for the message (``--out``).

    Returns
    -------
    Path
        ``path``, existing and writable.

    Raises
    ------
    OutputPathError
        ``path`` is a file, cannot be created, or refuses a new file.
    """
    directory = Path(path)
    if directory.exists() and not directory.is_dir():
        raise OutputPathError(
            f"Expected {option} to be a directory, but {str(directory)!r} is a file"
        )
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutputPathError(
            f"Expected {option} to be a directory that can be created, but {str(directory)!r} "
            f"cannot: {err.strerror or err}"
        ) from err
    try:
        handle, probe = tempfile.mkstemp(prefix=_PROBE_PREFIX, dir=directory)
    except OSError as err:
        raise OutputPathError(
            f"Expected {option} to be a writable directory, but {str(directory)!r} refuses new "
            f"files: {err.strerror or err}"
        ) from err
    os.close(handle)
    os.unlink(probe)
    return directory


def _kind(mode: int) -> str:
    for test, word in ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return word
    return "not a regular file"


def check_replaceable(path: str | Path, option: str) -> Path:
    """Refuse a destination that exists and is neither a regular file nor a symbolic link.

    Raises
    ------
    OutputPathError
        ``path`` is a directory, a device, a FIFO or a socket (module docstring).
    """
    target = Path(path)
    try:
        mode = os.lstat(target).st_mode
    except FileNotFoundError:
        return target
    except OSError as err:
        raise OutputPathError(f"Expected {option} to be a writable file, but {str(target)!r} "
                              f"cannot be examined: {err.strerror or err}") from err
    if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
        raise OutputPathError(f"Expected {option} to name a regular file, but {str(target)!r} "
                              f"is {_kind(mode)}")
    return target


def writable_file(path: str | Path, option: str) -> Path:
    """Prove that ``path`` can be written, without touching it or what it may point to.

    The parent directory is created if need be and proved writable (the file is written there
    under a temporary name, then renamed over ``path``); ``path`` itself must be absent, a
    regular file or a link (:func:`check_replaceable`).

    Parameters
    ----------
    path : path
        The output file.
    option : str
        What the user called it, for the message (``--trace``).

    Raises
    ------
    OutputPathError
        ``path`` is a directory or another special file, or its directory cannot be written.
    """
    target = check_replaceable(path, option)
    writable_directory(target.parent, f"the directory of {option}")
    return target


def partial_names(name: str) -> str:
    """The glob of the temporary names under which ``name`` is written (``.name.partial-*``),
    for a command that clears its own artefacts, including those a killed run left."""
    return f".{name}{_PARTIAL_INFIX}*"


def _fail(path: Path, err: OSError) -> OutputPathError:
    return OutputPathError(f"Cannot write {str(path)!r}: {err.strerror or err}")


class PendingFile:
    """A file written under a temporary name beside ``path``, renamed over it when done.

    The temporary name ends in the destination's suffix (``.bus.log.partial-1a2b3c4d.log``),
    so a writer that picks its format from the name (python-can's logger, matplotlib) picks
    the right one; ``keep_suffix=False`` drops it, for a directory whose readers take every
    ``*.parquet`` file they find. Use :meth:`commit` when the content is complete,
    :meth:`discard` otherwise.

    Raises
    ------
    OutputPathError
        The destination is not replaceable (:func:`check_replaceable`) or the temporary file
        cannot be created.
    """

    def __init__(self, path: str | Path, option: str = "the output", *,
                 keep_suffix: bool = True) -> None:
        self.path = check_replaceable(path, option)
        name = self.path.name
        suffix = self.path.suffix if keep_suffix else ""
        directory = self.path.parent
        try:
            directory.mkdir(parents=True, exist_ok=True)
            for _ in range(16):
                partial = directory / f".{name}{_PARTIAL_INFIX}{secrets.token_hex(4)}{suffix}"
                try:
                    descriptor = os.open(partial, os.O_WRONLY | os.O_CREAT | os.O_EXCL
                                         | os.O_CLOEXEC, 0o666)
                except FileExistsError:
                    continue
                os.close(descriptor)
                break
            else:  # pragma: no cover - 16 random names taken
                raise FileExistsError(f"no free temporary name beside {self.path}")
        except OSError as err:
            raise _fail(self.path, err) from err
        #: The temporary file (exists, empty, until committed or discarded).
        self.partial = partial
        self.done = False

    def open(self, mode: str = "w", **options: Any) -> IO[Any]:
        """The temporary file opened for writing (``"w"``, ``"wb"``, …)."""
        try:
            return self.partial.open(mode, **options)
        except OSError as err:
            self.discard()
            raise _fail(self.path, err) from err

    def commit(self) -> Path:
        """Flush the temporary file to the disk and rename it over the destination.

        Raises
        ------
        OutputPathError
            Flushing or renaming failed (the temporary file is removed).
        """
        if self.done:
            return self.path
        try:
            descriptor = os.open(self.partial, os.O_RDONLY | os.O_CLOEXEC)
            try:
                os.fsync(descriptor)
            finally:
                os.close(descriptor)
            os.replace(self.partial, self.path)
        except OSError as err:
            self.discard()
            raise _fail(self.path, err) from err
        self.done = True
        with contextlib.suppress(OSError):  # the rename's own durability: best effort
            directory = os.open(self.path.parent, os.O_RDONLY | os.O_DIRECTORY)
            try:
                os.fsync(directory)
            finally:
                os.close(directory)
        return self.path

    def discard(self) -> None:
        """Remove the temporary file (idempotent); the destination stays as it was."""
        if not self.done:
            self.done = True
            with contextlib.suppress(OSError):
                self.partial.unlink()


@contextlib.contextmanager
def replacing_path(path: str | Path, option: str = "the output", *,
                   keep_suffix: bool = True) -> Iterator[Path]:
    """The temporary path to write ``path`` under, for writers that open a file by name.

    Committed when the block ends normally, discarded on any exception; an :class:`OSError`
    raised in the block becomes an :class:`~abs_plant.errors.OutputPathError` naming ``path``.
    ``keep_suffix`` as :class:`PendingFile`.
    """
    pending = PendingFile(path, option, keep_suffix=keep_suffix)
    try:
        yield pending.partial
    except OutputPathError:
        pending.discard()
        raise
    except OSError as err:
        pending.discard()
        raise _fail(pending.path, err) from err
    except BaseException:
        pending.discard()
        raise
    pending.commit()


@contextlib.contextmanager
def replacing_file(path: str | Path, mode: str = "w", *, option: str = "the output",
                   **options: Any) -> Iterator[IO[Any]]:
    """``path`` opened for writing through :class:`PendingFile` (see :func:`replacing_path`)."""
    with replacing_path(path, option) as partial, partial.open(mode, **options) as handle:
        yield handle


def write_text_replacing(path: str | Path, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` whole, or not at all (module docstring)."""
    with replacing_file(path, "w", encoding=encoding) as handle:
        handle.write(text)
    return Path(path)
