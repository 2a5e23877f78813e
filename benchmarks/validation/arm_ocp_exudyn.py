"""Verify an optimised flexible-arm trajectory (`flexmotion arm solve`) in Exudyn, open loop.

    .venv/bin/python benchmarks/validation/arm_ocp_exudyn.py CONFIG.toml OUTDIR
        [--elements N] [--step H] [--t-end T] [--json FILE] [--skip-convergence] [--quiet]
    .venv/bin/python benchmarks/validation/arm_ocp_exudyn.py CONFIG.toml OUTDIR --write-rigid-sanity

A model checked only against itself proves little. This script takes the joint torques that
`flexmotion arm solve CONFIG.toml --out OUTDIR` wrote to OUTDIR/trajectory.csv (columns t_s,
q1_rad..qN_rad, dq1_rad_s.., ddq1_rad_s2.., e1_m..eM_m, tau1_Nm..tauN_Nm, tip_x_m, tip_y_m,
desired_tip_x_m, desired_tip_y_m on a uniform grid over the optimisation horizon [t0⁻, tf⁺], t_s
from 0; a CSV written before the units, t, q1.., tau1.., tip_x, tip_y, tipd_x, tipd_y, is read
too) and runs them through the geometrically exact
Exudyn arm of ``arm_exudyn.py``, open loop, from the CSV's first state (at rest, undeformed: the
static equilibrium (2.6) of Kim & Lee with zero gravity). It does the same with the paper's
"non-optimised" case of Fig. 8: the rigid-IK joint trajectory of the same desired path (Eq. (3.1))
with its rigid-model torques (Eq. (2.1) with q_e ≡ 0), on the same time grid, from its own
start. For both it reports the tip error against the desired path: max and RMS during the
motion [move.t0, move.t0 + move.duration], max before it, and the residual vibration after it
(max and RMS of |tip − end point| up to the end of the horizon, or of --t-end). It also compares
the flexmotion model with Exudyn under the same torques: the solver's own predicted tip (CSV
tip_x_m, tip_y_m) and flexmotion's forward simulation (the model-error part of the budget).

--write-rigid-sanity writes a synthetic OUTDIR/trajectory.csv instead of reading one: the
rigid-IK trajectory with e ≡ 0 and the rigid torques as tau, on the [move] grid (dt), and then
runs the check; both cases then coincide and the ratio is exactly 1 (a check of this script).

Exit status: 0 with the report; 2 with a one-line message for a missing or malformed input;
1 if Exudyn or flexmotion's integrator fails.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from arm_exudyn import simulate_exudyn  # noqa: E402

from flexmotion.io.arm_config import csv_rows, numeric_columns  # noqa: E402
from flexmotion.io.errors import InputError  # noqa: E402  (one line, exit status 2)

DEFAULT_ELEMENTS = 8          # quadratic elements per link (arm_exudyn.py's converged reference)
DEFAULT_STEP = 2.5e-4         # s
REST_TOL = 1e-6               # |dq(0)| [rad/s] and |e(0)| [m] that still count as "at rest, undeformed"
PATH_TOL = 1e-6               # |desired tip − path of [move]| [m] (the CSV has 12 digits)
FINE_STEP = 1e-3             # s: evaluation step of the simulated tips (at most)
AIM_RATIO = 20.0              # issue: optimised tip error during the motion <= 1/20 of non-optimised


class RunFailure(RuntimeError):
    """Exudyn or flexmotion's integrator failed: exit status 1."""


def _say(quiet, *args):
    if not quiet:
        print(*args, file=sys.stderr, flush=True)


# --------------------------------------------------------------------------------------------
# inputs
# --------------------------------------------------------------------------------------------

def load_config(path):
    """(cfg, model) for a two-link arm with a [move], zero gravity; InputError otherwise."""
    from flexmotion.arm.model import ArmModel
    from flexmotion.io.arm_config import load_arm_config
    if not Path(path).is_file():
        raise InputError(f"{path}: no such file")
    cfg = load_arm_config(path)
    if cfg.move is None:
        raise InputError(f"{path}: move: required (the desired path)")
    if len(cfg.links) != 2:
        raise InputError(f"{path}: links: the Exudyn reference is a two-link arm, the file has {len(cfg.links)}")
    if any(g != 0.0 for g in cfg.model.gravity):
        raise InputError(f"{path}: model.gravity: must be [0, 0] here (the Exudyn reference starts undeformed "
                         f"and has no gravity; got {list(cfg.model.gravity)})")
    return cfg, ArmModel(cfg.link_specs(), cfg.options())


# trajectory.csv's columns (flexmotion.arm.SolveResult.columns): the unit of each family, and the
# names written before the units (issue 11), when tipd_x, tipd_y held the desired tip position
UNITS = {"q": "_rad", "dq": "_rad_s", "ddq": "_rad_s2", "e": "_m", "tau": "_Nm"}
TIP = ("tip_x_m", "tip_y_m", "desired_tip_x_m", "desired_tip_y_m")
LEGACY_TIP = ("tip_x", "tip_y", "tipd_x", "tipd_y")


def trajectory_columns(n_joints, n_modes, legacy=False):
    """{"t": name, "q": [names], "dq", "ddq", "e", "tau", "tip": [x, y], "desired": [x, y]}: the
    columns of trajectory.csv for N joints and M modes, as written now (t_s, q1_rad, …) or, with
    ``legacy``, as written before the units (t, q1, …, tipd_x, tipd_y)."""
    groups = {"q": n_joints, "dq": n_joints, "ddq": n_joints, "e": n_modes, "tau": n_joints}
    names = {"t": "t" if legacy else "t_s"}
    for g, k in groups.items():
        names[g] = [f"{g}{i + 1}{'' if legacy else UNITS[g]}" for i in range(k)]
    tip = LEGACY_TIP if legacy else TIP
    names["tip"], names["desired"] = list(tip[:2]), list(tip[2:])
    return names


def _flat(names):
    return [names["t"]] + [n for g in ("q", "dq", "ddq", "e", "tau", "tip", "desired") for n in names[g]]


def _family(name):
    """("q", 3) for q3_rad (or the older q3), (None, None) for a column of no joint or mode family."""
    m = re.fullmatch(r"(q|dq|ddq|e|tau)(\d+)(_rad|_rad_s|_rad_s2|_m|_Nm)?", name)
    if m is None or m.group(3) not in (None, UNITS[m.group(1)]):
        return None, None
    return m.group(1), int(m.group(2))


def load_trajectory(path, n_joints, n_modes):
    """trajectory.csv as a dict of arrays: t (n_t,), q, dq, ddq, tau (n_t, N), e (n_t, M),
    tip, desired (n_t, 2); "names": the CSV's column names of each (:func:`trajectory_columns`).
    The current headers (t_s, q1_rad, …) or, for a CSV written before the units, the older
    ones (t, q1, …, tipd_x, tipd_y). Columns other than these families are ignored (and listed)."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file (run `flexmotion arm solve ... --out {path.parent}` first)")
    header, body = csv_rows(path)
    N, M = n_joints, n_modes
    legacy = "t_s" not in header and "t" in header
    names = trajectory_columns(N, M, legacy)
    need = _flat(names)
    for name in need:
        if name not in header:
            want = ("t, q1..q{N}, dq.., ddq.., e1..e{M}, tau1..tau{N}, tip_x, tip_y, tipd_x, tipd_y" if legacy else
                    "t_s, q1_rad..q{N}_rad, dq.._rad_s, ddq.._rad_s2, e1_m..e{M}_m, tau1_Nm..tau{N}_Nm, "
                    "tip_x_m, tip_y_m, desired_tip_x_m, desired_tip_y_m").format(N=N, M=M)
            raise InputError(f"{path}: column {name} is missing (the config has {N} joints and {M} modes; "
                             f"need {want})")
    for h in header:
        g, i = _family(h)
        if g is not None and h not in need:
            k = len(names[g])
            raise InputError(f"{path}: column {h}: the config has only {k} "
                             f"({'modes' if g == 'e' else 'joints'}); is it the CSV of another config?")
    extra = [h for h in header if h not in need]
    if len(body) < 2:
        raise InputError(f"{path}: fewer than two data rows")
    data, lines = numeric_columns(path, header, body, need)
    t = data[:, 0]
    if abs(t[0]) > 1e-9:
        raise InputError(f"{path}: line {lines[0]}, {names['t']}: the grid must start at 0 (got {t[0]:g})")
    out, o = {"t": t, "names": names, "extra_columns": extra, "path": str(path)}, 1
    for g in ("q", "dq", "ddq", "e", "tau", "tip", "desired"):
        k = len(names[g])
        out[g] = data[:, o:o + k]
        o += k
    return out


def load_summary(outdir):
    """summary.json as a dict, or None if absent; InputError if present but not a JSON object."""
    path = Path(outdir) / "summary.json"
    if not path.exists():
        return None
    try:
        data = json.loads(path.read_text(encoding="utf-8-sig"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(data, dict):
        raise InputError(f"{path}: expected a JSON object")
    return data


def _summary_line(summary):
    if summary is None:
        return "summary.json: none"
    keys = ("method", "status", "converged", "iterations", "cost", "residual", "solve_time_s")
    parts = [f"{k} = {summary[k]:.6g}" if isinstance(summary.get(k), float) else f"{k} = {summary[k]}"
             for k in keys if k in summary]
    return "summary.json: " + (", ".join(parts) if parts else "(no method/status/cost keys)")


def _solver_failed(summary):
    if summary is None:
        return False
    return summary.get("converged") is False or (isinstance(summary.get("status"), str)
                                                  and summary["status"] not in ("converged", "success", "ok"))


def desired_path(mv):
    """x̄(t) of [move]: a line, polyline or spline (flexmotion.io.arm_config.MoveConfig.path)."""
    return mv.path()


def rigid_case(model, mv, t):
    """The paper's non-optimised case on the grid t: the rigid joint motion (3.1) along the
    desired path of [move] and its rigid torques (2.1) with q_e ≡ 0."""
    from flexmotion.arm.trajectory import ReachError, rigid_joint_trajectory, rigid_torques
    x, xd, xdd = desired_path(mv)(t)
    try:
        q, qd, qdd = rigid_joint_trajectory(model, t, x, xd, xdd, mv.ik_guess(model.n_joints))
    except ReachError as exc:
        raise InputError(f"move: {exc}") from None
    return x, q, qd, qdd, rigid_torques(model, q, qd, qdd)


def check_trajectory(traj, model, mv, config_path):
    """The checks that make the comparison meaningful; returns notes (dict) for the report."""
    p, t, names = traj["path"], traj["t"], traj["names"]
    tf = mv.t0 + mv.duration
    if t[-1] < tf - 1e-9:
        raise InputError(f"{p}: {names['t']}: the grid ends at {t[-1]:g} s, before the move ends ({config_path}: "
                         f"move.t0 + move.duration = {tf:g} s)")
    dq0, e0 = np.abs(traj["dq"][0]).max(), np.abs(traj["e"][0]).max()
    if dq0 > REST_TOL:
        k = int(np.argmax(np.abs(traj["dq"][0])))
        raise InputError(f"{p}: first row, {names['dq'][k]} = {traj['dq'][0, k]:.3g} rad/s: the arm must start "
                         f"at rest (|dq| <= {REST_TOL:g})")
    if e0 > REST_TOL:
        k = int(np.argmax(np.abs(traj["e"][0])))
        raise InputError(f"{p}: first row, {names['e'][k]} = {traj['e'][0, k]:.3g} m: the start is deformed; "
                         f"with zero gravity the static equilibrium (2.6) is undeformed and the Exudyn arm "
                         f"starts so (need |e| <= {REST_TOL:g} m)")
    line = desired_path(mv)(t)[0]
    off = np.linalg.norm(traj["desired"] - line, axis=1)
    dpath = float(off.max())
    if dpath > PATH_TOL:
        k = int(np.argmax(off))
        raise InputError(f"{p}: {', '.join(names['desired'])}: at t = {t[k]:g} s the desired path is {dpath:.3g} m "
                         f"off the path of {config_path} [move]; is the CSV from another config?")
    q = np.hstack([traj["q"], traj["e"]])
    fk = model.tip.map(t.size)(q.T).full().T
    dfk = float(np.linalg.norm(fk - traj["tip"], axis=1).max())
    dt = np.diff(t)
    return {"dq0_max": float(dq0), "e0_max": float(e0), "desired_tip_vs_path_max_m": dpath,
            "tip_vs_forward_kinematics_max_m": dfk, "dt_s": float(np.median(dt)),
            "uniform": bool(np.ptp(dt) <= 1e-9 * max(1.0, float(np.median(dt))) + 1e-12)}


def write_rigid_sanity(outdir, model, mv):
    """A synthetic OUTDIR/trajectory.csv (+ summary.json): the rigid-IK trajectory, e ≡ 0 and the
    rigid torques, on the [move] grid of `flexmotion arm rigid-torques`."""
    from flexmotion.io.writers import write_csv
    outdir = Path(outdir)
    target = outdir / "trajectory.csv"
    if target.exists():
        raise InputError(f"{target}: exists; --write-rigid-sanity writes a new synthetic OUTDIR and does not overwrite")
    t = np.arange(0.0, mv.t0 + mv.duration + mv.t_after + 0.5 * mv.dt, mv.dt)
    x, q, qd, qdd, tau = rigid_case(model, mv, t)
    N, M = model.n_joints, model.n_elastic
    tip = model.tip.map(t.size)(np.hstack([q, np.zeros((t.size, M))]).T).full().T
    head = _flat(trajectory_columns(N, M))
    outdir.mkdir(parents=True, exist_ok=True)
    tmp = outdir / ".trajectory.csv.tmp"
    write_csv(tmp, head, np.column_stack([t, q, qd, qdd, np.zeros((t.size, M)), tau, tip, x]))
    tmp.replace(target)
    tmp = outdir / ".summary.json.tmp"
    tmp.write_text(json.dumps({"method": "rigid-sanity (synthetic: rigid IK, rigid torques)",
                               "converged": True, "cost": None}, indent=2) + "\n")
    tmp.replace(outdir / "summary.json")


# --------------------------------------------------------------------------------------------
# runs and figures
# --------------------------------------------------------------------------------------------

def _max_rms(t, d, sel):
    """Largest sample and time-weighted (trapezoid) RMS of d over the samples sel [m]."""
    if not sel.any():
        return 0.0, 0.0
    t, d = t[sel], d[sel]
    if t.size == 1:
        return float(d[0]), float(d[0])
    return float(d.max()), float(np.sqrt(np.trapezoid(d**2, t) / (t[-1] - t[0])))


def tip_errors(t, tip, desired, start, end, move):
    """Tip error figures [m] against the desired path (the definitions of
    flexmotion.arm.verify.tracking_figures): during the move, samples in [t0, tf], max and
    time-weighted RMS of |tip − x̄|; before it, max |tip − start| for t < t0; after it, the
    residual vibration, max and RMS of |tip − end| for t ≥ tf; and the max over the run."""
    t0, tf = move
    tip = np.asarray(tip)
    d = np.linalg.norm(tip - np.asarray(desired), axis=1)
    r_end = np.linalg.norm(tip - np.asarray(end), axis=1)
    r_start = np.linalg.norm(tip - np.asarray(start), axis=1)
    move_max, move_rms = _max_rms(t, d, (t >= t0 - 1e-12) & (t <= tf + 1e-12))
    after_max, after_rms = _max_rms(t, r_end, t >= tf - 1e-12)
    return {"move_max": move_max, "move_rms": move_rms, "before_max": _max_rms(t, r_start, t < t0 - 1e-12)[0],
            "after_max": after_max, "after_rms": after_rms, "all_max": float(d.max())}


def difference(t, a, b, move):
    """|a − b| [m] of two tip histories: during the move (max, RMS as above), after it (max), all (max)."""
    d = np.linalg.norm(np.asarray(a) - np.asarray(b), axis=1)
    move_max, move_rms = _max_rms(t, d, (t >= move[0] - 1e-12) & (t <= move[1] + 1e-12))
    return {"move_max": move_max, "move_rms": move_rms, "after_max": _max_rms(t, d, t >= move[1] - 1e-12)[0],
            "all_max": float(d.max())}


def run_exudyn_case(name, t_s, tau_s, q0, t_end, grid, links, n_el, step, quiet):
    _say(quiet, f"  Exudyn, {name}: {n_el} el./link, step {step * 1e3:g} ms, 0-{t_end:g} s ...")
    try:
        r = simulate_exudyn(t_s, tau_s, q0, t_end, None, n_el, step, links, grid=grid)
    except Exception as exc:  # exudyn.SolverError, RuntimeError from the C++ core
        raise RunFailure(f"Exudyn failed ({name}): {' '.join(str(exc).split())[:200]}") from None
    _say(quiet, f"    build {r.build_s:.2f} s, simulate {r.simulate_s:.2f} s")
    return r


def run_flexmotion_case(name, model, t_s, tau_s, q0, e0, t_end, dt_out, quiet):
    """flexmotion's forward simulation (CVODES) of the same torques: (t, tip (n_t, 2), wall s)."""
    from flexmotion.arm.simulation import SimulationError, simulate
    _say(quiet, f"  flexmotion simulate, {name} ...")
    t0 = time.perf_counter()
    try:
        res = simulate(model, t_s, tau_s, q0, t_end, dt_out, qe0=e0)
    except SimulationError as exc:
        raise RunFailure(f"flexmotion simulate failed ({name}): {exc}") from None
    wall = time.perf_counter() - t0
    _say(quiet, f"    {wall:.2f} s")
    return res.t, res.tip, wall


def _mm(x, w=9, d=4):
    return f"{x * 1e3:{w}.{d}f}"


def _ratio(a, b):
    return a / b if b > 0 else math.inf


def main(argv=None):
    try:
        return _main(argv)
    except InputError as exc:
        print(f"arm_ocp_exudyn: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    except RunFailure as exc:
        print(f"arm_ocp_exudyn: failed: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1


def _main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("config", metavar="CONFIG.toml", help="the arm TOML (links, [move]) the trajectory was solved for")
    ap.add_argument("outdir", metavar="OUTDIR", help="the folder `flexmotion arm solve --out` wrote (trajectory.csv)")
    ap.add_argument("--elements", type=int, default=DEFAULT_ELEMENTS,
                    help="quadratic Exudyn elements per link (default 8)")
    ap.add_argument("--step", type=float, default=DEFAULT_STEP, help="Exudyn time step [s] (default 2.5e-4)")
    ap.add_argument("--t-end", dest="t_end", type=float, default=None,
                    help="end of the runs [s] (default: end of the CSV horizon; torques held after the last sample)")
    ap.add_argument("--json", default=None, metavar="FILE", help="also write the figures as JSON")
    ap.add_argument("--skip-convergence", action="store_true",
                    help="skip the Exudyn convergence reruns of the optimised case (twice the elements, half the step)")
    ap.add_argument("--write-rigid-sanity", action="store_true",
                    help="write a synthetic OUTDIR/trajectory.csv (rigid IK, rigid torques) first, then check it")
    ap.add_argument("-q", "--quiet", action="store_true", help="no progress messages")
    args = ap.parse_args(argv)
    quiet = args.quiet
    if not 1 <= args.elements <= 200:
        raise InputError(f"--elements: must be 1..200 (got {args.elements})")
    if not (math.isfinite(args.step) and 0 < args.step <= 0.01):
        raise InputError(f"--step: must be in (0, 0.01] s (got {args.step!r})")
    if args.json and Path(args.json).is_dir():
        raise InputError(f"--json: {args.json!r} is a folder; give a file name")
    wall0 = time.perf_counter()

    cfg, model = load_config(args.config)
    mv = cfg.move
    links = cfg.link_specs()
    N, M = model.n_joints, model.n_elastic
    if args.write_rigid_sanity:
        write_rigid_sanity(args.outdir, model, mv)
        _say(quiet, f"wrote the synthetic rigid-torque trajectory to {Path(args.outdir) / 'trajectory.csv'}")
    traj = load_trajectory(Path(args.outdir) / "trajectory.csv", N, M)
    summary = load_summary(args.outdir)
    notes = check_trajectory(traj, model, mv, args.config)
    t = traj["t"]
    t_h = float(t[-1])                                   # end of the CSV horizon
    move = (mv.t0, mv.t0 + mv.duration)
    t_end = t_h
    if args.t_end is not None:
        if not (math.isfinite(args.t_end) and args.t_end > move[1]):
            raise InputError(f"--t-end: must be after the move ends at {move[1]:g} s (got {args.t_end!r})")
        t_end = float(args.t_end)
    dt = notes["dt_s"]
    start, end = np.asarray(mv.start, float), np.asarray(mv.end, float)
    # Evaluation times: flexmotion's output grid (step min(dt, 1 ms), so that the maxima between
    # coarse CSV samples are seen) merged with the CSV's own times up to t_end; Exudyn is
    # sampled at all of them, the desired path is the path of [move] (equal to the CSV's
    # desired tip, checked above), and each comparison uses the samples its sources have.
    dt_fine = min(dt, FINE_STEP)
    fm_grid = np.arange(0.0, t_end, dt_fine)
    fm_grid = np.append(fm_grid[fm_grid < t_end - 1e-9 * dt_fine], t_end)   # as flexmotion's simulate
    n_csv = int(np.count_nonzero(t <= t_end + 1e-12))
    both = np.concatenate([fm_grid, t[:n_csv]])
    order = np.argsort(both, kind="stable")
    grid = both[order]
    is_fm, is_csv = order < fm_grid.size, order >= fm_grid.size
    desired = desired_path(mv)(grid)[0]

    print(f"config: {args.config} ({cfg.title}); trajectory: {traj['path']}")
    print(_summary_line(summary))
    if _solver_failed(summary):
        print("WARNING: summary.json says the solver did not converge; the figures below are of a non-converged result")
    print(f"grid: {t.size} samples, dt = {dt * 1e3:g} ms{'' if notes['uniform'] else ' (NOT uniform)'}, "
          f"horizon 0-{t_h:g} s; move {move[0]:g}-{move[1]:g} s; runs to {t_end:g} s")
    if traj["extra_columns"]:
        print(f"ignored columns: {', '.join(traj['extra_columns'])}")
    if notes["tip_vs_forward_kinematics_max_m"] > 1e-6:
        print(f"WARNING: the CSV's {', '.join(traj['names']['tip'])} differ from the model's forward kinematics "
              f"of its q, e by up to {notes['tip_vs_forward_kinematics_max_m'] * 1e3:.4f} mm")
    opt = cfg.options()
    if opt.damping_ratio or opt.rayleigh:
        print("NOTE: the config has structural damping; the Exudyn reference is undamped (the residual vibration "
              "there is an upper bound)")

    # ---- the two torque histories -----------------------------------------------------------------
    _say(quiet, "rigid IK and rigid torques on the CSV grid ...")
    _, q_rig, _, _, tau_rig = rigid_case(model, mv, t)
    q0_opt, q0_rig = traj["q"][0], q_rig[0]
    print(f"start: optimised q = ({', '.join(f'{v:.6f}' for v in q0_opt)}) rad, max |e| = {notes['e0_max']:.2g} m; "
          f"rigid IK q* = ({', '.join(f'{v:.6f}' for v in q0_rig)}) rad; at rest, undeformed, no gravity")
    print(f"torques: optimised max |tau| = {', '.join(f'{v:.4f}' for v in np.abs(traj['tau']).max(0))} N*m; "
          f"rigid max |tau| = {', '.join(f'{v:.4f}' for v in np.abs(tau_rig).max(0))} N*m; "
          f"max |tau - tau_rigid| = {', '.join(f'{v:.4f}' for v in np.abs(traj['tau'] - tau_rig).max(0))} N*m")

    # ---- runs ---------------------------------------------------------------------------------------
    ne, h = args.elements, args.step
    ex_opt = run_exudyn_case("optimised torques", t, traj["tau"], q0_opt, t_end, grid, links, ne, h, quiet)
    ex_rig = run_exudyn_case("rigid torques", t, tau_rig, q0_rig, t_end, grid, links, ne, h, quiet)
    fm_t, fm_opt, fm_opt_s = run_flexmotion_case("optimised torques", model, t, traj["tau"], q0_opt, traj["e"][0],
                                                 t_end, dt_fine, quiet)
    _, fm_rig, fm_rig_s = run_flexmotion_case("rigid torques", model, t, tau_rig, q0_rig, np.zeros(M), t_end,
                                              dt_fine, quiet)
    if fm_t.size != fm_grid.size or not np.allclose(fm_t, fm_grid, rtol=0, atol=1e-9):
        raise RunFailure("flexmotion simulate returned another output grid than expected")
    tg, tf_, tc = grid[is_fm], grid, grid[is_csv]
    ex_opt_fm, ex_rig_fm, ex_opt_csv = ex_opt.tip[is_fm], ex_rig.tip[is_fm], ex_opt.tip[is_csv]
    tip_csv, des_csv = traj["tip"][:n_csv], traj["desired"][:n_csv]
    err = {
        "optimised": {"exudyn": tip_errors(tf_, ex_opt.tip, desired, start, end, move),
                      "flexmotion_simulate": tip_errors(tg, fm_opt, desired[is_fm], start, end, move),
                      "solver_prediction": tip_errors(tc, tip_csv, des_csv, start, end, move)},
        "non_optimised": {"exudyn": tip_errors(tf_, ex_rig.tip, desired, start, end, move),
                          "flexmotion_simulate": tip_errors(tg, fm_rig, desired[is_fm], start, end, move)},
    }
    model_err = {
        "optimised_solver_prediction": difference(tc, tip_csv, ex_opt_csv, move),
        "optimised_flexmotion_simulate": difference(tg, fm_opt, ex_opt_fm, move),
        "non_optimised_flexmotion_simulate": difference(tg, fm_rig, ex_rig_fm, move),
    }
    eo, er = err["optimised"]["exudyn"], err["non_optimised"]["exudyn"]
    ratios = {k: _ratio(er[k], eo[k]) for k in ("move_max", "move_rms", "after_max", "after_rms")}
    fo, fr = err["optimised"]["flexmotion_simulate"], err["non_optimised"]["flexmotion_simulate"]
    ratios_fm = {k: _ratio(fr[k], fo[k]) for k in ("move_max", "move_rms", "after_max", "after_rms")}

    conv = None
    if not args.skip_convergence:
        conv = {}
        for key, n2, h2 in (("elements x2", 2 * ne, h), ("step /2", ne, h / 2)):
            r = run_exudyn_case(f"optimised torques, {key}", t, traj["tau"], q0_opt, t_end, grid, links, n2, h2, quiet)
            e2 = tip_errors(grid, r.tip, desired, start, end, move)
            d = difference(grid, r.tip, ex_opt.tip, move)
            conv[key] = {"elements": n2, "step_s": h2, "tip_errors": e2, "change_vs_reference": d}

    # ---- report --------------------------------------------------------------------------------------
    print(f"\nExudyn reference: geometrically exact 2D beams, {ne} quadratic el./link, generalized-alpha, "
          f"step {h * 1e3:g} ms; open loop, torques linear between the CSV samples")
    print(f"\ntip error against the desired path [mm]; move = {move[0]:g}-{move[1]:g} s (|tip - desired|, max and "
          f"time-weighted RMS), before = 0-{move[0]:g} s (|tip - start|), after = {move[1]:g}-{t_end:g} s (residual "
          f"vibration, |tip - end|); Exudyn and flexmotion sampled every {dt_fine * 1e3:g} ms and at the CSV times")
    head = (f"  {'case':14s} {'tip from':34s} {'move max':>9s} {'move RMS':>9s} {'before max':>10s} "
            f"{'after max':>9s} {'after RMS':>9s}")
    print(head)

    def row(case, src, e):
        print(f"  {case:14s} {src:34s} {_mm(e['move_max'])} {_mm(e['move_rms'])} {_mm(e['before_max'], 10)} "
              f"{_mm(e['after_max'])} {_mm(e['after_rms'])}")

    row("optimised", "Exudyn (open loop)  <- counts", eo)
    row("", "flexmotion simulate (open loop)", fo)
    row("", f"solver's prediction (CSV, to {t_h:g} s)", err["optimised"]["solver_prediction"])
    row("non-optimised", "Exudyn (open loop)", er)
    row("", "flexmotion simulate (open loop)", fr)

    def ratio_line(label, r):
        return (f"  {label}: move max x{r['move_max']:.3g}, move RMS x{r['move_rms']:.3g}, "
                f"after max x{r['after_max']:.3g}, after RMS x{r['after_rms']:.3g}")

    print("\nratio non-optimised / optimised")
    print(ratio_line("Exudyn    ", ratios))
    print(ratio_line("flexmotion", ratios_fm))
    aim = ratios["move_max"] >= AIM_RATIO
    print(f"  aim (issue, examples/arm_precise.toml): optimised move max <= 1/{AIM_RATIO:g} of non-optimised, "
          f"in Exudyn: {'MET' if aim else 'NOT met'} (x{ratios['move_max']:.3g})")

    print("\nmodel error: flexmotion vs Exudyn under the same torques, |tip_flexmotion - tip_Exudyn| [mm]")
    print(f"  {'':48s} {'move max':>9s} {'move RMS':>9s} {'after max':>9s} {'all max':>9s}")
    for key, label in (("optimised_solver_prediction", f"optimised, solver's prediction (CSV, to {t_h:g} s)"),
                       ("optimised_flexmotion_simulate", "optimised, flexmotion simulate"),
                       ("non_optimised_flexmotion_simulate", "non-optimised, flexmotion simulate")):
        d = model_err[key]
        print(f"  {label:48s} {_mm(d['move_max'])} {_mm(d['move_rms'])} {_mm(d['after_max'])} {_mm(d['all_max'])}")

    if conv:
        print("\nExudyn convergence, optimised case: the reference rerun finer [um]")
        for key, c in conv.items():
            d, e2 = c["change_vs_reference"], c["tip_errors"]
            print(f"  {key:12s} ({c['elements']:3d} el./link, {c['step_s'] * 1e3:5.3f} ms): tip moves by max "
                  f"{d['move_max'] * 1e6:7.3f} during the move, {d['all_max'] * 1e6:7.3f} over the run; "
                  f"move max error {eo['move_max'] * 1e6:.3f} -> {e2['move_max'] * 1e6:.3f}, "
                  f"after max {eo['after_max'] * 1e6:.3f} -> {e2['after_max'] * 1e6:.3f}")

    wall = time.perf_counter() - wall0
    exu_s = ex_opt.build_s + ex_opt.simulate_s + ex_rig.build_s + ex_rig.simulate_s
    print(f"\nwall time {wall:.1f} s (Exudyn {exu_s:.1f} s, flexmotion simulate {fm_opt_s + fm_rig_s:.1f} s)")

    if args.json:
        report = {"config": str(args.config), "trajectory": traj["path"], "summary": summary,
                  "exudyn": {"elements_per_link": ne, "step_s": h, "solver": "generalized-alpha rho_inf 0.9"},
                  "grid": {"n": int(t.size), "dt_s": dt, "uniform": notes["uniform"], "horizon_s": t_h,
                           "t_end_s": t_end},
                  "move_s": list(move), "checks": notes,
                  "start": {"q_optimised": q0_opt, "q_rigid": q0_rig},
                  "tip_error_m": err, "ratio_non_optimised_over_optimised": {"exudyn": ratios, "flexmotion": ratios_fm},
                  "aim": {"ratio_required": AIM_RATIO, "met": bool(aim)},
                  "model_error_m": model_err, "convergence": conv, "wall_time_s": wall}
        from flexmotion.io.writers import dumps
        target = Path(args.json)
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(f".{target.name}.tmp")
        tmp.write_text(dumps(report) + "\n")
        os.replace(tmp, target)
        print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
