"""LM-guide friction and driving force of a carriage along a time history: the carrier
equilibrium of :func:`flexmotion.gantry.carriage.solve_driving_force` (Eqs. (18)–(22) of Park et
al. 2003, docs/gantry_carriage.md), vectorised over samples and for either direction of motion.

The paper writes the equilibrium for motion in +y (friction opposing it). For motion in −y the
carrier is the mirror image in y: the y-force R_a, the moments about z (M_a) and about x (M_t)
and the nut's y-offset c change sign, the weight R_g and the roll moment M_g (about y) do not,
so F_By(−) = −F_By(mirrored loads, c → −c). :func:`driving_forces` takes the direction of each
sample; :func:`driving_force_scalar` is the same for one carriage and one sample in plain floats
(fast inside a time-stepping loop). Both are tested against ``solve_driving_force``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from .carriage import Carriage

__all__ = ["driving_force_scalar", "driving_forces"]

_PATTERNS = tuple(itertools.product((1, -1), repeat=3))   # (sign of R_LMx1, R_LMz1, R_LMz2)


def _roll(M_g, car: Carriage):
    M_g = np.asarray(M_g, float)
    M_LM = np.sign(M_g) * np.minimum(np.abs(M_g), car.lm_roll_capacity)
    excess = M_g - M_LM
    if np.any(excess != 0) and car.e == 0:
        raise ValueError("the roll moment exceeds the guide's rating and the screw has no lever (e = 0)")
    F_Bz = np.where(excess != 0, excess / (car.e if car.e else 1.0), 0.0)
    return M_LM, F_Bz


def driving_forces(R_a, R_g, M_a, M_g, M_t, car: Carriage, direction=1.0):
    """Driving force F_By [N] and LM friction R_LMF [N] (magnitude, along the motion) of one
    carriage for arrays of loads (see :class:`~flexmotion.gantry.carriage.CarriageLoads`) moving
    in ``direction`` (+1 or −1 per sample): the lowest F_By whose reactions have the signs
    assumed, as ``solve_driving_force``. Self-locking samples give F_By = inf.

    Returns (F_By, friction, case) with case 0 = 'i', 1 = 'ii', 2 = 'ii-mirror',
    3 = 'both-lifted', −1 = self-locking.
    """
    R_a, R_g, M_a, M_g, M_t, sgn = np.broadcast_arrays(*(np.asarray(x, float) for x in
                                                        (R_a, R_g, M_a, M_g, M_t, direction)))
    sgn = np.where(sgn < 0, -1.0, 1.0)
    Ra, Ma, Mt, cc = sgn * R_a, sgn * M_a, sgn * M_t, sgn * car.c
    M_LM, F_Bz = _roll(M_g, car)
    d, e, s, mu = car.d, car.e, car.s, car.mu
    V = R_g + F_Bz
    P0 = Mt - car.h * Ra - cc * F_Bz
    best = np.full(R_a.shape, np.inf)
    case = np.full(R_a.shape, -1)
    names = {(1, 1): 0, (-1, 1): 1, (1, -1): 2, (-1, -1): 3}
    for sx, s1, s2 in _PATTERNS:
        const = Ra + mu * (2 * sx * Ma / d + (s1 + s2) * V / 2 + (s2 - s1) * P0 / d + car.K_c * np.abs(M_LM))
        coef = 1 - mu * (2 * sx * e / d - (s2 - s1) * s / d)
        if coef <= 0:
            continue
        F = const / coef
        rx = (Ma + e * F) / d
        rz1, rz2 = V / 2 - (P0 - s * F) / d, V / 2 + (P0 - s * F) / d
        tol = 1e-12 * (np.abs(F) + np.abs(V) + 1.0)
        ok = (sx * rx >= -tol) & (s1 * rz1 >= -tol) & (s2 * rz2 >= -tol) & (F < best)
        best = np.where(ok, F, best)
        case = np.where(ok, names[(s1, s2)], case)
    F_By = sgn * best
    friction = np.where(np.isfinite(best), best - Ra, np.inf)
    return F_By, friction, case


def driving_force_scalar(R_a: float, R_g: float, M_a: float, M_g: float, M_t: float,
                         car: Carriage, direction: float = 1.0) -> tuple[float, float]:
    """(F_By, friction magnitude) for one carriage and one sample; as :func:`driving_forces`
    (inf, inf when self-locking)."""
    sg = -1.0 if direction < 0 else 1.0
    Ra, Ma, Mt, cc = sg * R_a, sg * M_a, sg * M_t, sg * car.c
    cap = car.lm_roll_capacity
    M_LM = math.copysign(min(abs(M_g), cap), M_g)
    F_Bz = (M_g - M_LM) / car.e if M_LM != M_g else 0.0
    d, e, s, mu = car.d, car.e, car.s, car.mu
    V = R_g + F_Bz
    P0 = Mt - car.h * Ra - cc * F_Bz
    KM = car.K_c * abs(M_LM)
    best = math.inf
    for sx, s1, s2 in _PATTERNS:
        coef = 1 - mu * (2 * sx * e / d - (s2 - s1) * s / d)
        if coef <= 0:
            continue
        F = (Ra + mu * (2 * sx * Ma / d + (s1 + s2) * V / 2 + (s2 - s1) * P0 / d + KM)) / coef
        if F >= best:
            continue
        tol = 1e-12 * (abs(F) + abs(V) + 1.0)
        q = (P0 - s * F) / d
        if sx * (Ma + e * F) / d < -tol or s1 * (V / 2 - q) < -tol or s2 * (V / 2 + q) < -tol:
            continue
        best = F
    if math.isinf(best):
        return math.inf, math.inf
    return sg * best, best - Ra
