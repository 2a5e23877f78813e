"""The gantry tolerance Monte Carlo at scale: the cost of one sample, the engine against the
in-process run, and 1 against 2 workers, in one session (issue 12, section 5).

    python benchmarks/montecarlo.py [--samples N] [--chunk-size C]

- per sample: the closed forms and the simulated move, timed apart on the first 20 samples;
- the study of N samples (default 1000) in this process (``workers=0``, the baseline), on a
  local Dask cluster of 1 worker and of 2 workers; each run's table must be the same bytes;
- from the measured cost: what 10^6 samples would take on 100 cores, and the disk they fill.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "gantry_chip_mounter_tolerances.toml"


def per_sample_costs(study, n: int = 20) -> tuple[float, float]:
    """Median seconds of the closed forms and of the simulation over the first n samples."""
    from flexmotion.gantry.montecarlo import closed_form_outputs, simulation_outputs
    closed, simulated = [], []
    for i in range(n):
        case = study.sample_case(i)
        beta = case.beta
        t0 = time.perf_counter()
        closed_form_outputs(case.gantry, beta, case.requirements)
        t1 = time.perf_counter()
        simulation_outputs(case.dynamics, beta)
        t2 = time.perf_counter()
        closed.append(t1 - t0)
        simulated.append(t2 - t1)
    return statistics.median(closed), statistics.median(simulated)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=1000)
    ap.add_argument("--chunk-size", type=int, default=50)
    args = ap.parse_args(argv)
    import flexmotion as fm
    from flexmotion.studies import run_study
    case = fm.load(EXAMPLE)
    study = case.montecarlo_study(args.samples, seed=0, chunk_size=args.chunk_size)
    closed, simulated = per_sample_costs(study)
    print(f"per sample ({EXAMPLE.name}, median of 20): closed forms {closed * 1e3:.1f} ms, "
          f"simulated move {simulated * 1e3:.1f} ms")
    walls, tables = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in (0, 1, 2):
            out = Path(tmp) / f"w{workers}"
            t0 = time.perf_counter()
            done = run_study(study, out, workers=workers)
            walls[workers] = time.perf_counter() - t0
            tables[workers] = done.table_path.read_bytes()
        size = len(tables[0])
    same = tables[0] == tables[1] == tables[2]
    n = args.samples
    print(f"\n{n} samples, chunks of {args.chunk_size}, {os.cpu_count()} cores; tables identical: {same}")
    print(f"{'run':<22} {'wall [s]':>9} {'ms/sample':>10} {'vs workers=0':>13}")
    for workers, label in ((0, "in-process (baseline)"), (1, "1 worker"), (2, "2 workers")):
        print(f"{label:<22} {walls[workers]:9.1f} {walls[workers] / n * 1e3:10.1f} {walls[workers] / walls[0]:13.2f}")
    print(f"2 workers against 1: {walls[1] / walls[2]:.2f}x faster; the engine's overhead on 1 worker: "
          f"{walls[1] / walls[0] - 1:+.0%} (cluster start-up included)")
    per = walls[0] / n
    print(f"\n10^6 samples at {per * 1e3:.0f} ms each: {per * 1e6 / 3600:.0f} core-hours, about "
          f"{per * 1e6 / 100 / 60:.0f} min on 100 cores at full efficiency; the table about "
          f"{size / n * 1e6 / 1e6:.0f} MB ({size / n:.0f} bytes a sample, Parquet, zstd)")
    return 0 if same else 1


if __name__ == "__main__":      # the local cluster's worker processes import this module again
    sys.exit(main())
