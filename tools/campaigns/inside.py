"""``python -m abs_bench.campaigns.inside RUN.json SUMMARY.json [SECOC_KEY]``: a campaign run in
a sandbox.

What a worker starts inside a sandbox booted for one run (the campaign's ``sandbox`` bus): it
reads the run's parameters, runs ``abs-ecu`` and ``abs-plant`` in lockstep on the sandbox's
vcan0 (:func:`abs_bench.campaigns.execute.bus_run_summary`) and writes the run's
``summary.json`` where the worker reads it (the sandbox's root is the host's filesystem); with
SECOC_KEY (the worker's key file), SecOC on. A failure is one line on standard error and exit
status 2.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path

from abs_bench.campaigns.execute import RUN_ERRORS, bus_run_summary
from abs_bench.campaigns.spec import RunSpec
from abs_bench.reports.results import write_json

#: What ends the run with one line: the run's own errors, and unreadable or bad files.
_ERRORS: tuple[type[Exception], ...] = (*RUN_ERRORS, OSError, ValueError)


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) not in (2, 3):
        print("usage: python -m abs_bench.campaigns.inside RUN.json SUMMARY.json [SECOC_KEY]",
              file=sys.stderr)
        return 2
    try:
        spec = RunSpec.from_parameters(json.loads(Path(args[0]).read_text(encoding="utf-8")))
        secoc_key = Path(args[2]) if len(args) == 3 else None
        write_json(bus_run_summary(spec, secoc_key), args[1])
    except _ERRORS as err:
        print(f"abs_bench.campaigns.inside: error: {type(err).__name__}: {err}",
              file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
