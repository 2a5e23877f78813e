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
and LAPACK's band LU solves it in O(K), the work of a Riccati recursion. A backtracking line search on an ℓ1 merit
function follows. It stops when the constraint
violation and the KKT stationarity of the exact problem are below tolerance, so the point is a
first-order solution of the NLP itself whatever the Hessian approximation.

Evaluation. The state equation's last rows are q̈_e = a = −M_ee⁻¹ b with b = M_er q̈_r + f_e
(3.9). A symbolic solve of M_ee would make f's Jacobians grow like n⁴ (318k instructions for
12 coordinates, against 19k for 6), so no CasADi function here holds one. Per point:

- stage 1 (``_stage_functions``' "value"): M_ee, b and L's residual r, no solve; then a
  batched numeric solve a = −M_ee⁻¹ b (numpy) at all points gives f = (Δq̇_r, q̇_e, u, a);
- stage 2 ("jac"): with g(x, u, a) = M_ee(q) a + b(x, u) = 0 defining a, ∂a/∂(x, u) =
  −M_ee⁻¹ ∂g/∂(x, u) at fixed a; the function gives ∂g/∂x, ∂g/∂u (a an input, no inverse)
  and ∂r/∂x, ∂r/∂u, and the same batched solve finishes ∂f. The other rows of ∂f are the
  constant identities of (3.9).

The NLP is the same as with the symbolic solve (``point_function``); only rounding differs.
A linearisation is three mapped calls (stage 1 at the nodes, then at the midpoints, stage 2
at both), a line-search trial two. ``compiled=True`` generates them as C, compiled once per
model and cached on disk (``codegen``).
"""

from __future__ import annotations

import logging
import time
import warnings

import casadi as ca
import numpy as np
import scipy.sparse as sp
from scipy.linalg import lapack

from .ocp import ArmOCP, OCPSolution

__all__ = ["grid", "point_function", "DirectSolver"]

# Iterations are reported to the "flexmotion.arm.direct" logger at DEBUG level (never printed):
# logging.getLogger("flexmotion.arm.direct").setLevel(logging.DEBUG) with a handler to see them.
_log = logging.getLogger(__name__)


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


def _elastic_terms(ocp: ArmOCP):
    """M_ee(q) and b = M_er q̈_r + f_e(q, q̇) of the elastic equation (2.2) in ``ocp.sym``'s x,
    u, p, built as ``ArmOCP._build`` builds them (there q̈_e = −M_ee⁻¹ b)."""
    s, m = ocp.sym, ocp.model
    N, M = ocp.n_joints, ocp.n_elastic
    x, u, p = s["x"], s["u"], s["p"]
    dqr, qe, dqrd, qed = x[:N], x[N:N + M], x[N + M:2 * N + M], x[2 * N + M:]
    q = ca.vertcat(p[:N] + dqr, qe)
    qd = ca.vertcat(p[N:2 * N] + dqrd, qed)
    qrdd = p[2 * N:3 * N] + u
    Mq = m.mass_matrix(q)
    f = m.bias(q, qd)
    return Mq[N:, N:], ca.mtimes(Mq[N:, :N], qrdd) + f[N:]


def _stage_functions(ocp: ArmOCP) -> tuple[ca.Function, ca.Function]:
    """The two point functions, neither holding a solve:
    value (x, u, p) → M_ee, b, r;  jac (x, u, p, a) → ∂g/∂x, ∂g/∂u, ∂r/∂x, ∂r/∂u with
    g = M_ee(q) a + b (a = q̈_e where g = 0)."""
    s = ocp.sym
    x, u, p, r = s["x"], s["u"], s["p"], s["residual"]
    M_ee, b = _elastic_terms(ocp)
    a = ca.SX.sym("a", ocp.n_elastic)
    g = ca.mtimes(M_ee, a) + b
    value = ca.Function("hs_value", [x, u, p], [ca.densify(o) for o in (M_ee, b, r)])
    outs = [ca.jacobian(g, x), ca.jacobian(g, u), ca.jacobian(r, x), ca.jacobian(r, u)]
    jac = ca.Function("hs_jac", [x, u, p, a], [ca.densify(o) for o in outs])
    return value, jac


def _solve_stack(M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """M⁻¹ b for a stack: M (n, m, m), b (n, m, k)."""
    if M.shape[-1] == 0:
        return np.zeros(b.shape)
    return np.linalg.solve(M, b)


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
        self._sample_reference()
        value, jac = _stage_functions(ocp)
        self._functions = {"value": value, "jac": jac}
        maps = [value.map(K + 1), value.map(K), jac.map(2 * K + 1)]
        self.reused_build, self.compiled = False, False
        calls = [_interpreted(m) for m in maps]
        if compiled:
            from .codegen import compiled_functions
            try:
                calls, self.reused_build = compiled_functions(maps)
                self.compiled = True
            except RuntimeError as exc:           # no compiler: the same functions, interpreted
                warnings.warn(f"direct: running uncompiled ({exc})", RuntimeWarning, stacklevel=2)
        self._value_node, self._value_mid, self._jac = calls
        nx, nu = ocp.nx, ocp.nu
        N, M = ocp.n_joints, ocp.n_elastic
        self._i_rate, self._i_acc = N + M, 2 * N + M             # first rows of u and of a in f
        self.nb = nb = nx + nu                 # z = [X_0, U_0, X_1, U_1, ..., X_K, U_K]
        self.nz, self.nc = nb * (K + 1), nx * (K + 2)
        self._kkt_pattern()
        wn = np.zeros(K + 1)                                            # Simpson: h/6 (L_k + 4L_m + L_k+1)
        wn[:-1] += self.h / 6
        wn[1:] += self.h / 6
        self._wn, self._wm = np.sqrt(wn), np.sqrt(2 * self.h / 3)[:, None]
        self._hk = self.h[:, None]                                      # for (K, nx) arrays
        self._hkk = self.h[:, None, None]                               # for (K, nx, ·) arrays
        self.build_time_s = time.perf_counter() - t0

    def _sample_reference(self) -> None:
        """The time-dependent data p of the problem at the nodes and interval midpoints."""
        half = np.empty(2 * self.K + 1)
        half[::2], half[1::2] = self.t, self.t[:-1] + self.h / 2
        p = self.ocp.reference(half)
        self.p_nodes, self.p_mid = p[::2], p[1::2]
        self._p_points = np.concatenate([self.p_nodes, self.p_mid])     # stage 2: nodes, then midpoints

    def retarget(self, ocp: ArmOCP) -> None:
        """Solve ``ocp`` from now on: the same problem for another desired path
        (``ArmOCP.with_path``), so the built (or compiled) functions serve it unchanged; only the
        reference data and the boundary states (3.18) are new. The path must keep the breaks, so
        the nodes stay where they are."""
        if ocp.sym is not self.ocp.sym:
            raise ValueError("retarget: not the same problem (build a new DirectSolver)")
        if tuple(getattr(ocp.path, "breaks", ())) != tuple(getattr(self.ocp.path, "breaks", ())):
            raise ValueError("retarget: the new path has other breaks, so other nodes")
        self.ocp = ocp
        self._sample_reference()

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

    def _stage1(self, call, X, U, P):
        """Stage 1 at a set of points: f (n, nx), r (n, nr) and the M_ee stack (n, M, M)."""
        M_ee, b, R = call(X, U, P)
        n, m = len(X), self.ocp.n_elastic
        M_ee = M_ee.reshape(n, m, m).transpose(0, 2, 1)         # column-major blocks → (n, M, M)
        a = -_solve_stack(M_ee, b[:, :, None])[:, :, 0]
        return np.concatenate([X[:, self._i_rate:], U, a], axis=1), R, M_ee

    def _value(self, z):
        """Cost ½|R|² and constraints c (values only, for the line search)."""
        X, U = self._split(z)
        F, Rn, _ = self._stage1(self._value_node, X, U, self.p_nodes)
        Rn = Rn * self._wn[:, None]
        Xm, Um = self._midpoints(X, U, F)
        Fm, Rm, _ = self._stage1(self._value_mid, Xm, Um, self.p_mid)
        Rm = Rm * self._wm
        return 0.5 * (np.sum(Rn * Rn) + np.sum(Rm * Rm)), self._defects(X, U, F, Fm)

    def _linearise(self, z):
        """Cost, gradient, Gauss–Newton Hessian, constraints and their Jacobian at z."""
        K, nx, nu, h = self.K, self.ocp.nx, self.ocp.nu, self._hkk
        X, U = self._split(z)
        F, R, Mn = self._stage1(self._value_node, X, U, self.p_nodes)
        Xm, Um = self._midpoints(X, U, F)
        Fm, Rm, Mm = self._stage1(self._value_mid, Xm, Um, self.p_mid)
        A, B, Rx, Ru = self._stage2(np.concatenate([X, Xm]), np.concatenate([U, Um]),
                                    self._p_points,
                                    np.concatenate([F, Fm])[:, self._i_acc:], np.concatenate([Mn, Mm]))
        A, Am, B, Bm = A[:K + 1], A[K + 1:], B[:K + 1], B[K + 1:]
        Rx, Rxm, Ru, Rum = Rx[:K + 1], Rx[K + 1:], Ru[:K + 1], Ru[K + 1:]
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

    def _stage2(self, X, U, P, a, M_ee):
        """Stage 2 at points with q̈_e = a: ∂f/∂x (n, nx, nx), ∂f/∂u (n, nx, nu), ∂r/∂x, ∂r/∂u.
        The rows of q̈_e are −M_ee⁻¹ ∂g/∂(x, u) at fixed a; the others are (3.9)'s identities."""
        nx, nu, n = self.ocp.nx, self.ocp.nu, len(X)
        gx, gu, rx, ru = self._jac(X, U, P, a)
        jac = lambda o, rows, cols: o.reshape(n, cols, rows).transpose(0, 2, 1)      # noqa: E731
        m, nr = a.shape[1], rx.shape[1]
        da = -_solve_stack(M_ee, np.concatenate([jac(gx, m, nx), jac(gu, m, nu)], axis=2))
        A = np.zeros((n, nx, nx))
        B = np.zeros((n, nx, nu))
        i, j = self._i_rate, self._i_acc
        A[:, :i, i:] = np.eye(i)                      # (Δq_r, q_e)˙ = (Δq̇_r, q̇_e)
        B[:, i:j, :] = np.eye(nu)                     # Δq̇_r˙ = u
        A[:, j:, :], B[:, j:, :] = da[:, :, :nx], da[:, :, nx:]
        return A, B, jac(rx, nr, nx), jac(ru, nr, nu)

    # -- solve ------------------------------------------------------------------------------------
    def solve(self, guess: OCPSolution | None = None, tol: float = 1e-7, max_iter: int = 50) -> OCPSolution:
        """Gauss–Newton SQP from ``guess``, an earlier solution (its unknowns ``info["z"]`` when
        it comes from a direct solve on this grid, else its states and controls interpolated to
        the nodes; default the rigid-IK trajectory: Δq_r = q_e = 0, u = 0). Converged when |c|∞ ≤ tol·(1 + |x(t0⁻)|∞ +
        |x(tf⁺)|∞) and either the stationarity
        |∇J + Cᵀν|∞ ≤ tol·(1 + max(|∇J|∞, |Cᵀν|∞)) or the last step was below 1e-10·(1 + |z|∞)
        with a full step (the stationarity residual has reached its rounding floor), or the line
        search finds no decrease on a feasible point where the step's predicted cost change is below
        1e-11 of the cost (likewise)."""
        t0 = time.perf_counter()
        z = self._unknowns_from(guess)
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
            _log.debug("direct: iteration %3d cost %.12g |c| %.3e dual %.3e step %.2e",
                       iterations, cost, primal, dual, step)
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
                # No decrease on a feasible point along a step that would change the cost by less
                # than its rounding level: stationary as far as double precision can tell. A redundant arm (joints
                # beyond the task, weighted by B alone) stalls here,
                # with the KKT stationarity a few 1e-7 and the cost converged to 13 digits.
                at_floor = primal <= c_tol and abs(grad @ dz) <= 1e-11 * max(1.0, cost)
                _log.debug("direct: line search failed: slope %.3e, cost slope %.3e, cost %.6e",
                           slope, grad @ dz, cost)
                status = "converged" if at_floor else "line search failed"
                break
            z = z + alpha * dz
            step = np.abs(dz).max() if alpha == 1.0 else np.inf   # a damped step proves nothing
        solve_s = time.perf_counter() - t0
        residual = max(primal * tol / c_tol, dual)
        return self._solution(z, status, iterations, residual, solve_s)

    def _unknowns_from(self, guess: OCPSolution | None) -> np.ndarray:
        """z of an earlier solution: its own when it has this grid's size, else (x, u) at the nodes."""
        if guess is None:
            return np.zeros(self.nz)
        z = guess.info.get("z")
        if z is not None and np.size(z) == self.nz:
            return np.array(z, float)
        t = np.asarray(guess.t, float)
        xu = np.hstack([np.asarray(guess.x, float), np.asarray(guess.u, float)])
        return np.column_stack([np.interp(self.t, t, xu[:, i]) for i in range(self.nb)]).ravel()

    def _solution(self, z, status, iterations, residual, solve_s) -> OCPSolution:
        X, U = self._split(z)
        cost = self._value(z)[0]
        return OCPSolution("direct", status, status == "converged", iterations, cost, float(residual),
                           "max(scaled constraint violation, scaled KKT stationarity)", self.t, X, U,
                           solve_time_s=solve_s, build_time_s=self.build_time_s,
                           info={"intervals": self.K, "step_s": float(self.h.max()), "compiled": self.compiled,
                                 "reused_build": self.reused_build, "z": z})
