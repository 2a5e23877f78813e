"""Inverse kinematics of a flexible arm as an optimal-control problem, Kim & Lee Sec. 3.

The rigid arm that follows the desired tip path x̄(t) exactly has joint motion q_r*(t)
(Eq. (3.1)). The flexible arm's joints deviate from it by Δq_r = q_r − q_r* (3.2). With state
x = (Δq_r, q_e, Δq̇_r, q̇_e) (3.3) and control u = Δq̈_r (3.4), the elastic equation (2.2)
gives the state equation (3.9)

    ẋ = (Δq̇_r, q̇_e, u, −M_ee⁻¹ [M_er (q̈_r* + u) + f_e]),

(the printed (3.9) has q̇_r* for q̈_r*: erratum E6), and the optimal joint motion minimises

    J = ½ ∫ |χ − x̄|²_{A_p} + |χ̇ − x̄̇|²_{A_v} + |u|²_B dt      (3.6)–(3.7)

over the horizon [t0⁻, tf⁺], χ = φ(q) the tip, with the arm in static equilibrium (2.6) with
its tip on the path at both ends (3.18). The joint torques then follow from the joint
equation (2.1) (Sec. 3.6, inverse dynamics).

``ArmOCP`` holds the problem: its CasADi functions of (x, u, p) with p the time-dependent data
(q_r*, q̇_r*, q̈_r*, x̄, x̄̇) at one instant, the boundary states and the reference. The
solvers (``direct``, ``shooting``) take an ArmOCP and return an ``OCPSolution``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import weakref
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .model import ArmModel
from .trajectory import ReachError, rigid_ik, rigid_joint_trajectory, task_functions

__all__ = ["Weights", "static_pose", "ArmOCP", "OCPSolution", "HISTORIES", "non_finite", "flag_non_finite",
           "interpolate", "cost_of"]


@dataclass(frozen=True)
class Weights:
    """Diagonals of A_p (2,) [1/(m²·s)], A_v (2,) [s/m²] and B (N,) [s³/rad²] of (3.6)."""

    position: tuple
    velocity: tuple
    control: tuple

    @classmethod
    def from_tolerances(cls, horizon_s: float, position_m: float, velocity_m_s: float,
                        acceleration_rad_s2: float, n_joints: int, angle_rad: float | None = None,
                        angular_velocity_rad_s: float | None = None) -> Weights:
        """Eq. (3.8): 1/A_p = T·(largest allowed tip error)², 1/A_v = T·(largest allowed tip
        velocity error)², 1/B = T·(largest allowed joint acceleration change)², T = tf⁺ − t0⁻;
        with ``angle_rad`` and ``angular_velocity_rad_s`` (an oriented task: the tool angle as a
        third task coordinate) A_p and A_v get a third entry [1/(rad²·s), s/rad²] the same way."""
        T = float(horizon_s)
        position, velocity = (1 / (T * position_m**2),) * 2, (1 / (T * velocity_m_s**2),) * 2
        if angle_rad is not None:
            position += (1 / (T * angle_rad**2),)
            velocity += (1 / (T * angular_velocity_rad_s**2),)
        return cls(position, velocity, (1 / (T * acceleration_rad_s2**2),) * n_joints)


def static_pose(model: ArmModel, target, q_guess, tol: float = 1e-13, max_iter: int = 50):
    """(q̄_r, q̄_e) of Eq. (2.6): at rest in static equilibrium, f_e(q̄_r, q̄_e, 0, 0) = 0, with the
    deflected tip at ``target`` [m] (or, given three values, the tip and the tool angle [rad]:
    ``trajectory.task_functions``). Newton's method on both conditions together (minimum-norm
    steps when the arm is redundant), started from the rigid IK of the target."""
    N = model.n_joints
    target = np.asarray(target, float)
    q_rigid = rigid_ik(model, target, q_guess)
    q = np.concatenate([q_rigid, np.zeros(model.n_elastic)])
    fn = _static_residual(model, oriented=target.size == 3)
    with np.errstate(all="ignore"):         # a diverging Newton is reported below
        for _ in range(max_iter):
            r, J = (a.full() for a in fn(q, target))
            r = r.ravel()
            d = target.size
            elastic_tol = tol * max(1.0, np.abs(model.K_ee @ q[N:]).max())
            if np.linalg.norm(r[:d]) < tol and np.linalg.norm(r[d:]) <= elastic_tol:
                return q[:N], q[N:]
            if not np.all(np.isfinite(r)) or not np.all(np.isfinite(J)):
                break
            q = q - np.linalg.lstsq(J, r, rcond=None)[0]
        residual = f"residual {np.linalg.norm(r):.3g}"
    raise model.equilibrium_failure(q_rigid, residual, otherwise=ReachError(
        f"no static equilibrium with the tip at {target.tolist()} ({residual})"))


_STATIC_RESIDUALS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _static_residual(model: ArmModel, oriented: bool = False) -> ca.Function:
    cache = _STATIC_RESIDUALS.setdefault(model, {})
    if oriented not in cache:
        task = task_functions(model, oriented)[0]
        q, target = model.q_sym, ca.SX.sym("target", 2 + oriented)
        r = ca.vertcat(task(q) - target, model.elastic_force(q)[model.n_joints:])
        cache[oriented] = ca.Function("static_residual", [q, target], [r, ca.jacobian(r, q)])
    return cache[oriented]


class ArmOCP:
    """The optimal-control problem (3.3)–(3.9), (3.18) for one arm, path, weights and horizon.

    ``path`` is a callable t → (x̄, x̄̇, x̄̈) (see trajectory.StraightPath) with attributes t0 and
    tf, each (n_t, 2), or (n_t, 3) with the tool angle as a third task coordinate
    (trajectory.OrientedPath); the horizon [t_start, t_end] ⊇ [t0, tf] [s]; ``elbow_guess``
    picks the IK branch. ``redundancy`` (trajectory.MinimumNorm) resolves an arm with more
    joints than task coordinates, for which the rigid IK (3.1) is not unique."""

    def __init__(self, model: ArmModel, path, weights: Weights, t_start: float, t_end: float,
                 elbow_guess, redundancy=None):
        if not (t_start <= path.t0 and path.tf <= t_end):
            raise ValueError("the horizon must contain the motion")
        self.model, self.path, self.weights = model, path, weights
        self.t_start, self.t_end = float(t_start), float(t_end)
        self.elbow_guess = np.asarray(elbow_guess, float)
        N, M = model.n_joints, model.n_elastic
        self.n_joints, self.n_elastic = N, M
        self.n_task = d = path(np.array([self.t_start]))[0].shape[1]
        if len(weights.position) != d or len(weights.velocity) != d:
            raise ValueError(f"the path has {d} task coordinates, the weights {len(weights.position)}")
        if N > d and redundancy is None:
            raise ValueError(f"{N} joints and {d} task coordinates: give the redundancy resolution")
        self.redundancy, self._motion = redundancy, None
        self.nx, self.nu, self.np = 2 * (N + M), N, 3 * N + 2 * d
        self._build()
        self.x_start = self._boundary(self.t_start)
        self.x_end = self._boundary(self.t_end)

    # -- the problem's functions ------------------------------------------------------------------
    def _build(self) -> None:
        m, N, M = self.model, self.n_joints, self.n_elastic
        x, u, p = ca.SX.sym("x", self.nx), ca.SX.sym("u", self.nu), ca.SX.sym("p", self.np)
        dqr, qe, dqrd, qed = x[:N], x[N:N + M], x[N + M:2 * N + M], x[2 * N + M:]
        qr_ref, qrd_ref, qrdd_ref = p[:N], p[N:2 * N], p[2 * N:3 * N]
        d = self.n_task
        tip_ref, tipd_ref = p[3 * N:3 * N + d], p[3 * N + d:]
        q = ca.vertcat(qr_ref + dqr, qe)
        qd = ca.vertcat(qrd_ref + dqrd, qed)
        qrdd = qrdd_ref + u
        Mq = m.mass_matrix(q)
        f = m.bias(q, qd)
        qedd = -ca.solve(Mq[N:, N:], ca.mtimes(Mq[N:, :N], qrdd) + f[N:])        # (2.2)
        xdot = ca.vertcat(dqrd, qed, u, qedd)                                     # (3.9)
        tip = m.tip(q)
        phi_r, phi_e = m.tip_jacobian(q)
        tipd = ca.mtimes(phi_r, qd[:N]) + ca.mtimes(phi_e, qed)                    # (2.3)
        y, yd = tip, tipd
        if d == 3:                      # with the tool angle and its rate: the last link's tip tangent
            task, _, _, task_rate = task_functions(m, oriented=True)
            y, yd = task(q), task_rate(q, ca.vertcat(qd[:N], qed))
        w = self.weights
        r = ca.vertcat(np.sqrt(w.position) * (y - tip_ref), np.sqrt(w.velocity) * (yd - tipd_ref),
                       np.sqrt(w.control) * u)                                    # ½|r|² = L of (3.7)
        tau = ca.mtimes(Mq[:N, :N], qrdd) + ca.mtimes(Mq[:N, N:], qedd) + f[:N]    # (2.1), Sec. 3.6
        self.sym = {"x": x, "u": u, "p": p, "xdot": xdot, "residual": r, "L": 0.5 * ca.dot(r, r)}
        self.ode = ca.Function("ode", [x, u, p], [xdot], ["x", "u", "p"], ["xdot"])
        self.residual = ca.Function("residual", [x, u, p], [r], ["x", "u", "p"], ["r"])
        self.outputs = ca.Function("outputs", [x, u, p], [q, qd, ca.vertcat(qrdd, qedd), tau, tip, tipd, y],
                                   ["x", "u", "p"], ["q", "qd", "qdd", "tau", "tip", "tipd", "task"])

    def with_path(self, path) -> ArmOCP:
        """The same problem (model, weights, horizon and the symbolic functions, so a solver
        built for this one serves it: ``DirectSolver.retarget``) for another desired ``path``,
        with its own reference and boundary states (3.18)."""
        if not (self.t_start <= path.t0 and path.tf <= self.t_end):
            raise ValueError("the horizon must contain the motion")
        new = copy.copy(self)
        new.path, new._motion = path, None
        new.x_start, new.x_end = new._boundary(new.t_start), new._boundary(new.t_end)
        return new

    # -- time-dependent data ----------------------------------------------------------------------
    def reference(self, t) -> np.ndarray:
        """p(t) = (q_r*, q̇_r*, q̈_r*, x̄, x̄̇) at the times ``t`` (any order), (n_t, 3N+4): the rigid
        joint motion of Eq. (3.1) by continuation along the sorted times."""
        t = np.atleast_1d(np.asarray(t, float))
        order = np.argsort(t, kind="stable")
        ts = t[order]
        pos, vel, acc = self.path(ts)
        if self.redundancy is None:
            qr, qrd, qrdd = rigid_joint_trajectory(self.model, ts, pos, vel, acc, self.elbow_guess)
        else:
            if self._motion is None:
                self._motion = self.redundancy.trajectory(self.model, self.path, self.t_start, self.t_end,
                                                          self.elbow_guess, oriented=self.n_task == 3)
            qr, qrd, qrdd = self._motion(ts)
        out = np.empty((t.size, self.np))
        out[order] = np.hstack([qr, qrd, qrdd, pos, vel])
        return out

    def _boundary(self, t: float) -> np.ndarray:
        """x(t0⁻), x(tf⁺) of (3.18): the static pose (2.6) relative to the rigid reference."""
        p = self.reference([t])[0]
        N = self.n_joints
        qr, qe = static_pose(self.model, p[3 * N:3 * N + self.n_task], p[:N])
        return np.concatenate([qr - p[:N], qe, np.zeros(self.nx // 2)])

    # -- results ----------------------------------------------------------------------------------
    def evaluate(self, t, x, u, p=None) -> dict:
        """Physical histories from states x (n_t, nx) and controls u (n_t, N) at times t: q, q̇, q̈
        (joints then modes), τ (2.1), the predicted tip and its velocity, the desired ones, and
        the Lagrangian (3.7)."""
        p = self.reference(t) if p is None else p
        n = len(t)
        out = self.outputs.map(n)(np.asarray(x).T, np.asarray(u).T, p.T)
        q, qd, qdd, tau, tip, tipd, task = (a.full().T for a in out)
        N, d = self.n_joints, self.n_task
        H = {"t": np.asarray(t, float), "q": q, "qd": qd, "qdd": qdd, "tau": tau, "tip": tip,
             "tip_velocity": tipd, "desired": p[:, 3 * N:3 * N + 2], "desired_velocity": p[:, 3 * N + d:3 * N + d + 2],
             "reference_q": p[:, :N]}
        if d == 3:
            H["tool_angle"], H["desired_tool_angle"] = task[:, 2], p[:, 3 * N + 2]
        return H


@dataclass
class OCPSolution:
    """A solved (or failed) problem. Histories on the uniform grid ``t`` over the horizon."""

    method: str
    status: str                 # "converged" or why not
    converged: bool
    iterations: int
    cost: float                 # J of (3.6)
    residual: float             # the method's own convergence measure (see ``residual_kind``)
    residual_kind: str
    t: np.ndarray
    x: np.ndarray               # (n_t, nx)
    u: np.ndarray               # (n_t, N) [rad/s²]
    solve_time_s: float = 0.0
    build_time_s: float = 0.0
    info: dict = field(default_factory=dict)


HISTORIES = ("q", "qd", "qdd", "tau", "tip", "tip_velocity")   # the results of ArmOCP.evaluate


def non_finite(histories: dict) -> list[str]:
    """The names of the histories of :meth:`ArmOCP.evaluate` that hold a non-finite value."""
    return [k for k in HISTORIES if not np.all(np.isfinite(histories[k]))]


def flag_non_finite(sol: OCPSolution, names: list[str]) -> OCPSolution:
    """``sol`` as it is when ``names`` (from :func:`non_finite`) is empty; otherwise a copy that
    says it is no solution: not converged, its status starting with "non-finite", cost and
    residual NaN (never a small number standing for a result that is not one)."""
    if not names:
        return sol
    return dataclasses.replace(sol, converged=False, cost=math.nan, residual=math.nan,
                               status=f"non-finite solution ({', '.join(names)}); solver: {sol.status}")


def interpolate(ocp: ArmOCP, sol: OCPSolution, t) -> tuple[np.ndarray, np.ndarray]:
    """States and controls of a solution at times t: x by the cubic Hermite through (x, ẋ) at
    the solution's grid points (exactly the collocation polynomial of the direct method),
    u linearly (the direct method's controls are piecewise linear)."""
    T, X, U = sol.t, sol.x, sol.u
    F = ocp.ode.map(len(T))(X.T, U.T, ocp.reference(T).T).full().T
    t = np.asarray(t, float)
    k = np.clip(np.searchsorted(T, t, side="right") - 1, 0, len(T) - 2)
    h = (T[k + 1] - T[k])[:, None]
    s = (t[:, None] - T[k][:, None]) / h
    h00, h10, h01, h11 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s, -2 * s**3 + 3 * s**2, s**3 - s**2
    x = h00 * X[k] + h10 * h * F[k] + h01 * X[k + 1] + h11 * h * F[k + 1]
    return x, (1 - s) * U[k] + s * U[k + 1]


def cost_of(ocp: ArmOCP, t, x, u, p=None) -> float:
    """J of (3.6) by composite Simpson's rule on a uniform grid with an even number of steps
    (trapezoid otherwise)."""
    t = np.asarray(t, float)
    h = (t[-1] - t[0]) / (len(t) - 1)
    if np.ptp(np.diff(t)) > 1e-9 * h:
        raise ValueError("cost_of needs a uniform grid")
    p = ocp.reference(t) if p is None else p
    r = ocp.residual.map(len(t))(np.asarray(x).T, np.asarray(u).T, p.T).full()
    L = 0.5 * np.sum(r * r, axis=0)
    if (len(t) - 1) % 2 == 0:
        w = np.ones(len(t))
        w[1:-1:2], w[2:-1:2] = 4, 2
        return float(h / 3 * w @ L)
    return float(h * (L.sum() - 0.5 * (L[0] + L[-1])))
