"""The C valve control (``ecu/c/abs_valve_control.c``) behind the Python one's interface.

:class:`CValveControl` holds an ``abs_valve_control_t`` of the SIL library and steps it as
:class:`abs_ecu.valve_control.ValveControl` steps (the same :class:`ValveCommand` out), so the
two can be run side by side at every tick (``tests/equivalence/test_valve_control_c.py``).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import fields
from typing import Any

from abs_ecu.errors import ConfigurationError
from abs_ecu.valve_calibration import ValveCalibration
from abs_ecu.valve_control import VALVE_CHANNELS, ValveCommand


def valve_calibration_values(cal: ValveCalibration) -> dict[str, int | list[int]]:
    """``cal`` by the fields of ``abs_valve_calibration_t`` (the same names; the per-channel
    tuples as lists): what the host library's struct and the native ECU's block hold."""
    values: dict[str, int | list[int]] = {}
    for f in fields(cal):
        value = getattr(cal, f.name)
        values[f.name] = list(value) if isinstance(value, tuple) else value
    return values


def valve_calibration_struct(ffi: Any, cal: ValveCalibration) -> Any:
    """A new ``abs_valve_calibration_t`` holding ``cal`` (the same field names)."""
    struct = ffi.new("abs_valve_calibration_t *")
    for name, value in valve_calibration_values(cal).items():
        setattr(struct, name, value)
    return struct


class CValveControl:
    """The C valve control of the SIL library ``variant`` (as :class:`ValveControl`)."""

    def __init__(self, cal: ValveCalibration, tick_us: int, variant: str = "release") -> None:
        from abs_ecu.c_core import load_sil

        self._ffi, self._lib = ffi, lib = load_sil(variant)
        self.cal = cal
        self._state = ffi.new("abs_valve_control_t *")
        self._cal = valve_calibration_struct(ffi, cal)
        if lib.abs_valve_control_init(self._state, self._cal, tick_us) != 0:
            raise ConfigurationError(f"Expected a control tick of whole {cal.valve_step_us} µs "
                                     f"valve steps, but got {tick_us} µs.")
        self._torques = ffi.new("uint16_t[4]")
        self._command = ffi.new("abs_valve_command_t *")

    @property
    def steps(self) -> int:
        return int(self._state.steps)

    @property
    def run_on_ticks(self) -> int:
        return int(self._state.run_on_ticks)

    @property
    def pressure_mbar(self) -> list[int]:
        return list(self._state.pressure_mbar)

    @property
    def pump_ticks(self) -> int:
        return int(self._state.pump_ticks)

    @property
    def inlet_opening(self) -> list[int]:
        return list(self._state.inlet_opening)

    @property
    def outlet_opening(self) -> list[int]:
        return list(self._state.outlet_opening)

    def reset(self) -> None:
        self._lib.abs_valve_control_reset(self._state)

    def master_mbar(self, front_demand_dnm: int) -> int:
        return int(self._lib.abs_valve_master_mbar(self._state, front_demand_dnm))

    def applied_torques_dnm(self) -> tuple[int, ...]:
        """As :meth:`abs_ecu.valve_control.ValveControl.applied_torques_dnm`."""
        return tuple(int(self._lib.abs_valve_applied_dnm(self._state, i))
                     for i in range(VALVE_CHANNELS))

    def step(self, torque_dnm: Sequence[int], controlled_mask: int,
             front_demand_dnm: int) -> ValveCommand:
        """As :meth:`abs_ecu.valve_control.ValveControl.step`."""
        self._torques[0:VALVE_CHANNELS] = list(torque_dnm)
        self._lib.abs_valve_control_step(self._state, self._torques, controlled_mask,
                                         front_demand_dnm, self._command)
        c = self._command
        return ValveCommand(tuple(c.inlet_on), tuple(c.outlet_on), int(c.pump),
                            tuple(self._state.pressure_mbar))
