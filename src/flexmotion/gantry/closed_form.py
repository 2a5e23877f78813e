"""Closed forms of Park et al., "Design of a Dual-Drive Mechanism for Precision Gantry",
KSME Int. J. 17(4), 2003, corrected where the printed text is wrong (see docs/errata.md).

The X-beam is a uniform Euler–Bernoulli beam of length l [m], bending stiffness EI [N·m²],
pinned in translation at both carriages and held in rotation by compliant joints of torsional
stiffness k [N·m/rad] each. The stiffness ratio is

    β = k l / (6 EI)        (the paper prints β = k/6EI; the l was lost, erratum E1)

so β = 0 is pinned–pinned and β → ∞ clamped–clamped. ``beta = np.inf`` is accepted everywhere.
The head sits at ξ = f/l ∈ [0, 1] from joint 1. Every function broadcasts over ``beta`` and
``xi`` (numpy arrays), returns SI values and names the paper equation it implements.

Sign conventions: displacements and forces in y are positive along the acceleration; w_a = m a
[N/m] and P_a = M a [N] are the magnitudes of the inertia loads of beam and head, which act
against the acceleration, so the inertial deflection δ_m is negative (the beam lags).
Joint moments are returned with the paper's sign (positive in the clamped-beam sense).
"""

from __future__ import annotations

import numpy as np

__all__ = ["exact_frequency_ratio", "gravity_moments", "gravity_reactions", "harris_frequency_ratio", "head_error",
           "head_position", "inertial_deflection", "inertial_deflection_printed", "inertial_joint_moments",
           "inertial_reactions", "influence_functions", "joint_stiffness", "joint_torque", "mismatch_moment",
           "natural_frequency", "rotational_error", "servo_mismatch", "spring_beam_eigenvalue", "stiffness_fraction",
           "torsion_moment", "worst_head_error"]

# Clamped–clamped and pinned–pinned eigenvalues λ_n (ω = λ² √(EI/(m l⁴))) are found by the
# same bisection as every other β, so there is one source of truth for the frequency equation.
_BISECTION_STEPS = 64


def _b(beta):
    return np.asarray(beta, dtype=float)


def stiffness_fraction(beta):
    """β/(1+β) [-], with the β → ∞ limit 1: the factor through which the joint stiffness enters
    the influence functions (3)-(4), the inertial deflection, the rotational error and the
    joint moments."""
    beta = _b(beta)
    with np.errstate(invalid="ignore"):
        return np.where(np.isinf(beta), 1.0, beta / (1.0 + beta))


def joint_stiffness(beta, EI: float, length: float):
    """Torsional stiffness of one compliant joint k = 6 EI β / l [N·m/rad] (β definition, Sec. 3);
    inf (clamped) for β = ∞ or where the product overflows."""
    with np.errstate(over="ignore"):
        return 6.0 * EI * _b(beta) / length


# --- Section 3: bandwidth ----------------------------------------------------------------------

def harris_frequency_ratio(beta, n: int = 1):
    """Harris's empirical frequency ratio, Eq. (1): f_n / f_0,n = (2/(2n+1))² [n + ½·6β/(5+6β)]².

    The ratio is to the clamped–clamped frequency *of the same mode n* (for n = 1 the
    fundamental, as the paper says; for n > 1 the printed normalisation only makes sense this
    way, erratum E2). Empirical: within 2.5 % of the exact ratio for n = 1 and 8.5 % for
    n = 2, 3 (tests/test_gantry_closed_form.py).
    """
    beta = _b(beta)
    with np.errstate(invalid="ignore"):
        r = np.where(np.isinf(beta), 1.0, 6.0 * beta / (5.0 + 6.0 * beta))
    return (2.0 / (2 * n + 1)) ** 2 * (n + 0.5 * r) ** 2


def spring_beam_eigenvalue(beta, n: int = 1):
    """Exact eigenvalue λ_n(β) of a uniform beam, pinned at both ends with equal rotational
    springs k = 6EIβ/l (ω_n = λ_n² √(EI/(m l⁴))).

    With κ = k l/EI = 6β and the origin at midspan, the n-th mode is symmetric for odd n,

        κ [tan(λ/2) + tanh(λ/2)] + 2λ = 0,

    antisymmetric for even n,

        2λ tan(λ/2) = κ [1 − tan(λ/2)/tanh(λ/2)],

    both written here without poles and solved by bisection on [nπ, (n+1)π], which holds the
    one root from the pinned–pinned value nπ (β = 0) to the clamped–clamped one (β → ∞).
    This is the exact equation behind the empirical Eq. (1).
    """
    if n < 1:
        raise ValueError("mode number n must be >= 1")
    beta = _b(beta)
    kappa = 6.0 * beta
    with np.errstate(invalid="ignore"):
        a = np.where(np.isinf(kappa), 1.0, kappa / (1.0 + kappa))
        b = np.where(np.isinf(kappa), 0.0, 1.0 / (1.0 + kappa))

    def g(lam):
        s, c, th = np.sin(lam / 2), np.cos(lam / 2), np.tanh(lam / 2)
        if n % 2:
            return a * (s + c * th) + b * 2 * lam * c
        return b * 2 * lam * s * th - a * (c * th - s)

    lo = np.full(beta.shape, n * np.pi)
    hi = np.full(beta.shape, (n + 1) * np.pi)
    sign_hi = np.sign(g(hi))
    for _ in range(_BISECTION_STEPS):
        mid = 0.5 * (lo + hi)
        same = np.sign(g(mid)) == sign_hi
        hi = np.where(same, mid, hi)
        lo = np.where(same, lo, mid)
    return 0.5 * (lo + hi)


def exact_frequency_ratio(beta, n: int = 1):
    """Exact f_n(β)/f_n(∞) = (λ_n(β)/λ_n(∞))², the quantity Eq. (1) approximates."""
    return (spring_beam_eigenvalue(beta, n) / spring_beam_eigenvalue(np.inf, n)) ** 2


def natural_frequency(beta, EI: float, mass_per_length: float, length: float, n: int = 1):
    """Exact n-th natural frequency [Hz] of the bare beam with equal end springs."""
    lam = spring_beam_eigenvalue(beta, n)
    return lam**2 * np.sqrt(EI / (mass_per_length * length**4)) / (2 * np.pi)


# --- Section 4: head position error ----------------------------------------------------------

def _deflection_terms(xi, beta, w_a, P_a, length, EI, head_power: int):
    """Beam and head terms of Eq. (2); ``head_power`` is the power of ξ(1−ξ) in the head
    term: 2 is correct, 1 is what the paper prints."""
    xi, beta = np.asarray(xi, float), _b(beta)
    p = xi * (1 - xi)
    with np.errstate(invalid="ignore", divide="ignore"):
        inv13 = np.where(np.isinf(beta), 0.0, 1.0 / (1 + 3 * beta))
        r56 = np.where(np.isinf(beta), 1.0, (5 + 6 * beta) / (2 + 6 * beta))
    beam = w_a * length**4 / (24 * EI) * p * (inv13 + p)
    head = P_a * length**3 / (3 * EI) * p**head_power * (1 - stiffness_fraction(beta) * (r56 - p))
    return -(beam + head)


def inertial_deflection(xi, beta, w_a: float, P_a: float, length: float, EI: float):
    """Quasi-static deflection at the head under the inertia loads, corrected Eq. (2) [m]:

        δ_m = −(w_a l⁴/24EI) ξ(1−ξ) [1/(1+3β) + ξ(1−ξ)]
              − (P_a l³/3EI) ξ²(1−ξ)² [1 − β/(1+β) {(5+6β)/(2+6β) − ξ(1−ξ)}]

    The printed Eq. (2) has ξ(1−ξ) instead of ξ²(1−ξ)² in the head term (erratum E3); it is
    kept as :func:`inertial_deflection_printed`. w_a = m·a [N/m], P_a = M·a [N].
    """
    return _deflection_terms(xi, beta, w_a, P_a, length, EI, head_power=2)


def inertial_deflection_printed(xi, beta, w_a: float, P_a: float, length: float, EI: float):
    """Eq. (2) exactly as printed (head term with ξ(1−ξ) to the first power). Wrong; kept only
    to redraw the paper's Fig. 11 and to show the size of erratum E3."""
    return _deflection_terms(xi, beta, w_a, P_a, length, EI, head_power=1)


def influence_functions(xi, beta):
    """Displacement influence functions, Eqs. (3)–(4): head displacement per unit displacement
    of joint 1 (δ₁) and of joint 2 (δ₂), the other held; δ₁ + δ₂ = 1.

        δ₁ = β/(1+β) {2ξ² − 3ξ − 1/β} ξ + 1 = 1 − ξ − β/(1+β)(3ξ² − 2ξ³ − ξ)
    """
    xi = np.asarray(xi, float)
    d1 = 1 - xi - stiffness_fraction(beta) * (3 * xi**2 - 2 * xi**3 - xi)
    return d1, 1 - d1


def head_error(xi, beta, e1, e2, w_a: float, P_a: float, length: float, EI: float):
    """Head position error e_F = δ₁ e₁ + δ₂ e₂ + δ_m, Eq. (5) [m] (with corrected Eq. (2)).

    e1, e2: tracking errors of joints 1 and 2 [m], positive along the acceleration.
    """
    d1, d2 = influence_functions(xi, beta)
    return d1 * e1 + d2 * e2 + inertial_deflection(xi, beta, w_a, P_a, length, EI)


def head_position(command, xi, beta, e1, e2, w_a: float, P_a: float, length: float, EI: float):
    """Actual head position in y, Eq. (6): H = g + e_F [m], g the commanded position [m]."""
    return np.asarray(command, float) + head_error(xi, beta, e1, e2, w_a, P_a, length, EI)


def rotational_error(xi, beta, e1, e2, length: float):
    """Rotation of the beam at the head due to the synchronous error [rad] (Sec. 4, Fig. 6):
    d/df of the first two terms of Eq. (5),

        θ = (e₂ − e₁)/l · [1 + β(6ξ − 6ξ²)]/(1+β)   (β → ∞: 6ξ(1−ξ)(e₂ − e₁)/l).
    """
    xi, beta = np.asarray(xi, float), _b(beta)
    with np.errstate(invalid="ignore"):
        inv = np.where(np.isinf(beta), 0.0, 1.0 / (1 + beta))
    return (np.asarray(e2) - np.asarray(e1)) / length * (inv + stiffness_fraction(beta) * 6 * xi * (1 - xi))


def worst_head_error(xi, beta, sync_error: float, w_a: float, P_a: float, length: float, EI: float):
    """|e_F| in the paper's design case (Sec. 6): during the maximum acceleration one end is
    delayed by the synchronous error and the other is on command; the worse end and sign [m].
    """
    d1, d2 = influence_functions(xi, beta)
    dm = np.abs(inertial_deflection(xi, beta, w_a, P_a, length, EI))
    # δ₁, δ₂ ∈ [0, 1] and δ_m < 0: the delayed end adds its influence to the lag.
    return dm + abs(sync_error) * np.maximum(d1, d2)


# --- Section 5: joint loads ------------------------------------------------------------------

def gravity_moments(xi, w_g: float, P_g: float, length: float):
    """Clamped-end moments (about y) of the beam under gravity, Eqs. (7)–(8) corrected [N·m]:

        M_g1 = w_g l²/12 + P_g l ξ(1−ξ)²,  M_g2 = w_g l²/12 + P_g l ξ²(1−ξ)

    The printed forms lack the factor l on the head term (erratum E4; Eq. (24) needs it).
    """
    xi = np.asarray(xi, float)
    base = w_g * length**2 / 12
    return base + P_g * length * xi * (1 - xi) ** 2, base + P_g * length * xi**2 * (1 - xi)


def gravity_reactions(xi, w_g: float, P_g: float, length: float):
    """Clamped-end reactions (z) under gravity, Eqs. (9)–(10) [N]."""
    xi = np.asarray(xi, float)
    base = w_g * length / 2
    return base + P_g * (1 - xi) ** 2 * (1 + 2 * xi), base + P_g * xi**2 * (3 - 2 * xi)


def inertial_joint_moments(xi, beta, w_a: float, P_a: float, length: float):
    """Moments (about z) in the compliant joints under the inertia loads, Eqs. (11)–(12) [N·m]:

        M_a1 = β/(1+3β) w_a l²/4 + β/((1+β)(1+3β)) {1 + (1+3β)(1−ξ)} (1−ξ) ξ l P_a
        M_a2 = β/(1+3β) w_a l²/4 + β/((1+β)(1+3β)) {1 + (1+3β) ξ}  (1−ξ) ξ l P_a
    """
    xi, beta = np.asarray(xi, float), _b(beta)
    with np.errstate(invalid="ignore", divide="ignore"):
        c_beam = np.where(np.isinf(beta), 1 / 3, beta / (1 + 3 * beta))
        c_head = np.where(np.isinf(beta), 0.0, beta / ((1 + beta) * (1 + 3 * beta)))
    base = c_beam * w_a * length**2 / 4
    p = (1 - xi) * xi * length * P_a
    # c_head·{1 + (1+3β)u} = c_head + [β/(1+β)] u, written so that β → ∞ is finite.
    m1 = base + (c_head + stiffness_fraction(beta) * (1 - xi)) * p
    m2 = base + (c_head + stiffness_fraction(beta) * xi) * p
    return m1, m2


def inertial_reactions(xi, beta, w_a: float, P_a: float, length: float):
    """Joint reactions (y) under the inertia loads, Eqs. (13)–(14) [N]."""
    xi = np.asarray(xi, float)
    r = stiffness_fraction(beta)
    base = w_a * length / 2
    r1 = base + (1 - r * (2 * xi - 1) * xi) * (1 - xi) * P_a
    r2 = base + (1 + r * (2 * xi - 1) * (1 - xi)) * xi * P_a
    return r1, r2


def torsion_moment(P_g: float, P_a: float, eps_y: float, eps_z: float):
    """x-moment from the head's offset from the shear centre, Eq. (15): M_t = ε_y P_g + ε_z P_a [N·m]."""
    return eps_y * P_g + eps_z * P_a


def servo_mismatch(g1, g2):
    """Mismatch between the two joints, Eq. (17): δ_y = g₂ − g₁ [m]."""
    return np.asarray(g2, float) - np.asarray(g1, float)


def mismatch_moment(beta, delta_y, EI: float, length: float):
    """Joint moment (z) due to a servo mismatch δ_y = g₂ − g₁ [m], Eqs. (16)–(17) [N·m]:
    M_δy = EI β/(1+β) · 6 δ_y / l², the same at both joints."""
    return EI * stiffness_fraction(beta) * 6 * np.asarray(delta_y, float) / length**2


def joint_torque(xi, beta, w_a: float, P_a: float, mismatch: float, EI: float, length: float):
    """Largest joint moment of the two joints when the inertial moments, Eqs. (11)–(12), and
    the mismatch moment, Eq. (16), add (Sec. 6: "the sums of the moments") [N·m]."""
    m1, m2 = inertial_joint_moments(xi, beta, w_a, P_a, length)
    return np.maximum(np.abs(m1), np.abs(m2)) + np.abs(mismatch_moment(beta, mismatch, EI, length))
