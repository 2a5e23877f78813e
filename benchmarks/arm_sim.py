"""Flexible-arm simulation benchmark: model build time and the wall time of a 2 s simulation
of the paper's arm (Table 1) as a multiple of real time, against the external multibody code
(Exudyn, optional extra `validation`) on the same case in the same run.

    python benchmarks/arm_sim.py

Torques: the rigid-model inverse-dynamics torques of the example's 0.5 m line in 1 s.
flexmotion runs: the paper's 2 + 1 modes and 2 + 2 modes (loaded basis, the cheapest model
within 20 µm of Exudyn, see benchmarks/validation/), CasADi's virtual machine and JIT-compiled C.
"""

from __future__ import annotations

import os

# small dense problems: a threaded BLAS only contends for the cores (as in flexmotion.cli)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import dataclasses
import importlib.util
import sys
import time
from pathlib import Path

import numpy as np

from flexmotion.arm.model import ArmModel
from flexmotion.arm.simulate import simulate
from flexmotion.arm.trajectory import rigid_ik, rigid_joint_trajectory, rigid_torques, straight_line
from flexmotion.io.arm_config import load_arm_config

ROOT = Path(__file__).resolve().parents[1]
T_END, DT_OUT = 2.0, 0.005


def main():
    cfg = load_arm_config(ROOT / "examples" / "arm_paper.toml")
    mv = cfg.move
    paper = cfg.link_specs()
    two_two = [dataclasses.replace(s, n_modes=2) for s in paper]
    t = np.arange(0.0, T_END + 1e-9, mv.dt)
    x, xd, xdd = straight_line(t, mv.start, mv.end, mv.t0, mv.duration)
    model0 = ArmModel(paper, cfg.options())
    q, qd, qdd = rigid_joint_trajectory(model0, t, x, xd, xdd, mv.elbow_guess)
    tau = rigid_torques(model0, q, qd, qdd)
    q0 = rigid_ik(model0, mv.start, mv.elbow_guess)

    have_exudyn = importlib.util.find_spec("exudyn") is not None
    ex = {}
    if have_exudyn:
        spec = importlib.util.spec_from_file_location("arm_exudyn", ROOT / "benchmarks" / "validation" / "arm_exudyn.py")
        mod = importlib.util.module_from_spec(spec)
        sys.modules["arm_exudyn"] = mod
        spec.loader.exec_module(mod)
        for label, ne, h in (("reference: 8 el., 0.25 ms", 8, 2.5e-4), ("coarse: 8 el., 1 ms", 8, 1e-3)):
            te, tip, wall = mod.run_exudyn(t, tau, q0, T_END, DT_OUT, ne, h)
            ex[label] = (te, tip, wall)
    ref = ex.get("reference: 8 el., 0.25 ms")

    print(f"flexible arm, examples/arm_paper.toml, {T_END:g} s simulation (torques of the 0.5 m line)")
    print(f"  {'run':44s} {'build s':>8s} {'sim s':>8s} {'x real':>7s} {'vs Exudyn ref':>13s} {'tip diff max/RMS in move [um]':>30s}")
    move = None
    for name, links, kw in (("flexmotion 2+1 (paper), VM", paper, {}),
                            ("flexmotion 2+1 (paper), JIT", paper, {"jit": True}),
                            ("flexmotion 2+2, VM, rtol 1e-6", two_two, {"rtol": 1e-6, "atol": 1e-8}),
                            ("flexmotion 2+2, JIT, rtol 1e-6", two_two, {"rtol": 1e-6, "atol": 1e-8, "jit": True})):
        t0 = time.perf_counter()
        model = ArmModel(links, cfg.options())
        build = time.perf_counter() - t0
        res = simulate(model, t, tau, q0, T_END, DT_OUT, **kw)
        build += res.stats["build_s"]
        move = (res.t >= mv.t0) & (res.t <= mv.t0 + mv.duration)
        line = f"  {name:44s} {build:8.3f} {res.wall_time_s:8.3f} {T_END / res.wall_time_s:7.1f}"
        if ref is not None:
            d = _diff(res.t, res.tip, ref[0], ref[1])
            line += f" {ref[2] / res.wall_time_s:12.1f}x {d[move].max() * 1e6:14.1f} / {np.sqrt(np.mean(d[move] ** 2)) * 1e6:.1f}"
        print(line)
    if not have_exudyn:
        print("  Exudyn not installed (pip install -e '.[validation]'): no external baseline")
        return
    for label, (te, tip, wall) in ex.items():
        d = _diff(te, tip, ref[0], ref[1])
        print(f"  {'Exudyn ' + label:44s} {'':8s} {wall:8.3f} {T_END / wall:7.1f} {ref[2] / wall:12.1f}x "
              f"{d[move[:d.size]].max() * 1e6 if d.size == move.size else float('nan'):14.1f}")


def _diff(t, tip, t_ref, tip_ref):
    return np.hypot(tip[:, 0] - np.interp(t, t_ref, tip_ref[:, 0]), tip[:, 1] - np.interp(t, t_ref, tip_ref[:, 1]))


if __name__ == "__main__":
    main()
