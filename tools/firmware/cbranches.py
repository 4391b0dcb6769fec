"""Targeted differential streams: the inputs that reach the control-path branches random
streams do not.

:func:`abs_bench.firmware.cdiff.random_events` draws its disturbances independently per tick,
so conditions that need a particular order of events (a repeated counter right after a corrupt
frame, a pedal silence while a fault is recovering, a watchdog in each state) or a long run of
one condition (an error count or a 16-bit tick count at its top) it reaches rarely or never.
Each :class:`Stream` here writes one such input sequence on purpose, with a
:class:`StreamWriter` that sends what a healthy plant sends (a WheelSpeed per tick, a
DriverBrakeDemand per its DBC cycle, counters advancing) and departs from it in the chosen
way. :func:`run` feeds a stream to the Python and the C app with
:func:`~abs_bench.firmware.cdiff.compare_apps` (every output frame and every state field
compared after every event) and reports what the Python side went through, so the tests
(``tests/equivalence/test_branches.py``) can also check that the stream did reach its condition.

:mod:`abs_bench.firmware.ccoverage` runs every stream of :data:`STREAMS` over the coverage
build, next to the random and closed-loop workload; the branches no input can reach are listed,
with the reason, in its allow-list.
"""

from __future__ import annotations

import copy
import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from functools import partial

from abs_bench.firmware import cdiff
from abs_dbc import Frame, default_codec, e2e
from abs_ecu.app import EcuApp
from abs_ecu.c_core import CEcuApp
from abs_ecu.calibration import Calibration, default_calibration
from abs_ecu.codes import AbsState, FaultCode
from abs_ecu.controller import FlcVzlcBase
from abs_ecu.core import CoreOutputs, EcuCore
from abs_ecu.first_build import FirstBuild, FirstBuildEntry
from abs_ecu.lag import Z0_MAX_Q15, Z0_MIN_Q15, LagStateQ15
from abs_ecu.q15 import Q15_FRAC_BITS, Q15_ONE
from abs_ecu.variants import CONTROLLER_TABLE

U16_TOP = 0xFFFF
"""Where the supervisor's 16-bit tick counts stop (a run one tick longer reaches it)."""


def sealed_frame(message: str, raw: Mapping[str, int]) -> Frame:
    """A frame of ``message`` with raw field values, in range or not, and an intact E2E CRC.

    The codec refuses to encode a value outside the DBC's range; a sender with a fault can
    still put one on the bus. Each value is masked to its field's bits (the DBC's start bit and
    length), the CRC signal is left out (it is computed over the rest).
    """
    spec = default_codec().spec(message)
    word = 0
    for name, value in raw.items():
        signal = spec.signals[name]
        word |= (value & signal.mask) << signal.start_bit
    payload = bytearray(word.to_bytes(spec.length, "little"))
    if spec.e2e_data_ids is not None:
        e2e.protect(payload, e2e.data_id_list(spec.e2e_data_ids))
    return Frame(spec.frame_id, bytes(payload))


def corrupted(frame: Frame) -> Frame:
    """The frame with one bit of its CRC byte flipped (length and counter kept)."""
    data = bytearray(frame.data)
    data[0] ^= 0x01
    return Frame(frame.arbitration_id, bytes(data))


class StreamWriter:
    """Writes an ECU input stream tick by tick (see the module docstring).

    Parameters
    ----------
    tick_us : int > 0 [µs]
        The control tick: one WheelSpeed frame each; a DriverBrakeDemand every DBC cycle of it.
    v_mm_s : int within [0, 10⁵] [mm/s]
        Vehicle speed to start from.
    slip_q15 : int within [0, 32767] or None, Q15
        Wheel slip the wheel speed is written with (the calibration's target by default).
    demand_dnm : int within [0, 40000] or None [0.1 N·m]
        Pedal demand (PedalApplied follows it: 1 when it is above 0); the DBC's maximum (a full
        pedal, :attr:`full_demand_dnm`) by default.
    """

    def __init__(self, tick_us: int = 1000, v_mm_s: int = 30_000, slip_q15: int | None = None,
                 demand_dnm: int | None = None) -> None:
        pedal = default_codec().spec("DriverBrakeDemand")
        cycle_ms = pedal.cycle_time_ms
        assert cycle_ms is not None
        self.full_demand_dnm = pedal.signals["PedalTorqueDemand"].raw_maximum
        if demand_dnm is None:
            demand_dnm = self.full_demand_dnm
        self.tick_us = tick_us
        self.pedal_every = max(1, cycle_ms * 1000 // tick_us)
        cal = default_calibration()
        self.radius_mm = cal.wheel_radius_mm
        if slip_q15 is None:
            slip_q15 = cal.slip_target_q15
        self.events: list[cdiff.Event] = []
        self.v_mm_s, self.slip_q15, self.demand_dnm = v_mm_s, slip_q15, demand_dnm
        self.decel_mm_s_per_tick = 0
        self.ws_counter = self.pedal_counter = 0
        self.k = 0

    @property
    def omega_mrad_s(self) -> int:
        """The wheel speed of the current speed and slip [mrad/s]."""
        rolling_mm_s = self.v_mm_s * (Q15_ONE - self.slip_q15) >> Q15_FRAC_BITS
        return rolling_mm_s * 1000 // self.radius_mm

    # -- frames -------------------------------------------------------------------------------

    def wheel_frame(self, *, counter: int | None = None, omega_mrad_s: int | None = None,
                    v_mm_s: int | None = None) -> Frame:
        """The WheelSpeed frame of this tick (raw values; sealed even when out of range)."""
        return sealed_frame("WheelSpeed", {
            "WheelSpeed_Counter": self.ws_counter if counter is None else counter,
            "WheelAngularSpeed": self.omega_mrad_s if omega_mrad_s is None else omega_mrad_s,
            "VehicleSpeed": self.v_mm_s if v_mm_s is None else v_mm_s})

    def pedal_frame(self, *, counter: int | None = None, applied: int | None = None,
                    demand_dnm: int | None = None) -> Frame:
        """A DriverBrakeDemand frame of the current demand (raw values; sealed)."""
        demand = self.demand_dnm if demand_dnm is None else demand_dnm
        return sealed_frame("DriverBrakeDemand", {
            "DriverBrakeDemand_Counter": self.pedal_counter if counter is None else counter,
            "PedalApplied": (1 if demand > 0 else 0) if applied is None else applied,
            "PedalTorqueDemand": demand})

    # -- events -------------------------------------------------------------------------------

    def pedal(self, frame: Frame | None = None) -> None:
        """Send a pedal frame (this cycle's by default) and advance the pedal counter."""
        self.events.append(self.pedal_frame() if frame is None else frame)
        self.pedal_counter = e2e.next_counter(self.pedal_counter)

    def wheel(self, frame: Frame | None = None) -> None:
        """Send a WheelSpeed frame (this tick's by default): one control tick."""
        self.events.append(self.wheel_frame() if frame is None else frame)
        self.ws_counter = e2e.next_counter(self.ws_counter)
        self.v_mm_s = max(0, self.v_mm_s - self.decel_mm_s_per_tick)
        self.k += 1

    def ticks(self, n: int = 1, *, pedal: bool = True,
              make: Callable[[StreamWriter], Frame] | None = None) -> None:
        """``n`` ticks: the pedal frame on its cycle (unless ``pedal`` is False), then the
        WheelSpeed (``make(writer)``'s frame, or the healthy one)."""
        for _ in range(n):
            if pedal and self.k % self.pedal_every == 0:
                self.pedal()
            self.wheel(None if make is None else make(self))

    def watchdog(self) -> None:
        """The node's watchdog expired (the next WheelSpeed starts a new counter sequence)."""
        self.events.append(cdiff.WATCHDOG)

    def set_pedal(self, demand_dnm: int) -> None:
        """The driver changes the demand from the next pedal frame on."""
        self.demand_dnm = demand_dnm


# -- running a stream ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Setup:
    """The firmware a stream runs on (both cores alike)."""

    controller: str = "flc-vzlc"
    calibration: Calibration | None = None
    tick_us: int = 1000


#: Supervisor fields whose largest value over a stream :class:`Outcome` reports.
PEAK_FIELDS = {"ticks_since_accepted": "streams[0].ticks_since",
               "ticks_since_pedal": "streams[1].ticks_since", "good_ticks": "good_ticks",
               "wheel_bad_frames": "streams[0].bad_frames", "wheel_debounce": "streams[0].debounce",
               "pedal_debounce": "streams[1].debounce"}


@dataclass
class Outcome:
    """What one stream did: the comparison and what the Python side went through.

    Attributes
    ----------
    inputs : list of Event
        The stream's events.
    events, ticks : int
        Events fed and WheelSpeed ticks among them (up to the first mismatch).
    mismatch : Mismatch or None
    outputs : list of CoreOutputs
        The Python core's outputs after each event fed.
    peaks : dict of str to int
        The largest value of each :data:`PEAK_FIELDS` supervisor field over the stream.
    probes : list
        The stream's probe of the Python app after each event (empty without a probe).
    python : EcuApp
        The Python app at the end, for the tests to read.
    """

    inputs: list[cdiff.Event]
    events: int
    ticks: int
    mismatch: cdiff.Mismatch | None
    outputs: list[CoreOutputs]
    peaks: dict[str, int]
    probes: list[object]
    python: EcuApp

    @property
    def states(self) -> list[tuple[AbsState, FaultCode]]:
        """The Python core's state and fault code after each event."""
        return [(o.state, FaultCode(o.fault_code)) for o in self.outputs]

    def entered(self, sequence: Sequence[AbsState]) -> bool:
        """Whether the states went through ``sequence`` in this order (others between)."""
        wanted = iter(sequence)
        target = next(wanted, None)
        for o in self.outputs:
            if o.state is target:
                target = next(wanted, None)
        return target is None


@dataclass(frozen=True)
class Stream:
    """One targeted input stream.

    Attributes
    ----------
    name : str
    reaches : str
        The condition it drives the firmware into, in words.
    write : callable
        Writes the events into a fresh :class:`StreamWriter` of the setup's tick.
    setups : tuple of Setup
        The firmware configurations it is meant for (the first is the default).
    long : bool
        Whether it runs past a 16-bit tick count (tens of thousands of ticks).
    probe : callable or None
        What to record of the Python app after each event, beyond its outputs.
    """

    name: str
    reaches: str
    write: Callable[[StreamWriter], None]
    setups: tuple[Setup, ...] = (Setup(),)
    long: bool = False
    probe: Callable[[EcuApp], object] | None = None

    def events(self, setup: Setup) -> list[cdiff.Event]:
        writer = StreamWriter(setup.tick_us)
        self.write(writer)
        return writer.events


def run(stream: Stream, setup: Setup | None = None, build: str = "release",
        snapshots: bool = True) -> Outcome:
    """Feed ``stream`` to the Python and the C app of ``setup``; stop at the first difference.

    Parameters
    ----------
    build : str
        The SIL build variant of the C side (``coverage`` for :mod:`ccoverage`).
    snapshots : bool
        Compare every state field after every event too (the tests do; the coverage workload,
        which only counts branches, compares the frames).
    """
    chosen = stream.setups[0] if setup is None else setup
    python = EcuApp(EcuCore(chosen.calibration, chosen.tick_us, chosen.controller))
    c = CEcuApp(chosen.calibration, chosen.tick_us, chosen.controller, variant=build)
    inputs = stream.events(chosen)
    outputs: list[CoreOutputs] = []
    probes: list[object] = []
    peaks = dict.fromkeys(PEAK_FIELDS, 0)
    probe = stream.probe

    def observe(app: EcuApp) -> None:
        outputs.append(app.core.outputs)
        if probe is not None:
            probes.append(probe(app))
        supervised = app.core.supervisor.snapshot("")
        for name, field in PEAK_FIELDS.items():
            value = supervised[field]
            if value > peaks[name]:
                peaks[name] = value

    count, ticks, mismatch = cdiff.compare_apps(inputs, python, c, snapshots, observe=observe)
    return Outcome(inputs, count, ticks, mismatch, outputs, peaks, probes, python)


# -- the streams ---------------------------------------------------------------------------------

RELEASED = 0


def corrupt_wheel_frame(w: StreamWriter) -> Frame:
    """This tick's WheelSpeed frame with a CRC error."""
    return corrupted(w.wheel_frame())


def _braking(w: StreamWriter, ticks: int = 20) -> None:
    """Brake at the writer's speed: STANDBY → ACTIVE (or LOW_SPEED_OFF) on the first tick."""
    w.ticks(ticks)


def _wheel_values_beyond_range(w: StreamWriter) -> None:
    signals = default_codec().spec("WheelSpeed").signals
    omega, v = signals["WheelAngularSpeed"], signals["VehicleSpeed"]
    _braking(w)
    # One bad value at a time (the qualification decays between them), then a run of both:
    # just above the DBC maximum, and the field's top.
    for bad in (partial(StreamWriter.wheel_frame, omega_mrad_s=omega.raw_maximum + 1),
                partial(StreamWriter.wheel_frame, omega_mrad_s=omega.mask),
                partial(StreamWriter.wheel_frame, v_mm_s=v.raw_maximum + 1),
                partial(StreamWriter.wheel_frame, v_mm_s=v.mask)):
        w.ticks(1, make=bad)
        w.ticks(20)
    w.ticks(3, make=partial(StreamWriter.wheel_frame, omega_mrad_s=omega.mask, v_mm_s=v.mask))
    w.ticks(20)


def _pedal_demand_beyond_range(w: StreamWriter) -> None:
    demand = default_codec().spec("DriverBrakeDemand").signals["PedalTorqueDemand"]
    _braking(w)
    w.pedal(w.pedal_frame(demand_dnm=demand.raw_maximum + 1))
    w.ticks(40)
    for _ in range(3):
        w.pedal(w.pedal_frame(demand_dnm=demand.mask))
        w.ticks(10, pedal=False)
    w.ticks(20)


def _pedal_applied_without_demand(w: StreamWriter) -> None:
    _braking(w)
    for _ in range(3):
        w.pedal(w.pedal_frame(applied=1, demand_dnm=0))
        w.ticks(10, pedal=False)
    w.ticks(20)


def _watchdog_before_first_frame(w: StreamWriter) -> None:
    w.watchdog()
    w.watchdog()
    _braking(w)


def _watchdog_in_standby(w: StreamWriter) -> None:
    w.set_pedal(RELEASED)
    w.ticks(20)
    w.watchdog()
    w.ticks(20)


def _watchdog_in_active(w: StreamWriter) -> None:
    _braking(w)
    w.watchdog()
    w.ticks(20)


def _watchdog_in_low_speed_off(w: StreamWriter) -> None:
    w.v_mm_s = default_calibration().low_speed_off_mm_s
    _braking(w)
    w.watchdog()
    w.ticks(20)


def _watchdog_in_fault(w: StreamWriter) -> None:
    _braking(w)
    w.ticks(3, make=corrupt_wheel_frame)
    w.ticks(5)
    w.watchdog()
    w.ticks(20)


def _recovery_ticks(w: StreamWriter) -> int:
    cal = default_calibration()
    return cal.ticks(cal.recovery_ms * 1000, w.tick_us)


def _recovery_waits_for_release(w: StreamWriter) -> None:
    recovery = _recovery_ticks(w)
    _braking(w)
    w.ticks(3, make=corrupt_wheel_frame)
    w.ticks(recovery + 100)  # valid inputs for longer than the recovery time, still braking
    w.set_pedal(RELEASED)
    w.ticks(30)  # recovers on the first tick the release is seen
    w.set_pedal(w.full_demand_dnm)
    w.ticks(30)


def _pedal_timeout_during_recovery(w: StreamWriter) -> None:
    recovery = _recovery_ticks(w)
    _braking(w)
    w.ticks(3, make=corrupt_wheel_frame)
    w.set_pedal(RELEASED)
    w.ticks(recovery // 2)
    w.ticks(80, pedal=False)  # a pedal silence beyond the timeout, counted once
    w.ticks(recovery // 2)  # the recovery starts again from the silence's end
    w.ticks(80, pedal=False)  # a second silence is a second timeout
    w.ticks(recovery + 50)


def _pedal_silence_while_active(w: StreamWriter) -> None:
    _braking(w)
    w.ticks(80, pedal=False)
    w.ticks(20)


def _repeat_after_corrupt_frame(w: StreamWriter) -> None:
    _braking(w)
    resent = w.ws_counter
    w.ticks(1, make=corrupt_wheel_frame)
    # The last good frame again, right after a corrupt one: not counted as stale (the corrupt
    # frame's counter is unknown); then the sender goes on from the corrupt frame's counter.
    w.ticks(1, make=lambda s: s.wheel_frame(counter=(resent - 1) % 16))
    w.ws_counter = resent
    w.ticks(20)
    # Fifteen corrupt frames: the next good counter wraps onto the last good one.
    w.ticks(15, make=corrupt_wheel_frame)
    w.ticks(20)


def _corrupt_frames_past_255(w: StreamWriter) -> None:
    _braking(w)
    w.ticks(300, make=corrupt_wheel_frame)
    w.ticks(30)


def _bad_pedal_frames_past_top(w: StreamWriter) -> None:
    _braking(w)
    for _ in range(300):  # +increment each, far past the debounce and error counters' 255
        w.pedal(corrupted(w.pedal_frame()))
        w.ticks(1, pedal=False)
    # A counter error on top of 255 CRC errors: the pedal errors' sum saturates too.
    w.pedal_counter = e2e.next_counter(w.pedal_counter)
    w.ticks(30)


ISOLATED_PEDAL_CYCLES = 60
"""Cycles of five pedal frames, the first of each bad, in :func:`_isolated_pedal_errors`."""


def _isolated_pedal_errors(w: StreamWriter) -> None:
    demand = default_codec().spec("DriverBrakeDemand").signals["PedalTorqueDemand"]

    def cycle(frame: Frame) -> None:
        w.pedal(frame)
        w.ticks(w.pedal_every, pedal=False)

    cycle(corrupted(w.pedal_frame()))  # before any good pedal frame: no counter to go on from
    for k in range(ISOLATED_PEDAL_CYCLES):
        good = w.pedal_frame()
        cycle((corrupted(good), Frame(good.arbitration_id, good.data[:-1]),
               w.pedal_frame(demand_dnm=demand.mask))[k % 3])
        for _ in range(4):
            cycle(w.pedal_frame())


def _no_accepted_sample_nor_pedal(w: StreamWriter) -> None:
    _braking(w)
    w.ticks(U16_TOP + 10, pedal=False, make=corrupt_wheel_frame)
    w.ticks(30)


def _valid_inputs_past_u16(w: StreamWriter) -> None:
    w.set_pedal(RELEASED)
    w.ticks(U16_TOP + 10)
    w.set_pedal(w.full_demand_dnm)
    w.ticks(30)


def _lose(w: StreamWriter, lost: int, sent: int, *, make: Callable[[StreamWriter], Frame]
          | None = None) -> None:
    """``sent`` ticks, each after ``lost`` WheelSpeed frames that never arrive."""
    for _ in range(sent):
        for _ in range(lost):
            w.ws_counter = e2e.next_counter(w.ws_counter)
        w.ticks(1, make=make)


def _loss_degrades_and_heals(w: StreamWriter) -> None:
    _braking(w)
    w.slip_q15 = 0  # the controller wants more torque: the degraded mode holds it
    _lose(w, 2, 5)
    w.ticks(16)
    w.slip_q15 = default_calibration().slip_target_q15
    w.ticks(20)


def _loss_expires_into_a_fault(w: StreamWriter) -> None:
    _braking(w)
    _lose(w, 2, 40)
    w.ticks(20)


def _errors_before_the_first_frame(w: StreamWriter) -> None:
    w.ticks(10, make=corrupt_wheel_frame)
    w.ticks(20)


def _stop(w: StreamWriter, ticks: int, decel_mm_s2: int = 8000, slip_q15: int | None = None
          ) -> None:
    """Braking at a steady deceleration; the slip sweeps 0.02 … 0.34 and back (a triangle of
    period 200 ms) unless held at ``slip_q15``."""
    w.decel_mm_s_per_tick = decel_mm_s2 * w.tick_us // 1_000_000
    period = max(2, 200_000 // w.tick_us)
    for k in range(ticks):
        phase = k % period
        rising = min(phase, period - phase) * 2 * 10_485 // period
        w.slip_q15 = 655 + rising if slip_q15 is None else slip_q15
        w.ticks(1)


def _stop_two_seconds(w: StreamWriter) -> None:
    _stop(w, 2_000_000 // w.tick_us)


def _stop_half_second(w: StreamWriter) -> None:
    _stop(w, 500_000 // w.tick_us)


def _pedal_drop_while_regulating(w: StreamWriter) -> None:
    # The slip held at λ_d through the first build and past its time-out, so the fuzzy PI
    # regulates with the full demand's window; then the driver eases off to a demand far below
    # the torque applied: the window's top falls below what the lag compensator puts out.
    cal = default_calibration()
    _stop(w, (cal.first_build_max_ms + 100) * 1000 // w.tick_us, slip_q15=cal.slip_target_q15)
    w.set_pedal(PEDAL_EASED_DNM)
    _stop(w, 100_000 // w.tick_us, slip_q15=cal.slip_target_q15)


PEDAL_EASED_DNM = 100
"""The eased pedal's demand in :func:`_pedal_drop_while_regulating` [0.1 N·m]: 10 N·m."""


def _first_build(app: EcuApp) -> FirstBuild:
    entry = app.core.entry
    assert isinstance(entry, FirstBuildEntry), "the first build is the quarter car's entry"
    return entry.builds[0]


def _first_build_ticks(app: EcuApp) -> object:
    """The first build's tick count (FIRST_BUILD_DONE once it has handed over)."""
    return _first_build(app).state.ticks


@dataclass(frozen=True)
class LagSnapshot:
    """The FLC-VZLC after an event: enough to re-run a tick's lag step unclamped and see whether
    the clamp to the torque window acted.

    Attributes
    ----------
    first_build_running : bool
    lag : LagStateQ15
        A copy of the compensator's state.
    integrator_dnm : int [0.1 N·m]
        The lag's input of the tick.
    output_dnm : int [0.1 N·m]
        The applied (clamped) output of the tick.
    """

    first_build_running: bool
    lag: LagStateQ15
    integrator_dnm: int
    output_dnm: int


def _lag_snapshot(app: EcuApp) -> object:
    ctl = app.core.controllers[0]
    assert isinstance(ctl, FlcVzlcBase), "the lag probe is for the FLC-VZLC variants"
    return LagSnapshot(_first_build(app).running(), copy.copy(ctl.lag), ctl.integrator_dnm,
                       ctl.output_dnm)


def _zero_in_use(app: EcuApp) -> object:
    """The lag compensator's zero now in force, Q15 (None for a variant without one)."""
    lag = getattr(app.core.controllers[0], "lag", None)
    return None if lag is None else lag.z0_q15


_DEFAULT = default_calibration()
NO_INPUT_LOWPASS = _DEFAULT.replace(slip_lpf_tau_us=0, ce_lpf_tau_us=0)
"""Both input low-passes off (a time constant of 0: the shift for τ ≤ one tick)."""
CE_GAIN_ONE = _DEFAULT.replace(ce_gain_q8=1, gain_schedule=tuple(
    (mu, e_gain, 1, du_gain) for mu, e_gain, _ce, du_gain in _DEFAULT.gain_schedule))
"""The smallest CE gain, in the hand-set set and all over the schedule: at a 10 ms tick its
per-tick value rounds to 0 and is held at 1."""
TICK_10_MS = 10_000
FIRST_BUILD_OFF = _DEFAULT.replace(first_build_max_ms=0)
"""The first build switched off (``first_build_max_ms = 0``): the regulator starts at once."""
NO_PREFILL = _DEFAULT.replace(prefill_dnm=0)
"""No pre-fill: the first build's hold torque floor is 0, so on the phase's first tick (model
and slip rate at 0) the hold torque is 0 and the secant term is skipped."""
NO_GAIN_SCHEDULE = _DEFAULT.replace(gain_schedule=())
"""An empty gain schedule with the FLC-VZLC's gain scheduling on: a valid friction estimate
still gives the hand-set gains."""
MOVING_ZERO = _DEFAULT.replace(z0_schedule=((1, Z0_MIN_Q15), (0x7FFF, Z0_MAX_Q15)))
"""A zero schedule over the whole μ range, from the paper's smallest zero to its largest: any
friction estimate moves the zero (the calibrated schedule is flat)."""
STREAMS: tuple[Stream, ...] = (
    Stream("wheel-speed-beyond-dbc-range",
           "WheelAngularSpeed and VehicleSpeed above their DBC maxima, CRC intact: a range "
           "error each, then FAULT (implausible, latched)", _wheel_values_beyond_range),
    Stream("pedal-demand-beyond-dbc-range",
           "PedalTorqueDemand above its DBC maximum, CRC intact: pedal range errors, FAULT",
           _pedal_demand_beyond_range),
    Stream("pedal-applied-without-demand",
           "PedalApplied 1 with a zero demand: implausible pedal frames, FAULT",
           _pedal_applied_without_demand),
    Stream("loss-degrades-and-heals",
           "lost frames make the window INVALID in ACTIVE: degraded (no channel builds "
           "torque), then it heals to VALID without a fault", _loss_degrades_and_heals,
           setups=(Setup(), Setup(calibration=dataclasses.replace(
               default_calibration(), e2e_min_ok_valid=16))),
           probe=lambda app: app.core.supervisor.degraded),
    Stream("loss-expires-into-a-fault",
           "two frames in three lost: INVALID past its hold, the counter fault",
           _loss_expires_into_a_fault),
    Stream("errors-before-the-first-frame",
           "corrupt frames before any good one fill the window in NODATA: INIT goes INVALID "
           "(and, needing 3 OK frames, stays INIT first)", _errors_before_the_first_frame,
           setups=(Setup(), Setup(calibration=dataclasses.replace(
               default_calibration(), e2e_min_ok_init=3, e2e_max_error_init=12)))),
    Stream("watchdog-before-first-frame",
           "watchdog before any WheelSpeed: no fault (NODATA), then braking as usual",
           _watchdog_before_first_frame),
    Stream("watchdog-in-standby", "watchdog in STANDBY: FAULT (wheel-speed timeout)",
           _watchdog_in_standby),
    Stream("watchdog-in-active", "watchdog in ACTIVE: FAULT", _watchdog_in_active),
    Stream("watchdog-in-low-speed-off", "watchdog in LOW_SPEED_OFF: FAULT",
           _watchdog_in_low_speed_off),
    Stream("watchdog-in-fault", "watchdog in FAULT: stays FAULT, the code becomes the timeout",
           _watchdog_in_fault),
    Stream("recovery-waits-for-release",
           "valid inputs past the recovery time while braking keep FAULT; the release "
           "recovers to STANDBY at once, braking again goes ACTIVE", _recovery_waits_for_release),
    Stream("pedal-timeout-during-recovery",
           "pedal silences during a FAULT's recovery: each counted once, each restarting "
           "the recovery time", _pedal_timeout_during_recovery),
    Stream("pedal-silence-while-active", "a pedal silence in ACTIVE: FAULT (pedal timeout)",
           _pedal_silence_while_active),
    Stream("repeat-after-corrupt-frame",
           "a repeated counter right after a corrupt frame, and a counter that wraps onto the "
           "last good one after 15 corrupt frames: neither is a stale frame",
           _repeat_after_corrupt_frame),
    Stream("corrupt-frames-past-255",
           "300 corrupt WheelSpeed frames in a row: the frames-without-counter count and the "
           "CRC error count stop at 255", _corrupt_frames_past_255),
    Stream("bad-pedal-frames-past-top",
           "70 corrupt pedal frames: the pedal debounce counter stops at 255",
           _bad_pedal_frames_past_top),
    Stream("isolated-pedal-errors",
           "one bad pedal frame in five (CRC, length, range in turn): each counted once, "
           "never a fault", _isolated_pedal_errors),
    Stream("no-accepted-sample-nor-pedal-past-u16",
           "65545 ticks of corrupt WheelSpeed frames and no pedal frame: the ticks since the "
           "last accepted sample and since the last pedal frame stop at 65535, then the "
           "stream resumes", _no_accepted_sample_nor_pedal, long=True),
    Stream("valid-inputs-past-u16",
           "65545 ticks of valid inputs: the valid-input streak stops at 65535, then braking",
           _valid_inputs_past_u16, long=True),
    Stream("stop-without-input-lowpass",
           "a two-second stop with both input low-passes off (time constants 0)",
           _stop_two_seconds, (Setup("flc-vzlc", NO_INPUT_LOWPASS), Setup("flc", NO_INPUT_LOWPASS),
                               Setup("flc-vzlc", None, TICK_10_MS))),
    Stream("stop-with-ce-gain-below-one-per-tick",
           "a two-second stop at a 10 ms tick with the smallest CE gain (hand-set and "
           "scheduled): its per-tick value held at 1",
           _stop_two_seconds, (Setup("flc-vzlc", CE_GAIN_ONE, TICK_10_MS),
                               Setup("flc", CE_GAIN_ONE, TICK_10_MS))),
    Stream("stop-with-first-build-off",
           "a two-second stop with the first build switched off: the regulator from the first "
           "tick, the slip past the re-entry slip without re-arming the phase",
           _stop_two_seconds, (Setup("flc-vzlc", FIRST_BUILD_OFF), Setup("flc", FIRST_BUILD_OFF),
                               Setup("pid", FIRST_BUILD_OFF)), probe=_first_build_ticks),
    Stream("stop-without-prefill",
           "a stop with no pre-fill: the first build's first tick has a hold torque of 0 with "
           "the slip in the secant's range", _stop_half_second,
           (Setup("flc-vzlc", NO_PREFILL),), probe=_first_build_ticks),
    Stream("stop-with-empty-gain-schedule",
           "a two-second stop with gain scheduling on and an empty schedule: the valid "
           "friction estimate gives the hand-set gains", _stop_two_seconds,
           (Setup("flc-vzlc", NO_GAIN_SCHEDULE),)),
    Stream("stop-with-moving-zero",
           "a two-second stop with a zero schedule over the whole mu range: the FLC-VZLC "
           "changes its zero while regulating", _stop_two_seconds,
           (Setup("flc-vzlc", MOVING_ZERO),), probe=_zero_in_use),
    Stream("pedal-drop-while-regulating",
           "the demand eased far below the applied torque while the FLC-VZLC regulates: the "
           "lag compensator's output clamped to the new window", _pedal_drop_while_regulating,
           (Setup("flc-vzlc"), Setup("flc-vzlc-fixed")), probe=_lag_snapshot),
)

_BY_NAME = {s.name: s for s in STREAMS}

#: Controller variants the short streams of the default setup also run on: every one of the
#: table, so that a new variant's branches are driven without an entry here.
VARIANTS = tuple(CONTROLLER_TABLE)


def plan() -> list[tuple[Stream, Setup]]:
    """Every (stream, setup) the tests run and the coverage workload runs: each stream on its
    setups, and a short stream of the default setup on every controller variant."""
    runs: list[tuple[Stream, Setup]] = []
    for s in STREAMS:
        if s.setups == (Setup(),) and not s.long:
            runs.extend((s, Setup(variant)) for variant in VARIANTS)
        else:
            runs.extend((s, setup) for setup in s.setups)
    return runs


def stream(name: str) -> Stream:
    """The stream of that name (KeyError naming the known ones otherwise)."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"Expected a stream name of {sorted(_BY_NAME)}, but got {name!r}.") from None

