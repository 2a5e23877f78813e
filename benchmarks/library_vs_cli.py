"""The gantry design of the chip-mounter example from Python against the command line, in one
session: does a library user get the command line's speed?

    python benchmarks/library_vs_cli.py [--repeat N] [--example FILE]

Each run is a fresh process, as a notebook kernel or the command is:
- ``cli``: ``flexmotion gantry design FILE --out TMP --quiet`` (the baseline; whole process);
- ``python``: ``fm.load(FILE).design()`` in a Python process whose BLAS has its default thread
  count (a notebook's), with the library's own one-thread limit (flexmotion.blas);
- ``python, no limit``: the same with ``FLEXMOTION_BLAS_THREADS=0``, the path library users got
  before the limit.
For the Python runs the design call itself is timed, and the whole process too. Medians of N
runs, and each against the command line.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "gantry_chip_mounter.toml"
THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS", "FLEXMOTION_BLAS_THREADS")

PYTHON_RUN = """
import sys, time
import flexmotion as fm
case = fm.load(sys.argv[1])
t0 = time.perf_counter()
case.design()
print(time.perf_counter() - t0)
"""


def clean_environment(**extra) -> dict:
    """This environment without any thread setting (the BLAS picks its default), plus ``extra``."""
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARIABLES}
    return {**env, "MPLBACKEND": "Agg", **extra}


def timed(argv: list[str], env: dict) -> tuple[float, str]:
    t0 = time.perf_counter()
    run = subprocess.run(argv, env=env, capture_output=True, text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if run.returncode != 0:
        sys.exit(f"{' '.join(argv[:4])}: exit {run.returncode}\n{run.stderr}")
    return wall, run.stdout


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--example", type=Path, default=EXAMPLE)
    args = ap.parse_args(argv)
    flexmotion = str(Path(sys.executable).with_name("flexmotion"))
    runs = {"cli": [], "python": [], "python, no limit": []}
    calls = {"python": [], "python, no limit": []}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.repeat):       # interleaved, so that a busy spell hits all three alike
            wall, _ = timed([flexmotion, "gantry", "design", str(args.example), "--out", f"{tmp}/o{i}", "--quiet"],
                            clean_environment())
            runs["cli"].append(wall)
            for name, extra in (("python", {}), ("python, no limit", {"FLEXMOTION_BLAS_THREADS": "0"})):
                wall, out = timed([sys.executable, "-c", PYTHON_RUN, str(args.example)], clean_environment(**extra))
                runs[name].append(wall)
                calls[name].append(float(out.split()[-1]))
    base = statistics.median(runs["cli"])
    print(f"gantry design of {args.example.name}, median of {args.repeat} fresh processes, {os.cpu_count()} cores")
    print(f"{'run':<18} {'process [s]':>12} {'vs cli':>8} {'design() [s]':>13}")
    for name, walls in runs.items():
        wall = statistics.median(walls)
        call = f"{statistics.median(calls[name]):13.2f}" if name in calls else f"{'-':>13}"
        print(f"{name:<18} {wall:12.2f} {wall / base:8.2f} {call}")
    print("(the command line's process also writes design.json, report.md and 8 figures)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
