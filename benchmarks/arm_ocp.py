"""Inverse dynamics by optimal control, the paper's case (examples/arm_paper.toml: Table 1,
0.5 m line in 1 s, A = 1000, B = 1): the fast ``direct`` method against the paper's
``shooting`` method and against IPOPT on the same transcription, all in one run.

    .venv/bin/python benchmarks/arm_ocp.py [--config FILE] [--repeat N] [--skip-shooting] [--skip-ipopt]

Prints:
- cold runs, each in a fresh process: model, problem and solver build (C generation and
  compilation included) and the first solve, with an empty build cache and with the cached
  build reused;
- in this process: ``direct`` solve time (best of N) from the default start (the rigid-IK
  motion), and warm-started from the solution of a neighbouring problem (weights × 1.1);
- ``shooting`` build and solve time and the ratio to ``direct``; IPOPT (exact Hessian) on an
  independent symbolic writing of the same Hermite–Simpson NLP, and its ratio;
- iterations, final costs, their agreement and the predicted tip errors.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import dataclasses
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

COLD = r"""
import os, sys, time, json
t0 = time.perf_counter()
from flexmotion.io.arm_config import load_arm
from flexmotion.arm.methods import make_method
t_import = time.perf_counter()
problem = load_arm(sys.argv[1]).problem()
ocp = problem.ocp()
t_model = time.perf_counter()
solver = make_method("direct", ocp, problem.options_for("direct"))
t_solver = time.perf_counter()
sol = solver.solve()
t_solve = time.perf_counter()
print(json.dumps({"import": t_import - t0, "model": t_model - t_import, "solver": t_solver - t_model,
                  "solve": t_solve - t_solver, "total": t_solve - t0, "reused": solver.solver.reused_build,
                  "iterations": sol.iterations, "cost": float(sol.cost), "status": sol.status}))
"""


def cold_run(config: Path, cache: Path) -> dict:
    env = dict(os.environ, FLEXMOTION_CACHE=str(cache))
    out = subprocess.run([sys.executable, "-c", COLD, str(config)], env=env, capture_output=True, text=True,
                         check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def best(fn, repeat):
    times, result = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - t)
    return min(times), result


def tip_error(ocp, sol):
    H = ocp.evaluate(sol.t, sol.x, sol.u)
    inside = (sol.t >= ocp.path.t0) & (sol.t <= ocp.path.tf)
    return float(np.linalg.norm(H["tip"] - H["desired"], axis=1)[inside].max())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(ROOT / "examples" / "arm_paper.toml"))
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--skip-shooting", action="store_true")
    ap.add_argument("--skip-ipopt", action="store_true")
    args = ap.parse_args(argv)

    from flexmotion.arm.methods import make_method
    from flexmotion.arm.ocp import ArmOCP, interpolate
    from flexmotion.io.arm_config import load_arm

    config = Path(args.config)
    print(f"case: {config}")
    with tempfile.TemporaryDirectory() as empty:
        c0 = cold_run(config, Path(empty))
        c1 = cold_run(config, Path(empty))
    for name, c in (("cold run, empty build cache", c0), ("cold run, cached build     ", c1)):
        print(f"{name}: total {c['total']:.2f} s = imports {c['import']:.2f} + model {c['model']:.2f} "
              f"+ solver build {c['solver']:.2f} (reused: {c['reused']}) + solve {c['solve']:.3f} s "
              f"({c['iterations']} iterations, {c['status']})")
    print(f"  without the imports (the ≤ 3 s target): {c0['total'] - c0['import']:.2f} s empty cache, "
          f"{c1['total'] - c1['import']:.2f} s cached")

    t = time.perf_counter()
    problem = load_arm(config).problem()
    model, ocp = problem.model, problem.ocp()
    t_model = time.perf_counter() - t
    t = time.perf_counter()
    method = make_method("direct", ocp, problem.options_for("direct"))
    direct = method.solver          # the DirectSolver: its grid and build
    t_direct_build = time.perf_counter() - t
    first = time.perf_counter()
    sol_d = method.solve()
    first = time.perf_counter() - first
    warm, sol_d = best(lambda: method.solve(), args.repeat)
    # warm start: the solution of the same problem with weights 10 % higher
    w = ocp.weights
    near = ArmOCP(model, ocp.path, dataclasses.replace(w, position=tuple(1.1 * v for v in w.position),
                                                        velocity=tuple(1.1 * v for v in w.velocity)),
                  ocp.t_start, ocp.t_end, ocp.elbow_guess)
    near_sol = make_method("direct", near, problem.options_for("direct")).solve()
    warm_start, sol_ws = best(lambda: method.solve(near_sol), args.repeat)
    print(f"\nmodel + problem build {t_model:.3f} s; direct solver build {t_direct_build:.3f} s "
          f"(cached C build reused: {direct.reused_build}); {direct.K} intervals, step {direct.h.max() * 1e3:.2f} ms")
    print(f"direct, first solve in this process   : {first:.4f} s, {sol_d.iterations} iterations")
    print(f"direct, warm solve (best of {args.repeat})       : {warm:.4f} s, {sol_d.iterations} iterations, "
          f"cost {sol_d.cost:.10g}, {sol_d.status}")
    print(f"direct, warm-started from a neighbour : {warm_start:.4f} s, {sol_ws.iterations} iterations")

    rows = [("direct", warm, sol_d)]
    if not args.skip_ipopt:
        from test_arm_ocp import ipopt_hermite_simpson
        t = time.perf_counter()
        J, X, U, ok = ipopt_hermite_simpson(ocp, direct.t)
        t_ip = time.perf_counter() - t
        print(f"IPOPT, same transcription (build + solve): {t_ip:.2f} s, success {ok}, cost {J:.10g} "
              f"(|ΔJ|/J = {abs(J - sol_d.cost) / J:.1e}, max|Δx| = {np.abs(X - sol_d.x).max():.1e}); "
              f"{t_ip / warm:.0f}x the direct warm solve")
    if not args.skip_shooting:
        t = time.perf_counter()
        shoot = make_method("shooting", ocp, problem.options_for("shooting")).solver
        t_sb = time.perf_counter() - t
        t = time.perf_counter()
        so = problem.options_for("shooting")
        sol_s = shoot.solve(tol=so.tol, max_iter=so.max_iter, continuation=so.continuation)
        t_ss = time.perf_counter() - t
        rows.append(("shooting", t_ss, sol_s))
        print(f"shooting: build {t_sb:.2f} s, solve {t_ss:.2f} s, {sol_s.iterations} iterations, {sol_s.status}, "
              f"residual {sol_s.residual:.1e}, legs {shoot.legs}, RK4 step {shoot.h * 1e3:.3f} ms")
        print(f"  shooting solve / direct warm solve = {t_ss / warm:.0f}x")
        tt = np.linspace(ocp.t_start, ocp.t_end, 2501)
        xd, ud = interpolate(ocp, sol_d, tt)
        xs, us = interpolate(ocp, sol_s, tt)
        N = ocp.n_joints
        print(f"  agreement: |ΔJ|/J = {abs(sol_s.cost - sol_d.cost) / sol_s.cost:.1e}, "
              f"max|Δ(Δq_r)| / max|Δq_r| = {np.abs(xs[:, :N] - xd[:, :N]).max() / np.abs(xs[:, :N]).max():.1e}, "
              f"max|Δu| / max|u| = {np.abs(us - ud).max() / np.abs(us).max():.1e}")
    print("\n| method | solve [s] | iterations | cost J | predicted tip error max [um] |")
    print("|---|---|---|---|---|")
    for name, ts, s in rows:
        print(f"| {name} | {ts:.4f} | {s.iterations} | {s.cost:.8g} | {tip_error(ocp, s) * 1e6:.2f} |")


if __name__ == "__main__":
    main()
