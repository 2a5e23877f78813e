"""Inverse kinematics by optimal control (Kim & Lee Sec. 3) and the direct method, against
independent references: closed forms (Eq. 3.8, a cantilever under gravity), IPOPT on an
independently written transcription, and forward simulation by CVODES."""

import dataclasses

import casadi as ca
import numpy as np
import pytest

from flexmotion.arm.direct import DirectSolver
from flexmotion.arm.links import LinkSpec
from flexmotion.arm.model import ArmModel, ArmOptions
from flexmotion.arm.ocp import ArmOCP, Weights, cost_of, interpolate, static_pose
from flexmotion.arm.simulation import simulate
from flexmotion.arm.trajectory import PolylinePath, SplinePath, StraightPath

LINK1 = LinkSpec(0.75, 1.2e-4, 1.6e-10, 7800.0, 2.1e11, 2.0, 8.0e-4, 0.5, 2.0e-4, n_elements=10, n_modes=2)
LINK2 = LinkSpec(0.75, 0.9e-4, 0.675e-10, 7800.0, 2.1e11, 0.5, 2.0e-4, 0.5, 2.0e-4, n_elements=10, n_modes=1)
START, END, ELBOW = (0.9, 0.3), (0.9, 0.8), (-0.5, 1.8)
PAPER = Weights((1000.0,) * 2, (1000.0,) * 2, (1.0,) * 2)


def paper_problem(weights=PAPER, links=(LINK1, LINK2), t_end=2.5, **options):
    model = ArmModel(list(links), ArmOptions(**{"static_shapes": (), **options}))
    return ArmOCP(model, StraightPath(START, END, 0.5, 1.0), weights, 0.0, t_end, ELBOW)


@pytest.fixture(scope="module")
def paper():
    ocp = paper_problem()
    solver = DirectSolver(ocp, 0.01, compiled=False)
    return ocp, solver, solver.solve()


def test_weights_from_tolerances_are_eq_3_8():
    w = Weights.from_tolerances(2.5, 20e-6, 1e-3, 10.0, 2)
    assert w.position == pytest.approx((1 / (2.5 * 4e-10),) * 2)
    assert w.velocity == pytest.approx((1 / (2.5 * 1e-6),) * 2)
    assert w.control == pytest.approx((1 / (2.5 * 100.0),) * 2)


def test_static_pose_is_the_models_static_equilibrium_with_the_tip_on_target():
    """(2.6) solved as one Newton system equals the model's own static equilibrium (a
    separate solver, checked against cantilever theory in test_arm_model) at the joint angles
    it finds, and puts the sagged tip exactly on the target: the joints turn up to lift it."""
    model = ArmModel([LINK1, LINK2], ArmOptions(static_shapes=(), gravity=(0.0, -0.5)))
    target = np.array(START)
    q_r, q_e = static_pose(model, target, ELBOW)
    assert np.allclose(q_e, model.static_equilibrium(q_r), rtol=1e-9, atol=1e-15)
    assert np.allclose(model.tip(np.concatenate([q_r, q_e])).full().ravel(), target, atol=1e-12)
    from flexmotion.arm.trajectory import rigid_ik
    rigid = rigid_ik(model, target, ELBOW)
    sagged = model.tip(np.concatenate([rigid, model.static_equilibrium(rigid)])).full().ravel()
    assert np.linalg.norm(sagged - target) > 1e-3                # without the correction it sags


def test_boundary_states_are_static_equilibria():
    ocp = paper_problem(gravity=(0.0, -0.5))
    m, N = ocp.model, ocp.n_joints
    for t, x in ((ocp.t_start, ocp.x_start), (ocp.t_end, ocp.x_end)):
        p = ocp.reference([t])[0]
        q = np.concatenate([p[:N] + x[:N], x[N:N + m.n_elastic]])
        assert np.abs(m.elastic_force(q).full().ravel()[N:]).max() < 1e-9
        assert np.allclose(m.tip(q).full().ravel(), p[3 * N:3 * N + 2], atol=1e-12)
        assert np.all(x[N + m.n_elastic:] == 0)
        assert np.abs(x[N:N + m.n_elastic]).max() > 1e-5           # the links do sag


@pytest.mark.parametrize("cls", [PolylinePath, SplinePath])
def test_paths_through_via_points_rest_at_both_ends_and_are_smooth(cls):
    pts = [(0.9, 0.3), (1.0, 0.5), (0.8, 0.7), (0.9, 0.8)]
    path = cls(pts, 0.5, 1.0)
    t = np.linspace(0.0, 2.0, 20001)
    pos, vel, acc = path(t)
    assert np.allclose(pos[t <= 0.5], pts[0]) and np.allclose(pos[t >= 1.5], pts[-1])
    assert np.abs(vel[(t <= 0.5) | (t >= 1.5)]).max() == 0.0
    h = t[1] - t[0]
    assert np.abs(np.gradient(pos, h, axis=0) - vel)[1:-1].max() < 1e-3 * np.abs(vel).max()
    assert np.abs(np.gradient(vel, h, axis=0) - acc)[2:-2].max() < 2e-2 * np.abs(acc).max()
    # every via point is on the path
    for p in pts[1:-1]:
        assert np.linalg.norm(pos - p, axis=1).min() < 1e-4


def test_direct_converges_and_the_torques_reproduce_it_in_simulation(paper):
    """CVODES (an independent integrator with error control) driven open loop by the
    inverse-dynamics torques (Sec. 3.6) retraces the optimised tip to within a micrometre."""
    ocp, solver, sol = paper
    assert sol.converged and sol.iterations <= 10
    t = np.linspace(0.0, 2.5, 2501)
    H = ocp.evaluate(t, *interpolate(ocp, sol, t))
    q0 = H["q"][0]
    sim = simulate(ocp.model, t, H["tau"], q0[:2], 2.5, 0.005, qe0=q0[2:], rtol=1e-10, atol=1e-12)
    Hs = ocp.evaluate(sim.t, *interpolate(ocp, sol, sim.t))
    assert np.linalg.norm(sim.tip - Hs["tip"], axis=1).max() < 1e-6
    assert np.abs(sim.q - Hs["q"]).max() < 1e-6


def test_boundary_conditions_hold_and_the_joints_rest_at_the_ends(paper):
    ocp, _, sol = paper
    assert np.allclose(sol.x[0], ocp.x_start, atol=1e-12) and np.allclose(sol.x[-1], ocp.x_end, atol=1e-12)


def ipopt_hermite_simpson(ocp, t):
    """The same transcription on the nodes ``t``, written out independently and symbolically,
    solved by IPOPT with the exact Hessian: (cost, X, U, success). Also the baseline of
    benchmarks/arm_ocp.py."""
    nx, nu, K = ocp.nx, ocp.nu, len(t) - 1
    half = np.empty(2 * K + 1)
    half[::2], half[1::2] = t, (t[:-1] + t[1:]) / 2
    p = ocp.reference(half)
    z = ca.MX.sym("z", (nx + nu) * (K + 1))
    Z = ca.reshape(z, nx + nu, K + 1)                # column k = (x_k, u_k)
    X, U = Z[:nx, :], Z[nx:, :]
    f, L = ocp.ode, lambda x, u, pp: 0.5 * ca.sumsqr(ocp.residual(x, u, pp))
    J, g = 0, [X[:, 0] - ocp.x_start, X[:, K] - ocp.x_end]
    for k in range(K):
        h = t[k + 1] - t[k]
        fa, fb = f(X[:, k], U[:, k], p[2 * k]), f(X[:, k + 1], U[:, k + 1], p[2 * k + 2])
        xm = (X[:, k] + X[:, k + 1]) / 2 + h / 8 * (fa - fb)
        um = (U[:, k] + U[:, k + 1]) / 2
        g.append(X[:, k + 1] - X[:, k] - h / 6 * (fa + 4 * f(xm, um, p[2 * k + 1]) + fb))
        J += h / 6 * (L(X[:, k], U[:, k], p[2 * k]) + 4 * L(xm, um, p[2 * k + 1])
                      + L(X[:, k + 1], U[:, k + 1], p[2 * k + 2]))
    nlp = ca.nlpsol("hs", "ipopt", {"x": z, "f": J, "g": ca.vertcat(*g)},
                    {"ipopt.print_level": 0, "print_time": False, "ipopt.tol": 1e-12})
    out = nlp(x0=np.zeros(z.shape[0]), lbg=0, ubg=0)
    Z = out["x"].full().reshape(K + 1, nx + nu)
    return float(out["f"]), Z[:, :nx], Z[:, nx:], nlp.stats()["success"]


@pytest.mark.slow
def test_gauss_newton_sqp_reaches_ipopts_optimum_of_the_same_transcription():
    """IPOPT (exact Hessian, interior point) on an independent symbolic writing of the
    Hermite–Simpson NLP: same cost and trajectories."""
    ocp = paper_problem()
    solver = DirectSolver(ocp, 0.047, compiled=False)      # uneven pieces: 0.5 s, 1 s, 1 s
    sol = solver.solve()
    J, X, U, ok = ipopt_hermite_simpson(ocp, solver.t)
    assert ok and sol.converged
    assert sol.cost == pytest.approx(J, rel=1e-9)
    assert np.abs(sol.x - X).max() < 1e-7 * np.abs(X).max()
    assert np.abs(sol.u - U).max() < 1e-6 * np.abs(U).max()


def test_cost_and_solution_converge_with_the_step(paper):
    """Hermite–Simpson is fourth order: the step from 10 ms to 5 ms moves the cost by ~1e-6
    relative, and the cost of the dense solution agrees with the quadrature."""
    ocp, _, coarse = paper
    fine = DirectSolver(ocp, 0.005, compiled=False).solve()
    assert fine.cost == pytest.approx(coarse.cost, rel=1e-5)
    t = np.linspace(0.0, 2.5, 5001)
    assert cost_of(ocp, t, *interpolate(ocp, fine, t)) == pytest.approx(fine.cost, rel=1e-5)
    xc, _ = interpolate(ocp, coarse, t)
    xf, _ = interpolate(ocp, fine, t)
    assert np.abs(xc - xf).max() < 1e-3 * np.abs(xf).max()


def test_tighter_weights_track_better_and_stiff_links_need_no_correction():
    """Raising A/B drives the tip error down; with links 10⁴ times stiffer the rigid IK is
    nearly exact, so the optimum is nearly the rigid trajectory (Δq_r, q_e, cost → 0)."""
    tight = Weights((1e10,) * 2, (1e6,) * 2, (1e-2,) * 2)
    errs, costs = [], []
    for w in (PAPER, tight):
        ocp = paper_problem(w)
        sol = DirectSolver(ocp, 0.01, compiled=False).solve()
        H = ocp.evaluate(sol.t, sol.x, sol.u)
        errs.append(np.linalg.norm(H["tip"] - H["desired"], axis=1).max())
        costs.append(sol.cost)
    assert errs[1] < 1e-3 * errs[0]
    stiff = [dataclasses.replace(s, modulus=s.modulus * 1e4) for s in (LINK1, LINK2)]
    ocp = paper_problem(links=stiff)
    sol = DirectSolver(ocp, 0.01, compiled=False).solve()
    H = ocp.evaluate(sol.t, sol.x, sol.u)
    # deflections scale as 1/E: the tip error falls from millimetres to a few micrometres
    assert np.abs(sol.x[:, :2]).max() < 1e-4 and np.linalg.norm(H["tip"] - H["desired"], axis=1).max() < 1e-5
    assert sol.converged and sol.cost < 1e-4 * costs[0]


def test_compiled_build_gives_the_same_solution_and_is_cached(paper, tmp_path, monkeypatch):
    monkeypatch.setenv("FLEXMOTION_CACHE", str(tmp_path))
    ocp, _, ref = paper
    first = DirectSolver(ocp, 0.01, compiled=True)
    again = DirectSolver(ocp, 0.01, compiled=True)
    assert first.compiled and not first.reused_build and again.reused_build
    sol = again.solve()
    assert sol.cost == pytest.approx(ref.cost, rel=1e-12)
    assert np.abs(sol.x - ref.x).max() < 1e-10


def test_iteration_limit_is_reported_as_not_converged():
    ocp = paper_problem()
    sol = DirectSolver(ocp, 0.02, compiled=False).solve(max_iter=1)
    assert not sol.converged and sol.status == "iteration limit" and sol.residual > 1e-8


def test_grid_puts_every_break_on_a_node_with_even_pieces():
    from flexmotion.arm.direct import grid
    t = grid(0.0, 2.5, 0.0047, (0.5, 1.5, 3.0))
    assert t[0] == 0.0 and t[-1] == 2.5 and np.diff(t).max() <= 0.0047 + 1e-15
    for b in (0.5, 1.5):
        assert np.min(np.abs(t - b)) < 1e-15
    pieces = [np.diff(t[(t >= a - 1e-12) & (t <= b + 1e-12)]) for a, b in ((0, 0.5), (0.5, 1.5), (1.5, 2.5))]
    assert all(np.ptp(h) < 1e-12 for h in pieces)
