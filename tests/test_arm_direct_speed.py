"""The direct method evaluates f = ẋ of (3.9) and its Jacobians without a symbolic solve of
M_ee (direct._stage_functions and a batched numeric solve): the same values as the symbolic
form (direct.point_function), far fewer instructions, and retargeting still works."""


import numpy as np
import pytest

from flexmotion.arm.direct import DirectSolver, _interpreted, _stage_functions, point_function
from flexmotion.arm.links import LinkSpec
from flexmotion.arm.model import ArmModel, ArmOptions
from flexmotion.arm.ocp import ArmOCP, Weights
from flexmotion.arm.trajectory import StraightPath

LINK1 = LinkSpec(0.75, 1.2e-4, 1.6e-10, 7800.0, 2.1e11, 2.0, 8.0e-4, 0.5, 2.0e-4, n_elements=10, n_modes=2)
LINK2 = LinkSpec(0.75, 0.9e-4, 0.675e-10, 7800.0, 2.1e11, 0.5, 2.0e-4, 0.5, 2.0e-4, n_elements=10, n_modes=1)
START, END, ELBOW = (0.9, 0.3), (0.9, 0.8), (-0.5, 1.8)
PAPER = Weights((1000.0,) * 2, (1000.0,) * 2, (1.0,) * 2)
LINE = StraightPath(START, END, 0.5, 1.0)


def problem(path=LINE, **options):
    model = ArmModel([LINK1, LINK2], ArmOptions(**{"static_shapes": (), **options}))
    return ArmOCP(model, path, PAPER, 0.0, 2.5, ELBOW)


@pytest.mark.parametrize("options, rel", [({}, 1e-10),
                                          ({"gravity": (0.0, -0.5), "static_shapes": ("tip_force",)}, 1e-8)])
def test_two_stages_give_the_symbolic_solves_f_and_jacobians(options, rel):
    """At random states, controls and reference data (the nodes and midpoints of a solver),
    stage 1 + solve + stage 2 reproduce f, ∂f/∂x, ∂f/∂u, r, ∂r/∂x, ∂r/∂u of point_function.
    With a static shape M_ee has cond ~3e4, and CasADi's symbolic solve then loses digits
    (∂f/∂u off by 3e-10 from an exact solve of the same M_ee, M_er; LAPACK's by 3e-14),
    hence the looser bound."""
    ocp = problem(**options)
    solver = DirectSolver(ocp, 0.25, compiled=False)
    rng = np.random.default_rng(1)
    n = 2 * solver.K + 1
    X = 1e-2 * rng.standard_normal((n, ocp.nx))
    U = rng.standard_normal((n, ocp.nu))
    P = solver._p_points
    F, R, M_ee = solver._stage1(_interpreted(solver._functions["value"].map(n)), X, U, P)
    A, B, Rx, Ru = solver._stage2(X, U, P, F[:, solver._i_acc:], M_ee)
    ref = [o.full() for o in point_function(ocp).map(n)(X.T, U.T, P.T)]
    nx, nu, nr = ocp.nx, ocp.nu, R.shape[1]
    blocks = lambda o, cols: o.reshape(-1, n, cols).transpose(1, 0, 2)        # noqa: E731
    f, fx, fu, r, rx, ru = ref
    for mine, theirs in [(F, f.T), (R, r.T), (A, blocks(fx, nx)), (B, blocks(fu, nu)),
                         (Rx, blocks(rx, nx)), (Ru, blocks(ru, nu))]:
        assert mine.shape == theirs.shape
        assert np.abs(mine - theirs).max() <= rel * (1 + np.abs(theirs).max())
    assert nr == ocp.sym["residual"].shape[0]
    # the batched solve itself: M_ee ∂q̈_e/∂u = −M_er to rounding (∂g/∂u = M_er)
    M_er = solver._jac(X, U, P, F[:, solver._i_acc:])[1].reshape(n, nu, -1).transpose(0, 2, 1)
    assert np.abs(M_ee @ B[:, solver._i_acc:] + M_er).max() <= 1e-13 * np.abs(M_er).max()


def test_no_symbolic_inverse_the_jacobians_are_far_smaller():
    """With static shapes (4 elastic coordinates, 6 in all) the stage functions together are
    a fraction of the symbolic form's size."""
    ocp = problem(static_shapes=("tip_force",))
    value, jac = _stage_functions(ocp)
    assert value.n_instructions() + jac.n_instructions() < 0.6 * point_function(ocp).n_instructions()


def test_retargeted_solver_solves_the_new_path_as_a_fresh_one():
    ocp = problem()
    solver = DirectSolver(ocp, 0.02, compiled=False)
    first = solver.solve()
    other = ocp.with_path(StraightPath(START, (0.85, 0.75), 0.5, 1.0))
    solver.retarget(other)
    again = solver.solve()
    fresh = DirectSolver(other, 0.02, compiled=False).solve()
    assert first.converged and again.converged and fresh.converged
    assert again.cost == pytest.approx(fresh.cost, rel=1e-12) and abs(again.cost - first.cost) > 1e-6 * first.cost
    assert np.abs(again.x - fresh.x).max() < 1e-12


def test_compiled_and_interpreted_agree(tmp_path, monkeypatch):
    monkeypatch.setenv("FLEXMOTION_CACHE", str(tmp_path))
    ocp = problem(gravity=(0.0, -0.5))
    c = DirectSolver(ocp, 0.02, compiled=True)
    i = DirectSolver(ocp, 0.02, compiled=False)
    assert c.compiled and not c.reused_build and not i.compiled
    sc, si = c.solve(), i.solve()
    assert sc.converged and si.converged and sc.status == si.status == "converged"
    assert sc.cost == pytest.approx(si.cost, rel=1e-12) and np.abs(sc.x - si.x).max() < 1e-10
    assert set(sc.info) == {"intervals", "step_s", "compiled", "reused_build", "z"}
