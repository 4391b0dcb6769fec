"""The fault-schedule axis of a campaign: each run's faults, checked before any run starts.

A campaign's ``faults`` axis lists fault schedules, each a list of fault spec strings in the
form ``abs-bench run --fault SPEC`` takes (:mod:`abs_link.fault_spec`; ``abs-bench sweep
--fault SPEC``, repeatable, is one schedule for every run). A schedule is parsed with the fault
model's own parser when the campaign is built, so a bad spec is one line naming it and nothing
runs.

A run carries its schedule as the spec strings (its parameters, so its key); the worker builds
the faulted scenario from them (:func:`faulted_scenario`) and runs it as ``abs-bench run --bus
inprocess --fault …`` does: the fault model in front of the ECU
(:class:`abs_link.faults.FaultyLink`). The empty schedule is part of every run's key
(``"faults": []``) as it was before faults could run, so the keys of fault-free runs are
unchanged.

Faults need the in-process bus here: over a bus, ``abs-bench run`` puts each node on an
interface of its own with a gateway between (:mod:`abs_bench.faults.link`), which a campaign's
private vcan0 (netns) or a sandbox per run do not set up yet. A faulted run on those buses is
refused before any run, in one line.
"""

from __future__ import annotations

from collections.abc import Sequence

from abs_bench.campaigns import CampaignError
from abs_link.fault_spec import FaultSpecError, parse_fault, parse_faults
from abs_plant.scenario import Scenario

#: The empty schedule: a fault-free run.
NO_FAULTS: tuple[str, ...] = ()
#: The campaign buses a faulted run can take.
FAULT_BUSES: tuple[str, ...] = ("inprocess",)


def check_fault_schedule(schedule: Sequence[str]) -> None:
    """Parse every spec of ``schedule`` with the fault model's parser.

    Parameters
    ----------
    schedule : sequence of str
        Fault spec strings, one per fault (``abs-bench run --fault``'s syntax).

    Raises
    ------
    CampaignError
        A spec that cannot be used: one line naming it and what is wrong.
    """
    for text in schedule:
        try:
            parse_fault(text)
        except FaultSpecError as err:
            raise CampaignError(f"the fault spec {text!r}: {err}") from err


def check_fault_bus(schedule: Sequence[str], bus: str) -> None:
    """Refuse a non-empty schedule on a bus that cannot carry faults (module docstring).

    Raises
    ------
    CampaignError
        ``schedule`` is not empty and ``bus`` is not in :data:`FAULT_BUSES`.
    """
    if tuple(schedule) != NO_FAULTS and bus not in FAULT_BUSES:
        raise CampaignError(f"Expected bus {' or '.join(FAULT_BUSES)} for a run with faults "
                            f"(a campaign's {bus} runs have no fault gateway yet; abs-bench run "
                            f"--fault has), but got bus {bus} with faults {list(schedule)!r}.")


def faulted_scenario(scenario: Scenario, schedule: Sequence[str]) -> Scenario:
    """``scenario`` with ``schedule``'s faults after its own, as ``abs-bench run --fault``
    adds them; ``scenario`` itself without faults.

    Raises
    ------
    FaultSpecError
        A spec that cannot be used (checked already when the campaign was built).
    """
    if not schedule:
        return scenario
    return scenario.replace(faults=(*scenario.faults, *parse_faults(tuple(schedule))))
