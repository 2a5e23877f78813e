"""The ``direct`` method: Hermite–Simpson collocation solved by a Gauss–Newton SQP.

Transcription. The horizon is cut into K intervals h_k, even within each piece between the
path's breaks (``grid``). The states X_k and the
controls U_k (u = Δq̈_r, continuous and linear between nodes) at the K+1 nodes are the unknowns.
On each interval the state is the cubic through (X_k, f_k) and (X_k+1, f_k+1) (f = ẋ of
(3.9)); its midpoint value x_m = (X_k + X_k+1)/2 + h/8 (f_k − f_k+1) must satisfy the
Hermite–Simpson defect X_k+1 − X_k − h/6 (f_k + 4 f_m + f_k+1) = 0 (Betts, "Practical methods
for optimal control", 2nd ed., Sec. 4.6.6: compressed form), a fourth-order, A-stable
discretisation. X_0 and X_K are fixed by (3.18). The cost (3.6) is integrated by Simpson's rule
on the same nodes and midpoints, so it is a sum of squares ½|R(z)|².

Solver. Gauss–Newton SQP: each iteration solves the equality-constrained least-squares QP
(Hessian JᵀJ, exact Jacobians from CasADi) through its KKT system. Ordered by time (X_k, U_k
and the multipliers of interval k together) the system is banded, bandwidth ≈ 1.5 (2n_x + n_u),
and LAPACK's band LU solves it in O(K), the work of a Riccati recursion. A backtracking line search on an ℓ1 merit function follows. It stops when the constraint
violation and the KKT stationarity of the exact problem are below tolerance, so the point is a
first-order solution of the NLP itself whatever the Hessian approximation.

Per iteration the work is two mapped CasADi calls (nodes, midpoints) of one small function:
f, L's residual and their Jacobians at a point. ``compiled=True`` generates it as C, compiled
once per model and cached on disk (``codegen``).
"""

from __future__ import annotations

import time
import warnings

import casadi as ca
import numpy as np
import scipy.sparse as sp
from scipy.linalg import lapack

from .ocp import ArmOCP, OCPSolution


def grid(t_start: float, t_end: float, step: float, breaks=()) -> np.ndarray:
    """Nodes from t_start to t_end with every break (the start and end of the motion, a
    polyline's corners: where the path's jerk jumps) a node, each piece divided evenly into
    intervals of at most ``step`` [s]. A jump inside an interval would cost the collocation
    its fourth order: with the motion's start inside an interval the open-loop tip error of
    examples/arm_precise.toml grew from 1.7 to 7.7 µm."""
    cuts = np.unique(np.concatenate([[t_start, t_end], [b for b in breaks if t_start < b < t_end]]))
    pieces = [np.linspace(a, b, max(1, int(np.ceil((b - a) / step - 1e-9))) + 1)[:-1]
              for a, b in zip(cuts[:-1], cuts[1:])]
    return np.append(np.concatenate(pieces), t_end)


def point_function(ocp: ArmOCP) -> ca.Function:
    """(x, u, p) → f, ∂f/∂x, ∂f/∂u, r, ∂r/∂x, ∂r/∂u at one instant (½|r|² = L of (3.7))."""
    s = ocp.sym
    x, u, p, f, r = s["x"], s["u"], s["p"], s["xdot"], s["residual"]
    outs = [f, ca.jacobian(f, x), ca.jacobian(f, u), r, ca.jacobian(r, x), ca.jacobian(r, u)]
    return ca.Function("point", [x, u, p], [ca.densify(o) for o in outs])


def _interpreted(fn: ca.Function):
    """Call ``fn`` in CasADi's virtual machine, outputs laid out as NativeFunction's: (c, r)."""
    def call(*inputs):
        return [o.full().T for o in fn(*[np.asarray(a).T for a in inputs])]
    return call


class DirectSolver:
    """Build once, solve many times: ``DirectSolver(ocp, step).solve()``.

    ``step``: the largest interval length [s]; see ``grid`` for the nodes."""

    def __init__(self, ocp: ArmOCP, step: float = 5e-3, compiled: bool = False):
        t0 = time.perf_counter()
        self.ocp = ocp
        self.t = grid(ocp.t_start, ocp.t_end, step, getattr(ocp.path, "breaks", ()))
        self.K = K = len(self.t) - 1
        self.h = np.diff(self.t)                                 # (K,) interval lengths [s]
        half = np.empty(2 * K + 1)
        half[::2], half[1::2] = self.t, self.t[:-1] + self.h / 2
        p = ocp.reference(half)
        self.p_nodes, self.p_mid = p[::2], p[1::2]
        fn = point_function(ocp)
        s = ocp.sym
        value = ca.Function("value", [s["x"], s["u"], s["p"]], [ca.densify(s["xdot"]), ca.densify(s["residual"])])
        maps = [fn.map(K + 1), fn.map(K), value.map(K + 1), value.map(K)]
        self.reused_build, self.compiled = False, False
        calls = [_interpreted(m) for m in maps]
        if compiled:
            from .codegen import compiled_functions
            try:
                calls, self.reused_build = compiled_functions(maps)
                self.compiled = True
            except RuntimeError as exc:           # no compiler: the same functions, interpreted
                warnings.warn(f"direct: running uncompiled ({exc})", RuntimeWarning, stacklevel=2)
        self._node, self._mid, self._value_node, self._value_mid = calls
        nx, nu = ocp.nx, ocp.nu
        self.nb = nb = nx + nu                 # z = [X_0, U_0, X_1, U_1, ..., X_K, U_K]
        self.nz, self.nc = nb * (K + 1), nx * (K + 2)
        self._kkt_pattern()
        wn = np.zeros(K + 1)                                            # Simpson: h/6 (L_k + 4L_m + L_k+1)
        wn[:-1] += self.h / 6
        wn[1:] += self.h / 6
        self._wn, self._wm = np.sqrt(wn), np.sqrt(2 * self.h / 3)[:, None]
        self._hk = self.h[:, None]                                      # for (K, nx) arrays
        self._hkk = self.h[:, None, None]                               # for (K, nx, ·) arrays
        self.verbose = False
        self.build_time_s = time.perf_counter() - t0

    # -- the KKT system's pattern --------------------------------------------------------------
    def _kkt_pattern(self) -> None:
        """Row and column of every value the linearisation produces, in the KKT matrix
        [[H, Cᵀ], [C, 0]], and the map that sums them straight into its CSC data. Unknowns and
        multipliers are interleaved in time (X_k, U_k, ν_k, ...), which keeps the matrix banded."""
        K, nx, nb = self.K, self.ocp.nx, self.nb
        k = np.arange(K)[:, None]
        pair = k * nb + np.arange(2 * nb)[None, :]                     # (K, 2nb): [X_k U_k X_k+1 U_k+1]
        single = np.arange(K + 1)[:, None] * nb + np.arange(nb)[None, :]
        rows_c = np.concatenate([np.arange(nx), np.repeat(nx * (1 + k) + np.arange(nx), 2 * nb, axis=1).ravel(),
                                 nx * (K + 1) + np.arange(nx)])
        cols_c = np.concatenate([np.arange(nx), np.repeat(pair[:, None, :], nx, axis=1).ravel(),
                                 K * nb + np.arange(nx)])
        rows = np.concatenate([np.repeat(single, nb, axis=1).ravel(), np.repeat(pair, 2 * nb, axis=1).ravel()])
        cols = np.concatenate([np.tile(single, (1, nb)).ravel(), np.tile(pair, (1, 2 * nb)).ravel()])
        n_h = rows.size
        # position of each unknown / multiplier in the interleaved order
        place = np.empty(self.nz + self.nc, dtype=np.int64)
        order = [self.nz + np.arange(nx)]
        for j in range(K + 1):
            order.append(j * nb + np.arange(nb))
            order.append(self.nz + nx * (j + 1) + np.arange(nx))
        place[np.concatenate(order)] = np.arange(self.nz + self.nc)
        r = place[np.concatenate([rows, self.nz + rows_c, cols_c])]
        c = place[np.concatenate([cols, cols_c, self.nz + rows_c])]
        n = self.nz + self.nc
        key = c.astype(np.int64) * n + r
        uniq, self._kkt_slot = np.unique(key, return_inverse=True)
        self._kkt_indices = (uniq % n).astype(np.int32)
        self._kkt_indptr = np.searchsorted(uniq // n, np.arange(n + 1)).astype(np.int32)
        self._kkt_nh, self._kkt_place, self._kkt_n = n_h, place, n
        # LAPACK band storage (dgbtrf): A[i, j] at ab[kl + ku + i − j, j], Fortran order
        rows_u = self._kkt_indices
        cols_u = self._kkt_cols = np.repeat(np.arange(n), np.diff(self._kkt_indptr))
        self._kl = self._ku = int(np.abs(rows_u - cols_u).max())
        self._ldab = 2 * self._kl + self._ku + 1
        self._band_slot = (self._kl + self._ku + rows_u - cols_u) + cols_u * self._ldab

    def _kkt(self, Hvals, Cvals) -> sp.csc_matrix:
        """The KKT matrix from the Hessian and constraint-Jacobian values (CSC)."""
        data = np.bincount(self._kkt_slot, weights=np.concatenate([Hvals, Cvals, Cvals]),
                           minlength=self._kkt_indices.size)
        return sp.csc_matrix((data, self._kkt_indices, self._kkt_indptr), shape=(self._kkt_n,) * 2)

    def _factorise(self, A: sp.csc_matrix):
        """LU of S A S in LAPACK band storage, S the symmetric equilibration (rows and columns
        to a unit largest entry, about: stiff links put ω²h ~ 1e6 next to 1 in the defects)."""
        big = np.maximum(np.maximum.reduceat(np.abs(A.data), self._kkt_indptr[:-1]), 1e-300)  # symmetric
        scale = 1 / np.sqrt(big)
        ab = np.zeros((self._ldab, self._kkt_n), order="F")
        ab.ravel(order="K")[self._band_slot] = A.data * scale[self._kkt_indices] * scale[self._kkt_cols]
        lu, piv, info = lapack.dgbtrf(ab, self._kl, self._ku, overwrite_ab=True)
        return lu, piv, info, scale

    def _band_solve(self, factors, b):
        lu, piv, _, scale = factors
        y, info = lapack.dgbtrs(lu, self._kl, self._ku, b * scale, piv)
        return y * scale

    # -- transcription ------------------------------------------------------------------------
    def _split(self, z):
        Z = z.reshape(self.K + 1, self.nb)
        return Z[:, :self.ocp.nx], Z[:, self.ocp.nx:]

    def _midpoints(self, X, U, F):
        h = self._hk
        return 0.5 * (X[:-1] + X[1:]) + h / 8 * (F[:-1] - F[1:]), 0.5 * (U[:-1] + U[1:])

    def _defects(self, X, U, F, Fm):
        c = X[1:] - X[:-1] - self._hk / 6 * (F[:-1] + 4 * Fm + F[1:])
        return np.concatenate([X[0] - self.ocp.x_start, c.ravel(), X[-1] - self.ocp.x_end])

    def _value(self, z):
        """Cost ½|R|² and constraints c (values only, for the line search)."""
        X, U = self._split(z)
        F, Rn = self._value_node(X, U, self.p_nodes)
        Rn = Rn * self._wn[:, None]
        Xm, Um = self._midpoints(X, U, F)
        Fm, Rm = self._value_mid(Xm, Um, self.p_mid)
        Rm = Rm * self._wm
        return 0.5 * (np.sum(Rn * Rn) + np.sum(Rm * Rm)), self._defects(X, U, F, Fm)

    def _linearise(self, z):
        """Cost, gradient, Gauss–Newton Hessian, constraints and their Jacobian at z."""
        K, nx, nu, h = self.K, self.ocp.nx, self.ocp.nu, self._hkk
        X, U = self._split(z)
        F, A, B, R, Rx, Ru = self._unpack(self._node(X, U, self.p_nodes), K + 1)
        Xm, Um = self._midpoints(X, U, F)
        Fm, Am, Bm, Rm, Rxm, Rum = self._unpack(self._mid(Xm, Um, self.p_mid), K)
        I = np.eye(nx)
        # ∂x_m/∂(X_k, U_k, X_k+1, U_k+1) and ∂u_m/∂(...), (K, nx|nu, 2nb)
        dxm = np.concatenate([I / 2 + h / 8 * A[:-1], h / 8 * B[:-1],
                              I / 2 - h / 8 * A[1:], -h / 8 * B[1:]], axis=2)
        dum = np.zeros((K, nu, 2 * self.nb))
        dum[:, :, nx:nx + nu] = dum[:, :, 2 * nx + nu:] = np.eye(nu) / 2
        dfm = Am @ dxm + Bm @ dum
        node_k = np.concatenate([A[:-1], B[:-1], np.zeros((K, nx, nx + nu))], axis=2)
        node_k1 = np.concatenate([np.zeros((K, nx, nx + nu)), A[1:], B[1:]], axis=2)
        shift = np.zeros((K, nx, 2 * self.nb))
        shift[:, :, :nx], shift[:, :, self.nb:self.nb + nx] = -I, I
        Cd = shift - h / 6 * (node_k + 4 * dfm + node_k1)               # (K, nx, 2nb)
        c = self._defects(X, U, F, Fm)
        # residuals: nodes depend on (X_k, U_k); midpoints on the whole pair
        wn = self._wn[:, None, None]
        Jn = np.concatenate([Rx, Ru], axis=2) * wn                       # (K+1, nr, nb)
        rn = R * self._wn[:, None]
        Jm = (Rxm @ dxm + Rum @ dum) * self._wm[:, :, None]              # (K, nr, 2nb)
        rm = Rm * self._wm
        grad = np.zeros(self.nz)
        grad += np.einsum("krv,kr->kv", Jn, rn).ravel()
        gm = np.einsum("krv,kr->kv", Jm, rm)
        grad[:K * self.nb] += gm[:, :self.nb].ravel()
        grad[self.nb:] += gm[:, self.nb:].ravel()
        Hvals = np.concatenate([np.einsum("kri,krj->kij", Jn, Jn).ravel(),
                                np.einsum("kri,krj->kij", Jm, Jm).ravel()])
        ones = np.ones(nx)
        Cvals = np.concatenate([ones, Cd.ravel(), ones])
        cost = 0.5 * (np.sum(rn * rn) + np.sum(rm * rm))
        return cost, grad, Hvals, c, Cvals

    @staticmethod
    def _unpack(out, n):
        """Mapped outputs (c, r) → values (n, rows) and Jacobians (n, rows, cols)."""
        f, fx, fu, r, rx, ru = out
        nx, nr = f.shape[1], r.shape[1]
        jac = lambda a, rows: a.reshape(n, -1, rows).transpose(0, 2, 1)       # noqa: E731
        return f, jac(fx, nx), jac(fu, nx), r, jac(rx, nr), jac(ru, nr)

    # -- solve ------------------------------------------------------------------------------------
    def solve(self, guess: np.ndarray | None = None, tol: float = 1e-7, max_iter: int = 50) -> OCPSolution:
        """Gauss–Newton SQP from ``guess`` (z; default the rigid-IK trajectory: Δq_r = q_e = 0,
        u = 0). Converged when |c|∞ ≤ tol·(1 + |x(t0⁻)|∞ + |x(tf⁺)|∞) and either the stationarity
        |∇J + Cᵀν|∞ ≤ tol·(1 + max(|∇J|∞, |Cᵀν|∞)) or the last step was below 1e-10·(1 + |z|∞)
        with a full step (the stationarity residual has reached its rounding floor)."""
        t0 = time.perf_counter()
        z = np.zeros(self.nz) if guess is None else np.array(guess, float)
        status, mu, nu_mult = "iteration limit", 0.0, None
        c_tol = tol * (1 + np.abs(self.ocp.x_start).max() + np.abs(self.ocp.x_end).max())
        primal = dual = step = np.inf
        iterations = 0
        for iterations in range(max_iter + 1):
            cost, grad, Hvals, c, Cvals = self._linearise(z)
            KKT = self._kkt(Hvals, Cvals)
            primal = np.abs(c).max()
            if nu_mult is not None:
                # stationarity ∇J + Cᵀν, Cᵀν being the unknowns' rows of KKT·(0, ν)
                full = np.zeros(self._kkt_n)
                full[self._kkt_place[self.nz:]] = nu_mult
                ctnu = (KKT @ full)[self._kkt_place[:self.nz]]
                # relative to the terms that cancel at a solution: rounding leaves eps·|Cᵀν|
                dual = np.abs(grad + ctnu).max() / (1 + max(np.abs(grad).max(), np.abs(ctnu).max()))
            if self.verbose:
                print(f"  {iterations:3d} cost {cost:.12g} |c| {primal:.3e} dual {dual:.3e} step {step:.2e}")
            if primal <= c_tol and (dual <= tol or step <= 1e-10 * (1 + np.abs(z).max())):
                status = "converged"       # stationary, or stalled at rounding level on a feasible point
                break
            if iterations == max_iter:
                break
            rhs = np.empty(self._kkt_n)
            rhs[self._kkt_place] = np.concatenate([-grad, -c])
            factors = self._factorise(KKT)
            if factors[2] != 0:
                status = f"KKT system singular (LAPACK dgbtrf info {factors[2]})"
                break
            sol = self._band_solve(factors, rhs)
            for _ in range(2):                  # iterative refinement: stiff links scale the KKT badly
                res = rhs - KKT @ sol
                if np.abs(res).max() <= 1e-13 * np.abs(rhs).max():
                    break
                sol += self._band_solve(factors, res)
            sol = sol[self._kkt_place]
            dz, nu_mult = sol[:self.nz], sol[self.nz:]
            # backtracking on the l1 merit ½|R|² + μ|c|₁
            mu = max(mu, 1.1 * np.abs(nu_mult).max())
            merit0 = cost + mu * np.abs(c).sum()
            slope = grad @ dz - mu * np.abs(c).sum()
            alpha = 1.0
            while True:
                f1, c1 = self._value(z + alpha * dz)
                merit1 = f1 + mu * np.abs(c1).sum()
                if merit1 <= merit0 + 1e-4 * alpha * slope or merit1 - merit0 <= 1e-13 * max(1.0, merit0):
                    break
                alpha *= 0.5
                if alpha < 1e-6:
                    break
            if alpha < 1e-6:
                status = "line search failed"
                break
            z = z + alpha * dz
            step = np.abs(dz).max() if alpha == 1.0 else np.inf   # a damped step proves nothing
        solve_s = time.perf_counter() - t0
        residual = max(primal * tol / c_tol, dual)
        return self._solution(z, status, iterations, residual, solve_s)

    def _solution(self, z, status, iterations, residual, solve_s) -> OCPSolution:
        X, U = self._split(z)
        cost = self._value(z)[0]
        return OCPSolution("direct", status, status == "converged", iterations, cost, float(residual),
                           "max(scaled constraint violation, scaled KKT stationarity)", self.t, X, U,
                           solve_time_s=solve_s, build_time_s=self.build_time_s,
                           info={"intervals": self.K, "step_s": float(self.h.max()), "compiled": self.compiled,
                                 "reused_build": self.reused_build, "z": z})
