"""Every control law the firmware can run, by name: what ``abs-ecu --controller`` chooses from.

All variants share one constructor signature ``(calibration, tick_us, z0_fixed_q15, table)``
and the :class:`~abs_ecu.controller.SlipController` step interface, and all run inside the same
:class:`~abs_ecu.core.EcuCore` (supervision, state machine, friction estimate), so choosing one
changes only the control law:

=================  ==================================================================
``flc-vzlc``       the paper's fuzzy PI with the lag compensator, z_0 scheduled from μ̂
``flc-vzlc-fixed`` the same with a fixed z_0 (the paper's per-surface hand tuning)
``flc``            the fuzzy PI without the compensator
``bang-bang``      torque ramps down above the target slip and up below it
``pid``            a fixed-point PID on the slip error
=================  ==================================================================
"""

from __future__ import annotations

from abs_ecu.calibration import Calibration
from abs_ecu.controller import (
    FlcController,
    FlcVzlcController,
    FlcVzlcFixedController,
    SlipController,
)
from abs_ecu.controller_bangbang import BangBangController
from abs_ecu.controller_pid import PidController
from abs_ecu.fuzzy_table import FuzzyTableQ15

ControllerClass = (
    type[FlcVzlcController]
    | type[FlcController]
    | type[BangBangController]
    | type[PidController]
)

#: Variants by their ``--controller`` name.
CONTROLLERS: dict[str, ControllerClass] = {
    FlcVzlcController.name: FlcVzlcController,
    FlcVzlcFixedController.name: FlcVzlcFixedController,
    FlcController.name: FlcController,
    BangBangController.name: BangBangController,
    PidController.name: PidController,
}


def make_controller(
    name: str,
    calibration: Calibration,
    tick_us: int,
    z0_fixed_q15: int | None = None,
    table: FuzzyTableQ15 | None = None,
) -> SlipController:
    """Build a variant by name.

    Raises
    ------
    KeyError
        Unknown name (the node turns it into a one-line CLI error).
    """
    return CONTROLLERS[name](calibration, tick_us, z0_fixed_q15, table)
