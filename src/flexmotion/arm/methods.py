"""The optimal-control methods behind one interface, and their registry.

A method is built from an :class:`~flexmotion.arm.ocp.ArmOCP` and its options and solves it,
cold or warm from an earlier :class:`~flexmotion.arm.ocp.OCPSolution` of the same problem (or
of one whose target differs a little: the refinement, ``retarget``)::

    method = METHODS["direct"](ocp, DirectOptions())
    sol = method.solve()
    method.retarget(ocp.with_path(corrected))
    warm = method.solve(sol)

- ``"direct"``: Hermite–Simpson collocation and a Gauss–Newton SQP (direct.py), fast.
- ``"shooting"``: the paper's indirect method, multiple shooting on the Hamiltonian system
  (3.10)–(3.17) with RK4 (shooting.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import scipy.linalg

from ..errors import InputError
from ..io.limits import check_grid
from .ocp import ArmOCP, OCPSolution

__all__ = ["METHODS", "DirectMethod", "DirectOptions", "OCPMethod", "ShootingMethod", "ShootingOptions",
           "default_direct_step", "direct_values_per_interval", "make_method", "stiffest_mode_rad_s"]

MAX_DIRECT_STEP = 0.02      # s
STEP_RESOLUTION = 2.0       # h·ω_max of the stiffest kept mode (with the path's breaks on nodes)


@dataclass(frozen=True)
class DirectOptions:
    """Options of the direct method ([ocp.direct]).

    Parameters
    ----------
    step : float or None
        Largest collocation interval [s]; None: :func:`default_direct_step`.
    compiled : bool
        Generate the stage functions to C (needs a C compiler; falls back with a warning).
    tol : float
        Relative KKT stationarity and constraint tolerance (``DirectSolver.solve``).
    max_iter : int
        SQP iterations at most.
    """

    step: float | None = None
    compiled: bool = True
    tol: float = 1e-7
    max_iter: int = 50


@dataclass(frozen=True)
class ShootingOptions:
    """Options of the shooting method ([ocp.shooting]).

    Parameters
    ----------
    step : float or None
        RK4 step [s]; None: from the Hamiltonian's eigenvalues (``ShootingSolver``).
    legs : int or None
        Shooting legs, >= 2 (2 is the paper's midpoint matching); None: automatic.
    continuation : bool
        Climb the tracking weights when the problem as posed fails (cold solves only).
    tol : float
        Newton tolerance on the scaled matching defects.
    max_iter : int
        Newton iterations per continuation step.
    """

    step: float | None = None
    legs: int | None = None
    continuation: bool = True
    tol: float = 1e-9
    max_iter: int = 30


@runtime_checkable
class OCPMethod(Protocol):
    """What every method of :data:`METHODS` is: ``METHODS[name](ocp, options)``."""

    name: str
    ocp: ArmOCP
    options: object

    def solve(self, guess: OCPSolution | None = None, *, tol: float | None = None,
              max_iter: int | None = None) -> OCPSolution:
        """Solve the problem, warm from ``guess`` when given; ``tol``, ``max_iter`` default to the options'."""

    def retarget(self, ocp: ArmOCP) -> None:
        """Serve ``ocp``, the same problem for another desired path (``ArmOCP.with_path``)."""


def stiffest_mode_rad_s(ocp: ArmOCP) -> float:
    """Largest natural frequency of the elastic equation (2.2) with the joints moving as
    prescribed (the dynamics of (3.9)), at the start of the horizon [rad/s]."""
    m = ocp.model
    q = np.concatenate([ocp.reference([ocp.t_start])[0, :m.n_joints], np.zeros(m.n_elastic)])
    M_ee = m.mass_matrix(q).full()[m.n_joints:, m.n_joints:]
    return float(np.sqrt(scipy.linalg.eigh(m.K_ee, M_ee, eigvals_only=True).max()))


def default_direct_step(ocp: ArmOCP) -> float:
    """Collocation interval: h·ω_max ≤ 2 and at most 20 ms [s]. Hermite–Simpson is A-stable, and
    with the breaks of the path on nodes (direct.grid) the open-loop simulation of the torques
    follows the prediction of examples/arm_precise.toml to 0.03 µm at h·ω = 2 as at 1 (and the
    cost moves by 1e-3 relative); for the paper's arm (ω_max = 150 rad/s) h = 13 ms."""
    return min(MAX_DIRECT_STEP, STEP_RESOLUTION / stiffest_mode_rad_s(ocp))


def direct_values_per_interval(ocp: ArmOCP) -> int:
    """Numbers one collocation interval costs the direct method: its KKT system in LAPACK
    band storage, 2n_x + n_u rows a node and about 4.5 (2n_x + n_u) wide, rounded up."""
    return 5 * (2 * ocp.nx + ocp.nu) ** 2


class DirectMethod:
    """Hermite–Simpson collocation with a Gauss–Newton SQP (direct.py), built once per problem.

    Parameters
    ----------
    ocp : ArmOCP
        The problem (3.3)–(3.9), (3.18).
    options : DirectOptions, optional
        Step, compilation and stopping; an InputError naming ``ocp.direct.step`` when the grid
        would not fit in memory (io/limits.py).
    """

    name = "direct"
    Options = DirectOptions

    def __init__(self, ocp: ArmOCP, options: DirectOptions | None = None):
        from .direct import DirectSolver
        self.ocp, self.options = ocp, options or DirectOptions()
        T = ocp.t_end - ocp.t_start
        step = self.options.step or default_direct_step(ocp)
        source = "" if self.options.step else " (the default, from the stiffest mode)"
        check_grid("ocp.direct.step", T / step if step > 0 else math.inf,
                   f"{step:.3g} s{source} over a {T:g} s horizon", direct_values_per_interval(ocp), "intervals")
        self.solver = DirectSolver(ocp, step, compiled=self.options.compiled)

    def solve(self, guess: OCPSolution | None = None, *, tol: float | None = None,
              max_iter: int | None = None) -> OCPSolution:
        """The SQP from ``guess`` (its unknowns ``info["z"]``) or the rigid-IK motion."""
        o = self.options
        return self.solver.solve(guess=guess, tol=o.tol if tol is None else tol,
                                 max_iter=o.max_iter if max_iter is None else max_iter)

    def retarget(self, ocp: ArmOCP) -> None:
        """The same solver (grid, compiled functions) for ``ocp`` = ``self.ocp.with_path(...)``."""
        self.solver.retarget(ocp)
        self.ocp = ocp


class ShootingMethod:
    """The paper's method: multiple shooting on the Hamiltonian system with RK4 (shooting.py).

    Parameters
    ----------
    ocp : ArmOCP
        The problem (3.3)–(3.9), (3.18).
    options : ShootingOptions, optional
        Step, legs, continuation and stopping; an InputError naming ``ocp.shooting.step`` when
        the step would make more than ``MAX_STEPS`` RK4 steps.
    """

    name = "shooting"
    Options = ShootingOptions

    def __init__(self, ocp: ArmOCP, options: ShootingOptions | None = None):
        self.options = options or ShootingOptions()
        self._build(ocp)

    def _build(self, ocp: ArmOCP) -> None:
        from .shooting import MAX_STEPS, ShootingSolver
        o, T = self.options, ocp.t_end - ocp.t_start
        if o.step is not None:
            check_grid("ocp.shooting.step", T / o.step, f"{o.step:g} s over a {T:g} s horizon",
                       unit="RK4 steps", cap=MAX_STEPS)
        self.ocp, self.solver = ocp, ShootingSolver(ocp, step=o.step, legs=o.legs)

    def solve(self, guess: OCPSolution | None = None, *, tol: float | None = None,
              max_iter: int | None = None) -> OCPSolution:
        """Newton on the matching conditions from ``guess`` (its x and λ) or λ = 0; the weight
        continuation of the options only on a cold solve."""
        o = self.options
        return self.solver.solve(guess=guess, tol=o.tol if tol is None else tol,
                                 max_iter=o.max_iter if max_iter is None else max_iter,
                                 continuation=o.continuation if guess is None else False)

    def retarget(self, ocp: ArmOCP) -> None:
        """A solver for ``ocp`` (the legs and steps follow from its Hamiltonian)."""
        self._build(ocp)


METHODS: dict[str, type] = {"direct": DirectMethod, "shooting": ShootingMethod}


def make_method(name: str, ocp: ArmOCP, options=None) -> OCPMethod:
    """``METHODS[name](ocp, options)``; an InputError naming the known methods otherwise."""
    try:
        cls = METHODS[name]
    except KeyError:
        raise InputError(f"method: must be one of {', '.join(METHODS)} (got {name!r})") from None
    return cls(ocp, options)
