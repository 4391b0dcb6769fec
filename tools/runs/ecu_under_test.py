"""The ECU under test when it is not the bench's own: a command the user names, or one running.

``--ecu-cmd 'CMD …'`` names any program that keeps the bus contract (``docs/bus-contract.md``)
as the ECU of a bus run: the bench starts it as it starts ``abs-ecu`` (under the run's
:class:`~abs_bench.runs.supervise.Supervisor`, inside the sandbox when the run goes there), with
``{interface}`` and ``{channel}`` in CMD replaced by the bus the ECU is on (the fault gateway's
ECU side in a faulted run) and python-can's ``CAN_INTERFACE`` and ``CAN_CHANNEL`` set in its
environment. Nothing of the bench's own ECU options is added to it (tick, watchdog, bus): CMD is
the whole command. ``--ecu external`` names an ECU that is already running on the run's bus: no
process is started, and the bus check before the run lets that ECU's frames through.

Either way the ECU is judged as the bench's own is: by the plant's command accounting (the
run's contract) and by its ``AbsStatus`` frames. It cannot run in-process (there is no
application to hand frames to), nor, for now, with SecOC (its key options are the ECU's own).

:func:`foreign_ecu_spec` builds the run's :class:`~abs_bench.runs.orchestrate.EcuSpec`;
:func:`add_ecu_arguments` adds the two options to a subcommand; :func:`process_bus` finds the
bus an ECU process of a campaign runs on (or re-runs the command inside the sandbox);
:func:`mark_summary` records in ``summary.json`` which ECU ran (instead of the bench
controller's identity, which it did not run).
"""

from __future__ import annotations

import argparse
import os
import shlex
import shutil
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any

from abs_bench.errors import BenchError
from abs_bench.runs.buses import BusSpec, choose_bus
from abs_bench.runs.inprocess import EcuLike
from abs_bench.runs.orchestrate import EcuSpec

#: ``--ecu``: the bench's own ECU (``--controller``, ``--core``) or one already on the bus.
BENCH = "bench"
EXTERNAL = "external"
ECU_CHOICES = (BENCH, EXTERNAL)
#: ``controller`` in the summary (and a campaign's runs) of an ECU named by its command.
ECU_CMD = "ecu-cmd"
#: The supervised process's name (its output: ``ecu.stdout``, ``ecu.stderr``).
PROCESS_NAME = "ecu"
#: The live Cortex-M4 image's program (:mod:`abs_bench.firmware.pil_node`).
LIVE_IMAGE_PROGRAM = "abs-pil-ecu"
#: The fields CMD may name.
_FIELDS = ("interface", "channel")


def add_ecu_arguments(parser: argparse.ArgumentParser) -> None:
    """``--ecu-cmd CMD`` and ``--ecu bench|external`` (module docstring)."""
    parser.add_argument("--ecu-cmd", metavar="CMD",
                        help="run this program as the ECU over the bus instead of abs-ecu "
                             "({interface} and {channel} replaced; CAN_INTERFACE and "
                             "CAN_CHANNEL set); docs/bus-contract.md says what it must do")
    parser.add_argument("--ecu", choices=ECU_CHOICES, default=BENCH,
                        help="bench (default: abs-ecu with --controller and --core) or "
                             "external (an ECU already running on the run's bus)")


def given(args: argparse.Namespace) -> bool:
    """Whether the options name another ECU than the bench's."""
    return bool(getattr(args, "ecu_cmd", None)) or getattr(args, "ecu", BENCH) == EXTERNAL


def _words(template: str) -> list[str]:
    try:
        words = shlex.split(template)
    except ValueError as err:
        raise BenchError(f"Expected --ecu-cmd to be a shell-quoted command, but {err} in "
                         f"{template!r}.") from err
    if not words:
        raise BenchError("Expected a command in --ecu-cmd, but got an empty one.")
    return words


def _program(word: str) -> str:
    """The program's path: as given with a "/", else next to this Python or on the PATH."""
    if "/" in word:
        path = Path(word)
        if not (path.is_file() and os.access(path, os.X_OK)):
            raise BenchError(f"Expected --ecu-cmd's program {word} to be an executable file, "
                             "but it is not.")
        return str(path.absolute())
    beside = Path(sys.executable).parent / word
    if beside.is_file() and os.access(beside, os.X_OK):
        return str(beside)
    found = shutil.which(word)
    if found is None:
        raise BenchError(f"Expected --ecu-cmd's program {word!r} on the PATH, but it is not "
                         "there.")
    return found


def process_bus(args: argparse.Namespace, live: bool, say: Callable[[str], None]
                ) -> BusSpec | int:
    """The bus the ECU process of ``args`` (``--ecu-cmd``, or the Cortex-M4 image when
    ``live``) runs on, as ``--bus`` (default ``auto``) chooses it; where the choice is the
    sandbox, the exit status of the whole command re-run inside it.

    Raises
    ------
    BenchError
        No bus here (the choice named none).
    """
    from abs_bench import sandbox

    choice = choose_bus(args.bus or "auto", say)
    if choice.kind == "sandbox":
        return sandbox.rerun_inside(args.command_line, timeout_s=args.sandbox_timeout, log=say)
    if choice.bus is None:
        raise BenchError(f"Expected a bus for {'--core pil' if live else '--ecu-cmd'} (the "
                         "ECU runs as a process on it), but there is none here.")
    return choice.bus


def command_for(template: str, bus: BusSpec) -> list[str]:
    """CMD's words with ``{interface}`` and ``{channel}`` replaced, its program resolved.

    Raises
    ------
    BenchError
        Unbalanced quotes, an empty command, a field other than those two, or a program that
        cannot be found.
    """
    words = _words(template)
    values = {"interface": bus.interface, "channel": bus.channel}
    argv = []
    for word in words:
        try:
            argv.append(word.format(**values))
        except (KeyError, IndexError, ValueError) as err:
            raise BenchError(f"Expected only {{{'}, {'.join(_FIELDS)}}} as fields in --ecu-cmd, "
                             f"but got {word!r}.") from err
    argv[0] = _program(argv[0])
    return argv


def environment(bus: BusSpec) -> dict[str, str]:
    """This process's environment with python-can's bus variables for ``bus``."""
    return {**os.environ, "CAN_INTERFACE": bus.interface, "CAN_CHANNEL": bus.channel}


def _no_inprocess(_tick_s: float) -> EcuLike:
    raise BenchError("Expected a bus for --ecu-cmd or --ecu external (a program of its own "
                     "cannot run in-process), but the run is in-process: give --bus auto or "
                     "--bus <interface>:<channel>.")


def foreign_ecu_spec(args: argparse.Namespace) -> EcuSpec:
    """The run's ECU from ``--ecu-cmd`` / ``--ecu external`` (checked now: a bad CMD is one line
    before anything is written).

    Raises
    ------
    BenchError
        Both options given, SecOC asked for, or a CMD :func:`command_for` refuses.
    """
    template: str | None = getattr(args, "ecu_cmd", None)
    external = getattr(args, "ecu", BENCH) == EXTERNAL
    if template and external:
        raise BenchError("Expected --ecu-cmd or --ecu external, not both.")
    if getattr(args, "secoc", "off") == "on":
        raise BenchError("Expected --secoc off with --ecu-cmd or --ecu external (the bench "
                         "cannot give another ECU its SecOC key).")
    if external:
        return EcuSpec(name=EXTERNAL, node_command=[], make_app=_no_inprocess, external=True)
    assert template is not None
    return command_ecu_spec(template)


def command_ecu_spec(template: str) -> EcuSpec:
    """The ECU of ``--ecu-cmd template`` (checked now: a bad CMD raises :class:`BenchError`).

    A CMD whose program is ``abs-pil-ecu`` (the Cortex-M4 image under QEMU) is the live image:
    its runs get the image's waits (:mod:`abs_bench.runs.live_pil`), as ``--core pil``'s do.
    """
    command_for(template, BusSpec("socketcan", "vcan0"))

    def launch(bus: BusSpec) -> tuple[list[str], dict[str, str]]:
        return command_for(template, bus), environment(bus)

    words = _words(template)
    return EcuSpec(name=ECU_CMD, node_command=words, make_app=_no_inprocess, launch=launch,
                   live_image=Path(words[0]).name == LIVE_IMAGE_PROGRAM)


def ecu_description(spec: EcuSpec) -> dict[str, Any]:
    """``summary.json``'s ``ecu_under_test``: what ran as the ECU."""
    if spec.external:
        return {"kind": EXTERNAL}
    return {"kind": "command", "command": shlex.join(spec.node_command)}


#: The keys of the bench controller's identity: not true of another ECU.
_BENCH_ECU_KEYS = ("core", "ecu_settings", "rear_axle", "calibration_sha256", "slip_target")


def mark_summary(summary: dict[str, Any], spec: EcuSpec) -> dict[str, Any]:
    """``summary`` of a run whose ECU was ``spec``: the bench controller's identity replaced by
    what ran (``controller`` is ``ecu-cmd`` or ``external``), so ``abs-bench replay`` does not
    take it for the bench's ECU."""
    for key in _BENCH_ECU_KEYS:
        summary.pop(key, None)
    summary["controller"] = spec.name
    summary["ecu_under_test"] = ecu_description(spec)
    return summary


#: A subcommand's refusal of the options where it runs no bus.
Refusal = Callable[[argparse.Namespace], None]


def refuse_without_bus(command: str, why: str) -> Refusal:
    """A check that refuses ``--ecu-cmd``/``--ecu external`` for ``command`` with ``why``."""

    def check(args: argparse.Namespace) -> None:
        if given(args):
            raise BenchError(f"Expected no --ecu-cmd or --ecu external with {command}: {why}.")

    return check
