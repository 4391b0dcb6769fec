"""gcov coverage of the C firmware under the differential workload (``python -m
abs_bench.firmware.ccoverage``).

Builds the ``coverage`` variant of the host library (``--coverage``), runs the differential
workload (:func:`workload`: closed loops on the four surfaces with and without noise, every
variant, fault streams, random frame streams, the calibrations the ECU tests use) in a fresh
process, so that the counters are written when it exits, and reads ``gcov -b -c`` per source
file: lines executed and branches taken. Every figure is measured.
"""

from __future__ import annotations

import json
import random
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from abs_ecu import c_build

#: The control path: every branch here must be reached by the differential tests.
CONTROL_PATH = ("abs_app.c", "abs_core.c", "abs_supervision.c", "abs_state_machine.c",
                "abs_friction.c", "abs_controller_flc.c", "abs_controller_pid.c",
                "abs_controller_bangbang.c", "abs_lag.c", "abs_fuzzy_table.c", "abs_e2e.c")


def workload() -> int:
    """The differential drivers over the coverage build; returns the number of mismatches."""
    from abs_bench.firmware import cdiff
    from abs_ecu.app import EcuApp
    from abs_ecu.c_core import CEcuApp
    from abs_ecu.calibration import default_calibration
    from abs_ecu.codes import RxCode
    from abs_ecu.core import EcuCore
    from abs_ecu.supervision import PedalSample, WheelSpeedSample
    from abs_plant.road import SurfaceProfile
    from abs_plant.scenario import Scenario

    mismatches = 0
    variants = ("flc-vzlc", "flc-vzlc-fixed", "flc", "bang-bang", "pid")
    for variant in variants:
        surfaces = ("dry_asphalt", "wet_asphalt", "cobblestone", "snow")
        for surface in surfaces if variant == "flc-vzlc" else surfaces[::3]:
            for noise in (0.0, 1.0):
                scenario = Scenario(road=SurfaceProfile.uniform(surface),
                                    wheel_speed_noise_rad_s=0.05 * noise,
                                    vehicle_speed_noise_m_s=0.01 * noise)
                _e, _t, mismatch, _same = cdiff.closed_loop(scenario, variant, "coverage",
                                                            snapshots=False)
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
                twin.pedal(PedalSample(RxCode.OK, (k // 10) % 16, 1 if demand else 0, demand))
            v, slip = rng.randrange(0, 40_000), rng.randrange(32768)
            twin.step(WheelSpeedSample(RxCode.OK, k % 16,
                                       (v * (32768 - slip) >> 15) * 1000 // cdiff.RADIUS_MM, v))
    return mismatches


#: Configuration-time functions (init, domain checks) and helpers the control path does not
#: call (the unclamped lag step, the plain CRC): their branches are the unit tests' business.
NOT_CONTROL_PATH = re.compile(r"(_init(_q15)?|^check_domain|^controller_init|^abs_fuzzy_pi_config"
                              r"|^abs_lag_step_q15|^abs_crc8_autosar)$")


@dataclass
class Coverage:
    """gcov figures of one source file."""

    lines: int
    lines_executed: int
    branches: int
    branches_taken: int
    control_branches: int
    control_branches_taken: int
    untaken: list[str]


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
    for name in CONTROL_PATH:
        obj = build.directory / (Path(name).stem + ".o")
        out = subprocess.run(["gcov", "-b", "-c", "-j", "-t", "-o", str(obj), str(src / name)],
                             capture_output=True, text=True, check=False, cwd=build.directory)
        doc = json.loads(out.stdout)
        for record in doc["files"]:
            if Path(record["file"]).name != name:
                continue  # the inline helpers of abs_q15.h are reported with their callers
            cov = Coverage(0, 0, 0, 0, 0, 0, [])
            for line in record["lines"]:
                cov.lines += 1
                cov.lines_executed += line["count"] > 0
                control = NOT_CONTROL_PATH.search(line.get("function_name", "")) is None
                for i, branch in enumerate(line["branches"]):
                    cov.branches += 1
                    cov.branches_taken += branch["count"] > 0
                    if control:
                        cov.control_branches += 1
                        cov.control_branches_taken += branch["count"] > 0
                        if branch["count"] == 0:
                            cov.untaken.append(f"{name}:{line['line_number']} branch {i} "
                                               f"({line.get('function_name', '?')})")
            figures[name] = cov
    return figures


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if args == ["--workload"]:
        return 1 if workload() else 0
    figures = measure()
    print(format_report(figures))
    return 0


def _pct(part: int, whole: int) -> str:
    return f"{100.0 * part / whole:6.2f} %" if whole else "   n/a  "


def format_report(figures: dict[str, Coverage]) -> str:
    """One line per file and a total: lines, all branches, control-path branches."""
    rows = [f"{'file':<28} {'lines':>18} {'branches (all)':>20} {'control-path branches':>24}"]
    totals = Coverage(0, 0, 0, 0, 0, 0, [])
    for name, c in figures.items():
        rows.append(f"{name:<28} {_pct(c.lines_executed, c.lines)} of {c.lines:4d} "
                    f"{_pct(c.branches_taken, c.branches)} of {c.branches:4d} "
                    f"{_pct(c.control_branches_taken, c.control_branches)} of "
                    f"{c.control_branches:4d}")
        for field in ("lines", "lines_executed", "branches", "branches_taken",
                      "control_branches", "control_branches_taken"):
            setattr(totals, field, getattr(totals, field) + getattr(c, field))
        totals.untaken.extend(c.untaken)
    control = _pct(totals.control_branches_taken, totals.control_branches)
    rows.append(f"{'total':<28} {_pct(totals.lines_executed, totals.lines)} of "
                f"{totals.lines:4d} {_pct(totals.branches_taken, totals.branches)} of "
                f"{totals.branches:4d} {control} of {totals.control_branches:4d}")
    rows.extend(f"  not taken: {u}" for u in totals.untaken)
    return "\n".join(rows)


if __name__ == "__main__":
    sys.exit(main())
