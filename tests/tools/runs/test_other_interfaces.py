"""The bench over a python-can interface other than SocketCAN: the path to a physical ECU.

A physical ECU on a USB-CAN adapter is reached through python-can's interface for that adapter
(``--bus pcan:PCAN_USBBUS1`` …, docs/real-hardware.md). No adapter is here, so these tests take
the one python-can interface that joins separate OS processes without kernel CAN or hardware,
``udp_multicast`` (each frame a UDP datagram to a multicast group), and hold what the document
promises of any interface:

* ``abs-bench run --bus udp_multicast:GROUP`` starts the plant and the ECU as their own
  processes on that bus, and a lockstep run gives the in-process run's trace byte for byte;
* ``--ecu external`` drives an ECU the bench did not start — here ``abs-ecu`` started apart,
  as a physical ECU is powered apart — with the same trace;
* ``--mode realtime`` makes its trial against that external ECU and names it when it refuses.

Each test has a multicast group and port of its own (``CAN_CONFIG``, which python-can reads),
with a hop limit of 0 so that no datagram leaves this host: tests running side by side, or
another machine on the network, never hear each other.
"""

from __future__ import annotations

import json
import random
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from abs_bench.cli import main

SHORT = ["--end-time", "0.3", "--no-plots", "--quiet"]


@pytest.fixture
def group(monkeypatch: pytest.MonkeyPatch) -> str:
    """A multicast group and port for this test alone (the port in python-can's CAN_CONFIG)."""
    rng = random.SystemRandom()
    port = rng.randrange(40_000, 60_000)
    monkeypatch.setenv("CAN_CONFIG", json.dumps({"port": port, "hop_limit": 0}))
    return f"239.{rng.randrange(1, 255)}.{rng.randrange(1, 255)}.{rng.randrange(1, 255)}"


@pytest.fixture
def external_ecu(group: str, tmp_path: Path) -> Iterator[subprocess.Popen[bytes]]:
    """``abs-ecu`` started apart on the group, as a physical ECU is: the bench does not own it."""
    stderr = (tmp_path / "external-ecu.stderr").open("wb")
    ecu = subprocess.Popen([str(Path(sys.executable).with_name("abs-ecu")),
                            "-i", "udp_multicast", "-c", group, "--exit-after-idle-s", "30"],
                           stdout=subprocess.DEVNULL, stderr=stderr)
    try:
        yield ecu
    finally:
        ecu.terminate()
        ecu.wait(timeout=10)
        stderr.close()


def _in_process(tmp_path: Path, *vehicle: str) -> bytes:
    out = tmp_path / "inprocess"
    assert main(["run", "--bus", "inprocess", *vehicle, *SHORT, "--out", str(out)]) == 0
    return (out / "trace.csv").read_bytes()


@pytest.mark.slow
@pytest.mark.parametrize("vehicle", [[], ["--vehicle", "four-wheel"]],
                         ids=["quarter-car", "four-wheel"])
def test_a_lockstep_run_over_udp_multicast_gives_the_in_process_trace(
        group: str, tmp_path: Path, vehicle: list[str]) -> None:
    out = tmp_path / "multicast"
    assert main(["run", "--bus", f"udp_multicast:{group}", *vehicle, *SHORT,
                 "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["contract"]["met"] and summary["contract"]["ticks"] == 300
    assert (out / "abs-ecu.stderr").exists(), "the bench started the ECU as its own process"
    assert (out / "trace.csv").read_bytes() == _in_process(tmp_path, *vehicle)
    assert (out / "bus.log").stat().st_size > 0


@pytest.mark.slow
def test_an_external_ecu_on_another_interface_is_driven_as_the_benchs_own(
        group: str, tmp_path: Path, external_ecu: subprocess.Popen[bytes]) -> None:
    out = tmp_path / "external"
    assert main(["run", "--bus", f"udp_multicast:{group}", "--ecu", "external", *SHORT,
                 "--out", str(out)]) == 0
    assert not (out / "abs-ecu.stderr").exists(), "the bench started no ECU of its own"
    assert external_ecu.poll() is None, "the external ECU outlives the run, as hardware does"
    assert (out / "trace.csv").read_bytes() == _in_process(tmp_path)


@pytest.mark.slow
def test_real_time_against_an_external_ecu_is_judged_by_its_trial(
        group: str, tmp_path: Path, external_ecu: subprocess.Popen[bytes],
        capsys: pytest.CaptureFixture[str]) -> None:
    # Whether the trial holds depends on this machine's load: both outcomes are checked for
    # what they must say, neither is expected.
    out = tmp_path / "realtime"
    status = main(["run", "--bus", f"udp_multicast:{group}", "--ecu", "external",
                   "--mode", "realtime", *SHORT, "--out", str(out)])
    err = capsys.readouterr().err
    assert "Traceback" not in err
    if status == 0:
        summary = json.loads((out / "summary.json").read_text())
        assert summary["contract"]["mode"] == "realtime"
        assert summary["realtime_trial"]["holds"] is True
    else:
        assert status == 2
        line = [x for x in err.splitlines() if x.strip()][-1]
        assert "trial with the external ECU on udp_multicast:" in line, line
        assert not (out / "trace.csv").exists(), "a refused run records nothing"
