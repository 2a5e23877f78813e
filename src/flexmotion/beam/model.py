"""A straight Euler–Bernoulli beam on [0, length]: supports, springs, masses, loads; static and
modal solutions with Hermite-cubic finite elements.

A :class:`BeamModel` is a description; the mesh is built when solved, with a node at every
point where something is attached, so point loads, springs and masses sit exactly on nodes.
Nodal degrees of freedom are (w, θ) per node: transverse displacement w [m] and slope
θ = dw/dx [rad]. For static problems with loads at nodes and uniform distributed loads the
nodal values are exact; frequencies converge as h⁴ in the element size h.

Sign conventions: w, forces and distributed loads are positive in the same direction; moments
and θ are positive counter-clockwise. ``support_force`` / ``support_moment`` return what the
support or spring exerts *on the beam*.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..errors import FlexmotionError
from . import elements
from .section import Section

__all__ = ["RIGID_SPRING", "Attachment", "BeamModel", "BeamModelError", "Assembly", "StaticSolution",
           "ModalSolution"]

W, THETA, THETA_RIGHT = 0, 1, 2  # local DOF index at a node; THETA_RIGHT: right of a hinge
RIGID_SPRING = 1e10  # springs stiffer than this × the beam's own diagonal stiffness are held


class BeamModelError(FlexmotionError, ValueError):
    """The beam description cannot be solved (a mechanism, or no mass for modes)."""


@dataclass
class Attachment:
    """What is attached at one point x [m] of the beam, per DOF (0: deflection, 1: rotation)."""

    x: float
    fix: dict[int, float] = field(default_factory=dict)      # dof -> prescribed value
    spring: dict[int, float] = field(default_factory=dict)   # dof -> stiffness
    mass: dict[int, float] = field(default_factory=dict)     # dof -> lumped mass / inertia
    load: dict[int, float] = field(default_factory=dict)     # dof -> force / moment
    hinge: bool = False                                        # rotation free to jump here


class BeamModel:
    """Euler–Bernoulli beam of ``length`` [m] and ``section`` meshed by ``n_elements``; the
    section may change along it (:meth:`change_section`) and it may have internal hinges.

    Build it with the chaining methods, then call :meth:`static` or :meth:`modes`.
    """

    def __init__(self, length: float, section: Section, n_elements: int = 40):
        length = float(length)
        if not math.isfinite(length) or length <= 0:
            raise ValueError(f"length must be positive, got {length!r}")
        if int(n_elements) < 1:
            raise ValueError(f"n_elements must be at least 1, got {n_elements!r}")
        self.length = length
        self.section = section
        self.n_elements = int(n_elements)
        self.distributed: list[tuple[float, float, float]] = []   # (q, start, end)
        self._attachments: list[Attachment] = []
        self._sections: list[tuple[float, Section]] = [(0.0, section)]

    @property
    def attachments(self) -> tuple[Attachment, ...]:
        """The supports, springs, masses, loads and hinges, in the order they were added."""
        return tuple(self._attachments)

    # -- description -------------------------------------------------------------------------
    def _at(self, x: float) -> Attachment:
        x = float(x)
        if not (0.0 <= x <= self.length) or not math.isfinite(x):
            raise ValueError(f"position x={x!r} is off the beam [0, {self.length}]")
        a = Attachment(x)
        self._attachments.append(a)
        return a

    def pin(self, x: float, displacement: float = 0.0) -> BeamModel:
        """Translational support at x [m] with prescribed displacement [m]."""
        self._at(x).fix[W] = float(displacement)
        return self

    def clamp(self, x: float, displacement: float = 0.0, rotation: float = 0.0) -> BeamModel:
        """Translation and rotation prescribed at x: displacement [m], rotation [rad]."""
        a = self._at(x)
        a.fix[W], a.fix[THETA] = float(displacement), float(rotation)
        return self

    def rotational_spring(self, x: float, k: float) -> BeamModel:
        """Rotational spring to ground at x, k [N·m/rad]; k = inf fixes the rotation at zero."""
        return self._spring(x, THETA, k)

    def translational_spring(self, x: float, k: float) -> BeamModel:
        """Translational spring to ground at x, k [N/m]; k = inf fixes the displacement at zero."""
        return self._spring(x, W, k)

    def _spring(self, x: float, dof: int, k: float) -> BeamModel:
        k = float(k)
        if math.isnan(k) or k < 0:
            raise ValueError(f"spring stiffness must be >= 0, got {k!r}")
        a = self._at(x)
        if math.isinf(k):
            a.fix[dof] = 0.0
        elif k > 0:
            a.spring[dof] = k
        return self

    def point_mass(self, x: float, mass: float, rotary_inertia: float = 0.0,
                   side: str = "left") -> BeamModel:
        """Lumped mass [kg] and rotary inertia [kg·m²] at x; at a hinge, ``side`` says which
        side's rotation the inertia follows ("left" or "right")."""
        if mass < 0 or rotary_inertia < 0:
            raise ValueError("point mass and rotary inertia must be >= 0")
        a = self._at(x)
        a.mass[W] = float(mass)
        a.mass[THETA_RIGHT if side == "right" else THETA] = float(rotary_inertia)
        return self

    def hinge(self, x: float) -> BeamModel:
        """An internal hinge at x: the beams either side share the displacement, not the slope."""
        if not 0.0 < x < self.length:
            raise ValueError(f"a hinge must be inside the beam, got x={x!r}")
        self._at(x).hinge = True
        return self

    def change_section(self, x: float, section: Section) -> BeamModel:
        """From x onwards the beam has ``section`` (a node is placed at x)."""
        self._at(x)
        self._sections.append((float(x), section))
        self._sections.sort(key=lambda p: p[0])
        return self

    @property
    def uniform(self) -> bool:
        return len(self._sections) == 1

    def point_load(self, x: float, force: float = 0.0, moment: float = 0.0) -> BeamModel:
        """Point force [N] and moment [N·m] at x."""
        a = self._at(x)
        a.load[W], a.load[THETA] = float(force), float(moment)
        return self

    def distributed_load(self, q: float, start: float = 0.0, end: float | None = None) -> BeamModel:
        """Uniform transverse load q [N/m] over [start, end] (default the whole beam); loads add."""
        end = self.length if end is None else float(end)
        if not 0.0 <= start < end <= self.length:
            raise ValueError(f"distributed load range [{start}, {end}] is not inside the beam")
        if start > 0.0:
            self._at(start)
        if end < self.length:
            self._at(end)
        self.distributed.append((float(q), float(start), end))
        return self

    # -- discretisation ----------------------------------------------------------------------
    @property
    def snap_distance(self) -> float:
        """Attachments closer than this to a node share it [m]: a millionth of an element.
        A nearer separate node would make a sliver element whose stiffness swamps the rest
        (the static solve loses about |log10(sliver/element)|·3 digits)."""
        return 1e-6 * self.length / self.n_elements

    def nodes(self) -> np.ndarray:
        """Node positions [m]: a uniform mesh with every attachment point made a node.

        A mesh node closer than a third of an element to an attachment is moved onto it rather
        than a new node inserted, so no element is much shorter than the rest unless two
        attachments (or one and a beam end) are themselves that close."""
        x = np.linspace(0.0, self.length, self.n_elements + 1)
        h = self.length / self.n_elements
        movable = np.ones(x.size, dtype=bool)
        movable[[0, -1]] = False
        extra = []
        for p in sorted({a.x for a in self._attachments}):
            i = int(np.argmin(np.abs(x - p)))
            if abs(x[i] - p) <= self.snap_distance:
                movable[i] = False
            elif movable[i] and abs(x[i] - p) < h / 3:
                x[i], movable[i] = p, False
            elif not extra or p - extra[-1] > self.snap_distance:
                extra.append(p)
        return np.union1d(x, extra)

    def _node_of(self, nodes: np.ndarray, x: float) -> int:
        i = int(np.argmin(np.abs(nodes - x)))
        if abs(nodes[i] - x) > self.snap_distance:
            raise ValueError(f"no node at x={x}")
        return i

    def _element_sections(self, nodes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(EI, mass per length) of each element, by its midpoint."""
        mid = 0.5 * (nodes[:-1] + nodes[1:])
        starts = np.array([x for x, _ in self._sections])
        which = np.searchsorted(starts, mid, side="right") - 1
        EI = np.array([self._sections[k][1].EI for k in which])
        m = np.array([self._sections[k][1].mass_per_length for k in which])
        return EI, m

    def assemble(self) -> Assembly:
        """Global stiffness, mass and load (dense) with springs, masses and point loads added."""
        nodes = self.nodes()
        L = np.diff(nodes)
        hinge_nodes = {self._node_of(nodes, a.x) for a in self._attachments if a.hinge}
        node_dofs = np.zeros((nodes.size, 3), dtype=int)   # (w, θ left, θ right)
        n_dof = 0
        for j in range(nodes.size):
            node_dofs[j, :2] = n_dof, n_dof + 1
            node_dofs[j, 2] = n_dof + 2 if j in hinge_nodes else n_dof + 1
            n_dof += 3 if j in hinge_nodes else 2
        idx = np.column_stack([node_dofs[:-1, 0], node_dofs[:-1, 2], node_dofs[1:, 0], node_dofs[1:, 1]])
        EI, m = self._element_sections(nodes)
        K = np.zeros((n_dof, n_dof))
        M = np.zeros((n_dof, n_dof))
        f = np.zeros(n_dof)
        rows, cols = idx[:, :, None], idx[:, None, :]
        np.add.at(K, (rows, cols), elements.stiffness(EI, L))
        np.add.at(M, (rows, cols), elements.consistent_mass(m, L))
        mid = 0.5 * (nodes[:-1] + nodes[1:])
        for q, x0, x1 in self.distributed:
            on = (mid > x0) & (mid < x1)
            np.add.at(f, idx[on], elements.uniform_load(q, L[on]))
        fixed: dict[int, float] = {}
        spring_rows = []
        beam_diag = np.diag(K).copy()
        for a in self._attachments:
            dofs = node_dofs[self._node_of(nodes, a.x)]
            for d, k in a.spring.items():
                if k > RIGID_SPRING * beam_diag[dofs[d]]:
                    # a spring this stiff is a constraint to ~1e-10, and as a number it would
                    # swamp the beam in the solvers: hold the DOF instead
                    fixed.setdefault(int(dofs[d]), 0.0)
                    continue
                K[dofs[d], dofs[d]] += k
                spring_rows.append((int(dofs[d]), k))
            for d, mm in a.mass.items():
                M[dofs[d], dofs[d]] += mm
            for d, p in a.load.items():
                f[dofs[d]] += p
            for d, v in a.fix.items():
                if dofs[d] in fixed and fixed[dofs[d]] != v:
                    raise BeamModelError(f"conflicting prescribed values at x={a.x}")
                fixed[int(dofs[d])] = v
        return Assembly(nodes=nodes, K=K, M=M, f=f, fixed=fixed, springs=spring_rows,
                        node_dofs=node_dofs, elem_dofs=idx, EI=EI)

    def strain_factor(self, asm: Assembly) -> np.ndarray:
        """A with K = AᵀA: element curvature rows and √k rows for the springs."""
        L = np.diff(asm.nodes)
        A = np.zeros((2 * L.size + len(asm.springs), asm.K.shape[0]))
        rows = 2 * np.arange(L.size)
        C = elements.strain_factor(asm.EI, L)
        A[rows[:, None], asm.elem_dofs] = C[:, 0]
        A[rows[:, None] + 1, asm.elem_dofs] = C[:, 1]
        for r, (dof, k) in enumerate(asm.springs):
            A[2 * L.size + r, dof] = math.sqrt(k)
        return A

    def _check_supported(self) -> None:
        """A beam carries load only if its rigid motions w = a + b x are restrained: translation
        held at two points, or at one point together with a rotation."""
        held = {W: set(), THETA: set()}
        for a in self._attachments:
            for d in set(a.fix) | set(a.spring):
                held[min(d, THETA)].add(round(a.x / self.length, 9))
        if any(a.hinge for a in self._attachments):
            return  # mechanisms with hinges are caught by the solve's residual instead
        if not (len(held[W]) >= 2 or (held[W] and held[THETA])):
            raise BeamModelError("the beam is not supported enough to carry load: hold its "
                                 "translation at two points, or translation and rotation at one")

    def _dof_scale(self, asm: Assembly) -> np.ndarray:
        # Rotations scaled by the mean element length so that w and h·θ have like magnitudes.
        scale = np.full(asm.K.shape[0], self.length / (asm.nodes.size - 1))
        scale[asm.node_dofs[:, 0]] = 1.0
        return scale

    def static(self) -> StaticSolution:
        """Static displacements under the loads and prescribed support displacements."""
        with np.errstate(over="ignore", invalid="ignore"):    # a non-finite system is refused below
            asm = self.assemble()
        p = np.array(sorted(asm.fixed), dtype=int)
        free = np.setdiff1d(np.arange(asm.K.shape[0]), p)
        u = np.zeros(asm.K.shape[0])
        u[p] = [asm.fixed[i] for i in p]
        with np.errstate(all="ignore"):
            rhs = asm.f[free] - asm.K[np.ix_(free, p)] @ u[p]
        self._check_supported()
        Kf = asm.K[np.ix_(free, free)]
        if not (np.all(np.isfinite(Kf)) and np.all(np.isfinite(rhs))):
            raise BeamModelError("static solve: the stiffness, the loads or the prescribed displacements are not "
                                 "finite (numbers beyond double precision)")
        d = 1.0 / np.sqrt(np.diag(Kf))       # Jacobi scaling: sliver elements stay benign
        Kf = Kf * np.outer(d, d)
        with warnings.catch_warnings():
            # a sliver element (an attachment a hair from a node) makes K ill-conditioned but
            # not wrong: the residual below is the test of the solution, not rcond
            warnings.simplefilter("ignore", scipy.linalg.LinAlgWarning)
            y = scipy.linalg.solve(Kf, rhs * d, assume_a="sym")
        # normwise backward error |r|/(|K||y| + |b|): about eps for a sound solve, whatever
        # the conditioning; a mechanism or a breakdown shows as a large value
        b = rhs * d
        scale = np.linalg.norm(Kf, 1) * np.linalg.norm(y, 1) + np.linalg.norm(b, 1)
        residual = np.linalg.norm(Kf @ y - b, 1) / max(scale, np.finfo(float).tiny)
        if not np.all(np.isfinite(y)) or residual > 1e-10:
            raise BeamModelError(f"static solve failed: backward error {residual:.3g}")
        u[free] = y * d
        return StaticSolution(self, asm, u)

    def modes(self, n_modes: int = 3) -> ModalSolution:
        """Lowest ``n_modes`` natural frequencies and mass-normalised mode shapes."""
        with np.errstate(over="ignore", invalid="ignore"):    # a non-finite system is refused below
            asm = self.assemble()
        free = np.setdiff1d(np.arange(asm.K.shape[0]), list(asm.fixed))
        if n_modes < 1 or n_modes > free.size:
            raise BeamModelError(f"n_modes must be in 1..{free.size}, got {n_modes}")
        d = self._dof_scale(asm)[free]
        with np.errstate(over="ignore", invalid="ignore"):
            Kf = asm.K[np.ix_(free, free)] * np.outer(d, d)
            Mf = asm.M[np.ix_(free, free)] * np.outer(d, d)
        if not (np.all(np.isfinite(Kf)) and np.all(np.isfinite(Mf))):
            raise BeamModelError("modes: the stiffness or the mass matrix is not finite (numbers beyond double "
                                 "precision)")
        try:
            _, phi = scipy.linalg.eigh(Kf, Mf, subset_by_index=[0, n_modes - 1])
        except (np.linalg.LinAlgError, scipy.linalg.LinAlgError) as exc:
            raise BeamModelError("mass matrix is not positive definite") from exc
        phi = phi * d[:, None]
        phi /= np.sqrt(np.einsum("ij,ij->j", phi, asm.M[np.ix_(free, free)] @ phi))
        shapes = np.zeros((asm.K.shape[0], n_modes))
        shapes[free] = phi
        # The eigensolver's values carry an error of about (n_elements)⁴·eps (the fundamental
        # is tiny against the highest mode). The Rayleigh quotient of its vectors with K = AᵀA,
        # ω² = |Aφ|² for mass-normalised φ, has no such cancellation and an error quadratic
        # in the vector's: frequencies exact to ~1e-13 on fine meshes.
        omega = np.sqrt(np.sum((self.strain_factor(asm) @ shapes) ** 2, axis=0))
        return ModalSolution(self, asm, omega, shapes)


@dataclass
class Assembly:
    nodes: np.ndarray
    K: np.ndarray              # stiffness, = AᵀA
    M: np.ndarray              # consistent mass plus lumped masses
    f: np.ndarray              # load vector
    fixed: dict[int, float]    # prescribed DOF -> value
    springs: list[tuple[int, float]]  # (DOF, stiffness) of each spring to ground
    node_dofs: np.ndarray      # (nodes, 3): DOF of w, θ left and θ right of each node
    elem_dofs: np.ndarray      # (elements, 4): DOFs (w₁, θ₁, w₂, θ₂) of each element
    EI: np.ndarray             # bending stiffness of each element [N·m²]


def _interpolate(model: BeamModel, asm: Assembly, u: np.ndarray, x, derivative: int) -> np.ndarray:
    """Hermite interpolation of nodal vector(s) u (n_dof,) or (n_dof, k) at positions x."""
    nodes = asm.nodes
    x = np.atleast_1d(np.asarray(x, dtype=float))
    if np.any((x < 0) | (x > model.length)):
        raise ValueError("position off the beam")
    e = np.clip(np.searchsorted(nodes, x, side="right") - 1, 0, nodes.size - 2)
    L = nodes[e + 1] - nodes[e]
    N = elements.shape_functions((x - nodes[e]) / L, L, derivative)
    dofs = asm.elem_dofs[e]
    if u.ndim == 1:
        return np.einsum("ij,ij->i", N, u[dofs])
    return np.einsum("ij,ijk->ik", N, u[dofs])


@dataclass
class StaticSolution:
    model: BeamModel
    assembly: Assembly
    u: np.ndarray  # nodal (w, θ) interleaved

    @property
    def nodes(self) -> np.ndarray:
        return self.assembly.nodes

    def deflection(self, x) -> np.ndarray:
        """w(x) [m]."""
        return _interpolate(self.model, self.assembly, self.u, x, 0)

    def slope(self, x) -> np.ndarray:
        """θ(x) = dw/dx [rad]."""
        return _interpolate(self.model, self.assembly, self.u, x, 1)

    def bending_moment(self, x) -> np.ndarray:
        """EI w''(x) [N·m] from the element curvature (exact at nodes only for nodal loading)."""
        x = np.atleast_1d(np.asarray(x, dtype=float))
        e = np.clip(np.searchsorted(self.nodes, x, side="right") - 1, 0, self.nodes.size - 2)
        return self.assembly.EI[e] * _interpolate(self.model, self.assembly, self.u, x, 2)

    def _support(self, x: float, dof: int) -> float:
        i = int(self.assembly.node_dofs[self.model._node_of(self.nodes, x), dof])
        asm = self.assembly
        if i in asm.fixed:
            return float(asm.K[i] @ self.u - asm.f[i])
        k = sum(a.spring.get(dof, 0.0) for a in self.model.attachments
                if abs(a.x - x) <= self.model.snap_distance)
        return -k * float(self.u[i])

    def support_force(self, x: float) -> float:
        """Force [N] the support or translational spring at x exerts on the beam."""
        return self._support(x, W)

    def support_moment(self, x: float) -> float:
        """Moment [N·m] the clamp or rotational spring at x exerts on the beam."""
        return self._support(x, THETA)


@dataclass
class ModalSolution:
    model: BeamModel
    assembly: Assembly
    omega: np.ndarray   # rad/s
    shapes: np.ndarray  # (2N, n_modes), mass-normalised

    @property
    def frequencies_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    def shape(self, x, mode: int = 0) -> np.ndarray:
        """Deflection of mode ``mode`` (0-based) at x."""
        return _interpolate(self.model, self.assembly, self.shapes[:, mode], x, 0)

    def shape_values(self, x, derivative: int = 0) -> np.ndarray:
        """All mode shapes (or their x-derivatives, 0–2) at positions x: shape (len(x), n_modes)."""
        return _interpolate(self.model, self.assembly, self.shapes, x, derivative)
