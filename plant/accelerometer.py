"""The longitudinal accelerometer as mounted in a car: it sees pitch, the road's grade, its own
misalignment and a bias that drifts, and it quantises.

An accelerometer measures specific force, acceleration minus gravity. In the road's frame
(x along the road, z up from it) the car's body has acceleration (a_x, a_z) and gravity adds
(g·sin γ, g·cos γ) on a road rising by γ. The sensor's axis is turned from the road's x by the
body's pitch θ (nose up positive) plus the mounting misalignment δ, so it reads::

    f = (a_x + g·sin γ)·cos φ + (a_z + g·cos γ)·sin φ + b(t) + σ_n·n_k,   φ = θ + δ

At rest on a 0.5 % uphill it reads +0.049 m/s²: the +0.05 m/s² bias of issue 21 is a grade's
worth. A braking car pitches nose down (θ < 0) and reads more deceleration than it has.

**Bias.** b(t) = b0 + a deterministic drift rate (temperature) + a first-order Gauss–Markov
part with correlation time τ and steady deviation σ_b, exact per step:
b_GM,k+1 = e^{−Δt/τ}·b_GM,k + σ_b·√(1 − e^{−2Δt/τ})·n_b,k (a random walk as τ → ∞ with σ_b
growing). **Output**: clipped to the range, then rounded to the LSB. The normal draws n_b and
n_n come from the caller's seeded generator, in a fixed order, as the plant's other noises
do, so a run is reproducible and the compiled plant can be handed the same draws.

The road's own vertical curvature (the car following a crest) is left out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from abs_plant._checks import as_finite_float, non_negative, positive
from abs_plant.errors import ParameterError


@dataclass(frozen=True, slots=True)
class AccelerometerParams:
    """Constants of the longitudinal accelerometer.

    Parameters
    ----------
    initial_bias_m_s2 : float [m/s²]
        b0. 0.
    bias_drift_m_s3 : float [m/s³]
        Deterministic drift rate (e.g. warming up). 0.
    bias_instability_m_s2 : float >= 0 [m/s²]
        σ_b of the Gauss–Markov part. 0.
    bias_correlation_s : float > 0 [s]
        τ of the Gauss–Markov part. 100 s [B].
    noise_m_s2 : float >= 0 [m/s²]
        σ_n of the white noise per sample. 0.
    misalignment_rad : float [rad]
        δ, the sensor's axis above the body's x axis. 0.
    lsb_m_s2 : float > 0 [m/s²]
        Output resolution. 0.01 m/s² [B] (a 12-bit converter over ±2 g is 0.0096).
    range_m_s2 : float > 0 [m/s²]
        Output clipped to ±range. 19.62 m/s² (±2 g) [B].
    gravity_m_s2 : float > 0 [m/s²]
        9.81.
    """

    initial_bias_m_s2: float = 0.0
    bias_drift_m_s3: float = 0.0
    bias_instability_m_s2: float = 0.0
    bias_correlation_s: float = 100.0
    noise_m_s2: float = 0.0
    misalignment_rad: float = 0.0
    lsb_m_s2: float = 0.01
    range_m_s2: float = 19.62
    gravity_m_s2: float = 9.81

    def __post_init__(self) -> None:
        for name, unit, check in (
                ("initial_bias_m_s2", "m/s²", as_finite_float),
                ("bias_drift_m_s3", "m/s³", as_finite_float),
                ("bias_instability_m_s2", "m/s²", non_negative),
                ("bias_correlation_s", "s", positive), ("noise_m_s2", "m/s²", non_negative),
                ("misalignment_rad", "rad", as_finite_float), ("lsb_m_s2", "m/s²", positive),
                ("range_m_s2", "m/s²", positive), ("gravity_m_s2", "m/s²", positive)):
            object.__setattr__(self, name, check(name, getattr(self, name), ParameterError, unit))
        if abs(self.misalignment_rad) > 0.2:
            raise ParameterError(f"Expected misalignment_rad within [-0.2, 0.2], but got "
                                 f"{self.misalignment_rad!r}")


def specific_force_m_s2(accel_x_m_s2: float, accel_z_m_s2: float, grade_rad: float,
                        tilt_rad: float, gravity_m_s2: float) -> float:
    """The specific force along the sensor's axis (module docstring), tilt φ = θ + δ."""
    along = accel_x_m_s2 + gravity_m_s2 * math.sin(grade_rad)
    normal = accel_z_m_s2 + gravity_m_s2 * math.cos(grade_rad)
    return along * math.cos(tilt_rad) + normal * math.sin(tilt_rad)


class Accelerometer:
    """The sensor's bias state, sampled once per control tick.

    Parameters
    ----------
    params : AccelerometerParams
    sample_s : float > 0 [s]
        Δt between samples (the control tick).
    """

    def __init__(self, params: AccelerometerParams, sample_s: float) -> None:
        self.params = params
        self.sample_s = positive("sample_s", sample_s, ParameterError, "s")
        #: e^{−Δt/τ} and σ_b·√(1 − e^{−2Δt/τ}).
        self.bias_decay = math.exp(-self.sample_s / params.bias_correlation_s)
        self.bias_kick = params.bias_instability_m_s2 * math.sqrt(
            1.0 - self.bias_decay * self.bias_decay)
        self.markov_bias_m_s2 = 0.0
        self.samples = 0

    @property
    def bias_m_s2(self) -> float:
        """b at the last sample [m/s²]."""
        p = self.params
        drift = p.bias_drift_m_s3 * (self.samples * self.sample_s)
        return p.initial_bias_m_s2 + drift + self.markov_bias_m_s2

    def sample(self, accel_x_m_s2: float, accel_z_m_s2: float, grade_rad: float,
               pitch_rad: float, bias_normal: float, noise_normal: float) -> float:
        """One reading [m/s²]; the bias steps first, then the sensor reads."""
        p = self.params
        self.markov_bias_m_s2 = self.bias_decay * self.markov_bias_m_s2 \
            + self.bias_kick * bias_normal
        self.samples += 1
        force = specific_force_m_s2(accel_x_m_s2, accel_z_m_s2, grade_rad,
                                    pitch_rad + p.misalignment_rad, p.gravity_m_s2)
        raw = force + self.bias_m_s2 + p.noise_m_s2 * noise_normal
        clipped = raw if raw < p.range_m_s2 else p.range_m_s2
        clipped = clipped if clipped > -p.range_m_s2 else -p.range_m_s2
        return math.floor(clipped / p.lsb_m_s2 + 0.5) * p.lsb_m_s2
