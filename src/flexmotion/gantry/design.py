"""The design procedure of Park et al. (2003), Fig. 10: the admissible window of the joint
stiffness ratio β from the requirements.

Lower bounds come from the bandwidth (Sec. 3) and from the head position error at the normal
synchronous error and the maximum acceleration (Sec. 4, Eq. (5)); the upper bound from the
joint torque at the abnormal mismatch (Eqs. (11)–(12) with (16)). Each bound is found for the
worst head position over the travel, both with the closed forms (:class:`ClosedFormMethod`) and
with the finite-element model (:class:`FEMethod`), which share one interface so that they run
side by side on the same gantry.

An optional settling-time requirement (issue 5) gives a fourth bound, ``settling_min``, from
the simulated move (:mod:`flexmotion.gantry.dynamics`): :func:`settling_bound` finds it once
and :func:`design_window` adds it to every method's bounds (``extra_bounds``), since the
simulation does not depend on the closed-form or FE route of the other three.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.optimize import brentq, minimize_scalar

from ..beam import BeamModel
from ..beam.dynamic_stiffness import exact_frequencies
from ..errors import SolverError
from . import closed_form as cf
from . import fe
from .system import Gantry

__all__ = ["REFINE_XATOL", "Bound", "ClosedFormMethod", "Conflict", "DesignMethod", "DesignWindow", "ExactRatioMethod",
           "FEMethod", "Remedy", "Requirements", "SolverError", "beta_bounds", "clamped_with_head", "criterion_bound",
           "design_window", "settling_bound", "worst_over_travel"]


@dataclass(frozen=True)
class Requirements:
    """Design requirements (SI): bandwidth [Hz]; head-error limit [m] at the normal synchronous
    error [m] and the maximum acceleration [m/s²]; joint torque limit [N·m] at the abnormal
    mismatch [m]."""

    bandwidth_hz: float
    head_error_limit: float
    sync_error_normal: float
    acceleration: float
    mismatch_abnormal: float
    torque_limit: float
    settling_time_limit: float | None = None   # s, optional (the simulated move must settle)
    settling_band: float = 5e-6                # m, the ±band of the head error for settling


REFINE_XATOL = 1e-10   # absolute tolerance in ξ of the refinement, times (1 + bracket width)


def worst_over_travel(fun, gantry: Gantry, maximize: bool, n_grid: int, vectorized: bool) -> tuple[float, float]:
    """The worst value of a criterion over the head's travel.

    A grid of ``n_grid`` head positions, then a bounded refinement (Brent, ξ to
    ``REFINE_XATOL`` (1 + hi − lo)) between the best grid point's neighbours lo and hi.

    Parameters
    ----------
    fun : callable
        ξ → value; takes an array of ξ when ``vectorized``, one float otherwise.
    gantry : Gantry
        Gives the travel (fractions of the length).
    maximize : bool
        The maximum (head error, torque) or the minimum (a frequency).

    Returns
    -------
    (value, xi) : tuple of float
        The worst value and the head position ξ = f/l [-] where it is reached.
    """
    grid = gantry.travel_grid(n_grid)
    vals = np.asarray(fun(grid) if vectorized else [fun(x) for x in grid], dtype=float)
    sign = -1.0 if maximize else 1.0
    k = int(np.argmin(sign * vals))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, grid.size - 1)]
    scalar = (lambda x: sign * float(np.asarray(fun(np.array([x])))[0])) if vectorized else (lambda x: sign * fun(x))
    res = minimize_scalar(scalar, bounds=(lo, hi), method="bounded",
                          options={"xatol": REFINE_XATOL * (hi - lo + 1)})
    if res.fun < sign * vals[k]:
        return sign * float(res.fun), float(res.x)
    return float(vals[k]), float(grid[k])


def clamped_with_head(g: Gantry, xi: float) -> BeamModel:
    """The basic system of Sec. 6: the beam with clamped ends and the head at ξ (for the exact
    solver: no mesh needed)."""
    model = BeamModel(g.length, g.beam.section, 1).clamp(0.0).clamp(g.length)
    if 0.0 < xi < 1.0 and g.head_mass:
        model.point_mass(xi * g.length, g.head_mass)
    return model


@runtime_checkable
class DesignMethod(Protocol):
    """What the design procedure asks of a method (Fig. 10): each criterion at a stiffness
    ratio β, worst over the head's travel. :class:`ClosedFormMethod`, :class:`ExactRatioMethod`,
    :class:`FEMethod` and ``flexmotion.gantry.study.PrintedEq2Method`` satisfy it, so the
    methods run side by side on the same gantry.

    Attributes
    ----------
    name : str
        The method's key in a study's windows ("closed_form", "fe", ...).
    gantry : Gantry
    bound_grid : int
        β samples of each bound search before the crossings are refined.
    """

    name: str
    gantry: Gantry
    bound_grid: int

    def fundamental_hz(self, beta: float) -> float:
        """The fundamental frequency [Hz], head at its worst position (Sec. 3, Eq. (1))."""
        ...

    def head_error(self, beta: float, req: Requirements) -> float:
        """The worst head position error [m] (Sec. 4, Eq. (5))."""
        ...

    def joint_torque(self, beta: float, req: Requirements) -> float:
        """The worst joint torque [N m] at the abnormal mismatch (Eqs. (11)-(12) with (16))."""
        ...


class ClosedFormMethod:
    """The paper's closed forms (corrected, docs/errata.md). Bandwidth by Eq. (1), Harris's
    ratio applied to f₀ = the clamped–clamped fundamental with the head at its worst position
    (computed exactly, :func:`flexmotion.beam.dynamic_stiffness.exact_frequencies`)."""

    name = "closed_form"
    ratio = staticmethod(cf.harris_frequency_ratio)
    bound_grid = 33   # β samples per bound search before Brent's method refines each crossing

    def __init__(self, gantry: Gantry, n_grid: int = 2001):
        self.gantry = gantry
        self.n_grid = n_grid
        self._f0 = None

    @property
    def clamped_fundamental_hz(self) -> float:
        """f₀ [Hz]: clamped ends, head at the worst position of the travel."""
        if self._f0 is None:
            g = self.gantry

            def f1(xi):
                return float(exact_frequencies(clamped_with_head(g, xi), 1)[0])

            self._f0 = worst_over_travel(f1, g, maximize=False, n_grid=21, vectorized=False)[0]
        return self._f0

    def fundamental_hz(self, beta: float) -> float:
        return float(self.clamped_fundamental_hz * self.ratio(beta, 1))

    def head_error(self, beta: float, req: Requirements) -> float:
        g = self.gantry
        w_a, P_a = g.inertia_loads(req.acceleration)
        fun = lambda xi: cf.worst_head_error(xi, beta, req.sync_error_normal, w_a, P_a, g.length, g.EI)
        return worst_over_travel(fun, g, True, self.n_grid, True)[0]

    def joint_torque(self, beta: float, req: Requirements) -> float:
        g = self.gantry
        w_a, P_a = g.inertia_loads(req.acceleration)
        fun = lambda xi: cf.joint_torque(xi, beta, w_a, P_a, req.mismatch_abnormal, g.EI, g.length)
        return worst_over_travel(fun, g, True, self.n_grid, True)[0]


class ExactRatioMethod(ClosedFormMethod):
    """As :class:`ClosedFormMethod` but with the exact frequency ratio of the bare spring-beam
    in place of Harris's empirical Eq. (1). Shown beside it in the report."""

    name = "exact_ratio"
    ratio = staticmethod(cf.exact_frequency_ratio)


class FEMethod:
    """The finite-element model: modes with the head mass at each position, static solutions
    with the inertia loads and the tracking errors as support displacements."""

    name = "fe"
    bound_grid = 17   # β samples per bound search (each costs FE solves over the travel)

    def __init__(self, gantry: Gantry, n_grid: int = 41, modal_elements: int = fe.MODAL_ELEMENTS,
                 n_grid_modal: int = 21):
        self.gantry = gantry
        self.n_grid = n_grid
        self.n_grid_modal = n_grid_modal   # the fundamental is smooth in ξ: a coarser grid
        self.modal_elements = modal_elements

    def fundamental_hz(self, beta: float) -> float:
        g = self.gantry
        fun = lambda xi: float(fe.frequencies(g.beam, beta, g.head_mass, xi, 1, self.modal_elements)[0])
        return worst_over_travel(fun, g, False, self.n_grid_modal, False)[0]

    def head_error(self, beta: float, req: Requirements) -> float:
        g = self.gantry
        w_a, P_a = g.inertia_loads(req.acceleration)
        fun = lambda xi: fe.worst_head_error(g.beam, beta, xi, req.sync_error_normal, w_a, P_a)
        return worst_over_travel(fun, g, True, self.n_grid, False)[0]

    def joint_torque(self, beta: float, req: Requirements) -> float:
        g = self.gantry
        w_a, P_a = g.inertia_loads(req.acceleration)
        dm = req.mismatch_abnormal

        def fun(xi):
            return max(max(abs(m) for m in fe.joint_moments(g.beam, beta, xi, w_a, P_a, 0.0, s))
                       for s in (dm, -dm))

        return worst_over_travel(fun, g, True, self.n_grid, False)[0]


# --- bounds --------------------------------------------------------------------------------

def _t_to_beta(t: float) -> float:
    return math.inf if t >= 1.0 else t / (1.0 - t)


Interval = tuple[float, float]


@dataclass
class Bound:
    """What one requirement allows of β. ``intervals`` is the set of β that meets it (a list
    of [lo, hi], hi possibly inf). ``value`` is the bound the procedure of Fig. 10 uses: for a
    'lower' requirement the smallest admissible β (0 if every small β works), for an 'upper'
    one the largest β of the lowest interval (inf if unbounded); None when no β meets it."""

    name: str
    kind: str
    requirement: str
    intervals: list[Interval]
    at_beta_0: float
    at_beta_inf: float
    unit: str
    residual: float = 0.0   # largest |criterion(β) − limit| at the interval ends found

    @property
    def value(self) -> float | None:
        if not self.intervals:
            return None
        return self.intervals[0][0] if self.kind == "lower" else self.intervals[0][1]

    @property
    def attainable(self) -> bool:
        return bool(self.intervals)

    @property
    def monotone(self) -> bool:
        """One interval reaching β = 0 (upper) or β = ∞ (lower), as the paper assumes."""
        if len(self.intervals) != 1:
            return not self.intervals
        lo, hi = self.intervals[0]
        return math.isinf(hi) if self.kind == "lower" else lo == 0.0

    @property
    def status(self) -> str:
        v = self.value
        return "unattainable" if v is None else "unbounded" if math.isinf(v) else "bound"

    def to_dict(self) -> dict:
        v = self.value
        fin = lambda x: None if x is None or math.isinf(x) else x
        return {"value": fin(v), "status": self.status, "unbounded": v is not None and math.isinf(v),
                "attainable": self.attainable, "kind": self.kind,
                "requirement": self.requirement, "unit": self.unit,
                "admissible_intervals": [[lo, fin(hi)] for lo, hi in self.intervals],
                "monotone": self.monotone,
                "at_beta_0": self.at_beta_0, "at_beta_inf": self.at_beta_inf,
                "residual": self.residual}


def criterion_bound(name, kind, requirement, unit, fun, limit, n_grid: int = 33, xtol: float = 1e-12,
                    above: bool | None = None, bisect: bool = False) -> Bound:
    """The bound one requirement puts on β: the set of β meeting fun(β) >= limit (``above``;
    default for the bandwidth) or fun(β) <= limit (head error, torque), from a grid in t = β/(1+β) ∈ [0, 1] refined by
    Brent's method at every crossing, so a criterion not monotone in β is still handled.
    Brent's method stops at the relative precision of t (4 eps): an absolute tolerance would
    round a crossing at a tiny β (t ≈ β, a stiff short beam's torque bound) to β = 0.

    ``bisect``: for a criterion that may jump (a settling time: the last exit from the band
    moves from one peak to another), refine each crossing by bisection on "meets the
    requirement" to ``xtol`` in t instead (``xtol`` is used by the bisection only); the
    residual is then the jump across the crossing when there is one, and is reported, not
    treated as a failure. fun may return inf."""
    above = name.startswith("bandwidth") if above is None else above
    cache: dict[float, float] = {}

    def g(t):
        if t not in cache:
            cache[t] = fun(_t_to_beta(t)) - limit
        return cache[t]

    def meets(t):
        v = g(t)
        return v >= 0 if above else v <= 0

    ts = np.linspace(0.0, 1.0, n_grid)
    gs = np.array([g(t) for t in ts])
    ok = gs >= 0 if above else gs <= 0
    crossings, worst = [], 0.0
    for k in np.nonzero(ok[1:] != ok[:-1])[0]:
        if bisect:
            lo, hi = ts[k], ts[k + 1]        # meets(lo) != meets(hi)
            ok_lo = bool(ok[k])
            while hi - lo > xtol:
                mid = 0.5 * (lo + hi)
                if meets(mid) == ok_lo:
                    lo = mid
                else:
                    hi = mid
            t = lo if ok_lo else hi          # the admissible side
            res = abs(g(t))
            crossings.append(t)
            worst = max(worst, res if math.isfinite(res) else 0.0)
            continue
        t, info = brentq(g, ts[k], ts[k + 1], xtol=np.finfo(float).tiny, rtol=4 * np.finfo(float).eps,
                         full_output=True, disp=False)
        res = abs(g(t))
        if not info.converged or res > 1e-6 * abs(limit):
            raise SolverError(f"{name}: root search {info.flag} after {info.iterations} iterations, "
                              f"residual {res:.3g} {unit}", status=info.flag, residual=res)
        crossings.append(t)
        worst = max(worst, res)
    edges = ([0.0] if ok[0] else []) + crossings + ([1.0] if ok[-1] else [])
    intervals = [(_t_to_beta(a), _t_to_beta(b)) for a, b in zip(edges[0::2], edges[1::2])]
    return Bound(name, kind, requirement, intervals, gs[0] + limit, gs[-1] + limit, unit, worst)


def _intersect(a: list[Interval], b: list[Interval]) -> list[Interval]:
    out = []
    for lo1, hi1 in a:
        for lo2, hi2 in b:
            lo, hi = max(lo1, lo2), min(hi1, hi2)
            if lo <= hi:
                out.append((lo, hi))
    return sorted(out)


def settling_bound(settling_time, req: Requirements, n_grid: int = 17, xtol: float = 1e-5) -> Bound:
    """The settling-time bound: the β for which the simulated move settles into ±settling_band
    within settling_time_limit. ``settling_time(β)`` [s] returns inf when the move does not
    settle. Found on a grid of ``n_grid`` points in t = β/(1+β) and refined by bisection to
    ``xtol`` in t (a settling time can jump with β, see :func:`criterion_bound`).

    The settling-time requirement is the project's fourth bound on β beside the three of the
    paper's Fig. 10 (Park et al. 2003; docs/gantry_dynamics.md); it implements no equation of
    the paper.

    Parameters
    ----------
    settling_time : callable
        β [-] → settling time [s] of the simulated move into ±``req.settling_band`` after the
        command ends, inf when it does not settle; called at β = 0 and β = inf too (joints
        pinned and clamped).
    req : Requirements
        Gives ``settling_time_limit`` [s] (must be set) and ``settling_band`` [m].
    n_grid : int
        Number of grid points in t = β/(1+β) ∈ [0, 1] [-] (default 17).
    xtol : float
        Bisection tolerance in t = β/(1+β) [-] (default 1e-5).

    Returns
    -------
    Bound
        The lower bound "settling_min" (unit "s"): the admissible intervals of β [-], the
        settling times at β = 0 and β = inf [s], and the jump across a crossing as residual [s].

    Raises
    ------
    ValueError
        ``req`` has no ``settling_time_limit``.
    """
    if req.settling_time_limit is None:
        raise ValueError("the requirements have no settling_time_limit")
    return criterion_bound("settling_min", "lower",
                           f"settling into +-{req.settling_band * 1e6:g} um within "
                           f"{req.settling_time_limit * 1e3:g} ms after the move (simulated)", "s",
                           settling_time, req.settling_time_limit,
                           n_grid=n_grid, xtol=xtol, above=False, bisect=True)


def beta_bounds(method: DesignMethod, req: Requirements) -> dict[str, Bound]:
    """The three bounds of Fig. 10 with one method."""
    n = method.bound_grid
    return {
        "bandwidth_min": criterion_bound("bandwidth_min", "lower",
                                         f"fundamental frequency >= {req.bandwidth_hz:g} Hz", "Hz",
                                         method.fundamental_hz, req.bandwidth_hz, n_grid=n),
        "head_error_min": criterion_bound("head_error_min", "lower",
                                          f"head error <= {req.head_error_limit * 1e6:g} um at "
                                          f"{req.sync_error_normal * 1e6:g} um synchronous error and "
                                          f"{req.acceleration:g} m/s^2", "m",
                                          lambda b: method.head_error(b, req), req.head_error_limit, n_grid=n),
        "torque_max": criterion_bound("torque_max", "upper",
                                      f"joint torque <= {req.torque_limit:g} N*m at "
                                      f"{req.mismatch_abnormal * 1e6:g} um abnormal mismatch", "N*m",
                                      lambda b: method.joint_torque(b, req), req.torque_limit, n_grid=n),
    }


@dataclass(frozen=True)
class Conflict:
    """Why a window is empty. ``kind`` is 'unattainable' (no β meets ``bound``), 'crossing'
    (the lower bound ``bound`` needs β >= ``lower`` where ``other``, the torque bound, allows
    only β <= ``upper``) or 'no_overlap' (every bound is attainable, their admissible sets do
    not meet). The numbers behind each are in the window's bounds."""

    kind: str
    bound: str | None = None
    other: str | None = None
    lower: float | None = None
    upper: float | None = None


@dataclass(frozen=True)
class Remedy:
    """What would admit the β a conflicting lower bound needs (``beta``), with the torque bound
    at ``upper_beta``: the torque limit it needs [N m]; the abnormal mismatch [m] that would
    keep the torque within the limit at ``beta`` (None when the inertial part alone exceeds the
    limit; Eq. (16) is linear in the mismatch); and the bound's own criterion at ``upper_beta``
    (``accept``, in the bound's unit: Hz, m or s, inf for a move that does not settle; None
    when it is not known)."""

    bound: str
    beta: float
    upper_beta: float
    torque_needed: float
    max_mismatch: float | None
    accept: float | None


@dataclass
class DesignWindow:
    """The feasible β window of one method, which requirement sets each end, and, when empty,
    the conflicts (:class:`Conflict`) and the numbers of what would open the window
    (:class:`Remedy`). ``feasible`` is the lowest admissible interval; ``intervals`` all of
    them (more than one only for non-monotone criteria). The text for a reader is written by
    :mod:`flexmotion.io.gantry_output`."""

    method: str
    bounds: dict[str, Bound]
    feasible: tuple[float, float] | None
    lower_set_by: str | None
    upper_set_by: str | None
    conflicts: list[Conflict] = field(default_factory=list)
    remedies: list[Remedy] = field(default_factory=list)
    intervals: list[Interval] = field(default_factory=list)

    @property
    def non_monotone(self) -> list[str]:
        """The bounds whose admissible set is not the one interval the paper assumes."""
        return [name for name, b in self.bounds.items() if not b.monotone]


def _set_by(bounds: dict[str, Bound], value: float, end: int) -> str | None:
    """The requirement with an admissible interval that starts (end = 0) or ends (end = 1) at
    ``value``; None for the open ends β = 0 and β = ∞."""
    if (end == 0 and value == 0.0) or (end == 1 and math.isinf(value)):
        return None
    return next((name for name, b in bounds.items() if any(iv[end] == value for iv in b.intervals)), None)


def design_window(method: DesignMethod, req: Requirements, extra_bounds: dict[str, Bound] | None = None,
                  settling_time=None) -> DesignWindow:
    """Fig. 10 with one method: the admissible β of each requirement and their intersection.

    Parameters
    ----------
    method : DesignMethod
        The closed forms, the FE model, ...
    req : Requirements
    extra_bounds : dict of Bound, optional
        Bounds found outside the method, such as :func:`settling_bound`.
    settling_time : callable, optional
        β → settling time [s] of the simulated move, for the remedy of a settling bound that
        conflicts.

    Returns
    -------
    DesignWindow
        The window, or the conflicts and the numbers of what would widen it.
    """
    bounds = beta_bounds(method, req)
    bounds.update(extra_bounds or {})
    common = [(0.0, math.inf)]
    for b in bounds.values():
        common = _intersect(common, b.intervals)
    if common:
        lo, hi = common[0]
        return DesignWindow(method.name, bounds, (lo, hi), _set_by(bounds, lo, 0), _set_by(bounds, hi, 1),
                            intervals=common)
    conflicts = [Conflict("unattainable", b.name) for b in bounds.values() if not b.attainable]
    if conflicts:
        return DesignWindow(method.name, bounds, None, None, None, conflicts)
    lowers = {k: b for k, b in bounds.items() if b.kind == "lower"}
    hi = bounds["torque_max"].value
    g = method.gantry
    remedies = []
    for name, b in lowers.items():
        if b.value > hi:
            conflicts.append(Conflict("crossing", name, "torque_max", b.value, hi))
            torque_needed = method.joint_torque(b.value, req)
            # mismatch that would leave torque_limit at beta = b.value (Eq. (16) is linear in it)
            inertial = method.joint_torque(b.value, dataclasses.replace(req, mismatch_abnormal=0.0))
            per_metre = abs(float(cf.mismatch_moment(b.value, 1.0, g.EI, g.length)))
            max_mismatch = (req.torque_limit - inertial) / per_metre if inertial < req.torque_limit else None
            if name == "bandwidth_min":
                accept = method.fundamental_hz(hi)
            elif name == "settling_min":
                accept = None if settling_time is None else settling_time(hi)
            else:
                accept = method.head_error(hi, req)
            remedies.append(Remedy(name, b.value, hi, torque_needed, max_mismatch, accept))
    if not conflicts:
        conflicts.append(Conflict("no_overlap"))
    lo_name = max(lowers, key=lambda k: lowers[k].value)
    return DesignWindow(method.name, bounds, None, lo_name, "torque_max", conflicts, remedies)
