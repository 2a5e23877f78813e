"""Gantry design results as JSON, a terminal summary and a Markdown report."""

from __future__ import annotations

import math
from dataclasses import asdict

from .. import __version__
from ..gantry.study import DesignStudy

BOUND_KEYS = ("bandwidth_min", "head_error_min", "torque_max")
SETTLING_KEY = "settling_min"   # the simulated settling-time bound, only with that requirement
METHOD_TITLES = {
    "closed_form": "closed forms (corrected), Eq. (1) Harris for the bandwidth",
    "exact_ratio": "closed forms, exact frequency ratio of the bare beam for the bandwidth",
    "fe": "finite-element model",
    "printed_eq2": "closed forms with Eq. (2) as printed (erratum E3)",
}


def _val(v):
    return None if v is None or (isinstance(v, float) and math.isinf(v)) else v


def bound_keys(study: DesignStudy) -> tuple[str, ...]:
    """The bounds of this run: the three of Fig. 10, and the settling bound when required."""
    return BOUND_KEYS + ((SETTLING_KEY,) if study.settling_bound is not None else ())


def study_to_dict(study: DesignStudy, config: dict | None = None, reference: dict | None = None) -> dict:
    w = study.windows
    g = study.gantry
    keys = bound_keys(study)
    point = asdict(study.point)
    if point.get("settling") is None:
        point.pop("settling", None)
    out = {
        "flexmotion_version": __version__,
        "input": config or {},
        "beam": {"length_m": g.length, "EI_Nm2": g.EI, "mass_per_length_kg_m": g.beam.mass_per_length,
                 "clamped_fundamental_bare_hz": study.bare_clamped_fundamental_hz,
                 "clamped_fundamental_with_head_hz": study.clamped_fundamental_hz},
        "beta_bounds": {k: _val(w["closed_form"].bounds[k].value) for k in keys},
        "beta_bounds_fe": {k: _val(w["fe"].bounds[k].value) for k in keys},
        # null above means either 'no beta meets it' or 'unbounded': the status says which
        "beta_bounds_status": {k: w["closed_form"].bounds[k].status for k in keys},
        "beta_bounds_fe_status": {k: w["fe"].bounds[k].status for k in keys},
        "feasible_beta": _window(w["closed_form"]),
        "feasible_beta_fe": _window(w["fe"]),
        "methods": {name: {"description": METHOD_TITLES.get(name, name),
                           "bounds": {k: b.to_dict() for k, b in win.bounds.items()},
                           "feasible_beta": _window(win),
                           "admissible_intervals": [[lo, _val(hi)] for lo, hi in win.intervals],
                           "notes": win.notes,
                           "lower_bound_set_by": win.lower_set_by,
                           "upper_bound_set_by": win.upper_set_by,
                           "conflicts": win.conflicts, "advice": win.advice}
                    for name, win in w.items()},
        "head_error_min_at_midspan": study.midspan_head_error_min,
        "design_point": point,
        "warnings": study.warnings,
        "timings_s": study.timings_s,
    }
    if study.settling_bound is not None:
        out["settling_bound"] = {
            **study.settling_bound.to_dict(),
            "note": "simulated move (docs/gantry_dynamics.md); the same bound enters every method's window",
            "samples": [{"beta": _val(b), "settling_time_s": _val(t)} for b, t in sorted(study.settling_samples.items())],
        }
    if reference:
        out["reference"] = reference
    return out


def _window(win):
    return None if win.feasible is None else [_val(win.feasible[0]), _val(win.feasible[1])]


def _fmt_beta(v) -> str:
    if v is None:
        return "none"
    if math.isinf(v):
        return "inf"
    return f"{v:.4g}"


def summary_table(study: DesignStudy) -> str:
    """Plain-text table of the bounds with each method and the window."""
    names = list(study.windows)
    rows = [["bound"] + names]
    for k in bound_keys(study):
        rows.append([k] + [_fmt_beta(study.windows[n].bounds[k].value) for n in names])
    rows.append(["feasible beta"] + [
        "none" if study.windows[n].feasible is None else
        f"[{_fmt_beta(study.windows[n].feasible[0])}, {_fmt_beta(study.windows[n].feasible[1])}]"
        for n in names])
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = ["  ".join(c.ljust(wd) for c, wd in zip(r, widths)) for r in rows]
    lines.insert(1, "  ".join("-" * wd for wd in widths))
    p = study.point
    win = study.windows["fe"].feasible or study.windows["closed_form"].feasible
    where = "" if win is not None and win[0] <= p.beta <= win[1] else ", OUTSIDE the feasible window"
    lines += ["", f"at beta = {p.beta:.4g} (joint stiffness {p.joint_stiffness:.4g} N*m/rad{where}):",
              f"  fundamental (FE, head at worst position) {p.frequencies_fe_hz[0]:.2f} Hz",
              f"  worst head error {p.head_error_fe * 1e6:.2f} um (closed form {p.head_error_cf * 1e6:.2f} um)",
              f"  worst joint torque {p.joint_torque_fe:.1f} N*m (closed form {p.joint_torque_cf:.1f} N*m)"]
    if p.driving:
        d = p.driving
        lines.append(f"  max driving force {d['max_F_By_N']:.1f} N, max difference between axes "
                     f"{d['max_difference_N']:.1f} N (Eq. 24: {d['max_difference_eq24_N']:.1f} N), "
                     f"cases {', '.join(d['cases'])}{', SELF-LOCKING' if d['self_locking'] else ''}")
    for win in (study.windows["closed_form"], study.windows["fe"]):
        for c in win.conflicts:
            lines.append(f"conflict ({win.method}): {c}")
        for a in win.advice:
            lines.append(f"  advice ({win.method}): {a}")
    if p.settling is not None:
        st = p.settling
        lines.append("  settling of the simulated move: " + (f"{st['settling_time_s'] * 1e3:.2f} ms" if st["settled"]
                     else "did not settle") + f" into +-{st['band_m'] * 1e6:g} um (limit {st['limit_s'] * 1e3:g} ms)")
    for wmsg in study.warnings:
        lines.append(f"warning: {wmsg}")
    return "\n".join(lines)
