"""Writing results: JSON without non-standard numbers, and all-or-nothing output folders."""

from __future__ import annotations

import json
import math
import shutil
import tempfile
from pathlib import Path

import numpy as np


def to_jsonable(obj):
    """Plain JSON types; inf and nan become None (JSON has no such numbers)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def write_csv(path, header: list[str], data: np.ndarray) -> None:
    """CSV with a header line; floats with 12 significant digits."""
    np.savetxt(path, np.asarray(data, float), delimiter=",", header=",".join(header), comments="", fmt="%.12g")


def dumps(obj) -> str:
    return json.dumps(to_jsonable(obj), indent=2, allow_nan=False)


class OutputFolder:
    """Collects files in a temporary folder beside ``target`` and moves them in only when the
    whole run succeeded (``with`` block left without an exception): never half-written.

    ``managed`` names the files this kind of run writes; those of an earlier run that this run
    did not write again are removed, so no stale figure survives next to a new report."""

    def __init__(self, target: str | Path, managed: tuple[str, ...] = ()):
        self.target = Path(target)
        self.managed = managed

    def __enter__(self) -> Path:
        parent = self.target.resolve().parent
        parent.mkdir(parents=True, exist_ok=True)
        self._tmp = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.", dir=parent))
        return self._tmp

    def __exit__(self, exc_type, exc, tb) -> bool:
        try:
            if exc_type is None:
                self.target.mkdir(parents=True, exist_ok=True)
                written = {f.name for f in self._tmp.iterdir()}
                for name in set(self.managed) - written:
                    (self.target / name).unlink(missing_ok=True)
                for f in self._tmp.iterdir():
                    dest = self.target / f.name
                    if dest.is_dir():
                        shutil.rmtree(dest)
                    f.replace(dest)
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)
        return False
