"""A geometrically exact model of the planar flexible arm, independent of the reduced
floating-frame model of :mod:`flexmotion.arm.model`, to verify its torques and simulations.

Formulation (SI units throughout)
---------------------------------
Each link is an inextensible, unshearable planar Kirchhoff rod (the geometrically exact
elastica). Its configuration is its tangent angle along the arc length s ∈ [0, l],

    θ_i(s) = Θ_i + Σ_k ψ_k(s) a_ik,    ψ_k(s) = ∫₀^{s/l} P_{k−1}(2ξ − 1) dξ,

so the curvature θ′ = Σ_k a_ik P_{k−1}(2s/l − 1)/l is a Legendre series (a_ik in rad:
a_i1 is the link's tip slope relative to its hub, the higher a_ik add curvature that
integrates to zero). ψ_k(0) = 0 clamps the rod to its hub: the hub turns with the section at
s = 0. This is the strain-parametrised ("geometric variable strain", Renda, Boyer et al.)
rod reduced to the plane with the two constrained strains (stretch, shear) removed.

Why this basis. The curvature of a link is an analytic function of s (a moment diagram of
smooth inertial, gravity and tip loads), so a polynomial Ritz series in the curvature
converges spectrally; Legendre polynomials make the bending stiffness diagonal,
K_i = diag(EI/(l (2k − 1))), exactly (bending energy ½∫EI θ′² ds, exact for the elastica).
A C⁰/C¹ finite-element basis in θ would converge only algebraically (h² to h⁴).

Kinematics are exact: r_i(s) = p_i + ∫₀ˢ (cos θ, sin θ) dσ, p_1 = 0, p_{i+1} = r_i(l). The
integral is evaluated on P Gauss–Legendre nodes per link: the full Gauss rule (exact to
degree 2P − 1) for the link's end and the spectral integration matrix (the integral of the
degree-(P − 1) interpolant of (cos θ, sin θ) through the nodes) for the nodes themselves,
which are also the quadrature points of the mass integrals. With θ a polynomial whose
variation along a link is small (< 0.1 rad for the paper's arm) the interpolation error
falls like (δθ)^m/m! for the dropped degrees: with P = K + 4 nodes it is at round-off
level for the paper's arm (study below).

Joints follow :mod:`flexmotion.arm.model` exactly: Θ_1 = q_r,1 (from the x axis),
Θ_{i+1} = θ_i(l) + q_r,i+1 (joint i+1 sits on link i's tip, its angle measured from link
i's tip tangent). So θ at every node is a *linear* function θ = C q of the coordinates
q = (q_r, a) with a constant matrix C; joint torque τ_i (acting +τ_i on link i and −τ_i on
link i−1) has the virtual work τ_i δq_r,i: the generalised force is Q = (τ, 0).

Kinetic energy: ½∫ρA|ṙ|² ds + hubs (mass M_h at p_i, rotary inertia J_h turning with
Θ_i) + tip bodies (M_t at r_i(l), J_t turning with θ_i(l)); the rotary inertia of the cross
section is neglected (as in the reduced model; ρI/(ρA l²) ≈ 2e-6 here). Every mass point g
(quadrature points with mass ρA w_g, hubs, tips) has the position r_g = Σ_j A_gj t_j, a
constant weight matrix A over the nodes j of its own and all inboard links, with
t_j = (cos θ_j, sin θ_j). Hence ṙ_g = Σ_j A_gj n_j θ̇_j, n = (−sin θ, cos θ), and with the
constant kernel G = Aᵀ diag(m) A

    M(q) = Cᵀ (G ∘ cos(θ_j − θ_k)) C + R,          R = Σ J_h c_Θᵀc_Θ + J_t c_lᵀc_l,
    f(q, q̇) = Cᵀ [(G ∘ sin(θ_j − θ_k)) ω²] + ∂V/∂q + (0, B ȧ),   ω = C q̇,

where the first term of f is Σ_g m_g J_gᵀ J̇_g q̇ (J̇_g q̇ = −Σ_j A_gj t_j ω_j²). No Hessian
of T is formed; the cost is a few P_tot × P_tot products. Gravity: V = −Σ m g·r =
−Σ_j b_j g·t_j with b = Aᵀm, plus ½aᵀKa.

Neglected: axial stretch (EA ≈ 2.5e7 N for the paper's links; the axial forces of the move,
below about 10 N, stretch a 0.75 m link by < 0.5 µm), shear (EI/(κGA l²) ≈ 1e-5 of the
deflection, ≈ 0.3 µm at 33 mm) and the cross-section's rotary inertia.

Damping: none by default; a Kelvin–Voigt (stiffness-proportional) term B = β K on the
elastic coordinates, β = ``kelvin_voigt`` [s] for every link, or from ``damping_ratio`` ζ:
β_i = 2ζ/ω_1,i with ω_1,i the first clamped–free frequency of link i carrying its own tip
mass and tip inertia (nothing outboard), so ζ is the damping ratio of that mode.

Integration: SUNDIALS CVODES with error control, as :func:`flexmotion.arm.simulation.simulate`:
Adams (functional iteration) for the non-stiff arm, BDF for stiff links or a stiff joint PD
loop. The right-hand side is compiled to C once per structure (links N, shapes K, nodes P):
:func:`structure_equations` holds every number of the arm in a parameter vector p, so the
expression graph, hence the generated source and its cached shared library
(:func:`compiled_rhs`), depends on the structure alone; CVODES calls it through
``ca.external`` with the arm's p. BDF's Newton iteration gets a compiled Jacobian that is
exact in τ and keeps the linear part [[0, I], [−M⁻¹K, −M⁻¹B]] in x (the exact one is 16x the
right-hand side and slower than finite differences; the iteration matrix only steers the
Newton iteration, the error test uses the true right-hand side). Compiled and interpreted
runs agree to ~1e-10 m on the paper's move (the same operations, p folded into constants
in the interpreted one, so the right-hand sides agree to ~1e-14 relative).

Convergence on the paper's move (examples/arm_paper.toml, its rigid-model torques sampled every
2 ms, 2.5 s; CVODES rtol 1e-10, atol 1e-12): largest tip difference over the run against 10
shapes per link:

    shapes per link   2 ... 3      4        5        6        7        8
    tip difference        4.5 µm   3.4 µm   1.7 µm   0.31 µm  0.038 µm 0.016 µm

The difference grows during the rest after the move: it is the phase of the higher arm modes
that the 2 ms torque kinks excite, so the series converges with the modes it holds rather than
spectrally in the static shape. Default: 7 shapes per link (0.04 µm, within the 0.1 µm asked).
Cost (2 cores, default tolerances, the paper's 2.5 s move, CVODES Adams), interpreted: 5 shapes
2.7 s, 6 shapes 3.9 s, 7 shapes (default) 6.6 s; ~110k right-hand sides of ~14k SX instructions
at 7. Compiled (default): ~0.7–1.0 s of CPU open loop, ~1.4 s with the 2 Hz PD loop of
:func:`flexmotion.arm.verify.pd_gains` (BDF, ~86k steps); first build ~9 s for two links,
~30 s for three (gcc -O1), then ~0.2 s to generate, hash and load per process.
The step count is set by the torque kinks and the tolerances, not by stiffness (the highest
linearised frequency is a few hundred Hz), so BDF is slower here (2x at 5 shapes).

The Gauss nodes hardly matter: P = K + 3 and P = 2K + 6 give tips within 1e-11 m (K = 3, 4,
5); the default P = K + 4 keeps one node of margin.
"""

from __future__ import annotations

import functools
import math
import re
import time
import warnings

import casadi as ca
import numpy as np
import scipy.linalg

from ..blas import single_threaded_blas
from ..io.errors import InputError
from ..io.limits import check_grid
from .links import LinkSpec
from .simulation import JointFeedback, SimulationError, SimulationResult, torque_function

__all__ = ["DEFAULT_SHAPES", "STIFF_HZ", "MAX_SHAPES", "structure_equations", "compiled_rhs", "ExactArm"]

DEFAULT_SHAPES = 7          # per link: tip within 0.04 µm of converged on the paper's move (docstring)
# "auto" integrator: Adams below this highest linearised frequency, BDF above. Measured on the
# paper's move with 5 shapes (highest mode 321 Hz): Adams 2x faster than BDF; stiff links
# (E x 1e6, ~300 kHz) need BDF.
STIFF_HZ = 2000.0
MAX_SHAPES = 40             # beyond this the Legendre series is pointless in double precision


def _nodes_for(shapes: int) -> int:
    """Gauss nodes per link for ``shapes`` Legendre curvature terms: K + 3 already gives the
    tip to 1e-11 m on the paper's move (module docstring); one more for margin. Large
    deflections (θ varying by ~1 rad along a link) want more: ``quadrature_points``."""
    return shapes + 4


def _gauss_integration(P: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gauss–Legendre nodes x and weights w on [0, 1] and the matrix S with
    S_ij = ∫₀^{x_i} L_j, L_j the Lagrange polynomial of the nodes (spectral integration)."""
    x, w = np.polynomial.legendre.leggauss(P)
    L = np.polynomial.legendre
    # Lagrange basis in Legendre coefficients by the discrete orthogonality of the Gauss rule
    # (exact: the products have degree ≤ 2P − 2): c_mj = (2m + 1)/2 · w_j P_m(x_j)
    V = L.legvander(x, P - 1)                       # (P, P): P_m(x_i)
    coef = (V * w[:, None]).T * ((2 * np.arange(P) + 1) / 2)[:, None]   # (m, j)
    integ = L.legint(coef, lbnd=-1, axis=0)         # ∫_{-1}^x L_j
    S = L.legval(x, integ).T                        # legval gives [j, i]
    return (x + 1) / 2, w / 2, S / 2


def _shape_values(xi: np.ndarray, K: int) -> np.ndarray:
    """ψ_k(ξ) = ∫₀^ξ P_{k−1}(2u − 1) du at ξ = s/l ∈ [0, 1], k = 1..K: shape (len(xi), K)."""
    L = np.polynomial.legendre
    out = np.empty((np.size(xi), K))
    for k in range(K):
        c = np.zeros(k + 1)
        c[k] = 1.0
        out[:, k] = L.legval(2 * np.asarray(xi) - 1, L.legint(c, lbnd=-1)) / 2
    return out


def _check_spec(i: int, s: LinkSpec) -> None:
    for name in ("length", "area", "second_moment", "density", "modulus"):
        v = getattr(s, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
            raise InputError(f"links.{i + 1}.{name}: must be a positive finite number, got {v!r}")
    for name in ("hub_mass", "hub_inertia", "tip_mass", "tip_inertia"):
        v = getattr(s, name)
        if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
            raise InputError(f"links.{i + 1}.{name}: must be a finite number >= 0, got {v!r}")
    if not (math.isfinite(s.EI) and math.isfinite(s.mass_per_length) and s.EI > 0 and s.mass_per_length > 0):
        raise InputError(f"links.{i + 1}: EI {s.EI:.3g} N*m^2 or mass per length {s.mass_per_length:.3g} kg/m "
                         "is beyond double precision")


def _symmetric_kernel(G: np.ndarray, c, s):
    """G ∘ cos(θ_j − θ_k) = G ∘ (c cᵀ + s sᵀ) as an SX matrix, each off-diagonal entry
    computed once (the matrix is symmetric) and the diagonal G_jj exactly (cos 0 = 1)."""
    P = G.shape[0]
    H = ca.SX.zeros(P, P)
    for j in range(P):
        H[j, j] = G[j, j]
        for k in range(j):
            h = G[j, k] * (c[j] * c[k] + s[j] * s[k])
            H[j, k] = h
            H[k, j] = h
    return H


def _ldl_solve(A, b):
    """x = A⁻¹b for a symmetric positive definite SX matrix by LDLᵀ on its lower triangle:
    about n³/3 operations where CasADi's symbolic QR (ca.solve) takes ~2n³ (measured 4.1k
    against ~1k instructions at n = 12), and no square roots."""
    n = A.shape[0]
    L = [[None] * n for _ in range(n)]
    D = [None] * n
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d = d - L[j][k] * L[j][k] * D[k]
        D[j] = d
        for i in range(j + 1, n):
            v = A[i, j]
            for k in range(j):
                v = v - L[i][k] * L[j][k] * D[k]
            L[i][j] = v / d
    y = [None] * n
    for i in range(n):
        v = b[i]
        for k in range(i):
            v = v - L[i][k] * y[k]
        y[i] = v
    x = [None] * n
    for i in reversed(range(n)):
        v = y[i] / D[i]
        for k in range(i + 1, n):
            v = v - L[k][i] * x[k]
        x[i] = v
    return ca.vertcat(*x)



def _parameter_layout(N: int, K: int, P: int) -> tuple[int, int]:
    """(values per link, length of p) of the parameter vector: per link the node weights l w
    (P), the first mass moments σ (P), the mass kernel Ĝ (P × P, column-major), the tip mass,
    the link's total mass m̄, the tip and hub inertias (4), the bending stiffnesses and the
    Kelvin–Voigt dampings of its K shapes (2K); then the gravity (2)."""
    per = 2 * P + P * P + 4 + 2 * K
    return per, N * per + 2


@functools.lru_cache(maxsize=16)
def structure_equations(N: int, K: int, P: int) -> dict:
    """The equations in CasADi SX for N links of K shapes on P Gauss nodes, with every number
    of the arm (lengths, masses, inertias, stiffnesses, damping, gravity) in a parameter
    vector p (:meth:`ExactArm.parameters`): the expression graph depends on the structure
    alone, so one compiled right-hand side serves every arm of that structure.

    Link by link in the coordinates z = (Θ_i, a_i)_i (z = E q, E constant): there the angles
    of link i's nodes depend on z_i alone, the arm-level mass matrix is a recursion over the
    links (each point's velocity is its hub's plus its own link's part) and the dense P × P
    work stays within a link (O(N P²K), not O(N² P² n) as the all-nodes kernel G of the
    module docstring costs). Returns Functions rhs(x, τ, p), M(q, p), f(q, q̇, p),
    energy(q, q̇, p) → (T, V), tip(q, p), tip_velocity(q, q̇, p), static(q, p) → (∂V/∂a,
    ∂²V/∂a∂q) and the matrix E."""
    n = N + N * K
    nb = K + 1
    nz = N * nb
    per, n_p = _parameter_layout(N, K, P)
    xi, w, S = _gauss_integration(P)
    Phi = np.hstack([np.ones((xi.size, 1)), _shape_values(xi, K)])    # θ_nodes = Φ z_i
    psi_tip = _shape_values(np.array([1.0]), K)[0]
    tip_row = np.concatenate([[1.0], psi_tip])
    # z = E q: Θ_i = θ_{i−1}(l) + q_r,i (hub_rows of ExactArm), a_i as they are
    E = np.zeros((nz, n))
    Theta = np.zeros(n)
    for i in range(N):
        Theta = Theta.copy()
        Theta[i] += 1.0
        E[i * nb] = Theta
        E[i * nb + 1:(i + 1) * nb, N + i * K:N + (i + 1) * K] = np.eye(K)
        Theta = Theta.copy()
        Theta[N + i * K:N + (i + 1) * K] += psi_tip
    p = ca.SX.sym("p", n_p)
    q = ca.SX.sym("q", n)
    qd = ca.SX.sym("qd", n)
    z = ca.mtimes(ca.DM(E), q)
    zd = ca.mtimes(ca.DM(E), qd)
    g = p[N * per:N * per + 2]
    PhiD = ca.DM(Phi)
    tip_outer = ca.DM(np.outer(tip_row, tip_row))
    Pm = ca.SX.zeros(2, nz)         # ṗ_i = Pm ż
    alpha = ca.SX.zeros(2)          # p̈_i = Pm z̈ + alpha
    pos = ca.SX.zeros(2)            # p_i
    Mz = ca.SX.zeros(nz, nz)
    fz = ca.SX.zeros(nz)
    V = 0
    kd, bd = [], []
    for i in range(N):
        o = i * per
        wl = p[o:o + P]
        sigma = p[o + P:o + 2 * P]                      # Σ_g m_g · (l S_gj)
        Ghat = ca.reshape(p[o + 2 * P:o + 2 * P + P * P], P, P)
        Mt, mbar, Jt, Jh = (p[o + 2 * P + P * P + k] for k in range(4))
        kd.append(p[o + 2 * P + P * P + 4:o + 2 * P + P * P + 4 + K])
        bd.append(p[o + 2 * P + P * P + 4 + K:o + per])
        blk = slice(i * nb, (i + 1) * nb)
        th = ca.mtimes(PhiD, z[blk])
        om = ca.mtimes(PhiD, zd[blk])
        c, s = ca.cos(th), ca.sin(th)
        om2 = om * om
        Nx = ca.repmat(-s, 1, nb) * PhiD                # n_j Φ_j, x and y
        Ny = ca.repmat(c, 1, nb) * PhiD
        u = ca.vertcat(ca.mtimes(wl.T, Nx), ca.mtimes(wl.T, Ny))          # ∂chord/∂z_i
        nu = -ca.vertcat(ca.dot(wl, c * om2), ca.dot(wl, s * om2))         # chord's J̇ż
        W = ca.vertcat(ca.mtimes(sigma.T, Nx), ca.mtimes(sigma.T, Ny)) + Mt * u
        beta = -ca.vertcat(ca.dot(sigma, c * om2), ca.dot(sigma, s * om2)) + Mt * nu
        H = _symmetric_kernel(Ghat, c, s)                                   # Ĝ ∘ cos(θ_j − θ_k)
        Z = ca.mtimes(PhiD.T, ca.mtimes(H, PhiD)) + Mt * ca.mtimes(u.T, u)
        Y = s * ca.mtimes(Ghat, c * om2) - c * ca.mtimes(Ghat, s * om2)   # (Ĝ ∘ sin(θ_j − θ_k)) ω²
        gamma = ca.mtimes(PhiD.T, Y) + Mt * ca.mtimes(u.T, nu)
        Mz += mbar * ca.mtimes(Pm.T, Pm)
        cross = ca.mtimes(Pm.T, W)                       # (nz, nb)
        Mz[:, blk] += cross
        Mz[blk, :] += cross.T
        Mz[blk, blk] += Z + Jt * tip_outer
        Mz[i * nb, i * nb] += Jh
        fz += ca.mtimes(Pm.T, mbar * (alpha - g) + beta)
        fz[blk] += ca.mtimes(W.T, alpha - g) + gamma
        chord = ca.vertcat(ca.dot(wl, c), ca.dot(wl, s))
        V += -ca.dot(g, mbar * pos + ca.vertcat(ca.dot(sigma, c), ca.dot(sigma, s)) + Mt * chord)
        Pm[:, blk] += u
        alpha += nu
        pos += chord
    a, ad = q[N:], qd[N:]
    kd, bd = ca.vertcat(*kd), ca.vertcat(*bd)          # K and B = βK are diagonal
    Ka = kd * a
    V += 0.5 * ca.dot(a, Ka)
    # back to q: M_q = EᵀM_zE, f_q = Eᵀf_z + (0, Ka + Bȧ); solve in z, q̈ = E⁻¹z̈
    Einv = np.linalg.inv(E)
    tau = ca.SX.sym("tau", N)
    elastic = ca.vertcat(ca.SX.zeros(N), Ka + bd * ad)
    Q = ca.vertcat(tau, ca.SX.zeros(N * K)) - elastic
    zdd = _ldl_solve(Mz, ca.mtimes(ca.DM(Einv.T), Q) - fz)
    qdd = ca.mtimes(ca.DM(Einv), zdd)
    T = 0.5 * ca.dot(zd, ca.mtimes(Mz, zd))
    Eq = ca.DM(E)
    M = ca.mtimes([Eq.T, Mz, Eq])
    f = ca.mtimes(Eq.T, fz) + elastic
    x = ca.vertcat(q, qd)
    ga = ca.gradient(V, q)[N:]
    name = f"exact_arm_{N}x{K}x{P}"
    # Newton-iteration Jacobian for CVODES BDF: ∂ẋ/∂τ exactly (∂q̈/∂τ = M⁻¹ on the joint
    # columns) and ∂ẋ/∂x by its linear part [[0, I], [−M⁻¹K, −M⁻¹B]] (M, the velocity terms
    # and gravity frozen). The stiffness of the arm's equations lies there: the bending
    # stiffness, the Kelvin–Voigt damping and, through ∂τ/∂x, a joint PD loop on the hub
    # inertias; the frozen terms change over the arm's motion (rad/s), far slower than a
    # step. It steers the Newton iteration only (CVODES's error test uses the true
    # right-hand side): at ~1.5 right-hand sides per evaluation it costs ~1/100 of the exact
    # Jacobian (227k instructions at 7 shapes, slower than the finite differences).
    Qin = ca.SX.sym("Qin", n)
    Minv = ca.mtimes(ca.DM(Einv), ca.jacobian(_ldl_solve(Mz, ca.mtimes(ca.DM(Einv.T), Qin)), Qin))
    Me = Minv[:, N:]
    Jx = ca.vertcat(ca.horzcat(ca.SX(n, n), ca.SX.eye(n)),
                    ca.horzcat(ca.SX(n, N), -Me * ca.repmat(kd.T, n, 1), ca.SX(n, N), -Me * ca.repmat(bd.T, n, 1)))
    Jtau = ca.vertcat(ca.SX(n, N), Minv[:, :N])
    xdot = ca.vertcat(qd, qdd)
    out = ca.SX.sym("out", xdot.sparsity())
    return {
        "E": E, "n_p": n_p, "name": name, "x": x, "tau": tau, "p": p, "xdot": xdot,
        "rhs": ca.Function(f"{name}_rhs", [x, tau, p], [xdot], ["x", "tau", "p"], ["xdot"]),
        # the Jacobian of "rhs" for ca.external, in CasADi's naming: inputs, then the nominal
        # output; one block per input. The p block is declared empty: p is a constant of the
        # integration, never differentiated.
        "newton_jac": ca.Function(f"jac_{name}_rhs", [x, tau, p, out], [Jx, Jtau, ca.SX(2 * n, n_p)],
                                  ["x", "tau", "p", "out_xdot"], ["jac_xdot_x", "jac_xdot_tau", "jac_xdot_p"]),
        "M": ca.Function("M", [q, p], [M]),
        "f": ca.Function("f", [q, qd, p], [f]),
        "energy": ca.Function("energy", [q, qd, p], [T, V]),
        "tip": ca.Function("tip", [q, p], [pos]),
        "tip_velocity": ca.Function("tip_velocity", [q, qd, p], [ca.mtimes(Pm, zd)]),
        "static": ca.Function("static", [q, p], [ga, ca.jacobian(ga, q)[:, N:]]),
    }


_COMPILED: dict = {}


def compiled_rhs(N: int, K: int, P: int) -> tuple[ca.Function, dict]:
    """The right-hand side rhs(x, τ, p) of :func:`structure_equations` compiled to C, with
    its Newton Jacobian, as a CasADi external Function, and {"cache_hit", "build_s",
    "load_s", "library"}. The shared library is built once per structure and cached under
    :func:`flexmotion.arm.codegen.cache_dir`, named by a hash of its source (and the flags);
    in a process it is loaded once. Raises RuntimeError without a C compiler or when the
    build fails (the failure is remembered for the process)."""
    from . import codegen
    key = (int(N), int(K), int(P), str(codegen.cache_dir()))

    def functions():
        eq = structure_equations(int(N), int(K), int(P))
        return [eq["rhs"], eq["newton_jac"]]
    stem = f"exact_arm_{N}x{K}x{P}"          # structure_equations' name: its rhs is "<stem>_rhs"
    return codegen.loaded_external(_COMPILED, key, functions, stem, f"{stem}_rhs")


class ExactArm:
    """The arm of :class:`flexmotion.arm.model.ArmModel` as N geometrically exact elastica
    links (module docstring). Coordinates q = (q_r [rad], a [rad]): N joint angles, then
    ``shapes_per_link`` Legendre curvature coefficients per link.

    ``gravity`` [m/s²] in the plane; ``shapes_per_link`` (default :data:`DEFAULT_SHAPES`);
    ``damping_ratio`` ζ or ``kelvin_voigt`` β [s] (not both): B = β K on the elastic
    coordinates; ``quadrature_points``: Gauss nodes per link (default K + 4).
    """

    def __init__(self, links: list[LinkSpec], gravity=(0.0, 0.0), shapes_per_link: int | None = None,
                 damping_ratio: float = 0.0, kelvin_voigt: float | None = None,
                 quadrature_points: int | None = None):
        links = list(links)
        if not links:
            raise InputError("links: an arm needs at least one link")
        for i, s in enumerate(links):
            if not isinstance(s, LinkSpec):
                raise InputError(f"links.{i + 1}: not a LinkSpec ({type(s).__name__})")
            _check_spec(i, s)
        g = np.asarray(gravity, float).ravel()
        if g.shape != (2,) or not np.all(np.isfinite(g)):
            raise InputError(f"gravity: need two finite components [m/s^2], got {gravity!r}")
        K = DEFAULT_SHAPES if shapes_per_link is None else shapes_per_link
        if isinstance(K, bool) or not isinstance(K, (int, np.integer)) or not 1 <= K <= MAX_SHAPES:
            raise InputError(f"shapes_per_link: must be an integer in 1..{MAX_SHAPES}, got {shapes_per_link!r}")
        P = _nodes_for(int(K)) if quadrature_points is None else quadrature_points
        if isinstance(P, bool) or not isinstance(P, (int, np.integer)) or not K + 1 <= P <= 200:
            raise InputError(f"quadrature_points: must be an integer in {K + 1}..200, got {quadrature_points!r}")
        zeta = float(damping_ratio)
        if not (math.isfinite(zeta) and zeta >= 0):
            raise InputError(f"damping_ratio: must be a finite number >= 0, got {damping_ratio!r}")
        if kelvin_voigt is not None:
            kv = float(kelvin_voigt)
            if not (math.isfinite(kv) and kv >= 0):
                raise InputError(f"kelvin_voigt: must be a finite number >= 0 [s], got {kelvin_voigt!r}")
            if zeta > 0:
                raise InputError("damping_ratio and kelvin_voigt: give one of them, not both")
        self.links = links
        self.gravity = g
        self.shapes_per_link = int(K)
        self.quadrature_points = int(P)
        self.damping_ratio = zeta
        self.n_joints = len(links)
        self.n_elastic = self.n_joints * self.shapes_per_link
        self.n = self.n_joints + self.n_elastic
        self._assemble_constants()
        if kelvin_voigt is not None:
            self.beta = np.full(self.n_joints, float(kelvin_voigt))
        elif zeta > 0:
            self.beta = np.array([2 * zeta / self._first_clamped_omega(i) for i in range(self.n_joints)])
        else:
            self.beta = np.zeros(self.n_joints)
        self.B_ee = np.kron(np.diag(self.beta), np.eye(self.shapes_per_link)) @ self.K_ee
        self._build()
        self._check_finite()

    # -- constants ------------------------------------------------------------------------------
    def _assemble_constants(self) -> None:
        """C (θ at nodes = C q), the mass kernel G, the gravity weights b, R, K and the rows
        that give the tip, the hubs' and the tips' angles and positions."""
        N, K, P, n = self.n_joints, self.shapes_per_link, self.quadrature_points, self.n
        xi, w, S = _gauss_integration(P)
        psi_nodes = _shape_values(xi, K)            # (P, K)
        psi_tip = _shape_values(np.array([1.0]), K)[0]   # (K,): [1, 0, 0, ...]
        n_nodes = N * P
        C = np.zeros((n_nodes, n))
        hub_rows = np.zeros((N, n))                 # Θ_i = hub_rows[i] @ q
        tip_rows = np.zeros((N, n))                 # θ_i(l)
        Theta = np.zeros(n)
        # position weights (over all nodes) of: every node, each hub, each link tip
        A_nodes = np.zeros((n_nodes, n_nodes))
        A_hub = np.zeros((N, n_nodes))
        A_tip = np.zeros((N, n_nodes))
        base = np.zeros(n_nodes)                     # weights giving p_i
        masses_nodes = np.zeros(n_nodes)
        K_ee = np.zeros((self.n_elastic, self.n_elastic))
        R = np.zeros((n, n))
        for i, s in enumerate(self.links):
            l = s.length
            cols = slice(N + i * K, N + (i + 1) * K)
            rows = slice(i * P, (i + 1) * P)
            Theta = Theta.copy()
            Theta[i] += 1.0                          # Θ_i = θ_{i−1}(l) + q_r,i
            hub_rows[i] = Theta
            C[rows] = Theta
            C[rows, cols] += psi_nodes
            tip = Theta.copy()
            tip[cols] += psi_tip
            tip_rows[i] = tip
            A_hub[i] = base
            A_nodes[rows] = base
            A_nodes[rows, rows] += l * S
            masses_nodes[rows] = s.mass_per_length * l * w
            base = base.copy()
            base[rows] += l * w
            A_tip[i] = base
            Theta = tip
            K_ee[cols.start - N:cols.stop - N, cols.start - N:cols.stop - N] = np.diag(
                s.EI / (l * (2 * np.arange(K) + 1)))
            R += s.hub_inertia * np.outer(hub_rows[i], hub_rows[i]) + s.tip_inertia * np.outer(tip, tip)
        A = np.vstack([A_nodes, A_hub, A_tip])
        m = np.concatenate([masses_nodes, [s.hub_mass for s in self.links], [s.tip_mass for s in self.links]])
        self.C, self.R, self.K_ee = C, R, K_ee
        self.G = A.T @ (m[:, None] * A)
        self.b = A.T @ m
        self.A_hub, self.A_tip = A_hub, A_tip
        self.hub_rows, self.tip_rows = hub_rows, tip_rows

    def _first_clamped_omega(self, i: int) -> float:
        """ω_1 [rad/s] of link i clamped at its hub with its own tip mass and inertia."""
        one = ExactArm([self.links[i]], shapes_per_link=self.shapes_per_link,
                       quadrature_points=self.quadrature_points)
        M = one.mass_matrix(np.zeros(one.n))[1:, 1:]
        lam = scipy.linalg.eigh(one.K_ee, M, eigvals_only=True, subset_by_index=[0, 0])[0]
        return math.sqrt(lam)

    # -- symbolic equations ----------------------------------------------------------------------
    def parameters(self) -> np.ndarray:
        """The parameter vector p of :func:`structure_equations` for this arm: every number of
        the equations that is not fixed by the structure (N, K, P), in the layout of
        :func:`_parameter_layout`."""
        N, K, P = self.n_joints, self.shapes_per_link, self.quadrature_points
        xi, w, S = _gauss_integration(P)
        kd, bd = np.diag(self.K_ee), np.diag(self.B_ee)
        out = []
        for i, spec in enumerate(self.links):
            l, mu, Mt = spec.length, spec.mass_per_length, spec.tip_mass
            m_nodes = mu * l * w                            # mass at each node [kg]
            out += [l * w, l * (S.T @ m_nodes), (l**2 * (S.T @ (m_nodes[:, None] * S))).ravel(order="F"),
                    [Mt, mu * l + Mt + spec.hub_mass, spec.tip_inertia, spec.hub_inertia],
                    kd[i * K:(i + 1) * K], bd[i * K:(i + 1) * K]]
        out.append(self.gravity)
        p = np.concatenate([np.asarray(v, float).ravel() for v in out])
        assert p.size == _parameter_layout(N, K, P)[1]
        return p

    def _build(self) -> None:
        """The equations of :func:`structure_equations` with this arm's numbers substituted
        (CasADi folds them into constants: the same operations, so the same round-off, as the
        compiled parametric right-hand side)."""
        eq = structure_equations(self.n_joints, self.shapes_per_link, self.quadrature_points)
        self.E = eq["E"]
        self.p = self.parameters()
        p = ca.DM(self.p)
        q, qd, tau = ca.SX.sym("q", self.n), ca.SX.sym("qd", self.n), ca.SX.sym("tau", self.n_joints)
        x = ca.vertcat(q, qd)
        self.q_sym, self.qd_sym, self.tau_sym = q, qd, tau
        self._M = ca.Function("M", [q], [eq["M"](q, p)])
        self._f = ca.Function("f", [q, qd], [eq["f"](q, qd, p)])
        self.rhs = ca.Function("rhs", [x, tau], [eq["rhs"](x, tau, p)])
        self._energy = ca.Function("energy", [q, qd], eq["energy"].call([q, qd, p]))
        self._tip = ca.Function("tip", [q], [eq["tip"](q, p)])
        self._tip_vel = ca.Function("tip_velocity", [q, qd], [eq["tip_velocity"](q, qd, p)])
        self._static = ca.Function("static", [q], eq["static"].call([q, p]))
        self._cs = ca.Function("cs", [q], [ca.cos(ca.mtimes(ca.DM(self.C), q)), ca.sin(ca.mtimes(ca.DM(self.C), q))])

    def _check_finite(self) -> None:
        """InputError unless M and f are finite in a bent pose at rest (every joint at 0.5 rad):
        products of finite link numbers may overflow."""
        q = np.zeros(self.n)
        q[:self.n_joints] = 0.5
        with np.errstate(all="ignore"):
            ok = np.all(np.isfinite(self.mass_matrix(q))) and np.all(np.isfinite(self._f(q, q).full()))
        if not ok:
            raise InputError("links: the exact arm's equations of motion are not finite: the numbers are beyond "
                             "double precision")

    # -- numeric helpers -------------------------------------------------------------------------
    def _q(self, q) -> np.ndarray:
        q = np.asarray(q, float).ravel()
        if q.shape != (self.n,):
            raise ValueError(f"q: need {self.n} coordinates ({self.n_joints} joints + {self.n_elastic} elastic), "
                             f"got {q.shape}")
        return q

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) [kg·m², kg·m, ... by coordinate]."""
        return self._M(self._q(q)).full()

    def bias(self, q, qd) -> np.ndarray:
        """f(q, q̇): velocity terms, gravity, elastic and damping forces [N·m]."""
        return self._f(self._q(q), self._q(qd)).full().ravel()

    def tip(self, q) -> np.ndarray:
        """(2,) end of the last link [m]."""
        return self._tip(self._q(q)).full().ravel()

    def tip_angle(self, q) -> float:
        """Tangent angle at the end of the last link [rad]."""
        return float(self.tip_rows[-1] @ self._q(q))

    def link_tip_deflection(self, q) -> np.ndarray:
        """Per link: the deflection of its tip from its hub's tangent line, in that line's
        normal direction (−sin Θ_i, cos Θ_i) [m]."""
        q = self._q(q)
        c, s = (v.full().ravel() for v in self._cs(q))
        out = np.empty(self.n_joints)
        for i in range(self.n_joints):
            d = self.A_tip[i] - self.A_hub[i]        # the link's own nodes, full Gauss weights
            chord = np.array([d @ c, d @ s])
            Th = self.hub_rows[i] @ q
            out[i] = -math.sin(Th) * chord[0] + math.cos(Th) * chord[1]
        return out

    def energy(self, q, qd) -> tuple[float, float]:
        """Kinetic and potential energies [J]; V = bending + gravity, −Σ m g·r (zero with all
        the mass at the origin)."""
        T, V = self._energy(self._q(q), self._q(qd))
        return float(T), float(V)

    def static_equilibrium(self, q_r, tol: float = 1e-12, max_iter: int = 100) -> np.ndarray:
        """Elastic coordinates a [rad] at rest with the joints held at ``q_r`` [rad]: ∂V/∂a = 0
        by Newton's method with a backtracking line search on V (the equilibrium is a minimum
        of V, so the search keeps large-deflection solves from overshooting); converged when
        the residual is below ``tol`` times the largest elastic or gravity force term."""
        q_r = np.asarray(q_r, float).ravel()
        if q_r.shape != (self.n_joints,) or not np.all(np.isfinite(q_r)):
            raise InputError(f"q_r: need {self.n_joints} finite joint angles, got {q_r!r}")
        a = np.zeros(self.n_elastic)
        zeros = np.zeros(self.n)

        def V(a_):
            return self.energy(np.concatenate([q_r, a_]), zeros)[1]

        scale = None
        for _ in range(max_iter):
            q = np.concatenate([q_r, a])
            r, Kt = (v.full() for v in self._static(q))
            r = r.ravel()
            if scale is None:    # the gravity load on the straight links
                scale = max(np.linalg.norm(r), 1e-300)
            if np.linalg.norm(r) <= tol * max(scale, np.linalg.norm(self.K_ee @ a)):
                return a
            try:
                step = -np.linalg.solve(Kt, r)
            except np.linalg.LinAlgError:
                break
            v0, lam = V(a), 1.0
            if not r @ step < 0:          # tangent not positive definite here: steepest descent
                step = -np.linalg.solve(self.K_ee, r)
            while lam > 1e-6 and not V(a + lam * step) <= v0 + 1e-4 * lam * (r @ step) + 1e-15 * abs(v0):
                lam /= 2
            a = a + lam * step
            if not np.all(np.isfinite(a)):
                break
        raise SimulationError(f"static equilibrium at q_r = {np.round(q_r, 6).tolist()} not found: residual "
                              f"{np.linalg.norm(r):.3g} after {max_iter} Newton steps (gravity "
                              f"{self.gravity.tolist()} m/s^2 may bend the links beyond the Legendre series)")

    def linearised(self, q) -> tuple[np.ndarray, np.ndarray]:
        """M(q) and the tangent stiffness ∂f/∂q at rest at q: the small-motion equations
        M δq̈ + K_t δq = 0 about a static state."""
        q = self._q(q)
        if not hasattr(self, "_Kt"):
            qs = self.q_sym
            self._Kt = ca.Function("Kt", [qs], [ca.jacobian(self._f(qs, ca.DM.zeros(self.n)), qs)])
        return self.mass_matrix(q), self._Kt(q).full()

    def highest_frequency_hz(self, x0, feedback: JointFeedback | None = None) -> float:
        """Largest |eigenvalue|/2π of the linearised equations at the state x0 = (q, q̇),
        closed by the PD loop of ``feedback`` if given [Hz]."""
        N, n = self.n_joints, self.n
        if not hasattr(self, "_rhs_jac"):
            x, tau = ca.SX.sym("x", 2 * n), ca.SX.sym("tau", N)
            self._rhs_jac = ca.Function("rhs_jac", [x, tau], [ca.jacobian(self.rhs(x, tau), ca.vertcat(x, tau))])
        J = self._rhs_jac(np.asarray(x0, float), np.zeros(N)).full()
        A, B = J[:, :2 * n], J[:, 2 * n:]
        if feedback is not None:
            A[:, :N] -= B * feedback.kp
            A[:, n:n + N] -= B * feedback.kd
        return float(np.max(np.abs(np.linalg.eigvals(A)))) / (2 * np.pi)

    # -- simulation ------------------------------------------------------------------------------
    @single_threaded_blas
    def simulate(self, t_samples, tau_samples, q0_r, t_end, dt_out, *, rtol=1e-8, atol=1e-10,
                 qd0_r=None, a0=None, feedback: JointFeedback | None = None,
                 integrator: str = "auto", jit: bool = False, compiled: bool = True) -> SimulationResult:
        """Start at rest (or with joint rates ``qd0_r`` [rad/s], elastic rates 0) in static
        equilibrium at ``q0_r`` [rad] (or with elastic coordinates ``a0``), torques
        ``tau_samples`` (n_t, N) [N·m] linear between ``t_samples`` [s] and held after the
        last, plus the PD loop of ``feedback``; states every ``dt_out`` [s] to ``t_end`` [s].
        CVODES with error control (``rtol``, ``atol``): ``integrator`` "adams" (Adams–Moulton,
        functional iteration: no Jacobian, for the non-stiff arm), "bdf" (Newton with the
        exact Jacobian: stiff links, stiff feedback) or "auto" (Adams while the highest
        linearised frequency at the start, closed by the PD loop, is below :data:`STIFF_HZ`).
        ``compiled`` (default): the right-hand side of :func:`compiled_rhs`, C compiled once
        per structure (links, shapes, nodes) and cached on disk, with this arm's numbers as
        its parameter; falls back to CasADi's virtual machine with a RuntimeWarning when
        there is no C compiler or the build fails. ``compiled=False``: the virtual machine
        (~5x slower); ``jit``: instead, CasADi's own just-in-time build of this
        arm's integrator functions (gcc -O1, ~50 s per arm with the default 7 shapes).
        ``stats``: the CVODES counters plus ``integrator``, ``compiled``, ``cache_hit``
        (compiled: the library was built before, in this process or on disk), ``build_s``."""
        N, n = self.n_joints, self.n
        t_end, dt_out, rtol, atol = float(t_end), float(dt_out), float(rtol), float(atol)
        for name, v in (("t_end", t_end), ("dt_out", dt_out), ("rtol", rtol), ("atol", atol)):
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{name}: must be a positive finite number, got {v!r}")
        check_grid("t_end, dt_out", t_end / dt_out, f"{dt_out:g} s over a {t_end:g} s simulation", 4 * n + 8)
        t_samples = np.atleast_1d(np.asarray(t_samples, float))
        tau_samples = np.asarray(tau_samples, float).reshape(t_samples.size, -1)
        if tau_samples.shape[1] != N or not (np.all(np.isfinite(t_samples)) and np.all(np.isfinite(tau_samples))):
            raise InputError(f"torques: need finite samples of {N} torques, got shape {tau_samples.shape}")
        if t_samples.size > 1 and np.any(np.diff(t_samples) <= 0):
            raise InputError("torques: the sample times must be strictly increasing")

        def vec(v, size, name, default):
            v = default if v is None else np.asarray(v, float).ravel()
            if v.shape != (size,) or not np.all(np.isfinite(v)):
                raise InputError(f"{name}: need {size} finite values, got {v!r}")
            return v

        q0_r = vec(q0_r, N, "q0_r", None)
        qd0_r = vec(qd0_r, N, "qd0_r", np.zeros(N))
        a = self.static_equilibrium(q0_r) if a0 is None else vec(a0, self.n_elastic, "a0", None)
        x0 = np.concatenate([q0_r, a, qd0_r, np.zeros(self.n_elastic)])
        grid = np.arange(0.0, t_end, dt_out)
        grid = np.append(grid[grid < t_end - 1e-9 * dt_out], t_end)
        tau = torque_function(t_samples, tau_samples)
        t_build = time.perf_counter()
        native, info = None, {}
        if compiled and not jit:
            try:
                native, info = compiled_rhs(N, self.shapes_per_link, self.quadrature_points)
            except RuntimeError as exc:
                warnings.warn(f"exact arm: no compiled right-hand side ({exc}); simulating in CasADi's virtual "
                              "machine, about 5x slower", RuntimeWarning, stacklevel=2)
        if native is not None:    # MX around the compiled call: τ(t) and the PD loop stay symbolic
            x, t, p = ca.MX.sym("x", 2 * n), ca.MX.sym("t"), ca.MX.sym("p", self.p.size)
            u = tau(t) if feedback is None else tau(t) + feedback.torque(t, x[:N], x[n:n + N])
            dae = {"x": x, "t": t, "p": p, "ode": native(x, u, p)}
        else:
            x = ca.SX.sym("x", 2 * n)
            t = ca.SX.sym("t")
            u = tau(t) if feedback is None else tau(t) + feedback.torque(t, x[:N], x[n:n + N])
            dae = {"x": x, "t": t, "ode": self.rhs(x, u)}
        # bounded step: from rest the error estimate is zero and CVODES would otherwise step
        # over a torque pulse (or a reference step) that starts later
        steps = [np.diff(ts) for ts in (t_samples, np.zeros(0) if feedback is None else feedback.t)]
        h_max = min([dt_out] + [float(np.min(d)) for d in steps if d.size])
        opts = {"abstol": atol, "reltol": rtol, "max_num_steps": 1000000, "max_step_size": h_max,
                "disable_internal_warnings": True}
        if integrator == "auto":
            integrator = "adams" if self.highest_frequency_hz(x0, feedback) < STIFF_HZ else "bdf"
        if integrator == "adams":
            opts.update(linear_multistep_method="adams", nonlinear_solver_iteration="functional")
        elif integrator != "bdf":
            raise InputError(f"integrator: must be 'auto', 'bdf' or 'adams', got {integrator!r}")
        if jit:
            opts.update(jit=True, compiler="shell", jit_options={"flags": ["-O1"]})
        F = ca.integrator("exact_arm", "cvodes", dae, 0.0, grid[1:].tolist(), opts)
        build_s = time.perf_counter() - t_build
        t0 = time.perf_counter()
        try:
            out = F(x0=x0, p=self.p) if native is not None else F(x0=x0)
        except RuntimeError as exc:
            flag = re.search(r"CV_[A-Z_]+", str(exc))
            reason = flag.group(0) if flag else type(exc).__name__
            raise SimulationError(f"CVODES gave up on the exact arm ({reason}); the torques may drive the links "
                                  "into deflections the Legendre series does not hold (raise shapes_per_link) or "
                                  "the tolerances are too tight for double precision") from None
        wall = time.perf_counter() - t0
        X = np.column_stack([x0, out["xf"].full()]).T
        q, qd = X[:, :n], X[:, n:]
        tips = self._tip.map(q.shape[0])(q.T).full().T
        tip_vel = self._tip_vel.map(q.shape[0])(q.T, qd.T).full().T
        stats = {k: v for k, v in F.stats().items() if isinstance(v, (int, float, bool))}
        stats.update(integrator=integrator, jit=bool(jit), build_s=build_s, model="exact",
                     shapes_per_link=self.shapes_per_link,
                     compiled=native is not None, cache_hit=bool(info.get("cache_hit", False)))
        return SimulationResult(grid, q, qd, tips, N, wall, stats, tip_velocity=tip_vel)
