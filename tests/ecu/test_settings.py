"""The controller interface: declared settings, their calibration sections and CLI options, the
shared integer helpers (PWL interpolation, float → fixed conversion) and the error root."""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import importlib
import inspect
import itertools
import json
import pkgutil
import re
from fractions import Fraction
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import abs_ecu
from abs_ecu.calibration import (
    Calibration,
    CalibrationError,
    canonical_values_bytes,
    controller_sections,
    default_calibration,
    parse_calibration,
)
from abs_ecu.codes import AbsState, RxCode
from abs_ecu.controller import (
    FlcVzlcFixedSettings,
    FlcVzlcSettings,
    scheduled_gains,
)
from abs_ecu.controller_pid import PidSettings
from abs_ecu.core import EcuCore
from abs_ecu.errors import (
    EcuError,
    FixedPointDomainError,
    FloatConversionError,
    SettingsError,
    UnknownControllerError,
)
from abs_ecu.friction import z0_schedule_q15
from abs_ecu.intmath import div_round, pwl_interpolate
from abs_ecu.node import build_parser
from abs_ecu.qconvert import fixed_from_float, q15_from_float, round_half_up
from abs_ecu.settings import ControllerSettings, setting
from abs_ecu.settings_cli import SettingsOptions
from abs_ecu.supervision import Sample
from abs_ecu.variants import (
    CONTROLLERS,
    controller_settings,
    make_controller,
    settings_types,
)

CAL = default_calibration()


# -- one PWL interpolation -----------------------------------------------------------------------


def _reference(x: int, rows: list[tuple[int, ...]]) -> tuple[int, ...]:
    """Exact rational interpolation, rounded half away from zero: the definition."""
    if x <= rows[0][0]:
        return rows[0][1:]
    for lo, hi in itertools.pairwise(rows):
        if x <= hi[0]:
            out = []
            for i in range(1, len(lo)):
                exact = lo[i] + Fraction((hi[i] - lo[i]) * (x - lo[0]), hi[0] - lo[0])
                step = abs(exact - lo[i])
                rounded = int(step + Fraction(1, 2))  # floor(|Δ| + ½): half away from zero
                out.append(lo[i] + (rounded if exact >= lo[i] else -rounded))
            return tuple(out)
    return rows[-1][1:]


@st.composite
def _schedules(draw: Any) -> list[tuple[int, ...]]:
    n = draw(st.integers(1, 6))
    width = draw(st.integers(1, 3))
    xs = sorted(draw(st.sets(st.integers(0, 0x7FFF), min_size=n, max_size=n)))
    return [(x, *draw(st.lists(st.integers(-(1 << 20), 1 << 20), min_size=width,
                                max_size=width))) for x in xs]


@settings(max_examples=300, deadline=None)
@given(_schedules(), st.integers(-100, 0x7FFF + 100))
def test_pwl_interpolation_equals_the_exact_rounded_value(rows: list[tuple[int, ...]],
                                                          x: int) -> None:
    assert pwl_interpolate(x, rows) == _reference(x, rows)


@given(st.integers(-100, 0x7FFF + 100))
def test_both_schedules_are_the_one_interpolation(mu: int) -> None:
    assert z0_schedule_q15(mu, CAL.z0_schedule) == pwl_interpolate(mu, CAL.z0_schedule)[0]
    if mu > 0:
        assert scheduled_gains(mu, CAL) == pwl_interpolate(mu, CAL.gain_schedule)


# -- one float → fixed conversion ----------------------------------------------------------------


def test_round_half_up_ties_towards_plus_infinity_and_refuses_non_finite() -> None:
    assert [round_half_up(x) for x in (0.5, 1.5, 2.5, -0.5, -1.5, 0.49999999999999994)] == \
        [1, 2, 3, 0, -1, 0]
    for bad in (float("nan"), float("inf"), float("-inf")):
        with pytest.raises(FloatConversionError):
            round_half_up(bad)


def test_q15_conversion_rounds_then_saturates() -> None:
    assert q15_from_float(0.9) == 29491
    assert q15_from_float(1.0) == 32767 and q15_from_float(-1.0) == -32768
    assert q15_from_float(float("inf")) == 32767 and q15_from_float(-7.0) == -32768
    assert q15_from_float(1.5 / 32768) == 2 and q15_from_float(-1.5 / 32768) == -1
    assert fixed_from_float(1e308, 1 << 15, 0, 10) == 10  # the product overflows: saturates
    with pytest.raises(FloatConversionError, match="NaN"):
        q15_from_float(float("nan"))


# -- the error root ------------------------------------------------------------------------------


def _firmware_modules() -> list[Any]:
    names = [m.name for m in pkgutil.iter_modules(abs_ecu.__path__)]
    return [importlib.import_module(f"abs_ecu.{name}") for name in names]


def test_every_exception_class_of_the_firmware_derives_from_ecu_error() -> None:
    found = []
    for module in _firmware_modules():
        for _name, obj in inspect.getmembers(module, inspect.isclass):
            if issubclass(obj, BaseException) and obj.__module__ == module.__name__:
                found.append(obj)
                assert issubclass(obj, EcuError), obj
    assert len(found) >= 10


def test_helpers_outside_their_domain_raise_firmware_errors_that_are_also_builtins() -> None:
    with pytest.raises(FixedPointDomainError) as err:
        div_round(1, 0)
    assert isinstance(err.value, ValueError)
    with pytest.raises(UnknownControllerError) as unknown:
        make_controller("fuzzy-magic", CAL, 1000)
    assert isinstance(unknown.value, KeyError)
    assert str(unknown.value).startswith("Expected a controller among")  # no KeyError quotes
    with pytest.raises(EcuError, match="tick_us > 0"):
        EcuCore(CAL, 0)


# -- settings: defaults, calibration sections, overrides ----------------------------------------


def test_every_variant_declares_settings_with_an_option_each() -> None:
    options = {spec.option for t in settings_types().values() for _f, spec in t.specs()}
    assert {"--z0", "--z0-schedule", "--gain-schedule", "--pid-kp", "--bang-bang-rate"} <= options
    help_text = build_parser().format_help()
    assert all(option in help_text for option in options)
    for name, cls in CONTROLLERS.items():
        assert cls.name == name
        assert isinstance(cls(CAL, 1000).settings, cls.settings_type)


def test_settings_come_from_defaults_then_the_calibration_then_the_caller() -> None:
    assert controller_settings("pid", CAL) == PidSettings()
    cal = CAL.replace(controllers=controller_sections({"pid": {"kp_dnm": 50000,
                                                               "kd_dnm_us": 0}}))
    assert controller_settings("pid", cal) == PidSettings(kp_dnm=50000, kd_dnm_us=0)
    assert controller_settings("pid", cal, {"kd_dnm_us": 7}) == PidSettings(kp_dnm=50000,
                                                                             kd_dnm_us=7)
    core = EcuCore(cal, 1000, "pid", {"kd_dnm_us": 7})
    assert core.controllers[0].settings == PidSettings(kp_dnm=50000, kd_dnm_us=7)


@pytest.mark.parametrize(("sections", "overrides", "match"), [
    ({"pdi": {"kp_dnm": 1}}, None, "unknown \\['pdi'\\]"),
    ({"pid": {"kq_dnm": 1}}, None, "unknown \\['kq_dnm'\\]"),
    ({"pid": {"kp_dnm": -1}}, None, "kp_dnm .* within"),
    ({}, {"kp_dnm": True}, "kp_dnm .* integer"),
    ({}, {"z0_q15": 1}, "unknown \\['z0_q15'\\]"),
    ({"pid": {"speed_min_mm_s": 40000}}, None, "speed_min_mm_s <= speed_ref_mm_s"),
])
def test_bad_settings_are_refused_with_a_reason(sections: dict[str, dict[str, int]],
                                                overrides: dict[str, Any] | None,
                                                match: str) -> None:
    cal = CAL.replace(controllers=controller_sections(sections))
    with pytest.raises(SettingsError, match=match):
        EcuCore(cal, 1000, "pid", overrides)


def test_settings_of_another_variant_are_refused() -> None:
    with pytest.raises(SettingsError, match="PidSettings"):
        make_controller("bang-bang", CAL, 1000, PidSettings())
    with pytest.raises(EcuError, match="ready"):
        EcuCore(CAL, 1000, make_controller("pid", CAL, 1000), {"kp_dnm": 1})


def test_a_calibration_file_carries_controller_sections() -> None:
    doc = json.loads(default_calibration_text())
    doc["values"]["controllers"] = {"bang-bang": {"rate_dnm_per_ms": 120}}
    doc["sha256"] = hashlib.sha256(canonical_values_bytes(doc["values"])).hexdigest()
    cal = parse_calibration(json.dumps(doc), "edited.json")
    assert cal.controller_section("bang-bang") == {"rate_dnm_per_ms": 120}
    assert make_controller("bang-bang", cal, 1000).settings.rate_dnm_per_ms == 120
    doc["values"]["controllers"] = {"bang-bang": [120]}
    doc["sha256"] = hashlib.sha256(canonical_values_bytes(doc["values"])).hexdigest()
    with pytest.raises(CalibrationError, match="per-variant objects"):
        parse_calibration(json.dumps(doc), "edited.json")
    with pytest.raises(CalibrationError, match="integer"):
        Calibration(controllers=(("pid", (("kp_dnm", "5"),)),))  # type: ignore[arg-type]


def default_calibration_text() -> str:
    from importlib import resources

    return resources.files("abs_ecu").joinpath("calibration.json").read_text("utf-8")


# -- the generated command line ------------------------------------------------------------------


def _parse(*argv: str) -> tuple[argparse.Namespace, SettingsOptions]:
    options = SettingsOptions(settings_types())
    parser = argparse.ArgumentParser()
    parser.add_argument("--controller", default="flc-vzlc")
    options.add_to(parser)
    return parser.parse_args(list(argv)), options


def test_options_give_the_firmware_integers_of_the_chosen_variant_only() -> None:
    args, options = _parse("--controller", "flc-vzlc-fixed", "--z0", "0.9", "--gain-schedule")
    assert options.overrides(args, "flc-vzlc-fixed") == {"z0_q15": 29491, "gain_schedule": 1}
    args, options = _parse("--pid-kp", "5000", "--pid-kd", "12.5", "--pid-speed-min", "1.5")
    assert options.overrides(args, "pid") == {"kp_dnm": 50000, "kd_dnm_us": 125_000_000,
                                              "speed_min_mm_s": 1500}
    args, options = _parse("--no-z0-schedule")
    assert options.overrides(args, "flc-vzlc") == {"z0_schedule": 0}
    with pytest.raises(SettingsError, match="--z0 applies to flc-vzlc-fixed, not to pid"):
        options.overrides(_parse("--z0", "0.9")[0], "pid")
    with pytest.raises(SettingsError, match=re.escape("--z0 within 0.691 … 0.9472, but got 0.5")):
        options.overrides(_parse("--z0", "0.5")[0], "flc-vzlc-fixed")
    with pytest.raises(SettingsError, match="finite"):
        options.overrides(_parse("--bang-bang-rate", "nan")[0], "bang-bang")


@pytest.mark.parametrize("variant", list(CONTROLLERS))
def test_arguments_are_the_inverse_of_the_options(variant: str) -> None:
    settings_type = settings_types()[variant]
    values = {k: v for k, v in settings_type().values().items() if v is not None}
    if variant == "flc-vzlc-fixed":
        values["z0_q15"] = 27000
    options = SettingsOptions(settings_types())
    args, _ = _parse(*options.arguments(variant, values))
    assert options.overrides(args, variant) == values
    with pytest.raises(UnknownControllerError):
        options.arguments("fuzzy-magic", {})
    with pytest.raises(SettingsError, match="unknown"):
        options.arguments(variant, {"no_such_setting": 1})


@dataclasses.dataclass(frozen=True)
class _Clash(ControllerSettings):
    other: int = setting(0, option="--z0", lo=0, hi=1, help="something else")


def test_two_variants_cannot_give_one_option_two_meanings() -> None:
    assert FlcVzlcSettings().values() == {"z0_schedule": 1, "gain_schedule": 1}
    with pytest.raises(SettingsError, match="--z0 to mean one setting"):
        SettingsOptions({"flc-vzlc-fixed": FlcVzlcFixedSettings, "clash": _Clash})


# -- the two schedules, switched apart -----------------------------------------------------------


def _dry_stop(core: EcuCore, ticks: int = 1500) -> list[Any]:
    """A synthetic stop whose slip sits near λ_d, so the estimate becomes valid."""
    v, counter, out = 30_000, 0, []
    for k in range(ticks):
        if k % 10 == 0:
            core.pedal(Sample(RxCode.OK, (k // 10) % 16, (1, 40_000)))
        slip = 3500 + (k * 37) % 600
        omega = (v * (32768 - slip) // 32768) * 1000 // CAL.wheel_radius_mm
        out.append(core.step(Sample(RxCode.OK, counter, (omega, v))))
        counter = (counter + 1) % 16
        v -= 10
    return out


#: Zero and gain schedules that move over μ̂ (the packaged ones may hold one zero, or the
#: hand-set gains, where this synthetic stop's μ̂ lies, which would make a scheduled value
#: indistinguishable from a fixed one).
MOVING_ZERO = CAL.replace(z0_schedule=((5000, 29491), (16000, 26214)),
                          gain_schedule=((5000, 2560, 256000, 30), (16000, 3584, 179200, 50)))


@pytest.mark.slow
def test_the_zero_and_the_gain_schedule_switch_separately() -> None:
    runs = {}
    cal = MOVING_ZERO
    for values in ({}, {"z0_schedule": 0}, {"gain_schedule": 0},
                   {"z0_schedule": 0, "gain_schedule": 0}):
        core = EcuCore(cal, 1000, "flc-vzlc", values)
        gains_seen = set()
        outputs = []
        for out in _dry_stop(core):
            outputs.append(out)
            gains_seen.add(core.controllers[0].gains)  # type: ignore[attr-defined]
        assert any(o.state is AbsState.ACTIVE and o.vehicle_mu_q14 for o in outputs)
        zeros = {o.z0_q15 for o in outputs if o.state is AbsState.ACTIVE}
        runs[tuple(sorted(values.items()))] = outputs
        hand_set = (cal.e_gain_q8, cal.ce_gain_q8, cal.du_gain_dnm_per_ms)
        assert (zeros == {cal.z0_default_q15}) == (values.get("z0_schedule") == 0)
        assert (gains_seen == {hand_set}) == (values.get("gain_schedule") == 0)
    # Both off is the fixed-zero variant at the calibration's zero, tick for tick.
    fixed = _dry_stop(EcuCore(cal, 1000, "flc-vzlc-fixed"))
    assert runs[(("gain_schedule", 0), ("z0_schedule", 0))] == fixed
    # The fixed variant with its gains scheduled is flc-vzlc with only the zero held.
    assert _dry_stop(EcuCore(cal, 1000, "flc-vzlc-fixed", {"gain_schedule": 1})) == \
        runs[(("z0_schedule", 0),)]
