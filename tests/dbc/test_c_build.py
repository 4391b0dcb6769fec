"""The one cffi build scaffolding (:mod:`abs_dbc.c_build`) on a module of its own: built and
loaded, reused while its stamp holds, rebuilt when it changes, and a compile error raised as the
caller's own error class with the compiler's words."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from abs_dbc import c_build

HEADER = "/* cffi:begin */\nint twice(int x);\n/* cffi:end */\n"


class ToyBuildError(RuntimeError):
    pass


def toy(tmp_path: Path, body: str) -> c_build.CffiModule:
    src = tmp_path / "src"
    src.mkdir(exist_ok=True)
    (src / "toy.h").write_text(HEADER, encoding="ascii")
    (src / "toy.c").write_text(f'#include "toy.h"\nint twice(int x) {{ {body} }}\n',
                               encoding="ascii")
    return c_build.CffiModule(
        name="_abs_toy", cdef=c_build.cdef_regions(src, ("toy.h",), ToyBuildError),
        headers=("toy.h",), sources=[(src / "toy.c", ("-std=c99", "-Wall", "-Werror"))],
        include_dirs=(src,), wrapper_flags=("-O2",), link_flags=(), what="the toy")


def load(artefact: Path) -> object:
    spec = importlib.util.spec_from_file_location("_abs_toy", artefact)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_module_is_built_reused_and_rebuilt(tmp_path: Path) -> None:
    cc = c_build.compiler(ToyBuildError)
    module = toy(tmp_path, "return 2 * x;")
    built = c_build.build_cffi_module(module, tmp_path / "build", "stamp-1", cc, ToyBuildError)
    assert load(built.artefact).lib.twice(21) == 42  # type: ignore[attr-defined]
    # Nothing of the temporary build directory stays behind.
    assert sorted(p.name for p in built.directory.iterdir()) == sorted(
        [built.artefact.name, "stamp"])
    first = built.artefact.stat().st_mtime_ns
    again = c_build.build_cffi_module(module, tmp_path / "build", "stamp-1", cc, ToyBuildError)
    assert again.artefact.stat().st_mtime_ns == first
    c_build.build_cffi_module(module, tmp_path / "build", "stamp-2", cc, ToyBuildError)
    assert (tmp_path / "build" / "stamp").read_text() == "stamp-2"


def test_a_compile_error_is_the_callers_error_with_the_compilers_words(tmp_path: Path) -> None:
    module = toy(tmp_path, "return undeclared;")
    with pytest.raises(ToyBuildError, match=r"(?s)compiling toy\.c.*undeclared"):
        c_build.build_cffi_module(module, tmp_path / "build", "s", c_build.compiler(ToyBuildError),
                                  ToyBuildError)
    assert not c_build.extension_path(tmp_path / "build", "_abs_toy").exists()


def test_a_header_without_declarations_is_named(tmp_path: Path) -> None:
    (tmp_path / "bare.h").write_text("int nothing;\n", encoding="ascii")
    with pytest.raises(ToyBuildError, match=r"region in c/bare\.h"):
        c_build.cdef_regions(tmp_path, ("bare.h",), ToyBuildError, "c/")
