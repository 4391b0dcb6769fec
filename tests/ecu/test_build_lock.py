"""Two processes needing the same C build at once: one builds, the other waits and reuses it
(:func:`abs_dbc.c_build.build_lock`). Without the lock the second one found the build stale
and emptied the directory under the first one's compiler (``abs_dbc.h: No such file``,
``Directory not empty``): two test workers or a campaign's first runs did that."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from abs_dbc import c_build

#: Tries the lock without waiting from another process: exit 3 if it is held, 0 if it is got.
TRY_LOCK = """
import fcntl, sys
with open(sys.argv[1], "a+b") as handle:
    try:
        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        sys.exit(3)
"""


def test_the_lock_excludes_another_process_until_it_is_released(tmp_path: Path) -> None:
    directory = tmp_path / "builds" / "native"
    lock_file = tmp_path / "builds" / ".native.lock"
    with c_build.build_lock(directory):
        held = subprocess.run([sys.executable, "-c", TRY_LOCK, str(lock_file)], check=False)
    free = subprocess.run([sys.executable, "-c", TRY_LOCK, str(lock_file)], check=False)
    assert (held.returncode, free.returncode) == (3, 0)
    # The lock lives beside the directory, which the builds empty before they start.
    assert not directory.exists()


BUILD = ("from abs_ecu import c_native\n"
         "print(c_native.build_native().artefact)\n")


@pytest.mark.slow
def test_three_processes_building_one_fresh_directory_all_get_the_program(tmp_path: Path
                                                                          ) -> None:
    env = {**os.environ, "ABS_ECU_C_BUILD_DIR": str(tmp_path)}
    procs = [subprocess.Popen([sys.executable, "-c", BUILD], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.STDOUT, text=True) for _ in range(3)]
    outputs = [proc.communicate()[0] for proc in procs]
    codes = [proc.returncode for proc in procs]
    program = tmp_path / "native" / "abs-ecu-native"
    assert codes == [0, 0, 0], outputs
    assert {out.strip() for out in outputs} == {str(program)}
    # One build, reused by the two that waited: the stamp is there and the program is whole
    # (it runs and refuses a bus that does not exist in its own words).
    assert (tmp_path / "native" / "stamp").is_file()
    ran = subprocess.run([str(program), "--channel", "nosuchcan0"], capture_output=True,
                         text=True, check=False)
    assert ran.returncode == 2 and ran.stderr.startswith("abs-ecu-native: error: "), ran.stderr
