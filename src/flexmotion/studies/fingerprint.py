"""A study's fingerprint: the SHA-256 of every input that changes its results, in a form that
holds each number exactly (float.hex), so that the parts of one study are never mixed with
another's (``--resume``)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os

import numpy as np

__all__ = ["canonical", "fingerprint_of"]


def canonical(obj):
    """A JSON-able form of ``obj`` (dataclasses, numbers, arrays, sequences, mappings, paths)
    that holds every number exactly: floats as ``float.hex``, dataclasses by their repr fields
    with their type's name. A TypeError for anything else, so that nothing is hashed by its
    ``repr`` by accident."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        out = {"__type__": type(obj).__name__}
        for f in dataclasses.fields(obj):
            if f.repr and not f.name.startswith("_"):
                out[f.name] = canonical(getattr(obj, f.name))
        return out
    if isinstance(obj, bool) or obj is None or isinstance(obj, str):
        return obj
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj).hex()
    if isinstance(obj, np.ndarray):
        return [canonical(v) for v in obj.tolist()]
    if isinstance(obj, (list, tuple)):
        return [canonical(v) for v in obj]
    if isinstance(obj, dict):
        return {str(k): canonical(v) for k, v in sorted(obj.items())}
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    raise TypeError(f"cannot fingerprint a {type(obj).__name__}")


def fingerprint_of(data: dict) -> str:
    """SHA-256 (hex) of ``canonical(data)`` written as sorted, compact JSON."""
    text = json.dumps(canonical(data), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()
