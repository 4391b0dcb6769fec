"""Constants of the four-channel hydraulic modulator (:mod:`abs_plant.hydraulics`), frozen and
validated, units in the names.

The defaults are a mid-size passenger car with a vacuum booster, a tandem master cylinder, a
diagonal split (circuit 0: FL and RR, circuit 1: FR and RL) and a return-pump ABS unit with one
normally-open inlet and one normally-closed outlet valve per wheel. Sources, cited per field:

* [DYNA4] Vector DYNA4's passenger-car wheel data sets, as published in the GitHub repository
  GjermundOstensvig/VehicleStateObserver (``…/PassengerCar/WheelSystemModules/Wheel/``): pad
  friction 0.35, effective brake-cylinder area 0.0015–0.0018 m², effective disc radius
  0.105–0.139 m.
* [BOOST] engineerfix.com, "How a brake booster works": a vacuum booster multiplies the pedal
  force 5 to 7 times.
* [PEDAL] calcady.com and calculator.city brake-pressure pages: pedal ratios 4:1 to 6:1, master
  bores 15.9–25.4 mm in passenger cars; budweg.com: up to about 150 bar in an emergency stop.
* [WSM] Workshop manuals of production ABS units (Nissan, Saab ABS 2E, Honda, Lifan, and the
  TRW-type description at pvevservicemanuals.com): NO inlet / NC outlet per wheel; build, hold,
  dump; the low-pressure accumulator and the return pump back to the master cylinder, felt as
  pulsations at the pedal in proportion to the returned volume; a one-way valve in parallel
  to each inlet valve returns fluid when the driver eases off; "up to 10 activation cycles per
  second" (Saab ABS 2E).
* [ORIF] The sharp-edged orifice: Q = C_d·A·√(2Δp/ρ) with C_d ≈ 0.6–0.7 (the textbook value,
  also Simscape's default 0.7); brake fluid (DOT 4) density about 1050 kg/m³.
* [B] A bench choice where no published figure was found here: each says what it was chosen
  for. The inlet and outlet orifice diameters are the two values chosen so that the measured
  build and dump gradients land in the 1000–2000 bar/s band the issue quotes
  (``python -m abs_plant.hydraulics_figures`` measures them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from abs_plant._checks import non_negative, positive, within
from abs_plant.errors import ParameterError

#: Wheel order of every per-channel tuple (as the four-wheel car's).
CHANNELS = ("FL", "FR", "RL", "RR")
BAR_PA = 1.0e5
CM3_M3 = 1.0e-6


@dataclass(frozen=True, slots=True)
class HydraulicParams:
    """The master cylinder, booster, valves, calipers, accumulators and return pump.

    Pressures are gauge (the reservoir is 0 Pa); volumes are m³.

    Driver side
    -----------
    pedal_ratio : float > 0 [1]
        Pedal lever ratio, foot force to push-rod force. 4.0 [PEDAL].
    booster_ratio : float >= 1 [1]
        Vacuum booster output over input force below run-out. 6.0 [BOOST].
    booster_max_assist_n : float >= 0 [N]
        Largest assist force (vacuum × diaphragm area); beyond it (run-out) only the foot adds
        force. 5000 N [B]: with the defaults run-out falls at 135 bar, above the 100–150 bar an
        emergency stop needs only with a hard foot [PEDAL].
    master_bore_area_m2 : float > 0 [m²]
        Master-cylinder piston area. 4.45e-4 m² (23.8 mm bore) [PEDAL].
    max_master_pressure_pa : float > 0 [Pa]
        The master pressure at the pedal's stop: the most the driver can build. 200 bar [B].

    Valves (per channel, FL, FR, RL, RR)
    ------------------------------------
    inlet_orifice_diameter_m : 4 float > 0 [m]
        Fully open inlet valve's orifice. 0.72 mm front, 0.52 mm rear [B] (sets the build
        gradient; see the module docstring).
    outlet_orifice_diameter_m : 4 float > 0 [m]
        Fully open outlet valve's orifice. 0.80 mm front, 0.58 mm rear [B] (sets the dump
        gradient).
    bypass_orifice_diameter_m : float > 0 [m]
        The one-way valve in parallel to each inlet [WSM]. 0.5 mm [B].
    bypass_cracking_pressure_pa : float >= 0 [Pa]
        Caliper-over-master pressure at which it opens. 0.3 bar [B].
    discharge_coefficient : float within (0, 1] [1]
        C_d of every orifice. 0.7 [ORIF].
    transition_pressure_pa : float > 0 [Pa]
        Δp_t of the regularised orifice law (:func:`abs_plant.hydraulics.orifice_flow_m3_s`):
        below it the flow turns laminar (linear in Δp) instead of √Δp, which keeps the
        conductance finite at Δp = 0. 0.5 bar [B]: small against working pressures, large
        enough that the stiffest linearised time constant stays many sub-steps long.
    valve_delay_s : float >= 0 [s]
        From a command edge to the armature starting to move (coil current rise). 1.5 ms [B],
        realised in whole sub-steps.
    inlet_travel_s, outlet_travel_s : float > 0 [s]
        Armature travel from fully closed to fully open (or back), a linear ramp of the opening.
        1.0 ms each [B]; with the delay a switching time of 2.5 ms, inside the "few
        milliseconds" of production solenoid valves.

    Calipers (per channel)
    ----------------------
    caliper_volume_at_reference_m3 : 4 float > 0 [m³]
        Fluid taken up from 0 to :attr:`caliper_reference_pressure_pa` (clearance, pad
        compression, caliper and hose expansion). 2.5 cm³ front, 1.2 cm³ rear [B]: the
        piston area times about 1.4 mm of total travel.
    caliper_reference_pressure_pa : float > 0 [Pa]
        100 bar.
    caliper_pv_exponent : float >= 1 [1]
        n of p = p_ref·(V/V_ref)^n: the p–V curve is flat at first (clearance) and stiffens.
        2.0 [B].
    caliper_piston_area_m2 : 4 float > 0 [m²]
        Effective piston area. 0.0018 m² front, 0.0010 m² rear [DYNA4].
    pad_friction : float > 0 [1]
        μ_pad. 0.35 [DYNA4].
    effective_radius_m : 4 float > 0 [m]
        Effective disc radius. 0.139 m front, 0.105 m rear [DYNA4].

    Accumulators and pump (per circuit)
    -----------------------------------
    channel_circuit : 4 int within {0, 1}
        Circuit of each channel. (0, 1, 1, 0): a diagonal split.
    accumulator_preload_pa : float >= 0 [Pa]
        Spring preload of the low-pressure accumulator's piston. 1.5 bar [B].
    accumulator_rate_pa_m3 : float >= 0 [Pa/m³]
        Spring rate over piston area². 1 bar per cm³ [B].
    accumulator_capacity_m3 : float > 0 [m³]
        Stroke volume to the end stop. 3 cm³ [B].
    accumulator_stop_rate_pa_m3 : float > 0 [Pa/m³]
        Pressure rise per volume beyond the stop (the piston on its stop, the housing's
        compliance). 50 bar per cm³ [B], chosen stiff yet many sub-steps slow.
    accumulator_empty_volume_m3 : float > 0 [m³]
        Below this the pump's intake and any back flow into the caliper fade out linearly to
        zero at an empty accumulator, so it empties only through the pump and never below 0.
        0.01 cm³ [B].
    pump_flow_m3_s : float > 0 [m³/s]
        Delivery per circuit at full motor speed. 8 cm³/s [B] (an eccentric piston pump of
        about 0.16 cm³ per stroke at 50 strokes/s), sized to return what the scripted 8 Hz cycle
        of :mod:`abs_plant.hydraulics_figures` dumps.
    pump_spin_up_s, pump_spin_down_s : float > 0 [s]
        Motor speed time constants, energised and coasting. 30 ms and 80 ms [B].
    pump_relief_pressure_pa : float > 0 [Pa]
        Above this master pressure the pump's relief valve recirculates and delivers nothing.
        250 bar [B].
    """

    pedal_ratio: float = 4.0
    booster_ratio: float = 6.0
    booster_max_assist_n: float = 5000.0
    master_bore_area_m2: float = 4.45e-4
    max_master_pressure_pa: float = 200.0 * BAR_PA
    inlet_orifice_diameter_m: tuple[float, float, float, float] = (0.72e-3, 0.72e-3,
                                                                   0.52e-3, 0.52e-3)
    outlet_orifice_diameter_m: tuple[float, float, float, float] = (0.80e-3, 0.80e-3,
                                                                    0.58e-3, 0.58e-3)
    bypass_orifice_diameter_m: float = 0.5e-3
    bypass_cracking_pressure_pa: float = 0.3 * BAR_PA
    discharge_coefficient: float = 0.7
    transition_pressure_pa: float = 0.5 * BAR_PA
    valve_delay_s: float = 1.5e-3
    inlet_travel_s: float = 1.0e-3
    outlet_travel_s: float = 1.0e-3
    caliper_volume_at_reference_m3: tuple[float, float, float, float] = (
        2.5 * CM3_M3, 2.5 * CM3_M3, 1.2 * CM3_M3, 1.2 * CM3_M3)
    caliper_reference_pressure_pa: float = 100.0 * BAR_PA
    caliper_pv_exponent: float = 2.0
    caliper_piston_area_m2: tuple[float, float, float, float] = (0.0018, 0.0018, 0.0010, 0.0010)
    pad_friction: float = 0.35
    effective_radius_m: tuple[float, float, float, float] = (0.139, 0.139, 0.105, 0.105)
    channel_circuit: tuple[int, int, int, int] = (0, 1, 1, 0)
    accumulator_preload_pa: float = 1.5 * BAR_PA
    accumulator_rate_pa_m3: float = 1.0 * BAR_PA / CM3_M3
    accumulator_capacity_m3: float = 3.0 * CM3_M3
    accumulator_stop_rate_pa_m3: float = 50.0 * BAR_PA / CM3_M3
    accumulator_empty_volume_m3: float = 0.01 * CM3_M3
    pump_flow_m3_s: float = 8.0 * CM3_M3
    pump_spin_up_s: float = 0.030
    pump_spin_down_s: float = 0.080
    pump_relief_pressure_pa: float = 250.0 * BAR_PA

    def __post_init__(self) -> None:
        for name, unit, check in _SCALAR_CHECKS:
            object.__setattr__(self, name, check(name, getattr(self, name), ParameterError, unit))
        if self.booster_ratio < 1.0:
            raise ParameterError(f"Expected booster_ratio >= 1, but got {self.booster_ratio!r}")
        if self.caliper_pv_exponent < 1.0:
            raise ParameterError("Expected caliper_pv_exponent >= 1, but got "
                                 f"{self.caliper_pv_exponent!r}")
        within("discharge_coefficient", self.discharge_coefficient, 1e-6, 1.0, ParameterError)
        for name, unit in _QUAD_FIELDS:
            values = getattr(self, name)
            if not isinstance(values, tuple) or len(values) != 4:
                raise ParameterError(f"Expected {name} as 4 values (FL, FR, RL, RR), but got "
                                     f"{values!r}")
            object.__setattr__(self, name, tuple(
                positive(f"{name}[{CHANNELS[i]}]", v, ParameterError, unit)
                for i, v in enumerate(values)))
        circuits = self.channel_circuit
        if (not isinstance(circuits, tuple) or len(circuits) != 4
                or any(isinstance(c, bool) or c not in (0, 1) for c in circuits)):
            raise ParameterError("Expected channel_circuit as 4 circuit numbers within {0, 1}, "
                                 f"but got {circuits!r}")
        if self.pump_relief_pressure_pa <= self.max_master_pressure_pa:
            # Otherwise the pump could never return fluid against a hard-pressed pedal.
            raise ParameterError(
                "Expected pump_relief_pressure_pa > max_master_pressure_pa, but got "
                f"{self.pump_relief_pressure_pa!r} <= {self.max_master_pressure_pa!r}")

    # -- derived -----------------------------------------------------------------------------

    @staticmethod
    def _area_m2(diameter_m: float) -> float:
        return 0.25 * math.pi * diameter_m * diameter_m

    @property
    def inlet_area_m2(self) -> tuple[float, ...]:
        return tuple(self._area_m2(d) for d in self.inlet_orifice_diameter_m)

    @property
    def outlet_area_m2(self) -> tuple[float, ...]:
        return tuple(self._area_m2(d) for d in self.outlet_orifice_diameter_m)

    @property
    def bypass_area_m2(self) -> float:
        return self._area_m2(self.bypass_orifice_diameter_m)

    @property
    def torque_per_pressure_nm_pa(self) -> tuple[float, ...]:
        """A_piston·2·μ_pad·r_eff per channel [N·m/Pa]: two pad faces per disc."""
        return tuple(area * 2.0 * self.pad_friction * radius for area, radius in
                     zip(self.caliper_piston_area_m2, self.effective_radius_m, strict=True))


_SCALAR_CHECKS = (
    ("pedal_ratio", "", positive),
    ("booster_ratio", "", positive),
    ("booster_max_assist_n", "N", non_negative),
    ("master_bore_area_m2", "m²", positive),
    ("max_master_pressure_pa", "Pa", positive),
    ("bypass_orifice_diameter_m", "m", positive),
    ("bypass_cracking_pressure_pa", "Pa", non_negative),
    ("discharge_coefficient", "", positive),
    ("transition_pressure_pa", "Pa", positive),
    ("valve_delay_s", "s", non_negative),
    ("inlet_travel_s", "s", positive),
    ("outlet_travel_s", "s", positive),
    ("caliper_reference_pressure_pa", "Pa", positive),
    ("caliper_pv_exponent", "", positive),
    ("pad_friction", "", positive),
    ("accumulator_preload_pa", "Pa", non_negative),
    ("accumulator_rate_pa_m3", "Pa/m³", non_negative),
    ("accumulator_capacity_m3", "m³", positive),
    ("accumulator_stop_rate_pa_m3", "Pa/m³", positive),
    ("accumulator_empty_volume_m3", "m³", positive),
    ("pump_flow_m3_s", "m³/s", positive),
    ("pump_spin_up_s", "s", positive),
    ("pump_spin_down_s", "s", positive),
    ("pump_relief_pressure_pa", "Pa", positive),
)

_QUAD_FIELDS = (
    ("inlet_orifice_diameter_m", "m"),
    ("outlet_orifice_diameter_m", "m"),
    ("caliper_volume_at_reference_m3", "m³"),
    ("caliper_piston_area_m2", "m²"),
    ("effective_radius_m", "m"),
)
