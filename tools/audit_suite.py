"""Run the whole test suite under several OpenBLAS kernels, BLAS thread counts and random
test orders, and report whether any verdict changed (issue 9; tests/README.md).

    python tools/audit_suite.py [--kernels Prescott,Haswell,...] [--threads 1,2] [--seeds 1,2,3]
                                [--workers 2] [-- extra pytest arguments]

Each kernel runs at each thread count in file order; each seed runs in that random order
(pytest-randomly) under the machine's own kernel. OPENBLAS_CORETYPE names a kernel; a name the
installed OpenBLAS does not know, or cannot run on this processor, falls back to another, so
the kernel actually used (threadpoolctl, the suite's closing 'BLAS:' line) is what is
reported. Exit status 1 if any run failed.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KERNELS = "Prescott,Nehalem,Sandybridge,Haswell,SkylakeX,Zen"


def run_suite(env_extra: dict[str, str], order_args: list[str], workers: int, extra: list[str]) -> dict:
    env = {**os.environ, "MPLBACKEND": "Agg", **env_extra}
    cmd = [sys.executable, "-m", "pytest", "-n", str(workers), *order_args, *extra]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True)
    out = proc.stdout + proc.stderr
    blas = re.findall(r"^BLAS: (.*)$", out, re.M)
    closing = [ln for ln in out.splitlines() if re.search(r"\d+ (passed|failed)", ln)]
    failed = sorted(set(re.findall(r"^FAILED (\S+)", out, re.M)) | set(re.findall(r"^ERROR (\S+)", out, re.M)))
    return {"rc": proc.returncode, "blas": blas[-1] if blas else "?", "closing": closing[-1] if closing else out[-300:],
            "failed": failed, "seconds": time.perf_counter() - t0}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--kernels", default=KERNELS)
    ap.add_argument("--threads", default="1,2")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("extra", nargs="*", help="further pytest arguments (after --)")
    a = ap.parse_args()
    runs = [({"OPENBLAS_CORETYPE": k, "OPENBLAS_NUM_THREADS": n, "OMP_NUM_THREADS": n}, ["-p", "no:randomly"],
             f"kernel {k}, {n} thread(s), file order")
            for k in filter(None, a.kernels.split(",")) for n in filter(None, a.threads.split(","))]
    runs += [({}, ["-p", "randomly", f"--randomly-seed={s}"], f"random order, seed {s}")
             for s in filter(None, a.seeds.split(","))]
    bad = 0
    for env, order, label in runs:
        r = run_suite(env, order, a.workers, a.extra)
        bad += r["rc"] != 0
        print(f"{label:<40} {r['closing'].strip():<45} {r['seconds']:6.0f} s   BLAS: {r['blas']}", flush=True)
        for name in r["failed"]:
            print(f"    FAILED {name}", flush=True)
    print(f"{len(runs)} runs, {bad} with failures")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
