"""``--ecu-cmd`` and ``--ecu external``: another ECU process on the bus, judged as the bench's own.

The bench's own Python ECU started through ``--ecu-cmd`` gives the very trace of the built-in
bus run; a CMD that cannot be started, exits early or never answers is one line and a non-zero
exit, and the run directory's earlier files are left alone when the CMD is refused up front.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from abs_bench.cli import main

RUN = ["run", "--bus", "socketcan:vcan0", "--surface", "dry_asphalt", "--end-time", "0.3",
       "--no-plots", "--quiet"]
ABS_ECU = "abs-ecu -i {interface} -c {channel} --watchdog-ms 10000"


def _one_error_line(err: str) -> str:
    lines = [line for line in err.splitlines() if line.strip()]
    assert lines, "expected an error line"
    assert "Traceback" not in err
    return lines[-1]


@pytest.mark.bus
def test_our_python_ecu_through_ecu_cmd_gives_the_built_in_trace(tmp_path: Path) -> None:
    assert main([*RUN, "--out", str(tmp_path / "built-in")]) == 0
    assert main([*RUN, "--ecu-cmd", ABS_ECU, "--out", str(tmp_path / "cmd")]) == 0
    assert (tmp_path / "cmd" / "trace.csv").read_bytes() == (
        tmp_path / "built-in" / "trace.csv").read_bytes()
    summary = json.loads((tmp_path / "cmd" / "summary.json").read_text())
    assert summary["controller"] == "ecu-cmd"
    assert summary["ecu_under_test"]["kind"] == "command"
    assert summary["contract"]["met"] is True
    assert "ecu_settings" not in summary  # not the bench controller's identity
    assert (tmp_path / "cmd" / "ecu.stderr").is_file()


@pytest.mark.bus
def test_faulted_run_reaches_the_ecu_through_its_environment(tmp_path: Path) -> None:
    """No bus options in CMD: python-can's CAN_INTERFACE/CAN_CHANNEL put abs-ecu on the fault
    gateway's ECU side, and the run equals the bench's own ECU's through the gateway."""
    fault = ["--fault", "drop:WheelSpeed:rate=0.05:seed=3"]
    assert main([*RUN, *fault, "--out", str(tmp_path / "built-in")]) == 0
    cmd = "abs-ecu --watchdog-ms 3600000 --partner-timeout-s 0"
    assert main([*RUN, *fault, "--ecu-cmd", cmd, "--out", str(tmp_path / "cmd")]) == 0
    assert (tmp_path / "cmd" / "trace.csv").read_bytes() == (
        tmp_path / "built-in" / "trace.csv").read_bytes()


@pytest.mark.bus
@pytest.mark.parametrize("fault", ["silence:PLANT:from=0.1:for=100ms", "down:from=0.1:for=100ms"])
def test_an_ecu_that_ends_itself_after_seconds_of_silence_survives_a_faulted_silence(
        tmp_path: Path, fault: str) -> None:
    """In lockstep the ticks no answer can cross are paced at the control tick: 100 simulated
    ms of silence are not 100 reply timeouts (10 s) of wall time, which an ECU with an idle
    exit of a few seconds (here abs-ecu's --partner-timeout-s 5) took for the end of the run.
    It ends as the bench's own ECU does, whose idle exit is off."""
    faulted = ["--fault", fault]
    assert main([*RUN, *faulted, "--out", str(tmp_path / "built-in")]) == 0
    cmd = "abs-ecu --watchdog-ms 3600000 --partner-timeout-s 5"
    assert main([*RUN, *faulted, "--ecu-cmd", cmd, "--out", str(tmp_path / "cmd")]) == 0
    assert (tmp_path / "cmd" / "trace.csv").read_bytes() == (
        tmp_path / "built-in" / "trace.csv").read_bytes()
    summary = json.loads((tmp_path / "cmd" / "summary.json").read_text())
    assert summary["missed_commands"] >= 100  # the silence was there, and unanswered


@pytest.mark.bus
def test_an_external_ecu_already_running_is_judged_the_same(tmp_path: Path) -> None:
    assert main([*RUN, "--out", str(tmp_path / "built-in")]) == 0
    ecu = subprocess.Popen([str(Path(sys.executable).parent / "abs-ecu"), "-i", "socketcan",
                            "-c", "vcan0", "--watchdog-ms", "10000"],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert main([*RUN, "--ecu", "external", "--out", str(tmp_path / "external")]) == 0
    finally:
        ecu.send_signal(signal.SIGTERM)
        ecu.wait(10)
    assert (tmp_path / "external" / "trace.csv").read_bytes() == (
        tmp_path / "built-in" / "trace.csv").read_bytes()
    summary = json.loads((tmp_path / "external" / "summary.json").read_text())
    assert summary["ecu_under_test"] == {"kind": "external"}


@pytest.mark.bus
@pytest.mark.parametrize(("cmd", "said"), [
    ("sh -c 'exit 3'", "ecu exited with status 3"),
    ("sleep 60", "Expected a frame from the ECU within"),
])
def test_an_ecu_that_exits_or_never_answers_is_one_line(
        cmd: str, said: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*RUN, "--ecu-cmd", cmd, "--out", str(tmp_path)]) == 2
    assert said in _one_error_line(capsys.readouterr().err)


@pytest.mark.parametrize(("options", "said"), [
    (["--ecu-cmd", "no-such-ecu-program --channel {channel}"], "on the PATH"),
    (["--ecu-cmd", "/nonexistent/ecu"], "executable file"),
    (["--ecu-cmd", "abs-ecu -c {bus}"], "as fields in --ecu-cmd"),
    (["--ecu-cmd", "abs-ecu 'unbalanced"], "shell-quoted"),
    (["--ecu-cmd", ABS_ECU, "--ecu", "external"], "not both"),
    (["--ecu-cmd", ABS_ECU, "--controller", "pid"], "Expected no --controller"),
    (["--ecu-cmd", ABS_ECU, "--secoc", "on"], "--secoc off"),
    (["--ecu-cmd", ABS_ECU, "--bus", "inprocess"], "Expected a bus"),
])
def test_a_bad_ecu_option_is_refused_before_anything_is_written(
        options: list[str], said: str, tmp_path: Path,
        capsys: pytest.CaptureFixture[str]) -> None:
    earlier = tmp_path / "trace.csv"
    earlier.write_text("an earlier run's trace\n")
    status = main(["run", "--end-time", "0.1", "--no-plots", "--quiet", "--out", str(tmp_path),
                   *options])
    assert status == 2
    assert said in _one_error_line(capsys.readouterr().err)
    assert earlier.read_text() == "an earlier run's trace\n"


SWEEP = ["sweep", "--surface", "dry_asphalt", "--speed", "15", "--end-time", "0.3",
         "--workers", "1", "--name", "ecu-cmd-sweep"]


@pytest.mark.bus
def test_a_sweep_with_ecu_cmd_gives_the_bench_ecus_rows(tmp_path: Path) -> None:
    from abs_bench.campaigns.dataset import read_rows

    assert main([*SWEEP, "--bus", "netns", "--out", str(tmp_path / "bench")]) == 0
    assert main([*SWEEP, "--bus", "netns", "--ecu-cmd", ABS_ECU,
                 "--out", str(tmp_path / "cmd")]) == 0
    (bench,) = read_rows(tmp_path / "bench")
    (cmd,) = read_rows(tmp_path / "cmd")
    assert cmd["status"] == "ok" and cmd["controller"] == "ecu-cmd"
    assert (cmd["core"], bench["core"]) == ("ecu-cmd", "python")  # what ran, not a default
    assert cmd["run_key"] != bench["run_key"]
    for column in ("stopping_distance_m", "final_vehicle_speed_m_s", "ticks", "contract_met"):
        assert cmd[column] == bench[column], column
    # The report's command that makes the worst run again starts that ECU, not a core.
    from abs_bench.campaigns.report import write_report

    text = write_report(tmp_path / "cmd", tmp_path / "report", worst=1).path.read_text()
    assert f"--ecu-cmd '{ABS_ECU}'" in text and "--core ecu-cmd" not in text


def test_a_sweep_with_ecu_cmd_in_process_is_refused(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*SWEEP, "--ecu-cmd", ABS_ECU, "--out", str(tmp_path)]) == 2
    assert "Expected --bus netns or sandbox" in _one_error_line(capsys.readouterr().err)
    assert main([*SWEEP, "--bus", "netns", "--core", "python", "c", "--ecu-cmd", ABS_ECU,
                 "--out", str(tmp_path)]) == 2
    assert "Expected no controller or core axis" in _one_error_line(capsys.readouterr().err)


def test_a_campaign_run_with_ecu_cmd_has_its_own_key_and_command(tmp_path: Path) -> None:
    from abs_bench.campaigns.commands import reproduce_command
    from abs_bench.campaigns.spec import RunSpec
    from abs_plant.scenario import Scenario

    bench = RunSpec(Scenario(end_time_s=0.3), "flc-vzlc", bus="netns")
    assert "ecu_cmd" not in bench.parameters()  # the bench ECU's keys are unchanged
    other = RunSpec(Scenario(end_time_s=0.3), "ecu-cmd", bus="netns", ecu_cmd=ABS_ECU)
    assert RunSpec.from_parameters(other.parameters()) == other
    command = reproduce_command(other.parameters(), "out", tmp_path, "key")
    assert f"--ecu-cmd '{ABS_ECU}'" in command and "--controller" not in command


def test_a_sweep_row_of_another_ecu_names_it_not_the_bench_core() -> None:
    from abs_bench.campaigns.execute import identity_row
    from abs_bench.campaigns.spec import RunSpec
    from abs_plant.scenario import Scenario

    def row(spec: RunSpec) -> dict[str, object]:
        return identity_row({"campaign": "c", "run_key": "k", "code": {},
                             "parameters": spec.parameters()})

    assert row(RunSpec(Scenario(end_time_s=0.3), "flc-vzlc", core="c", bus="netns"))[
        "core"] == "c"
    other = RunSpec(Scenario(end_time_s=0.3), "ecu-cmd", bus="netns", ecu_cmd=ABS_ECU)
    assert row(other)["core"] == "ecu-cmd" and row(other)["controller"] == "ecu-cmd"
    # The row keeps the command: the report's "make it again" line needs it.
    assert row(other)["ecu_cmd"] == ABS_ECU and "ecu_cmd" not in row(RunSpec(
        Scenario(end_time_s=0.3), "flc-vzlc", bus="netns"))


FAULTS = ["faults", "--surfaces", "dry_asphalt", "--quick", "--end-time", "0.3", "--quiet"]


@pytest.mark.bus
def test_faults_with_an_ecu_that_never_answers_is_one_line(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([*FAULTS, "--bus", "socketcan:vcan0", "--ecu-cmd", "sleep 60",
                 "--out", str(tmp_path)]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert "Expected the fault-free run on dry_asphalt to finish" in line, line
    assert "Expected a frame from the ECU within" in line, line


def test_a_failed_reference_run_is_one_line_with_its_cause(
        tmp_path: Path, capsys: pytest.CaptureFixture[str],
        monkeypatch: pytest.MonkeyPatch) -> None:
    from abs_bench.faults import campaign

    def fails(*_args: object, **_kwargs: object) -> None:
        raise RuntimeError("the plant stopped\nits second line")

    monkeypatch.setattr(campaign, "run_case_inprocess", fails)
    assert main([*FAULTS, "--out", str(tmp_path)]) == 2
    line = _one_error_line(capsys.readouterr().err)
    assert line.endswith("but it failed: RuntimeError: the plant stopped its second line"), line
