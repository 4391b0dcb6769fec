"""``abs-bench r13``: regulation-style braking tests on the four-wheel car, in one report.

Runs the tests of :mod:`abs_bench.reports.r13` (modelled on UN R13-H Annex 6: adhesion
utilisation on all four surfaces, full sudden application at 40 and 120 km/h on high and low
adhesion, μ-jumps both ways, μ-split at 50 km/h) in-process, each with three ECUs on the same
car: the four-wheel ECU, the four-wheel ECU handed the true speed, and the quarter car's ECU
once per wheel handed the true speed (``--ecus`` runs fewer); every test with the car unladen
and laden (``--load`` runs one). ``--ecu-cmd 'CMD …'`` adds another ECU (as ``abs-bench run
--ecu-cmd`` takes it; the native C ECU, ``ecu/c/native/``, is the example): each run starts CMD
afresh as a process in lockstep with the plant over the bus (``--bus``, default auto: vcan0,
else the whole command inside the sandbox), judged by the same judges, its run folders under
``--out``/``ecu-cmd/``; ``--ecus`` then runs none of the bench's ECUs unless it names them.
``--core c`` runs the four-wheel ECU on the C firmware in-process (SIL, as ``abs-bench run
--core c``; the two ECUs handed the truth stay on the Python core: the truth is handed to the
Python estimator's interface). ``--core pil`` runs the four-wheel ECU as the Cortex-M4 image
live under QEMU on the bus the same way (``abs-pil-ecu --vehicle four-wheel``, as ``abs-bench
run --core pil`` starts it: the lockstep watchdog the bench gives its own ECU, the image's
longer waits, :mod:`abs_bench.runs.live_pil`), its run folders under ``--out``/``pil/``.
Also the stopping distances from 30 m/s on the four surfaces against the μ_peak bound.
Writes ``r13.md`` (one row per test, pass/fail with the figures, where each bar comes from),
``r13.json`` and a figure per test, load state and ECU
(wheel speeds against the reference and the true speed, slips and torques per wheel, yaw and
steering) into ``--out``.

Exit status: 0 when the judged ECU (the four-wheel ECU; with ``--ecu-cmd``, CMD's; with
``--core pil``, the image's; with ``--core c``, the four-wheel ECU on the C firmware) passes
every test, 1 when it fails one (the report says which and why), 2 for bad input.
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tqdm import tqdm

from abs_bench.errors import BenchError
from abs_bench.logs.buslog import read_log
from abs_bench.reports import r13, r13_adhesion
from abs_bench.reports.four_wheel import complete_four_wheel_summary, road_peak_friction
from abs_bench.reports.four_wheel_plots import write_four_wheel_figure
from abs_bench.reports.hydraulics import CYCLE_BAND_HZ, GRADIENT_BAND_BAR_S, hydraulic_rows
from abs_bench.reports.hydraulics import HEADERS as HYDRAULIC_HEADERS
from abs_bench.reports.r13_adhesion import AXLES, AxleAdhesion, measure_axle
from abs_bench.reports.results import fmt, markdown_table, md_cell, write_json
from abs_bench.runs import ecu_under_test
from abs_bench.runs.buses import BusSpec
from abs_bench.runs.controllers import (
    DEFAULT_CORE,
    PIL_CORE,
    controller_names,
    ecu_spec,
    make_ecu_app,
    tick_us_of,
)
from abs_bench.runs.ecu_status import EcuStatusWatch
from abs_bench.runs.inprocess import run_inprocess
from abs_bench.runs.live_pil import run_live_over_bus
from abs_bench.runs.oracles import QuarterCarEcus, four_wheel_ecu_with_true_speed
from abs_bench.runs.orchestrate import run_over_bus
from abs_bench.runs.run_dir import clear_artefacts
from abs_dbc import Frame
from abs_dbc.vehicles import vehicle as vehicle_description
from abs_ecu.app import EcuApp
from abs_ecu.channel_sets import HYDRAULIC
from abs_ecu.core import EcuCore
from abs_ecu.valve_calibration import default_valve_calibration
from abs_ecu.valve_control import ValveControl
from abs_plant.four_wheel_load import LOAD_STATES, with_load_state
from abs_plant.four_wheel_params import VehicleParams
from abs_plant.four_wheel_scenario import FourWheelScenario
from abs_plant.output_paths import writable_directory, write_text_replacing
from abs_plant.tyre import SURFACES

#: The car's options (:data:`abs_bench.reports.r13.CAR_OPTIONS`) the k of Appendix 2 is
#: measured without: a stop on a constant torque per wheel, ABS
#: disconnected, measures the tyre on the road, whatever brake applies that torque.
NOT_FOR_ADHESION = ("actuator",)

#: The C firmware's core (``--core c``).
C_CORE = "c"
#: The column of the ECU that ``--ecu-cmd`` names.
ECU_CMD_LABEL = "ECU of --ecu-cmd"
#: The column of the four-wheel ECU on the live image (``--core pil``).
LIVE_LABEL = "four-wheel ECU on the live image"
#: The ECUs that run as a process on the bus, one run after the other.
_ON_BUS = (ECU_CMD_LABEL, LIVE_LABEL)
_FILE_TAGS = {r13.ECU_FOUR_WHEEL: "four_wheel", r13.ECU_FOUR_WHEEL_TRUE: "four_wheel_true",
              r13.ECU_QUARTER_TRUE: "quarter_true", ECU_CMD_LABEL: "ecu_cmd", LIVE_LABEL: "pil"}
#: The bench's own ECUs, by their --ecus names.
_BENCH_TAGS = tuple(_FILE_TAGS[e] for e in r13.ECUS)


def _ecu(label: str, controller: str, tick_s: float, actuator: str = "torque",
         core: str = DEFAULT_CORE) -> Any:
    """The ECU factory for ``label`` (the in-process runner builds it from the plant); on the
    hydraulic car (``actuator``) each runs a valve control, as the four-wheel ECU's
    (:func:`abs_ecu.channel_sets.make_app`); ``core`` c runs the four-wheel ECU on the C
    firmware."""
    tick_us = tick_us_of(tick_s)
    if label == r13.ECU_FOUR_WHEEL and core == C_CORE:
        return make_ecu_app(controller, tick_s, C_CORE, vehicle="four-wheel", actuator=actuator)

    def valves() -> ValveControl | None:
        return (ValveControl(default_valve_calibration(), tick_us) if actuator == HYDRAULIC
                else None)

    if label == r13.ECU_FOUR_WHEEL:
        return EcuApp(EcuCore(tick_us=tick_us, controller=controller, vehicle="four-wheel"),
                      valves=valves())
    if label == r13.ECU_FOUR_WHEEL_TRUE:
        return lambda plant: four_wheel_ecu_with_true_speed(plant, tick_us, valves(),
                                                            controller=controller)
    return lambda plant: QuarterCarEcus(plant, tick_us, controller, valves=valves())


@dataclass(frozen=True)
class Job:
    """One run of the suite: a test (or a stopping distance) with one ECU, one load state."""

    kind: str  # "test" or "distance"
    key: str
    load_state: str
    ecu: str
    controller: str
    figures_dir: str  # "" for no figure
    #: The k measured per Appendix 2 of the surfaces: (surface, k_f, k_r).
    adhesion: tuple[tuple[str, float, float], ...] = ()
    #: The car's options (``--tyre``, ``--body``, ``--accelerometer``).
    car: r13.CarOptions = ()
    #: The ECU of ``--ecu-cmd`` (ecu is :data:`ECU_CMD_LABEL`) or the live image (ecu is
    #: :data:`LIVE_LABEL`, no command): its command, the bus and the folder its runs go into.
    ecu_cmd: str | None = None
    bus: BusSpec | None = None
    runs_dir: str = ""
    #: The core of the bench's four-wheel ECU in-process: python or c.
    core: str = DEFAULT_CORE


def measure_job(job: tuple[str, str, str, r13.CarOptions]) -> AxleAdhesion:
    """(load state, surface, axle, car options) → that axle's k on that surface, ABS
    disconnected."""
    load, surface, axle, car = job
    return measure_axle(with_load_state(VehicleParams(), load), surface, axle,
                        tuple(item for item in car if item[0] not in NOT_FOR_ADHESION))


def measured_surfaces(keys: list[str]) -> list[str]:
    """The surfaces whose k the chosen tests' judges need, in :data:`SURFACES` order."""
    needed = {s.name for t in r13.tests() if t.key in keys
              and t.judge in (r13.judge_adhesion, r13.judge_split)
              for road in (t.scenario.road_left, t.scenario.road_right) for _, s in road.segments}
    return [name for name in SURFACES if name in needed]


def _runs_dir(job: Job, part: str) -> Path:
    """Where CMD's stop ``part`` of ``job`` goes: ``runs_dir/<test>_<load>[_<part>]``."""
    return Path(job.runs_dir) / "_".join(filter(None, (job.key, job.load_state, part)))


def _run(job: Job, scenario: FourWheelScenario, part: str,
         listener: Callable[[float, Frame, str], None] | None = None) -> Any:
    """One stop of ``job``: in-process with the bench's ECU (``listener`` sees its frames), or
    over the bus with CMD's or the live image (into :func:`_runs_dir`; its frames are in its
    ``bus.log``, the image's measurements in its ``pil.json``)."""
    if job.ecu not in _ON_BUS:
        return run_inprocess(scenario, _ecu(job.ecu, job.controller, scenario.control_tick_s,
                                            scenario.actuator, job.core), listener=listener)
    assert job.bus is not None
    out = _runs_dir(job, part)
    out.mkdir(parents=True, exist_ok=True)
    if job.ecu == LIVE_LABEL:
        live = ecu_spec(job.controller, PIL_CORE, vehicle="four-wheel",
                        actuator=scenario.actuator)
        assert live is not None
        outcome, _measured = run_live_over_bus(scenario, live, job.bus, out, out / "bus.log",
                                               mode="lockstep")
        return outcome
    assert job.ecu_cmd is not None
    return run_over_bus(scenario, ecu_under_test.command_ecu_spec(job.ecu_cmd), job.bus, out,
                        out / "bus.log", mode="lockstep")


def run_job(job: Job) -> dict[str, Any]:
    """One run → its completed summary and verdict (and its figure's name)."""
    if job.kind == "test":
        test = next(t for t in r13.tests(job.load_state, job.car) if t.key == job.key)
        scenario: FourWheelScenario = test.scenario
    else:
        scenario = r13.distance_scenarios(job.load_state, job.car)[job.key]
    start = time.perf_counter()
    if job.kind == "test" and test.passage_km_h is not None:
        high_run = _run(job, r13.high_surface_run(test), "high")
        scenario = r13.place_jump(test, high_run.trace)
    watch = (EcuStatusWatch(scenario.control_tick_s, vehicle_description("four-wheel"))
             if job.kind == "test" and test.watches_ecu else None)

    def listen(_t_s: float, frame: Frame, _sender: str) -> None:
        assert watch is not None
        watch.feed(frame)

    result = _run(job, scenario, "", None if watch is None else listen)
    if watch is not None and job.ecu in _ON_BUS:
        watch.feed_all(frame for _t_s, frame in read_log(_runs_dir(job, "") / "bus.log"))
    summary = complete_four_wheel_summary(result.summary, result.trace, scenario)
    if watch is not None:
        summary.update(watch.summary())
    if job.adhesion:
        summary[r13.MEASURED_K] = {name: {"k_f": k_f, "k_r": k_r}
                                   for name, k_f, k_r in job.adhesion}
    record: dict[str, Any] = {"summary": summary, "wall_s": time.perf_counter() - start}
    if job.core != DEFAULT_CORE and job.ecu == r13.ECU_FOUR_WHEEL:
        record["core"] = job.core
    if job.kind == "test":
        verdict = test.judge(summary, result.trace, scenario)
        record["passed"] = verdict.passed
        record["figures"] = verdict.figures
    if job.figures_dir:
        path = Path(job.figures_dir) / _figure_name(job.key, job.load_state, job.ecu)
        write_four_wheel_figure(result.trace, path, f"{job.key}, {job.load_state}: {job.ecu}",
                                scenario.params.wheel_radius_m)
        record["figure"] = path.name
    return record


def build_report(results: dict[str, dict[str, dict[str, Any]]], controller: str,
                 ecus: list[str], ecu_cmd: str | None = None,
                 car: r13.CarOptions = (), core: str = DEFAULT_CORE) -> str:
    """``r13.md``: one row per test (``ecu_cmd``: the command of the ECU of ``--ecu-cmd``)."""
    lines = ["# Regulation-style braking tests on the four-wheel car (`abs-bench r13`)\n"]
    add = lines.append
    doc = (r13.__doc__ or "").split("\n\n", 1)[1]
    add("Produced by `abs-bench r13` (in-process, 1 ms tick, every per-wheel controller "
        f"`{controller}`). " + doc.replace("\n", " ") + "\n")
    if core == C_CORE:
        add(f"{r13.ECU_FOUR_WHEEL}: the C firmware in-process (SIL, `--core c`); the ECUs "
            "handed the truth run on the Python core.\n")
    if ecu_cmd is not None:
        add(f"{ECU_CMD_LABEL}: `{ecu_cmd}`, each run a process in lockstep with the plant over "
            "the bus, judged as the bench's ECUs are.\n")
    if LIVE_LABEL in ecus:
        add(f"{LIVE_LABEL}: the Cortex-M4 image under QEMU (`abs-pil-ecu --vehicle four-wheel "
            f"--controller {controller}`, `--core pil`), each run in lockstep with the plant "
            "over the bus, judged as the bench's ECUs are.\n")
    if car:
        add("The car: " + ", ".join(f"`--{name} {value}`" for name, value in car) + " (the "
            "k of Appendix 2 measured on the car's tyres and road without "
            + ", ".join(f"`--{name}`" for name in NOT_FOR_ADHESION) + ").\n")
    add("## The car's load states\n")
    add(load_state_table() + "\n")
    if any("adhesion" in by_key for by_key in results.values()):
        add("## k measured as Appendix 2 writes it, beside the tyre law's μ_peak\n")
        add((r13_adhesion.__doc__ or "").split("\n\n", 1)[1].replace("\n", " ") + "\n")
        add(adhesion_table(results) + "\n")
    for load in results:
        by_key = results[load]
        keys = [t.key for t in r13.tests(load)]
        add(f"## Results, {load}\n")
        rows = []
        for test in r13.tests(load):
            cells = [test.title, test.clause]
            for label in ecus:
                record = by_key[test.key][label]
                cells.append(f"**{'PASS' if record['passed'] else 'FAIL'}**: "
                             f"{record['figures']}")
            rows.append(cells)
        add(markdown_table(["test", "bar and its source", *ecus], rows,
                           "ll" + "l" * len(ecus)) + "\n")
        if r13.ECU_FOUR_WHEEL in ecus:
            passed = sum(1 for k in keys if by_key[k][r13.ECU_FOUR_WHEEL]["passed"])
            add(f"The four-wheel ECU passes **{passed} of {len(keys)}** tests {load}.\n")
            add(f"### Reference speed, {load}: the four-wheel ECU's estimate against the "
                "truth\n")
            add("Over each stop, from the brake's application while the car is faster than "
                "1.11 m/s, at every AbsStatus4W the ECU published (10 ms).\n")
            ref_rows = []
            for key in keys:
                s = by_key[key][r13.ECU_FOUR_WHEEL]["summary"]
                ref_rows.append([key, fmt(s.get("ref_speed_error_max_m_s"), 3),
                                 fmt(s.get("ref_speed_error_rms_m_s"), 3),
                                 fmt(s.get("ref_speed_error_mean_m_s"), 3),
                                 str(s.get("ref_speed_error_samples"))])
            add(markdown_table(["test", "max |error| m/s", "RMS m/s", "mean m/s", "samples"],
                               ref_rows) + "\n")
        if "distance" in by_key:
            add(f"### Stopping distance from 30 m/s against the μ_peak bound, {load}\n")
            add("The bound is a point mass at the surface's peak friction with this car's "
                "mass and drag, from the speed at the brake's application to 1.11 m/s "
                "(`abs_bench.reports.four_wheel`); the aim is within 5 % of it.\n")
            dist_rows = []
            for name, by_ecu in by_key["distance"].items():
                bound = by_ecu[ecus[0]]["summary"].get("distance_bound_m")
                cells = [name, fmt(bound, 2)]
                for label in ecus:
                    s = by_ecu[label]["summary"]
                    ratio = s.get("distance_over_bound")
                    mark = "" if ratio is None else (" ✓" if ratio <= 1.05 else " ✗")
                    cells.append(f"{fmt(s.get('stopping_distance_m'), 2)} ({fmt(ratio, 3)})"
                                 f"{mark}")
                dist_rows.append(cells)
            add(markdown_table(["surface", "bound m", *(f"{e}: m (/bound)" for e in ecus)],
                               dist_rows) + "\n")
            for label in ecus:
                table = hydraulic_distance_table(by_key["distance"], label)
                if table is not None:
                    add(f"#### {label}: the hydraulic modulator in those stops, {load}\n")
                    add(table + "\n")
    add("## Figures\n")
    for load in results:
        for test in r13.tests(load):
            for label in ecus:
                figure = results[load][test.key][label].get("figure")
                if figure:
                    add(f"- {test.key}, {load}, {label}: ![{test.key} {load} {label}]({figure})")
    add("")
    return "\n".join(lines)


def hydraulic_distance_table(distance: dict[str, dict[str, Any]], label: str) -> str | None:
    """The figures a braking engineer reads of ``label``'s stops from 30 m/s (build and dump
    gradients, ABS cycles, switchings, pump duty, pedal volume), as the plant measured them
    (:mod:`abs_bench.reports.hydraulics`), beside the literature's bands; None when the car
    had no hydraulic modulator."""
    rows = hydraulic_rows({name: by_ecu[label]["summary"] for name, by_ecu in distance.items()
                           if label in by_ecu})
    if not rows:
        return None
    lo, hi = GRADIENT_BAND_BAR_S
    flo, fhi = CYCLE_BAND_HZ
    return (f"Mean gradients between pressure turning points (F = FL, R = RL); the literature: "
            f"{lo:.0f}–{hi:.0f} bar/s, ABS cycles {flo:g}–{fhi:g} Hz.\n\n"
            + markdown_table([md_cell(h) for h in HYDRAULIC_HEADERS],
                             [[md_cell(c) for c in row] for row in rows]))


def adhesion_table(results: dict[str, dict[str, dict[str, Any]]]) -> str:
    """Per load state and surface: k_f, k_r (each from its tests' t_m), μ_peak, k/μ_peak."""
    rows = []
    for load, by_key in results.items():
        for name, entry in by_key.get("adhesion", {}).items():
            mu = entry["mu_peak"]
            cells = [load, name]
            for axle in AXLES:
                tests = entry[f"{axle}_tests"]
                cells.append(f"{entry[f'k_{axle[0]}']:.3f} (t_m {tests['t_m_s']:.3f} s of "
                             f"{tests['averaged']}; {len(tests['tests'])} tests)")
            cells += [f"{mu:.3f}", f"{entry['k_f'] / mu:.3f}", f"{entry['k_r'] / mu:.3f}"]
            rows.append(cells)
    return markdown_table(["load state", "surface", "k_f (App. 2)", "k_r (App. 2)", "μ_peak",
                           "k_f/μ_peak", "k_r/μ_peak"], rows)


def load_state_table() -> str:
    """The figures each load state sets (:mod:`abs_plant.four_wheel_load`)."""
    rows = []
    for load in LOAD_STATES:
        p = with_load_state(VehicleParams(), load)
        front = 2.0 * p.static_front_wheel_load_n / (p.mass_kg * p.gravity_m_s2)
        rows.append([load, f"{p.mass_kg:.0f}", f"{p.cog_to_front_axle_m:.3f}",
                     f"{p.cog_to_rear_axle_m:.3f}", f"{p.cog_height_m:.3f}",
                     f"{p.yaw_inertia_kg_m2:.0f}", f"{100.0 * front:.1f}"])
    return markdown_table(["load state", "mass kg", "l_f m", "l_r m", "h m", "I_z kg·m²",
                           "front axle static share %"], rows)


def _do_r13(args: argparse.Namespace) -> int:
    if args.controller not in controller_names() or args.controller == "none":
        raise BenchError(f"Expected --controller among "
                         f"{', '.join(n for n in controller_names() if n != 'none')}, but got "
                         f"{args.controller!r}.")
    most = 8 * (os.cpu_count() or 1)  # processes a CPU: more only contend for it
    if not 1 <= args.jobs <= most:
        raise BenchError(f"Expected --jobs within [1, {most}], but got {args.jobs}.")
    keys = [t.key for t in r13.tests()]
    chosen = keys if args.tests is None else [k.strip() for k in args.tests.split(",")]
    unknown = sorted(set(chosen) - set(keys))
    if unknown:
        raise BenchError(f"Expected --tests among {', '.join(keys)}, but got {unknown}.")
    loads = _choice_list(args.load, LOAD_STATES, "--load")
    live = args.core == PIL_CORE
    if args.core == C_CORE and args.ecu_cmd is not None:
        raise BenchError("Expected --core c or --ecu-cmd, not both (--core c runs the bench's "
                         "four-wheel ECU in-process, --ecu-cmd names the ECU to judge).")
    if live:
        if args.ecu_cmd is not None:
            raise BenchError("Expected --core pil or --ecu-cmd, not both (each names the ECU "
                             "run over the bus).")
        ecu_spec(args.controller, PIL_CORE, vehicle="four-wheel",
                 actuator=args.actuator)  # what the image refuses is one line, now
    on_bus = LIVE_LABEL if live else ECU_CMD_LABEL if args.ecu_cmd is not None else None
    if args.ecu == ecu_under_test.EXTERNAL:
        raise BenchError("Expected --ecu-cmd, not --ecu external, with r13 (every test starts "
                         "the ECU afresh).")
    if args.bus is not None and on_bus is None:
        raise BenchError(f"Expected --bus only with --ecu-cmd or --core pil (the bench's ECUs "
                         f"run in-process), but got --bus {args.bus}.")
    if args.ecu_cmd is not None:
        ecu_under_test.command_ecu_spec(args.ecu_cmd)  # a bad CMD is one line, now
    tags = ([] if args.ecus is None and on_bus is not None else
            _choice_list(",".join(_BENCH_TAGS) if args.ecus is None else args.ecus,
                         _BENCH_TAGS, "--ecus"))
    judged = r13.ECU_FOUR_WHEEL if on_bus is None else on_bus
    if on_bus is None and _FILE_TAGS[r13.ECU_FOUR_WHEEL] not in tags:
        raise BenchError(f"Expected --ecus to include {_FILE_TAGS[r13.ECU_FOUR_WHEEL]} (the ECU "
                         f"the exit status judges), but got {args.ecus!r}.")
    ecus = [e for e in r13.ECUS if _FILE_TAGS[e] in tags]
    bus = None
    if on_bus is not None:
        ecus.insert(0, on_bus)
        on = ecu_under_test.process_bus(args, live, _say)
        if isinstance(on, int):
            return on  # the exit status of the command re-run inside the sandbox
        bus = on
    out = writable_directory(args.out)
    # Whatever an earlier r13 wrote here goes first: a run of some tests, or without figures,
    # must not stand beside an older run's report and figures.
    clear_artefacts(out, ["r13.json", "r13.md", *(_figure_name(k, load, e) for k in keys
                                                  for load in LOAD_STATES for e in _FILE_TAGS)])
    plots = "" if args.no_plots else str(out)
    results: dict[str, dict[str, dict[str, Any]]] = {load: {} for load in loads}
    surfaces = measured_surfaces(chosen)
    car = r13.car_from_args(args)
    measures = [(load, name, axle, car) for load in loads for name in surfaces
                for axle in AXLES]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        measured = list(tqdm(pool.map(measure_job, measures), total=len(measures),
                             desc="r13 k (App. 2)", unit="axle", file=sys.stderr, delay=1.0,
                             disable=None))
    peak_of = r13.distance_scenarios(LOAD_STATES[0], car)["dry_asphalt"]
    for (load, name, _axle, _car), axle in zip(measures, measured, strict=True):
        entry = results[load].setdefault("adhesion", {}).setdefault(
            name, {"mu_peak": road_peak_friction(peak_of, name)})
        entry[f"k_{axle.axle[0]}"] = axle.k
        entry[f"{axle.axle}_tests"] = {"t_m_s": axle.t_m_s, "averaged": axle.averaged,
                                       "z_m": axle.z_m, "tests": [
                                           {"torque_nm": t.torque_nm, "t_s": t.t_s,
                                            "locked": t.locked} for t in axle.tests]}
    adhesion = {load: tuple((name, float(v["k_f"]), float(v["k_r"]))
                            for name, v in results[load].get("adhesion", {}).items())
                for load in loads}
    foreign = {"ecu_cmd": args.ecu_cmd, "bus": bus,
               "runs_dir": str(out / ("pil" if live else "ecu-cmd"))}
    core = C_CORE if args.core == C_CORE else DEFAULT_CORE
    jobs = [Job("test", k, load, e, args.controller, plots, adhesion[load], car,
                **(foreign if e in _ON_BUS else {"core": core}))
            for load in loads for k in chosen for e in ecus]
    if args.tests is None:
        jobs += [Job("distance", name, load, e, args.controller, "", (), car,
                     **(foreign if e in _ON_BUS else {"core": core}))
                 for load in loads for name in r13.distance_scenarios() for e in ecus]
    # CMD's (or the image's) runs one after the other here (one bus), the bench's in the pool.
    on_bus_jobs = [job for job in jobs if job.ecu in _ON_BUS]
    in_pool = [job for job in jobs if job.ecu not in _ON_BUS]
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        pooled = zip(in_pool, pool.map(run_job, in_pool), strict=True)
        done = itertools.chain(((job, run_job(job)) for job in on_bus_jobs), pooled)
        for job, record in tqdm(done, total=len(jobs), desc="r13", unit="run", file=sys.stderr,
                                delay=1.0, disable=None):
            by_key = results[job.load_state]
            if job.kind == "distance":
                by_key.setdefault("distance", {}).setdefault(job.key, {})[job.ecu] = record
            else:
                by_key.setdefault(job.key, {})[job.ecu] = record
    write_json(results, out / "r13.json")
    failed = [(load, k) for load in loads for k in chosen
              if not results[load][k][judged]["passed"]]
    if args.tests is None:
        write_text_replacing(out / "r13.md",
                             build_report(results, args.controller, ecus, args.ecu_cmd, car,
                                          core))
    if surfaces:
        print(adhesion_table(results))
    for load in loads:
        for key in chosen:
            line = "  ".join(f"{label}: {'PASS' if results[load][key][label]['passed'] else 'FAIL'}"
                             for label in ecus)
            print(f"{key + ', ' + load:30s} {line}")
            print(f"{'':30s} {results[load][key][judged]['figures']}")
    print(f"report, figures and JSON in {out.absolute()}")
    return 1 if failed else 0


def _say(line: str) -> None:
    print(f"abs-bench r13: {line}", file=sys.stderr)


def _choice_list(text: str, allowed: tuple[str, ...], option: str) -> list[str]:
    """A comma-separated subset of ``allowed``, in ``allowed``'s order."""
    given = [part.strip() for part in text.split(",")]
    unknown = [part for part in given if part not in allowed]
    if unknown or not given:
        raise BenchError(f"Expected {option} as a comma-separated list among "
                         f"{', '.join(allowed)}, but got {text!r}.")
    return [name for name in allowed if name in given]


def _figure_name(key: str, load_state: str, label: str) -> str:
    return f"{key}_{load_state}_{_FILE_TAGS[label]}.png"


def add_subparser(subparsers: Any, help_line: str) -> None:
    """Register ``r13`` on the ``abs-bench`` parser."""
    parser = subparsers.add_parser(
        "r13",
        description=__doc__.split("\n\n", 1)[0] if __doc__ else None,
        help=help_line,
    )
    parser.add_argument("--out", default="bench-out/r13", metavar="DIR",
                        help="output directory (default: bench-out/r13)")
    parser.add_argument("--controller", default="flc-vzlc", metavar="NAME",
                        help="every wheel's controller (default flc-vzlc)")
    parser.add_argument("--tests", metavar="KEYS",
                        help="comma-separated test keys (default: all, and the distances)")
    parser.add_argument("--jobs", type=int, default=1, metavar="N",
                        help="runs in parallel processes (default 1)")
    parser.add_argument("--load", default=",".join(LOAD_STATES), metavar="STATES",
                        help="the car's load states, comma-separated (default: "
                             f"{','.join(LOAD_STATES)})")
    parser.add_argument("--ecus", metavar="NAMES",
                        help="the bench's ECUs to run, comma-separated, among "
                             f"{', '.join(_BENCH_TAGS)} (default: all, none with --ecu-cmd; "
                             "four_wheel must be among them without --ecu-cmd)")
    parser.add_argument("--no-plots", action="store_true", help="skip the figures")
    r13.add_car_arguments(parser)
    ecu_under_test.add_ecu_arguments(parser)
    parser.add_argument("--core", choices=(DEFAULT_CORE, C_CORE, PIL_CORE), default=DEFAULT_CORE,
                        help="python (default): every bench ECU in-process on the Python "
                             "firmware; c: the four-wheel ECU on the C firmware in-process "
                             "(SIL; the ECUs handed the truth stay on Python); pil: also the "
                             "four-wheel ECU as the Cortex-M4 image live under QEMU on the bus "
                             "(as run --core pil starts it), judged by the exit status (the "
                             "bench's other ECUs run in-process on the Python core)")
    parser.add_argument("--bus", metavar="BUS",
                        help="with --ecu-cmd: auto (default: vcan0, else the sandbox) or "
                             "<interface>:<channel>")
    parser.add_argument("--sandbox-timeout", type=float, default=7200.0, metavar="S",
                        help="with --ecu-cmd in the sandbox: stop it after S seconds")
    parser.set_defaults(func=_do_r13)
