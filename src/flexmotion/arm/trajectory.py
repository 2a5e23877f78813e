"""End-effector paths and the rigid joint trajectories that follow them, Kim & Lee Eqs.
(3.1) and (4.1)–(4.4)."""

from __future__ import annotations

import numpy as np


def cycloidal(t, t0: float, duration: float):
    """Δ(t), Δ̇(t), Δ̈(t) of Eq. (4.4): Δ = τ/T − sin(2πτ/T)/(2π), τ = t − t0; 0 before, 1 after."""
    t = np.asarray(t, float)
    s = np.clip((t - t0) / duration, 0.0, 1.0)
    inside = (t > t0) & (t < t0 + duration)
    d = s - np.sin(2 * np.pi * s) / (2 * np.pi)
    dd = np.where(inside, (1 - np.cos(2 * np.pi * s)) / duration, 0.0)
    ddd = np.where(inside, 2 * np.pi * np.sin(2 * np.pi * s) / duration**2, 0.0)
    return d, dd, ddd


def straight_line(t, start, end, t0: float, duration: float):
    """Position, velocity and acceleration (n_t, 2) along a straight line, Eqs. (4.1)–(4.3) [m]."""
    start, end = np.asarray(start, float), np.asarray(end, float)
    d, dd, ddd = cycloidal(t, t0, duration)
    delta = end - start
    return start + d[:, None] * delta, dd[:, None] * delta, ddd[:, None] * delta


class ReachError(ValueError):
    """A target is out of reach or the path passes through a singular configuration."""


def rigid_ik(model, target, q_guess, tol: float = 1e-12, max_iter: int = 50) -> np.ndarray:
    """Joint angles q_r with φ(q_r, 0) = target (Eq. (3.1), first line), by Newton's method
    with the pseudo-inverse φ_r⁺ = (φ_rᵀφ_r)⁻¹φ_rᵀ. ``q_guess`` selects the elbow."""
    q = np.asarray(q_guess, float).copy()
    zeros = np.zeros(model.n_elastic)
    target = np.asarray(target, float)
    for _ in range(max_iter):
        full = np.concatenate([q, zeros])
        r = target - model.tip(full).full().ravel()
        if np.linalg.norm(r) < tol:
            return q
        Jr = model.tip_jacobian(full)[0].full()
        if np.linalg.svd(Jr, compute_uv=False).min() < 1e-9:
            raise ReachError(f"singular configuration at q = {np.round(q, 6).tolist()} on the way to {target.tolist()}")
        q = q + np.linalg.pinv(Jr) @ r
    raise ReachError(f"target {target.tolist()} out of reach (residual {np.linalg.norm(r):.3g} m)")


def rigid_joint_trajectory(model, t, x, xd, xdd, q_guess):
    """q_r*, q̇_r*, q̈_r* of Eq. (3.1): the joint motion of the rigid arm that follows x(t)."""
    N = model.n_joints
    zeros = np.zeros(model.n_elastic)
    q = np.zeros((len(t), N))
    qd = np.zeros_like(q)
    qdd = np.zeros_like(q)
    guess = np.asarray(q_guess, float)
    for k in range(len(t)):
        q[k] = guess = rigid_ik(model, x[k], guess)
        full = np.concatenate([q[k], zeros])
        Jp = np.linalg.pinv(model.tip_jacobian(full)[0].full())
        qd[k] = Jp @ xd[k]
        gamma = model.gamma(full, np.concatenate([qd[k], zeros])).full().ravel()
        qdd[k] = Jp @ (xdd[k] - gamma)
    return q, qd, qdd


def rigid_torques(model, q, qd, qdd) -> np.ndarray:
    """Joint torques of the rigid arm, Eq. (2.1) with q_e ≡ 0 [N·m], shape (n_t, N); an
    InputError naming the move if they are not finite (a move too fast, or links too heavy, for
    double precision)."""
    from ..io.errors import InputError
    z = np.zeros((q.shape[0], model.n_elastic))
    inv = model.inverse.map(q.shape[0])
    tau = inv(np.hstack([q, z]).T, np.hstack([qd, z]).T, np.hstack([qdd, z]).T).full().T
    bad = np.nonzero(~np.isfinite(tau).all(axis=1))[0]
    if bad.size:
        raise InputError(f"move: the rigid-model torques are not finite (first at sample {bad[0]} of {len(tau)}): "
                         "the move is too fast, or the links too heavy, for double precision")
    return tau


# -- desired end-effector paths ---------------------------------------------------------------
# Each path gives x̄(t), x̄̇(t), x̄̈(t) (n_t, 2) for any t: at rest at `start` before t0 and at
# `end` after tf = t0 + duration, C¹ at least (Eq. (2.4)), zero velocity at t0 and tf (2.5).

class StraightPath:
    """A straight line from ``start`` to ``end`` with the cycloidal profile, Eqs. (4.1)–(4.4)."""

    def __init__(self, start, end, t0: float, duration: float):
        self.start, self.end = np.asarray(start, float), np.asarray(end, float)
        self.t0, self.duration = float(t0), float(duration)

    @property
    def tf(self) -> float:
        return self.t0 + self.duration

    @property
    def breaks(self) -> tuple:
        """Times where the path's jerk jumps [s]."""
        return (self.t0, self.tf)

    def __call__(self, t):
        return straight_line(np.atleast_1d(t), self.start, self.end, self.t0, self.duration)


class PolylinePath(StraightPath):
    """Straight segments through ``waypoints`` (k, 2), stopping at each one: segment i follows
    the cycloidal profile (4.4) over a time share ∝ √(its length), so every segment reaches
    the same peak acceleration 2πLᵢ/Tᵢ² [m/s²]."""

    def __init__(self, waypoints, t0: float, duration: float):
        self.points = np.asarray(waypoints, float)
        lengths = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        if np.any(lengths <= 0):
            raise ValueError("waypoints: two consecutive points coincide")
        share = np.sqrt(lengths) / np.sqrt(lengths).sum()
        self.segment_times = t0 + duration * np.concatenate([[0.0], np.cumsum(share)])
        super().__init__(self.points[0], self.points[-1], t0, duration)

    def __call__(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        seg = np.clip(np.searchsorted(self.segment_times, t, side="right") - 1, 0, len(self.points) - 2)
        pos, vel, acc = np.empty((t.size, 2)), np.empty((t.size, 2)), np.empty((t.size, 2))
        for i in np.unique(seg):
            k = seg == i
            a, b = self.segment_times[i], self.segment_times[i + 1]
            pos[k], vel[k], acc[k] = straight_line(t[k], self.points[i], self.points[i + 1], a, b - a)
        return pos, vel, acc

    @property
    def breaks(self) -> tuple:
        return tuple(self.segment_times)


class SplinePath(StraightPath):
    """A C² cubic spline through ``waypoints`` (not-a-knot, parametrised by normalised chord
    length u ∈ [0, 1]), traversed with u = Δ(t) of Eq. (4.4): at rest at both ends."""

    def __init__(self, waypoints, t0: float, duration: float):
        from scipy.interpolate import CubicSpline
        self.points = np.asarray(waypoints, float)
        chord = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        if np.any(chord <= 0):
            raise ValueError("waypoints: two consecutive points coincide")
        u = np.concatenate([[0.0], np.cumsum(chord)]) / chord.sum()
        bc = "not-a-knot" if len(u) > 3 else "natural"
        self.spline = CubicSpline(u, self.points, bc_type=bc)
        super().__init__(self.points[0], self.points[-1], t0, duration)

    def __call__(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        d, dd, ddd = cycloidal(t, self.t0, self.duration)
        p, p1, p2 = self.spline(d), self.spline(d, 1), self.spline(d, 2)
        return p, p1 * dd[:, None], p2 * dd[:, None] ** 2 + p1 * ddd[:, None]
