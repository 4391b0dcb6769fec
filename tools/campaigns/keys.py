"""What a run's result depends on besides its parameters, as hashes: the key of every run.

A run is a function of its parameters (scenario with its seed, controller and settings, core,
bus, faults) and of the code. The code is named three ways, all part of the key:

* **firmware hash**: SHA-256 over the firmware's files — ``ecu/*.py`` (the Python core),
  ``ecu/*.json`` (the fuzzy table and the calibration) and ``ecu/c/*.c``, ``ecu/c/*.h`` (the C
  core) — so a change of table, calibration or either core makes new keys;
* **source hash**: the same over every source and data file of the four packages (codec,
  firmware, plant, bench), so the plant, the codec and the metrics are covered too, with or
  without git;
* **project commit**: ``git rev-parse HEAD`` of the checkout the code runs from, with
  ``+dirty`` when tracked files differ from it; ``unknown`` outside a git checkout.

The hashes are computed once per process. A worker computes its own and refuses a run keyed
with others (:mod:`abs_bench.campaigns.execute`): a cluster whose workers run other code than
the client cannot put their results under the client's keys.
"""

from __future__ import annotations

import functools
import hashlib
import json
import subprocess
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import abs_bench
import abs_dbc
import abs_ecu
import abs_plant

#: Suffixes of the files the source hash covers.
_SOURCE_SUFFIXES = (".py", ".c", ".h", ".json", ".dbc")
#: Directories of generated or cached files, never sources.
_SKIPPED_DIRS = ("__pycache__", "build")


def _package_dir(module: Any) -> Path:
    return Path(module.__file__).resolve().parent


def _digest(root: Path, files: Iterable[Path]) -> str:
    """SHA-256 over (path relative to ``root``, contents) of ``files``, in sorted order."""
    h = hashlib.sha256()
    for path in sorted(files, key=lambda p: p.relative_to(root).as_posix()):
        h.update(path.relative_to(root).as_posix().encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


def firmware_files() -> list[Path]:
    """The files the firmware hash covers (module docstring)."""
    ecu = _package_dir(abs_ecu)
    return [*ecu.glob("*.py"), *ecu.glob("*.json"), *(ecu / "c").glob("*.c"),
            *(ecu / "c").glob("*.h")]


@functools.cache
def firmware_hash() -> str:
    """SHA-256 (hex) of the firmware: table, calibration, Python and C core sources."""
    return _digest(_package_dir(abs_ecu), firmware_files())


@functools.cache
def source_hash() -> str:
    """SHA-256 (hex) of every source and data file of the four packages."""
    h = hashlib.sha256()
    for module in (abs_dbc, abs_ecu, abs_plant, abs_bench):
        root = _package_dir(module)
        files = [p for p in root.rglob("*") if p.suffix in _SOURCE_SUFFIXES and p.is_file()
                 and not any(part in _SKIPPED_DIRS or part.startswith(".")
                             for part in p.relative_to(root).parts[:-1])]
        h.update(module.__name__.encode())
        h.update(_digest(root, files).encode())
    return h.hexdigest()


def _git(root: Path, *args: str) -> str | None:
    try:
        done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True,
                              timeout=30, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return done.stdout.strip() if done.returncode == 0 else None


@functools.cache
def project_commit() -> str:
    """The checkout's commit, ``+dirty`` when tracked files differ; ``unknown`` without git.

    Only a checkout of this project counts: the top level must hold its ``pyproject.toml``
    (an installed copy inside some other repository is not that repository's commit).
    """
    here = _package_dir(abs_bench)
    top = _git(here, "rev-parse", "--show-toplevel")
    if top is None or 'name = "abs-can-bench"' not in _read(Path(top) / "pyproject.toml"):
        return "unknown"
    commit = _git(here, "rev-parse", "HEAD")
    if commit is None:
        return "unknown"
    changed = _git(here, "status", "--porcelain", "--untracked-files=no")
    return commit + ("+dirty" if changed else "")


def _read(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except OSError:
        return ""


@dataclass(frozen=True)
class CodeIdentity:
    """The code a run ran with (module docstring)."""

    firmware_hash: str
    source_hash: str
    project_commit: str

    def to_mapping(self) -> dict[str, str]:
        return {"firmware_hash": self.firmware_hash, "source_hash": self.source_hash,
                "project_commit": self.project_commit}


def this_code() -> CodeIdentity:
    """The code this process runs."""
    return CodeIdentity(firmware_hash(), source_hash(), project_commit())


def run_key(parameters: Mapping[str, Any], code: CodeIdentity) -> str:
    """The run's key: 32 hex digits of SHA-256 over its parameters and the code's identity."""
    text = json.dumps({"parameters": parameters, "code": code.to_mapping()}, sort_keys=True,
                      separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:32]
