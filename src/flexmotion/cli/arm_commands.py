"""``flexmotion arm``: the flexible-arm commands."""

from __future__ import annotations

import click

from ..errors import InputError, SolverError, Unconverged
from .common import current_run, destination, parse_angles, positive_option, wrote_line


@click.group(short_help="Planar n-link flexible robot arm.")
def arm():
    """Planar n-link flexible arm (Kim & Lee): model, simulation, inverse dynamics by optimal control."""


def _load_arm(path: str):
    from ..io.arm_config import load_arm
    case = load_arm(path)
    current_run().add_input("config", path)
    return case


@arm.command("rigid-torques", short_help="Rigid-model torques along the file's [move].")
@click.argument("file")
@click.option("--out", "out_file", required=True, help="CSV to write: t_s, tau1_Nm..tauN_Nm")
def rigid_torques_cmd(file, out_file):
    """Rigid-model inverse-dynamics torques for the file's [move] (Eqs. 3.1, 4.1-4.4)."""
    target = destination(out_file, folder=False)
    res = _load_arm(file).rigid_torques()
    res.save(target, run=current_run())
    s = res.summary()
    click.echo(f"wrote {out_file}: {s['samples']} samples, max |tau| = "
               + ", ".join(f"{v:.3f}" for v in s["max_torque_Nm"]) + " N*m")


@arm.command(short_help="Forward simulation under given joint torques.")
@click.argument("file")
@click.option("--torques", "torque_file", required=True,
              help="CSV with columns t_s, tau1_Nm..tauN_Nm (or t, tau1..tauN)")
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
    from ..arm.simulation import SimulationError
    from ..io.arm_config import load_torques

    out = destination(out_dir)
    case = _load_arm(file)
    n = case.model.n_joints
    t_s, tau_s = load_torques(torque_file, n)
    current_run().add_input("torques", torque_file)
    t_end = positive_option(t_end, "--t-end") or float(t_s[-1])
    if t_end <= 0:
        raise InputError(f"{torque_file}: the torques end at t = {t_s[-1]:g} s; give --t-end")
    dt_out = positive_option(dt_out, "--dt-out")
    q0_r = parse_angles(q0, n, "--q0") if q0 is not None else None
    try:
        res = case.simulate((t_s, tau_s), q0=q0_r, t_end=t_end, dt_out=dt_out, model=model_kind,
                            integrator=integrator, jit=jit)
    except SimulationError as exc:
        raise SolverError(f"simulation: {exc}") from None
    written = res.save(out, run=current_run())
    speed = t_end / max(res.wall_time_s, 1e-9)
    click.echo(f"simulated {t_end:g} s in {res.wall_time_s:.3f} s ({speed:.1f}x real time); "
               + wrote_line(out, written))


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
    from ..arm.shooting import ShootingCostError

    out = destination(out_dir)
    case = _load_arm(file)
    if case.move is None or case.settings is None:
        raise InputError(f"{file}: {'move' if case.move is None else 'ocp'}: required for arm solve")
    try:
        res = case.solve(method, verify=not no_verify, refine=False if no_verify or no_refine else None,
                         progress=None if quiet else (lambda message: click.echo(message, err=True)))
    except ShootingCostError as exc:
        raise SolverError(f"shooting: {exc}") from None
    sol = res.solution
    summary = res.summary()
    current_run().set_status(res.run_status(tolerance_required=not no_refine))
    written = res.save(out, run=current_run(), figures=not no_figures)
    v = summary.get("verification")
    line = (f"{sol.method}: {sol.status} after {sol.iterations} iterations, cost {sol.cost:.6g}, "
            f"residual {sol.residual:.2e}; solve {sol.solve_time_s:.3f} s, build {sol.build_time_s:.3f} s; "
            f"predicted tip error max {summary['tip_error_max_m'] * 1e6:.2f} um")
    click.echo(line)
    for w in summary["warnings"]:
        click.echo(f"flexmotion: warning: {w}", err=True)
    if v and "failed" not in v:
        o, n = v["optimised"]["open_loop"], v["non_optimised"]["open_loop"]
        click.echo(f"exact model, open loop, tip error during the move: optimised max "
                   f"{o['tip_error_max_m'] * 1e6:.2f} um (rms {o['tip_error_rms_m'] * 1e6:.2f}), rigid-model torques "
                   f"max {n['tip_error_max_m'] * 1e6:.2f} um "
                   f"(rms {n['tip_error_rms_m'] * 1e6:.2f})")
    refinement = summary.get("refinement")
    if refinement and refinement["iterations"]:
        steps = ", ".join(f"{s['verified_tip_error_max_m'] * 1e6:.3g}" for s in refinement["history"])
        kept = refinement["history"][refinement["kept"]]
        click.echo(f"refinement: {refinement['iterations']} corrections, exact-model tip error {steps} um "
                   f"({refinement['stopped']}; kept iteration {refinement['kept']}, whose target is shifted by up "
                   f"to {kept['target_shift_max_m'] * 1e6:.3g} um from the path to cancel the reduced model's error)")
    click.echo(wrote_line(out, written))
    if res.verification_error is not None:
        raise SolverError(f"verification: the forward simulation failed ({res.verification_error}); "
                          f"the solution is in {out}, its summary says verification failed")
    if not sol.converged:
        raise Unconverged(f"{sol.method} did not converge: {sol.status}, residual {sol.residual:.3e} "
                          f"after {sol.iterations} iterations; outputs in {out} are marked unconverged",
                          status=sol.status, residual=sol.residual)
    if _tolerance_missed(summary) and not no_refine:
        kept = refinement["history"][refinement["kept"]]["verified_tip_error_max_m"]
        raise Unconverged(f"refinement did not reach the tolerance: the exact-model tip error is {kept * 1e6:.3g} um "
                          f"against {refinement['tolerance_m'] * 1e6:.3g} um ({refinement['stopped']}); "
                          f"the best torques are in {out}, summary.json says so",
                          status=refinement["stopped"], residual=kept)


def _tolerance_missed(summary: dict) -> bool:
    """Whether the refinement ran for a tolerance and did not reach it."""
    r = summary.get("refinement")
    return bool(r) and r["tolerance_m"] is not None and not r["met"]
