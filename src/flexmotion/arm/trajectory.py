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
    """Joint torques of the rigid arm, Eq. (2.1) with q_e ≡ 0 [N·m], shape (n_t, N)."""
    z = np.zeros((q.shape[0], model.n_elastic))
    inv = model.inverse.map(q.shape[0])
    return inv(np.hstack([q, z]).T, np.hstack([qd, z]).T, np.hstack([qdd, z]).T).full().T
