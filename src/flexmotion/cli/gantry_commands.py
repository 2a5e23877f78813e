"""``flexmotion gantry``: the dual-drive gantry commands."""

from __future__ import annotations

import sys
from pathlib import Path

import click
import numpy as np

from ..errors import InputError, SolverError
from .common import MAX_POSITIONS, check_count, current_run, destination, parse_beta


def _load(path: str):
    from ..io.gantry_config import load_gantry_config
    cfg = load_gantry_config(path)
    current_run().add_input("config", path)
    try:
        return cfg, cfg.gantry(), cfg.requirements_obj()
    except ValueError as exc:
        raise InputError(f"{path}: {exc}") from None



@click.group(short_help="Dual-drive gantry with compliant joints.")
def gantry():
    """Dual-drive gantry with compliant joints (Park et al., KSME Int. J. 17(4), 2003)."""


@gantry.command(short_help="Admissible window of the stiffness ratio beta (Fig. 10).")
@click.argument("file")
@click.option("--out", "out_dir", required=True, help="folder for design.json, report.md and figures")
@click.option("--quiet", is_flag=True, help="no progress messages")
def design(file, out_dir, quiet):
    """Fig. 10 design procedure: the admissible window of the stiffness ratio beta."""
    from ..gantry.study import run_design
    from ..io.gantry_output import study_to_dict, summary_table
    from ..io.gantry_report import write_design_outputs

    out = destination(out_dir)
    cfg, g, req = _load(file)
    progress = None if quiet else (lambda msg: click.echo(f"... {msg}", err=True))
    settling = None
    if req.settling_time_limit is not None:
        from ..gantry.dynamics import check_friction_step
        from ..gantry.sweep import SettlingCriterion
        settling = SettlingCriterion(_dynamic_setup(cfg, file, "requirements.settling_time_limit"))
        _run_dynamics(file, check_friction_step, settling.setup, settling.prep)
    study = _run_dynamics(file, run_design, g, req, cfg.analysis.design_beta, cfg.analysis.n_modes,
                          cfg.analysis.fe_elements, progress, settling)
    ref = cfg.reference.model_dump() if cfg.reference else None
    data = study_to_dict(study, cfg.model_dump(), ref)
    write_design_outputs(study, data, out, cfg, progress, run=current_run())
    click.echo(summary_table(study))
    click.echo(f"\nwrote {Path(out_dir) / 'design.json'}, report.md and figures")


@gantry.command(short_help="Natural frequencies against beta and head position.")
@click.argument("file")
@click.option("--beta", "betas", multiple=True, help="stiffness ratio (repeatable; default from the file)")
@click.option("--positions", default=5, show_default=True, help="number of head positions over the travel")
@click.option("--json", "as_json", is_flag=True, help="print JSON instead of a table")
def modes(file, betas, positions, as_json):
    """Natural frequencies against beta and head position: Eq. (1), exact, FE."""
    from ..gantry import closed_form as cf
    from ..gantry import fe
    from ..gantry.design import ClosedFormMethod
    from ..io.writers import dumps

    cfg, g, _ = _load(file)
    beta_list = [parse_beta(b) for b in betas] if betas else list(cfg.analysis.betas)
    check_count(positions, "--positions", 1, MAX_POSITIONS)
    n = cfg.analysis.n_modes
    xi = g.travel_grid(positions) if positions > 1 else np.array([sum(g.travel) / 2])
    f0 = ClosedFormMethod(g).clamped_fundamental_hz
    rows = []
    for b in beta_list:
        bare = [float(cf.natural_frequency(b, g.EI, g.beam.mass_per_length, g.length, k)) for k in range(1, n + 1)]
        fe_hz = [fe.frequencies(g.beam, b, g.head_mass, float(x), n, cfg.analysis.fe_elements).tolist() for x in xi]
        rows.append({"beta": b, "bare_exact_hz": bare, "harris_fundamental_hz": float(f0 * cf.harris_frequency_ratio(b)),
                     "fe_with_head_hz": fe_hz})
    if as_json:
        click.echo(dumps({"xi": xi.tolist(), "clamped_fundamental_with_head_hz": f0, "rows": rows}))
        return
    click.echo(f"clamped fundamental with head (worst position) f0 = {f0:.2f} Hz")
    head = "beta      bare (exact) [Hz]            Eq.(1) f1 [Hz]  " + "  ".join(f"FE xi={x:.3f} [Hz]" for x in xi)
    click.echo(head)
    for r in rows:
        bare = "/".join(f"{v:.1f}" for v in r["bare_exact_hz"])
        fes = "  ".join("/".join(f"{v:.1f}" for v in f) for f in r["fe_with_head_hz"])
        click.echo(f"{r['beta']:<8.4g}  {bare:<27}  {r['harris_fundamental_hz']:<14.1f}  {fes}")


@gantry.command(short_help="Head-error map over the travel at one beta (Eqs. 2-5).")
@click.argument("file")
@click.option("--beta", "beta", required=True, help="stiffness ratio beta = k l / (6 EI)")
@click.option("--positions", default=11, show_default=True, help="number of head positions over the travel")
@click.option("--json", "as_json", is_flag=True, help="print JSON instead of a table")
def error(file, beta, positions, as_json):
    """Head-error map over the travel at one beta: Eqs. (2)-(5) and Fig. 6."""
    from ..gantry import closed_form as cf
    from ..gantry import fe
    from ..gantry.design import ClosedFormMethod
    from ..io.writers import dumps

    cfg, g, req = _load(file)
    b = parse_beta(beta)
    check_count(positions, "--positions", 2, MAX_POSITIONS)
    xi = g.travel_grid(positions)
    w_a, P_a = g.inertia_loads(req.acceleration)
    d1, d2 = cf.influence_functions(xi, b)
    dm = cf.inertial_deflection(xi, b, w_a, P_a, g.length, g.EI)
    worst = cf.worst_head_error(xi, b, req.sync_error_normal, w_a, P_a, g.length, g.EI)
    rot = cf.rotational_error(xi, b, 0.0, req.sync_error_normal, g.length)
    e = req.sync_error_normal
    worst_fe = [fe.worst_head_error(g.beam, b, float(x), e, w_a, P_a) for x in xi]
    # the maximum over the whole travel, not just these table rows
    max_err = max(float(np.max(worst)), ClosedFormMethod(g).head_error(b, req))
    data = {"beta": b, "xi": xi, "delta_1": d1, "delta_2": d2, "inertial_deflection_m": dm,
            "worst_head_error_m": worst, "worst_head_error_fe_m": worst_fe,
            "rotation_at_sync_error_rad": rot, "sync_error_m": e, "acceleration_m_s2": req.acceleration,
            "max_head_error_m": max_err, "head_error_limit_m": req.head_error_limit}
    if as_json:
        click.echo(dumps(data))
        return
    click.echo(f"beta = {b:g}: synchronous error {e * 1e6:g} um, acceleration {req.acceleration:g} m/s^2")
    click.echo("xi      delta_1  delta_2  delta_m [um]  |e_F| worst [um]  FE [um]   rotation [urad]")
    for i, x in enumerate(xi):
        click.echo(f"{x:<6.3f}  {d1[i]:<7.4f}  {d2[i]:<7.4f}  {dm[i] * 1e6:<12.3f}  {worst[i] * 1e6:<16.3f}  "
                   f"{worst_fe[i] * 1e6:<8.3f}  {rot[i] * 1e6:.3f}")
    verdict = "meets" if max_err <= req.head_error_limit else "EXCEEDS"
    click.echo(f"max |e_F| over the travel = {max_err * 1e6:.3f} um: {verdict} the {req.head_error_limit * 1e6:g} um limit")


def _dynamic_setup(cfg, path: str, purpose: str):
    try:
        return cfg.dynamic_setup(purpose)
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None
    except ValueError as exc:
        raise InputError(f"{path}: {exc}") from None


def _run_dynamics(path: str, fun, *args):
    """Call a simulation, mapping its failures: an unstable loop or a self-locking carriage is
    a solver failure (exit 1), a friction law too steep for the sample time is bad input."""
    from ..gantry.dynamics import DynamicsError, FrictionStepError
    try:
        return fun(*args)
    except FrictionStepError as exc:
        raise InputError(f"{path}: {exc.key}: {exc}") from None
    except DynamicsError as exc:
        raise SolverError(f"simulation: {exc}") from None




@gantry.command("simulate", short_help="The file's [move] in time: errors, moments, forces.")
@click.argument("file")
@click.option("--out", "out_dir", required=True, help="folder for timeseries.csv, summary.json and figures")
@click.option("--beta", "beta", default=None, help="stiffness ratio (default: [dynamics] beta of the file)")
@click.option("--quiet", is_flag=True, help="no progress messages")
def gantry_simulate(file, out_dir, beta, quiet):
    """Simulate the file's [move] in time: head error, joint moments, driving forces, settling."""
    from ..gantry.dynamics import check_friction_step
    from ..gantry.dynamics import simulate as run
    from ..io.gantry_dynamics_output import simulation_text, write_simulation_outputs

    out = destination(out_dir)
    cfg, _, _ = _load(file)
    setup = _dynamic_setup(cfg, file, "gantry simulate")
    if beta is not None:
        b = parse_beta(beta)
    elif cfg.dynamics.beta is not None:
        b = cfg.dynamics.beta
    else:
        raise InputError("--beta: required (or give beta in the file's [dynamics] table)")
    step = 1
    if cfg.dynamics.output_step is not None:
        step = max(1, int(round(cfg.dynamics.output_step * setup.servo.sample_rate_hz)))
    progress = None if quiet else (lambda msg: click.echo(f"... {msg}", err=True))
    _run_dynamics(file, check_friction_step, setup)     # bad input before any output
    if progress:
        progress(f"simulating {setup.t_stop:.3g} s at beta = {b:.4g}")
    res = _run_dynamics(file, run, setup, b)
    write_simulation_outputs(res, cfg, out, step, progress, run=current_run())
    click.echo(simulation_text(res))
    click.echo(f"wrote {out / 'timeseries.csv'}, summary.json and figures")


@gantry.command("sweep", short_help="The simulated move over a range of beta.")
@click.argument("file")
@click.option("--beta", "beta_range", required=True, help="LO:HI:N: N values of beta (geometric if LO > 0)")
@click.option("--out", "out_dir", required=True, help="folder for sweep.csv, sweep.json and sweep.png")
@click.option("--quiet", is_flag=True, help="no progress bar")
def gantry_sweep(file, beta_range, out_dir, quiet):
    """The simulated move over a range of beta: settling time, peak head error, joint moment, force difference."""
    from ..gantry.sweep import beta_sweep, parse_beta_range
    from ..io.gantry_dynamics_output import sweep_text, write_sweep_outputs

    out = destination(out_dir)
    try:
        betas = parse_beta_range(beta_range)
    except ValueError as exc:
        raise InputError(f"--beta: {exc}") from None
    cfg, _, req = _load(file)
    setup = _dynamic_setup(cfg, file, "gantry sweep")
    from ..gantry.dynamics import check_friction_step
    _run_dynamics(file, check_friction_step, setup)
    if quiet:
        sweep = _run_dynamics(file, beta_sweep, setup, betas)
    else:
        with click.progressbar(length=len(betas), label="beta sweep", file=sys.stderr,
                               item_show_func=lambda b: None if b is None else f"beta = {b:.4g}") as bar:
            sweep = _run_dynamics(file, beta_sweep, setup, betas, lambda i, b: bar.update(1, b))
    write_sweep_outputs(sweep, cfg, out, req.settling_time_limit, run=current_run())
    click.echo(sweep_text(sweep))
    click.echo(f"wrote {out / 'sweep.csv'}, sweep.json and sweep.png ({len(betas)} moves in {sweep.wall_time_s:.2f} s)")


