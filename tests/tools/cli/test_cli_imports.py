"""``abs-bench`` imports a subcommand's module only when that subcommand runs.

Each subcommand is an entry of :data:`abs_bench.cli.SUBCOMMANDS`, imported by name as
python-can imports a backend, so ``abs-bench --help`` lists every subcommand without importing
any of their modules, and nothing that only draws (matplotlib) or only runs campaigns (pyarrow,
dask) is imported before it is needed. Each case runs in a fresh interpreter and reads its
``sys.modules`` after the command.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from abs_bench.cli import SUBCOMMANDS, build_parser

#: What a command that neither draws nor runs a campaign must not have imported.
HEAVY = ("matplotlib", "pyarrow", "dask", "skfuzzy")


def imported_after(argv: list[str]) -> tuple[int, str, set[str]]:
    """(exit status, stdout, modules imported) of ``abs-bench argv`` in a fresh interpreter."""
    script = (
        "import json, sys\n"
        "from abs_bench.cli import main\n"
        "try:\n"
        f"    status = main({argv!r})\n"
        "except SystemExit as done:\n"
        "    status = done.code\n"
        "print('\\n' + json.dumps([status, sorted(sys.modules)]))\n"
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=120, check=True)
    head, _, last = done.stdout.rstrip("\n").rpartition("\n")
    status, modules = json.loads(last)
    return int(status or 0), head, set(modules)


def subcommand_modules(modules: set[str]) -> set[str]:
    return {name for name in modules
            if name.startswith("abs_bench.cli.") and name.count(".") == 2}


def test_help_lists_every_subcommand_and_imports_none_of_them() -> None:
    status, out, modules = imported_after(["--help"])
    assert status == 0
    listed = {line.split()[0] for line in out.splitlines() if line.startswith("    ")}
    assert set(SUBCOMMANDS) <= listed
    assert subcommand_modules(modules) == set()
    assert not [name for name in HEAVY if name in modules]


@pytest.mark.slow
@pytest.mark.parametrize("command", ["run", "replay", "sweep", "sandbox"])
def test_a_subcommand_imports_its_own_module_only(command: str) -> None:
    status, out, modules = imported_after([command, "--help"])
    assert status == 0 and f"usage: abs-bench {command}" in out
    assert subcommand_modules(modules) == {f"abs_bench.cli.{SUBCOMMANDS[command][0]}"}
    assert not [name for name in HEAVY if name in modules]


def test_without_a_command_line_every_subcommand_is_there_in_full() -> None:
    parser = build_parser()
    args = parser.parse_args(["run", "--bus", "inprocess", "--no-plots"])
    assert args.command == "run" and args.bus == "inprocess" and args.no_plots
    assert parser.parse_args(["vcan-up"]).command == "vcan-up"


def test_an_unknown_subcommand_is_one_line() -> None:
    done = subprocess.run([sys.executable, "-m", "abs_bench.cli", "nosuch"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "nosuch" in lines[0] and "Traceback" not in done.stderr
