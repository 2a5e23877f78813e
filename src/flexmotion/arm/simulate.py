"""Forward simulation of the flexible arm under given joint torques.

The equations of motion are integrated by SUNDIALS CVODES (variable-order BDF with error
control, exact Jacobian from CasADi), which copes with the stiff high modes; torques are a
piecewise-linear function of time held after their last sample. An optional joint PD loop
(``JointFeedback``) adds τ_fb = k_p∘(q_ref − q_r) + k_d∘(q̇_ref − q̇_r) around a reference
interpolated by cubic Hermite polynomials, inside the CasADi expression so that CVODES keeps
the exact Jacobian of the closed loop.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..io.limits import check_grid
from .model import ArmModel


class SimulationError(RuntimeError):
    """The integrator failed; the message says where and why."""


@dataclass
class SimResult:
    t: np.ndarray           # s
    q: np.ndarray           # (n_t, n): joint angles [rad] then modal coordinates [m]
    qd: np.ndarray          # (n_t, n)
    tip: np.ndarray         # (n_t, 2) end-effector position [m]
    n_joints: int
    wall_time_s: float = 0.0
    stats: dict = field(default_factory=dict)
    tip_velocity: np.ndarray | None = None  # (n_t, 2) φ_r q̇_r + φ_e q̇_e, Eq. (2.3) [m/s]

    def columns(self) -> tuple[list[str], np.ndarray]:
        """Header and data of sim.csv: t, q1..qN, dq1..dqN, e1..eM, tip_x, tip_y."""
        N = self.n_joints
        M = self.q.shape[1] - N
        head = (["t"] + [f"q{i + 1}" for i in range(N)] + [f"dq{i + 1}" for i in range(N)]
                + [f"e{k + 1}" for k in range(M)] + ["tip_x", "tip_y"])
        data = np.column_stack([self.t, self.q[:, :N], self.qd[:, :N], self.q[:, N:], self.tip])
        return head, data


def torque_function(t_samples: np.ndarray, tau_samples: np.ndarray) -> ca.Function:
    """τ(t): linear between samples, constant before the first and after the last [N·m]."""
    t_samples = np.asarray(t_samples, float)
    tau_samples = np.atleast_2d(np.asarray(tau_samples, float))
    t = ca.SX.sym("t")
    if t_samples.size == 1:
        return ca.Function("tau", [t], [ca.DM(tau_samples[0])])
    tc = ca.fmin(ca.fmax(t, t_samples[0]), t_samples[-1])
    cols = []
    for j in range(tau_samples.shape[1]):
        f = ca.interpolant(f"tau{j}", "linear", [t_samples.tolist()], tau_samples[:, j].tolist())
        cols.append(f(tc))
    return ca.Function("tau", [t], [ca.vertcat(*cols)])


def hermite_function(t_samples, y_samples, yd_samples) -> ca.Function:
    """(y(t), ẏ(t)) by cubic Hermite interpolation of the values ``y_samples`` (n_t, m) and
    slopes ``yd_samples`` (n_t, m) at the increasing times ``t_samples`` (n_t,) [s]: exact for
    cubics, C¹, error O(h⁴). Before the first and after the last sample both are held at that
    sample's values. Pure CasADi (two linear look-up tables), to sit inside the ODE expression."""
    ts = np.asarray(t_samples, float)
    y = np.asarray(y_samples, float).reshape(ts.size, -1)
    yd = np.asarray(yd_samples, float).reshape(ts.size, -1)
    t = ca.SX.sym("t")
    if ts.size == 1:
        return ca.Function("hermite", [t], [ca.DM(y[0]), ca.DM(yd[0])])
    h = np.diff(ts)[:, None]
    # interval k, s = (t − t_k)/h_k ∈ [0, 1]: y = a + b s + c s² + d s³ with the Hermite basis
    y0, y1, m0, m1 = y[:-1], y[1:], h * yd[:-1], h * yd[1:]
    table = np.hstack([y0, m0, 3 * (y1 - y0) - 2 * m0 - m1, 2 * (y0 - y1) + m0 + m1, 1 / h])
    table = np.vstack([table, table[-1]])       # a look-up table needs two rows at least
    index = ca.interpolant("index", "linear", [ts.tolist()], np.arange(ts.size, dtype=float).tolist())
    lookup = ca.interpolant("coef", "linear", [np.arange(ts.size, dtype=float).tolist()], table.ravel().tolist())
    idx = index(ca.fmin(ca.fmax(t, ts[0]), ts[-1]))      # k + s
    k = ca.fmin(ca.floor(idx), ts.size - 2)
    s = idx - k
    coef = lookup(k)                             # exact row k: k is a knot of the table
    m = y.shape[1]
    a, b, c, d = (coef[j * m:(j + 1) * m] for j in range(4))
    return ca.Function("hermite", [t], [a + s * (b + s * (c + s * d)), (b + s * (2 * c + 3 * s * d)) * coef[4 * m]])


@dataclass(frozen=True, eq=False)   # eq: arrays do not compare to a bool
class JointFeedback:
    """A joint PD loop around a reference trajectory sampled at ``t`` (n_t,) [s]: angles ``q``
    (n_t, N) [rad] and rates ``qd`` (n_t, N) [rad/s], gains ``kp`` (N,) [N·m/rad] and ``kd``
    (N,) [N·m·s/rad]. Adds τ_fb = kp∘(q_ref(t) − q_r) + kd∘(q̇_ref(t) − q̇_r) to the
    feed-forward torques, q_ref by ``hermite_function``."""
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    kp: np.ndarray
    kd: np.ndarray

    def __post_init__(self):
        t = np.atleast_1d(np.asarray(self.t, float))
        q, qd = (np.asarray(v, float).reshape(t.size, -1) for v in (self.q, self.qd))
        kp, kd = (np.atleast_1d(np.asarray(v, float)) for v in (self.kp, self.kd))
        if qd.shape != q.shape or kp.shape != kd.shape or kp.shape != (q.shape[1],):
            raise ValueError(f"JointFeedback: q {q.shape}, qd {qd.shape}, kp {kp.shape}, kd {kd.shape} do not match "
                             f"{t.size} samples of {q.shape[1]} joints")
        if t.size > 1 and np.any(np.diff(t) <= 0):
            raise ValueError("JointFeedback: t must be strictly increasing")
        for name, v in (("t", t), ("q", q), ("qd", qd), ("kp", kp), ("kd", kd)):
            object.__setattr__(self, name, v)

    def torque(self, t, q_r, qd_r):
        """τ_fb [N·m] as a CasADi expression of the time and the joint states."""
        q_ref, qd_ref = hermite_function(self.t, self.q, self.qd)(t)
        return ca.DM(self.kp) * (q_ref - q_r) + ca.DM(self.kd) * (qd_ref - qd_r)


STIFF_HZ = 100.0  # "auto": Adams below this highest linearised frequency, BDF above


def highest_frequency_hz(model: ArmModel, x0: np.ndarray, feedback: JointFeedback | None = None) -> float:
    """Largest |eigenvalue|/2π of the linearised equations at x0, closed by the PD loop of
    ``feedback`` if given (its derivative gain acting on the hub inertias makes the loop
    stiff) [Hz]."""
    N, n = model.n_joints, model.n
    A = model.rhs_jac(x0, np.zeros(N)).full()
    if feedback is not None:
        B = np.linalg.solve(model.mass_matrix(x0[:n]).full(), np.eye(n)[:, :N])   # ∂q̈/∂τ
        A[n:, :N] -= B * feedback.kp
        A[n:, n:n + N] -= B * feedback.kd
    return float(np.max(np.abs(np.linalg.eigvals(A)))) / (2 * np.pi)


def tip_velocity_function(model: ArmModel) -> ca.Function:
    """ṙ(q, q̇) = φ_r q̇_r + φ_e q̇_e, the tip velocity of Eq. (2.3) [m/s]."""
    q, qd, N = model.q_sym, model.qd_sym, model.n_joints
    phi_r, phi_e = model.tip_jacobian(q)
    return ca.Function("tip_velocity", [q, qd], [ca.mtimes(phi_r, qd[:N]) + ca.mtimes(phi_e, qd[N:])])


def values_per_sample(model: ArmModel) -> int:
    """Numbers one output sample of :func:`simulate` holds: the state (2n) as the integrator
    returns it and as q, q̇, the tip and its velocity (4)."""
    return 4 * model.n + 8


def simulate(model: ArmModel, t_samples, tau_samples, q0_r, t_end: float, dt_out: float,
             rtol: float = 1e-8, atol: float = 1e-10, qe0=None, qd0=None,
             integrator: str = "auto", jit: bool = False,
             feedback: JointFeedback | None = None) -> SimResult:
    """Start at rest in static equilibrium at the joint angles ``q0_r`` (Eq. (2.6)) unless
    ``qe0``/``qd0`` are given; return the states on a grid of step ``dt_out`` up to ``t_end``.

    ``integrator``: "bdf" (CVODES variable-order BDF with Newton iterations and the exact
    Jacobian: for stiff models, many or stiff modes), "adams" (CVODES Adams–Moulton with
    functional iteration: several times faster on a non-stiff model such as the paper's 2 + 1
    modes) or "auto" (Adams when the highest linearised frequency is below 100 Hz).
    ``jit``: compile the equations to C with the system compiler first (a few seconds of build,
    then about 4x faster integration; worth it for long or repeated runs).
    ``feedback``: a joint PD loop around a reference trajectory, added to the torques."""
    N, n = model.n_joints, model.n
    # the output grid must fit in memory (io/limits.py): the command's --t-end over --dt-out
    check_grid("--t-end, --dt-out", t_end / dt_out, f"{dt_out:g} s over a {t_end:g} s simulation",
               values_per_sample(model))
    q0_r = np.asarray(q0_r, float)
    qe = model.static_equilibrium(q0_r) if qe0 is None else np.asarray(qe0, float)
    x0 = np.concatenate([q0_r, qe, np.zeros(n) if qd0 is None else np.asarray(qd0, float)])
    grid = np.arange(0.0, t_end, dt_out)
    grid = np.append(grid[grid < t_end - 1e-9 * dt_out], t_end)
    tau = torque_function(t_samples, tau_samples)
    x = ca.SX.sym("x", 2 * n)
    t = ca.SX.sym("t")
    u = tau(t) if feedback is None else tau(t) + feedback.torque(t, x[:N], x[n:n + N])
    dae = {"x": x, "t": t, "ode": model.rhs(x, u)}
    # A bounded step: from rest the error estimate is zero and CVODES would otherwise step
    # straight over a torque pulse (or a reference step) that starts later.
    steps = [np.diff(np.asarray(ts, float)) for ts in (t_samples, [] if feedback is None else feedback.t)]
    h_max = min([dt_out] + [float(np.min(d)) for d in steps if d.size])
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 500000, "max_step_size": h_max,
            "disable_internal_warnings": True}
    if integrator == "auto":
        integrator = "adams" if highest_frequency_hz(model, x0, feedback) < STIFF_HZ else "bdf"
    if integrator == "adams":
        opts.update(linear_multistep_method="adams", nonlinear_solver_iteration="functional")
    elif integrator != "bdf":
        raise ValueError(f"integrator must be 'auto', 'bdf' or 'adams', got {integrator!r}")
    if jit:
        opts.update(jit=True, compiler="shell", jit_options={"flags": ["-O2"]})
    t_build = time.perf_counter()
    F = ca.integrator("arm", "cvodes", dae, 0.0, grid[1:].tolist(), opts)
    build_s = time.perf_counter() - t_build
    t0 = time.perf_counter()
    try:
        out = F(x0=x0)
    except RuntimeError as exc:
        flag = re.search(r"CV_[A-Z_]+", str(exc))
        reason = flag.group(0) if flag else type(exc).__name__
        raise SimulationError(f"CVODES gave up ({reason.strip()}); if the links bend by more than a few "
                              "per cent of their length the second-order model breaks down (check gravity "
                              "and the torques), otherwise try --integrator bdf") from None
    wall = time.perf_counter() - t0
    X = np.column_stack([x0, out["xf"].full()]).T
    q, qd = X[:, :n], X[:, n:]
    tips = model.tip.map(q.shape[0])(q.T).full().T
    tip_vel = tip_velocity_function(model).map(q.shape[0])(q.T, qd.T).full().T
    stats = {k: v for k, v in F.stats().items() if isinstance(v, (int, float, bool))}
    stats["integrator"] = integrator
    stats["build_s"] = build_s
    stats["jit"] = jit
    return SimResult(grid, q, qd, tips, N, wall, stats, tip_velocity=tip_vel)
