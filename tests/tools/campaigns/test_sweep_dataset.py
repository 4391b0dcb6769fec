"""The campaign dataset streamed as Parquet row groups: bounded memory, whole files, nothing lost.

* rows go into the open file as row groups and the file is renamed into place once full: a
  reader sees the closed files only, and all of them hold every row in the order added;
* a row group with other columns (a failed run's row, a column null so far that gets a type)
  fits the open file or starts a new one: no row is refused;
* an exception inside the writer's ``with`` (Ctrl-C, a failed sweep) keeps every row added;
* ``sweep report`` reads the dataset through DuckDB with a memory limit, on disk.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pyarrow.parquet as pq
import pytest

from abs_bench.campaigns.dataset import DatasetWriter, partition_dir, read_rows


def _row(index: int, *, failed: bool = False) -> dict[str, Any]:
    row: dict[str, Any] = {"campaign": "c", "run_key": f"{index:032x}", "status": "ok",
                           "error": None, "recorded_at": f"2026-12-24T00:00:{index % 60:02d}"}
    if failed:
        row.update(status="failed", error=f"RuntimeError: run {index}")
    else:
        row.update(stopping_distance_m=10.0 + index, ticks=index)
    return row


def _files(root: Path) -> list[Path]:
    return sorted(partition_dir(root, "c").glob("*.parquet"))


def test_rows_are_streamed_as_row_groups_into_whole_files(tmp_path: Path) -> None:
    with DatasetWriter(tmp_path, "c", batch_rows=10, batch_s=3600, file_rows=25,
                       file_s=3600) as writer:
        for index in range(24):
            writer.add(_row(index))
        assert writer.row_groups_written == 2 and writer.files_written == 0
        assert _files(tmp_path) == [], "the open file is not in the dataset yet"
        for index in range(24, 60):
            writer.add(_row(index))
        # 30 rows closed the first file (after its third row group), 60 the second.
        assert writer.files_written == 2
    files = _files(tmp_path)
    assert [pq.ParquetFile(f).metadata.num_row_groups for f in files] == [3, 3]
    rows = [r for f in files for r in pq.read_table(f).to_pylist()]
    assert [r["run_key"] for r in rows] == [f"{i:032x}" for i in range(60)]
    assert not [p for p in partition_dir(tmp_path, "c").iterdir()
                if p.suffix != ".parquet"], "no temporary file left behind"


def test_a_row_group_with_other_columns_fits_or_starts_a_file(tmp_path: Path) -> None:
    with DatasetWriter(tmp_path, "c", batch_rows=5, batch_s=3600) as writer:
        for index in range(5):  # ok rows: error is null so far
            writer.add(_row(index))
        for index in range(5, 10):  # failed rows: error gets a type, no result columns
            writer.add(_row(index, failed=True))
        for index in range(10, 15):
            writer.add(_row(index))
    rows = read_rows(tmp_path, "c", latest=False)
    assert len(rows) == 15
    by_key = {r["run_key"]: r for r in rows}
    assert by_key[f"{7:032x}"]["error"] == "RuntimeError: run 7"
    assert by_key[f"{7:032x}"]["stopping_distance_m"] is None
    assert by_key[f"{12:032x}"]["stopping_distance_m"] == 22.0
    # The failed rows' typed error column needs a new file, and the ok rows' result columns,
    # which that one lacks, another.
    assert len(_files(tmp_path)) == 3
    # Rows with fewer columns of the same types fit the open file.
    with DatasetWriter(tmp_path / "fits", "c", batch_rows=5, batch_s=3600) as writer:
        for index in range(10):
            writer.add({k: v for k, v in _row(index).items() if index < 5 or k != "ticks"})
    assert len(_files(tmp_path / "fits")) == 1
    assert [r["ticks"] for r in read_rows(tmp_path / "fits", "c", latest=False)
            if r["run_key"] == f"{7:032x}"] == [None]


def test_an_interrupted_writer_keeps_every_row_added(tmp_path: Path) -> None:
    with pytest.raises(KeyboardInterrupt), DatasetWriter(tmp_path, "c", batch_rows=4,
                                                         batch_s=3600) as writer:
        for index in range(7):
            writer.add(_row(index))
        raise KeyboardInterrupt
    assert sorted(r["run_key"] for r in read_rows(tmp_path, "c")) == [
        f"{i:032x}" for i in range(7)]
