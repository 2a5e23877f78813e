"""The machine files (TOML) translated into domain objects, and the result writers.

``load_gantry(path)`` and ``load_arm(path)`` (or :func:`flexmotion.load`, which picks one) are
the only places a configuration is translated; everything else in the library takes domain
objects. The writers put results into a folder atomically, with a run.json record.
"""

from __future__ import annotations

import importlib

from ..errors import InputError, OutputError

__all__ = ["load_gantry", "load_arm", "InputError", "OutputError"]


_LOADERS = {"load_gantry": "gantry_config", "load_arm": "arm_config"}


def __getattr__(name: str):
    # the loaders are imported on first use, so that reading a gantry file never loads the arm
    if name in _LOADERS:
        module = importlib.import_module(f".{_LOADERS[name]}", __name__)
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
