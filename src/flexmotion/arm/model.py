"""Equations of motion of a planar n-link flexible arm in the partitioned form of Kim & Lee,
Eqs. (2.1)–(2.3), built symbolically with CasADi so that the same expressions serve fast
simulation and (with exact derivatives) optimal control.

Coordinates q = (q_r, q_e): joint angles q_r (N) and the links' modal coordinates q_e (M).
Joint i+1 sits on link i's deflected tip and turns with its tip slope; q_r,i+1 is measured
from link i's tip tangent. Link frames: origin p_i at joint i, angle
θ_i = θ_{i−1} + φ′_{i−1}(l)ᵀ e_{i−1} + q_r,i. A point of link i at x is
r = p_i + R(θ_i) (x + u_x(x), w(x)), with w = φᵀe and, when ``foreshortening`` is on,
u_x = −½ eᵀH(x)e (the shortening of the link's projection as it bends; in the kinetic energy
it brings the geometric (centrifugal) stiffening). Kinetic energy to second order in e, ė.

Lagrange's equations give M(q) q̈ + f(q, q̇) = (τ, 0) with
    f = (∂(Mq̇)/∂q) q̇ − ∂T/∂q + ∂V/∂q + (0, B_ee q̇_e),   V = ½ q_eᵀK_ee q_e − Σ m g·r,
which is (2.1)–(2.2) with M_rr, M_re, M_er, M_ee the blocks of M and f_r, f_e the parts of f.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..beam import BeamModelError
from .links import RECOMMENDED_STATIC_SHAPES, LinkModes, LinkSpec, outboard_load, reduce_link

__all__ = ["DEFLECTION_LIMIT", "ArmModel", "ArmOptions"]

# Largest tip deflection of a link, as a fraction of its length, for which the second-order
# model (docs/arm_model.md) is trusted: arm solve warns beyond it, and a static equilibrium
# that cannot be found is blamed on the input when the links would bend further than this.
DEFLECTION_LIMIT = 0.05


@dataclass(frozen=True)
class ArmOptions:
    """``static_shapes``: loads of links.STATIC_LOADS ("tip_force", "tip_moment", "uniform",
    "linear") whose static deflection shapes augment every link's basis (links.py: the kept
    modes alone miss the static sag under gravity); a tuple of names or one comma-separated
    string, stored validated in canonical order. Default: links.RECOMMENDED_STATIC_SHAPES (a tip
    force, a tip moment and a uniform load, chosen by the convergence study of docs/arm_basis.md;
    the configuration's default too); () for the modes alone.

    Parameters
    ----------
    basis : {"loaded", "locked", "cantilever"}
        The link mode basis (links.py).
    foreshortening : bool
        Second-order geometric terms (and the stiffening they bring).
    gravity : (float, float)
        Gravity in the plane of motion [m/s²].
    damping_ratio : float
        Modal damping ratio of every link's clamped modes.
    rayleigh : (float, float) or None
        (α [1/s], β [s]): B_ee = α M_ee(0) + β K_ee instead.
    static_shapes : tuple of str or str
        Loads whose static deflection shapes augment every link's basis.
    """
    basis: str = "loaded"            # link mode basis: "loaded", "locked" or "cantilever"
    foreshortening: bool = True      # second-order geometric terms (and stiffening)
    gravity: tuple[float, float] = (0.0, 0.0)   # m/s² in the plane of motion
    damping_ratio: float = 0.0       # modal damping ratio of every kept mode, or
    rayleigh: tuple[float, float] | None = None  # (α, β): B_ee = α M_ee(0) + β K_ee
    static_shapes: tuple[str, ...] = RECOMMENDED_STATIC_SHAPES   # static shapes added to each link's modes

    def __post_init__(self):
        from .links import static_shape_names
        object.__setattr__(self, "static_shapes", static_shape_names(self.static_shapes))


def _rot(theta):
    c, s = ca.cos(theta), ca.sin(theta)
    return ca.vertcat(ca.horzcat(c, -s), ca.horzcat(s, c))


class ArmModel:
    """The arm's equations of motion as CasADi functions (SX, expanded)."""

    def __init__(self, links: list[LinkSpec], options: ArmOptions | None = None):
        options = ArmOptions() if options is None else options
        if not links:
            raise ValueError("an arm needs at least one link")
        self.links = list(links)
        self.options = options
        self.reduced: list[LinkModes] = [self._reduce(i) for i in range(len(self.links))]
        self.n_joints = len(links)
        self.n_modes = [lm.scale.size for lm in self.reduced]
        self.n_elastic = sum(self.n_modes)
        self.n = self.n_joints + self.n_elastic
        self._build()
        self._check_finite()

    def _check_finite(self) -> None:
        """InputError unless the equations of motion are finite at rest in a bent pose (every
        joint at 0.5 rad, undeflected): products of the links' numbers may overflow where each
        of them is finite."""
        from ..io.errors import InputError
        x = np.zeros(2 * self.n)
        x[:self.n_joints] = 0.5
        with np.errstate(all="ignore"):
            ok = all(np.all(np.isfinite(a)) for a in (self.K_ee, self.B_ee, self.mass_matrix(x[:self.n]).full(),
                                                      self.rhs_jac(x, np.zeros(self.n_joints)).full()))
        if not ok:
            links = "; ".join(f"link {i + 1}: {s.mass:.3g} kg, EI {s.EI:.3g} N*m^2" for i, s in enumerate(self.links))
            raise InputError(f"links: the arm's equations of motion are not finite at rest ({links}): the numbers "
                             "are beyond double precision")

    def _reduce(self, i: int) -> LinkModes:
        """Link i's reduced model; an InputError naming the link (``links.<i+1>``, as the
        configuration counts them) if its numbers leave double precision."""
        from ..io.errors import InputError
        spec, basis = self.links[i], self.options.basis
        bad = InputError(f"links.{i + 1}: the link's modes are not finite (mass per length "
                         f"{spec.mass_per_length:.3g} kg/m, EI {spec.EI:.3g} N*m^2, length {spec.length:.3g} m, "
                         "tip load of the outboard links): the numbers are beyond double precision")
        load = outboard_load(self.links, i, basis)
        if not all(math.isfinite(v) for v in (spec.mass_per_length, spec.EI, *load)):
            raise bad
        try:
            lm = reduce_link(spec, basis, load, self.options.static_shapes)
        except (ArithmeticError, np.linalg.LinAlgError, BeamModelError):
            raise bad from None
        if not all(np.all(np.isfinite(a)) for a in (lm.basis_frequencies_hz, lm.scale, lm.Mphi, lm.K, lm.G1, lm.G2,
                                                    lm.v, lm.xv, [lm.m, lm.s, lm.I0])):
            raise bad
        return lm

    # -- symbolic construction ---------------------------------------------------------------
    def _build(self) -> None:
        N, n = self.n_joints, self.n
        q = ca.SX.sym("q", n)
        qd = ca.SX.sym("qd", n)
        qr, qe = q[:N], q[N:]
        g = ca.DM(self.options.gravity)
        fs = self.options.foreshortening
        T = 0
        V = 0
        p = ca.SX.zeros(2)
        theta = 0
        offset = 0
        K_blocks, frames = [], []
        for i, lm in enumerate(self.reduced):
            nm = self.n_modes[i]
            e = qe[offset:offset + nm]
            ed = qd[N + offset:N + offset + nm]
            offset += nm
            theta = theta + qr[i]
            R = _rot(theta)
            J = ca.DM([[0, -1], [1, 0]])
            pd = ca.jtimes(p, q, qd)
            thd = ca.jtimes(theta, q, qd)
            spec = lm.spec
            # ∫μρ, ∫μ|ρ|², ∫μρ̇ over the link (tip mass included); second order in e
            S = ca.vertcat(lm.s - (0.5 * ca.mtimes([e.T, lm.G1, e]) if fs else 0), ca.dot(lm.v, e))
            I = lm.I0 + ca.mtimes([e.T, lm.Mphi, e]) - (ca.mtimes([e.T, lm.G2, e]) if fs else 0)
            Sd = ca.vertcat(-ca.mtimes([e.T, lm.G1, ed]) if fs else 0, ca.dot(lm.v, ed))
            T += 0.5 * lm.m * ca.dot(pd, pd) + 0.5 * thd**2 * I + 0.5 * ca.mtimes([ed.T, lm.Mphi, ed])
            T += thd * ca.dot(pd, ca.mtimes([R, J, S])) + ca.dot(pd, ca.mtimes(R, Sd)) + thd * ca.dot(lm.xv, ed)
            # hub at the joint, rotating with the link; tip inertia with the tip section
            T += 0.5 * spec.hub_mass * ca.dot(pd, pd) + 0.5 * spec.hub_inertia * thd**2
            T += 0.5 * spec.tip_inertia * (thd + ca.dot(lm.tip_slope, ed)) ** 2
            V += -ca.dot(g, (lm.m + spec.hub_mass) * p + ca.mtimes(R, S))
            V += 0.5 * ca.mtimes([e.T, lm.K, e])
            K_blocks.append(lm.K)
            frames.append((p, theta))
            tip_local = ca.vertcat(spec.length - (0.5 * ca.mtimes([e.T, lm.H_l, e]) if fs else 0),
                                   ca.dot(lm.tip_deflection, e))
            p = p + ca.mtimes(R, tip_local)
            theta = theta + ca.dot(lm.tip_slope, e)
        tip = p
        M = ca.hessian(T, qd)[0]
        Mqd = ca.mtimes(M, qd)
        K_ee = np.zeros((self.n_elastic, self.n_elastic))
        o = 0
        for Kb in K_blocks:
            k = Kb.shape[0]
            K_ee[o:o + k, o:o + k] = Kb
            o += k
        self.K_ee = K_ee
        M0 = ca.Function("M0", [q], [M])(np.zeros(n)).full()
        self.B_ee = self._damping(M0[N:, N:], K_ee)
        # (∂(Mq̇)/∂q) q̇ as one directional derivative: the full Jacobian times q̇ is 7x larger
        f = ca.jtimes(Mqd, q, qd) - ca.gradient(T, q) + ca.gradient(V, q)
        f = f + ca.vertcat(ca.SX.zeros(N), ca.mtimes(ca.DM(self.B_ee), qd[N:]))
        tau = ca.SX.sym("tau", N)
        Q = ca.vertcat(tau, ca.SX.zeros(self.n_elastic))
        qdd = ca.solve(M, Q - f)
        Jtip = ca.jacobian(tip, q)
        gamma = ca.jtimes(ca.mtimes(Jtip, qd), q, qd)
        x = ca.vertcat(q, qd)
        xdot = ca.vertcat(qd, qdd)
        self.q_sym, self.qd_sym, self.tau_sym = q, qd, tau
        self.mass_matrix = ca.Function("mass_matrix", [q], [M])
        self.bias = ca.Function("bias", [q, qd], [f])                      # f_r, f_e of (2.1)-(2.2)
        self.forward = ca.Function("forward", [q, qd, tau], [qdd])
        qdd_s = ca.SX.sym("qdd", n)
        self.inverse = ca.Function("inverse", [q, qd, qdd_s], [(ca.mtimes(M, qdd_s) + f)[:N]])
        self.rhs = ca.Function("rhs", [x, tau], [xdot])
        self.rhs_jac = ca.Function("rhs_jac", [x, tau], [ca.jacobian(xdot, x)])
        self.tip = ca.Function("tip", [q], [tip])                          # φ(q) of (2.3)
        self.tip_jacobian = ca.Function("tip_jacobian", [q], [Jtip[:, :N], Jtip[:, N:]])  # φ_r, φ_e
        self.gamma = ca.Function("gamma", [q, qd], [gamma])                # γ of (2.3)
        self.energy = ca.Function("energy", [q, qd], [T, V])
        poses = [ca.vertcat(pp, th) for pp, th in frames] + [ca.vertcat(tip, theta)]
        self.frames = ca.Function("frames", [q], [ca.horzcat(*poses)])
        self.elastic_force = ca.Function("elastic_force", [q], [ca.gradient(V, q)])

    def _damping(self, M_ee: np.ndarray, K_ee: np.ndarray) -> np.ndarray:
        """B_ee. Modal: every link's own clamped modes (its tip mass and inertia, nothing
        outboard) get the ratio ζ, B_i = M_i Φ_i diag(2ζω) Φ_iᵀ M_i, block by block; so ζ
        is a material property of the link, not of the arm's configuration. Rayleigh:
        α M_ee(0) + β K_ee."""
        opt = self.options
        if opt.rayleigh is not None:
            a, b = opt.rayleigh
            return a * M_ee + b * K_ee
        B = np.zeros_like(K_ee)
        if opt.damping_ratio == 0:
            return B
        o = 0
        for lm in self.reduced:
            k = lm.K.shape[0]
            Mi = lm.Mphi + lm.spec.tip_inertia * np.outer(lm.tip_slope, lm.tip_slope)
            lam, Phi = _eig_pairs(lm.K, Mi)
            D = np.diag(2 * opt.damping_ratio * np.sqrt(np.clip(lam, 0, None)))
            B[o:o + k, o:o + k] = Mi @ Phi @ D @ Phi.T @ Mi
            o += k
        return B

    # -- numeric helpers ------------------------------------------------------------------------
    def split(self, q):
        q = np.asarray(q, float)
        return q[:self.n_joints], q[self.n_joints:]

    def static_equilibrium(self, q_r, tol: float = 1e-12, max_iter: int = 50) -> np.ndarray:
        """q_e with f_e(q_r, q_e, 0, 0) = 0 (Eq. (2.6)) by Newton's method [m]. When it is not
        found, :meth:`equilibrium_failure` says whether the input or the solver is to blame."""
        N = self.n_joints
        qe = np.zeros(self.n_elastic)
        with np.errstate(all="ignore"):         # a diverging Newton is reported below
            for _ in range(max_iter):
                q = np.concatenate([q_r, qe])
                fe = self.elastic_force(q).full().ravel()[N:]
                if np.linalg.norm(fe) <= tol * max(1.0, np.linalg.norm(self.K_ee @ qe)):
                    return qe
                try:
                    qe = qe - np.linalg.solve(self._elastic_tangent(q), fe)
                except np.linalg.LinAlgError:
                    break
                if not np.all(np.isfinite(qe)):
                    break
            residual = np.linalg.norm(fe)
        raise self.equilibrium_failure(q_r, f"residual {residual:.3g} N after Newton's method")

    def _elastic_tangent(self, q) -> np.ndarray:
        """∂f_e/∂q_e at q (zero velocities): the tangent stiffness of Eq. (2.6)."""
        if getattr(self, "_tangent", None) is None:
            qs = self.q_sym
            self._tangent = ca.Function("Kt", [qs], [ca.jacobian(self.elastic_force(qs), qs)])
        N = self.n_joints
        return self._tangent(q).full()[N:, N:]

    def static_deflection_ratios(self, q_r) -> np.ndarray:
        """Each link's tip deflection under gravity over its length, |w_i(l_i)|/l_i, at the
        joint angles ``q_r`` by linear statics: q_e = −K_ee⁻¹ f_e(q_r, 0), the gravity load on
        the straight links; inf where that is not finite."""
        N = self.n_joints
        q = np.concatenate([np.asarray(q_r, float), np.zeros(self.n_elastic)])
        with np.errstate(all="ignore"):
            qe = -np.linalg.solve(self.K_ee, self.elastic_force(q).full().ravel()[N:])
            out, o = [], 0
            for lm in self.reduced:
                k = lm.tip_deflection.size
                out.append(abs(float(lm.tip_deflection @ qe[o:o + k])) / lm.spec.length)
                o += k
        return np.where(np.isfinite(out), out, np.inf)

    def equilibrium_failure(self, q_r, detail: str, otherwise: Exception | None = None) -> Exception:
        """Why no static equilibrium (Eq. (2.6)) was found at the joint angles ``q_r``: an
        InputError naming model.gravity when the links would bend beyond the model's validity
        (:data:`DEFLECTION_LIMIT`, by :meth:`static_deflection_ratios`), otherwise ``otherwise``
        or a SolverError. ``detail``: the solver's last state, for the message."""
        from ..errors import SolverError
        from ..io.errors import InputError
        ratios = self.static_deflection_ratios(q_r)
        i = int(np.argmax(ratios))
        if ratios[i] > DEFLECTION_LIMIT:
            g = [float(v) for v in self.options.gravity]
            bend = "beyond double precision" if math.isinf(ratios[i]) else f"by {ratios[i]:.3g} times its length"
            return InputError(f"model.gravity: {g} m/s^2 would bend link {i + 1} {bend} in static equilibrium "
                              f"(linear statics), beyond the model's validity (about {DEFLECTION_LIMIT:.0%} of "
                              "the length): lower the gravity or stiffen the links")
        return otherwise or SolverError(f"static equilibrium (Eq. 2.6) not found ({detail}) although the links "
                                        f"bend by at most {ratios[i]:.2%} of their length")


def _eig_pairs(K, M):
    import scipy.linalg
    return scipy.linalg.eigh(K, M)
