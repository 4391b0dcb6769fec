"""One run as one flat row: ``summary.json``'s keys, flattened, beside the campaign's own columns.

A row is what a worker returns and what the Parquet dataset stores. Its columns:

* the campaign's: ``campaign``, ``run_key``, ``status`` (``ok`` or ``failed``), ``error`` (why a
  run failed, else null), ``firmware_hash``, ``source_hash``, ``project_commit``, ``bus_mode``
  (the campaign's bus axis: inprocess, netns, sandbox), ``secoc_mode`` (off, on), ``settings``
  and ``faults`` (JSON text), ``controller_label``, ``worker`` (host and process that ran it),
  ``recorded_at``;
* the yardsticks (:mod:`abs_bench.campaigns.bounds`): ``constant_slip_distance_m``,
  ``peak_friction_distance_m`` and ``distance_over_constant_slip`` (the run's stopping
  distance over the first); ``task_wall_s``, the task's own wall time (set-up included), and
  ``task_cpu_s``, the CPU time it took (the worker process's, Dask's own threads in it
  included, and its ended children's: the node processes of a bus run, a sandbox's kernel);
* every key of ``summary.json`` (:func:`abs_bench.runs.run_summary.run_summary`), nested
  mappings flattened with ``_`` (``contract.met`` → ``contract_met``, ``scenario.params.mass_kg``
  → ``scenario_params_mass_kg``). A failed run has the scenario's columns too, from its
  parameters, and nulls for the results.

Flattening rules, so every row of a campaign has the same columns whatever happened in its
run: lists become JSON text (``ecu_faults``); mappings whose keys depend on the run
(``contract.violations``, ``ecu_settings``) become JSON text; ``ecu_first_fault``, a record or
null, always gives its two columns (``ecu_first_fault_t_s``, ``ecu_first_fault_fault``); NaN
becomes null, as in ``summary.json``.

Two runs of one point on the same code give the same row but for what the machine measured
(``wall_time_s``, ``task_wall_s``, ``task_cpu_s``, ``lockstep_wall_s``,
``environment_syscall_us``, ``environment_clock_read_us``) and where and when it ran
(``worker``, ``recorded_at``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any

from abs_bench.errors import BenchError

#: Mappings stored as JSON text: their keys vary from run to run.
_JSON_KEYS = frozenset({"contract_violations", "ecu_settings"})
#: Records that may be null, by their fields: a null record still gives its columns.
_RECORDS: Mapping[str, tuple[str, ...]] = {"ecu_first_fault": ("t_s", "fault")}
#: Columns that name the run rather than describe its outcome (a failed run has them).
IDENTITY_COLUMNS = ("campaign", "run_key", "status", "error", "firmware_hash", "source_hash",
                    "project_commit", "bus_mode", "secoc_mode", "controller_label", "settings",
                    "faults")


class RowError(BenchError, ValueError):
    """A summary that cannot be flattened without losing a key (two keys give one column)."""


def _scalar(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if hasattr(value, "item") and not isinstance(value, str | bytes):
        return _scalar(value.item())  # numpy scalars
    return value


def flatten(mapping: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """``mapping`` as flat columns (module docstring).

    Raises
    ------
    RowError
        Two keys flatten to one column name.
    """
    out: dict[str, Any] = {}

    def put(name: str, value: Any) -> None:
        if name in out:
            raise RowError(f"Expected distinct column names, but {name!r} comes twice")
        out[name] = value

    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if name in _RECORDS:
            record = value if isinstance(value, Mapping) else {}
            for field in _RECORDS[name]:
                put(f"{name}_{field}", _scalar(record.get(field)))
        elif isinstance(value, Mapping) and name in _JSON_KEYS:
            put(name, json.dumps(value, sort_keys=True))
        elif isinstance(value, Mapping):
            for sub, sub_value in flatten(value, f"{name}_").items():
                put(sub, sub_value)
        elif isinstance(value, list | tuple):
            put(name, json.dumps(list(value), sort_keys=True, default=_scalar))
        else:
            put(name, _scalar(value))
    return out


def merge(row: Mapping[str, Any], more: Mapping[str, Any]) -> dict[str, Any]:
    """``row`` with ``more``'s columns added; a column both have must agree.

    Raises
    ------
    RowError
        A column with two different values (the run's summary contradicts its parameters).
    """
    out = dict(row)
    for key, value in more.items():
        if key in out and out[key] != value:
            raise RowError(f"Expected column {key!r} to be {out[key]!r} as the run's parameters "
                           f"say, but its summary gives {value!r}")
        out[key] = value
    return out
