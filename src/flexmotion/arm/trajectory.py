"""End-effector paths and the rigid joint trajectories that follow them, Kim & Lee Eqs.
(3.1) and (4.1)–(4.4)."""

from __future__ import annotations

import weakref
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import InputError

__all__ = ["cycloidal", "straight_line", "ReachError", "task_functions", "rigid_ik", "BRANCH_POINTS",
           "rigid_joint_trajectory", "rigid_motion", "MinimumNorm", "rigid_torques", "StraightPath", "PolylinePath",
           "SplinePath", "OrientedPath"]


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
    """Position, velocity and acceleration (n_t, 2) along a straight line, Eqs. (4.1)–(4.3) [m].

    x̄(t) = start + Δ(t)(end − start), with the cycloidal profile Δ of Eq. (4.4) (:func:`cycloidal`):
    at rest at ``start`` before t0 and at ``end`` after t0 + duration.

    Parameters
    ----------
    t : array_like, shape (n_t,)
        Times [s].
    start, end : array_like, shape (d,)
        The line's end points [m], d = 2 for the tip (x, y).
    t0 : float
        Start of the move [s].
    duration : float
        Duration T of the move [s], > 0.

    Returns
    -------
    (pos, vel, acc) : tuple of ndarray, each (n_t, d)
        x̄ [m], x̄̇ [m/s] and x̄̈ [m/s²] at the times ``t``.
    """
    start, end = np.asarray(start, float), np.asarray(end, float)
    d, dd, ddd = cycloidal(t, t0, duration)
    delta = end - start
    return start + d[:, None] * delta, dd[:, None] * delta, ddd[:, None] * delta


class ReachError(InputError):
    """A target is out of reach or the path passes through a singular configuration."""


_TASKS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def task_functions(model, oriented: bool = False) -> tuple[ca.Function, ca.Function, ca.Function, ca.Function]:
    """The task coordinates y(q) of the arm and their derivatives: y = the tip (x, y) [m]
    (Eq. (2.3)), followed, when ``oriented``, by the tool's angle, the tangent angle of the last
    link at its tip [rad]. Returns the CasADi functions y(q), ∂y/∂q_r (q), γ(q, q̇) with
    ÿ = ∂y/∂q q̈ + γ, and ẏ(q, q̇) = ∂y/∂q q̇ (joints and modes)."""
    cache = _TASKS.setdefault(model, {})
    if oriented not in cache:
        q, qd, N = model.q_sym, model.qd_sym, model.n_joints
        y = model.tip(q)
        if oriented:
            y = ca.vertcat(y, model.frames(q)[2, -1])
        J = ca.jacobian(y, q)
        gamma = ca.mtimes(ca.jacobian(ca.mtimes(J, qd), q), qd)
        cache[oriented] = (ca.Function("task", [q], [y]), ca.Function("task_jacobian", [q], [J[:, :N]]),
                           ca.Function("task_gamma", [q, qd], [gamma]),
                           ca.Function("task_rate", [q, qd], [ca.mtimes(J, qd)]))
    return cache[oriented]


def rigid_ik(model, target, q_guess, tol: float = 1e-12, max_iter: int = 50) -> np.ndarray:
    """Joint angles q_r with y(q_r, 0) = target (Eq. (3.1), first line), by Newton's method
    with the pseudo-inverse φ_r⁺ (minimum-norm steps for a redundant arm). ``target``: the tip
    (x, y) [m], or (x, y, tool angle [rad]) for an oriented task (``task_functions``).
    ``q_guess`` selects the elbow (and, for a redundant arm, the pose near which it ends).

    Parameters
    ----------
    model : ArmModel
        The arm; its tip (Eq. (2.3)) with the links undeformed (q_e = 0).
    target : array_like, shape (2,) or (3,)
        Tip position (x, y) [m], or (x, y [m], tool angle [rad]) for an oriented task.
    q_guess : array_like, shape (N,)
        Starting joint angles of Newton's method [rad]: chooses the IK branch.
    tol : float
        Convergence tolerance on the Euclidean norm of the task residual [m] (with the tool
        angle: its [rad] in the same norm) (default 1e-12).
    max_iter : int
        Largest number of Newton steps [-] (default 50).

    Returns
    -------
    ndarray, shape (N,)
        The joint angles q_r [rad].

    Raises
    ------
    ReachError
        The task Jacobian becomes singular on the way (smallest singular value < 1e-9), or the
        target is out of reach (no convergence in ``max_iter`` steps).
    """
    q = np.asarray(q_guess, float).copy()
    zeros = np.zeros(model.n_elastic)
    target = np.asarray(target, float)
    task, jac = task_functions(model, oriented=target.size == 3)[:2]
    for _ in range(max_iter):
        full = np.concatenate([q, zeros])
        r = target - task(full).full().ravel()
        if np.linalg.norm(r) < tol:
            return q
        Jr = jac(full).full()
        if np.linalg.svd(Jr, compute_uv=False).min() < 1e-9:
            raise ReachError(f"singular configuration at q = {np.round(q, 6).tolist()} on the way to {target.tolist()}")
        q = q + np.linalg.pinv(Jr) @ r
    raise ReachError(f"target {target.tolist()} out of reach (residual {np.linalg.norm(r):.3g} m)")


BRANCH_POINTS = 64     # rigid_joint_trajectory: points solved one after the other to follow the branch


def rigid_joint_trajectory(model, t, x, xd, xdd, q_guess, tol: float = 1e-12, max_iter: int = 50):
    """q_r*, q̇_r*, q̈_r* of Eq. (3.1): the joint motion of the rigid arm that follows the task
    path x(t) (n_t, 2) [m], or (n_t, 3) with the tool angle [rad], at the increasing times ``t``
    [s], when the task determines it: as many task coordinates as joints (for a redundant arm
    see :class:`MinimumNorm`). Each point solves y(q_r) = x to ``tol`` by Newton's method.

    The IK branch is followed by continuation from ``q_guess`` over at most
    :data:`BRANCH_POINTS` points spread over the path (:func:`rigid_ik`, one after the other);
    every point then starts from that branch interpolated in time, and all are solved together
    (one mapped CasADi call per iteration): pointwise continuation over thousands of samples
    took 6 s of a 16 s ``arm solve``. q̇ = φ_r⁺ ẋ, q̈ = φ_r⁺ (ẍ − γ) (3.1)."""
    N = model.n_joints
    t, x = np.asarray(t, float), np.asarray(x, float)
    if x.shape[1] < N:
        raise ValueError(f"{N} joints and {x.shape[1]} task coordinates: the rigid IK (3.1) is not unique; "
                         "resolve the redundancy (MinimumNorm)")
    task, jac, gam, _ = task_functions(model, oriented=x.shape[1] == 3)
    n, d = len(t), x.shape[1]
    anchors = np.unique(np.linspace(0, n - 1, min(n, BRANCH_POINTS)).round().astype(int))
    branch, guess = [], np.asarray(q_guess, float)
    for k in anchors:
        branch.append(guess := rigid_ik(model, x[k], guess, tol, max_iter))
    branch = np.array(branch)
    q = np.column_stack([np.interp(t, t[anchors], branch[:, j]) for j in range(N)]) if n > 1 else branch.copy()
    full = np.zeros((n, model.n))
    task_n, jac_n = task.map(n), jac.map(n)
    for _ in range(max_iter + 1):
        full[:, :N] = q
        r = x - task_n(full.T).full().T
        J = jac_n(full.T).full().reshape(d, n, N).transpose(1, 0, 2)         # (n, d, N)
        sigma = np.linalg.svd(J, compute_uv=False).min(axis=1)
        if np.any(sigma < 1e-9):
            k = int(np.argmax(sigma < 1e-9))
            raise ReachError(f"singular configuration at q = {np.round(q[k], 6).tolist()} on the way to "
                             f"{x[k].tolist()}")
        residual = np.linalg.norm(r, axis=1)
        if residual.max() < tol:
            break
        q = q + np.einsum("nij,nj->ni", np.linalg.pinv(J), r)
    else:
        k = int(np.argmax(residual))
        raise ReachError(f"target {x[k].tolist()} out of reach (residual {residual[k]:.3g} m)")
    Jp = np.linalg.pinv(J)
    qd = np.einsum("nij,nj->ni", Jp, np.asarray(xd, float))
    vel = np.zeros((n, model.n))
    vel[:, :N] = qd
    gamma = gam.map(n)(full.T, vel.T).full().T
    qdd = np.einsum("nij,nj->ni", Jp, np.asarray(xdd, float) - gamma)
    return q, qd, qdd


def rigid_motion(model, path, t, q_guess, redundancy=None):
    """q_r*, q̇_r*, q̈_r* (n_t, N) of Eq. (3.1) at the increasing times ``t`` [s] for the task path
    ``path``: pointwise IK when the task determines the joints, else by ``redundancy``
    (:class:`MinimumNorm`) integrated from t[0].

    Eq. (3.1): y(q_r*) = x̄, q̇_r* = φ_r⁺ x̄̇, q̈_r* = φ_r⁺ (x̄̈ − γ), φ_r and γ from the tip
    kinematics (2.3) (pointwise IK, :func:`rigid_joint_trajectory`), or the resolved-rate law
    of :class:`MinimumNorm`.

    Parameters
    ----------
    model : ArmModel
        The arm (N = ``model.n_joints`` joints); rigid links (q_e = 0).
    path : callable
        t (n_t,) [s] → (x̄, x̄̇, x̄̈), each (n_t, 2) [m, m/s, m/s²], or (n_t, 3) with the tool
        angle [rad, rad/s, rad/s²] (e.g. :class:`StraightPath`, :class:`OrientedPath`).
    t : array_like, shape (n_t,)
        Increasing times [s].
    q_guess : array_like, shape (N,)
        Joint angles near the start pose [rad]: selects the IK branch (the elbow).
    redundancy : MinimumNorm, optional
        How to resolve a redundant arm (more joints than task coordinates); None when the task
        determines the joints.

    Returns
    -------
    (q, qd, qdd) : tuple of ndarray, each (n_t, N)
        q_r* [rad], q̇_r* [rad/s] and q̈_r* [rad/s²] at the times ``t``.

    Raises
    ------
    ValueError
        Fewer task coordinates than joints and no ``redundancy``.
    ReachError
        The path leaves the reach, passes a singular configuration, or the minimum-norm motion
        leaves the path (by more than 1e-9 m) or cannot be integrated.
    """
    t = np.asarray(t, float)
    if redundancy is None:
        return rigid_joint_trajectory(model, t, *path(t), q_guess)
    y0 = path(t[:1])[0]
    return redundancy.trajectory(model, path, float(t[0]), float(t[-1]), q_guess, oriented=y0.shape[1] == 3)(t)


@dataclass(frozen=True)
class MinimumNorm:
    """A stated resolution of a redundant arm (more joints than task coordinates): the
    minimum-norm joint velocity plus a posture term, the resolved-rate law

        q̇_r = J⁺ ẏ + k (I − J⁺J)(q_p − q_r),    J = ∂y/∂q_r (rigid links), J⁺ = Jᵀ(JJᵀ)⁻¹,

    integrated from the start pose q_p (the rigid IK of the path's start from the elbow guess),
    which is also the posture the null-space term pulls towards with the rate ``posture_gain``
    k [1/s] (0: none, the pure minimum-norm motion; the self-motion it adds decays as e^{−kt}
    and is zero at rest in the start pose). q̈_r = ∂g/∂q_r q̇_r + J⁺ ÿ for q̇_r = g(q_r, ẏ)
    (the task's γ term enters through J⁺'s dependence on q_r: exact differentiation of g by
    CasADi). The integration (DOP853, rtol 1e-12) is checked: the task must stay on the path
    to 1e-9 m."""
    posture_gain: float = 0.0

    def trajectory(self, model, path, t_start: float, t_end: float, q_guess, oriented: bool = False):
        """A callable t → (q_r*, q̇_r*, q̈_r*) over [t_start, t_end] for the task path ``path``."""
        from scipy.integrate import solve_ivp
        N = model.n_joints
        task, jac = task_functions(model, oriented)[:2]
        d = 2 + oriented
        q_s, yd_s = ca.SX.sym("q", N), ca.SX.sym("yd", d)
        full = ca.vertcat(q_s, ca.DM.zeros(model.n_elastic))
        J = jac(full)
        Jp = ca.mtimes(J.T, ca.inv(ca.mtimes(J, J.T)))
        q_start = rigid_ik(model, path(np.array([t_start]))[0][0, :d], q_guess)
        g = ca.mtimes(Jp, yd_s) + self.posture_gain * ca.mtimes(ca.DM.eye(N) - ca.mtimes(Jp, J), ca.DM(q_start) - q_s)
        rate = ca.Function("rate", [q_s, yd_s], [g, ca.jacobian(g, q_s), Jp])

        def rhs(tt, q):
            _, yd, _ = path(np.array([tt]))
            return rate(q, yd[0, :d])[0].full().ravel()
        sol = solve_ivp(rhs, (t_start, t_end), q_start, method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True,
                        max_step=(t_end - t_start) / 200)
        if not sol.success:
            raise ReachError(f"the minimum-norm joint motion could not be integrated ({sol.message})")

        def motion(ts):
            ts = np.atleast_1d(np.asarray(ts, float))
            y, yd, ydd = (a[:, :d] for a in path(ts))
            q = sol.sol(np.clip(ts, t_start, t_end)).T
            qd, qdd = np.empty_like(q), np.empty_like(q)
            for k in range(ts.size):
                g_k, dg, Jp_k = (a.full() for a in rate(q[k], yd[k]))
                qd[k] = g_k.ravel()
                qdd[k] = dg @ qd[k] + Jp_k @ ydd[k]
            off = max(float(np.linalg.norm(task(np.concatenate([q[k], np.zeros(model.n_elastic)])).full().ravel()
                                           - y[k])) for k in range(ts.size))
            if off > 1e-9:
                raise ReachError(f"the minimum-norm joint motion leaves the path by {off:.3g} m (a singular pose?)")
            return q, qd, qdd
        return motion


def rigid_torques(model, q, qd, qdd) -> np.ndarray:
    """Joint torques of the rigid arm, Eq. (2.1) with q_e ≡ 0 [N·m], shape (n_t, N); an
    InputError naming the move if they are not finite (a move too fast, or links too heavy, for
    double precision).

    τ = M_rr(q_r, 0) q̈_r + f_r(q_r, 0, q̇_r, 0): the first N rows of Eq. (2.1) with the elastic
    coordinates, rates and accelerations zero (``model.inverse``).

    Parameters
    ----------
    model : ArmModel
        The arm (N = ``model.n_joints`` joints).
    q : ndarray, shape (n_t, N)
        Joint angles q_r [rad].
    qd : ndarray, shape (n_t, N)
        Joint rates q̇_r [rad/s].
    qdd : ndarray, shape (n_t, N)
        Joint accelerations q̈_r [rad/s²].

    Returns
    -------
    ndarray, shape (n_t, N)
        Joint torques τ [N m].

    Raises
    ------
    InputError
        A torque is not finite (key "move").
    """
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


class OrientedPath:
    """A tip path with the tool's angle as a third task coordinate: ``path`` (x̄, its rates)
    and the angle φ̄(t) = φ_start + (φ_end − φ_start) Δ(t) [rad] with the cycloidal profile Δ of
    Eq. (4.4) over the move, whatever the path's shape; __call__ gives (n_t, 3) arrays
    (x, y, φ) and their first and second time derivatives [m, rad; /s; /s²]."""

    def __init__(self, path, angle_start: float, angle_end: float):
        self.path = path
        self.angles = (float(angle_start), float(angle_end))
        self.t0, self.tf = path.t0, path.tf
        self.breaks = tuple(getattr(path, "breaks", ()))

    def __call__(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        pos, vel, acc = self.path(t)
        d, dd, ddd = cycloidal(t, self.t0, self.tf - self.t0)
        span = self.angles[1] - self.angles[0]
        return (np.column_stack([pos, self.angles[0] + span * d]), np.column_stack([vel, span * dd]),
                np.column_stack([acc, span * ddd]))
