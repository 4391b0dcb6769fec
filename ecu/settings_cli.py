"""Command-line options generated from the controller variants' declared settings.

:class:`SettingsOptions` walks every variant's settings type (:mod:`abs_ecu.settings`) and adds
one option per declared setting to a parser, in one argument group; after parsing it returns
the settings the user gave for the chosen variant, converted to the firmware's integers. So
``abs-ecu`` has ``--z0`` for ``flc-vzlc-fixed``, ``--pid-kp`` … for ``pid`` and
``--bang-bang-rate`` for ``bang-bang`` without naming any of them, and an option given with a
variant that does not declare it is refused (``--z0`` with ``--controller pid``).

Values are taken in the unit the spec states (N·m, m/s, a fraction for a Q15 zero), multiplied by
the spec's scale and rounded to nearest (:func:`abs_ecu.qconvert.round_half_up`, the one rule
every float → integer conversion of the firmware uses); a value outside the declared range is
refused, in the option's own unit, rather than saturated.
"""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from dataclasses import dataclass

from abs_ecu.errors import FloatConversionError, SettingsError, UnknownControllerError
from abs_ecu.qconvert import round_half_up
from abs_ecu.settings import ControllerSettings, SettingSpec


@dataclass(frozen=True, slots=True)
class _Option:
    name: str
    spec: SettingSpec
    variants: tuple[str, ...]

    @property
    def dest(self) -> str:
        return "setting_" + self.spec.option.lstrip("-").replace("-", "_")


def _in_unit(value: int | None, spec: SettingSpec) -> str:
    if value is None:
        return "the calibration's"
    if spec.switch:
        return "on" if value else "off"
    if spec.scale == 1:
        return str(value)
    return f"{value / spec.scale:.4g}"


class SettingsOptions:
    """The options of every variant's settings (module docstring).

    Parameters
    ----------
    variants : mapping of str to ControllerSettings subclass
        Variant name → its settings type.

    Raises
    ------
    SettingsError
        Two variants declare one option with different meanings (a programming error).
    """

    def __init__(self, variants: Mapping[str, type[ControllerSettings]]) -> None:
        self.variants = dict(variants)
        options: dict[str, _Option] = {}
        for variant, settings_type in self.variants.items():
            for f, spec in settings_type.specs():
                known = options.get(spec.option)
                if known is None:
                    options[spec.option] = _Option(f.name, spec, (variant,))
                elif (known.name, known.spec) != (f.name, spec):
                    raise SettingsError(
                        f"Expected {spec.option} to mean one setting, but {variant} declares it "
                        f"as {f.name} and {known.variants[0]} as {known.name}.")
                else:
                    options[spec.option] = _Option(f.name, spec, (*known.variants, variant))
        self._options = options

    def add_to(self, parser: argparse.ArgumentParser) -> None:
        """Add one option per declared setting, in a group "controller settings"."""
        group = parser.add_argument_group(
            "controller settings",
            "each applies to the variants named in its help; the defaults are the variant's own, "
            "overridden by the calibration's \"controllers\" section, overridden by the option")
        for option in self._options.values():
            spec = option.spec
            defaults = ", ".join(
                f"{v}: {_in_unit(self._default(v, option.name), spec)}" for v in option.variants)
            unit = f" [{spec.unit}]" if spec.unit else ""
            span = "" if spec.switch else (
                f", within {_in_unit(spec.lo, spec)} … {_in_unit(spec.hi, spec)}")
            text = f"{spec.help}{unit}{span} (default {defaults})"
            if spec.switch:
                group.add_argument(spec.option, dest=option.dest, default=None,
                                   action=argparse.BooleanOptionalAction, help=text)
            else:
                group.add_argument(spec.option, dest=option.dest, default=None,
                                   type=int if spec.scale == 1 else float,
                                   metavar="N" if spec.scale == 1 else "X", help=text)

    def _default(self, variant: str, name: str) -> int | None:
        value = self.variants[variant]().values()[name]
        return value

    def given(self, args: argparse.Namespace) -> list[str]:
        """The settings options given in ``args`` (as written, e.g. ``--pid-kp``), whichever
        variant they belong to."""
        return [option.spec.option for option in self._options.values()
                if getattr(args, option.dest, None) is not None]

    def overrides(self, args: argparse.Namespace, variant: str) -> dict[str, int]:
        """The settings given on the command line for ``variant``, as the firmware's integers.

        Raises
        ------
        SettingsError
            An option of another variant, or a value outside the setting's range.
        """
        out: dict[str, int] = {}
        for option in self._options.values():
            given = getattr(args, option.dest, None)
            if given is None:
                continue
            spec = option.spec
            if variant not in option.variants:
                raise SettingsError(f"{spec.option} applies to {', '.join(option.variants)}, "
                                    f"not to {variant}")
            if spec.switch:
                value = 1 if given else 0
            elif spec.scale == 1:
                value = int(given)
            else:
                try:
                    value = round_half_up(float(given) * spec.scale)
                except FloatConversionError as err:
                    raise SettingsError(f"expected {spec.option} to be a finite number, but "
                                        f"got {given}") from err
            if not spec.lo <= value <= spec.hi:
                raise SettingsError(
                    f"expected {spec.option} within {_in_unit(spec.lo, spec)} … "
                    f"{_in_unit(spec.hi, spec)}, but got {given:g}")
            out[option.name] = value
        return out

    def arguments(self, variant: str, values: Mapping[str, int]) -> list[str]:
        """The command-line arguments that give ``values`` (settings of ``variant``).

        The inverse of :meth:`overrides` (each value written as value / scale, which the
        option's rounding turns back into the value), which is what the bench uses to start
        ``abs-ecu`` with the settings of an in-process run.

        Raises
        ------
        UnknownControllerError
            Unknown variant.
        SettingsError
            A setting the variant does not declare.
        """
        settings_type = self.variants.get(variant)
        if settings_type is None:
            raise UnknownControllerError(f"Expected a controller among {', '.join(self.variants)}, "
                                         f"but got {variant!r}.")
        unknown = sorted(set(values) - set(settings_type.names()))
        if unknown:
            raise SettingsError(f"Expected settings of {variant} among "
                                f"{list(settings_type.names())}, but got unknown {unknown}.")
        out: list[str] = []
        for f, spec in settings_type.specs():
            if f.name not in values:
                continue
            value = values[f.name]
            if spec.switch:
                out.append(spec.option if value else "--no-" + spec.option[2:])
            elif spec.scale == 1:
                out += [spec.option, str(value)]
            else:
                out += [spec.option, repr(value / spec.scale)]
        return out
