"""flexmotion's geometrically exact arm (``flexmotion.arm.exact.ExactArm``) and its reduced
arm (``ArmModel``) against Exudyn on the validation cases of ``arm_cases.py``.

    .venv/bin/python benchmarks/validation/arm_exact_exudyn.py [--cases a,b] [--quick]

For every case the three models get the same joint torques (the rigid-model torques of the
case's move, linear between 1 ms samples) from the same state: at rest at the case's q0, in
static equilibrium under gravity with the joints held there. Printed per case:

- Exudyn (``arm_exudyn.simulate_exudyn``: 3-node geometrically exact beams, generalized-α):
  the reference (8 elements per link, 0.25 ms) and how far the tip moves with twice the
  elements, half the step and both (its discretisation error), plus cheaper runs;
- ExactArm with 3..7 Legendre shapes per link (``--shapes``) against its own most converged
  run (8 shapes, CVODES rtol 1e-10) and against Exudyn;
- the reduced ArmModel (loaded basis, 2 modes per link, 20 elements) against Exudyn;
- the max tip difference during the move and over the whole run, joint-angle and link-tip
  deflection differences, and the wall times (model build + simulation, each model's own).

A markdown table closes the report: ExactArm at its default shapes per link; "matched K" is
the fewest shapes whose error against the exact model's own reference is at most the Exudyn
reference's discretisation error (both models then equally far from converged).

``--quick``: the Exudyn reference only (no convergence runs), ExactArm with its default
shapes only. ``--kelvin-voigt BETA``: a diagnostic, the same runs with bending damping
β·EI·κ̇ in every link of all three models (Exudyn ``bendingDamping``, ExactArm
``kelvin_voigt``, ArmModel Rayleigh (0, β)); it damps the high modes (ζ = βω/2) that the
undamped runs carry to the end. ``--exact-jit``: ExactArm.simulate(jit=True).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from arm_cases import cases as all_cases  # noqa: E402
from arm_exudyn import _quiet_c_output, path_difference, simulate_exudyn  # noqa: E402

TARGET_UM = 5.0              # the issue's target for |tip_exact − tip_Exudyn|
EXACT_SHAPES = (3, 4, 5, 6, 7)
EXACT_REF = (8, 1e-10, 1e-12)   # shapes, rtol, atol of the exact model's own reference


@dataclass
class Run:
    label: str
    t: np.ndarray
    tip: np.ndarray
    q: np.ndarray                  # (n_t, N) joint angles
    defl: np.ndarray               # (n_t, N) link tip deflections in the hub frames
    wall_s: float                  # build + simulate
    detail: dict = field(default_factory=dict)


def _um(x):
    return x * 1e6


OPTIONS = {"kelvin_voigt": None, "exact_jit": False}   # set by main()


def run_exudyn(case, n_el, step, quiet=True):
    with _quiet_c_output() if quiet else _nullcontext():
        r = simulate_exudyn(case.t_samples, case.tau_samples, case.q0_r, case.t_end, case.dt_out, n_el, step,
                            case.links, gravity=case.gravity, kelvin_voigt=OPTIONS["kelvin_voigt"])
    return Run(f"Exudyn {n_el} el., {step * 1e3:g} ms", r.t, r.tip, r.q, r.tip_deflection, r.build_s + r.simulate_s,
               {"build_s": r.build_s, "simulate_s": r.simulate_s, "n_el": n_el, "step": step})


class _nullcontext:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


def run_exact(case, shapes, rtol=1e-8, atol=1e-10):
    from flexmotion.arm.exact import ExactArm
    t0 = time.perf_counter()
    arm = ExactArm(case.links, gravity=case.gravity, shapes_per_link=shapes, kelvin_voigt=OPTIONS["kelvin_voigt"])
    build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    extra = {"jit": True} if OPTIONS["exact_jit"] else {}
    res = arm.simulate(case.t_samples, case.tau_samples, case.q0_r, case.t_end, case.dt_out, rtol=rtol, atol=atol,
                       **extra)
    sim_s = time.perf_counter() - t0
    N = arm.n_joints
    defl = np.array([arm.link_tip_deflection(qk) for qk in res.q])
    return Run(f"ExactArm {shapes} shapes/link" + ("" if rtol == 1e-8 else f", rtol {rtol:g}"), res.t, res.tip,
               res.q[:, :N], defl, build_s + sim_s,
               {"build_s": build_s, "simulate_s": sim_s, "integrator_s": res.wall_time_s, "shapes": shapes,
                "integrator": res.stats.get("integrator")})


def run_reduced(case, modes=2, elements=20):
    from flexmotion.arm.model import ArmModel, ArmOptions
    from flexmotion.arm.simulation import simulate
    links = [dataclasses.replace(s, n_modes=modes, n_elements=elements) for s in case.links]
    t0 = time.perf_counter()
    beta = OPTIONS["kelvin_voigt"]
    model = ArmModel(links, ArmOptions(basis="loaded", gravity=case.gravity,
                                       rayleigh=None if beta is None else (0.0, float(beta)), static_shapes=()))
    build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    with _quiet_c_output():
        res = simulate(model, case.t_samples, case.tau_samples, case.q0_r, case.t_end, case.dt_out)
    sim_s = time.perf_counter() - t0
    N = model.n_joints
    qe = res.q[:, N:]
    defl, o = [], 0
    for lm, k in zip(model.reduced, model.n_modes):
        defl.append(qe[:, o:o + k] @ lm.tip_deflection)
        o += k
    return Run(f"reduced ArmModel {modes} modes/link, {elements} el.", res.t, res.tip, res.q[:, :N],
               np.column_stack(defl), build_s + sim_s,
               {"build_s": build_s, "simulate_s": sim_s, "integrator_s": res.wall_time_s,
                "integrator": res.stats.get("integrator")})


def _on(ref: Run, run: Run):
    """``run``'s tip, q and deflections on ``ref``'s time grid."""
    if run.t.shape == ref.t.shape and np.allclose(run.t, ref.t, atol=1e-12):
        return run.tip, run.q, run.defl

    def interp(a):
        return np.column_stack([np.interp(ref.t, run.t, a[:, j]) for j in range(a.shape[1])])
    return interp(run.tip), interp(run.q), interp(run.defl)


def compare(case, ref: Run, run: Run) -> dict:
    tip, q, defl = _on(ref, run)
    mxm, rmsm = path_difference(ref.t, tip, ref.tip, case.move)
    mxa, rmsa = path_difference(ref.t, tip, ref.tip)
    return {"move_max": mxm, "move_rms": rmsm, "all_max": mxa, "all_rms": rmsa,
            "t0_diff": float(np.linalg.norm(tip[0] - ref.tip[0])),
            "dq": float(np.abs(q - ref.q).max()), "dw": float(np.abs(defl - ref.defl).max())}


def rest_drift(case, run: Run) -> float:
    """max |tip(t) − tip(0)| over the rest before the move [m]."""
    sel = run.t <= case.move[0] + 1e-12
    return float(np.linalg.norm(run.tip[sel] - run.tip[0], axis=1).max())


def _line(label, c, wall=None, extra=""):
    w = "" if wall is None else f" {wall:8.3f} s"
    return (f"    {label:40s} move max {_um(c['move_max']):9.3f} um, RMS {_um(c['move_rms']):8.3f} | all max "
            f"{_um(c['all_max']):9.3f} um | t=0 {_um(c['t0_diff']):8.3f} um | dq {c['dq'] * 1e6:8.3f} urad | "
            f"dw {_um(c['dw']):8.3f} um |{w}{extra}")


def run_case(case, quick, ne, h, shapes_list):
    print(f"\n=== case {case.name}: {case.description}")
    print(f"  {case.n_joints} links, gravity {case.gravity} m/s^2, q0 = {np.round(case.q0_r, 4).tolist()} rad, "
          f"move {case.move[0]:g}-{case.move[1]:g} s, run 0-{case.t_end:g} s, output every {case.dt_out * 1e3:g} ms; "
          f"max |tau| = {np.round(np.abs(case.tau_samples).max(0), 3).tolist()} N*m")
    out = {"case": case}

    # ---- Exudyn reference and its convergence ---------------------------------------------------
    ref = run_exudyn(case, ne, h)
    out["exudyn"] = ref
    print(f"  Exudyn reference {ne} el./link, {h * 1e3:g} ms: build {ref.detail['build_s']:.3f} s "
          f"(incl. static solve), simulate {ref.detail['simulate_s']:.3f} s; max |w_i(l)| = "
          f"{np.round(np.abs(ref.defl).max(0) * 1e3, 2).tolist()} mm, "
          f"at t = 0 {np.round(ref.defl[0] * 1e3, 3).tolist()} mm")
    conv = {}
    if not quick:
        ladder = [("mesh x2", 2 * ne, h), ("step /2", ne, h / 2), ("both", 2 * ne, h / 2),
                  ("mesh /2", max(1, ne // 2), h), ("step x2", ne, 2 * h), ("step x4", ne, 4 * h)]
        print("  Exudyn convergence: change of the tip against the reference")
        for key, n, hh in ladder:
            r = run_exudyn(case, n, hh)
            c = compare(case, ref, r)
            conv[key] = (r, c)
            print(_line(f"{key} ({n} el., {hh * 1e3:g} ms)", c, r.wall_s))
        out["exudyn_error"] = max(conv[k][1]["all_max"] for k in ("mesh x2", "step /2", "both"))
        print(f"  => Exudyn reference's discretisation error (max over mesh x2, step /2, both; whole run): "
              f"{_um(out['exudyn_error']):.3f} um")
    out["exudyn_conv"] = conv

    # ---- ExactArm ----------------------------------------------------------------------------------
    from flexmotion.arm.exact import DEFAULT_SHAPES
    shapes_list = (DEFAULT_SHAPES,) if quick else tuple(shapes_list)
    exact = {}
    for K in shapes_list:
        exact[K] = run_exact(case, K)
    own = None
    if not quick:
        Kr, rt, at = EXACT_REF
        own = run_exact(case, Kr, rt, at)
        print(f"  ExactArm against its own reference ({Kr} shapes/link, rtol {rt:g}, atol {at:g}: {own.wall_s:.3f} s)")
        for r in exact.values():
            c = compare(case, own, r)
            r.detail["self_error"] = c["all_max"]
            print(_line(r.label, c, r.wall_s))
    print("  ExactArm against the Exudyn reference")
    for r in exact.values():
        c = compare(case, ref, r)
        r.detail["vs_exudyn"] = c
        print(_line(r.label, c, r.wall_s, f" (CVODES {r.detail['integrator']} {r.detail['integrator_s']:.3f} s)"))
    if own is not None:
        c = compare(case, ref, own)
        own.detail["vs_exudyn"] = c
        print(_line(own.label, c, own.wall_s))
        if conv:
            best = conv["both"][0]
            c = compare(case, best, own)
            print(_line(f"  ... against Exudyn {2 * ne} el., {h / 2 * 1e3:g} ms", c))
            out["exact_vs_best"] = c
    out["exact"], out["exact_own"] = exact, own

    # ---- reduced model ------------------------------------------------------------------------------
    red = run_reduced(case)
    red.detail["vs_exudyn"] = compare(case, ref, red)
    print("  reduced model against the Exudyn reference")
    print(_line(red.label, red.detail["vs_exudyn"], red.wall_s, f" ({red.detail['integrator']})"))
    out["reduced"] = red

    if any(case.gravity):
        print(f"  at-rest drift before the move (max |tip(t) - tip(0)|, t <= {case.move[0]:g} s) under the rigid "
              f"holding torques: Exudyn {_um(rest_drift(case, ref)):.2f} um, ExactArm "
              f"{_um(rest_drift(case, exact[max(exact)])):.2f} um, reduced {_um(rest_drift(case, red)):.2f} um")
    return out


def _matched(res):
    """The exact model at the Exudyn reference's accuracy: the fewest shapes whose error
    against the exact model's own reference is at most the Exudyn reference's
    discretisation error (None in quick mode)."""
    err = res.get("exudyn_error")
    if err is None:
        return None
    ok = [K for K, r in sorted(res["exact"].items()) if r.detail.get("self_error", np.inf) <= max(err, 1e-9)]
    return ok[0] if ok else max(res["exact"])


def table(results, quick):
    from flexmotion.arm.exact import DEFAULT_SHAPES
    rows = ["| case | Exudyn ref: time s (discr. error um) | ExactArm K | exact vs Exudyn: move max / all max um | "
            "exact time s | exact / Exudyn time | matched K: time s, ratio | "
            "reduced vs Exudyn: move max / all max um | reduced time s | Exudyn / reduced time |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for res in results:
        case, ref, red = res["case"], res["exudyn"], res["reduced"]
        K = DEFAULT_SHAPES if DEFAULT_SHAPES in res["exact"] else max(res["exact"])
        ex = res["exact"][K]
        c, cr = ex.detail["vs_exudyn"], red.detail["vs_exudyn"]
        err = res.get("exudyn_error")
        err_s = "n/a" if err is None else f"{_um(err):.2f}"
        Km = _matched(res)
        m = "n/a" if Km is None else (f"K={Km}: {res['exact'][Km].wall_s:.2f} s, "
                                      f"{res['exact'][Km].wall_s / ref.wall_s:.2f}")
        rows.append(f"| {case.name} | {ref.wall_s:.2f} ({err_s}) | {K} | "
                    f"{_um(c['move_max']):.2f} / {_um(c['all_max']):.2f} | "
                    f"{ex.wall_s:.2f} | {ex.wall_s / ref.wall_s:.2f} | {m} | {_um(cr['move_max']):.1f} / "
                    f"{_um(cr['all_max']):.1f} | {red.wall_s:.2f} | {ref.wall_s / red.wall_s:.1f} |")
    return "\n".join(rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", default=None, help="comma-separated case names or letters a-d (default: all)")
    ap.add_argument("--quick", action="store_true", help="Exudyn reference only, ExactArm default shapes only")
    ap.add_argument("--elements", type=int, default=8, help="quadratic Exudyn elements per link (reference)")
    ap.add_argument("--step", type=float, default=2.5e-4, help="Exudyn time step [s] (reference)")
    ap.add_argument("--shapes", default=",".join(map(str, EXACT_SHAPES)), help="ExactArm shapes per link to run")
    ap.add_argument("--kelvin-voigt", type=float, default=None, metavar="BETA",
                    help="diagnostic: bending damping beta*EI*dkappa/dt [s] in all three models (default: none)")
    ap.add_argument("--exact-jit", action="store_true", help="ExactArm.simulate(jit=True)")
    args = ap.parse_args(argv)
    OPTIONS.update(kelvin_voigt=args.kelvin_voigt, exact_jit=args.exact_jit)
    try:
        selected = all_cases(args.cases)
    except KeyError as exc:
        print(exc.args[0], file=sys.stderr)
        return 2
    shapes = [int(s) for s in args.shapes.split(",") if s.strip()]
    t0 = time.perf_counter()
    results = [run_case(c, args.quick, args.elements, args.step, shapes) for c in selected.values()]
    damp = "undamped" if args.kelvin_voigt is None else f"Kelvin-Voigt beta = {args.kelvin_voigt:g} s in all models"
    print(f"\nSummary ({damp}; tip of the last link; Exudyn reference {args.elements} el./link, "
          f"{args.step * 1e3:g} ms; target |exact - Exudyn| <= {TARGET_UM:g} um; "
          "wall times = model build + simulation):\n")
    print(table(results, args.quick))
    bad = [r["case"].name for r in results
           if _um(r["exact"][max(r["exact"])].detail["vs_exudyn"]["all_max"]) > TARGET_UM]
    print(f"\nExactArm within {TARGET_UM:g} um of Exudyn over the whole run: "
          + ("all cases" if not bad else "NOT for " + ", ".join(bad)))
    print(f"(total {time.perf_counter() - t0:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
