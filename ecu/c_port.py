"""A user's firmware tree behind the porting interface (``ecu/c/port/abs_port.h``), built into SIL.

A *firmware tree* is a directory whose ``.c`` files (the directory's own, not its
subdirectories') implement the four entry points of ``abs_port.h``. :func:`build_port_sil`
compiles every one of them with the header and the DBC code the build generates
(:func:`abs_ecu.c_build.generate_dbc_sources`: cantools' ``abs_dbc.{h,c}`` and
``abs_dbc_contract_gen.h``) into a cffi API-mode extension module, as the bench's own SIL
library is built, and :class:`PortEcuApp` runs it with :class:`~abs_ecu.app.EcuApp`'s frame
interface (``on_frame``, ``on_watchdog``, ``hello``, ``ticks``, ``frames_ignored``), so every
path that runs an in-process app or the ``abs-ecu`` node runs a tree too. ``docs/porting.md``
is the user's side of this.

This project's own firmware is such a tree: ``ecu/c/`` with ``abs_port_adapter.c``.

Before the module is linked, the tree's objects are linked into a small program that takes the
address of every entry point, so a missing one is the linker's one line, not a failure at the
first call. Bad trees are one line each (:class:`CBuildError`): no such directory, no ``.c`` in
it, gcc's first error line, the linker's first undefined or duplicate symbol.

The firmware keeps its state in static storage (the header says so), so one loaded tree holds
one instance: a :class:`PortEcuApp` made later takes it over, and an earlier one then refuses
every call (:class:`PortError`) instead of stepping the other's state.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.util
import io
import subprocess
import sysconfig
from functools import cache
from pathlib import Path
from typing import Any

from abs_dbc import Frame, default_codec
from abs_dbc.codec import DBC_PATH
from abs_dbc.secoc_nodes import EcuSecOC
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_ecu import c_build
from abs_ecu.c_build import Build, CBuildError
from abs_ecu.errors import EcuError

#: The porting header, relative to ``ecu/c/``.
PORT_HEADER = "port/abs_port.h"
#: The entry points a tree must define.
ENTRY_POINTS = ("abs_port_init", "abs_port_hello", "abs_port_on_frame", "abs_port_on_watchdog")
#: A tree is the user's code: compiled with the firmware's warnings, not refused for one.
TREE_FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra")
#: The largest standard CAN identifier.
_STANDARD_ID_MAX = 0x7FF


class PortError(EcuError, RuntimeError):
    """A firmware tree refused its start or broke the porting interface's bounds."""


def port_dir() -> Path:
    """``ecu/c/port/``: the porting header's folder (on every tree's include path)."""
    return c_build.source_dir() / "port"


def example_tree() -> Path:
    """This project's firmware as a tree (``ecu/c/``, through ``abs_port_adapter.c``)."""
    return c_build.source_dir()


def tree_sources(tree: Path) -> list[Path]:
    """The ``.c`` files of ``tree``, sorted; CBuildError if it is no directory or has none."""
    if not tree.is_dir():
        raise CBuildError(f"Expected --fw-src to name a directory of C sources, but {tree} is "
                          "not a directory.")
    sources = sorted(tree.glob("*.c"))
    if not sources:
        raise CBuildError(f"Expected .c files in the firmware tree {tree}, but it has none.")
    return sources


def tree_sha256(tree: Path) -> str:
    """SHA-256 of the tree's sources and headers (names and bytes): what a run records."""
    digest = hashlib.sha256()
    for path in sorted(tree.glob("*.[ch]")):
        digest.update(path.name.encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


def first_line(output: str, patterns: tuple[str, ...]) -> str:
    """The first line of a tool's ``output`` holding the first of ``patterns`` that occurs
    (else its first line): the one line a bad tree's build reports."""
    lines = [line.strip() for line in output.splitlines() if line.strip()]
    for pattern in patterns:
        for line in lines:
            if pattern in line:
                return line
    return lines[0] if lines else "(no output)"


def compile_source(argv: list[str], what: str) -> None:
    """Run the compiler ``argv``; CBuildError with gcc's first error line if it fails."""
    done = subprocess.run(argv, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        line = first_line(done.stderr or done.stdout, ("error:", "fatal error"))
        raise CBuildError(f"Expected {what} to compile, but gcc says: {line}")


def _link_check(cc: str, directory: Path, objects: list[str], tree: Path) -> None:
    check = directory / "abs_port_link_check.c"
    # Calls, never run, so every entry point is referenced (an address compared with 0 would be
    # folded away by the compiler).
    check.write_text("#include \"abs_port.h\"\n\nint main(void)\n{\n"
                     "    abs_port_frame_t frames[ABS_PORT_MAX_OUT];\n"
                     "    return (int)abs_port_init(\"\", 0u) + (int)abs_port_hello(frames)\n"
                     "        + (int)abs_port_on_frame(&frames[0], frames)\n"
                     "        + (int)abs_port_on_watchdog(frames);\n}\n", encoding="utf-8")
    done = subprocess.run([cc, "-std=c99", f"-I{port_dir()}", str(check), *objects, "-o",
                           str(directory / "abs_port_link_check")],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        line = first_line(done.stderr or done.stdout,
                           ("undefined reference", "multiple definition", "error"))
        raise CBuildError(f"Expected the firmware tree {tree} to define the porting "
                          f"interface's entry points ({', '.join(ENTRY_POINTS)}) and to link, "
                          f"but the linker says: {line}")


def module_name(stamp: str) -> str:
    """The extension module's name for a build (distinct per content, so trees coexist)."""
    return f"_abs_port_{stamp[:16]}"


def build_port_sil(tree: Path) -> Build:
    """Build (or reuse) the SIL module of the firmware tree ``tree`` (module docstring).

    Raises
    ------
    CBuildError
        No such directory, no sources, a compile error, a missing entry point.
    """
    import cantools
    import cffi

    tree = tree.resolve()
    sources = tree_sources(tree)
    cc = c_build.compiler()
    header = c_build.source_dir() / PORT_HEADER
    digest = hashlib.sha256()
    for item in (tree_sha256(tree), header.read_bytes(), DBC_PATH.read_bytes(), cc,
                 c_build.compiler_version(cc), *TREE_FLAGS, str(cantools.__version__),
                 cffi.__version__, c_build.contract_header()):
        digest.update(item if isinstance(item, bytes) else item.encode())
    stamp = digest.hexdigest()
    name = module_name(stamp)
    directory = c_build.build_root() / "port" / hashlib.sha256(str(tree).encode()).hexdigest()[:16]
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    artefact = directory / f"{name}{suffix}"
    with c_build.build_lock(directory):
        if c_build.is_fresh(directory, artefact, stamp):
            return Build(directory, artefact)
        gen = c_build.prepare_build_dir(directory)
        include = [f"-I{tree}", f"-I{port_dir()}", f"-I{gen}"]
        objects = []
        for index, source in enumerate([*sources, gen / "abs_dbc.c"]):
            obj = directory / f"{index:03d}_{source.stem}.o"
            what = (f"the firmware tree's {source.name} ({tree})" if source.parent == tree
                    else f"the generated {source.name}")
            compile_source([cc, *TREE_FLAGS, "-fPIC", *include, "-c", str(source), "-o", str(obj)],
                           what)
            objects.append(str(obj))
        _link_check(cc, directory, objects, tree)
        ffi = cffi.FFI()
        ffi.cdef(c_build.cdef_text((PORT_HEADER,)))
        ffi.set_source(name, '#include "abs_port.h"\n')
        wrapper = directory / f"{name}.c"
        with contextlib.redirect_stdout(io.StringIO()):  # cffi announces the file it writes
            ffi.emit_c_code(str(wrapper))
        wrapper_obj = directory / f"{name}.o"
        c_build.run_tool([cc, "-O2", "-fPIC", f"-I{port_dir()}",
                          f"-I{sysconfig.get_paths()['include']}", "-c", str(wrapper), "-o",
                          str(wrapper_obj)], "compiling the cffi wrapper")
        c_build.run_tool([cc, "-shared", "-o", str(artefact), str(wrapper_obj), *objects],
                         "linking the firmware tree's SIL module")
        (directory / "stamp").write_text(stamp)
        return Build(directory, artefact)


class _Loaded:
    """One loaded tree's module and which app holds its static state."""

    def __init__(self, ffi: Any, lib: Any) -> None:
        self.ffi, self.lib = ffi, lib
        self.owner = 0


@cache
def _load(artefact: str, name: str) -> _Loaded:
    loader = importlib.machinery.ExtensionFileLoader(name, artefact)
    spec = importlib.util.spec_from_file_location(name, artefact, loader=loader)
    if spec is None:  # pragma: no cover - only for a broken file system
        raise CBuildError(f"Cannot load {artefact}")
    module = importlib.util.module_from_spec(spec)
    loader.exec_module(module)
    return _Loaded(module.ffi, module.lib)


def load_port(tree: Path) -> _Loaded:
    """The loaded SIL module of ``tree``, built if needed."""
    build = build_port_sil(tree)
    return _load(str(build.artefact), build.artefact.name.split(".")[0])



class PortEcuApp:
    """A firmware tree as an ECU application (module docstring).

    Parameters
    ----------
    tree : Path
        The firmware tree.
    vehicle : str
        A name of :mod:`abs_dbc.vehicles`: passed to ``abs_port_init``; its wheel-speed frame is
        the control tick ``ticks`` counts.
    tick_us : int > 0 [µs]
        The control tick.
    secoc : EcuSecOC or None
        The SecOC layer around the tree, as :class:`~abs_ecu.c_core.CEcuApp` has it (the tree
        sees the plain frames an authentic secured frame carries).

    Raises
    ------
    CBuildError
        The tree does not build.
    PortError
        ``abs_port_init`` refused the vehicle or the tick.
    """

    #: What the ``abs-ecu`` node's status log reads (a tree has no core to read).
    core = None

    def __init__(self, tree: Path, vehicle: str = "quarter-car", tick_us: int = 1000,
                 secoc: EcuSecOC | None = None) -> None:
        self.tree = Path(tree)
        self.vehicle = vehicle
        self.secoc = secoc
        description = vehicle_description(vehicle)  # an unknown vehicle: one line
        if secoc is not None:
            secoc.require_vehicle(vehicle)
        self._tick_id = default_codec().frame_id(description.wire.message("wheel_speeds"))
        self._loaded = load_port(self.tree)
        ffi, lib = self._loaded.ffi, self._loaded.lib
        if not 0 < tick_us <= 0xFFFFFFFF:
            raise PortError(f"Expected a control tick within [1, 4294967295] µs, but got "
                            f"{tick_us}.")
        status = int(lib.abs_port_init(vehicle.encode(), tick_us))
        if status != 0:
            raise PortError(f"Expected the firmware tree {self.tree} to start for the {vehicle} "
                            f"at a {tick_us} µs tick, but its abs_port_init returned {status}.")
        self._loaded.owner += 1
        self._me = self._loaded.owner
        self._in = ffi.new("abs_port_frame_t *")
        self._out = ffi.new(f"abs_port_frame_t[{lib.ABS_PORT_MAX_OUT}]")
        self.ticks = 0
        self.frames_ignored = 0

    def _replies(self, count: int, call: str) -> list[Frame]:
        lib, out = self._loaded.lib, self._out
        if not 0 <= count <= lib.ABS_PORT_MAX_OUT:
            raise PortError(f"Expected at most {lib.ABS_PORT_MAX_OUT} frames from {call} of "
                            f"{self.tree}, but it returned {count}.")
        frames = []
        for i in range(count):
            frame = out[i]
            if frame.len > lib.ABS_PORT_FRAME_MAX_LEN or frame.id > _STANDARD_ID_MAX:
                raise PortError(f"Expected frames of at most {lib.ABS_PORT_FRAME_MAX_LEN} bytes "
                                f"with standard identifiers from {call} of {self.tree}, but "
                                f"frame {i} has id 0x{frame.id:X} and length {frame.len}.")
            frames.append(Frame(frame.id, bytes(frame.data[0:frame.len])))
        return frames

    def _check_owner(self) -> None:
        if self._loaded.owner != self._me:
            raise PortError(f"Expected one live instance of the firmware tree {self.tree} (its "
                            "state is static), but a later one has started it again.")

    def on_frame(self, frame: Frame) -> list[Frame]:
        """Handle one received frame; returns the frames to send (possibly none)."""
        if self.secoc is not None:
            return self.secoc.around(frame, self._on_plain_frame)
        return self._on_plain_frame(frame)

    def _on_plain_frame(self, frame: Frame) -> list[Frame]:
        self._check_owner()
        frame_id, data = frame
        if len(data) > self._loaded.lib.ABS_PORT_FRAME_MAX_LEN:
            self.frames_ignored += 1  # not a classic CAN frame: the interface has none such
            return []
        c = self._in
        c.id, c.len = frame_id, len(data)
        c.data[0:len(data)] = data
        count = self._loaded.lib.abs_port_on_frame(c, self._out)
        if frame_id == self._tick_id:
            self.ticks += 1
        return self._replies(count, "abs_port_on_frame")

    def on_watchdog(self) -> list[Frame]:
        """The node's watchdog expired: the tree's reaction and status frames."""
        self._check_owner()
        frames = self._replies(self._loaded.lib.abs_port_on_watchdog(self._out),
                               "abs_port_on_watchdog")
        return frames if self.secoc is None else self.secoc.idle(frames)

    def hello(self) -> list[Frame]:
        """The frames the tree sends before the first wheel-speed frame."""
        self._check_owner()
        frames = self._replies(self._loaded.lib.abs_port_hello(self._out), "abs_port_hello")
        return frames if self.secoc is None else self.secoc.idle(frames)
