"""Writes a simulated move (``gantry simulate``) and a β sweep (``gantry sweep``): CSV time
histories or sweep rows, summary JSON and figures, all or nothing (:class:`OutputFolder`)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .. import __version__
from ..plots.gantry_dynamics import SIMULATION_FIGURES, SWEEP_FIGURES
from .provenance import RUN_FILE
from .writers import OutputFolder, dumps, write_csv

__all__ = ["GRID_SWEEP_FILES", "GRID_TABLE_FILE", "SIMULATE_FILES", "SWEEP_FILES", "grid_sweep_data",
           "grid_sweep_text", "write_grid_sweep_outputs", "TIMESERIES_COLUMNS", "simulation_summary", "simulation_text",
           "sweep_data", "sweep_text", "write_simulation_outputs", "write_sweep_outputs"]

SIMULATE_FILES = ("timeseries.csv", "summary.json", RUN_FILE) + tuple(f"{n}.png" for n in SIMULATION_FIGURES)
# the --beta sweep's files (a grid sweep's table, sweep.parquet, is removed by it: no stale table)
SWEEP_FILES = ("sweep.csv", "sweep.json", RUN_FILE, "sweep.parquet") + tuple(f"{n}.png" for n in SWEEP_FIGURES)
GRID_TABLE_FILE = "sweep.parquet"    # the study engine's {name}.parquet of GridSweepStudy
# a grid sweep's files besides its table (a --beta sweep's sweep.csv is removed: no stale rows)
GRID_SWEEP_FILES = ("sweep.json", "sweep.csv", RUN_FILE, "sweep.png")

# the column meanings and units, written into summary.json beside the CSV
TIMESERIES_COLUMNS = {
    "t_s": "time [s]",
    "command_m": "Y command g(t) of both axes [m]",
    "head_x_m": "head position f along the beam [m]",
    "head_error_m": "head position error e_F = H - g, Eqs. (5)-(6) [m]",
    "head_rotation_rad": "beam slope at the head (rotational error) [rad]",
    "e1_m": "joint 1 error y_c1 - g [m]",
    "e2_m": "joint 2 error y_c2 - g [m]",
    "sync_error_m": "synchronous error y_c2 - y_c1, Eq. (17) [m]",
    "joint_moment1_Nm": "joint 1 moment, sign of Eqs. (11)-(12), (16) [N*m]",
    "joint_moment2_Nm": "joint 2 moment [N*m]",
    "joint_force1_N": "force of carriage 1 on the beam, +y (cf. Eq. (13)) [N]",
    "joint_force2_N": "force of carriage 2 on the beam (cf. Eq. (14)) [N]",
    "drive_force1_N": "force of drive 1 on its carriage (screw or linear motor) [N]",
    "drive_force2_N": "force of drive 2 on its carriage [N]",
    "drive_force_difference_N": "drive_force1 - drive_force2 [N]",
    "actuator_force1_N": "actuator force of axis 1 (motor torque x 2 pi/lead) [N]",
    "actuator_force2_N": "actuator force of axis 2 [N]",
    "carriage_force1_N": "load force and Coulomb friction on carriage 1 [N]",
    "carriage_force2_N": "load force and Coulomb friction on carriage 2 [N]",
    "F_By1_N": "driving force F_By of carriage 1, Eqs. (18)-(22) with the simulated loads [N]",
    "F_By2_N": "driving force F_By of carriage 2 [N]",
    "F_By_difference_N": "F_By1 - F_By2 (cf. Eq. (24)) [N]",
}


def simulation_summary(res, csv_step: int | None = None) -> dict:
    """summary.json of a simulated move: the headline numbers, the full summary, the column
    meanings and the input it was made from."""
    s = res.summary()
    head = {k: s[k] for k in ("peak_head_error_m", "settling_time_s", "peak_joint_moment_Nm", "peak_sync_error_m")}
    names, _ = res.columns()
    return {"flexmotion_version": __version__, "title": res.title, **head, **s,
            "columns": {n: TIMESERIES_COLUMNS.get(n, "") for n in names},
            "csv_every_n_samples": res.csv_step if csv_step is None else csv_step, "input": res.inputs}


def write_simulation_outputs(res, out_dir: Path, progress=None, run=None) -> list[Path]:
    """timeseries.csv (every ``res.csv_step``-th sample), summary.json, the figures of
    :data:`SIMULATION_FIGURES` and (with ``run``, the run's record) run.json, all or none;
    returns the files written."""
    from ..plots import gantry_dynamics as gd
    summary = simulation_summary(res)
    out_dir = Path(out_dir)
    with OutputFolder(out_dir, managed=SIMULATE_FILES, run=run) as tmp:
        names, data = res.columns(res.csv_step)
        write_csv(tmp / "timeseries.csv", names, data)
        (tmp / "summary.json").write_text(dumps(summary) + "\n")
        for name, build in gd.simulation_figure_builders(res, res.title).items():
            if progress:
                progress(f"figure {name}.png")
            fig = build()
            fig.savefig(tmp / f"{name}.png", dpi=110)
            del fig
    files = ["timeseries.csv", "summary.json"] + ([RUN_FILE] if run is not None else []) \
        + [f"{n}.png" for n in SIMULATION_FIGURES]
    return [out_dir / f for f in files]


def sweep_data(sweep) -> dict:
    """sweep.json of a β sweep."""
    return {"flexmotion_version": __version__, "title": sweep.title, **sweep.summary(),
            "settling_time_limit_s": sweep.settling_time_limit, "input": sweep.inputs}


def write_sweep_outputs(sweep, out_dir: Path, run=None) -> list[Path]:
    """sweep.csv, sweep.json, sweep.png and (with ``run``, the run's record) run.json, all or
    none; returns the files written."""
    from ..plots.gantry_dynamics import sweep_figure
    data = sweep_data(sweep)
    out_dir = Path(out_dir)
    with OutputFolder(out_dir, managed=SWEEP_FILES, run=run) as tmp:
        names, rows = sweep.columns()
        write_csv(tmp / "sweep.csv", names, rows)
        (tmp / "sweep.json").write_text(dumps(data) + "\n")
        fig = sweep_figure(sweep, sweep.title, sweep.settling_time_limit)
        fig.savefig(tmp / "sweep.png", dpi=110)
        del fig
    files = ["sweep.csv", "sweep.json"] + ([RUN_FILE] if run is not None else []) + [f"{n}.png" for n in SWEEP_FIGURES]
    return [out_dir / f for f in files]


def grid_sweep_data(table, study, title: str = "", inputs: dict | None = None,
                    settling_limit: float | None = None, wall_time_s: float | None = None) -> dict:
    """sweep.json of a grid sweep: the axes (name, column, unit, values), the counts, the best
    point of each output, the failures, the column meanings and the input.

    Parameters
    ----------
    table : pandas.DataFrame
        One row per grid point (:class:`~flexmotion.gantry.grid_sweep.GridSweepStudy`).
    study : GridSweepStudy
    title : str
    inputs : dict, optional
        The validated input file.
    settling_limit : float, optional
        Settling-time requirement [s].
    wall_time_s : float, optional
        Of the run [s].

    Returns
    -------
    dict
    """
    from ..gantry.grid_sweep import best_points
    from ..gantry.montecarlo import CLOSED_FORM_OUTPUTS, SIMULATION_OUTPUTS
    fail = table["failure"].astype(str)
    failed = fail != ""
    counts = fail[failed].str.slice(0, 160).value_counts()
    settled = np.isfinite(table["settling_time_s"].to_numpy(float))
    meaning = {**CLOSED_FORM_OUTPUTS, **SIMULATION_OUTPUTS}
    out = {"flexmotion_version": __version__, "title": title, "fingerprint": study.fingerprint(),
           "axes": [{"name": p.name, "column": p.column, "unit": p.unit, "description": p.description,
                     "values": list(v)} for p, (_, v) in zip(study.parameters, study.axes, strict=True)],
           "order": "C (the last axis varies fastest); row i is sample i",
           "shape": list(study.shape), "n_points": int(len(table)), "n_failed": int(failed.sum()),
           "n_not_settled": int((~settled & ~failed).sum()),
           "failures": {str(k): int(v) for k, v in counts.head(10).items()},
           "best": best_points(table, study),
           "columns": {c: meaning.get(c, "") for c in study.output_columns},
           "closed_forms": study.closed_forms, "settling_band_m": study.case.dynamics.settling_band,
           "settling_time_limit_s": settling_limit, "wall_time_s": wall_time_s, "input": dict(inputs or {})}
    if study.closed_forms:
        out["meets_all"] = int(table["meets_all"].sum())
    return out


def write_grid_sweep_outputs(table, study, out_dir: Path, run=None, title: str = "", inputs: dict | None = None,
                             settling_limit: float | None = None, wall_time_s: float | None = None) -> list[Path]:
    """sweep.json, sweep.png and (with ``run``) run.json of a grid sweep, all or none, beside the
    engine's sweep.parquet (and sweep.parquet too when ``out_dir`` does not hold it); returns
    the files written. The arguments as :func:`grid_sweep_data`'s."""
    from ..plots.gantry_dynamics import grid_sweep_figure
    out_dir = Path(out_dir)
    data = grid_sweep_data(table, study, title, inputs, settling_limit, wall_time_s)
    write_table = not (out_dir / GRID_TABLE_FILE).exists()
    with OutputFolder(out_dir, managed=GRID_SWEEP_FILES, run=run) as tmp:
        if write_table:
            table.to_parquet(tmp / GRID_TABLE_FILE, index=False)
        (tmp / "sweep.json").write_text(dumps(data) + "\n")
        fig = grid_sweep_figure(table, study, title, settling_limit)
        fig.savefig(tmp / "sweep.png", dpi=110)
        del fig
    files = ["sweep.json"] + ([RUN_FILE] if run is not None else []) + ["sweep.png"] \
        + ([GRID_TABLE_FILE] if write_table else [])
    return [out_dir / f for f in files]


def grid_sweep_text(data: dict) -> str:
    """A few lines for the terminal from :func:`grid_sweep_data`."""
    axes = " x ".join(f"{a['name']} ({len(a['values'])})" for a in data["axes"])
    lines = [f"grid sweep over {axes}: {data['n_points']} points, {data['n_failed']} failed, "
             f"{data['n_not_settled']} not settled"]
    units = {"peak_head_error_m": (1e6, "um"), "settling_time_s": (1e3, "ms"), "peak_sync_error_m": (1e6, "um"),
             "head_error_cf_m": (1e6, "um")}
    for col, best in data["best"].items():
        if best is None:
            continue
        scale, unit = units.get(col, (1.0, col.rsplit("_", 1)[-1]))
        at = ", ".join(f"{a['column']} = {best[a['column']]:.4g}" for a in data["axes"])
        lines.append(f"  best {col}: {best['value'] * scale:.4g} {unit} at {at}")
    for msg, n in data["failures"].items():
        lines.append(f"  failed ({n}x): {msg}")
    return "\n".join(lines)


def simulation_text(res) -> str:
    """A few lines for the terminal."""
    s = res.summary()
    st = res.settling
    band = res.setup.settling_band * 1e6
    lines = [f"beta = {s['beta']:.4g} (joint stiffness {s['joint_stiffness_Nm_rad']:.4g} N*m/rad), "
             f"{res.t[-1]:.3g} s simulated in {res.wall_time_s:.3f} s ({s['n_states']} states)",
             f"  peak head error {s['peak_head_error_m'] * 1e6:.2f} um "
             f"(after the move {s['peak_head_error_after_move_m'] * 1e6:.2f} um)",
             f"  settling time into +-{band:g} um: {st.time * 1e3:.2f} ms" if st.settled else
             (f"  did NOT settle into +-{band:g} um: a steady error of {st.final_value * 1e6:.2f} um stays outside "
              "the band"
              if abs(st.final_value) > res.setup.settling_band else
              f"  did NOT settle into +-{band:g} um early in the {res.setup.move.t_after:g} s window "
              "(in its last quarter or not at all; lengthen t_after)"),
             f"  peak joint moment {s['peak_joint_moment_Nm']:.1f} N*m, peak synchronous error "
             f"{s['peak_sync_error_m'] * 1e6:.2f} um"]
    if "peak_driving_force_difference_N" in s:
        lines.append(f"  peak driving-force difference {s['peak_driving_force_difference_N']:.1f} N (carriage model)")
    if res.modes:
        m = res.modes[0]
        lines.append(f"  lowest closed-loop mode {m['frequency_hz']:.1f} Hz (damping {m['damping_ratio']:.3f}); "
                     f"FE fundamental with the joints pinned {s['fe_frequencies_hz'][0]:.1f} Hz")
    for n in res.notes:
        lines.append(f"  note: {n}")
    return "\n".join(lines)


def sweep_text(sweep) -> str:
    lines = ["beta        settling [ms]  peak e_F [um]  peak M [N*m]  peak dF_By [N]  peak sync [um]"]
    for r in sweep.rows:
        if not r["stable"]:
            lines.append(f"{r['beta']:<10.4g}  UNSTABLE closed loop")
            continue
        st = r["settling_time_s"]
        st_text = "not settled" if st is None else f"{st * 1e3:.2f}"
        dF = r["peak_driving_force_difference_N"]
        lines.append(f"{r['beta']:<10.4g}  {st_text:<13}  {r['peak_head_error_m'] * 1e6:<13.2f}  "
                     f"{r['peak_joint_moment_Nm']:<12.1f}  {'-' if math.isnan(dF) else f'{dF:.1f}':<14}  "
                     f"{r['peak_sync_error_m'] * 1e6:.2f}")
    for n in sweep.notes:
        lines.append(f"note: {n}")
    return "\n".join(lines)
