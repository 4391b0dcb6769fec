"""The MISRA C:2012 gate: cppcheck's MISRA addon over the hand-written C, findings against the
reviewed deviation records.

The hand-written C is every ``.c`` file in ``ecu/c/`` (with ``harness/`` and ``native/``),
``plant/c/`` and ``tools/runs/c/``, analysed in one cppcheck run (so the rules that look across
translation units see the whole program) for the firmware's target
(``--platform=arm32-wchar_t4``, C99). Generated code takes part in the analysis, because the
hand-written code includes and calls it, but its findings are not the gate's: cantools' DBC
codec (generated into a scratch directory by the pinned cantools, as the builds do), the
contract header :func:`abs_ecu.c_build.contract_header` writes and the firmware's data that
``abs-bench cgen`` writes (``*_gen.c``, checked by regeneration). The report gives each
generated file's sha256 and how many findings it had.

Every finding in the hand-written C must be covered by a record of
``docs/misra-deviations.toml`` (rendered as ``docs/misra-deviations.md`` by ``abs-bench misra
--render``): the rule, the reason, a status (``deviated``: a reviewed decision;
``deferred``: not yet fixed, in a file another change edits) and where — a file
(``ecu/c/abs_lag.c``, the whole file) or a function in it (``ecu/c/abs_lag.c:abs_lag_step``),
never a line number — and how many findings it covers (``findings``). A record that covers no
finding any more is stale and fails the gate too, so the file says what the code needs, no more;
and one that covers more or fewer findings than it says fails as well: a new finding of its
rule where it points (or one gone and another come) is not excused silently by a reason written
for another, it is reviewed and the count set again.

Without the MISRA rule texts (licensed, not shipped) the addon names rules by number only.
"""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
import tomllib
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from abs_bench.errors import BenchError
from abs_bench.generators.generated_c import normalised_sha256
from abs_bench.reports.results import md_cell
from abs_bench.runs import closed_loop_build
from abs_dbc import c_build as dbc_c_build
from abs_dbc.codec import DBC_PATH
from abs_ecu import c_build
from abs_plant import c_build as plant_c_build

#: The repository (the records live in its ``docs/``, as the bus contract does).
REPO_ROOT = Path(__file__).resolve().parents[2]
DEVIATIONS_PATH = REPO_ROOT / "docs" / "misra-deviations.toml"
RENDERING_PATH = REPO_ROOT / "docs" / "misra-deviations.md"
#: The target the firmware is built for (PLATFORM.md: cppcheck's platform for the Cortex-M4).
PLATFORM = "arm32-wchar_t4"
#: Record statuses.
STATUSES = ("deviated", "deferred")
#: The firmware data ``abs-bench cgen`` writes into ``ecu/c/`` (generated, checked elsewhere).
_CGEN_OUTPUT = re.compile(r"_gen\.c$")


class MisraError(BenchError, RuntimeError):
    """The gate could not run (no cppcheck, an unreadable record file): the message says why."""


@dataclass(frozen=True)
class Finding:
    """One cppcheck report: ``rule`` is the MISRA rule ("10.4") or ``cppcheck:<id>`` for a
    finding of cppcheck itself; ``path`` is relative to the repository ("ecu/c/abs_lag.c");
    ``function`` is the function whose body holds ``line`` (None at file scope)."""

    rule: str
    path: str
    line: int
    function: str | None
    message: str

    def where(self) -> str:
        return self.path if self.function is None else f"{self.path}:{self.function}"


@dataclass(frozen=True)
class Deviation:
    """One record of the deviation file: ``findings`` is how many findings it covers."""

    rule: str
    status: str
    reason: str
    where: tuple[str, ...]
    findings: int

    def covers(self, finding: Finding) -> str | None:
        """The entry of :attr:`where` that covers ``finding`` (None: none does)."""
        if finding.rule != self.rule:
            return None
        for entry in self.where:
            if entry == finding.path or entry == finding.where():
                return entry
        return None


@dataclass
class GateResult:
    """What one run of the gate found."""

    findings: list[Finding]
    #: Each finding in the hand-written C with the record that covers it (None: unexplained).
    covered: list[tuple[Finding, Deviation | None]]
    #: (record, where entry) pairs that cover no finding.
    stale: list[tuple[Deviation, str]]
    #: Generated file (relative name) → (sha256, findings the gate left out).
    generated: dict[str, tuple[str, int]] = field(default_factory=dict)
    #: (record, findings it covers) where that is not the record's ``findings``.
    miscounted: list[tuple[Deviation, int]] = field(default_factory=list)

    @property
    def unexplained(self) -> list[Finding]:
        return [f for f, record in self.covered if record is None]

    @property
    def passed(self) -> bool:
        return not self.unexplained and not self.stale and not self.miscounted

    def counts_by_rule(self) -> dict[str, Counter[str]]:
        """rule → Counter of "deviated", "deferred", "unexplained"."""
        table: dict[str, Counter[str]] = {}
        for finding, record in self.covered:
            kind = "unexplained" if record is None else record.status
            table.setdefault(finding.rule, Counter())[kind] += 1
        return dict(sorted(table.items(), key=lambda item: _rule_key(item[0])))


def _rule_key(rule: str) -> tuple[int, ...]:
    if rule.startswith("cppcheck:"):
        return (999,)
    return tuple(int(part) for part in rule.split("."))


# -- the sources -----------------------------------------------------------------------------

def source_roots() -> dict[str, Path]:
    """Each folder of hand-written C by its repository name."""
    ecu = c_build.source_dir()
    roots = {"ecu/c": ecu, "ecu/c/harness": ecu / "harness", "ecu/c/native": ecu / "native",
             "ecu/c/port": ecu / "port", "plant/c": plant_c_build.source_dir(),
             "tools/runs/c": closed_loop_build.source_dir()}
    # The example firmware trees (docs/porting.md) are the repository's, not the package's.
    examples = REPO_ROOT / "examples" / "firmware"
    if examples.is_dir():
        roots.update({f"examples/firmware/{tree.name}": tree
                      for tree in sorted(examples.iterdir()) if tree.is_dir()})
    return roots


def c_sources() -> list[tuple[str, Path]]:
    """(repository name, path) of every ``.c`` file the gate analyses, generated ones included."""
    return [(f"{name}/{path.name}", path) for name, root in source_roots().items()
            for path in sorted(root.glob("*.c"))]


def is_generated(name: str) -> bool:
    return name.startswith("generated/") or _CGEN_OUTPUT.search(name) is not None


def generate_dbc_code(out_dir: Path) -> None:
    """The C the builds generate from the DBC, as they do: the ECU's codec and contract header
    (:func:`abs_ecu.c_build.generate_dbc_sources`) and the plant's codec (the fused loop's)."""
    c_build.generate_dbc_sources(out_dir)
    dbc_c_build.generate_dbc_sources(out_dir, "PLANT", closed_loop_build.PLANT_DBC_NAME,
                                     DBC_PATH, MisraError)


# -- functions by line -----------------------------------------------------------------------

_COMMENT_OR_STRING = re.compile(r"/\*.*?\*/|//[^\n]*|\"(?:\\.|[^\"\\])*\"|'(?:\\.|[^'\\])*'",
                                re.DOTALL)
_FUNCTION_HEAD = re.compile(r"(\w+)\s*\([^;{}]*\)\s*$", re.DOTALL)


def function_spans(text: str) -> list[tuple[str, int, int]]:
    """(name, first line, last line) of every function definition in C source ``text``, from
    the line of its name to that of its closing brace.

    A ``{`` at file scope opens a function body when the text before it since the previous
    declaration ends in ``name( … )``; initialisers (``= {``) and struct bodies do not.
    Comments and literals are blanked first (newlines kept, so line numbers hold).
    """
    code = _COMMENT_OR_STRING.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), text)
    code = re.sub(r"^[ \t]*#[^\n]*(?:\\\n[^\n]*)*", lambda m: re.sub(r"[^\n]", " ", m.group(0)),
                  code, flags=re.MULTILINE)
    spans = []
    depth = 0
    head_start = 0
    current: tuple[str, int] | None = None
    for index, char in enumerate(code):
        if char == "{":
            if depth == 0:
                match = _FUNCTION_HEAD.search(code[head_start:index])
                if match is not None and "=" not in code[head_start:index]:
                    name_at = head_start + match.start(1)
                    current = (match.group(1), code.count("\n", 0, name_at) + 1)
            depth += 1
        elif char == "}":
            depth -= 1
            if depth == 0:
                if current is not None:
                    spans.append((current[0], current[1], code.count("\n", 0, index) + 1))
                current = None
                head_start = index + 1
        elif char == ";" and depth == 0:
            head_start = index + 1
    return spans


def function_at(spans: Sequence[tuple[str, int, int]], line: int) -> str | None:
    for name, first, last in spans:
        if first <= line <= last:
            return name
    return None


# -- cppcheck --------------------------------------------------------------------------------

def cppcheck() -> str:
    path = shutil.which("cppcheck")
    if path is None:
        raise MisraError("Expected cppcheck on the PATH (with its MISRA addon), but there is none; "
                         "run ./scripts/setup as root (Debian package cppcheck).")
    return path


def cppcheck_version() -> str:
    done = subprocess.run([cppcheck(), "--version"], capture_output=True, text=True, check=False)
    return done.stdout.strip()


_SEPARATOR = "\x1f"
_MISRA_ID = re.compile(r"misra-c2012-(\d+\.\d+)$")


def run_cppcheck(files: Iterable[Path], include_dirs: Iterable[Path]) -> list[tuple[Path, int,
                                                                                     str, str]]:
    """cppcheck with the MISRA addon: (file, line, rule, message) per report, duplicates
    (one line in several configurations) once."""
    template = _SEPARATOR.join(["{file}", "{line}", "{id}", "{message}"])
    argv = [cppcheck(), "--addon=misra", "--std=c99", f"--platform={PLATFORM}", "--quiet",
            f"--template={template}", *(f"-I{d}" for d in include_dirs), *map(str, files)]
    done = subprocess.run(argv, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise MisraError(f"cppcheck failed (exit {done.returncode}): "
                         f"{done.stderr.strip().splitlines()[-1:] or ['no output']}")
    reports = []
    seen = set()
    for line in done.stderr.splitlines():
        parts = line.split(_SEPARATOR)
        if len(parts) != 4 or not parts[1].isdigit():
            raise MisraError(f"Expected cppcheck's reports as file, line, id, message, but got "
                             f"{line!r}")
        match = _MISRA_ID.match(parts[2])
        rule = match.group(1) if match else f"cppcheck:{parts[2]}"
        key = (parts[0], int(parts[1]), rule)
        if key not in seen:
            seen.add(key)
            reports.append((Path(parts[0]), int(parts[1]), rule, parts[3]))
    return reports


# -- the records -----------------------------------------------------------------------------

#: A record's place: a file, or a function in it (never a line number: lines move).
_WHERE = re.compile(r"[\w/.-]+\.[ch](:[A-Za-z_]\w*)?")


def load_deviations(path: Path = DEVIATIONS_PATH) -> list[Deviation]:
    """The records of ``path``; MisraError names the first malformed one."""
    try:
        document = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as err:
        raise MisraError(f"{path}: cannot be read ({err})") from err
    records = []
    for index, raw in enumerate(document.get("deviation", [])):
        label = f"{path}: deviation {index + 1}"
        if set(raw) != {"rule", "status", "reason", "where", "findings"}:
            raise MisraError(f"{label}: Expected the keys rule, status, reason, where, findings, "
                             f"but got {', '.join(sorted(raw))}")
        rule, status, reason, where = raw["rule"], raw["status"], raw["reason"], raw["where"]
        findings = raw["findings"]
        if not isinstance(findings, int) or isinstance(findings, bool) or findings < 1:
            raise MisraError(f"{label}: Expected findings, the number of findings the record "
                             f"covers, within [1, ...], but got {findings!r}")
        if not isinstance(rule, str) or not (re.fullmatch(r"\d+\.\d+", rule)
                                             or rule.startswith("cppcheck:")):
            raise MisraError(f"{label}: Expected a rule like \"10.4\" or \"cppcheck:<id>\", but "
                             f"got {rule!r}")
        if status not in STATUSES:
            raise MisraError(f"{label}: Expected a status among {', '.join(STATUSES)}, but got "
                             f"{status!r}")
        if not isinstance(reason, str) or len(reason.split()) < 3:
            raise MisraError(f"{label}: Expected a reason in words, but got {reason!r}")
        if (not isinstance(where, list) or not where
                or not all(isinstance(w, str) and _WHERE.fullmatch(w) for w in where)):
            raise MisraError(f"{label}: Expected where as a list of \"file\" or "
                             f"\"file:function\" (no line numbers), but got {where!r}")
        records.append(Deviation(rule, status, reason, tuple(where), findings))
    return records


def render_markdown(records: Sequence[Deviation]) -> str:
    """``docs/misra-deviations.md``: the records as a table, by rule."""
    lines = ["# MISRA C:2012 deviation records", "",
             "Rendered from `docs/misra-deviations.toml` by `abs-bench misra --render`; edit that "
             "file, not this one. The gate (`abs-bench misra`, "
             "`tests/tools/firmware/test_misra.py`) runs cppcheck's MISRA addon on the "
             "hand-written C and fails on a finding no record covers and on a record that "
             "covers nothing. `deviated`: a reviewed decision; "
             "`deferred`: not fixed yet, in a file another change edits this round.", "",
             "| rule | status | where | reason |", "|---|---|---|---|"]
    for record in sorted(records, key=lambda r: (_rule_key(r.rule), r.status, r.where)):
        where = "<br>".join(f"`{w}`" for w in record.where)
        reason = md_cell(record.reason).replace("\n", " ")
        lines.append(f"| {record.rule} | {record.status} | {where} | {reason} |")
    return "\n".join(lines) + "\n"


# -- the gate --------------------------------------------------------------------------------

def run_gate(records: Sequence[Deviation] | None = None) -> GateResult:
    """Analyse the hand-written C and hold every finding to ``records`` (default: the file's)."""
    if records is None:
        records = load_deviations()
    sources = c_sources()
    roots = source_roots()
    by_path = {path.resolve(): f"{name}/{path.name}" for name, root in roots.items()
               for path in root.glob("*.[ch]")}
    with tempfile.TemporaryDirectory(prefix="abs-misra-") as tmp:
        generated_dir = Path(tmp)
        generate_dbc_code(generated_dir)
        for path in sorted(generated_dir.iterdir()):
            by_path[path.resolve()] = f"generated/{path.name}"
        reports = run_cppcheck([path for _, path in sources],
                               [*roots.values(), generated_dir])
        generated_hashes = {name: normalised_sha256(path.read_text(encoding="utf-8"))
                            for path, name in by_path.items() if is_generated(name)}
    spans: dict[str, list[tuple[str, int, int]]] = {}
    findings = []
    generated_counts: Counter[str] = Counter()
    for file, line, rule, message in reports:
        name = by_path.get(file.resolve())
        if name is None:
            raise MisraError(f"cppcheck reported {file}, which is no file of the gate's")
        if is_generated(name):
            generated_counts[name] += 1
            continue
        if name not in spans:
            spans[name] = function_spans(file.read_text(encoding="utf-8"))
        findings.append(Finding(rule, name, line, function_at(spans[name], line), message))
    return judge(findings, records, {name: (digest, generated_counts[name])
                                     for name, digest in sorted(generated_hashes.items())})


def judge(findings: Sequence[Finding], records: Sequence[Deviation],
          generated: dict[str, tuple[str, int]] | None = None) -> GateResult:
    """Each finding with the first record that covers it; the records' entries that cover none;
    the records that cover another number of findings than they say."""
    used: set[tuple[int, str]] = set()
    counts: Counter[int] = Counter()
    covered: list[tuple[Finding, Deviation | None]] = []
    for finding in findings:
        match = None
        for index, record in enumerate(records):
            entry = record.covers(finding)
            if entry is not None:
                used.add((index, entry))
                counts[index] += 1
                match = record
                break
        covered.append((finding, match))
    stale = [(record, entry) for index, record in enumerate(records) for entry in record.where
             if (index, entry) not in used]
    miscounted = [(record, counts[index]) for index, record in enumerate(records)
                  if counts[index] != record.findings]
    return GateResult(list(findings), covered, stale, dict(generated or {}), miscounted)


def report_lines(result: GateResult) -> list[str]:
    """The gate's report: per rule the counts, the generated files, then every problem."""
    lines = [f"{'rule':<22} {'findings':>8} {'deviated':>8} {'deferred':>8} {'unexplained':>11}"]
    totals: Counter[str] = Counter()
    for rule, counts in result.counts_by_rule().items():
        totals.update(counts)
        lines.append(f"{rule:<22} {counts.total():>8} {counts['deviated']:>8} "
                     f"{counts['deferred']:>8} {counts['unexplained']:>11}")
    lines.append(f"{'total':<22} {totals.total():>8} {totals['deviated']:>8} "
                 f"{totals['deferred']:>8} {totals['unexplained']:>11}")
    lines.append("generated code (not gated; sha256 with cantools' banner date blanked, as "
                 "ecu/c/generated_dbc_c.json holds it) and its findings left out:")
    lines += [f"  {name}  {digest}  {count}" for name, (digest, count)
              in result.generated.items()]
    for finding in result.unexplained:
        lines.append(f"unexplained: rule {finding.rule} at {finding.path}:{finding.line} "
                     f"(in {finding.function or 'file scope'}): {finding.message}")
    for record, entry in result.stale:
        lines.append(f"stale: the record of rule {record.rule} for {entry} covers no finding")
    for record, count in result.miscounted:
        lines.append(f"miscounted: the record of rule {record.rule} for {', '.join(record.where)} "
                     f"says findings = {record.findings}, but covers {count}: review what "
                     "came or went there, then set the count")
    return lines
