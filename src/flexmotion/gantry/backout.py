"""Back out the X-beam of a published design from the numbers the paper does state.

Park et al. (2003), Sec. 6, give no length, stiffness or mass of the beam, only that the basic
(clamped) system has its fundamental at f_bare without the head and f_head with it, and that
the torque limit gives β ≤ β_T. These three facts fix the three unknowns:

1. f_head/f_bare depends only on the mass ratio μ = M/(m l) (exact frequencies, head at the
   worst position of the travel, which for a symmetric travel is midspan);
2. f_bare fixes √(EI/(m l⁴)) = 2π f_bare/λ₁², λ₁ = 4.7300 (clamped–clamped);
3. with m = M/(μ l) and EI = (2π f_bare/λ₁²)² M l³/μ, the worst joint torque of
   Eqs. (11)+(16) at β_T is proportional to l, so the torque limit gives l.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from ..beam import Section
from . import closed_form as cf
from .design import ClosedFormMethod, Requirements
from .fe import GantryBeam
from .system import Gantry

__all__ = ["BackedOutBeam", "back_out_beam"]


@dataclass(frozen=True)
class BackedOutBeam:
    length: float           # m
    EI: float               # N·m²
    mass_per_length: float  # kg/m
    mass_ratio: float       # head mass / beam mass


def back_out_beam(f_bare_hz: float, f_head_hz: float, head_mass: float, beta_torque: float,
                  req: Requirements, travel=(0.0, 1.0)) -> BackedOutBeam:
    """The beam (l, EI, m) that has clamped fundamentals f_bare_hz without and f_head_hz with
    the head, and whose torque bound (Eqs. (11)+(16), worst head position) is ``beta_torque``."""
    if not 0 < f_head_hz < f_bare_hz:
        raise ValueError("need 0 < f_head_hz < f_bare_hz")
    unit = Section(EI=1.0, mass_per_length=1.0)
    lam1_sq = cf.spring_beam_eigenvalue(np.inf) ** 2

    def head_ratio(mu: float) -> float:
        # nondimensional beam l = EI = m = 1; its clamped fundamental is λ₁²/(2π)
        g = Gantry(GantryBeam(1.0, unit), mu, travel=tuple(travel))
        return ClosedFormMethod(g).clamped_fundamental_hz / (lam1_sq / (2 * np.pi))

    mu = brentq(lambda m: head_ratio(m) - f_head_hz / f_bare_hz, 1e-6, 1e6, xtol=1e-14, rtol=1e-14)
    C2 = (2 * np.pi * f_bare_hz / lam1_sq) ** 2   # EI/(m l⁴) [1/s²]
    g1 = Gantry(GantryBeam(1.0, Section(EI=C2 * head_mass / mu, mass_per_length=head_mass / mu)),
                head_mass, travel=tuple(travel))
    torque_per_length = ClosedFormMethod(g1).joint_torque(beta_torque, req)
    length = req.torque_limit / torque_per_length
    m = head_mass / (mu * length)
    return BackedOutBeam(length, float(C2 * m * length**4), m, mu)
