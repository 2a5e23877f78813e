"""The errors flexmotion raises, under one base class.

Catch :class:`FlexmotionError` for anything the library reports about its input or its
solvers; the subclasses say which (and keep the built-in base a caller might already catch:
ValueError for bad input, RuntimeError for a solver, OSError-like for an output folder). The
command line maps them to its exit statuses: InputError and OutputError 2, SolverError 1,
Unconverged 3. Errors particular to one computation live beside it and derive from these
(arm.trajectory.ReachError, arm.simulate.SimulationError, gantry.dynamics.DynamicsError, ...).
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


class SolverError(FlexmotionError, RuntimeError):
    """A solver failed (did not converge, or its numbers left double precision); the message
    gives the status and the residual."""


class Unconverged(FlexmotionError):
    """An iterative solution did not converge, or torques did not reach their tolerance; the
    results are written and marked so (exit status 3)."""
