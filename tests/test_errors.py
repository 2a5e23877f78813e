"""One base class for every error flexmotion raises (flexmotion.errors), each keeping the
built-in base a caller may already catch, and the old import paths still working."""

from __future__ import annotations

import importlib
import inspect
import pkgutil

import flexmotion
from flexmotion.errors import FlexmotionError, InputError, OutputError, SolverError, Unconverged


def _package_exceptions():
    """Every exception class defined in a flexmotion module (walking the package); warnings
    (gantry.carriage.SelfLockingWarning) are not errors; a __main__ module runs a program."""
    found = {}
    for info in pkgutil.walk_packages(flexmotion.__path__, "flexmotion."):
        if info.name.endswith(".__main__"):
            continue
        module = importlib.import_module(info.name)
        for obj in vars(module).values():
            if (inspect.isclass(obj) and issubclass(obj, BaseException) and not issubclass(obj, Warning)
                    and obj.__module__.startswith("flexmotion")):
                found[f"{obj.__module__}.{obj.__qualname__}"] = obj
    return found


def test_every_error_of_the_package_derives_from_the_base():
    found = _package_exceptions()
    assert len(found) >= 12          # the ten of issue 11's count, FrictionStepError, RefineError and the base
    strays = sorted(name for name, cls in found.items() if not issubclass(cls, FlexmotionError))
    assert strays == []


def test_the_built_in_bases_are_kept():
    from flexmotion.arm.simulate import SimulationError
    from flexmotion.arm.trajectory import ReachError
    from flexmotion.beam.model import BeamModelError
    assert issubclass(InputError, ValueError) and issubclass(SolverError, RuntimeError)
    assert issubclass(ReachError, ValueError) and issubclass(BeamModelError, ValueError)
    assert issubclass(SimulationError, RuntimeError)
    assert not issubclass(OutputError, ValueError) and not issubclass(Unconverged, (ValueError, RuntimeError))


def test_the_old_import_paths_name_the_same_classes():
    from flexmotion.cli import Unconverged as cli_unconverged
    from flexmotion.gantry.design import SolverError as design_solver_error
    from flexmotion.io.errors import InputError as io_input_error
    from flexmotion.io.writers import OutputError as writers_output_error
    assert (design_solver_error, io_input_error, writers_output_error, cli_unconverged) == (
        SolverError, InputError, OutputError, Unconverged)
