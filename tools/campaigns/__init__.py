"""Campaigns: thousands of stops as one command, into a Parquet dataset a user can query.

A campaign (:mod:`~abs_bench.campaigns.spec`) is the product, or a random sample, of scenario
axes — surface profile, initial speed, pedal, controller variant and its settings, tick, sensor
noise and its seed, fault schedule, firmware core, bus. Each point is one run, keyed by its
parameters, the firmware's hash and the project's commit (:mod:`~abs_bench.campaigns.keys`).
The runs are independent; :mod:`~abs_bench.campaigns.schedule` hands them to Dask
(``dask.distributed``): a local cluster of one worker process per core by default, or an
existing cluster, the same code path either way, with Dask's own retries and result transport.
Each worker runs :func:`~abs_bench.campaigns.execute.run_point`, the same run ``abs-bench run``
makes, and returns one flat row (:mod:`~abs_bench.campaigns.rows`); the rows land in a Parquet
dataset partitioned by campaign (:mod:`~abs_bench.campaigns.dataset`), so a campaign run again
skips what is already there. :mod:`~abs_bench.campaigns.report` queries the dataset with DuckDB
into a Markdown report with heatmaps.
"""

from __future__ import annotations

from abs_bench.errors import BenchError


class CampaignError(BenchError, ValueError):
    """A campaign that cannot be run as given: the message names the field and the value."""
