"""One scaffolding for the project's cffi API-mode extension modules.

The plant stepper (:mod:`abs_plant.c_build`), the fused closed loop
(:mod:`abs_bench.runs.closed_loop_build`) and the C firmware (:mod:`abs_ecu.c_build`) are each
a set of C sources, the cffi declarations read from their headers' ``/* cffi:begin */ …
/* cffi:end */`` regions, and a wrapper that cffi writes; what differs between them is the
sources and their flags, not how a module is built. This module builds one
(:func:`build_cffi_module`): every source compiled into a temporary directory beside the build,
the wrapper compiled and everything linked there, and the module renamed into place with its
stamp, so a process loading it meanwhile sees a whole file. The stamp is the sha256 of every
input (:func:`inputs_digest`); an unchanged stamp reuses the build.

It sits in the bottom package because the firmware and the plant may not import each other
while the fused loop joins both; the DBC's C codec that two of them compile is generated here
too (:func:`generate_dbc_sources`, cantools at build time).

Every function raises the caller's own error class (``error``), so that each package keeps its
``CBuildError`` under its own root.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import io
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

_CFFI_REGION = re.compile(r"/\* cffi:begin \*/\n(.*?)/\* cffi:end \*/", re.DOTALL)


@dataclass(frozen=True)
class Build:
    """One finished build: its directory and its artefact (the extension module)."""

    directory: Path
    artefact: Path


def build_home(source: Path, override_variable: str) -> Path:
    """Where a C build beside ``source`` goes.

    ``override_variable``'s value if it is set; else ``source/build`` (git-ignored in a
    checkout, beside the sources in an installed package) when that folder can be written;
    else, for a package installed read-only (a system site-packages, a user without the
    rights), a folder of the user's cache (``$XDG_CACHE_HOME`` or ``~/.cache``) named after
    the source folder, so two installs never share one build.
    """
    override = os.environ.get(override_variable)
    if override:
        return Path(override)
    beside = source / "build"
    if _writable(beside):
        return beside
    cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    key = hashlib.sha256(str(source.resolve()).encode()).hexdigest()[:16]
    return cache / "abs-can-bench" / f"{source.name}-{key}"


def _writable(folder: Path) -> bool:
    """Whether ``folder`` exists writable, or could be made in a writable parent."""
    existing = folder
    while not existing.exists():
        existing = existing.parent
    return os.access(existing, os.W_OK | os.X_OK)


def compiler(error: type[Exception]) -> str:
    """The host C compiler (``CC``, else ``gcc``); ``error`` if there is none."""
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise error(f"Expected a C compiler {cc!r} on PATH (scripts/setup installs gcc), "
                    "but found none.")
    return cc


def compiler_version(cc: str) -> str:
    """``cc --version``'s whole output (an input of every stamp)."""
    done = subprocess.run([cc, "--version"], capture_output=True, text=True, check=False)
    return done.stdout


def cdef_regions(folder: Path, headers: Iterable[str], error: type[Exception],
                 shown_as: str = "") -> str:
    """The cffi declarations: each header's marked region, in ``headers``' order.

    ``shown_as`` prefixes a header's name in the message that says one has no region
    (``plant/c/``).
    """
    parts = []
    for header in headers:
        regions = _CFFI_REGION.findall((folder / header).read_text(encoding="utf-8"))
        if not regions:
            raise error(f"Expected a cffi:begin/cffi:end region in {shown_as}{header}.")
        parts.extend(regions)
    return "\n".join(parts)


def run_tool(argv: Sequence[str], what: str, error: type[Exception]) -> None:
    """Run a compiler or generator; ``error`` with the last lines of its output if it fails."""
    done = subprocess.run(list(argv), capture_output=True, text=True, check=False)
    if done.returncode != 0:
        detail = "\n".join((done.stderr or done.stdout).strip().splitlines()[-25:])
        raise error(f"Expected {what} to succeed, but it failed:\n{detail}")


def inputs_digest(files: Iterable[tuple[str, Path]], items: Iterable[str]) -> str:
    """sha256 over each file's name (as given) and bytes, in order, then each item."""
    digest = hashlib.sha256()
    for name, path in files:
        digest.update(name.encode())
        digest.update(path.read_bytes())
    for item in items:
        digest.update(item.encode())
    return digest.hexdigest()


def toolchain_items(cc: str) -> tuple[str, ...]:
    """What every stamp holds besides the sources: compiler and version, cffi's and Python's
    versions, the extension suffix."""
    import cffi

    return (cc, compiler_version(cc), cffi.__version__, sys.version,
            str(sysconfig.get_config_var("EXT_SUFFIX")))


def extension_path(directory: Path, module_name: str) -> Path:
    """Where ``module_name``'s extension module lives in ``directory``."""
    return directory / f"{module_name}{sysconfig.get_config_var('EXT_SUFFIX') or '.so'}"


def is_fresh(directory: Path, artefact: Path, stamp: str) -> bool:
    """Whether ``artefact`` exists and ``directory``'s stamp is ``stamp``."""
    stamp_path = directory / "stamp"
    return artefact.exists() and stamp_path.exists() and stamp_path.read_text() == stamp


@contextlib.contextmanager
def build_lock(directory: Path) -> Iterator[None]:
    """Hold ``directory``'s build for this process while it checks the stamp and builds.

    Two processes that need the same build at once (two test workers, a campaign's first
    runs, ``scripts/setup`` beside a test) would otherwise both find it stale and one would
    empty the directory under the other's compiler ("abs_dbc.h: No such file"). The lock is
    an advisory ``flock`` on a file beside the directory (the builds that start by emptying
    their directory would delete a lock inside it); the second process waits, then finds the
    first one's stamp and reuses its build. The kernel drops the lock if the holder dies.
    """
    directory.parent.mkdir(parents=True, exist_ok=True)
    with open(directory.parent / f".{directory.name}.lock", "a+b") as handle:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle.fileno(), fcntl.LOCK_UN)


def generate_dbc_sources(out_dir: Path, node: str, database_name: str, dbc_path: Path,
                         error: type[Exception]) -> None:
    """``cantools generate_c_source`` of ``node``'s messages into ``out_dir``
    (``<database_name>.{h,c}``, integers only)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    run_tool([sys.executable, "-m", "cantools", "generate_c_source", "--node", node,
              "--no-floating-point-numbers", "--database-name", database_name,
              "-o", str(out_dir), str(dbc_path)], f"cantools generate_c_source --node {node}",
             error)


@dataclass(frozen=True)
class CffiModule:
    """What one extension module is built from.

    Attributes
    ----------
    name : str
        Its import name.
    cdef : str
        The cffi declarations.
    headers : sequence of str
        The headers the wrapper includes.
    sources : sequence of (Path, flags)
        Each C source with its compile flags (``-fPIC`` and the include directories are added).
    include_dirs : sequence of Path
    wrapper_flags : sequence of str
        The cffi wrapper's compile flags.
    link_flags : sequence of str
        Added after the objects (``-lm``).
    what : str
        How the link step is named in an error (``the plant stepper``).
    """

    name: str
    cdef: str
    headers: Sequence[str]
    sources: Sequence[tuple[Path, Sequence[str]]]
    include_dirs: Sequence[Path]
    wrapper_flags: Sequence[str]
    link_flags: Sequence[str]
    what: str


def build_cffi_module(module: CffiModule, directory: Path, stamp: str, cc: str,
                      error: type[Exception], *,
                      generate: Callable[[Path], None] | None = None) -> Build:
    """Build ``module`` into ``directory`` (or reuse it when the stamp there is ``stamp``).

    ``generate``, if given, is called with the temporary directory's ``gen/`` before anything
    is compiled (the generated DBC codec goes there; ``module.include_dirs`` may name it as
    :data:`GENERATED`).

    Raises
    ------
    error
        A failed generator or compiler.
    """
    artefact = extension_path(directory, module.name)
    with build_lock(directory):
        if is_fresh(directory, artefact, stamp):
            return Build(directory, artefact)
        return _build_cffi_module(module, directory, artefact, stamp, cc, error, generate)


def _build_cffi_module(module: CffiModule, directory: Path, artefact: Path, stamp: str, cc: str,
                       error: type[Exception], generate: Callable[[Path], None] | None) -> Build:
    import cffi

    directory.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=directory, prefix="tmp-") as tmp_name:
        tmp = Path(tmp_name)
        gen = tmp / "gen"
        if generate is not None:
            generate(gen)
        includes = [f"-I{gen if folder == GENERATED else folder}"
                    for folder in module.include_dirs]
        ffi = cffi.FFI()
        ffi.cdef(module.cdef)
        ffi.set_source(module.name, "".join(f'#include "{h}"\n' for h in module.headers))
        wrapper = tmp / f"{module.name}.c"
        with contextlib.redirect_stdout(io.StringIO()):  # cffi announces the file it writes
            ffi.emit_c_code(str(wrapper))
        objects = []
        for source, flags in module.sources:
            folder = gen if source.parent == GENERATED else source.parent
            path = folder / source.name
            obj = tmp / f"{folder.name}-{source.stem}.o"
            run_tool([cc, *flags, "-fPIC", *includes, "-c", str(path), "-o", str(obj)],
                     f"compiling {source.name}", error)
            objects.append(str(obj))
        wrapper_obj = tmp / f"{module.name}.o"
        run_tool([cc, *module.wrapper_flags, "-fPIC", *includes,
                  f"-I{sysconfig.get_paths()['include']}", "-c", str(wrapper), "-o",
                  str(wrapper_obj)], "compiling the cffi wrapper", error)
        built = tmp / artefact.name
        run_tool([cc, "-shared", "-o", str(built), str(wrapper_obj), *objects,
                  *module.link_flags], f"linking {module.what}", error)
        os.replace(built, artefact)
        (tmp / "stamp").write_text(stamp)
        os.replace(tmp / "stamp", directory / "stamp")
    return Build(directory, artefact)


#: Stands for the temporary ``gen/`` directory of a build in :attr:`CffiModule.include_dirs`
#: and as the parent of a generated source.
GENERATED = Path("<generated>")
