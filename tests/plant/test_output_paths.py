"""The write helper every output goes through (:mod:`abs_plant.output_paths`): a file whole
under its name or not there, a link at the destination replaced and never followed, a special
file refused; and ``abs-plant`` refusing outputs that would replace its own input.

The commands that write through it are tested in ``tests/tools/cli/test_output_files.py``.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_plant.errors import OutputPathError
from abs_plant.output_paths import (
    PendingFile,
    check_replaceable,
    partial_names,
    replacing_path,
    writable_file,
    write_text_replacing,
)

SECRET = "the victim's own content\n"


def one_error_line(stderr: str) -> str:
    assert "Traceback" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    return lines[0]


# -- the helper ---------------------------------------------------------------------------------


@settings(max_examples=50, deadline=None)
@given(text=st.text(max_size=2000))
def test_a_file_is_written_whole_and_nothing_else_is_left(tmp_path_factory: pytest.TempPathFactory,
                                                          text: str) -> None:
    directory = tmp_path_factory.mktemp("whole")
    path = directory / "out.json"
    write_text_replacing(path, text)
    assert path.read_bytes().decode("utf-8") == text
    assert sorted(p.name for p in directory.iterdir()) == ["out.json"]


def test_a_link_at_the_destination_is_replaced_never_followed(tmp_path: Path) -> None:
    victim = tmp_path / "elsewhere" / "passwd"
    victim.parent.mkdir()
    victim.write_text(SECRET, encoding="utf-8")
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").symlink_to(victim)
    (out / "dangling.csv").symlink_to(tmp_path / "elsewhere" / "created-through-a-link")
    write_text_replacing(out / "summary.json", "{}\n")
    write_text_replacing(out / "dangling.csv", "a,b\n")
    assert victim.read_text(encoding="utf-8") == SECRET
    assert not (tmp_path / "elsewhere" / "created-through-a-link").exists()
    assert (out / "summary.json").read_text() == "{}\n" and not (out / "summary.json").is_symlink()
    # The check before the work touches nothing either (it used to create a dangling target).
    (out / "trace.csv").symlink_to(tmp_path / "elsewhere" / "probe")
    writable_file(out / "trace.csv", "--trace")
    assert not (tmp_path / "elsewhere" / "probe").exists()


def test_a_failed_write_keeps_the_old_file_and_names_the_new_one(tmp_path: Path) -> None:
    path = tmp_path / "trace.csv"
    path.write_text("the previous run's\n", encoding="ascii")
    with (pytest.raises(OutputPathError, match=f"Cannot write {str(path)!r}: no room"),
          replacing_path(path) as partial):
        partial.write_text("half a li", encoding="ascii")
        raise OSError(28, "no room")
    assert path.read_text(encoding="ascii") == "the previous run's\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["trace.csv"]
    with pytest.raises(KeyboardInterrupt), replacing_path(path):
        raise KeyboardInterrupt
    assert not list(tmp_path.glob(partial_names("trace.csv")))


def test_a_destination_that_is_not_a_regular_file_is_refused(tmp_path: Path) -> None:
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for special in (Path("/dev/null"), fifo, tmp_path):
        with pytest.raises(OutputPathError, match="regular file"):
            check_replaceable(special, "--trace")
        with pytest.raises(OutputPathError, match="regular file"):
            PendingFile(special)


def test_the_temporary_name_keeps_the_suffix_unless_readers_glob_it(tmp_path: Path) -> None:
    kept = PendingFile(tmp_path / "bus.log")
    dropped = PendingFile(tmp_path / "part-1.parquet", keep_suffix=False)
    assert kept.partial.suffix == ".log" and not dropped.partial.name.endswith(".parquet")
    assert {kept.partial, dropped.partial} == set(tmp_path.glob(".*.partial-*"))
    kept.discard()
    dropped.discard()



# -- abs-plant ---------------------------------------------------------------------------------


@pytest.mark.slow
def test_the_plant_node_refuses_outputs_that_would_replace_its_scenario(tmp_path: Path) -> None:
    scenario = tmp_path / "scenario.json"
    scenario.write_text('{"end_time_s": 0.1}\n', encoding="utf-8")
    for option in ("--trace", "--summary"):
        done = subprocess.run([sys.executable, "-m", "abs_plant.node", "--scenario",
                               str(scenario), option, str(scenario)],
                              capture_output=True, text=True, timeout=120)
        assert done.returncode == 2 and "different files" in one_error_line(done.stderr)
        assert scenario.read_text(encoding="utf-8") == '{"end_time_s": 0.1}\n'
