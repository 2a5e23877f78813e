"""Feed-forward torques for examples/arm_precise.toml: solve, verify in the exact model, save.

    python examples/arm_solve.py [OUTPUT_FOLDER]
"""

import sys
from pathlib import Path

import flexmotion as fm

out = Path(sys.argv[1] if len(sys.argv) > 1 else "out/example_arm_solve")
case = fm.load(Path(__file__).with_name("arm_precise.toml"))
result = case.solve()                  # what `flexmotion arm solve` does: solve, verify, refine
s = result.summary()
print(f"{s['method']}: {s['status']} after {s['iterations']} iterations")
print(f"tip error during the move: predicted {s['tip_error_max_m'] * 1e6:.2f} um, "
      f"exact model {s['verified']['tip_error_max_m'] * 1e6:.2f} um")
print(f"wrote {len(result.save(out))} files to {out}")
