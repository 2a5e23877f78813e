"""simulate(jit=True): the reduced arm's right-hand side (and for BDF its Jacobian) compiled to
C once per model content, cached on disk, against the interpreted equations.

Agreement bound. Both runs integrate the same equations with the same CVODES method, step
controller and tolerances (rtol 1e-10, atol 1e-12); the compiled C evaluates the same SX graph
in the same order with no value-changing flags (-O1 -fno-math-errno), so the right-hand sides
agree to rounding and in practice the runs take the same steps (bitwise equal results). Even if
a rounding difference flipped a step decision, each run stays within its global error of the
exact solution. CVODES's local error test holds each step's error below the weight
w = rtol·|x| + atol, and the global error is that times an error-propagation factor: measured
here against runs at rtol 1e-13, atol 1e-15, 190 w (Adams, open loop, 3.2e-8) and 42 w (BDF,
closed loop, 7.2e-9) at max|x| ≈ 1.7. With G = 1000 (5x margin on the measured factor), each
run is within G·w of the exact solution, so |x_compiled − x_interpreted| ≤ 2·G·w with
w = rtol·max|x| + atol: 3.4e-7 here. (Observed difference: 0.)
"""


import numpy as np
import pytest

from flexmotion.arm import simulation as sim
from flexmotion.arm.links import LinkSpec
from flexmotion.arm.model import ArmModel, ArmOptions
from flexmotion.arm.simulation import JointFeedback, simulate
from flexmotion.arm.verify import pd_gains

# Kim & Lee, Table 1 (2 + 1 modes: a quick build)
LINK1 = LinkSpec(0.75, 1.2e-4, 1.6e-10, 7800.0, 2.1e11, 2.0, 8.0e-4, 0.5, 2.0e-4, n_elements=10, n_modes=2)
LINK2 = LinkSpec(0.75, 0.9e-4, 0.675e-10, 7800.0, 2.1e11, 0.5, 2.0e-4, 0.5, 2.0e-4, n_elements=10, n_modes=1)
RTOL, ATOL, G = 1e-10, 1e-12, 1000.0
T_S = np.array([0.0, 0.2, 0.5, 0.8])
TAU_S = np.array([[0.0, 0.0], [1.5, 0.2], [-1.0, -0.1], [0.0, 0.0]])
Q0 = [-0.5, 1.7]


@pytest.fixture
def sandbox(tmp_path, monkeypatch):
    """Run in an empty working directory with an empty cache; yield both."""
    cwd, cache = tmp_path / "cwd", tmp_path / "cache"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    monkeypatch.setenv("FLEXMOTION_CACHE", str(cache))
    return cwd, cache


def bound(a) -> float:
    x = np.hstack([a.q, a.qd])
    return 2 * G * (RTOL * np.max(np.abs(x)) + ATOL)


def assert_agree(a, b):
    tol = bound(a)
    assert np.max(np.abs(a.q - b.q)) <= tol and np.max(np.abs(a.qd - b.qd)) <= tol
    assert np.max(np.abs(a.tip - b.tip)) <= tol


def test_compiled_adams_open_loop_matches_interpreted_and_is_cached(sandbox):
    cwd, cache = sandbox
    arm = ArmModel([LINK1, LINK2], ArmOptions(static_shapes=()))
    run = dict(rtol=RTOL, atol=ATOL, integrator="adams")
    a = simulate(arm, T_S, TAU_S, Q0, 1.0, 0.01, **run)
    b = simulate(arm, T_S, TAU_S, Q0, 1.0, 0.01, jit=True, **run)
    assert not a.stats["compiled"] and b.stats["compiled"] and b.stats["jit"]
    assert not b.stats["cache_hit"] and b.stats["integrator"] == "adams"
    assert_agree(a, b)
    c = simulate(arm, T_S, TAU_S, Q0, 1.0, 0.01, jit=True, **run)        # loaded in this process
    assert c.stats["cache_hit"] and c.stats["compiled"]
    assert np.array_equal(b.q, c.q)
    sim._COMPILED.clear()                # as a new process: the same model content, found on disk
    d = simulate(ArmModel([LINK1, LINK2], ArmOptions(static_shapes=())), T_S, TAU_S, Q0, 1.0, 0.01, jit=True, **run)
    assert d.stats["cache_hit"] and np.array_equal(b.q, d.q)
    assert list(cwd.iterdir()) == []
    assert [p.suffix for p in cache.iterdir()] == [".so"]


def test_compiled_bdf_with_joint_feedback_matches_interpreted(sandbox):
    cwd, cache = sandbox
    arm = ArmModel([LINK1, LINK2], ArmOptions(static_shapes=()))
    t = np.linspace(0.0, 1.0, 21)
    q_ref = np.array(Q0) + np.outer(0.5 * (1 - np.cos(np.pi * t)), [0.3, -0.2])
    qd_ref = np.outer(0.5 * np.pi * np.sin(np.pi * t), [0.3, -0.2])
    kp, kd = pd_gains(arm, Q0)
    fb = JointFeedback(t, q_ref, qd_ref, kp, kd)
    run = dict(rtol=RTOL, atol=ATOL, integrator="bdf", feedback=fb)
    a = simulate(arm, T_S, 0.2 * TAU_S, Q0, 1.2, 0.01, **run)
    b = simulate(arm, T_S, 0.2 * TAU_S, Q0, 1.2, 0.01, jit=True, **run)
    assert b.stats["compiled"] and not b.stats["cache_hit"] and b.stats["integrator"] == "bdf"
    assert_agree(a, b)
    assert np.max(np.abs(b.q[-1, :2] - q_ref[-1])) < 0.05      # the loop does track
    c = simulate(arm, T_S, 0.2 * TAU_S, Q0, 1.2, 0.01, jit=True, **run)
    assert c.stats["cache_hit"] and np.array_equal(b.q, c.q)
    assert list(cwd.iterdir()) == []
    assert len(list(cache.glob("arm_rhs_jac_*.so"))) == 1


@pytest.mark.parametrize("how", ["no compiler", "build fails"])
def test_without_a_working_compiler_falls_back_with_a_warning(sandbox, monkeypatch, tmp_path, how):
    cwd, _ = sandbox
    if how == "no compiler":
        monkeypatch.delenv("CC", raising=False)
        monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    else:
        monkeypatch.setenv("CC", "false")
    arm = ArmModel([LINK1, LINK2], ArmOptions(static_shapes=()))
    a = simulate(arm, T_S, TAU_S, Q0, 0.3, 0.01, integrator="adams")
    with pytest.warns(RuntimeWarning, match="no compiled right-hand side"):
        b = simulate(arm, T_S, TAU_S, Q0, 0.3, 0.01, integrator="adams", jit=True)
    assert b.stats["jit"] and not b.stats["compiled"] and not b.stats["cache_hit"]
    assert np.array_equal(a.q, b.q)
    assert list(cwd.iterdir()) == []
