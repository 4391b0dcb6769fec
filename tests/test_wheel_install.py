"""The bench as a user of a release gets it: a wheel, installed (not editable) into a fresh venv.

The wheel is built from a copy of the working tree without build isolation (offline: the test
extra pins setuptools ≥ 77 into the project's venv); the fresh venv gets the wheel alone and
reaches the third-party dependencies through one ``.pth`` line naming the project venv's
site-packages (a ``.pth`` line adds a folder but runs none of its ``.pth`` files, so the
editable install of the checkout stays out). From a folder outside the checkout, the installed
``abs-bench`` runs a stop with each core; the C firmware builds inside the installed package;
each trace equals, byte for byte, the same stop run by the checkout.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from abs_dbc import c_build

ROOT = Path(__file__).resolve().parents[1]

#: What a build or a run of the checkout leaves behind, which the wheel must not depend on:
#: anywhere in the tree, and in its top folder only (``tools/runs`` is a package).
_BUILT = shutil.ignore_patterns("build", "dist", "*.egg-info", "__pycache__", ".mypy_cache",
                                ".pytest_cache", ".ruff_cache", ".hypothesis")
_TOP_ONLY = {".git", ".venv", ".sandbox", "bench-out", "runs", "out"}


def _not_sources(folder: str, names: list[str]) -> set[str]:
    top = {name for name in names if name in _TOP_ONLY} if Path(folder) == ROOT else set()
    return set(_BUILT(folder, names)) | top


def _run(argv: list[str], cwd: Path, env: dict[str, str] | None = None) -> str:
    done = subprocess.run(argv, cwd=cwd, env=env, capture_output=True, text=True, check=False,
                          timeout=900)
    assert done.returncode == 0, f"{argv} failed:\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done.stdout


@pytest.fixture(scope="module")
def installed(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh venv with the wheel of the working tree installed; its ``bin`` folder."""
    work = tmp_path_factory.mktemp("wheel")
    tree = work / "tree"
    shutil.copytree(ROOT, tree, symlinks=True, ignore=_not_sources)
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q",
          "-w", str(work / "dist"), str(tree)], cwd=work)
    wheels = sorted((work / "dist").glob("abs_can_bench-*.whl"))
    assert len(wheels) == 1, wheels
    venv = work / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", str(venv)], cwd=work)
    python = venv / "bin" / "python"
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "-q",
          str(wheels[0])], cwd=work)
    purelib = _run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                   cwd=work).strip()
    (Path(purelib) / "abs_bench_test_dependencies.pth").write_text(
        sysconfig.get_paths()["purelib"] + "\n")
    return venv / "bin"


def _clean_env(tmp: Path) -> dict[str, str]:
    """The environment without anything that points into the checkout."""
    env = {k: v for k, v in os.environ.items()
           if not k.startswith(("ABS_", "PYTHON", "VIRTUAL_ENV"))}
    env["XDG_CACHE_HOME"] = str(tmp / "cache")
    return env


@pytest.mark.slow
def test_the_wheel_holds_every_package(installed: Path) -> None:
    listing = _run([str(installed / "python"), "-c",
                    "import abs_bench.cli, abs_bench.runs.inprocess, abs_bench.campaigns.spec, "
                    "abs_ecu.c_build as b, abs_plant, abs_link, abs_dbc; "
                    "print(b.source_dir()); print(abs_bench.cli.__file__)"],
                   cwd=installed.parent)
    source, cli = listing.splitlines()
    assert "site-packages" in source and str(ROOT) not in source
    assert "site-packages" in cli and str(ROOT) not in cli


@pytest.mark.slow
@pytest.mark.parametrize("core", ["python", "c"])
def test_the_installed_bench_runs_a_stop_as_the_checkout_does(installed: Path, core: str,
                                                              tmp_path: Path) -> None:
    argv = ["run", "--bus", "inprocess", "--core", core, "--surface", "dry_asphalt",
            "--no-plots", "--quiet"]
    _run([str(installed / "abs-bench"), *argv, "--out", str(tmp_path / "wheel")], cwd=tmp_path,
         env=_clean_env(tmp_path))
    _run([sys.executable, "-m", "abs_bench.cli", *argv, "--out", str(tmp_path / "checkout")],
         cwd=tmp_path)
    wheel_trace = (tmp_path / "wheel" / "trace.csv").read_bytes()
    assert wheel_trace == (tmp_path / "checkout" / "trace.csv").read_bytes()
    assert len(wheel_trace.splitlines()) > 100


def test_a_read_only_install_builds_in_the_users_cache(tmp_path: Path,
                                                       monkeypatch: pytest.MonkeyPatch) -> None:
    source = tmp_path / "site-packages" / "abs_ecu" / "c"
    source.mkdir(parents=True)
    monkeypatch.delenv("ABS_ECU_C_BUILD_DIR", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    assert c_build.build_home(source, "ABS_ECU_C_BUILD_DIR") == source / "build"
    # Root may write anywhere, so the read-only case is the permission check's answer.
    monkeypatch.setattr(os, "access", lambda _path, _mode: False)
    home = c_build.build_home(source, "ABS_ECU_C_BUILD_DIR")
    assert home.parent == tmp_path / "cache" / "abs-can-bench" and home.name.startswith("c-")
    monkeypatch.setenv("ABS_ECU_C_BUILD_DIR", str(tmp_path / "mine"))
    assert c_build.build_home(source, "ABS_ECU_C_BUILD_DIR") == tmp_path / "mine"
