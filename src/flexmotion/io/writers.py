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


def dumps(obj) -> str:
    return json.dumps(to_jsonable(obj), indent=2, allow_nan=False)


class OutputFolder:
    """Collects files in a temporary folder beside ``target`` and moves them in only when the
    whole run succeeded (``with`` block left without an exception): never half-written."""

    def __init__(self, target: str | Path):
        self.target = Path(target)

    def __enter__(self) -> Path:
        parent = self.target.resolve().parent
        parent.mkdir(parents=True, exist_ok=True)
        self._tmp = Path(tempfile.mkdtemp(prefix=f".{self.target.name}.", dir=parent))
        return self._tmp

    def __exit__(self, exc_type, exc, tb) -> bool:
        try:
            if exc_type is None:
                self.target.mkdir(parents=True, exist_ok=True)
                for f in self._tmp.iterdir():
                    dest = self.target / f.name
                    if dest.is_dir():
                        shutil.rmtree(dest)
                    f.replace(dest)
        finally:
            shutil.rmtree(self._tmp, ignore_errors=True)
        return False
