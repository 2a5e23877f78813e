"""Writes a gantry design run: design.json, the figures (Figs. 4, 5, 6, 8, 9, 11 and the design
bounds) and report.md with numbers, figures and the equations used side by side."""

from __future__ import annotations

import math
from pathlib import Path

from ..plots.gantry import DESIGN_FIGURES
from .gantry_output import METHOD_TITLES, advice_lines, bound_keys, conflict_lines, study_to_dict, window_notes
from .provenance import RUN_FILE
from .writers import OutputFolder, dumps

__all__ = ["DESIGN_FILES", "design_files", "design_report", "write_design_outputs"]

DESIGN_FILES = ("design.json", "report.md", RUN_FILE)


def design_files() -> tuple[str, ...]:
    """Every file a design run may write (the figures of :data:`DESIGN_FIGURES` as NAME.png)."""
    return DESIGN_FILES + tuple(f"{name}.png" for name in DESIGN_FIGURES)


def write_design_outputs(study, out_dir: Path, progress=None, run=None) -> list[Path]:
    """design.json, report.md, the figures and (with ``run``, the run's record) run.json of a
    design study, all of them or none (:class:`OutputFolder`). Returns the files written."""
    from ..plots import gantry as gp
    data = study_to_dict(study, study.inputs, study.reference)
    out_dir = Path(out_dir)
    with OutputFolder(out_dir, managed=design_files(), run=run) as tmp:
        (tmp / "design.json").write_text(dumps(data) + "\n")
        made = []
        for name, build in gp.design_figure_builders(study).items():
            if progress:
                progress(f"figure {name}.png")
            fig = build()
            fig.savefig(tmp / f"{name}.png", dpi=110)
            made.append(name)
            del fig
        (tmp / "report.md").write_text(design_report(study, data, made))
    files = ["design.json", "report.md"] + ([RUN_FILE] if run is not None else []) + [f"{n}.png" for n in made]
    return [out_dir / f for f in files]


def _b(v) -> str:
    if v is None:
        return "none"
    if isinstance(v, float) and math.isinf(v):
        return "∞"
    return f"{v:.4g}"


def _window_text(win) -> str:
    if win.feasible is None:
        return "**no feasible β**"
    lo, hi = win.feasible
    return f"**{_b(lo)} ≤ β ≤ {_b(hi)}** (lower end set by `{win.lower_set_by}`, upper by `{win.upper_set_by}`)"


def _comparison(study, ref) -> list[str]:
    """Where the corrected formulas and the FE model change the published conclusions, and
    why. Each sentence is written only when the numbers bear it out."""
    w, g = study.windows, study.gantry
    cfb, feb = w["closed_form"].bounds, w["fe"].bounds
    out = []

    def close(a, b, tol=0.03):
        return a is not None and b is not None and abs(a - b) <= tol * max(abs(b), 1e-12)

    bw = ref.get("bandwidth_min")
    if bw is not None:
        ex = w["exact_ratio"].bounds["bandwidth_min"].value
        fe_v, cf_v = feb["bandwidth_min"].value, cfb["bandwidth_min"].value
        text = (f"- **Bandwidth bound.** Published: β ≥ {bw:g}. Eq. (1) with f₀ = {study.clamped_fundamental_hz:.1f} "
                "Hz "
                f"(clamped, head at its worst position) gives β ≥ {_b(cf_v)}"
                + (" (close: the paper read its value off Fig. 4). " if close(cf_v, bw) else ". ")
                + f"Eq. (1) is Harris's empirical ratio for a bare beam (within 2.4 % of the exact ratio for n = 1); "
                f"the exact bare-beam ratio gives β ≥ {_b(ex)} and the FE model with the head on the beam β ≥ "
                f"{_b(fe_v)}.")
        if g.head_mass > 0 and fe_v is not None and cf_v is not None and not close(fe_v, cf_v, 0.01):
            text += (" With the head on the beam the ratio of the fundamental to its clamped value is not the "
                     "bare beam's, so the bare-beam ratio applied to the with-head frequency is "
                     + ("conservative here." if fe_v <= cf_v else "unconservative here: use the FE bound."))
        out.append(text)
    he = ref.get("head_error_min")
    if he is not None:
        pr = w["printed_eq2"].bounds["head_error_min"]
        mid = study.midspan_head_error_min
        worst = cfb["head_error_min"].value
        text = (f"- **Head-error bound.** Published: β ≥ about {he:g}. With Eq. (2) corrected (erratum E3) the bound "
                f"is β ≥ {_b(worst)} for the worst head position over the travel; the FE model gives "
                f"β ≥ {_b(feb['head_error_min'].value)}. With the head held at mid-travel it is β ≥ {_b(mid)}"
                + (" (close to the published value)" if close(mid, he, 0.05) else "") + ".")
        if mid is not None and worst is not None and worst > mid * 1.001:
            text += (" Off the middle the delayed joint's influence function δᵢ exceeds ½ while the inertial "
                     "deflection has barely fallen, so the worst position lies off centre (Fig. 11) and needs "
                     "the stiffer joint.")
        if g.head_mass > 0 and req_accel(study) > 0:
            pr_text = (f"β ≥ {_b(pr.value)}" if pr.value is not None else
                       f"no β at all (at best {min(pr.at_beta_0, pr.at_beta_inf) * 1e6:.1f} µm)")
            text += (f" Eq. (2) as printed would give {pr_text}: its head term is too large by 1/(ξ(1−ξ)), at "
                     "least a factor 4.")
            if pr.value is None and he is not None:
                text += " The published bound cannot have come from the printed form: the misprint is typographical."
        out.append(text)
    tq = ref.get("torque_max")
    if tq is not None:
        out.append(f"- **Torque bound.** Published: β ≤ {tq:g}; here β ≤ {_b(cfb['torque_max'].value)} "
                   f"(FE {_b(feb['torque_max'].value)}). Eqs. (11), (12) and (16) are correct as printed.")
    if bw is not None and he is not None:
        cf_win, fe_win = w["closed_form"], w["fe"]
        paper_sets = "the bandwidth" if bw >= he else "the head error"
        out.append(f"- **What sets the lower bound.** Published: {paper_sets} ({max(bw, he):g}). Here: "
                   f"`{cf_win.lower_set_by}` in the closed forms and `{fe_win.lower_set_by}` in the FE model. "
                   f"The window is {_window_text(cf_win)} by the closed forms and {_window_text(fe_win)} by FE.")
    return out


def _settles(t: float) -> str:
    return f"{t * 1e3:.3g} ms" if math.isfinite(t) else "— (does not settle)"


def _settling_text(study, sb) -> list[str]:
    """What the settling bound is and how it was found."""
    req, p = study.requirements, study.point
    n = len(study.settling_samples)
    text = (f"- **Settling bound** (not in the paper; docs/gantry_dynamics.md): the move of the file's "
            f"[move] table, simulated with its [drive], [servo] and [mismatch], must bring the head error into "
            f"±{req.settling_band * 1e6:g} µm within {req.settling_time_limit * 1e3:g} ms after the command. "
            f"It holds for β in " + ", ".join(f"[{_b(lo)}, {_b(hi)}]" for lo, hi in sb.intervals)
            + (" (none)" if not sb.intervals else "") + f"; {n} simulated moves, bisection to 1e-5 in β/(1+β). "
            f"At β = 0 the move settles in " + _settles(sb.at_beta_0)
            + ", with clamped joints (β = ∞) in " + _settles(sb.at_beta_inf) + ".")
    if sb.residual > 1e-2 * req.settling_time_limit:
        text += (f" The settling time jumps at the bound (by {sb.residual * 1e3:.3g} ms): the last exit from the band "
                 "moves to an earlier peak there, so the bound is where the requirement starts to hold, not a root.")
    if p.settling is not None:
        st = p.settling
        text += (f" At the evaluated β = {p.beta:.4g}: " + (f"{st['settling_time_s'] * 1e3:.3g} ms." if st["settled"]
                                                            else "the move does not settle."))
    return [text]


def req_accel(study) -> float:
    return study.requirements.acceleration


def design_report(study, data: dict, figures: list[str]) -> str:
    """report.md of a design study: the window, the bounds beside the paper's, the inputs, the
    equations with their numbers, the design point and the ``figures`` (names)."""
    g, req, p, w = study.gantry, study.requirements, study.point, study.windows
    L = [f"# {study.title}", "",
         f"flexmotion {data['flexmotion_version']} — dual-drive gantry design after Park et al., "
         "KSME Int. J. 17(4), 2003 (the paper's Fig. 10 procedure). SI units; β = k l/(6EI).", ""]
    L += ["## Result", "",
          f"- Closed forms (corrected): {_window_text(w['closed_form'])}",
          f"- Finite-element model: {_window_text(w['fe'])}", "",
          "Worst cases (the paper's Sec. 6): the head error with one joint delayed by the normal "
          "synchronous error and the other on command, at the maximum acceleration, for the worst "
          "head position over the travel; the joint torque as |M_a| (Eqs. (11)–(12)) plus |M_δy| "
          "(Eq. (16)) at the abnormal mismatch, at the worse joint and head position.", ""]
    for win in (w["closed_form"], w["fe"]):
        L += [f"- Note ({win.method}): {n}" for n in window_notes(win)]
    ref = study.reference or {}
    L += ["| bound | requirement | " + " | ".join(METHOD_TITLES[n] for n in w) + (" | paper |" if ref else " |"),
          "|---|---|" + "---|" * len(w) + ("---|" if ref else "")]
    for k in bound_keys(study):
        row = f"| `{k}` | {w['closed_form'].bounds[k].requirement} | " + " | ".join(_b(w[n].bounds[k].value) for n in w)
        L.append(row + (f" | {_b(ref.get(k))} |" if ref else " |"))
    L.append("")
    if study.settling_bound is not None:
        sb = study.settling_bound
        L += _settling_text(study, sb) + [""]
    for win in (w["closed_form"], w["fe"]):
        for c in conflict_lines(win):
            L.append(f"- Conflict ({win.method}): {c}")
        for a in advice_lines(win):
            L.append(f"  - {a}")
    if ref:
        L += ["", "## Where the corrected formulas change the paper's conclusions", ""]
        L += _comparison(study, ref)
        if ref.get("note"):
            L += ["", f"Reference values: {ref['note']}."]
    L += ["", "## Inputs", "",
          "| quantity | value |", "|---|---|",
          f"| beam length l | {g.length:.6g} m |",
          f"| bending stiffness EI | {g.EI:.6g} N·m² |",
          f"| beam mass per length m | {g.beam.mass_per_length:.6g} kg/m "
          f"({g.beam.mass_per_length * g.length:.4g} kg) |",
          f"| head mass M | {g.head_mass:g} kg, travel ξ ∈ [{g.travel[0]:g}, {g.travel[1]:g}] |",
          f"| clamped fundamental, bare / with head | {study.bare_clamped_fundamental_hz:.2f} Hz / "
          f"{study.clamped_fundamental_hz:.2f} Hz |",
          f"| required bandwidth | {req.bandwidth_hz:g} Hz |",
          f"| head-error limit at synchronous error, acceleration | {req.head_error_limit * 1e6:g} µm at "
          f"{req.sync_error_normal * 1e6:g} µm, {req.acceleration:g} m/s² |",
          f"| torque limit at abnormal mismatch | {req.torque_limit:g} N·m at {req.mismatch_abnormal * 1e6:g} µm |"]
    if g.carriage is not None:
        c = g.carriage
        L.append(f"| carriage d, e, s, h, c | {c.d:g}, {c.e:g}, {c.s:g}, {c.h:g}, {c.c:g} m; μ = {c.mu:g}, K_c = "
                 f"{c.K_c:g} 1/m |")
    L += ["", "Assumptions behind these numbers are written beside them in the input file.", ""]
    w_a, P_a = g.inertia_loads(req.acceleration)
    L += ["## Equations used, with the numbers", "",
          "| criterion | equation (corrected form) | value |", "|---|---|---|",
          "| bandwidth, Eq. (1) | $f_1 = f_0\\,(2/3)^2\\,[1 + \\tfrac12\\,6\\beta/(5+6\\beta)]^2$ | "
          f"f₀ = {study.clamped_fundamental_hz:.2f} Hz; at β = {p.beta:.4g}: Eq. (1) {p.frequencies_harris_hz[0]:.2f} "
          f"Hz, FE {p.frequencies_fe_hz[0]:.2f} Hz |",
          "| exact frequency equation | symmetric: $6\\beta[\\tan(\\lambda/2)+\\tanh(\\lambda/2)] + 2\\lambda = 0$; "
          "antisymmetric: $2\\lambda\\tan(\\lambda/2) = 6\\beta[1-\\tan(\\lambda/2)/\\tanh(\\lambda/2)]$ | "
          f"bare beam at β = {p.beta:.4g}: " + ", ".join(f"{f:.1f}" for f in p.frequencies_bare_exact_hz) + " Hz |",
          "| inertial deflection, Eq. (2) | $\\delta_m = "
          "-\\frac{w_a l^4}{24EI}\\xi(1-\\xi)[\\frac{1}{1+3\\beta}+\\xi(1-\\xi)] - "
          "\\frac{P_a l^3}{3EI}\\xi^2(1-\\xi)^2"
          "[1-\\frac{\\beta}{1+\\beta}(\\frac{5+6\\beta}{2+6\\beta}-\\xi(1-\\xi))]$ | "
          f"w_a = {w_a:.4g} N/m, P_a = {P_a:.4g} N |",
          "| influence functions, Eqs. (3)–(4) | $\\delta_1 = 1-\\xi-\\frac{\\beta}{1+\\beta}(3\\xi^2-2\\xi^3-\\xi)$, "
          "$\\delta_2 = 1-\\delta_1$ | |",
          "| head error, Eq. (5) | $e_F = \\delta_1 e_1 + \\delta_2 e_2 + \\delta_m$, one end delayed by the "
          "synchronous error | "
          f"worst at β = {p.beta:.4g}: {p.head_error_cf * 1e6:.2f} µm (FE {p.head_error_fe * 1e6:.2f} µm) |",
          "| rotational error (Fig. 6) | $\\theta = \\frac{e_2-e_1}{l}\\,\\frac{1+6\\beta\\xi(1-\\xi)}{1+\\beta}$ | "
          f"worst {p.rotation_per_mismatch_max:.4g} rad per m of mismatch |",
          "| joint moment, Eqs. (11)–(12) | $M_{a1} = \\frac{\\beta}{1+3\\beta}\\frac{w_a l^2}{4} + "
          "\\frac{\\beta}{(1+\\beta)(1+3\\beta)}\\{1+(1+3\\beta)(1-\\xi)\\}(1-\\xi)\\xi l P_a$ | |",
          "| mismatch moment, Eq. (16) | $M_{\\delta y} = EI\\,\\frac{\\beta}{1+\\beta}\\,\\frac{6\\delta_y}{l^2}$ | "
          f"worst total at β = {p.beta:.4g}: {p.joint_torque_cf:.1f} N·m (FE {p.joint_torque_fe:.1f} N·m) |"]
    if p.driving:
        d = p.driving
        L += ["| driving force, Eqs. (21)–(22) | $F_{By} = "
              "\\frac{d}{d-2e\\mu}\\{R_a + \\mu(R_g + \\frac{2M_a}{d} + F_{LM} + \\frac{M_g-M_{LM}}{e})\\}$ (case i) | "
              f"max {d['max_F_By_N']:.1f} N, cases: {', '.join(d['cases'])} |",
              "| self-locking, Eq. (23) | $d - 2e\\mu \\to 0$, $d - 2(e-s)\\mu \\to 0$ | "
              f"{d['denominators_m']['case_i']:.4g} m, {d['denominators_m']['case_ii']:.4g} m"
              f"{' — SELF-LOCKING' if d['self_locking'] else ' (no self-locking)'} |",
              "| driving-force difference, Eq. (24) | $\\Delta F_{By} = "
              "\\frac{d}{d-2e\\mu}\\{(\\alpha+\\mu) + "
              "[\\frac{2\\alpha\\beta}{1+\\beta}(1+\\mu\\frac{l}{d}) + \\mu(2+K_c l)]\\xi(1-\\xi)\\}(1-2\\xi)P_g$ | "
              f"max {d['max_difference_eq24_N']:.1f} N "
              f"(equilibrium of both carriages: {d['max_difference_N']:.1f} N) |"]
    feasible = w["fe"].feasible or w["closed_form"].feasible
    inside = feasible is not None and feasible[0] <= p.beta <= feasible[1]
    L += ["", f"## The design at β = {p.beta:.4g}" + ("" if inside else " (OUTSIDE the feasible window)"), "",
          f"Joint stiffness k = 6EIβ/l = {p.joint_stiffness:.4g} N·m/rad.", "",
          "| mode | FE with head [Hz] | exact, bare beam [Hz] | Eq. (1) × f₀,ₙ [Hz] |", "|---|---|---|---|"]
    for i, (a, b, c) in enumerate(zip(p.frequencies_fe_hz, p.frequencies_bare_exact_hz, p.frequencies_harris_hz)):
        L.append(f"| {i + 1} | {a:.2f} | {b:.2f} | {c:.2f} |")
    if study.warnings:
        L += ["", "**Warnings**", ""] + [f"- {m}" for m in study.warnings]
    L += ["", "## Figures", ""]
    for name in figures:
        L += [f"![{DESIGN_FIGURES[name]}]({name}.png)", "", f"*{DESIGN_FIGURES[name]}*", ""]
    L += ["## Errata of the printed paper", "",
          "See `docs/errata.md` in the flexmotion repository: E1 β = kl/(6EI) (the l was lost); "
          "E2 Eq. (1)'s normalisation for n > 1; E3 Eq. (2)'s head term needs ξ²(1−ξ)²; "
          "E4 Eqs. (7)–(8) lack the factor l on the head term; E5 Eq. (19) is misnumbered (4).", ""]
    L += ["## Run time", "", "| step | s |", "|---|---|"] + [f"| {k} | {v:.3f} |" for k, v in study.timings_s.items()]
    return "\n".join(L) + "\n"
