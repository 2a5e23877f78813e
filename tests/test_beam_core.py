"""Beam core against exact solutions: textbook statics, exact frequencies, convergence rate."""

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from flexmotion.beam import BeamModel, BeamModelError, Material, Section, elements
from flexmotion.beam.dynamic_stiffness import clamped_count, exact_frequencies, segment_dynamic_stiffness

SEC = Section(EI=2.5e5, mass_per_length=12.0)
L = 1.4


def _roots(fun, brackets):
    return np.array([brentq(fun, a, b, xtol=1e-15) for a, b in brackets])


# exact eigenvalues λ (ω = λ² √(EI/(m L⁴))) from the textbook frequency equations
LAMBDA_CC = _roots(lambda x: np.cos(x) * np.cosh(x) - 1, [(4, 5), (7, 8), (10.5, 11.5)])
LAMBDA_CF = _roots(lambda x: np.cos(x) * np.cosh(x) + 1, [(1, 2.5), (4, 5), (7, 8.5)])
LAMBDA_SS = np.pi * np.arange(1, 4)


def omega(lam):
    return lam**2 * math.sqrt(SEC.EI / (SEC.mass_per_length * L**4))


def test_textbook_eigenvalues():
    # guard the references themselves against a typo in the brackets
    assert LAMBDA_CC == pytest.approx([4.730040745, 7.853204624, 10.995607838], rel=1e-9)
    assert LAMBDA_CF == pytest.approx([1.875104069, 4.694091133, 7.854757438], rel=1e-9)


@pytest.mark.parametrize("case", ["clamped-clamped", "clamped-free", "pinned-pinned"])
def test_frequency_convergence_rate_is_four(case):
    """Hermite cubics with consistent mass: frequency error ∝ h⁴ (fitted rate within 0.1)."""
    lam = {"clamped-clamped": LAMBDA_CC, "clamped-free": LAMBDA_CF, "pinned-pinned": LAMBDA_SS}[case]
    ns = np.array([8, 16, 32, 64])
    errs = []
    for n in ns:
        m = BeamModel(L, SEC, int(n))
        if case == "clamped-clamped":
            m.clamp(0).clamp(L)
        elif case == "clamped-free":
            m.clamp(0)
        else:
            m.pin(0).pin(L)
        w = m.modes(3).omega
        errs.append(abs(w / omega(lam) - 1))
    errs = np.array(errs)
    for mode in range(3):
        rate = np.polyfit(np.log(L / ns), np.log(errs[:, mode]), 1)[0]
        assert abs(rate - 4) < 0.1, (mode, rate)


def test_fine_mesh_frequencies_exact_to_1e8():
    m = BeamModel(L, SEC, 200).clamp(0).clamp(L)
    assert np.max(np.abs(m.modes(3).omega / omega(LAMBDA_CC) - 1)) < 1e-8


def test_static_textbook_cases():
    EI = SEC.EI
    # simply supported, point load P at a: w(a) = −P a² b² / (3 EI L), reactions P b/L, P a/L
    a, P = 0.45, 1200.0
    s = BeamModel(L, SEC, 5).pin(0).pin(L).point_load(a, force=-P).static()
    b = L - a
    assert s.deflection(a)[0] == pytest.approx(-P * a**2 * b**2 / (3 * EI * L), rel=1e-12)
    assert s.support_force(0) == pytest.approx(P * b / L, rel=1e-12)
    assert s.support_force(L) == pytest.approx(P * a / L, rel=1e-12)
    # cantilever, tip force and tip moment: w = P L³/3EI + M L²/2EI, θ = P L²/2EI + M L/EI
    F, M = 300.0, 45.0
    s = BeamModel(L, SEC, 3).clamp(0).point_load(L, force=F, moment=M).static()
    assert s.deflection(L)[0] == pytest.approx(F * L**3 / (3 * EI) + M * L**2 / (2 * EI), rel=1e-12)
    assert s.slope(L)[0] == pytest.approx(F * L**2 / (2 * EI) + M * L / EI, rel=1e-12)
    assert s.support_moment(0) == pytest.approx(-(F * L + M), rel=1e-12)
    # clamped–clamped, uniform load: midspan w = q L⁴/384EI, end moments q L²/12
    q = -800.0
    s = BeamModel(L, SEC, 4).clamp(0).clamp(L).distributed_load(q).static()
    assert s.deflection(L / 2)[0] == pytest.approx(q * L**4 / (384 * EI), rel=1e-12)
    assert s.support_moment(0) == pytest.approx(-q * L**2 / 12, rel=1e-12)
    # propped cantilever with prescribed prop displacement δ: prop force 3 EI δ / L³
    d = 2e-4
    s = BeamModel(L, SEC, 6).clamp(0).pin(L, displacement=d).static()
    assert s.support_force(L) == pytest.approx(3 * EI * d / L**3, rel=1e-12)
    # cantilever on a tip spring k: tip deflection F/(k + 3EI/L³)
    k = 5e5
    s = BeamModel(L, SEC, 6).clamp(0).translational_spring(L, k).point_load(L, force=F).static()
    assert s.deflection(L)[0] == pytest.approx(F / (k + 3 * EI / L**3), rel=1e-12)
    assert s.support_force(L) == pytest.approx(-k * s.deflection(L)[0], rel=1e-12)


def test_rotational_spring_limits():
    P, a = 500.0, 0.6
    def w(k):
        return BeamModel(L, SEC, 4).pin(0).pin(L).rotational_spring(0, k).rotational_spring(L, k) \
            .point_load(a, force=-P).static().deflection(a)[0]
    b = L - a
    assert w(0.0) == pytest.approx(-P * a**2 * b**2 / (3 * SEC.EI * L), rel=1e-12)
    assert w(math.inf) == pytest.approx(-P * a**3 * b**3 / (3 * SEC.EI * L**3), rel=1e-12)
    assert w(1e16) == pytest.approx(w(math.inf), rel=1e-7)


def test_dynamic_stiffness_tends_to_fe_matrices():
    Le = 0.3
    K = elements.stiffness(SEC.EI, [Le])[0]
    M = elements.consistent_mass(SEC.mass_per_length, [Le])[0]
    w = 3.0
    D = segment_dynamic_stiffness(SEC.EI, SEC.mass_per_length, Le, w)
    assert np.max(np.abs(D - (K - w**2 * M))) < 1e-9 * np.max(np.abs(K))


def test_wittrick_williams_count_matches_clamped_roots():
    for lam in np.linspace(0.1, 12.0, 300):
        w = omega(lam)  # for the whole beam L the segment λ equals lam
        assert clamped_count(SEC.EI, SEC.mass_per_length, L, w) == int(np.sum(LAMBDA_CC < lam))  # 4th root 14.14


def test_exact_frequencies_textbook_and_tip_mass():
    cf = BeamModel(L, SEC, 1).clamp(0)
    assert exact_frequencies(cf, 3) == pytest.approx(omega(LAMBDA_CF) / (2 * np.pi), rel=1e-11)
    ss = BeamModel(L, SEC, 1).pin(0).pin(L)
    assert exact_frequencies(ss, 3) == pytest.approx(omega(LAMBDA_SS) / (2 * np.pi), rel=1e-11)
    # cantilever with tip mass Mt: 1 + cos λ cosh λ + (Mt/mL) λ (cos λ sinh λ − sin λ cosh λ) = 0
    ratio = 0.8
    def frequency_equation(x):
        return 1 + np.cos(x) * np.cosh(x) + ratio * x * (np.cos(x) * np.sinh(x) - np.sin(x) * np.cosh(x))
    lam1 = brentq(frequency_equation, 0.5, 1.875)
    tip = BeamModel(L, SEC, 200).clamp(0).point_mass(L, ratio * SEC.mass_per_length * L)
    assert exact_frequencies(tip, 1)[0] == pytest.approx(omega(lam1) / (2 * np.pi), rel=1e-11)
    assert tip.modes(1).frequencies_hz[0] == pytest.approx(omega(lam1) / (2 * np.pi), rel=1e-10)


def test_point_mass_fe_against_exact():
    for x in (0.2, 0.7, 1.05):
        m = BeamModel(L, SEC, 200).pin(0).pin(L).rotational_spring(0, 2e5).point_mass(x, 9.0, 0.02)
        assert m.modes(3).frequencies_hz == pytest.approx(exact_frequencies(m, 3), rel=1e-8)


def test_mode_shapes_are_mass_normalised():
    m = BeamModel(L, SEC, 30).clamp(0).point_mass(L, 3.0)
    sol = m.modes(3)
    free = np.setdiff1d(np.arange(sol.assembly.M.shape[0]), list(sol.assembly.fixed))
    G = sol.shapes[free].T @ sol.assembly.M[np.ix_(free, free)] @ sol.shapes[free]
    assert np.allclose(G, np.eye(3), atol=1e-10)


def test_mesh_places_nodes_at_attachments_without_slivers():
    m = BeamModel(1.0, SEC, 10).point_load(0.30001).point_mass(0.55, 1.0)
    nodes = m.nodes()
    assert np.min(np.abs(nodes - 0.30001)) == 0 and np.min(np.abs(nodes - 0.55)) == 0
    assert np.min(np.diff(nodes)) > 0.1 / 3


def test_sections():
    steel = Material(E=210e9, rho=7850)
    r = Section.rectangle(steel, 0.04, 0.1)
    assert r.EI == pytest.approx(210e9 * 0.04 * 0.1**3 / 12)
    bx = Section.box(steel, 0.1, 0.15, 0.01)
    assert bx.EI == pytest.approx(210e9 * (0.1 * 0.15**3 - 0.08 * 0.13**3) / 12)
    assert bx.mass_per_length == pytest.approx(7850 * (0.1 * 0.15 - 0.08 * 0.13))
    t = Section.tube(steel, 0.1, 0.05)  # solid
    assert t.EI == pytest.approx(210e9 * math.pi * 0.1**4 / 64)
    with pytest.raises(ValueError):
        Section.box(steel, 0.1, 0.1, 0.05)
    with pytest.raises(ValueError):
        Section(EI=-1.0, mass_per_length=1.0)


def test_bad_models_are_reported():
    with pytest.raises(BeamModelError):
        BeamModel(L, SEC, 4).pin(0).point_load(1.0, force=1.0).static()  # a mechanism
    with pytest.raises(ValueError):
        BeamModel(L, SEC, 4).pin(L + 0.1)
    with pytest.raises(ValueError):
        BeamModel(-1.0, SEC, 4)


def test_stepped_cantilever_tip_deflection():
    """Tip load on a cantilever whose section changes at a: w = P[(L³−(L−a)³)/(3EI₁) + (L−a)³/(3EI₂)]."""
    a, P = 0.5, 40.0
    s2 = Section(EI=SEC.EI / 4, mass_per_length=5.0)
    m = BeamModel(L, SEC, 7).change_section(a, s2).clamp(0).point_load(L, force=P)
    w = m.static().deflection(L)[0]
    assert w == pytest.approx(P * ((L**3 - (L - a) ** 3) / (3 * SEC.EI) + (L - a) ** 3 / (3 * s2.EI)), rel=1e-12)


def test_hinge_passes_shear_not_moment():
    # clamped at 0, hinge at a, pinned at L: a load at the hinge sees only the cantilever 0..a
    a, P = 0.6, 25.0
    m = BeamModel(L, SEC, 8).clamp(0).hinge(a).pin(L).point_load(a, force=P)
    s = m.static()
    assert s.deflection(a)[0] == pytest.approx(P * a**3 / (3 * SEC.EI), rel=1e-12)
    assert s.support_force(L) == pytest.approx(0.0, abs=1e-9)
    # clamped–hinge–clamped: the first mode is the cantilever of half the length
    m = BeamModel(L, SEC, 80).clamp(0).clamp(L).hinge(L / 2)
    f1 = m.modes(1).frequencies_hz[0]
    half = LAMBDA_CF[0] ** 2 * math.sqrt(SEC.EI / (SEC.mass_per_length * (L / 2) ** 4)) / (2 * np.pi)
    assert f1 == pytest.approx(half, rel=1e-8)


def test_bending_moment_of_a_tip_loaded_cantilever():
    """M(x) = P(L − x) is linear, which Hermite cubics carry exactly: EI w'' = P(L − x) for an
    upward tip force (w and the load positive up)."""
    P = 30.0
    s = BeamModel(L, SEC, 5).clamp(0).point_load(L, force=P).static()
    x = np.linspace(0, L, 11)
    assert s.bending_moment(x) == pytest.approx(P * (L - x), rel=1e-10, abs=1e-9)
