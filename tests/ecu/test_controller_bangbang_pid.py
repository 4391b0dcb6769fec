"""The bench's extra firmware variants (bang-bang, PID): integer-only, inside the torque window."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_ecu.calibration import default_calibration
from abs_ecu.controller_bangbang import BangBangController, BangBangSettings
from abs_ecu.controller_interface import ControlInputs, SlipController
from abs_ecu.controller_pid import PidController, PidSettings
from abs_ecu.friction import FrictionEstimate

CAL = default_calibration()
TARGET = CAL.slip_target_q15
#: No valid friction estimate (these variants read none of it).
NO_ESTIMATE = FrictionEstimate(z0_q15=0)

inputs_strategy = st.builds(
    ControlInputs,
    slip_q15=st.integers(0, 32767),
    v_mm_s=st.integers(0, 100_000),
    limit_dnm=st.integers(-5, 50_000),  # also beyond the window's legal ends
    friction=st.builds(FrictionEstimate, valid=st.integers(0, 1), mu_q14=st.integers(0, 32767),
                       z0_q15=st.integers(0, 32767)),
)


@pytest.mark.parametrize("make", [
    lambda: BangBangController(CAL, 1000),
    lambda: PidController(CAL, 1000),
    lambda: PidController(CAL, 250),
])
@settings(max_examples=60, deadline=None)
@given(sequence=st.lists(inputs_strategy, min_size=1, max_size=60))
def test_every_output_is_an_int_inside_the_torque_window(
    make: Callable[[], SlipController[Any]], sequence: list[ControlInputs]
) -> None:
    controller = make()
    for inputs in sequence:
        torque = controller.step(inputs)
        assert type(torque) is int
        assert 0 <= torque <= min(max(inputs.limit_dnm, 0), CAL.torque_max_dnm)


def test_bang_bang_slews_up_below_target_and_down_above_it() -> None:
    controller = BangBangController(CAL, 1000, BangBangSettings(rate_dnm_per_ms=50))
    below = ControlInputs(TARGET - 100, 30_000, 40_000, NO_ESTIMATE)
    above = ControlInputs(TARGET + 100, 30_000, 40_000, NO_ESTIMATE)
    assert [controller.step(below) for _ in range(3)] == [50, 100, 150]
    assert [controller.step(above) for _ in range(4)] == [100, 50, 0, 0]  # held at 0
    # A 250 µs tick slews a quarter as far per tick, so the rate per ms is the same.
    quarter = BangBangController(CAL, 250, BangBangSettings(rate_dnm_per_ms=40))
    assert quarter.step_dnm * 4 == 40


def test_bang_bang_never_passes_the_driver_demand() -> None:
    controller = BangBangController(CAL, 1000)
    for _ in range(100):
        torque = controller.step(ControlInputs(0, 30_000, 120, NO_ESTIMATE))
    assert torque == 120


def _float_increment(pid: PidController, e0: int, e1: int, e2: int, v_mm_s: int) -> float:
    """The velocity-form PID in float on the same integer gains: the reference."""
    p = pid.settings
    v_s = min(max(v_mm_s, p.speed_min_mm_s), p.speed_ref_mm_s)
    acc = pid.a0_q8 * e0 + pid.a1_q8 * e1 + pid.a2_q8 * e2
    return acc * v_s / (p.speed_ref_mm_s * 2.0**23)


@settings(max_examples=200, deadline=None)
@given(
    errors=st.lists(st.integers(-3000, 3000), min_size=3, max_size=40),
    v_mm_s=st.integers(0, 60_000),
)
def test_pid_increments_round_the_float_reference_to_the_nearest_lsb(
    errors: list[int], v_mm_s: int
) -> None:
    pid = PidController(CAL, 1000)
    pid.torque_dnm = 20_000  # mid-window, so no clamping interferes
    history = [errors[0], errors[0]]  # the first step takes the past errors equal to it
    for error in errors:
        before = pid.torque_dnm
        after = pid.step(ControlInputs(TARGET - error, v_mm_s, 40_000, NO_ESTIMATE))
        expected = _float_increment(pid, error, history[-1], history[-2], v_mm_s)
        history.append(error)
        if 0 < after < 40_000:
            assert abs((after - before) - expected) <= 0.5 + 1e-9


def test_pid_gains_fold_as_cmsis_arm_pid_init() -> None:
    pid = PidController(CAL, 1000, PidSettings(kp_dnm=100, ki_dnm_per_s=2000, kd_dnm_us=3000))
    # Q8: Kp = 100·256, Ki·Δt = 2000·0.001·256 = 512, Kd/Δt = 3000/1000·256 = 768.
    assert (pid.a0_q8, pid.a1_q8, pid.a2_q8) == (25600 + 512 + 768, -25600 - 1536, 768)


def test_pid_first_step_after_reset_has_no_proportional_or_derivative_kick() -> None:
    pid = PidController(CAL, 1000)
    pid.reset(40_000)
    error = 1000
    first = pid.step(ControlInputs(TARGET - error, 30_000, 40_000, NO_ESTIMATE))
    ki_dt_q8 = pid.a0_q8 + pid.a1_q8 + pid.a2_q8  # (A0 + A1 + A2) = Ki·Δt
    assert first == CAL.prefill_dnm + round(ki_dt_q8 * error / 2.0**23)


def test_pid_reset_forgets_its_history() -> None:
    pid = PidController(CAL, 1000)
    first = [pid.step(ControlInputs(0, 30_000, 40_000, NO_ESTIMATE)) for _ in range(5)]
    pid.reset()
    again = [pid.step(ControlInputs(0, 30_000, 40_000, NO_ESTIMATE)) for _ in range(5)]
    assert first == again


def test_bad_calibrations_are_refused() -> None:
    with pytest.raises(ValueError, match="rate_dnm_per_ms"):
        BangBangSettings(rate_dnm_per_ms=0)
    with pytest.raises(ValueError, match="kp_dnm"):
        PidSettings(kp_dnm=-1)
    with pytest.raises(ValueError, match="speed_min_mm_s"):
        PidSettings(speed_min_mm_s=40_000)


def test_the_bench_runs_a_variant_with_its_settings_in_process_and_as_a_node() -> None:
    from abs_bench.errors import BenchError
    from abs_bench.runs.controllers import ecu_spec, make_ecu_app
    from abs_ecu import node
    from abs_ecu.app import EcuApp

    spec = ecu_spec("pid", settings={"kp_dnm": 50000})
    assert spec is not None
    app = spec.make_app(0.001)
    assert isinstance(app, EcuApp) and app.core.controllers[0].settings == PidSettings(kp_dnm=50000)
    args = node.build_parser().parse_args(spec.node_command[1:])
    assert node.SETTINGS_OPTIONS.overrides(args, "pid") == {"kp_dnm": 50000}
    c_app = make_ecu_app("bang-bang", 0.001, "c", {"rate_dnm_per_ms": 80})
    assert c_app.core.snapshot()["controllers[0].bangbang.torque_dnm"] == 0
    with pytest.raises(BenchError, match="kp_dnm"):
        make_ecu_app("pid", 0.001, settings={"kp_dnm": -1})
    with pytest.raises(BenchError, match=r"unknown \['z0_q15'\]"):
        ecu_spec("pid", settings={"z0_q15": 27000})
