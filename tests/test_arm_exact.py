"""The geometrically exact arm (flexmotion.arm.exact) against independent references: the
cantilever frequency equation and a fine FE model of the whole arm (small motions), a
closed-form rigid two-link arm (stiff links), energy conservation, the elastica's elliptic-
integral solution and linear beam theory (statics), and a compound pendulum (hanging arm).

Error budgets. The Ritz (Legendre-curvature) series converges from above for frequencies
(Rayleigh–Ritz, with the linearised mass and stiffness integrals exact: the transverse
displacement is a polynomial of degree K + 1 and the K + 4 Gauss nodes integrate the degree
2K + 2 mass integrand exactly) and spectrally for smooth statics, so the error of K shapes
is bounded by the change from K − 2 to K shapes; bounds below are that change (times a
stated margin) plus round-off."""

import dataclasses
import math

import numpy as np
import pytest
import scipy.linalg
from scipy.integrate import solve_ivp
from scipy.optimize import brentq
from scipy.special import ellipe, ellipeinc, ellipk, ellipkinc
from test_arm_frequencies import whole_arm_fe
from test_arm_model import LINK1, LINK2, rigid_two_link

from flexmotion.arm.exact import ExactArm
from flexmotion.arm.links import LinkSpec
from flexmotion.io.errors import InputError


def hz(lam):
    return np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi)


def clamped_frequencies(spec: LinkSpec, shapes: int, n: int = 3) -> np.ndarray:
    """Lowest n frequencies [Hz] of one link with its joint held, linearised straight."""
    arm = ExactArm([spec], shapes_per_link=shapes)
    M, Kt = arm.linearised(np.zeros(arm.n))
    return hz(scipy.linalg.eigh(Kt[1:, 1:], M[1:, 1:], eigvals_only=True))[:n]


def arm_frequencies(shapes: int, joints_free: bool, n: int = 3) -> np.ndarray:
    arm = ExactArm([LINK1, LINK2], shapes_per_link=shapes)
    M, Kt = arm.linearised(np.zeros(arm.n))
    if joints_free:
        return hz(scipy.linalg.eigh(Kt, M, eigvals_only=True))[2:2 + n]   # two rigid-body modes first
    return hz(scipy.linalg.eigh(Kt[2:, 2:], M[2:, 2:], eigvals_only=True))[:n]


# -- 1. small motions: linear beam theory ---------------------------------------------------------

def test_clamped_link_frequencies_are_the_cantilever_with_tip_mass():
    """One link, joint held, tip mass M_t (no tip inertia): the roots of
    1 + cos λ cosh λ + r λ (cos λ sinh λ − sin λ cosh λ) = 0, r = M_t/(ρAl), ω = λ² √(EI/(ρA l⁴))."""
    spec = dataclasses.replace(LINK2, tip_inertia=0.0)
    r = spec.tip_mass / (spec.mass_per_length * spec.length)
    eq = lambda x: 1 + np.cos(x) * np.cosh(x) + r * x * (np.cos(x) * np.sinh(x) - np.sin(x) * np.cosh(x))
    grid = np.linspace(0.1, 12.0, 2000)
    roots = [brentq(eq, a, b, xtol=1e-15) for a, b in zip(grid[:-1], grid[1:]) if eq(a) * eq(b) < 0][:3]
    exact = np.array(roots) ** 2 * math.sqrt(spec.EI / (spec.mass_per_length * spec.length**4)) / (2 * math.pi)
    K = 10
    got, coarser = clamped_frequencies(spec, K), clamped_frequencies(spec, K - 2)
    # Rayleigh–Ritz: above the exact values, by no more than the K − 2 → K change, plus the
    # generalized eigensolver's round-off: relative ~ eps·κ(M) on λ, half that on the frequency
    # (κ(M) ≈ 4e7 for the Legendre basis at K = 10; 5 × eps·κ as the allowance, ~5e-8). The
    # modes 1 and 2 have converged to that level, so their Ritz excess is pure round-off, which
    # moved with the BLAS kernel (Haswell against SkylakeX) by ~1e-9.
    arm = ExactArm([spec], shapes_per_link=K)
    M = arm.linearised(np.zeros(arm.n))[0][1:, 1:]
    roundoff = 5 * np.finfo(float).eps * np.linalg.cond(M) * exact
    assert np.all(got >= exact - roundoff)
    assert np.all(got - exact <= (coarser - got) + roundoff)
    assert got == pytest.approx(exact, rel=1e-6)      # and the series has converged well


@pytest.mark.parametrize("joints_free", [False, True])
def test_arm_frequencies_are_the_whole_arm_fe(joints_free):
    """The paper's arm stretched straight against the beam core's FE model of the whole arm
    (joints held: a stepped cantilever; free: pinned base with the hub inertia, a hinge at the
    elbow). FE error estimated from 150 → 300 elements (Hermite cubics: frequencies converge
    as h⁴, so the error of 300 elements is the change / 15); Ritz error by the K − 2 → K change."""
    fe, fe_coarse = whole_arm_fe(joints_free, 300), whole_arm_fe(joints_free, 150)
    fe_err = np.abs(fe_coarse - fe) / 15
    K = 10
    got, coarser = arm_frequencies(K, joints_free), arm_frequencies(K - 2, joints_free)
    ritz_err = np.abs(coarser - got)
    assert np.all(np.abs(got - fe) <= 3 * (ritz_err + fe_err) + 1e-10 * fe)   # margin 3


# -- 2. the rigid limit --------------------------------------------------------------------------

def test_stiff_links_follow_the_rigid_arm():
    """E × 10⁶: the joints follow the closed-form rigid two-link arm under the same torques.
    Budget: the links' tip slopes under these torques (≤ 2 N·m on EI ≈ 14–34 N·m² over 0.75 m)
    are ≤ 0.1 rad at the nominal E, so ≤ 1e-7 rad at E × 10⁶; the joint angles move by the
    same order. Bound 1e-6 rad (margin 10), elastic coordinates 1e-6 rad. A Kelvin–Voigt
    damping (ζ = 0.9, on the elastic coordinates only, so the rigid limit is unchanged) spares
    CVODES resolving the undamped ringing of the ~300 kHz modes."""
    stiff = [dataclasses.replace(s, modulus=s.modulus * 1e6) for s in (LINK1, LINK2)]
    arm = ExactArm(stiff, shapes_per_link=3, damping_ratio=0.9)
    t_s = np.array([0.0, 0.3, 0.6, 1.0])
    tau_s = np.array([[0.0, 0.0], [2.0, -0.5], [-1.0, 0.8], [0.0, 0.0]])
    res = arm.simulate(t_s, tau_s, [0.2, 0.9], 1.0, 0.05, rtol=1e-10, atol=1e-12)
    assert res.stats["integrator"] == "bdf"
    M, c = rigid_two_link(LINK1, LINK2)

    def rhs(t, x):
        tau = np.array([np.interp(t, t_s, tau_s[:, j]) for j in range(2)])
        return np.concatenate([x[2:], np.linalg.solve(M(x[:2]), tau - c(x[:2], x[2:]))])

    ref = solve_ivp(rhs, (0, 1.0), [0.2, 0.9, 0, 0], t_eval=res.t, rtol=1e-11, atol=1e-12, max_step=0.01)
    assert np.max(np.abs(res.q[:, :2] - ref.y[:2].T)) < 1e-6
    assert np.max(np.abs(res.q[:, 2:])) < 1e-6
    # and the tip is where the rigid arm's is
    tip = np.column_stack([0.75 * (np.cos(ref.y[0]) + np.cos(ref.y[0] + ref.y[1])),
                           0.75 * (np.sin(ref.y[0]) + np.sin(ref.y[0] + ref.y[1]))])
    assert np.max(np.abs(res.tip - tip)) < 1.5 * 1e-6 * 1.5   # 1e-6 rad on 1.5 m of arm, margin 1.5


def test_rigid_part_of_the_mass_matrix_and_bias_is_the_rigid_two_link_arm():
    """Straight links at rest in the elastic coordinates: the joint block of M and f equal
    the closed-form rigid arm's for any pose and joint rates, with and without gravity."""
    rng = np.random.default_rng(5)
    for g in [(0.0, 0.0), (1.5, -9.81)]:
        arm = ExactArm([LINK1, LINK2], gravity=g, shapes_per_link=3)
        M, c = rigid_two_link(LINK1, LINK2, g)
        for _ in range(3):
            qr, qdr = rng.normal(size=(2, 2))
            q = np.concatenate([qr, np.zeros(arm.n_elastic)])
            qd = np.concatenate([qdr, np.zeros(arm.n_elastic)])
            assert arm.mass_matrix(q)[:2, :2] == pytest.approx(M(qr), rel=1e-13)
            assert arm.bias(q, qd)[:2] == pytest.approx(c(qr, qdr), rel=1e-12, abs=1e-12)
            # kinematics: the tip of two straight links
            tip = 0.75 * np.array([math.cos(qr[0]) + math.cos(qr.sum()), math.sin(qr[0]) + math.sin(qr.sum())])
            assert arm.tip(q) == pytest.approx(tip, abs=1e-15)
            assert arm.tip_angle(q) == pytest.approx(qr.sum(), abs=1e-15)


# -- 3. energy conservation -----------------------------------------------------------------------

@pytest.mark.parametrize("gravity", [(0.0, 0.0), (0.0, -9.81)])
def test_free_motion_conserves_energy(gravity):
    """No damping, no torque, from a bent state with joint rates. CVODES keeps each step's
    local error below rtol·|x| + atol; undamped, the errors add up over the steps, so the
    energy may drift by at most ~n_steps · rtol relative; bound 10 × that (margin 10). A wrong
    term in the equations would drift by O(1e-2) instead."""
    arm = ExactArm([LINK1, LINK2], gravity=gravity, shapes_per_link=3)
    a0 = np.array([0.03, -0.004, 0.001, 0.02, 0.003, -0.001])
    rtol = 1e-10
    res = arm.simulate([0.0], [[0.0, 0.0]], [0.3, 0.8], 1.0, 0.01, rtol=rtol, atol=1e-12,
                       qd0_r=[1.5, -2.0], a0=a0)
    E = np.array([sum(arm.energy(q, qd)) for q, qd in zip(res.q, res.qd)])
    T0, V0 = arm.energy(res.q[0], res.qd[0])
    scale = T0 + abs(V0)
    steps = res.stats.get("nsteps") or res.stats.get("n_steps") or 1e4
    drift = np.max(np.abs(E - E[0])) / scale
    assert drift < 10 * steps * rtol, (drift, steps)
    assert np.max(np.abs(res.q[:, 2:] - a0)) > 1e-3       # the links did vibrate


# -- 4. the elastica ---------------------------------------------------------------------------------

def elastica_tip(load: float):
    """Cantilever of unit length and EI = 1 under a dead tip load P = ``load`` (PL²/EI)
    perpendicular to its undeformed axis: tip deflection, axial position and tip angle by
    the elliptic integrals (Bisshopp & Drucker 1945): with k² = (1 + sin θ₀)/2 and
    sin φ₁ = 1/(√2 k), √P L = K(k) − F(φ₁, k), δ/L = 1 − 2(E(k) − E(φ₁, k))/(√P L),
    x/L = √(2 sin θ₀)/(√P L)."""
    alpha = math.sqrt(load)

    def residual(theta0):
        m = (1 + math.sin(theta0)) / 2
        phi1 = math.asin(1 / math.sqrt(2 * m))
        return ellipk(m) - ellipkinc(phi1, m) - alpha

    theta0 = brentq(residual, 1e-9, math.pi / 2 - 1e-12, xtol=1e-15)
    m = (1 + math.sin(theta0)) / 2
    phi1 = math.asin(1 / math.sqrt(2 * m))
    delta = 1 - 2 * (ellipe(m) - ellipeinc(phi1, m)) / alpha
    x = math.sqrt(2 * math.sin(theta0)) / alpha
    return delta, x, theta0


def cantilever(load: float, shapes: int, points: int | None = None):
    """One link, EI = 1, L = 1, weightless (ρA = 1e-13 kg/m against a 1 kg tip mass), joint
    held at 0 (along x), gravity −load in y: the tip load P = load."""
    spec = LinkSpec(1.0, 1e-4, 1e-8, 1e-9, 1e8, tip_mass=1.0)
    arm = ExactArm([spec], gravity=(0.0, -load), shapes_per_link=shapes, quadrature_points=points)
    a = arm.static_equilibrium([0.0])
    q = np.concatenate([[0.0], a])
    return -arm.link_tip_deflection(q)[0], arm.tip(q)[0], -arm.tip_angle(q)


def test_large_tip_load_is_the_elastica():
    """PL²/EI = 1.5: the tip deflects by 40 % of the length. Against the elliptic-integral
    solution; the error bound is the change from K − 2 to K shapes (spectral convergence: the
    curvature P(x_L − x(s))/EI is analytic) with margin 3, plus 1e-12 of round-off."""
    exact = np.array(elastica_tip(1.5))
    assert 0.3 < exact[0] < 0.6
    K = 14
    got, coarser = np.array(cantilever(1.5, K, 40)), np.array(cantilever(1.5, K - 2, 40))
    assert np.all(np.abs(got - exact) <= 3 * np.abs(coarser - got) + 1e-12)
    assert got == pytest.approx(exact, rel=1e-7)


def test_small_tip_load_is_linear_theory():
    """PL²/EI = 1e-4: δ = PL³/3EI. The elastica's first correction is relative O((PL²/EI)²)
    = 1e-8; the linear shape (θ quadratic in s) is in the basis exactly. Bound rel 1e-7."""
    delta, x, theta0 = cantilever(1e-4, 3)
    assert delta == pytest.approx(1e-4 / 3, rel=1e-7)
    assert theta0 == pytest.approx(1e-4 / 2, rel=1e-7)            # slope PL²/2EI
    assert 1 - x == pytest.approx((3 / 5) * delta**2, rel=1e-3)   # inextensible: ∫½w′² = (3/5)δ²/L


# -- 5. gravity statics --------------------------------------------------------------------------------

@pytest.mark.parametrize("spec", [LINK1, LINK2])
def test_sag_under_self_weight_and_tip_mass_is_linear_beam_theory(spec):
    """One paper link horizontal, joint held, small gravity (g = 1e-3 m/s² so the sag is ~µm
    and the geometric nonlinearity, relative (w/l)² ≈ 1e-11, is negligible): w(l) = q l⁴/8EI +
    P l³/3EI, q = ρA g, P = M_t g. The linear deflection is a quartic (θ cubic), in the basis
    exactly from 3 shapes; bound rel 1e-8 (round-off of the Newton solve, tol 1e-12, margin)."""
    g = 1e-3
    arm = ExactArm([spec], gravity=(0.0, -g), shapes_per_link=4)
    a = arm.static_equilibrium([0.0])
    w = arm.link_tip_deflection(np.concatenate([[0.0], a]))[0]
    l, EI = spec.length, spec.EI
    expect = -(spec.mass_per_length * g * l**4 / (8 * EI) + spec.tip_mass * g * l**3 / (3 * EI))
    assert w == pytest.approx(expect, rel=1e-8)


def test_paper_arm_sags_far_under_full_gravity():
    """Full gravity on the paper's arm stretched horizontal bends it by ~10 % of its length,
    beyond the reduced model: the exact model's equilibrium is found, and its energy is
    stationary (a finite-difference check of ∂V/∂a = 0 at the solution)."""
    arm = ExactArm([LINK1, LINK2], gravity=(0.0, -9.81))
    a = arm.static_equilibrium([0.0, 0.0])
    q = np.concatenate([[0.0, 0.0], a])
    sag = -arm.tip(q)[1]
    assert 0.05 < sag / 1.5 < 0.5
    z = np.zeros(arm.n)
    for k in range(2, arm.n):
        dq = np.zeros(arm.n)
        dq[k] = 1e-6
        dV = (arm.energy(q + dq, z)[1] - arm.energy(q - dq, z)[1]) / 2e-6
        assert abs(dV) < 1e-6        # central difference error ~h² V''' ~ 1e-9; margin


# -- 6. three links, hanging arms ----------------------------------------------------------------

def test_hanging_arm_is_straight_and_a_compound_pendulum():
    """Hanging straight down, the links are in tension only: a = 0 at equilibrium. A single
    stiff link (E × 1e6) hanging from its joint swings as a compound pendulum,
    ω² = g (ρA l²/2 + M_t l)/(J_h + ρA l³/3 + M_t l² + J_t); its bending lowers ω² by about
    (ω/ω_bend)² ≈ 1e-12 at E × 1e6; bound rel 1e-8."""
    g = 9.81
    arm3 = ExactArm([LINK1, LINK2, LINK2], gravity=(0.0, -g), shapes_per_link=3)
    a = arm3.static_equilibrium([-math.pi / 2, 0.0, 0.0])
    assert np.max(np.abs(a)) < 1e-12
    s = dataclasses.replace(LINK1, modulus=LINK1.modulus * 1e6)
    one = ExactArm([s], gravity=(0.0, -g), shapes_per_link=3)
    M, Kt = one.linearised(np.concatenate([[-math.pi / 2], np.zeros(3)]))
    omega2 = scipy.linalg.eigh(Kt, M, eigvals_only=True)[0]
    mu, l = s.mass_per_length, s.length
    expect = g * (mu * l**2 / 2 + s.tip_mass * l) / (s.hub_inertia + mu * l**3 / 3 + s.tip_mass * l**2 + s.tip_inertia)
    assert omega2 == pytest.approx(expect, rel=1e-8)


def test_three_link_arm_runs_and_a_hanging_arm_stays_at_rest():
    """Three links: a torque-driven run in gravity whose energy balance holds (work of the
    joint torques = change of T + V, the torques held constant so the work is Σ τ_i Δq_r,i),
    and the hanging straight arm under zero torque stays put (rest is an equilibrium)."""
    g = (0.0, -9.81)
    arm = ExactArm([LINK1, LINK2, LINK2], gravity=g, shapes_per_link=3)
    assert arm.n == 3 + 9
    tau = np.array([[1.0, 0.3, -0.1]])
    res = arm.simulate([0.0], tau, [-1.2, 0.4, 0.3], 0.5, 0.01, rtol=1e-10, atol=1e-12)
    assert np.all(np.isfinite(res.q)) and res.tip.shape == (res.t.size, 2)
    E = np.array([sum(arm.energy(q, qd)) for q, qd in zip(res.q, res.qd)])
    work = (res.q[:, :3] - res.q[0, :3]) @ tau[0]
    steps = res.stats.get("nsteps") or 1e4
    assert np.max(np.abs(E - E[0] - work)) <= 10 * steps * 1e-10 * np.max(np.abs(E) + np.abs(work))
    # the tip velocity output is J_tip q̇: against central differences of the tip along q̇
    # (h = 1e-6 s: truncation ~h²|r⃛| ≈ 1e-12, round-off ~1e-16/h = 1e-10 m/s; bound 1e-8)
    for k in (10, 30, res.t.size - 1):
        q, qd = res.q[k], res.qd[k]
        fd = (arm.tip(q + 1e-6 * qd) - arm.tip(q - 1e-6 * qd)) / 2e-6
        assert np.max(np.abs(fd - res.tip_velocity[k])) < 1e-8
    hang = arm.simulate([0.0], [[0.0, 0.0, 0.0]], [-math.pi / 2, 0.0, 0.0], 0.5, 0.05)
    assert np.max(np.abs(hang.q - hang.q[0])) < 1e-9


# -- inputs ---------------------------------------------------------------------------------------------

def test_inputs_are_checked():
    with pytest.raises(InputError):
        ExactArm([])
    with pytest.raises(InputError):
        ExactArm([dataclasses.replace(LINK1, modulus=float("nan"))])
    with pytest.raises(InputError):
        ExactArm([LINK1], gravity=(0.0, float("inf")))
    with pytest.raises(InputError):
        ExactArm([LINK1], shapes_per_link=0)
    with pytest.raises(InputError):
        ExactArm([LINK1], damping_ratio=0.1, kelvin_voigt=1e-3)
    arm = ExactArm([LINK1], shapes_per_link=2)
    with pytest.raises(InputError):
        arm.simulate([0.0], [[0.0]], [0.0], -1.0, 0.01)
    with pytest.raises(InputError):
        arm.simulate([0.0, 0.0], [[0.0], [1.0]], [0.0], 1.0, 0.01)


def test_damping_ratio_sets_the_first_clamped_mode():
    """ζ = 0.05: the link's first clamped mode (own tip mass and inertia) has damping ratio
    0.05: from the eigenvalues of the damped linear system, −Re λ/|λ| = ζ to the Ritz
    accuracy of B = βK on the first mode (exact: B is proportional to K)."""
    arm = ExactArm([LINK2], shapes_per_link=6, damping_ratio=0.05)
    M, K = arm.linearised(np.zeros(arm.n))
    M, K, B = M[1:, 1:], K[1:, 1:], arm.B_ee
    A = np.block([[np.zeros_like(M), np.eye(M.shape[0])], [-np.linalg.solve(M, K), -np.linalg.solve(M, B)]])
    lam = np.linalg.eigvals(A)
    low = lam[np.argmin(np.abs(lam))]
    assert -low.real / abs(low) == pytest.approx(0.05, rel=1e-9)


# -- compiled right-hand side ---------------------------------------------------------------------------

def _pulse_run(arm, compiled, feedback=None, rtol=1e-10, atol=1e-12, integrator="auto"):
    t_s = np.array([0.0, 0.05, 0.15, 0.25, 0.3])
    tau_s = np.array([[0.0, 0.0], [1.5, -0.6], [-1.2, 0.8], [0.3, -0.2], [0.0, 0.0]])
    return arm.simulate(t_s, tau_s, [0.3, 0.9], 0.4, 0.01, rtol=rtol, atol=atol, feedback=feedback, compiled=compiled,
                        integrator=integrator)


def _tolerance_bound(res, rtol, atol, reach):
    """Two integrations of the same equations (here equal to round-off) each keep every
    step's local error below rtol·|x| + atol; their global errors, and so their difference,
    are at most the sum over the steps of both: 2 n_steps (rtol max|x| + atol) in the
    coordinates [rad], times the arm's reach [m] at the tip."""
    x_max = max(np.max(np.abs(res.q)), np.max(np.abs(res.qd)))
    return 2 * res.stats["nsteps"] * (rtol * x_max + atol) * reach


@pytest.mark.parametrize("loop", ["open", "pd"])
def test_compiled_right_hand_side_agrees_with_the_interpreted_one(loop):
    """The compiled parametric right-hand side against CasADi's virtual machine with the
    arm's numbers folded in, open loop (Adams) and with a stiff joint PD loop (BDF with the
    compiled Newton Jacobian): within the tolerance bound, and in fact within 1e-9 m (the
    equations agree to round-off, so the two runs take almost the same steps)."""
    from flexmotion.arm.simulation import JointFeedback
    arm = ExactArm([LINK1, LINK2], gravity=(0.0, -9.81), shapes_per_link=3, damping_ratio=0.02)
    fb = None
    if loop == "pd":
        t = np.linspace(0.0, 0.4, 41)
        q = np.column_stack([0.3 + 0.2 * t, 0.9 - 0.1 * t])
        fb = JointFeedback(t, q, np.tile([0.2, -0.1], (t.size, 1)), [40.0, 10.0], [6.0, 1.5])
    rtol, atol = 1e-10, 1e-12
    integ = "adams" if loop == "open" else "bdf"
    fast, slow = (_pulse_run(arm, c, fb, rtol, atol, integ) for c in (True, False))
    assert fast.stats["compiled"] and not slow.stats["compiled"]
    assert fast.stats["integrator"] == ("adams" if loop == "open" else "bdf")
    diff = np.max(np.abs(fast.tip - slow.tip))
    assert diff <= _tolerance_bound(slow, rtol, atol, 1.5)
    assert diff <= 1e-9
    assert np.max(np.abs(fast.q - slow.q)) <= 1e-9


def test_arms_of_one_structure_share_one_build(tmp_path, monkeypatch):
    """Two arms with the same links, shapes and nodes but other lengths, masses, stiffness,
    damping and gravity: one shared library is built (in a fresh cache), a second process
    finds it on disk, and each arm gets its own answer (the interpreted one)."""
    from flexmotion.arm import exact
    monkeypatch.setenv("FLEXMOTION_CACHE", str(tmp_path))
    a1 = ExactArm([LINK1, LINK2], shapes_per_link=2)
    other = [dataclasses.replace(LINK1, length=0.6, modulus=LINK1.modulus * 0.7, tip_mass=0.3),
             dataclasses.replace(LINK2, length=0.9, density=LINK2.density * 1.3, hub_inertia=0.02)]
    a2 = ExactArm(other, gravity=(0.5, -9.81), shapes_per_link=2, damping_ratio=0.05)
    r1 = _pulse_run(a1, True)
    assert r1.stats["compiled"] and not r1.stats["cache_hit"]
    r2 = _pulse_run(a2, True)
    assert r2.stats["compiled"] and r2.stats["cache_hit"]
    assert len(list(tmp_path.glob("*.so"))) == 1
    # a new process: the in-process table forgotten, the library found on disk
    for key in [k for k in exact._COMPILED if k[3] == str(tmp_path)]:
        del exact._COMPILED[key]
    _, info = exact.compiled_rhs(2, 2, a2.quadrature_points)
    assert info["cache_hit"] and info["build_s"] == 0.0
    assert len(list(tmp_path.glob("*.so"))) == 1
    for arm, res in ((a1, r1), (a2, r2)):
        ref = _pulse_run(arm, False)
        assert np.max(np.abs(res.tip - ref.tip)) <= min(1e-9, _tolerance_bound(ref, 1e-10, 1e-12, 1.5))
    assert np.max(np.abs(r1.tip - r2.tip)) > 1e-2            # and the two arms differ


def test_without_a_compiler_the_interpreted_path_runs(tmp_path, monkeypatch):
    from flexmotion.arm import codegen
    monkeypatch.setenv("FLEXMOTION_CACHE", str(tmp_path))
    monkeypatch.setattr(codegen, "compiler", lambda: None)
    arm = ExactArm([LINK1, LINK2], shapes_per_link=2)
    with pytest.warns(RuntimeWarning, match="compiled"):
        res = _pulse_run(arm, True)
    assert not res.stats["compiled"]
    ref = _pulse_run(arm, False)
    assert np.array_equal(res.tip, ref.tip)
