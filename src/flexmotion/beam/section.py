"""Section properties of a uniform Euler–Bernoulli beam (SI units).

A :class:`Section` carries the two numbers the beam equations need: the bending stiffness
``EI`` [N·m²] and the mass per unit length ``mass_per_length`` [kg/m]. Build it directly or from
a material and a rectangular, box or tube cross-section. Bending is about the axis parallel to
the width ``b`` (the height ``h`` is the depth in the bending plane).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["Material", "Section", "STEEL", "ALUMINIUM"]


def _positive(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value) or value <= 0.0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return value


@dataclass(frozen=True)
class Material:
    """Linear-elastic isotropic material: Young's modulus ``E`` [Pa], density ``rho`` [kg/m³]."""

    E: float
    rho: float
    name: str = ""

    def __post_init__(self) -> None:
        _positive("E", self.E)
        _positive("rho", self.rho)


STEEL = Material(E=210e9, rho=7850.0, name="steel")
ALUMINIUM = Material(E=70e9, rho=2700.0, name="aluminium")


@dataclass(frozen=True)
class Section:
    """Bending stiffness ``EI`` [N·m²] and mass per unit length ``mass_per_length`` [kg/m].

    ``rotary_inertia_per_length`` [kg·m] (ρI) is carried for completeness; the
    Euler–Bernoulli elements of this package neglect it.
    """

    EI: float
    mass_per_length: float
    area: float | None = None
    second_moment: float | None = None

    def __post_init__(self) -> None:
        _positive("EI", self.EI)
        _positive("mass_per_length", self.mass_per_length)

    @classmethod
    def from_material(cls, material: Material, area: float, second_moment: float) -> Section:
        """Section from a material and the area A [m²] and second moment I [m⁴]."""
        area = _positive("area", area)
        second_moment = _positive("second_moment", second_moment)
        return cls(EI=material.E * second_moment, mass_per_length=material.rho * area,
                   area=area, second_moment=second_moment)

    @classmethod
    def rectangle(cls, material: Material, b: float, h: float) -> Section:
        """Solid rectangle b × h [m]; I = b h³/12."""
        b, h = _positive("b", b), _positive("h", h)
        return cls.from_material(material, b * h, b * h**3 / 12.0)

    @classmethod
    def box(cls, material: Material, b: float, h: float, t: float) -> Section:
        """Rectangular hollow section, outer b × h [m], uniform wall thickness t [m]."""
        b, h, t = _positive("b", b), _positive("h", h), _positive("t", t)
        if 2.0 * t >= min(b, h):
            raise ValueError(f"t must be less than half the smaller outer side, got t={t}")
        bi, hi = b - 2.0 * t, h - 2.0 * t
        return cls.from_material(material, b * h - bi * hi, (b * h**3 - bi * hi**3) / 12.0)

    @classmethod
    def tube(cls, material: Material, D: float, t: float) -> Section:
        """Circular tube of outer diameter D [m] and wall thickness t [m] (t = D/2: solid)."""
        D, t = _positive("D", D), _positive("t", t)
        if 2.0 * t > D:
            raise ValueError(f"t must not exceed D/2, got t={t}, D={D}")
        Di = D - 2.0 * t
        return cls.from_material(material, math.pi * (D**2 - Di**2) / 4.0,
                                 math.pi * (D**4 - Di**4) / 64.0)
