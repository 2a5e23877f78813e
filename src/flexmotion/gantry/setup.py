"""What a simulation of the gantry in time needs besides β: the drives, the mismatch between
the axes, the move, the model options, and the setup that holds them with the gantry and its
servos (the model is described in :mod:`flexmotion.gantry.dynamics`). SI units throughout."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ..errors import SolverError
from . import fe
from .profiles import Profile
from .system import Gantry

if TYPE_CHECKING:
    from .servo import ServoDesign

__all__ = ["DEFAULT_ELEMENTS", "DRIVE_KINDS", "FEEDBACK_KINDS", "Drive", "DynamicSetup", "DynamicsError",
           "DynamicsOptions", "FrictionStepError", "Mismatch", "Move", "head_grid_step", "rigid_axis_mass"]

DRIVE_KINDS = ("ball_screw", "direct")
FEEDBACK_KINDS = ("scale", "motor", "dual")
DEFAULT_ELEMENTS = 12


class DynamicsError(SolverError):
    """The simulation cannot be run as asked (an unstable loop, a self-locking carriage)."""


class FrictionStepError(DynamicsError):
    """The regularised Coulomb friction is too steep for the sample time (explicit update)."""

    key = "drive.friction_velocity"


def _pair(value, name: str) -> tuple[float, float]:
    v = tuple(float(x) for x in (value if np.ndim(value) else (value, value)))
    if len(v) != 2:
        raise ValueError(f"{name} must be one value or two (axis 1, axis 2)")
    return v


@dataclass(frozen=True)
class Drive:
    """One Y-axis drive (both axes alike; the mismatch scales them).

    carriage_mass [kg]; ``kind`` 'ball_screw' (lead [m/rev], rotor_inertia [kg·m²] of motor,
    coupling and screw, axial stiffness [N/m] and damping [N·s/m] between motor and carriage) or
    'direct' (a linear motor: the force on the carriage). Friction on the carriage: viscous
    [N·s/m] and Coulomb [N] (regularised by friction_velocity [m/s]); ``lm_friction`` adds the
    LM-guide friction of the carriage model (Eqs. (18)–(22), needs the gantry's carriage) to the
    Coulomb friction acting on the motion. ``feedback``: 'scale' (the carriage's linear scale
    for the whole PID), 'motor' (the motor encoder, through the screw) or 'dual' (P and I on
    the scale, D on the motor encoder: full-closed position with collocated damping)."""

    carriage_mass: float
    kind: str = "ball_screw"
    lead: float = 0.0
    rotor_inertia: float = 0.0
    stiffness: float = 0.0
    damping: float = 0.0
    viscous_friction: float = 0.0
    coulomb_friction: float = 0.0
    friction_velocity: float = 1e-3
    lm_friction: bool = False
    feedback: str = "scale"

    def __post_init__(self):
        if self.kind not in DRIVE_KINDS:
            raise ValueError(f"drive kind must be one of {DRIVE_KINDS}, got {self.kind!r}")
        if self.feedback not in FEEDBACK_KINDS:
            raise ValueError(f"feedback must be one of {FEEDBACK_KINDS}, got {self.feedback!r}")
        if self.kind == "ball_screw" and not (self.lead > 0 and self.rotor_inertia >= 0 and self.stiffness > 0):
            raise ValueError("a ball-screw drive needs lead > 0, rotor_inertia >= 0 and stiffness > 0")
        if self.kind == "direct" and self.feedback != "scale":
            raise ValueError("a direct drive has no motor encoder apart from the carriage: use feedback 'scale'")
        if not self.carriage_mass > 0 or not self.friction_velocity > 0:
            raise ValueError("carriage_mass and friction_velocity must be > 0")

    @property
    def reflected_mass(self) -> float:
        """Rotor inertia seen at the carriage, J (2π/lead)² [kg] (0 for a direct drive)."""
        return self.rotor_inertia * (2 * math.pi / self.lead) ** 2 if self.kind == "ball_screw" else 0.0

    @property
    def moving_mass(self) -> float:
        """Carriage and reflected rotor mass of one axis [kg]."""
        return self.carriage_mass + self.reflected_mass


@dataclass(frozen=True)
class Mismatch:
    """What makes the two axes differ (each a pair: axis 1, axis 2): gain scales of the PID,
    friction scales (viscous, Coulomb and LM friction), constant load forces on the carriages
    [N] (+y), encoder offsets [m] (the feedback reads y + offset) and command delays [s]."""

    gain_scale: tuple[float, float] = (1.0, 1.0)
    friction_scale: tuple[float, float] = (1.0, 1.0)
    load_force: tuple[float, float] = (0.0, 0.0)
    encoder_offset: tuple[float, float] = (0.0, 0.0)
    command_delay: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self):
        for name in ("gain_scale", "friction_scale", "load_force", "encoder_offset", "command_delay"):
            object.__setattr__(self, name, _pair(getattr(self, name), name))
        if min(self.gain_scale) <= 0 or min(self.friction_scale) < 0 or min(self.command_delay) < 0:
            raise ValueError("gain_scale must be > 0, friction_scale and command_delay >= 0")


@dataclass(frozen=True)
class Move:
    """The command: the Y profile g(t) of both axes and the head, either fixed at ``head_xi``
    (fraction of the beam length) or moving along X by ``x`` (a profile of f [m]); the
    simulation runs ``t_after`` [s] past the end of the commands."""

    y: Profile
    head_xi: float = 0.5
    x: Profile | None = None
    t_after: float = 0.1

    def __post_init__(self):
        if not (math.isfinite(self.t_after) and self.t_after > 0):
            raise ValueError("t_after must be > 0")
        if not 0.0 <= self.head_xi <= 1.0:
            raise ValueError("head_xi must be in [0, 1]")

    def head_f(self, t, length: float) -> np.ndarray:
        t = np.asarray(t, float)
        if self.x is None:
            return np.full(t.shape, self.head_xi * length)
        return self.x(t)[0]

    @property
    def end_time(self) -> float:
        return max(self.y.end_time, self.x.end_time if self.x is not None else 0.0)


@dataclass(frozen=True)
class DynamicsOptions:
    """n_elements of the beam mesh; damping_ratio ζ_b of the beam's first mode; joint
    translational stiffness [N/m] (inf: rigid); head_grid_step [m] of the closed-loop grid for a
    moving head (None: l/200; docs/gantry_dynamics.md shows the convergence)."""

    n_elements: int = DEFAULT_ELEMENTS
    damping_ratio: float = 0.02
    joint_translational_stiffness: float = math.inf
    head_grid_step: float | None = None
    modal_elements: int = fe.MODAL_ELEMENTS


def head_grid_step(options: DynamicsOptions, length: float) -> float:
    """The grid step of a moving head [m]: ``options.head_grid_step``, or l/200."""
    return options.head_grid_step or length / 200


@dataclass(frozen=True)
class DynamicSetup:
    """Everything a simulation needs besides β."""

    gantry: Gantry
    drive: Drive
    servo: ServoDesign
    move: Move
    mismatch: Mismatch = Mismatch()
    options: DynamicsOptions = DynamicsOptions()
    settling_band: float = 5e-6

    @property
    def t_command_end(self) -> float:
        """When the last command ends [s]: the Y move (on the later of the delayed axes) or the
        head's X move."""
        y_end = self.move.y.end_time + max(self.mismatch.command_delay)
        return y_end if self.move.x is None else max(y_end, self.move.x.end_time)

    @property
    def t_stop(self) -> float:
        return self.t_command_end + self.move.t_after


def rigid_axis_mass(gantry: Gantry, drive: Drive) -> float:
    """The rigid mass each axis carries with the head at mid-beam [kg]: its carriage and rotor
    and half the beam and head (the mass the gains are tuned for)."""
    return drive.moving_mass + 0.5 * (gantry.beam.mass_per_length * gantry.length + gantry.head_mass)
