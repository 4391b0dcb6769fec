"""``python -m abs_bench.ecu_variants``: the ``abs-ecu`` node with the bench's baselines available.

The firmware's registry :data:`abs_ecu.controller.CONTROLLERS` lists its own variants (the FLC
family). The bench's comparison baselines, ``bang-bang`` and ``pid``, are firmware variants with
the same constructor and step interface (:mod:`abs_ecu.controller_bangbang`,
:mod:`abs_ecu.controller_pid`); until the registry lists them, this launcher adds them to it and
then runs ``abs-ecu``'s own :func:`abs_ecu.node.main` unchanged, so the process is the real ECU
node with every option it has.
"""

from __future__ import annotations

import sys
from typing import Any, cast

from abs_ecu import node
from abs_ecu.controller import CONTROLLERS
from abs_ecu.controller_bangbang import BangBangController
from abs_ecu.controller_pid import PidController


def register_bench_variants() -> None:
    """Add bang-bang and pid to the firmware's registry where it does not have them yet."""
    # The registry's declared value type names the FLC classes only; the baselines satisfy the
    # SlipController protocol and the same constructor signature, which is all make_controller
    # relies on.
    registry = cast(dict[str, Any], CONTROLLERS)
    for variant in (BangBangController, PidController):
        registry.setdefault(variant.name, variant)


def main() -> int:
    register_bench_variants()
    return node.main(sys.argv[1:])


if __name__ == "__main__":
    sys.exit(main())
