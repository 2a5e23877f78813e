"""One flexible link: its finite-element model, the reduced mode basis and the modal integrals
that the multibody equations of motion need.

Link i is a uniform Euler–Bernoulli beam of length l, clamped to its hub at x = 0 (the joint),
carrying a tip mass M_t with rotary inertia J_t at x = l. Its transverse deflection in the
link's floating frame is w(x, t) = Σ_k φ_k(x) e_k(t), with φ_k the lowest modes of the link's
FE model clamped at the hub. The basis is either

- ``"cantilever"``: the bare clamped–free beam (the quick model of the paper's kind),
- ``"loaded"`` (default): clamped–free with the tip carrying what it carries in a torque-driven
  arm: its own tip mass and inertia, plus the mass of everything outboard (next hubs, links,
  tips) lumped at the tip. The outboard rotary inertia is not: the next joint turns freely
  under its torque, so the tip section does not drag the outboard links' rotation with it, or
- ``"locked"``: as "loaded" but with the outboard links' rotary inertia about the tip (arm
  stretched straight) added too, the loading of a link whose outboard joints are held.

Against a geometrically exact code (benchmarks/validation/) "loaded" is the best of the three
for the open-loop torque-driven arm; "locked" suits joints held by stiff servos.

Static shapes (``static_shapes``, modal-truncation augmentation). A few vibration modes do not
contain the static deflection under the loads a link carries: against a geometrically exact
code, link 1 of examples/arm_precise.toml with 2 "loaded" modes has a static tip slope under
its weight of 0.02671 rad against 0.02446 rad, so the holding torque under gravity is off by
0.01 N·m and the arm drifts 1.9 mm at rest (a hard-driven outer joint, a steady moment at the
tip, does the same on a smaller scale). The basis can therefore be augmented with the static
responses of the link FE model, clamped at x = 0, to the loads of :data:`STATIC_LOADS`:

- ``"tip_force"``: a transverse force at x = l (the outboard links' weight and inertial force,
  the tip mass's own): w = P x²(3l − x)/(6EI), tip P l³/3EI, slope P l²/2EI;
- ``"tip_moment"``: a moment at x = l (the next joint's torque, the outboard rotary inertia,
  the outboard weight's lever): w = M x²/(2EI), tip M l²/2EI, slope M l/EI;
- ``"uniform"``: a uniform transverse load q [N/m] (the link's own weight under gravity and the
  uniform inertial load of the frame's translational acceleration): tip q l⁴/8EI, slope q l³/6EI;
- ``"linear"``: a load q₀ x/l growing linearly from the hub (the inertial load of the frame's
  angular acceleration, μ x θ̈): tip 11 q₀ l⁴/120EI, slope q₀ l³/8EI.

For a load in the span of the chosen ones the Galerkin statics of the reduced link,
K_r e = Φᵀ F, are the FE statics (Hermite cubics are nodally exact for these loads, so they are
the closed forms above). By reciprocity (Maxwell–Betti: the Galerkin error is K-orthogonal to the
basis) a functional of w is exact for every load once the shape of its dual load is in the
basis: the tip deflection with "tip_force", the tip slope with "tip_moment", ∫μw (the bent
link's mass moment: its gravity and inertial loads) with "uniform", ∫μxw with "linear"; so
tip_force + tip_moment already give the exact tip pose under the weight and under a linear
load. Measured on examples/arm_precise.toml (2 + 2 modes, 9.81 m/s² in the plane, joints held
at the move's start pose, against the full FE basis): the static tip is off by 7.4 mm without
shapes, 0.63 µm with tip_force + tip_moment, 0.09 µm with uniform too, and "linear" changes
nothing measurable, while the highest Ritz frequency of link 1 goes from 26 Hz to 246, 320 and
432 Hz (the arm's ω_max from 202 to 1282, 1775 and 2561 rad/s). The axial component of a tip force gives no bending of
a straight beam: it is not a
shape, it enters through the foreshortening and geometric-stiffening terms (H, G1, G2) of the
kept basis.

The combined basis is made well conditioned: each static shape K⁻¹F is M-orthogonalised (twice,
Gram–Schmidt in the basis model's mass matrix) against the kept modes and the shapes before it;
one whose remainder has less than :data:`RANK_TOL` of its M-norm is numerically in the span
already (many modes, or another shape) and is dropped, so the basis never becomes singular.
The remainders are then rotated by the small Ritz eigenproblem in their span: as the kept
modes are exact eigenvectors, an M-orthogonal remainder is K-orthogonal to them too, so the
kept modes stay exactly as they were and the whole basis is M- and K-orthogonal. The added
Ritz frequencies lie above the kept ones (Rayleigh–Ritz bounds the FE frequencies from above)
and the highest of them sets the OCP's collocation step (h·ω_max ≤ 2, arm/inverse_dynamics.py).

Each φ_k (mode or Ritz vector) is scaled to a unit largest deflection, positive at the tip, so
e_k is a deflection in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from ..beam import BeamModel, ModalSolution, Section
from ..beam.model import Assembly

__all__ = ["BASES", "STATIC_LOADS", "RECOMMENDED_STATIC_SHAPES", "RANK_TOL", "static_shape_names", "LinkSpec",
           "LinkModes", "outboard_load", "reduce_link", "static_loads"]

GAUSS_X, GAUSS_W = np.polynomial.legendre.leggauss(5)   # exact for the degree-8 integrands here
BASES = ("loaded", "locked", "cantilever")
# Loads whose static deflection shapes may augment a link's basis, in the order they are added.
STATIC_LOADS = ("tip_force", "tip_moment", "uniform", "linear")
# The configuration's default basis (io/arm_config.py): no vibration modes, the static shapes of
# a tip force, a tip moment and a uniform load, Ritz-orthogonalised. The convergence study of
# docs/arm_basis.md chose it: exact linear statics, modes 1 and 2 of the loaded link to 0.1 Hz,
# within 1-3 µm of the second-order model's floor on every case, for 3 coordinates a link.
RECOMMENDED_STATIC_SHAPES = ("tip_force", "tip_moment", "uniform")
# A static shape whose M-orthogonal remainder (against the kept modes and the shapes before it)
# is less than this fraction of its M-norm is in the span already and is dropped.
RANK_TOL = 1e-8


def static_shape_names(names) -> tuple[str, ...]:
    """The static loads ``names`` (a sequence of :data:`STATIC_LOADS` names, or one string with
    the names separated by commas) validated, in the canonical order of :data:`STATIC_LOADS`;
    ValueError for an unknown or a repeated name."""
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    names = list(names)
    unknown = [n for n in names if n not in STATIC_LOADS]
    if unknown:
        raise ValueError(f"static shapes: unknown load {unknown[0]!r} (known: {', '.join(STATIC_LOADS)})")
    repeated = next((n for n in names if names.count(n) > 1), None)
    if repeated is not None:
        raise ValueError(f"static shapes: {repeated!r} is given twice")
    return tuple(n for n in STATIC_LOADS if n in names)


@dataclass(frozen=True)
class LinkSpec:
    """A row of the paper's Table 1 plus the discretisation (SI)."""

    length: float        # l [m]
    area: float          # A [m²]
    second_moment: float  # I [m⁴]
    density: float       # ρ [kg/m³]
    modulus: float       # E [Pa]
    hub_mass: float = 0.0      # M_h [kg] at the proximal end
    hub_inertia: float = 0.0   # J_h [kg·m²]
    tip_mass: float = 0.0      # M_t [kg] at the distal end
    tip_inertia: float = 0.0   # J_t [kg·m²]
    n_elements: int = 10
    n_modes: int = 1

    @property
    def mass_per_length(self) -> float:
        return self.density * self.area

    @property
    def EI(self) -> float:
        return self.modulus * self.second_moment

    @property
    def mass(self) -> float:
        """Link beam plus its tip mass (the hub is counted at the joint) [kg]."""
        return self.mass_per_length * self.length + self.tip_mass


@dataclass
class LinkModes:
    """The reduced link: shapes, frequencies of the basis model and the modal integrals.

    The basis is the ``n_vibration_modes`` lowest FE modes followed by one Ritz vector for each
    load of ``static_shapes`` (those dropped as already in the span are in
    ``static_shapes_dropped``); ``modal`` holds all of them, mass-normalised, with their
    frequencies (FE ones for the modes, Ritz ones for the rest), and ``basis_frequencies_hz``
    are the same in Hz. ``scale.size`` is the number of coordinates of the link.

    Integrals are over the link's distributed mass μ = ρA plus its tip mass M_t (J_t apart):
    m = ∫μ, s = ∫μ x, I0 = ∫μ x², v_k = ∫μ φ_k, xv_k = ∫μ x φ_k, Mφ = ∫μ φ φᵀ, K = ∫EI φ″φ″ᵀ,
    and for the foreshortening u_x(x) = −½ eᵀH(x)e with H(x) = ∫₀ˣ φ′φ′ᵀ: H_l = H(l),
    G1 = ∫μ H dx, G2 = ∫μ x H dx.
    """

    spec: LinkSpec
    basis: str
    modal: ModalSolution        # the basis vectors: FE modes, then static Ritz vectors (mass-normalised)
    scale: np.ndarray           # per vector: φ_k = scale_k × modal vector k (unit largest deflection)
    basis_frequencies_hz: np.ndarray   # FE frequencies of the modes, Ritz ones of the static vectors [Hz]
    static_shapes: tuple[str, ...] = ()          # loads whose static shapes the basis carries
    static_shapes_dropped: tuple[str, ...] = ()  # asked for, but numerically in the span already
    m: float = 0.0
    s: float = 0.0
    I0: float = 0.0
    v: np.ndarray = field(default_factory=lambda: np.zeros(0))
    xv: np.ndarray = field(default_factory=lambda: np.zeros(0))
    Mphi: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    K: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    H_l: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    G1: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    G2: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    tip_deflection: np.ndarray = field(default_factory=lambda: np.zeros(0))  # φ_k(l)
    tip_slope: np.ndarray = field(default_factory=lambda: np.zeros(0))       # φ_k′(l)

    @property
    def n_vibration_modes(self) -> int:
        """The FE vibration modes of the basis (the first of its vectors)."""
        return self.scale.size - len(self.static_shapes)

    def deflection(self, x, e) -> np.ndarray:
        """w(x) [m] for modal coordinates e."""
        return self._field(x, 0) @ np.asarray(e, float)

    def _field(self, x, derivative: int) -> np.ndarray:
        """φ (derivative 0), φ′ or φ″ of the kept modes at x: shape (len(x), n_modes)."""
        return self.modal.shape_values(x, derivative) * self.scale

def outboard_load(links: list[LinkSpec], i: int, basis: str = "loaded") -> tuple[float, float]:
    """Tip loading of link i's mode basis: mass [kg] and rotary inertia [kg·m²] at its tip.
    Link i's own tip mass and inertia plus the outboard mass; for ``basis="locked"`` also the
    outboard rotary inertia about the tip (arm stretched straight, links rigid)."""
    mass, inertia = links[i].tip_mass, links[i].tip_inertia
    x0 = 0.0  # distance of the current joint from link i's tip
    for spec in links[i + 1:]:
        mass += spec.hub_mass + spec.mass_per_length * spec.length + spec.tip_mass
        inertia += spec.hub_inertia + spec.hub_mass * x0**2
        mu, l = spec.mass_per_length, spec.length
        inertia += mu * ((x0 + l) ** 3 - x0**3) / 3
        inertia += spec.tip_inertia + spec.tip_mass * (x0 + l) ** 2
        x0 += l
    if basis != "locked":
        inertia = links[i].tip_inertia
    return mass, inertia


def reduce_link(spec: LinkSpec, basis: str = "loaded", tip_load: tuple[float, float] = (0.0, 0.0),
                static_shapes=()) -> LinkModes:
    """FE model of the link clamped at its hub, its lowest ``spec.n_modes`` modes under the
    chosen basis loading, augmented with the static shapes of the loads ``static_shapes``
    (see the module docstring; ``spec.n_modes`` may then be 0), and the modal integrals."""
    if basis not in BASES:
        raise ValueError(f"basis must be one of {', '.join(BASES)}, got {basis!r}")
    static_shapes = static_shape_names(static_shapes)
    l, mu = spec.length, spec.mass_per_length
    section = Section(EI=spec.EI, mass_per_length=mu)
    model = BeamModel(l, section, spec.n_elements).clamp(0.0)
    if basis != "cantilever" and (tip_load[0] or tip_load[1]):
        model.point_mass(l, tip_load[0], tip_load[1])
    n_dof_free = 2 * spec.n_elements
    if spec.n_modes > n_dof_free:
        raise ValueError(f"{spec.n_modes} modes asked of a link FE model with {n_dof_free} DOFs")
    if spec.n_modes < (0 if static_shapes else 1):
        raise ValueError(f"a link needs at least one mode{' or static shape' if spec.n_modes == 0 else ''}, "
                         f"got {spec.n_modes} modes")
    kept, dropped = (), ()
    if not static_shapes:
        sol = model.modes(spec.n_modes)
    else:
        sol, kept, dropped = _augmented_basis(model, spec.n_modes, static_shapes)
    w_nodes = sol.shapes[sol.assembly.node_dofs[:, 0]]
    scale = 1.0 / (np.abs(w_nodes).max(axis=0) * np.sign(w_nodes[-1] + (w_nodes[-1] == 0)))
    out = LinkModes(spec, basis, sol, scale, sol.frequencies_hz, kept, dropped)
    _integrals(out)
    return out


def static_loads(asm: Assembly, length: float, names) -> np.ndarray:
    """Consistent FE load vectors (n_dof, len(names)) of the unit loads ``names`` of
    :data:`STATIC_LOADS` on the mesh ``asm`` of a beam of ``length`` [m]: a 1 N transverse tip
    force, a 1 N·m tip moment, a uniform 1 N/m and a linear x/l N/m distributed load."""
    nodes, dofs = asm.nodes, asm.elem_dofs
    L = np.diff(nodes)
    qa, qb = nodes[:-1] / length, nodes[1:] / length      # the linear load at the element ends
    tip = asm.node_dofs[-1]
    F = np.zeros((asm.K.shape[0], len(names)))
    for j, name in enumerate(static_shape_names(names)):
        if name == "tip_force":
            F[tip[0], j] = 1.0
        elif name == "tip_moment":
            F[tip[1], j] = 1.0
        else:
            a, b = (np.ones_like(L), np.ones_like(L)) if name == "uniform" else (qa, qb)
            # ∫N q over an element with q linear from a to b (Hermite cubics N, exact)
            fe = L[:, None] * np.stack([7 * a / 20 + 3 * b / 20, L * (a / 20 + b / 30),
                                        3 * a / 20 + 7 * b / 20, -L * (a / 30 + b / 20)], axis=1)
            np.add.at(F[:, j], dofs, fe)
    return F


def _augmented_basis(model: BeamModel, n_modes: int, names: tuple[str, ...]):
    """The lowest ``n_modes`` FE modes of ``model`` and the static shapes of the loads
    ``names``, M-orthogonalised against the modes and each other (a shape with a remainder
    below :data:`RANK_TOL` dropped) and rotated by the Ritz eigenproblem in their span: a
    ModalSolution of all of them (mass-normalised, frequencies the Rayleigh quotients), the
    loads kept and the loads dropped."""
    if n_modes:
        modes = model.modes(n_modes)
        asm = modes.assembly
    else:
        modes, asm = None, model.assemble()
    free = np.setdiff1d(np.arange(asm.K.shape[0]), list(asm.fixed))
    Kf, Mf = asm.K[np.ix_(free, free)], asm.M[np.ix_(free, free)]
    # static shapes K⁻¹F of the clamped link, Jacobi-scaled Cholesky (as BeamModel.static)
    d = 1.0 / np.sqrt(np.diag(Kf))
    S = d[:, None] * scipy.linalg.cho_solve(scipy.linalg.cho_factor(Kf * np.outer(d, d)),
                                            d[:, None] * static_loads(asm, model.length, names)[free])
    Q = modes.shapes[free] if modes is not None else np.zeros((free.size, 0))
    basis, kept, dropped = [Q[:, k] for k in range(Q.shape[1])], [], []
    for j, name in enumerate(names):
        s = S[:, j] / np.sqrt(S[:, j] @ Mf @ S[:, j])
        for _ in range(2):                      # Gram–Schmidt twice: orthogonal to working precision
            for b in basis:
                s = s - b * (b @ Mf @ s)
        r = np.sqrt(max(s @ Mf @ s, 0.0))
        if r < RANK_TOL:
            dropped.append(name)
            continue
        basis.append(s / r)
        kept.append(name)
    shapes = np.zeros((asm.K.shape[0], len(basis)))
    shapes[free] = np.column_stack(basis) if basis else shapes[free]
    A = model.strain_factor(asm)
    if kept:
        n0 = len(basis) - len(kept)
        R = shapes[:, n0:]
        AR = A @ R
        _, Y = scipy.linalg.eigh(AR.T @ AR, R[free].T @ Mf @ R[free])
        R = R @ Y
        shapes[:, n0:] = R / np.sqrt(np.einsum("ij,ij->j", R[free], Mf @ R[free]))
    omega = np.sqrt(np.sum((A @ shapes) ** 2, axis=0))
    if modes is not None:
        omega[:n_modes] = modes.omega
    return ModalSolution(model, asm, omega, shapes), tuple(kept), tuple(dropped)


def _integrals(lm: LinkModes) -> None:
    spec, nd = lm.spec, lm.modal.assembly.nodes
    l, mu, Mt = spec.length, spec.mass_per_length, spec.tip_mass
    L = np.diff(nd)
    # Gauss points over every element
    s = (GAUSS_X[None, :] + 1) / 2                         # (1, g) local coordinate
    x = nd[:-1, None] + s * L[:, None]                     # (e, g)
    wq = (GAUSS_W[None, :] / 2) * L[:, None]               # (e, g) weights [m]
    xf, wf = x.ravel(), wq.ravel()
    N0, N1, N2 = (lm._field(xf, k) for k in range(3))   # φ, φ′, φ″ at the points (p, modes)
    tip_w = lm._field(l, 0)[0]
    tip_t = lm._field(l, 1)[0]
    lm.m = mu * l + Mt
    lm.s = mu * l**2 / 2 + Mt * l
    lm.I0 = mu * l**3 / 3 + Mt * l**2
    lm.v = mu * (wf @ N0) + Mt * tip_w
    lm.xv = mu * ((wf * xf) @ N0) + Mt * l * tip_w
    lm.Mphi = mu * (N0.T * wf) @ N0 + Mt * np.outer(tip_w, tip_w)
    lm.K = spec.EI * (N2.T * wf) @ N2
    lm.H_l = (N1.T * wf) @ N1
    m_out = mu * (l - xf) + Mt                # ∫ₓˡ μ: mass outboard of x on the link
    sx_out = mu * (l**2 - xf**2) / 2 + Mt * l  # ∫ₓˡ μ x
    lm.G1 = (N1.T * (wf * m_out)) @ N1
    lm.G2 = (N1.T * (wf * sx_out)) @ N1
    lm.tip_deflection, lm.tip_slope = tip_w, tip_t
