"""The figures a braking engineer reads off a hydraulic modulator, measured on ours alone.

``python -m abs_plant.hydraulics_figures [--master-bar P] [--cycle-hz F] [--cycles N]``
drives :class:`~abs_plant.hydraulics.HydraulicModulator` with a scripted valve sequence and
prints what it measured (nothing printed here is written into the code):

1. **Build from atmospheric**: inlets open, outlets closed, the pedal held at the master
   pressure P; the mean gradient from 10 % to 90 % of P, and the steepest one.
2. **Dump**: from P, inlets closed and outlets open, pump running; the mean gradient from
   90 % to 10 % of P.
3. **ABS cycling**: N cycles at F Hz of a production-like pattern per wheel (dump for 6 % of
   the period, hold for 24 %, then a pulsed re-apply for the rest: the inlet opened for 40 % of
   each tick, the inlet PWM of production units), pump running. Measured: the mean pressure
   gradients while dumping and re-applying,
   the volume the pump returned to the master cylinder (the pedal feedback volume, and the
   pedal travel it pushes back at the pedal ratio), the pump's delivery duty (mean delivery
   over its full-speed delivery) and the valve switchings.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from abs_plant.errors import PlantError
from abs_plant.hydraulics import (
    MASTER_OUT,
    PUMPED,
    HydraulicModulator,
    pedal_force_for_pressure_n,
)
from abs_plant.hydraulics_params import BAR_PA, CHANNELS, CM3_M3, HydraulicParams

SUBSTEP_S = 1e-4
SUBSTEPS = 10
TICK_S = SUBSTEP_S * SUBSTEPS


def gradient_bar_s(t_s: NDArray[np.float64], pressure_bar: NDArray[np.float64],
                   from_bar: float, to_bar: float) -> float:
    """Mean gradient between the first crossings of ``from_bar`` and then ``to_bar`` [bar/s].

    Raises
    ------
    PlantError
        The pressure never crosses one of the two levels.
    """
    rising = to_bar > from_bar

    def first_crossing(level: float, start: int) -> int:
        reached = pressure_bar[start:] >= level if rising else pressure_bar[start:] <= level
        if not reached.any():
            raise PlantError(f"Expected the pressure to cross {level} bar, but it stayed within "
                             f"[{pressure_bar.min():.3f}, {pressure_bar.max():.3f}] bar")
        return start + int(np.argmax(reached))

    i = first_crossing(from_bar, 0)
    j = first_crossing(to_bar, i)
    return float((pressure_bar[j] - pressure_bar[i]) / (t_s[j] - t_s[i]))


@dataclass(frozen=True)
class Figures:
    """What :func:`measure` found (per channel: FL, FR, RL, RR)."""

    master_bar: float
    build_bar_s: tuple[float, ...]
    build_peak_bar_s: tuple[float, ...]
    dump_bar_s: tuple[float, ...]
    cycle_hz: float
    cycles: int
    cycle_dump_bar_s: tuple[float, ...]
    cycle_apply_bar_s: tuple[float, ...]
    pumped_cm3: float
    pedal_pushback_cm3: float
    pedal_pushback_mm: float
    pump_delivery_duty: float
    valve_switchings: int
    cycle_pressure_min_bar: tuple[float, ...]
    cycle_pressure_max_bar: tuple[float, ...]


def _run(modulator: HydraulicModulator, ticks: int, force_n: float,
         inlet_on_s: Sequence[float], outlet_on_s: Sequence[float], pump: bool
         ) -> tuple[list[float], list[list[float]]]:
    times, pressures = [], []
    for _ in range(ticks):
        for j in range(SUBSTEPS):
            modulator.substep(force_n, [j * SUBSTEP_S < on - 1e-12 for on in inlet_on_s],
                              [j * SUBSTEP_S < on - 1e-12 for on in outlet_on_s], pump)
            times.append(modulator.t_s)
            pressures.append([p / BAR_PA for p in modulator.caliper_pressures_pa()])
    return times, pressures


def measure(params: HydraulicParams, master_bar: float = 100.0, cycle_hz: float = 8.0,
            cycles: int = 8) -> Figures:
    """Run the scripted sequence of the module docstring and measure its figures."""
    force = pedal_force_for_pressure_n(master_bar * BAR_PA, params)
    m = HydraulicModulator(params, SUBSTEP_S)
    closed, opened = [TICK_S] * 4, [0.0] * 4
    t, p = _run(m, 200, force, opened, opened, False)
    ta, pa = np.array(t), np.array(p)
    build = tuple(gradient_bar_s(ta, pa[:, i], 0.1 * master_bar, 0.9 * master_bar)
                  for i in range(4))
    peak = tuple(float(np.max(np.diff(pa[:, i])) / SUBSTEP_S) for i in range(4))
    t, p = _run(m, 200, force, closed, closed, True)
    ta, pa = np.array(t), np.array(p)
    dump = tuple(-gradient_bar_s(ta, pa[:, i], 0.9 * master_bar, 0.1 * master_bar)
                 for i in range(4))
    # Refill and empty the accumulators before cycling, so the cycle starts as an ABS stop does.
    _run(m, 300, force, closed, opened, True)
    _run(m, 200, force, opened, opened, True)
    period_ticks = round(1.0 / cycle_hz / TICK_S)
    dump_ticks = max(1, round(0.06 * period_ticks))
    hold_ticks = max(1, round(0.24 * period_ticks))
    pulse_on_s = 0.4 * TICK_S  # re-apply: inlet open 40 % of each tick
    pumped0, master0 = m.volumes[PUMPED], m.volumes[MASTER_OUT]
    phases: list[tuple[str, int, list[float], list[float]]] = []
    for _ in range(cycles):
        phases.append(("dump", dump_ticks, closed, [TICK_S] * 4))
        phases.append(("hold", hold_ticks, closed, opened))
        apply_on = [TICK_S - pulse_on_s] * 4  # energised (closed) for the rest of the tick
        phases.append(("apply", period_ticks - dump_ticks - hold_ticks, apply_on, opened))
    rates: dict[str, list[list[float]]] = {"dump": [[] for _ in range(4)],
                                           "apply": [[] for _ in range(4)]}
    all_p: list[list[float]] = []
    pumped_flow: list[float] = []
    switchings = 0
    last_open = m.inlet_open + m.outlet_open
    master_min = m.volumes[MASTER_OUT]
    for name, ticks, inlet_on, outlet_on in phases:
        start_p = m.caliper_pressures_pa()
        start_t = m.t_s
        for _ in range(ticks):
            before = m.volumes[PUMPED]
            _, p = _run(m, 1, force, inlet_on, outlet_on, True)
            all_p.extend(p)
            pumped_flow.append((m.volumes[PUMPED] - before) / TICK_S)
            now_open = m.inlet_open + m.outlet_open
            switchings += sum(1 for a, b in zip(last_open, now_open, strict=True)
                              if (a > 0.5) != (b > 0.5))
            last_open = now_open
            master_min = min(master_min, m.volumes[MASTER_OUT])
        if name in rates:
            end_p = m.caliper_pressures_pa()
            for i in range(4):
                rates[name][i].append((end_p[i] - start_p[i]) / BAR_PA / (m.t_s - start_t))
    cycle_p = np.array(all_p)
    pumped = m.volumes[PUMPED] - pumped0
    pushback = master0 - master_min
    return Figures(
        master_bar=master_bar, build_bar_s=build, build_peak_bar_s=peak, dump_bar_s=dump,
        cycle_hz=1.0 / (period_ticks * TICK_S), cycles=cycles,
        cycle_dump_bar_s=tuple(-float(np.mean(r)) for r in rates["dump"]),
        cycle_apply_bar_s=tuple(float(np.mean(r)) for r in rates["apply"]),
        pumped_cm3=pumped / CM3_M3, pedal_pushback_cm3=pushback / CM3_M3,
        pedal_pushback_mm=pushback / params.master_bore_area_m2 * params.pedal_ratio * 1e3,
        pump_delivery_duty=float(np.mean(pumped_flow)) / (2.0 * params.pump_flow_m3_s),
        valve_switchings=switchings,
        cycle_pressure_min_bar=tuple(float(v) for v in cycle_p.min(axis=0)),
        cycle_pressure_max_bar=tuple(float(v) for v in cycle_p.max(axis=0)),
    )


def format_figures(f: Figures) -> str:
    """The figures as a Markdown table, one column per channel."""
    def row(label: str, values: Sequence[float], fmt: str = "{:.0f}") -> str:
        return f"| {label} | " + " | ".join(fmt.format(v) for v in values) + " |"

    lines = [
        f"Hydraulic modulator alone, master pressure {f.master_bar:g} bar, sub-step "
        f"{SUBSTEP_S * 1e3:g} ms",
        "",
        "| figure | " + " | ".join(CHANNELS) + " |",
        "|---|" + "---|" * 4,
        row("build from atmospheric, 10→90 % [bar/s]", f.build_bar_s),
        row("build, steepest [bar/s]", f.build_peak_bar_s),
        row("dump 90→10 %, pump on [bar/s]", f.dump_bar_s),
        row(f"ABS cycling at {f.cycle_hz:.2f} Hz: mean dump gradient [bar/s]",
            f.cycle_dump_bar_s),
        row("ABS cycling: mean pulsed re-apply gradient [bar/s]", f.cycle_apply_bar_s),
        row("ABS cycling: pressure min [bar]", f.cycle_pressure_min_bar, "{:.1f}"),
        row("ABS cycling: pressure max [bar]", f.cycle_pressure_max_bar, "{:.1f}"),
        "",
        f"Over {f.cycles} cycles: pump returned {f.pumped_cm3:.2f} cm³ to the master cylinder; "
        f"pedal pushed back by up to {f.pedal_pushback_cm3:.2f} cm³ "
        f"({f.pedal_pushback_mm:.1f} mm at the pedal); pump delivery duty "
        f"{f.pump_delivery_duty:.2f}; {f.valve_switchings} valve switchings.",
    ]
    return "\n".join(lines)


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m abs_plant.hydraulics_figures``; bad input is one line and status 2."""
    parser = argparse.ArgumentParser(prog="python -m abs_plant.hydraulics_figures",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--master-bar", type=float, default=100.0)
    parser.add_argument("--cycle-hz", type=float, default=8.0)
    parser.add_argument("--cycles", type=int, default=8)
    args = parser.parse_args(argv)
    if not 20.0 <= args.master_bar <= 190.0:
        print(f"hydraulics_figures: error: Expected --master-bar within [20, 190], but got "
              f"{args.master_bar}", file=sys.stderr)
        return 2
    if not 1.0 <= args.cycle_hz <= 20.0:
        print(f"hydraulics_figures: error: Expected --cycle-hz within [1, 20], but got "
              f"{args.cycle_hz}", file=sys.stderr)
        return 2
    if not 1 <= args.cycles <= 100:
        print(f"hydraulics_figures: error: Expected --cycles within [1, 100], but got "
              f"{args.cycles}", file=sys.stderr)
        return 2
    try:
        figures = measure(HydraulicParams(), args.master_bar, args.cycle_hz, args.cycles)
    except PlantError as err:
        print(f"hydraulics_figures: error: {err}", file=sys.stderr)
        return 1
    print(format_figures(figures))
    return 0


if __name__ == "__main__":
    sys.exit(main())
