"""No code path is chosen by changing ``os.environ`` at run time.

A variable such as ``ABS_PLANT_STEPPER`` or ``ABS_CAN_FAST_PATH`` is the user's to set; the
bench's own choices are parameters (``stepper=``, ``node_env=`` for a child's environment).
Changing the process's environment would leak into every thread and child started meanwhile,
so the sources of every package are read here for any write to it.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("dbc", "link", "ecu", "plant", "tools")
_WRITING_METHODS = {"pop", "popitem", "setdefault", "update", "clear", "__setitem__",
                    "__delitem__"}


def _is_environ(node: ast.AST) -> bool:
    return (isinstance(node, ast.Attribute) and node.attr == "environ"
            and isinstance(node.value, ast.Name) and node.value.id == "os")


def environ_writes(tree: ast.AST) -> list[int]:
    """Line numbers of every write to ``os.environ`` (or ``os.putenv``/``os.unsetenv``)."""
    lines = []
    for node in ast.walk(tree):
        targets: list[ast.AST] = []
        if isinstance(node, ast.Assign | ast.AugAssign | ast.Delete):
            targets = list(node.targets) if isinstance(node, ast.Assign | ast.Delete) else [
                node.target]
        if any(isinstance(t, ast.Subscript) and _is_environ(t.value) for t in targets):
            lines.append(node.lineno)
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            func = node.func
            if _is_environ(func.value) and func.attr in _WRITING_METHODS:
                lines.append(node.lineno)
            if (isinstance(func.value, ast.Name) and func.value.id == "os"
                    and func.attr in ("putenv", "unsetenv")):
                lines.append(node.lineno)
    return lines


@pytest.mark.parametrize("snippet", [
    "import os\nos.environ['X'] = '1'\n", "import os\ndel os.environ['X']\n",
    "import os\nos.environ.pop('X', None)\n", "import os\nos.environ.update(X='1')\n",
    "import os\nos.putenv('X', '1')\n", "import os\nos.environ.setdefault('X', '1')\n",
])
def test_the_scan_finds_each_kind_of_write(snippet: str) -> None:
    assert environ_writes(ast.parse(snippet)) == [2]


def test_reading_and_copying_the_environment_is_not_a_write() -> None:
    text = "import os\nx = os.environ.get('X')\nenv = {**os.environ, 'X': '1'}\nenv['Y'] = '2'\n"
    assert environ_writes(ast.parse(text)) == []


@pytest.mark.slow
def test_no_package_writes_the_environment() -> None:
    found = []
    for package in PACKAGES:
        for path in sorted((ROOT / package).rglob("*.py")):
            if "build" in path.relative_to(ROOT).parts:
                continue
            for line in environ_writes(ast.parse(path.read_text(encoding="utf-8"))):
                found.append(f"{path.relative_to(ROOT)}:{line}")
    assert found == []
