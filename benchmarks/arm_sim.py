"""Flexible-arm simulation benchmark: flexmotion's reduced model (default and old basis) and
its geometrically exact model against Exudyn on the validation cases, plus model build times.

    .venv/bin/python benchmarks/arm_sim.py [--cases paper,three_link] [--repeat 3] [--quick] [--jit]

Per case (``benchmarks/validation/arm_cases.py``; same torques, same static start under
gravity for every model), each timed as best of ``--repeat`` runs, the repeats taken in
rounds over all models so that a change of machine load hits them alike:

- Exudyn at the converged settings of ``arm_exact_exudyn.py`` (8 elements per link, 0.25 ms),
  build (incl. its static solve) + simulation; it is also the reference for the tip errors;
- the reduced ``ArmModel``, default basis (``docs/arm_basis.md``: per link the static shapes
  tip_force, tip_moment, uniform and no vibration modes), ``ArmModel`` build + ``simulate``
  (CasADi virtual machine; ``--jit`` adds a run on its C build, cached on disk: built once);
- the reduced model, old basis (loaded, 2 modes per link, no static shapes);
- ``ExactArm`` (default shapes), build + simulate with its compiled C already on disk.

The tip error is max |tip − tip_Exudyn| during the move. Ratios are of times measured in this
run. Build times are measured in fresh processes (no in-process state; imports excluded):
``ArmModel`` of examples/arm_three_link.toml (3 links × 3 coordinates, the default basis; and
3 links × 3 loaded modes), and ``ExactArm`` + first simulation with an empty
``FLEXMOTION_CACHE`` (first build) and again with the filled one (cached on disk).

Targets (from the issue): reduced ≥ 5× faster than Exudyn; exact within 2× of Exudyn at
matched accuracy; model build ≤ 2 s for 3 links with 3 modes each from an empty cache.

``--quick``: one repeat (unless ``--repeat`` is given). The compiled exact models go to a
fresh temporary cache of this run (``--cache DIR`` to keep one), not to the user's cache.
"""

from __future__ import annotations

import os

# small dense problems: a threaded BLAS only contends for the cores (as in flexmotion.cli)
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import dataclasses
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
VALIDATION = ROOT / "benchmarks" / "validation"
sys.path.insert(0, str(VALIDATION))

EXUDYN_ELEMENTS, EXUDYN_STEP = 8, 2.5e-4        # arm_exact_exudyn.py's converged reference
DEFAULT_SHAPES = ("tip_force", "tip_moment", "uniform")
TARGET_REDUCED_SPEEDUP = 5.0
TARGET_EXACT_RATIO = 2.0
TARGET_BUILD_S = 2.0


def load_cases(names=None) -> dict:
    """``arm_cases.cases(names)``: the validation cases (their rigid-model torques do not
    depend on the elastic basis)."""
    import arm_cases
    return arm_cases.cases(names)


# ---- the models, one timed run each ---------------------------------------------------------------
def run_exudyn(case):
    from arm_exudyn import _quiet_c_output, simulate_exudyn
    with _quiet_c_output():
        r = simulate_exudyn(case.t_samples, case.tau_samples, case.q0_r, case.t_end, case.dt_out,
                            EXUDYN_ELEMENTS, EXUDYN_STEP, case.links, gravity=case.gravity)
    return r.t, r.tip, r.build_s + r.simulate_s


def reduced_model(links, gravity, basis):
    from flexmotion.arm.model import ArmModel, ArmOptions
    if basis == "default":
        links = [dataclasses.replace(s, n_modes=0) for s in links]
        return ArmModel(links, ArmOptions(gravity=tuple(gravity), static_shapes=DEFAULT_SHAPES))
    if basis == "old":
        links = [dataclasses.replace(s, n_modes=2) for s in links]
        return ArmModel(links, ArmOptions(basis="loaded", gravity=tuple(gravity), static_shapes=()))
    raise ValueError(basis)


def run_reduced(case, basis, jit=False):
    from arm_exudyn import _quiet_c_output

    from flexmotion.arm.simulation import simulate
    t0 = time.perf_counter()
    model = reduced_model(case.links, case.gravity, basis)
    with _quiet_c_output():
        res = simulate(model, case.t_samples, case.tau_samples, case.q0_r, case.t_end, case.dt_out, jit=jit)
    return res.t, res.tip, time.perf_counter() - t0


def run_exact(case):
    from flexmotion.arm.exact import ExactArm
    t0 = time.perf_counter()
    arm = ExactArm(case.links, gravity=case.gravity)
    res = arm.simulate(case.t_samples, case.tau_samples, case.q0_r, case.t_end, case.dt_out)
    wall = time.perf_counter() - t0
    if not res.stats.get("compiled"):
        print(f"  warning: {case.name}: the exact model ran in CasADi's virtual machine (no compiled C)",
              file=sys.stderr)
    return res.t, res.tip, wall


# ---- build probes in fresh processes -------------------------------------------------------------
def _probe(kind, arg):
    """Run in a fresh process (``--_probe``): print a JSON line of build times."""
    if kind == "armmodel":
        from flexmotion.arm.model import ArmModel
        from flexmotion.io.arm_config import load_arm_config
        cfg = load_arm_config(ROOT / "examples" / "arm_three_link.toml")
        opts = cfg.options()
        links = cfg.link_specs()
        if arg == "default":
            links = [dataclasses.replace(s, n_modes=0) for s in links]
            opts = dataclasses.replace(opts, static_shapes=DEFAULT_SHAPES)
        else:                                     # "loaded3": 3 loaded modes per link, no static shapes
            links = [dataclasses.replace(s, n_modes=3) for s in links]
            opts = dataclasses.replace(opts, basis="loaded", static_shapes=())
        t0 = time.perf_counter()
        model = ArmModel(links, opts)
        build = time.perf_counter() - t0
        print(json.dumps({"build_s": build, "n_links": model.n_joints, "coords_per_link": list(model.n_modes)}))
    elif kind == "exact":
        case = load_cases(arg)[arg]
        from flexmotion.arm.exact import ExactArm
        t0 = time.perf_counter()
        arm = ExactArm(case.links, gravity=case.gravity)
        t1 = time.perf_counter()
        res = arm.simulate(case.t_samples, case.tau_samples, case.q0_r, case.t_end, case.dt_out)
        total = time.perf_counter() - t0
        print(json.dumps({"total_s": total, "init_s": t1 - t0, "sim_build_s": res.stats["build_s"],
                          "integrate_s": res.wall_time_s, "cache_hit": res.stats["cache_hit"],
                          "compiled": res.stats["compiled"]}))
    else:
        raise SystemExit(f"unknown probe {kind}")


def probe(kind, arg, cache=None):
    env = dict(os.environ)
    if cache is not None:
        env["FLEXMOTION_CACHE"] = str(cache)
    out = subprocess.run([sys.executable, __file__, "--_probe", kind, arg], env=env, capture_output=True,
                         text=True, check=False)
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    if out.returncode != 0 or not lines:
        raise RuntimeError(f"probe {kind} {arg} failed ({out.returncode}):\n{out.stderr[-2000:]}")
    return json.loads(lines[-1])


# ---- comparison ------------------------------------------------------------------------------------
def move_error(case, t_ref, tip_ref, t, tip):
    from arm_exudyn import path_difference
    on = np.column_stack([np.interp(t_ref, t, tip[:, j]) for j in range(2)])
    return path_difference(t_ref, on, tip_ref, case.move)[0]


def bench_case(case, repeat, jit):
    runs = {"exudyn": lambda: run_exudyn(case),
            "reduced": lambda: run_reduced(case, "default"),
            "old": lambda: run_reduced(case, "old"),
            "exact": lambda: run_exact(case)}
    if jit:
        runs["reduced_jit"] = lambda: run_reduced(case, "default", jit=True)
    best, last = {k: np.inf for k in runs}, {}
    for r in range(repeat):
        for name, fn in runs.items():
            t, tip, wall = fn()
            best[name] = min(best[name], wall)
            last[name] = (t, tip)
        print(f"  {case.name}: round {r + 1}/{repeat}, best so far: " + ", ".join(f"{k} {best[k]:.2f} s" for k in runs),
              flush=True)
    t_ref, tip_ref = last["exudyn"]
    err = {k: move_error(case, t_ref, tip_ref, *last[k]) for k in runs if k != "exudyn"}
    return {"case": case, "best": best, "err": err}


def _um(x):
    return f"{x * 1e6:.2f}"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=None, help="comma-separated case names or letters a-d (default: all)")
    ap.add_argument("--repeat", type=int, default=None, help="timed runs per model, best taken (default 3)")
    ap.add_argument("--quick", action="store_true", help="one repeat (unless --repeat is given)")
    ap.add_argument("--jit", action="store_true", help="also time the reduced model with jit=True (its C "
                    "build cached on disk: the first repeat builds, the best of the others is kept)")
    ap.add_argument("--cache", default=None, help="FLEXMOTION_CACHE for the exact models (default: a fresh "
                    "temporary directory; the first-build probe then needs an empty one)")
    ap.add_argument("--_probe", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args._probe:
        _probe(*args._probe)
        return 0
    repeat = args.repeat if args.repeat is not None else (1 if args.quick else 3)
    if repeat < 1:
        ap.error("--repeat must be >= 1")

    tmp = None
    if args.cache is None:
        tmp = tempfile.TemporaryDirectory(prefix="flexmotion_bench_")
        cache = Path(tmp.name)
    else:
        cache = Path(args.cache)
        cache.mkdir(parents=True, exist_ok=True)
    os.environ["FLEXMOTION_CACHE"] = str(cache)

    from flexmotion.arm.exact import DEFAULT_SHAPES as EXACT_K
    try:
        selected = load_cases(args.cases)
    except KeyError as exc:
        print(exc.args[0], file=sys.stderr)
        return 2
    t_start = time.perf_counter()

    # ---- build times, fresh processes --------------------------------------------------------------
    print("model build times (fresh processes, imports excluded) ...", flush=True)
    builds = {"default": probe("armmodel", "default"), "loaded3": probe("armmodel", "loaded3")}
    exact_builds = {}             # n_links -> (case name, first build, cached on disk)
    for name, case in selected.items():
        if case.n_joints in exact_builds:
            continue
        filled = any(cache.glob(f"exact_arm_{case.n_joints}x*.so"))
        first = probe("exact", name, cache)
        cached = probe("exact", name, cache)
        exact_builds[case.n_joints] = (name, first, cached, filled)
        print(f"  exact model, {case.n_joints} links ({name}): first {first['total_s']:.2f} s "
              f"(cache hit {first['cache_hit']}), cached {cached['total_s']:.2f} s", flush=True)

    # ---- simulations ---------------------------------------------------------------------------------
    results = []
    for case in selected.values():
        print(f"case {case.name}: {case.description} ({case.t_end:g} s simulated) ...", flush=True)
        results.append(bench_case(case, repeat, args.jit))

    # ---- report --------------------------------------------------------------------------------------
    print(f"\n## Simulation: best of {repeat} wall time [s] (model build + simulation), max tip difference "
          f"to Exudyn during the move [um]\n")
    print(f"Exudyn: {EXUDYN_ELEMENTS} el./link, {EXUDYN_STEP * 1e3:g} ms. reduced: default basis "
          f"({'+'.join(DEFAULT_SHAPES)}, 0 modes, 3 coordinates per link), CasADi VM; old: loaded, 2 modes per "
          f"link. exact: ExactArm {EXACT_K} shapes/link, compiled C cached on disk.\n")
    jit = args.jit
    head = ("| case | sim s | Exudyn s | reduced s (err um) | old basis s (err um) | "
            + ("reduced JIT s (err um) | " if jit else "")
            + "exact s (err um) | Exudyn / reduced | Exudyn / old | exact / Exudyn |")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for res in results:
        b, e, case = res["best"], res["err"], res["case"]
        row = (f"| {case.name} | {case.t_end:g} | {b['exudyn']:.2f} | {b['reduced']:.2f} ({_um(e['reduced'])}) | "
               f"{b['old']:.2f} ({_um(e['old'])}) | ")
        if jit:
            row += f"{b['reduced_jit']:.2f} ({_um(e['reduced_jit'])}) | "
        row += (f"{b['exact']:.2f} ({_um(e['exact'])}) | {b['exudyn'] / b['reduced']:.1f} | "
                f"{b['exudyn'] / b['old']:.1f} | {b['exact'] / b['exudyn']:.2f} |")
        print(row)
    worst_speed = min(r["best"]["exudyn"] / r["best"]["reduced"] for r in results)
    worst_exact = max(r["best"]["exact"] / r["best"]["exudyn"] for r in results)
    print(f"\ntarget: reduced >= {TARGET_REDUCED_SPEEDUP:g}x faster than Exudyn: worst {worst_speed:.1f}x "
          f"-> {'met' if worst_speed >= TARGET_REDUCED_SPEEDUP else 'NOT met'}")
    print(f"target: exact within {TARGET_EXACT_RATIO:g}x of Exudyn at matched accuracy: worst {worst_exact:.2f}x "
          f"(max exact tip diff to Exudyn {_um(max(r['err']['exact'] for r in results))} um) "
          f"-> {'met' if worst_exact <= TARGET_EXACT_RATIO else 'NOT met'}")

    print("\n## Model build [s] (fresh process each, imports excluded)\n")
    print("| model | time s | target |")
    print("|---|---|---|")
    for key, label in (("default", "ArmModel, 3 links x 3 coordinates (default basis: F, M, q shapes)"),
                       ("loaded3", "ArmModel, 3 links x 3 loaded modes (old basis, 3 modes)")):
        s = builds[key]["build_s"]
        print(f"| {label} | {s:.2f} | <= {TARGET_BUILD_S:g} s: {'met' if s <= TARGET_BUILD_S else 'NOT met'} |")
    for n, (name, first, cached, was_filled) in exact_builds.items():
        note = " (cache was not empty: --cache)" if was_filled else ""
        print(f"| ExactArm {n} links ({name}), first build{note}: init + compile + simulate | "
              f"{first['total_s']:.2f} (compile/load {first['sim_build_s']:.2f}, integrate "
              f"{first['integrate_s']:.2f}) | |")
        print(f"| ExactArm {n} links ({name}), cached on disk: init + load + simulate | "
              f"{cached['total_s']:.2f} (load {cached['sim_build_s']:.2f}, integrate {cached['integrate_s']:.2f}) | |")
    print(f"\n(total {time.perf_counter() - t_start:.0f} s)")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
