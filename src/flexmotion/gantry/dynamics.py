"""The dual-drive gantry in time: the X-beam on two servo-driven Y-carriages, simulated through
a move (issue 5; docs/gantry_dynamics.md explains the model and what it neglects).

Model (planar, in the direction of motion y; SI units):

- The X-beam: Hermite-cubic Euler–Bernoulli elements of the beam core (``BeamModel``), nodal
  DOFs (w, θ) with w the absolute y-displacement. Its ends are joined to the carriages by
  rotational springs K = 6EIβ/l (Sec. 3 with erratum E1; β = ∞: clamped) to the carriage, which
  does not rotate (guided), and optionally by a translational spring (joint compliance in y).
- The head: a point mass M at f along the beam, placed with the Hermite shape functions
  (M Nᵀ(f) N(f)), fixed or moving along X by its own profile.
- Each Y-carriage: a mass m_c on its LM guide with viscous friction, driven either through a
  ball screw (a motor coordinate carrying the reflected rotor inertia m_m = J (2π/lead)²,
  joined to the carriage by the screw's axial stiffness and damping) or directly (the actuator
  force on the carriage).
- Damping of the beam and the joints: stiffness proportional, C = η K, η = 2ζ_b/ω₁ with ω₁ the
  fundamental of the beam at the same β with the head (:func:`fe.frequencies`), so the first
  mode has the damping ratio ζ_b at every β; rigid motion is undamped.
- Each axis's servo (:mod:`flexmotion.gantry.servo`): a discrete PID at the sample rate with a
  zero-order hold and computation delay, velocity and acceleration feed-forward, and the
  synchronisation scheme; feedback from the carriage's linear scale or the motor encoder.
- Mismatch sources: gain scales, friction scales and constant load forces per axis, an encoder
  offset and a command delay per axis.

Everything but the moving head and the (optional) Coulomb friction is linear time-invariant:
M q̈ + C q̇ + K q = B u is discretised exactly for the held inputs (matrix exponential) and
closed with the controller into x_{k+1} = A x_k + B w_k, stepped at the sample rate. A moving
head changes M(f): the closed loop is built on a grid of head positions and interpolated
linearly between them (second order in the grid step); the convective terms of the head's
acceleration (2ḟ w_xt, ḟ² w_xx, f̈ w_x) are neglected (docs: ~1e-3 of the inertia load).
Coulomb friction (regularised, |F| tanh(v/v_s)) is evaluated explicitly at each sample.

Driving forces: the force of the drive on each carriage and the actuator force come out of the
simulation; the paper's F_By (Eqs. (18)–(22)) is the carriage equilibrium of
:mod:`flexmotion.gantry.carriage` with the simulated joint loads R_a (joint force plus the
carriage's inertia), M_a (joint moment) and M_t (Eq. (15) with the head's simulated
acceleration), and the gravity loads of Eqs. (7)–(10).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..beam import BeamModel, elements
from ..blas import single_threaded_blas
from ..errors import FlexmotionError
from . import closed_form as cf
from . import fe
from .guide import driving_force_scalar, driving_forces
from .profiles import Profile
from .response import Settling, settling, spectrum_peaks
from .servo import ServoDesign, controller_matrices
from .system import Gantry

DRIVE_KINDS = ("ball_screw", "direct")
FEEDBACK_KINDS = ("scale", "motor", "dual")
DEFAULT_ELEMENTS = 12


class DynamicsError(FlexmotionError, RuntimeError):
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


# --- the β-independent part: mesh, command samples ------------------------------------------

class Preparation:
    """What a simulation reuses across β: the beam mesh and matrices, the time grid, the
    command samples and the gravity loads."""

    def __init__(self, setup: DynamicSetup):
        self.setup = setup
        g, mv, opt = setup.gantry, setup.move, setup.options
        l = g.length
        model = BeamModel(l, g.beam.section, opt.n_elements)
        if mv.x is None:
            model.point_mass(mv.head_xi * l, 0.0)   # a node under the fixed head
        asm = model.assemble()
        self.nodes, self.K_b, self.M_b = asm.nodes, asm.K, asm.M
        self.elem_dofs, self.node_dofs = asm.elem_dofs, asm.node_dofs
        self.n_b = asm.K.shape[0]
        dt = setup.servo.dt
        self.dt = dt
        n = int(math.ceil(setup.t_stop / dt - 1e-9))
        self.t = np.arange(n + 1) * dt
        self.g, self.gd, self.gdd = mv.y(self.t)
        delays = setup.mismatch.command_delay
        self.r = [mv.y(self.t - delays[i]) for i in range(2)]      # (p, v, a) per axis
        self.f = mv.head_f(self.t, l)
        self.xi = self.f / l
        if mv.x is None:
            self.f_grid = np.array([mv.head_xi * l])
        else:
            lo, hi = float(self.f.min()), float(self.f.max())
            step = head_grid_step(opt, l)
            m = max(int(math.ceil((hi - lo) / step - 1e-9)), 1)
            self.f_grid = np.linspace(lo, hi, m + 1) if hi > lo else np.array([lo])
        w_g, P_g = g.weights()
        self.R_g = cf.gravity_reactions(self.xi, w_g, P_g, l)
        self.M_g = cf.gravity_moments(self.xi, w_g, P_g, l)
        self.P_g = P_g

    def shape(self, f, derivative: int = 0):
        """(element DOFs (k, 4), Hermite values (k, 4)) at positions f [m]."""
        f = np.atleast_1d(np.asarray(f, float))
        e = np.clip(np.searchsorted(self.nodes, f, side="right") - 1, 0, self.nodes.size - 2)
        L = self.nodes[e + 1] - self.nodes[e]
        N = elements.shape_functions((f - self.nodes[e]) / L, L, derivative)
        return self.elem_dofs[e], N


# --- the plant at one β and head position ------------------------------------------------------

OUTPUTS = ("yc1", "yc2", "vc1", "vc2", "ac1", "ac2", "ym1", "ym2", "Fd1", "Fd2",
           "R1", "R2", "M1", "M2", "ah")
_O = {name: i for i, name in enumerate(OUTPUTS)}


@dataclass
class Plant:
    """M z̈ + C ż + K z = B u in the plant's coordinates z (q = T z on the free DOFs q),
    u = (actuator 1, 2, carriage force 1, 2), and the output map ``O`` of :data:`OUTPUTS` on
    [x; u], x = [z; ż]."""

    M: np.ndarray
    C: np.ndarray
    K: np.ndarray
    B: np.ndarray
    O: np.ndarray
    free: np.ndarray
    n_full: int
    eta: float
    T: np.ndarray          # q (free DOFs) = T z: the plant's coordinates z (see build_plant)

    @property
    def n(self) -> int:
        return self.M.shape[0]


def damping_coefficient(setup: DynamicSetup, beta: float) -> float:
    """η [s] of C = η K: 2ζ_b/ω₁ with ω₁ the beam's fundamental at β with the head at its start
    (pinned ends with the joint springs, :func:`fe.frequencies`)."""
    g, opt = setup.gantry, setup.options
    if opt.damping_ratio == 0:
        return 0.0
    xi0 = float(setup.move.head_f(np.array([0.0]), g.length)[0] / g.length)
    f1 = float(fe.frequencies(g.beam, beta, g.head_mass, xi0, 1, opt.modal_elements)[0])
    return 2 * opt.damping_ratio / (2 * math.pi * f1)


# A joint spring this many times stiffer than the beam's own diagonal stiffness at its DOF is
# held rigid in the simulation. A stiffer spring only loses digits: the sampled loop's error
# grows as the spring (its mode's rate times dt): on the example, the head error at β = 1e7,
# 1e8, 1e10 (1.2e6, 1.2e7, 1.2e9 times the diagonal) is off the clamped one by 7e-6, 7e-5 and
# 1.2e-2 where the spring's compliance accounts for 1e-7 to 1e-10, and at β = 1e300 the plant
# overflowed. At 1e5 times the diagonal both the compliance left out and the round-off are
# about 1e-6 of the response.
RIGID_JOINT = 1e5


def _held(k: float, beam_diagonal: float) -> bool:
    """A joint spring of stiffness k held rigid: inf, or beyond :data:`RIGID_JOINT`."""
    return math.isinf(k) or k > RIGID_JOINT * beam_diagonal


def clamped_joints(prep: Preparation, beta: float) -> bool:
    """The joints' rotational springs at β are held (β = ∞, or beyond :func:`_held`)."""
    g, th = prep.setup.gantry, int(prep.node_dofs[0, 1])
    return math.isinf(beta) or _held(float(cf.joint_stiffness(beta, g.EI, g.length)), prep.K_b[th, th])


def build_plant(prep: Preparation, beta: float, f: float, eta: float) -> Plant:
    """The plant matrices at stiffness ratio β and head position f [m]."""
    s = prep.setup
    g, d, opt, mm = s.gantry, s.drive, s.options, s.mismatch
    nb = prep.n_b
    w0 = int(prep.node_dofs[0, 0])
    rigid_joint = _held(opt.joint_translational_stiffness, prep.K_b[w0, w0])
    nc = 0 if rigid_joint else 2
    screw = d.kind == "ball_screw"
    nm = 2 if screw else 0
    nf = nb + nc + nm
    nd = prep.node_dofs
    w_end = (int(nd[0, 0]), int(nd[-1, 0]))
    th_end = (int(nd[0, 1]), int(nd[-1, 1]))
    cpos = w_end if rigid_joint else (nb, nb + 1)
    mdof = (nb + nc, nb + nc + 1) if screw else cpos

    Kb = np.zeros((nf, nf))
    Kb[:nb, :nb] = prep.K_b
    Mb = np.zeros((nf, nf))
    Mb[:nb, :nb] = prep.M_b
    dofs, N = prep.shape(f)
    Mb[np.ix_(dofs[0], dofs[0])] += g.head_mass * np.outer(N[0], N[0])
    Kj = np.zeros((nf, nf))
    fixed = []
    if clamped_joints(prep, beta):
        fixed = list(th_end)
    else:
        k_rot = float(cf.joint_stiffness(beta, g.EI, g.length))
        for th in th_end:
            Kj[th, th] += k_rot
    if not rigid_joint:
        kt = opt.joint_translational_stiffness
        for w, c in zip(w_end, cpos):
            Kj[np.ix_([w, c], [w, c])] += kt * np.array([[1.0, -1.0], [-1.0, 1.0]])
    K = Kb + Kj
    C = eta * (Kb + Kj)
    M = Mb.copy()
    B = np.zeros((nf, 4))
    for i in range(2):
        M[cpos[i], cpos[i]] += d.carriage_mass
        C[cpos[i], cpos[i]] += d.viscous_friction * mm.friction_scale[i]
        B[cpos[i], 2 + i] = 1.0
        if screw:
            pair = [cpos[i], mdof[i]]
            M[mdof[i], mdof[i]] += d.reflected_mass
            K[np.ix_(pair, pair)] += d.stiffness * np.array([[1.0, -1.0], [-1.0, 1.0]])
            C[np.ix_(pair, pair)] += d.damping * np.array([[1.0, -1.0], [-1.0, 1.0]])
        B[mdof[i], i] = 1.0
    free = np.setdiff1d(np.arange(nf), fixed)
    n = free.size
    pos = {int(dof): k for k, dof in enumerate(free)}
    # Coordinates z with q = T z: carriage 1's absolute position, every other translation relative
    # to it (T: the identity with carriage 1's column replaced by the rigid translation r). The
    # large absolute travel then sits in one coordinate that no stiffness touches (K r = 0,
    # set exactly), so the round-off of the discretisation scales with the small relative motions.
    j0 = pos[cpos[0]]
    r = np.zeros(n)
    translations = [int(x) for x in nd[:, 0]] + list(range(nb, nf))
    r[[pos[dof] for dof in translations]] = 1.0
    T = np.eye(n)
    T[:, j0] = r
    Mz = T.T @ M[np.ix_(free, free)] @ T
    Kz = T.T @ K[np.ix_(free, free)] @ T
    Kz[:, j0] = 0.0
    Kz[j0, :] = 0.0
    Cz = T.T @ C[np.ix_(free, free)] @ T
    Bz = T.T @ B[free]

    # z̈ = Qx [z; ż] + Qu u, q̈ = T z̈
    cho = scipy.linalg.cho_factor(Mz)
    Qxu = np.hstack([-scipy.linalg.cho_solve(cho, np.hstack([Kz, Cz])), scipy.linalg.cho_solve(cho, Bz)])
    nz = 2 * n + 4
    O = np.zeros((len(OUTPUTS), nz))

    def q_row(dof):
        row = np.zeros(nz)
        row[:n] = T[pos[dof]]
        return row

    def v_row(dof):
        row = np.zeros(nz)
        row[n:2 * n] = T[pos[dof]]
        return row

    def rigid_free(row):
        """A beam-only stiffness row in z: exactly zero on the rigid coordinate."""
        out = row @ T
        out[j0] = 0.0
        return out

    for i in range(2):
        O[_O[f"yc{i + 1}"]] = q_row(cpos[i])
        O[_O[f"vc{i + 1}"]] = v_row(cpos[i])
        O[_O[f"ac{i + 1}"]] = T[pos[cpos[i]]] @ Qxu
        O[_O[f"ym{i + 1}"]] = q_row(mdof[i])
        if screw:
            O[_O[f"Fd{i + 1}"]] = d.stiffness * (q_row(mdof[i]) - q_row(cpos[i])) \
                + d.damping * (v_row(mdof[i]) - v_row(cpos[i]))
        else:
            O[_O[f"Fd{i + 1}"], 2 * n + i] = 1.0
        # force and moment the joint exerts on the beam: the beam's own equation at its end DOFs
        for name, dof, sign in ((f"R{i + 1}", w_end[i], 1.0), (f"M{i + 1}", th_end[i], 1.0 if i == 0 else -1.0)):
            row = (Mb[dof, free] @ T) @ Qxu
            row[:n] += rigid_free(Kb[dof, free])
            row[n:2 * n] += eta * rigid_free(Kb[dof, free])
            O[_O[name]] = sign * row
    head = np.zeros(nf)
    head[dofs[0]] = N[0]
    O[_O["ah"]] = (head[free] @ T) @ Qxu
    return Plant(Mz, Cz, Kz, Bz, O, free, nf, eta, T)


def discretise(plant: Plant, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact zero-order-hold discretisation (Φ, Γ) of ẋ = [[0, I], [−M⁻¹K, −M⁻¹C]] x + [0; M⁻¹B] u:
    the exponential of the augmented matrix [[A, B], [0, 0]] dt, balanced first (an exact
    power-of-two diagonal scaling: the blocks differ by ~12 orders of magnitude)."""
    n = plant.n
    cho = scipy.linalg.cho_factor(plant.M)
    A = np.zeros((2 * n + 4, 2 * n + 4))
    A[:n, n:2 * n] = np.eye(n)
    A[n:2 * n, :n] = -scipy.linalg.cho_solve(cho, plant.K)
    A[n:2 * n, n:2 * n] = -scipy.linalg.cho_solve(cho, plant.C)
    A[n:2 * n, 2 * n:] = scipy.linalg.cho_solve(cho, plant.B)
    Ab, (scale, _) = scipy.linalg.matrix_balance(A * dt, permute=False, separate=True)
    E = scale[:, None] * scipy.linalg.expm(Ab) / scale[None, :]
    return E[:2 * n, :2 * n], E[:2 * n, 2 * n:]


# --- the closed loop ---------------------------------------------------------------------------

EXOGENOUS = ("r1", "r2", "o1", "o2", "ff1", "ff2", "fe1", "fe2")
LOOP_OUTPUTS = OUTPUTS + ("uc1", "uc2", "ua1", "ua2")
_Y = {name: i for i, name in enumerate(LOOP_OUTPUTS)}


@dataclass
class ClosedLoop:
    """X_{k+1} = A X_k + B w_k, Y_k = Cy X_k + Dy w_k with w of :data:`EXOGENOUS` and Y of
    :data:`LOOP_OUTPUTS`; X = [x, ∫ẽ (2), D (2), ẽ (2), delayed forces (2·delay)]."""

    A: np.ndarray
    B: np.ndarray
    Cy: np.ndarray
    Dy: np.ndarray
    n_plant_state: int
    T: np.ndarray          # the plant's coordinate map q = T z

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.A))))


def close_loop(plant: Plant, Phi: np.ndarray, Gam: np.ndarray, servo: ServoDesign,
               mismatch: Mismatch, feedback: str) -> ClosedLoop:
    """The plant (Φ, Γ, outputs) closed with the discrete controller of :mod:`servo`."""
    n2 = Phi.shape[0]
    dl = servo.delay_samples
    nX = n2 + 6 + 2 * dl
    sI, sD, se = slice(n2, n2 + 2), slice(n2 + 2, n2 + 4), slice(n2 + 4, n2 + 6)
    S, alpha, beta, Kp, Ki, Kd = controller_matrices(servo, mismatch.gain_scale)
    O = plant.O
    # P and I act on the position measurement, D on the velocity measurement ('dual': the
    # linear scale for position, the motor encoder for damping, as full-closed drives do)
    pos_meas = ("ym1", "ym2") if feedback == "motor" else ("yc1", "yc2")
    vel_meas = ("yc1", "yc2") if feedback == "scale" else ("ym1", "ym2")

    def error_maps(meas):
        Cm = np.vstack([O[_O[m], :n2] for m in meas])       # measurement (no feed-through)
        Ex, Ew = np.zeros((2, nX)), np.zeros((2, 8))
        if servo.scheme == "master_slave":
            Ex[0, :n2], Ex[1, :n2] = -Cm[0], Cm[0] - Cm[1]
            Ew[0, [0, 2]] = 1.0, -1.0
            Ew[1, [2, 3]] = 1.0, -1.0
        else:
            Ex[:, :n2] = -Cm
            Ew[0, [0, 2]] = 1.0, -1.0
            Ew[1, [1, 3]] = 1.0, -1.0
        return S @ Ex, S @ Ew

    Etx, Etw = error_maps(pos_meas)       # ẽ for P and I
    Edx, Edw = error_maps(vel_meas)       # ẽ for D
    Ucx = Kp @ Etx + beta * Kd @ Edx
    Ucx[:, sI] += Ki
    Ucx[:, sD] += alpha * Kd
    Ucx[:, se] += -beta * Kd
    Ucw = Kp @ Etw + beta * Kd @ Edw
    Ucw[:, 4:6] += np.eye(2)
    # applied actuator force
    if dl == 0:
        Uax, Uaw = Ucx, Ucw
    else:
        Uax, Uaw = np.zeros((2, nX)), np.zeros((2, 8))
        Uax[:, n2 + 6 + 2 * (dl - 1): n2 + 6 + 2 * dl] = np.eye(2)
    A = np.zeros((nX, nX))
    B = np.zeros((nX, 8))
    A[:n2, :n2] = Phi
    A[:n2] += Gam[:, :2] @ Uax
    B[:n2] += Gam[:, :2] @ Uaw
    B[:n2, 6:8] += Gam[:, 2:]
    A[sI] = Etx * servo.dt
    A[sI, sI] += np.eye(2)
    B[sI] = Etw * servo.dt
    A[sD] = beta * Edx
    A[sD, sD] += alpha * np.eye(2)
    A[sD, se] += -beta * np.eye(2)
    B[sD] = beta * Edw
    A[se], B[se] = Edx, Edw
    for j in range(dl):
        rows = slice(n2 + 6 + 2 * j, n2 + 8 + 2 * j)
        if j == 0:
            A[rows], B[rows] = Ucx, Ucw
        else:
            A[rows, n2 + 6 + 2 * (j - 1): n2 + 6 + 2 * j] = np.eye(2)
    # outputs: O on [x; u_applied; f_ext]
    Cy = np.zeros((len(LOOP_OUTPUTS), nX))
    Dy = np.zeros((len(LOOP_OUTPUTS), 8))
    Cy[:len(OUTPUTS), :n2] = O[:, :n2]
    Cy[:len(OUTPUTS)] += O[:, n2:n2 + 2] @ Uax
    Dy[:len(OUTPUTS)] += O[:, n2:n2 + 2] @ Uaw
    Dy[:len(OUTPUTS), 6:8] += O[:, n2 + 2:n2 + 4]
    Cy[_Y["uc1"]:_Y["uc2"] + 1], Dy[_Y["uc1"]:_Y["uc2"] + 1] = Ucx, Ucw
    Cy[_Y["ua1"]:_Y["ua2"] + 1], Dy[_Y["ua1"]:_Y["ua2"] + 1] = Uax, Uaw
    return ClosedLoop(A, B, Cy, Dy, n2, plant.T)


def loop_modes(loop: ClosedLoop, dt: float, max_damping: float = 0.5) -> list[dict]:
    """Oscillatory closed-loop modes: frequency [Hz] and damping ratio of each discrete
    eigenvalue pair, s = ln(λ)/dt, below a quarter of the sample rate and at most
    ``max_damping``; sorted by frequency."""
    lam = np.linalg.eigvals(loop.A)
    out = []
    for z in lam[np.imag(lam) > 1e-12]:
        s = np.log(z) / dt
        wn = abs(s)
        zeta = -s.real / wn if wn > 0 else 1.0
        fhz = wn / (2 * math.pi)
        if zeta <= max_damping and fhz < 0.25 / dt:
            out.append({"frequency_hz": float(fhz), "damping_ratio": float(zeta)})
    return sorted(out, key=lambda m: m["frequency_hz"])


# --- simulation --------------------------------------------------------------------------------

@dataclass
class SimulationResult:
    """Time histories of one move at one β (SI units) and what is measured on them.

    ``histories`` maps column names (see :meth:`columns`) to arrays over ``t``."""

    beta: float
    setup: DynamicSetup
    t: np.ndarray
    histories: dict[str, np.ndarray]
    settling: Settling
    modes: list[dict]
    fe_frequencies_hz: list[float]
    residual_peaks: list[tuple[float, float]]
    wall_time_s: float
    n_states: int
    n_grid: int
    self_locking: bool = False
    notes: list[str] = field(default_factory=list)

    @property
    def head_error(self) -> np.ndarray:
        return self.histories["head_error_m"]

    def columns(self, step: int = 1) -> tuple[list[str], np.ndarray]:
        """(header, data) for a CSV, every ``step``-th sample."""
        names = ["t_s"] + list(self.histories)
        data = np.column_stack([self.t] + [self.histories[k] for k in self.histories])
        return names, data[::max(int(step), 1)]

    def peak(self, name: str, after: float | None = None) -> float:
        y = self.histories[name]
        if after is not None:
            y = y[self.t >= after]
        finite = y[np.isfinite(y)]
        return float(np.max(np.abs(finite))) if finite.size else math.inf

    def summary(self) -> dict:
        h = self.histories
        t_end = self.setup.t_command_end
        during = self.t <= t_end
        out = {
            "beta": self.beta,                       # null in JSON when clamped (inf)
            "clamped": bool(math.isinf(self.beta)),
            "joint_stiffness_Nm_rad": float(cf.joint_stiffness(self.beta, self.setup.gantry.EI,
                                                               self.setup.gantry.length)),
            "peak_head_error_m": self.peak("head_error_m"),
            "peak_head_error_during_move_m": float(np.max(np.abs(h["head_error_m"][during]))),
            "peak_head_error_after_move_m": self.peak("head_error_m", after=t_end),
            "settling_time_s": self.settling.time,
            "settled": self.settling.settled,
            "settling": self.settling.to_dict(),
            "peak_head_rotation_rad": self.peak("head_rotation_rad"),
            "peak_joint_moment_Nm": max(self.peak("joint_moment1_Nm"), self.peak("joint_moment2_Nm")),
            "peak_sync_error_m": self.peak("sync_error_m"),
            "peak_tracking_error_m": [self.peak("e1_m"), self.peak("e2_m")],
            "peak_actuator_force_N": [self.peak("actuator_force1_N"), self.peak("actuator_force2_N")],
            "peak_actuator_force_difference_N": self.peak("drive_force_difference_N"),
            "command_end_s": t_end,
            "closed_loop_modes": self.modes[:6],
            "fe_frequencies_hz": self.fe_frequencies_hz,
            "residual_vibration_hz": [p[0] for p in self.residual_peaks],
            "n_states": self.n_states, "n_head_positions": self.n_grid,
            "sample_rate_hz": self.setup.servo.sample_rate_hz,
            "n_elements": self.setup.options.n_elements,
            "wall_time_s": self.wall_time_s,
            "notes": self.notes,
        }
        if "F_By1_N" in h:
            out["peak_driving_force_N"] = [self.peak("F_By1_N"), self.peak("F_By2_N")]
            out["peak_driving_force_difference_N"] = self.peak("F_By_difference_N")
            out["self_locking"] = self.self_locking
        return out


def _feedforward(prep: Preparation, beta: float) -> np.ndarray:
    """u_ff of both axes over the time grid: the acceleration feed-forward of the axis's own
    mass plus its share of the beam and head by Eqs. (13)–(14) at the head's position,
    viscous-friction and Coulomb-friction compensation, each times its fraction."""
    s = prep.setup
    g, d, sv = s.gantry, s.drive, s.servo
    ff = np.zeros((prep.t.size, 2))
    for i in range(2):
        _, v, a = prep.r[i]
        R = cf.inertial_reactions(prep.xi, beta, g.beam.mass_per_length * a, g.head_mass * a, g.length)[i]
        ff[:, i] = (sv.acceleration_feedforward * (d.moving_mass * a + R)
                    + sv.velocity_feedforward * d.viscous_friction * v
                    + sv.friction_feedforward * d.coulomb_friction * np.tanh(v / d.friction_velocity))
    return ff


def loop_inputs(prep: Preparation, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """The closed loop's inputs W (n_t, 8) over the time grid (commands r₁, r₂, encoder offsets,
    feed-forward u_ff, load forces) and W_rest, those at rest, for the starting equilibrium.
    With ``feedforward_preview`` the planned u_ff is issued delay_samples early, so that it acts
    when planned (a controller knows its trajectory ahead)."""
    s = prep.setup
    mm = s.mismatch
    W = np.zeros((prep.t.size, 8))
    W[:, 0], W[:, 1] = prep.r[0][0], prep.r[1][0]
    W[:, 2], W[:, 3] = mm.encoder_offset
    ff = _feedforward(prep, beta)
    W[:, 4:6] = ff
    W[:, 6], W[:, 7] = mm.load_force
    W_rest = W[0].copy()
    dl = s.servo.delay_samples if s.servo.feedforward_preview else 0
    if dl:
        W[:, 4:6] = np.vstack([ff[dl:], np.repeat(ff[-1:], dl, axis=0)])
    return W, W_rest


def _loops(prep: Preparation, beta: float) -> tuple[list[ClosedLoop], float]:
    s = prep.setup
    eta = damping_coefficient(s, beta)
    loops = []
    for f in prep.f_grid:
        plant = build_plant(prep, beta, float(f), eta)
        Phi, Gam = discretise(plant, prep.dt)
        loops.append(close_loop(plant, Phi, Gam, s.servo, s.mismatch, s.drive.feedback))
    return loops, eta


def check_friction_step(setup: DynamicSetup, prep: Preparation | None = None) -> None:
    """Refuse, before any work, a Coulomb friction too steep for the explicit update: its slope
    at v = 0, F/v_s, times dt/m_c must stay <= 1. F is the drive's Coulomb friction plus, with
    ``lm_friction``, twice the LM friction of the carriage model under the quasi-static loads
    of the command with clamped joints (the largest joint moments); the loop checks again with
    the simulated loads. Raises :class:`FrictionStepError`."""
    d, mm, g = setup.drive, setup.mismatch, setup.gantry
    if not (d.coulomb_friction > 0 or d.lm_friction):
        return
    F = d.coulomb_friction
    if d.lm_friction and g.carriage is not None:
        prep = prep or Preparation(setup)
        a = prep.gdd
        w_a, P_a = g.beam.mass_per_length * a, g.head_mass * a
        R = cf.inertial_reactions(prep.xi, math.inf, w_a, P_a, g.length)
        M = cf.inertial_joint_moments(prep.xi, math.inf, w_a, P_a, g.length)
        Mt = g.head_offset_y * prep.P_g + g.head_offset_z * P_a
        lm = 0.0
        for i, share in ((0, 1 - prep.xi), (1, prep.xi)):
            _, fr, _ = driving_forces(R[i] + d.carriage_mass * a, prep.R_g[i], M[i], prep.M_g[i], share * Mt,
                                      g.carriage, np.where(prep.gd < 0, -1.0, 1.0))
            lm = max(lm, float(np.max(fr[np.isfinite(fr)])) if np.isfinite(fr).any() else 0.0)
        F += 2 * lm
    F *= max(mm.friction_scale)
    if F / d.friction_velocity * setup.servo.dt / d.carriage_mass > 1.0:
        raise FrictionStepError(
            f"the Coulomb friction (up to {F:.4g} N) regularised over {d.friction_velocity:g} m/s is too steep "
            f"for the sample time: friction_velocity must be >= {F * setup.servo.dt / d.carriage_mass:.3g} m/s")


@single_threaded_blas
def simulate(setup: DynamicSetup, beta: float, prep: Preparation | None = None) -> SimulationResult:
    """Simulate the move at stiffness ratio β from rest in the equilibrium the servos hold at
    the start (encoder offsets and loads included). Raises :class:`DynamicsError` when the
    closed loop is unstable or a carriage self-locks."""
    t0 = time.perf_counter()
    prep = prep or Preparation(setup)
    g, d, mm = setup.gantry, setup.drive, setup.mismatch
    car = g.carriage
    if d.lm_friction and car is None:
        raise ValueError("lm_friction needs the gantry's carriage geometry")
    check_friction_step(setup, prep)
    try:
        loops, eta = _loops(prep, beta)
    except np.linalg.LinAlgError as exc:      # scipy's LinAlgError is numpy's
        raise DynamicsError(f"the plant at beta = {beta:.4g} cannot be built ({exc}): its mass matrix is not "
                            "positive definite in double precision (a drive or carriage mass too small against "
                            "the beam and head?)") from None
    for k in sorted({0, len(loops) // 2, len(loops) - 1}):
        rho = loops[k].spectral_radius
        if not rho < 1.0:
            raise DynamicsError(
                f"the closed loop is unstable at beta = {beta:.4g} (head at {prep.f_grid[k]:.4g} m): spectral "
                f"radius {rho:.6f} >= 1; lower the servo bandwidth, raise the sample rate or stiffen the drive")
    K = prep.t.size
    W, W_rest = loop_inputs(prep, beta)
    # head position → grid cell and weight
    if len(loops) == 1:
        cell, wgt = np.zeros(K, int), np.zeros(K)
    else:
        fg = prep.f_grid
        cell = np.clip(np.searchsorted(fg, prep.f, side="right") - 1, 0, fg.size - 2)
        wgt = np.clip((prep.f - fg[cell]) / (fg[cell + 1] - fg[cell]), 0.0, 1.0)
    nX = loops[0].A.shape[0]

    def mats(k):
        if len(loops) == 1:
            return loops[0].A, loops[0].B
        j, s = cell[k], wgt[k]
        return ((1 - s) * loops[j].A + s * loops[j + 1].A, (1 - s) * loops[j].B + s * loops[j + 1].B)

    A0, B0 = mats(0)
    X = np.linalg.solve(np.eye(nX) - A0, B0 @ W_rest)        # the servo's equilibrium at rest
    Xs = np.empty((K, nX))
    coulomb = d.coulomb_friction > 0 or d.lm_friction
    if coulomb:
        rows = [_Y[n] for n in ("R1", "R2", "ac1", "ac2", "M1", "M2", "ah")]
        vrows = [_Y["vc1"], _Y["vc2"]]
        limit = d.carriage_mass / prep.dt          # explicit friction: slope·dt/m_c <= 1
        eps_y, eps_z, M_h = g.head_offset_y, g.head_offset_z, g.head_mass
        fs, loads_f = mm.friction_scale, mm.load_force
    fe_prev = np.array(mm.load_force, float)
    moving = len(loops) > 1
    for k in range(K):
        Xs[k] = X
        if moving:
            j, s = cell[k], wgt[k]
            L0, L1 = loops[j], loops[j + 1]
        if coulomb:
            W[k, 6:8] = fe_prev
            if moving:
                Cy = (1 - s) * L0.Cy + s * L1.Cy
                Dy = (1 - s) * L0.Dy + s * L1.Dy
            else:
                Cy, Dy = loops[0].Cy, loops[0].Dy
            v = Cy[vrows] @ X
            fr = [d.coulomb_friction, d.coulomb_friction]
            if d.lm_friction:
                R1, R2, a1, a2, M1, M2, ah = Cy[rows] @ X + Dy[rows] @ W[k]
                xi = prep.xi[k]
                Mt = eps_y * prep.P_g + eps_z * M_h * ah
                for i, (R, a, Ma, share) in enumerate(((R1, a1, M1, 1 - xi), (R2, a2, M2, xi))):
                    _, mag = driving_force_scalar(R + d.carriage_mass * a, prep.R_g[i][k], Ma,
                                                  prep.M_g[i][k], share * Mt, car, 1.0 if v[i] >= 0 else -1.0)
                    if math.isinf(mag):
                        raise DynamicsError(f"carriage {i + 1} self-locks at t = {prep.t[k]:.4g} s "
                                            "(Eq. 23): no finite driving force moves it")
                    fr[i] += mag
            for i in range(2):
                slope = fs[i] * fr[i] / d.friction_velocity
                if slope > limit:
                    raise FrictionStepError(
                        f"the Coulomb friction {fs[i] * fr[i]:.4g} N regularised over {d.friction_velocity:g} m/s "
                        f"is too steep for the sample time (carriage {i + 1} at t = {prep.t[k]:.4g} s): "
                        f"friction_velocity must be >= {fs[i] * fr[i] * prep.dt / d.carriage_mass:.3g} m/s")
                W[k, 6 + i] = loads_f[i] - fs[i] * fr[i] * math.tanh(v[i] / d.friction_velocity)
            fe_prev = W[k, 6:8].copy()
        if moving:
            X = (1 - s) * (L0.A @ X + L0.B @ W[k]) + s * (L1.A @ X + L1.B @ W[k])
        else:
            X = A0 @ X + B0 @ W[k]
    # outputs
    Y = np.empty((K, len(LOOP_OUTPUTS)))
    for j in np.unique(cell):
        idx = np.nonzero(cell == j)[0]
        if len(loops) == 1:
            Y[idx] = Xs[idx] @ loops[0].Cy.T + W[idx] @ loops[0].Dy.T
        else:
            s = wgt[idx, None]
            Y[idx] = (1 - s) * (Xs[idx] @ loops[j].Cy.T + W[idx] @ loops[j].Dy.T) \
                + s * (Xs[idx] @ loops[j + 1].Cy.T + W[idx] @ loops[j + 1].Dy.T)
    hist = _histories(prep, loops, beta, Xs, W, Y)
    notes = []
    if setup.options.damping_ratio < 1e-3:
        notes.append(f"the beam is (almost) undamped: its mesh modes above the Nyquist frequency "
                     f"({0.5 / prep.dt:.4g} Hz) alias in the sampled loop, and the closed-loop mode list may "
                     "show them folded into the band")
    self_locking = False
    if car is not None:
        self_locking = _driving_forces(prep, hist, Y)
        if self_locking:
            notes.append("a carriage is self-locking at some sample (Eq. 23): F_By is inf there")
    st = settling(prep.t, hist["head_error_m"], setup.settling_band, setup.t_command_end)
    after = prep.t >= setup.t_command_end
    peaks = []
    if after.sum() >= 16:
        # below ~4 cycles in the window a peak is the decay of the non-oscillatory servo poles
        window = float(prep.t[after][-1] - prep.t[after][0])
        peaks = spectrum_peaks(hist["head_error_m"][after], prep.dt, n_peaks=3, f_min=max(5.0, 4.0 / window))
    xi_end = float(prep.xi[-1])
    fe_f = fe.frequencies(g.beam, beta, g.head_mass, xi_end, 3, setup.options.modal_elements).tolist()
    j_end = int(cell[-1]) + (1 if len(loops) > 1 and wgt[-1] > 0.5 else 0)
    modes = loop_modes(loops[j_end], prep.dt)
    return SimulationResult(beta, setup, prep.t, hist, st, modes, fe_f, peaks,
                            time.perf_counter() - t0, nX, len(loops), self_locking, notes)


def _histories(prep: Preparation, loops, beta, Xs, W, Y) -> dict[str, np.ndarray]:
    """Named time histories from the states and outputs."""
    plant_free = _free_beam_dofs(prep, beta)
    n = loops[0].n_plant_state // 2
    T = loops[0].T
    q = np.zeros((Xs.shape[0], prep.n_b))
    q[:, plant_free] = (Xs[:, :n] @ T.T)[:, :plant_free.size]
    dofs, N = prep.shape(prep.f)
    dofs1, N1 = prep.shape(prep.f, 1)
    H = np.einsum("kj,kj->k", N, np.take_along_axis(q, dofs, axis=1))
    slope = np.einsum("kj,kj->k", N1, np.take_along_axis(q, dofs1, axis=1))
    yc1, yc2 = Y[:, _Y["yc1"]], Y[:, _Y["yc2"]]
    h = {
        "command_m": prep.g,
        "head_x_m": prep.f,
        "head_error_m": H - prep.g,
        "head_rotation_rad": slope,
        "e1_m": yc1 - prep.g,
        "e2_m": yc2 - prep.g,
        "sync_error_m": yc2 - yc1,
        "joint_moment1_Nm": Y[:, _Y["M1"]],
        "joint_moment2_Nm": Y[:, _Y["M2"]],
        "joint_force1_N": Y[:, _Y["R1"]],
        "joint_force2_N": Y[:, _Y["R2"]],
        "drive_force1_N": Y[:, _Y["Fd1"]],
        "drive_force2_N": Y[:, _Y["Fd2"]],
        "drive_force_difference_N": Y[:, _Y["Fd1"]] - Y[:, _Y["Fd2"]],
        "actuator_force1_N": Y[:, _Y["ua1"]],
        "actuator_force2_N": Y[:, _Y["ua2"]],
        "carriage_force1_N": W[:, 6],
        "carriage_force2_N": W[:, 7],
    }
    return h


def _free_beam_dofs(prep: Preparation, beta: float) -> np.ndarray:
    """Positions, in the plant's free-DOF vector, of the beam DOFs (all but the fixed end
    rotations when the joints are clamped): the beam DOFs come first and in order."""
    nd = prep.node_dofs
    fixed = {int(nd[0, 1]), int(nd[-1, 1])} if clamped_joints(prep, beta) else set()
    return np.array([i for i in range(prep.n_b) if i not in fixed])


def _driving_forces(prep: Preparation, hist: dict, Y: np.ndarray) -> bool:
    """F_By of both carriages from the carriage equilibrium with the simulated loads (module
    docstring); adds F_By1_N, F_By2_N, F_By_difference_N. Returns True if any sample self-locks."""
    s = prep.setup
    g, d = s.gantry, s.drive
    car = g.carriage
    Mt = g.head_offset_y * prep.P_g + g.head_offset_z * g.head_mass * Y[:, _Y["ah"]]
    locked = False
    for i, share in ((0, 1 - prep.xi), (1, prep.xi)):
        v = Y[:, _Y[f"vc{i + 1}"]]
        R_a = Y[:, _Y[f"R{i + 1}"]] + d.carriage_mass * Y[:, _Y[f"ac{i + 1}"]]
        direction = np.where(v < 0, -1.0, 1.0)
        F, fr, case = driving_forces(R_a, prep.R_g[i], Y[:, _Y[f"M{i + 1}"]], prep.M_g[i], share * Mt, car, direction)
        locked |= bool(np.any(case < 0))
        phi = np.tanh(np.abs(v) / d.friction_velocity)
        hist[f"F_By{i + 1}_N"] = np.where(np.isfinite(fr), R_a + direction * phi * np.where(np.isfinite(fr), fr, 0.0), np.inf)
    hist["F_By_difference_N"] = hist["F_By1_N"] - hist["F_By2_N"]
    return locked
