"""Simulate the chip-mounter gantry's move in time at the file's beta, then a short sweep over
beta: head error, settling time, joint moment (docs/gantry_dynamics.md).

    python examples/gantry_simulate.py [OUT]    (default OUT: out/gantry_simulate)
"""

import sys
from pathlib import Path

import flexmotion as fm

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/gantry_simulate")
case = fm.load(Path(__file__).with_name("gantry_chip_mounter.toml"))
res = case.simulate()
s = res.summary()
print(f"beta = {s['beta']:g}: peak head error {s['peak_head_error_m'] * 1e6:.2f} um, "
      f"settling time {s['settling_time_s'] * 1e3:.2f} ms")
sweep = case.sweep([0.3, 0.95, 3.0])
print(sweep.to_frame()[["beta", "settling_time_s", "peak_head_error_m", "peak_joint_moment_Nm"]])
written = res.save(out / "simulate") + sweep.save(out / "sweep")
print(f"wrote {len(written)} files to {out}")
