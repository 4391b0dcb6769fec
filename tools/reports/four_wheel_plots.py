"""Figures of a four-wheel run: wheel speeds against the reference and the truth, slips and
torques per wheel, yaw and steering, the estimate's error. matplotlib with the Agg backend.

One figure per run (:func:`write_four_wheel_figure`), five panels over time:

1. the true vehicle speed, the ECU's reference speed (as it published it on the bus) and each
   wheel's circumferential speed r·ω;
2. the reference speed's error (reference − truth);
3. each wheel's slip, with the ECU's slip target per wheel dashed;
4. each wheel's applied brake torque;
5. the yaw rate and the lateral offset, with the driver's steering-wheel angle on the right.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from numpy.typing import NDArray

from abs_bench.reports.plots import save_figure
from abs_plant.four_wheel_trace import SUFFIXES

_COLOURS = {"fl": "tab:blue", "fr": "tab:orange", "rl": "tab:green", "rr": "tab:red"}


def write_four_wheel_figure(trace: NDArray[np.void], path: Path, title: str,
                            wheel_radius_m: float) -> Path:
    """Draw one run's five panels into ``path`` (PNG); returns the path."""
    t = trace["t_s"]
    fresh = (trace["ecu_status_tick"] == trace["tick"]) & np.isfinite(trace["ecu_ref_speed_m_s"])
    fig, axes = plt.subplots(5, 1, figsize=(9, 13), sharex=True)
    ax = axes[0]
    for s in SUFFIXES:
        ax.plot(t, wheel_radius_m * trace[f"wheel_speed_rad_s_{s}"], lw=0.8,
                color=_COLOURS[s], label=f"r·ω {s.upper()}")
    ax.plot(t, trace["vehicle_speed_m_s"], color="black", lw=1.6, label="true speed")
    if fresh.any():
        ax.plot(t[fresh], trace["ecu_ref_speed_m_s"][fresh], color="magenta", lw=1.0, ls="--",
                label="ECU reference speed")
    ax.set_ylabel("speed [m/s]")
    ax.legend(fontsize=7, ncol=3)
    ax = axes[1]
    if fresh.any():
        ax.plot(t[fresh], trace["ecu_ref_speed_m_s"][fresh] - trace["vehicle_speed_m_s"][fresh],
                color="magenta", lw=1.0)
    ax.axhline(0.0, color="grey", lw=0.5)
    ax.set_ylabel("reference − true [m/s]")
    ax = axes[2]
    for s in SUFFIXES:
        ax.plot(t, trace[f"slip_{s}"], color=_COLOURS[s], lw=0.8, label=s.upper())
        target = trace[f"ecu_slip_target_{s}"]
        keep = np.isfinite(target)
        ax.plot(t[keep], target[keep], color=_COLOURS[s], lw=0.8, ls="--")
    ax.set_ylim(0.0, min(1.0, max(0.4, float(np.nanmax(
        [trace[f"slip_{s}"].max() for s in SUFFIXES])) + 0.05)))
    ax.set_ylabel("slip (dashed: target)")
    ax.legend(fontsize=7, ncol=4)
    ax = axes[3]
    for s in SUFFIXES:
        ax.plot(t, trace[f"applied_torque_nm_{s}"], color=_COLOURS[s], lw=0.8, label=s.upper())
    ax.set_ylabel("applied torque [N·m]")
    ax.legend(fontsize=7, ncol=4)
    ax = axes[4]
    ax.plot(t, np.degrees(trace["yaw_rate_rad_s"]), color="tab:purple", lw=1.0,
            label="yaw rate [°/s]")
    ax.plot(t, trace["lateral_offset_m"] * 10.0, color="tab:brown", lw=1.0,
            label="lateral offset [dm]")
    ax.set_ylabel("yaw [°/s], offset [dm]")
    right = ax.twinx()
    right.plot(t, trace["steering_wheel_deg"], color="tab:gray", lw=1.0, ls="--",
               label="steering wheel [°]")
    right.set_ylabel("steering wheel [°]")
    lines = ax.get_lines() + right.get_lines()
    ax.legend(lines, [line.get_label() for line in lines], fontsize=7, ncol=3)
    ax.set_xlabel("time [s]")
    for a in axes:
        a.grid(True, lw=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return save_figure(fig, path, dpi=90)
