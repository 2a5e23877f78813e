"""Figures 4–12 of Kim & Lee (Sec. 4.4) for an optimal-control inverse-dynamics solution of the
flexible arm: joint displacement, velocity, acceleration and torque of the optimised solution
against the non-optimised (rigid-model) one, the tip path along the straight line, the x
position and velocity of the tip, and the tracking errors of position and velocity.

Pure functions: results in (SI numpy arrays), new :class:`matplotlib.figure.Figure` objects out
(no pyplot, no global state). Units are converted only for the axes (deg, µm, mm/s).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import numpy as np
from matplotlib.figure import Figure

__all__ = ["BANNER", "FIGURES", "magnification", "solution_figures"]

# The figures of a solution, by file stem, in the order of the paper (Kim & Lee Sec. 4.4): the
# one place that names them (arm solve writes them as <stem>.png)
FIGURES = ("fig04_joint_displacement", "fig05_joint_velocity", "fig06_joint_acceleration", "fig07_joint_torque",
           "fig08_tip_path", "fig09_x_position", "fig10_x_velocity", "fig11_position_error",
           "fig12_velocity_error")

BANNER = "UNCONVERGED — not a valid solution"

_OPT = dict(color="C0", lw=1.5)
_NON = dict(color="C3", lw=1.2, ls="--")
_DES = dict(color="k", lw=0.9, ls=":")
_PRED = dict(color="C2", lw=1.0, ls="-.")
_LABEL_OPT, _LABEL_NON = "optimised", "non-optimised (rigid-model torques)"
_LABEL_PRED = "optimised, predicted (reduced model)"

# A curve is (x, y, label, style); a panel is (ylabel, [curves]).
Curve = tuple[np.ndarray, np.ndarray, str, dict]


def magnification(max_deviation: float, span: float, fraction: float = 0.1) -> float:
    """Factor k by which to magnify a deviation from a path of size ``span`` [m] so that the
    largest deviation ``max_deviation`` [m] is drawn about ``fraction`` of the span: the largest
    1-2-5 number not above fraction·span/max_deviation, and never below 1 (no shrinking)."""
    if not (max_deviation > 0 and span > 0):
        return 1.0
    raw = fraction * span / max_deviation
    if raw <= 1:
        return 1.0
    e = np.floor(np.log10(raw))
    m = raw / 10**e
    return float(max(f for f in (1, 2, 5, 10) if f <= m * (1 + 1e-12)) * 10**e)


def _figure(num: int, caption: str, title: str, unconverged: bool, panels: list,
            xlabel: str = "time [s]", marks: tuple = (), ncols: int = 1) -> Figure:
    """One figure of ``panels`` (ylabel, curves) on a grid of ``ncols`` columns sharing x: grid,
    legend, thin vertical lines at ``marks`` (t0, tf), the "Fig. N — caption — title" heading
    and, if ``unconverged``, the red banner."""
    nrows = -(-len(panels) // ncols)
    fig = Figure(figsize=(6.0 + 3.5 * (ncols - 1), 1.2 + 2.4 * nrows), layout="constrained")
    axes = fig.subplots(nrows, ncols, sharex=True, squeeze=False).ravel()
    for ax, (ylabel, curves) in zip(axes, panels):
        for x, y, label, style in curves:
            ax.plot(x, y, label=label, **style)
        for k, m in enumerate(marks):
            ax.axvline(m, color="0.5", lw=0.6, label=r"$t_0$, $t_f$" if k == 0 else None)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    for ax in axes[-ncols:]:
        ax.set_xlabel(xlabel)
    fig.suptitle(f"Fig. {num} — {caption}" + (f"\n{title}" if title else ""))
    if unconverged:
        fig.text(0.5, 0.5, BANNER, color="red", fontsize=18, fontweight="bold", ha="center",
                 va="center", rotation=15, alpha=0.7, zorder=10)
    return fig


def _array(owner: str, d, key: str, shape: tuple) -> np.ndarray:
    """d[key] (or attribute ``key``) as a float array of ``shape`` (None: any length)."""
    try:
        a = np.asarray(d[key] if isinstance(d, Mapping) else getattr(d, key), dtype=float)
    except (KeyError, AttributeError):
        raise ValueError(f"{owner}: missing {key!r}") from None
    if a.ndim != len(shape) or any(s is not None and s != n for s, n in zip(shape, a.shape)):
        raise ValueError(f"{owner}[{key!r}]: expected shape {shape}, got {a.shape}")
    return a


def _tip_cases(opt: dict, sims: dict | None) -> list[tuple]:
    """The tip motions to draw: (label, style, t, tip, tip_velocity, desired, desired_velocity),
    from the simulations when given, else the optimised prediction ``opt["tip"]``."""
    if sims is None:
        return [(_LABEL_OPT, _OPT, opt["t"], opt["tip"], opt["tip_velocity"],
                 opt["desired"], opt["desired_velocity"])]
    unknown = set(sims) - {"optimised", "non_optimised", "desired_fn", "label"}
    if unknown:
        raise ValueError(f"sims: unknown keys {sorted(unknown)}")
    desired_fn: Callable | None = sims.get("desired_fn")
    cases = []
    for key, label, style in (("optimised", _LABEL_OPT, _OPT), ("non_optimised", _LABEL_NON, _NON)):
        if key not in sims:
            continue
        t = _array(f"sims[{key!r}]", sims[key], "t", (None,))
        tip, vel = (_array(f"sims[{key!r}]", sims[key], k, (t.size, 2)) for k in ("tip", "tip_velocity"))
        if desired_fn is not None:
            d_pos, d_vel = (np.asarray(a, dtype=float).reshape(t.size, 2) for a in desired_fn(t)[:2])
        else:  # the desired path of the solution, which covers the whole horizon
            d_pos, d_vel = (np.column_stack([np.interp(t, opt["t"], a[:, j]) for j in range(2)])
                            for a in (opt["desired"], opt["desired_velocity"]))
        label = f"{label}, {sims['label']}" if sims.get("label") else label
        cases.append((label, style, t, tip, vel, d_pos, d_vel))
    if not cases:
        raise ValueError("sims: give 'optimised' and/or 'non_optimised'")
    # the prediction beside the simulations: predicted and verified side by side
    cases.insert(0, (_LABEL_PRED, _PRED, opt["t"], opt["tip"], opt["tip_velocity"], opt["desired"],
                     opt["desired_velocity"]))
    return cases


def solution_figures(opt: dict, rigid: dict, sims: dict | None = None, title: str = "",
                     unconverged: bool = False) -> dict[str, Figure]:
    """Figs. 4–12 of Kim & Lee, Sec. 4.4, keyed by file stem ("fig04_joint_displacement", …,
    "fig12_velocity_error").

    ``opt``: the optimised solution over the whole horizon, SI: "t" (n,), "q", "qd", "qdd"
    (n, N+M) joint angles then modal coordinates, "tau" (n, N) [N·m], "tip", "tip_velocity",
    "desired", "desired_velocity" (n, 2) [m, m/s], "reference_q" (n, N) rigid-IK angles q_r*,
    "n_joints" N, "t0", "tf" [s] (start and end of the tip motion, drawn as thin lines).
    ``rigid``: the non-optimised case on its own grid: "t" (m,), "q", "qd", "qdd", "tau" (m, N).
    ``sims`` (optional): open-loop forward simulations {"optimised": r, "non_optimised": r}
    (either or both), r with attributes t, tip, tip_velocity, and optionally "desired_fn":
    t -> (pos (n, 2), vel (n, 2)); without it the desired path of ``opt`` is interpolated;
    "label": what the simulations are (e.g. "exact model"), added to their legend entries. The
    tip figures (8–12) use the simulations, with the prediction ``opt["tip"]`` beside them,
    when given, else the prediction alone.
    Fig. 8 draws desired + k·(tip − desired), k from :func:`magnification`, stated in the legend.
    """
    N = opt.get("n_joints")
    if not isinstance(N, (int, np.integer)) or isinstance(N, bool) or N < 1:
        raise ValueError(f"opt['n_joints']: expected an integer >= 1, got {N!r}")
    t = _array("opt", opt, "t", (None,))
    n = t.size
    nq = _array("opt", opt, "q", (n, None)).shape[1]
    if nq < N:
        raise ValueError(f"opt['q']: expected at least n_joints = {N} columns, got {nq}")
    o = {"t": t, **{k: _array("opt", opt, k, (n, nq)) for k in ("q", "qd", "qdd")},
         **{k: _array("opt", opt, k, (n, N)) for k in ("tau", "reference_q")},
         **{k: _array("opt", opt, k, (n, 2)) for k in ("tip", "tip_velocity", "desired", "desired_velocity")}}
    rt = _array("rigid", rigid, "t", (None,))
    r = {k: _array("rigid", rigid, k, (rt.size, N)) for k in ("q", "qd", "qdd", "tau")}
    try:
        marks = (float(opt["t0"]), float(opt["tf"]))
    except (KeyError, TypeError, ValueError):
        raise ValueError("opt: 't0' and 'tf' must be numbers [s]") from None
    cases = _tip_cases(o, sims)
    common = dict(title=title, unconverged=unconverged)
    figs = {}

    deg = 180 / np.pi
    joint_specs = ((FIGURES[0], 4, "Joint displacement", "q", "angle [deg]", deg),
                   (FIGURES[1], 5, "Joint velocity", "qd", "velocity [deg/s]", deg),
                   (FIGURES[2], 6, "Joint acceleration", "qdd", "acceleration [deg/s²]", deg),
                   (FIGURES[3], 7, "Joint torque", "tau", "torque [N·m]", 1.0))
    for stem, num, caption, key, unit, scale in joint_specs:
        panels = [(f"joint {i + 1} {unit}",
                   [(t, scale * o[key][:, i], _LABEL_OPT, _OPT),
                    (rt, scale * r[key][:, i], "non-optimised (rigid model)", _NON)]) for i in range(N)]
        if key == "q":  # the optimised correction is small: draw it against q_r* beside each joint
            panels = [p for i in range(N) for p in (panels[i], (
                f"joint {i + 1}: q − q_r* [deg]",
                [(t, deg * (o["q"][:, i] - o["reference_q"][:, i]), "optimised − rigid IK", _OPT)]))]
        figs[stem] = _figure(num, caption, panels=panels, marks=marks, ncols=2 if key == "q" else 1,
                             **common)

    # Fig. 8: the deviation from the path, magnified so that the largest one is visible
    span = float(np.linalg.norm(np.ptp(o["desired"], axis=0)))
    # the motion only: the open-loop drift after it is in Figs. 11-12
    moving = [(c[2] >= marks[0]) & (c[2] <= marks[1]) for c in cases]
    k = magnification(max(float(np.max(np.linalg.norm(c[3][m] - c[5][m], axis=1), initial=0.0))
                          for c, m in zip(cases, moving)), span)
    scaled = f", deviation ×{k:g}" if k > 1 else ""
    path = [(o["desired"][:, 0], o["desired"][:, 1], "desired path", _DES)]
    path += [(*(d[m] + k * (tip[m] - d[m])).T, label + scaled, style)
             for (label, style, _, tip, _, d, _), m in zip(cases, moving)]
    figs[FIGURES[4]] = _figure(8, "Tracking of the straight path", panels=[("tip y [m]", path)],
                                     xlabel="tip x [m]", **common)
    # no equal aspect: across the path the axis stretches so that the deviations show

    for stem, num, caption, des, idx, ylabel in (
            (FIGURES[5], 9, "Position on the x axis", "desired", 3, "tip x [m]"),
            (FIGURES[6], 10, "Velocity on the x axis", "desired_velocity", 4, "tip ẋ [m/s]")):
        curves = [(t, o[des][:, 0], "desired", _DES)] + [(c[2], c[idx][:, 0], c[0], c[1]) for c in cases]
        figs[stem] = _figure(num, caption, panels=[(ylabel, curves)], marks=marks, **common)

    for stem, num, caption, a, b, ylabel, scale in (
            (FIGURES[7], 11, "Tracking error of position", 3, 5, "|tip − desired| [µm]", 1e6),
            (FIGURES[8], 12, "Tracking error of velocity", 4, 6,
             "|tip velocity − desired| [mm/s]", 1e3)):
        curves = [(c[2], scale * np.linalg.norm(c[a] - c[b], axis=1), c[0], c[1]) for c in cases]
        fig = figs[stem] = _figure(num, caption, panels=[(ylabel, curves)], marks=marks, **common)
        positive = np.concatenate([y[y > 0] for _, y, _, _ in curves])
        if positive.size and positive.max() > 100 * positive.min():  # spans decades: log scale
            fig.axes[0].set_yscale("log")
    return figs
