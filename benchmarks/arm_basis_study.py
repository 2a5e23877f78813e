"""Which link basis should the reduced arm model use by default? Accuracy against the
geometrically exact arm against cost, on the validation cases.

    .venv/bin/python benchmarks/arm_basis_study.py [--cases paper,vertical] [--quick]

For every case of ``benchmarks/validation/arm_cases.py`` and every basis variant of
:data:`VARIANTS` (the same on every link) the reduced ``ArmModel`` is simulated under the
case's joint torques from the case's start (at rest, static equilibrium at q0 with the joints
held there: ``flexmotion.arm.simulation.simulate`` finds it) and its tip is compared with the
geometrically exact ``ExactArm`` (default shapes, CVODES rtol 1e-10, atol 1e-12; run once per
case and kept in memory) on the same output grid:

- ``static``: |tip difference| at t = 0, both arms in their own static equilibrium at q0 (the
  static error of the basis; zero without gravity);
- ``move``: max |tip difference| over the move window; ``all``: over the whole run;
- ``hold``: (gravity cases) the static joint torques that hold the arm at q0 in its static
  equilibrium, τ = f_r(q, 0) with q = (q0, q_e*) (Eq. (2.1) at rest: M q̈ = 0), reduced against
  exact (``ExactArm.bias``), max over the joints [N·m]; the rigid holding torque (the case's
  first torque sample) is printed against the same exact value for scale.

Cost columns: the model's coordinates n = N + M (the direct OCP's compiled C grows steeply
with them), f_max = ω_max/2π with ω_max = sqrt(max eig(K_ee, M_ee(q0, 0))) as
``flexmotion.arm.methods.stiffest_mode_rad_s`` (the direct OCP's collocation step is
h = 2/ω_max, its solve time grows with 1/h), and the reduced simulation's wall time (model
build + ``simulate``; CVODES "auto": Adams below 100 Hz, BDF above).

Variants (:data:`VARIANTS`, per link): loaded 2 (today's default), 3, 4; locked 2; loaded 2 +
tip_moment; loaded 1 + tip_force, tip_moment; loaded 0, 1, 2 + tip_force, tip_moment, uniform;
and, extra, loaded 0 + tip_force, tip_moment (exact static tip at today's coordinate count).
Findings and the recommendation: docs/arm_basis.md.

``--quick``: four variants only (loaded 2, loaded 2 + M, loaded 1 + F,M, loaded 1 + F,M,q).
``--variants``: a comma-separated subset of the variant keys (``--list`` prints them).
``--floor``: also the reduced model with a rich basis (:data:`RICH`; slow: n = 18 for two links,
BDF): its difference to the exact arm is the floor of the second-order model (no basis goes
below it), and every variant's difference to it is its basis error alone.
``--exact-cache FILE.npz``: keep the exact runs on disk too (re-used when the case data and
settings match). ``--rtol/--atol``: the reduced simulation's tolerances (default 1e-9/1e-11).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse
import dataclasses
import hashlib
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE / "validation"))

from arm_cases import cases as all_cases  # noqa: E402

EXACT_RTOL, EXACT_ATOL = 1e-10, 1e-12


@dataclass(frozen=True)
class Variant:
    key: str
    label: str
    basis: str
    n_modes: int
    static_shapes: tuple = ()


VARIANTS = (
    Variant("L2", "loaded 2 (default)", "loaded", 2),
    Variant("L3", "loaded 3", "loaded", 3),
    Variant("L4", "loaded 4", "loaded", 4),
    Variant("K2", "locked 2", "locked", 2),
    Variant("L2M", "loaded 2 + M", "loaded", 2, ("tip_moment",)),
    Variant("L1FM", "loaded 1 + F,M", "loaded", 1, ("tip_force", "tip_moment")),
    Variant("L0FMq", "loaded 0 + F,M,q", "loaded", 0, ("tip_force", "tip_moment", "uniform")),
    Variant("L1FMq", "loaded 1 + F,M,q", "loaded", 1, ("tip_force", "tip_moment", "uniform")),
    Variant("L2FMq", "loaded 2 + F,M,q", "loaded", 2, ("tip_force", "tip_moment", "uniform")),
    Variant("L0FM", "loaded 0 + F,M", "loaded", 0, ("tip_force", "tip_moment")),   # extra: today's n
)
QUICK = ("L2", "L2M", "L1FM", "L1FMq")
# --floor: the reduced model with a rich basis, as converged in its basis as it gets; a variant's
# difference to it is its basis error, the rich basis' difference to the exact arm is the floor
# that the second-order model itself sets (no basis goes below it).
RICH = Variant("RICH", "loaded 4 + F,M,q,lin", "loaded", 4, ("tip_force", "tip_moment", "uniform", "linear"))


# -- exact reference ------------------------------------------------------------------------------
_EXACT: dict = {}


def _case_digest(case) -> str:
    h = hashlib.sha1()
    for a in (case.q0_r, case.t_samples, case.tau_samples, np.asarray(case.gravity, float),
              np.array([case.t_end, case.dt_out])):
        h.update(np.ascontiguousarray(a, float).tobytes())
    h.update(repr([dataclasses.astuple(s) for s in case.links]).encode())
    return h.hexdigest()[:16]


def exact_reference(case, cache_file=None) -> dict:
    """The exact arm on the case (memoised per case; optionally on disk): t, tip, the static
    tip and holding torque at q0, wall time."""
    from flexmotion.arm.exact import DEFAULT_SHAPES, ExactArm
    key = (case.name, _case_digest(case), DEFAULT_SHAPES, EXACT_RTOL, EXACT_ATOL)
    if key in _EXACT:
        return _EXACT[key]
    tag = "_".join(str(k) for k in key)
    if cache_file is not None and Path(cache_file).exists():
        with np.load(cache_file, allow_pickle=False) as z:
            if f"{tag}/tip" in z:
                out = {k: z[f"{tag}/{k}"] for k in ("t", "tip", "hold", "tip0")}
                out["wall_s"] = float(z[f"{tag}/wall_s"])
                out["cached"] = True
                _EXACT[key] = out
                return out
    N = case.n_joints
    t0 = time.perf_counter()
    arm = ExactArm(case.links, gravity=case.gravity)
    a = arm.static_equilibrium(case.q0_r)
    q = np.concatenate([case.q0_r, a])
    hold = arm.bias(q, np.zeros(arm.n))[:N]
    res = arm.simulate(case.t_samples, case.tau_samples, case.q0_r, case.t_end, case.dt_out,
                       rtol=EXACT_RTOL, atol=EXACT_ATOL)
    out = {"t": res.t, "tip": res.tip, "hold": hold, "tip0": arm.tip(q), "wall_s": time.perf_counter() - t0,
           "cached": False}
    _EXACT[key] = out
    if cache_file is not None:
        old = {}
        if Path(cache_file).exists():
            with np.load(cache_file, allow_pickle=False) as z:
                old = {k: z[k] for k in z.files}
        old.update({f"{tag}/{k}": np.asarray(out[k]) for k in ("t", "tip", "hold", "tip0", "wall_s")})
        np.savez(cache_file, **old)
    return out


# -- reduced model ------------------------------------------------------------------------------------
def build_model(case, v: Variant):
    from flexmotion.arm.model import ArmModel, ArmOptions
    links = [dataclasses.replace(s, n_modes=v.n_modes) for s in case.links]
    return ArmModel(links, ArmOptions(basis=v.basis, gravity=case.gravity, static_shapes=v.static_shapes))


def omega_max(model, q_r) -> float:
    """sqrt(max eig(K_ee, M_ee)) at (q_r, 0) [rad/s] (methods.stiffest_mode_rad_s)."""
    N = model.n_joints
    q = np.concatenate([np.asarray(q_r, float), np.zeros(model.n_elastic)])
    M_ee = model.mass_matrix(q).full()[N:, N:]
    return float(np.sqrt(scipy.linalg.eigh(model.K_ee, M_ee, eigvals_only=True).max()))


def run_variant(case, v: Variant, ref: dict, rtol: float, atol: float, floor: dict | None = None,
                jit: bool = False) -> dict:
    from flexmotion.arm.simulation import simulate
    N = case.n_joints
    t0 = time.perf_counter()
    model = build_model(case, v)
    build_s = time.perf_counter() - t0
    w = omega_max(model, case.q0_r)
    qe = model.static_equilibrium(case.q0_r)
    q = np.concatenate([case.q0_r, qe])
    hold = model.bias(q, np.zeros(model.n)).full().ravel()[:N]
    t1 = time.perf_counter()
    res = simulate(model, case.t_samples, case.tau_samples, case.q0_r, case.t_end, case.dt_out, rtol=rtol, atol=atol,
                   jit=jit)
    sim_s = time.perf_counter() - t1
    tip = res.tip
    if res.t.shape != ref["t"].shape or not np.allclose(res.t, ref["t"], atol=1e-12):
        tip = np.column_stack([np.interp(ref["t"], res.t, res.tip[:, j]) for j in range(2)])
    d = np.linalg.norm(tip - ref["tip"], axis=1)
    t = ref["t"]
    move = (t >= case.move[0] - 1e-12) & (t <= case.move[1] + 1e-12)
    dropped = sorted({s for lm in model.reduced for s in lm.static_shapes_dropped})
    basis_err = None
    if floor is not None:
        db = np.linalg.norm(tip - floor["tip"], axis=1)
        basis_err = {"static": float(db[0]), "move": float(db[move].max()), "all": float(db.max())}
    return {"tip": tip, "basis_err": basis_err, "variant": v, "n": model.n,
            "omega": w, "f_hz": w / (2 * np.pi), "h_ms": 2e3 / w,
            "static": float(d[0]), "move": float(d[move].max()), "all": float(d.max()),
            "hold": float(np.abs(hold - ref["hold"]).max()) if any(case.gravity) else None,
            "hold_tau": hold, "build_s": build_s, "sim_s": sim_s, "wall_s": build_s + sim_s,
            "integrator": res.stats.get("integrator"), "dropped": dropped,
            "frequencies_hz": [np.round(lm.basis_frequencies_hz, 1).tolist() for lm in model.reduced]}


# -- report -------------------------------------------------------------------------------------------
def _um(x):
    return f"{x * 1e6:.2f}"


def table(rows) -> str:
    """Markdown: per case and variant the cost and the tip differences to the exact arm; with
    --floor also to the rich reduced basis (the basis error alone)."""
    floor = any(r.get("basis_err") for _, r in rows)
    head = ("| case | variant | n | f_max [Hz] | h [ms] | static [µm] | move max [µm] | all max [µm] "
            "| hold err [N·m] |" + (" basis err: static / move / all [µm] |" if floor else "") + " wall [s] |")
    ncol = head.count("|") - 1
    out = [head, "|" + "|".join(["---"] * ncol) + "|"]
    for case, r in rows:
        if "error" in r:
            out.append(f"| {case} | {r['variant'].label} |" + " – |" * (ncol - 3) + f" failed: {r['error']} |")
            continue
        hold = "–" if r["hold"] is None else f"{r['hold']:.2e}"
        b = r.get("basis_err")
        if not floor:
            be = ""
        else:
            be = " – |" if b is None else f" {_um(b['static'])} / {_um(b['move'])} / {_um(b['all'])} |"
        out.append(f"| {case} | {r['variant'].label} | {r['n']} | {r['f_hz']:.1f} | {r['h_ms']:.2f} | "
                   f"{_um(r['static'])} | {_um(r['move'])} | {_um(r['all'])} | {hold} |{be} {r['wall_s']:.1f} |")
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default=None, help="comma-separated case names (or a-d); default all")
    ap.add_argument("--quick", action="store_true", help=f"variants {', '.join(QUICK)} only")
    ap.add_argument("--variants", default=None, help="comma-separated variant keys (see --list)")
    ap.add_argument("--list", action="store_true", help="list the variants and exit")
    ap.add_argument("--rtol", type=float, default=1e-9, help="reduced simulation rtol (default 1e-9)")
    ap.add_argument("--atol", type=float, default=1e-11, help="reduced simulation atol (default 1e-11)")
    ap.add_argument("--exact-cache", default=None, help="npz file to keep the exact runs in between invocations")
    ap.add_argument("--floor", action="store_true",
                    help=f"also run the reduced model with a rich basis ({RICH.label}) and report each "
                         "variant's basis error against it")
    args = ap.parse_args(argv)
    if args.list:
        for v in VARIANTS:
            print(f"  {v.key:6s} {v.label:20s} basis {v.basis}, {v.n_modes} modes, static {list(v.static_shapes)}")
        return 0
    keys = [v.key for v in VARIANTS]
    if args.variants:
        keys = [k.strip() for k in args.variants.split(",") if k.strip()]
    elif args.quick:
        keys = list(QUICK)
    by_key = {v.key: v for v in VARIANTS}
    unknown = [k for k in keys if k not in by_key]
    if unknown:
        ap.error(f"unknown variant(s) {unknown}: choose from {', '.join(by_key)}")
    variants = [by_key[k] for k in keys]
    from flexmotion.arm.exact import DEFAULT_SHAPES
    rows = []
    for name, case in all_cases(args.cases).items():
        print(f"\n=== {name}: {case.description}; {case.n_joints} links, gravity {case.gravity}, "
              f"move {case.move[0]:g}-{case.move[1]:g} s of 0-{case.t_end:g} s", flush=True)
        ref = exact_reference(case, args.exact_cache)
        print(f"  exact arm ({DEFAULT_SHAPES} shapes/link, rtol {EXACT_RTOL:g}): {ref['wall_s']:.1f} s"
              f"{' (cached)' if ref['cached'] else ''}", flush=True)
        if any(case.gravity):
            rigid = np.asarray(case.tau_samples[0])
            print(f"  holding torque at q0, exact: {np.round(ref['hold'], 5).tolist()} N*m; rigid holding torque "
                  f"{np.round(rigid, 5).tolist()} N*m (off by {np.abs(rigid - ref['hold']).max():.2e} N*m)")
        floor = None
        if args.floor:
            try:
                floor = run_variant(case, RICH, ref, args.rtol, args.atol)
                print(f"  {RICH.label:20s} n {floor['n']:2d} (the floor: second-order model, basis converged) | "
                      f"static {_um(floor['static'])} | move {_um(floor['move'])} | all {_um(floor['all'])} um | "
                      f"{floor['build_s']:.1f} + {floor['sim_s']:.1f} s", flush=True)
                rows.append((name, floor))
            except Exception as exc:
                print(f"  {RICH.label:20s} FAILED {type(exc).__name__}: {exc}", flush=True)
                floor = None
        for v in variants:
            try:
                r = run_variant(case, v, ref, args.rtol, args.atol, floor)
            except Exception as exc:          # a failed variant is reported, the study goes on
                r = {"variant": v, "error": f"{type(exc).__name__}: {exc}"[:120]}
                print(f"  {v.label:20s} FAILED {r['error']}", flush=True)
                rows.append((name, r))
                continue
            hold = "" if r["hold"] is None else f" | hold {r['hold']:.2e} N*m"
            if r["basis_err"] is not None:
                b = r["basis_err"]
                hold += f" | basis err {_um(b['static'])} / {_um(b['move'])} / {_um(b['all'])} um"
            extra = f" (dropped: {', '.join(r['dropped'])})" if r["dropped"] else ""
            print(f"  {v.label:20s} n {r['n']:2d} | f_max {r['f_hz']:7.1f} Hz, h {r['h_ms']:6.2f} ms | static "
                  f"{_um(r['static']):>8s} | move {_um(r['move']):>8s} | all {_um(r['all']):>8s} um{hold} | "
                  f"{r['build_s']:.1f} + {r['sim_s']:.1f} s ({r['integrator']}){extra}", flush=True)
            print(f"  {'':20s} basis frequencies per link [Hz]: {r['frequencies_hz']}", flush=True)
            rows.append((name, r))
    print("\n" + table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
