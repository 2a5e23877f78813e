"""Figures of the flexible arm (pure functions returning matplotlib figures)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["simulation_figure"]


def simulation_figure(res, title: str = "") -> Figure:
    """Joint angles, modal coordinates and the tip path of a forward simulation."""
    fig = Figure(figsize=(11, 7.5), layout="constrained")
    gs = fig.add_gridspec(2, 2)
    axq, axp = fig.add_subplot(gs[0, 0]), fig.add_subplot(gs[:, 1])
    axe = fig.add_subplot(gs[1, 0], sharex=axq)
    N = res.n_joints
    for i in range(N):
        axq.plot(res.t, res.q[:, i], label=f"q{i + 1}")
    axq.set_ylabel("joint angle [rad]")
    axq.legend(loc="best", fontsize=8)
    for k in range(res.q.shape[1] - N):
        axe.plot(res.t, res.q[:, N + k] * 1e3, label=f"e{k + 1}")
    axe.set_xlabel("time [s]")
    axe.set_ylabel("modal coordinate [mm]")
    if res.q.shape[1] > N:
        axe.legend(loc="best", fontsize=8)
    axp.plot(res.tip[:, 0], res.tip[:, 1], lw=1.2)
    axp.plot(res.tip[0, 0], res.tip[0, 1], "o", label="start")
    axp.plot(res.tip[-1, 0], res.tip[-1, 1], "s", label="end")
    axp.set_xlabel("tip x [m]")
    axp.set_ylabel("tip y [m]")
    # equal scales on both axes without squashing a straight path: a common span
    lo, hi = res.tip.min(axis=0), res.tip.max(axis=0)
    half = 0.55 * max(float(np.max(hi - lo)), 0.05)
    for centre, setter in zip((lo + hi) / 2, (axp.set_xlim, axp.set_ylim)):
        setter(centre - half, centre + half)
    axp.legend(loc="best", fontsize=8)
    for ax in (axq, axe, axp):
        ax.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig
