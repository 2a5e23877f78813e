"""Figures of Park et al. (2003), "Design of a Dual-Drive Mechanism for Precision Gantry",
redrawn from the closed forms of :mod:`flexmotion.gantry.closed_form` (corrected where the
printed text is wrong) and, where noted, the FE model of :mod:`flexmotion.gantry.fe`.

Every function is pure: it takes parameters or results and returns a new
:class:`matplotlib.figure.Figure` (no pyplot, no global state, no display). Values are SI
internally and converted only for the axes (µm, µrad, N·m, Hz). Contour plots have the joint
stiffness ratio β on a logarithmic x axis and the head position ξ = f/l on the y axis.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ..gantry import closed_form as cf
from ..gantry import fe
from ..gantry.carriage import driving_force_difference
from ..gantry.design import ClosedFormMethod, DesignWindow, ExactRatioMethod, FEMethod, Requirements
from ..gantry.system import Gantry

__all__ = ["DESIGN_FIGURES", "design_bounds_figure", "design_figure_builders", "design_figures",
           "driving_force_difference_figure", "error_map_figure", "frequency_ratio_figure", "head_error_figure",
           "influence_functions_figure", "joint_moment_figure", "mode_table_figure", "rotational_error_figure",
           "settling_bound_figure"]

UM = 1e6  # m -> µm

# The figures of a design run, by name (the file is NAME.png), with their captions: the one
# list the report, DesignStudy.plot/save and the tests use.
DESIGN_FIGURES = {
    "fig04_frequency_ratio": "Fig. 4 - frequency ratio against the stiffness ratio: Eq. (1) (dashed), "
                             "the exact frequency equation (solid), FE with the head (markers).",
    "fig05_influence_functions": "Fig. 5 - displacement influence functions, Eqs. (3)-(4).",
    "fig06_rotational_error": "Fig. 6 - rotation of the head per unit servo mismatch.",
    "fig08_joint_moments": "Fig. 8 - head part of the joint-1 moment and the moment difference "
                           "under the maximum acceleration, Eqs. (11)-(12).",
    "fig09_driving_force_difference": "Fig. 9 - driving-force difference between the axes, Eq. (24).",
    "fig11_head_error": "Fig. 11 - worst head position error, corrected Eqs. (2)-(5), with the limit.",
    "design_bounds": "The three design criteria against beta with the bounds of each method.",
    "settling_bound": "Settling time of the simulated move against beta (the bound search's samples) "
                      "with the requirement and the settling bound.",
}

_BETA_LABEL = r"joint stiffness ratio $\beta = kl/6EI$"
_XI_LABEL = r"head position $\xi = f/l$"
_WINDOW_STYLES = ("--", ":", "-.", (0, (5, 1, 1, 1, 1, 1)), (0, (1, 3)))
_WINDOW_COLOURS = ("C3", "C0", "C2", "C4", "C5")


def _beta_label(beta: float) -> str:
    return r"$\beta = \infty$" if np.isinf(beta) else rf"$\beta = {beta:g}$"


def _check_beta_axis(beta: np.ndarray) -> np.ndarray:
    beta = np.asarray(beta, dtype=float)
    if beta.ndim != 1 or beta.size < 2 or not np.all(np.isfinite(beta)) or np.any(beta <= 0):
        raise ValueError("beta for a log axis must be a 1-D array of at least two finite values > 0")
    return beta


def _beta_xi_grid(gantry: Gantry, beta, xi) -> tuple[np.ndarray, np.ndarray]:
    """The shared (β, ξ) grid of the contour figures: β default logspace(-2, 1, 121), ξ default
    101 points over the travel. Returns the meshgrids (B, X), shape (n_ξ, n_β)."""
    beta = _check_beta_axis(np.logspace(-2, 1, 121) if beta is None else beta)
    xi = gantry.travel_grid(101) if xi is None else np.asarray(xi, dtype=float)
    return np.meshgrid(beta, xi)


def _contour_panel(fig: Figure, ax, B, X, Z, colorbar_label: str, title: str, *,
                   cmap: str = "viridis", levels=None):
    """Filled contour of Z over (β, ξ) on ax with a log β axis, labels and a colorbar."""
    if levels is None:
        zmin, zmax = float(np.nanmin(Z)), float(np.nanmax(Z))
        if zmin == zmax:  # constant field (e.g. no head mass): one band around it
            pad = abs(zmin) * 1e-3 or 1.0
            zmin, zmax = zmin - pad, zmax + pad
        levels = MaxNLocator(nbins=20).tick_values(zmin, zmax)  # round-numbered bands
    cs = ax.contourf(B, X, Z, levels=levels, cmap=cmap)
    ax.set_xscale("log")
    ax.set_xlabel(_BETA_LABEL)
    ax.set_ylabel(_XI_LABEL)
    ax.set_title(title)
    cbar = fig.colorbar(cs, ax=ax, label=colorbar_label)
    return cs, cbar


# --- Fig. 4: bandwidth ---------------------------------------------------------------------

def frequency_ratio_figure(gantry: Gantry, requirements: Requirements, beta=None,
                           fe_beta=None) -> Figure:
    """Fig. 4 of the paper: frequency ratio f_n/f_n(clamped) vs the joint stiffness ratio β.

    For n = 1, 2, 3: Harris's empirical Eq. (1) (:func:`cf.harris_frequency_ratio`, dashed) and
    the exact ratio of the bare spring-beam (:func:`cf.exact_frequency_ratio`, solid). Markers:
    the FE fundamental (:func:`fe.frequencies`, 60 elements) with the head mass at the worst
    position, ξ = 0.5 clipped into the travel, normalised by its clamped (β = ∞) value, at the
    coarser set ``fe_beta``. Horizontal line: the bandwidth requirement divided by the clamped
    fundamental with the head, f₀ (:attr:`ClosedFormMethod.clamped_fundamental_hz`, Sec. 6).
    """
    beta = _check_beta_axis(np.logspace(-2, 2, 200) if beta is None else beta)
    fe_beta = np.logspace(-2, 2, 17) if fe_beta is None else np.asarray(fe_beta, dtype=float)

    fig = Figure(figsize=(7.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    for n in (1, 2, 3):
        colour = f"C{n - 1}"
        ax.plot(beta, cf.exact_frequency_ratio(beta, n), "-", color=colour, label=f"n = {n}, exact")
        ax.plot(beta, cf.harris_frequency_ratio(beta, n), "--", color=colour,
                label=f"n = {n}, Harris Eq. (1)")

    xi_fe = float(np.clip(0.5, *gantry.travel))
    f_fe = np.array([fe.frequencies(gantry.beam, b, gantry.head_mass, xi_fe, 1, 60)[0] for b in fe_beta])
    f_fe_clamped = fe.frequencies(gantry.beam, np.inf, gantry.head_mass, xi_fe, 1, 60)[0]
    ax.plot(fe_beta, f_fe / f_fe_clamped, "o", color="k", mfc="none",
            label=rf"n = 1, FE with head {gantry.head_mass:g} kg at $\xi$ = {xi_fe:g}")

    f0 = ClosedFormMethod(gantry).clamped_fundamental_hz
    ax.axhline(requirements.bandwidth_hz / f0, color="C3", lw=1.2, ls="-.",
               label=f"requirement {requirements.bandwidth_hz:g} Hz / $f_0$ = {f0:.4g} Hz")

    ax.set_xscale("log")
    ax.set_xlim(beta[0], beta[-1])
    ax.set_xlabel(_BETA_LABEL)
    ax.set_ylabel(r"frequency ratio $f_n / f_{n,\mathrm{clamped}}$")
    ax.set_title("Frequency ratio vs joint stiffness (Fig. 4, Eq. (1))")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower right", fontsize="small")
    return fig


# --- Figs. 5, 6: head position error -----------------------------------------------------

def influence_functions_figure(betas: Sequence[float] = (0.0, 0.5, 1.0, 2.0, np.inf)) -> Figure:
    """Fig. 5 of the paper: displacement influence functions δ₁ (solid) and δ₂ (dashed),
    Eqs. (3)–(4) (:func:`cf.influence_functions`), vs ξ ∈ [0, 1], one colour per β."""
    xi = np.linspace(0.0, 1.0, 201)
    fig = Figure(figsize=(7.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    for i, b in enumerate(betas):
        d1, d2 = cf.influence_functions(xi, b)
        colour = f"C{i}"
        ax.plot(xi, d1, "-", color=colour, label=rf"$\delta_1$, {_beta_label(b)}")
        ax.plot(xi, d2, "--", color=colour, label=rf"$\delta_2$, {_beta_label(b)}")
    ax.set_xlim(0.0, 1.0)
    ax.set_xlabel(_XI_LABEL)
    ax.set_ylabel("head displacement per unit joint displacement [–]")
    ax.set_title("Displacement influence functions (Fig. 5, Eqs. (3)–(4))")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5), fontsize="small")
    return fig


def rotational_error_figure(gantry: Gantry, beta=None, xi=None) -> Figure:
    """Fig. 6 of the paper: rotation of the beam at the head per unit servo mismatch
    e₂ − e₁ (:func:`cf.rotational_error`, the ξ-derivative of the first two terms of Eq. (5)),
    in µrad per µm (= rad/m), over (β, ξ)."""
    B, X = _beta_xi_grid(gantry, beta, xi)
    Z = cf.rotational_error(X, B, 0.0, 1.0, gantry.length)  # rad per m of mismatch
    fig = Figure(figsize=(7.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    _contour_panel(fig, ax, B, X, Z, "rotation per unit mismatch [µrad/µm]",
                   "Rotational error per unit servo mismatch (Fig. 6, from Eq. (5))", cmap="magma")
    return fig


# --- Figs. 8, 9: joint loads and driving forces -------------------------------------------

def joint_moment_figure(gantry: Gantry, requirements: Requirements, beta=None, xi=None) -> Figure:
    """Fig. 8 of the paper, Eqs. (11)–(12) (:func:`cf.inertial_joint_moments`) at the maximum
    acceleration: (a) the head part of the moment at joint 1 (w_a = 0, P_a = M a; the beam part
    does not depend on ξ and is left out, as in the paper) and (b) the difference
    M_a1 − M_a2 (the beam parts cancel), both in N·m over (β, ξ)."""
    B, X = _beta_xi_grid(gantry, beta, xi)
    P_a = gantry.head_mass * requirements.acceleration
    m1, m2 = cf.inertial_joint_moments(X, B, 0.0, P_a, gantry.length)
    diff = m1 - m2
    fig = Figure(figsize=(12.0, 4.8), layout="constrained")
    ax_a, ax_b = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    _contour_panel(fig, ax_a, B, X, m1, r"$M_{a1}$ (head part) [N·m]",
                   "(a) moment at joint 1, head part (Eq. (11))")
    vmax = float(np.max(np.abs(diff))) or 1.0  # symmetric bands, zero in the middle
    _contour_panel(fig, ax_b, B, X, diff, r"$M_{a1} - M_{a2}$ [N·m]",
                   "(b) moment difference (Eqs. (11)–(12))", cmap="RdBu_r",
                   levels=MaxNLocator(nbins=20, symmetric=True).tick_values(-vmax, vmax))
    fig.suptitle(f"Joint moments under acceleration, head {gantry.head_mass:g} kg at "
                 f"{requirements.acceleration:g} m/s² (Fig. 8)")
    return fig


def driving_force_difference_figure(gantry: Gantry, requirements: Requirements,
                                    betas: Sequence[float] = (0.5, 1.0, 2.0),
                                    accelerations: Sequence[float] | None = None) -> Figure:
    """Fig. 9 of the paper: extra driving force of axis 1 over axis 2, Eq. (24)
    (:func:`driving_force_difference`), vs ξ over the travel, one line per (β, acceleration):
    colour by acceleration, line style by β. α = a/g, P_g the head weight."""
    if gantry.carriage is None:
        raise ValueError("no carriage data")
    if accelerations is None:
        accelerations = (requirements.acceleration / 2, requirements.acceleration)
    xi = gantry.travel_grid(201)
    P_g = gantry.head_mass * gantry.gravity
    styles = ("-", "--", ":", "-.")
    fig = Figure(figsize=(7.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    for i, a in enumerate(accelerations):
        for j, b in enumerate(betas):
            dF = driving_force_difference(xi, b, a / gantry.gravity, gantry.carriage, gantry.length, P_g)
            ax.plot(xi, dF, ls=styles[j % len(styles)], color=f"C{i}",
                    label=f"a = {a:g} m/s², {_beta_label(b)}")
    ax.axhline(0.0, color="0.5", lw=0.8)
    ax.set_xlim(xi[0], xi[-1])
    ax.set_xlabel(_XI_LABEL)
    ax.set_ylabel(r"driving force difference $\Delta F_{By}$ [N]")
    ax.set_title("Driving force difference between the axes (Fig. 9, Eq. (24))")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return fig


# --- Sec. 6: design example ----------------------------------------------------------------

def head_error_figure(gantry: Gantry, requirements: Requirements, beta=None, xi=None) -> Figure:
    """Fig. 11 of the paper: worst head position error |e_F|, Eq. (5) with the corrected
    Eq. (2) (:func:`cf.worst_head_error`: one end delayed by the normal synchronous error at the
    maximum acceleration), in µm over (β, ξ), with the head-error limit drawn as a labelled
    contour line. (Drawn with the corrected Eq. (2); the printed one, erratum E3, cannot
    have been used for the paper's figure: it admits no β in the paper's example.)"""
    B, X = _beta_xi_grid(gantry, beta, xi)
    w_a, P_a = gantry.inertia_loads(requirements.acceleration)
    Z = UM * cf.worst_head_error(X, B, requirements.sync_error_normal, w_a, P_a,
                                 gantry.length, gantry.EI)
    fig = Figure(figsize=(7.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    _, cbar = _contour_panel(
        fig, ax, B, X, Z, "worst head error [µm]",
        f"Head position error (Fig. 11, Eq. (5)): sync. error "
        f"{requirements.sync_error_normal * UM:g} µm, {requirements.acceleration:g} m/s²",
        cmap="viridis_r")
    limit = requirements.head_error_limit * UM
    if Z.min() < limit < Z.max():
        line = ax.contour(B, X, Z, levels=[limit], colors="w", linewidths=1.8)
        ax.clabel(line, fmt={limit: f"{limit:g} µm limit"}, fontsize="small")
        cbar.add_lines(line)
    else:
        ax.text(0.02, 0.02, f"limit {limit:g} µm outside the plotted range", transform=ax.transAxes,
                fontsize="small", color="w")
    return fig


_BOUND_PANEL = {"bandwidth_min": 0, "head_error_min": 1, "torque_max": 2}


def design_bounds_figure(gantry: Gantry, requirements: Requirements,
                         windows: Mapping[str, DesignWindow], fe_beta=None) -> Figure:
    """The design procedure of Fig. 10 (Sec. 6) vs β: fundamental frequency (Eq. (1) applied to
    the clamped fundamental with the head), worst head error (Eq. (5)) and joint torque
    (Eqs. (11)–(12) with (16)) of the closed-form method, each with its requirement as a
    horizontal line; the bandwidth also by the exact bare-beam ratio and by FE (markers at
    ``fe_beta``, default 9 points). The closed-form feasible window is shaded; each finite bound
    of each window is a vertical line on its panel, one line style per window."""
    finite = [b.value for w in windows.values() for b in w.bounds.values()
              if b.value is not None and 0 < b.value < np.inf]
    lo_axis = min([1e-2] + [0.5 * v for v in finite])
    hi_axis = max([10.0] + [2.0 * v for v in finite])
    beta = np.logspace(np.log10(lo_axis), np.log10(hi_axis), 61)
    method = ClosedFormMethod(gantry)
    values = (
        np.array([method.fundamental_hz(b) for b in beta]),
        UM * np.array([method.head_error(b, requirements) for b in beta]),
        np.array([method.joint_torque(b, requirements) for b in beta]),
    )
    limits = (requirements.bandwidth_hz, requirements.head_error_limit * UM, requirements.torque_limit)
    ylabels = ("fundamental frequency [Hz]", "worst head error [µm]", "joint torque [N·m]")
    req_labels = (f"requirement ≥ {limits[0]:g} Hz", f"requirement ≤ {limits[1]:g} µm",
                  f"requirement ≤ {limits[2]:g} N·m")

    fig = Figure(figsize=(7.5, 10.0), layout="constrained")
    axes = [fig.add_subplot(3, 1, 1)]
    axes += [fig.add_subplot(3, 1, k, sharex=axes[0]) for k in (2, 3)]
    for ax, y, lim, ylabel, rlabel in zip(axes, values, limits, ylabels, req_labels):
        ax.plot(beta, y, "-", color="k", lw=1.5, label="closed form" + (" (Eq. (1))" if ax is axes[0] else ""))
        ax.axhline(lim, color="C1", lw=1.2, label=rlabel)
        ax.set_ylabel(ylabel)
        ax.grid(True, which="both", alpha=0.3)

    # the bandwidth by the exact bare-beam ratio, and by FE with the head at a few β
    exact = ExactRatioMethod(gantry)
    axes[0].plot(beta, [exact.fundamental_hz(b) for b in beta], ":", color="0.3", lw=1.3,
                 label="exact bare-beam ratio × f₀")
    if fe_beta is None:
        fe_beta = np.logspace(np.log10(beta[0]), np.log10(beta[-1]), 9)
    if len(fe_beta):
        fem = FEMethod(gantry, modal_elements=60)
        axes[0].plot(fe_beta, [fem.fundamental_hz(b) for b in fe_beta], "o", mfc="none", color="C3",
                     label="FE with the head (worst position)")

    cf_window = windows.get("closed_form")
    if cf_window is not None and cf_window.feasible is not None:
        lo, hi = max(cf_window.feasible[0], beta[0]), min(cf_window.feasible[1], beta[-1])
        if lo < hi:
            for k, ax in enumerate(axes):
                label = (rf"closed-form feasible window $\beta$ ∈ [{cf_window.feasible[0]:.3g}, "
                         rf"{cf_window.feasible[1]:.3g}]")
                ax.axvspan(lo, hi, color="C2", alpha=0.2, label=label if k == 0 else None)

    for i, (wname, window) in enumerate(windows.items()):
        style, colour = _WINDOW_STYLES[i % len(_WINDOW_STYLES)], _WINDOW_COLOURS[i % len(_WINDOW_COLOURS)]
        for bname, bound in window.bounds.items():
            v = bound.value
            if v is None or not np.isfinite(v) or v <= 0:
                continue
            if bname not in _BOUND_PANEL:
                continue     # the settling bound has its own figure (settling_bound_figure)
            off = "" if beta[0] <= v <= beta[-1] else " (off scale)"
            for ax in [axes[_BOUND_PANEL[bname]]]:
                ax.axvline(v, color=colour, ls=style, lw=1.4, label=rf"{wname}: $\beta$ = {v:.3g}{off}")

    axes[0].set_xscale("log")
    axes[0].set_xlim(beta[0], beta[-1])
    for ax in axes[:-1]:
        ax.tick_params(labelbottom=False)
    axes[-1].set_xlabel(_BETA_LABEL)
    for ax in axes:
        ax.legend(fontsize="small", loc="best")
    axes[0].set_title("Design bounds on the joint stiffness ratio (Fig. 10, Sec. 6)")
    return fig


def settling_bound_figure(samples: Mapping[float, float], requirements: Requirements, bound) -> Figure:
    """Settling time of the simulated move against β at the points the settling-bound search
    evaluated (``samples``: β → settling time [s], inf when it did not settle), with the
    requirement and the admissible intervals of the bound (issue 5; the move is the file's)."""
    items = sorted((b, t) for b, t in samples.items() if 0 < b < np.inf)
    fig = Figure(figsize=(7.5, 4.5), layout="constrained")
    ax = fig.add_subplot(1, 1, 1)
    if items:
        b = np.array([i[0] for i in items])
        t = np.array([i[1] for i in items])
        ok = np.isfinite(t)
        ax.plot(b[ok], t[ok] * 1e3, "o", ms=4, color="k", label="simulated move")
        if (~ok).any():
            top = (np.max(t[ok]) * 1e3 * 1.1) if ok.any() else 1.0
            ax.plot(b[~ok], np.full((~ok).sum(), top), "x", color="C3", label="did not settle")
    ax.axhline(requirements.settling_time_limit * 1e3, color="C1",
               label=f"requirement ≤ {requirements.settling_time_limit * 1e3:g} ms")
    for lo, hi in bound.intervals:
        ax.axvspan(max(lo, 1e-3), min(hi, 1e3), color="C2", alpha=0.2)
        if lo > 0:
            ax.axvline(lo, color="C2", ls="--", label=rf"settling bound $\beta$ ≥ {lo:.4g}")
    ax.set_xscale("log")
    ax.set_xlabel(_BETA_LABEL)
    ax.set_ylabel(f"settling time into ±{requirements.settling_band * 1e6:g} µm [ms]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    ax.set_title("Settling-time bound (simulated move)")
    return fig


# --- the figures of a design run, and of the modes and error tables ------------------------------

def design_figure_builders(study) -> dict:
    """The figures of a design study (a :class:`~flexmotion.gantry.study.DesignStudy`), by name
    of :data:`DESIGN_FIGURES`, each as a function that draws it (Fig. 9 only with a carriage,
    the settling bound only with a settling requirement); in the order they are written."""
    g, req = study.gantry, study.requirements
    figs = {
        "fig04_frequency_ratio": lambda: frequency_ratio_figure(g, req),
        "fig05_influence_functions": lambda: influence_functions_figure(),
        "fig06_rotational_error": lambda: rotational_error_figure(g),
        "fig08_joint_moments": lambda: joint_moment_figure(g, req),
        "fig11_head_error": lambda: head_error_figure(g, req),
        "design_bounds": lambda: design_bounds_figure(g, req, study.windows),
    }
    if g.carriage is not None:
        figs["fig09_driving_force_difference"] = lambda: driving_force_difference_figure(g, req)
    if study.settling_bound is not None:
        figs["settling_bound"] = lambda: settling_bound_figure(study.settling_samples, req, study.settling_bound)
    return figs


def design_figures(study) -> dict[str, Figure]:
    """Every figure of a design study, drawn: name (:data:`DESIGN_FIGURES`) -> Figure."""
    return {name: build() for name, build in design_figure_builders(study).items()}


def mode_table_figure(table) -> Figure:
    """The natural frequencies of a :class:`~flexmotion.gantry.tables.ModeTable` against the
    head position ξ: the FE model with the head (Sec. 3) at each β (markers and lines, one
    colour per β), the bare beam's exact frequencies (dotted)."""
    fig = Figure(figsize=(7.5, 4.8), layout="constrained")
    ax = fig.add_subplot()
    xi = np.asarray(table.xi)
    for i, b in enumerate(table.betas):
        colour = f"C{i % 10}"
        fe_hz = np.asarray(table.fe_with_head_hz[i])
        for k in range(fe_hz.shape[1]):
            ax.plot(xi, fe_hz[:, k], "o-" if xi.size > 1 else "o", color=colour, ms=3,
                    label=f"FE with head, {_beta_label(b)}" if k == 0 else None)
            ax.axhline(table.bare_exact_hz[i][k], color=colour, ls=":", lw=0.8)
    ax.set_yscale("log")
    ax.set_xlabel(_XI_LABEL)
    ax.set_ylabel("natural frequency [Hz]")
    ax.set_title("Natural frequencies against the head position (dotted: bare beam, exact)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    return fig


def error_map_figure(emap) -> Figure:
    """The head-error map of an :class:`~flexmotion.gantry.tables.ErrorMap` over the travel at
    one β: the worst |e_F| of Eq. (5) (closed form, line; FE, markers) and the inertial
    deflection δ_m of Eq. (2), in µm, with the limit."""
    fig = Figure(figsize=(7.5, 4.8), layout="constrained")
    ax = fig.add_subplot()
    xi = np.asarray(emap.xi)
    ax.plot(xi, UM * np.asarray(emap.worst_head_error_m), "-", color="k", label="worst |e_F|, Eq. (5)")
    ax.plot(xi, UM * np.asarray(emap.worst_head_error_fe_m), "o", mfc="none", color="C3", label="worst |e_F|, FE")
    ax.plot(xi, UM * np.abs(np.asarray(emap.inertial_deflection_m)), "--", color="C0",
            label=r"|$\delta_m$|, inertial deflection, Eq. (2)")
    ax.axhline(UM * emap.head_error_limit_m, color="C1", label=f"limit {emap.head_error_limit_m * UM:g} µm")
    ax.set_xlabel(_XI_LABEL)
    ax.set_ylabel("head error [µm]")
    ax.set_title(f"Head error over the travel at {_beta_label(emap.beta)}: sync. error "
                 f"{emap.sync_error_m * UM:g} µm, {emap.acceleration_m_s2:g} m/s²")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small")
    return fig
