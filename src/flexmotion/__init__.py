"""flexmotion: dynamics and design of flexible precision-motion machines.

The shortest path from a machine file to results::

    import flexmotion as fm
    case = fm.load("examples/gantry_chip_mounter.toml")    # a gantry.GantryCase or an arm.ArmCase
    study = case.design()                                    # or case.simulate(), case.solve(), ...
    study.summary(); study.to_frame(); study.plot(); study.save("out/design")

The user guide is docs/guide/; every command of the ``flexmotion`` command line is one call of
this library.

Subpackages (imported on first use)
-----------------------------------
gantry  Dual-drive gantry: closed forms of Park et al. (KSME Int. J. 17(4), 2003), FE checks,
        the design procedure (Fig. 10) and the gantry in time.
arm     Planar flexible multi-link arm (Kim & Lee): the reduced and the geometrically exact
        models, inverse kinematics by optimal control, inverse dynamics, verification.
studies Many independent runs (a tolerance Monte Carlo, ...) on Dask: a local cluster, an
        existing one or in-process; chunked, resumable, bit-identical whatever the workers.
beam    Euler–Bernoulli finite elements shared by the gantry and the arm.
io      The machine files (TOML) translated into domain objects, and the result writers.
plots   Figures (pure functions that return matplotlib figures).

Modules
-------
errors  FlexmotionError, the base of every error the package raises, and its main kinds.
blas    The library's calls run on one BLAS thread (FLEXMOTION_BLAS_THREADS to change it).
"""

from __future__ import annotations

import importlib
from pathlib import Path

from .errors import FlexmotionError, InputError, OutputError, SolverError, Unconverged

__version__ = "0.1.0"

__all__ = [
    "load", "machine_kind",
    "gantry", "arm", "studies", "beam", "io", "plots", "errors", "blas",
    "FlexmotionError", "InputError", "OutputError", "SolverError", "Unconverged",
    "__version__",
]

_SUBPACKAGES = ("gantry", "arm", "studies", "beam", "io", "plots", "blas")


def __getattr__(name: str):
    # the subpackages load on first use: the arm pulls in CasADi, which a gantry user never needs
    if name in _SUBPACKAGES:
        return importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_SUBPACKAGES))


def machine_kind(data: dict, source: str = "config") -> str:
    """Which machine a parsed machine file describes: ``"gantry"`` (it has a [beam] table) or
    ``"arm"`` (it has [[links]]); an InputError naming the file otherwise."""
    kinds = [kind for key, kind in (("beam", "gantry"), ("links", "arm")) if key in data]
    if len(kinds) != 1:
        found = "both [beam] and [[links]]" if kinds else "neither [beam] (a gantry) nor [[links]] (an arm)"
        raise InputError(f"{source}: {found}: not a flexmotion machine file")
    return kinds[0]


def load(path: str | Path):
    """Read a machine file and translate it into domain objects.

    Parameters
    ----------
    path : str or Path
        A TOML machine file (the same files the command line takes, e.g. examples/*.toml).

    Returns
    -------
    gantry.GantryCase or arm.ArmCase
        The gantry (its beam, head, requirements and, with [drive], [servo] and [move], the
        dynamics setup) or the arm (its model, move and problem settings), as the file's tables
        say. The configuration is translated here and nowhere else: every library call after
        this takes domain objects.

    Raises
    ------
    InputError
        The file cannot be read, is not valid TOML, or a field is missing or out of range; the
        one-line message names the file and the field.
    """
    from .io.schema import read_toml
    kind = machine_kind(read_toml(path), str(path))
    if kind == "gantry":
        from .io.gantry_config import load_gantry
        return load_gantry(path)
    from .io.arm_config import load_arm
    return load_arm(path)
