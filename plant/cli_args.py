"""Scenario options shared by every command that starts a run (``abs-plant``, ``abs-bench run``).

A scenario comes from a file (``--scenario FILE``, JSON or TOML) and/or options; options
override the file's fields. Every value is validated by :class:`~abs_plant.scenario.Scenario`,
whose errors name the field, the value and what was expected.
"""

from __future__ import annotations

import argparse
from typing import Any, NoReturn

from abs_plant.scenario import Scenario


class OneLineArgumentParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (``prog: error: … (see prog --help)``), exit 2.

    argparse prints the whole usage block before its error; bad input to the bench's commands
    is one clear line instead (``abs-plant``, ``abs-bench`` and its subcommands use this).
    """

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")

#: Option dest → Scenario.from_mapping field, with the factor that converts the option's value.
OPTIONS: tuple[tuple[str, str, float], ...] = (
    ("speed", "initial_speed_m_s", 1.0),
    ("end_time", "end_time_s", 1.0),
    ("stop_speed", "stop_speed_m_s", 1.0),
    ("tick_ms", "control_tick_s", 1e-3),
    ("wheel_noise", "wheel_speed_noise_rad_s", 1.0),
    ("vehicle_noise", "vehicle_speed_noise_m_s", 1.0),
)


def add_scenario_arguments(parser: argparse.ArgumentParser, *, surface: bool = True) -> None:
    """Add the scenario options to ``parser`` (defaults: the paper's emergency stop)."""
    group = parser.add_argument_group("scenario")
    group.add_argument("--scenario", metavar="FILE", help="scenario file (.json or .toml)")
    if surface:
        group.add_argument(
            "--surface",
            metavar="PROFILE",
            help="dry_asphalt, wet_asphalt, cobblestone, snow, or a profile along the distance "
            "such as 'dry_asphalt,snow@20' (default: dry_asphalt)",
        )
    group.add_argument("--speed", type=float, metavar="M_S", help="initial speed [m/s] (30)")
    group.add_argument("--end-time", type=float, metavar="S", help="end time [s] (5)")
    group.add_argument(
        "--stop-speed", type=float, metavar="M_S", help="speed that ends the run [m/s] (1.11)"
    )
    group.add_argument("--tick-ms", type=float, metavar="MS", help="control tick [ms] (1)")
    group.add_argument("--substeps", type=int, metavar="N", help="RK4 sub-steps per tick (10)")
    group.add_argument(
        "--pedal",
        metavar="PROFILE",
        help="driver's demand as torque_nm@time_s breakpoints, e.g. '0@0,4000@0.2' "
        "(default: 4000 N·m from t = 0)",
    )
    group.add_argument(
        "--wheel-noise", type=float, metavar="RAD_S", help="sensor noise on ω, std [rad/s] (0)"
    )
    group.add_argument(
        "--vehicle-noise", type=float, metavar="M_S", help="sensor noise on v, std [m/s] (0)"
    )
    group.add_argument("--seed", type=int, metavar="N", help="noise seed (0)")


def scenario_from_args(args: argparse.Namespace, *, surface: str | None = None) -> Scenario:
    """Build the quarter car's scenario the options describe.

    Parameters
    ----------
    surface : str, optional
        Overrides ``args.surface`` (used by commands that loop over surfaces).

    Raises
    ------
    ScenarioError
        A bad file or value, with one line naming it.
    """
    scenario: Scenario = build_scenario(args, Scenario, OPTIONS, surface=surface)
    return scenario


def build_scenario(args: argparse.Namespace, scenario_type: Any,
                   options: tuple[tuple[str, str, float], ...], *, surface: str | None = None,
                   extra: dict[str, Any] | None = None) -> Any:
    """A ``scenario_type`` from its file (``--scenario``), then the ``options`` given, the
    shared ones (``--substeps``, ``--seed``, ``--pedal``, ``--surface``) and ``extra`` fields."""
    path = getattr(args, "scenario", None)
    base = scenario_type.from_file(path) if path else scenario_type()
    mapping: dict[str, Any] = base.to_mapping()
    for dest, field, factor in options:
        value = getattr(args, dest, None)
        if value is not None:
            mapping[field] = value * factor if factor != 1.0 else value
    if getattr(args, "substeps", None) is not None:
        mapping["substeps"] = args.substeps
    if getattr(args, "seed", None) is not None:
        mapping["noise_seed"] = args.seed
    if getattr(args, "pedal", None) is not None:
        mapping["pedal"] = args.pedal
    chosen_surface = surface if surface is not None else getattr(args, "surface", None)
    if chosen_surface is not None:
        mapping["surface"] = chosen_surface
    mapping.update(extra or {})
    return scenario_type.from_mapping(mapping)
