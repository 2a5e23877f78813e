"""Forward simulation of the flexible arm under given joint torques.

The equations of motion are integrated by SUNDIALS CVODES (variable-order BDF with error
control, exact Jacobian from CasADi), which copes with the stiff high modes; torques are a
piecewise-linear function of time held after their last sample. An optional joint PD loop
(``JointFeedback``) adds τ_fb = k_p∘(q_ref − q_r) + k_d∘(q̇_ref − q̇_r) around a reference
interpolated by cubic Hermite polynomials, inside the CasADi expression so that CVODES keeps
the exact Jacobian of the closed loop.

``jit=True``: the model's right-hand side (x, τ) → ẋ, and for BDF its exact Jacobian, generated
to C and compiled with :data:`codegen.SIMULATION_FLAGS` into a shared library cached under
:func:`flexmotion.arm.codegen.cache_dir` by a hash of the source (:func:`compiled_rhs`): built
once per model content, loaded by later calls and processes, nothing written to the working
directory. CVODES calls it through ``ca.external`` inside an MX expression that keeps τ(t) and
the PD loop symbolic. Without a C compiler, or when the build fails, the interpreted path with a
RuntimeWarning.
"""

from __future__ import annotations

import re
import time
import warnings
import weakref
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..blas import single_threaded_blas
from ..errors import SolverError
from ..io.limits import check_grid
from .model import ArmModel

__all__ = ["JointFeedback", "SimResult", "SimulationError", "SimulationResult", "highest_frequency_hz", "simulate",
           "torque_function", "values_per_sample"]


class SimulationError(SolverError):
    """The integrator failed; the message says where and why."""


@dataclass
class SimulationResult:
    """A forward simulation of the arm (the reduced model of this module or the exact one of
    exact.py) on its output grid.

    Attributes
    ----------
    t : ndarray (n_t,)
        Times [s], from 0 to the end time.
    q, qd : ndarray (n_t, n)
        Joint angles [rad] then the elastic coordinates (the reduced model's modal coordinates,
        deflections [m]; the exact model's shape amplitudes [m]), and their rates.
    tip : ndarray (n_t, 2)
        End-effector position [m], Eq. (2.3).
    n_joints : int
    wall_time_s : float
        Integration time [s].
    stats : dict
        The CVODES counters and how the run was set up.
    tip_velocity : ndarray (n_t, 2) or None
        φ_r q̇_r + φ_e q̇_e, Eq. (2.3) [m/s].
    title : str
        For the figure.
    """

    t: np.ndarray           # s
    q: np.ndarray           # (n_t, n): joint angles [rad] then modal coordinates [m]
    qd: np.ndarray          # (n_t, n)
    tip: np.ndarray         # (n_t, 2) end-effector position [m]
    n_joints: int
    wall_time_s: float = 0.0
    stats: dict = field(default_factory=dict)
    tip_velocity: np.ndarray | None = None  # (n_t, 2) φ_r q̇_r + φ_e q̇_e, Eq. (2.3) [m/s]
    title: str = ""

    def columns(self) -> tuple[list[str], np.ndarray]:
        """Header and data of sim.csv: t_s, q1_rad..qN_rad, dq1_rad_s..dqN_rad_s, e1_m..eM_m
        (elastic coordinates: deflections in metres), tip_x_m, tip_y_m."""
        N = self.n_joints
        M = self.q.shape[1] - N
        head = (["t_s"] + [f"q{i + 1}_rad" for i in range(N)] + [f"dq{i + 1}_rad_s" for i in range(N)]
                + [f"e{k + 1}_m" for k in range(M)] + ["tip_x_m", "tip_y_m"])
        data = np.column_stack([self.t, self.q[:, :N], self.qd[:, :N], self.q[:, N:], self.tip])
        return head, data

    def to_frame(self):
        """The columns of sim.csv as a pandas DataFrame (units in the column names)."""
        import pandas as pd
        head, data = self.columns()
        return pd.DataFrame(data, columns=head)

    def summary(self) -> dict:
        """sim.json: wall time [s], end time [s], initial joint angles [rad], final tip [m], stats."""
        return {"wall_time_s": self.wall_time_s, "t_end_s": float(self.t[-1]),
                "q0": self.q[0, :self.n_joints].tolist(), "tip_final_m": self.tip[-1], "stats": self.stats}

    def plot(self):
        """Joint angles, modal coordinates and the tip path (plots.arm.simulation_figure)."""
        from ..plots.arm import simulation_figure
        return simulation_figure(self, self.title)

    def save(self, folder, run=None) -> list:
        """Write what ``flexmotion arm simulate`` writes into ``folder``, all or nothing
        (io.writers.OutputFolder): sim.csv, sim.png, sim.json and, with ``run`` (an
        io.provenance.RunRecord), run.json. Returns the paths written."""
        from pathlib import Path

        from ..io.provenance import RUN_FILE
        from ..io.writers import OutputFolder, dumps, write_csv
        folder = Path(folder)
        head, data = self.columns()
        names = ["sim.csv", "sim.png", "sim.json"]
        with OutputFolder(folder, managed=(*names, RUN_FILE), run=run) as tmp:
            write_csv(tmp / "sim.csv", head, data)
            self.plot().savefig(tmp / "sim.png", dpi=110)
            (tmp / "sim.json").write_text(dumps(self.summary()) + "\n")
        return [folder / n for n in names + ([RUN_FILE] if run is not None else [])]


SimResult = SimulationResult        # the former name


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


# "auto": Adams below this highest linearised frequency, BDF above. Measured on the examples'
# default bases (highest frequencies 137-162 Hz), rigid torques open loop: Adams 0.63/1.21/3.0 s,
# BDF 2.5/3.6/13.0 s for arm_precise/arm_vertical/arm_three_link; the joint PD loop of
# verify.pd_gains lifts the highest frequency to ~10 kHz, where BDF is needed.
STIFF_HZ = 2000.0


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


# The compiled right-hand side (codegen.SIMULATION_FLAGS). Measured (2 loaded cores, rigid torques, default
# tolerances; results bitwise equal to
# the interpreted ones): arm_precise Adams 0.50-0.74 s interpreted, 0.14-0.23 s compiled (first
# build 0.9 s, cached load 0.03 s), BDF 2.4-3.0 s / 0.5-0.7 s (build 15 s: the exact Jacobian is
# 12x the right-hand side; load 0.27 s); arm_three_link Adams 2.2-2.7 s / 0.35-0.47 s (build
# 3.5 s, load 0.06 s), BDF 10.0 s / 4.4 s (build ~180 s, load 1.2 s).
_COMPILED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()   # model -> {key: (native, info) | error}


def compiled_rhs(model: ArmModel, jacobian: bool) -> tuple[ca.Function, dict]:
    """``model.rhs`` (x, τ) → ẋ compiled to C as a CasADi external Function ("arm_rhs"), with
    its exact Jacobian ("jac_arm_rhs", which CasADi takes for the Jacobian: BDF's Newton
    iteration) if ``jacobian``, and {"cache_hit", "build_s", "load_s", "library"}. The shared
    library is named by a hash of its source and flags (:func:`codegen.compiled_library`), so
    it is built once per model content and reused by later processes; in a process it is
    loaded once per model. Raises RuntimeError without a C compiler or when the build or the
    load fails (remembered for the model)."""
    from . import codegen
    key = (bool(jacobian), str(codegen.cache_dir()), codegen.compiler())

    def functions():
        x, tau = ca.SX.sym("x", 2 * model.n), ca.SX.sym("tau", model.n_joints)
        xdot = model.rhs(x, tau)
        fns = [ca.Function("arm_rhs", [x, tau], [xdot], ["x", "tau"], ["xdot"])]
        if jacobian:    # CasADi's naming for an external Jacobian: inputs, nominal output; a block per input
            out = ca.SX.sym("out", xdot.sparsity())
            fns.append(ca.Function("jac_arm_rhs", [x, tau, out], [ca.jacobian(xdot, x), ca.jacobian(xdot, tau)],
                                   ["x", "tau", "out_xdot"], ["jac_xdot_x", "jac_xdot_tau"]))
        return fns
    # without the Jacobian (Adams, functional iteration: never evaluated) CasADi still builds one
    # when it sets up CVODES: finite differences, declared and left unused
    return codegen.loaded_external(_COMPILED.setdefault(model, {}), key, functions,
                                   "arm_rhs_jac" if jacobian else "arm_rhs", "arm_rhs",
                                   {} if jacobian else {"enable_fd": True})


@single_threaded_blas
def simulate(model: ArmModel, t_samples, tau_samples, q0_r, t_end: float, dt_out: float,
             rtol: float = 1e-8, atol: float = 1e-10, qe0=None, qd0=None,
             integrator: str = "auto", jit: bool = False,
             feedback: JointFeedback | None = None) -> SimulationResult:
    """Start at rest in static equilibrium at the joint angles ``q0_r`` (Eq. (2.6)) unless
    ``qe0``/``qd0`` are given; return the states on a grid of step ``dt_out`` up to ``t_end``.

    ``integrator``: "bdf" (CVODES variable-order BDF with Newton iterations and the exact
    Jacobian: for stiff models, many or stiff modes), "adams" (CVODES Adams–Moulton with
    functional iteration: several times faster on a non-stiff model such as the paper's 2 + 1
    modes) or "auto" (Adams when the highest linearised frequency is below STIFF_HZ, 2 kHz).
    ``jit``: the right-hand side (and for BDF its Jacobian) compiled to C by
    :func:`compiled_rhs`, cached on disk by content: built once per model (seconds), loaded in
    a fraction of a second after; falls back to the interpreted path with a RuntimeWarning
    when there is no C compiler or the build fails.
    ``feedback``: a joint PD loop around a reference trajectory, added to the torques.
    ``stats``: the CVODES counters plus ``integrator``, ``jit``, ``compiled`` (the compiled
    right-hand side ran), ``cache_hit`` (it was built before: in this process or on disk),
    ``build_s`` (setting up, compiling included).

    The equations of motion are Kim & Lee's partitioned form, Eqs. (2.1)–(2.2), with the
    start's elastic coordinates from the static equilibrium (2.6) and the tip and its velocity
    from Eq. (2.3).

    Parameters
    ----------
    model : ArmModel
        The reduced model: N = ``model.n_joints`` joints, n = ``model.n`` coordinates.
    t_samples : array_like, shape (n_s,)
        Increasing sample times of the torques [s].
    tau_samples : array_like, shape (n_s, N)
        Joint torques [N m], linear between samples, held before the first and after the last.
    q0_r : array_like, shape (N,)
        Initial joint angles [rad].
    t_end : float
        End time of the simulation [s] (it starts at 0).
    dt_out : float
        Step of the output grid [s]; it also bounds the integration step.
    rtol : float
        Relative tolerance of CVODES [-] (default 1e-8).
    atol : float
        Absolute tolerance of CVODES, in the units of each state [rad, m, rad/s, m/s]
        (default 1e-10).
    qe0 : array_like, shape (n − N,), optional
        Initial elastic (modal) coordinates [m]; default the static equilibrium (2.6) at ``q0_r``.
    qd0 : array_like, shape (n,), optional
        Initial rates, joints [rad/s] then elastic coordinates [m/s]; default zero (rest).
    integrator : str
        "auto", "bdf" or "adams" (above).
    jit : bool
        Compile the right-hand side to C (above).
    feedback : JointFeedback, optional
        A joint PD loop around a reference trajectory, its torque added to ``tau_samples``.

    Returns
    -------
    SimulationResult
        t (n_t,) [s]; q, qd (n_t, n) [rad, m; rad/s, m/s]; tip and tip_velocity (n_t, 2)
        [m, m/s]; the CVODES ``stats``.

    Raises
    ------
    ValueError
        An unknown ``integrator``.
    InputError
        The output grid (``t_end``/``dt_out``) would not fit in memory, or gravity would bend
        the links beyond the model's validity in the static equilibrium.
    SolverError
        The static equilibrium (2.6) is not found.
    SimulationError
        CVODES gave up.
    """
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
    t_build = time.perf_counter()
    native, info = None, {}
    if jit:
        try:
            native, info = compiled_rhs(model, jacobian=integrator == "bdf")
        except RuntimeError as exc:
            warnings.warn(f"simulate: no compiled right-hand side ({exc}); integrating the interpreted "
                          "equations", RuntimeWarning, stacklevel=2)
    if native is not None:    # MX around the compiled call: τ(t) and the PD loop stay symbolic
        x, t = ca.MX.sym("x", 2 * n), ca.MX.sym("t")
        rhs = native
    else:
        x, t = ca.SX.sym("x", 2 * n), ca.SX.sym("t")
        rhs = model.rhs
    u = tau(t) if feedback is None else tau(t) + feedback.torque(t, x[:N], x[n:n + N])
    dae = {"x": x, "t": t, "ode": rhs(x, u)}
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
    stats["jit"] = bool(jit)
    stats["compiled"] = native is not None
    stats["cache_hit"] = bool(info.get("cache_hit", False))
    return SimulationResult(grid, q, qd, tips, N, wall, stats, tip_velocity=tip_vel)
