"""Building the compiled plant stepper (``plant/c/``): a cffi API-mode extension module.

``python -m abs_plant.c_build`` builds it (``scripts/setup`` runs that); :mod:`abs_plant.c_stepper`
also builds it on first use when it is missing or stale. The build lives in ``plant/c/build/``
(git-ignored; ``ABS_PLANT_C_BUILD_DIR`` moves it) with a stamp, the sha256 of every input
(sources, flags, compiler version, cffi and Python versions): an unchanged stamp reuses it.

Floating point is compiled to give the Python reference's bits (:data:`FLOAT_FLAGS`): IEEE double
arithmetic on SSE2 as CPython does it, ``-ffp-contract=off`` so that no ``a*b + c`` is fused
into one rounding (an FMA), no ``-ffast-math`` family flag (no reassociation, no reciprocal
instead of a division), and ``expm1`` from the same libm that ``math.expm1`` calls.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from abs_plant.errors import PlantError


class CBuildError(PlantError, RuntimeError):
    """The compiled stepper could not be built (no compiler, a compile error): says why."""


#: The stepper's sources in ``plant/c/``, in dependency order; headers with the same stems.
SOURCES = ("plant_tyre.c", "plant_wheel.c", "plant_body.c", "plant_rk4.c", "plant_actuator.c",
           "plant_quarter_car.c", "plant_four_wheel.c",
           # The physics the four-wheel car is to be assembled from (docs/car-physics.md).
           "plant_hydraulics.c", "plant_tyre_laws.c", "plant_sensors.c", "plant_suspension.c")
#: Headers whose ``/* cffi:begin */ … /* cffi:end */`` regions are the cffi declarations.
CDEF_HEADERS = ("plant_tyre.h", "plant_wheel.h", "plant_body.h", "plant_actuator.h",
                "plant_quarter_car.h", "plant_four_wheel.h",
                "plant_hydraulics.h", "plant_tyre_laws.h", "plant_sensors.h",
                "plant_suspension.h")
#: What keeps the compiled arithmetic identical to CPython's (module docstring).
FLOAT_FLAGS = ("-ffp-contract=off", "-fno-fast-math")
WARNINGS = ("-std=c99", "-Wall", "-Wextra", "-Wshadow", "-Wconversion", "-Werror")
OPTIMISE = ("-O2",)
#: The extension module's import name.
MODULE_NAME = "_abs_plant_stepper"

_CFFI_REGION = re.compile(r"/\* cffi:begin \*/\n(.*?)/\* cffi:end \*/", re.DOTALL)


@dataclass(frozen=True)
class Build:
    """One finished build: its directory and the extension module file."""

    directory: Path
    artefact: Path


def source_dir() -> Path:
    """``plant/c/`` (the installed package's copy)."""
    return Path(str(resources.files("abs_plant").joinpath("c")))


def build_dir() -> Path:
    """``ABS_PLANT_C_BUILD_DIR``, else ``plant/c/build/``."""
    override = os.environ.get("ABS_PLANT_C_BUILD_DIR")
    return Path(override) if override else source_dir() / "build"


def compiler() -> str:
    """The host C compiler (``CC``, else ``gcc``); CBuildError if there is none."""
    cc = os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise CBuildError(f"Expected a C compiler {cc!r} on PATH (scripts/setup installs gcc), "
                          "but found none.")
    return cc


def cdef_text() -> str:
    """The cffi declarations: each header's marked region, in :data:`CDEF_HEADERS` order."""
    parts = []
    for header in CDEF_HEADERS:
        regions = _CFFI_REGION.findall((source_dir() / header).read_text(encoding="utf-8"))
        if not regions:
            raise CBuildError(f"Expected a cffi:begin/cffi:end region in plant/c/{header}.")
        parts.extend(regions)
    return "\n".join(parts)


def _run(argv: list[str], what: str) -> None:
    done = subprocess.run(argv, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        detail = "\n".join((done.stderr or done.stdout).strip().splitlines()[-25:])
        raise CBuildError(f"Expected {what} to succeed, but it failed:\n{detail}")


def _stamp(cc: str) -> str:
    import cffi

    digest = hashlib.sha256()
    for path in sorted(source_dir().glob("*.[ch]")):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    version = subprocess.run([cc, "--version"], capture_output=True, text=True, check=False)
    for item in (cc, version.stdout, *FLOAT_FLAGS, *WARNINGS, *OPTIMISE, cffi.__version__,
                 sys.version, str(sysconfig.get_config_var("EXT_SUFFIX"))):
        digest.update(item.encode())
    return digest.hexdigest()


def build() -> Build:
    """Build (or reuse) the extension module.

    The new module is written next to the old under a temporary name and then renamed into
    place, so a process loading it meanwhile sees a whole file.

    Raises
    ------
    CBuildError
        No compiler, or a compile error.
    """
    import cffi

    cc = compiler()
    directory = build_dir()
    suffix = sysconfig.get_config_var("EXT_SUFFIX") or ".so"
    artefact = directory / f"{MODULE_NAME}{suffix}"
    stamp_path = directory / "stamp"
    stamp = _stamp(cc)
    if artefact.exists() and stamp_path.exists() and stamp_path.read_text() == stamp:
        return Build(directory, artefact)
    directory.mkdir(parents=True, exist_ok=True)
    src = source_dir()
    with tempfile.TemporaryDirectory(dir=directory, prefix="tmp-") as tmp_name:
        tmp = Path(tmp_name)
        ffi = cffi.FFI()
        ffi.cdef(cdef_text())
        ffi.set_source(MODULE_NAME, "".join(f'#include "{h}"\n' for h in CDEF_HEADERS))
        wrapper = tmp / f"{MODULE_NAME}.c"
        with contextlib.redirect_stdout(io.StringIO()):  # cffi announces the file it writes
            ffi.emit_c_code(str(wrapper))
        objects = []
        for source in SOURCES:
            obj = tmp / (Path(source).stem + ".o")
            _run([cc, *WARNINGS, *OPTIMISE, *FLOAT_FLAGS, "-fPIC", f"-I{src}", "-c",
                  str(src / source), "-o", str(obj)], f"compiling plant/c/{source}")
            objects.append(str(obj))
        wrapper_obj = tmp / f"{MODULE_NAME}.o"
        _run([cc, *OPTIMISE, *FLOAT_FLAGS, "-fPIC", f"-I{src}",
              f"-I{sysconfig.get_paths()['include']}", "-c", str(wrapper), "-o",
              str(wrapper_obj)], "compiling the cffi wrapper")
        built = tmp / artefact.name
        _run([cc, "-shared", "-o", str(built), str(wrapper_obj), *objects, "-lm"],
             "linking the plant stepper")
        os.replace(built, artefact)
        (tmp / "stamp").write_text(stamp)
        os.replace(tmp / "stamp", stamp_path)
    return Build(directory, artefact)


def main() -> int:
    """``python -m abs_plant.c_build``: build the stepper; one line on success or error."""
    try:
        done = build()
    except CBuildError as err:
        print(f"abs_plant.c_build: error: {err}", file=sys.stderr)
        return 1
    print(f"abs_plant.c_build: compiled stepper {done.artefact}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
