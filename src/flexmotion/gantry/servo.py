"""Y-axis servo loops of the dual-drive gantry: PID gains, synchronisation schemes and the
discrete-time controller.

Each axis runs a PID on its position error with velocity and acceleration feed-forward,

    u = g_i [K_p ẽ + K_i ∫ẽ dt + K_d dẽ/dt] + u_ff,

sampled at ``sample_rate_hz`` with a zero-order hold and ``delay_samples`` samples of
computation delay. ẽ is the error the scheme gives the axis:

- ``independent``: ẽ_i = r_i − y_i, both axes following the command;
- ``master_slave``: axis 1 follows the command, axis 2 follows axis 1's measured position
  (e₂ = y₁ − y₂), with the command's feed-forward;
- ``cross_coupled``: ẽ₁ = e₁ + k_c ε, ẽ₂ = e₂ − k_c ε with the synchronous error ε = e₁ − e₂,
  so the common mode keeps the axis gains and the difference of the axes gets (1 + 2k_c) of them.

The derivative is the backward difference of ẽ through a first-order low-pass at
``derivative_filter_hz`` (none if 0); the integral is a forward-Euler sum. g_i is the axis's
gain scale (a mismatch source: unequal servo gains).

Gains from a target bandwidth ω = 2π f_bw and damping ζ on the axis's rigid mass m place the
continuous closed-loop poles of m s² = −(K_d s + K_p + K_i/s)(y − r) at
(s + p)(s² + 2ζωs + ω²), p = ``integral_ratio``·ω:

    K_p = m(ω² + 2ζωp),  K_d = m(2ζω + p),  K_i = m p ω².
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .setup import rigid_axis_mass

__all__ = ["SCHEMES", "PIDGains", "ServoDesign", "controller_matrices", "gains_from_bandwidth", "rigid_axis_poles",
           "tuned_servo"]

SCHEMES = ("independent", "master_slave", "cross_coupled")


@dataclass(frozen=True)
class PIDGains:
    """PID gains of one axis: K_p [N/m], K_i [N/(m·s)], K_d [N·s/m]."""

    kp: float
    ki: float
    kd: float

    def scaled(self, factor: float) -> PIDGains:
        return PIDGains(self.kp * factor, self.ki * factor, self.kd * factor)


def gains_from_bandwidth(mass: float, bandwidth_hz: float, damping: float,
                         integral_ratio: float = 0.25) -> PIDGains:
    """PID gains placing the rigid axis's closed-loop poles at (s + p)(s² + 2ζωs + ω²),
    ω = 2π·bandwidth_hz, p = integral_ratio·ω (module docstring). mass [kg].

    Pole placement on m s² = −(K_d s + K_p + K_i/s)(y − r): K_p = m(ω² + 2ζωp),
    K_d = m(2ζω + p), K_i = m p ω². This is the project's servo (docs/gantry_dynamics.md,
    "Servo"), not an equation of Park et al. (2003), who do not model the servo loops.

    Parameters
    ----------
    mass : float
        Rigid mass m the axis carries [kg] (:func:`~flexmotion.gantry.setup.rigid_axis_mass`:
        carriage, reflected rotor, half the beam and head).
    bandwidth_hz : float
        Target closed-loop bandwidth f_bw [Hz]; ω = 2π f_bw [rad/s].
    damping : float
        Damping ratio ζ of the complex pole pair [-].
    integral_ratio : float
        The real integral pole p as a fraction of ω [-] (default 0.25).

    Returns
    -------
    PIDGains
        K_p [N/m], K_i [N/(m s)] and K_d [N s/m] of one axis.
    """
    w = 2 * math.pi * bandwidth_hz
    p = integral_ratio * w
    return PIDGains(kp=mass * (w * w + 2 * damping * w * p), ki=mass * p * w * w,
                    kd=mass * (2 * damping * w + p))


def rigid_axis_poles(mass: float, gains: PIDGains) -> np.ndarray:
    """Continuous closed-loop poles [1/s] of a rigid mass under the PID: roots of
    m s³ + K_d s² + K_p s + K_i."""
    return np.roots([mass, gains.kd, gains.kp, gains.ki])


@dataclass(frozen=True)
class ServoDesign:
    """The two axes' controllers. ``gains`` are the nominal PID gains of each axis (before the
    gain scales of the mismatch); see the module docstring for the rest."""

    gains: tuple[PIDGains, PIDGains]
    sample_rate_hz: float
    scheme: str = "independent"
    coupling_gain: float = 0.0
    derivative_filter_hz: float = 0.0
    delay_samples: int = 1
    acceleration_feedforward: float = 1.0   # fraction of the model feed-forward force
    velocity_feedforward: float = 1.0       # fraction of the viscous-friction compensation
    friction_feedforward: float = 0.0       # fraction of the Coulomb-friction compensation
    feedforward_preview: bool = True        # issue u_ff delay_samples early, so it acts on time

    def __post_init__(self):
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme must be one of {', '.join(SCHEMES)}, got {self.scheme!r}")
        if not (math.isfinite(self.sample_rate_hz) and self.sample_rate_hz > 0):
            raise ValueError("sample_rate_hz must be > 0")
        if self.delay_samples < 0:
            raise ValueError("delay_samples must be >= 0")

    @property
    def dt(self) -> float:
        return 1.0 / self.sample_rate_hz


def tuned_servo(gantry, drive, sample_rate_hz: float, *, bandwidth_hz: float | None = None,
                damping: float = 0.7, integral_ratio: float = 0.25, gains: PIDGains | None = None,
                **options) -> ServoDesign:
    """Both axes' servo design, the same gains on each: given ``gains``, or tuned for a target
    closed-loop ``bandwidth_hz`` [Hz] and ``damping`` ζ on the rigid mass each axis carries
    (:func:`~flexmotion.gantry.setup.rigid_axis_mass`: its carriage and rotor, half the beam
    and head) by :func:`gains_from_bandwidth` (module docstring).

    Parameters
    ----------
    gantry : Gantry
        The gantry (its beam and head masses enter the tuned mass).
    drive : Drive
        The Y-axis drive (its carriage and reflected rotor mass).
    sample_rate_hz : float
        Servo sample rate [Hz].
    bandwidth_hz, damping, integral_ratio : float
        Target bandwidth [Hz], damping ratio [-] and integral pole as a fraction of the
        bandwidth [-]; give either ``bandwidth_hz`` or ``gains``.
    gains : PIDGains, optional
        Gains given directly (K_p [N/m], K_i [N/(m s)], K_d [N s/m]).
    **options
        The other fields of :class:`ServoDesign` (``scheme``, ``coupling_gain``,
        ``derivative_filter_hz``, ``delay_samples``, the feed-forward fractions,
        ``feedforward_preview``); an unknown keyword is a TypeError.

    Returns
    -------
    ServoDesign
    """
    if (bandwidth_hz is None) == (gains is None):
        raise ValueError("give bandwidth_hz or gains, not both and not neither")
    if gains is None:
        gains = gains_from_bandwidth(rigid_axis_mass(gantry, drive), bandwidth_hz, damping, integral_ratio)
    return ServoDesign((gains, gains), sample_rate_hz, **options)


def controller_matrices(design: ServoDesign, gain_scale=(1.0, 1.0)):
    """The discrete controller as matrices acting on the error e = (e₁, e₂) (e_i = r_i − y_i
    for the independent and cross-coupled schemes; the caller forms e₂ = y₁ − y₂ for
    master–slave):

        ẽ = S e,   D_k = α D_{k−1} + β (ẽ_k − ẽ_{k−1}),   I_{k+1} = I_k + dt ẽ_k,
        u_k = G (K_p ẽ_k + K_i I_k + K_d D_k) + u_ff

    Returns (S, alpha, beta, Kp, Ki, Kd) with Kp, Ki, Kd the 2×2 diagonal gain matrices
    including the gain scales G."""
    dt = design.dt
    k = design.coupling_gain if design.scheme == "cross_coupled" else 0.0
    S = np.array([[1 + k, -k], [-k, 1 + k]])
    if design.derivative_filter_hz > 0:
        Tf = 1.0 / (2 * math.pi * design.derivative_filter_hz)
    else:
        Tf = 0.0
    alpha, beta = Tf / (Tf + dt), 1.0 / (Tf + dt)
    g = np.asarray(gain_scale, float)
    Kp = np.diag([design.gains[i].kp * g[i] for i in range(2)])
    Ki = np.diag([design.gains[i].ki * g[i] for i in range(2)])
    Kd = np.diag([design.gains[i].kd * g[i] for i in range(2)])
    return S, alpha, beta, Kp, Ki, Kd
