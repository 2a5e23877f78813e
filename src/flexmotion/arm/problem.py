"""The inverse-dynamics problem of a flexible arm, apart from the method that solves it.

An :class:`ArmProblem` is what Kim & Lee Sec. 3 poses: an arm (its reduced model), a desired
tip path x̄(t) with the horizon [t0⁻, tf⁺] around the move, the weights A_p, A_v, B of the cost
(3.6) (given, or from the tolerances of Eq. (3.8)), the grid the results are reported on, the
IK branch and, for a redundant arm, the redundancy resolution; and, for the check in the exact
model, the tip tolerance and the verification settings. :meth:`ArmProblem.ocp` builds the
optimal-control problem (3.3)–(3.9), (3.18) once; the methods of ``methods.METHODS`` solve it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .methods import METHODS
from .model import ArmModel
from .ocp import ArmOCP, Weights
from .verify import VerifySettings

__all__ = ["ArmProblem"]


@dataclass(eq=False)
class ArmProblem:
    """Inverse kinematics and dynamics of ``model`` along ``path`` (Kim & Lee Sec. 3).

    Parameters
    ----------
    model : ArmModel
        The reduced (assumed-modes) model, Eqs. (2.1)–(2.3).
    path : callable
        t [s] → (x̄, x̄̇, x̄̈), each (n_t, 2) [m, m/s, m/s²] (or 3 columns with a tool angle
        [rad]), with attributes t0, tf [s]: ``trajectory.StraightPath`` and its kin.
    weights : Weights
        Diagonals of A_p, A_v and B of (3.6) (``Weights.from_tolerances``: Eq. (3.8)).
    t : ndarray
        Output grid [s], uniform from ``t_start`` to ``t_end``: the histories, the CSV.
    ik_guess : sequence of float
        Joint angles picking the IK branch [rad].
    redundancy : trajectory.MinimumNorm, optional
        Resolution of an arm with more joints than task coordinates.
    t_start, t_end : float, optional
        The horizon [s]; default the ends of ``t``.
    tolerance_m : float, optional
        Tip tolerance the torques must meet in the exact model [m] (the refinement's target).
    verify : VerifySettings
        How the torques are checked in the exact model.
    options : dict, optional
        Options per method name ("direct": ``DirectOptions``, "shooting": ``ShootingOptions``);
        a method missing here gets its defaults.
    method : str
        The method to use when none is named ("direct").
    """

    model: ArmModel
    path: object
    weights: Weights
    t: np.ndarray
    ik_guess: tuple
    redundancy: object | None = None
    t_start: float | None = None
    t_end: float | None = None
    tolerance_m: float | None = None
    verify: VerifySettings = field(default_factory=VerifySettings)
    options: dict = field(default_factory=dict)
    method: str = "direct"

    def __post_init__(self):
        self.t = np.asarray(self.t, float)
        self.ik_guess = tuple(float(v) for v in self.ik_guess)
        self.t_start = float(self.t[0]) if self.t_start is None else float(self.t_start)
        self.t_end = float(self.t[-1]) if self.t_end is None else float(self.t_end)
        unknown = [m for m in (self.method, *self.options) if m not in METHODS]
        if unknown:
            raise InputError(f"method: must be one of {', '.join(METHODS)} (got {unknown[0]!r})")
        self._ocp = None

    @property
    def n_joints(self) -> int:
        return self.model.n_joints

    def ocp(self) -> ArmOCP:
        """The optimal-control problem (3.3)–(3.9), (3.18) on the horizon, built once."""
        if self._ocp is None:
            self._ocp = ArmOCP(self.model, self.path, self.weights, self.t_start, self.t_end, self.ik_guess,
                               redundancy=self.redundancy)
        return self._ocp

    def options_for(self, method: str):
        """The options of ``method``: those given, else its defaults."""
        if method not in METHODS:
            raise InputError(f"method: must be one of {', '.join(METHODS)} (got {method!r})")
        return self.options.get(method) or METHODS[method].Options()
