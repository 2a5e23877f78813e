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

Each φ_k is scaled to a unit largest deflection, so e_k is a deflection in metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..beam import BeamModel, ModalSolution, Section

GAUSS_X, GAUSS_W = np.polynomial.legendre.leggauss(5)   # exact for the degree-8 integrands here
BASES = ("loaded", "locked", "cantilever")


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

    Integrals are over the link's distributed mass μ = ρA plus its tip mass M_t (J_t apart):
    m = ∫μ, s = ∫μ x, I0 = ∫μ x², v_k = ∫μ φ_k, xv_k = ∫μ x φ_k, Mφ = ∫μ φ φᵀ, K = ∫EI φ″φ″ᵀ,
    and for the foreshortening u_x(x) = −½ eᵀH(x)e with H(x) = ∫₀ˣ φ′φ′ᵀ: H_l = H(l),
    G1 = ∫μ H dx, G2 = ∫μ x H dx.
    """

    spec: LinkSpec
    basis: str
    modal: ModalSolution        # the basis model's FE modes (mass-normalised)
    scale: np.ndarray           # per mode: φ_k = scale_k × FE mode k (unit largest deflection)
    basis_frequencies_hz: np.ndarray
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


def reduce_link(spec: LinkSpec, basis: str = "loaded", tip_load: tuple[float, float] = (0.0, 0.0)) -> LinkModes:
    """FE model of the link clamped at its hub, its lowest ``spec.n_modes`` modes under the
    chosen basis loading, and the modal integrals."""
    if basis not in BASES:
        raise ValueError(f"basis must be one of {', '.join(BASES)}, got {basis!r}")
    l, mu = spec.length, spec.mass_per_length
    section = Section(EI=spec.EI, mass_per_length=mu)
    model = BeamModel(l, section, spec.n_elements).clamp(0.0)
    if basis != "cantilever" and (tip_load[0] or tip_load[1]):
        model.point_mass(l, tip_load[0], tip_load[1])
    n_dof_free = 2 * spec.n_elements
    if spec.n_modes > n_dof_free:
        raise ValueError(f"{spec.n_modes} modes asked of a link FE model with {n_dof_free} DOFs")
    sol = model.modes(spec.n_modes)
    w_nodes = sol.shapes[sol.assembly.node_dofs[:, 0]]
    scale = 1.0 / (np.abs(w_nodes).max(axis=0) * np.sign(w_nodes[-1] + (w_nodes[-1] == 0)))
    out = LinkModes(spec, basis, sol, scale, sol.frequencies_hz)
    _integrals(out)
    return out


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
