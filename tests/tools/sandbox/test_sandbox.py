"""The sandbox itself, from the host: its command line, its init script, its error messages.

The fast tests need no kernel. The ``slow`` ones boot User-Mode Linux (about 1 s each) through
the ``uml_sandbox`` fixture, which skips only where no sandbox can be had (and fails on CI).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from abs_bench import cli, sandbox
from abs_bench.errors import BenchError
from abs_bench.sandbox import kernel as uml_provision

ABS_BENCH = [sys.executable, "-m", "abs_bench.cli"]
REPO = Path(__file__).resolve().parents[3]


def _abs_bench(*args: str, **kwargs: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*ABS_BENCH, *args], capture_output=True, text=True, timeout=120, check=False, **kwargs
    )  # type: ignore[call-overload]


# ---------------------------------------------------------------------------------------------
# Without a kernel


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["sandbox"], "expected a command to run"),
        (["sandbox", "--timeout", "-1", "--", "true"], "expected --timeout > 0 s"),
        (["sandbox", "--provision-only", "--", "true"], "--provision-only takes no command"),
        (["vcan-up", "--channel", "no such name"], "expected an interface name"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(args: list[str], expected: str) -> None:
    done = _abs_bench(*args)
    assert done.returncode == 2
    assert expected in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1, done.stderr
    assert "Traceback" not in done.stderr


def test_vcan_up_explains_a_kernel_without_can() -> None:
    if sandbox.kernel_has_can() or sandbox.inside_sandbox():
        pytest.skip("this kernel has CAN: the no-CAN message cannot appear here")
    done = _abs_bench("vcan-up")
    assert done.returncode != 0
    assert "no SocketCAN" in done.stderr
    assert "abs-bench sandbox" in done.stderr


def test_vcan_available_is_false_for_an_interface_that_does_not_exist() -> None:
    assert sandbox.vcan_available("nosuchcan9") is False


def test_inside_sandbox_follows_its_marker(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv(sandbox.INSIDE_SANDBOX_ENV, "1")
    assert sandbox.inside_sandbox()
    monkeypatch.delenv(sandbox.INSIDE_SANDBOX_ENV)
    assert not sandbox.inside_sandbox()


def test_cache_dir_follows_its_variable(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv(sandbox.SANDBOX_DIR_ENV, str(tmp_path / "uml"))
    assert sandbox.cache_dir() == tmp_path / "uml"


def test_missing_packages_are_named_when_not_root(monkeypatch: pytest.MonkeyPatch) -> None:
    real_which = uml_provision.which_program
    monkeypatch.setattr(uml_provision, "which_program",
                        lambda p: None if p in ("candump", "patchelf") else real_which(p))
    monkeypatch.setattr(uml_provision, "_is_root", lambda: False)
    monkeypatch.setattr(uml_provision, "platform_problem", lambda: None)
    assert {"can-utils", "patchelf"} <= set(sandbox.missing_host_packages())
    with pytest.raises(BenchError, match=r"missing here: .*can-utils.*apt-get install"):
        sandbox.ensure_host_packages()


def test_unsupported_architecture_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(uml_provision.platform, "machine", lambda: "aarch64")
    with pytest.raises(BenchError, match=r"x86_64 host.*aarch64"):
        sandbox.run(["true"])


def test_environment_file_reproduces_every_value(tmp_path: Path) -> None:
    env = {
        "PLAIN": "value",
        "SPACES": "a b  c",
        "QUOTES": "it's \"quoted\"",
        "NEWLINE": "line1\nline2",
        "DOLLAR": "$HOME `id` $(id)",
        "EMPTY": "",
    }
    env_file = tmp_path / "env.sh"
    env_file.write_text(sandbox.env_file_text({**env, "NOT-A-NAME": "x"}))
    done = subprocess.run(
        ["sh", "-c", f'. "{env_file}" && env -0'],
        capture_output=True,
        check=True,
        env={"PATH": os.defpath},
    )
    got = dict(
        item.decode().split("=", 1) for item in done.stdout.split(b"\0") if b"=" in item
    )
    assert {key: got.get(key) for key in env} == env
    assert "NOT-A-NAME" not in got


def test_init_script_sets_up_can_in_order_and_always_halts(tmp_path: Path) -> None:
    kernel = sandbox.Kernel(
        binary=tmp_path / "linux", modules=tmp_path / "mods", package_version="x", libc_version="y"
    )
    text = sandbox.init_script(kernel, tmp_path / "run", ["/bin/echo", "a b"], tmp_path)
    lines = text.splitlines()
    assert lines[0] == "#!/bin/sh"
    positions = [text.index(str(tmp_path / "mods" / module)) for module in sandbox.CAN_MODULES]
    assert positions == sorted(positions)
    assert text.index("ip link add dev vcan0 type vcan") > positions[-1]
    assert "mount -t tmpfs -o mode=1777 tmpfs /tmp" in text
    assert "/bin/echo 'a b' </dev/null" in text
    assert lines[-1] == "echo o > /proc/sysrq-trigger" and "halt -f" in lines[-2]
    shared = sandbox.init_script(kernel, tmp_path / "run", ["true"], tmp_path, private_tmp=False)
    assert "tmpfs /tmp" not in shared


def test_cli_registers_both_subcommands() -> None:
    parser = cli.build_parser()
    for name in ("sandbox", "vcan-up"):
        assert parser.parse_args([name] if name == "vcan-up" else [name, "true"]).command == name


# ---------------------------------------------------------------------------------------------
# Booting the kernel


@pytest.mark.slow
def test_sandbox_passes_exit_status_and_keeps_outputs_apart(uml_sandbox: sandbox.Kernel) -> None:
    done = _abs_bench(
        "sandbox", "--timing", "--", "sh", "-c", "echo out; echo err >&2; ip -br link; exit 3"
    )
    assert done.returncode == 3, done.stderr
    assert done.stdout.splitlines()[0] == "out"
    assert any(line.startswith("vcan0") and "UP" in line for line in done.stdout.splitlines())
    assert "err" in done.stderr.splitlines()
    assert "out" not in done.stderr
    assert "boot to vcan0 up" in done.stderr


@pytest.mark.slow
def test_sandbox_runs_in_the_callers_directory_with_its_environment(
    uml_sandbox: sandbox.Kernel,
) -> None:
    script = (
        "import os, sys, can\n"
        "for value in (os.getcwd(), sys.prefix, os.environ['ABS_PROBE'],"
        " os.environ['ABS_BENCH_IN_SANDBOX']):\n"
        "    print(value)"
    )
    done = _abs_bench(
        "sandbox", "--", "python", "-c", script,
        cwd=REPO / "tests",
        env={**os.environ, "ABS_PROBE": "it's here, with spaces"},
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [
        str(REPO / "tests"), sys.prefix, "it's here, with spaces", "1"
    ]


@pytest.mark.slow
def test_two_sandboxes_at_once_keep_their_own_files(uml_sandbox: sandbox.Kernel) -> None:
    runs = [
        subprocess.Popen(
            [*ABS_BENCH, "sandbox", "--", "sh", "-c", f"sleep 1; echo run{k}; exit {10 + k}"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for k in range(2)
    ]
    for k, proc in enumerate(runs):
        out, err = proc.communicate(timeout=120)
        assert (proc.returncode, out) == (10 + k, f"run{k}\n"), err


@pytest.mark.slow
def test_a_setup_failure_inside_is_reported(uml_sandbox: sandbox.Kernel, tmp_path: Path) -> None:
    broken = dataclasses.replace(uml_sandbox, modules=tmp_path / "no-modules-here")
    with pytest.raises(BenchError, match=r"set-up failed: insmod net/can/can\.ko failed") as info:
        sandbox.run(["true"], kernel=broken)
    # The run directory is kept for the user to inspect; this test has seen enough of it.
    kept = Path(str(info.value).rsplit("run directory kept: ", 1)[1].rstrip(")"))
    assert (kept / "init").is_file()
    shutil.rmtree(kept)


@pytest.mark.slow
def test_a_command_past_its_timeout_is_stopped(uml_sandbox: sandbox.Kernel) -> None:
    with pytest.raises(BenchError, match="did not finish within 3 s"):
        sandbox.run(["sleep", "60"], timeout_s=3)


@pytest.mark.slow
def test_provisioning_again_is_a_no_op(uml_sandbox: sandbox.Kernel) -> None:
    stamp = sandbox.cache_dir() / "provisioned.json"
    before = stamp.stat().st_mtime_ns
    assert sandbox.provision() == uml_sandbox
    assert stamp.stat().st_mtime_ns == before


def test_round_trip_summary_percentiles() -> None:
    from abs_bench.bench.measure_bus import summarize

    stats = summarize([k / 1000 for k in range(1, 101)])  # 1 ms … 100 ms
    assert stats.count == 100
    assert stats.p50_us == pytest.approx(50_500)
    assert stats.p99_us == pytest.approx(99_010)
    assert stats.max_us == pytest.approx(100_000)
    with pytest.raises(BenchError, match="at least 2"):
        summarize([0.001])


def test_seccomp_is_the_default_and_can_be_turned_off(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(sandbox.SECCOMP_ENV, raising=False)
    assert sandbox.seccomp_wanted() is True
    monkeypatch.setenv(sandbox.SECCOMP_ENV, "off")
    assert sandbox.seccomp_wanted() is False
    monkeypatch.setenv(sandbox.SECCOMP_ENV, "sometimes")
    with pytest.raises(BenchError, match="on or off"):
        sandbox.seccomp_wanted()


def test_each_sandbox_claims_a_cpu_of_its_own_while_one_is_free(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv(sandbox.SANDBOX_DIR_ENV, str(tmp_path))
    monkeypatch.setattr(os, "sched_getaffinity", lambda _pid: {0, 1})
    with sandbox._claim_cpu() as first, sandbox._claim_cpu() as second:
        assert {first, second} == {0, 1} and first == 1  # the highest CPU first
        with sandbox._claim_cpu() as third:
            assert third == 1  # all taken: share, do not fail
    with sandbox._claim_cpu() as again:
        assert again == 1  # released when the sandbox ended
