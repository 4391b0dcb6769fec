"""The code generators are pinned exactly, and cantools' generated C is the recorded one.

``pyproject.toml`` pins every generator a build runs with ``==``; the installed ones must be
those; the C that the installed cantools generates from the DBC must hash to
``ecu/c/generated_dbc_c.json`` (:mod:`abs_bench.generators.generated_c`), so a new cantools
release cannot change the image's pack/unpack without a reviewed change of the record.
"""

from __future__ import annotations

import tomllib
from importlib import metadata
from pathlib import Path

import pytest

from abs_bench.generators import generated_c

PYPROJECT = Path(__file__).resolve().parents[3] / "pyproject.toml"


def test_pyproject_pins_every_generator_exactly() -> None:
    requirements = tomllib.loads(PYPROJECT.read_text())["project"]["dependencies"]
    for name in generated_c.GENERATORS:
        pinned = [r for r in requirements if r.split("==")[0].strip().lower() == name]
        assert pinned, f"{name} is not pinned with == in pyproject.toml: {requirements}"
        assert pinned[0].split("==")[1].strip() == metadata.version(name)


def test_installed_generators_are_the_pins() -> None:
    assert generated_c.pin_problems() == []
    assert set(generated_c.pinned_versions()) == set(generated_c.GENERATORS)


@pytest.mark.slow
def test_generated_c_equals_the_record() -> None:
    assert generated_c.check_record() == []


@pytest.mark.slow
def test_a_changed_generation_is_named(monkeypatch: pytest.MonkeyPatch) -> None:
    digests = generated_c.generated_digests()
    assert set(digests) == {"abs_dbc.h", "abs_dbc.c", "abs_plant_dbc.h", "abs_plant_dbc.c"}
    changed = {**digests, "abs_dbc.c": "0" * 64}
    monkeypatch.setattr(generated_c, "generated_digests", lambda: changed)
    problems = generated_c.check_record()
    assert len(problems) == 1 and "abs_dbc.c differs from the record" in problems[0]


def test_an_unpinned_generator_is_refused(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(generated_c, "pinned_versions",
                        lambda: {"cantools": None, "cffi": metadata.version("cffi")})
    problems = generated_c.check_record()
    assert problems == ["Expected cantools pinned exactly (==) in pyproject.toml, but it is not."]
