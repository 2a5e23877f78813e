"""Simulate the paper's arm under its rigid-model torques, in the reduced and the exact model.

    python examples/arm_simulate.py [OUTPUT_FOLDER]
"""

import sys
from pathlib import Path

import numpy as np

import flexmotion as fm

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/example_arm_simulate")
case = fm.load(Path(__file__).with_name("arm_paper.toml"))
rigid = case.rigid_torques()
reduced = case.simulate(rigid, t_end=1.5)
exact = case.simulate(rigid, t_end=1.5, model="exact")
miss = np.linalg.norm(reduced.tip - case.move.path(reduced.t)[0], axis=1).max()
print(f"rigid-model torques: tip off the path by up to {miss * 1e3:.2f} mm; "
      f"reduced vs exact model {np.abs(reduced.tip - exact.tip).max() * 1e6:.1f} um")
print("wrote", ", ".join(str(p) for p in reduced.save(out)))
