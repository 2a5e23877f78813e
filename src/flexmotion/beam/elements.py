"""Two-node Hermite-cubic Euler–Bernoulli beam element.

Degrees of freedom per element, in order: (w₁, θ₁, w₂, θ₂), with w the transverse displacement
[m] and θ = dw/dx the slope [rad]. All functions accept an array of element lengths ``L`` and
return stacked matrices of shape (n, 4, 4) or vectors (n, 4), so a whole mesh is built in one
call.
"""

from __future__ import annotations

import numpy as np

__all__ = ["stiffness", "consistent_mass", "uniform_load", "shape_functions", "strain_factor"]

# Element matrices split by powers of the element length L, so that a whole mesh is one
# broadcast: k = EI Σ_p K_p L^(p−3), m = m_l Σ_p M_p L^(p+1).
_K_BY_POWER = (
    np.array([[12, 0, -12, 0], [0, 0, 0, 0], [-12, 0, 12, 0], [0, 0, 0, 0]], float),   # L⁰
    np.array([[0, 6, 0, 6], [6, 0, -6, 0], [0, -6, 0, -6], [6, 0, -6, 0]], float),     # L¹
    np.array([[0, 0, 0, 0], [0, 4, 0, 2], [0, 0, 0, 0], [0, 2, 0, 4]], float),         # L²
)
_M_BY_POWER = (
    np.array([[156, 0, 54, 0], [0, 0, 0, 0], [54, 0, 156, 0], [0, 0, 0, 0]], float) / 420,
    np.array([[0, 22, 0, -13], [22, 0, 13, 0], [0, 13, 0, -22], [-13, 0, -22, 0]], float) / 420,
    np.array([[0, 0, 0, 0], [0, 4, 0, -3], [0, 0, 0, 0], [0, -3, 0, 4]], float) / 420,
)


def _by_power(parts, L: np.ndarray, shift: int) -> np.ndarray:
    L = np.atleast_1d(np.asarray(L, dtype=float))[:, None, None]
    return sum(P * L ** (p + shift) for p, P in enumerate(parts))


def stiffness(EI: float, L: np.ndarray) -> np.ndarray:
    """Element stiffness matrices EI/L³ [[12, 6L, -12, 6L], ...], shape (n, 4, 4) [N/m, N, N·m]."""
    return np.asarray(EI, float)[..., None, None] * _by_power(_K_BY_POWER, L, -3)


def consistent_mass(m: float, L: np.ndarray) -> np.ndarray:
    """Consistent mass matrices m L/420 [[156, 22L, 54, -13L], ...], shape (n, 4, 4) [kg, kg·m, kg·m²]."""
    return np.asarray(m, float)[..., None, None] * _by_power(_M_BY_POWER, L, 1)


def uniform_load(q: float, L: np.ndarray) -> np.ndarray:
    """Consistent nodal loads of a uniform transverse load q [N/m]: q L (1/2, L/12, 1/2, -L/12)."""
    L = np.atleast_1d(np.asarray(L, dtype=float))
    return q * np.stack([L / 2, L * L / 12, L / 2, -L * L / 12], axis=1)


def shape_functions(s: np.ndarray, L: np.ndarray, derivative: int = 0) -> np.ndarray:
    """Hermite shape functions (or their x-derivatives) at local coordinate s = x/L ∈ [0, 1].

    Returns shape (n, 4) for arrays ``s`` and ``L`` of length n; ``derivative`` 0, 1 or 2.
    """
    s = np.asarray(s, dtype=float)
    L = np.asarray(L, dtype=float)
    if derivative == 0:
        N = [1 - 3 * s**2 + 2 * s**3, L * (s - 2 * s**2 + s**3), 3 * s**2 - 2 * s**3, L * (-s**2 + s**3)]
    elif derivative == 1:
        N = [(-6 * s + 6 * s**2) / L, 1 - 4 * s + 3 * s**2, (6 * s - 6 * s**2) / L, -2 * s + 3 * s**2]
    elif derivative == 2:
        N = [(-6 + 12 * s) / L**2, (-4 + 6 * s) / L, (6 - 12 * s) / L**2, (-2 + 6 * s) / L]
    else:
        raise ValueError("derivative must be 0, 1 or 2")
    return np.stack(np.broadcast_arrays(*N), axis=-1)


def strain_factor(EI: float, L: np.ndarray) -> np.ndarray:
    """Factor C of the element stiffness, k = CᵀC, shape (n, 2, 4).

    The curvature of a Hermite cubic is linear along the element, so with its mean κ̄ and its
    change Δκ the strain energy is ½ EI L (κ̄² + Δκ²/12): the rows are √(EI L)·N''(½) and
    √(EI L/12)·(N''(1) − N''(0)). Used to evaluate φᵀKφ = |Cφ|² without cancellation.
    """
    L = np.atleast_1d(np.asarray(L, dtype=float))
    EI = np.broadcast_to(np.asarray(EI, float), L.shape)
    zero, one = np.zeros_like(L), np.ones_like(L)
    mean = shape_functions(0.5 * one, L, 2)
    change = shape_functions(one, L, 2) - shape_functions(zero, L, 2)
    return np.stack([np.sqrt(EI * L)[:, None] * mean, np.sqrt(EI * L / 12)[:, None] * change], axis=1)
