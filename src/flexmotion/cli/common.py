"""What the commands share: the run record, --out checked before any work, option parsing."""

from __future__ import annotations

import math
from pathlib import Path

import click

from ..errors import InputError
from ..io.provenance import RunRecord
from ..io.writers import check_destination


def parse_beta(text: str, name: str = "--beta") -> float:
    """An option's stiffness ratio β (gantry.system.checked_beta, with the option's name)."""
    from ..gantry.system import checked_beta
    return checked_beta(text, name)


def check_count(value: int, name: str, lo: int, hi: int) -> None:
    if not lo <= value <= hi:
        raise InputError(f"{name}: must be in [{lo}, {hi}] (got {value})")


def current_run() -> RunRecord:
    """The record of this run (made by main; a fresh one when the group is called directly)."""
    return click.get_current_context().ensure_object(RunRecord)


def destination(out: str, folder: bool = True) -> Path:
    """--out, a folder (or a file): checked to be writable before any computation, so that a
    long run does not fail at its end (OutputError, exit 2), and remembered for the run."""
    path = Path(out)
    check_destination(path, folder=folder)
    current_run().destination = path
    return path


def parse_angles(text: str, n: int, name: str) -> list[float]:
    try:
        vals = [float(v) for v in text.split(",")]
    except ValueError:
        raise InputError(f"{name}: not a comma-separated list of numbers ({text!r})") from None
    if len(vals) != n or not all(math.isfinite(v) for v in vals):
        raise InputError(f"{name}: need {n} finite angles, got {text!r}")
    return vals


def positive_option(value, name: str) -> float | None:
    if value is None:
        return None
    if not (math.isfinite(value) and value > 0):
        raise InputError(f"{name}: must be > 0 (got {value!r})")
    return float(value)



def progress_printer(quiet: bool, prefix: str = "... "):
    """A progress(message) callback that prints to stderr, or None when quiet."""
    return None if quiet else (lambda message: click.echo(f"{prefix}{message}", err=True))


def wrote_line(folder: Path, paths: list[Path], extra: str = "") -> str:
    """'wrote N files to FOLDER: a, b, run.json and K figures': every file but the figures by
    name, and the figures by name when there are fewer than three, else by count."""
    names = [p.name for p in paths]
    figures = [n for n in names if n.endswith(".png")]
    listed = [n for n in names if not n.endswith(".png")]
    listed += figures if len(figures) < 3 else [f"{len(figures)} figures"]
    text = listed[0] if len(listed) == 1 else ", ".join(listed[:-1]) + " and " + listed[-1]
    return f"wrote {len(names)} files to {folder}: {text}{extra}"
