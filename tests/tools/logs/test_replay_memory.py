"""Replay reads a log as a stream: memory a few bytes a tick, and a foreign log stopped at once.

The hostile pass measured ``replay`` holding the whole log (1e6 frames 424 MB, 3e6 frames
1.0 GB) and reading to the end before it said the log was not a bench log. Here the peak
memory of a replay process is compared between a log and one ten times as long (what grows
with the log is what the replay keeps per frame), and a foreign log is shown to be given up
after :data:`~abs_bench.logs.buslog.FOREIGN_FRAMES_LIMIT` frames, however long it is. The
figures asserted are memory, not time: they do not depend on the machine's load.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from abs_bench.errors import BenchError
from abs_bench.logs.buslog import FOREIGN_FRAMES_LIMIT, decode_log, scan_log
from abs_bench.logs.candump import LogRecord
from abs_dbc import Frame, default_codec

CODEC = default_codec()
#: Growth of a replay's peak memory allowed for 90 000 more ticks (≈ 230 000 more frames):
#: holding the frames took some 400 bytes each, about 90 MB here.
ALLOWED_GROWTH_KB = 20_000


def _record(tmp_path: Path, name: str, end_time_s: float) -> Path:
    """A run that never brakes (pedal 0): a tick a millisecond to the end time."""
    out = tmp_path / name
    done = subprocess.run([sys.executable, "-m", "abs_bench.cli", "run", "--bus", "inprocess",
                           "--core", "c", "--pedal", "0", "--end-time", str(end_time_s),
                           "--quiet", "--no-plots", "--out", str(out)],
                          capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr
    return out / "bus.log"


def _peak_kb(*argv: str) -> tuple[int, str]:
    """``abs-bench ARGV`` in a process of its own: its peak RSS [kB], and what it printed."""
    code = ("import resource, sys; from abs_bench.cli import main; "
            f"status = main({list(argv)!r}); "
            "print('peak', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss); "
            "sys.exit(status)")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=1800)
    assert done.returncode == 0, done.stdout + done.stderr
    return int(done.stdout.split("peak ")[-1]), done.stdout


@pytest.fixture(scope="module")
def logs(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    where = tmp_path_factory.mktemp("long")
    return _record(where, "short", 10.0), _record(where, "long", 100.0)


@pytest.mark.slow
def test_a_replays_memory_does_not_grow_with_the_log(logs: tuple[Path, Path]) -> None:
    short, long = logs
    assert long.stat().st_size > 9 * short.stat().st_size
    short_kb, _ = _peak_kb("replay", str(short), "--bus", "inprocess")
    long_kb, said = _peak_kb("replay", str(long), "--bus", "inprocess")
    assert "identical: every command matches" in said
    compared = int(said.split("compared ")[1].split()[0])
    assert compared > 99_000, said
    assert long_kb - short_kb < ALLOWED_GROWTH_KB, (short_kb, long_kb)


@pytest.mark.slow
def test_decode_streams_too_but_keeps_its_trace(logs: tuple[Path, Path]) -> None:
    """decode's output is the trace, so it grows with it; what it keeps besides is packed."""
    short, long = logs
    short_kb, _ = _peak_kb("decode", str(short), "--out", str(short.parent / "d"),
                           "--no-plots")
    long_kb, _ = _peak_kb("decode", str(long), "--out", str(long.parent / "d"), "--no-plots")
    ticks = 90_000
    assert (long_kb - short_kb) * 1024 / ticks < 1500, (short_kb, long_kb)


def _foreign(count: int, taken: list[int]) -> Iterator[LogRecord]:
    """``count`` frames of a bus that is not the bench's (an ID the DBC does not know)."""
    for number in range(1, count + 1):
        taken[0] = number
        yield LogRecord(number * 1e-3, Frame(0x7FF, bytes(8)), number)


@pytest.mark.parametrize("scan", [decode_log, scan_log])
def test_a_foreign_log_is_given_up_after_its_first_frames(scan: object) -> None:
    taken = [0]
    with pytest.raises(BenchError, match="not a log of an abs-bench run"):
        scan(_foreign(3_000_000, taken))  # type: ignore[operator]
    assert taken[0] == FOREIGN_FRAMES_LIMIT


@pytest.mark.slow
def test_a_foreign_log_on_the_command_line_is_one_line(tmp_path: Path) -> None:
    log = tmp_path / "other-car.log"
    with log.open("w", encoding="ascii") as handle:
        for k in range(300_000):
            handle.write(f"({k * 1e-3:.6f}) can0 2A{k % 10}#0011223344556677 R\n")
    for command in (["replay", str(log), "--bus", "inprocess", "--controller", "flc-vzlc"],
                    ["decode", str(log), "--out", str(tmp_path / "out")]):
        done = subprocess.run([sys.executable, "-m", "abs_bench.cli", *command],
                              capture_output=True, text=True, timeout=300)
        assert done.returncode == 2
        lines = [line for line in done.stderr.splitlines() if line.strip()]
        assert len(lines) == 1 and "not a log of an abs-bench run" in lines[0], done.stderr
