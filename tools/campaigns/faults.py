"""The fault-schedule axis of a campaign: a hook, refused until the bench can inject faults.

A campaign's ``faults`` axis lists fault schedules, each a list of fault spec strings in the
form ``abs-bench run --fault SPEC`` will take once fault injection has landed (the fault issue:
faults are a property of the transport, the same model on the direct hand-over and on the
real bus). Until then the only schedule a campaign accepts is the empty one, ``[]``; any other
is refused before a run starts, so no campaign can claim to have run faults it did not inject.

The empty schedule is already part of every run's key (``"faults": []``), so the keys of
fault-free runs stay what they are when faults arrive.

Where faults plug in, once they exist:

* :func:`check_fault_schedule`: parse each spec with the fault module's parser (its errors are
  one line naming the spec) instead of refusing;
* :func:`abs_bench.campaigns.execute.run_point`: build the fault-injecting transport from the
  run's ``faults`` (the run's parameters carry them to the worker as plain strings).
"""

from __future__ import annotations

from collections.abc import Sequence

from abs_bench.errors import BenchError

#: The one schedule a campaign can run today: none.
NO_FAULTS: tuple[str, ...] = ()


class FaultsUnavailableError(BenchError):
    """A campaign asked for faults, which this build cannot inject yet."""


def check_fault_schedule(schedule: Sequence[str]) -> None:
    """Accept the empty schedule; refuse any other until fault injection exists.

    Parameters
    ----------
    schedule : sequence of str
        Fault spec strings, one per fault (the future ``--fault`` syntax).

    Raises
    ------
    FaultsUnavailableError
        ``schedule`` is not empty.
    """
    if tuple(schedule) != NO_FAULTS:
        raise FaultsUnavailableError(
            f"Expected no fault schedule (fault injection has not landed in this build, so "
            f"the faults axis takes only []), but got {list(schedule)!r}.")
