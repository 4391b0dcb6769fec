"""A new C controller is three files: its source, its header, and its lines in abs_controllers.h.

The C side of :mod:`tests.ecu.test_new_controller`: a copy of the firmware tree gets a
``hold`` controller as a contributor would write it (``abs_controller_hold.c`` and ``.h``, and in
``abs_controllers.h`` its include, its state's union member and its line in
``ABS_CONTROLLER_LIST``), nothing else. The build's source list finds the new files by name,
and a program linked from that list finds the controller in the firmware's table, after the
others, and runs its step through the table's function pointers.
"""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

from abs_ecu import c_build
from abs_ecu.variants import CONTROLLER_TABLE

_HEADER = """\
/* abs_controller_hold.h - holds the torque it starts from (a test's controller). */
#ifndef ABS_CONTROLLER_HOLD_H
#define ABS_CONTROLLER_HOLD_H

#include <stdint.h>

typedef struct {
    int32_t torque_dnm;
} abs_hold_t;

#endif /* ABS_CONTROLLER_HOLD_H */
"""

_SOURCE = """\
/* abs_controller_hold.c - the test's controller: it commands the torque it was started from. */
#include "abs_controller_hold.h"

#include "abs_controllers.h"
#include "abs_core.h"

static int hold_init(abs_controller_env_t *env, abs_controller_state_t *state)
{
    (void)env;
    state->hold.torque_dnm = 0;
    return ABS_INIT_OK;
}

static void hold_reset(abs_controller_state_t *state, const abs_controller_env_t *env,
                       int32_t limit_dnm)
{
    (void)env;
    state->hold.torque_dnm = limit_dnm;
}

static void hold_start_from(abs_controller_state_t *state, const abs_controller_env_t *env,
                            int32_t limit_dnm, int32_t torque_dnm)
{
    (void)env;
    state->hold.torque_dnm = torque_dnm < limit_dnm ? torque_dnm : limit_dnm;
}

static int32_t hold_step(abs_controller_state_t *state, const abs_controller_env_t *env,
                         const abs_control_inputs_t *inputs)
{
    (void)env;
    (void)inputs;
    return state->hold.torque_dnm;
}

static int32_t hold_z0(const abs_controller_state_t *state)
{
    (void)state;
    return 0;
}

const abs_controller_api_t abs_controller_hold = {
    "hold", "hold", 0, hold_init, hold_reset, hold_start_from, hold_step, hold_z0,
};
"""

_PROGRAM = """\
#include <stdio.h>
#include <string.h>

#include "abs_controllers.h"

int main(void)
{
    int32_t id = 0;
    const abs_controller_api_t *api;
    while ((api = abs_controller_by_id(id)) != NULL) {
        printf("%s\\n", api->name);
        id++;
    }
    api = abs_controller_by_id(id - 1);
    abs_controller_state_t state;
    abs_control_inputs_t inputs;
    memset(&state, 0, sizeof state);
    memset(&inputs, 0, sizeof inputs);
    api->start_from(&state, NULL, 4000, 1234);
    printf("step %d\\n", (int)api->step(&state, NULL, &inputs));
    return 0;
}
"""


def _edit_registry(header: Path) -> None:
    """The contributor's three edits of abs_controllers.h (each must find its place)."""
    text = header.read_text(encoding="utf-8")
    edits = (
        ('#include "abs_controller_pid.h"\n',
         '#include "abs_controller_pid.h"\n#include "abs_controller_hold.h"\n'),
        ("    abs_bangbang_t bangbang;\n", "    abs_bangbang_t bangbang;\n    abs_hold_t hold;\n"),
        ("    X(abs_controller_pid)\n",
         "    X(abs_controller_pid) \\\n    X(abs_controller_hold)\n"),
    )
    for old, new in edits:
        assert text.count(old) == 1, f"abs_controllers.h no longer has {old.strip()!r}"
        text = text.replace(old, new)
    header.write_text(text, encoding="utf-8")


@pytest.mark.slow
def test_a_controller_in_three_files_is_built_and_found_in_the_table(tmp_path: Path) -> None:
    cc = shutil.which("gcc") or shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler on this machine")
    tree = tmp_path / "c"
    shutil.copytree(c_build.source_dir(), tree, ignore=shutil.ignore_patterns("build"))
    (tree / "abs_controller_hold.h").write_text(_HEADER, encoding="utf-8")
    (tree / "abs_controller_hold.c").write_text(_SOURCE, encoding="utf-8")
    _edit_registry(tree / "abs_controllers.h")

    found = c_build.controller_files(".c", tree)
    assert "abs_controller_hold.c" in found
    ours = set(c_build.controller_files(".c"))
    sources = [s for s in c_build.FIRMWARE_SOURCES if s not in ours]
    sources[sources.index("abs_controllers.c"):0] = found  # where the build puts them
    gen = tmp_path / "gen"
    gen.mkdir()
    c_build.generate_dbc_sources(gen)
    (tmp_path / "main.c").write_text(_PROGRAM, encoding="utf-8")
    program = tmp_path / "controllers"
    built = subprocess.run([cc, *c_build.WARNINGS, f"-I{tree}", f"-I{gen}", "-o",
                            str(program), *(str(tree / s) for s in sources),
                            str(gen / "abs_dbc.c"), str(tmp_path / "main.c")],
                           capture_output=True, text=True)
    assert built.returncode == 0, built.stderr[-3000:]
    out = subprocess.run([str(program)], check=True, capture_output=True, text=True).stdout

    assert out.splitlines() == [*CONTROLLER_TABLE, "hold", "step 1234"]
