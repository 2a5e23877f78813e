"""The errors flexmotion raises, under one base class.

Catch :class:`FlexmotionError` for anything the library reports about its input or its
solvers; the subclasses say which (and keep the built-in base a caller might already catch:
ValueError for bad input, RuntimeError for a solver, OSError-like for an output folder). The
command line maps them to its exit statuses: InputError and OutputError 2, SolverError 1,
Unconverged 3. Errors particular to one computation live beside it and derive from these
(arm.trajectory.ReachError, arm.simulation.SimulationError, gantry.setup.DynamicsError, ...).
"""

from __future__ import annotations

__all__ = ["FlexmotionError", "InputError", "OutputError", "SolverError", "Unconverged"]


class FlexmotionError(Exception):
    """Base of every error flexmotion raises on purpose."""


class InputError(FlexmotionError, ValueError):
    """Bad user input: the message names the field and the problem, on one line."""


class OutputError(FlexmotionError):
    """The destination of the results cannot be written; the message names the path and the
    operating system's reason, on one line, and says what the destination holds now."""


class _Outcome:
    """The solver's own account, kept beside the message: ``status`` (its status string, or
    None) and ``residual`` (the last residual in the solver's own norm, or None)."""

    def __init__(self, message: str, *, status: str | None = None, residual: float | None = None):
        super().__init__(message)
        self.status = status
        self.residual = residual

    def __reduce__(self):       # status and residual survive pickling (a worker process's error)
        return (type(self), self.args, self.__dict__)


class SolverError(_Outcome, FlexmotionError, RuntimeError):
    """A solver failed (its numbers left double precision, a simulation stopped); the message
    gives the status and the residual, also kept as ``status`` and ``residual``."""


class Unconverged(_Outcome, FlexmotionError):
    """An iterative solution did not converge, or torques did not reach their tolerance; the
    results are written and marked so (exit status 3). ``status`` and ``residual`` as for
    :class:`SolverError`."""
