"""Point-to-point motion commands: trapezoidal, S-curve (jerk-limited) and cycloidal profiles.

A profile moves a coordinate from ``start`` [m] by ``distance`` [m] (either sign) from rest to
rest, beginning at ``start_time`` [s]. Calling it at times t [s] returns the commanded position
[m], velocity [m/s] and acceleration [m/s²] as arrays; before the start it holds the start, after
the end the end. The limits ``max_velocity`` [m/s], ``max_acceleration`` [m/s²] and, for the
S-curve, ``jerk`` [m/s³] are respected exactly; each profile takes the shortest time they allow.

- Trapezoidal: constant acceleration, cruise, constant deceleration (a triangle when the
  distance is too short to reach the velocity limit); the acceleration jumps.
- S-curve: seven segments of constant jerk (±j, 0, ∓j, cruise, ...); the acceleration is
  continuous, the jerk jumps. When a limit is not reached the peak velocity is found by
  bisection of the distance, which is monotone in it.
- Cycloidal: s(τ) = D (τ − sin 2πτ / 2π), τ = (t − t₀)/T, with the shortest T meeting both
  limits, T = max(√(2π D/a), 2D/v); every derivative up to the acceleration is continuous.

These are the commands g(t) of Eq. (6) of Park et al. (2003) for the Y-axes and, optionally, the
head's own move f(t) along the X-beam.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import brentq

__all__ = ["PROFILE_KINDS", "Cycloidal", "Profile", "SCurve", "Trapezoidal", "make_profile"]

PROFILE_KINDS = ("trapezoidal", "s_curve", "cycloidal")


def _check_positive(name: str, value) -> float:
    v = float(value)
    if not (math.isfinite(v) and v > 0):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return v


@dataclass(frozen=True)
class Profile:
    """Common interface; use :func:`make_profile` or the subclasses."""

    distance: float
    max_velocity: float
    max_acceleration: float
    start: float = 0.0
    start_time: float = 0.0

    kind = "profile"

    @property
    def duration(self) -> float:  # pragma: no cover - overridden
        raise NotImplementedError

    @property
    def end_time(self) -> float:
        return self.start_time + self.duration

    @property
    def end(self) -> float:
        return self.start + self.distance

    @property
    def peak_velocity(self) -> float:
        """Largest |velocity| reached [m/s]."""
        t = np.linspace(self.start_time, self.end_time, 4001)
        return float(np.max(np.abs(self(t)[1])))

    @property
    def peak_acceleration(self) -> float:
        """Largest |acceleration| reached [m/s²]."""
        t = np.linspace(self.start_time, self.end_time, 4001)
        return float(np.max(np.abs(self(t)[2])))

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        tau = np.clip(t - self.start_time, 0.0, self.duration)
        s, v, a = self._unit(tau)
        moving = (t > self.start_time) & (t < self.end_time)
        sign = math.copysign(1.0, self.distance) if self.distance else 0.0
        return (self.start + sign * s, np.where(moving, sign * v, 0.0), np.where(moving, sign * a, 0.0))

    def _unit(self, tau):  # pragma: no cover - overridden
        raise NotImplementedError

    def describe(self) -> dict:
        return {"kind": self.kind, "distance_m": self.distance, "start_m": self.start,
                "start_time_s": self.start_time, "duration_s": self.duration,
                "max_velocity_m_s": self.max_velocity, "max_acceleration_m_s2": self.max_acceleration,
                "peak_velocity_m_s": self.peak_velocity, "peak_acceleration_m_s2": self.peak_acceleration}


@dataclass(frozen=True)
class _PiecewiseJerk(Profile):
    """A rest-to-rest move of |distance| made of segments of constant jerk (the acceleration may
    jump between segments): ``segments`` is a tuple of (duration [s], acceleration at the
    segment start [m/s²], jerk [m/s³])."""

    segments: tuple = field(default=(), repr=False)
    _knots: tuple = field(default=(), repr=False, compare=False)

    def _build(self, segs) -> None:
        segs = tuple((float(T), float(a0), float(j)) for T, a0, j in segs if T > 0)
        t0, p, v = 0.0, 0.0, 0.0
        knots = []
        for T, a0, j in segs:
            knots.append((t0, p, v, a0, j))
            p += v * T + a0 * T**2 / 2 + j * T**3 / 6
            v += a0 * T + j * T**2 / 2
            t0 += T
        object.__setattr__(self, "segments", segs)
        object.__setattr__(self, "_knots", tuple(knots))
        object.__setattr__(self, "_total", t0)
        object.__setattr__(self, "_end_error", (p - abs(self.distance), v))

    @property
    def duration(self) -> float:
        return self._total

    def _unit(self, tau):
        k = np.array(self._knots)
        i = np.clip(np.searchsorted(k[:, 0], tau, side="right") - 1, 0, len(k) - 1)
        t0, p0, v0, a0, j = (k[i, c] for c in range(5))
        d = tau - t0
        s = p0 + v0 * d + a0 * d**2 / 2 + j * d**3 / 6
        v = v0 + a0 * d + j * d**2 / 2
        a = a0 + j * d
        at_end = tau >= self._total
        return np.where(at_end, abs(self.distance), s), np.where(at_end, 0.0, v), np.where(at_end, 0.0, a)


@dataclass(frozen=True)
class Trapezoidal(_PiecewiseJerk):
    """Trapezoidal velocity: accelerate at ``max_acceleration``, cruise at ``max_velocity``,
    decelerate; a triangle (peak velocity √(D a)) when D < v²/a."""

    kind = "trapezoidal"

    def __post_init__(self):
        D = abs(float(self.distance))
        v = _check_positive("max_velocity", self.max_velocity)
        a = _check_positive("max_acceleration", self.max_acceleration)
        if D == 0:
            self._build([])
            return
        vp = min(v, math.sqrt(D * a))
        Ta = vp / a
        Tc = max(D - vp * Ta, 0.0) / vp
        self._build([(Ta, a, 0.0), (Tc, 0.0, 0.0), (Ta, -a, 0.0)])


@dataclass(frozen=True)
class SCurve(_PiecewiseJerk):
    """Jerk-limited (seven-segment) profile: jerk ±``jerk`` ramps the acceleration to at most
    ``max_acceleration``; the velocity reaches at most ``max_velocity``."""

    jerk: float = 0.0
    kind = "s_curve"

    @staticmethod
    def _accel_phase(vp: float, a: float, j: float) -> tuple[float, float, float]:
        """(Tj, Tconst, peak acceleration) of the phase from rest to velocity vp."""
        if vp >= a * a / j:
            Tj = a / j
            return Tj, vp / a - Tj, a
        Tj = math.sqrt(vp / j)
        return Tj, 0.0, j * Tj

    def __post_init__(self):
        D = abs(float(self.distance))
        v = _check_positive("max_velocity", self.max_velocity)
        a = _check_positive("max_acceleration", self.max_acceleration)
        j = _check_positive("jerk", self.jerk)
        if D == 0:
            self._build([])
            return

        def phase_distance(vp):   # accelerating from rest to vp covers vp·T/2 (point symmetry)
            Tj, Tc, _ = self._accel_phase(vp, a, j)
            return vp * (2 * Tj + Tc)

        vp = v
        if phase_distance(v) > D:
            # relative precision (an absolute tolerance would be coarse for a nanometre move)
            vp = brentq(lambda x: phase_distance(x) - D, 0.0, v, xtol=np.finfo(float).tiny,
                        rtol=4 * np.finfo(float).eps)
        Tj, Tc, ap = self._accel_phase(vp, a, j)
        Tv = max(D - phase_distance(vp), 0.0) / vp
        self._build([(Tj, 0.0, j), (Tc, ap, 0.0), (Tj, ap, -j), (Tv, 0.0, 0.0),
                     (Tj, 0.0, -j), (Tc, -ap, 0.0), (Tj, -ap, j)])


@dataclass(frozen=True)
class Cycloidal(Profile):
    """Cycloidal displacement s = D(τ − sin 2πτ/2π): peak acceleration 2πD/T², peak velocity 2D/T."""

    kind = "cycloidal"

    def __post_init__(self):
        D = abs(float(self.distance))
        v = _check_positive("max_velocity", self.max_velocity)
        a = _check_positive("max_acceleration", self.max_acceleration)
        T = max(math.sqrt(2 * math.pi * D / a), 2 * D / v) if D else 0.0
        object.__setattr__(self, "_T", T)

    @property
    def duration(self) -> float:
        return self._T

    def _unit(self, tau):
        D, T = abs(self.distance), self._T
        if T == 0:
            z = np.zeros_like(tau)
            return z, z, z
        x = tau / T
        w = 2 * np.pi
        return D * (x - np.sin(w * x) / w), D / T * (1 - np.cos(w * x)), D * w / T**2 * np.sin(w * x)


def make_profile(kind: str, distance: float, max_velocity: float, max_acceleration: float,
                 jerk: float | None = None, start: float = 0.0, start_time: float = 0.0) -> Profile:
    """A profile by name: 'trapezoidal', 's_curve' (needs ``jerk``) or 'cycloidal'.

    The profile is a command g(t) of Eq. (6) of Park et al. (2003) for the Y-axes, or the
    head's move f(t) along the X-beam (module docstring); it takes the shortest rest-to-rest
    time the limits allow.

    Parameters
    ----------
    kind : str
        One of :data:`PROFILE_KINDS`: "trapezoidal", "s_curve" or "cycloidal".
    distance : float
        Signed length D of the move [m] (either sign; 0 holds ``start``).
    max_velocity : float
        Velocity limit v [m/s], > 0.
    max_acceleration : float
        Acceleration limit a [m/s²], > 0.
    jerk : float, optional
        Jerk limit j [m/s³], > 0; needed by (and used only for) "s_curve".
    start : float
        Position at the start of the move [m] (default 0).
    start_time : float
        Time t₀ when the move begins [s] (default 0).

    Returns
    -------
    Profile
        A :class:`Trapezoidal`, :class:`SCurve` or :class:`Cycloidal`; called at times t [s]
        it returns the position [m], velocity [m/s] and acceleration [m/s²], arrays of the
        shape of t.

    Raises
    ------
    ValueError
        An unknown ``kind``, an "s_curve" without ``jerk``, or a limit that is not a positive
        finite number.
    """
    if kind == "trapezoidal":
        return Trapezoidal(distance, max_velocity, max_acceleration, start, start_time)
    if kind == "s_curve":
        if jerk is None:
            raise ValueError("an s_curve profile needs a jerk limit")
        return SCurve(distance, max_velocity, max_acceleration, start, start_time, jerk=jerk)
    if kind == "cycloidal":
        return Cycloidal(distance, max_velocity, max_acceleration, start, start_time)
    raise ValueError(f"unknown profile kind {kind!r} (one of {', '.join(PROFILE_KINDS)})")
