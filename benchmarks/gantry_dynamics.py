"""Gantry in time (issue 5): wall time of one 0.3 s move at the converged element count and of a
20-point β sweep, against the aims (≤ 0.5 s and ≤ 10 s on a 2-core machine), with the mesh
convergence that fixes the element count and a baseline in the same run.

    python benchmarks/gantry_dynamics.py [--repeat N] [--example FILE]

Convergence: the move is simulated with 4 ... 48 elements; the converged count is the smallest
whose peak head error, peak joint moment and peak driving-force difference are within 1e-4
(relative) and whose settling time is within 10 µs (a tenth of a sample) of the finest mesh.
Baseline: the same closed loop (linear here: no Coulomb friction) stepped by scipy.signal.dlsim,
which must give the same head error.
"""

from __future__ import annotations

import os

# small dense problems: a threaded BLAS only contends for the cores (as in flexmotion.cli)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

from flexmotion.gantry.dynamics import Preparation, closed_loops, simulate
from flexmotion.gantry.sweep import beta_sweep
from flexmotion.io.gantry_config import load_gantry

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "gantry_chip_mounter.toml"
AIM_MOVE_S, AIM_SWEEP_S = 0.5, 10.0
MESHES = (4, 6, 8, 12, 16, 24, 32, 48)


def best_of(fun, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fun()
        times.append(time.perf_counter() - t0)
    return min(times), out


def metrics(res):
    s = res.summary()
    return (s["peak_head_error_m"], s["peak_joint_moment_Nm"], s.get("peak_driving_force_difference_N", np.nan),
            s["settling_time_s"])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--example", default=str(EXAMPLE))
    args = ap.parse_args()
    case = load_gantry(args.example)
    setup = case.require_dynamics("the benchmark")
    beta = case.beta if case.beta is not None else 1.0
    print(f"{Path(args.example).name}: {setup.move.y.kind} move of {setup.move.y.distance:g} m in "
          f"{setup.move.y.duration:.3f} s, {setup.move.t_after:g} s after, sampled at "
          f"{setup.servo.sample_rate_hz:g} Hz, beta = {beta:g}")

    print("\nmesh convergence (relative change against the finest mesh; settling in us)")
    print("  elements  states  peak e_F [um]  peak M [N*m]  peak dF [N]   settling [ms]   d(e_F)    d(M)      d(dF)    "
          " d(ts) [us]")
    runs = {}
    for n in MESHES:
        s = dataclasses.replace(setup, options=dataclasses.replace(setup.options, n_elements=n))
        runs[n] = simulate(s, beta)
    ref = metrics(runs[MESHES[-1]])
    converged = None
    for n in MESHES:
        m = metrics(runs[n])
        d = [abs(m[i] / ref[i] - 1) for i in range(3)]
        dts = abs(m[3] - ref[3]) * 1e6 if m[3] is not None and ref[3] is not None else float("nan")
        ok = max(d) < 1e-4 and dts < 10.0
        if ok and converged is None:
            converged = n
        print(f"  {n:8d}  {runs[n].n_states:6d}  {m[0] * 1e6:13.4f}  {m[1]:12.3f}  {m[2]:11.3f}   "
              f"{(m[3] or float('nan')) * 1e3:13.4f}   {d[0]:.1e}   {d[1]:.1e}   {d[2]:.1e}   {dts:8.2f}"
              + ("   <- converged" if ok and converged == n else ""))
    n_conv = max(converged or MESHES[-1], setup.options.n_elements)
    print(f"  converged at {converged} elements; the example uses {setup.options.n_elements}")

    s = dataclasses.replace(setup, options=dataclasses.replace(setup.options, n_elements=n_conv))
    t_cold, res = best_of(lambda: simulate(s, beta), args.repeat)
    prep = Preparation(s)
    t_warm, _ = best_of(lambda: simulate(s, beta, prep), args.repeat)
    sim_s = res.t[-1]
    print(f"\none move at {n_conv} elements ({res.n_states} states, {res.t.size} steps, {sim_s:.3f} s simulated), best "
          f"of {args.repeat}")
    print(f"  whole simulation (mesh, discretisation, loop, outputs)  {t_cold * 1e3:8.1f} ms   aim <= "
          f"{AIM_MOVE_S * 1e3:.0f} ms: "
          f"{'met' if t_cold <= AIM_MOVE_S else 'MISSED'} ({t_cold / AIM_MOVE_S:.2f} of the aim)")
    print(f"  reusing the beta-independent preparation                 {t_warm * 1e3:8.1f} ms")
    print(f"  real-time factor                                         {sim_s / t_cold:8.1f} x")

    # baseline: scipy.signal.dlsim on the same closed loop (linear without Coulomb friction)
    if not (setup.drive.coulomb_friction > 0 or setup.drive.lm_friction) and setup.move.x is None:
        import scipy.signal

        from flexmotion.gantry.dynamics import loop_inputs
        loops, _ = closed_loops(prep, beta)
        L = loops[0]
        W, W_rest = loop_inputs(prep, beta)
        X0 = np.linalg.solve(np.eye(L.A.shape[0]) - L.A, L.B @ W_rest)
        sys_d = (L.A, L.B, L.Cy, L.Dy, prep.dt)
        t_dl, (_, Y, Xd) = best_of(lambda: scipy.signal.dlsim(sys_d, W, x0=X0), max(1, args.repeat // 2))
        q = np.zeros((Xd.shape[0], prep.n_b))
        from flexmotion.gantry.dynamics import free_beam_dofs
        free = free_beam_dofs(prep, beta)
        n = L.n_plant_state // 2
        q[:, free] = (Xd[:, :n] @ L.T.T)[:, :free.size]
        dofs, N = prep.shape(prep.f)
        H = np.einsum("kj,kj->k", N, np.take_along_axis(q, dofs, axis=1))
        dev = np.max(np.abs((H - prep.g) - res.head_error)) / np.max(np.abs(res.head_error))
        print(f"  baseline scipy.signal.dlsim, same closed loop            {t_dl * 1e3:8.1f} ms   "
              f"ratio {t_dl / t_warm:.1f} x; head error differs by {dev:.1e} of its peak")

    betas = np.geomspace(0.1, 10.0, 20)
    t_sweep, sweep = best_of(lambda: beta_sweep(s, betas), max(1, args.repeat // 2))
    print(f"\n20-point beta sweep (0.1 ... 10, geometric) at {n_conv} elements")
    print(f"  wall time                                                {t_sweep:8.2f} s    aim <= {AIM_SWEEP_S:.0f} s: "
          f"{'met' if t_sweep <= AIM_SWEEP_S else 'MISSED'} ({t_sweep / AIM_SWEEP_S:.2f} of the aim), "
          f"{t_sweep / len(betas) * 1e3:.0f} ms per beta")
    st = sweep.column("settling_time_s")
    print("  settling time [ms] against beta:")
    for b, v, e in zip(betas, st, sweep.column("peak_head_error_m")):
        print(f"    beta = {b:7.4f}   {'not settled' if np.isnan(v) else f'{v * 1e3:7.3f}'}   peak e_F {e * 1e6:7.2f} "
              "um")


if __name__ == "__main__":
    main()
