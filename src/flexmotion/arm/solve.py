"""Inverse kinematics and inverse dynamics of a flexible arm end to end (Kim & Lee Sec. 3–4):
build the optimal-control problem from a configuration, solve it by the chosen method, turn
the solution into joint trajectories and feed-forward torques (Sec. 3.6) on a uniform grid,
and verify the torques by forward simulation of the full model against the rigid-model
("non-optimised") torques of the same path.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..gantry.design import SolverError
from ..io.limits import check_grid
from .model import DEFLECTION_LIMIT, ArmModel
from .ocp import ArmOCP, OCPSolution, flag_non_finite, interpolate, non_finite
from .trajectory import rigid_torques

METHODS = ("direct", "shooting")
MAX_DIRECT_STEP = 0.02      # s
STEP_RESOLUTION = 2.0       # h·ω_max of the stiffest kept mode (with the path's breaks on nodes)


class RedundantArmError(ValueError):
    """More joints than the tip path's two coordinates: q_r*(t) of (3.1) is not unique."""


def build_problem(cfg, model: ArmModel) -> ArmOCP:
    """The ArmOCP of an ArmConfig with [move] and [ocp]: horizon [0, t0 + duration + t_after]."""
    mv = cfg.move
    weights = cfg.ocp.weights(model.n_joints, mv.t_end)
    if model.n_joints > 2:
        raise RedundantArmError(
            f"{model.n_joints} joints: the rigid IK of Eq. (3.1) with phi_r+ = (phi_r^T phi_r)^-1 phi_r^T "
            "defines q_r*(t) for at most 2 joints of a planar arm; redundant arms are not supported by arm solve")
    return ArmOCP(model, mv.path(), weights, 0.0, mv.t_end, mv.ik_guess(model.n_joints))


def stiffest_mode_rad_s(ocp: ArmOCP) -> float:
    """Largest natural frequency of the elastic equation (2.2) with the joints moving as
    prescribed (the dynamics of (3.9)), at the start of the horizon [rad/s]."""
    m = ocp.model
    q = np.concatenate([ocp.reference([ocp.t_start])[0, :m.n_joints], np.zeros(m.n_elastic)])
    M_ee = m.mass_matrix(q).full()[m.n_joints:, m.n_joints:]
    return float(np.sqrt(scipy.linalg.eigh(m.K_ee, M_ee, eigvals_only=True).max()))


def default_direct_step(ocp: ArmOCP) -> float:
    """Collocation interval: h·ω_max ≤ 2 and at most 20 ms [s]. Hermite–Simpson is A-stable, and
    with the breaks of the path on nodes (direct.grid) the open-loop simulation of the torques
    follows the prediction of examples/arm_precise.toml to 0.03 µm at h·ω = 2 as at 1 (and the
    cost moves by 1e-3 relative); for the paper's arm (ω_max = 150 rad/s) h = 13 ms."""
    return min(MAX_DIRECT_STEP, STEP_RESOLUTION / stiffest_mode_rad_s(ocp))


@dataclass
class SolveResult:
    ocp: ArmOCP
    solution: OCPSolution
    histories: dict                 # the optimised solution on the output grid (ocp.evaluate)
    rigid: dict                     # the rigid-IK joint motion and rigid-model torques, same grid
    verification: dict | None = None
    verification_error: str | None = None   # why a verification simulation failed
    timings: dict = field(default_factory=dict)
    non_finite: list[str] = field(default_factory=list)   # histories with a non-finite value (ocp.non_finite)

    def summary(self) -> dict:
        sol, H, mv = self.solution, self.histories, self.ocp.path
        inside = (H["t"] >= mv.t0) & (H["t"] <= mv.tf)
        err = np.linalg.norm(H["tip"] - H["desired"], axis=1)[inside]
        verr = np.linalg.norm(H["tip_velocity"] - H["desired_velocity"], axis=1)[inside]
        # a non-finite solution has no error to report, however small its finite parts are: NaN
        # here, null in summary.json
        unusable = bool(self.non_finite)
        w = self.ocp.weights
        out = {
            "method": sol.method, "status": sol.status, "converged": sol.converged,
            "non_finite": list(self.non_finite),
            "iterations": sol.iterations, "cost": sol.cost, "residual": sol.residual,
            "residual_kind": sol.residual_kind,
            "solve_time_s": sol.solve_time_s, "build_time_s": sol.build_time_s,
            "tip_error_max_m": math.nan if unusable else float(err.max()),
            "tip_error_rms_m": math.nan if unusable else _rms(H["t"][inside], err),
            "tip_velocity_error_max_m_s": math.nan if unusable else float(verr.max()),
            "max_joint_acceleration_change_rad_s2": np.abs(sol.u).max(axis=0),
            "max_torque_Nm": np.abs(H["tau"]).max(axis=0),
            "pre_actuation_s": _lead(H, mv.t0, self.ocp.n_joints),
            "post_actuation_s": _lag(H, mv.tf, self.ocp.n_joints),
            "horizon_s": [self.ocp.t_start, self.ocp.t_end], "motion_s": [mv.t0, mv.tf],
            "weights": {"position": w.position, "velocity": w.velocity, "control": w.control},
            "solver": {k: v for k, v in sol.info.items() if np.isscalar(v)},
            "timings_s": self.timings,
        }
        ratio = self.deflection_ratios()
        out["max_link_deflection_ratio"] = ratio
        out["warnings"] = [f"link {i + 1} bends by {r:.1%} of its length: beyond {DEFLECTION_LIMIT:.0%} the "
                           "second-order model loses accuracy (slow the move or stiffen the link)"
                           for i, r in enumerate(ratio) if r > DEFLECTION_LIMIT and sol.converged]
        if self.verification_error is not None:
            out["verification"] = {"failed": self.verification_error}
        elif self.verification is not None:
            out["verification"] = {case: {loop: figs.to_dict() for loop, (figs, _) in runs.items()}
                                   for case, runs in self.verification.items()}
        return out

    def deflection_ratios(self) -> list[float]:
        """Largest tip deflection |w_i(l_i)| of each link over the horizon, over its length."""
        N, o, out = self.ocp.n_joints, 0, []
        for lm in self.ocp.model.reduced:
            k = lm.tip_deflection.size
            w = self.histories["q"][:, N + o:N + o + k] @ lm.tip_deflection
            out.append(float(np.abs(w).max() / lm.spec.length))
            o += k
        return out

    def columns(self) -> tuple[list[str], np.ndarray]:
        """trajectory.csv: t, q1..qN, dq1..dqN, ddq1..ddqN, e1..eM, tau1..tauN, tip_x, tip_y,
        tipd_x, tipd_y."""
        H, N = self.histories, self.ocp.n_joints
        M = H["q"].shape[1] - N
        head = (["t"] + [f"q{i + 1}" for i in range(N)] + [f"dq{i + 1}" for i in range(N)]
                + [f"ddq{i + 1}" for i in range(N)] + [f"e{k + 1}" for k in range(M)]
                + [f"tau{i + 1}" for i in range(N)] + ["tip_x", "tip_y", "tipd_x", "tipd_y"])
        data = np.column_stack([H["t"], H["q"][:, :N], H["qd"][:, :N], H["qdd"][:, :N], H["q"][:, N:],
                                H["tau"], H["tip"], H["desired"]])
        return head, data


def _rms(t, e) -> float:
    if len(t) < 2:
        return float(np.abs(e).max())
    return float(np.sqrt(np.trapezoid(e**2, t) / (t[-1] - t[0])))


def _active(H, N, rel=1e-3):
    """Where the joints move off the rest pose by more than rel × their largest motion."""
    dq = np.abs(H["q"][:, :N] - H["q"][0, :N]).max(axis=1)
    dqe = np.abs(H["q"][:, :N] - H["q"][-1, :N]).max(axis=1)
    return dq, dqe, rel * max(dq.max(), 1e-300)


def _lead(H, t0, N) -> float:
    """How long before t0 the joints start to move (by 0.1 % of their travel) [s]."""
    dq, _, tol = _active(H, N)
    moving = np.nonzero(dq > tol)[0]
    return float(max(0.0, t0 - H["t"][moving[0]])) if moving.size else 0.0


def _lag(H, tf, N) -> float:
    """How long after tf the joints are still moving (by 0.1 % of their travel) [s]."""
    _, dqe, tol = _active(H, N)
    moving = np.nonzero(dqe > tol)[0]
    return float(max(0.0, H["t"][moving[-1]] - tf)) if moving.size else 0.0


def direct_values_per_interval(ocp: ArmOCP) -> int:
    """Numbers one collocation interval costs the direct method: its KKT system in LAPACK
    band storage, 2n_x + n_u rows a node and about 4.5 (2n_x + n_u) wide, rounded up."""
    return 5 * (2 * ocp.nx + ocp.nu) ** 2


def make_solver(ocp: ArmOCP, method: str, options):
    """The solver object for ``method`` with its [ocp.direct] or [ocp.shooting] options; an
    InputError naming the step when its grid would not fit (io/limits.py)."""
    T = ocp.t_end - ocp.t_start
    if method == "direct":
        from .direct import DirectSolver
        step = options.step or default_direct_step(ocp)
        source = "" if options.step else " (the default, from the stiffest mode)"
        check_grid("ocp.direct.step", T / step if step > 0 else math.inf,
                   f"{step:.3g} s{source} over a {T:g} s horizon", direct_values_per_interval(ocp), "intervals")
        return DirectSolver(ocp, step, compiled=options.compiled)
    if method == "shooting":
        from .shooting import MAX_STEPS, ShootingSolver
        if options.step is not None:
            check_grid("ocp.shooting.step", T / options.step, f"{options.step:g} s over a {T:g} s horizon",
                       unit="RK4 steps", cap=MAX_STEPS)
        return ShootingSolver(ocp, step=options.step, legs=options.legs)
    raise ValueError(f"method must be one of {METHODS}, got {method!r}")


def run_solver(solver, method: str, options) -> OCPSolution:
    if method == "direct":
        return solver.solve(tol=options.tol, max_iter=options.max_iter)
    return solver.solve(tol=options.tol, max_iter=options.max_iter, continuation=options.continuation)


def solve(cfg, model: ArmModel, method: str | None = None, verify: bool = True, progress=None) -> SolveResult:
    """Everything ``flexmotion arm solve`` computes. ``method`` overrides [ocp].method;
    ``progress(message)`` is told what each stage is doing. The verification runs only on a
    converged solution; if a simulation fails, ``result.verification_error`` says why."""
    method = method or cfg.ocp.method
    options = getattr(cfg.ocp, method)
    say = progress or (lambda message: None)
    mv = cfg.move
    t = mv.output_grid()
    if verify:
        check_verification_grid(cfg, model, t)      # before any work
    t_start = time.perf_counter()
    ocp = build_problem(cfg, model)
    p = ocp.reference(t)            # the rigid IK on the output grid: an unreachable path fails here
    t_problem = time.perf_counter() - t_start
    say(f"{method}: building the solver (a C build takes a few seconds the first time)")
    try:
        solver = make_solver(ocp, method, options)
        say(f"{method}: solving")
        sol = run_solver(solver, method, options)
    except (ArithmeticError, np.linalg.LinAlgError) as exc:     # numbers beyond double precision
        raise SolverError(f"{method}: numerical failure ({type(exc).__name__}: {exc})") from None
    sol.build_time_s += t_problem
    x, u = interpolate(ocp, sol, t)
    with np.errstate(all="ignore"):     # a non-finite solution is reported as such below
        H = ocp.evaluate(t, x, u, p)
    H.update(n_joints=model.n_joints, t0=mv.t0, tf=mv.t0 + mv.duration)
    N = model.n_joints
    q_r, qd_r, qdd_r = p[:, :N], p[:, N:2 * N], p[:, 2 * N:3 * N]
    rigid = {"t": t, "q": q_r, "qd": qd_r, "qdd": qdd_r, "tau": rigid_torques(model, q_r, qd_r, qdd_r)}
    bad = non_finite(H)
    result = SolveResult(ocp, flag_non_finite(sol, bad), H, rigid, timings={"problem": t_problem}, non_finite=bad)
    sol = result.solution
    if verify and sol.converged:
        from .simulate import SimulationError
        say("verifying: forward simulations of the optimised and the rigid-model torques")
        t0 = time.perf_counter()
        try:
            result.verification = verify_solution(cfg, model, result)
        except SimulationError as exc:
            result.verification_error = str(exc)
        result.timings["verification"] = time.perf_counter() - t0
    return result


def check_verification_grid(cfg, model: ArmModel, t: np.ndarray) -> None:
    """InputError naming ocp.verify.t_settle when the verification's simulations, on the output
    grid ``t`` [s] continued t_settle past the horizon, would not fit in memory."""
    from .simulate import values_per_sample
    dt, t_settle = t[1] - t[0], cfg.ocp.verify.t_settle
    check_grid("ocp.verify.t_settle", (t[-1] + t_settle) / dt,
               f"{t_settle:g} s after the {t[-1]:g} s horizon at {dt:.3g} s", values_per_sample(model))


def verify_solution(cfg, model: ArmModel, result: SolveResult) -> dict:
    """Forward simulations (Sec. 6 of the issue): the optimised torques and the rigid-model
    torques, each open loop and with a joint PD loop around its own joint trajectory."""
    from .verify import pd_gains, verify_feedforward
    H, R, N = result.histories, result.rigid, model.n_joints
    vc = cfg.ocp.verify
    path = result.ocp.path
    desired = lambda tt: path(tt)[:2]                                   # noqa: E731
    t_end = result.ocp.t_end + vc.t_settle
    kw = {k: v for k, v in (("bandwidth_hz", vc.pd_bandwidth_hz), ("damping", vc.pd_damping)) if v is not None}
    gains = pd_gains(model, H["q"][0, :N], **kw)
    common = dict(t_end=t_end, dt_out=float(H["t"][1] - H["t"][0]), gains=gains)
    return {
        "optimised": verify_feedforward(model, H["t"], H["tau"], H["q"][:, :N], H["qd"][:, :N], desired,
                                        path.t0, path.tf, qe0=H["q"][0, N:], **common),
        "non_optimised": verify_feedforward(model, R["t"], R["tau"], R["q"], R["qd"], desired,
                                            path.t0, path.tf, **common),
    }
