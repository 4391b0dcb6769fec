"""The conformance verdicts as JUnit XML (for CI) and Markdown (for people).

JUnit: one ``testsuite`` named ``abs-bench conformance``, one ``testcase`` per check (its
``classname`` the part of the name before the dot), a ``failure`` with the check's detail for
each that failed, ``skipped`` for each that was inconclusive (its session stalled:
:class:`~abs_bench.conformance.checks.CheckResult`); the ECU's command and the bus are
``properties``. Markdown: the same verdicts
as a table under the command that was judged. Both files are written whole or not at all.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

from abs_bench.conformance.cases import LATE_MEDIAN_MS, fault_cases
from abs_bench.conformance.checks import CheckResult
from abs_bench.reports.results import md_cell
from abs_plant.output_paths import write_text_replacing

JUNIT_NAME = "conformance.xml"
MARKDOWN_NAME = "conformance.md"


#: How :func:`junit_verdicts` marks an inconclusive check's message.
INCONCLUSIVE = "inconclusive: "


def verdict_line(results: Sequence[CheckResult]) -> str:
    """``FAIL`` if a check failed, else ``INCONCLUSIVE`` if one was, else ``PASS``."""
    verdicts = {r.verdict for r in results}
    return "FAIL" if "fail" in verdicts else "INCONCLUSIVE" if "inconclusive" in verdicts \
        else "PASS"


def junit_xml(results: Sequence[CheckResult], properties: dict[str, str]) -> str:
    failures = sum(r.verdict == "fail" for r in results)
    skipped = sum(r.verdict == "inconclusive" for r in results)
    suite = ET.Element("testsuite", name="abs-bench conformance", tests=str(len(results)),
                       failures=str(failures), errors="0", skipped=str(skipped),
                       time=f"{sum(r.wall_s for r in results):.3f}")
    props = ET.SubElement(suite, "properties")
    for key, value in properties.items():
        ET.SubElement(props, "property", name=key, value=value)
    for result in results:
        group, _dot, name = result.name.partition(".")
        case = ET.SubElement(suite, "testcase", classname=f"conformance.{group}",
                             name=name or group, time=f"{result.wall_s:.3f}")
        if result.verdict == "pass":
            ET.SubElement(case, "system-out").text = result.detail
        elif result.verdict == "inconclusive":
            ET.SubElement(case, "skipped", message=INCONCLUSIVE + result.detail)
        else:
            failure = ET.SubElement(case, "failure", message=result.detail)
            failure.text = result.detail
    root = ET.Element("testsuites")
    root.append(suite)
    ET.indent(root)
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def junit_verdicts(path: Path) -> dict[str, str | None]:
    """Each check's failure message (None: passed; an inconclusive one's message starts with
    :data:`INCONCLUSIVE`) read back from a JUnit file :func:`junit_xml` wrote, by the check's
    name."""
    root = ET.parse(path).getroot()
    verdicts: dict[str, str | None] = {}
    for case in root.iter("testcase"):
        name = f"{case.get('classname', '').removeprefix('conformance.')}.{case.get('name')}"
        failure = case.find("failure")
        skipped = case.find("skipped")
        verdicts[name] = (failure.get("message") if failure is not None
                          else skipped.get("message") if skipped is not None else None)
    return verdicts


def failed_verdicts(verdicts: dict[str, str | None]) -> dict[str, str]:
    """Of :func:`junit_verdicts`, the checks that failed (not the inconclusive ones)."""
    return {name: said for name, said in verdicts.items()
            if said is not None and not said.startswith(INCONCLUSIVE)}


def markdown(results: Sequence[CheckResult], properties: dict[str, str]) -> str:
    passed = sum(r.verdict == "pass" for r in results)
    inconclusive = sum(r.verdict == "inconclusive" for r in results)
    lines = [
        "# Conformance to the bus contract (docs/bus-contract.md)",
        "",
        *(f"- {key}: `{value}`" for key, value in properties.items()),
        f"- verdict: **{verdict_line(results)}** ({passed} of {len(results)} checks passed"
        + (f", {inconclusive} inconclusive: the bench stalled" if inconclusive else "") + ")",
        "",
        "| check | result | what was measured |",
        "|---|---|---|",
    ]
    for result in results:
        detail = md_cell(result.detail)
        shown = {"pass": "pass", "fail": "**FAIL**", "inconclusive": "inconclusive"}
        lines.append(f"| `{result.name}` | {shown[result.verdict]} | "
                     f"{detail} |")
    lines += ["", "Bounds: "
              + "; ".join(f"{c.fault_code} within "
                          + (f"{c.bound_ms:g} ms" if c.bound_ms is not None
                             else f"{c.bound_ticks} ticks") for c in fault_cases())
              + f"; median command latency ≤ {LATE_MEDIAN_MS:g} ms.", ""]
    return "\n".join(lines)


def write_reports(results: Sequence[CheckResult], properties: dict[str, str],
                  out_dir: Path) -> dict[str, Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    return {"junit": write_text_replacing(out_dir / JUNIT_NAME, junit_xml(results, properties)),
            "markdown": write_text_replacing(out_dir / MARKDOWN_NAME,
                                             markdown(results, properties))}
