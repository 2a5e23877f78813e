"""Whole-arm-solve benchmark: the real ``flexmotion arm solve FILE --out DIR`` command (inverse
dynamics, verification in the exact model, refinement) on the arm examples, cold and warm.

    .venv/bin/python benchmarks/arm_solve.py [--examples arm_precise,arm_vertical] [--repeat 1] [--quick]

Per example the command runs as a subprocess (``--quiet --no-figures``: the figures are not
part of the solve; ``--figures`` keeps them) twice in a row:

- cold: ``FLEXMOTION_CACHE`` an empty directory, so every compiled function (the direct
  method's and the exact model's C) is built first;
- warm: the same directory again, everything reused from disk (best of ``--repeat``).

Printed per run: the wall time of the whole command (process start, imports and output
included), and from its summary.json: solve (``solve_time_s``, the kept solve), build
(``build_time_s``), the exact model's build and the verification time (``timings_s``), the
refinement iterations, the predicted (reduced model) and the verified (exact model, open
loop) max tip error during the move. Target (from the issue): ≤ 10 s for a whole arm solve
with verification and refinement.

``--quick``: one warm run (the default too); the caches live in a temporary directory that is
removed at the end.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ("arm_precise", "arm_vertical", "arm_three_link")
TARGET_S = 10.0


def flexmotion_command() -> list[str]:
    exe = Path(sys.executable).with_name("flexmotion")
    if exe.exists():
        return [str(exe)]
    found = shutil.which("flexmotion")
    if found:
        return [found]
    return [sys.executable, "-m", "flexmotion.cli"]


def run_solve(example: str, out: Path, cache: Path, figures: bool) -> dict:
    cmd = flexmotion_command() + ["arm", "solve", str(ROOT / "examples" / f"{example}.toml"), "--out", str(out),
                                  "--quiet"] + ([] if figures else ["--no-figures"])
    env = dict(os.environ, FLEXMOTION_CACHE=str(cache))
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    summary_file = out / "summary.json"
    if not summary_file.exists():
        raise RuntimeError(f"{' '.join(cmd)} failed (exit {proc.returncode}), no summary.json:\n{proc.stderr[-3000:]}")
    s = json.loads(summary_file.read_text())
    timings = s.get("timings_s") or {}
    ref = s.get("refinement") or {}
    verified = (s.get("verified") or {}).get("tip_error_max_m")
    return {"wall_s": wall, "exit": proc.returncode, "status": s.get("status"),
            "solve_s": s.get("solve_time_s"), "build_s": s.get("build_time_s"),
            "exact_build_s": timings.get("exact_build"), "verification_s": timings.get("verification"),
            "refine_iterations": ref.get("iterations"), "history": [h.get("verified_tip_error_max_m")
                                                                    for h in ref.get("history", [])],
            "predicted_m": s.get("reduced_model_tip_error_max_m"), "verified_m": verified,
            "tolerance_m": s.get("tolerance_m"),
            "solve_total_s": sum(h.get("solve_time_s", 0.0) for h in ref.get("history", [])) or None}


def _s(x, fmt="{:.2f}"):
    return "n/a" if x is None else fmt.format(x)


def _um(x):
    return "n/a" if x is None else f"{x * 1e6:.2f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--examples", default=",".join(EXAMPLES), help="comma-separated example names (examples/NAME.toml)")
    ap.add_argument("--repeat", type=int, default=1, help="warm runs per example, best taken (default 1)")
    ap.add_argument("--quick", action="store_true", help="one warm run per example")
    ap.add_argument("--figures", action="store_true", help="let the command write its figures (timed with it)")
    ap.add_argument("--keep", default=None, help="write the outputs and caches under this folder and keep them")
    args = ap.parse_args(argv)
    repeat = 1 if args.quick else args.repeat
    if repeat < 1:
        ap.error("--repeat must be >= 1")
    names = [n.strip() for n in args.examples.split(",") if n.strip()]
    for n in names:
        if not (ROOT / "examples" / f"{n}.toml").exists():
            print(f"no examples/{n}.toml", file=sys.stderr)
            return 2

    tmp = None
    if args.keep is None:
        tmp = tempfile.TemporaryDirectory(prefix="flexmotion_solve_bench_")
        base = Path(tmp.name)
    else:
        base = Path(args.keep)
        base.mkdir(parents=True, exist_ok=True)

    rows = []
    t_start = time.perf_counter()
    t0 = time.perf_counter()       # the command's start-up alone: process, imports, click
    subprocess.run(flexmotion_command() + ["arm", "solve", "--help"], capture_output=True, check=False)
    startup = time.perf_counter() - t0
    for n in names:
        cache = base / f"cache_{n}"
        if cache.exists():
            shutil.rmtree(cache)
        cache.mkdir()
        print(f"{n}: cold ...", flush=True)
        cold = run_solve(n, base / f"out_{n}_cold", cache, args.figures)
        print(f"  cold {cold['wall_s']:.2f} s (exit {cold['exit']})", flush=True)
        warm = None
        for r in range(repeat):
            w = run_solve(n, base / f"out_{n}_warm", cache, args.figures)
            print(f"  warm {r + 1}/{repeat}: {w['wall_s']:.2f} s (exit {w['exit']})", flush=True)
            if warm is None or w["wall_s"] < warm["wall_s"]:
                warm = w
        rows += [(n, "cold", cold), (n, "warm", warm)]

    print(f"\n## flexmotion arm solve (subprocess, --quiet{'' if args.figures else ' --no-figures'}; warm: best of "
          f"{repeat})\n")
    print("| example | cache | wall s | solve s | build s | exact build s | verification s | refinement iter. "
          "| solves total s | other s | predicted tip err um | verified tip err um (history) | tolerance um | exit "
          "| <= 10 s |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for n, kind, r in rows:
        hist = ", ".join(_um(h) for h in r["history"])
        solves = r["solve_total_s"] if r["solve_total_s"] is not None else r["solve_s"]
        known = sum(v or 0.0 for v in (solves, r["build_s"], r["exact_build_s"], r["verification_s"]))
        print(f"| {n} | {kind} | {r['wall_s']:.2f} | {_s(r['solve_s'])} | {_s(r['build_s'])} | "
              f"{_s(r['exact_build_s'])} | {_s(r['verification_s'])} | {_s(r['refine_iterations'], '{}')} | "
              f"{_s(solves)} | {r['wall_s'] - known:.2f} | {_um(r['predicted_m'])} | {_um(r['verified_m'])} ({hist}) | "
              f"{_um(r['tolerance_m'])} | {r['exit']} | {'met' if r['wall_s'] <= TARGET_S else 'NOT met'} |")
    print(f"\ntarget: a whole arm solve with verification and refinement <= {TARGET_S:g} s (wall time of the command). "
          "solve s: the kept solve; build s: the solver's build incl. the problem set-up; verification s: all "
          "exact-model simulations incl. the refinement's checks; solves total: every solve of the refinement; "
          "other: the rest of the wall time (process start-up and imports, config, output files). "
          "predicted: the reduced model's tip against the desired path for the kept solve (after a "
          "refinement it followed a corrected target, so this is about the correction applied).")
    print(f"start-up of the command alone (flexmotion arm solve --help): {startup:.2f} s")
    print(f"(total {time.perf_counter() - t_start:.0f} s)")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
