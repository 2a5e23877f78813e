"""Gantry benchmark: the example's whole design run (closed forms and FE separately) and a
10⁶-point (β, ξ) head-error map, each with a baseline measured in the same process.

    python benchmarks/gantry.py [--repeat N]

Baselines: the FE route of the same design (the closed forms' independent check), and for the
map, the FE model point by point (timed on a sample and scaled) and the vectorised closed form.
"""

from __future__ import annotations

import os

# small dense problems: a threaded BLAS only contends for the cores (as in flexmotion.cli)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import time
from pathlib import Path

import numpy as np

from flexmotion.gantry import closed_form as cf
from flexmotion.gantry import fe
from flexmotion.gantry.design import ClosedFormMethod, ExactRatioMethod, FEMethod, design_window
from flexmotion.gantry.study import run_design
from flexmotion.io.gantry_config import load_gantry

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "gantry_chip_mounter.toml"


def best_of(fun, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fun()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    case = load_gantry(EXAMPLE)
    g, req = case.gantry, case.requirements

    print("design procedure (Fig. 10) on examples/gantry_chip_mounter.toml, best of", args.repeat)
    t_cf, w_cf = best_of(lambda: design_window(ClosedFormMethod(g), req), args.repeat)
    t_ex, _ = best_of(lambda: design_window(ExactRatioMethod(g), req), args.repeat)
    t_fe, w_fe = best_of(lambda: design_window(FEMethod(g), req), max(1, args.repeat // 2))
    t_all, _ = best_of(lambda: run_design(g, req), 1)
    print(f"  closed forms (Eq. 1 + corrected Eqs. 2-16)  {t_cf * 1e3:9.1f} ms   window {w_cf.feasible}")
    print(f"  closed forms with exact frequency ratio     {t_ex * 1e3:9.1f} ms")
    print(f"  FE model (bounds checked by FE)             {t_fe * 1e3:9.1f} ms   window {w_fe.feasible}")
    print(f"  whole run (all methods + design point)      {t_all * 1e3:9.1f} ms")
    print(f"  ratio FE / closed forms                     {t_fe / t_cf:9.1f} x")

    n = 1000
    beta = np.logspace(-2, 2, n)[:, None]
    xi = np.linspace(0.0, 1.0, n)[None, :]
    w_a, P_a = g.inertia_loads(req.acceleration)
    e = req.sync_error_normal
    t_map, emap = best_of(lambda: cf.worst_head_error(xi, beta, e, w_a, P_a, g.length, g.EI), args.repeat)
    print(f"\nhead-error map, {n} x {n} = {n * n:,} points (Eqs. 2-5, worst end delayed)")
    print(f"  vectorised closed form                      {t_map * 1e3:9.1f} ms   "
          f"({t_map / emap.size * 1e9:.1f} ns/point), max {emap.max() * 1e6:.1f} um")

    rng = np.random.default_rng(1)
    sample = [(float(beta[i, 0]), float(xi[0, j])) for i, j in rng.integers(0, n, size=(200, 2))]
    t0 = time.perf_counter()
    for b, x in sample:
        cf.worst_head_error(x, b, e, w_a, P_a, g.length, g.EI)
    t_scalar = (time.perf_counter() - t0) / len(sample) * n * n
    t0 = time.perf_counter()
    fe_vals = [fe.worst_head_error(g.beam, b, x, e, w_a, P_a) for b, x in sample]
    t_fe_map = (time.perf_counter() - t0) / len(sample) * n * n
    cf_vals = [float(cf.worst_head_error(x, b, e, w_a, P_a, g.length, g.EI)) for b, x in sample]
    dev = np.max(np.abs(np.array(fe_vals) - cf_vals) / np.array(cf_vals))
    print(f"  closed form point by point (scaled)         {t_scalar:9.1f} s    ratio {t_scalar / t_map:8.0f} x")
    print(f"  FE static solves point by point (scaled)    {t_fe_map:9.1f} s    ratio {t_fe_map / t_map:8.0f} x")
    print(f"  FE vs closed form on the sample: max relative difference {dev:.2e}")


if __name__ == "__main__":
    main()
