"""The ``shooting`` method: the paper's own, Kim & Lee Secs. 3.4–3.5 and 4.3.

Necessary conditions (Bryson & Ho, "Applied Optimal Control", Ch. 2; the OCR lost the paper's
Secs. 3.4–3.5, which state them). With L = ½|r|² of (3.7) and f of (3.9), the Hamiltonian is

    H(x, u, λ, p) = L(x, u, p) + λᵀ f(x, u, p),

the control follows from ∂H/∂u = 0 (the paper's u = k(t, x, λ), its (3.15)), and states and
costates obey the two-point boundary-value problem

    ẋ = F(x, λ, p) = f(x, k, p)                                   (3.16)
    λ̇ = G(x, λ, p) = −∂H/∂x (x, k, λ, p)                           (3.17)
    x(t0⁻) = x_start,  x(tf⁺) = x_end,                             (3.18)

λ free at both ends (both ends of x are fixed). H is quadratic in u (f is affine in u and only
the √B·u rows of r depend on it), so one Newton step from u = 0,
k = −H_uu⁻¹ H_u(x, 0, λ, p), is exact; the constructor checks that H_uu does not depend on u.
Every derivative is CasADi's exact one.

Method. The paper integrates (3.16)–(3.17) with fourth-order Runge–Kutta from both ends and
matches at the midpoint t_m = (t0⁻ + tf⁺)/2 (its Sec. 4.3): a forward leg from t0⁻ with the
unknown λ(t0⁻), a backward leg from tf⁺ with the unknown λ(tf⁺), and the 2·nx conditions
z_fwd(t_m) = z_bwd(t_m), z = (x, λ). ``legs = K > 2`` is multiple shooting of the same BVP: the
horizon is cut at K+1 equal nodes; legs left of the match node t_m (node K//2) run forward
from their left node, legs right of it backward from their right node, the states and
costates at the interior nodes other than t_m are unknowns too, and each leg's end must equal
the next node (or, at t_m, the other side's end). ``legs = 2`` is the paper's method exactly.

Newton's method solves the matching conditions with exact sensitivities: the derivative of the
RK4 map, propagated step by step with the state (CasADi ``mapaccum``; all legs in one mapped
call), a backtracking line search on ½|D|², and optionally continuation in the tracking
weights (A_p, A_v scaled by factors rising to 1, which slows the Hamiltonian's growth rates,
√(factor·A/B)-type). The RK4 step is uniform; by default h·|μ|max ≤ ``h_mu`` with |μ|max the
largest eigenvalue modulus of the Hamiltonian system's Jacobian ∂(F, G)/∂(x, λ) sampled over
the horizon (it holds the stiffest kept elastic mode and the growth rates). By default the
number of legs keeps one leg's growth exp(ρ·T/K), ρ = max |Re μ|, below ``max_leg_growth``.
"""

from __future__ import annotations

import logging
import time

import casadi as ca
import numpy as np
import scipy.linalg

from ..errors import SolverError
from .ocp import ArmOCP, OCPSolution, cost_of

__all__ = ["hamiltonian_functions", "rk4_step", "MAX_LEGS", "MAX_STEPS", "ShootingCostError", "ShootingSolver"]

_log = logging.getLogger(__name__)


# -- the necessary conditions ------------------------------------------------------------------
def hamiltonian_functions(ocp: ArmOCP) -> dict:
    """CasADi functions of the necessary conditions of (3.7), (3.9) with the tracking rows of
    r (the ones that do not depend on u: A_p, A_v of (3.6)) weighted by a factor ``a`` (a = 1
    is the problem as posed; a < 1 is used by weight continuation, it scales A_p and A_v by a):

    - ``control(x, lam, p, a) -> u``: k of (3.15), the minimiser of H (∂H/∂u = 0);
    - ``hamiltonian(x, u, lam, p, a) -> (H, H_u)``;
    - ``rhs(z, p, a) -> zdot``: (F, G) of (3.16)–(3.17), z = (x, λ);
    - ``jac(z, p, a) -> ∂zdot/∂z``, the Hamiltonian system's Jacobian; ``rhs_jac`` both;
    - ``adjoint(x, u, p, a) -> (−f_xᵀ, −L_x, f_uᵀ, L_u)``: the costate equation along a given
      (x, u) and the stationarity condition, for ``ShootingSolver.estimate_costates``.
    """
    s = ocp.sym
    x, u, p, f, r = s["x"], s["u"], s["p"], s["xdot"], s["residual"]
    nx, nu = ocp.nx, ocp.nu
    lam = ca.SX.sym("lam", nx)
    a = ca.SX.sym("a")
    dep = np.array(ca.DM(ca.jacobian(r, u).sparsity(), 1).full().any(axis=1)).ravel()
    scale = ca.vertcat(*[1 if d else a for d in dep])                     # a on the tracking rows
    L = 0.5 * ca.dot(scale * r, r)                                        # (3.7)
    H = L + ca.dot(lam, f)
    Hu = ca.gradient(H, u)
    Huu = ca.jacobian(Hu, u)
    if ca.depends_on(Huu, u):
        raise ValueError("the Hamiltonian is not quadratic in u: one Newton step is not exact")
    zero = ca.DM.zeros(nu)
    k = -ca.solve(ca.substitute(Huu, u, zero), ca.substitute(Hu, u, zero))  # one exact Newton step
    Hx = ca.gradient(H, x)
    F = ca.substitute(f, u, k)                                            # (3.16)
    G = -ca.substitute(Hx, u, k)                                          # (3.17)
    z = ca.vertcat(x, lam)
    zdot = ca.vertcat(F, G)
    return {
        "lam": lam, "a": a, "z": z, "zdot": zdot, "tracking_rows": ~dep,
        "control": ca.Function("control", [x, lam, p, a], [k], ["x", "lam", "p", "a"], ["u"]),
        "hamiltonian": ca.Function("hamiltonian", [x, u, lam, p, a], [H, Hu],
                                   ["x", "u", "lam", "p", "a"], ["H", "H_u"]),
        "rhs": ca.Function("rhs", [z, p, a], [zdot], ["z", "p", "a"], ["zdot"]),
        "jac": ca.Function("hamiltonian_jacobian", [z, p, a], [ca.jacobian(zdot, z)], ["z", "p", "a"], ["J"]),
        "adjoint": ca.Function("adjoint", [x, u, p, a], [-ca.jacobian(f, x).T, -ca.gradient(L, x),
                                                         ca.jacobian(f, u).T, ca.gradient(L, u)]),
        "rhs_jac": ca.Function("rhs_jac", [z, p, a], [zdot, ca.jacobian(zdot, z)], ["z", "p", "a"],
                               ["zdot", "J"]),
    }


def rk4_step(fns: dict, nz: int, np_: int, sensitivity: bool) -> ca.Function:
    """One classical RK4 step z → z₁ over h (h < 0 integrates backward) with the data p at the
    step's start, middle and end (``fns`` from ``hamiltonian_functions``). With
    ``sensitivity`` also S → S₁ = (∂z₁/∂z) S, the exact derivative of the discrete map: RK4
    applied to the variational equation Ṡ = J(z) S with J at the same stage points (internal
    differentiation; it equals AD of the step and costs less)."""
    z, p0, pm, p1 = ca.SX.sym("z", nz), ca.SX.sym("p0", np_), ca.SX.sym("pm", np_), ca.SX.sym("p1", np_)
    h, a = ca.SX.sym("h"), ca.SX.sym("a")
    S = ca.SX.sym("S", nz, nz)

    def stage(zs, ps):
        return fns["rhs_jac"](zs, ps, a) if sensitivity else (fns["rhs"](zs, ps, a), None)

    k1, J1 = stage(z, p0)
    k2, J2 = stage(z + h / 2 * k1, pm)
    k3, J3 = stage(z + h / 2 * k2, pm)
    k4, J4 = stage(z + h * k3, p1)
    z1 = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    if not sensitivity:
        return ca.Function("rk4", [z, p0, pm, p1, h, a], [z1])
    K1 = ca.mtimes(J1, S)
    K2 = ca.mtimes(J2, S + h / 2 * K1)
    K3 = ca.mtimes(J3, S + h / 2 * K2)
    K4 = ca.mtimes(J4, S + h * K3)
    S1 = S + h / 6 * (K1 + 2 * K2 + 2 * K3 + K4)
    return ca.Function("rk4_s", [ca.vertcat(z, ca.vec(S)), p0, pm, p1, h, a],
                       [ca.vertcat(z1, ca.vec(S1))])


def _grid_multiple(ocp, max_q: int = 2000) -> int | None:
    """The smallest q such that a uniform grid of any multiple of q steps over the horizon has
    the path's breakpoints (start and end of the motion, polyline corners) on nodes; None when
    there is no such q ≤ max_q. The rigid reference q̈_r* has a kink at each breakpoint (the
    cycloid's jerk jumps), and an RK4 step straddling one loses the method's order."""
    T = ocp.t_end - ocp.t_start
    path = getattr(ocp, "path", None)
    if path is None:
        return None
    times = [path.t0, path.tf, *np.atleast_1d(getattr(path, "breaks", []))]
    frac = [(t - ocp.t_start) / T for t in times if ocp.t_start < t < ocp.t_end]
    for q in range(1, max_q + 1):
        if all(abs(f * q - round(f * q)) < 1e-9 * q for f in frac):
            return q
    return None


MAX_LEGS = 200          # the dense Newton matrix is (2·nx·legs)²: 4800² for the paper's arm
MAX_STEPS = 200_000     # RK4 steps over the horizon (each a reference point and a sensitivity step)


class ShootingCostError(SolverError):
    """The problem's time scales would need more legs or steps than shooting can afford."""


class ShootingSolver:
    """Build once, solve many times: ``ShootingSolver(ocp, step=None, legs=None).solve()``.

    - ``step``: the largest RK4 step [s]; default ``h_mu``/|μ|max (see the module docstring).
    - ``legs``: number of shooting legs, ≥ 2; 2 is the paper's midpoint matching. Default: the
      fewest (even) legs with exp(ρ·T/legs) ≤ ``max_leg_growth``.
    - ``h_mu``: the safe value of h·|μ|max for the automatic step (RK4 is stable to ≈ 2.8 on
      both axes; 0.5 keeps its phase error on the stiffest mode small: on the paper case
      the cost is then within 2e-7 of the converged optimum).
    - ``max_leg_growth``: the largest allowed linear growth factor exp(ρ·T/legs) of one leg
      for the automatic number of legs. The default 100 is chosen by measurement, not by
      precision: far from the solution (zero costate) the legs grow much faster than the
      linearisation says, and on the paper case 6 legs (e^4.6) is the fewest that converge
      from λ = 0; 100 gives 8.
    - ``threads``: CasADi threads for the mapped legs.
    """

    AUTO_START = 1e-4          # first weight factor of the automatic continuation ladder

    def __init__(self, ocp: ArmOCP, step: float | None = None, legs: int | None = None, *,
                 h_mu: float = 0.5, max_leg_growth: float = 100.0, threads: int = 1):
        t0 = time.perf_counter()
        if step is not None and not step > 0:
            raise ValueError(f"step must be positive, got {step}")
        if legs is not None and (int(legs) != legs or legs < 2):
            raise ValueError(f"legs must be an integer >= 2, got {legs}")
        if not h_mu > 0:
            raise ValueError(f"h_mu must be positive, got {h_mu}")
        if not max_leg_growth > 1:
            raise ValueError(f"max_leg_growth must exceed 1, got {max_leg_growth}")
        if int(threads) != threads or threads < 1:
            raise ValueError(f"threads must be a positive integer, got {threads}")
        self.ocp = ocp
        nx = ocp.nx
        self.nz = nz = 2 * nx
        self.fns = fns = hamiltonian_functions(ocp)
        T = ocp.t_end - ocp.t_start
        # the Hamiltonian system's eigenvalues along the reference (x = 0, λ = 0)
        ts = np.linspace(ocp.t_start, ocp.t_end, 41)
        J = fns["jac"].map(ts.size)(np.zeros((nz, ts.size)), ocp.reference(ts).T, 1.0).full()
        mu = np.array([np.linalg.eigvals(J[:, i * nz:(i + 1) * nz]) for i in range(ts.size)])
        self.mu_max = float(np.abs(mu).max())                 # largest eigenvalue modulus [1/s]
        self.growth_rate = float(np.abs(mu.real).max())       # ρ, the fastest growth [1/s]
        if legs is None:
            need = self.growth_rate * T / np.log(max_leg_growth)   # inf or nan: rates not finite
            legs = max(2, int(np.ceil(need))) if need <= MAX_LEGS else MAX_LEGS + 1
            legs += legs % 2
        self.legs = K = int(legs)
        h_max = h_mu / self.mu_max if step is None else float(step)
        with np.errstate(all="ignore"):
            per_leg = T / (K * h_max) - 1e-9

        def too_costly(steps) -> ShootingCostError:
            return ShootingCostError(
                f"the Hamiltonian's rates (growth {self.growth_rate:.3g}/s, largest {self.mu_max:.3g}/s) need "
                f"{K} legs and {steps:.6g} RK4 steps (limits {MAX_LEGS} and {MAX_STEPS}): too costly for "
                "shooting; use the direct method or lighter weights")

        if K > MAX_LEGS or not K * per_leg <= MAX_STEPS:     # refused before any grid is built
            raise too_costly(K * per_leg)
        n0 = max(1, int(np.ceil(per_leg)))
        q = _grid_multiple(ocp)                      # total steps that put breakpoints on nodes
        fits = [n for n in range(n0, 2 * n0 + 2) if (K * n) % 2 == 0 and q and (K * n) % q == 0]
        self.grid_aligned = bool(fits)
        n = fits[0] if fits else n0 + (K * n0) % 2   # an even total for Simpson's rule
        if K * n > MAX_STEPS:
            raise too_costly(K * n)
        self.n_steps = n                                       # RK4 steps per leg
        self.h = h = T / (K * n)
        self.m = m = K // 2                                    # the match node t_m
        self.t_nodes = ocp.t_start + (T / K) * np.arange(K + 1)
        self.t = ocp.t_start + h * np.arange(K * n + 1)
        P = ocp.reference(ocp.t_start + 0.5 * h * np.arange(2 * K * n + 1))  # one call, half steps
        self.p_grid, self._p_half = P[::2], P
        # each leg's data, step by step in its own direction
        P0, Pm, P1, hs = [], [], [], []
        for j in range(K):
            g = j * n + np.arange(n)
            if j >= m:
                g = g[::-1]
            fwd = j < m
            P0.append(P[2 * g + (0 if fwd else 2)])
            Pm.append(P[2 * g + 1])
            P1.append(P[2 * g + (2 if fwd else 0)])
            hs.append(np.full(n, h if fwd else -h))
        self._P0, self._Pm, self._P1 = (np.concatenate(a).T for a in (P0, Pm, P1))
        self._hs = np.concatenate(hs)[None, :]
        mapping = ("thread", int(threads)) if threads > 1 else ()
        self._legs_plain = self._leg_function(False).map(K, *mapping)   # all legs in one call
        self._legs_sens = self._leg_function(True).map(K, *mapping)
        self._control = fns["control"].map(self.t.size)
        self._adjoint = fns["adjoint"]
        self.verbose = False
        self.build_time_s = time.perf_counter() - t0

    # -- legs ----------------------------------------------------------------------------------
    def _leg_function(self, sensitivity: bool) -> ca.Function:
        nz, n, npar = self.nz, self.n_steps, self.ocp.np
        step = rk4_step(self.fns, nz, npar, sensitivity)
        acc = step.mapaccum("acc", n)
        z0 = ca.MX.sym("z0", nz)
        P0, Pm, P1 = (ca.MX.sym(s, npar, n) for s in ("P0", "Pm", "P1"))
        hs, a = ca.MX.sym("hs", 1, n), ca.MX.sym("a")
        arow = ca.repmat(a, 1, n)
        if not sensitivity:
            Z = acc(z0, P0, Pm, P1, hs, arow)
            return ca.Function("leg", [z0, P0, Pm, P1, hs, a], [Z])
        Y = acc(ca.vertcat(z0, ca.vec(ca.DM.eye(nz))), P0, Pm, P1, hs, arow)
        S = ca.reshape(Y[nz:, n - 1], nz, nz)
        return ca.Function("leg_s", [z0, P0, Pm, P1, hs, a], [Y[:nz, :], S])

    def _starts(self, w):
        """Node values Z (K+1, nz) from the unknowns w: λ(t0⁻), the interior nodes but t_m, λ(tf⁺)."""
        K, m, nx, nz = self.legs, self.m, self.ocp.nx, self.nz
        Z = np.zeros((K + 1, nz))
        Z[0, :nx], Z[0, nx:] = self.ocp.x_start, w[:nx]
        Z[K, :nx], Z[K, nx:] = self.ocp.x_end, w[-nx:]
        inner = [j for j in range(1, K) if j != m]
        if inner:
            Z[inner] = w[nx:-nx].reshape(len(inner), nz)
        return Z

    def _leg_starts(self, Z):
        return np.stack([Z[j] if j < self.m else Z[j + 1] for j in range(self.legs)], axis=1)

    def _integrate(self, w, a, sensitivity):
        Z = self._starts(w)
        args = (self._leg_starts(Z), self._P0, self._Pm, self._P1, self._hs, a)
        if sensitivity:
            traj, S = (o.full() for o in self._legs_sens(*args))
            S = S.reshape(self.nz, self.legs, self.nz).transpose(1, 0, 2)      # (K, nz, nz)
        else:
            traj, S = self._legs_plain(*args).full(), None
        traj = traj.reshape(self.nz, self.legs, self.n_steps).transpose(1, 2, 0)  # (K, n, nz)
        return Z, traj, S

    def _defects(self, Z, traj):
        """Matching conditions: each leg's end equals the next node's value; at t_m the forward
        and backward legs' ends agree (the paper's midpoint matching). (K−1, nz)."""
        K, m = self.legs, self.m
        end = traj[:, -1, :]
        rows = [end[j] - Z[j + 1] for j in range(m - 1)]
        rows.append(end[m - 1] - end[m])
        rows += [end[j] - Z[j] for j in range(m + 1, K)]
        return np.array(rows)

    def _jacobian(self, S):
        """∂D/∂w from the legs' sensitivities S_j = ∂(end of leg j)/∂(start of leg j)."""
        K, m, nx, nz = self.legs, self.m, self.ocp.nx, self.nz
        inner = [j for j in range(1, K) if j != m]
        col = {j: nx + i * nz for i, j in enumerate(inner)}      # column of node j's block in w
        nw = nz * (K - 1)
        Jw = np.zeros((nz * (K - 1), nw))

        def start_block(j, row, sign):
            node = j if j < m else j + 1
            if node == 0:
                Jw[row, :nx] += sign * S[j][:, nx:]
            elif node == K:
                Jw[row, nw - nx:] += sign * S[j][:, nx:]
            else:
                Jw[row, col[node]:col[node] + nz] += sign * S[j]

        r = 0
        for j in range(m - 1):
            rows = slice(r, r + nz)
            start_block(j, rows, 1.0)
            Jw[rows, col[j + 1]:col[j + 1] + nz] -= np.eye(nz)
            r += nz
        rows = slice(r, r + nz)
        start_block(m - 1, rows, 1.0)
        start_block(m, rows, -1.0)
        r += nz
        for j in range(m + 1, K):
            rows = slice(r, r + nz)
            start_block(j, rows, 1.0)
            Jw[rows, col[j]:col[j] + nz] -= np.eye(nz)
            r += nz
        return Jw

    def _trajectory(self, Z, traj):
        """z on the whole RK4 grid (K·n+1, nz): forward legs from their left node, backward legs
        from their right node; at t_m the forward leg's end."""
        K, n, m = self.legs, self.n_steps, self.m
        out = np.empty((K * n + 1, self.nz))
        for j in range(K):
            if j < m:
                out[j * n] = Z[j]
                out[j * n + 1:(j + 1) * n + 1] = traj[j]
            else:
                out[(j + 1) * n] = Z[j + 1]
                out[j * n:(j + 1) * n] = traj[j][::-1]
        out[m * n] = traj[m - 1][-1]
        return out

    @staticmethod
    def _scale(zt):
        """Per component the largest |z_i| over the trajectory, floored at 1e-8 of the largest in
        its group (states, costates): the yardstick of the matching defects."""
        s = np.abs(zt).max(axis=0)
        half = s.size // 2
        for g in (slice(0, half), slice(half, None)):
            s[g] = np.maximum(s[g], 1e-8 * max(s[g].max(), 1e-300))
        return np.where(np.isfinite(s) & (s > 0), s, 1.0)

    # -- Newton ----------------------------------------------------------------------------------
    def _overflow(self, traj) -> str:
        """Which leg overflowed first, and where."""
        K, m, h = self.legs, self.m, self.h
        first = []
        for j in range(K):
            bad = np.where(~np.all(np.isfinite(traj[j]), axis=1))[0]
            if bad.size:
                if j < m:
                    first.append((bad[0] + 1, f"the forward leg from t = {self.t_nodes[j]:.4g} s "
                                  f"overflowed at t = {self.t_nodes[j] + (bad[0] + 1) * h:.4g} s"))
                else:
                    first.append((bad[0] + 1, f"the backward leg from t = {self.t_nodes[j + 1]:.4g} s "
                                  f"overflowed at t = {self.t_nodes[j + 1] - (bad[0] + 1) * h:.4g} s"))
        return "diverged: " + min(first)[1] if first else "diverged: the sensitivities overflowed"

    def _newton(self, w, a, tol, max_iter, log):
        """Damped Newton on the matching conditions at weight factor a. Returns the unknowns, the
        status, the iterations, the residual, the legs' amplification and the trajectory."""
        status, residual, it = "iteration limit", np.inf, 0
        amplification, zt, cond, history = None, None, None, []
        for it in range(max_iter + 1):
            with np.errstate(all="ignore"):
                Z, traj, S = self._integrate(w, a, True)
            if not (np.all(np.isfinite(traj)) and np.all(np.isfinite(S))):
                status = self._overflow(traj)
                zt = self._trajectory(Z, traj)
                break
            amplification = float(max(np.abs(np.linalg.eigvals(Sj)).max() for Sj in S))
            zt = self._trajectory(Z, traj)
            scale = self._scale(zt)
            Ds = (self._defects(Z, traj) / scale).ravel()
            residual = float(np.abs(Ds).max())
            history.append(residual)
            if log is not None:
                log(f"  a = {a:.3g}  iteration {it:2d}  defect {residual:.3e}  "
                    f"leg amplification {amplification:.3e}")
            if residual <= tol:
                status = "converged"
                break
            if it == max_iter:
                break
            if it >= 6 and residual > 0.5 * history[-7]:
                status = "stalled: the matching defect fell by less than half in 6 Newton iterations"
                break
            Jw = self._jacobian(S) / np.tile(scale, self.legs - 1)[:, None]
            cs = np.abs(Jw).max(axis=0)
            cs[cs == 0] = 1.0
            with np.errstate(all="ignore"):
                A = Jw / cs
                try:                   # one LU for the step and the (1-norm) condition estimate
                    lu, piv = scipy.linalg.lu_factor(A, check_finite=True)
                    rcond, _ = scipy.linalg.lapack.dgecon(lu, np.abs(A).sum(axis=0).max(), norm="1")
                    cond = 1.0 / rcond if rcond > 0 else np.inf
                    dw = -scipy.linalg.lu_solve((lu, piv), Ds) / cs
                except (np.linalg.LinAlgError, ValueError):
                    cond, dw = np.inf, np.full_like(w, np.nan)
            if not np.all(np.isfinite(dw)):
                status = "stalled: the Newton matrix is singular"
                break
            merit0 = 0.5 * Ds @ Ds
            alpha = 1.0
            while alpha >= 1e-4:
                with np.errstate(all="ignore"):
                    Z1, traj1, _ = self._integrate(w + alpha * dw, a, False)
                    D1 = (self._defects(Z1, traj1) / scale).ravel()
                    merit1 = 0.5 * D1 @ D1
                if np.isfinite(merit1) and merit1 <= (1 - 2e-4 * alpha) * merit0:
                    break
                alpha *= 0.5
            if alpha < 1e-4:
                status = "stalled: the line search found no decrease of the matching defect"
                break
            w = w + alpha * dw
        return w, status, it, residual, amplification, zt, cond

    def estimate_costates(self, t, x, u, a: float = 1.0) -> np.ndarray:
        """Costates λ on the RK4 grid ``self.t`` (n_t, nx) that fit a given state–control
        trajectory (t, x, u), e.g. the direct method's solution.

        Along a given x(t), u(t) the costate equation (3.17) is linear, λ̇ = −f_xᵀλ − L_x, and
        stable to integrate backward (its rates are the open-loop arm's, oscillatory, not the
        Hamiltonian's ±ρ). So λ(t) = Ψ(t) λ(tf⁺) + λ_p(t) by RK4 from tf⁺ on the solver's grid
        (x, u cubic-spline interpolated at the half steps), and λ(tf⁺) follows from the
        stationarity ∂H/∂u = L_u + f_uᵀλ = 0 at every grid node, in linear least squares."""
        from scipy.interpolate import CubicSpline
        nx, nu = self.ocp.nx, self.ocp.nu
        t = np.asarray(t, float)
        th = self.ocp.t_start + 0.5 * self.h * np.arange(2 * self.t.size - 1)
        xs = CubicSpline(t, np.asarray(x, float), axis=0)(th)
        us = CubicSpline(t, np.asarray(u, float), axis=0)(th)
        n = th.size
        A, b, FuT, Lu = (o.full() for o in self._adjoint.map(n)(xs.T, us.T, self._p_half.T, a))
        A = A.reshape(nx, n, nx).transpose(1, 0, 2)                        # −f_xᵀ
        b, Lu = b.T, Lu.T                                                  # −L_x, L_u
        FuT = FuT.reshape(nu, n, nx).transpose(1, 0, 2)                    # f_uᵀ
        N, h = self.t.size - 1, -self.h
        Y = np.zeros((N + 1, nx, nx + 1))                                  # [Ψ | λ_p]
        Y[N, :, :nx] = np.eye(nx)
        src = np.zeros((n, nx, nx + 1))
        src[:, :, nx] = b

        def rhs(i, y):
            return A[i] @ y + src[i]

        for k in range(N, 0, -1):
            y = Y[k]
            k1 = rhs(2 * k, y)
            k2 = rhs(2 * k - 1, y + h / 2 * k1)
            k3 = rhs(2 * k - 1, y + h / 2 * k2)
            k4 = rhs(2 * k - 2, y + h * k3)
            Y[k - 1] = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        Fu = FuT[::2]
        M = np.einsum("kij,kjl->kil", Fu, Y[:, :, :nx]).reshape(-1, nx)
        rhs_ls = -(np.einsum("kij,kj->ki", Fu, Y[:, :, nx]) + Lu[::2]).ravel()
        lam_f = np.linalg.lstsq(M, rhs_ls, rcond=None)[0]
        return Y[:, :, :nx] @ lam_f + Y[:, :, nx]

    def _unknowns_from(self, guess) -> np.ndarray:
        """w from an earlier solution at the nodes: its states, and its costates
        (``info["lambda"]``) or, if it has none, ``estimate_costates`` of its (x, u)."""
        nx, K, m = self.ocp.nx, self.legs, self.m
        if guess is None:
            return np.zeros(self.nz * (K - 1))
        t = np.asarray(guess.t, float)
        x = np.asarray(guess.x, float)
        if "lambda" in guess.info:
            lam = np.asarray(guess.info["lambda"], float)
        else:
            lam, t_lam = self.estimate_costates(t, x, guess.u), self.t
            lam = np.array([np.interp(t, t_lam, lam[:, i]) for i in range(nx)]).T
        z = np.hstack([x, lam])
        Zn = np.array([[np.interp(tn, t, z[:, i]) for i in range(self.nz)] for tn in self.t_nodes])
        inner = [j for j in range(1, K) if j != m]
        return np.concatenate([Zn[0, nx:], Zn[inner].ravel(), Zn[K, nx:]])

    @staticmethod
    def _predict(done, a):
        """Start of the next continuation step: the secant through the last two solutions,
        linear in log a (the last solution alone after the first step)."""
        if len(done) < 2:
            return done[-1][1]
        (a0, w0), (a1, w1) = done[-2], done[-1]
        return w1 + (w1 - w0) * np.log(a / a1) / np.log(a1 / a0)

    def solve(self, guess: OCPSolution | None = None, continuation=None, tol: float = 1e-9,
              max_iter: int = 30, verbose: bool | None = None) -> OCPSolution:
        """Damped Newton's method on the matching conditions.

        - ``guess``: an earlier solution (any method) whose x (and, if ``info["lambda"]`` is
          there, λ) start the unknowns at the nodes; default x = 0 (the rigid-IK motion) and
          λ = 0 (the zero costate).
        - ``continuation``: None or False (solve the problem as posed); increasing factors
          a ∈ (0, 1] ending with 1 on the tracking weights A_p, A_v of (3.6), each problem
          started from the previous one's solution (a secant predictor in log a from the
          second step on); or ``"auto"`` (or True): the problem as posed first and, if Newton
          fails there, the ladder from a = ``AUTO_START`` = 1e-4 up by ×10 while Newton
          converges, the factor's step square-rooted after each failure (given up below ×1.05).
        - ``tol``: converged when every matching defect, divided by the largest magnitude of its
          component over the trajectory, is ≤ tol (that ratio is the ``residual`` reported).
        - ``max_iter``: Newton iterations per continuation step. Newton also stops when the
          defect falls by less than half in 6 iterations (stalled).
        """
        t0 = time.perf_counter()
        if not tol > 0 or int(max_iter) != max_iter or max_iter < 0:
            raise ValueError("tol must be positive and max_iter a non-negative integer")
        if continuation is True or continuation is False:
            continuation = "auto" if continuation else None
        auto = isinstance(continuation, str)
        if auto and continuation != "auto":
            raise ValueError(f"continuation must be None, a bool, a sequence of factors or 'auto', "
                             f"got {continuation!r}")
        steps = [1.0] if continuation is None or auto else [float(a) for a in np.atleast_1d(continuation)]
        if not auto and (not steps or steps[-1] != 1.0 or any(not 0 < a <= 1 for a in steps)
                         or any(b <= a for a, b in zip(steps, steps[1:]))):
            raise ValueError(f"continuation: increasing factors in (0, 1] ending with 1, got {steps}")
        # iterations go to the "flexmotion.arm.shooting" logger (DEBUG), or at INFO when verbose
        level = logging.INFO if (self.verbose if verbose is None else verbose) else logging.DEBUG
        log = (lambda message: _log.log(level, message)) if _log.isEnabledFor(level) else None
        w0 = w = self._unknowns_from(guess)
        history, total, ratio, done = [], 0, 10.0, []          # done: converged (a, w), in order
        a = steps[0]
        ladder = False                                         # "auto": on the weight ladder yet?
        while True:
            w, status, it, residual, amp, zt, cond = self._newton(w, a, tol, max_iter, log)
            total += it
            history.append({"factor": float(a), "iterations": it, "residual": residual, "status": status})
            if auto and not ladder and status != "converged":
                ladder, a, w = True, self.AUTO_START, w0       # as posed failed: climb from a small a
                continue
            if status == "converged":
                if a == 1.0:
                    break
                done.append((a, w))
                if ladder:
                    ratio = min(ratio ** 1.5, 10.0)
                    a = min(1.0, a * ratio)
                else:
                    a = steps[sum(h["status"] == "converged" for h in history)]
                w = self._predict(done, a)
                continue
            if ladder and done and ratio > 1.05:
                ratio = np.sqrt(ratio)
                a = min(1.0, done[-1][0] * ratio)
                w = self._predict(done, a)
                continue
            if a != 1.0:
                status = f"{status} (continuation step a = {a:.3g})"
            break
        solve_s = time.perf_counter() - t0
        return self._solution(w, a, zt, status, total, residual, amp, cond, history, solve_s)

    def _solution(self, w, a, zt, status, iterations, residual, amplification, cond, history,
                  solve_s) -> OCPSolution:
        """The result on the RK4 grid: the last iterate's trajectory (of the problem with weight
        factor ``a``; a = 1 unless a continuation step failed), u = k(x, λ, p), J of (3.6)."""
        nx = self.ocp.nx
        x, lam = zt[:, :nx], zt[:, nx:]
        h_mu_solution = None
        if np.all(np.isfinite(zt)):
            u = self._control(x.T, lam.T, self.p_grid.T, a).full().T
            cost = cost_of(self.ocp, self.t, x, u, p=self.p_grid)
            k = np.linspace(0, self.t.size - 1, 41).round().astype(int)   # |μ|max on the solution
            J = self.fns["jac"].map(k.size)(zt[k].T, self.p_grid[k].T, a).full()
            nz = self.nz
            h_mu_solution = float(self.h * max(np.abs(np.linalg.eigvals(J[:, i * nz:(i + 1) * nz])).max()
                                               for i in range(k.size)))
        else:
            u, cost = np.full((self.t.size, self.ocp.nu), np.nan), float("nan")
        info = {"lambda": lam, "legs": self.legs, "step_s": self.h, "steps_per_leg": self.n_steps,
                "grid_aligned": self.grid_aligned, "t_nodes": self.t_nodes,
                "t_match": float(self.t_nodes[self.m]), "mu_max": self.mu_max, "h_mu": self.h * self.mu_max,
                "h_mu_solution": h_mu_solution,
                "growth_rate": self.growth_rate, "leg_amplification": amplification,
                "newton_condition": cond, "weight_factor": a, "continuation": history,
                "unknowns": w}
        return OCPSolution("shooting", status, status == "converged", iterations, float(cost),
                           float(residual),
                           "max over matching conditions of |defect| / (largest |value| of that "
                           "component of (x, λ) over the trajectory)",
                           self.t, x, u, solve_time_s=solve_s, build_time_s=self.build_time_s,
                           info=info)
