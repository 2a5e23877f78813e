"""Finite-element counterparts of the gantry closed forms, built on the shared beam core.

The X-beam is meshed with Hermite-cubic elements, pinned at both carriages (with prescribed
tracking errors e₁, e₂ as support displacements), with rotational springs k = 6EIβ/l
(β = ∞: clamped) and the head as a point load (statics) or a point mass (modes). Static nodal
values are exact for any mesh; frequencies converge as h⁴. These functions are the model the
closed forms are checked against and the "FE" route of the design procedure.

Signs follow :mod:`flexmotion.gantry.closed_form`: inertia loads w_a, P_a act against +y.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..beam import BeamModel, Section
from .closed_form import joint_stiffness

__all__ = ["MODAL_ELEMENTS", "STATIC_ELEMENTS", "GantryBeam", "beam_model", "frequencies", "head_displacement",
           "head_rotation", "joint_moments", "joint_reactions", "static_solution", "worst_head_error"]


@dataclass(frozen=True)
class GantryBeam:
    """The X-beam: length [m] and section (EI [N·m²], mass per length [kg/m])."""

    length: float
    section: Section

    @property
    def EI(self) -> float:
        return self.section.EI

    @property
    def mass_per_length(self) -> float:
        return self.section.mass_per_length


STATIC_ELEMENTS = 8    # nodal values are exact for any mesh; a few elements suffice
MODAL_ELEMENTS = 100   # fundamental within ~4e-9 of the exact value (tests/test_gantry_closed_form.py)


def beam_model(beam: GantryBeam, beta: float, n_elements: int, e1: float = 0.0,
               e2: float = 0.0) -> BeamModel:
    """Pinned–pinned beam with end rotational springs of ratio β and support displacements."""
    k = float(joint_stiffness(beta, beam.EI, beam.length))
    model = BeamModel(beam.length, beam.section, n_elements)
    model.pin(0.0, e1).pin(beam.length, e2)
    model.rotational_spring(0.0, k).rotational_spring(beam.length, k)
    return model


def static_solution(beam: GantryBeam, beta: float, xi: float, w: float = 0.0, P: float = 0.0,
                    e1: float = 0.0, e2: float = 0.0, n_elements: int = STATIC_ELEMENTS):
    """Static solution under inertia loads w [N/m], P [N] (acting against +y) at ξ and tracking
    errors e₁, e₂ [m] at the joints."""
    model = beam_model(beam, beta, n_elements, e1, e2)
    model.distributed_load(-w).point_load(xi * beam.length, force=-P)
    return model.static()


def head_displacement(beam, beta, xi, w=0.0, P=0.0, e1=0.0, e2=0.0, n_elements=STATIC_ELEMENTS):
    """FE head position error e_F at ξ [m] (counterpart of Eq. (5))."""
    return float(static_solution(beam, beta, xi, w, P, e1, e2, n_elements).deflection(xi * beam.length)[0])


def worst_head_error(beam, beta, xi, sync_error, w=0.0, P=0.0, n_elements=STATIC_ELEMENTS):
    """FE counterpart of :func:`closed_form.worst_head_error` [m]: |e_F| with one end delayed
    (or ahead) by the synchronous error and the other on command, the worst of the four."""
    e = sync_error
    return max(abs(head_displacement(beam, beta, xi, w, P, e1, e2, n_elements))
               for e1, e2 in ((-e, 0.0), (0.0, -e), (e, 0.0), (0.0, e)))


def head_rotation(beam, beta, xi, e1=0.0, e2=0.0, w=0.0, P=0.0, n_elements=STATIC_ELEMENTS):
    """FE beam slope at the head [rad] (counterpart of the rotational error, Fig. 6)."""
    return float(static_solution(beam, beta, xi, w, P, e1, e2, n_elements).slope(xi * beam.length)[0])


def joint_moments(beam, beta, xi, w=0.0, P=0.0, e1=0.0, e2=0.0, n_elements=STATIC_ELEMENTS):
    """FE joint moments (M₁, M₂) [N·m] with the sign of Eqs. (11)–(12) and (16)."""
    sol = static_solution(beam, beta, xi, w, P, e1, e2, n_elements)
    return sol.support_moment(0.0), -sol.support_moment(beam.length)


def joint_reactions(beam, beta, xi, w=0.0, P=0.0, n_elements=STATIC_ELEMENTS):
    """FE joint reactions (R₁, R₂) [N] under the loads (counterparts of Eqs. (9)–(10), (13)–(14))."""
    sol = static_solution(beam, beta, xi, w, P, 0.0, 0.0, n_elements)
    return sol.support_force(0.0), sol.support_force(beam.length)


def frequencies(beam: GantryBeam, beta: float, head_mass: float = 0.0, xi: float = 0.5,
                n_modes: int = 3, n_elements: int = MODAL_ELEMENTS,
                head_inertia: float = 0.0) -> np.ndarray:
    """Lowest natural frequencies [Hz] of the beam with end springs and the head mass at ξ."""
    model = beam_model(beam, beta, n_elements)
    if head_mass or head_inertia:
        model.point_mass(xi * beam.length, head_mass, head_inertia)
    return model.modes(n_modes).frequencies_hz
