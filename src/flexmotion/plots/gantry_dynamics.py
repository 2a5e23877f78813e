"""Figures of the gantry simulated in time (:mod:`flexmotion.gantry.dynamics`) and of the β
sweep (:mod:`flexmotion.gantry.sweep`). Pure functions returning new matplotlib figures; SI
values converted only for the axes (µm, µrad, ms)."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from ..gantry.response import spectrum_peaks
from ..gantry.simulation_result import SimulationResult
from ..gantry.sweep import SweepResult

__all__ = ["GRID_SWEEP_PANELS", "MAX_LINES", "SIMULATION_FIGURES", "SWEEP_FIGURES", "grid_sweep_figure",
           "settling_figure", "simulation_figure_builders", "simulation_figures", "sweep_figure",
           "time_histories_figure"]

UM, MS = 1e6, 1e3

# The figures of a simulated move and of a sweep, by name (the file is NAME.png): the one list
# the results' plot/save and the tests use.
SIMULATION_FIGURES = ("time_histories", "settling")
SWEEP_FIGURES = ("sweep",)


def _beta_text(beta: float) -> str:
    return "∞" if math.isinf(beta) else f"{beta:.4g}"


def time_histories_figure(res: SimulationResult, title: str = "") -> Figure:
    """Head error e_F and rotation, joint moments, driving forces, tracking and synchronous
    errors against time, the command's end marked."""
    h, t = res.histories, res.t * MS
    t_end = res.setup.t_command_end * MS
    band = res.setup.settling_band * UM
    fig = Figure(figsize=(9.0, 11.0), layout="constrained")
    ax = fig.subplots(5, 1, sharex=True)
    a = ax[0]
    a.plot(t, h["head_error_m"] * UM, "k", lw=1.2, label="head error $e_F$")
    a.axhspan(-band, band, color="C2", alpha=0.2, label=f"±{band:g} µm band")
    a.set_ylabel("head error [µm]")
    a2 = a.twinx()
    a2.plot(t, h["head_rotation_rad"] * UM, color="C1", lw=0.9, alpha=0.8)
    a2.set_ylabel("head rotation [µrad]", color="C1")
    a.legend(loc="upper right", fontsize="small")
    ax[1].plot(t, h["joint_moment1_Nm"], label="joint 1")
    ax[1].plot(t, h["joint_moment2_Nm"], label="joint 2")
    ax[1].set_ylabel("joint moment [N·m]")
    if "F_By1_N" in h:
        ax[2].plot(t, h["F_By1_N"], label="$F_{By1}$ (carriage model)")
        ax[2].plot(t, h["F_By2_N"], label="$F_{By2}$ (carriage model)")
    ax[2].plot(t, h["actuator_force1_N"], ":", color="C0", lw=0.9, label="actuator 1")
    ax[2].plot(t, h["actuator_force2_N"], ":", color="C1", lw=0.9, label="actuator 2")
    ax[2].set_ylabel("driving force [N]")
    diff = h["F_By_difference_N"] if "F_By_difference_N" in h else h["drive_force_difference_N"]
    a3 = ax[2].twinx()
    a3.plot(t, diff, color="C3", lw=0.9)
    a3.set_ylabel("difference 1 − 2 [N]", color="C3")
    ax[3].plot(t, h["e1_m"] * UM, label="axis 1 tracking error $e_1$")
    ax[3].plot(t, h["e2_m"] * UM, label="axis 2 tracking error $e_2$")
    ax[3].plot(t, h["sync_error_m"] * UM, "k", lw=1.0, label="synchronous error $y_2 - y_1$")
    ax[3].set_ylabel("error [µm]")
    ax[4].plot(t, h["command_m"] * 1e3, "k", label="Y command g(t)")
    ax[4].set_ylabel("Y command [mm]")
    a4 = ax[4].twinx()
    a4.plot(t, h["head_x_m"] * 1e3, color="C4")
    a4.set_ylabel("head x [mm]", color="C4")
    ax[4].set_xlabel("time [ms]")
    for a in ax:
        a.axvline(t_end, color="0.5", ls="--", lw=0.8)
        a.grid(True, alpha=0.3)
    for a in ax[1:4]:
        a.legend(loc="upper right", fontsize="small")
    st = res.settling
    verdict = (f"settles in {st.time * MS:.2f} ms" if st.settled else "did not settle in the window")
    fig.suptitle((title + "\n" if title else "") + f"β = {_beta_text(res.beta)}: {verdict} "
                 f"(±{band:g} µm), peak |e_F| {res.peak('head_error_m') * UM:.1f} µm")
    return fig


def settling_figure(res: SimulationResult) -> Figure:
    """The head error after the command with the band and the settling time, and the spectrum
    of the residual vibration with the closed-loop modes and the FE modes (joints pinned at the
    carriages) marked."""
    h, t = res.histories, res.t
    t_end = res.setup.t_command_end
    band = res.setup.settling_band
    after = t >= t_end - 0.02 * (t[-1] - t_end)
    fig = Figure(figsize=(9.0, 7.0), layout="constrained")
    a, b = fig.subplots(2, 1)
    a.plot((t[after] - t_end) * MS, h["head_error_m"][after] * UM, "k", lw=1.1, label="$e_F$")
    a.axhspan(-band * UM, band * UM, color="C2", alpha=0.2, label=f"±{band * UM:g} µm")
    st = res.settling
    if st.settled and st.time > 0:
        a.axvline(st.time * MS, color="C3", ls="--", label=f"settled {st.time * MS:.2f} ms")
    a.set_xlabel("time after the command [ms]")
    a.set_ylabel("head error [µm]")
    a.set_title("settling" + ("" if st.settled else ": did NOT settle within the window"))
    a.grid(True, alpha=0.3)
    a.legend(fontsize="small")
    sig = h["head_error_m"][t >= t_end]
    if sig.size >= 16:
        x = (sig - sig.mean()) * np.hanning(sig.size)
        nfft = 1 << int(math.ceil(math.log2(sig.size * 8)))
        X = np.abs(np.fft.rfft(x, nfft))
        f = np.fft.rfftfreq(nfft, res.setup.servo.dt)
        keep = f <= min(2000.0, f[-1])
        b.semilogy(f[keep], X[keep] / max(X.max(), 1e-300), "k", lw=1.0, label="residual $e_F$ spectrum")
        for i, (fp, _) in enumerate(spectrum_peaks(sig, res.setup.servo.dt, 3, f_min=5.0)):
            b.axvline(fp, color="k", ls=":", lw=0.8, label="peaks" if i == 0 else None)
    for i, m in enumerate(res.modes[:4]):
        b.axvline(m["frequency_hz"], color="C0", ls="--", lw=1.0,
                  label="closed-loop modes" if i == 0 else None)
    for i, fz in enumerate(res.fe_frequencies_hz):
        b.axvline(fz, color="C3", ls="-.", lw=1.0, label="FE, joints pinned" if i == 0 else None)
    b.set_xlim(0, 2000)
    b.set_xlabel("frequency [Hz]")
    b.set_ylabel("relative amplitude")
    b.grid(True, which="both", alpha=0.3)
    b.legend(fontsize="small")
    return fig


def sweep_figure(sweep: SweepResult, title: str = "", settling_limit: float | None = None) -> Figure:
    """Peak head error, settling time, peak joint moment and peak driving-force difference
    against β (log axis); moves that did not settle are marked on the settling panel."""
    b = sweep.betas
    fig = Figure(figsize=(8.0, 10.0), layout="constrained")
    ax = fig.subplots(4, 1, sharex=True)
    ax[0].plot(b, sweep.column("peak_head_error_m") * UM, "o-", label="whole run")
    ax[0].plot(b, sweep.column("peak_head_error_after_move_m") * UM, "s--", label="after the move")
    ax[0].set_ylabel("peak |e_F| [µm]")
    st = sweep.column("settling_time_s")
    ax[1].plot(b, st * MS, "o-", color="k", label=f"into ±{sweep.setup.settling_band * UM:g} µm")
    bad = ~np.isfinite(st) & (sweep.column("stable") > 0)
    unstable = sweep.column("stable") == 0
    if unstable.any():
        for a in ax:
            for bu in b[unstable]:
                a.axvline(bu, color="C3", alpha=0.3, lw=2)
        ax[0].plot([], [], color="C3", alpha=0.3, lw=2, label="closed loop unstable")
    if bad.any():
        top = np.nanmax(st * MS) if np.isfinite(st).any() else 1.0
        ax[1].plot(b[bad], np.full(bad.sum(), top * 1.05), "x", color="C3", label="did not settle")
    if settling_limit is not None:
        ax[1].axhline(settling_limit * MS, color="C1", label=f"requirement ≤ {settling_limit * MS:g} ms")
    ax[1].set_ylabel("settling time [ms]")
    ax[2].plot(b, sweep.column("peak_joint_moment_Nm"), "o-")
    ax[2].set_ylabel("peak joint moment [N·m]")
    dF = sweep.column("peak_driving_force_difference_N")
    if np.isfinite(dF).any():
        ax[3].plot(b, dF, "o-", label="$F_{By}$, carriage model")
    ax[3].plot(b, sweep.column("peak_actuator_force_difference_N"), "s--", label="drive force (simulated)")
    ax[3].set_ylabel("peak force difference [N]")
    ax[3].set_xlabel(r"joint stiffness ratio $\beta = kl/6EI$")
    positive = b[b > 0]
    if positive.size >= 2 and positive.size == b.size:
        ax[0].set_xscale("log")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize="small")
    fig.suptitle((title + "\n" if title else "") + "the simulated move against the stiffness ratio")
    return fig


def simulation_figure_builders(res: SimulationResult, title: str = "") -> dict:
    """The figures of a simulated move by name (:data:`SIMULATION_FIGURES`), each as a function
    that draws it."""
    return {"time_histories": lambda: time_histories_figure(res, title), "settling": lambda: settling_figure(res)}


def simulation_figures(res: SimulationResult, title: str = "") -> dict[str, Figure]:
    """Every figure of a simulated move, drawn: name -> Figure."""
    return {name: build() for name, build in simulation_figure_builders(res, title).items()}


# the panels of a grid sweep's figure: column, axis label, scale to the axis's unit
GRID_SWEEP_PANELS = (("peak_head_error_m", "peak |e_F| [µm]", UM),
                     ("settling_time_s", "settling time [ms]", MS),
                     ("peak_joint_moment_Nm", "peak joint moment [N·m]", 1.0),
                     ("peak_driving_force_difference_N", "peak force difference [N]", 1.0))
MAX_LINES = 8   # lines per panel of a grid sweep at most (values of the second axis)


def _axis_label(name: str, column: str) -> str:
    return r"joint stiffness ratio $\beta = kl/6EI$" if name == "beta" else f"{name} ({column})"


def grid_sweep_figure(table, study, title: str = "", settling_limit: float | None = None) -> Figure:
    """The simulated move over a grid sweep (:class:`~flexmotion.gantry.grid_sweep.GridSweepStudy`):
    one panel per output (peak head error, settling time, peak joint moment, peak driving-force
    difference) against the first axis; with two or more axes one line per value of the second
    (at most :data:`MAX_LINES`, evenly picked), further axes held at their first value (said in
    the title). Points that failed (unstable loop, ...) are marked on the first axis.

    Parameters
    ----------
    table : pandas.DataFrame
        The sweep's table (one row per point, C order).
    study : GridSweepStudy
    title : str
    settling_limit : float, optional
        Settling-time requirement [s], drawn on its panel.

    Returns
    -------
    Figure
    """
    names = [n for n, _ in study.axes]
    cols = study.input_columns
    shape = study.shape
    x = np.asarray(study.axes[0][1], float)
    fig = Figure(figsize=(8.0, 10.0), layout="constrained")
    ax = fig.subplots(len(GRID_SWEEP_PANELS), 1, sharex=True)
    failed = table["failure"].astype(str).to_numpy() != ""

    def grid(col):
        return table[col].to_numpy(float).reshape(shape)

    index_rest = (0,) * max(0, len(shape) - 2)
    if len(shape) == 1:
        lines = [(None, slice(None))]
    else:
        n2 = shape[1]
        pick = sorted(set(np.linspace(0, n2 - 1, min(n2, MAX_LINES)).round().astype(int).tolist()))
        lines = [(j, (slice(None), j) + index_rest) for j in pick]
    fail_grid = failed.reshape(shape)
    for a, (col, label, scale) in zip(ax, GRID_SWEEP_PANELS, strict=True):
        values = grid(col) * scale
        for k, (j, sel) in enumerate(lines):
            lab = None if j is None else f"{names[1]} = {study.axes[1][1][j]:.4g}"
            a.plot(x, values[sel], "o-", ms=3, color=f"C{k % 10}", label=lab)
        a.set_ylabel(label)
    bad = fail_grid[lines[0][1]] if len(shape) == 1 else np.any([fail_grid[s] for _, s in lines], axis=0)
    if bad.any():
        for a in ax:
            for xb in x[bad]:
                a.axvline(xb, color="C3", alpha=0.25, lw=2)
        ax[0].plot([], [], color="C3", alpha=0.25, lw=2, label="a point failed (see sweep.json)")
    if settling_limit is not None:
        ax[1].axhline(settling_limit * MS, color="C1", label=f"requirement ≤ {settling_limit * MS:g} ms")
    ax[-1].set_xlabel(_axis_label(names[0], cols[0]))
    if x.size >= 2 and np.all(x > 0) and names[0] == "beta":
        ax[0].set_xscale("log")
    for a in ax:
        a.grid(True, which="both", alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize="small")
    held = ", ".join(f"{n} = {v[0]:.4g}" for n, v in study.axes[2:])
    sub = f"the simulated move over the grid ({' × '.join(map(str, shape))} points)"
    if held:
        sub += f"\nfurther axes at their first value: {held}"
    fig.suptitle((title + "\n" if title else "") + sub)
    return fig
