"""The gantry as a whole: X-beam, head, carriages and the loads they pass to each other."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from . import closed_form as cf
from .carriage import Carriage, CarriageLoads
from .fe import GantryBeam

__all__ = ["STANDARD_GRAVITY", "Gantry", "checked_beta"]

STANDARD_GRAVITY = 9.80665  # m/s²


@dataclass(frozen=True)
class Gantry:
    """A dual-drive gantry: the X-beam, the head (mass [kg], offsets ε_y, ε_z of its mass centre
    from the beam's shear centre [m]), the head travel as fractions of the beam length, and
    optionally the carriage geometry for the driving forces."""

    beam: GantryBeam
    head_mass: float
    head_offset_y: float = 0.0
    head_offset_z: float = 0.0
    travel: tuple[float, float] = (0.0, 1.0)
    carriage: Carriage | None = None
    gravity: float = STANDARD_GRAVITY

    @property
    def length(self) -> float:
        return self.beam.length

    @property
    def EI(self) -> float:
        return self.beam.EI

    def inertia_loads(self, acceleration: float) -> tuple[float, float]:
        """(w_a, P_a): inertia load of the beam per length [N/m] and of the head [N]."""
        return self.beam.mass_per_length * acceleration, self.head_mass * acceleration

    def weights(self) -> tuple[float, float]:
        """(w_g, P_g): beam weight per length [N/m] and head weight [N]."""
        return self.beam.mass_per_length * self.gravity, self.head_mass * self.gravity

    def travel_grid(self, n: int) -> np.ndarray:
        return np.linspace(self.travel[0], self.travel[1], n)

    def axis_loads(self, xi: float, beta: float, acceleration: float,
                   mismatch: float = 0.0) -> tuple[CarriageLoads, CarriageLoads]:
        """Loads on carriages 1 and 2 with the head at ξ: Eqs. (7)–(16).

        ``mismatch`` is δ_y = g₂ − g₁ [m], Eq. (17), signed: its moment, Eq. (16), enters the
        two joints with opposite signs (−M_δ at joint 1, +M_δ at joint 2 in the sign of
        Eqs. (11)–(12), as the FE model shows), with the end shears −2M_δ/l and +2M_δ/l that
        balance them, which Eqs. (13)–(14) leave out (erratum E9). The torsion M_t of Eq. (15) is shared by the two
        joints as by a shaft fixed at both ends: (1−ξ)M_t and ξM_t (our assumption; the paper
        does not say how it divides).
        """
        w_a, P_a = self.inertia_loads(acceleration)
        w_g, P_g = self.weights()
        R_a1, R_a2 = cf.inertial_reactions(xi, beta, w_a, P_a, self.length)
        R_g1, R_g2 = cf.gravity_reactions(xi, w_g, P_g, self.length)
        M_a1, M_a2 = cf.inertial_joint_moments(xi, beta, w_a, P_a, self.length)
        M_g1, M_g2 = cf.gravity_moments(xi, w_g, P_g, self.length)
        M_d = float(cf.mismatch_moment(beta, mismatch, self.EI, self.length))
        V_d = 2 * M_d / self.length      # the shear pair that balances the two M_d (erratum E9)
        M_t = cf.torsion_moment(P_g, P_a, self.head_offset_y, self.head_offset_z)
        return (CarriageLoads(float(R_a1) - V_d, float(R_g1), float(M_a1) - M_d, float(M_g1), (1 - xi) * M_t),
                CarriageLoads(float(R_a2) + V_d, float(R_g2), float(M_a2) + M_d, float(M_g2), xi * M_t))

    def __post_init__(self) -> None:
        lo, hi = self.travel
        if not (0.0 <= lo < hi <= 1.0):
            raise ValueError(f"travel must satisfy 0 <= start < end <= 1, got {self.travel}")
        if not (math.isfinite(self.head_mass) and self.head_mass >= 0):
            raise ValueError("head_mass must be >= 0")


def checked_beta(value, name: str = "beta") -> float:
    """A stiffness ratio β = k l/(6 EI) [-] as a float: a number >= 0 (inf: clamped joints);
    an InputError naming ``name`` otherwise."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: not a number ({value!r})") from None
    if math.isnan(v):
        raise InputError(f"{name}: not a number ({value!r})")
    if v < 0:
        raise InputError(f"{name}: must be >= 0 (got {value!r})")
    return v
