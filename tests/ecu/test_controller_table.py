"""Every list of controllers the bench keeps is the variant table (``abs_ecu.variants``).

Adding a controller is its module and one entry in :data:`CONTROLLER_TABLE` (and the C
firmware's file and table entry): the comparison, the PIL report, the branch streams and the
coverage workload take it from there. Each test here fails naming what a new entry would be
left out of.
"""

from __future__ import annotations

import argparse

import pytest

from abs_bench.cli import build_parser
from abs_bench.cli.compare import ADAPTIVE_CONTENDERS, CONTENDERS, PAPER_ORDER
from abs_bench.cli.pil_report import _do_pil_report
from abs_bench.firmware import cbranches, ccoverage
from abs_ecu import c_build
from abs_ecu.c_core import CCoreError, c_controllers
from abs_ecu.variants import CONTROLLER_TABLE


def test_compare_runs_every_controller_of_the_table_once_the_papers_order_first() -> None:
    compared = [c.controller for c in CONTENDERS if c.controller is not None]
    assert [n for n in CONTROLLER_TABLE if n not in compared] == [], "left out of compare"
    assert sorted(compared) == sorted(CONTROLLER_TABLE)  # each once, none the table lacks
    assert compared[:len(PAPER_ORDER)] == list(PAPER_ORDER)
    # The adaptive rows' fixed twins are found by index: they must still be their controller's.
    assert [(a.controller, fixed.controller) for a, fixed in ADAPTIVE_CONTENDERS] == [
        ("pid", "pid"), ("flc-vzlc", "flc-vzlc")]
    assert all(fixed.slip_target == "fixed" for _a, fixed in ADAPTIVE_CONTENDERS)


@pytest.mark.parametrize("name", list(CONTROLLER_TABLE))
def test_pil_report_offers_every_controller_of_the_table(name: str) -> None:
    args = build_parser(["pil-report"]).parse_args(["pil-report", "--controller", name])
    assert args.controller == name


def test_pil_report_refuses_a_controller_the_c_firmware_lacks_in_one_line() -> None:
    args = argparse.Namespace(controller="no-such-law", vehicle=None, surface="dry_asphalt")
    with pytest.raises(CCoreError) as refused:
        _do_pil_report(args)
    message = str(refused.value)
    assert "\n" not in message and "no-such-law" in message
    assert all(name in message for name in c_controllers())


def test_the_c_firmware_has_the_same_table() -> None:
    assert list(c_controllers()) == list(CONTROLLER_TABLE)


def test_the_branch_streams_and_the_coverage_workload_run_every_controller() -> None:
    assert tuple(CONTROLLER_TABLE) == cbranches.VARIANTS
    short_default = {setup.controller for stream, setup in cbranches.plan()
                     if stream.setups == (cbranches.Setup(),) and not stream.long}
    assert short_default == set(CONTROLLER_TABLE)


def test_every_controller_source_of_the_firmware_is_on_the_control_path() -> None:
    on_disk = sorted(p.name for p in c_build.source_dir().glob("abs_controller_*.c"))
    assert on_disk, "no controller sources found: the glob is wrong"
    assert [n for n in on_disk if n not in c_build.FIRMWARE_SOURCES] == [], "not built"
    assert [n for n in on_disk if n not in ccoverage.CONTROL_PATH] == [], "not measured"
