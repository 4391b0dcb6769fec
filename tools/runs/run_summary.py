"""``summary.json`` of one run: the plant's summary completed with what the bench knows of the run.

``abs-bench run`` writes it beside each run, ``abs-bench sweep`` turns it into one row of its
Parquet dataset; both build it here, so a campaign's row and a single run's ``summary.json``
carry the same keys with the same meanings: the plant's summary and the metrics
(:func:`abs_bench.reports.results.complete_summary`), what the ECU said of itself, the run's
contract, where it ran (measured), which controller, core and bus, and the scenario.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from abs_bench.reports.vehicles import report_of
from abs_bench.runs.buses import BusSpec
from abs_bench.runs.controllers import NONE, default_slip_target, ecu_identity
from abs_bench.runs.orchestrate import RunOutcome
from abs_bench.sandbox.hostinfo import run_environment
from abs_link.run_contract import lockstep_contract


def run_summary(
    outcome: RunOutcome, scenario: Any, *, controller: str, core: str,
    bus: BusSpec | None, mode: str, slip_target: str | None = None,
    settings: Mapping[str, int] | None = None, rear_axle: str | None = None,
) -> dict[str, Any]:
    """The summary of a finished run (module docstring).

    Parameters
    ----------
    outcome : RunOutcome
        What the run left (trace, the plant's summary, the ECU's status, the frame count).
    scenario : a vehicle's scenario
        The scenario it ran (its vehicle's report adds its figures,
        :mod:`abs_bench.reports.vehicles`).
    controller : str
        The controller's name (``none`` for an open-loop run).
    core : str
        The firmware core, ``python`` or ``c``.
    bus : BusSpec or None
        The bus it ran on; None for an in-process run.
    mode : str
        ``lockstep`` or ``realtime`` (over a bus; ignored in-process and open loop).
    slip_target : str or None
        The ECU's slip-target mode; None: the car's default.
    settings : mapping of str to int, optional
        The controller's settings given for the run (the others its defaults and the
        calibration's); ``ecu_settings`` records them all as the ECU ran them.
    rear_axle : str or None
        Four-wheel: the rear axle given (None: the calibration's).
    """
    summary = report_of(scenario).complete_summary(outcome.summary, outcome.trace, scenario)
    summary.update(outcome.ecu_status)
    if "contract" not in summary:
        # In-process: frames handed over directly; the same accounting, which holds by design.
        summary["contract"] = {**lockstep_contract(
            ticks=int(summary["ticks"]), missed=int(summary.get("missed_commands") or 0),
            late=int(summary.get("late_commands") or 0),
            invalid=int(summary.get("invalid_commands") or 0)), "mode": "inprocess"}
    if outcome.realtime_trial is not None:
        summary["realtime_trial"] = outcome.realtime_trial.to_mapping()
        summary["realtime_forced"] = not outcome.realtime_trial.holds
    summary["environment"] = run_environment(on_bus=bus is not None).to_mapping()
    summary["controller"] = controller
    summary["core"] = core
    summary["vehicle"] = scenario.vehicle
    summary["slip_target"] = slip_target or default_slip_target(scenario.vehicle)
    # Everything else that determines the ECU's commands, for abs-bench replay to use.
    summary.update(ecu_identity(controller, settings, vehicle=scenario.vehicle,
                                rear_axle=rear_axle))
    summary["bus"] = "inprocess" if bus is None else str(bus)
    summary["mode"] = "inprocess" if bus is None else (
        "open-loop" if controller == NONE else mode)
    summary["frames_logged"] = outcome.frames_logged
    summary["wall_time_s"] = outcome.wall_s
    summary["scenario"] = scenario.to_mapping()
    return summary


def add_fault_keys(summary: dict[str, Any], outcome: RunOutcome,
                   scenario: Any) -> dict[str, Any]:
    """``summary`` with a faulted run's keys added after the common ones (unchanged without).

    ``fault_link`` (what carried the faults and what they did to the exchange), ``faults`` (per
    fault: its text, the frames it saw and hit, the first hit [s]), ``ecu_frames_logged`` (the
    ECU side's log) and ``frames_lost_by_loggers``. ``abs-bench run`` and ``abs-bench sweep``
    both add them here, so a faulted row and a faulted run's ``summary.json`` agree.
    """
    if outcome.fault_link:
        summary["fault_link"] = outcome.fault_link
        summary.setdefault("faults", outcome.fault_link.get("faults")
                           or [{"fault": spec.text} for spec in scenario.faults])
        summary["ecu_frames_logged"] = outcome.ecu_frames_logged
        summary["frames_lost_by_loggers"] = outcome.logger_dropped
    return summary
