"""The shooting method (Kim & Lee Secs. 3.4–3.5, 4.3) against independent references:

- the necessary conditions against finite differences of the Hamiltonian;
- the RK4 sensitivities against finite differences of the legs;
- the linear (small-motion) limit of the paper case against the exact solution of the linear-
  quadratic problem built from the model at rest (matrix exponentials, no RK4, no CasADi AD);
- the paper case against the direct method (a second method, a different discretisation);
- the paper's plain two-leg midpoint shooting: it diverges from the zero costate, and says so.
"""

from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sla

from flexmotion.arm.direct import DirectSolver
from flexmotion.arm.model import ArmModel
from flexmotion.arm.ocp import ArmOCP, Weights
from flexmotion.arm.shooting import ShootingSolver, hamiltonian_functions
from flexmotion.arm.trajectory import StraightPath, rigid_ik
from flexmotion.io.arm_config import load_arm_config

CFG = load_arm_config(Path(__file__).resolve().parents[1] / "examples" / "arm_paper.toml")
MOVE = CFG.move
A_W, B_W = 1000.0, 1.0                                  # the paper's weights, Sec. 4.4
T_END = MOVE.t0 + MOVE.duration + MOVE.t_after


def rel(a, b):
    """Largest difference relative to the reference's largest magnitude."""
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / np.abs(np.asarray(b)).max())


@pytest.fixture(scope="module")
def model():
    return ArmModel(CFG.link_specs(), CFG.options())


def make_ocp(model, end=MOVE.end):
    return ArmOCP(model, StraightPath(MOVE.start, end, MOVE.t0, MOVE.duration),
                  Weights((A_W,) * 2, (A_W,) * 2, (B_W,) * 2), 0.0, T_END, MOVE.elbow_guess)


@pytest.fixture(scope="module")
def paper(model):
    """The paper case with the shooting method's defaults."""
    ocp = make_ocp(model)
    solver = ShootingSolver(ocp)
    return ocp, solver, solver.solve()


@pytest.fixture(scope="module")
def direct_same_grid(paper):
    """The direct method on the shooting method's grid."""
    ocp, solver, _ = paper
    return DirectSolver(ocp, step=solver.h).solve()


# -- the necessary conditions -------------------------------------------------------------------
def test_control_and_costate_equations_are_the_hamiltonians_derivatives(model):
    """k(x, λ, p) zeroes ∂H/∂u and minimises H; G = −∂H/∂x and F = ∂H/∂λ = f (central finite
    differences of H itself, an independent check of the exact derivatives)."""
    ocp = make_ocp(model)
    fns = hamiltonian_functions(ocp)
    H = fns["hamiltonian"]
    rng = np.random.default_rng(7)
    P = ocp.reference(rng.uniform(0.4, 1.6, 4))
    for p in P:
        x = 1e-2 * rng.normal(size=ocp.nx)
        lam = rng.normal(size=ocp.nx)
        u = fns["control"](x, lam, p, 1.0).full().ravel()
        Hu = H(x, u, lam, p, 1.0)[1].full().ravel()
        Hu_scale = np.abs(H(x, np.zeros(ocp.nu), lam, p, 1.0)[1].full()).max()
        assert np.abs(Hu).max() <= 1e-12 * Hu_scale
        H0 = float(H(x, u, lam, p, 1.0)[0])
        for du in 1e-3 * rng.normal(size=(3, ocp.nu)):
            assert float(H(x, u + du, lam, p, 1.0)[0]) > H0
        zdot = fns["rhs"](np.concatenate([x, lam]), p, 1.0).full().ravel()
        eps = 1e-6
        grad_x = np.array([(float(H(x + eps * e, u, lam, p, 1.0)[0]) - float(H(x - eps * e, u, lam, p, 1.0)[0]))
                           / (2 * eps) for e in np.eye(ocp.nx)])
        grad_l = np.array([(float(H(x, u, lam + eps * e, p, 1.0)[0]) - float(H(x, u, lam - eps * e, p, 1.0)[0]))
                           / (2 * eps) for e in np.eye(ocp.nx)])
        assert rel(zdot[ocp.nx:], -grad_x) < 1e-6                            # (3.17)
        assert rel(zdot[:ocp.nx], grad_l) < 1e-6                             # (3.16)
        assert rel(zdot[:ocp.nx], ocp.ode(x, u, p).full().ravel()) < 1e-14


def test_leg_sensitivities_match_finite_differences(paper):
    """The exact derivative of the RK4 legs (variational equations stepped with RK4) against
    central differences of the legs themselves, near the solution."""
    ocp, solver, sol = paper
    w = sol.info["unknowns"]
    _, _, S = solver._integrate(w, 1.0, True)
    rng = np.random.default_rng(1)
    for _ in range(3):
        d = rng.normal(size=w.size) * (1e-6 * (1 + np.abs(w)))
        Zp, Tp, _ = solver._integrate(w + d, 1.0, False)
        Zm, Tm, _ = solver._integrate(w - d, 1.0, False)
        Z0 = solver._starts(d)                   # the perturbation of each leg's start
        Z0[0, :ocp.nx] = Z0[-1, :ocp.nx] = 0
        dstart = solver._leg_starts(Z0).T
        fd = (Tp[:, -1] - Tm[:, -1]) / 2
        exact = np.einsum("kij,kj->ki", S, dstart)
        assert rel(exact, fd) < 1e-5


# -- (a) the linear limit: an exact reference -------------------------------------------------------
def exact_lq(model, start, end, t_eval):
    """The exact solution of the small-motion limit of the paper case, independently of the OCP
    code. For a move of size ε → 0 about the rest pose q̄ (gravity off, static equilibrium at
    q_e = 0), (3.9) becomes linear, ẋ = A x + B u + E q̈_r*(t) with the joint-locked elastic
    dynamics M_ee q̈_e + M_er q̈_r + K_ee q_e = 0, q̈_r* = φ_r⁻¹ x̄̈ (the rigid reference's γ and the
    velocity terms are O(ε²)), and the tip errors are φ_r Δq_r + φ_e q_e and φ_r Δq̇_r + φ_e q̇_e.
    Its Hamiltonian system ż = 𝓗 z + g sin(2π(t − t0)/T) on the move (homogeneous outside) is
    solved exactly: matrix exponentials on 50 ms pieces, the sinusoidal particular solution, and
    the boundary conditions x = 0 at both ends; the cost by 12-point Gauss–Legendre per piece."""
    N, M = model.n_joints, model.n_elastic
    n, nx = N + M, 2 * (N + M)
    qbar = np.concatenate([rigid_ik(model, start, MOVE.elbow_guess), np.zeros(M)])
    Mq = np.array(model.mass_matrix(qbar))
    phi_r, phi_e = (np.array(a) for a in model.tip_jacobian(qbar))
    Mee_inv = np.linalg.inv(Mq[N:, N:])
    A = np.zeros((nx, nx))
    A[:n, n:] = np.eye(n)
    A[n + N:, N:n] = -Mee_inv @ np.asarray(model.K_ee)
    A[n + N:, n + N:] = -Mee_inv @ np.asarray(model.B_ee)
    Bm = np.zeros((nx, N))
    Bm[n:n + N] = np.eye(N)
    Bm[n + N:] = -Mee_inv @ Mq[N:, :N]
    Cp = np.hstack([phi_r, phi_e, np.zeros((2, n))])
    Cv = np.hstack([np.zeros((2, n)), phi_r, phi_e])
    Q = A_W * (Cp.T @ Cp + Cv.T @ Cv)
    Hm = np.block([[A, -Bm @ Bm.T / B_W], [-Q, -A.T]])
    T0, T = MOVE.t0, MOVE.duration
    om = 2 * np.pi / T
    g = np.zeros(2 * nx)                          # q̈_r* = φ_r⁻¹ Δx · (2π/T²) sin(om τ), (4.3)–(4.4)
    g[n + N:nx] = -Mee_inv @ Mq[N:, :N] @ np.linalg.solve(phi_r, np.subtract(end, start)) * (2 * np.pi / T**2)
    P2 = -om * np.linalg.solve(Hm @ Hm + om**2 * np.eye(2 * nx), g)
    P1 = Hm @ P2 / om

    def zp(t):
        return P1 * np.sin(om * (t - T0)) + P2 * np.cos(om * (t - T0))

    nodes = np.unique(np.concatenate([np.linspace(a, b, int(np.ceil((b - a) / 0.05)) + 1)
                                      for a, b in ((0.0, T0), (T0, T0 + T), (T0 + T, T_END))]))
    K, nz = nodes.size - 1, 2 * nx
    moving = (nodes[:-1] >= T0 - 1e-12) & (nodes[1:] <= T0 + T + 1e-12)
    Mat, rhs = np.zeros((nz * K + nz, nz * (K + 1))), np.zeros(nz * K + nz)
    for i in range(K):
        E = sla.expm(Hm * (nodes[i + 1] - nodes[i]))
        Mat[i * nz:(i + 1) * nz, i * nz:(i + 1) * nz] = E
        Mat[i * nz:(i + 1) * nz, (i + 1) * nz:(i + 2) * nz] = -np.eye(nz)
        if moving[i]:
            rhs[i * nz:(i + 1) * nz] = E @ zp(nodes[i]) - zp(nodes[i + 1])
    Mat[K * nz:K * nz + nx, :nx] = np.eye(nx)
    Mat[K * nz + nx:, K * nz:K * nz + nx] = np.eye(nx)
    Zn = np.linalg.solve(Mat, rhs).reshape(K + 1, nz)

    def z_at(ts):
        out = []
        for t in ts:
            i = min(max(np.searchsorted(nodes, t, side="right") - 1, 0), K - 1)
            E = sla.expm(Hm * (t - nodes[i]))
            out.append(E @ (Zn[i] - zp(nodes[i])) + zp(t) if moving[i] else E @ Zn[i])
        return np.array(out)

    xg, wg = np.polynomial.legendre.leggauss(12)
    J = 0.0
    for i in range(K):
        a, b = nodes[i], nodes[i + 1]
        z = z_at(0.5 * (a + b) + 0.5 * (b - a) * xg)
        x, u = z[:, :nx], -z[:, nx:] @ Bm / B_W
        J += 0.25 * (b - a) * wg @ (np.einsum("ki,ij,kj->k", x, Q, x) + B_W * np.sum(u * u, axis=1))
    z = z_at(t_eval)
    return J, z[:, :nx], -z[:, nx:] @ Bm / B_W, z[:, nx:]


EPS = 1e-6      # move size relative to the paper's 0.5 m: nonlinear terms are O(ε) relative


@pytest.fixture(scope="module")
def small(model):
    ocp = make_ocp(model, np.add(MOVE.start, EPS * np.subtract(MOVE.end, MOVE.start)))
    return ocp, ShootingSolver(ocp).solve()


def test_linear_limit_matches_the_exact_lq_solution(model, small):
    """Tolerances: the nonlinear remainder is 0.085·ε relative in J (measured: ε = 1e-2…1e-4 give
    −8.5e-4…−8.4e-6), and RK4 at h·|μ|max = 0.5 contributes ≈ 1e-7 in J (1.4e-6 at h·|μ| = 1,
    fourth order), 2e-6 in Δq_r, 5e-6 in q_e, 6e-5 in u and 2e-3 in λ (the stiffest mode's phase
    error, which λ carries most). The bounds below are about 3–5 times those."""
    ocp, sol = small
    assert sol.converged, sol.status
    J, x, u, lam = exact_lq(model, MOVE.start, np.add(MOVE.start, EPS * np.subtract(MOVE.end, MOVE.start)), sol.t)
    N, M = ocp.n_joints, ocp.n_elastic
    assert abs(sol.cost / J - 1) < 5e-7
    assert rel(sol.x[:, :N], x[:, :N]) < 1e-5
    assert rel(sol.x[:, N:N + M], x[:, N:N + M]) < 2e-5
    assert rel(sol.u, u) < 3e-4
    assert rel(sol.info["lambda"], lam) < 1e-2


@pytest.mark.slow
def test_linear_limit_rk4_error_is_fourth_order(model, small):
    """Halving the RK4 step divides the costate error (against the exact LQ solution) by 2⁴."""
    ocp, sol = small
    fine = ShootingSolver(ocp, h_mu=0.25).solve(guess=sol)      # warm start: fewer iterations
    assert fine.converged, fine.status
    end = np.add(MOVE.start, EPS * np.subtract(MOVE.end, MOVE.start))
    errors = [rel(s.info["lambda"], exact_lq(model, MOVE.start, end, s.t)[3]) for s in (sol, fine)]
    rate = np.log2(errors[0] / errors[1]) / np.log2(sol.info["step_s"] / fine.info["step_s"])
    assert abs(rate - 4) < 0.25, errors


@pytest.mark.slow
def test_weight_continuation_reaches_the_same_solution(small):
    """Continuation in the tracking weights (a = 0.01, then 1) ends at the problem as posed."""
    ocp, sol = small
    cont = ShootingSolver(ocp).solve(continuation=(0.01, 1.0))
    assert cont.converged, cont.status
    assert [h["factor"] for h in cont.info["continuation"]] == [0.01, 1.0]
    assert all(h["status"] == "converged" for h in cont.info["continuation"])
    assert cont.iterations == sum(h["iterations"] for h in cont.info["continuation"])
    assert abs(cont.cost / sol.cost - 1) < 1e-9 and rel(cont.u, sol.u) < 1e-6
    # "auto": the problem as posed first, the ladder from AUTO_START only when that fails
    solver = ShootingSolver(ocp)
    failed = solver.solve(continuation="auto", max_iter=0)
    assert [h["factor"] for h in failed.info["continuation"]] == [1.0, solver.AUTO_START]
    assert not failed.converged and failed.status == "iteration limit (continuation step a = 0.0001)"
    assert failed.residual > 1e-9


# -- (b) the paper case against the direct method ------------------------------------------------
def test_paper_case_defaults_converge_quickly(paper):
    ocp, solver, sol = paper
    assert sol.converged and sol.status == "converged" and sol.method == "shooting"
    assert sol.residual <= 1e-9 and sol.iterations <= 8
    assert solver.legs == 8 and sol.info["grid_aligned"]
    assert sol.info["h_mu"] <= 0.5 and sol.info["h_mu_solution"] < 0.6
    assert sol.t.size == sol.x.shape[0] == sol.u.shape[0] == solver.legs * solver.n_steps + 1
    np.testing.assert_allclose(sol.x[0], ocp.x_start, atol=1e-15)
    np.testing.assert_allclose(sol.x[-1], ocp.x_end, atol=1e-9 * np.abs(sol.x).max())


def test_paper_case_agrees_with_direct(paper, direct_same_grid):
    """Shooting (RK4, h = 3.29 ms, h·|μ|max = 0.5) against direct (Hermite–Simpson) on the same
    grid. Each method's own discretisation error, measured by halving its step: shooting 1.5e-7
    in J (relative), 8e-7 in Δq_r, 3.7e-6 in q_e, 7e-5 in u; direct 1.3e-8, 9e-8, 5.5e-7 and
    1.1e-4 (its u is piecewise linear, second order). The bounds are about 3 times their sums."""
    ocp, solver, sol = paper
    d = direct_same_grid
    assert d.converged and np.allclose(d.t, sol.t)
    N, M = ocp.n_joints, ocp.n_elastic
    assert abs(sol.cost / d.cost - 1) < 5e-7
    assert rel(sol.x[:, :N], d.x[:, :N]) < 3e-6
    assert rel(sol.x[:, N:N + M], d.x[:, N:N + M]) < 1.2e-5
    assert rel(sol.u, d.u) < 5e-4


@pytest.mark.slow
def test_paper_case_gap_to_direct_closes_with_the_steps(paper, direct_same_grid):
    """The same optimum: halving the RK4 step (and refining direct fourfold, so that its error
    stays the smaller) shrinks every gap by ≥ 10 (fourth order would be 16)."""
    ocp, solver, sol = paper
    fine = ShootingSolver(ocp, h_mu=0.25).solve(guess=sol)      # warm start: fewer iterations
    d = direct_same_grid
    d4 = DirectSolver(ocp, step=solver.h / 4).solve()
    assert fine.converged and d.converged and d4.converged
    N, M = ocp.n_joints, ocp.n_elastic
    for sl in (slice(0, N), slice(N, N + M)):
        coarse = rel(sol.x[:, sl], d.x[:, sl])
        assert rel(fine.x[:, sl], d4.x[::2, sl]) < coarse / 10
    assert abs(fine.cost - d4.cost) < abs(sol.cost - d.cost) / 10
    assert rel(fine.u, d4.u[::2]) < rel(sol.u, d.u) / 10


# -- (c) the paper's plain two-leg method --------------------------------------------------------
def test_paper_two_leg_shooting_from_zero_costate_diverges_and_says_so(paper):
    """The paper's method as printed (matching at t_m only, λ = 0 to start): the forward leg
    overflows before it reaches t_m, so Newton cannot even start. Reported, not hidden."""
    ocp, _, _ = paper
    solver = ShootingSolver(ocp, legs=2)
    sol = solver.solve()
    assert not sol.converged
    assert sol.status.startswith("diverged: the forward leg from t = 0 s overflowed at t = ")
    t_overflow = float(sol.status.split("at t = ")[1].split(" s")[0])
    assert MOVE.t0 < t_overflow < sol.info["t_match"] == pytest.approx(T_END / 2)
    assert sol.residual == np.inf and sol.iterations == 0 and np.isnan(sol.cost)


@pytest.mark.slow
def test_paper_two_leg_shooting_converges_from_direct_with_estimated_costates(paper):
    """A better start for the paper's method: the direct solution, with costates fitted to it
    (``estimate_costates``). Then two legs converge, and to the same discrete optimum as 8 legs;
    the measured growth of one half-horizon leg is ≈ exp(ρ·T/2) ≈ 1e6 (vs 33 for the default
    eight legs), which leaves about 10 digits in the matching defect."""
    ocp, solver8, sol8 = paper
    d = DirectSolver(ocp, step=0.01).solve()
    solver = ShootingSolver(ocp, legs=2)
    assert solver.h == pytest.approx(solver8.h)
    sol = solver.solve(guess=d)
    assert sol.converged, sol.status
    assert sol.iterations <= 10
    assert abs(sol.cost / sol8.cost - 1) < 1e-10
    assert rel(sol.x, sol8.x) < 1e-7
    growth = np.exp(solver.growth_rate * T_END / 2)
    assert growth / 3 < sol.info["leg_amplification"] < growth * 3
    assert 1e5 < sol.info["leg_amplification"] < 1e7
    assert sol8.info["leg_amplification"] < 100


# -- input checks -------------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, word", [({"legs": 1}, "legs"), ({"legs": 2.5}, "legs"),
                                          ({"step": 0.0}, "step"), ({"h_mu": -1.0}, "h_mu"),
                                          ({"max_leg_growth": 1.0}, "max_leg_growth"),
                                          ({"threads": 0}, "threads")])
def test_bad_solver_options(paper, kwargs, word):
    with pytest.raises(ValueError, match=word):
        ShootingSolver(paper[0], **kwargs)


@pytest.mark.parametrize("continuation", [(0.1, 0.5), (0.5, 0.1, 1.0), (0.0, 1.0), "sometimes"])
def test_bad_continuation(paper, continuation):
    with pytest.raises(ValueError, match="continuation"):
        paper[1].solve(continuation=continuation)


def test_direct_method_converges_to_the_exact_lq_solution_at_fourth_order(model, small):
    """The direct method (Hermite–Simpson collocation, a different discretisation and solver)
    against the same exact linear-quadratic solution: the fitted order of its cost error over
    h = 40, 20, 10 ms is 4 (measured 3.87; the errors 1.7e-4, 6.7e-6, 7.9e-7 stay well above the
    8.5e-8 nonlinear remainder), and at 10 ms its trajectories match (measured Δq_r 3.2e-6,
    q_e 6.0e-5, u 1.8e-3 relative; the bounds are about 3 times those)."""
    ocp, _ = small
    end = np.add(MOVE.start, EPS * np.subtract(MOVE.end, MOVE.start))
    J_exact = exact_lq(model, MOVE.start, end, np.array([0.0]))[0]
    steps = (0.04, 0.02, 0.01)
    sols = [DirectSolver(ocp, step=h).solve() for h in steps]
    assert all(s.converged for s in sols)
    errors = [abs(s.cost / J_exact - 1) for s in sols]
    rate = np.polyfit(np.log2(steps), np.log2(errors), 1)[0]
    assert abs(rate - 4) < 0.3, errors
    s = sols[-1]
    _, x, u, _ = exact_lq(model, MOVE.start, end, s.t)
    N, M = ocp.n_joints, ocp.n_elastic
    assert rel(s.x[:, :N], x[:, :N]) < 1e-5
    assert rel(s.x[:, N:N + M], x[:, N:N + M]) < 2e-4
    assert rel(s.u, u) < 5e-3
