"""The valve control: each channel's torque request turned into inlet and outlet valve times.

A production ABS ECU does not command a torque: per wheel it switches a normally-open inlet
and a normally-closed outlet valve, and it runs the return pump. It knows the caliper pressure
only from a model of its own valve timing, calibrated with the unit's build and dump rates
(:mod:`abs_ecu.valve_calibration`). This module is that model and the decision built on it,
once per control tick and per channel:

* the **target** pressure is the controller's torque request over the channel's torque per
  pressure, never above the master cylinder's, which the driver's front demand gives;
* a channel **not under control** (its bit clear in ``controlled_mask``, the core's active
  mask), or one whose request reaches the master cylinder's pressure, leaves both valves
  de-energised: the inlet open, the brake the driver's (the fail-safe state of the hardware);
* a channel under control **builds** (the inlet open for the end of the tick, as long as the
  model says reaches the target), **dumps** (the inlet closed, the outlet open for the start of
  the tick, as long as needed) or **holds** (the inlet closed) when the estimate is within the
  hold band of the target;
* the estimate advances by the modelled rates (:func:`build_rate_mbar`) times each valve's
  *open area over the tick*, one explicit step per tick: the model follows each valve's
  opening as the armature moves, one valve step at a time, at most its travel time from closed
  to open (:func:`valve_area`), so a short pulse passes less than its length and a valve
  switched closed still passes fluid until it has closed; the on-time of a build or a dump is
  the shortest that gives the area the target needs;
* the **pump** runs while any channel is under control and for the run-on time after;
* the estimate, as brake torque (:meth:`ValveControl.applied_torques_dnm`), is what the ECU
  then takes as each wheel's applied torque (its torque balance,
  :meth:`abs_ecu.policies.SlipTargetObserver.take_applied`): the core's own actuator model is
  a torque channel's lag, and the modulator under this control follows a request within a few
  milliseconds but, while a channel rests de-energised, the master cylinder at the caliper's
  own rate. On wet asphalt the lagging model read 743 N·m where the caliper had 1283 N·m at a
  re-entry, so the road was classified as the high-slip class and the wheel cycled into lock.

On-times are counted in the wire's valve step (100 µs): ``inlet_on`` is how long the inlet is
energised (closed) from the start of the tick, ``outlet_on`` how long the outlet is energised
(open) from the start of the tick.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from abs_ecu.errors import ConfigurationError
from abs_ecu.intmath import isqrt_u64
from abs_ecu.q15 import sat_range
from abs_ecu.valve_calibration import ValveCalibration

#: Channels (corners) the valve control drives: FL, FR, RL, RR.
VALVE_CHANNELS = 4
_Q10_HALF = 1 << 9
_Q20_HALF = 1 << 19


@dataclass(frozen=True, slots=True)
class ValveCommand:
    """One tick's valve command (integers; per-channel tuples FL, FR, RL, RR).

    Attributes
    ----------
    inlet_on, outlet_on : 4 int within [0, steps per tick] [valve steps]
    pump : int, 0 or 1
    pressure_mbar : 4 int within [0, max_mbar] [mbar]
        The model's caliper pressures at the end of the tick.
    """

    inlet_on: tuple[int, ...]
    outlet_on: tuple[int, ...]
    pump: int
    pressure_mbar: tuple[int, ...]


def valve_area(opening: int, open_first: bool, open_steps: int, steps: int, travel: int
               ) -> tuple[int, int]:
    """A valve over one tick: its open area and its opening at the tick's end.

    Parameters
    ----------
    opening : int within [0, travel]
        The opening at the tick's start, in 1/travel of full.
    open_first : bool
        Commanded open for the tick's first ``open_steps`` (the outlet) or for its last (the
        inlet, whose energised time comes first).
    open_steps, steps, travel : int
        Valve steps commanded open, in the tick, and from closed to open.

    Returns
    -------
    area : int within [0, steps·travel]
        Σ of the opening after each step: full-opening steps × travel.
    opening : int within [0, travel]

    Notes
    -----
    Scaling and overflow: steps and travel ≤ 100, so the area ≤ 10⁴ (int32).
    """
    area = 0
    for j in range(steps):
        commanded = j < open_steps if open_first else j >= steps - open_steps
        opening = opening + 1 if commanded and opening < travel else (
            opening - 1 if not commanded and opening > 0 else opening)
        area += opening
    return area, opening


def _shortest_open(opening: int, open_first: bool, wanted_area: int, steps: int, travel: int
                   ) -> int:
    """The fewest steps open (≤ steps) whose area reaches ``wanted_area`` (all if none)."""
    for n in range(steps):
        if valve_area(opening, open_first, n, steps, travel)[0] >= wanted_area:
            return n
    return steps


def build_rate_mbar(gain_q20: int, from_mbar: int, to_mbar: int, pressure_mbar: int,
                    floor_mbar: int) -> int:
    """The modelled pressure change per valve step toward ``to_mbar`` [mbar, ≥ 0].

    K·√(|to − from|·(p + p₀)), K in Q20 (:mod:`abs_ecu.valve_calibration`).

    Notes
    -----
    Scaling and overflow: |to − from| ≤ 2.5·10⁵ and p + p₀ ≤ 2.6·10⁵ mbar, so their product is
    below 6.5·10¹⁰ (uint64, :func:`abs_ecu.intmath.isqrt_u64`); the root is below 2.6·10⁵, times
    K < 2¹⁶ below 1.7·10¹⁰: int64, rounded right by 20 bits to mbar (≤ 1.7·10⁴).
    """
    drop = to_mbar - from_mbar if to_mbar > from_mbar else from_mbar - to_mbar
    root = isqrt_u64(drop * (pressure_mbar + floor_mbar))
    return (gain_q20 * root + _Q20_HALF) >> 20


class ValveControl:
    """The four channels' pressure model and valve decision (module docstring).

    Parameters
    ----------
    cal : ValveCalibration
    tick_us : int > 0 [µs]
        A whole number of valve steps.

    Raises
    ------
    ConfigurationError
        A tick that is not a whole number of valve steps.
    """

    def __init__(self, cal: ValveCalibration, tick_us: int) -> None:
        if tick_us <= 0 or tick_us % cal.valve_step_us or tick_us // cal.valve_step_us > 100:
            raise ConfigurationError(f"Expected a control tick of whole {cal.valve_step_us} µs "
                                     f"valve steps, at most 100, but got {tick_us} µs.")
        self.cal = cal
        #: Valve steps per tick.
        self.steps = tick_us // cal.valve_step_us
        #: The run-on in ticks (rounded up).
        self.run_on_ticks = -(-cal.pump_run_on_ms * 1000 // tick_us)
        self.reset()

    def reset(self) -> None:
        """Brakes released, pump stopped: every estimate 0 mbar."""
        #: The model's caliper pressure per channel [mbar] (int32).
        self.pressure_mbar = [0] * VALVE_CHANNELS
        #: Ticks the pump still runs without a channel under control (int32).
        self.pump_ticks = 0
        #: Each inlet's and outlet's modelled opening at the last tick's end [1/travel]: the
        #: inlets open, the outlets closed at rest.
        self.inlet_opening = [self.cal.inlet_travel_steps] * VALVE_CHANNELS
        self.outlet_opening = [0] * VALVE_CHANNELS

    def master_mbar(self, front_demand_dnm: int) -> int:
        """The master cylinder's pressure the driver's front-wheel demand stands for [mbar].

        Notes
        -----
        Scaling and overflow: demand ≤ 65535 (0.1 N·m) times Q10 gain < 2¹⁵ is below 2³¹;
        rounded right by 10 bits, saturated to [0, max_mbar].
        """
        raw = (front_demand_dnm * self.cal.mbar_per_dnm_q10[0] + _Q10_HALF) >> 10
        return sat_range(raw, 0, self.cal.max_mbar)

    def applied_torques_dnm(self) -> tuple[int, ...]:
        """The model's caliper pressures as brake torque per channel [0.1 N·m].

        Returns
        -------
        4 int within [0, 65535]

        Notes
        -----
        Scaling and overflow: the inverse of the target's scaling, pressure · 2¹⁰ over the Q10
        gain, rounded; pressure ≤ 2.5·10⁵ mbar, so the shifted pressure is below 2³¹ (int32),
        saturated to the command's uint16.
        """
        gains = self.cal.mbar_per_dnm_q10
        return tuple(sat_range(((p << 10) + (gains[i] >> 1)) // gains[i], 0, 65535)
                     for i, p in enumerate(self.pressure_mbar))

    def step(self, torque_dnm: Sequence[int], controlled_mask: int,
             front_demand_dnm: int) -> ValveCommand:
        """One tick: the valve command for the core's torques and active mask.

        Parameters
        ----------
        torque_dnm : 4 int within [0, 65535] [0.1 N·m]
            The core's command per corner.
        controlled_mask : int
            Bit i: channel i is under slip control and follows its torque request.
        front_demand_dnm : int within [0, 65535] [0.1 N·m]
            The driver's demand per front wheel (the master cylinder's pressure).

        Notes
        -----
        Scaling and overflow: the target is torque × Q10 gain (< 2³¹) rounded to mbar and
        saturated to [0, master]; the area wanted is a difference over a rate ≥ 1 mbar, rounded
        up, saturated to the tick's steps and times the travel; the estimate moves by rate ×
        area / travel, rate ≤ 1.7·10⁴ and area ≤ steps·travel ≤ 10⁴ (the product int32), and
        is saturated to [0, max_mbar].
        """
        cal = self.cal
        steps = self.steps
        master = self.master_mbar(front_demand_dnm)
        inlet_on = [0] * VALVE_CHANNELS
        outlet_on = [0] * VALVE_CHANNELS
        in_travel, out_travel = cal.inlet_travel_steps, cal.outlet_travel_steps
        for i in range(VALVE_CHANNELS):
            p = self.pressure_mbar[i]
            opened = steps  # inlet open steps at the tick's end (de-energised then)
            dumped = 0  # outlet open steps from the tick's start
            rate_in = build_rate_mbar(cal.build_gain_q20[i], p, master, p, cal.floor_mbar)
            rate_out = build_rate_mbar(cal.dump_gain_q20[i], p, cal.accumulator_mbar, p,
                                       cal.floor_mbar) if p > cal.accumulator_mbar else 0
            target = sat_range((torque_dnm[i] * cal.mbar_per_dnm_q10[i] + _Q10_HALF) >> 10,
                               0, master)
            if controlled_mask >> i & 1 and target < master:
                opened = 0
                if target > p + cal.hold_band_mbar and rate_in > 0:
                    wanted = sat_range(-(-(target - p) // rate_in), 0, steps) * in_travel
                    opened = _shortest_open(self.inlet_opening[i], False, wanted, steps,
                                            in_travel)
                elif target + cal.hold_band_mbar < p and rate_out > 0:
                    wanted = sat_range(-(-(p - target) // rate_out), 0, steps) * out_travel
                    dumped = _shortest_open(self.outlet_opening[i], True, wanted, steps,
                                            out_travel)
            area_in, self.inlet_opening[i] = valve_area(self.inlet_opening[i], False, opened,
                                                        steps, in_travel)
            area_out, self.outlet_opening[i] = valve_area(self.outlet_opening[i], True, dumped,
                                                          steps, out_travel)
            built = (rate_in * area_in + (in_travel >> 1)) // in_travel
            p = sat_range(p + built, 0, master) if master >= p \
                else sat_range(p - built, master, cal.max_mbar)
            if rate_out and area_out:
                p = sat_range(p - (rate_out * area_out + (out_travel >> 1)) // out_travel,
                              cal.accumulator_mbar, cal.max_mbar)
            inlet_on[i] = steps - opened
            outlet_on[i] = dumped
            self.pressure_mbar[i] = p
        if controlled_mask & ((1 << VALVE_CHANNELS) - 1):
            self.pump_ticks = self.run_on_ticks
        elif self.pump_ticks > 0:
            self.pump_ticks -= 1
        pump = 1 if self.pump_ticks > 0 else 0
        return ValveCommand(tuple(inlet_on), tuple(outlet_on), pump, tuple(self.pressure_mbar))
