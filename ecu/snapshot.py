"""Every state field of the Python firmware as ints, named as the C firmware's struct fields.

Read-only and behaviour-neutral: :func:`core_snapshot` and :func:`app_snapshot` only read
attributes. The names are the paths of the C structs (``ecu/c/abs_core.h``, ``abs_app.h``)
below ``abs_core_state_t``/``abs_app_t``, e.g. ``supervisor.counters.total``,
``controller.flc_vzlc.lag.s_dnm_q8``, so the differential tests compare the Python core and the
C core field by field (:meth:`abs_ecu.c_core.CEcuCore.snapshot` walks the C structs).

What the C keeps elsewhere, and so is not here: constants derived once (the PID's A0..A2, the
bang-bang step, the first build's model coefficients, the hand-set per-tick gains: the C's
configuration),
the fuzzy PI's per-tick gains of the scheduled variant (a function of the tick's μ̂, derived when
used), the gain set in calibration units (likewise), and ``EcuCore.ticks`` (no output depends
on it). ``last.*`` is the part of ``EcuCore.outputs`` that is not read from the live state.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

from abs_ecu.controller import FlcController, FlcVzlcBase, FuzzyPi
from abs_ecu.controller_bangbang import BangBangController
from abs_ecu.controller_pid import PidController
from abs_ecu.errors import NoCMirrorError

if TYPE_CHECKING:
    from abs_ecu.app import EcuApp
    from abs_ecu.core import EcuCore


def _fields(prefix: str, record: Any, skip: tuple[str, ...] = ()) -> dict[str, int]:
    out: dict[str, int] = {}
    for f in dataclasses.fields(record):
        if f.name in skip:
            continue
        value = getattr(record, f.name)
        if isinstance(value, list):
            for i, item in enumerate(value):
                out[f"{prefix}{f.name}[{i}]"] = int(item)
        else:
            out[f"{prefix}{f.name}"] = int(value)
    return out


def _fuzzy(prefix: str, pi: FuzzyPi) -> dict[str, int]:
    return {
        f"{prefix}e_lpf_q23": pi.e_lpf_q23,
        f"{prefix}e_prev_q23": pi.e_prev_q23,
        f"{prefix}ce_lpf_q23": pi.ce_lpf_q23,
        f"{prefix}primed": int(pi.primed),
    }


def controller_snapshot(controller: object) -> dict[str, int]:
    """The controller variant's state under the C union member's name.

    Raises
    ------
    NoCMirrorError
        A controller the C firmware has no union member for.
    """
    if isinstance(controller, FlcVzlcBase):
        p = "controller.flc_vzlc."
        lag = controller.lag
        return {
            **_fuzzy(p + "fuzzy.", controller.fuzzy),
            p + "lag.s_dnm_q8": lag.s_dnm_q8,
            p + "lag.z0_q15": lag.z0_q15,
            p + "lag.zp_q15": lag.zp_q15,
            p + "integrator_q8": controller.integrator_q8,
            p + "dc_gain_q12": controller.dc_gain_q12,
            p + "output_dnm": controller.output_dnm,
        }
    if isinstance(controller, FlcController):
        return {**_fuzzy("controller.flc.fuzzy.", controller.fuzzy),
                "controller.flc.integrator_q8": controller.integrator_q8}
    if isinstance(controller, PidController):
        p = "controller.pid."
        return {p + "torque_dnm": controller.torque_dnm, p + "e1_q15": controller.e1_q15,
                p + "e2_q15": controller.e2_q15, p + "primed": int(controller.primed)}
    if isinstance(controller, BangBangController):
        return {"controller.bangbang.torque_dnm": controller.torque_dnm}
    raise NoCMirrorError(f"Expected a controller variant the C firmware mirrors, but got "
                         f"{type(controller).__name__}.")


def core_snapshot(core: EcuCore) -> dict[str, int]:
    """Every state field of ``core`` (see the module docstring)."""
    sup = core.supervisor.state
    out = {
        **_fields("supervisor.", sup, skip=("counters",)),
        **_fields("supervisor.counters.", sup.counters),
        **_fields("friction.", core.friction.state),
        **_fields("first_build.", core.first_build.state),
        **controller_snapshot(core.controller),
        **_fields("mode.", core.modes.mode),
    }
    # The adaptive slip target's selector; with the fixed target the C keeps it at the default.
    selector = core.slip_target
    if selector is None:
        out.update({"slip_target.target_q15": core.calibration.slip_target_q15,
                    "slip_target.surface_class": 0, "slip_target.candidate": 0,
                    "slip_target.votes": 0, "slip_target.settle": 0})
    else:
        out.update(_fields("slip_target.", selector.state))
    outputs = core.outputs
    out["last.torque_dnm"] = outputs.torque_dnm
    out["last.slip_q15"] = outputs.slip_q15
    out["last.abs_active"] = outputs.abs_active
    out.update(_fields("last.counters.", outputs.counters))
    return out


def app_snapshot(app: EcuApp[Any]) -> dict[str, int]:
    """Every state field of ``app``: its core's and the frame layer's."""
    return {
        **{f"core.state.{k}": v for k, v in app.core.snapshot().items()},
        "frames_ignored": app.frames_ignored,
        "status_every": app.status_every,
        "status_phase": app.ticks % app.status_every,
    }
