"""gcov coverage of the C firmware under the differential workload (``python -m
abs_bench.firmware.ccoverage``).

Builds the ``coverage`` variant of the host library (``--coverage``), runs the differential
workload (:func:`workload`: the quarter car's closed loops on the four surfaces with and
without noise, every variant, fault streams, random frame streams, the calibrations the ECU
tests use, every targeted stream of :mod:`abs_bench.firmware.cbranches`; the four-wheel car's
closed loops with both layouts, a wheel-speed sensor dropping out during ABS in each, and its
random streams, one with a sensor dead throughout) in a fresh process, so that the
counters are written when it exits, and reads ``gcov -b -c`` per source file: lines executed
and branches taken. Every figure is measured.

The rule for the control path (:data:`CONTROL_PATH`, less :data:`NOT_CONTROL_PATH`): every
branch is taken, or it is on :data:`UNREACHABLE`, the reviewed list of branches no input can
take, each with the reason. The four-wheel car's own policies (:data:`REPORTED_ONLY`) are
measured and reported beside it. :func:`verdict` holds the figures to it both ways: a branch not
taken and not listed fails, and so does a listed branch that was taken (or that no longer
exists where the list says), so the list cannot outlive its reasons. The command prints the
report and the verdict and exits 1 if the verdict names a problem.
"""

from __future__ import annotations

import json
import random
import re
import subprocess
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from abs_ecu import c_build

#: The controllers' own sources (``abs_controller_<law>.c``, not the table
#: ``abs_controllers.c``), found in the build's list so that a new law's file is held to the
#: rule without an entry here.
CONTROLLER_SOURCES = tuple(name for name in c_build.FIRMWARE_SOURCES
                           if name.startswith("abs_controller_") and name.endswith(".c"))
#: The control path: every branch here must be reached by the differential tests.
CONTROL_PATH = ("abs_app.c", "abs_quarter_car.c", "abs_four_wheel.c", "abs_core.c",
                "abs_supervision.c", "abs_state_machine.c", "abs_speed_source.c",
                "abs_friction.c", "abs_first_build.c", *CONTROLLER_SOURCES, "abs_lag.c",
                "abs_fuzzy_table.c", "abs_e2e.c")
#: The four-wheel car's own policies (reference speed, pass-through cycle, yaw window, slip
#: targets, torque balance): measured and reported, not yet held to the rule (their saturation
#: and calibration-edge branches want targeted streams of their own).
REPORTED_ONLY = ("abs_reference_speed.c", "abs_reference_axle.c", "abs_pass_through.c",
                 "abs_yaw_delay.c", "abs_slip_target.c", "abs_wheel_friction.c",
                 "abs_cornering.c")


def workload() -> int:
    """The differential drivers over the coverage build; returns the number of mismatches."""
    from abs_bench.firmware import cbranches, cdiff
    from abs_ecu.app import EcuApp
    from abs_ecu.c_core import CEcuApp
    from abs_ecu.calibration import default_calibration
    from abs_ecu.codes import RxCode
    from abs_ecu.core import EcuCore
    from abs_ecu.supervision import Sample
    from abs_plant.driver import PedalProfile
    from abs_plant.road import SurfaceProfile
    from abs_plant.scenario import Scenario

    mismatches = 0
    for variant in cbranches.VARIANTS:
        surfaces = ("dry_asphalt", "wet_asphalt", "cobblestone", "snow")
        for surface in surfaces if variant == "flc-vzlc" else surfaces[::3]:
            for noise in (0.0, 1.0):
                scenario = Scenario(road=SurfaceProfile.uniform(surface),
                                    wheel_speed_noise_rad_s=0.05 * noise,
                                    vehicle_speed_noise_m_s=0.01 * noise)
                _e, _t, mismatch, _same = cdiff.closed_loop(scenario, variant, "coverage",
                                                            snapshots=False)
                mismatches += mismatch is not None
        # The adaptive slip target (issue 12): λ_d moves, votes and resets between stops.
        for surface in ("cobblestone", "wet_asphalt,snow@20", "snow,dry_asphalt@30"):
            scenario = Scenario(road=SurfaceProfile.parse(surface),
                                pedal=PedalProfile.parse("4000@0,0@2,4000@2.3"))
            _e, _t, mismatch, _same = cdiff.closed_loop(scenario, variant, "coverage",
                                                        snapshots=False, slip_target="adaptive")
            mismatches += mismatch is not None
        for seed in range(8):
            mix = cdiff.StreamMix() if seed % 2 else cdiff.StreamMix(implausible=0.0)
            events = cdiff.random_events(seed, 3000, mix)
            _c, _t, mismatch = cdiff.compare_apps(
                events, EcuApp(EcuCore(controller=variant)),
                CEcuApp(controller=variant, variant="coverage"), snapshots=False)
            mismatches += mismatch is not None
        wide = default_calibration().replace(
            omega_noise_mrad_s=1 << 29, vehicle_noise_mm_s=1 << 29, wheel_overspeed_mm_s=1 << 29,
            first_build_max_ms=10_000, first_build_approach_ms=1, first_build_secant_share_q8=1023,
            gain_schedule=())
        twin = cdiff.TwinCore(wide, variant, variant="coverage")
        rng = random.Random(3)
        for k in range(3000):
            demand = rng.choice((0, 40_000, rng.randrange(40_001)))
            if k % 10 == 0:
                twin.pedal(Sample(RxCode.OK, (k // 10) % 16, (1 if demand else 0, demand)))
            v, slip = rng.randrange(0, 40_000), rng.randrange(32768)
            omega = (v * (32768 - slip) >> 15) * 1000 // cdiff.RADIUS_MM
            twin.step(Sample(RxCode.OK, k % 16, (omega, v)))
    for stream, setup in cbranches.plan():
        outcome = cbranches.run(stream, setup, build="coverage", snapshots=False)
        mismatches += outcome.mismatch is not None
    return mismatches + _four_wheel_workload()


def _four_wheel_workload() -> int:
    """The four-wheel car's share: closed loops (μ-split, a μ-jump with the 3-channel brake and
    the rear axle individual, a μ-split with the rear axle individual) and random streams of its
    three inputs, one of them with enough corrupt frames to saturate its counters."""
    from abs_bench.firmware import cdiff
    from abs_bench.reports.r13 import SENSORS
    from abs_ecu.app import EcuApp
    from abs_ecu.c_core import CEcuApp
    from abs_ecu.core import EcuCore
    from abs_plant.driver import PedalProfile
    from abs_plant.four_wheel_scenario import FourWheelScenario, parse_sides
    from abs_plant.wheel_dropout import WheelDropout

    mismatches = 0
    pedal = PedalProfile.parse("0@0,0@0.2,4000@0.2")
    for road, controller, slip_target, rear_axle, channels, dropout in (
            ("dry_asphalt/snow", "flc-vzlc", "adaptive", None, 4, None),
            ("dry_asphalt,snow@8", "pid", "fixed", "individual", 3, None),
            # The left rear on snow under control before the right on dry: the reference
            # axle waits for both rear channels (abs_speed_source.c).
            ("snow/dry_asphalt", "flc-vzlc", "adaptive", "individual", 4, None),
            # A wheel-speed sensor dead for 0.3 s during ABS: its wheel degraded (its partner's
            # torque; on the select-low rear axle its channel's), then healed when it reads again.
            ("snow", "flc-vzlc", "adaptive", None, 4, "FL@0.5:0.3"),
            ("snow", "flc-vzlc", "adaptive", None, 3, "RL@0.5:0.3")):
        left, right = parse_sides(road)
        scenario = FourWheelScenario(initial_speed_m_s=13.9, road_left=left, road_right=right,
                                     end_time_s=1.5, pedal=pedal, channels=channels,
                                     wheel_dropout=(WheelDropout.parse(dropout) if dropout
                                                    else None),
                                     **SENSORS)
        _e, _t, mismatch, _same = cdiff.closed_loop(
            scenario, controller, "coverage", snapshots=False, vehicle="four-wheel",
            slip_target=slip_target, rear_axle=rear_axle)
        mismatches += mismatch is not None
    for seed, mix in ((1, cdiff.FourWheelStreamMix()), (2, cdiff.FourWheelStreamMix(crc=0.2)),
                      (3, cdiff.FourWheelStreamMix(missing=0.0, silence=0.0, implausible=0.05)),
                      # The front-left sensor dead throughout: degraded while the driver does not
                      # brake, and for longer than its tick count's range.
                      (4, cdiff.FourWheelStreamMix(dead_wheel=0))):
        # The dead wheel's stream is long (its tick count saturates at 65535): one controller.
        long = mix.dead_wheel >= 0
        for controller in ("flc-vzlc",) if long else ("flc-vzlc", "bang-bang"):
            events = cdiff.random_four_wheel_events(seed, 66_000 if long else 3000, mix)
            _c, _t, mismatch = cdiff.compare_apps(
                events, EcuApp(EcuCore(controller=controller, vehicle="four-wheel")),
                CEcuApp(controller=controller, vehicle="four-wheel", variant="coverage"),
                snapshots=False)
            mismatches += mismatch is not None
    return mismatches + _valve_workload()


def _valve_workload() -> int:
    """The hydraulic car's share: the valve command's app path (abs_app_use_valves and the
    valve frame of each tick) closed around the hydraulic car and on a random stream, and the
    three refusals of abs_app_use_valves (no valve command on the wire; a tick that is not a
    whole number of valve steps; more steps than the DBC's on-time carries)."""
    from abs_bench.firmware import cdiff
    from abs_ecu.app import EcuApp
    from abs_ecu.c_core import CCoreError, CEcuApp
    from abs_ecu.core import EcuCore
    from abs_ecu.valve_calibration import default_valve_calibration
    from abs_ecu.valve_control import ValveControl
    from abs_plant.four_wheel_scenario import FourWheelScenario

    cal = default_valve_calibration()
    scenario = FourWheelScenario.from_mapping({
        "surface": "dry_asphalt,snow@8", "end_time_s": 1.5, "initial_speed_m_s": 15.0,
        "pedal": "0@0,0@0.2,4000@0.2", "wheel_speed_noise_rad_s": 0.02, "noise_seed": 4,
        "actuator": "hydraulic"})
    _e, _t, mismatch, _same = cdiff.closed_loop(scenario, "flc-vzlc", "coverage",
                                                snapshots=False, valves=cal,
                                                vehicle="four-wheel")
    mismatches = int(mismatch is not None)
    options: dict[str, Any] = {"controller": "flc-vzlc", "vehicle": "four-wheel"}
    events = cdiff.random_four_wheel_events(5, 2000, cdiff.FourWheelStreamMix())
    _c, _t, mismatch = cdiff.compare_apps(
        events, EcuApp(EcuCore(**options), valves=ValveControl(cal, 1000)),
        CEcuApp(**options, valves=cal, variant="coverage"), snapshots=False)
    mismatches += mismatch is not None
    for refused in ({"vehicle": "quarter-car"}, {"vehicle": "four-wheel", "tick_us": 1250},
                    {"vehicle": "four-wheel", "tick_us": 2000}):
        try:
            CEcuApp(**refused, valves=cal, variant="coverage")
        except CCoreError:
            continue
        mismatches += 1  # a refusal that did not refuse
    return mismatches


#: Configuration-time functions (init, domain checks) and helpers the control path does not
#: call (the unclamped lag step, the plain CRC): their branches are the unit tests' business.
NOT_CONTROL_PATH = re.compile(r"(_init(_q15)?|_streams|_parts|^abs_vehicle_by_name"
                              r"|^check_domain|^controller_init"
                              r"|^abs_fuzzy_pi_config"
                              r"|^abs_lag_step_q15|^abs_crc8_autosar)$")


@dataclass(frozen=True)
class Branch:
    """One branch as gcov reports it: the source line and its index among the line's branches.

    ``index`` is the position in ``gcov -j``'s list of the line's branches (0-based): for a
    condition ``a && b`` on one line, 0/1 are a's true/false exits, 2/3 b's.
    """

    file: str
    line: int
    index: int
    function: str

    def __str__(self) -> str:
        return f"{self.file}:{self.line} branch {self.index} ({self.function})"


@dataclass(frozen=True)
class Unreachable:
    """A control-path branch no input can take, and why (a reviewed allow-list entry).

    The branch is named by ``code``, text that exactly one line of ``file`` holds (its
    anchor, :func:`anchor_line`), and ``index``, gcov's among that line's branches: an entry
    holds wherever edits move its line, and one whose text is gone or ambiguous fails
    :func:`verdict` instead of silently excusing another branch.
    """

    file: str
    code: str
    index: int
    reason: str


def anchor_line(source_dir: Path, file: str, code: str) -> int | str:
    """The line (1-based) of ``source_dir / file`` that holds ``code``, or why there is none: no
    line holds it, or several do (the entry must then quote more of its line)."""
    lines = (source_dir / file).read_text(encoding="utf-8").splitlines()
    found = [number for number, text in enumerate(lines, 1) if code in text]
    if len(found) == 1:
        return found[0]
    where = f"lines {', '.join(map(str, found))}" if found else "none"
    return f"Expected exactly one line of {file} to hold {code!r}, but got {where}."


_DBC_FIELD = ("the DBC range of {signal} ({range}) covers its {bits}-bit field, so the generated "
              "range check returns true for every value the frame can carry")

#: The reviewed allow-list: (file, anchor text, gcov's branch index on the anchor's line — see
#: :class:`Branch`, reason); each reason is the argument the comment at the branch in the C makes.
UNREACHABLE: tuple[Unreachable, ...] = (
    Unreachable("abs_quarter_car.c", "wheel_speed_crc_is_in_range", 1,
                _DBC_FIELD.format(signal="WheelSpeed_CRC", range="0..255", bits=8)),
    Unreachable("abs_quarter_car.c", "wheel_speed_counter_is_in_range", 1,
                _DBC_FIELD.format(signal="WheelSpeed_Counter", range="0..15", bits=4)),
    Unreachable("abs_quarter_car.c", "driver_brake_demand_crc_is_in_range", 1,
                _DBC_FIELD.format(signal="DriverBrakeDemand_CRC", range="0..255", bits=8)),
    Unreachable("abs_quarter_car.c", "driver_brake_demand_counter_is_in_range", 1,
                _DBC_FIELD.format(signal="DriverBrakeDemand_Counter", range="0..15", bits=4)),
    Unreachable("abs_quarter_car.c", "pedal_applied_is_in_range", 1,
                _DBC_FIELD.format(signal="PedalApplied", range="0..1", bits=1)),
    *(Unreachable("abs_four_wheel.c", f"wheel_speed_{corner}_is_in_range", 0 if i == 3 else 1,
                  _DBC_FIELD.format(signal=f"WheelSpeed{corner.upper()}", range="0..8191",
                                    bits=13))
      for i, corner in enumerate(("fl", "fr", "rl", "rr"))),
    Unreachable("abs_four_wheel.c", "longitudinal_accel_is_in_range", 1,
                _DBC_FIELD.format(signal="LongitudinalAccel", range="-32768..32767",
                                  bits=16)),
    Unreachable("abs_four_wheel.c", "yaw_rate_is_in_range", 0,
                _DBC_FIELD.format(signal="YawRate", range="-32768..32767", bits=16)),
    Unreachable("abs_four_wheel.c", "pedal_applied4_w_is_in_range", 1,
                _DBC_FIELD.format(signal="PedalApplied4W", range="0..1", bits=1)),
    Unreachable("abs_core.c", "values[0] == 1 && demand > 0", 3,
                "PedalApplied 1 with no demand is never stored: the supervisor keeps a pedal "
                "sample only if it is consistent (PedalCheck), and (1, 0) is implausible; the "
                "state starts at zeros"),
    Unreachable("abs_state_machine.c", "before == ABS_STATE_LOW_SPEED_OFF && !braking", 1,
                "the mode state only holds the four ABS_STATE_* values and the other three took "
                "the earlier branches, so the state test of the last else-if is always true"),
    Unreachable("abs_controller_flc.c", "du < 1 ? 1 : du", 1,
                "du_gain >= 1 (calibration check, hand-set and every schedule point; the "
                "schedule interpolates between points) and tick >= 4 us (a friction window of "
                ">= 1 ms must be <= 255 ticks) give du >= round(4 * 2^8 / 1000) = 1"),
)


@dataclass
class Coverage:
    """gcov figures of one source file (``control``: each control-path branch's count)."""

    lines: int = 0
    lines_executed: int = 0
    branches: int = 0
    branches_taken: int = 0
    control: dict[Branch, int] = field(default_factory=dict)

    @property
    def control_branches(self) -> int:
        return len(self.control)

    @property
    def control_branches_taken(self) -> int:
        return sum(count > 0 for count in self.control.values())

    @property
    def untaken(self) -> list[Branch]:
        return [b for b, count in self.control.items() if count == 0]


def read_gcov(name: str, doc: dict[str, Any]) -> Coverage:
    """The figures of source file ``name`` from ``gcov -j``'s document of its object."""
    cov = Coverage()
    for record in doc["files"]:
        if Path(record["file"]).name != name:
            continue  # the inline helpers of abs_q15.h are reported with their callers
        for line in record["lines"]:
            cov.lines += 1
            cov.lines_executed += line["count"] > 0
            function = line.get("function_name", "?")
            control = NOT_CONTROL_PATH.search(function) is None
            for i, branch in enumerate(line["branches"]):
                cov.branches += 1
                cov.branches_taken += branch["count"] > 0
                if control:
                    cov.control[Branch(name, line["line_number"], i, function)] = branch["count"]
    return cov


def measure() -> dict[str, Coverage]:
    """Build, run the workload in a subprocess, and read gcov: file → figures."""
    build = c_build.build_sil("coverage")
    for gcda in build.directory.glob("*.gcda"):
        gcda.unlink()
    done = subprocess.run([sys.executable, "-m", "abs_bench.firmware.ccoverage", "--workload"],
                          capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise c_build.CBuildError(f"the coverage workload failed: {done.stderr[-500:]}")
    figures: dict[str, Coverage] = {}
    src = c_build.source_dir()
    for name in (*CONTROL_PATH, *REPORTED_ONLY):
        obj = build.directory / (Path(name).stem + ".o")
        out = subprocess.run(["gcov", "-b", "-c", "-j", "-t", "-o", str(obj), str(src / name)],
                             capture_output=True, text=True, check=False, cwd=build.directory)
        figures[name] = read_gcov(name, json.loads(out.stdout))
    return figures


#: Control-path branches that inputs can reach but the workload does not drive yet: a
#: wheel-speed stream judged as one value without the overspeed check (no vehicle has one since
#: the four-wheel car's is judged wheel by wheel); a degraded wheel's value outside the band
#: while it heals (the dropouts return inside it); its heal count saturating (only with a heal
#: time longer than 65535 ticks); a wheel's debounce saturating at 255 (only with a debounce
#: limit above 255 less its increment). Not unreachable, so not on the allow-list: reported by
#: :func:`verdict` as the workload's gaps and held to this list (one taken must leave it; one
#: untaken that is not here fails). Each is (file, anchor text, branch index), anchored as
#: :class:`Unreachable` is.
NOT_YET_DRIVEN: tuple[tuple[str, str, int], ...] = (
    ("abs_supervision.c", "if (c->overspeed_radius_mm != 0)", 1),
    ("abs_supervision.c", "&& lo <= values[i] && values[i] <= hi", 1),
    ("abs_supervision.c", "w->heal_ticks = inside ?", 3),
    ("abs_supervision.c", "w->debounce = (uint8_t)(debounce > 0xFF", 1))


def _anchored(source_dir: Path, entries: Sequence[tuple[str, str, int]], what: str,
              problems: list[str]) -> set[tuple[str, int, int]]:
    """(file, line, index) of each entry whose anchor holds; a problem line for each other."""
    found: set[tuple[str, int, int]] = set()
    for file, code, index in entries:
        line = anchor_line(source_dir, file, code)
        if isinstance(line, str) or (file, line, index) in found:
            problems.append(f"{what} entry {file} {code!r} branch {index}: "
                            f"{line if isinstance(line, str) else 'another entry names it'}")
        else:
            found.add((file, line, index))
    return found


def verdict(figures: Mapping[str, Coverage], source_dir: Path | None = None,
            allowed: Sequence[Unreachable] = UNREACHABLE,
            not_yet_driven: Sequence[tuple[str, str, int]] = NOT_YET_DRIVEN) -> list[str]:
    """What breaks the rule (module docstring), one line each; empty when it holds.

    Parameters
    ----------
    figures : mapping of file name to Coverage
    source_dir : Path or None
        Where the C sources are, to find each entry's anchor (the firmware's by default).
    allowed : sequence of Unreachable
    not_yet_driven : sequence of (file, anchor text, branch index)
    """
    src = c_build.source_dir() if source_dir is None else source_dir
    problems: list[str] = []
    listed = _anchored(src, [(e.file, e.code, e.index) for e in allowed], "allow-list",
                       problems)
    for file, line, index in sorted(listed):
        where = f"{file}:{line} branch {index}"
        cov = figures.get(file)
        count = None if cov is None else {(b.line, b.index): n
                                          for b, n in cov.control.items()}.get((line, index))
        if count is None:
            problems.append(f"allow-list entry {where}: no such control-path branch")
        elif count > 0:
            problems.append(f"allow-list entry {where} was taken {count} times: it is reachable "
                            f"(remove it from UNREACHABLE and the comment in the C)")
    gaps = _anchored(src, not_yet_driven, "NOT_YET_DRIVEN", problems)
    for name, cov in figures.items():
        if name in REPORTED_ONLY:
            continue
        untaken = {(b.file, b.line, b.index) for b in cov.untaken}
        for branch in cov.untaken:
            key = (branch.file, branch.line, branch.index)
            if key not in listed and key not in gaps:
                problems.append(f"not taken and not on the allow-list: {branch}")
        for file, line, index in sorted(gaps):
            if file == name and (file, line, index) not in untaken:
                problems.append(f"{file}:{line} branch {index} is driven now: remove it from "
                                "NOT_YET_DRIVEN")
    return problems


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args == ["--workload"]:
        return 1 if workload() else 0
    if args:
        print(f"Expected no arguments, but got {' '.join(args)}.", file=sys.stderr)
        return 2
    figures = measure()
    print(format_report(figures))
    problems = verdict(figures)
    print("\n".join(f"  problem: {p}" for p in problems) if problems else
          "verdict: every control-path branch taken or on the allow-list")
    return 1 if problems else 0


def _pct(part: int, whole: int) -> str:
    return f"{100.0 * part / whole:6.2f} %" if whole else "   n/a  "


def format_report(figures: Mapping[str, Coverage]) -> str:
    """One line per file and a total: lines, all branches, control-path branches; then the
    branches not taken (marked when on the allow-list)."""
    rows = [f"{'file':<28} {'lines':>18} {'branches (all)':>20} {'control-path branches':>24}"]
    totals = Coverage()
    for name, c in figures.items():
        rows.append(f"{name:<28} {_pct(c.lines_executed, c.lines)} of {c.lines:4d} "
                    f"{_pct(c.branches_taken, c.branches)} of {c.branches:4d} "
                    f"{_pct(c.control_branches_taken, c.control_branches)} of "
                    f"{c.control_branches:4d}")
        totals.lines += c.lines
        totals.lines_executed += c.lines_executed
        totals.branches += c.branches
        totals.branches_taken += c.branches_taken
        totals.control.update(c.control)
    control = _pct(totals.control_branches_taken, totals.control_branches)
    rows.append(f"{'total':<28} {_pct(totals.lines_executed, totals.lines)} of "
                f"{totals.lines:4d} {_pct(totals.branches_taken, totals.branches)} of "
                f"{totals.branches:4d} {control} of {totals.control_branches:4d}")
    listed = _anchored(c_build.source_dir(), [(e.file, e.code, e.index) for e in UNREACHABLE],
                       "allow-list", [])  # a broken anchor is the verdict's to name
    untaken = totals.untaken
    rows.append(f"control-path branches not taken: {len(untaken)}, of them on the allow-list "
                f"(unreachable): {sum((b.file, b.line, b.index) in listed for b in untaken)}")
    rows.extend(f"  not taken: {b}"
                f"{' [allow-list: unreachable]' if (b.file, b.line, b.index) in listed else ''}"
                f"{' [reported only]' if b.file in REPORTED_ONLY else ''}"
                for b in untaken)
    return "\n".join(rows)


if __name__ == "__main__":
    sys.exit(main())
