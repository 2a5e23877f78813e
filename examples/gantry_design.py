"""Design the paper's chip-mounter gantry: the admissible window of the joint stiffness ratio
beta (Park et al. 2003, Fig. 10), with the closed forms and the FE model side by side.

    python examples/gantry_design.py [OUT]      (default OUT: out/gantry_design)
"""

import sys
from pathlib import Path

import flexmotion as fm

out = sys.argv[1] if len(sys.argv) > 1 else "out/gantry_design"
case = fm.load(Path(__file__).with_name("gantry_chip_mounter.toml"))
study = case.design()
for name, window in study.windows.items():
    print(f"{name:12s} feasible beta: {window.feasible}")
s = study.summary()
print(f"design at beta = {s['design_beta']:.4g}: head error {s['head_error_fe_m'] * 1e6:.1f} um, "
      f"joint torque {s['joint_torque_fe_Nm']:.0f} N m")
written = study.save(out)
print(f"wrote {len(written)} files to {out}")
