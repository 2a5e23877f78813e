"""Figures of a gantry tolerance Monte Carlo (:mod:`flexmotion.gantry.montecarlo`): each output's
histogram against its limit, the yield against each tolerance (binned, with Wilson intervals)
and the strongest input–output scatter plots. Pure functions returning new matplotlib figures."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from ..gantry.montecarlo import MonteCarloResult, wilson_interval

__all__ = ["MONTECARLO_FIGURES", "N_SCATTER", "histograms_figure", "montecarlo_figures", "scatter_figure",
           "strongest_pairs", "yield_figure", "histogram_edges"]

N_SCATTER = 3
# the figures, by name (the file is NAME.png); scatter_k only when there is a k-th pair
MONTECARLO_FIGURES = ("histograms", "yield_by_tolerance") + tuple(f"scatter_{k}" for k in range(1, N_SCATTER + 1))

# display scale of a column by its unit suffix
_SCALES = (("_m", 1e6, "µm"), ("_s", 1e3, "ms"), ("_Nm", 1.0, "N·m"), ("_N", 1.0, "N"), ("_hz", 1.0, "Hz"),
           ("_Nm2", 1.0, "N·m²"), ("_kg", 1.0, "kg"), ("_N_m", 1.0, "N/m"), ("_Ns_m", 1.0, "N·s/m"),
           ("_kg_m", 1.0, "kg/m"), ("_Nm_rad", 1.0, "N·m/rad"))


def _scale(column: str) -> tuple[float, str]:
    """(factor, unit) to display a column, from its unit suffix (the longest that matches)."""
    for suffix, k, unit in sorted(_SCALES, key=lambda s: -len(s[0])):
        if column.endswith(suffix):
            return k, unit
    return 1.0, ""


def _label(column: str) -> str:
    k, unit = _scale(column)
    return f"{column} [{unit}]" if unit else column


def _grid(n: int, width: float = 3.6, height: float = 2.8):
    cols = min(3, max(n, 1))
    rows = max(1, math.ceil(n / cols))
    fig = Figure(figsize=(width * cols, height * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    for a in axes[n:]:
        a.set_visible(False)
    return fig, axes


def histogram_edges(v: np.ndarray, bins: int) -> np.ndarray:
    """``bins`` equal bins over the values, or one bin around them when their spread is below
    what equal bins can split (an output the tolerances do not move, equal to round-off: the
    joint stiffness when β is not sampled)."""
    try:
        return np.histogram_bin_edges(v, bins=bins)
    except ValueError:
        centre = float(np.mean(v))
        half = max(float(np.ptp(v)), 1e-6 * abs(centre), np.finfo(float).tiny)
        return np.array([centre - half, centre + half])


def histograms_figure(result: MonteCarloResult) -> Figure:
    """A histogram of each output over the samples that computed it, with the requirement's
    limit where one applies (the pass side shaded)."""
    study, table = result.study, result.table
    limits = {r.output: r for r in study.requirements if r.output is not None}
    cols = study.output_columns
    fig, axes = _grid(len(cols))
    for a, c in zip(axes, cols, strict=False):
        k, _ = _scale(c)
        v = table[c].to_numpy(float)
        v = v[np.isfinite(v)] * k
        if v.size:
            a.hist(v, bins=histogram_edges(v, min(40, max(5, int(math.sqrt(v.size))))), color="C0", alpha=0.8)
        if c in limits:
            r = limits[c]
            lim = r.limit * k
            a.axvline(lim, color="C3", lw=1.5, label=f"limit ({r.sense})")
            a.legend(fontsize="x-small", loc="best")
        a.set_xlabel(_label(c), fontsize="small")
        a.tick_params(labelsize="x-small")
    n = len(table)
    fig.suptitle(f"{study.name}: outputs of {n} samples ({result.summary_data.get('n_failures', 0)} failed)")
    return fig


def yield_figure(result: MonteCarloResult, bins: int = 8) -> Figure:
    """The yield of all requirements (``meets_all``) against each tolerance: the samples binned
    in equal-count bins of the input, each bin's yield with its 95 % Wilson interval."""
    study, table = result.study, result.table
    cols = study.input_columns
    fig, axes = _grid(len(cols))
    ok = table["meets_all"].to_numpy(bool)
    for a, c, tol in zip(axes, cols, study.tolerances, strict=False):
        k, _ = _scale(c)
        x = table[c].to_numpy(float)
        edges = np.unique(np.quantile(x, np.linspace(0, 1, bins + 1))) if x.size else np.array([])
        if edges.size < 2:
            a.text(0.5, 0.5, "no spread", ha="center", va="center", transform=a.transAxes)
        else:
            idx = np.clip(np.searchsorted(edges, x, side="right") - 1, 0, edges.size - 2)
            mids, ys, lo, hi = [], [], [], []
            for j in range(edges.size - 1):
                sel = idx == j
                m = int(sel.sum())
                if not m:
                    continue
                p = ok[sel].mean()
                w = wilson_interval(int(ok[sel].sum()), m)
                mids.append(0.5 * (edges[j] + edges[j + 1]) * k)
                ys.append(p)
                lo.append(p - w[0])
                hi.append(w[1] - p)
            a.errorbar(mids, ys, yerr=[lo, hi], fmt="o-", ms=3, capsize=2)
            a.set_ylim(-0.05, 1.05)
        a.set_xlabel(f"{tol.parameter} [{_scale(c)[1] or '-'}]", fontsize="small")
        a.set_ylabel("yield (all)", fontsize="small")
        a.tick_params(labelsize="x-small")
        a.grid(True, alpha=0.3)
    fig.suptitle(f"{study.name}: yield of all requirements against each tolerance (95 % Wilson intervals)")
    return fig


def strongest_pairs(result: MonteCarloResult, n: int = N_SCATTER) -> list[tuple[str, str, float]]:
    """The ``n`` (input, output, ρ) pairs of largest |Spearman ρ|, over the outputs that carry
    a requirement (each input at most once)."""
    rho = result.summary_data.get("sensitivity", {}).get("rho", {})
    outs = [r.output for r in result.study.requirements if r.output is not None]
    pairs = sorted(((x, y, v) for x, d in rho.items() for y, v in d.items() if y in outs and v is not None),
                   key=lambda p: -abs(p[2]))
    chosen, seen = [], set()
    for x, y, v in pairs:
        if x not in seen:
            chosen.append((x, y, v))
            seen.add(x)
        if len(chosen) == n:
            break
    return chosen


def scatter_figure(result: MonteCarloResult, x: str, y: str, rho: float | None = None) -> Figure:
    """Output ``y`` against input ``x``, passing samples (``meets_all``) and failing ones
    apart, the limit of ``y`` drawn when it has one."""
    study, table = result.study, result.table
    kx, _ = _scale(x)
    ky, _ = _scale(y)
    ok = table["meets_all"].to_numpy(bool)
    xs, ys = table[x].to_numpy(float) * kx, table[y].to_numpy(float) * ky
    fig = Figure(figsize=(5.5, 4.0), layout="constrained")
    a = fig.subplots()
    a.scatter(xs[ok], ys[ok], s=8, color="C2", label="meets all")
    a.scatter(xs[~ok], ys[~ok], s=8, color="C3", marker="x", label="fails")
    for r in study.requirements:
        if r.output == y:
            a.axhline(r.limit * ky, color="k", ls="--", lw=1, label="limit")
    name = next((t.parameter for t in study.tolerances if t.column == x), x)
    a.set_xlabel(f"{name} [{_scale(x)[1] or '-'}]")
    a.set_ylabel(_label(y))
    a.legend(fontsize="small")
    a.grid(True, alpha=0.3)
    a.set_title(f"{y} against {name}" + ("" if rho is None else f" (Spearman ρ = {rho:.2f})"), fontsize="medium")
    return fig


def montecarlo_figures(result: MonteCarloResult) -> dict:
    """Every figure of :data:`MONTECARLO_FIGURES` that the result has: name -> Figure."""
    figs = {"histograms": histograms_figure(result), "yield_by_tolerance": yield_figure(result)}
    for k, (x, y, v) in enumerate(strongest_pairs(result), start=1):
        figs[f"scatter_{k}"] = scatter_figure(result, x, y, v)
    return figs
