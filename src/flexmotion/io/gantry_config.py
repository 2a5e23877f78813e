"""TOML configuration of a gantry design: schema, validation and conversion to model objects.

Every key is in SI units. Unknown keys are errors. See examples/gantry_chip_mounter.toml.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, ValidationError, field_validator, model_validator

from ..beam import Material, Section
from ..gantry.carriage import Carriage
from ..gantry.design import Requirements
from ..gantry.fe import GantryBeam
from ..gantry.system import STANDARD_GRAVITY, Gantry
from .errors import InputError
from .schema import Finite, NonNegative, Positive, Strict, describe, read_toml

Fraction = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
BetaValue = Annotated[float, Field(ge=0)]  # inf allowed: clamped joints


class MaterialConfig(Strict):
    E: Positive = Field(description="Young's modulus [Pa]")
    rho: Positive = Field(description="density [kg/m^3]")


class SectionConfig(Strict):
    shape: Literal["rectangle", "box", "tube"]
    b: Positive | None = Field(None, description="width [m] (rectangle, box)")
    h: Positive | None = Field(None, description="depth in the bending plane [m] (rectangle, box)")
    t: Positive | None = Field(None, description="wall thickness [m] (box, tube)")
    D: Positive | None = Field(None, description="outer diameter [m] (tube)")

    @model_validator(mode="after")
    def _needs(self):
        need = {"rectangle": ("b", "h"), "box": ("b", "h", "t"), "tube": ("D", "t")}[self.shape]
        for key in need:
            if getattr(self, key) is None:
                raise ValueError(f"{key} is required for a {self.shape} section")
        for key in {"b", "h", "t", "D"} - set(need):
            if getattr(self, key) is not None:
                raise ValueError(f"{key} is not used by a {self.shape} section")
        return self


class BeamConfig(Strict):
    length: Positive = Field(description="X-beam length between the joints [m]")
    EI: Positive | None = Field(None, description="bending stiffness in the motion plane [N m^2]")
    mass_per_length: Positive | None = Field(None, description="[kg/m]")
    section: SectionConfig | None = None
    material: MaterialConfig | None = None

    @model_validator(mode="after")
    def _one_way(self):
        direct = self.EI is not None or self.mass_per_length is not None
        built = self.section is not None or self.material is not None
        if direct and built:
            raise ValueError("give either EI and mass_per_length, or section and material, not both")
        if built and (self.section is None or self.material is None):
            raise ValueError("section and material must be given together")
        if not built and (self.EI is None or self.mass_per_length is None):
            raise ValueError("EI and mass_per_length are required (or section and material)")
        return self

    def to_section(self) -> Section:
        if self.section is None:
            return Section(EI=self.EI, mass_per_length=self.mass_per_length)
        m = Material(E=self.material.E, rho=self.material.rho)
        s = self.section
        try:
            if s.shape == "rectangle":
                return Section.rectangle(m, s.b, s.h)
            if s.shape == "box":
                return Section.box(m, s.b, s.h, s.t)
            return Section.tube(m, s.D, s.t)
        except ValueError as exc:
            raise InputError(f"beam.section: {exc}") from None


class HeadConfig(Strict):
    mass: NonNegative = Field(description="head mass [kg]")
    offset_y: Finite = Field(0.0, description="offset of the head's mass centre from the shear centre in y [m] (Eq. 15)")
    offset_z: Finite = Field(0.0, description="offset in z [m] (Eq. 15)")
    travel: Annotated[list[Fraction], Field(min_length=2, max_length=2)] = Field(
        [0.0, 1.0], description="head travel as [start, end] fractions of the length")

    @field_validator("travel")
    @classmethod
    def _travel(cls, v):
        if not v[0] < v[1]:
            raise ValueError("travel start must be less than travel end")
        return v


class RequirementsConfig(Strict):
    bandwidth_hz: Positive
    head_error_limit: Positive = Field(description="[m]")
    sync_error_normal: NonNegative = Field(description="[m]")
    acceleration: NonNegative = Field(description="[m/s^2]")
    mismatch_abnormal: NonNegative = Field(description="[m]")
    torque_limit: Positive = Field(description="[N m]")


class CarriageConfig(Strict):
    d: Positive = Field(description="LM block spacing along y [m]")
    e: NonNegative = Field(description="ball-screw offset from the LM rail in x [m]")
    s: Finite = Field(description="ball-screw height above the LM blocks [m]")
    h: Finite = Field(description="joint height above the LM blocks [m]")
    c: Finite = Field(description="nut distance from the blocks' centre along y [m]")
    mu: NonNegative = Field(description="LM-guide friction coefficient [-]")
    K_c: NonNegative = Field(description="roll moment to friction load factor [1/m]")
    lm_roll_capacity: Annotated[float, Field(gt=0)] = Field(math.inf, description="roll moment the guide takes [N m]")

    @model_validator(mode="after")
    def _lever(self):
        if self.e == 0 and math.isfinite(self.lm_roll_capacity):
            raise ValueError("e must be > 0 when lm_roll_capacity is finite (the screw takes the excess roll moment)")
        return self


class AnalysisConfig(Strict):
    design_beta: BetaValue | None = Field(None, description="beta to evaluate in detail (default: middle of the window)")
    betas: list[BetaValue] = Field([0.0, 0.5, 1.0, 2.0, math.inf], description="betas for tables")
    n_modes: Annotated[int, Field(ge=1, le=10)] = 3
    fe_elements: Annotated[int, Field(ge=4, le=2000)] = 100


class ReferenceConfig(Strict):
    """Published values to compare with (optional): the paper's bounds."""
    bandwidth_min: NonNegative | None = None
    head_error_min: NonNegative | None = None
    torque_max: NonNegative | None = None
    note: str = ""


class GantryConfig(Strict):
    title: str = "gantry"
    gravity: Positive = STANDARD_GRAVITY
    beam: BeamConfig
    head: HeadConfig
    requirements: RequirementsConfig
    carriage: CarriageConfig | None = None
    analysis: AnalysisConfig = AnalysisConfig()
    reference: ReferenceConfig | None = None

    def gantry(self) -> Gantry:
        car = None if self.carriage is None else Carriage(**self.carriage.model_dump())
        return Gantry(GantryBeam(self.beam.length, self.beam.to_section()), self.head.mass,
                      self.head.offset_y, self.head.offset_z, tuple(self.head.travel), car,
                      self.gravity)

    def requirements_obj(self) -> Requirements:
        return Requirements(**self.requirements.model_dump())


def parse_gantry_config(data: dict, source: str = "config") -> GantryConfig:
    """Validate a parsed TOML mapping; raise :class:`InputError` naming the first bad key."""
    try:
        cfg = GantryConfig.model_validate(data)
    except ValidationError as exc:
        raise InputError(f"{source}: {describe(exc.errors()[0])}") from None
    try:
        cfg.beam.to_section()   # the section's own geometry checks (wall thickness, ...)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None
    return cfg


def load_gantry_config(path: str | Path) -> GantryConfig:
    """Read and validate a gantry TOML file."""
    return parse_gantry_config(read_toml(path), str(path))
