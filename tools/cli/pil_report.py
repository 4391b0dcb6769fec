"""``abs-bench pil-report``: each firmware's Cortex-M4 image: footprint and instructions per tick.

For each vehicle (``--vehicle``, default both) it builds the vehicle's replay image
(:mod:`abs_bench.firmware.pil`: one image per vehicle from the same harness, so each links its
own firmware alone), runs one emergency stop's recorded ECU input through it under QEMU, checks
that every frame equals the reference firmware's (the quarter car: the Python firmware; the
four-wheel car: the C firmware on the host, ``--core c``) and prints what it measured: flash
per firmware object and per runtime helper, RAM (state and instance), worst stack (static call
graph and painting) and instructions per control tick (max, p99, median) against the goals and
the 1 ms tick budget of a 168 MHz Cortex-M4; then one table of both.

``--fw-src DIR`` does the same for a firmware tree of the porting interface
(``docs/porting.md``): the tree's ``.c`` files and cantools' generated code with the port
harness (``ecu/c/harness/abs_port_harness.c``) as the image (:func:`abs_bench.firmware.pil.
build_port_image`), its frames checked against the tree's own SIL run, the static stack walked
from the interface's four entry points, RAM as the tree's static storage (``.data`` + ``.bss``:
the bench cannot know a tree's state structure); the quarter car unless ``--vehicle``.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from abs_bench.errors import BenchError
from abs_bench.firmware import pil
from abs_bench.reports.results import text_table
from abs_bench.runs import firmware_tree
from abs_bench.runs.controllers import make_ecu_app, tick_us_of
from abs_bench.runs.inprocess import run_inprocess
from abs_dbc import Frame, default_codec
from abs_dbc.vehicles import DEFAULT_VEHICLE, VEHICLES, vehicle
from abs_ecu.c_core import c_controller
from abs_ecu.c_port import PortEcuApp
from abs_ecu.errors import EcuError
from abs_ecu.variants import CONTROLLER_TABLE
from abs_plant.four_wheel_scenario import FourWheelScenario
from abs_plant.road import SurfaceProfile
from abs_plant.scenario import Scenario

GOAL_FLASH_BYTES = 16 * 1024
GOAL_STATE_BYTES = 128
GOAL_STACK_BYTES = 512
GOAL_BUDGET_FRACTION = 0.05
#: The firmware each vehicle's image is checked against, frame for frame.
REFERENCE_CORE = {"quarter-car": "python", "four-wheel": "c"}
_CORE_NAMES = {"python": "the Python firmware", "c": "the C firmware on the host (SIL)"}


def _first_difference(target: list[Frame], reference: list[Frame]) -> str:
    """Where the image's frames leave the reference's, as the error says it."""
    first = next((i for i, (a, b) in enumerate(zip(target, reference, strict=False)) if a != b),
                 min(len(target), len(reference)))
    return f"frame {first} differs ({len(target)} frames against {len(reference)})"


def _ok(value: float, goal: float) -> str:
    return "meets" if value <= goal else "MISSES"


def _scenario(vehicle_name: str, surface: str) -> Any:
    """The emergency stop on ``surface`` with noisy sensors."""
    road = SurfaceProfile.uniform(surface)
    if vehicle_name == "four-wheel":
        return FourWheelScenario(road_left=road, road_right=road, wheel_speed_noise_rad_s=0.05,
                                 accel_noise_m_s2=0.05, yaw_rate_noise_rad_s=0.002)
    return Scenario(road=road, wheel_speed_noise_rad_s=0.05, vehicle_speed_noise_m_s=0.01)


@dataclass(frozen=True)
class Footprint:
    """What one vehicle's image measured."""

    vehicle: str
    flash_bytes: int
    state_bytes: int
    app_bytes: int
    static_stack_bytes: int
    painted_stack_bytes: int
    instructions: tuple[int, float, float]  # max, p99, median per control tick


def _total(flash: dict[str, int], helpers: dict[str, int]) -> int:
    return sum(flash.values()) + sum(helpers.values())


def _print_flash(flash: dict[str, int], helpers: dict[str, int]) -> None:
    """The flash block: each firmware object, the runtime helpers, the total against the goal."""
    total_flash = _total(flash, helpers)
    print("flash (.text + .rodata in the linked image), bytes:")
    for name, size in sorted(flash.items(), key=lambda item: -item[1]):
        if size:
            print(f"  {name:<26} {size:6d}")
    unused = sorted(name for name, size in flash.items() if not size)
    if unused:  # the other vehicle's modules: this vehicle's harness calls none of them
        print(f"  (not linked into this image: {', '.join(unused)})")
    for name, size in helpers.items():
        print(f"  {name + ' (runtime helper)':<34} {size:6d}")
    print(f"  {'total':<26} {total_flash:6d}  ({_ok(total_flash, GOAL_FLASH_BYTES)} the "
          f"{GOAL_FLASH_BYTES} goal; the libgcc/picolibc helpers the firmware reaches "
          "included, sized from the image's symbols)")


def measure(vehicle_name: str, controller: str, surface: str) -> Footprint:
    """Run the vehicle's stop through its image, check it, print its block (module docstring)."""
    scenario = _scenario(vehicle_name, surface)
    tick_us = tick_us_of(scenario.control_tick_s)
    core = REFERENCE_CORE[vehicle_name]
    sent: list[tuple[str, Frame]] = []
    run_inprocess(scenario, make_ecu_app(controller, scenario.control_tick_s, core,
                                         vehicle=vehicle_name),
                  listener=lambda _t, frame, who: sent.append((who, frame)))
    plant = [f for who, f in sent if who == "PLANT"]
    reference = [f for who, f in sent if who == "ECU"]
    target_frames, result = pil.replay_frames(plant, controller, tick_us,
                                              vehicle_name=vehicle_name)
    if target_frames != reference:
        raise BenchError(f"Expected the {vehicle_name} image's frames to equal "
                         f"{_CORE_NAMES[core]}'s, but "
                         f"{_first_difference(target_frames, reference)}.")
    image = pil.build_image(pil.REPLAY, vehicle_name)
    flash = pil.flash_bytes(image)
    helpers = pil.runtime_helpers(image)
    total_flash = _total(flash, helpers)
    static_stack, path = pil.worst_stack_bytes(image)
    cmd_id = default_codec().frame_id(vehicle(vehicle_name).wire.message("command"))
    ticks = [pil.counts_to_instructions(c) for c, frames in zip(result.counts, result.frames,
                                                                 strict=True)
             if any(f.arbitration_id == cmd_id for f in frames)]
    worst, p99, median = max(ticks), float(np.percentile(ticks, 99)), float(np.median(ticks))
    budget = pil.TICK_BUDGET_CYCLES
    print(f"PIL, {vehicle_name}: {controller} on {surface} (noisy sensors), {len(ticks)} "
          f"control ticks under qemu-system-arm -machine {pil.MACHINE} -icount "
          f"shift={pil.ICOUNT_SHIFT}: all {len(reference)} frames equal {_CORE_NAMES[core]}'s")
    _print_flash(flash, helpers)
    print(f"RAM: state (abs_core_state_t) {result.state_bytes} bytes "
          f"({_ok(result.state_bytes, GOAL_STATE_BYTES)} the {GOAL_STATE_BYTES} goal); whole "
          f"instance with derived configuration (abs_app_t) {result.app_bytes} bytes")
    print(f"stack: {static_stack} bytes worst static call path ({' > '.join(path)}; runtime "
          f"helpers counted with their frames from the disassembly), {result.stack_bytes} "
          f"bytes written during the run "
          f"(painting) ({_ok(max(static_stack, result.stack_bytes), GOAL_STACK_BYTES)} the "
          f"{GOAL_STACK_BYTES} goal)")
    print(f"instructions per control tick (abs_app_on_frame of a wheel-speed frame): max "
          f"{worst}, p99 {p99:.0f}, median {median:.0f}; budget {budget} cycles per 1 ms at "
          f"168 MHz: max = {100 * worst / budget:.2f} % "
          f"({_ok(worst / budget, GOAL_BUDGET_FRACTION)} the {100 * GOAL_BUDGET_FRACTION:g} % "
          "goal, counted in instructions: a Cortex-M4 needs more cycles than instructions for "
          "loads, branches and divisions)")
    return Footprint(vehicle_name, total_flash, result.state_bytes, result.app_bytes,
                     static_stack, result.stack_bytes, (worst, p99, median))


@dataclass(frozen=True)
class TreeFootprint:
    """What a firmware tree's image measured."""

    tree: str
    vehicle: str
    flash_bytes: int
    ram_bytes: int
    static_stack_bytes: int
    painted_stack_bytes: int
    instructions: tuple[int, float, float]  # max, p99, median per control tick


def measure_tree(tree: Path, vehicle_name: str, surface: str) -> TreeFootprint:
    """A firmware tree's image (``--fw-src``): the stop through the tree's SIL run
    (:class:`~abs_ecu.c_port.PortEcuApp`) and through its Cortex-M4 image, the frames compared,
    and its block: flash, static RAM, stack, instructions per tick (module docstring)."""
    scenario = _scenario(vehicle_name, surface)
    tick_us = tick_us_of(scenario.control_tick_s)
    tree = firmware_tree.build(tree)  # the SIL build: a bad tree is one line here
    try:
        app = PortEcuApp(tree, vehicle_name, tick_us)
    except EcuError as err:
        raise BenchError(str(err)) from err
    sent: list[tuple[str, Frame]] = []
    run_inprocess(scenario, app, listener=lambda _t, frame, who: sent.append((who, frame)))
    plant = [f for who, f in sent if who == "PLANT"]
    reference = [f for who, f in sent if who == "ECU"]
    events = pil.ecu_input_events(plant, vehicle_name)
    target_frames, result = pil.replay_port_frames(plant, tree, tick_us, vehicle_name)
    if target_frames != reference:
        raise BenchError(f"Expected the image of {tree} to send the frames of its SIL run, but "
                         f"{_first_difference(target_frames, reference)}.")
    image = pil.build_port_image(tree)
    flash = pil.flash_bytes(image)
    helpers = pil.runtime_helpers(image)
    ram = pil.ram_bytes(image)
    static_stack, path = pil.worst_stack_bytes(image)
    tick_id = default_codec().frame_id(vehicle(vehicle_name).wire.message("wheel_speeds"))
    ticks = [pil.counts_to_instructions(c) for c, event in zip(result.counts, events, strict=True)
             if event.arbitration_id == tick_id]
    if not ticks:
        raise BenchError(f"Expected wheel-speed frames in the {vehicle_name}'s stop, but it "
                         "has none.")
    worst, p99, median = max(ticks), float(np.percentile(ticks, 99)), float(np.median(ticks))
    budget = pil.TICK_BUDGET_CYCLES
    print(f"PIL, firmware tree {tree}: the {vehicle_name} on {surface} (noisy sensors), "
          f"{len(ticks)} control ticks under qemu-system-arm -machine {pil.MACHINE} -icount "
          f"shift={pil.ICOUNT_SHIFT}: all {len(reference)} frames equal the tree's SIL run's")
    _print_flash(flash, helpers)
    total_ram = sum(ram.values())
    print(f"RAM: static storage (.data + .bss of the tree and abs_dbc) {total_ram} bytes "
          f"({', '.join(f'{name} {size}' for name, size in ram.items() if size) or 'none'})")
    print(f"stack: {static_stack} bytes worst static call path ({' > '.join(path)}; runtime "
          f"helpers counted with their frames from the disassembly), {result.stack_bytes} "
          f"bytes written during the run (painting) "
          f"({_ok(max(static_stack, result.stack_bytes), GOAL_STACK_BYTES)} the "
          f"{GOAL_STACK_BYTES} goal)")
    print(f"instructions per control tick (abs_port_on_frame of a wheel-speed frame): max "
          f"{worst}, p99 {p99:.0f}, median {median:.0f}; budget {budget} cycles per 1 ms at "
          f"168 MHz: max = {100 * worst / budget:.2f} % "
          f"({_ok(worst / budget, GOAL_BUDGET_FRACTION)} the {100 * GOAL_BUDGET_FRACTION:g} % "
          "goal, counted in instructions: a Cortex-M4 needs more cycles than instructions for "
          "loads, branches and divisions)")
    return TreeFootprint(str(tree), vehicle_name, _total(flash, helpers), total_ram,
                         static_stack, result.stack_bytes, (worst, p99, median))


def tree_table(row: TreeFootprint) -> str:
    """A tree's figures in one row, each with its goal."""
    headers = ["firmware tree", "vehicle", f"flash B (≤ {GOAL_FLASH_BYTES})", "static RAM B",
               f"stack static B (≤ {GOAL_STACK_BYTES})", "stack painted B", "instr/tick max",
               "p99", "median"]
    return text_table(headers, [[Path(row.tree).name, row.vehicle, str(row.flash_bytes),
                                 str(row.ram_bytes), str(row.static_stack_bytes),
                                 str(row.painted_stack_bytes), str(row.instructions[0]),
                                 f"{row.instructions[1]:.0f}", f"{row.instructions[2]:.0f}"]])


def _do_tree_report(args: argparse.Namespace) -> int:
    if any(word == "--controller" or word.startswith("--controller=")
           for word in getattr(args, "command_line", [])):
        raise BenchError("Expected no --controller with --fw-src (it chooses the bench's own "
                         "firmware; the tree carries its own).")
    row = measure_tree(args.fw_src, args.vehicle or DEFAULT_VEHICLE, args.surface)
    print()
    print(tree_table(row))
    return 0


def footprint_table(rows: list[Footprint]) -> str:
    """Both firmwares side by side, each figure with its goal."""
    headers = ["firmware", f"flash B (≤ {GOAL_FLASH_BYTES})", f"state B (≤ {GOAL_STATE_BYTES})",
               "abs_app_t B", f"stack static B (≤ {GOAL_STACK_BYTES})", "stack painted B",
               "instr/tick max", "p99", "median"]
    return text_table(headers, [[r.vehicle, str(r.flash_bytes), str(r.state_bytes),
                                 str(r.app_bytes), str(r.static_stack_bytes),
                                 str(r.painted_stack_bytes), str(r.instructions[0]),
                                 f"{r.instructions[1]:.0f}", f"{r.instructions[2]:.0f}"]
                                for r in rows])


def _do_pil_report(args: argparse.Namespace) -> int:
    if firmware_tree.given(args):
        return _do_tree_report(args)
    c_controller(args.controller)  # one the C firmware lacks: one line, before the images
    names = list(VEHICLES) if args.vehicle is None else [args.vehicle]
    rows = []
    for number, name in enumerate(names):
        if number:
            print()
        rows.append(measure(name, args.controller, args.surface))
    print()
    print(footprint_table(rows))
    return 0


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``pil-report`` on the ``abs-bench`` command line."""
    parser = subparsers.add_parser(
        "pil-report",
        help=help_line,
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
    )
    parser.add_argument("--surface", default="dry_asphalt",
                        choices=("dry_asphalt", "wet_asphalt", "cobblestone", "snow"))
    # Every controller of the table: the image links the C firmware's whole table, and one the
    # C firmware lacks is refused in one line by _do_pil_report before anything is built.
    parser.add_argument("--controller", default="flc-vzlc", choices=tuple(CONTROLLER_TABLE))
    parser.add_argument("--vehicle", choices=tuple(VEHICLES), default=None,
                        help="one vehicle's image (default: each vehicle's; with --fw-src, "
                             "the quarter car's)")
    parser.add_argument("--fw-src", type=Path, metavar="DIR",
                        help="a firmware tree of your own (every .c in DIR, implementing "
                             "ecu/c/port/abs_port.h; docs/porting.md) as the image, checked "
                             "against its own SIL run")
    parser.set_defaults(func=_do_pil_report)
