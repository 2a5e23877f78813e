"""Inverse kinematics and inverse dynamics of a flexible arm end to end (Kim & Lee Sec. 3–4).

:func:`solve` solves an :class:`~flexmotion.arm.problem.ArmProblem` by a method of
``methods.METHODS`` and turns the solution into joint trajectories and feed-forward torques
(Sec. 3.6) on the problem's output grid, beside the rigid-model ("non-optimised") torques of
the same path. The checks are calls on the result: :meth:`SolveResult.verify` runs the torques
in the geometrically exact model (exact.py), :meth:`SolveResult.refine` corrects them until
they hold there (refine.py). :func:`solve_verified` is the whole of ``flexmotion arm solve``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..blas import single_threaded_blas
from ..errors import SolverError
from .methods import METHODS, make_method
from .model import DEFLECTION_LIMIT
from .ocp import ArmOCP, OCPSolution, flag_non_finite, interpolate, non_finite
from .problem import ArmProblem
from .refine import RefineError
from .simulation import SimulationError
from .trajectory import rigid_torques
from .verify import Verification, check_verification_grid, exact_counterpart, verify_solution

__all__ = ["METHODS", "RefineError", "SolveResult", "solve", "solve_verified"]


@dataclass
class SolveResult:
    """A solved problem: the optimal joint motion and feed-forward torques on the output grid.

    Attributes
    ----------
    ocp : ArmOCP
        The problem solved (its desired path, not a corrected target).
    solution : OCPSolution
        The method's solution (status, iterations, cost J of (3.6), residual, its own grid).
    histories : dict
        On the output grid (``ArmOCP.evaluate``): "t" [s], "q", "qd", "qdd" (joints [rad...],
        then modal coordinates [m...]), "tau" [N·m], "tip", "tip_velocity", "desired",
        "desired_velocity" [m, m/s], and "tool_angle", "desired_tool_angle" [rad] with a tool angle.
    rigid : dict
        The rigid-IK joint motion (3.1) and the rigid-model torques on the same grid.
    verification : Verification or None
        The exact-model simulations (:meth:`verify`), once run.
    refinement : refine.Refinement or None
        The exact-model checks and corrections (:meth:`refine`), once run.
    """

    ocp: ArmOCP
    solution: OCPSolution
    histories: dict                 # the optimised solution on the output grid (ocp.evaluate)
    rigid: dict                     # the rigid-IK joint motion and rigid-model torques, same grid
    verification: Verification | None = None
    verification_error: str | None = None   # why a verification simulation failed
    timings: dict = field(default_factory=dict)
    non_finite: list[str] = field(default_factory=list)   # histories with a non-finite value (ocp.non_finite)
    refinement: object | None = None    # refine.Refinement: the exact-model checks and corrections
    target: object | None = None        # the path the kept solve followed (a CorrectedPath after refinement)
    tolerance_m: float | None = None    # [ocp.tolerances] position: the tip tolerance to meet [m]
    title: str = ""                     # for the figures
    problem: ArmProblem | None = field(default=None, repr=False)
    session: object | None = field(default=None, repr=False, compare=False)   # the solver, for warm re-solves


    def summary(self) -> dict:
        """summary.json: status, cost, the reduced model's tip errors during the move, torques,
        timings and, once checked, the exact model's ("verified") and the refinement."""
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
        # after a refinement the solve followed a corrected target: this is the reduced model's
        # tip against the desired path, by the name that says so (tip_error_* kept as they were)
        out["reduced_model_tip_error_max_m"] = out["tip_error_max_m"]
        out["reduced_model_tip_error_rms_m"] = out["tip_error_rms_m"]
        out["predicted"] = {"model": "reduced", "tip_error_max_m": out["tip_error_max_m"],
                            "tip_error_rms_m": out["tip_error_rms_m"]}
        out["tolerance_m"] = self.tolerance_m
        if self.refinement is not None:
            out["refinement"] = self.refinement.to_dict()
        if self.verification_error is not None:
            out["verification"] = {"failed": self.verification_error}
        elif self.verification is not None:
            out["verification"] = self.verification.to_dict()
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
        """trajectory.csv: t_s, q1_rad..qN_rad, dq1_rad_s.., ddq1_rad_s2.., e1_m..eM_m (the
        modal coordinates: each shape has a unit largest deflection, so e_k is a deflection in
        metres), tau1_Nm..tauN_Nm, tip_x_m, tip_y_m (predicted), desired_tip_x_m,
        desired_tip_y_m, and tool_angle_rad, desired_tool_angle_rad with a tool angle."""
        H, N = self.histories, self.ocp.n_joints
        M = H["q"].shape[1] - N
        head = (["t_s"] + [f"q{i + 1}_rad" for i in range(N)] + [f"dq{i + 1}_rad_s" for i in range(N)]
                + [f"ddq{i + 1}_rad_s2" for i in range(N)] + [f"e{k + 1}_m" for k in range(M)]
                + [f"tau{i + 1}_Nm" for i in range(N)] + ["tip_x_m", "tip_y_m", "desired_tip_x_m", "desired_tip_y_m"])
        data = np.column_stack([H["t"], H["q"][:, :N], H["qd"][:, :N], H["qdd"][:, :N], H["q"][:, N:],
                                H["tau"], H["tip"], H["desired"]])
        if "tool_angle" in H:           # an oriented task: the tool angle and its desired value [rad]
            head += ["tool_angle_rad", "desired_tool_angle_rad"]
            data = np.column_stack([data, H["tool_angle"], H["desired_tool_angle"]])
        return head, data

    def to_frame(self):
        """The columns of trajectory.csv as a pandas DataFrame (units in the column names)."""
        import pandas as pd
        head, data = self.columns()
        return pd.DataFrame(data, columns=head)

    def unusable_marks(self) -> tuple[str, ...]:
        """The first lines of trajectory.csv when its numbers are not a solution to use."""
        sol, (head, data) = self.solution, self.columns()
        marks = []
        if not sol.converged:
            marks.append(f"NOT CONVERGED: {sol.method} status {sol.status!r}, residual {sol.residual:.3e} "
                         f"after {sol.iterations} iterations; do not use these torques")
        bad = [name for name, ok in zip(head, np.isfinite(data).all(axis=0)) if not ok]
        if bad:
            marks.append(f"NOT FINITE: non-finite values in {', '.join(bad)}; do not use these torques")
        return tuple(marks)

    def run_status(self, tolerance_required: bool = True) -> str:
        """The status of run.json (io.provenance.STATUSES): "non_finite", "unconverged",
        "verification_failed", "tolerance_not_met" (when ``tolerance_required`` and a refinement
        missed its tolerance) or "ok"."""
        if any(m.startswith("NOT FINITE") for m in self.unusable_marks()):
            return "non_finite"
        if not self.solution.converged:
            return "unconverged"
        if self.verification_error is not None:
            return "verification_failed"
        r = self.refinement
        if tolerance_required and r is not None and r.tolerance_m is not None and not r.met:
            return "tolerance_not_met"
        return "ok"

    def plot(self) -> dict:
        """Figs. 4–12 of Kim & Lee (plots.arm_ocp.solution_figures): name → Figure, with the
        exact-model simulations beside the prediction once verified."""
        from ..plots.arm_ocp import solution_figures
        sims = None
        if self.verification is not None:
            path = self.ocp.path
            sims = {case: runs["open_loop"][1] for case, runs in self.verification.items()}
            sims["desired_fn"] = lambda t: tuple(v[:, :2] for v in path(t)[:2])     # the tip, not a tool angle
            sims["label"] = "exact model"
        return solution_figures(self.histories, self.rigid, sims, self.title, unconverged=not self.solution.converged)

    def save(self, folder, run=None, figures: bool = True) -> list:
        """Write what ``flexmotion arm solve`` writes into ``folder``, all or nothing
        (io.writers.OutputFolder): trajectory.csv (marked when not to be used), summary.json,
        the figures fig04…fig12 (.png, unless ``figures`` is False) and, with ``run`` (an
        io.provenance.RunRecord), run.json. Returns the paths written."""
        from pathlib import Path

        import matplotlib.pyplot as plt

        from ..io.provenance import RUN_FILE
        from ..io.writers import OutputFolder, dumps, write_csv
        from ..plots.arm_ocp import FIGURES
        folder = Path(folder)
        head, data = self.columns()
        names = ["trajectory.csv", "summary.json"]
        managed = (*names, RUN_FILE, *(f + ".png" for f in FIGURES))
        with OutputFolder(folder, managed=managed, run=run) as tmp:
            write_csv(tmp / "trajectory.csv", head, data, self.unusable_marks())
            (tmp / "summary.json").write_text(dumps(self.summary()) + "\n")
            if figures:
                for name, fig in self.plot().items():
                    fig.savefig(tmp / f"{name}.png", dpi=110)
                    plt.close(fig)
                    names.append(f"{name}.png")
        if run is not None:
            names.append(RUN_FILE)
        return [folder / n for n in names]

    # -- the checks in the exact model -------------------------------------------------------------
    def verify(self) -> Verification:
        """Run the torques, and the rigid-model torques of the same path, in the geometrically
        exact model (exact.py), open loop (and with a joint PD loop when the problem's
        ``verify.pd_loop``), from the static equilibrium (2.6), to ``verify.t_settle`` after the
        horizon; kept in :attr:`verification` (and in the summary's "verified") and returned.

        Raises
        ------
        SolverError
            The solution did not converge (nothing to verify).
        SimulationError
            A simulation failed (:attr:`verification_error` says why).
        """
        if self.verification is None:
            if not self.solution.converged:
                raise SolverError(f"{self.solution.method} did not converge ({self.solution.status}): "
                                  "nothing to verify", status=self.solution.status,
                                  residual=self.solution.residual)
            checked = self._session.checked(self, None)
            self.verification, self.refinement = checked.verification, checked.refinement
            self.verification_error, self.timings = checked.verification_error, checked.timings
            if self.verification_error is not None:
                raise SimulationError(self.verification_error)
        return self.verification

    def refine(self, tolerance: float | None = None) -> SolveResult:
        """Correct the torques until they hold in the exact model: iterative learning on the
        target (refine.py), warm re-solves, each checked open loop in the exact model, until the
        exact tip error during the move is within ``tolerance`` [m] (default the problem's
        ``tolerance_m``), stops improving or the iteration limit; then the full verification of
        :meth:`verify`. Returns the result of the kept torques, with ``refinement`` (the history).

        Raises
        ------
        RefineError
            No tolerance given and the problem has none.
        """
        tolerance = self.tolerance_m if tolerance is None else tolerance
        if tolerance is None:
            raise RefineError("refinement needs [ocp.tolerances] (its position tolerance is the target)")
        return self._session.checked(self, float(tolerance))

    @property
    def _session(self):
        if self.session is None:
            raise ValueError("this result was not made by flexmotion.arm.solve(): it cannot be re-solved")
        return self.session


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


@dataclass
class _Outcome:
    """One solve: the problem it solved (its path may be a corrected target), the solution and
    its histories on the output grid."""
    ocp: ArmOCP
    solution: OCPSolution
    histories: dict


class _Session:
    """One problem and one method: the solver built once, the refinement's re-solves warm."""

    def __init__(self, problem: ArmProblem, method: str, options, say):
        self.problem, self.method, self.say, self.exact_model = problem, method, say, None
        self.t = problem.t
        t_start = time.perf_counter()
        self.ocp = problem.ocp()
        self.p = self.ocp.reference(self.t)     # the rigid IK on the output grid: an unreachable path fails here
        self.t_problem = time.perf_counter() - t_start
        say(f"{method}: building the solver (a C build takes a few seconds the first time)")
        try:
            self.solver = make_method(method, self.ocp, options)
        except (ArithmeticError, np.linalg.LinAlgError) as exc:     # numbers beyond double precision
            raise SolverError(f"{method}: numerical failure ({type(exc).__name__}: {exc})") from None
        self.first: _Outcome | None = None

    def exact(self, timings: dict):
        if self.exact_model is None:
            t0 = time.perf_counter()
            self.exact_model = exact_counterpart(self.problem.model)
            timings["exact_build"] = time.perf_counter() - t0
        return self.exact_model

    def solve_with(self, path, previous: _Outcome | None, guess: OCPSolution | None = None) -> _Outcome:
        ocp = self.ocp
        problem = ocp if path is ocp.path else ocp.with_path(path)
        if problem is not self.solver.ocp:
            self.solver.retarget(problem)
        self.say(f"{self.method}: solving" + ("" if previous is None else " (warm, corrected target)"))
        try:
            sol = self.solver.solve(guess if previous is None else previous.solution)
        except (ArithmeticError, np.linalg.LinAlgError) as exc:
            raise SolverError(f"{self.method}: numerical failure ({type(exc).__name__}: {exc})") from None
        x, u = interpolate(problem, sol, self.t)
        with np.errstate(all="ignore"):     # a non-finite solution is reported as such below
            H = problem.evaluate(self.t, x, u, self.p if problem is ocp else None)
        return _Outcome(problem, flag_non_finite(sol, non_finite(H)), H)

    def result(self, kept: _Outcome, timings: dict, title: str, record=None,
               verification_error: str | None = None) -> SolveResult:
        N, p, t, path = self.problem.n_joints, self.p, self.t, self.ocp.path
        H = _with_path(kept.histories, p, N)
        H.update(n_joints=N, t0=path.t0, tf=path.tf)
        sol = dataclasses.replace(kept.solution, build_time_s=kept.solution.build_time_s + self.t_problem)
        q_r, qd_r, qdd_r = p[:, :N], p[:, N:2 * N], p[:, 2 * N:3 * N]
        rigid = {"t": t, "q": q_r, "qd": qd_r, "qdd": qdd_r, "tau": rigid_torques(self.problem.model, q_r, qd_r, qdd_r)}
        return SolveResult(self.ocp, sol, H, rigid, timings=timings, non_finite=non_finite(H), refinement=record,
                           target=kept.ocp.path, verification_error=verification_error,
                           tolerance_m=self.problem.tolerance_m, title=title, problem=self.problem, session=self)

    def checked(self, base: SolveResult, tolerance: float | None) -> SolveResult:
        """The exact-model check of the plain solve and, with ``tolerance`` [m], its refinement
        (refine.refine), then the full verification of the kept torques."""
        from .refine import refine as iterate
        timings = dict(base.timings)
        exact = self.exact(timings)
        settings, model, t, N = self.problem.verify, self.problem.model, self.t, self.problem.n_joints
        desired = self.problem.path
        simulations = []

        def verify_open_loop(outcome: _Outcome) -> np.ndarray:
            self.say("verifying: the torques open loop in the exact model")
            runs = verify_solution(settings, model, desired, exact, _with_path(outcome.histories, self.p, N),
                                   rigid=None, loops=("open_loop",))
            simulations.append(runs)
            res = runs["optimised"]["open_loop"][1]
            return np.column_stack([np.interp(t, res.t, res.tip[:, j]) for j in range(2)])

        def solve_with(path, previous: _Outcome | None) -> _Outcome:
            if previous is None and path is self.ocp.path:
                return self.first           # the plain solve is done
            return self.solve_with(path, previous)

        kept = record = verification_error = None
        try:
            kept, _, record = iterate(solve_with, verify_open_loop, self.ocp.path, t, self.ocp.path.t0,
                                      self.ocp.path.tf, tolerance, progress=self.say)
        except SimulationError as exc:      # the plain solution is reported, unverified
            verification_error = str(exc)
            kept = None
        if kept is None:
            kept = self.first
        result = self.result(kept, timings, base.title, record, verification_error)
        if record is not None and result.solution.converged:
            t0 = time.perf_counter()
            self.say("verifying: the rigid-model torques in the exact model" +
                     (", and both with a joint PD loop" if settings.pd_loop else ""))
            try:
                runs = verify_solution(settings, model, desired, exact, result.histories, result.rigid,
                                       loops=settings.loops)
            except SimulationError as exc:
                result.verification_error = str(exc)
            else:
                runs["optimised"]["open_loop"] = simulations[record.best]["optimised"]["open_loop"]
                result.verification = runs
            timings["verification"] = time.perf_counter() - t0 + sum(s.verify_time_s for s in record.steps)
        return result


@single_threaded_blas
def solve(problem: ArmProblem, method: str | None = None, *, guess: OCPSolution | None = None, options=None,
          progress=None, title: str = "") -> SolveResult:
    """Solve the inverse kinematics of Kim & Lee Sec. 3 (the OCP (3.3)–(3.9), (3.18)) by one
    method, and the inverse dynamics (Sec. 3.6) on the problem's output grid.

    Parameters
    ----------
    problem : ArmProblem
        Model, path, weights, horizon and output grid.
    method : str, optional
        A name of :data:`METHODS` ("direct", "shooting"); default ``problem.method``.
    guess : OCPSolution, optional
        Start from this solution (of this problem or a neighbour) rather than the rigid IK.
    options : DirectOptions or ShootingOptions, optional
        Default ``problem.options_for(method)``.
    progress : callable, optional
        ``progress(message)`` is told what each stage does.
    title : str
        For the figures.

    Returns
    -------
    SolveResult
        Unverified; ``.verify()`` and ``.refine()`` check it in the exact model.

    Raises
    ------
    ReachError
        The path leaves the arm's reach or passes a singularity.
    SolverError
        The numbers left double precision. A solver that does not converge returns a result
        whose ``solution.converged`` is False.
    """
    method = method or problem.method
    options = options if options is not None else problem.options_for(method)
    session = _Session(problem, method, options, progress or (lambda message: None))
    session.first = session.solve_with(session.ocp.path, None, guess)
    return session.result(session.first, {"problem": session.t_problem}, title)


@single_threaded_blas
def solve_verified(problem: ArmProblem, method: str | None = None, verify: bool = True, refine: bool | None = None,
                   progress=None, title: str = "") -> SolveResult:
    """Everything ``flexmotion arm solve`` computes: :func:`solve`, then the torques run in the
    geometrically exact model (:meth:`SolveResult.verify`) and, when ``refine`` (default: when
    the problem has a ``tolerance_m``, from [ocp.tolerances]), corrected until they hold there
    (:meth:`SolveResult.refine`). Only a converged solution is simulated; a failed simulation
    leaves the plain solution with ``verification_error`` saying why.

    The solve is Kim & Lee's inverse kinematics by optimal control, the OCP (3.3)–(3.9) with
    the boundary conditions (3.18) at the static poses (2.6), and the inverse dynamics of
    Sec. 3.6, τ = M_rr q̈_r + M_re q̈_e + f_r (Eq. (2.1)); the verification simulates
    τ in the exact model, open loop (and with a joint PD loop when ``problem.verify`` asks).

    Parameters
    ----------
    problem : ArmProblem
        Model, path, weights, horizon [s], output grid [s] and the verification settings.
    method : str, optional
        A name of :data:`METHODS` ("direct", "shooting"); default ``problem.method``.
    verify : bool
        Run the torques in the geometrically exact model (default True); False returns the
        plain :func:`solve`.
    refine : bool, optional
        Correct the torques until the exact model's tip holds ``problem.tolerance_m`` [m];
        default: when that tolerance is set.
    progress : callable, optional
        ``progress(message)`` is told what each stage does.
    title : str
        For the figures.

    Returns
    -------
    SolveResult
        The joint motion [rad, rad/s, rad/s²] and torques [N m] on the output grid, with the
        verification (and refinement) when they ran.

    Raises
    ------
    RefineError
        ``refine`` without a tolerance, or the exact model cannot be built (Rayleigh damping).
    InputError
        The verification's simulations would not fit in memory (``ocp.verify.t_settle``).
    ReachError
        The path leaves the arm's reach or passes a singularity.
    SolverError
        The numbers left double precision (a solver that does not converge returns a result
        whose ``solution.converged`` is False).
    """
    tolerance = problem.tolerance_m
    refine = (tolerance is not None) if refine is None else refine
    if refine and tolerance is None:
        raise RefineError("refinement needs [ocp.tolerances] (its position tolerance is the target)")
    timings, exact = {}, None
    if verify:
        check_verification_grid(problem.verify, problem.model, problem.t)   # before any work
        t0 = time.perf_counter()
        exact = exact_counterpart(problem.model)
        timings["exact_build"] = time.perf_counter() - t0
    result = solve(problem, method, progress=progress, title=title)
    if not verify:
        return result
    result.session.exact_model = exact
    result.timings = {**timings, **result.timings}
    return result.session.checked(result, tolerance if refine else None)


def _with_path(histories: dict, p: np.ndarray, N: int) -> dict:
    """The histories of a solve measured against the desired path (columns of the reference
    ``p`` of the plain problem), not the corrected target the solve may have followed."""
    H = dict(histories)
    d = (p.shape[1] - 3 * N) // 2
    H["desired"], H["desired_velocity"] = p[:, 3 * N:3 * N + 2], p[:, 3 * N + d:3 * N + d + 2]
    if d == 3:
        H["desired_tool_angle"] = p[:, 3 * N + 2]
    return H
