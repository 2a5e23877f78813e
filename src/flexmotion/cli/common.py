"""What the commands share: the run record, --out checked before any work, option parsing."""

from __future__ import annotations

import math
from pathlib import Path

import click

from ..errors import InputError
from ..io.provenance import RunRecord
from ..io.writers import check_destination


def parse_beta(text: str, name: str = "--beta") -> float:
    try:
        v = float(text)
    except ValueError:
        raise InputError(f"{name}: not a number ({text!r})") from None
    if math.isnan(v):
        raise InputError(f"{name}: not a number ({text!r})")
    if v < 0:
        raise InputError(f"{name}: must be >= 0 (got {text!r})")
    return v


# head positions of a modes or error table: each is an FE solve per beta (about a millisecond)
MAX_POSITIONS = 10_000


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
