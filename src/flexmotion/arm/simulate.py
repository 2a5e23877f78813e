"""Forward simulation of the flexible arm under given joint torques.

The equations of motion are integrated by SUNDIALS CVODES (variable-order BDF with error
control, exact Jacobian from CasADi), which copes with the stiff high modes; torques are a
piecewise-linear function of time held after their last sample.
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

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


STIFF_HZ = 100.0  # "auto": Adams below this highest linearised frequency, BDF above


def highest_frequency_hz(model: ArmModel, x0: np.ndarray) -> float:
    """Largest |eigenvalue|/2π of the linearised equations at x0 [Hz]."""
    lam = np.linalg.eigvals(model.rhs_jac(x0, np.zeros(model.n_joints)).full())
    return float(np.max(np.abs(lam))) / (2 * np.pi)


def simulate(model: ArmModel, t_samples, tau_samples, q0_r, t_end: float, dt_out: float,
             rtol: float = 1e-8, atol: float = 1e-10, qe0=None, qd0=None,
             integrator: str = "auto", jit: bool = False) -> SimResult:
    """Start at rest in static equilibrium at the joint angles ``q0_r`` (Eq. (2.6)) unless
    ``qe0``/``qd0`` are given; return the states on a grid of step ``dt_out`` up to ``t_end``.

    ``integrator``: "bdf" (CVODES variable-order BDF with Newton iterations and the exact
    Jacobian: for stiff models, many or stiff modes), "adams" (CVODES Adams–Moulton with
    functional iteration: several times faster on a non-stiff model such as the paper's 2 + 1
    modes) or "auto" (Adams when the highest linearised frequency is below 100 Hz).
    ``jit``: compile the equations to C with the system compiler first (a few seconds of build,
    then about 4x faster integration; worth it for long or repeated runs)."""
    N, n = model.n_joints, model.n
    q0_r = np.asarray(q0_r, float)
    qe = model.static_equilibrium(q0_r) if qe0 is None else np.asarray(qe0, float)
    x0 = np.concatenate([q0_r, qe, np.zeros(n) if qd0 is None else np.asarray(qd0, float)])
    grid = np.arange(0.0, t_end, dt_out)
    grid = np.append(grid[grid < t_end - 1e-9 * dt_out], t_end)
    tau = torque_function(t_samples, tau_samples)
    x = ca.SX.sym("x", 2 * n)
    t = ca.SX.sym("t")
    dae = {"x": x, "t": t, "ode": model.rhs(x, tau(t))}
    # A bounded step: from rest the error estimate is zero and CVODES would otherwise step
    # straight over a torque pulse that starts later.
    t_samples = np.asarray(t_samples, float)
    h_max = min([dt_out] + ([float(np.min(np.diff(t_samples)))] if t_samples.size > 1 else []))
    opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 500000, "max_step_size": h_max,
            "disable_internal_warnings": True}
    if integrator == "auto":
        integrator = "adams" if highest_frequency_hz(model, x0) < STIFF_HZ else "bdf"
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
    stats = {k: v for k, v in F.stats().items() if isinstance(v, (int, float, bool))}
    stats["integrator"] = integrator
    stats["build_s"] = build_s
    stats["jit"] = jit
    return SimResult(grid, q, qd, tips, N, wall, stats)
