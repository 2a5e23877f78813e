"""TOML configuration of a gantry: schema, validation and its translation into domain objects
(:func:`load_gantry` returns a :class:`~flexmotion.gantry.case.GantryCase`; this module is the
one place the file's tables become a Gantry, Requirements and a DynamicSetup).

Every key is in SI units. Unknown keys are errors. The design procedure needs [beam], [head] and
[requirements]; the simulation in time (``gantry simulate``, ``gantry sweep``, the settling-time
requirement) also needs [drive], [servo] and [move], and reads [mismatch] and [dynamics] when
given. See examples/gantry_chip_mounter.toml and docs/gantry_dynamics.md.
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Literal

from pydantic import Field, ValidationError, field_validator, model_validator

from ..beam import Material, Section
from ..gantry.carriage import Carriage
from ..gantry.case import DYNAMICS_TABLES, AnalysisOptions, GantryCase
from ..gantry.design import Requirements
from ..gantry.fe import GantryBeam
from ..gantry.setup import Drive, DynamicSetup, DynamicsOptions, Mismatch, Move, head_grid_step
from ..gantry.system import STANDARD_GRAVITY, Gantry
from .errors import InputError
from .limits import check_grid
from .schema import MASS_RATIO, Finite, NonNegative, Strict, bounded, describe, in_range, quantity, read_toml

__all__ = ["GantryConfig", "ToleranceConfig", "flatten_tolerances", "load_gantry", "load_gantry_config",
           "parse_gantry_config"]

Fraction = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]
BetaValue = Annotated[float, Field(ge=0)]  # inf allowed: clamped joints

# The ranges (schema.py). The paper's chip mounter: a 1.2 m beam of EI 7e5 N m^2 and 30 kg/m, a
# 20 kg head, errors of tens of micrometres, 40 m/s^2, 500 N m; its drives: 12 kg carriages, a
# 20 mm lead, 1e8 N/m, a 10 kHz servo. The ranges reach from a millimetre stage to a kilometre
# span and far beyond any drive built.
LENGTH = (1e-3, 1e3)           # m: the beam
EI_RANGE = (1e-6, 1e14)        # N m^2: a 1 mm wire of rubber to a bridge girder
MASS_PER_LENGTH = (1e-6, 1e6)  # kg/m
DIMENSION = (1e-6, 1e2)        # m: a section's sides and walls
OFFSET = (-1e3, 1e3)           # m: lever arms (head offsets, carriage geometry)
ERROR = (0.0, 1.0)             # m: synchronous error, mismatch (the beam theory is linear)
MASS = (1e-3, 1e6)             # kg: a carriage
FORCE = (0.0, 1e9)             # N
DAMPING = (0.0, 1e9)           # N s/m
SPEED = (1e-6, 1e3)            # m/s: moves
ACCELERATION = (1e-6, 1e6)     # m/s^2
JERK = (1e-6, 1e9)             # m/s^3
DURATION = (0.0, 1e4)          # s: delays, rests, output steps (the grid must fit in memory too)
SCALE = (0.0, 100.0)           # factors of the mismatch between the axes [-]
# an axis with less than 0.1 % of its gains has no servo: found by the fuzzer, a 5e-324 gain
# factor left a loop on the edge of stability whose response overflowed to inf
GAIN_SCALE = (1e-3, 100.0)


class MaterialConfig(Strict):
    E: float = quantity("Young's modulus", "Pa", 1e3, 1e13)
    rho: float = quantity("density", "kg/m^3", 0.1, 1e5)


class SectionConfig(Strict):
    shape: Literal["rectangle", "box", "tube"]
    b: float | None = quantity("width (rectangle, box)", "m", *DIMENSION, None)
    h: float | None = quantity("depth in the bending plane (rectangle, box)", "m", *DIMENSION, None)
    t: float | None = quantity("wall thickness (box, tube)", "m", *DIMENSION, None)
    D: float | None = quantity("outer diameter (tube)", "m", *DIMENSION, None)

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
    """The X-beam: EI and mass_per_length, or a section and a material that give them (within
    the same ranges)."""
    length: float = quantity("X-beam length between the joints", "m", *LENGTH)
    EI: float | None = quantity("bending stiffness in the motion plane", "N m^2", *EI_RANGE, None)
    mass_per_length: float | None = quantity("mass per length", "kg/m", *MASS_PER_LENGTH, None)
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
                sec = Section.rectangle(m, s.b, s.h)
            elif s.shape == "box":
                sec = Section.box(m, s.b, s.h, s.t)
            else:
                sec = Section.tube(m, s.D, s.t)
        except ValueError as exc:
            raise InputError(f"beam.section: {exc}") from None
        for name, value, (lo, hi), unit in (("EI", sec.EI, EI_RANGE, "N m^2"),
                                            ("mass_per_length", sec.mass_per_length, MASS_PER_LENGTH, "kg/m")):
            if not lo <= value <= hi:
                raise InputError(f"beam.section: gives {name} = {value:.3g} {unit} with this material, outside "
                                 f"[{lo:g}, {hi:g}] {unit}")
        return sec


class HeadConfig(Strict):
    mass: float = quantity("head mass", "kg", 0.0, 1e6)
    offset_y: float = quantity("offset of the head's mass centre from the shear centre in y (Eq. 15)", "m",
                               *OFFSET, 0.0)
    offset_z: float = quantity("offset in z (Eq. 15)", "m", *OFFSET, 0.0)
    travel: Annotated[list[Fraction], Field(min_length=2, max_length=2)] = Field(
        [0.0, 1.0], description="head travel as [start, end] fractions of the length")

    @field_validator("travel")
    @classmethod
    def _travel(cls, v):
        if not v[0] < v[1]:
            raise ValueError("travel start must be less than travel end")
        return v


class RequirementsConfig(Strict):
    bandwidth_hz: float = quantity("required fundamental frequency", "Hz", 0.0, 1e6, lo_open=True)
    head_error_limit: float = quantity("head position error allowed during motion", "m", 1e-12, 1.0)
    sync_error_normal: float = quantity("synchronous error in normal operation", "m", *ERROR)
    acceleration: float = quantity("maximum acceleration", "m/s^2", 0.0, 1e4)
    mismatch_abnormal: float = quantity("mismatch allowed in abnormal operation", "m", *ERROR)
    torque_limit: float = quantity("allowable joint torque", "N m", 1e-6, 1e12)
    settling_time_limit: float | None = quantity(
        "settling time of the head error into +-settling_band after the [move] (optional)", "s", *DURATION, None,
        lo_open=True)
    settling_band: float = quantity("settling band of the head error", "m", 1e-12, 1.0, 5e-6)


class CarriageConfig(Strict):
    d: float = quantity("LM block spacing along y", "m", 1e-4, OFFSET[1])
    e: float = quantity("ball-screw offset from the LM rail in x", "m", 0.0, OFFSET[1])
    s: float = quantity("ball-screw height above the LM blocks", "m", *OFFSET)
    h: float = quantity("joint height above the LM blocks", "m", *OFFSET)
    c: float = quantity("nut distance from the blocks' centre along y", "m", *OFFSET)
    mu: float = quantity("LM-guide friction coefficient", "", 0.0, 10.0)
    K_c: float = quantity("roll moment to friction load factor", "1/m", 0.0, 1e6)
    lm_roll_capacity: Annotated[float, Field(gt=0)] = Field(math.inf, description="roll moment the guide takes [N m]")

    @model_validator(mode="after")
    def _lever(self):
        if self.e == 0 and math.isfinite(self.lm_roll_capacity):
            raise ValueError("e must be > 0 when lm_roll_capacity is finite (the screw takes the excess roll moment)")
        return self


class AnalysisConfig(Strict):
    design_beta: BetaValue | None = Field(None, description="beta to evaluate in detail "
                                                            "(default: middle of the window)")
    betas: list[BetaValue] = Field([0.0, 0.5, 1.0, 2.0, math.inf], description="betas for tables")
    n_modes: Annotated[int, Field(ge=1, le=10)] = 3
    # 100 elements converge the beam's modes and statics to many digits; at 500 a design takes
    # minutes (its bounds make thousands of FE solves), at 2000 `gantry modes` alone did not end
    fe_elements: Annotated[int, Field(ge=4, le=500)] = Field(100, description="FE elements of the beam, range [4, 500]")


class ReferenceConfig(Strict):
    """Published values to compare with (optional): the paper's bounds."""
    bandwidth_min: NonNegative | None = None
    head_error_min: NonNegative | None = None
    torque_max: NonNegative | None = None
    note: str = ""


def Pair(lo: float, hi: float, *, lo_open: bool = False):
    """[axis 1, axis 2], each a finite number in [lo, hi] (in (lo, hi] with ``lo_open``)."""
    return Annotated[list[bounded(lo, hi, lo_open=lo_open)], Field(min_length=2, max_length=2)]


PositiveOrInf = Annotated[float, Field(gt=0)]


class DriveConfig(Strict):
    """Both Y-axis drives (docs/gantry_dynamics.md)."""
    type: Literal["ball_screw", "direct"] = Field(description="ball screw or direct (linear motor)")
    carriage_mass: float = quantity("moving mass of one carriage", "kg", *MASS)
    lead: float | None = quantity("ball-screw lead", "m/rev", 1e-5, 10.0, None)
    rotor_inertia: float | None = quantity("motor, coupling and screw inertia", "kg m^2", 1e-9, 1e3, None)
    stiffness: float | None = quantity("axial stiffness motor-carriage", "N/m", 1.0, 1e13, None)
    damping: float = quantity("axial damping motor-carriage", "N s/m", *DAMPING, 0.0)
    viscous_friction: float = quantity("viscous friction on the carriage", "N s/m", *DAMPING, 0.0)
    coulomb_friction: float = quantity("Coulomb friction of the drive on the carriage", "N", *FORCE, 0.0)
    friction_velocity: float = quantity("regularisation velocity of the Coulomb friction", "m/s", 0.0, SPEED[1],
                                        1e-3, lo_open=True)
    lm_friction: bool = Field(False, description="LM-guide friction of the [carriage] model acts on the motion")
    feedback: Literal["scale", "motor", "dual"] | None = Field(
        None, description="position feedback: linear scale, motor encoder, or dual "
                          "(default: dual for a ball screw, scale for direct)")

    @model_validator(mode="after")
    def _kind(self):
        screw_keys = ("lead", "rotor_inertia", "stiffness")
        if self.type == "ball_screw":
            for key in screw_keys:
                if getattr(self, key) is None:
                    raise ValueError(f"{key} is required for a ball_screw drive")
        else:
            for key in screw_keys:
                if getattr(self, key) is not None:
                    raise ValueError(f"{key} is not used by a direct drive")
            if self.damping:
                raise ValueError("damping is not used by a direct drive (no screw between motor and carriage)")
            if self.feedback not in (None, "scale"):
                raise ValueError("feedback must be 'scale' for a direct drive (the motor is on the carriage)")
        return self

    def to_drive(self) -> Drive:
        screw = self.type == "ball_screw"
        return Drive(carriage_mass=self.carriage_mass, kind=self.type,
                     lead=self.lead if screw else 0.0, rotor_inertia=self.rotor_inertia if screw else 0.0,
                     stiffness=self.stiffness if screw else 0.0, damping=self.damping,
                     viscous_friction=self.viscous_friction, coulomb_friction=self.coulomb_friction,
                     friction_velocity=self.friction_velocity, lm_friction=self.lm_friction,
                     feedback=self.feedback or ("dual" if screw else "scale"))


MIN_FILTER_HZ = 1e-3   # a derivative low-pass this slow is no filter any loop would use


class ServoConfig(Strict):
    """The two axes' servo loops (flexmotion.gantry.servo)."""
    scheme: Literal["independent", "master_slave", "cross_coupled"] = "independent"
    coupling_gain: float | None = quantity("cross-coupling gain k_c (cross_coupled only)", "", 0.0, 1e3, None)
    sample_rate_hz: float = quantity("servo sample rate", "Hz", 1.0, 1e8)
    bandwidth_hz: float | None = quantity("target closed-loop bandwidth (or kp, ki, kd)", "Hz", 0.0, 1e7, None,
                                          lo_open=True)
    damping: float = quantity("target closed-loop damping ratio", "", 0.0, 100.0, 0.7, lo_open=True)
    integral_ratio: float = quantity("integral pole as a fraction of the bandwidth", "", 0.0, 100.0, 0.25)
    kp: float | None = quantity("proportional gain", "N/m", 0.0, 1e15, None, lo_open=True)
    ki: float | None = quantity("integral gain", "N/(m s)", 0.0, 1e18, None)
    kd: float | None = quantity("derivative gain", "N s/m", 0.0, 1e12, None)
    derivative_filter_hz: float = quantity("derivative low-pass (0: none)", "Hz", 0.0, 1e8, 0.0)
    delay_samples: Annotated[int, Field(ge=0, le=20)] = Field(1, description="computation delay [samples]")
    acceleration_feedforward: Annotated[float, Field(ge=0, le=2, allow_inf_nan=False)] = 1.0
    velocity_feedforward: Annotated[float, Field(ge=0, le=2, allow_inf_nan=False)] = 1.0
    friction_feedforward: Annotated[float, Field(ge=0, le=2, allow_inf_nan=False)] = 0.0
    feedforward_preview: bool = Field(True, description="issue the planned feed-forward delay_samples early "
                                                       "(it is known in advance), so it acts on time")

    @model_validator(mode="after")
    def _gains(self):
        direct = [k for k in ("kp", "ki", "kd") if getattr(self, k) is not None]
        if direct and self.bandwidth_hz is not None:
            raise ValueError("give bandwidth_hz or kp, ki, kd, not both")
        if direct and len(direct) < 3:
            missing = [k for k in ("kp", "ki", "kd") if k not in direct]
            raise ValueError(f"{missing[0]} is required with {', '.join(direct)}")
        if not direct and self.bandwidth_hz is None:
            raise ValueError("bandwidth_hz (or kp, ki, kd) is required")
        nyquist = self.sample_rate_hz / 2
        if self.bandwidth_hz is not None and self.bandwidth_hz >= nyquist / 5:
            raise ValueError(f"bandwidth_hz must be below a tenth of sample_rate_hz ({nyquist / 5:g} Hz)")
        if 0 < self.derivative_filter_hz < MIN_FILTER_HZ:   # its discretisation underflows (LinAlgError)
            raise ValueError(f"derivative_filter_hz must be 0 (no filter) or at least {MIN_FILTER_HZ:g} Hz")
        if self.derivative_filter_hz >= nyquist:
            raise ValueError(f"derivative_filter_hz must be below the Nyquist frequency ({nyquist:g} Hz)")
        if self.coupling_gain is not None and self.scheme != "cross_coupled":
            raise ValueError("coupling_gain is only used by the cross_coupled scheme")
        if self.scheme == "cross_coupled" and self.coupling_gain is None:
            raise ValueError("coupling_gain is required for the cross_coupled scheme")
        return self


class MismatchConfig(Strict):
    """What makes the two axes differ: [axis 1, axis 2] each."""
    gain_scale: Pair(*GAIN_SCALE) = Field([1.0, 1.0], description=in_range("servo gain factors", "", *GAIN_SCALE))
    friction_scale: Pair(*SCALE) = Field([1.0, 1.0], description=in_range("friction factors", "", *SCALE))
    load_force: Pair(-FORCE[1], FORCE[1]) = Field([0.0, 0.0], description=in_range(
        "constant force on each carriage, +y", "N", -FORCE[1], FORCE[1]))
    encoder_offset: Pair(-ERROR[1], ERROR[1]) = Field([0.0, 0.0], description=in_range(
        "feedback reads y + offset", "m", -ERROR[1], ERROR[1]))
    command_delay: Pair(*DURATION) = Field([0.0, 0.0], description=in_range("command delay", "s", *DURATION))


ProfileKind = Literal["trapezoidal", "s_curve", "cycloidal"]


def _jerk_rule(profile: str, jerk):
    if profile == "s_curve" and jerk is None:
        raise ValueError("jerk is required for an s_curve profile")
    if profile != "s_curve" and jerk is not None:
        raise ValueError(f"jerk is not used by a {profile} profile")


class MoveXConfig(Strict):
    """The head's own move along the X-beam (optional)."""
    profile: ProfileKind
    start: Fraction = Field(description="start position as a fraction of the beam length")
    end: Fraction = Field(description="end position as a fraction of the beam length")
    max_velocity: float = quantity("velocity limit", "m/s", *SPEED)
    max_acceleration: float = quantity("acceleration limit", "m/s^2", *ACCELERATION)
    jerk: float | None = quantity("jerk limit (s_curve)", "m/s^3", *JERK, None)
    start_time: float = quantity("start of the head's move", "s", *DURATION, 0.0)

    @model_validator(mode="after")
    def _check(self):
        if self.start == self.end:
            raise ValueError("start and end must differ (leave out [move.x] for a fixed head)")
        _jerk_rule(self.profile, self.jerk)
        return self


class MoveConfig(Strict):
    """The Y command of both axes (rest to rest in +y) and where the head is."""
    profile: ProfileKind
    distance: float = quantity("stroke of both axes", "m", 1e-9, 1e3)
    max_velocity: float = quantity("velocity limit", "m/s", *SPEED)
    max_acceleration: float = quantity("acceleration limit", "m/s^2", *ACCELERATION)
    jerk: float | None = quantity("jerk limit (s_curve)", "m/s^3", *JERK, None)
    head_position: Fraction | None = Field(None, description="fixed head position as a fraction of the length")
    t_after: float = quantity("simulated time after the end of the commands", "s", *DURATION, 0.1, lo_open=True)
    x: MoveXConfig | None = None

    @model_validator(mode="after")
    def _check(self):
        _jerk_rule(self.profile, self.jerk)
        if self.x is not None and self.head_position is not None:
            raise ValueError("give head_position (a fixed head) or [move.x] (a moving head), not both")
        if self.x is None and self.head_position is None:
            raise ValueError("head_position (or a [move.x] table) is required")
        return self


class DynamicsConfig(Strict):
    """Options of the simulation in time."""
    beta: BetaValue | None = Field(None, description="stiffness ratio simulated by default")
    n_elements: Annotated[int, Field(ge=2, le=200)] = Field(12, description="beam elements")
    damping_ratio: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)] = Field(
        0.02, description="damping ratio of the beam's first mode (stiffness proportional) [-]")
    joint_translational_stiffness: PositiveOrInf = Field(math.inf,
                                                         description="joint stiffness in y [N/m] (inf: rigid)")
    head_grid_step: float | None = quantity("grid step of a moving head (default l/200; the grid must fit in "
                                            "memory, see io/limits.py)", "m", 0.0, LENGTH[1], None, lo_open=True)
    output_step: float | None = quantity("CSV output step (default: every sample)", "s", *DURATION, None,
                                         lo_open=True)


class ToleranceConfig(Strict):
    """One entry of [tolerances] (flexmotion.gantry.tolerances, docs/gantry_montecarlo.md): a
    normal (sd in the parameter's unit, or relative_sd times its nominal; mean default the
    nominal; truncate = [lo, hi]) or a uniform on [low, high]."""
    distribution: Literal["normal", "uniform"]
    sd: NonNegative | None = Field(None, description="standard deviation (normal) [unit of the parameter]")
    relative_sd: NonNegative | None = Field(None, description="standard deviation / |nominal| (normal) [-]")
    mean: Finite | None = Field(None, description="mean (normal; default the nominal) [unit of the parameter]")
    truncate: Annotated[list[Annotated[float, Field(allow_inf_nan=True)]], Field(min_length=2, max_length=2)] | None \
        = Field(None, description="truncation [lo, hi] of a normal (inf allowed) [unit of the parameter]")
    low: Finite | None = Field(None, description="lower end (uniform) [unit of the parameter]")
    high: Finite | None = Field(None, description="upper end (uniform) [unit of the parameter]")

    @model_validator(mode="after")
    def _one_kind(self):
        if self.distribution == "normal":
            for key in ("low", "high"):
                if getattr(self, key) is not None:
                    raise ValueError(f"{key} is not used by a normal distribution (truncate = [lo, hi] bounds it)")
            if (self.sd is None) == (self.relative_sd is None):
                raise ValueError("a normal distribution needs sd or relative_sd (one of them)")
            if self.truncate is not None and any(math.isnan(v) for v in self.truncate):
                raise ValueError("truncate: not a number")
        else:
            for key in ("sd", "relative_sd", "mean", "truncate"):
                if getattr(self, key) is not None:
                    raise ValueError(f"{key} is not used by a uniform distribution (low and high give it)")
            for key in ("low", "high"):
                if getattr(self, key) is None:
                    raise ValueError(f"{key} is required for a uniform distribution")
        return self


def flatten_tolerances(table, prefix: str = "") -> dict:
    """The [tolerances] table with its parameter names as single keys: a quoted key
    ("beam.EI" = {...}) and a dotted or nested one (beam.EI = {...}, [tolerances.beam]) are
    the same; an entry is a table with a ``distribution``. InputError naming the key when an
    entry is not a table, or a parameter appears twice."""
    out = {}
    if not isinstance(table, dict):
        raise InputError(f"tolerances{'.' + prefix if prefix else ''}: must be a table such as "
                         '{ distribution = "normal", relative_sd = 0.03 }')
    for key, value in table.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, dict) and value and "distribution" not in value:
            if set(value) & set(ToleranceConfig.model_fields):      # an entry, not a group of them
                raise InputError(f"tolerances.{name}.distribution: required key is missing "
                                 '("normal" or "uniform")')
            inner = flatten_tolerances(value, name)
        elif isinstance(value, dict):
            inner = {name: value}
        else:
            raise InputError(f"tolerances.{name}: must be a table such as "
                             '{ distribution = "normal", relative_sd = 0.03 }')
        for k, v in inner.items():
            if k in out:
                raise InputError(f"tolerances.{k}: given twice")
            out[k] = v
    return out


class GantryConfig(Strict):
    title: str = "gantry"
    # the carriage loads (Eq. 24) divide by the weights: a denormal gravity made them nan
    gravity: float = quantity("gravity", "m/s^2", 1e-3, 1e3, STANDARD_GRAVITY)
    beam: BeamConfig
    head: HeadConfig
    requirements: RequirementsConfig
    carriage: CarriageConfig | None = None
    analysis: AnalysisConfig = AnalysisConfig()
    reference: ReferenceConfig | None = None
    drive: DriveConfig | None = None
    servo: ServoConfig | None = None
    mismatch: MismatchConfig = MismatchConfig()
    move: MoveConfig | None = None
    dynamics: DynamicsConfig = DynamicsConfig()
    tolerances: dict[str, ToleranceConfig] | None = None

    @model_validator(mode="after")
    def _dynamics_tables(self):
        if self.requirements.settling_time_limit is not None:
            missing = [t for t in ("drive", "servo", "move") if getattr(self, t) is None]
            if missing:
                raise ValueError(f"requirements.settling_time_limit needs the [{'], ['.join(missing)}] "
                                 f"table{'s' if len(missing) > 1 else ''}")
        if self.drive is not None and self.drive.lm_friction and self.carriage is None:
            raise ValueError("drive.lm_friction needs the [carriage] table")
        mv = self.move
        if mv is not None:
            lo, hi = self.head.travel
            if mv.head_position is not None and not lo <= mv.head_position <= hi:
                raise ValueError(f"move.head_position: {mv.head_position:g} is outside head.travel [{lo:g}, {hi:g}]")
            if mv.x is not None:
                for key in ("start", "end"):
                    v = getattr(mv.x, key)
                    if not lo <= v <= hi:
                        raise ValueError(f"move.x.{key}: {v:g} is outside head.travel [{lo:g}, {hi:g}]")
        return self

    def gantry(self) -> Gantry:
        car = None if self.carriage is None else Carriage(**self.carriage.model_dump())
        return Gantry(GantryBeam(self.beam.length, self.beam.to_section()), self.head.mass,
                      self.head.offset_y, self.head.offset_z, tuple(self.head.travel), car,
                      self.gravity)

    def requirements_obj(self) -> Requirements:
        return Requirements(**self.requirements.model_dump())

    def dynamic_setup(self, purpose: str = "gantry simulate") -> DynamicSetup:
        """The :class:`~flexmotion.gantry.setup.DynamicSetup` of [drive], [servo], [move],
        [mismatch] and [dynamics]; an InputError naming the first missing table otherwise."""
        from ..gantry.profiles import make_profile
        from ..gantry.servo import PIDGains, tuned_servo
        for table in DYNAMICS_TABLES:
            if getattr(self, table) is None:
                raise InputError(f"{table}: required table is missing (needed by {purpose})")
        g = self.gantry()
        drive = self.drive.to_drive()
        sv = self.servo
        gains = None if sv.bandwidth_hz is not None else PIDGains(sv.kp, sv.ki, sv.kd)
        servo = tuned_servo(g, drive, sv.sample_rate_hz, bandwidth_hz=sv.bandwidth_hz, damping=sv.damping,
                            integral_ratio=sv.integral_ratio, gains=gains, scheme=sv.scheme,
                            coupling_gain=sv.coupling_gain or 0.0, derivative_filter_hz=sv.derivative_filter_hz,
                            delay_samples=sv.delay_samples, acceleration_feedforward=sv.acceleration_feedforward,
                            velocity_feedforward=sv.velocity_feedforward,
                            friction_feedforward=sv.friction_feedforward, feedforward_preview=sv.feedforward_preview)
        mv = self.move
        y = make_profile(mv.profile, mv.distance, mv.max_velocity, mv.max_acceleration, mv.jerk)
        x = None
        if mv.x is not None:
            l = g.length
            x = make_profile(mv.x.profile, (mv.x.end - mv.x.start) * l, mv.x.max_velocity,
                             mv.x.max_acceleration, mv.x.jerk, start=mv.x.start * l, start_time=mv.x.start_time)
        move = Move(y, mv.head_position if mv.head_position is not None else mv.x.start, x, mv.t_after)
        mm = self.mismatch
        dyn = self.dynamics
        options = DynamicsOptions(dyn.n_elements, dyn.damping_ratio, dyn.joint_translational_stiffness,
                                  dyn.head_grid_step)
        setup = DynamicSetup(g, drive, servo, move,
                             Mismatch(tuple(mm.gain_scale), tuple(mm.friction_scale), tuple(mm.load_force),
                                      tuple(mm.encoder_offset), tuple(mm.command_delay)),
                             options, self.requirements.settling_band)
        self._check_grids(setup)
        return setup

    def analysis_options(self) -> AnalysisOptions:
        a = self.analysis
        return AnalysisOptions(a.design_beta, tuple(a.betas), a.n_modes, a.fe_elements)

    def to_case(self, source: str | Path | None = None) -> GantryCase:
        """The :class:`~flexmotion.gantry.case.GantryCase` of this file: every table translated
        into domain objects (the simulation setup when [drive], [servo] and [move] are there).
        A translation error is an InputError prefixed with ``source``."""
        where = "" if source is None else f"{source}: "
        try:
            g, req = self.gantry(), self.requirements_obj()
            missing = tuple(t for t in DYNAMICS_TABLES if getattr(self, t) is None)
            setup = None if missing else self.dynamic_setup()
        except ValueError as exc:        # InputError too
            raise InputError(f"{where}{exc}") from None
        case = GantryCase(self.title, g, req, self.analysis_options(), setup, self.dynamics.beta,
                          self.dynamics.output_step, self.reference.model_dump() if self.reference else None,
                          None if source is None else Path(source), self.model_dump(), missing)
        if self.tolerances:
            try:
                case = replace(case, tolerances=self.tolerance_objects(case))
            except ValueError as exc:        # InputError too
                raise InputError(f"{where}{exc}") from None
        return case

    def tolerance_objects(self, case: GantryCase) -> tuple:
        """The [tolerances] as :class:`~flexmotion.gantry.tolerances.Tolerance` objects, in the
        file's order, checked against the nominal ``case``
        (:func:`~flexmotion.gantry.tolerances.make_tolerance`)."""
        from ..gantry.tolerances import make_tolerance
        if case.dynamics is None:
            raise InputError(f"{case.missing_tables[0]}: required table is missing (needed by [tolerances]: "
                             "the Monte Carlo simulates the [move])")
        if case.beta is None:
            raise InputError("dynamics.beta: required by [tolerances] (the nominal beta of the Monte Carlo)")
        return tuple(make_tolerance(name, spec.model_dump(), case) for name, spec in self.tolerances.items())

    def _check_grids(self, setup) -> None:
        """Refuse, before anything is allocated, a simulation whose time grid or head grid would
        not fit in memory (io/limits.py). Each sample holds the closed-loop state, about four
        numbers per beam node plus the drives' and servos' (68 for 12 elements), with the
        outputs and histories; each head position of the grid its loop matrices."""
        states = 4 * (self.dynamics.n_elements + 1) + 16
        rate, t_stop, mv = self.servo.sample_rate_hz, setup.t_stop, setup.move
        parts = [f"the Y move {mv.y.duration:.3g} s", f"mismatch.command_delay {max(setup.mismatch.command_delay):g} s",
                 f"move.t_after {mv.t_after:g} s"]
        if mv.x is not None:
            parts.insert(1, f"the head's move ending at {mv.x.end_time:.3g} s")
        check_grid("servo.sample_rate_hz", t_stop * rate,
                   f"{rate:g} Hz over the {t_stop:.3g} s simulated ({', '.join(parts)})", 2 * states + 40)
        x = self.move.x
        if x is not None:
            span = abs(x.end - x.start) * self.beam.length
            step = head_grid_step(setup.options, self.beam.length)
            check_grid("dynamics.head_grid_step", span / step, f"{step:g} m over the head's {span:.3g} m move",
                       2 * states**2, "grid points")


def parse_gantry_config(data: dict, source: str = "config") -> GantryConfig:
    """Validate a parsed TOML mapping; raise :class:`InputError` naming the first bad key."""
    if "tolerances" in data:
        try:
            data = {**data, "tolerances": flatten_tolerances(data["tolerances"])}
        except InputError as exc:
            raise InputError(f"{source}: {exc}") from None
    try:
        cfg = GantryConfig.model_validate(data)
    except ValidationError as exc:
        raise InputError(f"{source}: {describe(exc.errors()[0], data)}") from None
    try:
        section = cfg.beam.to_section()   # the section's own geometry checks (wall thickness, ...)
    except InputError as exc:
        raise InputError(f"{source}: {exc}") from None
    beam_mass = section.mass_per_length * cfg.beam.length
    if cfg.head.mass > MASS_RATIO * beam_mass:
        raise InputError(f"{source}: head.mass: {cfg.head.mass:g} kg is more than {MASS_RATIO:g} times the beam's "
                         f"{beam_mass:.3g} kg (the beam's modes would lose their precision)")
    return cfg


def load_gantry_config(path: str | Path) -> GantryConfig:
    """Read and validate a gantry TOML file."""
    return parse_gantry_config(read_toml(path), str(path))


def load_gantry(path: str | Path) -> GantryCase:
    """Read a gantry TOML file into domain objects.

    Parameters
    ----------
    path : str or Path
        The TOML file (SI units; examples/gantry_chip_mounter.toml shows every table).

    Returns
    -------
    GantryCase
        The gantry, its requirements, the analysis options and, when the file has [drive],
        [servo] and [move], the simulation setup (servo gains tuned by
        :func:`flexmotion.gantry.servo.tuned_servo`).

    Raises
    ------
    InputError
        A bad or missing key, on one line naming the file and the key.
    """
    return load_gantry_config(path).to_case(path)
