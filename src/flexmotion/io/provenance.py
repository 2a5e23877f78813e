"""Which run produced these results: ``run.json``, written into every output folder together
with the results it describes (through :class:`~flexmotion.io.writers.OutputFolder`, so it is
there exactly when they are).

It holds the command line and working folder, the path and SHA-256 of each input file, the
versions of flexmotion, Python and the libraries the numbers depend on, the start and end
times (ISO 8601, UTC) and the run's status (one of :data:`STATUSES`).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import sys
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

from .. import __version__

__all__ = ["RUN_FILE", "DEPENDENCIES", "STATUSES", "utc_now", "sha256", "versions", "RunRecord", "previous_run"]

RUN_FILE = "run.json"
DEPENDENCIES = ("numpy", "scipy", "casadi", "pydantic", "click", "matplotlib")
# ok: the results are what was asked for; the others say why they must not be taken as such
STATUSES = ("ok", "unconverged", "non_finite", "verification_failed", "tolerance_not_met")


def utc_now() -> str:
    """The time now, ISO 8601 in UTC to the millisecond: ``2025-01-31T12:00:00.123Z``."""
    return datetime.now(UTC).isoformat(timespec="milliseconds").replace("+00:00", "Z")


def sha256(path: str | Path) -> str:
    """The SHA-256 of the file's bytes, in hex."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def versions() -> dict[str, str | None]:
    """The installed version of each of :data:`DEPENDENCIES` (None if it is not installed)."""
    found = {}
    for name in DEPENDENCIES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = None
    return found


@dataclass
class RunRecord:
    """One run of the command: filled in as it goes, written as ``run.json`` with its results.

    ``destination`` is the checked ``--out`` and ``written`` says whether this run's results
    are in it yet (both for the message after an interrupt)."""

    argv: list[str] = field(default_factory=lambda: sys.argv[1:])
    started: str = field(default_factory=utc_now)
    inputs: dict[str, dict[str, str]] = field(default_factory=dict)
    status: str = "ok"
    destination: Path | None = None
    written: bool = False

    def add_input(self, role: str, path: str | Path) -> None:
        """Record an input file (``role``: "config", "torques") by absolute path and SHA-256."""
        self.inputs[role] = {"path": str(Path(path).resolve()), "sha256": sha256(path)}

    def set_status(self, status: str) -> None:
        if status not in STATUSES:
            raise ValueError(f"unknown run status {status!r} (one of {', '.join(STATUSES)})")
        self.status = status

    def as_dict(self) -> dict:
        """The contents of ``run.json``; the end time is now."""
        return {"command": ["flexmotion", *self.argv], "cwd": os.getcwd(), "inputs": self.inputs,
                "flexmotion_version": __version__, "python": platform.python_version(),
                "platform": platform.platform(), "dependencies": versions(),
                "started": self.started, "finished": utc_now(), "status": self.status}


def previous_run(destination: Path) -> dict | None:
    """The ``run.json`` a folder already holds (None if it has none, or none that is readable)."""
    try:
        data = json.loads((destination / RUN_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None
