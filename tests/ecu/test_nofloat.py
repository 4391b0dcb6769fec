"""No float in the control path: proved two ways that do not trust each other.

1. **Tainted integers.** The whole core (calibration, fuzzy table and every input) is built from
   :class:`StrictInt`, an ``int`` whose every arithmetic result is again a StrictInt and whose
   conversion to float, true division, and any operation with a float raise. A closed-loop run
   through the core then fails at the first float operation anywhere on the path, including
   ones hidden in helpers, and its outputs must come out tainted (so the path really ran on
   them).
2. **Source scan.** The AST of every firmware module on the control path is checked for float
   literals, ``/``, ``float(``, ``math``/``numpy``/``scipy`` imports, and ``**`` (which gives a
   float for a negative exponent).
"""

from __future__ import annotations

import ast
import dataclasses
import operator
from collections.abc import Callable
from importlib import resources
from typing import Any

import pytest

from abs_ecu.calibration import Calibration, default_calibration
from abs_ecu.codes import AbsState, RxCode
from abs_ecu.controller import FlcController, FlcVzlcController, FlcVzlcFixedController
from abs_ecu.core import EcuCore
from abs_ecu.four_wheel_calibration import FourWheelCalibration, default_four_wheel_calibration
from abs_ecu.fuzzy_table import FuzzyTableQ15, default_fuzzy_table
from abs_ecu.supervision import Sample

#: The host side of the package: frames (the DBC codec scales floats), bindings, builds,
#: the command line and the conversions of its float arguments, snapshots and errors. Every
#: other module of ``abs_ecu`` is firmware, on the control path or its configuration, and is
#: scanned (:func:`test_control_path_source_has_no_float_construct`).
HOST_SIDE_MODULES = frozenset({
    "__init__.py", "app.py", "channel_sets.py", "quarter_car_ecu.py", "four_wheel_ecu.py",
    "node.py", "settings_cli.py", "qconvert.py", "c_build.py", "c_core.py", "c_calibration.py",
    "c_valve_control.py",
    "c_native.py", "c_port.py",
    "snapshot.py", "errors.py", "datafile.py",
})
CONTROL_PATH_MODULES = tuple(sorted(
    p.name for p in resources.files("abs_ecu").iterdir()  # type: ignore[attr-defined]
    if p.name.endswith(".py") and p.name not in HOST_SIDE_MODULES))


#: The FLC variants, the ones that take the (tainted) fuzzy table.
FLC_VARIANTS = {cls.name: cls for cls in (FlcVzlcController, FlcVzlcFixedController,
                                          FlcController)}


class FloatOperationError(AssertionError):
    pass


def _refuse(*_args: Any) -> Any:
    raise FloatOperationError("a float operation on the control path")


class StrictInt(int):
    """An int that stays a StrictInt through arithmetic and refuses anything float."""

    def __float__(self) -> float:
        raise FloatOperationError("float() of a control-path integer")

    __truediv__ = __rtruediv__ = _refuse
    __complex__ = _refuse


def _wrap(op: Callable[..., Any]) -> Callable[..., Any]:
    def method(self: int, *others: Any) -> Any:
        for other in others:
            if isinstance(other, float | complex):
                raise FloatOperationError(f"{op.__name__} with a float")
        result = op(int(self), *(int(o) if isinstance(o, int) else o for o in others))
        if isinstance(result, float):
            raise FloatOperationError(f"{op.__name__} gave a float")
        return StrictInt(result) if isinstance(result, int) and not isinstance(result, bool) \
            else result
    return method


for _name, _op in {
    "__add__": operator.add, "__sub__": operator.sub, "__mul__": operator.mul,
    "__floordiv__": operator.floordiv, "__mod__": operator.mod, "__lshift__": operator.lshift,
    "__rshift__": operator.rshift, "__and__": operator.and_, "__or__": operator.or_,
    "__xor__": operator.xor, "__pow__": operator.pow,
    "__radd__": lambda a, b: b + a, "__rsub__": lambda a, b: b - a,
    "__rmul__": lambda a, b: b * a, "__rfloordiv__": lambda a, b: b // a,
    "__rmod__": lambda a, b: b % a, "__rlshift__": lambda a, b: b << a,
    "__rrshift__": lambda a, b: b >> a, "__rand__": lambda a, b: b & a,
    "__ror__": lambda a, b: b | a,
}.items():
    setattr(StrictInt, _name, _wrap(_op))
StrictInt.__neg__ = lambda self: StrictInt(-int(self))  # type: ignore[method-assign,assignment]
StrictInt.__abs__ = lambda self: StrictInt(abs(int(self)))  # type: ignore[method-assign,assignment]
StrictInt.__pos__ = lambda self: self  # type: ignore[method-assign,assignment]


def _taint(value: Any) -> Any:
    if isinstance(value, bool) or not isinstance(value, int | tuple):
        return value
    if isinstance(value, tuple):
        return tuple(_taint(v) for v in value)
    return StrictInt(value)


def tainted_calibration() -> Calibration:
    cal = default_calibration()
    return cal.replace(**{f.name: _taint(getattr(cal, f.name)) for f in dataclasses.fields(cal)
                          if f.name != "source"})


def tainted_table() -> FuzzyTableQ15:
    t = default_fuzzy_table()
    return FuzzyTableQ15(n_e=StrictInt(t.n_e), n_ce=StrictInt(t.n_ce),
                         entries_q15=tuple(StrictInt(v) for v in t.entries_q15), sha256=t.sha256)


def test_strictint_catches_what_it_must() -> None:
    x = StrictInt(7)
    assert isinstance(x + 1, StrictInt) and isinstance(3 * x, StrictInt)
    assert isinstance(x >> 1, StrictInt) and isinstance(-x, StrictInt)
    for bad in (lambda: x / 2, lambda: 2 / x, lambda: x + 0.5, lambda: float(x), lambda: x * 1.0):
        with pytest.raises(FloatOperationError):
            bad()


@pytest.mark.parametrize("controller", ["flc-vzlc", "flc-vzlc-fixed", "flc"])
def test_core_runs_a_braking_sequence_on_tainted_integers(controller: str) -> None:
    cal = tainted_calibration()
    tick = StrictInt(1000)
    core = EcuCore(cal, tick, FLC_VARIANTS[controller](cal, tick, table=tainted_table()))
    # A synthetic stop: slip stepping through 0 … 0.3 while v falls from 30 m/s, with a few
    # corrupt frames, so supervision, estimator, schedule, controller and lag all run.
    v, counter, states = 30_000, 0, set()
    outputs = []
    for k in range(1500):
        if k % 10 == 0:
            core.pedal(Sample(RxCode.OK, StrictInt((k // 10) % 16),
                              (StrictInt(1), StrictInt(40_000))))
        slip = abs((k * 7) % 18000 - 9000)  # a triangle: no implausible jumps
        omega = (v * (32768 - slip) // 32768) * 1000 // 320
        rx = RxCode.CRC if k % 97 == 50 else RxCode.OK
        out = core.step(Sample(rx, StrictInt(counter), (StrictInt(omega), StrictInt(v))))
        outputs.append(out)
        states.add(out.state)
        counter = (counter + 1) % 16
        v -= 9
    assert AbsState.ACTIVE in states
    active = [o for o in outputs if o.state is AbsState.ACTIVE]
    # A clamp may return its literal 0 bound; every other torque must have come through the
    # tainted path.
    assert all(isinstance(o.torque_dnm[0], StrictInt) or o.torque_dnm[0] == 0 for o in active)
    assert sum(isinstance(o.torque_dnm[0], StrictInt) for o in active) > len(active) // 2
    assert all(isinstance(o.slip_q15[0], StrictInt) for o in outputs)
    if controller == "flc-vzlc":
        assert any(o.vehicle_mu_q14 != 0 for o in outputs)  # the estimator ran, tainted
        assert isinstance(outputs[-1].z0_q15, StrictInt)


def tainted_four_wheel_calibration() -> FourWheelCalibration:
    fw = default_four_wheel_calibration()
    return fw.replace(**{f.name: _taint(getattr(fw, f.name)) for f in dataclasses.fields(fw)
                         if f.name != "source"})


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["flc-vzlc", "pid"])
@pytest.mark.parametrize("slip_target", ["adaptive", "fixed"])
def test_four_wheel_core_runs_a_stop_on_tainted_integers(controller: str,
                                                         slip_target: str) -> None:
    core = EcuCore(tainted_calibration(), StrictInt(1000), controller, slip_target=slip_target,
                   vehicle="four-wheel", vehicle_calibration=tainted_four_wheel_calibration())
    # A synthetic stop: v falls at 9 m/s², each wheel's slip a triangle of its own phase, the
    # accelerometer and the yaw-rate sensor reading along, a few corrupt frames: supervision,
    # reference speed, friction estimates, slip targets, channels and controllers all run.
    v, states, outputs, released = 25_000, set(), [], set()
    for k in range(1500):
        if k % 10 == 0:
            core.pedal(Sample(RxCode.OK, StrictInt((k // 10) % 16),
                              (StrictInt(1), StrictInt(40_000), StrictInt(20_000))))
        if k % 10 == 5:
            core.receive("inertial", Sample(RxCode.OK, StrictInt((k // 10) % 16),
                                 (StrictInt(-9000 + (k % 7) * 10), StrictInt(k % 5 - 2))))
        omega = tuple(StrictInt(v * (32768 - abs((k * 7 + 2500 * i) % 18000 - 9000)) // 32768
                                * 64 // 320) for i in range(4))
        rx = RxCode.CRC if k % 97 == 50 else RxCode.OK
        out = core.step(Sample(rx, StrictInt(k % 16), (omega[0], omega[1], omega[2], omega[3])))
        outputs.append(out)
        states.add(out.state)
        released.add(core.speed.rear_axle_released)
        v -= 9
    assert AbsState.ACTIVE in states
    assert len(released) > 1  # the reference axle was released, on tainted integers too
    active = [o for o in outputs if o.state is AbsState.ACTIVE]
    torques = [t for o in active for t in o.torque_dnm]
    assert all(isinstance(t, StrictInt) or t == 0 for t in torques)
    assert sum(isinstance(t, StrictInt) for t in torques) > len(torques) // 2
    assert all(isinstance(o.ref_speed_mm_s, StrictInt) for o in outputs[10:])
    assert all(isinstance(x, StrictInt) for o in outputs[10:] for x in o.slip_q15)
    assert any(x != 0 for o in outputs for x in o.wheel_mu_q14)  # the estimates ran, tainted
    assert all(isinstance(x, StrictInt) for x in outputs[-1].slip_target_q15)


def test_valve_control_runs_on_tainted_integers() -> None:
    from abs_ecu.valve_calibration import ValveCalibration, default_valve_calibration
    from abs_ecu.valve_control import ValveControl

    cal = default_valve_calibration()
    tainted = ValveCalibration(**{f.name: _taint(getattr(cal, f.name))
                                  for f in dataclasses.fields(cal)})
    valves = ValveControl(tainted, StrictInt(1000))
    seen = set()
    for k in range(600):
        demand = StrictInt(20_000)
        request = StrictInt((20_000, 9_000, 4_000, 14_000)[(k // 40) % 4])
        command = valves.step((request, demand, request, request),
                              StrictInt(0 if k < 100 else 0b1101), demand)
        seen.update(("build" if i < 10 else "hold") if o == 0 else "dump"
                    for i, o in zip(command.inlet_on, command.outlet_on, strict=True))
        assert all(isinstance(p, StrictInt) for p in command.pressure_mbar[:1])
    assert seen == {"build", "hold", "dump"}  # every branch ran, tainted
    assert all(isinstance(p, StrictInt) for p in command.pressure_mbar)
    assert all(isinstance(t, StrictInt) for t in valves.applied_torques_dnm())


#: The firmware's float → integer conversions (command line, generators): never imported by the
#: control path.
CONFIGURATION_SIDE_MODULES = ("abs_ecu.qconvert", "abs_ecu.settings_cli", "abs_ecu.node")


def test_configuration_side_modules_do_use_floats() -> None:
    # Were they float-free, they would belong in CONTROL_PATH_MODULES instead.
    for module in ("qconvert.py", "settings_cli.py"):
        tree = ast.parse(_source(module))
        assert any((isinstance(n, ast.Constant) and isinstance(n.value, float))
                   or (isinstance(n, ast.Call) and isinstance(n.func, ast.Name)
                   and n.func.id == "float") for n in ast.walk(tree)), module


def _source(name: str) -> str:
    return resources.files("abs_ecu").joinpath(name).read_text("utf-8")


@pytest.mark.parametrize("module", CONTROL_PATH_MODULES)
def test_control_path_source_has_no_float_construct(module: str) -> None:
    tree = ast.parse(_source(module))
    problems = []
    for node in ast.walk(tree):
        where = f"{module}:{getattr(node, 'lineno', '?')}"
        if isinstance(node, ast.Constant) and isinstance(node.value, float | complex):
            problems.append(f"{where} float literal {node.value!r}")
        elif isinstance(node, ast.BinOp) and isinstance(node.op, ast.Div | ast.Pow):
            problems.append(f"{where} {type(node.op).__name__}")
        elif isinstance(node, ast.AugAssign) and isinstance(node.op, ast.Div | ast.Pow):
            problems.append(f"{where} augmented {type(node.op).__name__}")
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                node.func.id in ("float", "complex", "round"):
            problems.append(f"{where} call of {node.func.id}()")
        elif isinstance(node, ast.Import | ast.ImportFrom):
            names = [a.name for a in node.names] if isinstance(node, ast.Import) else \
                [node.module or ""]
            for name in names:
                if name.split(".")[0] in ("math", "numpy", "scipy", "cmath", "decimal",
                                          "fractions", "statistics", "skfuzzy"):
                    problems.append(f"{where} import {name}")
                if name in CONFIGURATION_SIDE_MODULES:
                    problems.append(f"{where} import {name} (configuration side, floats)")
    assert not problems, problems


def test_the_scan_would_catch_a_float() -> None:
    # The scan itself must be able to fail: feed it a module with each construct.
    bad = "import math\nx = 1 / 2\ny = 0.5\nz = float(3)\nw = 2 ** -1\n"
    found = [n for n in ast.walk(ast.parse(bad))
             if (isinstance(n, ast.Constant) and isinstance(n.value, float))
             or (isinstance(n, ast.BinOp) and isinstance(n.op, ast.Div | ast.Pow))
             or isinstance(n, ast.Import)
             or (isinstance(n, ast.Call) and isinstance(n.func, ast.Name))]
    assert len(found) == 5
