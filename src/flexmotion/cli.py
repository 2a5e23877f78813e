"""The ``flexmotion`` command.

Bad input ends with a one-line message on stderr naming the field and the problem, and exit
status 2, with nothing written; so does an --out that cannot be written, found before any
computation. A solver that fails exits with status 1, one that does not converge with 3, an
interrupt (Ctrl-C) with 130. Every output folder gets a run.json (io/provenance.py).
"""

from __future__ import annotations

import math
import os
import sys
from pathlib import Path

# The matrices here are small (hundreds of DOFs): a threaded BLAS only contends for the cores,
# and on a busy 2-core machine it made an eigensolve 40x slower. Set before numpy loads.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import click  # noqa: E402
import numpy as np  # noqa: E402

from . import __version__
from .beam import BeamModelError
from .errors import InputError, SolverError, Unconverged
from .io.provenance import RunRecord, previous_run
from .io.writers import OutputError, check_destination


def _beta(text: str, name: str = "--beta") -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"{name}: not a number ({text!r})") from None
    if math.isnan(v):
        raise InputError(f"{name}: not a number ({text!r})")
    if v < 0:
        raise InputError(f"{name}: must be >= 0 (got {text!r})")
    return v


# head positions of a modes or error table: each is an FE solve per beta (about a millisecond)
MAX_POSITIONS = 10_000


def _check_count(value: int, name: str, lo: int, hi: int) -> None:
    if not lo <= value <= hi:
        raise InputError(f"{name}: must be in [{lo}, {hi}] (got {value})")


def _run() -> RunRecord:
    """The record of this run (made by main; a fresh one when the group is called directly)."""
    return click.get_current_context().ensure_object(RunRecord)


def _destination(out: str, folder: bool = True) -> Path:
    """--out, a folder (or a file): checked to be writable before any computation, so that a
    long run does not fail at its end (OutputError, exit 2), and remembered for the run."""
    path = Path(out)
    check_destination(path, folder=folder)
    _run().destination = path
    return path


def _load(path: str):
    from .io.gantry_config import load_gantry_config
    cfg = load_gantry_config(path)
    _run().add_input("config", path)
    try:
        return cfg, cfg.gantry(), cfg.requirements_obj()
    except ValueError as exc:
        raise InputError(f"{path}: {exc}") from None


@click.group()
@click.version_option(__version__, prog_name="flexmotion")
def cli():
    """Dynamics and design of flexible precision-motion machines."""


@cli.group(short_help="Dual-drive gantry with compliant joints.")
def gantry():
    """Dual-drive gantry with compliant joints (Park et al., KSME Int. J. 17(4), 2003)."""


@gantry.command(short_help="Admissible window of the stiffness ratio beta (Fig. 10).")
@click.argument("file")
@click.option("--out", "out_dir", required=True, help="folder for design.json, report.md and figures")
@click.option("--quiet", is_flag=True, help="no progress messages")
def design(file, out_dir, quiet):
    """Fig. 10 design procedure: the admissible window of the stiffness ratio beta."""
    from .io.gantry_output import study_to_dict, summary_table
    from .io.gantry_report import write_design_outputs
    from .gantry.study import run_design

    out = _destination(out_dir)
    cfg, g, req = _load(file)
    progress = None if quiet else (lambda msg: click.echo(f"... {msg}", err=True))
    settling = None
    if req.settling_time_limit is not None:
        from .gantry.sweep import SettlingCriterion
        from .gantry.dynamics import check_friction_step
        settling = SettlingCriterion(_dynamic_setup(cfg, file, "requirements.settling_time_limit"))
        _run_dynamics(file, check_friction_step, settling.setup, settling.prep)
    study = _run_dynamics(file, run_design, g, req, cfg.analysis.design_beta, cfg.analysis.n_modes,
                          cfg.analysis.fe_elements, progress, settling)
    ref = cfg.reference.model_dump() if cfg.reference else None
    data = study_to_dict(study, cfg.model_dump(), ref)
    write_design_outputs(study, data, out, cfg, progress, run=_run())
    click.echo(summary_table(study))
    click.echo(f"\nwrote {Path(out_dir) / 'design.json'}, report.md and figures")


@gantry.command(short_help="Natural frequencies against beta and head position.")
@click.argument("file")
@click.option("--beta", "betas", multiple=True, help="stiffness ratio (repeatable; default from the file)")
@click.option("--positions", default=5, show_default=True, help="number of head positions over the travel")
@click.option("--json", "as_json", is_flag=True, help="print JSON instead of a table")
def modes(file, betas, positions, as_json):
    """Natural frequencies against beta and head position: Eq. (1), exact, FE."""
    from .gantry import closed_form as cf
    from .gantry import fe
    from .gantry.design import ClosedFormMethod
    from .io.writers import dumps

    cfg, g, _ = _load(file)
    beta_list = [_beta(b) for b in betas] if betas else list(cfg.analysis.betas)
    _check_count(positions, "--positions", 1, MAX_POSITIONS)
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
    from .gantry import closed_form as cf
    from .gantry import fe
    from .gantry.design import ClosedFormMethod
    from .io.writers import dumps

    cfg, g, req = _load(file)
    b = _beta(beta)
    _check_count(positions, "--positions", 2, MAX_POSITIONS)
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
    from .gantry.dynamics import DynamicsError, FrictionStepError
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
    from .gantry.dynamics import check_friction_step, simulate as run
    from .io.gantry_dynamics_output import simulation_text, write_simulation_outputs

    out = _destination(out_dir)
    cfg, _, _ = _load(file)
    setup = _dynamic_setup(cfg, file, "gantry simulate")
    if beta is not None:
        b = _beta(beta)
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
    write_simulation_outputs(res, cfg, out, step, progress, run=_run())
    click.echo(simulation_text(res))
    click.echo(f"wrote {out / 'timeseries.csv'}, summary.json and figures")


@gantry.command("sweep", short_help="The simulated move over a range of beta.")
@click.argument("file")
@click.option("--beta", "beta_range", required=True, help="LO:HI:N: N values of beta (geometric if LO > 0)")
@click.option("--out", "out_dir", required=True, help="folder for sweep.csv, sweep.json and sweep.png")
@click.option("--quiet", is_flag=True, help="no progress bar")
def gantry_sweep(file, beta_range, out_dir, quiet):
    """The simulated move over a range of beta: settling time, peak head error, joint moment, force difference."""
    from .gantry.sweep import beta_sweep, parse_beta_range
    from .io.gantry_dynamics_output import sweep_text, write_sweep_outputs

    out = _destination(out_dir)
    try:
        betas = parse_beta_range(beta_range)
    except ValueError as exc:
        raise InputError(f"--beta: {exc}") from None
    cfg, _, req = _load(file)
    setup = _dynamic_setup(cfg, file, "gantry sweep")
    from .gantry.dynamics import check_friction_step
    _run_dynamics(file, check_friction_step, setup)
    if quiet:
        sweep = _run_dynamics(file, beta_sweep, setup, betas)
    else:
        with click.progressbar(length=len(betas), label="beta sweep", file=sys.stderr,
                               item_show_func=lambda b: None if b is None else f"beta = {b:.4g}") as bar:
            sweep = _run_dynamics(file, beta_sweep, setup, betas, lambda i, b: bar.update(1, b))
    write_sweep_outputs(sweep, cfg, out, req.settling_time_limit, run=_run())
    click.echo(sweep_text(sweep))
    click.echo(f"wrote {out / 'sweep.csv'}, sweep.json and sweep.png ({len(betas)} moves in {sweep.wall_time_s:.2f} s)")


@cli.group(short_help="Planar n-link flexible robot arm.")
def arm():
    """Planar n-link flexible arm (Kim & Lee): model, simulation, inverse dynamics by optimal control."""


def _load_arm(path: str):
    from .arm.model import ArmModel
    from .io.arm_config import load_arm_config
    cfg = load_arm_config(path)
    _run().add_input("config", path)
    return cfg, ArmModel(cfg.link_specs(), cfg.options())


def _angles(text: str, n: int, name: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"{name}: not a comma-separated list of numbers ({text!r})") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise InputError(f"{name}: need {n} finite angles, got {text!r}")
    return vals


def _positive_option(value, name: str) -> float | None:
    if value is None:
        return None
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{name}: must be > 0 (got {value!r})")
    return float(value)


@arm.command("rigid-torques", short_help="Rigid-model torques along the file's [move].")
@click.argument("file")
@click.option("--out", "out_file", required=True, help="CSV to write: t, tau1..tauN")
def rigid_torques_cmd(file, out_file):
    """Rigid-model inverse-dynamics torques for the file's [move] (Eqs. 3.1, 4.1-4.4)."""
    from .arm.trajectory import ReachError, rigid_motion, rigid_torques
    from .io.writers import OutputFile, write_csv

    target = _destination(out_file, folder=False)
    cfg, model = _load_arm(file)
    if cfg.move is None:
        raise InputError(f"{file}: move: required for rigid-torques")
    mv = cfg.move
    t = mv.output_grid()
    try:
        q, qd, qdd = rigid_motion(model, mv.path(), t, mv.ik_guess(model.n_joints), mv.resolution())
    except ReachError as exc:
        raise InputError(f"{file}: move: {exc}") from None
    tau = rigid_torques(model, q, qd, qdd)
    head = ["t"] + [f"tau{i + 1}" for i in range(model.n_joints)]
    with OutputFile(target, run=_run()) as tmp:
        write_csv(tmp, head, np.column_stack([t, tau]))
    click.echo(f"wrote {out_file}: {t.size} samples, max |tau| = "
               + ", ".join(f"{v:.3f}" for v in np.abs(tau).max(axis=0)) + " N*m")


@arm.command(short_help="Forward simulation under given joint torques.")
@click.argument("file")
@click.option("--torques", "torque_file", required=True, help="CSV with columns t, tau1..tauN")
@click.option("--out", "out_dir", required=True, help="folder for sim.csv and the figure")
@click.option("--q0", default=None, help="initial joint angles, comma-separated [rad]")
@click.option("--t-end", "t_end", type=float, default=None, help="end time [s] (default: last torque sample)")
@click.option("--dt-out", "dt_out", type=float, default=0.005, show_default=True, help="output step [s]")
@click.option("--integrator", type=click.Choice(["auto", "bdf", "adams"]), default="auto", show_default=True,
              help="CVODES BDF (stiff) or Adams (non-stiff); auto picks by the highest frequency")
@click.option("--jit", is_flag=True, help="compile the equations to C first (needs a C compiler; reduced model)")
@click.option("--model", "model_kind", type=click.Choice(["reduced", "exact"]), default="reduced", show_default=True,
              help="the reduced (assumed-modes) model of [model] or the geometrically exact one")
def simulate(file, torque_file, out_dir, q0, t_end, dt_out, integrator, jit, model_kind):
    """Forward simulation from rest in static equilibrium under the given torques."""
    from .arm.simulate import SimulationError, simulate as run
    from .arm.trajectory import ReachError, rigid_ik
    from .io.arm_config import load_torques
    from .io.provenance import RUN_FILE
    from .io.writers import OutputFolder, dumps, write_csv
    from .plots.arm import simulation_figure

    out = _destination(out_dir)
    cfg, model = _load_arm(file)
    t_s, tau_s = load_torques(torque_file, model.n_joints)
    _run().add_input("torques", torque_file)
    t_end = _positive_option(t_end, "--t-end") or float(t_s[-1])
    if t_end <= 0:
        raise InputError(f"{torque_file}: the torques end at t = {t_s[-1]:g} s; give --t-end")
    dt_out = _positive_option(dt_out, "--dt-out")
    if q0 is not None:
        q0_r = _angles(q0, model.n_joints, "--q0")
    elif cfg.model.q0 is not None:
        q0_r = list(cfg.model.q0)
    elif cfg.move is not None:
        try:
            start = cfg.move.path()(0.0)[0][0]      # the tip (and tool angle) at rest before the move
            q0_r = rigid_ik(model, start, cfg.move.ik_guess(model.n_joints)).tolist()
        except ReachError as exc:
            raise InputError(f"{file}: move.start: {exc}") from None
    else:   # no silent default pose: the arm would start wherever [0, 0, ...] puts it
        raise InputError(f"--q0: required, {file} has neither [move] (whose start gives q0) nor model.q0")
    try:
        if model_kind == "exact":
            from .arm.solve import RefineError, exact_counterpart
            try:
                exact = exact_counterpart(model)
            except RefineError as exc:
                raise InputError(f"{file}: {exc}") from None
            res = exact.simulate(t_s, tau_s, q0_r, t_end, dt_out)
        else:
            res = run(model, t_s, tau_s, q0_r, t_end, dt_out, integrator=integrator, jit=jit)
    except SimulationError as exc:
        raise SolverError(f"simulation: {exc}") from None
    head, data = res.columns()
    with OutputFolder(out, managed=("sim.csv", "sim.png", "sim.json", RUN_FILE), run=_run()) as tmp:
        write_csv(tmp / "sim.csv", head, data)
        simulation_figure(res, cfg.title).savefig(tmp / "sim.png", dpi=110)
        (tmp / "sim.json").write_text(dumps({"wall_time_s": res.wall_time_s, "t_end_s": t_end,
                                             "q0": q0_r, "tip_final_m": res.tip[-1], "stats": res.stats}) + "\n")
    click.echo(f"simulated {t_end:g} s in {res.wall_time_s:.3f} s ({t_end / max(res.wall_time_s, 1e-9):.1f}x real time); "
               f"wrote {out / 'sim.csv'} and sim.png")



@arm.command(short_help="Optimal joint trajectories and feed-forward torques.")
@click.argument("file")
@click.option("--method", type=click.Choice(["direct", "shooting"]), default=None,
              help="direct (Hermite-Simpson + Gauss-Newton SQP, fast) or shooting (the paper's); default [ocp].method")
@click.option("--out", "out_dir", required=True, help="folder for trajectory.csv, summary.json and the figures")
@click.option("--no-verify", is_flag=True, help="skip the exact-model simulations that check the torques "
              "(and the refinement)")
@click.option("--no-refine", is_flag=True, help="do not correct the torques until they hold in the exact model")
@click.option("--no-figures", is_flag=True, help="write no figures")
@click.option("--quiet", is_flag=True, help="no progress messages")
def solve(file, method, out_dir, no_verify, no_refine, no_figures, quiet):
    """Optimal joint trajectories and feed-forward torques for the file's [move] (Kim & Lee Sec. 3),
    verified in the geometrically exact model and, when the weights come from [ocp.tolerances],
    corrected until the exact model's tip meets the position tolerance."""
    from .arm.shooting import ShootingCostError
    from .arm.solve import RefineError, solve as run
    from .arm.trajectory import ReachError
    from .io.provenance import RUN_FILE
    from .io.writers import OutputFolder, dumps, write_csv

    out = _destination(out_dir)
    cfg, model = _load_arm(file)
    if cfg.move is None or cfg.ocp is None:
        raise InputError(f"{file}: {'move' if cfg.move is None else 'ocp'}: required for arm solve")
    try:
        res = run(cfg, model, method, verify=not no_verify, refine=False if no_verify or no_refine else None,
                  progress=None if quiet else (lambda message: click.echo(message, err=True)))
    except RefineError as exc:
        raise InputError(f"{file}: {exc}") from None
    except ReachError as exc:
        raise InputError(f"{file}: move: {exc}") from None
    except ShootingCostError as exc:
        raise SolverError(f"shooting: {exc}") from None
    sol = res.solution
    summary = res.summary()
    head, data = res.columns()
    figures = ("fig04_joint_displacement", "fig05_joint_velocity", "fig06_joint_acceleration", "fig07_joint_torque",
               "fig08_tip_path", "fig09_x_position", "fig10_x_velocity", "fig11_position_error",
               "fig12_velocity_error")
    marks = _unusable_marks(sol, head, data)
    _run().set_status("non_finite" if any(m.startswith("NOT FINITE") for m in marks) else
                      "unconverged" if not sol.converged else
                      "verification_failed" if res.verification_error is not None else
                      "tolerance_not_met" if _tolerance_missed(summary) and not no_refine
                      else "ok")
    managed = ("trajectory.csv", "summary.json", RUN_FILE) + tuple(f + ".png" for f in figures)
    with OutputFolder(out, managed=managed, run=_run()) as tmp:
        write_csv(tmp / "trajectory.csv", head, data, marks)
        (tmp / "summary.json").write_text(dumps(summary) + "\n")
        if not no_figures:
            _solve_figures(res, cfg.title, tmp)
    v = summary.get("verification")
    line = (f"{sol.method}: {sol.status} after {sol.iterations} iterations, cost {sol.cost:.6g}, "
            f"residual {sol.residual:.2e}; solve {sol.solve_time_s:.3f} s, build {sol.build_time_s:.3f} s; "
            f"predicted tip error max {summary['tip_error_max_m'] * 1e6:.2f} um")
    click.echo(line)
    for w in summary["warnings"]:
        click.echo(f"flexmotion: warning: {w}", err=True)
    if v and "failed" not in v:
        o, n = v["optimised"]["open_loop"], v["non_optimised"]["open_loop"]
        click.echo(f"exact model, open loop, tip error during the move: optimised max {o['tip_error_max_m'] * 1e6:.2f} um "
                   f"(rms {o['tip_error_rms_m'] * 1e6:.2f}), rigid-model torques max {n['tip_error_max_m'] * 1e6:.2f} um "
                   f"(rms {n['tip_error_rms_m'] * 1e6:.2f})")
    refinement = summary.get("refinement")
    if refinement and refinement["iterations"]:
        steps = ", ".join(f"{s['verified_tip_error_max_m'] * 1e6:.3g}" for s in refinement["history"])
        kept = refinement["history"][refinement["kept"]]
        click.echo(f"refinement: {refinement['iterations']} corrections, exact-model tip error {steps} um "
                   f"({refinement['stopped']}; kept iteration {refinement['kept']}, whose target is shifted by up "
                   f"to {kept['target_shift_max_m'] * 1e6:.3g} um from the path to cancel the reduced model's error)")
    click.echo(f"wrote {out / 'trajectory.csv'}, summary.json" + ("" if no_figures else " and the figures"))
    if res.verification_error is not None:
        raise SolverError(f"verification: the forward simulation failed ({res.verification_error}); "
                          f"the solution is in {out}, its summary says verification failed")
    if not sol.converged:
        raise Unconverged(f"{sol.method} did not converge: {sol.status}, residual {sol.residual:.3e} "
                          f"after {sol.iterations} iterations; outputs in {out} are marked unconverged")
    if _tolerance_missed(summary) and not no_refine:
        kept = refinement["history"][refinement["kept"]]["verified_tip_error_max_m"]
        raise Unconverged(f"refinement did not reach the tolerance: the exact-model tip error is {kept * 1e6:.3g} um "
                          f"against {refinement['tolerance_m'] * 1e6:.3g} um ({refinement['stopped']}); "
                          f"the best torques are in {out}, summary.json says so")


def _tolerance_missed(summary: dict) -> bool:
    """Whether the refinement ran for a tolerance and did not reach it."""
    r = summary.get("refinement")
    return bool(r) and r["tolerance_m"] is not None and not r["met"]


def _unusable_marks(sol, head: list[str], data) -> tuple[str, ...]:
    """The first lines of trajectory.csv when its numbers are not a solution to use."""
    marks = []
    if not sol.converged:
        marks.append(f"NOT CONVERGED: {sol.method} status {sol.status!r}, residual {sol.residual:.3e} "
                     f"after {sol.iterations} iterations; do not use these torques")
    bad = [name for name, ok in zip(head, np.isfinite(data).all(axis=0)) if not ok]
    if bad:
        marks.append(f"NOT FINITE: non-finite values in {', '.join(bad)}; do not use these torques")
    return tuple(marks)


def _solve_figures(res, title: str, folder: Path) -> None:
    import matplotlib.pyplot as plt
    from .plots.arm_ocp import solution_figures
    sims = None
    if res.verification is not None:
        path = res.ocp.path
        sims = {case: runs["open_loop"][1] for case, runs in res.verification.items()}
        sims["desired_fn"] = lambda t: tuple(v[:, :2] for v in path(t)[:2])     # the tip, not a tool angle
        sims["label"] = "exact model"
    for name, fig in solution_figures(res.histories, res.rigid, sims, title,
                                      unconverged=not res.solution.converged).items():
        fig.savefig(folder / f"{name}.png", dpi=110)
        plt.close(fig)


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _aborted(run: RunRecord) -> str:
    """The line after an interrupt: what --out holds now (its previous results, never half)."""
    dest = run.destination
    if dest is None:
        return "flexmotion: aborted"
    if run.written:
        return f"flexmotion: aborted after writing {dest}"
    if dest.is_file() or (dest.is_dir() and any(dest.iterdir())):
        before = (previous_run(dest) or {}).get("started") if dest.is_dir() else None
        since = f" (run.json: started {before})" if isinstance(before, str) else ""
        return f"flexmotion: aborted, nothing written: {dest} still holds the previous run's results{since}"
    return f"flexmotion: aborted, nothing written to {dest}"


def main(argv=None) -> int:
    """Entry point: maps input errors to exit status 2 with a one-line message."""
    argv = sys.argv[1:] if argv is None else [str(a) for a in argv]
    run = RunRecord(argv)
    try:
        cli.main(args=argv, prog_name="flexmotion", standalone_mode=False, obj=run)
    except OutputError as exc:
        click.echo(f"flexmotion: error: --out: {_one_line(exc)}", err=True)
        return 2
    except InputError as exc:
        click.echo(f"flexmotion: error: {_one_line(exc)}", err=True)
        return 2
    except click.exceptions.UsageError as exc:
        click.echo(f"flexmotion: error: {_one_line(exc.format_message())}", err=True)
        return 2
    except BeamModelError as exc:
        click.echo(f"flexmotion: solver failed: {_one_line(exc)}", err=True)
        return 1
    except SolverError as exc:
        click.echo(f"flexmotion: solver failed: {_one_line(exc)}", err=True)
        return 1
    except Unconverged as exc:
        click.echo(f"flexmotion: not converged: {_one_line(exc)}", err=True)
        return 3
    except (click.exceptions.Abort, KeyboardInterrupt):
        click.echo(_aborted(run), err=True)
        return 130
    except click.exceptions.Exit as exc:
        return exc.exit_code
    return 0


if __name__ == "__main__":
    sys.exit(main())
