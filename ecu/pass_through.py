"""The four-wheel car's entry policy: each channel's pass-through, enter, dump and exit cycle.

A production ABS does not build the brake pressure itself: the driver's pressure passes through
until a wheel shows that the road cannot take it. So in ACTIVE each channel starts in
*pass-through* (command = the driver's demand, within the yaw window, ramped at
``pass_build_dnm_per_ms``) and **enters** *control* once its slip reaches ``entry_slip_share`` of
its target (:meth:`PassThroughEntry._enter`: the road classified from the wheel's torque
balance, the controller started from ``entry_torque_share`` of the torque that holds that road).
Under control it **dumps** (:meth:`PassThroughEntry._dump`) when the slip runs far past its target
and still rises, and **exits** back to the pass-through ramp when, for ``exit_ms``, the slip
stays far below its target, or stays below half of it while every wheel's torque balance shows
more friction than its class can give (:meth:`PassThroughEntry._grippier`): a grippier road.
It exits only above ``exit_min_speed_mm_s``, unless it has dumped since its entry: a dump leaves
the slipperiest class's torque, which nothing else takes back up below that speed. A channel that
has not dumped exits sooner, after ``exit_jump_ms``, when its wheels' torque balance shows far
more friction than its class's curve gives at their slip (:meth:`PassThroughEntry._jump_shown`):
a μ-jump to a grippier road, which its rebuild climbs at the first cycle's rate (a road it has
not met), up to the torque that holds the grippiest class's highest μ (no road takes more, so
the dead time's pipeline cannot overshoot beyond that). A channel that has dumped does the same,
without waiting out the dump's hold-off, when its slip falls far below its target while the
least μ its wheels' torque balance read past the target since the dump lies above all the
slipperiest class can give (:meth:`PassThroughEntry._dump_outgripped`: the dump left that
class's torque on a grippier road, dry asphalt → wet asphalt); its rebuild climbs at the first
cycle's rate only up to the torque that holds that least μ (what the road has shown it takes,
even past its peak).
A dumped channel also exits so, with its slip back below the target, once its wheels' friction
windows have classified the road grippier than the one in force at the dump
(:meth:`PassThroughEntry._reclassified`); the rebuild climbs up to the torque that holds what the
new class gives at the target. Without it the dump's torque stayed until the slip fell to a
quarter of the target, which a reference estimate a few per cent high never lets it reach: the
controller, its integrator bounded by the front axle's yaw window, then climbs back at a crawl
(the hostile car's adhesion test on dry asphalt: 1.8 s from 250 to 1100 N·m, z_AL 0.462).
After an entry or a dump it holds off another for ``reentry_hold_ms``; so does the reference
axle's release, for every front channel, except for a wheel still slipping on into a lock.

The entry reads each wheel's torque balance from the observer
(:class:`abs_ecu.wheel_friction.TorqueBalance`), which this policy therefore needs. The
controllers regulate to the calibration's λ_d; the slip they are handed is shifted by the
adaptive target (:func:`abs_ecu.slip_target.shift_slip_q15`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, cast

from abs_ecu.calibration import Calibration
from abs_ecu.controller_interface import ControlInputs
from abs_ecu.four_wheel_calibration import FourWheelCalibration
from abs_ecu.intmath import pwl_interpolate
from abs_ecu.policies import EntryPolicy
from abs_ecu.q15 import Q15_FRAC_BITS, sat_range
from abs_ecu.slip_target import CLASS_UNKNOWN, nearest_class, shift_slip_q15
from abs_ecu.snapshot import state_fields
from abs_ecu.wheel_friction import TorqueBalance, braking_accel_mm_s2, friction_q14, hold_torque_dnm

if TYPE_CHECKING:
    from abs_ecu.core import EcuCore
    from abs_ecu.friction import FrictionEstimate

#: A channel's phase in an ABS cycle.
PASS_THROUGH = 0
CONTROL = 1
#: A slip this deep (0.9) counts as locking, whether it still rises or not.
LOCKING_SLIP_Q15 = 29491
#: What a rebuild follows (ChannelState.jumped): an ordinary exit, an exit on a μ-jump, an exit
#: on a μ-jump after a dump.
JUMP_NONE = 0
JUMP_GRIP = 1
JUMP_DUMPED = 2
#: ChannelState.dump_mu_q14 before any reading since the dump.
DUMP_MU_NONE = 0xFFFF


@dataclass(slots=True)
class ChannelState:
    """One channel's cycle (C widths in the comments)."""

    phase: int = PASS_THROUGH  # uint8
    ramp_dnm: int = 0  # uint16: the pass-through ramp
    hold_off: int = 0  # uint8: ticks before another start may happen
    low_ticks: int = 0  # uint8: ticks the slip has stayed far below its target
    last_slip_q15: int = 0  # int16: the channel's slip the tick before
    entered: int = 0  # uint8: has been under control in this ABS cycle
    dumped: int = 0  # uint8: under control since a dump (its torque the slipperiest class's)
    jump_ticks: int = 0  # uint8: ticks of the exit's count that showed a μ-jump
    jumped: int = 0  # uint8: what this rebuild follows (JUMP_NONE, JUMP_GRIP, JUMP_DUMPED)
    dump_mu_q14: int = 0  # uint16: the least torque-balance μ read past the target since a dump
    dump_class: int = 0  # uint8: the slipperiest class in force on the channel's wheels at the dump

    C_SIZE_BYTES = 1 + 2 + 1 + 1 + 2 + 1 + 1 + 1 + 1 + 2 + 1


class PassThroughEntry(EntryPolicy):
    """The pass-through cycle of every channel (module docstring).

    Parameters
    ----------
    fw : FourWheelCalibration
        The vehicle's own calibration: the pass-through cycle's figures, the surface classes.
    calibration : Calibration
        The wheels' (front) calibration: T_max, λ_d, gravity.
    tick_us : int > 0 [µs]
    channels : int >= 1
    """

    c_member = "pass_through"

    def __init__(self, fw: FourWheelCalibration, calibration: Calibration, tick_us: int,
                 channels: int) -> None:
        self.fw = fw
        self.calibration = calibration
        self.classes = fw.surface_classes()
        #: The highest μ of each class's curve (Q14): more than this proves a grippier road.
        self.class_tops_q14 = tuple(max(mu for _, mu in c.curve) for c in self.classes)
        front_rate = (fw.pass_build_dnm_per_ms * tick_us // 1000 if fw.pass_build_dnm_per_ms > 0
                      else calibration.torque_max_dnm)
        #: The pass-through ramp per tick, front and rear (the rear's scaled as its gains).
        self.pass_rate_per_tick = (
            front_rate, max(1, (front_rate * fw.rear_gain_share_q15) >> Q15_FRAC_BITS))
        self.reentry_hold_ticks = min(255, fw.ticks(fw.reentry_hold_ms * 1000, tick_us))
        self.exit_ticks = min(255, fw.ticks(fw.exit_ms * 1000, tick_us))
        self.jump_ticks = min(255, fw.ticks(fw.exit_jump_ms * 1000, tick_us))
        #: The highest μ any class's curve reaches (Q14): a rebuild after a μ-jump climbs at
        #: the first cycle's rate up to the torque that holds it.
        self.grip_top_q14 = max(self.class_tops_q14)
        self.channels = [ChannelState() for _ in range(channels)]
        self.state_c_size_bytes = channels * ChannelState.C_SIZE_BYTES

    def snapshot(self, prefix: str) -> dict[str, int]:
        out: dict[str, int] = {}
        for c, channel in enumerate(self.channels):
            out.update(state_fields(f"{prefix}channels[{c}].", channel))
        return out

    def reset(self, core: EcuCore, limits: list[int]) -> None:
        for channel in self.channels:
            channel.phase = PASS_THROUGH
            channel.ramp_dnm = 0
            channel.hold_off = 0
            channel.low_ticks = 0
            channel.last_slip_q15 = 0
            channel.entered = 0
            channel.dumped = 0
            channel.jump_ticks = 0
            channel.jumped = 0
            channel.dump_mu_q14 = 0
            channel.dump_class = CLASS_UNKNOWN

    def controlled(self, channel: int) -> bool:
        return self.channels[channel].phase == CONTROL

    def entered(self, channel: int) -> bool:
        return self.channels[channel].entered == 1

    def step(self, core: EcuCore, channel: int, wheels: tuple[int, ...], slip_q15: int,
             target_q15: int, v_mm_s: int, limit_dnm: int,
             estimate: FrictionEstimate) -> tuple[int, bool]:
        """Notes
        -----
        Scaling and overflow: slip << 15 < 2³⁰ against target × share < 2³⁰ (int32 in C: int64
        where a product of two Q15 values meets a shift).
        """
        fw = self.fw
        cal = self.calibration
        state = self.channels[channel]
        slip, target = slip_q15, target_q15
        locking = False
        if core.speed.rear_axle_released:
            if state.phase == CONTROL:
                # While the reference axle is released and for a re-entry hold after it, no
                # channel dumps or exits: the release itself moves every slip (the rear's
                # brake goes and comes back, the fronts' load falls with the deceleration).
                state.hold_off = self.reentry_hold_ticks
                # Except a wheel still slipping on into a lock: no release moves a slip that
                # far, and the released axle is when the reference is best. A release can
                # start as the front axle meets a slipperier road (cobblestone → snow), and
                # its hold kept the fronts' torque until they had stood for the whole release.
                locking = slip >= LOCKING_SLIP_Q15 and slip > state.last_slip_q15
            if wheels[0] >= 2:
                # The reference axle: released, its channel held (reference_axle).
                return 0, True
        jump = False
        if state.phase == CONTROL:
            if state.dumped:
                for wheel in wheels:
                    # Past its target, short of a lock, a wheel uses what its road gives there
                    # (a locked wheel's balance reads only an upper bound: static friction
                    # takes the brake's excess); the least of it since the dump.
                    if target <= core.slips[wheel] < LOCKING_SLIP_Q15:
                        state.dump_mu_q14 = min(state.dump_mu_q14,
                                                core.targets[wheel].state.tick_mu_q14)
            jump = ((slip << Q15_FRAC_BITS) < target * fw.exit_slip_share_q15
                    and (self._dump_outgripped(state) if state.dumped
                         else self._jump_shown(core, wheels)))
        if state.phase == PASS_THROUGH:
            rate = self.pass_rate_per_tick[wheels[0] >> 1]
            if state.entered and not (
                    state.jumped != JUMP_NONE
                    and state.ramp_dnm < self._jump_cap_dnm(core, wheels[0], state)):
                rate = max(1, (rate * fw.rebuild_share_q15) >> Q15_FRAC_BITS)
            state.ramp_dnm = min(cal.torque_max_dnm, state.ramp_dnm + rate)
            if (slip << Q15_FRAC_BITS) >= target * fw.entry_slip_share_q15:
                state.phase = CONTROL
                target = self._enter(core, channel, wheels, limit_dnm)
        elif state.hold_off > 0 and not locking and not (
                jump and state.dumped and not core.speed.rear_axle_released):
            # Except a dumped channel whose wheels have spun back up on a road that has shown
            # more than the dump's torque needs: the hold-off waits out the dump's overshoot,
            # which is over, and every tick of it at the slipperiest class's torque is lost
            # (dry → wet asphalt from 100 km/h: the front wheels rolled at a slip of 0.006 for
            # 15 ms of it). Not while the reference axle is released: that moves every slip.
            state.hold_off -= 1
        elif ((slip - target) << Q15_FRAC_BITS >= target * fw.reentry_share_q15
              and (slip > state.last_slip_q15 or slip >= LOCKING_SLIP_Q15)):
            # Far past the target and still slipping further: not the first cycle's
            # overshoot dying away, a road that holds less than the controller asks.
            target = self._dump(core, channel, wheels, limit_dnm)
        elif state.dumped and slip < target and self._reclassified(core, wheels, state):
            # The wheels' friction windows have shown, since the dump, a grippier road than the
            # one in force at it: the dump's torque (the slipperiest class's) is far below what
            # this road holds, and the controller, its integrator bounded by the front axle's
            # yaw window, would take it back up at its own crawl.
            state.dump_mu_q14 = self._class_mu_q14(core, wheels, target)
            target = self._exit(core, channel, wheels, JUMP_DUMPED)
        elif (((slip << Q15_FRAC_BITS) < target * fw.exit_slip_share_q15
               or self._grippier(core, wheels, slip, target))
              and (v_mm_s > fw.exit_min_speed_mm_s or state.dumped)):
            # Below exit_min_speed only after a dump: the dump left the slipperiest class's
            # torque, which the controller's integrator, its gain scaled down with the speed,
            # takes back up at a crawl; only the exit's rebuild ramp finds a grippier road again
            # (an 8 % downhill on dry asphalt: a front wheel dumped at 3.1 m/s rolled at 0.19
            # of the road's 1.15 for the last 0.7 s of the stop, 57.99 m against 57.27 m).
            state.low_ticks += 1
            if jump:
                state.jump_ticks += 1
            else:
                state.jump_ticks = 0
            if state.low_ticks >= self.exit_ticks or state.jump_ticks >= self.jump_ticks:
                target = self._exit(core, channel, wheels,
                                    JUMP_NONE if state.jump_ticks < self.jump_ticks
                                    else JUMP_DUMPED if state.dumped else JUMP_GRIP)
        else:
            state.low_ticks = 0
            state.jump_ticks = 0
        state.last_slip_q15 = slip
        if state.phase == CONTROL:
            fed = shift_slip_q15(slip, target, cal.slip_target_q15)
            torque = core.controllers[channel].step(ControlInputs(fed, v_mm_s, limit_dnm,
                                                                  estimate))
            return sat_range(torque, 0, limit_dnm), True
        return min(limit_dnm, state.ramp_dnm), False

    def _exit(self, core: EcuCore, channel: int, wheels: tuple[int, ...], jumped: int) -> int:
        """A grippier road: start over as at the first cycle, from this command, with the target
        the entry will classify again; ``jumped`` says what the rebuild follows. Returns the
        target (the calibration's default)."""
        state = self.channels[channel]
        state.phase = PASS_THROUGH
        state.ramp_dnm = core.commands_dnm[channel]
        state.jumped = jumped
        state.low_ticks = 0
        state.jump_ticks = 0
        state.dumped = 0
        state.dump_class = CLASS_UNKNOWN
        for wheel in wheels:
            core.targets[wheel].restart()
        return self.calibration.slip_target_q15

    def _grippier(self, core: EcuCore, wheels: tuple[int, ...], slip_q15: int,
                  target_q15: int) -> bool:
        """Whether the channel shows a grippier road by its friction: its slip below
        ``exit_grip_slip_share`` of the target and every wheel's torque balance, this tick,
        ``exit_grip_margin`` above the highest μ its class's curve reaches (module docstring,
        **exits**; counted over ``exit_ms`` as the slip alone is). The margin covers the
        torque balance's load: it divides by the calibrated car's, and a laden car on snow
        reads about a quarter more than snow gives (without the margin such stops exited on
        snow: r13's laden sudden application at 40 km/h, 34.54 → 35.38 m).

        The slip alone says so late on a lightly braked wheel: a rear axle held at snow's
        torque after snow → dry asphalt slips 0.010–0.014 against the exit threshold of 0.013
        (a quarter of snow's 0.052), in and out of it with the wheel-speed noise, while its
        torque balance reads 0.25–0.37 against snow's highest 0.19: no snow holds that at so
        little slip. Every wheel: on a μ-split the select-low rear axle's high-μ wheel always
        shows more than the low wheel's class.

        Notes
        -----
        Scaling and overflow: slip << 15 < 2³⁰ against target × share < 2³⁰, as the exit's.
        """
        if (slip_q15 << Q15_FRAC_BITS) >= target_q15 * self.fw.exit_grip_slip_share_q15:
            return False
        for wheel in wheels:
            state = core.targets[wheel].state
            if (state.surface_class == CLASS_UNKNOWN
                    or state.tick_mu_q14 <= (self.class_tops_q14[state.surface_class - 1]
                                             + self.fw.exit_grip_margin_q14)):
                return False
        return True

    def _jump_shown(self, core: EcuCore, wheels: tuple[int, ...]) -> bool:
        """Whether every wheel's torque balance, as last noted, shows more friction than its
        class's curve gives at the wheel's slip, by more than ``exit_jump_margin`` (module
        docstring, **exits**; counted over ``exit_jump_ms`` beside the slip's count).

        After snow → dry asphalt from 60 km/h the front wheels, still at snow's torque, roll
        at a slip of 0.005 where snow's curve gives 0.03: their balance reads 0.19, 0.13–0.17
        above it, tick after tick. The slip's exit alone waited 30 ms with the car at 0.2 g,
        and its rebuild ramp at the rebuild share took 90 ms more to brake the wheels on the
        asphalt: 1.155 × the bound from the jump (the robustness campaign's 1.10). Over a
        slip exit's count a wheel on its own road read at most 0.09 above its class in the
        campaign (``exit_jump_margin_q14``), except wheels spinning back up on dry asphalt
        (grade-change-dry): there the rebuild's cap is that road's own hold, and the stop
        changed by 5 mm.

        Notes
        -----
        Scaling and overflow: Q14 values and their differences (< 2¹⁶).
        """
        margin = self.fw.exit_jump_margin_q14
        for wheel in wheels:
            state = core.targets[wheel].state
            if state.surface_class == CLASS_UNKNOWN:
                return False
            curve = self.classes[state.surface_class - 1].curve
            if state.tick_mu_q14 - pwl_interpolate(core.slips[wheel], curve)[0] <= margin:
                return False
        return True

    def _dump_outgripped(self, state: ChannelState) -> bool:
        """Whether a dumped channel's road has shown more than the dump's torque needs: the
        least torque-balance μ its wheels read past their target (short of a lock) since the
        dump lies ``exit_jump_margin`` above the highest the slipperiest class's curve reaches
        (module docstring, **exits**; with the slip below ``exit_slip_share`` of the target,
        counted over ``exit_jump_ms``). The dump left that class's torque, whatever the road.
        Not the grippier exit's margin: the balance divides by the calibrated car's load, and a
        laden car dumped on snow read 0.244–0.252 past its target (r13's laden adhesion test
        on snow exited its dumps on snow itself, the rear wheels locked, z_AL 0.188 → 0.180).

        Dry → wet asphalt from 100 km/h: the front wheels, dumped at the crossing, ran away to
        a slip of 0.72 reading no less than 0.61 (snow's curve tops at 0.19), then rolled at a
        slip of 0.006 at snow's torque for the dump's hold-off and exit_ms, 45 ms, and rebuilt
        at the rebuild share: 1.152 × the bound from the jump. On snow itself the least reads
        0.10–0.19, whatever the low slip that follows reads (the pumped pedal on snow read up
        to 0.16 above snow's curve there: its tyre starts stiffer than the curve's straight
        line; exits on that, 20 ms early, set off r13's jump-high-low-fast on the true speed
        into a spin).

        Notes
        -----
        Scaling and overflow: Q14 values (< 2¹⁶).
        """
        return (state.dump_mu_q14 != DUMP_MU_NONE
                and state.dump_mu_q14 > self.class_tops_q14[-1] + self.fw.exit_jump_margin_q14)

    def _jump_cap_dnm(self, core: EcuCore, wheel: int, state: ChannelState) -> int:
        """The torque up to which a rebuild after an exit on a μ-jump climbs at the first
        cycle's rate: the one that holds the grippiest class's highest μ (no road takes more);
        after a dump, the one that holds the least μ the wheels' torque balance read past the
        target since (the road gave that much even past its peak: wet asphalt 0.61, where its
        peak is 0.81). The whole first cycle's climb to the grippiest class's hold overshot
        wet asphalt's by 600 N·m in the dead time's pipeline: the front wheels slipped to 0.39
        and dumped again, 1.104 × the bound from the jump (1.097 with this cap).

        Notes
        -----
        Scaling and overflow: μ at most the grippiest class's (Q14 < 2¹⁵), as
        :meth:`_predicted_hold_dnm` takes it.
        """
        if state.jumped == JUMP_GRIP:
            return self._predicted_hold_dnm(core, wheel, self.grip_top_q14)
        return self._predicted_hold_dnm(core, wheel, min(state.dump_mu_q14, self.grip_top_q14))

    def _balance(self, core: EcuCore) -> TorqueBalance:
        # The channel set pairs this policy with the torque-balance observer.
        return cast(TorqueBalance, core.observer)

    def _predicted_hold_dnm(self, core: EcuCore, wheel: int, mu_q14: int) -> int:
        """The torque that holds μ at the wheel's load once the car decelerates at μ·g (the
        accelerometer still lags the brake's build-up).

        Notes
        -----
        Scaling and overflow: μ (Q14 ≤ 2¹⁵) × g (≤ 10⁴) < 2²⁹ (int32), rounded right by 14.
        """
        accel = -((mu_q14 * core.calibration.gravity_mm_s2 + (1 << 13)) >> 14)
        load = self._balance(core).estimators[wheel].normal_load_n(accel)
        return hold_torque_dnm(self.fw, mu_q14, load)

    def _enter(self, core: EcuCore, channel: int, wheels: tuple[int, ...], limit: int) -> int:
        """A channel leaves the pass-through: classify its road, start its controller.

        The wheel that triggered it (the one with the larger slip on a select-low axle) has
        just shown what its road takes: its torque balance over the observer's span (the
        actuator model's mean torque over the span and the wheel's deceleration over it), over
        its load at the deceleration the four torque balances make, is a point (λ, μ) of its
        friction curve. Its nearest class sets the wheels' slip target at once (adaptive) and
        the start: ``entry_torque_share`` of the torque that holds that class's μ(λ_d) at the
        wheel's load. Returns the channel's slip target.
        """
        fw = self.fw
        slips = core.slips
        wheel = wheels[0] if len(wheels) == 1 or slips[wheels[0]] >= slips[wheels[1]] else wheels[1]
        balance = self._balance(core)
        roads = balance.road_torques_dnm(core.supervisor.streams[0].state.values)
        # The load now follows from the deceleration the four wheels make now (the
        # accelerometer's frame lags the brake's build-up by up to a cycle).
        accel_now = braking_accel_mm_s2(fw, roads[0] + roads[1] + roads[2] + roads[3],
                                        core.calibration.gravity_mm_s2)
        mu = friction_q14(fw, roads[wheel], balance.estimators[wheel].normal_load_n(accel_now))
        surface = nearest_class(mu, slips[wheel], self.classes)
        for w in wheels:
            core.targets[w].force_class(surface)
        target = min(core.targets[w].target_q15 for w in wheels)
        mu_target = pwl_interpolate(target, self.classes[surface - 1].curve)[0]
        start = (self._predicted_hold_dnm(core, wheel, mu_target)
                 * fw.entry_torque_share_q15) >> Q15_FRAC_BITS
        core.controllers[channel].reset(min(start, limit))
        state = self.channels[channel]
        state.hold_off = self.reentry_hold_ticks
        state.low_ticks = 0
        state.jump_ticks = 0
        state.entered = 1
        state.dumped = 0
        state.jumped = 0
        return target

    def _dump(self, core: EcuCore, channel: int, wheels: tuple[int, ...], limit: int) -> int:
        """A channel under control slipped far past its target: start over from the bottom.

        A wheel that has met a slipperier road than its controller holds is decelerating too
        fast, or already stopped, for its torque balance to say how slippery: once ω reaches 0
        the brake's excess is taken by static friction and the balance reads only an upper
        bound. So the controller restarts from what the slipperiest class holds at its target
        (as a production ABS dumps the pressure), and the channel finds its road again from
        there: the wheel's friction windows reclassify it, and if it is grippier the slip falls
        far below the target and the channel goes back to the pass-through ramp, whose next
        entry classifies it at once. The slip target stays. Returns it.

        A re-dump of a wheel still locking never raises the torque: a dumped channel whose
        controller is already below that hold keeps its command. On Burckhardt's snow a locked
        front wheel keeps 0.10 of its road's 0.19, less than the hold's torque takes: each
        re-dump put the command back up to that hold (145 → 254 N·m every 80 ms), and the
        front wheels stood for 3.8 s after dry → snow at 40 km/h (r13's jump-high-low-slow).
        On the paper's tyre, whose locked wheel keeps 0.94 of snow's peak, the lower command
        cost the robustness campaign's jump-high-low-50 0.4 % (1.097 → 1.101 × the bound from
        the jump). Keeping it only while the wheel's slip does not fall (the wheel not spinning
        back up) won that back but let the hostile car's front wheels lock 21 times for up to
        0.19 s: its wheel and tyre oscillate, so one tick's slip says nothing.
        """
        fw = self.fw
        lowest = self.classes[-1]
        for w in wheels:
            core.targets[w].overshot()
        target = min(core.targets[w].target_q15 for w in wheels)
        mu = pwl_interpolate(lowest.target_q15, lowest.curve)[0]
        start = (self._predicted_hold_dnm(core, wheels[0], mu)
                 * fw.entry_torque_share_q15) >> Q15_FRAC_BITS
        state = self.channels[channel]
        if state.dumped and max(core.slips[w] for w in wheels) >= LOCKING_SLIP_Q15:
            # Dumped already and still locking: that hold did not bring the wheel back.
            start = min(start, core.commands_dnm[channel])
        core.controllers[channel].reset(min(start, limit))
        state.hold_off = self.reentry_hold_ticks
        state.low_ticks = 0
        state.jump_ticks = 0
        state.dumped = 1
        state.dump_mu_q14 = DUMP_MU_NONE
        state.dump_class = self._slipperiest_class(core, wheels)
        return target

    def _slipperiest_class(self, core: EcuCore, wheels: tuple[int, ...]) -> int:
        """The class in force on ``wheels`` whose curve reaches the least μ (UNKNOWN if any
        wheel has none)."""
        worst = CLASS_UNKNOWN
        for w in wheels:
            surface = core.targets[w].state.surface_class
            if surface == CLASS_UNKNOWN:
                return CLASS_UNKNOWN
            if worst == CLASS_UNKNOWN or (self.class_tops_q14[surface - 1]
                                          < self.class_tops_q14[worst - 1]):
                worst = surface
        return worst

    def _class_mu_q14(self, core: EcuCore, wheels: tuple[int, ...], target_q15: int) -> int:
        """The μ the slipperiest class in force on ``wheels`` gives at ``target_q15``."""
        surface = self._slipperiest_class(core, wheels)
        return pwl_interpolate(target_q15, self.classes[surface - 1].curve)[0]

    def _reclassified(self, core: EcuCore, wheels: tuple[int, ...],
                      state: ChannelState) -> bool:
        """Whether a dumped channel's wheels, back below their target, have been classified
        since the dump on a grippier road than the one in force at it: every wheel's class now
        reaches a higher μ than that one's."""
        if state.dump_class == CLASS_UNKNOWN:
            return False
        now = self._slipperiest_class(core, wheels)
        return (now != CLASS_UNKNOWN
                and self.class_tops_q14[now - 1] > self.class_tops_q14[state.dump_class - 1])

