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

from ..blas import single_threaded_blas
from ..errors import FlexmotionError, SolverError
from ..io.limits import check_grid
from .model import DEFLECTION_LIMIT, ArmModel
from .ocp import ArmOCP, OCPSolution, flag_non_finite, interpolate, non_finite
from .simulate import SimulationError
from .trajectory import rigid_torques

METHODS = ("direct", "shooting")
MAX_DIRECT_STEP = 0.02      # s
STEP_RESOLUTION = 2.0       # h·ω_max of the stiffest kept mode (with the path's breaks on nodes)


class RefineError(FlexmotionError, ValueError):
    """Refinement asked for where it cannot run (no tolerance to meet, no exact model)."""


def build_problem(cfg, model: ArmModel) -> ArmOCP:
    """The ArmOCP of an ArmConfig with [move] and [ocp]: horizon [0, t0 + duration + t_after];
    the tool angle as a third task coordinate, or the redundancy resolution, as [move] says."""
    mv = cfg.move
    weights = cfg.ocp.weights(model.n_joints, mv.t_end, mv.n_task)
    return ArmOCP(model, mv.path(), weights, 0.0, mv.t_end, mv.ik_guess(model.n_joints), redundancy=mv.resolution())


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
    refinement: object | None = None    # refine.Refinement: the exact-model checks and corrections
    target: object | None = None        # the path the kept solve followed (a CorrectedPath after refinement)
    tolerance_m: float | None = None    # [ocp.tolerances] position: the tip tolerance to meet [m]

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
        if "tool_angle" in H:
            angle = np.abs(H["tool_angle"] - H["desired_tool_angle"])[inside]
            out["tool_angle_error_max_rad"] = math.nan if unusable else float(angle.max())
        ratio = self.deflection_ratios()
        out["max_link_deflection_ratio"] = ratio
        out["predicted"] = {"model": "reduced", "tip_error_max_m": out["tip_error_max_m"],
                            "tip_error_rms_m": out["tip_error_rms_m"]}
        out["tolerance_m"] = self.tolerance_m
        if self.refinement is not None:
            out["refinement"] = self.refinement.to_dict()
        if self.verification_error is not None:
            out["verification"] = {"failed": self.verification_error}
        elif self.verification is not None:
            out["verification"] = {case: {loop: figs.to_dict() for loop, (figs, _) in runs.items()}
                                   for case, runs in self.verification.items()}
            o = self.verification["optimised"]["open_loop"][0]
            out["verified"] = {"model": "exact", "loop": "open", "tip_error_max_m": o.tip_error_max_m,
                               "tip_error_rms_m": o.tip_error_rms_m, "residual_vibration_m": o.residual_vibration_m}
        out["warnings"] = self.warnings(out) if sol.converged else []
        return out

    def warnings(self, summary: dict) -> list[str]:
        """What the user must know about the figures: the verified tip error against the
        tolerance and the prediction; without a verification, how far the links bend."""
        verified = summary.get("verified")
        if verified is None:
            return [f"link {i + 1} bends by {r:.1%} of its length, not verified in the exact model: beyond "
                    f"{DEFLECTION_LIMIT:.0%} the reduced model may be far off (run without --no-verify)"
                    for i, r in enumerate(summary["max_link_deflection_ratio"]) if r > DEFLECTION_LIMIT]
        out, e, p = [], verified["tip_error_max_m"], summary["tip_error_max_m"]
        if self.tolerance_m is not None and e > self.tolerance_m:
            out.append(f"the torques hold the tip to {e * 1e6:.3g} um in the exact model (open loop), beyond the "
                       f"{self.tolerance_m * 1e6:.3g} um tolerance")
        if e > 2 * p:
            out.append(f"the exact model's tip error ({e * 1e6:.3g} um) is more than twice the reduced model's "
                       f"prediction ({p * 1e6:.3g} um)")
        after = verified["residual_vibration_m"]
        if self.tolerance_m is not None and after > self.tolerance_m:
            out.append(f"after the move the exact model's tip leaves the end point by up to {after * 1e6:.3g} um, "
                       "open loop, to the end of the verification (the tolerance holds during the move; at rest "
                       "hold the end pose with a servo)")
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
        tipd_x, tipd_y (the desired tip), and tool_angle, tool_angled with a tool angle."""
        H, N = self.histories, self.ocp.n_joints
        M = H["q"].shape[1] - N
        head = (["t"] + [f"q{i + 1}" for i in range(N)] + [f"dq{i + 1}" for i in range(N)]
                + [f"ddq{i + 1}" for i in range(N)] + [f"e{k + 1}" for k in range(M)]
                + [f"tau{i + 1}" for i in range(N)] + ["tip_x", "tip_y", "tipd_x", "tipd_y"])
        data = np.column_stack([H["t"], H["q"][:, :N], H["qd"][:, :N], H["qdd"][:, :N], H["q"][:, N:],
                                H["tau"], H["tip"], H["desired"]])
        if "tool_angle" in H:           # an oriented task: the tool angle and its desired value [rad]
            head += ["tool_angle", "tool_angled"]
            data = np.column_stack([data, H["tool_angle"], H["desired_tool_angle"]])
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


def run_solver(solver, method: str, options, previous: OCPSolution | None = None) -> OCPSolution:
    """Solve, warm from the ``previous`` solution of the same problem (or of one whose target
    differs a little: the refinement) when given."""
    if method == "direct":
        guess = None if previous is None else previous.info.get("z")
        return solver.solve(guess=guess, tol=options.tol, max_iter=options.max_iter)
    return solver.solve(guess=previous, tol=options.tol, max_iter=options.max_iter,
                        continuation=options.continuation if previous is None else False)


@dataclass
class _Outcome:
    """One solve: the problem it solved (its path may be a corrected target), the solution and
    its histories on the output grid."""
    ocp: ArmOCP
    solution: OCPSolution
    histories: dict


@single_threaded_blas
def solve(cfg, model: ArmModel, method: str | None = None, verify: bool = True, refine: bool | None = None,
          progress=None) -> SolveResult:
    """Everything ``flexmotion arm solve`` computes. ``method`` overrides [ocp].method;
    ``progress(message)`` is told what each stage is doing.

    ``verify``: run the torques in the geometrically exact model (exact.py), open loop (and with
    a joint PD loop when [ocp.verify] pd_loop), with the rigid-model torques alongside; only on
    a converged solution, and
    ``result.verification_error`` says why when a simulation fails. ``refine`` (default: on
    when the weights come from [ocp.tolerances], which give the tolerance to meet; needs
    ``verify``): correct the torques until they hold in the exact model (refine.py)."""
    from .refine import refine as iterate
    method = method or cfg.ocp.method
    options = getattr(cfg.ocp, method)
    tolerance = cfg.ocp.tolerances.position if cfg.ocp.tolerances is not None else None
    refine = (tolerance is not None) if refine is None else refine
    if refine and tolerance is None:
        raise RefineError("refinement needs [ocp.tolerances] (its position tolerance is the target)")
    say = progress or (lambda message: None)
    mv = cfg.move
    t = mv.output_grid()
    exact, timings = None, {}
    if verify:
        check_verification_grid(cfg, model, t)      # before any work, as is the exact model's input check
        t0 = time.perf_counter()
        exact = exact_counterpart(model)
        timings["exact_build"] = time.perf_counter() - t0
    t_start = time.perf_counter()
    ocp = build_problem(cfg, model)
    p = ocp.reference(t)            # the rigid IK on the output grid: an unreachable path fails here
    t_problem = time.perf_counter() - t_start
    say(f"{method}: building the solver (a C build takes a few seconds the first time)")
    try:
        solver = make_solver(ocp, method, options)
    except (ArithmeticError, np.linalg.LinAlgError) as exc:     # numbers beyond double precision
        raise SolverError(f"{method}: numerical failure ({type(exc).__name__}: {exc})") from None

    def solve_with(path, previous: _Outcome | None) -> _Outcome:
        nonlocal solver
        problem = ocp if path is ocp.path else ocp.with_path(path)
        if problem is not ocp:
            if method == "direct":
                solver.retarget(problem)
            else:
                solver = make_solver(problem, method, options)
        say(f"{method}: solving" + ("" if previous is None else " (warm, corrected target)"))
        try:
            sol = run_solver(solver, method, options, None if previous is None else previous.solution)
        except (ArithmeticError, np.linalg.LinAlgError) as exc:
            raise SolverError(f"{method}: numerical failure ({type(exc).__name__}: {exc})") from None
        x, u = interpolate(problem, sol, t)
        with np.errstate(all="ignore"):     # a non-finite solution is reported as such below
            H = problem.evaluate(t, x, u, p if problem is ocp else None)
        return _Outcome(problem, flag_non_finite(sol, non_finite(H)), H)

    timings["problem"] = t_problem
    simulations = []

    def verify_open_loop(outcome: _Outcome) -> np.ndarray:
        say("verifying: the torques open loop in the exact model")
        runs = verify_solution(cfg, model, exact, _with_path(outcome.histories, p, N), rigid=None, loops=("open_loop",))
        simulations.append(runs)
        res = runs["optimised"]["open_loop"][1]
        return np.column_stack([np.interp(t, res.t, res.tip[:, j]) for j in range(2)])

    N = model.n_joints
    kept = record = verification_error = None
    if verify:
        try:
            kept, _, record = iterate(solve_with, verify_open_loop, ocp.path, t, mv.t0, mv.t0 + mv.duration,
                                      tolerance if refine else None, progress=say)
        except SimulationError as exc:      # the plain solution is reported, unverified
            verification_error = str(exc)
            kept = None
    if kept is None:
        kept = solve_with(ocp.path, None)
    H = _with_path(kept.histories, p, N)
    H.update(n_joints=N, t0=mv.t0, tf=mv.t0 + mv.duration)
    sol = kept.solution
    sol.build_time_s += t_problem
    q_r, qd_r, qdd_r = p[:, :N], p[:, N:2 * N], p[:, 2 * N:3 * N]
    rigid = {"t": t, "q": q_r, "qd": qd_r, "qdd": qdd_r, "tau": rigid_torques(model, q_r, qd_r, qdd_r)}
    result = SolveResult(ocp, sol, H, rigid, timings=timings, non_finite=non_finite(H), refinement=record,
                         target=kept.ocp.path, verification_error=verification_error,
                         tolerance_m=tolerance)
    if record is not None and sol.converged:
        t0 = time.perf_counter()
        say("verifying: the rigid-model torques in the exact model" +
            (", and both with a joint PD loop" if cfg.ocp.verify.pd_loop else ""))
        try:
            runs = verify_solution(cfg, model, exact, H, rigid,
                                   loops=("open_loop", "pd") if cfg.ocp.verify.pd_loop else ("open_loop",))
        except SimulationError as exc:
            result.verification_error = str(exc)
        else:
            runs["optimised"]["open_loop"] = simulations[record.best]["optimised"]["open_loop"]
            result.verification = runs
        timings["verification"] = time.perf_counter() - t0 + sum(s.verify_time_s for s in record.steps)
    return result


def _with_path(histories: dict, p: np.ndarray, N: int) -> dict:
    """The histories of a solve measured against the desired path (columns of the reference
    ``p`` of the plain problem), not the corrected target the solve may have followed."""
    H = dict(histories)
    d = (p.shape[1] - 3 * N) // 2
    H["desired"], H["desired_velocity"] = p[:, 3 * N:3 * N + 2], p[:, 3 * N + d:3 * N + d + 2]
    if d == 3:
        H["desired_tool_angle"] = p[:, 3 * N + 2]
    return H


def exact_counterpart(model: ArmModel):
    """The geometrically exact model (exact.py) of the arm of ``model``: the same links, hubs,
    tips, joints, gravity and damping ratio."""
    from .exact import ExactArm
    opt = model.options
    if opt.rayleigh is not None:
        raise RefineError("model.damping.rayleigh: the geometrically exact model (the verification) has no Rayleigh "
                          "damping; give model.damping.modal_ratio, or run arm solve with --no-verify")
    return ExactArm(model.links, gravity=opt.gravity, damping_ratio=opt.damping_ratio)


def check_verification_grid(cfg, model: ArmModel, t: np.ndarray) -> None:
    """InputError naming ocp.verify.t_settle when the verification's simulations, on the output
    grid ``t`` [s] continued t_settle past the horizon, would not fit in memory."""
    from .simulate import values_per_sample
    dt, t_settle = t[1] - t[0], cfg.ocp.verify.t_settle
    check_grid("ocp.verify.t_settle", (t[-1] + t_settle) / dt,
               f"{t_settle:g} s after the {t[-1]:g} s horizon at {dt:.3g} s", values_per_sample(model))


def verify_solution(cfg, model: ArmModel, exact, H: dict, rigid: dict | None,
                    loops=("open_loop", "pd")) -> dict:
    """Forward simulations in the exact model ``exact`` of the optimised torques (histories
    ``H``) and, unless ``rigid`` is None, the rigid-model torques, each open loop and with a
    joint PD loop around its own joint trajectory (``loops``), from the static equilibrium
    (2.6) at their first joint angles."""
    from .verify import pd_gains, verify_feedforward
    N = model.n_joints
    vc = cfg.ocp.verify
    path = cfg.move.path()
    desired = lambda tt: tuple(v[:, :2] for v in path(tt)[:2])         # noqa: E731  (the tip, not the tool angle)
    t_end = H["t"][-1] + vc.t_settle
    kw = {k: v for k, v in (("bandwidth_hz", vc.pd_bandwidth_hz), ("damping", vc.pd_damping)) if v is not None}
    gains = pd_gains(model, H["q"][0, :N], **kw)
    common = dict(t_end=t_end, dt_out=float(H["t"][1] - H["t"][0]), gains=gains, loops=loops)
    # the open-loop run of the optimised torques is the refinement's (solve())
    opt_loops = loops if rigid is None else tuple(x for x in loops if x != "open_loop")
    out = {"optimised": verify_feedforward(exact, H["t"], H["tau"], H["q"][:, :N], H["qd"][:, :N], desired,
                                           path.t0, path.tf, **{**common, "loops": opt_loops})}
    if rigid is not None:
        out["non_optimised"] = verify_feedforward(exact, rigid["t"], rigid["tau"], rigid["q"], rigid["qd"], desired,
                                                  path.t0, path.tf, **common)
    return out
