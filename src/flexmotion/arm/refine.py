"""Torques corrected until they hold on the real arm (issue 10, part 4).

The optimal-control problem (Kim & Lee Sec. 3) is solved on the reduced model, whose tip under a
given torque history differs from the geometrically exact model's by a model error δ(t) of
micrometres to millimetres (docs/arm_model.md). The torques are corrected by iterative learning
on the target: run them open loop in the exact model, measure the tip error e_k(t) = r_k(t) − x̄(t)
along the whole horizon, shift the target path by it, c_{k+1} = c_k − e_k, and re-solve warm.

Why this converges: the reduced model follows its target to the OCP's own tracking error ε_k,
r_k − x̄ = c_k + δ_k + ε_k, so the next error is (δ_{k+1} − δ_k) + (ε_{k+1} − ε_k): the change of
the model and tracking errors between two nearly equal torque histories, a small fraction of
them. The loop stops when the exact tip error during the move meets the tolerance, when it has
stopped improving (by less than ``MIN_IMPROVEMENT`` of its value), or after the iteration limit;
the best torques are kept.

Shifting the target rather than adding a force to the equations of motion keeps the problem's
structure (the solver built once serves every iteration: ``ArmOCP.with_path``,
``OCPMethod.retarget`` of methods.py) and leaves the corrected torques a solution of the reduced model,
which the reduced-model figures still describe.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline

from ..errors import InputError

__all__ = ["MAX_ITERATIONS", "MIN_IMPROVEMENT", "CorrectedPath", "RefineError", "Refinement", "RefinementStep",
           "refine"]

MAX_ITERATIONS = 6        # corrections after the first solve
MIN_IMPROVEMENT = 0.1     # stop when an iteration lowers the exact tip error by less than this share


class RefineError(InputError):
    """Refinement asked for where it cannot run (no tolerance to meet, no exact model)."""


class CorrectedPath:
    """The desired path ``path`` shifted by c(t): x̄ + c, x̄̇ + ċ, x̄̈ + c̈ [m, m/s, m/s²] (the tip; a
    tool angle, if the path has one, is left as it is). c is
    the C² cubic spline through ``shift`` (n_t, 2) [m] at the increasing times ``t`` [s], with
    zero slope at both ends (the arm rests there), and c = c(t_0), c(t_end) outside."""

    def __init__(self, path, t, shift):
        self.path = path.path if isinstance(path, CorrectedPath) else path   # the shift is the whole correction
        self.t0, self.tf = path.t0, path.tf
        self.breaks = tuple(getattr(path, "breaks", ()))
        t = np.asarray(t, float)
        self.shift = np.asarray(shift, float).reshape(t.size, 2)
        self._span = (t[0], t[-1])
        self._spline = CubicSpline(t, self.shift, axis=0, bc_type="clamped")

    def __call__(self, t):
        t = np.atleast_1d(np.asarray(t, float))
        pos, vel, acc = self.path(t)
        inside = ((t >= self._span[0]) & (t <= self._span[1]))[:, None]
        tc = np.clip(t, *self._span)
        s = self._spline
        pos, vel, acc = pos.copy(), vel.copy(), acc.copy()      # (n_t, 2), or 3 with a tool angle
        pos[:, :2] += s(tc)
        vel[:, :2] += np.where(inside, s(tc, 1), 0.0)
        acc[:, :2] += np.where(inside, s(tc, 2), 0.0)
        return pos, vel, acc


@dataclass
class RefinementStep:
    """One solve of the refinement: what the reduced model predicts and the exact model does."""

    iteration: int                        # 0: the plain solve
    solver_status: str
    solver_iterations: int
    predicted_tip_error_max_m: float      # reduced model against the desired path, during the move
    verified_tip_error_max_m: float       # exact model, open loop, during the move
    verified_tip_error_rms_m: float
    target_shift_max_m: float             # max |c| over the horizon
    solve_time_s: float
    verify_time_s: float


@dataclass
class Refinement:
    """The history of a refinement and its outcome."""

    tolerance_m: float | None
    steps: list[RefinementStep] = field(default_factory=list)
    best: int = 0                         # index into steps of the torques kept
    reason: str = ""                      # why it stopped

    @property
    def met(self) -> bool:
        return self.tolerance_m is not None and self.steps[self.best].verified_tip_error_max_m <= self.tolerance_m

    def to_dict(self) -> dict:
        return {"tolerance_m": self.tolerance_m, "met": self.met, "iterations": len(self.steps) - 1,
                "kept": self.best, "stopped": self.reason, "history": [asdict(s) for s in self.steps]}


def refine(solve_with, verify, path, t, t0: float, tf: float, tolerance: float | None,
           max_iterations: int = MAX_ITERATIONS, progress=None):
    """Iterate solve → exact-model check → shifted target (module docstring).

    ``solve_with(path, previous)`` solves the problem for ``path`` (warm from the ``previous``
    outcome, None the first time) and returns an outcome whose ``.solution`` (an OCPSolution)
    and ``.histories`` (ArmOCP.evaluate on ``t``, with the reduced-model tip under "tip") the
    caller keeps; ``verify(outcome)`` runs its torques open loop in the exact model and returns
    the tip (len(t), 2) [m] on the times ``t`` [s]. ``path`` is the desired path, the move
    [t0, tf] [s]. With ``tolerance`` None or ``max_iterations`` 0 it only measures.

    Returns (the kept outcome, its exact tip, the Refinement)."""
    say = progress or (lambda message: None)
    t = np.asarray(t, float)
    desired = path(t)[0][:, :2]
    during = (t >= t0) & (t <= tf)
    record = Refinement(tolerance)
    outcomes, tips = [], []
    shift = np.zeros_like(desired)
    target, previous = path, None
    for k in range(max_iterations + 1):
        t_solve = time.perf_counter()
        outcome = solve_with(target, previous)
        t_verify = time.perf_counter()
        sol = outcome.solution
        if not sol.converged:
            record.reason = f"the solve of iteration {k} did not converge ({sol.status})"
            if k == 0:
                record.steps.append(_step(k, sol, outcome.histories["tip"], None, desired, during, shift,
                                          t_verify - t_solve, 0.0))
                return outcome, None, record
            break
        tip = verify(outcome)
        step = _step(k, sol, outcome.histories["tip"], tip, desired, during, shift, t_verify - t_solve,
                     time.perf_counter() - t_verify)
        record.steps.append(step)
        outcomes.append(outcome)
        tips.append(tip)
        say(f"refinement {k}: exact-model tip error {step.verified_tip_error_max_m * 1e6:.2f} um during the move "
            f"(reduced model {step.predicted_tip_error_max_m * 1e6:.2f} um)")
        best = record.steps[record.best]
        if step.verified_tip_error_max_m < best.verified_tip_error_max_m:
            record.best = k
        if tolerance is None or max_iterations == 0:
            record.reason = "measured only"
            break
        if step.verified_tip_error_max_m <= tolerance:
            record.reason = "tolerance met"
            break
        if k > 0 and step.verified_tip_error_max_m > (1 - MIN_IMPROVEMENT) * best.verified_tip_error_max_m:
            record.reason = (f"stopped improving ({step.verified_tip_error_max_m * 1e6:.3g} um after "
                             f"{best.verified_tip_error_max_m * 1e6:.3g} um)")
            break
        if k == max_iterations:
            record.reason = f"iteration limit ({max_iterations})"
            break
        shift = shift - (tip - desired)
        target, previous = CorrectedPath(path, t, shift), outcome
    return outcomes[record.best], tips[record.best], record


def _step(k, sol, predicted_tip, exact_tip, desired, during, shift, solve_s, verify_s) -> RefinementStep:
    predicted = np.linalg.norm(predicted_tip - desired, axis=1)[during]
    if exact_tip is None:
        verified = np.full(predicted.shape, np.nan)
    else:
        verified = np.linalg.norm(exact_tip - desired, axis=1)[during]
    return RefinementStep(k, sol.status, sol.iterations, float(predicted.max()), float(verified.max()),
                          float(np.sqrt(np.mean(verified**2))), float(np.abs(shift).max()), solve_s, verify_s)
