"""Writes a gantry tolerance Monte Carlo (:class:`~flexmotion.gantry.montecarlo.MonteCarloResult`):
summary.json, report.md (the yield table with its intervals, the sensitivity ranking, the
figures), the figures and the sample table (montecarlo.parquet, unless the folder holds it
already: an engine streams it there part by part), all or nothing (:class:`OutputFolder`)."""

from __future__ import annotations

import math
from pathlib import Path

from .. import __version__
from ..plots.montecarlo import MONTECARLO_FIGURES
from .provenance import RUN_FILE
from .writers import OutputFolder, dumps

__all__ = ["MONTECARLO_FILES", "TABLE_FILE", "montecarlo_report", "montecarlo_summary", "write_montecarlo_outputs",
           "yield_lines"]

TABLE_FILE = "montecarlo.parquet"   # the study engine's {name}.parquet for MonteCarloStudy.name
MONTECARLO_FILES = ("summary.json", "report.md", RUN_FILE) + tuple(f"{n}.png" for n in MONTECARLO_FIGURES)


def montecarlo_summary(result) -> dict:
    """summary.json: the version, the title, the summary (:func:`~flexmotion.gantry.montecarlo.summarize`),
    the table's columns and the input it was made from."""
    study = result.study
    from ..gantry.montecarlo import CLOSED_FORM_OUTPUTS, SIMULATION_OUTPUTS
    columns = {"sample": "sample index i (its random numbers: SeedSequence(seed, spawn_key=(i,)))"}
    columns.update({t.column: f"{t.parameter} [{t.spec.unit or '-'}]: {t.spec.description}" for t in study.tolerances})
    columns.update(CLOSED_FORM_OUTPUTS)
    columns.update(SIMULATION_OUTPUTS)
    columns.update({r.column: r.text for r in study.requirements})
    columns["meets_all"] = "every requirement met"
    columns["failure"] = "why a computation of the sample failed (empty: none did)"
    return {"flexmotion_version": __version__, "title": study.case.title, **result.summary(),
            "table": TABLE_FILE, "columns": columns, "input": study.case.inputs or {}}


def _num(v) -> str:
    if isinstance(v, list):
        return "[" + ", ".join(_num(x) for x in v) + "]"
    return "none" if v is None else f"{v:.6g}" if isinstance(v, float) else str(v)


def _pct(v) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:.1f} %"


def _limit(r: dict) -> str:
    if r["limit"] is None:
        return "-"
    scale = {"m": (1e6, "µm"), "s": (1e3, "ms")}.get(r["unit"], (1.0, r["unit"]))
    return f"{r['sense']} {r['limit'] * scale[0]:g} {scale[1]}"


def yield_lines(summary: dict) -> list[str]:
    """The yield table (markdown): each requirement and all together, passed/n, the yield and
    its interval."""
    conf = summary.get("confidence", 0.95)
    lines = [f"| requirement | limit | passed / n | yield | {100 * conf:g} % interval (Wilson) |",
             "|---|---|---|---|---|"]
    reqs = {r["column"]: r for r in summary["requirements"]}
    for col, y in summary["yield"].items():
        r = reqs.get(col, {"limit": None, "text": "all of the above"})
        lo, hi = y["ci"]
        lines.append(f"| {col} ({r['text']}) | {_limit(r) if col in reqs else '-'} | {y['passed']} / {y['n']} | "
                     f"{_pct(y['yield'])} | [{_pct(lo)}, {_pct(hi)}] |")
    return lines


def _ranking_lines(title: str, ranked: list[dict]) -> list[str]:
    lines = [f"**{title}**", "", "| rank | tolerance | Spearman ρ |", "|---|---|---|"]
    for k, d in enumerate(ranked, start=1):
        rho = "-" if d["rho"] is None else f"{d['rho']:+.3f}"
        lines.append(f"| {k} | {d['parameter']} | {rho} |")
    return lines + [""]


def montecarlo_report(result, figures: list[str]) -> str:
    """report.md: the study, the yield table, the sensitivity rankings, the failures and the
    figures (``figures``: the names written)."""
    s = result.summary()
    study = result.study
    lines = [f"# Tolerance Monte Carlo: {study.case.title}", "",
             f"{s['n_samples']} samples (seed {s['seed']}, nominal beta {s['beta_nominal']:g}), "
             f"{s['n_failures']} with a failed computation. Study fingerprint `{s['fingerprint'][:16]}…`, "
             f"flexmotion {s['flexmotion_version']}.", "", "## Tolerances", "",
             "| parameter | distribution |", "|---|---|"]
    for t in s["tolerances"]:
        d = {k: v for k, v in t.items() if k not in ("parameter", "unit", "column", "distribution")}
        text = ", ".join(f"{k} {_num(v)}" for k, v in d.items())
        lines.append(f"| {t['parameter']} [{t['unit'] or '-'}] | {t['distribution']}: {text} |")
    lines += ["", "## Yield", ""] + yield_lines(s) + [""]
    rk = s["sensitivity"]["ranking"]
    lines += ["## Sensitivity (rank correlation; not a share of variance)", ""]
    if "most_failed" in rk:
        m = rk["most_failed"]
        lines += _ranking_lines(f"Against {m['target']}, the output of the most-failed requirement "
                                f"({m['requirement']})", m["ranked"])
    lines += _ranking_lines("Against the worst normalised margin of the numeric requirements", rk["worst_margin"])
    lines += _ranking_lines("Against meets_all", rk["meets_all"])
    if s["failures"]:
        lines += ["## Failed computations", ""] + [f"- {n} x {msg}" for msg, n in s["failures"].items()] + [""]
    if figures:
        lines += ["## Figures", ""] + [f"![{n}]({n}.png)" for n in figures] + [""]
    return "\n".join(lines)


def write_montecarlo_outputs(result, out_dir, run=None) -> list[Path]:
    """summary.json, report.md, the figures, run.json (with ``run``) and montecarlo.parquet when
    ``out_dir`` does not hold it already, all or none; returns the files written."""
    from ..plots.montecarlo import montecarlo_figures
    out_dir = Path(out_dir)
    write_table = not (out_dir / TABLE_FILE).exists()
    figures = montecarlo_figures(result)
    summary = montecarlo_summary(result)
    with OutputFolder(out_dir, managed=MONTECARLO_FILES, run=run) as tmp:
        if write_table:
            result.table.to_parquet(tmp / TABLE_FILE, index=False)
        (tmp / "summary.json").write_text(dumps(summary) + "\n")
        (tmp / "report.md").write_text(montecarlo_report(result, list(figures)) + "\n")
        for name, fig in figures.items():
            fig.savefig(tmp / f"{name}.png", dpi=100)
    files = ["summary.json", "report.md"] + ([RUN_FILE] if run is not None else []) \
        + [f"{n}.png" for n in figures] + ([TABLE_FILE] if write_table else [])
    return [out_dir / f for f in files]
