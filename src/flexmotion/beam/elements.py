"""Two-node Hermite-cubic Euler–Bernoulli beam element.

Degrees of freedom per element, in order: (w₁, θ₁, w₂, θ₂), with w the transverse displacement
[m] and θ = dw/dx the slope [rad]. All functions accept an array of element lengths ``L`` and
return stacked matrices of shape (n, 4, 4) or vectors (n, 4), so a whole mesh is built in one
call.
"""

from __future__ import annotations

import numpy as np


def stiffness(EI: float, L: np.ndarray) -> np.ndarray:
    """Element stiffness matrices EI/L³ [[12, 6L, -12, 6L], ...], shape (n, 4, 4) [N/m, N, N·m]."""
    L = np.atleast_1d(np.asarray(L, dtype=float))
    k = np.empty((L.size, 4, 4))
    L2 = L * L
    k[:, 0] = np.stack([12 + 0 * L, 6 * L, -12 + 0 * L, 6 * L], axis=1)
    k[:, 1] = np.stack([6 * L, 4 * L2, -6 * L, 2 * L2], axis=1)
    k[:, 2] = np.stack([-12 + 0 * L, -6 * L, 12 + 0 * L, -6 * L], axis=1)
    k[:, 3] = np.stack([6 * L, 2 * L2, -6 * L, 4 * L2], axis=1)
    return k * (EI / L**3)[:, None, None]


def consistent_mass(m: float, L: np.ndarray) -> np.ndarray:
    """Consistent mass matrices m L/420 [[156, 22L, 54, -13L], ...], shape (n, 4, 4) [kg, kg·m, kg·m²]."""
    L = np.atleast_1d(np.asarray(L, dtype=float))
    M = np.empty((L.size, 4, 4))
    L2 = L * L
    M[:, 0] = np.stack([156 + 0 * L, 22 * L, 54 + 0 * L, -13 * L], axis=1)
    M[:, 1] = np.stack([22 * L, 4 * L2, 13 * L, -3 * L2], axis=1)
    M[:, 2] = np.stack([54 + 0 * L, 13 * L, 156 + 0 * L, -22 * L], axis=1)
    M[:, 3] = np.stack([-13 * L, -3 * L2, -22 * L, 4 * L2], axis=1)
    return M * (m * L / 420.0)[:, None, None]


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
    zero, one = np.zeros_like(L), np.ones_like(L)
    mean = shape_functions(0.5 * one, L, 2)
    change = shape_functions(one, L, 2) - shape_functions(zero, L, 2)
    return np.stack([np.sqrt(EI * L)[:, None] * mean, np.sqrt(EI * L / 12)[:, None] * change], axis=1)
