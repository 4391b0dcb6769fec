"""One exception root for the project: every error class derives from ``AbsBenchError``, each
package's root directly, and every other one refines a builtin as well (as python-can's do).

Read from the sources (every ``class …Error``/``…Exception`` in the packages), so a new error
class anywhere is held to it without being imported.
"""

from __future__ import annotations

import ast
import builtins
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("dbc", "link", "ecu", "plant", "tools")
#: The project's root and each package's, which refine no builtin of their own.
PACKAGE_ROOTS = {"AbsDbcError", "LinkError", "EcuError", "PlantError", "BenchError"}
#: Unwinds like KeyboardInterrupt on SIGTERM: deliberately not an error (a BaseException).
NOT_ERRORS = {"TerminatedError"}
BUILTIN_EXCEPTIONS = {name for name, value in vars(builtins).items()
                      if isinstance(value, type) and issubclass(value, BaseException)}
GENERIC = {"BaseException", "Exception"}


def _classes() -> dict[str, tuple[list[str], str]]:
    """Every class of the packages whose name or a base's says it is an exception."""
    found: dict[str, tuple[list[str], str]] = {}
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if not isinstance(node, ast.ClassDef):
                    continue
                bases = [b.id if isinstance(b, ast.Name) else ast.unparse(b).split(".")[-1]
                         for b in node.bases]
                if any(b.endswith(("Error", "Exception")) for b in bases):
                    found[node.name] = (bases, str(path.relative_to(ROOT)))
    return found


CLASSES = _classes()


def _ancestors(name: str) -> set[str]:
    seen: set[str] = set()
    todo = [name]
    while todo:
        for base in CLASSES.get(todo.pop(), ([], ""))[0]:
            if base not in seen:
                seen.add(base)
                todo.append(base)
    return seen


def test_the_scan_sees_the_project_s_errors() -> None:
    assert {"AbsBenchError", *PACKAGE_ROOTS, "FaultSpecError", "RowError"} <= set(CLASSES)


def test_every_package_root_derives_from_the_one_root() -> None:
    for name in PACKAGE_ROOTS:
        assert CLASSES[name][0] == ["AbsBenchError"], (name, CLASSES[name])
    assert CLASSES["AbsBenchError"][0] == ["Exception"]


@pytest.mark.parametrize("name", sorted(set(CLASSES) - NOT_ERRORS - {"AbsBenchError"}))
def test_every_error_is_under_the_root_and_refines_a_builtin(name: str) -> None:
    ancestors = _ancestors(name)
    where = CLASSES[name][1]
    assert "AbsBenchError" in ancestors, f"{name} ({where}) is not under AbsBenchError"
    if name not in PACKAGE_ROOTS:
        refined = (ancestors & BUILTIN_EXCEPTIONS) - GENERIC
        assert refined, f"{name} ({where}) refines no builtin exception"
