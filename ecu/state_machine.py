"""The ABS mode state machine: when the controller modulates, when the driver's demand passes.

States (the DBC's AbsState) and what the brake torque command is in each::

    STANDBY        no braking demand               command = driver demand (0 N·m)
    ACTIVE         braking above the cut-out speed command = controller, ≤ min(T_max, demand)
    LOW_SPEED_OFF  braking at v ≤ 1.11 m/s         command = driver demand
    FAULT          input failure qualified         command = driver demand (ABS passive)

"Braking" means the last valid pedal frame had PedalApplied = 1 and a demand > 0.

Transitions, evaluated once per control tick in this order (the first that fires wins):

==============  ==============  ==============================================================
from            to              condition
==============  ==============  ==============================================================
any but FAULT   FAULT           the supervisor has qualified a fault (FaultCode set, the
                                FaultEntries counter incremented)
FAULT           STANDBY         the fault is not latched, every input has been valid for
                                ``recovery_ms`` (1000 ms) in a row, and the brake is released
STANDBY         ACTIVE          braking and v > cut-out (controller and friction estimate reset)
STANDBY         LOW_SPEED_OFF   braking and v ≤ cut-out
ACTIVE          STANDBY         brake released
ACTIVE          LOW_SPEED_OFF   v ≤ cut-out
LOW_SPEED_OFF   STANDBY         brake released
==============  ==============  ==============================================================

Recovery rule, and why: a real ABS that detects a failure switches to conventional braking and
lights its warning lamp; it never re-engages in the middle of a stop, and sensor defects stay
until the next ignition cycle. So here: **plausibility faults** (a stream's IMPLAUSIBLE: the
wheel speeds', the pedal's, the inertial sensor's) are latched until a power cycle (a new ECU
process, or a new :class:`~abs_ecu.core.EcuCore`); **communication faults** (timeouts, CRC,
counter, length) heal once all inputs were valid for 1 s in a row *and* the brake is released,
i.e. between two stops, never during one. While in FAULT the fault code follows the latest
qualified fault; a latched fault seen once keeps the FAULT latched.

LOW_SPEED_OFF is left only by releasing the brake: once ABS has handed the last metres of a
stop to the driver it does not take them back if the speed estimate wobbles around 1.11 m/s.
"""

from __future__ import annotations

from collections.abc import Set
from dataclasses import dataclass

from abs_ecu.codes import AbsState


@dataclass(slots=True)
class ModeState:
    """The state machine's memory (3 bytes as uint8 fields)."""

    state: AbsState = AbsState.STANDBY
    #: The vehicle's fault code (its DBC value table; NONE = 0).
    fault_code: int = 0
    latched: bool = False

    C_SIZE_BYTES = 3


@dataclass(frozen=True, slots=True)
class ModeInputs:
    """What the state machine decides on, each tick.

    Attributes
    ----------
    qualified_fault : int
        The supervisor's qualified fault code, NONE (0) if none.
    braking : bool
        PedalApplied = 1 and demand > 0 in the last valid pedal frame.
    v_mm_s : int [mm/s]
        Accepted vehicle speed.
    inputs_valid_ticks : int >= 0
        Consecutive ticks with every input valid.
    """

    qualified_fault: int
    braking: bool
    v_mm_s: int
    inputs_valid_ticks: int


class AbsModeMachine:
    """The four-state ABS mode machine of the module docstring.

    Parameters
    ----------
    low_speed_off_mm_s : int > 0 [mm/s]
        Cut-out speed (1110).
    recovery_ticks : int > 0
        Valid-input streak needed to heal a communication fault.
    latched_faults : set of int
        The fault codes only a power cycle clears (the supervisor's
        :attr:`~abs_ecu.supervision.Supervisor.latched_faults`).
    """

    def __init__(self, low_speed_off_mm_s: int, recovery_ticks: int,
                 latched_faults: Set[int]) -> None:
        self.low_speed_off_mm_s = low_speed_off_mm_s
        self.recovery_ticks = recovery_ticks
        self.latched_faults = latched_faults
        self.mode = ModeState()

    @property
    def state(self) -> AbsState:
        return self.mode.state

    @property
    def fault_code(self) -> int:
        return self.mode.fault_code

    def update(self, inputs: ModeInputs) -> tuple[AbsState, AbsState]:
        """Apply one tick's transition.

        Returns
        -------
        (previous, new) : tuple of AbsState
            The caller resets the controller on entry into ACTIVE and clears the supervisor's
            qualification on FAULT → STANDBY.
        """
        m = self.mode
        before = m.state
        fault = inputs.qualified_fault
        if fault != 0:
            m.fault_code = fault
            if fault in self.latched_faults:
                m.latched = True
        if before is not AbsState.FAULT and fault != 0:
            m.state = AbsState.FAULT
        elif before is AbsState.FAULT:
            if (
                not m.latched
                and inputs.inputs_valid_ticks >= self.recovery_ticks
                and not inputs.braking
            ):
                m.state = AbsState.STANDBY
                m.fault_code = 0
        elif before is AbsState.STANDBY:
            if inputs.braking:
                low = inputs.v_mm_s <= self.low_speed_off_mm_s
                m.state = AbsState.LOW_SPEED_OFF if low else AbsState.ACTIVE
        elif before is AbsState.ACTIVE:
            if not inputs.braking:
                m.state = AbsState.STANDBY
            elif inputs.v_mm_s <= self.low_speed_off_mm_s:
                m.state = AbsState.LOW_SPEED_OFF
        elif before is AbsState.LOW_SPEED_OFF and not inputs.braking:
            m.state = AbsState.STANDBY
        return before, m.state
