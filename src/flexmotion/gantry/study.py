"""A whole gantry design run: the Fig. 10 procedure with every method side by side, and the
design evaluated at the chosen β. Pure computation; writing files is in :mod:`flexmotion.io`."""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from ..beam.dynamic_stiffness import exact_frequencies
from ..blas import single_threaded_blas
from . import closed_form as cf
from . import fe
from .carriage import SelfLockingWarning, driving_force_difference, self_locking_denominators, solve_driving_force
from .design import (
    Bound,
    ClosedFormMethod,
    DesignMethod,
    DesignWindow,
    ExactRatioMethod,
    FEMethod,
    Requirements,
    SolverError,
    clamped_with_head,
    criterion_bound,
    design_window,
    settling_bound,
    worst_over_travel,
)
from .system import Gantry

__all__ = ["METHODS", "DesignPoint", "DesignStudy", "PrintedEq2Method", "choose_beta", "evaluate",
           "midspan_head_error_bound", "rotation_per_mismatch_max", "run_design"]


class PrintedEq2Method(ClosedFormMethod):
    """Closed forms with Eq. (2) as printed (erratum E3): only to show what the paper's
    misprint would make of the head-error bound."""

    name = "printed_eq2"

    def head_error(self, beta: float, req: Requirements) -> float:
        g = self.gantry
        w_a, P_a = g.inertia_loads(req.acceleration)

        def fun(xi):
            d1, d2 = cf.influence_functions(xi, beta)
            dm = np.abs(cf.inertial_deflection_printed(xi, beta, w_a, P_a, g.length, g.EI))
            return dm + req.sync_error_normal * np.maximum(d1, d2)

        return worst_over_travel(fun, g, True, self.n_grid, True)[0]


# the design methods of a study, by name: classes whose instances are DesignMethods
METHODS: dict[str, type[DesignMethod]] = {m.name: m for m in (ClosedFormMethod, ExactRatioMethod, FEMethod,
                                                              PrintedEq2Method)}


@dataclass
class DesignPoint:
    """The gantry evaluated at one β (worst head position over the travel for each quantity)."""

    beta: float
    joint_stiffness: float                 # N·m/rad
    frequencies_fe_hz: list[float]         # with the head at the travel's worst position
    frequencies_bare_exact_hz: list[float]
    frequencies_harris_hz: list[float]     # Eq. (1) × f₀ (with head) for each mode
    head_error_cf: float                   # m
    head_error_fe: float
    joint_torque_cf: float                 # N·m
    joint_torque_fe: float
    rotation_per_mismatch_max: float       # rad/m: worst |θ|/|δ_y| over the travel (Fig. 6)
    driving: dict | None = None
    settling: dict | None = None           # the simulated move at β (only with a settling requirement)


@dataclass
class DesignStudy:
    """The Fig. 10 design procedure with every method side by side (``windows``: method name ->
    :class:`~flexmotion.gantry.design.DesignWindow`), the clamped fundamentals [Hz] and the
    design evaluated at one β (``point``). ``title``, ``inputs`` (the validated input file as a
    plain mapping), ``reference`` (the paper's published bounds) and ``source`` (the input
    file) say what :meth:`save` writes: what ``flexmotion gantry design`` writes."""

    gantry: Gantry
    requirements: Requirements
    windows: dict[str, DesignWindow]
    clamped_fundamental_hz: float
    bare_clamped_fundamental_hz: float
    point: DesignPoint
    midspan_head_error_min: float | None = None   # head-error bound with the head held at mid-travel
    timings_s: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    settling_bound: Bound | None = None            # the settling-time bound (simulated), if required
    settling_samples: dict[float, float] = field(default_factory=dict)   # β → settling time [s] simulated
    title: str = "gantry"
    inputs: dict = field(default_factory=dict)
    reference: dict | None = None
    source: str | None = None

    @property
    def feasible_beta(self) -> tuple[float, float] | None:
        """The admissible window of β by the FE model ([lo, hi], hi possibly inf), None if empty."""
        return self.windows["fe"].feasible

    @property
    def feasible_beta_closed_form(self) -> tuple[float, float] | None:
        """The admissible window of β by the corrected closed forms, None if empty."""
        return self.windows["closed_form"].feasible

    def summary(self) -> dict:
        """The headline numbers as plain JSON types (inf as None): each method's window and
        bounds on β, which requirement sets each end, and the design point."""
        fin = lambda v: None if v is None or (isinstance(v, float) and math.isinf(v)) else v
        p = self.point
        return {
            "feasible_beta": {name: None if w.feasible is None else [fin(w.feasible[0]), fin(w.feasible[1])]
                              for name, w in self.windows.items()},
            "beta_bounds": {name: {k: fin(b.value) for k, b in w.bounds.items()} for name, w in self.windows.items()},
            "lower_bound_set_by": {name: w.lower_set_by for name, w in self.windows.items()},
            "upper_bound_set_by": {name: w.upper_set_by for name, w in self.windows.items()},
            "clamped_fundamental_with_head_hz": self.clamped_fundamental_hz,
            "design_beta": fin(p.beta),
            "joint_stiffness_Nm_rad": fin(p.joint_stiffness),
            "fundamental_fe_hz": p.frequencies_fe_hz[0],
            "head_error_fe_m": p.head_error_fe, "head_error_cf_m": p.head_error_cf,
            "joint_torque_fe_Nm": p.joint_torque_fe, "joint_torque_cf_Nm": p.joint_torque_cf,
            "settling": p.settling,
            "warnings": list(self.warnings),
        }

    def to_frame(self):
        """The bounds on β as a :class:`pandas.DataFrame`, one row per method and bound:
        ``method``, ``bound``, ``kind`` (lower/upper), ``beta`` (the bound; NaN when no β meets
        it, inf when unbounded), ``status``, ``criterion_at_beta_0``, ``criterion_at_beta_inf``
        (in ``unit``), ``unit`` and ``requirement``."""
        import pandas as pd
        rows = [{"method": name, "bound": k, "kind": b.kind, "beta": math.nan if b.value is None else b.value,
                 "status": b.status, "criterion_at_beta_0": b.at_beta_0, "criterion_at_beta_inf": b.at_beta_inf,
                 "unit": b.unit, "requirement": b.requirement}
                for name, w in self.windows.items() for k, b in w.bounds.items()]
        return pd.DataFrame(rows)

    def plot(self) -> dict:
        """The figures of the design run (Figs. 4, 5, 6, 8, 9, 11, the bounds), drawn: name ->
        Figure (names of :data:`flexmotion.plots.gantry.DESIGN_FIGURES`)."""
        from ..plots.gantry import design_figures
        return design_figures(self)

    def save(self, folder, run=None, progress=None) -> list:
        """Write what ``flexmotion gantry design`` writes into ``folder``: design.json,
        report.md, the figures and run.json, all or none (the folder keeps its previous results
        if anything fails). ``run``: the run's record (a
        :class:`~flexmotion.io.provenance.RunRecord`; default: one for this Python call);
        ``progress(message)`` is told of each figure. Returns the paths written."""
        from ..io.gantry_output import library_run
        from ..io.gantry_report import write_design_outputs
        run = library_run("DesignStudy.save", self.source) if run is None else run
        return write_design_outputs(self, folder, progress, run)


def _driving_summary(g: Gantry, beta: float, req: Requirements, n: int = 41) -> tuple[dict, list[str]]:
    """Driving forces of both axes over the travel at β under the maximum acceleration, with
    the normal synchronous error either way round (the worse taken), Eqs. (18)–(24)."""
    car = g.carriage
    notes = []
    xi = g.travel_grid(n)
    F1, F2, cases, locked = [], [], set(), False
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", SelfLockingWarning)
        for x in xi:
            worst = None
            for sign in (1.0, -1.0):
                l1, l2 = g.axis_loads(float(x), beta, req.acceleration, sign * req.sync_error_normal)
                r1, r2 = solve_driving_force(l1, car), solve_driving_force(l2, car)
                cases.update((r1.case, r2.case))
                locked |= r1.self_locking or r2.self_locking
                if worst is None or max(r1.F_By, r2.F_By) > max(worst):
                    worst = (r1.F_By, r2.F_By)
            F1.append(worst[0])
            F2.append(worst[1])
    if caught:
        notes.append(str(caught[0].message))
    den_i, den_ii = self_locking_denominators(car)
    F1, F2 = np.array(F1), np.array(F2)
    if den_i > 0:
        alpha = req.acceleration / g.gravity
        dF24 = float(np.max(np.abs(driving_force_difference(xi, beta, alpha, car, g.length, g.weights()[1]))))
    else:
        dF24 = math.inf   # Eq. (24) has no meaning past self-locking
    for name, den in (("d - 2 e mu (case i)", den_i), ("d - 2 (e - s) mu (case ii)", den_ii)):
        if den <= 0:
            notes.append(f"self-locking: {name} = {den:.4g} m <= 0 (Eq. 23)")
        elif den < 0.2 * car.d:
            notes.append(f"close to self-locking: {name} = {den:.4g} m is under 20 % of d (Eq. 23)")
    both = np.isfinite(F1) & np.isfinite(F2)
    return {
        "xi": xi.tolist(),
        "F_By_axis1_N": F1.tolist(), "F_By_axis2_N": F2.tolist(),
        "max_F_By_N": float(np.max(np.maximum(F1, F2))),
        "max_difference_N": float(np.max(np.abs(F1[both] - F2[both]))) if both.any() else math.inf,
        "max_difference_eq24_N": dF24,
        "cases": sorted(cases), "self_locking": bool(locked),
        "denominators_m": {"case_i": den_i, "case_ii": den_ii},
    }, notes


def choose_beta(windows: dict[str, DesignWindow], requested: float | None) -> float:
    """The β to evaluate: the requested one, else the geometric middle of the FE window, else of
    the closed-form window, else the largest lower bound."""
    if requested is not None:
        return requested
    for name in ("fe", "closed_form"):
        w = windows.get(name)
        if w is not None and w.feasible:
            lo, hi = w.feasible
            if math.isinf(hi):
                return max(2 * lo, 1.0)
            return math.sqrt(lo * hi) if lo > 0 else hi / 2
    lows = [b.value for name in ("fe", "closed_form") if name in windows
            for b in windows[name].bounds.values() if b.kind == "lower" and b.value is not None]
    return max(lows) if lows else 1.0


def evaluate(g: Gantry, beta: float, req: Requirements, n_modes: int = 3,
             fe_elements: int = fe.MODAL_ELEMENTS) -> tuple[DesignPoint, list[str]]:
    cfm, fem = ClosedFormMethod(g), FEMethod(g, modal_elements=fe_elements)
    worst_xi = worst_over_travel(
        lambda x: float(fe.frequencies(g.beam, beta, g.head_mass, x, 1, fe_elements)[0]),
        g, False, 21, False)[1]
    f_fe = fe.frequencies(g.beam, beta, g.head_mass, worst_xi, n_modes, fe_elements)
    bare = [float(cf.natural_frequency(beta, g.EI, g.beam.mass_per_length, g.length, n))
            for n in range(1, n_modes + 1)]
    # Eq. (1) per mode: f_n = f_0,n × ratio, with f_0,n the clamped mode n with the head
    f0n = exact_frequencies(clamped_with_head(g, worst_xi), n_modes)
    harris = [float(f0n[n - 1] * cf.harris_frequency_ratio(beta, n)) for n in range(1, n_modes + 1)]
    rot = rotation_per_mismatch_max(g, beta)
    notes = []
    driving = None
    if g.carriage is not None:
        driving, notes = _driving_summary(g, beta, req)
    point = DesignPoint(beta, float(cf.joint_stiffness(beta, g.EI, g.length)), f_fe.tolist(), bare,
                        harris, cfm.head_error(beta, req), fem.head_error(beta, req),
                        cfm.joint_torque(beta, req), fem.joint_torque(beta, req), rot, driving)
    return point, notes


def rotation_per_mismatch_max(g: Gantry, beta: float) -> float:
    """Worst |θ|/|δ_y| over the travel [rad/m]: the beam's rotation at the head per metre of
    mismatch between the ends (Fig. 6), refined as every worst-over-travel quantity is
    (:func:`flexmotion.gantry.design.worst_over_travel`): (1 + 1.5β)/((1 + β) l) when the
    travel holds midspan."""
    fun = lambda xi: np.abs(cf.rotational_error(xi, beta, 0.0, 1.0, g.length))   # noqa: E731
    return worst_over_travel(fun, g, True, 201, True)[0]


@single_threaded_blas
def run_design(g: Gantry, req: Requirements, design_beta: float | None = None, n_modes: int = 3,
               fe_elements: int = fe.MODAL_ELEMENTS, progress=None, settling_time=None) -> DesignStudy:
    """The design procedure of Park et al. (2003), Fig. 10, with every method of
    :data:`METHODS`, then the design evaluated at the chosen β.

    Parameters
    ----------
    g : Gantry
    req : Requirements
        Bandwidth [Hz], head-error limit [m] at the synchronous error [m] and acceleration
        [m/s^2], torque limit [N m] at the abnormal mismatch [m], optional settling time [s].
    design_beta : float, optional
        β to evaluate in detail (default: the geometric middle of the FE window).
    n_modes : int
        Modes reported at the design point.
    fe_elements : int
        Elements of the FE beam.
    progress : callable, optional
        ``progress(message)`` at each step.
    settling_time : callable, optional
        With a settling-time requirement: β → settling time [s] of the simulated move (inf when
        it does not settle; :class:`flexmotion.gantry.sweep.SettlingCriterion`); gives the
        settling bound, found once and added to every method's window.

    Returns
    -------
    DesignStudy

    Raises
    ------
    SolverError
        A numerical failure (an overflow, a singular matrix) or a result that is not finite,
        naming the inputs most likely responsible.
    """
    try:
        with np.errstate(all="ignore"):     # what overflows is reported below, as a failure
            study = _run_design(g, req, design_beta, n_modes, fe_elements, progress, settling_time)
    except (ArithmeticError, np.linalg.LinAlgError) as exc:
        raise SolverError(f"design: numerical failure ({type(exc).__name__}: {exc}) with beam length {g.length:g} m, "
                          f"EI {g.EI:g} N*m^2, mass_per_length {g.beam.mass_per_length:g} kg/m, head mass "
                          f"{g.head_mass:g} kg") from None
    _check_finite(study)
    return study


def _check_finite(study: DesignStudy) -> None:
    """SolverError unless the numbers of the design point are finite (the driving forces may
    be inf: a self-locking carriage, reported as such)."""
    p = study.point
    groups = (("the natural frequencies", "beam and head.mass",
               [p.frequencies_fe_hz, p.frequencies_bare_exact_hz, p.frequencies_harris_hz,
                study.clamped_fundamental_hz, study.bare_clamped_fundamental_hz]),
              ("the head error", "requirements.sync_error_normal and requirements.acceleration",
               [p.head_error_cf, p.head_error_fe]),
              ("the joint torque", "requirements.mismatch_abnormal and requirements.acceleration",
               [p.joint_torque_cf, p.joint_torque_fe]),
              ("the rotation per mismatch", "beam.length", [p.rotation_per_mismatch_max]))
    for what, keys, values in groups:
        if not all(np.all(np.isfinite(np.asarray(v, float))) for v in values):
            raise SolverError(f"design: {what} at beta = {p.beta:.4g} is not finite; the inputs most likely "
                              f"responsible: {keys}")


def _run_design(g: Gantry, req: Requirements, design_beta: float | None, n_modes: int, fe_elements: int,
                progress, settling_time) -> DesignStudy:
    windows, timings = {}, {}
    extra = {}
    sb = None
    if req.settling_time_limit is not None:
        if settling_time is None:
            raise ValueError("a settling_time_limit needs the simulated move (settling_time)")
        if progress:
            progress("bounds: settling time (simulated moves)")
        t0 = time.perf_counter()
        sb = settling_bound(settling_time, req)
        extra["settling_min"] = sb
        timings["settling"] = time.perf_counter() - t0
    for name, cls in METHODS.items():
        if progress:
            progress(f"bounds: {name}")
        t0 = time.perf_counter()
        method = cls(g, modal_elements=fe_elements) if cls is FEMethod else cls(g)
        windows[name] = design_window(method, req, extra, settling_time)
        timings[name] = time.perf_counter() - t0
    beta = choose_beta(windows, design_beta)
    if progress:
        progress(f"evaluating the design at beta = {beta:.4g}")
    t0 = time.perf_counter()
    point, notes = evaluate(g, beta, req, n_modes, fe_elements)
    if sb is not None:
        ts = settling_time(beta)
        point.settling = {"settling_time_s": ts if math.isfinite(ts) else None, "settled": math.isfinite(ts),
                          "limit_s": req.settling_time_limit, "band_m": req.settling_band}
    timings["evaluate"] = time.perf_counter() - t0
    bare = float(cf.natural_frequency(np.inf, g.EI, g.beam.mass_per_length, g.length, 1))
    samples = dict(getattr(settling_time, "cache", {})) if sb is not None else {}
    if sb is not None:
        notes = notes + [f"settling bound: {n}" for n in dict.fromkeys(getattr(settling_time, "notes", []))]
    return DesignStudy(g, req, windows, ClosedFormMethod(g).clamped_fundamental_hz, bare, point,
                       midspan_head_error_bound(g, req), timings, notes, sb, samples)


def midspan_head_error_bound(g: Gantry, req: Requirements) -> float | None:
    """Head-error bound on β with the head held at mid-travel (midspan for the full travel)
    instead of at its worst position."""
    w_a, P_a = g.inertia_loads(req.acceleration)
    mid = 0.5 * (g.travel[0] + g.travel[1])
    err = lambda b: float(cf.worst_head_error(mid, b, req.sync_error_normal, w_a, P_a, g.length, g.EI))
    return criterion_bound("head_error_min", "lower", "", "m", err, req.head_error_limit).value
