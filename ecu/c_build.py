"""Building the C firmware (``ecu/c/``) for the host: the SIL library, test builds, the harness.

One set of C99 sources, several builds, all made by this module from the project's own files:

* **SIL library** (:func:`build_sil`): the firmware plus cffi's API-mode wrapper, compiled with
  the host's ``gcc`` into a CPython extension module that :mod:`abs_ecu.c_core` loads. Variants
  (:data:`VARIANTS`): ``release`` (``-O2``), ``coverage`` (``--coverage``, for gcov),
  ``broken`` (``-DABS_BREAK_ROUNDING``: one rounding changed, for the test that the differential
  check catches it), ``ubsan`` (``-fsanitize=undefined`` trapping, in-process).
* **ctypes library** (:func:`build_ctypes_library`): the same sources as a plain shared object,
  only to measure the ctypes binding against cffi (:mod:`abs_ecu.c_core` says which won).
* **Host harness** (:func:`build_host_harness`): ``ecu/c/harness/`` as a native executable that
  reads an input stream and writes the ECU's frames, the same program the Cortex-M4 image runs
  under QEMU; built with ``-Wall -Wextra -Werror -fsanitize=undefined,address`` for the
  sanitizer test.

The DBC side is generated **at build time**, into the build directory, never committed:
``cantools generate_c_source --node ECU --no-floating-point-numbers`` writes ``abs_dbc.{h,c}``
(pack/unpack and range checks of the ECU's messages), and :func:`contract_header` writes
``abs_dbc_contract_gen.h`` (the E2E data IDs, raw maxima and the status cycle that cantools'
generator does not emit), both from ``dbc/abs_bench.dbc`` through the project's codec. Why at
build time: the DBC is the single source and cantools a pinned dependency, so a generated copy
can never be stale; a committed copy would change with every cantools release (its banner
carries the version and the generation time) and its check would have to mask that. The
firmware's own data (fuzzy table, calibration) is committed instead (``abs-bench cgen``): it is
reviewed as part of the firmware and carries its JSON's hash.

Each build lives in its own directory with a stamp (sha256 of every input: sources, DBC,
flags, compiler version); an unchanged stamp reuses the build, so ``scripts/setup`` builds once
and the tests rebuild only what changed.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import shutil
import sys
import sysconfig
from importlib import resources
from pathlib import Path
from typing import Any

from abs_dbc import c_build as cffi_build
from abs_dbc import default_codec
from abs_dbc.c_build import Build as Build
from abs_dbc.c_build import build_home
from abs_dbc.c_build import build_lock as build_lock
from abs_dbc.c_build import is_fresh as is_fresh
from abs_dbc.codec import DBC_PATH
from abs_ecu.errors import EcuError


class CBuildError(EcuError, RuntimeError):
    """The C firmware could not be built (no compiler, a compile error): the message says why."""


def controller_files(suffix: str, directory: Path | None = None) -> tuple[str, ...]:
    """The controllers' own sources or headers, ``abs_controller_<law><suffix>``, by name.

    Found on disk rather than listed, so that a new controller is built (SIL, native, PIL, the
    fused loop) without an entry here: its files, its lines in ``abs_controllers.h``, nothing
    else. Sorted, so the link order does not depend on the file system. ``directory``: a
    firmware tree other than ``ecu/c/`` (default).
    """
    here = directory or Path(str(resources.files("abs_ecu").joinpath("c")))
    return tuple(sorted(p.name for p in here.glob(f"abs_controller_*{suffix}")))


#: Firmware sources, in ``ecu/c/`` (the cantools-generated ``abs_dbc.c`` is added at build time).
FIRMWARE_SOURCES = (
    "abs_app.c",
    "abs_quarter_car.c",
    "abs_four_wheel.c",
    "abs_core.c",
    "abs_supervision.c",
    "abs_state_machine.c",
    "abs_speed_source.c",
    "abs_reference_speed.c",
    "abs_reference_axle.c",
    "abs_first_build.c",
    "abs_pass_through.c",
    "abs_yaw_delay.c",
    "abs_cornering.c",
    "abs_friction.c",
    "abs_slip_target.c",
    "abs_wheel_friction.c",
    *controller_files(".c"),
    "abs_controllers.c",
    "abs_e2e.c",
    "abs_fuzzy_table.c",
    "abs_lag.c",
    "abs_valve_control.c",
    "abs_calibration_gen.c",
    "abs_fuzzy_table_gen.c",
)
#: Host-only helpers for the unit tests (not in the image).
TEST_SOURCES = ("abs_testing.c",)
#: Headers whose ``/* cffi:begin */ … /* cffi:end */`` regions declare the firmware to cffi,
#: in dependency order (the fused closed loop, :mod:`abs_bench.runs.closed_loop`, uses these).
FIRMWARE_CDEF_HEADERS = (
    "abs_codes.h",
    "abs_calibration.h",
    "abs_fuzzy_table.h",
    "abs_lag.h",
    "abs_supervision.h",
    "abs_state_machine.h",
    "abs_friction.h",
    "abs_first_build.h",
    "abs_controller.h",
    *controller_files(".h"),
    "abs_controllers.h",
    "abs_fw_calibration.h",
    "abs_slip_target.h",
    "abs_reference_speed.h",
    "abs_reference_axle.h",
    "abs_wheel_friction.h",
    "abs_pass_through.h",
    "abs_yaw_delay.h",
    "abs_cornering.h",
    "abs_core.h",
    "abs_e2e.h",
    "abs_valve_control.h",
    "abs_app.h",
)
#: The SIL library's: the firmware's and the host-only test helpers'.
CDEF_HEADERS = (*FIRMWARE_CDEF_HEADERS, "abs_testing.h")
#: Warnings every build uses; the test builds add -Werror.
WARNINGS = ("-std=c99", "-Wall", "-Wextra", "-Wshadow", "-Wconversion", "-Wno-sign-conversion")
#: SIL library variants and their extra flags.
VARIANTS: dict[str, tuple[str, ...]] = {
    "release": ("-O2",),
    "coverage": ("-O0", "--coverage"),
    "broken": ("-O2", "-DABS_BREAK_ROUNDING"),
    "ubsan": ("-O1", "-fsanitize=undefined", "-fno-sanitize-recover=all"),
}


def source_dir() -> Path:
    """``ecu/c/`` (the installed package's copy)."""
    return Path(str(resources.files("abs_ecu").joinpath("c")))


def build_root() -> Path:
    """Where builds go: ``ABS_ECU_C_BUILD_DIR``, else ``ecu/c/build/`` (or the user's cache
    for a read-only install: :func:`abs_dbc.c_build.build_home`)."""
    return build_home(source_dir(), "ABS_ECU_C_BUILD_DIR")


def compiler() -> str:
    """The host C compiler (``CC``, else ``gcc``); CBuildError if there is none."""
    return cffi_build.compiler(CBuildError)


def run_tool(argv: list[str], what: str) -> None:
    """Run a compiler or generator; CBuildError with the end of its output if it fails."""
    cffi_build.run_tool(argv, what, CBuildError)


# -- the DBC side, generated at build time -----------------------------------------------------


def contract_header() -> str:
    """``abs_dbc_contract_gen.h``: what the C app needs from the DBC beyond cantools' output
    (each vehicle's part from its channel set, :meth:`ChannelSet.c_contract_lines`)."""
    from abs_ecu.channel_sets import CHANNEL_SET_TABLE, channel_set

    codec = default_codec()
    lines = [
        "/* Generated at build time by abs_ecu.c_build from dbc/abs_bench.dbc; do not edit. */",
        "#ifndef ABS_DBC_CONTRACT_GEN_H",
        "#define ABS_DBC_CONTRACT_GEN_H",
        "",
        "#include <stdint.h>",
        "",
        *(line for name in CHANNEL_SET_TABLE
          for line in channel_set(name).c_contract_lines(codec)),
        *fault_code_lines(codec),
        "#endif",
        "",
    ]
    return "\n".join(lines)


def e2e_data_ids_c(codec: Any, message: str) -> str:
    """The E2E data IDs of ``message`` as a C initializer's items (``0x12u, …``)."""
    data_ids = codec.spec(message).e2e_data_ids
    if data_ids is None:
        raise CBuildError(f"Expected {message} to be E2E protected in the DBC.")
    return ", ".join(f"0x{i:02X}u" for i in data_ids)


#: A stream's fault kinds, in abs_stream_faults_t's order.
FAULT_KINDS = ("TIMEOUT", "CRC", "COUNTER", "LENGTH", "IMPLAUSIBLE")


def fault_code_lines(codec: Any) -> list[str]:
    """Each vehicle's fault codes (its status' DBC value table), and per stream the
    ``abs_stream_faults_t`` initializer of its five (``ABS_DBC_FAULT_CODE_PEDAL_FAULTS``)."""
    lines = ["/* The fault codes of each vehicle's status (its DBC value table). */"]
    for message, signal in (("AbsStatus", "FaultCode"), ("AbsStatus4W", "FaultCode4W")):
        table = {name: value for value, name in codec.value_table(message, signal).items()}
        base = f"ABS_DBC_{snake_case(signal).upper()}"
        lines += [f"#define {base}_{name} {value}" for name, value in table.items()]
        prefixes = dict.fromkeys(name.rsplit("_", 1)[0] for name in table
                                 if name.endswith(FAULT_KINDS))
        lines += [f"#define {base}_{prefix}_FAULTS "
                  f"{{{', '.join(str(table[f'{prefix}_{kind}']) for kind in FAULT_KINDS)}}}"
                  for prefix in prefixes]
    return [*lines, ""]


def snake_case(message: str) -> str:
    """cantools' C name of a message: ``WheelSpeeds4W`` → ``wheel_speeds4_w``."""
    from cantools.database.can.c_source import camel_to_snake_case

    name: str = camel_to_snake_case(message)
    return name


def generate_dbc_sources(out_dir: Path) -> None:
    """Write ``abs_dbc.{h,c}`` (cantools) and ``abs_dbc_contract_gen.h`` into ``out_dir``."""
    cffi_build.generate_dbc_sources(out_dir, "ECU", "abs_dbc", DBC_PATH, CBuildError)
    (out_dir / "abs_dbc_contract_gen.h").write_text(contract_header(), encoding="utf-8")


# -- cffi declarations -------------------------------------------------------------------------


def cdef_text(headers: tuple[str, ...] = CDEF_HEADERS) -> str:
    """The cffi declarations: every header's marked region, in ``headers``' order."""
    return cffi_build.cdef_regions(source_dir(), headers, CBuildError)


# -- builds ------------------------------------------------------------------------------------


def compiler_version(cc: str) -> str:
    """The compiler's ``--version`` (an input of every stamp)."""
    return cffi_build.compiler_version(cc)


def inputs_digest(extra: list[str]) -> str:
    digest = hashlib.sha256()
    src = source_dir()
    for path in sorted(src.glob("*.[ch]")) + sorted((src / "harness").glob("*.[ch]")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    digest.update(DBC_PATH.read_bytes())
    # Which sources are compiled and which headers cffi reads are inputs too: a source added to
    # the lists without a change to any file's bytes still needs a new build.
    digest.update(" ".join((*FIRMWARE_SOURCES, *TEST_SOURCES, *CDEF_HEADERS)).encode())
    import cantools  # the generator's version is an input of the generated code

    digest.update(str(cantools.__version__).encode())
    for item in extra:
        digest.update(item.encode())
    return digest.hexdigest()


def prepare_build_dir(directory: Path) -> Path:
    """An empty build directory with the generated DBC sources in ``gen/``."""
    if directory.exists():
        shutil.rmtree(directory)
    gen = directory / "gen"
    generate_dbc_sources(gen)
    return gen


def module_name(variant: str) -> str:
    """The extension module's name for a SIL variant (distinct, so variants coexist)."""
    return f"_abs_ecu_sil_{variant}"


def build_sil(variant: str = "release") -> Build:
    """Build (or reuse) the cffi API-mode extension module of a variant.

    Raises
    ------
    CBuildError
        Unknown variant, no compiler, or a compile error.
    """
    if variant not in VARIANTS:
        raise CBuildError(f"Expected a SIL variant among {', '.join(VARIANTS)}, but got "
                          f"{variant!r}.")
    import cffi

    cc = compiler()
    name = module_name(variant)
    directory = build_root() / f"sil-{variant}"
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    artefact = directory / f"{name}{suffix}"
    flags = [*WARNINGS, "-Werror", *VARIANTS[variant]]
    stamp = inputs_digest([cc, compiler_version(cc), *flags, "sil", cffi.__version__])
    with build_lock(directory):
        if is_fresh(directory, artefact, stamp):
            return Build(directory, artefact)
        gen = prepare_build_dir(directory)
        ffi = cffi.FFI()
        ffi.cdef(cdef_text())
        ffi.set_source(name, "".join(f'#include "{h}"\n' for h in CDEF_HEADERS))
        wrapper = directory / f"{name}.c"
        with contextlib.redirect_stdout(io.StringIO()):  # cffi announces the file it writes
            ffi.emit_c_code(str(wrapper))
        src = source_dir()
        include = sysconfig.get_paths()["include"]
        objects = []
        # The firmware with the strict flags; cantools' and cffi's generated code with plain ones.
        for source in [*(src / s for s in FIRMWARE_SOURCES + TEST_SOURCES), gen / "abs_dbc.c"]:
            obj = directory / (source.stem + ".o")
            strict = flags if source.parent == src else [f for f in flags
                                                         if f != "-Wconversion"]
            run_tool([cc, *strict, "-fPIC", f"-I{src}", f"-I{gen}", "-c", str(source), "-o",
                      str(obj)], f"compiling {source.name}")
            objects.append(str(obj))
        wrapper_obj = directory / f"{name}.o"
        run_tool([cc, "-O2", "-fPIC", *VARIANTS[variant][1:], f"-I{src}", f"-I{gen}",
                  f"-I{include}", "-c", str(wrapper), "-o", str(wrapper_obj)],
                 "compiling the cffi wrapper")
        run_tool([cc, "-shared", *VARIANTS[variant], "-o", str(artefact), str(wrapper_obj),
                  *objects], "linking the SIL module")
        (directory / "stamp").write_text(stamp)
        return Build(directory, artefact)


def build_ctypes_library() -> Build:
    """The firmware as a plain shared object (for the ctypes side of the binding measurement)."""
    cc = compiler()
    directory = build_root() / "ctypes"
    artefact = directory / "libabs_ecu.so"
    flags = [*WARNINGS, "-Werror", "-O2", "-fPIC"]
    stamp = inputs_digest([cc, compiler_version(cc), *flags, "ctypes"])
    with build_lock(directory):
        if is_fresh(directory, artefact, stamp):
            return Build(directory, artefact)
        gen = prepare_build_dir(directory)
        src = source_dir()
        sources = [str(src / s) for s in FIRMWARE_SOURCES] + [str(gen / "abs_dbc.c")]
        run_tool([cc, *[f for f in flags if f != "-Wconversion"], "-shared", f"-I{src}", f"-I{gen}",
              *sources, "-o", str(artefact)], "building the ctypes library")
        (directory / "stamp").write_text(stamp)
        return Build(directory, artefact)


#: Flags of the sanitizer build of the host harness (the issue's test build).
SANITIZER_FLAGS = ("-O1", "-g", "-fsanitize=undefined,address", "-fno-sanitize-recover=all",
                   "-fno-omit-frame-pointer")


def build_host_harness(name: str = "asan-ubsan", extra_flags: tuple[str, ...] = SANITIZER_FLAGS
                       ) -> Build:
    """The target harness (``ecu/c/harness/``) as a host executable with ``extra_flags``.

    Built with ``-Wall -Wextra -Werror``; the default flags are the sanitizer build.
    """
    cc = compiler()
    directory = build_root() / f"harness-{name}"
    artefact = directory / "abs_harness"
    flags = [*WARNINGS, "-Werror", *extra_flags]
    stamp = inputs_digest([cc, compiler_version(cc), *flags, "harness"])
    with build_lock(directory):
        if is_fresh(directory, artefact, stamp):
            return Build(directory, artefact)
        gen = prepare_build_dir(directory)
        src = source_dir()
        harness = src / "harness"
        objects = []
        sources = [*(src / s for s in FIRMWARE_SOURCES), harness / "abs_harness.c",
                   harness / "abs_platform_host.c", gen / "abs_dbc.c"]
        for source in sources:
            obj = directory / (source.stem + ".o")
            strict = flags if source.parent != gen else [f for f in flags if f != "-Wconversion"]
            run_tool([cc, *strict, f"-I{src}", f"-I{gen}", f"-I{harness}", "-c", str(source), "-o",
                  str(obj)], f"compiling {source.name}")
            objects.append(str(obj))
        run_tool([cc, *extra_flags, "-o", str(artefact), *objects], "linking the host harness")
        (directory / "stamp").write_text(stamp)
        return Build(directory, artefact)


def main() -> int:
    """``python -m abs_ecu.c_build``: build the release SIL module (``scripts/setup`` runs it)."""
    try:
        build = build_sil("release")
    except CBuildError as err:
        print(f"abs_ecu.c_build: error: {err}", file=sys.stderr)
        return 1
    print(f"abs_ecu.c_build: SIL module {build.artefact}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
