"""Gantry design results as JSON and a terminal summary, and the reader's text built from the
structured results: the conflicts, advice and notes of a design window, the tables of
``gantry modes`` and ``gantry error``, and the run record of a library call."""

from __future__ import annotations

import math
import sys
from dataclasses import asdict

from .. import __version__
from ..gantry.design import DesignWindow
from ..gantry.study import DesignStudy
from .provenance import RunRecord

__all__ = ["BOUND_KEYS", "METHOD_TITLES", "SETTLING_KEY", "LibraryRun", "advice_lines", "bound_keys",
           "conflict_lines", "error_map_text", "library_run", "mode_table_text", "round_safe", "study_to_dict",
           "summary_table", "window_notes"]

BOUND_KEYS = ("bandwidth_min", "head_error_min", "torque_max")
SETTLING_KEY = "settling_min"   # the simulated settling-time bound, only with that requirement
METHOD_TITLES = {
    "closed_form": "closed forms (corrected), Eq. (1) Harris for the bandwidth",
    "exact_ratio": "closed forms, exact frequency ratio of the bare beam for the bandwidth",
    "fe": "finite-element model",
    "printed_eq2": "closed forms with Eq. (2) as printed (erratum E3)",
}


def round_safe(x: float, up: bool, digits: int = 4) -> float:
    """x to ``digits`` significant figures, rounded in the safe direction for advice."""
    if x == 0 or not math.isfinite(x):
        return x
    scale = 10 ** (digits - 1 - math.floor(math.log10(abs(x))))
    return (math.ceil if up else math.floor)(x * scale) / scale


def window_notes(win: DesignWindow) -> list[str]:
    """A note for each bound of the window that is not monotone in β."""
    return [f"{name} is not monotone in beta: admissible for beta in "
            + ", ".join(f"[{lo:.4g}, {hi:.4g}]" for lo, hi in win.bounds[name].intervals)
            for name in win.non_monotone]


def conflict_lines(win: DesignWindow) -> list[str]:
    """Why the window is empty, one sentence per :class:`~flexmotion.gantry.design.Conflict`."""
    out = []
    for c in win.conflicts:
        if c.kind == "unattainable":
            b = win.bounds[c.bound]
            out.append(f"{b.name}: no beta meets '{b.requirement}' (beta = 0: {b.at_beta_0:.4g} {b.unit}, "
                       f"beta -> inf: {b.at_beta_inf:.4g} {b.unit})")
        elif c.kind == "crossing":
            out.append(f"{c.bound} (beta >= {c.lower:.4g}) conflicts with {c.other} (beta <= {c.upper:.4g})")
        else:
            out.append("the admissible sets of the requirements do not overlap: "
                       + "; ".join(f"{b.name}: " + ", ".join(f"[{lo:.4g}, {h:.4g}]" for lo, h in b.intervals)
                                   for b in win.bounds.values()))
    return out


def advice_lines(win: DesignWindow) -> list[str]:
    """What would open an empty window, from its conflicts and remedies (µm, ms, rounded to
    the safe side)."""
    if not win.conflicts:
        return []
    bounds = win.bounds
    unattainable = {c.bound for c in win.conflicts if c.kind == "unattainable"}
    advice = []
    if unattainable:
        if "bandwidth_min" in unattainable:
            advice.append("stiffen or lighten the beam (or lighten the head): even clamped it reaches "
                          f"only {bounds['bandwidth_min'].at_beta_inf:.4g} Hz")
        if "head_error_min" in unattainable:
            b = bounds["head_error_min"]
            advice.append("improve synchronisation, lower the acceleration, or stiffen the beam: the head "
                          f"error is at least {min(b.at_beta_0, b.at_beta_inf) * 1e6:.4g} um")
        if "settling_min" in unattainable:
            b = bounds["settling_min"]
            best = min(b.at_beta_0, b.at_beta_inf)
            advice.append("retune the servo, soften the move's jerk, or stiffen the beam: the simulated move "
                          + (f"settles in {best * 1e3:.4g} ms at best (beta = 0 or inf)" if math.isfinite(best)
                             else "does not settle at beta = 0 or inf"))
        return advice
    for r in win.remedies:
        hi = r.upper_beta
        advice.append(f"to admit beta = {r.beta:.4g}: raise the torque limit to "
                      f"{round_safe(r.torque_needed, up=True):g} N*m")
        if r.max_mismatch is not None:
            advice.append(f"or keep the abnormal mismatch below {round_safe(r.max_mismatch * 1e6, up=False):g} um")
        if r.bound == "bandwidth_min":
            advice.append(f"or accept a bandwidth of {r.accept:.4g} Hz (at beta = {hi:.4g})")
        elif r.bound == "settling_min":
            if r.accept is not None:
                advice.append(f"or accept a settling time of {r.accept * 1e3:.4g} ms (at beta = {hi:.4g})"
                              if math.isfinite(r.accept) else f"(at beta = {hi:.4g} the move does not settle)")
        else:
            advice.append(f"or accept a head error of {r.accept * 1e6:.4g} um (at beta = {hi:.4g})")
    advice.append("or use a stiffer, lighter beam (the paper's advice, Sec. 6)")
    return advice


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
                           "notes": window_notes(win),
                           "lower_bound_set_by": win.lower_set_by,
                           "upper_bound_set_by": win.upper_set_by,
                           "conflicts": conflict_lines(win), "advice": advice_lines(win)}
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
            "samples": [{"beta": _val(b), "settling_time_s": _val(t)}
                        for b, t in sorted(study.settling_samples.items())],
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
        for c in conflict_lines(win):
            lines.append(f"conflict ({win.method}): {c}")
        for a in advice_lines(win):
            lines.append(f"  advice ({win.method}): {a}")
    if p.settling is not None:
        st = p.settling
        lines.append("  settling of the simulated move: " + (f"{st['settling_time_s'] * 1e3:.2f} ms" if st["settled"]
                     else "did not settle") + f" into +-{st['band_m'] * 1e6:g} um (limit {st['limit_s'] * 1e3:g} ms)")
    for wmsg in study.warnings:
        lines.append(f"warning: {wmsg}")
    return "\n".join(lines)


def mode_table_text(table) -> str:
    """The table of ``gantry modes``: frequencies [Hz] against β and head position."""
    lines = [f"clamped fundamental with head (worst position) f0 = {table.clamped_fundamental_with_head_hz:.2f} Hz",
             "beta      bare (exact) [Hz]            Eq.(1) f1 [Hz]  "
             + "  ".join(f"FE xi={x:.3f} [Hz]" for x in table.xi)]
    for r in table.rows():
        bare = "/".join(f"{v:.1f}" for v in r["bare_exact_hz"])
        fes = "  ".join("/".join(f"{v:.1f}" for v in f) for f in r["fe_with_head_hz"])
        lines.append(f"{r['beta']:<8.4g}  {bare:<27}  {r['harris_fundamental_hz']:<14.1f}  {fes}")
    return "\n".join(lines)


def error_map_text(emap) -> str:
    """The table of ``gantry error``: the head-error map over the travel at one β (µm, µrad)."""
    e, a = emap.sync_error_m, emap.acceleration_m_s2
    lines = [f"beta = {emap.beta:g}: synchronous error {e * 1e6:g} um, acceleration {a:g} m/s^2",
             "xi      delta_1  delta_2  delta_m [um]  |e_F| worst [um]  FE [um]   rotation [urad]"]
    d1, d2, dm, worst = emap.delta_1, emap.delta_2, emap.inertial_deflection_m, emap.worst_head_error_m
    fe, rot = emap.worst_head_error_fe_m, emap.rotation_at_sync_error_rad
    for i, x in enumerate(emap.xi):
        lines.append(f"{x:<6.3f}  {d1[i]:<7.4f}  {d2[i]:<7.4f}  {dm[i] * 1e6:<12.3f}  {worst[i] * 1e6:<16.3f}  "
                     f"{fe[i] * 1e6:<8.3f}  {rot[i] * 1e6:.3f}")
    verdict = "meets" if emap.meets_limit else "EXCEEDS"
    lines.append(f"max |e_F| over the travel = {emap.max_head_error_m * 1e6:.3f} um: {verdict} the "
                 f"{emap.head_error_limit_m * 1e6:g} um limit")
    return "\n".join(lines)


class LibraryRun(RunRecord):
    """The run record of results saved from Python (``result.save(folder)`` without the
    command line's record): the command is the Python process's own (``sys.argv``) and ``call``
    names the library call that made the results."""

    def __init__(self, call: str, source=None):
        super().__init__(argv=list(sys.argv))
        self.call = call
        if source is not None:
            self.add_input("config", source)

    def as_dict(self) -> dict:
        out = super().as_dict()
        out["command"] = ["python", *self.argv]
        out["library_call"] = self.call
        return out


def library_run(call: str, source=None) -> LibraryRun:
    """A :class:`LibraryRun` for ``call`` (e.g. "GantryCase.design"), with the config file
    ``source`` recorded by path and SHA-256 when it is given and still readable."""
    try:
        return LibraryRun(call, source)
    except OSError:
        return LibraryRun(call)
