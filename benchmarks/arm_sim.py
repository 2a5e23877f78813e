"""Flexible-arm simulation benchmark: model build time and the wall time of a 2 s simulation
of the paper's arm (Table 1) as a multiple of real time, with the external multibody code
(Exudyn, optional extra `validation`) on the same case in the same run when it is installed.

    python benchmarks/arm_sim.py

Torques: the rigid-model inverse-dynamics torques of the example's 0.5 m line in 1 s.
"""

from __future__ import annotations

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


def main():
    cfg = load_arm_config(ROOT / "examples" / "arm_paper.toml")
    t0 = time.perf_counter()
    model = ArmModel(cfg.link_specs(), cfg.options())
    build = time.perf_counter() - t0
    mv = cfg.move
    t = np.arange(0.0, 2.0 + 1e-9, mv.dt)
    x, xd, xdd = straight_line(t, mv.start, mv.end, mv.t0, mv.duration)
    q, qd, qdd = rigid_joint_trajectory(model, t, x, xd, xdd, mv.elbow_guess)
    tau = rigid_torques(model, q, qd, qdd)
    q0 = rigid_ik(model, mv.start, mv.elbow_guess)
    res = simulate(model, t, tau, q0, 2.0, 0.005)
    res = simulate(model, t, tau, q0, 2.0, 0.005)   # second run: warm
    print("flexible arm, examples/arm_paper.toml, 2 s simulation")
    print(f"  model build (CasADi symbolic, reduction)   {build * 1e3:8.1f} ms")
    print(f"  simulation wall time                       {res.wall_time_s * 1e3:8.1f} ms "
          f"({2.0 / res.wall_time_s:.1f}x real time)")
    spec = importlib.util.spec_from_file_location("arm_exudyn", ROOT / "benchmarks" / "validation" / "arm_exudyn.py")
    if spec is None or importlib.util.find_spec("exudyn") is None:
        print("  Exudyn not installed (pip install -e '.[validation]'): no external baseline")
        return
    mod = importlib.util.module_from_spec(spec)
    sys.modules["arm_exudyn"] = mod
    spec.loader.exec_module(mod)
    te, tip_e, wall_e = mod.run_exudyn(t, tau, q0, 2.0, 0.005)
    diff = np.linalg.norm(np.interp(res.t, te, tip_e[:, 0])[:, None] * [1, 0]
                          + np.interp(res.t, te, tip_e[:, 1])[:, None] * [0, 1] - res.tip, axis=1)
    move = (res.t >= mv.t0) & (res.t <= mv.t0 + mv.duration)
    print(f"  Exudyn wall time (same case)               {wall_e * 1e3:8.1f} ms")
    print(f"  speed ratio Exudyn / flexmotion            {wall_e / res.wall_time_s:8.1f} x")
    print(f"  tip-path difference during the move        max {diff[move].max() * 1e6:.1f} um, "
          f"RMS {np.sqrt(np.mean(diff[move] ** 2)) * 1e6:.1f} um")


if __name__ == "__main__":
    main()
