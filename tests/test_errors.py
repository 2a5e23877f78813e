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
    from flexmotion.arm.simulation import SimulationError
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


def test_each_particular_error_is_an_input_or_a_solver_error():
    """What a caller can catch: bad input (an unreachable path, a refinement with nothing to
    meet) as InputError, a failed computation as SolverError."""
    from flexmotion.arm.refine import RefineError
    from flexmotion.arm.shooting import ShootingCostError
    from flexmotion.arm.simulation import SimulationError
    from flexmotion.arm.trajectory import ReachError
    from flexmotion.gantry.setup import DynamicsError, FrictionStepError
    assert issubclass(ReachError, InputError) and issubclass(RefineError, InputError)
    assert all(issubclass(e, SolverError) for e in (SimulationError, ShootingCostError, DynamicsError,
                                                     FrictionStepError))


def test_solver_errors_keep_status_and_residual_through_pickling():
    """A worker process's error reaches the caller with the solver's own account."""
    import pickle
    for kind in (SolverError, Unconverged):
        err = pickle.loads(pickle.dumps(kind("direct: not converged", status="max_iter", residual=3e-4)))
        assert type(err) is kind and str(err) == "direct: not converged"
        assert (err.status, err.residual) == ("max_iter", 3e-4)
    assert SolverError("x").status is None and SolverError("x").residual is None
