"""The flexible-arm model against independent references: a closed-form rigid two-link arm,
energy conservation, and cantilever theory for a single link."""

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexmotion.arm.links import LinkSpec, reduce_link
from flexmotion.arm.model import ArmModel, ArmOptions
from flexmotion.arm.simulation import simulate

# Kim & Lee, Table 1
LINK1 = LinkSpec(0.75, 1.2e-4, 1.6e-10, 7800.0, 2.1e11, 2.0, 8.0e-4, 0.5, 2.0e-4, n_elements=10, n_modes=2)
LINK2 = LinkSpec(0.75, 0.9e-4, 0.675e-10, 7800.0, 2.1e11, 0.5, 2.0e-4, 0.5, 2.0e-4, n_elements=10, n_modes=1)


def rigid_two_link(l1: LinkSpec, l2: LinkSpec, g=(0.0, 0.0)):
    """Closed-form rigid two-link arm with uniform links, hubs and tip masses (textbook
    Lagrangian, relative angles): returns M(q), c(q, q̇) (Coriolis/centrifugal + gravity)."""
    a = l1.length
    s1 = l1.mass_per_length * a**2 / 2 + l1.tip_mass * a
    I1 = l1.mass_per_length * a**3 / 3 + l1.tip_mass * a**2 + l1.hub_inertia + l1.tip_inertia
    m2 = l2.hub_mass + l2.mass_per_length * l2.length + l2.tip_mass
    s2 = l2.mass_per_length * l2.length**2 / 2 + l2.tip_mass * l2.length
    I2 = l2.mass_per_length * l2.length**3 / 3 + l2.tip_mass * l2.length**2 + l2.hub_inertia + l2.tip_inertia
    gx, gy = g

    def M(q):
        c = math.cos(q[1])
        m11 = I1 + I2 + m2 * a**2 + 2 * s2 * a * c
        m12 = I2 + s2 * a * c
        return np.array([[m11, m12], [m12, I2]])

    def c(q, qd):
        sn = math.sin(q[1])
        h = s2 * a * sn
        t1, t12 = q[0], q[0] + q[1]
        # gravity: V = −g·(s1 u(θ1) + m2 a u(θ1) + s2 u(θ1+θ2)), u(θ) = (cos θ, sin θ)
        dV1 = -(gx * (-(s1 + m2 * a) * math.sin(t1) - s2 * math.sin(t12))
                + gy * ((s1 + m2 * a) * math.cos(t1) + s2 * math.cos(t12)))
        dV2 = -(gx * (-s2 * math.sin(t12)) + gy * (s2 * math.cos(t12)))
        return np.array([-h * (2 * qd[0] * qd[1] + qd[1] ** 2) + dV1, h * qd[0] ** 2 + dV2])

    return M, c


@pytest.mark.parametrize("foreshortening", [True, False])
@pytest.mark.parametrize("gravity", [(0.0, 0.0), (0.0, -9.81)])
def test_rigid_part_of_the_equations_is_the_rigid_two_link_arm(foreshortening, gravity):
    """At q_e = q̇_e = q̈_e = 0 the joint equation (2.1) is the rigid arm's, for any E."""
    arm = ArmModel([LINK1, LINK2], ArmOptions(static_shapes=(), foreshortening=foreshortening, gravity=gravity))
    M, c = rigid_two_link(LINK1, LINK2, gravity)
    rng = np.random.default_rng(3)
    for _ in range(5):
        qr, qdr, qddr = rng.normal(size=(3, 2))
        q = np.concatenate([qr, np.zeros(3)])
        qd = np.concatenate([qdr, np.zeros(3)])
        qdd = np.concatenate([qddr, np.zeros(3)])
        tau = arm.inverse(q, qd, qdd).full().ravel()
        assert tau == pytest.approx(M(qr) @ qddr + c(qr, qdr), rel=1e-12, abs=1e-12)
        assert arm.mass_matrix(q).full()[:2, :2] == pytest.approx(M(qr), rel=1e-12)


def test_stiff_links_simulate_as_the_rigid_arm():
    """E → ∞: the forward simulation tends to the rigid arm's (E × 10⁶ here). The links' modes
    are then at tens of kHz; a heavy modal damping (it acts on the elastic coordinates alone,
    so the rigid limit is the same) keeps CVODES from resolving their undamped ringing, which
    took 18 s for the same answer to 1e-8 rad."""
    stiff = [dataclasses.replace(s, modulus=s.modulus * 1e6) for s in (LINK1, LINK2)]
    arm = ArmModel(stiff, ArmOptions(static_shapes=(), damping_ratio=0.9))
    t_s = np.array([0.0, 0.3, 0.6, 1.0])
    tau_s = np.array([[0.0, 0.0], [2.0, -0.5], [-1.0, 0.8], [0.0, 0.0]])
    res = simulate(arm, t_s, tau_s, [0.2, 0.9], 1.0, 0.05, rtol=1e-10, atol=1e-12)
    M, c = rigid_two_link(LINK1, LINK2)

    def rhs(t, x):
        tau = np.array([np.interp(t, t_s, tau_s[:, j]) for j in range(2)])
        return np.concatenate([x[2:], np.linalg.solve(M(x[:2]), tau - c(x[:2], x[2:]))])

    ref = solve_ivp(rhs, (0, 1.0), [0.2, 0.9, 0, 0], t_eval=res.t, rtol=1e-11, atol=1e-12, max_step=0.01)
    assert np.max(np.abs(res.q[:, :2] - ref.y[:2].T)) < 1e-5
    assert np.max(np.abs(res.q[:, 2:])) < 1e-7


def test_undamped_free_motion_conserves_energy():
    arm = ArmModel([LINK1, LINK2], ArmOptions(static_shapes=()))
    t_end = 5.0
    res = simulate(arm, [0.0], [[0.0, 0.0]], [0.3, 0.8], t_end, 0.01, rtol=1e-10, atol=1e-13,
                   qe0=[0.004, -0.0005, 0.003], qd0=[1.5, -2.0, 0.0, 0.0, 0.0])
    E = np.array([sum(float(v) for v in arm.energy(q, qd)) for q, qd in zip(res.q, res.qd)])
    drift = np.max(np.abs(E - E[0])) / E[0]
    assert drift < 1e-7, drift


def test_single_link_modes_are_cantilever_theory():
    """A link alone, clamped: its reduced model reproduces the cantilever with a tip mass,
    1 + cos λ cosh λ + r λ (cos λ sinh λ − sin λ cosh λ) = 0, r = M_t/(ρAl)."""
    from scipy.optimize import brentq
    spec = dataclasses.replace(LINK2, tip_inertia=0.0, n_elements=40, n_modes=1)
    lm = reduce_link(spec, "loaded", (spec.tip_mass, 0.0))
    r = spec.tip_mass / (spec.mass_per_length * spec.length)

    def frequency_equation(x):      # cantilever with a tip mass ratio r, no tip inertia
        return 1 + np.cos(x) * np.cosh(x) + r * x * (np.cos(x) * np.sinh(x) - np.sin(x) * np.cosh(x))

    lam = brentq(frequency_equation, 0.3, 1.875)
    f_exact = lam**2 * math.sqrt(spec.EI / (spec.mass_per_length * spec.length**4)) / (2 * math.pi)
    f_modal = math.sqrt(lm.K[0, 0] / lm.Mphi[0, 0]) / (2 * math.pi)
    assert f_modal == pytest.approx(f_exact, rel=1e-8)


def test_partitioned_form_and_kinematics():
    arm = ArmModel([LINK1, LINK2], ArmOptions(static_shapes=()))
    q = np.array([0.4, -0.7, 0.0, 0.0, 0.0])
    tip = arm.tip(q).full().ravel()
    expect = [0.75 * math.cos(0.4) + 0.75 * math.cos(-0.3), 0.75 * math.sin(0.4) + 0.75 * math.sin(-0.3)]
    assert tip == pytest.approx(expect, rel=1e-14)
    M = arm.mass_matrix(q).full()
    assert np.allclose(M, M.T) and np.all(np.linalg.eigvalsh(M) > 0)
    # γ = J̇ q̇ against a finite difference of J q̇ along the motion
    qd = np.array([0.3, 0.5, 0.1, -0.2, 0.05])
    h = 1e-6
    Jr, Je = arm.tip_jacobian(q)
    Jr2, Je2 = arm.tip_jacobian(q + h * qd)
    J, J2 = np.hstack([Jr.full(), Je.full()]), np.hstack([Jr2.full(), Je2.full()])
    fd = (J2 - J) @ qd / h
    assert arm.gamma(q, qd).full().ravel() == pytest.approx(fd, rel=1e-4, abs=1e-8)


def test_bdf_and_adams_integrators_agree():
    arm = ArmModel([LINK1, LINK2], ArmOptions(static_shapes=()))
    t_s = np.array([0.0, 0.2, 0.5, 0.8])
    tau_s = np.array([[0.0, 0.0], [1.5, 0.2], [-1.0, -0.1], [0.0, 0.0]])
    a = simulate(arm, t_s, tau_s, [-0.5, 1.7], 1.0, 0.01, integrator="adams")
    b = simulate(arm, t_s, tau_s, [-0.5, 1.7], 1.0, 0.01, integrator="bdf", rtol=1e-10, atol=1e-12)
    assert a.stats["integrator"] == "adams" and b.stats["integrator"] == "bdf"
    assert np.max(np.abs(a.tip - b.tip)) < 1e-7


def test_jit_compiled_equations_give_the_same_motion():
    arm = ArmModel([LINK1, LINK2], ArmOptions(static_shapes=()))
    t_s = np.array([0.0, 0.2, 0.5])
    tau_s = np.array([[0.0, 0.0], [1.0, 0.1], [0.0, 0.0]])
    a = simulate(arm, t_s, tau_s, [-0.5, 1.7], 0.5, 0.01)
    b = simulate(arm, t_s, tau_s, [-0.5, 1.7], 0.5, 0.01, jit=True)
    assert b.stats["jit"] and np.max(np.abs(a.q - b.q)) < 1e-9


def test_modal_damping_ratio_is_each_links_own():
    """ζ applies to each link's clamped modes: a one-link arm with its joint held (the e
    equations alone) shows exactly that ratio in every kept mode."""
    spec = dataclasses.replace(LINK1, n_modes=2)
    zeta = 0.05
    arm = ArmModel([spec], ArmOptions(static_shapes=(), damping_ratio=zeta))
    M = arm.mass_matrix(np.zeros(arm.n)).full()[1:, 1:]
    n = arm.n_elastic
    A = np.block([[np.zeros((n, n)), np.eye(n)],
                  [-np.linalg.solve(M, arm.K_ee), -np.linalg.solve(M, arm.B_ee)]])
    lam = np.linalg.eigvals(A)
    ratios = -lam.real / np.abs(lam)
    assert ratios == pytest.approx(np.full(2 * n, zeta), rel=1e-9)
