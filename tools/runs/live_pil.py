"""A bus run of the live Cortex-M4 image (``--core pil``) and what the target measured.

``abs-pil-ecu`` (:mod:`abs_bench.firmware.pil_node`) writes the target's own figures (tasks,
instructions per control tick, stack painting, whether it kept real time) into ``pil.json``
beside the run's summary when it stops; every command that runs the image over a bus (``run``,
``compare``, ``faults``) goes through :func:`run_live_over_bus`, which asks for that file and
reads it, so each of their summaries carries the run's ``pil``.

The image is slower to come up and to answer than ``abs-ecu``: ``abs-pil-ecu`` starts QEMU,
and the target takes a frame at its next SysTick task, under QEMU's pacing. Where the host is
loaded (the sandbox, other jobs) an answer can take longer than the plant's default 200 ms
reply timeout (a faulted run's 100 ms) and a run longer than the budget for ``abs-ecu``; an
answer that misses the timeout is late, and in lockstep every answer after it is late by a
tick. So the plant waits longer for the target (:data:`REPLY_TIMEOUT_MS`, a faulted run too:
a silence then costs that much wall time a tick), waits longer for its first frame
(:data:`FIRST_FRAME_WAIT_S`: QEMU and the bridge starting on a loaded host took more than the
plant's default 10 s), and is taken to hang only after a budget for the image.

Every run of the image over a bus gets these waits, whichever command names it: the spec of
:func:`~abs_bench.runs.controllers.ecu_spec` for the ``pil`` core and that of ``--ecu-cmd
'abs-pil-ecu …'`` (:func:`~abs_bench.runs.ecu_under_test.command_ecu_spec`) are both
``live_image``, and :func:`~abs_bench.runs.orchestrate.run_over_bus` asks :func:`plant_waits`
for them (``sweep``, ``r13`` and the conformance suite's closed-loop stop too); the
conformance suite's own sessions wait :func:`first_frame_wait_s` for the first frame.
"""

from __future__ import annotations

import shlex
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from abs_bench.errors import BenchError
from abs_bench.firmware.pil_node import read_report
from abs_bench.runs.buses import BusSpec
from abs_bench.runs.controllers import PIL_CORE, ecu_spec
from abs_bench.runs.orchestrate import EcuSpec, RunOutcome, run_over_bus

#: The live image's measurements, beside the run's summary.json.
REPORT_NAME = "pil.json"
#: The lockstep plant's wait for the target's answer to a tick [ms] (abs-plant's option).
REPLY_TIMEOUT_MS = 500
#: The plant's wait for the target's first frame before tick 0 [s] (abs-plant's
#: --ecu-wait-s), within the start-up budget below.
FIRST_FRAME_WAIT_S = 60.0
#: The plant's budget: the image's start-up, then per control tick [s].
START_BUDGET_S = 120.0
TICK_BUDGET_S = 0.2
#: How long abs-pil-ecu may take to stop the target and write its report [s] (it gives QEMU
#: 15 s of its own, pil_node._STOP_S).
STOP_GRACE_S = 20.0


@dataclass(frozen=True)
class PlantWaits:
    """What :func:`~abs_bench.runs.orchestrate.run_over_bus` gives a run of the live image."""

    #: abs-plant's options: the reply timeout and the wait for the first frame.
    plant_extra: tuple[str, ...]
    #: The plant's budget before it is taken to hang [s].
    plant_timeout_s: float
    #: How long abs-pil-ecu may take to end after SIGTERM [s].
    stop_grace_s: float


def plant_waits(scenario: Any) -> PlantWaits:
    """The waits of a run of ``scenario`` (any vehicle's: its ``end_tick``) with the live
    image (module docstring)."""
    return PlantWaits(("--reply-timeout-ms", str(REPLY_TIMEOUT_MS),
                       "--ecu-wait-s", f"{FIRST_FRAME_WAIT_S:g}"),
                      START_BUDGET_S + TICK_BUDGET_S * int(scenario.end_tick), STOP_GRACE_S)


def first_frame_wait_s(spec: EcuSpec, default_s: float) -> float:
    """How long to wait for ``spec``'s first frame: ``default_s``, or the live image's
    :data:`FIRST_FRAME_WAIT_S` if longer."""
    return max(default_s, FIRST_FRAME_WAIT_S) if spec.live_image else default_s


def stop_grace_s(spec: EcuSpec, default_s: float) -> float:
    """How long ``spec``'s process may take to end after SIGTERM: ``default_s``, or the live
    image's :data:`STOP_GRACE_S` if longer (abs-pil-ecu stops QEMU, then writes its report)."""
    return max(default_s, STOP_GRACE_S) if spec.live_image else default_s


def live_ecu_cmd(controller: str, vehicle: str, *, actuator: str | None = None) -> str:
    """The ``--ecu-cmd`` template of the live image running ``controller`` for ``vehicle``:
    what ``--core pil`` means to ``conformance``, which starts every ECU through its command
    (with its real watchdog: none of the lockstep options the bench gives its own ECU). The
    image's own checks are :func:`~abs_bench.runs.controllers.ecu_spec`'s.

    Raises
    ------
    BenchError
        What the live image does not offer (a valve-commanding actuator …).
    """
    spec = ecu_spec(controller, PIL_CORE, vehicle=vehicle, actuator=actuator)
    assert spec is not None, "the live image runs a controller"
    return shlex.join([*spec.node_command, "-i", "{interface}", "-c", "{channel}"])


def run_live_over_bus(scenario: Any, spec: EcuSpec, bus: BusSpec, out_dir: Path,
                      log_path: Path, **options: Any) -> tuple[RunOutcome, dict[str, Any]]:
    """:func:`~abs_bench.runs.orchestrate.run_over_bus` with ``spec`` an ``abs-pil-ecu`` (as
    :func:`~abs_bench.runs.controllers.ecu_spec` gives it for the ``pil`` core), and what the
    target measured (:func:`abs_bench.firmware.pil_node.read_report`).

    Raises
    ------
    BenchError
        The run's, or ``abs-pil-ecu`` wrote no report.
    """
    assert spec.live_image, "run_live_over_bus takes the live image's spec"
    report = out_dir / REPORT_NAME
    report.unlink(missing_ok=True)
    extra = [*(options.pop("ecu_extra", None) or []), "--report", str(report)]
    # run_over_bus gives the plant the live image's waits (spec.live_image).
    outcome = run_over_bus(scenario, spec, bus, out_dir, log_path, ecu_extra=extra, **options)
    if not report.is_file():
        raise BenchError(f"Expected the live image's report {report}, but abs-pil-ecu wrote "
                         "none (see abs-ecu.stderr).")
    return outcome, read_report(report)
