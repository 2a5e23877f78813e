"""TOML configuration of a gantry: schema, validation and conversion to model objects.

Every key is in SI units. Unknown keys are errors. The design procedure needs [beam], [head] and
[requirements]; the simulation in time (``gantry simulate``, ``gantry sweep``, the settling-time
requirement) also needs [drive], [servo] and [move], and reads [mismatch] and [dynamics] when
given. See examples/gantry_chip_mounter.toml and docs/gantry_dynamics.md.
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
    settling_time_limit: Positive | None = Field(
        None, description="settling time of the head error into +-settling_band after the [move] [s] (optional)")
    settling_band: Positive = Field(5e-6, description="settling band of the head error [m]")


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


Pair = Annotated[list[Finite], Field(min_length=2, max_length=2)]
PositivePair = Annotated[list[Positive], Field(min_length=2, max_length=2)]
NonNegativePair = Annotated[list[NonNegative], Field(min_length=2, max_length=2)]
PositiveOrInf = Annotated[float, Field(gt=0)]


class DriveConfig(Strict):
    """Both Y-axis drives (docs/gantry_dynamics.md)."""
    type: Literal["ball_screw", "direct"] = Field(description="ball screw or direct (linear motor)")
    carriage_mass: Positive = Field(description="moving mass of one carriage [kg]")
    lead: Positive | None = Field(None, description="ball-screw lead [m/rev]")
    rotor_inertia: NonNegative | None = Field(None, description="motor, coupling and screw inertia [kg m^2]")
    stiffness: Positive | None = Field(None, description="axial stiffness motor-carriage [N/m]")
    damping: NonNegative = Field(0.0, description="axial damping motor-carriage [N s/m]")
    viscous_friction: NonNegative = Field(0.0, description="viscous friction on the carriage [N s/m]")
    coulomb_friction: NonNegative = Field(0.0, description="Coulomb friction of the drive on the carriage [N]")
    friction_velocity: Positive = Field(1e-3, description="regularisation velocity of the Coulomb friction [m/s]")
    lm_friction: bool = Field(False, description="LM-guide friction of the [carriage] model acts on the motion")
    feedback: Literal["scale", "motor", "dual"] | None = Field(
        None, description="position feedback: linear scale, motor encoder, or dual (default: dual for a ball screw, scale for direct)")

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

    def to_drive(self):
        from ..gantry.dynamics import Drive
        screw = self.type == "ball_screw"
        return Drive(carriage_mass=self.carriage_mass, kind=self.type,
                     lead=self.lead if screw else 0.0, rotor_inertia=self.rotor_inertia if screw else 0.0,
                     stiffness=self.stiffness if screw else 0.0, damping=self.damping,
                     viscous_friction=self.viscous_friction, coulomb_friction=self.coulomb_friction,
                     friction_velocity=self.friction_velocity, lm_friction=self.lm_friction,
                     feedback=self.feedback or ("dual" if screw else "scale"))


class ServoConfig(Strict):
    """The two axes' servo loops (flexmotion.gantry.servo)."""
    scheme: Literal["independent", "master_slave", "cross_coupled"] = "independent"
    coupling_gain: NonNegative | None = Field(None, description="cross-coupling gain k_c [-] (cross_coupled only)")
    sample_rate_hz: Positive = Field(description="servo sample rate [Hz]")
    bandwidth_hz: Positive | None = Field(None, description="target closed-loop bandwidth [Hz] (or kp, ki, kd)")
    damping: Positive = Field(0.7, description="target closed-loop damping ratio [-]")
    integral_ratio: NonNegative = Field(0.25, description="integral pole as a fraction of the bandwidth [-]")
    kp: Positive | None = Field(None, description="proportional gain [N/m]")
    ki: NonNegative | None = Field(None, description="integral gain [N/(m s)]")
    kd: NonNegative | None = Field(None, description="derivative gain [N s/m]")
    derivative_filter_hz: NonNegative = Field(0.0, description="derivative low-pass [Hz] (0: none)")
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
        if self.derivative_filter_hz >= nyquist:
            raise ValueError(f"derivative_filter_hz must be below the Nyquist frequency ({nyquist:g} Hz)")
        if self.coupling_gain is not None and self.scheme != "cross_coupled":
            raise ValueError("coupling_gain is only used by the cross_coupled scheme")
        if self.scheme == "cross_coupled" and self.coupling_gain is None:
            raise ValueError("coupling_gain is required for the cross_coupled scheme")
        return self


class MismatchConfig(Strict):
    """What makes the two axes differ: [axis 1, axis 2] each."""
    gain_scale: PositivePair = Field([1.0, 1.0], description="servo gain factors [-]")
    friction_scale: NonNegativePair = Field([1.0, 1.0], description="friction factors [-]")
    load_force: Pair = Field([0.0, 0.0], description="constant force on each carriage, +y [N]")
    encoder_offset: Pair = Field([0.0, 0.0], description="feedback reads y + offset [m]")
    command_delay: NonNegativePair = Field([0.0, 0.0], description="command delay [s]")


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
    max_velocity: Positive = Field(description="[m/s]")
    max_acceleration: Positive = Field(description="[m/s^2]")
    jerk: Positive | None = Field(None, description="[m/s^3] (s_curve)")
    start_time: NonNegative = Field(0.0, description="[s]")

    @model_validator(mode="after")
    def _check(self):
        if self.start == self.end:
            raise ValueError("start and end must differ (leave out [move.x] for a fixed head)")
        _jerk_rule(self.profile, self.jerk)
        return self


class MoveConfig(Strict):
    """The Y command of both axes (rest to rest in +y) and where the head is."""
    profile: ProfileKind
    distance: Positive = Field(description="[m]")
    max_velocity: Positive = Field(description="[m/s]")
    max_acceleration: Positive = Field(description="[m/s^2]")
    jerk: Positive | None = Field(None, description="[m/s^3] (s_curve)")
    head_position: Fraction | None = Field(None, description="fixed head position as a fraction of the length")
    t_after: Positive = Field(0.1, description="simulated time after the end of the commands [s]")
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
    joint_translational_stiffness: PositiveOrInf = Field(math.inf, description="joint stiffness in y [N/m] (inf: rigid)")
    head_grid_step: Positive | None = Field(None, description="grid step of a moving head [m] (default l/200)")
    output_step: Positive | None = Field(None, description="CSV output step [s] (default: every sample)")


class GantryConfig(Strict):
    title: str = "gantry"
    gravity: Positive = STANDARD_GRAVITY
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

    def dynamic_setup(self, purpose: str = "gantry simulate"):
        """The :class:`~flexmotion.gantry.dynamics.DynamicSetup` of [drive], [servo], [move],
        [mismatch] and [dynamics]; an InputError naming the first missing table otherwise."""
        from ..gantry.dynamics import DynamicSetup, DynamicsOptions, Mismatch, Move, rigid_axis_mass
        from ..gantry.profiles import make_profile
        from ..gantry.servo import PIDGains, ServoDesign, gains_from_bandwidth
        for table in ("drive", "servo", "move"):
            if getattr(self, table) is None:
                raise InputError(f"{table}: required table is missing (needed by {purpose})")
        g = self.gantry()
        drive = self.drive.to_drive()
        sv = self.servo
        if sv.bandwidth_hz is not None:
            gains = gains_from_bandwidth(rigid_axis_mass(g, drive), sv.bandwidth_hz, sv.damping, sv.integral_ratio)
        else:
            gains = PIDGains(sv.kp, sv.ki, sv.kd)
        servo = ServoDesign((gains, gains), sv.sample_rate_hz, sv.scheme, sv.coupling_gain or 0.0,
                            sv.derivative_filter_hz, sv.delay_samples, sv.acceleration_feedforward,
                            sv.velocity_feedforward, sv.friction_feedforward, sv.feedforward_preview)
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
        return DynamicSetup(g, drive, servo, move,
                            Mismatch(tuple(mm.gain_scale), tuple(mm.friction_scale), tuple(mm.load_force),
                                     tuple(mm.encoder_offset), tuple(mm.command_delay)),
                            options, self.requirements.settling_band)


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
