"""``abs-bench sandbox -- CMD…``: run a command inside a User-Mode Linux kernel with vcan0 up.

For machines whose kernel has no CAN. The first run provisions the kernel into the cache
directory (``$ABS_BENCH_SANDBOX_DIR``, default ``~/.cache/abs-can-bench/uml``); every run boots a
fresh kernel, runs CMD in the current directory with the caller's environment, relays its output
and exits with its exit status. Run several processes on the same bus by giving one shell command,
e.g. ``abs-bench sandbox -- sh -c 'candump -n 1 vcan0 & sleep 0.2; cansend vcan0 123#11; wait'``.
"""

from __future__ import annotations

import argparse
import sys
from typing import Any

from abs_bench import sandbox
from abs_bench.errors import BenchError


def _log(line: str) -> None:
    print(f"abs-bench sandbox: {line}", file=sys.stderr, flush=True)


def _do_sandbox(args: argparse.Namespace) -> int:
    command: list[str] = list(args.cmd)
    if command[:1] == ["--"]:
        command = command[1:]
    if args.provision_only:
        if command:
            raise BenchError("--provision-only takes no command")
        kernel = sandbox.provision(log=_log)
        print(
            f"user-mode-linux {kernel.package_version} (libc6 {kernel.libc_version}) "
            f"ready in {sandbox.cache_dir()}"
        )
        return 0
    if not command:
        raise BenchError("expected a command to run, as in: abs-bench sandbox -- candump vcan0")
    if args.timeout is not None and args.timeout <= 0:
        raise BenchError(f"expected --timeout > 0 s, but got {args.timeout:g}")
    if args.memory <= 64:
        raise BenchError(f"expected --memory > 64 MiB, but got {args.memory}")
    result = sandbox.run(
        command,
        timeout_s=args.timeout,
        memory_mib=args.memory,
        keep_run_dir=args.keep_run_dir,
        log=_log,
    )
    if args.timing:
        _log(
            f"boot to vcan0 up {result.boot_s:.3f} s, command {result.command_s:.3f} s, "
            f"total {result.total_s:.3f} s (exit status {result.returncode})"
        )
    return result.returncode


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``sandbox`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "sandbox",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help=help_line,
    )
    parser.add_argument(
        "--timing", action="store_true", help="print boot and run times to stderr afterwards"
    )
    parser.add_argument(
        "--timeout", type=float, default=None, metavar="S", help="stop the sandbox after S seconds"
    )
    parser.add_argument(
        "--memory", type=int, default=1024, metavar="MIB", help="sandbox memory (default 1024)"
    )
    parser.add_argument(
        "--keep-run-dir",
        action="store_true",
        help="keep the run directory (init script, outputs, kernel log) for inspection",
    )
    parser.add_argument(
        "--provision-only", action="store_true", help="only provision the kernel, run nothing"
    )
    parser.add_argument(
        "cmd", nargs=argparse.REMAINDER, metavar="-- CMD", help="the command and its arguments"
    )
    parser.set_defaults(func=_do_sandbox)
