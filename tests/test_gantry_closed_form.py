"""Every closed form of Park et al. (2003) against the FE model of the beam core, at a spread
of β and ξ and in the limits β → 0 (pinned–pinned) and β → ∞ (clamped–clamped)."""

import math

import numpy as np
import pytest

from flexmotion.beam import BeamModel, Section
from flexmotion.beam.dynamic_stiffness import exact_frequencies
from flexmotion.gantry import closed_form as cf
from flexmotion.gantry import fe

BETAS = [0.0, 0.05, 0.3, 1.0, 4.0, 50.0, math.inf]
XIS = [0.0, 0.05, 0.2, 0.37, 0.5, 0.81, 1.0]
BEAM = fe.GantryBeam(1.3, Section(EI=4.2e5, mass_per_length=22.0))
L, EI = BEAM.length, BEAM.EI
W_A, P_A = 22.0 * 35.0, 15.0 * 35.0   # inertia loads at 35 m/s²
REL = 1e-8


def close(a, b, rel=REL, scale=1.0):
    """|a − b| ≤ rel·max(|b|, scale): relative, with an absolute floor for quantities that vanish."""
    return abs(a - b) <= rel * max(abs(b), scale)


grid = pytest.mark.parametrize("beta,xi", [(b, x) for b in BETAS for x in XIS])


@grid
def test_inertial_deflection_eq2_against_fe(beta, xi):
    expected = fe.head_displacement(BEAM, beta, xi, W_A, P_A)
    scale = P_A * L**3 / EI
    assert close(float(cf.inertial_deflection(xi, beta, W_A, P_A, L, EI)), expected, scale=scale * 1e-3)


@grid
def test_influence_functions_eqs3_4_against_fe(beta, xi):
    d1, d2 = cf.influence_functions(xi, beta)
    assert close(float(d1), fe.head_displacement(BEAM, beta, xi, e1=1.0), scale=1.0)
    assert close(float(d2), fe.head_displacement(BEAM, beta, xi, e2=1.0), scale=1.0)


@grid
def test_head_error_eq5_against_fe(beta, xi):
    e1, e2 = 13e-6, -31e-6
    expected = fe.head_displacement(BEAM, beta, xi, W_A, P_A, e1, e2)
    assert close(float(cf.head_error(xi, beta, e1, e2, W_A, P_A, L, EI)), expected, scale=1e-6)


@grid
def test_rotational_error_against_fe_slope(beta, xi):
    e1, e2 = 10e-6, 50e-6
    expected = fe.head_rotation(BEAM, beta, xi, e1, e2)
    assert close(float(cf.rotational_error(xi, beta, e1, e2, L)), expected, scale=(e2 - e1) / L)


@grid
def test_joint_moments_eqs11_12_and_reactions_eqs13_14_against_fe(beta, xi):
    m1, m2 = fe.joint_moments(BEAM, beta, xi, W_A, P_A)
    c1, c2 = cf.inertial_joint_moments(xi, beta, W_A, P_A, L)
    scale = P_A * L
    assert close(float(c1), m1, scale=scale) and close(float(c2), m2, scale=scale)
    r1, r2 = fe.joint_reactions(BEAM, beta, xi, W_A, P_A)
    q1, q2 = cf.inertial_reactions(xi, beta, W_A, P_A, L)
    assert close(float(q1), r1, scale=P_A) and close(float(q2), r2, scale=P_A)


@pytest.mark.parametrize("beta", BETAS)
def test_mismatch_moment_eq16_against_fe(beta):
    delta = 200e-6
    m1, m2 = fe.joint_moments(BEAM, beta, 0.3, e1=0.0, e2=delta)
    expected = float(cf.mismatch_moment(beta, delta, EI, L))
    # both joints carry it; with the paper's sign joint 2 takes +M_δ, joint 1 −M_δ
    assert close(m2, expected, scale=6 * EI * delta / L**2) and close(-m1, expected, scale=6 * EI * delta / L**2)


@pytest.mark.parametrize("xi", XIS)
def test_gravity_eqs7_10_against_clamped_fe(xi):
    w_g, P_g = 22.0 * 9.81, 15.0 * 9.81
    m1, m2 = fe.joint_moments(BEAM, math.inf, xi, w_g, P_g)
    r1, r2 = fe.joint_reactions(BEAM, math.inf, xi, w_g, P_g)
    g1, g2 = cf.gravity_moments(xi, w_g, P_g, L)
    q1, q2 = cf.gravity_reactions(xi, w_g, P_g, L)
    assert close(float(g1), m1) and close(float(g2), m2)
    assert close(float(q1), r1) and close(float(q2), r2)


def test_printed_eq2_is_wrong_by_one_over_xi_one_minus_xi():
    """Erratum E3: the printed head term is the true one divided by ξ(1−ξ)."""
    for beta in (0.0, 1.0, math.inf):
        for xi in (0.2, 0.5):
            true = fe.head_displacement(BEAM, beta, xi, 0.0, P_A)
            printed = float(cf.inertial_deflection_printed(xi, beta, 0.0, P_A, L, EI))
            assert printed == pytest.approx(true / (xi * (1 - xi)), rel=1e-9)


def test_limits_are_textbook_pinned_and_clamped_beams():
    """β → 0: simply supported; β → ∞: clamped (Pilkey / Timoshenko formulas)."""
    xi, P, w = 0.3, P_A, W_A
    a, b = xi * L, (1 - xi) * L
    ss = -(P * a**2 * b**2 / (3 * EI * L) + w * a * (L**3 - 2 * L * a**2 + a**3) / (24 * EI))
    cc = -(P * a**3 * b**3 / (3 * EI * L**3) + w * a**2 * b**2 / (24 * EI))
    assert float(cf.inertial_deflection(xi, 0.0, w, P, L, EI)) == pytest.approx(ss, rel=1e-13)
    assert float(cf.inertial_deflection(xi, math.inf, w, P, L, EI)) == pytest.approx(cc, rel=1e-13)
    assert float(cf.inertial_deflection(xi, 1e9, w, P, L, EI)) == pytest.approx(cc, rel=1e-8)
    m1, m2 = cf.inertial_joint_moments(xi, math.inf, w, P, L)
    assert float(m1) == pytest.approx(w * L**2 / 12 + P * a * b**2 / L**2, rel=1e-13)
    assert float(m2) == pytest.approx(w * L**2 / 12 + P * a**2 * b / L**2, rel=1e-13)
    assert float(cf.mismatch_moment(math.inf, 1e-4, EI, L)) == pytest.approx(6 * EI * 1e-4 / L**2)
    assert float(cf.mismatch_moment(0.0, 1e-4, EI, L)) == 0.0


# --- bandwidth -----------------------------------------------------------------------------

@pytest.mark.parametrize("beta", BETAS)
def test_exact_frequency_equation_against_fe(beta):
    exact = [float(cf.natural_frequency(beta, EI, BEAM.mass_per_length, L, n)) for n in (1, 2, 3)]
    fem = fe.frequencies(BEAM, beta, n_modes=3, n_elements=200)
    assert fem == pytest.approx(exact, rel=REL)


def test_exact_eigenvalue_limits():
    assert cf.spring_beam_eigenvalue(0.0, 1) == pytest.approx(np.pi, rel=1e-15)
    assert cf.spring_beam_eigenvalue(0.0, 2) == pytest.approx(2 * np.pi, rel=1e-15)
    cc = [4.730040744862704, 7.853204624095838, 10.995607838001671]
    assert [float(cf.spring_beam_eigenvalue(math.inf, n)) for n in (1, 2, 3)] == pytest.approx(cc, rel=1e-14)
    assert float(cf.spring_beam_eigenvalue(1e12, 1)) == pytest.approx(cc[0], rel=1e-10)
    lam = cf.spring_beam_eigenvalue(np.logspace(-3, 3, 50), 1)
    assert np.all(np.diff(lam) > 0)


@pytest.mark.parametrize("beta", [0.0, 0.2, 1.0, 5.0, math.inf])
@pytest.mark.parametrize("xi", [0.1, 0.37, 0.5])
def test_fe_modes_with_head_mass_against_exact_dynamic_stiffness(beta, xi):
    k = float(cf.joint_stiffness(beta, EI, L))
    exact_model = BeamModel(L, BEAM.section, 1).pin(0).pin(L).rotational_spring(0, k) \
        .rotational_spring(L, k).point_mass(xi * L, 25.0)
    exact = exact_frequencies(exact_model, 3)
    assert fe.frequencies(BEAM, beta, 25.0, xi, 3, 200) == pytest.approx(exact, rel=REL)


def test_harris_eq1_limits_and_accuracy():
    """Eq. (1) is empirical: exact at β → ∞, (2n/(2n+1))² at β = 0, within 2.5 % (n = 1) and
    8.5 % (n = 2, 3) of the exact ratio in between; the paper's Sec. 3 statements hold."""
    beta = np.logspace(-3, 3, 400)
    for n, tol in ((1, 0.025), (2, 0.085), (3, 0.085)):
        assert float(cf.harris_frequency_ratio(math.inf, n)) == pytest.approx(1.0)
        assert float(cf.harris_frequency_ratio(0.0, n)) == pytest.approx((2 * n / (2 * n + 1)) ** 2)
        err = cf.harris_frequency_ratio(beta, n) / cf.exact_frequency_ratio(beta, n) - 1
        assert np.max(np.abs(err)) < tol
    # "the bandwidth will be down over 55 % (β = 0)" and "reduced up to 20 % (β = 2)"
    assert 1 - float(cf.exact_frequency_ratio(0.0)) > 0.55
    assert 1 - float(cf.exact_frequency_ratio(2.0)) == pytest.approx(0.20, abs=0.01)
    # exact pinned/clamped ratio π²/4.730²
    assert float(cf.exact_frequency_ratio(0.0)) == pytest.approx(np.pi**2 / 4.730040744862704**2, rel=1e-14)


def test_functions_broadcast_over_beta_and_xi():
    b = np.array([[0.0], [1.0], [math.inf]])
    x = np.linspace(0, 1, 5)
    assert cf.head_error(x, b, 1e-6, 0, W_A, P_A, L, EI).shape == (3, 5)
    assert cf.joint_torque(x, b, W_A, P_A, 1e-4, EI, L).shape == (3, 5)
    assert cf.spring_beam_eigenvalue(b, 2).shape == (3, 1)


def test_head_position_eq6_and_mismatch_eq17():
    g = np.array([0.1, 0.2])
    e = cf.head_error(0.3, 1.0, 1e-6, -2e-6, W_A, P_A, L, EI)
    assert np.allclose(cf.head_position(g, 0.3, 1.0, 1e-6, -2e-6, W_A, P_A, L, EI), g + e, rtol=0, atol=1e-18)
    assert float(cf.servo_mismatch(0.100, 0.1002)) == pytest.approx(2e-4)


def test_very_stiff_joints_are_clamped_in_fe():
    """β = 1e12 must give the clamped frequencies, not eigensolver noise."""
    clamped = fe.frequencies(BEAM, math.inf, 20.0, 0.5, 3, 100)
    assert fe.frequencies(BEAM, 1e12, 20.0, 0.5, 3, 100) == pytest.approx(clamped, rel=1e-8)
    assert fe.head_displacement(BEAM, 1e12, 0.3, W_A, P_A) == pytest.approx(
        fe.head_displacement(BEAM, math.inf, 0.3, W_A, P_A), rel=1e-8)
