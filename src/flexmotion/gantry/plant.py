"""The plant of the simulated gantry: the β-independent preparation (beam mesh and matrices,
time grid, command samples, gravity loads) and, at one β and head position, the mechanical
plant M z̈ + C ż + K z = B u with its output map, discretised exactly for held inputs
(:mod:`flexmotion.gantry.dynamics` describes the model)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..beam import BeamModel, elements
from . import closed_form as cf
from . import fe
from .setup import DynamicSetup, head_grid_step

__all__ = ["OUTPUTS", "OUTPUT_INDEX", "RIGID_JOINT", "Plant", "Preparation", "build_plant", "clamped_joints",
           "damping_coefficient", "discretise", "held_rigid"]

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
OUTPUT_INDEX = {name: i for i, name in enumerate(OUTPUTS)}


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


def held_rigid(k: float, beam_diagonal: float) -> bool:
    """A joint spring of stiffness k held rigid: inf, or beyond :data:`RIGID_JOINT`."""
    return math.isinf(k) or k > RIGID_JOINT * beam_diagonal


def clamped_joints(prep: Preparation, beta: float) -> bool:
    """The joints' rotational springs at β are held (β = ∞, or beyond :func:`held_rigid`)."""
    g, th = prep.setup.gantry, int(prep.node_dofs[0, 1])
    return math.isinf(beta) or held_rigid(float(cf.joint_stiffness(beta, g.EI, g.length)), prep.K_b[th, th])


def build_plant(prep: Preparation, beta: float, f: float, eta: float) -> Plant:
    """The plant matrices at stiffness ratio β and head position f [m]."""
    s = prep.setup
    g, d, opt, mm = s.gantry, s.drive, s.options, s.mismatch
    nb = prep.n_b
    w0 = int(prep.node_dofs[0, 0])
    rigid_joint = held_rigid(opt.joint_translational_stiffness, prep.K_b[w0, w0])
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
        O[OUTPUT_INDEX[f"yc{i + 1}"]] = q_row(cpos[i])
        O[OUTPUT_INDEX[f"vc{i + 1}"]] = v_row(cpos[i])
        O[OUTPUT_INDEX[f"ac{i + 1}"]] = T[pos[cpos[i]]] @ Qxu
        O[OUTPUT_INDEX[f"ym{i + 1}"]] = q_row(mdof[i])
        if screw:
            O[OUTPUT_INDEX[f"Fd{i + 1}"]] = d.stiffness * (q_row(mdof[i]) - q_row(cpos[i])) \
                + d.damping * (v_row(mdof[i]) - v_row(cpos[i]))
        else:
            O[OUTPUT_INDEX[f"Fd{i + 1}"], 2 * n + i] = 1.0
        # force and moment the joint exerts on the beam: the beam's own equation at its end DOFs
        for name, dof, sign in ((f"R{i + 1}", w_end[i], 1.0), (f"M{i + 1}", th_end[i], 1.0 if i == 0 else -1.0)):
            row = (Mb[dof, free] @ T) @ Qxu
            row[:n] += rigid_free(Kb[dof, free])
            row[n:2 * n] += eta * rigid_free(Kb[dof, free])
            O[OUTPUT_INDEX[name]] = sign * row
    head = np.zeros(nf)
    head[dofs[0]] = N[0]
    O[OUTPUT_INDEX["ah"]] = (head[free] @ T) @ Qxu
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
