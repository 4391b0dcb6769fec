"""The firmware core on its own: slip, state machine, fault bounds, recovery, command bounds.

Everything here drives :class:`abs_ecu.core.EcuCore` with integer samples directly (no codec,
no plant), so each test pins one rule of the supervision or the mode machine.
"""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from abs_bench.firmware import cdiff
from abs_ecu.calibration import Calibration, default_calibration
from abs_ecu.codes import AbsState, FaultCode, RxCode
from abs_ecu.core import EcuCore, slip_q15
from abs_ecu.supervision import Sample
from abs_ecu.variants import CONTROLLER_TABLE

V_MM_S = 30_000
RADIUS_MM = 320
OMEGA_ROLLING = V_MM_S * 1000 // RADIUS_MM  # mrad/s of a free-rolling wheel at 30 m/s
FULL_PEDAL_DNM = 40_000


Driver = cdiff.Driver


def active_core(controller: str = "flc-vzlc") -> tuple[EcuCore, Driver]:
    core = EcuCore(default_calibration(), 1000, controller)
    drv = Driver(core)
    out = drv.tick()
    assert out.state is AbsState.ACTIVE
    return core, drv


# -- slip ---------------------------------------------------------------------------------------

def test_slip_of_rolling_locked_and_slow_wheels() -> None:
    assert slip_q15(OMEGA_ROLLING, V_MM_S, RADIUS_MM, 500) in (0, 1)
    assert slip_q15(0, V_MM_S, RADIUS_MM, 500) == 32767
    # 10 % slip: r·ω = 0.9·v.
    assert abs(slip_q15(OMEGA_ROLLING * 9 // 10, V_MM_S, RADIUS_MM, 500) - 3277) <= 2
    assert slip_q15(0, 499, RADIUS_MM, 500) == 0  # below the minimum speed
    assert slip_q15(2 * OMEGA_ROLLING, V_MM_S, RADIUS_MM, 500) == 0  # wheel faster than car


@given(st.integers(0, 1_000_000), st.integers(0, 100_000))
def test_slip_stays_in_q15_range(omega: int, v: int) -> None:
    lam = slip_q15(omega, v, RADIUS_MM, 500)
    assert 0 <= lam <= 32767
    # The numerator must fit the uint32 the docstring promises.
    assert max(0, v) << 15 < 2**32


# -- state machine ------------------------------------------------------------------------------

def test_standby_without_demand_passes_zero() -> None:
    core = EcuCore(default_calibration(), 1000)
    drv = Driver(core, pedal_dnm=0)
    for out in drv.run(30):
        assert out.state is AbsState.STANDBY  # type: ignore[attr-defined]
        assert out.torque_dnm[0] == 0 and out.active_mask == 0  # type: ignore[attr-defined]


def test_active_then_standby_on_release_then_low_speed_off() -> None:
    _core, drv = active_core()
    out = drv.tick()
    assert out.active_mask == 1
    drv.pedal_dnm = 0
    outs = list(drv.run(20))
    assert outs[-1].state is AbsState.STANDBY  # type: ignore[attr-defined]
    assert outs[-1].torque_dnm[0] == 0  # type: ignore[attr-defined]
    # Braking from below the 1.11 m/s cut-out (a fresh core: a jump there is implausible).
    slow = Driver(EcuCore(default_calibration(), 1000))
    slow.v, slow.omega = 1100, 1100 * 1000 // RADIUS_MM
    outs = list(slow.run(20))
    assert outs[-1].state is AbsState.LOW_SPEED_OFF  # type: ignore[attr-defined]
    assert outs[-1].torque_dnm[0] == FULL_PEDAL_DNM  # type: ignore[attr-defined]
    assert outs[-1].active_mask == 0  # type: ignore[attr-defined]


def test_active_goes_low_speed_off_at_cut_out_and_stays_until_release() -> None:
    core2 = EcuCore(default_calibration(), 1000)
    d2 = Driver(core2)
    v = 3000
    d2.v, d2.omega = v, v * 1000 // RADIUS_MM
    states = []
    for _ in range(200):
        v -= 15
        d2.v, d2.omega = v, v * 1000 // RADIUS_MM
        states.append(d2.tick().state)
    assert states[0] is AbsState.ACTIVE
    first_off = states.index(AbsState.LOW_SPEED_OFF)
    assert 3000 - 15 * (first_off + 1) <= 1110 < 3000 - 15 * first_off
    assert all(s is AbsState.LOW_SPEED_OFF for s in states[first_off:])


# -- fault bounds ------------------------------------------------------------------------------

def ticks_to_fault(drv: Driver, **bad: object) -> int:
    for n in range(1, 200):
        if drv.tick(**bad).state is AbsState.FAULT:  # type: ignore[arg-type]
            return n
    raise AssertionError("no fault within 200 ticks")


@pytest.mark.parametrize(
    ("rx", "code"),
    [
        (RxCode.CRC, FaultCode.WHEEL_SPEED_CRC),
        (RxCode.LENGTH, FaultCode.WHEEL_SPEED_LENGTH),
        (RxCode.RANGE, FaultCode.WHEEL_SPEED_IMPLAUSIBLE),
    ],
)
def test_wheel_speed_frame_errors_fault_on_third_tick(rx: RxCode, code: FaultCode) -> None:
    core, drv = active_core()
    assert ticks_to_fault(drv, rx=rx) == 3
    assert core.fault_code is code
    out = drv.tick(rx=rx)
    assert out.torque_dnm[0] == FULL_PEDAL_DNM and out.active_mask == 0  # passive: demand passes


def test_repeated_counter_faults_on_third_tick() -> None:
    core, drv = active_core()
    stuck = drv.ws_counter - 1
    assert ticks_to_fault(drv, counter=stuck % 16) == 3
    assert core.fault_code is FaultCode.WHEEL_SPEED_COUNTER
    assert core.outputs.counters.streams[0].counter == 3


def test_lost_frames_degrade_instead_of_faulting() -> None:
    """A counter gap is loss, judged by the reception window (ecu/e2e_window.py), not a fault."""
    core, drv = active_core()
    assert drv.tick(counter=(drv.ws_counter + 3) % 16).state is AbsState.ACTIVE  # 3 lost
    assert not core.supervisor.degraded
    core2, drv2 = active_core()
    assert drv2.tick(counter=(drv2.ws_counter + 9) % 16).state is AbsState.ACTIVE  # 9 lost
    assert core2.supervisor.degraded and core2.fault_code is FaultCode.NONE


def test_implausible_wheel_speed_step_faults_on_third_tick() -> None:
    core, drv = active_core()
    # 50 rad/s in a tick: more than 3000 rad/s² allows even after the hold of a few ticks.
    assert ticks_to_fault(drv, omega=OMEGA_ROLLING + 50_000) == 3
    assert core.fault_code is FaultCode.WHEEL_SPEED_IMPLAUSIBLE


def test_wheel_much_faster_than_car_is_implausible() -> None:
    core, drv = active_core()
    assert ticks_to_fault(drv, omega=OMEGA_ROLLING * 2, v=V_MM_S) == 3
    assert core.fault_code is FaultCode.WHEEL_SPEED_IMPLAUSIBLE


def test_isolated_errors_one_in_five_never_fault() -> None:
    core, drv = active_core()
    for k in range(2000):
        out = drv.tick(rx=RxCode.CRC if k % 5 == 0 else RxCode.OK)
        assert out.state is AbsState.ACTIVE
    assert core.outputs.counters.streams[0].crc == 255  # 400 errors, saturated at 8 bits


@pytest.mark.parametrize("rx", [RxCode.CRC, RxCode.LENGTH, RxCode.RANGE],
                         ids=["crc", "length", "range"])
def test_isolated_pedal_errors_one_in_five_never_fault(rx: RxCode) -> None:
    """A bad pedal frame is one error: the good frame after it is not a counter jump too."""
    core, drv = active_core()
    for k in range(2000):
        if k % 10 == 0:
            drv.pedal(rx=rx if k % 50 == 0 else RxCode.OK)
        out = drv.tick(pedal=False)
        assert out.state is AbsState.ACTIVE
    assert core.outputs.counters.streams[1].errors == 40  # every 5th of 200 pedal frames, once each


def test_watchdog_faults_at_once_but_not_before_the_first_frame() -> None:
    core = EcuCore(default_calibration(), 1000)
    assert core.watchdog().state is AbsState.STANDBY  # nothing seen yet: not a fault
    core, _drv = active_core()
    out = core.watchdog()
    assert out.state is AbsState.FAULT and out.fault_code is FaultCode.WHEEL_SPEED_TIMEOUT
    assert out.counters.streams[0].timeouts == 1


@pytest.mark.parametrize(
    ("rx", "code"),
    [
        (RxCode.CRC, FaultCode.PEDAL_CRC),
        (RxCode.LENGTH, FaultCode.PEDAL_LENGTH),
        (RxCode.RANGE, FaultCode.PEDAL_IMPLAUSIBLE),
    ],
)
def test_pedal_frame_errors_fault_on_third_pedal_frame(rx: RxCode, code: FaultCode) -> None:
    core, drv = active_core()
    for frame in range(1, 4):
        drv.pedal(rx=rx)
        out = drv.tick(pedal=False)
        assert (out.state is AbsState.FAULT) == (frame == 3)
    assert core.fault_code is code


def test_pedal_counter_and_plausibility_faults() -> None:
    core, drv = active_core()
    stale = (drv.pedal_counter - 1) % 16
    for _ in range(3):
        drv.pedal(counter=stale)  # the last frame's counter, again and again
    assert drv.tick(pedal=False).state is AbsState.FAULT
    assert core.fault_code is FaultCode.PEDAL_COUNTER
    core, drv = active_core()
    for _ in range(3):
        drv.pedal(applied=0)  # switch says released, demand says 4000 N·m
    assert drv.tick(pedal=False).state is AbsState.FAULT
    assert core.fault_code is FaultCode.PEDAL_IMPLAUSIBLE


def test_pedal_timeout_after_fifty_ticks_without_a_valid_frame() -> None:
    core, drv = active_core()  # its pedal frame came at tick 0
    states = [drv.tick(pedal=False).state for _ in range(60)]
    # The 50th tick after the last valid frame, when the 5th pedal frame in a row is missing.
    assert states.index(AbsState.FAULT) + 1 == 50
    assert core.fault_code is FaultCode.PEDAL_TIMEOUT
    assert core.outputs.counters.streams[1].timeouts == 1


# -- recovery ----------------------------------------------------------------------------------

def test_communication_fault_heals_after_one_second_valid_with_brake_released() -> None:
    core, drv = active_core()
    ticks_to_fault(drv, rx=RxCode.CRC)
    # Valid inputs but the brake still applied: stays passive, however long.
    assert all(o.state is AbsState.FAULT for o in drv.run(1500))  # type: ignore[attr-defined]
    drv.pedal_dnm = 0
    # Valid for 1 s already: heals on the first tick after the next pedal frame says released.
    assert AbsState.STANDBY in [drv.tick().state for _ in range(10)]
    assert core.fault_code is FaultCode.NONE

    core, drv = active_core()
    ticks_to_fault(drv, rx=RxCode.CRC)
    drv.pedal_dnm = 0
    states = [drv.tick().state for _ in range(1100)]
    # Released at once: it takes the 1000 ticks (1 s) of valid inputs.
    assert states.index(AbsState.STANDBY) + 1 == 1000
    assert core.outputs.counters.fault_entries == 1
    drv.pedal_dnm = FULL_PEDAL_DNM
    assert [drv.tick() for _ in range(11)][-1].state is AbsState.ACTIVE


def test_plausibility_fault_is_latched_until_power_cycle() -> None:
    core, drv = active_core()
    ticks_to_fault(drv, omega=OMEGA_ROLLING * 2)
    assert core.fault_code in core.supervisor.latched_faults
    drv.pedal_dnm = 0
    assert all(o.state is AbsState.FAULT for o in drv.run(3000))  # type: ignore[attr-defined]
    fresh = EcuCore(default_calibration(), 1000)  # a power cycle
    assert Driver(fresh).tick().state is AbsState.ACTIVE


# -- command bounds ---------------------------------------------------------------------------

sample = st.builds(
    Sample,
    rx=st.sampled_from(list(RxCode)),
    counter=st.integers(-1, 15),
    values=st.tuples(st.integers(0, 1_000_000), st.integers(0, 100_000)),
)
pedal = st.builds(
    Sample,
    rx=st.sampled_from(list(RxCode)),
    counter=st.integers(-1, 15),
    values=st.tuples(st.integers(0, 1), st.integers(0, 40_000)),
)


@pytest.mark.slow
@settings(max_examples=150, deadline=None)
@given(
    st.sampled_from(["flc-vzlc", "flc-vzlc-fixed", "flc"]),
    st.lists(st.tuples(st.one_of(st.none(), pedal), sample), min_size=1, max_size=300),
)
def test_command_never_exceeds_demand_or_t_max(controller: str, steps: list) -> None:  # type: ignore[type-arg]
    core = EcuCore(default_calibration(), 1000, controller)
    for maybe_pedal, ws in steps:
        if maybe_pedal is not None:
            core.pedal(maybe_pedal)
        out = core.step(ws)
        demand = core.supervisor.values("pedal")[1]
        assert 0 <= out.torque_dnm[0] <= min(40_000, demand)
        assert isinstance(out.torque_dnm[0], int)
        assert out.active_mask == (1 if out.state is AbsState.ACTIVE else 0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 40_000), st.integers(0, 32767),
                          st.integers(1200, 40_000)), min_size=1, max_size=400))
def test_controller_output_within_window_over_arbitrary_slip_and_demand(steps: list) -> None:  # type: ignore[type-arg]
    # Valid, plausible-looking frames but arbitrary slip and demand: the ACTIVE path itself.
    cal: Calibration = default_calibration().replace(
        omega_noise_mrad_s=1 << 29, vehicle_noise_mm_s=1 << 29, wheel_overspeed_mm_s=1 << 29)
    core = EcuCore(cal, 1000)
    counter = 0
    for k, (demand, slip, v) in enumerate(steps):
        if k % 10 == 0:
            core.pedal(Sample(RxCode.OK, (k // 10) % 16, (1 if demand else 0, demand)))
        omega = (v * (32768 - slip) >> 15) * 1000 // RADIUS_MM
        out = core.step(Sample(RxCode.OK, counter, (omega, v)))
        counter = (counter + 1) % 16
        assert 0 <= out.torque_dnm[0] <= min(40_000, core.supervisor.values("pedal")[1])


# -- input filters and gain schedule of the fuzzy PI ---------------------------------------


def test_lpf_shift_is_the_power_of_two_at_or_below_the_time_constant() -> None:
    from abs_ecu.controller import lpf_shift_for

    assert lpf_shift_for(0, 1000) == 0
    assert lpf_shift_for(1000, 1000) == 0
    assert lpf_shift_for(2000, 1000) == 1
    assert lpf_shift_for(4000, 1000) == 2
    assert lpf_shift_for(7999, 1000) == 2
    assert lpf_shift_for(4000, 2000) == 1
    assert lpf_shift_for(10**9, 1000) == 8


@given(st.integers(0, 32767))
@settings(max_examples=60, deadline=None)
def test_filters_have_unit_dc_gain(slip: int) -> None:
    """A constant slip: E_lpf converges to E and CE_lpf to 0, within the rounding's dead band.

    Round-to-nearest leaves y within 2^(n−1) guard LSB of a constant x (the update rounds to
    0 there): at most 2/256 of a Q15 LSB for n = 2, which the guard bits make negligible.
    """
    from abs_ecu.controller import FILTER_GUARD_BITS, FuzzyPi

    cal = default_calibration()
    pi = FuzzyPi(cal, 1000)
    pi.filter_inputs_q23(cal.slip_target_q15)
    for _ in range(400):
        e, ce = pi.filter_inputs_q23(slip)
    expected = max(-32768, min(32767, cal.slip_target_q15 - slip)) << FILTER_GUARD_BITS
    assert abs(e - expected) <= (1 << pi.slip_lpf_shift) >> 1
    assert abs(ce) <= (1 << pi.ce_lpf_shift) >> 1


def test_scheduled_gains_are_conservative_until_valid_and_interpolate_between() -> None:
    from abs_ecu.controller import scheduled_gains

    cal = default_calibration().replace(
        e_gain_q8=2560, ce_gain_q8=256000, du_gain_dnm_per_ms=50,
        gain_schedule=((4000, 2560, 256000, 30), (8000, 3584, 179200, 50)),
    )
    assert scheduled_gains(0, cal) == (2560, 256000, 50)  # no valid estimate
    assert scheduled_gains(1000, cal) == (2560, 256000, 30)  # flat below the first point
    assert scheduled_gains(6000, cal) == (3072, 217600, 40)  # half-way
    assert scheduled_gains(20000, cal) == (3584, 179200, 50)  # flat above the last
    assert scheduled_gains(5000, cal.replace(gain_schedule=())) == (2560, 256000, 50)


def test_gain_change_is_bumpless() -> None:
    """Velocity form: a new gain set changes the increments, not the integrator or the output."""
    from abs_ecu.controller import FlcVzlcController
    from abs_ecu.controller_interface import ControlInputs
    from abs_ecu.friction import FrictionEstimate

    cal = default_calibration().replace(
        gain_schedule=((4000, 3584, 179200, 80), (8000, 3584, 179200, 80)),
    )
    ctl = FlcVzlcController(cal, 1000)
    ctl.reset(40_000)
    z0 = ctl.z0_in_use_q15
    for _ in range(50):
        ctl.step(ControlInputs(cal.slip_target_q15 - 300, 30_000, 40_000,
                               FrictionEstimate(z0_q15=z0, mu_q14=0)))
    integrator, output = ctl.integrator_q8, ctl.output_dnm
    # The same slip once more, on the old gains and on new ones: the step from the previous
    # state is one increment either way, and the integrator never restarts.
    ctl.step(ControlInputs(cal.slip_target_q15, 30_000, 40_000,
                           FrictionEstimate(valid=1, z0_q15=z0, mu_q14=6000)))
    assert ctl.gains == (3584, 179200, 80)
    assert abs(ctl.integrator_q8 - integrator) <= ctl.fuzzy.du_gain_q8
    assert abs(ctl.output_dnm - output) <= 2 * (ctl.fuzzy.du_gain_q8 >> 8) + 2
    # A reset (new ABS cycle) goes back to the conservative gains.
    ctl.reset(40_000)
    assert ctl.gains == (cal.e_gain_q8, cal.ce_gain_q8, cal.du_gain_dnm_per_ms)


# -- first build (ecu/first_build.py) -----------------------------------------------------------


def test_first_build_model_stage_holds_the_area_its_time_constant_says() -> None:
    """A held step through one stage leaves τ·step of area above the output (the prediction's
    basis), within the rounding of the integer stage."""
    from abs_ecu.first_build import model_alpha_q15
    from abs_ecu.q15 import rshift_round

    for tau_us, tick_us in ((3575, 1000), (14300, 1000), (7150, 500)):
        alpha = model_alpha_q15(tau_us, tick_us)
        y, area = 0, 0
        for _ in range(40 * tau_us // tick_us):
            y += rshift_round((40_000 - y) * alpha, 15)
            area += (40_000 - y) * tick_us
        # Each tick's rounding leaves y at most half an LSB of α·Δ from the exact stage: the
        # area differs by well under 1 % at these τ.
        assert abs(area - tau_us * 40_000) <= 0.01 * tau_us * 40_000
    assert model_alpha_q15(0, 1000) == 1 << 15  # τ = 0: no lag


def _first_build(**changes: int) -> object:
    from abs_ecu.first_build import FirstBuild

    build = FirstBuild(default_calibration().replace(**changes), 1000)
    build.reset()
    return build


def test_first_build_end_slip_counts_the_pipeline_and_the_slip_rate() -> None:
    """At rest with an empty pipeline the command is the pre-fill floor plus the approach term
    K·λ_d/T_h; a pipeline full of torque (dead-time stages above the applied) lowers it."""
    from abs_ecu.first_build import FirstBuild

    cal = default_calibration()
    build = _first_build()
    assert isinstance(build, FirstBuild)
    k = build.inertia_dnm_s(V_MM_S)
    assert k == cal.wheel_inertia_g_m2 * V_MM_S // (100 * cal.wheel_radius_mm)  # 150 N·m·s
    first = build.step(0, V_MM_S, 40_000)
    approach = k * cal.slip_target_q15 * 1_000_000 // (cal.first_build_approach_ms * 1000 << 15)
    assert abs(first - (cal.prefill_dnm + approach)) <= 1
    # Torque the applied torque has not seen yet: its area is worth slip τ·ΔT/K, which the
    # command subtracts at the approach's rate K/T_h.
    full = _first_build()
    assert isinstance(full, FirstBuild)
    for i in range(3):
        full.state.model_dnm[i] = 10_000
    cmd = full.step(0, V_MM_S, 40_000)
    # Stages 1–3 hold 1000 N·m, stage 4 and the lag nothing: the area above the applied torque
    # is (τ₁ + τ₂ + τ₃)·1000 N·m, the slip to come that over K.
    pending = sum(full.stage_tau_us[:3]) * 10_000 / (k * 1e6)
    expected = cal.prefill_dnm + approach - k * pending * 1e6 / (cal.first_build_approach_ms
                                                                   * 1000)
    assert cmd < first
    assert abs(cmd - max(0.0, expected)) <= 2


def test_first_build_hands_over_once_inside_the_band_or_at_the_time_out() -> None:
    from abs_ecu.first_build import FirstBuild

    cal = default_calibration()
    target = cal.slip_target_q15
    build = _first_build()
    assert isinstance(build, FirstBuild)
    # Slip at the target, at rest, nothing pending: the phase ends on this very tick.
    build.state.model_dnm[:] = [cal.prefill_dnm] * len(build.state.model_dnm)
    build.step(target, V_MM_S, 40_000)
    assert not build.running()
    # Far from the target it runs until the time-out, then stops for the cycle.
    build = _first_build(first_build_max_ms=5)
    assert isinstance(build, FirstBuild)
    for _ in range(5):
        assert build.running()
        build.step(0, V_MM_S, 40_000)
    assert not build.running()
    build.reset()
    assert build.running()
    # first_build_max_ms = 0 switches the phase off.
    off = _first_build(first_build_max_ms=0)
    assert isinstance(off, FirstBuild) and not off.enabled and not off.running()


def test_without_first_build_the_core_starts_from_the_prefill() -> None:
    cal = default_calibration().replace(first_build_max_ms=0)
    core = EcuCore(cal, 1000)
    core.pedal(Sample(RxCode.OK, 0, (1, 40_000)))
    omega = V_MM_S * 1000 // RADIUS_MM
    out = core.step(Sample(RxCode.OK, 0, (omega, V_MM_S)))
    assert out.state is AbsState.ACTIVE
    assert not core.entry.builds[0].running()
    assert abs(out.torque_dnm[0] - cal.prefill_dnm) <= 60  # the pre-fill plus one increment


@pytest.mark.parametrize("variant", list(CONTROLLER_TABLE))
def test_start_from_is_bumpless_for_every_variant(variant: str) -> None:
    """After start_from(T) at the target slip the next output is T within one increment."""
    from abs_ecu.controller_interface import ControlInputs
    from abs_ecu.friction import FrictionEstimate
    from abs_ecu.variants import make_controller

    cal = default_calibration()
    ctl = make_controller(variant, cal, 1000)
    for torque in (2400, 15_000, 39_000):
        ctl.reset(40_000)
        ctl.start_from(40_000, torque)
        estimate = FrictionEstimate(z0_q15=cal.z0_default_q15)
        out = ctl.step(ControlInputs(cal.slip_target_q15, V_MM_S, 40_000, estimate))
        # One tick's increment: bang-bang's fixed step; the PI's and the PID's rounding (at
        # E = 0 they add nothing but the lag's and the integrator's rounding).
        bound = max(20, getattr(ctl, "step_dnm", 0))
        assert abs(out - torque) <= bound, (variant, torque, out)
    # The window holds even if the torque handed over does not fit it.
    ctl.start_from(10_000, 39_000)
    out = ctl.step(ControlInputs(cal.slip_target_q15, V_MM_S, 10_000,
                                 FrictionEstimate(z0_q15=cal.z0_default_q15)))
    assert 0 <= out <= 10_000


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 40_000), st.integers(0, 32767),
                          st.integers(0, 100_000)), min_size=1, max_size=300))
def test_first_build_output_within_demand_and_t_max(steps: list) -> None:  # type: ignore[type-arg]
    """The first build at its most aggressive calibration, fed arbitrary slip and speed."""
    from abs_ecu.first_build import FirstBuild

    cal = default_calibration().replace(first_build_max_ms=10_000, first_build_approach_ms=1,
                                        first_build_secant_share_q8=1023,
                                        first_build_rate_shift=0, first_build_exit_band_q15=1)
    build = FirstBuild(cal, 1000)
    build.reset()
    for limit, slip, v in steps:
        out = build.step(slip, v, limit)
        assert 0 <= out <= min(limit, cal.torque_max_dnm)
        assert all(0 <= m <= cal.torque_max_dnm for m in build.state.model_dnm)
        assert -32768 <= build.state.slip_rate_q19 <= 32767


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 40_000), st.integers(0, 32767),
                          st.integers(1200, 40_000)), min_size=1, max_size=400))
def test_core_command_within_window_with_the_first_build_throughout(steps: list) -> None:  # type: ignore[type-arg]
    cal: Calibration = default_calibration().replace(
        omega_noise_mrad_s=1 << 29, vehicle_noise_mm_s=1 << 29, wheel_overspeed_mm_s=1 << 29,
        first_build_max_ms=10_000, first_build_exit_band_q15=1, first_build_approach_ms=1)
    core = EcuCore(cal, 1000)
    counter = 0
    for k, (demand, slip, v) in enumerate(steps):
        if k % 10 == 0:
            core.pedal(Sample(RxCode.OK, (k // 10) % 16, (1 if demand else 0, demand)))
        omega = (v * (32768 - slip) >> 15) * 1000 // RADIUS_MM
        out = core.step(Sample(RxCode.OK, counter, (omega, v)))
        counter = (counter + 1) % 16
        assert 0 <= out.torque_dnm[0] <= min(40_000, core.supervisor.values("pedal")[1])
