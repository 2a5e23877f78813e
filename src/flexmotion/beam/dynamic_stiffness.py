"""Exact natural frequencies of a piecewise-uniform beam by the dynamic stiffness method with
the Wittrick–Williams eigenvalue count.

Between attachment points the beam is solved exactly (trigonometric and hyperbolic functions),
so no mesh error enters: this is the reference the finite-element modes are tested against,
including a head mass at any position. W. H. Wittrick and F. W. Williams, "A general algorithm
for computing natural frequencies of elastic structures", Q. J. Mech. Appl. Math. 24 (1971).
"""

from __future__ import annotations

import numpy as np

from . import elements
from .model import BeamModel

# Below this frequency parameter λ = L (m ω²/EI)^¼ the closed form loses digits to cancellation
# (1 − cos λ cosh λ ≈ λ⁴/6: a relative error of about eps/λ⁴, 1e-10 at λ = 0.05, and a division
# by zero once λ⁴ is below eps), while its limit K − ω² M_consistent is off by O(λ⁸): against
# an extended-precision evaluation the two errors cross near λ = 0.12 (both ~1e-12); at 0.1 the
# limit is within 3e-13 of it.
SMALL_LAMBDA = 0.1


def segment_dynamic_stiffness(EI: float, m: float, L: float, omega: float) -> np.ndarray:
    """Exact 4×4 dynamic stiffness of a uniform Euler–Bernoulli segment, DOFs (w₁, θ₁, w₂, θ₂)
    as in :mod:`flexmotion.beam.elements`; K − ω² M_consistent, its limit as ω → 0, below
    :data:`SMALL_LAMBDA`."""
    lam = L * (m * omega**2 / EI) ** 0.25
    if lam < SMALL_LAMBDA:
        Ls = np.array([L])
        return elements.stiffness(EI, Ls)[0] - omega**2 * elements.consistent_mass(m, Ls)[0]
    s, c, S, C = np.sin(lam), np.cos(lam), np.sinh(lam), np.cosh(lam)
    delta = 1.0 - c * C
    a = EI / (L**3 * delta)
    d11 = a * lam**3 * (s * C + c * S)
    d12 = a * L * lam**2 * s * S
    d13 = -a * lam**3 * (s + S)
    d14 = a * L * lam**2 * (C - c)
    d22 = a * L**2 * lam * (s * C - c * S)
    d24 = a * L**2 * lam * (S - s)
    return np.array([[d11, d12, d13, d14],
                     [d12, d22, -d14, d24],
                     [d13, -d14, d11, -d12],
                     [d14, d24, -d12, d22]])


def clamped_count(EI: float, m: float, L: float, omega: float) -> int:
    """Number of clamped–clamped natural frequencies of a segment below ω (the J₀ term)."""
    lam = L * (m * omega**2 / EI) ** 0.25
    if lam < 4.0:      # below the first clamped-clamped root, λ = 4.730 (the sign test would read rounding)
        return 0
    i = int(np.floor(lam / np.pi))
    sg = np.sign(1.0 - np.cos(lam) * np.cosh(lam))
    return int(i - (1 - (-1) ** i * sg) / 2)


def exact_frequencies(model: BeamModel, n_modes: int = 3, rtol: float = 1e-13) -> np.ndarray:
    """Lowest ``n_modes`` natural frequencies [Hz] of ``model`` without discretisation error.

    Uses the model's supports, springs and point masses; segments run between attachment
    points. Each frequency is bracketed by the Wittrick–Williams count and bisected to ``rtol``.
    """
    if not model.uniform or any(a.hinge for a in model.attachments):
        raise ValueError("exact_frequencies handles a uniform beam without hinges")
    EI, m, length = model.section.EI, model.section.mass_per_length, model.length
    pts = np.union1d([0.0, length], [a.x for a in model.attachments])
    pts = pts[np.concatenate([[True], np.diff(pts) > model.snap_distance])]
    seg = np.diff(pts)
    n_dof = 2 * pts.size
    fixed, spring, mass = set(), np.zeros(n_dof), np.zeros(n_dof)
    for a in model.attachments:
        base = 2 * int(np.argmin(np.abs(pts - a.x)))  # the attachment's (snapped) point
        fixed.update(base + d for d in a.fix)
        for d, k in a.spring.items():
            spring[base + d] += k
        for d, mm in a.mass.items():
            mass[base + d] += mm
    free = np.array([i for i in range(n_dof) if i not in fixed], dtype=int)

    def count_below(omega: float) -> int:
        D = np.diag(spring - omega**2 * mass)
        j0 = 0
        for e, L in enumerate(seg):
            idx = slice(2 * e, 2 * e + 4)
            D[idx, idx] += segment_dynamic_stiffness(EI, m, L, omega)
            j0 += clamped_count(EI, m, L, omega)
        if free.size == 0:  # a single fully clamped segment: only its own modes count
            return j0
        eig = np.linalg.eigvalsh(D[np.ix_(free, free)])
        return j0 + int(np.sum(eig < 0))

    # Upper bracket: grow from the clamped–clamped value of the whole beam until enough modes.
    freqs = []
    scale = np.sqrt(EI / (m * length**4))
    hi = ((n_modes + 1.5) * np.pi) ** 2 * scale
    while count_below(hi) < n_modes:
        hi *= 2.0
    for n in range(1, n_modes + 1):
        lo, up = (freqs[-1] if freqs else 0.0), hi
        while up - lo > rtol * up:
            mid = 0.5 * (lo + up)
            if count_below(mid) >= n:
                up = mid
            else:
                lo = mid
        freqs.append(0.5 * (lo + up))
    return np.array(freqs) / (2 * np.pi)


__all__ = ["segment_dynamic_stiffness", "clamped_count", "exact_frequencies"]
