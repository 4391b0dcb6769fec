"""A wheel-speed sensor as the ECU sees it: tone-wheel edges, timestamped by a capture timer.

A tone wheel of N teeth turns with the wheel; the sensor gives one edge per tooth, at wheel
angle k·2π/N. The ECU's capture timer stamps each edge with its count, floor(t/resolution),
so the edge times are quantised; what goes over the wire per control tick is the number of
edges so far and the timer count of the last one (:class:`ToneWheelReading`). The speed is
then the ECU's to compute (:class:`EdgeSpeedometer` is a float reference of the usual period
measurement): coarse at low speed, where a tick sees no edge or one, and none at all below the
speed at which an edge comes less often than the timeout.

Between two calls the wheel is taken to turn at the constant speed Δθ/Δt (the plant calls it
per sub-step or per tick; the edge times are exact for a constant speed in the interval).

Faults, switchable during a run (:meth:`ToneWheel.set_faults`):

* **missing tooth**: one tooth index never gives its edge (a broken or filled tooth): one
  period twice as long, a speed dip of half.
* **air gap**: an inductive (passive) sensor's signal amplitude grows with speed and falls
  with the air gap, amplitude = sensitivity·ω·e^{−(gap − gap_nominal)/gap_decay}; below the
  detection threshold the edges are lost. A wider gap (a loose sensor, a wobbling wheel
  bearing) loses the signal at a higher speed.
* **open circuit**: the sensor line is cut: no edges and the interface's status says so
  (an active sensor's 7/14 mA current loop reads 0 mA), which the firmware can recognise.

Sources: [WSS] Hyundai's wheel-speed-sensor specification (active sensor, 7 mA low / 14 mA
high, 1–2000 Hz, air gap 0.2–1.5 mm, 44-tooth tone wheel); the usual passive sensor's
sinusoid whose amplitude and frequency grow with speed (public descriptions of wheel speed
sensors). [B] where a bench choice.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from abs_plant._checks import non_negative, positive, positive_int
from abs_plant.errors import ParameterError

#: Interface status of a sensor (the frame's status field).
STATUS_OK = 0
STATUS_OPEN_CIRCUIT = 1


@dataclass(frozen=True, slots=True)
class ToneWheelParams:
    """Constants of one wheel's sensor.

    Parameters
    ----------
    teeth : int >= 1
        N. 48 [B] (production wheels carry 43–48 teeth; [WSS] has 44).
    timer_resolution_s : float > 0 [s]
        One capture-timer count. 1 µs [B] (a 1 MHz timer).
    sensitivity_mv_per_rad_s : float > 0 [mV/(rad/s)]
        Signal amplitude per wheel speed at the nominal air gap. 36 mV per rad/s [B].
    threshold_mv : float > 0 [mV]
        The interface's detection threshold. 100 mV [B]: with the sensitivity, edges from
        2.8 rad/s (0.8 m/s at r = 0.3 m) at the nominal gap.
    nominal_air_gap_m : float > 0 [m]
        0.8 mm, inside [WSS]'s 0.2–1.5 mm.
    gap_decay_m : float > 0 [m]
        Amplitude falls by e per this much more gap. 0.4 mm [B]: at 1.5 mm the edges are lost
        below 16 rad/s (4.8 m/s).
    """

    teeth: int = 48
    timer_resolution_s: float = 1e-6
    sensitivity_mv_per_rad_s: float = 36.0
    threshold_mv: float = 100.0
    nominal_air_gap_m: float = 0.8e-3
    gap_decay_m: float = 0.4e-3

    def __post_init__(self) -> None:
        object.__setattr__(self, "teeth", positive_int("teeth", self.teeth, ParameterError))
        for name, unit in (("timer_resolution_s", "s"), ("sensitivity_mv_per_rad_s", "mV/(rad/s)"),
                           ("threshold_mv", "mV"), ("nominal_air_gap_m", "m"),
                           ("gap_decay_m", "m")):
            object.__setattr__(self, name, positive(name, getattr(self, name), ParameterError,
                                                    unit))

    @property
    def tooth_pitch_rad(self) -> float:
        return 2.0 * math.pi / self.teeth

    def lowest_detected_speed_rad_s(self, air_gap_m: float) -> float:
        """The wheel speed below which the amplitude is under the threshold [rad/s]."""
        return self.threshold_mv / (self.sensitivity_mv_per_rad_s
                                    * math.exp(-(air_gap_m - self.nominal_air_gap_m)
                                               / self.gap_decay_m))


@dataclass(frozen=True, slots=True)
class ToneWheelReading:
    """What one wheel's sensor interface reports at a control tick.

    Attributes
    ----------
    edge_count : int >= 0
        Edges detected since the start (the frame carries it modulo its width).
    last_edge_timer : int
        Capture-timer count of the last detected edge; −1 before the first.
    status : int
        :data:`STATUS_OK` or :data:`STATUS_OPEN_CIRCUIT`.
    """

    edge_count: int
    last_edge_timer: int
    status: int


class ToneWheel:
    """One wheel's tone wheel and sensor, advanced by the wheel's angle.

    Parameters
    ----------
    params : ToneWheelParams
    angle_rad, t_s : float
        The wheel's angle and the time at the start [rad, s].
    """

    def __init__(self, params: ToneWheelParams, angle_rad: float = 0.0, t_s: float = 0.0) -> None:
        self.params = params
        self.angle_rad = float(angle_rad)
        self.t_s = float(t_s)
        self.edge_count = 0
        self.last_edge_timer = -1
        self.air_gap_m = params.nominal_air_gap_m
        self.missing_tooth = -1
        self.open_circuit = False

    def set_faults(self, *, air_gap_m: float | None = None, missing_tooth: int | None = None,
                   open_circuit: bool | None = None) -> None:
        """Change the sensor's faults from now on (``missing_tooth`` −1: none).

        Raises
        ------
        ParameterError
            A gap that is not a number ≥ 0, or a tooth outside [−1, N − 1].
        """
        if air_gap_m is not None:
            self.air_gap_m = non_negative("air_gap_m", air_gap_m, ParameterError, "m")
        if missing_tooth is not None:
            n = self.params.teeth
            if isinstance(missing_tooth, bool) or not isinstance(missing_tooth, int) \
                    or not -1 <= missing_tooth < n:
                raise ParameterError(f"Expected missing_tooth within [-1, {n - 1}], but got "
                                     f"{missing_tooth!r}")
            self.missing_tooth = missing_tooth
        if open_circuit is not None:
            self.open_circuit = bool(open_circuit)

    def advance(self, angle_rad: float, t_s: float) -> None:
        """Turn the wheel to ``angle_rad`` at ``t_s`` (> the last time), stamping its edges."""
        p = self.params
        theta0, theta1 = self.angle_rad, angle_rad
        t0, t1 = self.t_s, t_s
        self.angle_rad, self.t_s = theta1, t_s
        swept = theta1 - theta0
        if self.open_circuit or not swept > 0.0:
            return
        duration = t1 - t0
        speed = swept / duration
        amplitude = p.sensitivity_mv_per_rad_s * speed * math.exp(
            -(self.air_gap_m - p.nominal_air_gap_m) / p.gap_decay_m)
        if amplitude < p.threshold_mv:
            return
        pitch = p.tooth_pitch_rad
        first = math.floor(theta0 / pitch) + 1
        last = math.floor(theta1 / pitch)
        for k in range(first, last + 1):
            if k % p.teeth == self.missing_tooth:
                continue
            t_edge = t0 + (k * pitch - theta0) / swept * duration
            self.edge_count += 1
            self.last_edge_timer = math.floor(t_edge / p.timer_resolution_s)

    def reading(self) -> ToneWheelReading:
        status = STATUS_OPEN_CIRCUIT if self.open_circuit else STATUS_OK
        return ToneWheelReading(self.edge_count, self.last_edge_timer, status)


class EdgeSpeedometer:
    """The period measurement an ECU makes from :class:`ToneWheelReading` s (a float
    reference of the firmware's job, for tests and truth frames).

    At each control tick with new edges: ω̂ = (new edges)·2π/N / (time between the last edge
    of this tick and the last edge before it). Ticks without a new edge keep ω̂, until no edge
    has come for ``timeout_s``: then ω̂ = 0 (below the lowest measurable speed, 2π/N/timeout).

    Parameters
    ----------
    params : ToneWheelParams
    timeout_s : float > 0 [s]
        50 ms [B]: 2.6 rad/s (0.8 m/s) is the slowest wheel it measures with 48 teeth.
    """

    def __init__(self, params: ToneWheelParams, timeout_s: float = 0.05) -> None:
        self.params = params
        self.timeout_s = positive("timeout_s", timeout_s, ParameterError, "s")
        self.speed_rad_s = 0.0
        self._count = 0
        self._timer = -1

    def update(self, reading: ToneWheelReading, t_s: float) -> float:
        """ω̂ after this tick's reading at time ``t_s`` [rad/s]."""
        p = self.params
        if reading.status != STATUS_OK:
            self.speed_rad_s = 0.0
        elif reading.edge_count != self._count:
            if self._timer >= 0 and reading.last_edge_timer > self._timer:
                period_s = (reading.last_edge_timer - self._timer) * p.timer_resolution_s
                self.speed_rad_s = (reading.edge_count - self._count) * p.tooth_pitch_rad \
                    / period_s
            self._count, self._timer = reading.edge_count, reading.last_edge_timer
        elif self._timer < 0 or t_s - self._timer * p.timer_resolution_s > self.timeout_s:
            self.speed_rad_s = 0.0
        return self.speed_rad_s
