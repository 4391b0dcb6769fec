"""The campaign benchmark prints no rate for runs that failed.

A cluster whose workers run other code than the client (the tree edited while the benchmark ran)
refuses every run at once; the scaling table then showed 448 runs/s, ×9.04 the first, for 2000
runs that had all failed. A figure of failed runs measures nothing: the benchmark stops with the
first error instead."""

from __future__ import annotations

import pytest

from abs_bench.campaigns import benchmark
from abs_bench.campaigns.schedule import CampaignOutcome


def test_failed_runs_stop_the_benchmark_with_the_first_error() -> None:
    outcome = CampaignOutcome(planned=3, done=1, failed=2,
                              errors=["the worker's code differs from the client's"])
    with pytest.raises(SystemExit, match=r"Expected every run of the cluster to finish, but 2 of "
                                         r"3 failed \(the first: the worker's code differs"):
        benchmark._every_run_finished(outcome, "the cluster")


def test_an_interrupted_campaign_is_no_figure_either() -> None:
    with pytest.raises(SystemExit, match="interrupted"):
        benchmark._every_run_finished(CampaignOutcome(planned=3, done=3, interrupted=True),
                                      "the stops")


def test_a_campaign_whose_runs_all_finished_goes_on() -> None:
    benchmark._every_run_finished(CampaignOutcome(planned=3, done=3), "the stops")
