"""The MISRA C:2012 gate: cppcheck's MISRA addon on the hand-written C, every finding covered by
a record of ``docs/misra-deviations.toml`` and every record covering one.

The gate itself (:func:`abs_bench.firmware.misra.run_gate`) runs cppcheck over every C file of
``ecu/c/``, ``plant/c/`` and ``tools/runs/c/``; the other tests hold its parts: functions found
by line, records matched by file and function, a finding no record covers and a record that
covers nothing both failing, malformed records refused in one line, the rendering current.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from abs_bench.firmware import misra
from abs_bench.firmware.misra import Deviation, Finding

SAMPLE_C = """\
#include "x.h"
/* a comment with { braces } and a fake f(void) { */
static const int table[3] = { 1, 2, 3 };
typedef struct { int a; } pair_t;

static int add(int a,
               int b)
{
    if (a > b) {
        return a; /* } */
    }
    return b;
}

int main(void) { return add(1, 2); }
"""


def test_functions_are_found_by_line() -> None:
    spans = misra.function_spans(SAMPLE_C)
    assert spans == [("add", 6, 13), ("main", 15, 15)]
    assert misra.function_at(spans, 10) == "add"
    assert misra.function_at(spans, 3) is None  # the table's initialiser is file scope
    assert misra.function_at(spans, 15) == "main"


def _finding(rule: str, path: str, function: str | None) -> Finding:
    return Finding(rule, path, 10, function, "")


def test_records_cover_by_rule_file_and_function() -> None:
    records = [Deviation("15.5", "deviated", "early returns mirror the Python",
                         ("ecu/c/a.c:step",), 1),
               Deviation("10.4", "deferred", "another change edits this file",
                         ("ecu/c/b.c",), 2)]
    findings = [_finding("15.5", "ecu/c/a.c", "step"),        # by function
                _finding("10.4", "ecu/c/b.c", None),          # file-wide, file scope
                _finding("10.4", "ecu/c/b.c", "any"),         # file-wide, in a function
                _finding("15.5", "ecu/c/a.c", "other"),       # another function: unexplained
                _finding("10.1", "ecu/c/b.c", "any")]         # another rule: unexplained
    result = misra.judge(findings, records)
    assert [f.function for f in result.unexplained] == ["other", "any"]
    assert [f.rule for f in result.unexplained] == ["15.5", "10.1"]
    assert result.stale == [] and not result.passed
    counts = result.counts_by_rule()
    assert list(counts) == ["10.1", "10.4", "15.5"]
    assert counts["10.4"]["deferred"] == 2 and counts["15.5"]["deviated"] == 1
    assert any(line.startswith("unexplained: rule 15.5 at ecu/c/a.c:10 (in other)")
               for line in misra.report_lines(result))


def test_a_record_that_covers_nothing_fails() -> None:
    records = [Deviation("15.5", "deviated", "early returns mirror the Python",
                         ("ecu/c/a.c:step", "ecu/c/a.c:gone"), 1)]
    result = misra.judge([_finding("15.5", "ecu/c/a.c", "step")], records)
    assert result.unexplained == [] and result.miscounted == []
    assert [(r.rule, entry) for r, entry in result.stale] == [("15.5", "ecu/c/a.c:gone")]
    assert not result.passed
    assert misra.judge([_finding("15.5", "ecu/c/a.c", "step")], records[:0]).unexplained


def test_a_new_finding_where_a_record_points_fails_loudly() -> None:
    """A record's reason was written for the findings it covered: one more of its rule in its
    function (or one fewer) is not excused silently, the record's count fails the gate."""
    records = [Deviation("15.5", "deviated", "early returns mirror the Python",
                         ("ecu/c/a.c:step",), 1)]
    assert misra.judge([_finding("15.5", "ecu/c/a.c", "step")], records).passed
    two = misra.judge([_finding("15.5", "ecu/c/a.c", "step")] * 2, records)
    assert two.unexplained == [] and two.stale == [] and not two.passed
    assert two.miscounted == [(records[0], 2)]
    assert ("miscounted: the record of rule 15.5 for ecu/c/a.c:step says findings = 1, but "
            "covers 2: review what came or went there, then set the count"
            ) in misra.report_lines(two)


@pytest.mark.parametrize(("record", "said"), [
    ('rule = "10.4"\nstatus = "deviated"\nreason = "in words here"\nwhere = ["ecu/c/a.c:12"]'
     '\nfindings = 1', "no line numbers"),
    ('rule = "R10"\nstatus = "deviated"\nreason = "in words here"\nwhere = ["ecu/c/a.c"]'
     '\nfindings = 1', "Expected a rule like"),
    ('rule = "10.4"\nstatus = "ignored"\nreason = "in words here"\nwhere = ["ecu/c/a.c"]'
     '\nfindings = 1', "Expected a status among deviated, deferred"),
    ('rule = "10.4"\nstatus = "deviated"\nreason = "ok"\nwhere = ["ecu/c/a.c"]\nfindings = 1',
     "Expected a reason in words"),
    ('rule = "10.4"\nstatus = "deviated"\nwhere = ["ecu/c/a.c"]\nfindings = 1',
     "Expected the keys"),
    ('rule = "10.4"\nstatus = "deviated"\nreason = "in words here"\nwhere = ["ecu/c/a.c"]',
     "Expected the keys"),
    ('rule = "10.4"\nstatus = "deviated"\nreason = "in words here"\nwhere = ["ecu/c/a.c"]'
     '\nfindings = 0', "Expected findings"),
])
def test_a_malformed_record_is_refused(record: str, said: str, tmp_path: Path) -> None:
    path = tmp_path / "deviations.toml"
    path.write_text(f"[[deviation]]\n{record}\n")
    with pytest.raises(misra.MisraError, match=said):
        misra.load_deviations(path)


def test_the_rendering_is_current() -> None:
    records = misra.load_deviations()
    assert records, "the deviation file holds no records"
    assert misra.RENDERING_PATH.read_text(encoding="utf-8") == misra.render_markdown(records), (
        "docs/misra-deviations.md is stale: run `abs-bench misra --render`")


def test_every_record_names_files_the_gate_reads() -> None:
    names = {name for name, _ in misra.c_sources()} | {
        f"{folder}/{path.name}" for folder, root in misra.source_roots().items()
        for path in root.glob("*.h")}
    for record in misra.load_deviations():
        for entry in record.where:
            assert entry.split(":")[0] in names, entry


@pytest.mark.slow
def test_the_hand_written_c_has_no_unexplained_finding() -> None:
    # No cppcheck is a failure (MisraError says to run ./scripts/setup), not a skip: a gate
    # that goes quiet where its tool is missing is no gate.
    result = misra.run_gate()
    report = "\n".join(misra.report_lines(result))
    assert result.unexplained == [], report
    assert result.stale == [], report
    # A finding that came where a record points is reviewed, not silently taken in: the
    # record's count must be set again (three came unnoticed with the fused loop's tyre
    # stages while only this gate ran).
    assert result.miscounted == [], report
    # The gate saw the code: findings in every folder, generated code left out by name.
    folders = {f.path.rsplit("/", 1)[0] for f in result.findings}
    assert {"ecu/c", "plant/c", "tools/runs/c"} <= folders, folders
    assert {"generated/abs_dbc.h", "generated/abs_plant_dbc.h",
            "ecu/c/abs_fuzzy_table_gen.c"} <= set(result.generated)
    assert not any(misra.is_generated(f.path) for f in result.findings)
