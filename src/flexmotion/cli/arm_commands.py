"""``flexmotion arm``: the flexible-arm commands."""

from __future__ import annotations

from pathlib import Path

import click
import numpy as np

from ..errors import InputError, SolverError, Unconverged
from .common import current_run, destination, parse_angles, positive_option


@click.group(short_help="Planar n-link flexible robot arm.")
def arm():
    """Planar n-link flexible arm (Kim & Lee): model, simulation, inverse dynamics by optimal control."""


def _load_arm(path: str):
    from ..arm.model import ArmModel
    from ..io.arm_config import load_arm_config
    cfg = load_arm_config(path)
    current_run().add_input("config", path)
    return cfg, ArmModel(cfg.link_specs(), cfg.options())



@arm.command("rigid-torques", short_help="Rigid-model torques along the file's [move].")
@click.argument("file")
@click.option("--out", "out_file", required=True, help="CSV to write: t, tau1..tauN")
def rigid_torques_cmd(file, out_file):
    """Rigid-model inverse-dynamics torques for the file's [move] (Eqs. 3.1, 4.1-4.4)."""
    from ..arm.trajectory import ReachError, rigid_motion, rigid_torques
    from ..io.writers import OutputFile, write_csv

    target = destination(out_file, folder=False)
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
    with OutputFile(target, run=current_run()) as tmp:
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
    from ..arm.simulate import SimulationError
    from ..arm.simulate import simulate as run
    from ..arm.trajectory import ReachError, rigid_ik
    from ..io.arm_config import load_torques
    from ..io.provenance import RUN_FILE
    from ..io.writers import OutputFolder, dumps, write_csv
    from ..plots.arm import simulation_figure

    out = destination(out_dir)
    cfg, model = _load_arm(file)
    t_s, tau_s = load_torques(torque_file, model.n_joints)
    current_run().add_input("torques", torque_file)
    t_end = positive_option(t_end, "--t-end") or float(t_s[-1])
    if t_end <= 0:
        raise InputError(f"{torque_file}: the torques end at t = {t_s[-1]:g} s; give --t-end")
    dt_out = positive_option(dt_out, "--dt-out")
    if q0 is not None:
        q0_r = parse_angles(q0, model.n_joints, "--q0")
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
            from ..arm.solve import RefineError, exact_counterpart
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
    with OutputFolder(out, managed=("sim.csv", "sim.png", "sim.json", RUN_FILE), run=current_run()) as tmp:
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
    from ..arm.shooting import ShootingCostError
    from ..arm.solve import RefineError
    from ..arm.solve import solve as run
    from ..arm.trajectory import ReachError
    from ..io.provenance import RUN_FILE
    from ..io.writers import OutputFolder, dumps, write_csv

    out = destination(out_dir)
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
    current_run().set_status("non_finite" if any(m.startswith("NOT FINITE") for m in marks) else
                      "unconverged" if not sol.converged else
                      "verification_failed" if res.verification_error is not None else
                      "tolerance_not_met" if _tolerance_missed(summary) and not no_refine
                      else "ok")
    managed = ("trajectory.csv", "summary.json", RUN_FILE) + tuple(f + ".png" for f in figures)
    with OutputFolder(out, managed=managed, run=current_run()) as tmp:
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

    from ..plots.arm_ocp import solution_figures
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

