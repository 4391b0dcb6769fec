"""The SecOC key file and the freshness master's counter beside it, outside the repository.

A key is 16 random bytes written as 32 hex digits in a file only its owner may read (lines
starting with ``#`` are comments). The bench's development key is made by ``scripts/setup``
(``python -m abs_dbc.secoc_keys generate``) at :func:`default_key_path`:
``$XDG_CONFIG_HOME/abs-can-bench/secoc-dev.key``, else ``~/.config/abs-can-bench/…``. A node
takes another with ``--secoc-key PATH`` or the ``ABS_BENCH_SECOC_KEY`` environment variable.
Both nodes of a run must read the same key.

The freshness of the control loop never repeats for a key: the plant, which owns it
(:mod:`abs_dbc.secoc_nodes`), reserves each run's values from a counter kept in
``<key file>.freshness`` (the next unused value, as text), under an exclusive lock, before the
run starts. A recording from an earlier run therefore carries freshness values no later run
accepts, and two runs at once get disjoint blocks. This is what an ECU's non-volatile freshness
counter does; lose the file and old recordings could verify again, so a new key goes with a new
counter (:func:`generate_key` refuses to overwrite a key).
"""

from __future__ import annotations

import argparse
import fcntl
import os
import secrets
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from abs_dbc.errors import SecOCError
from abs_dbc.secoc import KEY_BYTES

#: Environment variable naming the key file.
KEY_ENV = "ABS_BENCH_SECOC_KEY"
#: The development key's file name, in the bench's configuration directory.
DEV_KEY_NAME = "secoc-dev.key"
#: Suffix of the freshness counter file, beside the key.
FRESHNESS_SUFFIX = ".freshness"
#: The first freshness value a key ever gives out: 0 stays free, so a synchronisation before a
#: run's first frame can say "none sent yet" with the value before it.
FIRST_FRESHNESS = 1


def default_key_path() -> Path:
    """Where the development key lives (``$XDG_CONFIG_HOME`` or ``~/.config``)."""
    base = os.environ.get("XDG_CONFIG_HOME") or str(Path.home() / ".config")
    return Path(base) / "abs-can-bench" / DEV_KEY_NAME


def key_path(option: str | Path | None = None) -> Path:
    """The key file to use: ``option``, else ``$ABS_BENCH_SECOC_KEY``, else the default."""
    if option:
        return Path(option).expanduser()
    from_env = os.environ.get(KEY_ENV)
    return Path(from_env).expanduser() if from_env else default_key_path()


def load_key(path: Path) -> bytes:
    """The 16-byte key in ``path``.

    Raises
    ------
    SecOCError
        No such file, unreadable, or not 32 hex digits: one line saying what to do.
    """
    hint = "make one with `python -m abs_dbc.secoc_keys generate` (scripts/setup does)"
    try:
        text = path.read_text(encoding="ascii")
    except FileNotFoundError:
        raise SecOCError(f"Expected a SecOC key file at {path}, but there is none; "
                         f"{hint}, or give --secoc-key / {KEY_ENV}.") from None
    except (OSError, UnicodeDecodeError) as err:
        raise SecOCError(f"Cannot read the SecOC key file {path}: {err}") from err
    lines = [line.strip() for line in text.splitlines()
             if line.strip() and not line.lstrip().startswith("#")]
    try:
        key = bytes.fromhex(lines[0]) if len(lines) == 1 else b""
    except ValueError:
        key = b""
    if len(key) != KEY_BYTES:
        raise SecOCError(f"Expected the SecOC key file {path} to hold one line of "
                         f"{2 * KEY_BYTES} hex digits, but it does not; {hint}.")
    return key


def generate_key(path: Path) -> bool:
    """Write a new random key to ``path`` (mode 0600) unless a key is there; True if written.

    Raises
    ------
    SecOCError
        The file cannot be written.
    """
    if path.exists():
        load_key(path)  # a file that is there must be a key: say so now, not in a run
        return False
    try:
        path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
        descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
        with os.fdopen(descriptor, "w", encoding="ascii") as handle:
            handle.write("# abs-can-bench SecOC development key (AES-128, hex). Not for cars.\n")
            handle.write(secrets.token_bytes(KEY_BYTES).hex() + "\n")
    except FileExistsError:
        return False  # made meanwhile by another set-up
    except OSError as err:
        raise SecOCError(f"Cannot write the SecOC key file {path}: {err}") from err
    return True


@dataclass(frozen=True)
class FreshnessBlock:
    """Freshness values reserved for one run: ``first`` … ``end - 1``."""

    first: int
    end: int


def reserve_freshness(key_file: Path, count: int, limit: int) -> FreshnessBlock:
    """Reserve ``count`` freshness values of the key in ``key_file`` (module docstring).

    Parameters
    ----------
    key_file : Path
        The key; the counter is ``<key_file>.freshness``.
    count : int >= 1
        Values the run may use.
    limit : int
        One above the largest complete freshness value (2 ** SecOCFreshnessValueLength).

    Raises
    ------
    SecOCError
        The counter file cannot be read or written, holds no number, or the key's freshness
        is used up (a new key is needed).
    """
    counter = key_file.with_name(key_file.name + FRESHNESS_SUFFIX)
    try:
        descriptor = os.open(counter, os.O_RDWR | os.O_CREAT, 0o600)
    except OSError as err:
        raise SecOCError(f"Cannot open the SecOC freshness counter {counter}: {err}") from err
    with os.fdopen(descriptor, "r+", encoding="ascii") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX)
            text = handle.read().strip()
            first = int(text) if text else FIRST_FRESHNESS
            if first < FIRST_FRESHNESS:
                raise ValueError(text)
        except ValueError:
            raise SecOCError(f"Expected the SecOC freshness counter {counter} to hold one "
                             f"number >= {FIRST_FRESHNESS}, but it holds {text!r}.") from None
        except OSError as err:
            raise SecOCError(f"Cannot read the SecOC freshness counter {counter}: {err}") from err
        end = first + count
        if end > limit:
            raise SecOCError(f"The freshness of the SecOC key {key_file} is used up ({first} of "
                             f"{limit}); generate a new key.")
        try:
            handle.seek(0)
            handle.truncate()
            handle.write(f"{end}\n")
            handle.flush()
            os.fsync(handle.fileno())
        except OSError as err:
            raise SecOCError(f"Cannot write the SecOC freshness counter {counter}: {err}") from err
    return FreshnessBlock(first, end)


#: ``--secoc`` values.
SECOC_CHOICES = ("off", "on")


def add_secoc_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``--secoc off|on`` and ``--secoc-key PATH``, the same on every node and the bench."""
    parser.add_argument(
        "--secoc", choices=SECOC_CHOICES, default="off",
        help="authenticate WheelSpeed and BrakeTorqueCmd (SecOC-style CMAC-AES-128, the DBC's "
             "*Secured messages; WheelSpeedSecured is CAN FD): off (default) or on, the same on "
             "both nodes")
    parser.add_argument(
        "--secoc-key", metavar="PATH", default=None,
        help=f"the SecOC key file (default: ${KEY_ENV}, else {default_key_path()}, which "
             "scripts/setup makes)")


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m abs_dbc.secoc_keys generate [--key PATH]``: make the development key."""
    parser = argparse.ArgumentParser(prog="python -m abs_dbc.secoc_keys",
                                     description="The bench's SecOC key file.")
    parser.add_argument("action", choices=("generate", "path"),
                        help="generate: write a new key unless one is there; path: print where "
                             "the key is looked for")
    parser.add_argument("--key", metavar="PATH", help=f"key file (default: ${KEY_ENV}, else "
                        f"{default_key_path()})")
    args = parser.parse_args(argv)
    path = key_path(args.key)
    if args.action == "path":
        print(path)
        return 0
    try:
        made = generate_key(path)
    except SecOCError as err:
        print(f"{parser.prog}: error: {err}", file=sys.stderr)
        return 2
    print(f"{'wrote a new' if made else 'kept the'} SecOC development key {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
