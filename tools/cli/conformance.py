"""``abs-bench conformance``: judge an ECU program against the bus contract; JUnit XML and Markdown.

``--ecu-cmd 'CMD …'`` names the ECU as ``abs-bench run`` takes it ({interface} and {channel}
replaced, ``CAN_INTERFACE``/``CAN_CHANNEL`` set). The suite starts it afresh for each session
(a healthy one and one per fault case, :mod:`abs_bench.conformance.checks`), so an ECU already
running (``--ecu external``) cannot be judged. CMD must run the ECU as it would run in a car:
its real watchdog, not the long one a lockstep run gives ``abs-ecu``. Over a bus only: ``--bus
auto`` (the default) runs the whole command inside the sandbox where this kernel has no CAN.

``--fw-src DIR`` judges a firmware tree (``docs/porting.md``): the tree built into SIL and run
in the bench's node, ``abs-ecu --fw-src DIR``, with the node's real watchdog.

``--core pil`` judges the Cortex-M4 image live under QEMU on the bus (``abs-pil-ecu``, the
default controller, its real 20 ms watchdog on the target's clock): the ``--ecu-cmd`` of
:func:`abs_bench.runs.live_pil.live_ecu_cmd`, with the image's longer wait for its first frame.

``--vehicle`` names the car whose ECU it is (its messages, its closed-loop stop); the
quarter car by default.

Writes ``conformance.xml`` (JUnit) and ``conformance.md`` into ``--out``, the ECU's output per
session (``ecu-*.stderr``) and the closed-loop stop's run directory beside them. Exit status: 0
every check passed, 1 a check failed, 2 bad input, 3 none failed but one was inconclusive (the
bench's own stimulus stalled in its session on every attempt: run it on a quieter machine).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from typing import Any

from abs_bench import sandbox
from abs_bench.conformance.checks import check_only, run_checks
from abs_bench.conformance.report import verdict_line, write_reports
from abs_bench.errors import BenchError
from abs_bench.runs import ecu_under_test, firmware_tree
from abs_bench.runs.buses import choose_bus
from abs_bench.runs.controllers import DEFAULT_CONTROLLER, PIL_CORE
from abs_bench.runs.live_pil import live_ecu_cmd
from abs_dbc.vehicles import DEFAULT_VEHICLE, VEHICLES
from abs_ecu.c_port import tree_sha256
from abs_plant.output_paths import writable_directory


def _say(line: str) -> None:
    print(f"abs-bench conformance: {line}", file=sys.stderr, flush=True)


def _do_conformance(args: argparse.Namespace) -> int:
    if getattr(args, "ecu", ecu_under_test.BENCH) == ecu_under_test.EXTERNAL:
        raise BenchError("Expected --ecu-cmd, not --ecu external (the suite starts the ECU "
                         "afresh for each of its sessions).")
    if sum(map(bool, (firmware_tree.given(args), args.ecu_cmd, args.core))) > 1:
        raise BenchError("Expected one of --ecu-cmd, --fw-src and --core pil naming the ECU, "
                         "not more.")
    if args.core == PIL_CORE:
        args.ecu_cmd = live_ecu_cmd(DEFAULT_CONTROLLER, args.vehicle)
    if firmware_tree.given(args):
        # The tree in the bench's node, with the node's real watchdog (built now: a tree that
        # does not build is one line before the sandbox boots).
        tree = firmware_tree.build(args.fw_src)
        args.ecu_cmd = shlex.join(["abs-ecu", "--fw-src", str(tree), "--vehicle", args.vehicle,
                                   "-i", "{interface}", "-c", "{channel}"])
    if not args.ecu_cmd:
        raise BenchError("Expected --ecu-cmd 'CMD …', --fw-src DIR or --core pil naming the ECU "
                         "to judge.")
    spec = ecu_under_test.foreign_ecu_spec(args)  # a bad CMD is one line now
    check_only(tuple(args.only or ()))
    if args.bus == "inprocess":
        raise BenchError("Expected a bus for conformance (the ECU is a process on it), but got "
                         "--bus inprocess.")
    choice = choose_bus(args.bus, _say)
    if choice.kind == "inprocess":
        raise BenchError("Expected a bus for conformance, but none can be had here (see above).")
    if choice.kind == "sandbox":
        return sandbox.rerun_inside(args.command_line, timeout_s=args.sandbox_timeout,
                                    log=_say)
    assert choice.bus is not None
    out = writable_directory(args.out)
    results = run_checks(spec, choice.bus, out, progress=None if args.quiet else _say,
                         only=tuple(args.only or ()), vehicle=args.vehicle)
    properties = {"ecu_cmd": shlex.join(spec.node_command), "vehicle": args.vehicle,
                  "bus": str(choice.bus)}
    if firmware_tree.given(args):
        properties["fw_src"] = str(args.fw_src.resolve())
        properties["fw_src_sha256"] = tree_sha256(args.fw_src.resolve())
    paths = write_reports(results, properties, out)
    width = max(len(r.name) for r in results)
    for result in results:
        word = {"pass": "pass", "fail": "FAIL", "inconclusive": "INCONCLUSIVE"}[result.verdict]
        print(f"{word:<12}  {result.name:<{width}}  {result.detail}")
    passed = sum(r.verdict == "pass" for r in results)
    print(f"{passed} of {len(results)} checks passed: {verdict_line(results)}; "
          f"{paths['junit']}, {paths['markdown']}")
    return {"FAIL": 1, "INCONCLUSIVE": 3, "PASS": 0}[verdict_line(results)]


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``conformance`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "conformance",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help=help_line,
    )
    ecu_under_test.add_ecu_arguments(parser)
    firmware_tree.add_fw_src_argument(parser)
    parser.add_argument("--core", choices=(PIL_CORE,),
                        help="pil: judge the Cortex-M4 image live under QEMU on the bus (as "
                             "--ecu-cmd 'abs-pil-ecu --controller flc-vzlc --vehicle V "
                             "-i {interface} -c {channel}')")
    parser.add_argument("--vehicle", choices=tuple(VEHICLES), default=DEFAULT_VEHICLE,
                        help="the car whose ECU CMD is (default quarter-car)")
    parser.add_argument("--bus", default="auto", metavar="BUS",
                        help="auto (default: vcan0, else the sandbox) or <interface>:<channel>")
    parser.add_argument("--out", default="conformance-out", metavar="DIR",
                        help="output directory (default: conformance-out)")
    parser.add_argument("--only", action="append", metavar="CHECK",
                        help="run only the checks whose names start with CHECK (repeatable), "
                             "e.g. fault.pedal or contract.frames")
    parser.add_argument("--quiet", action="store_true", help="no progress lines")
    parser.add_argument("--sandbox-timeout", type=float, default=1800.0, metavar="S",
                        help="with --bus auto in the sandbox: stop it after S seconds")
    parser.set_defaults(func=_do_conformance)
