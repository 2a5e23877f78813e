"""Shared Euler–Bernoulli beam core: sections, Hermite-cubic elements, static and modal solves."""

from .model import BeamModel, BeamModelError, ModalSolution, StaticSolution
from .section import ALUMINIUM, STEEL, Material, Section

__all__ = ["BeamModel", "BeamModelError", "ModalSolution", "StaticSolution",
           "Material", "Section", "STEEL", "ALUMINIUM"]
