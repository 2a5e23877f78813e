"""Carriage (Y-axis carrier) forces: LM-guide reactions, friction and the ball-screw driving
force, Eqs. (18)–(24) of Park et al. (2003).

The paper's Fig. 7 is lost with the OCR, so the carrier geometry is reconstructed from the
structure of Eqs. (21)–(22) (docs/gantry_carriage.md derives it). Axes: y along the Y-guide
(the motion), x along the X-beam, z up. One LM rail along y with two blocks LM₁, LM₂ a distance
``d`` apart; the beam joint A on the rail line at height ``h``; the ball screw at lateral offset
``e`` and height ``s``; its nut, which takes the transverse force F_Bz, a distance ``c`` from the
blocks' centre along y. Loads from the beam at A: R_a (y), R_g (z), M_a (about z), M_g (about
y), M_t (about x). Equilibrium of the carrier:

    yaw   (z):  R_LMx1 = −R_LMx2 = (M_a + e F_By)/d
    roll  (y):  M_g = M_LM + e F_Bz,  M_LM = min(M_g, rated roll moment of the guide)
    heave (z):  R_LMz1 + R_LMz2 = R_g + F_Bz
    pitch (x):  R_LMz2 − R_LMz1 = (2/d)(M_t − h R_a − s F_By − c F_Bz)
    drive (y):  F_By = R_a + R_LMF,  R_LMF = μ(Σ|R_LMx| + Σ|R_LMz| + K_c M_LM)   (18)–(20)

Both blocks pressed (case i) gives Eq. (21); LM₁ lifted (case ii) gives Eq. (22).
"""

from __future__ import annotations

import itertools
import math
import warnings
from dataclasses import asdict, dataclass

import numpy as np

from .closed_form import stiffness_fraction

__all__ = ["Carriage", "CarriageLoads", "DrivingForce", "SelfLockingWarning", "driving_force_case_i",
           "driving_force_case_ii", "driving_force_difference", "friction_force", "roll_split",
           "self_locking_denominators", "solve_driving_force"]


class SelfLockingWarning(UserWarning):
    """The carriage geometry and friction make the drive self-locking (Eq. (23))."""


@dataclass(frozen=True)
class Carriage:
    """Carrier geometry [m] and LM-guide friction data (see the module docstring)."""

    d: float                   # spacing of the two LM blocks along y [m]
    e: float                   # lateral (x) offset of the ball screw from the LM rail [m]
    s: float                   # height (z) of the ball screw above the LM blocks [m]
    h: float                   # height (z) of the beam joint A above the LM blocks [m]
    c: float                   # y-distance of the screw nut from the blocks' centre [m]
    mu: float                  # friction coefficient of the LM guide [-]
    K_c: float                 # roll moment → equivalent friction load, F_LM = K_c M_LM [1/m]
    lm_roll_capacity: float = math.inf  # roll moment the guide can take [N·m]


@dataclass(frozen=True)
class CarriageLoads:
    """Loads from the X-beam on the carrier at joint A."""

    R_a: float  # y force from the accelerated parts [N]
    R_g: float  # z force (weight) [N]
    M_a: float  # moment about z in the joint [N·m]
    M_g: float  # moment about y (gravity) [N·m]
    M_t: float = 0.0  # moment about x from the head offset [N·m]


@dataclass(frozen=True)
class DrivingForce:
    """Equilibrium of one carrier. ``case`` is 'i' (both blocks pressed), 'ii' (LM₁ lifted),
    'ii-mirror' (LM₂ lifted) or 'both-lifted'; ``self_locking`` is True when no finite driving
    force moves the carrier (then ``F_By`` is inf)."""

    F_By: float
    case: str
    R_LMx: tuple[float, float]
    R_LMz: tuple[float, float]
    F_Bz: float
    M_LM: float
    friction: float
    denominator: float     # the factor d − 2(e ∓ s)μ of the active case [m]
    self_locking: bool

    def to_dict(self) -> dict:
        return asdict(self)


def roll_split(M_g: float, car: Carriage) -> tuple[float, float]:
    """(M_LM, F_Bz): the roll moment the guide takes and the transverse screw force [N·m, N]."""
    M_LM = math.copysign(min(abs(M_g), car.lm_roll_capacity), M_g)
    if M_LM == M_g:
        return M_LM, 0.0
    if car.e == 0:
        raise ValueError("the roll moment exceeds the guide's rating and the screw has no lever "
                         "(e = 0): nothing carries the rest")
    return M_LM, (M_g - M_LM) / car.e


def friction_force(R_LMx, R_LMz, M_LM: float, car: Carriage) -> float:
    """LM-guide friction, Eqs. (18)–(19): R_LMF = μ(Σ|R_LMx| + Σ|R_LMz| + F_LM), F_LM = K_c M_LM [N]."""
    return car.mu * (sum(abs(r) for r in R_LMx) + sum(abs(r) for r in R_LMz) + car.K_c * abs(M_LM))


def self_locking_denominators(car: Carriage) -> tuple[float, float]:
    """Eq. (23): the denominators d − 2eμ (case i) and d − 2(e−s)μ (case ii) [m]; the drive
    self-locks as either reaches zero."""
    return car.d - 2 * car.e * car.mu, car.d - 2 * (car.e - car.s) * car.mu


def driving_force_case_i(loads: CarriageLoads, car: Carriage) -> float:
    """Eq. (21), both LM blocks pressed (R_LMz1, R_LMz2 > 0) [N]:
    F_By = d/(d−2eμ) {R_a + μ(R_g + 2M_a/d + F_LM + (M_g − M_LM)/e)}."""
    M_LM, F_Bz = roll_split(loads.M_g, car)
    inner = loads.R_a + car.mu * (loads.R_g + 2 * loads.M_a / car.d + car.K_c * M_LM + F_Bz)
    return car.d / (car.d - 2 * car.e * car.mu) * inner


def driving_force_case_ii(loads: CarriageLoads, car: Carriage) -> float:
    """Eq. (22), block LM₁ lifted (R_LMz1 < 0 < R_LMz2) [N]:
    F_By = d/(d−2(e−s)μ) {R_a + μ[(2/d)(M_a + M_t − h R_a − (c/e)(M_g − M_LM)) + F_LM]}."""
    M_LM, F_Bz = roll_split(loads.M_g, car)
    pitch = loads.M_a + loads.M_t - car.h * loads.R_a - car.c * F_Bz
    inner = loads.R_a + car.mu * (2 * pitch / car.d + car.K_c * M_LM)
    return car.d / (car.d - 2 * (car.e - car.s) * car.mu) * inner


def solve_driving_force(loads: CarriageLoads, car: Carriage, warn: bool = True) -> DrivingForce:
    """Solve the carrier equilibrium for F_By with the friction law of Eq. (18), whatever the
    signs of the reactions: each sign pattern gives a linear equation, and the solution whose
    reactions have the assumed signs is kept. A second route to Eqs. (21)–(22), and the one to
    use when the sign case is not known in advance."""
    M_LM, F_Bz = roll_split(loads.M_g, car)
    d, e, s, mu = car.d, car.e, car.s, car.mu
    V = loads.R_g + F_Bz
    P0 = loads.M_t - car.h * loads.R_a - car.c * F_Bz      # pitch moment without the drive
    best = None
    # yaw = (M_a + eF)/d ;  Rz1 = V/2 − (P0 − sF)/d ; Rz2 = V/2 + (P0 − sF)/d
    for sx, s1, s2 in itertools.product((1, -1), repeat=3):
        # F = R_a + μ(2 sx (M_a + eF)/d + s1 Rz1 + s2 Rz2 + K_c|M_LM|), linear in F
        const = loads.R_a + mu * (2 * sx * loads.M_a / d + (s1 + s2) * V / 2
                                  + (s2 - s1) * P0 / d + car.K_c * abs(M_LM))
        coef = 1 - mu * (2 * sx * e / d - (s2 - s1) * s / d)
        if coef <= 0:
            continue
        F = const / coef
        rx = (loads.M_a + e * F) / d
        rz1, rz2 = V / 2 - (P0 - s * F) / d, V / 2 + (P0 - s * F) / d
        tol = 1e-12 * (abs(F) + abs(V) + 1.0)
        if sx * rx < -tol or s1 * rz1 < -tol or s2 * rz2 < -tol:
            continue
        if best is None or F < best[0]:
            best = (F, coef * d, s1, s2, rx, rz1, rz2)
    if best is None:
        if warn:
            warnings.warn("carriage drive is self-locking: no finite driving force moves it "
                          "(Eq. (23)); widen the LM block spacing d, move the screw closer to "
                          "the guide (e) or lower the friction", SelfLockingWarning, stacklevel=2)
        return DrivingForce(math.inf, "self-locking", (math.nan, math.nan), (math.nan, math.nan),
                            F_Bz, M_LM, math.inf, 0.0, True)
    F, denom, s1, s2, rx, rz1, rz2 = best
    case = {(1, 1): "i", (-1, 1): "ii", (1, -1): "ii-mirror", (-1, -1): "both-lifted"}[(s1, s2)]
    friction = friction_force((rx, -rx), (rz1, rz2), M_LM, car)
    return DrivingForce(F, case, (rx, -rx), (rz1, rz2), F_Bz, M_LM, friction, denom, False)


def driving_force_difference(xi, beta, alpha, car: Carriage, length: float, P_g: float):
    """Extra driving force of axis 1 over axis 2, Eq. (24) [N] (case i, guide carrying the
    whole roll moment, M_LM = M_g):

        ΔF_By = d/(d−2eμ) {(α+μ) + [2αβ/(1+β)(1 + μl/d) + μ(2 + K_c l)] ξ(1−ξ)} (1−2ξ) P_g

    α = a/g; P_g the head weight [N]. The beam's own loads are symmetric and cancel.
    """
    xi = np.asarray(xi, float)
    mu, d = car.mu, car.d
    r = stiffness_fraction(beta)
    bracket = 2 * alpha * r * (1 + mu * length / d) + mu * (2 + car.K_c * length)
    return d / (d - 2 * car.e * mu) * ((alpha + mu) + bracket * xi * (1 - xi)) * (1 - 2 * xi) * P_g
