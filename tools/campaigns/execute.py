"""One run of a campaign on a worker: the task Dask runs, returning the run's row.

:func:`run_point` takes a task (plain data: the campaign, the run's key and parameters, and the
code identity the key was made with), makes the run the way ``abs-bench run`` would, and returns
the row of :mod:`abs_bench.campaigns.rows`. The run itself (:func:`run_summary_of`) is one of

* **inprocess**: the ECU application and the plant in this process, frames handed over
  (:func:`abs_bench.runs.inprocess.run_inprocess`); the ECU's status frames are watched as they
  pass, no bus log is written (with SecOC on or faults, the run is ``abs-bench run --secoc on
  --fault …``'s own, :func:`abs_bench.runs.orchestrate.run_inprocess_logged`, its logs into a
  scratch directory; the faults from the run's schedule, :mod:`abs_bench.campaigns.faults`);
* **netns**: ``abs-ecu`` and ``abs-plant`` as processes on a vcan0 of this worker thread's own
  (:mod:`abs_bench.campaigns.netns`), as ``abs-bench run --bus socketcan:vcan0`` runs them;
* **sandbox**: the same inside a sandbox kernel booted for this run
  (:mod:`abs_bench.sandbox`; :mod:`abs_bench.campaigns.inside` is what runs in there).

A run that fails with one of the project's errors (it refused, a node failed) is a row with
``status = "failed"`` and the error, returned at once: it would fail the same way again. Other
exceptions propagate, for Dask to retry the task once. A worker whose code differs from the
client's (:mod:`abs_bench.campaigns.keys`) runs nothing and says so in the row.

A run of another vehicle than the quarter car (the campaign's vehicle axis) is that vehicle's
in-process run, its faults in its scenario, as ``abs-bench run --vehicle four-wheel --bus
inprocess [--secoc on]`` makes it; its row has no constant-slip yardsticks (those are the
quarter car's point mass) but ``abs-bench robustness``'s verdict on the run
(:func:`abs_bench.reports.robustness.verdict`: ``robustness_passed``, ``robustness_failed``, the
bound on that road and the distance over it, …), judged on the run's trace before it is
dropped.

The run's ECU runs its slip target (the campaign's slip_target axis, else its vehicle's
default) in every one of them, as ``abs-bench run --slip-target`` gives it: in-process, and over
a bus as the ``abs-ecu`` command's ``--slip-target``; the row's ``slip_target`` says which (the
summary's, which must agree with the run's parameters).

A faulted run's row has the summary's fault keys (``fault_link_…``, ``ecu_frames_logged``,
``frames_lost_by_loggers``, ``scenario_faults``), but for one: the summary's ``faults`` (what
each fault saw and hit) is the row's ``fault_hits``, since ``faults`` is the identity column
naming the schedule (:data:`FAULT_HITS_COLUMN`).
"""

from __future__ import annotations

import io
import json
import os
import resource
import shutil
import socket
import sys
import time
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from abs_bench.campaigns.bounds import constant_slip_run, peak_friction_run
from abs_bench.campaigns.faults import FAULT_BUSES, faulted_scenario
from abs_bench.campaigns.keys import CodeIdentity, this_code
from abs_bench.campaigns.netns import CHANNEL, enter_private_bus
from abs_bench.campaigns.rows import flatten, merge
from abs_bench.campaigns.spec import RunSpec
from abs_bench.errors import BenchError
from abs_bench.runs.buses import BusSpec
from abs_bench.runs.controllers import DEFAULT_CONTROLLER, ecu_spec, make_ecu_app
from abs_bench.runs.ecu_status import EcuStatusWatch
from abs_bench.runs.ecu_under_test import ECU_CMD, command_ecu_spec, mark_summary
from abs_bench.runs.inprocess import run_inprocess
from abs_bench.runs.live_pil import run_live_over_bus
from abs_bench.runs.orchestrate import (
    EcuSpec,
    RunOutcome,
    run_inprocess_logged,
    run_over_bus,
)
from abs_bench.runs.run_summary import add_fault_keys, run_summary
from abs_bench.scratch import make_scratch_directory, scratch_directory
from abs_dbc import Frame
from abs_dbc.errors import AbsDbcError
from abs_dbc.secoc_keys import key_path, load_key
from abs_dbc.vehicles import DEFAULT_VEHICLE
from abs_ecu.errors import EcuError
from abs_plant.errors import PlantError

#: Errors that say the run cannot be made as asked: recorded, not retried.
RUN_ERRORS: tuple[type[Exception], ...] = (BenchError, PlantError, EcuError, AbsDbcError)
#: The bus every bus run uses: the worker's own vcan0 (netns) or the sandbox's.
RUN_BUS = BusSpec("socketcan", CHANNEL)
#: Scratch directories of a run's files (logs, node output), removed after the run; a killed
#: worker's are reclaimed by the next run (:mod:`abs_bench.scratch`).
SCRATCH_PREFIX = "abs-sweep-run-"
#: The row's column for the summary's ``faults`` (per fault: frames seen and hit, first hit).
FAULT_HITS_COLUMN = "fault_hits"


def make_task(campaign: str, run_key: str, spec: RunSpec, code: CodeIdentity) -> dict[str, Any]:
    """The plain-data task for :func:`run_point` (what travels to the worker)."""
    return {"campaign": campaign, "run_key": run_key, "parameters": spec.parameters(),
            "code": code.to_mapping()}


def identity_row(task: Mapping[str, Any], spec: RunSpec | None = None) -> dict[str, Any]:
    """The columns a row has whatever happened: what was asked (a failed run has only these).
    ``spec``: the task's parameters already read, if the caller has them."""
    spec = spec if spec is not None else RunSpec.from_parameters(task["parameters"])
    row: dict[str, Any] = {
        "campaign": task["campaign"],
        "run_key": task["run_key"],
        "status": "failed",
        "error": None,
        **task["code"],
        "bus_mode": spec.bus,
        "secoc_mode": spec.secoc,
        "controller_label": spec.controller_label,
        "settings": json.dumps(dict(spec.settings), sort_keys=True),
        "faults": json.dumps(list(spec.faults)),
    }
    # Another ECU's run names what ran, not the bench's default core it never used, and keeps
    # its command (the report's command that makes the run again needs it).
    core = spec.core if spec.ecu_cmd is None else ECU_CMD
    if spec.ecu_cmd is not None:
        row["ecu_cmd"] = spec.ecu_cmd
    else:
        # What the summary records too (merge checks they agree): with the axis or without.
        row["slip_target"] = spec.slip_target_mode
    return merge(row, flatten({"controller": spec.controller, "core": core,
                               "scenario": spec.scenario.to_mapping()}))


def failed_row(task: Mapping[str, Any], reason: str) -> dict[str, Any]:
    """The row of a run that did not finish, with the reason in one line."""
    row = identity_row(task)
    row["error"] = " ".join(reason.split())
    row["worker"] = _worker()
    row["recorded_at"] = _now()
    return row


def run_point(task: Mapping[str, Any]) -> dict[str, Any]:
    """Make one run (module docstring) and return its row."""
    start = time.perf_counter()
    start_cpu_s = _cpu_s()
    here = this_code()
    asked = CodeIdentity(**task["code"])
    if here != asked:
        differs = [name for name, value in here.to_mapping().items()
                   if asked.to_mapping()[name] != value]
        return failed_row(task, f"the worker's code differs from the client's "
                                f"({', '.join(differs)}: {here.to_mapping()[differs[0]]} here, "
                                f"{asked.to_mapping()[differs[0]]} asked): install the same "
                                "commit on every worker")
    spec = RunSpec.from_parameters(task["parameters"])
    try:
        summary = run_summary_of(spec)
    except RUN_ERRORS as err:
        return failed_row(task, f"{type(err).__name__}: {err}")
    row = identity_row(task, spec)
    row["status"] = "ok"
    row = merge(row, flatten(summary_columns(summary)))
    if spec.vehicle == DEFAULT_VEHICLE:
        _add_yardsticks(row, spec)
    row["task_wall_s"] = time.perf_counter() - start
    row["task_cpu_s"] = _cpu_s() - start_cpu_s
    row["worker"] = _worker()
    row["recorded_at"] = _now()
    return row


def _add_yardsticks(row: dict[str, Any], spec: RunSpec) -> None:
    """The quarter car's constant-slip and peak-friction distances, and the ratio to the first."""
    distance = row.get("stopping_distance_m")
    reference = constant_slip_run(spec.scenario).distance_m
    row["constant_slip_distance_m"] = reference
    row["peak_friction_distance_m"] = peak_friction_run(spec.scenario).distance_m
    row["distance_over_constant_slip"] = None if distance is None else distance / reference


def summary_columns(summary: Mapping[str, Any]) -> dict[str, Any]:
    """The summary with its ``faults`` as :data:`FAULT_HITS_COLUMN` (module docstring)."""
    out = dict(summary)
    if "faults" in out:
        out[FAULT_HITS_COLUMN] = out.pop("faults")
    return out


def run_summary_of(spec: RunSpec) -> dict[str, Any]:
    """The run's ``summary.json`` (as :func:`abs_bench.runs.run_summary.run_summary` builds it).

    Raises
    ------
    BenchError, PlantError, EcuError, AbsDbcError
        The run cannot be made.
    """
    if spec.vehicle != DEFAULT_VEHICLE:
        return vehicle_run_summary(spec)
    secoc_key = secoc_key_of(spec)
    if spec.faults and spec.bus not in FAULT_BUSES:  # the campaign refused it: a stale task
        raise BenchError(f"Expected bus {' or '.join(FAULT_BUSES)} for a run with faults, but "
                         f"got {spec.bus!r}.")
    if spec.ecu_cmd is not None and (spec.bus == "inprocess" or secoc_key is not None):
        raise BenchError(f"Expected bus netns or sandbox and SecOC off for a run with "
                         f"--ecu-cmd, but got bus {spec.bus}, secoc {spec.secoc}.")
    if spec.bus == "inprocess":
        if secoc_key is None and not spec.faults:
            return _inprocess(spec)
        return _inprocess_logged(spec, secoc_key)
    if spec.bus == "netns":
        enter_private_bus()
        return bus_run_summary(spec, secoc_key)
    if spec.bus == "sandbox":
        return _in_own_sandbox(spec, secoc_key)
    raise BenchError(f"Expected a bus among inprocess, netns, sandbox, but got {spec.bus!r}.")


def secoc_key_of(spec: RunSpec) -> Path | None:
    """The worker's SecOC key file for a run with SecOC on (checked: it loads), else None.

    Raises
    ------
    SecOCError
        No usable key on this worker (an :class:`AbsDbcError`: the row says so).
    """
    if spec.secoc != "on":
        return None
    path = key_path().absolute()
    load_key(path)
    return path


def _inprocess_logged(spec: RunSpec, secoc_key: Path | None) -> dict[str, Any]:
    """In-process with SecOC on or faults: ``abs-bench run --bus inprocess [--secoc on]
    [--fault …]``'s run, its logs thrown away."""
    ecu = ecu_spec(spec.controller, spec.core, dict(spec.settings), secoc_key=secoc_key,
                   slip_target=spec.slip_target)
    scenario = faulted_scenario(spec.scenario, spec.faults)
    with scratch_directory(SCRATCH_PREFIX) as work:
        outcome = run_inprocess_logged(scenario, ecu, work / "bus.log", secoc_key=secoc_key)
    summary = run_summary(outcome, scenario, controller=spec.controller, core=spec.core,
                          settings=dict(spec.settings), bus=None, mode="lockstep",
                          slip_target=spec.slip_target)
    return add_fault_keys(summary, outcome, scenario)


class _FrameCount:
    """An in-process run's listener: counts the frames, and hands them to ``watch`` if given.

    A fused run gives it its frames a block at a time
    (:class:`~abs_bench.runs.closed_loop.FrameBlockListener`): a stop has thousands, and a
    call per frame cost a campaign row more than the loop that made them.
    """

    def __init__(self, watch: EcuStatusWatch | None = None) -> None:
        self.frames = 0
        self._watch = watch

    def __call__(self, _t_s: float, frame: Frame, _sender: str) -> None:
        self.frames += 1
        if self._watch is not None:
            self._watch.feed(frame)

    def take_frames(self, block: NDArray[np.void]) -> None:
        self.frames += len(block)
        if self._watch is not None:
            self._watch.feed_block(block["id"], block["data"], block["len"])


def _inprocess(spec: RunSpec) -> dict[str, Any]:
    scenario = spec.scenario
    start = time.perf_counter()
    torque_nm = spec.open_loop_torque_nm
    app = None if torque_nm is not None else make_ecu_app(
        spec.controller, scenario.control_tick_s, spec.core, dict(spec.settings),
        slip_target=spec.slip_target)
    watch = EcuStatusWatch(scenario.control_tick_s)
    listen = _FrameCount(watch)
    result = run_inprocess(scenario, app, listener=listen, open_loop_torque_nm=torque_nm)
    outcome = RunOutcome(result.trace, dict(result.summary), None, listen.frames,
                         time.perf_counter() - start,
                         ecu_status={} if app is None else watch.summary())
    return run_summary(outcome, scenario, controller=spec.controller, core=spec.core,
                       settings=dict(spec.settings), bus=None, mode="lockstep",
                       slip_target=spec.slip_target)


def vehicle_run_summary(spec: RunSpec) -> dict[str, Any]:
    """Another vehicle's in-process run (module docstring): its ``summary.json``, with
    ``robustness``, the verdict on its trace."""
    from abs_bench.reports.robustness import verdict  # the four-wheel car's judge

    if spec.bus != "inprocess":  # the campaign refused it: a stale task
        raise BenchError(f"Expected bus inprocess for the {spec.vehicle} car, but got bus "
                         f"{spec.bus}.")
    scenario = spec.scenario
    secoc_key = secoc_key_of(spec)
    if secoc_key is not None:
        # As `abs-bench run --vehicle … --bus inprocess --secoc on`: both SecOC layers, the
        # bus log (the ECU's SecOC counters are read from it) thrown away.
        ecu = ecu_spec(spec.controller, spec.core, dict(spec.settings), secoc_key=secoc_key,
                       vehicle=spec.vehicle, slip_target=spec.slip_target)
        with scratch_directory(SCRATCH_PREFIX) as work:
            logged = run_inprocess_logged(scenario, ecu, work / "bus.log", secoc_key=secoc_key)
        summary = run_summary(logged, scenario, controller=spec.controller, core=spec.core,
                              settings=dict(spec.settings), bus=None, mode="lockstep",
                              slip_target=spec.slip_target)
        summary["robustness"] = verdict(logged.summary, logged.trace, scenario)
        return summary
    start = time.perf_counter()
    torque_nm = spec.open_loop_torque_nm
    app = None if torque_nm is not None else make_ecu_app(
        spec.controller, scenario.control_tick_s, spec.core, dict(spec.settings),
        vehicle=spec.vehicle, slip_target=spec.slip_target)
    count = _FrameCount()
    result = run_inprocess(scenario, app, listener=count, open_loop_torque_nm=torque_nm)
    outcome = RunOutcome(result.trace, dict(result.summary), None, count.frames,
                         time.perf_counter() - start)
    summary = run_summary(outcome, scenario, controller=spec.controller, core=spec.core,
                          settings=dict(spec.settings), bus=None, mode="lockstep",
                          slip_target=spec.slip_target)
    summary["robustness"] = verdict(result.summary, result.trace, scenario)
    return summary


def pil_row_figures(measured: Mapping[str, Any]) -> dict[str, Any]:
    """What the live image measured (``pil.json``), as a campaign row keeps it: every scalar
    (instructions per tick max, p99 and median, tasks, late tasks, stack, state, virtual and
    wall time …), not the per-tick list or QEMU's command line."""
    return {key: value for key, value in measured.items() if not isinstance(value, list)}


def bus_run_summary(spec: RunSpec, secoc_key: Path | None = None) -> dict[str, Any]:
    """The run as two node processes in lockstep on this thread's vcan0 (netns, sandbox),
    with SecOC on when ``secoc_key`` is given."""
    torque_nm = spec.open_loop_torque_nm
    foreign = None if spec.ecu_cmd is None else command_ecu_spec(spec.ecu_cmd)
    if foreign is not None:
        ecu: EcuSpec | None = foreign
    else:
        ecu = None if torque_nm is not None else ecu_spec(
            spec.controller, spec.core, dict(spec.settings), secoc_key=secoc_key,
            slip_target=spec.slip_target)
    measured: dict[str, Any] | None = None
    with scratch_directory(SCRATCH_PREFIX) as work:
        if ecu is not None and ecu.live_image and foreign is None:
            outcome, measured = run_live_over_bus(spec.scenario, ecu, RUN_BUS, work,
                                                  work / "bus.log", mode="lockstep")
        else:
            outcome = run_over_bus(spec.scenario, ecu, RUN_BUS, work, work / "bus.log",
                                   mode="lockstep", open_loop_torque_nm=torque_nm,
                                   secoc_key=secoc_key)
    if foreign is None:
        summary = run_summary(outcome, spec.scenario, controller=spec.controller,
                              core=spec.core, settings=dict(spec.settings), bus=RUN_BUS,
                              mode="lockstep", slip_target=spec.slip_target)
        if measured is not None:
            summary["pil"] = pil_row_figures(measured)
        return summary
    # The bench controller's identity that run_summary adds is replaced by what ran.
    summary = run_summary(outcome, spec.scenario, controller=DEFAULT_CONTROLLER, core=spec.core,
                          bus=RUN_BUS, mode="lockstep")
    return mark_summary(summary, foreign)


def _in_own_sandbox(spec: RunSpec, secoc_key: Path | None) -> dict[str, Any]:
    """Boot a sandbox for this run, run it there (:mod:`abs_bench.campaigns.inside`)."""
    from abs_bench import sandbox  # only bus runs need it

    # On the host disk, under the sandbox's cache: the sandbox covers /tmp with its own.
    work = sandbox.cache_dir() / "sweep"
    work.mkdir(parents=True, exist_ok=True)
    run_dir = make_scratch_directory("run-", work)
    try:
        spec_path, summary_path = run_dir / "run.json", run_dir / "summary.json"
        spec_path.write_text(json.dumps(spec.parameters()), encoding="utf-8")
        output = io.BytesIO()
        # Generous: a sandbox boots in about a second, the nodes start in a few; a lockstep
        # tick in there takes well under 10 ms.
        timeout_s = 120.0 + 0.01 * spec.scenario.end_tick
        key_argv = [] if secoc_key is None else [str(secoc_key)]
        result = sandbox.run([sys.executable, "-m", "abs_bench.campaigns.inside", str(spec_path),
                              str(summary_path), *key_argv], stdout=output, stderr=output,
                             timeout_s=timeout_s)
        if result.returncode != 0 or not summary_path.is_file():
            said = output.getvalue().decode(errors="replace").strip().splitlines()
            raise BenchError(f"the run in its sandbox exited with status {result.returncode}"
                             + (f": {said[-1]}" if said else ""))
        summary: dict[str, Any] = json.loads(summary_path.read_text(encoding="utf-8"))
        return summary
    finally:
        shutil.rmtree(run_dir, ignore_errors=True)


def _cpu_s() -> float:
    """CPU seconds (user and system) of this process and of its children that have ended: on
    a shared machine a run's cost, where its wall time also counts the others' work."""
    total = 0.0
    for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN):  # µs, where os.times has ticks
        usage = resource.getrusage(who)
        total += usage.ru_utime + usage.ru_stime
    return total


def _worker() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _now() -> str:
    return datetime.now(UTC).isoformat(timespec="milliseconds")
