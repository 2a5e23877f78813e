"""One arm case: the model, the move and the problem settings of a TOML file, as domain objects.

``flexmotion.io.arm_config.load_arm(path)`` (or ``flexmotion.load``) returns an
:class:`ArmCase`; every ``flexmotion arm`` command is one call on it::

    case = load_arm("examples/arm_precise.toml")
    case.rigid_torques()                # arm rigid-torques
    case.simulate(torques)              # arm simulate
    case.solve()                        # arm solve
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from .model import ArmModel
from .ocp import Weights
from .verify import VerifySettings

__all__ = ["ArmCase", "Move", "SolveSettings"]


@dataclass(eq=False)
class Move:
    """The desired tip motion of a case ([move]).

    Parameters
    ----------
    path : callable
        t [s] → (x̄, x̄̇, x̄̈) (n_t, 2) [m, m/s, m/s²] (3 columns with a tool angle [rad]) with
        attributes t0, tf [s]: ``trajectory.StraightPath``, ``PolylinePath``, ``SplinePath``,
        ``OrientedPath``; at rest before t0 and after tf (Eqs. (4.1)–(4.4)).
    t : ndarray
        Output grid [s], uniform from 0 to the end of the horizon t0 + duration + t_after.
    ik_guess : tuple of float
        Joint angles picking the IK branch [rad].
    redundancy : trajectory.MinimumNorm, optional
        Resolution of an arm with more joints than task coordinates.
    """

    path: object
    t: np.ndarray
    ik_guess: tuple
    redundancy: object | None = None

    def __post_init__(self):
        self.t = np.asarray(self.t, float)
        self.ik_guess = tuple(float(v) for v in self.ik_guess)

    @property
    def t_end(self) -> float:
        """End of the horizon [s]."""
        return float(self.t[-1])

    @property
    def n_task(self) -> int:
        """Task coordinates: the tip (2), and the tool angle (3)."""
        return int(self.path(self.t[:1])[0].shape[1])

    def start(self) -> np.ndarray:
        """The task coordinates at rest before the move (the tip [m], and the tool angle [rad])."""
        return self.path(0.0)[0][0]


@dataclass(frozen=True)
class SolveSettings:
    """How a case is solved ([ocp]).

    Parameters
    ----------
    weights : Weights
        A_p, A_v, B of (3.6) (given, or from [ocp.tolerances] by Eq. (3.8)).
    method : str
        "direct" or "shooting" (methods.METHODS).
    options : dict
        Options per method: "direct" → ``DirectOptions``, "shooting" → ``ShootingOptions``.
    tolerance_m : float or None
        [ocp.tolerances] position: the tip tolerance to meet in the exact model [m].
    verify : VerifySettings
        The exact-model check ([ocp.verify]).
    """

    weights: Weights
    method: str = "direct"
    options: dict = field(default_factory=dict)
    tolerance_m: float | None = None
    verify: VerifySettings = VerifySettings()


@dataclass(eq=False)
class ArmCase:
    """An arm, its move and how to solve it.

    Parameters
    ----------
    model : ArmModel
        The reduced model of [model] and [[links]].
    title : str
    move : Move or None
        [move]; None without one.
    q0 : tuple of float or None
        model.q0: joint angles to start a simulation from [rad].
    settings : SolveSettings or None
        [ocp]; None without one.
    source : str or None
        The file the case was read from (named in error messages).
    """

    model: ArmModel
    title: str = "flexible arm"
    move: Move | None = None
    q0: tuple | None = None
    settings: SolveSettings | None = None
    source: str | None = None

    def _where(self) -> str:
        return f"{self.source}: " if self.source else ""

    def _need_move(self, what: str) -> Move:
        if self.move is None:
            raise InputError(f"{self._where()}move: required for {what}")
        return self.move

    # -- rigid torques --------------------------------------------------------------------------
    def rigid_torques(self):
        """The rigid-model torques along the move (``flexmotion arm rigid-torques``; Eqs. (3.1),
        (4.1)–(4.4)): a :class:`~flexmotion.arm.rigid.RigidTorques` on the move's grid.

        Raises
        ------
        InputError
            No [move], or the move leaves the reach (naming ``move``).
        """
        from .rigid import rigid_torque_history
        from .trajectory import ReachError
        mv = self._need_move("rigid-torques")
        try:
            return rigid_torque_history(self.model, mv.path, mv.t, mv.ik_guess, mv.redundancy)
        except ReachError as exc:
            raise InputError(f"{self._where()}move: {exc}") from None

    # -- forward simulation ---------------------------------------------------------------------
    def start_pose(self, q0=None) -> list[float]:
        """Joint angles a simulation starts from [rad]: ``q0``, else model.q0, else the rigid IK
        of the move's start; an InputError naming --q0/q0 when there is none of these."""
        from .trajectory import ReachError, rigid_ik
        if q0 is not None:
            return [float(v) for v in q0]
        if self.q0 is not None:
            return list(self.q0)
        if self.move is not None:
            try:
                return rigid_ik(self.model, self.move.start(), list(self.move.ik_guess)).tolist()
            except ReachError as exc:
                raise InputError(f"{self._where()}move.start: {exc}") from None
        # no silent default pose: the arm would start wherever [0, 0, ...] puts it
        raise InputError(f"--q0: required, {self.source or 'the case'} has neither [move] (whose start gives q0) "
                         "nor model.q0")

    def simulate(self, torques=None, q0=None, t_end: float | None = None, dt_out: float = 0.005,
                 model: str = "reduced", integrator: str = "auto", jit: bool = False):
        """Forward simulation from rest in static equilibrium (2.6) under joint torques, linear
        between their samples and held after the last (``flexmotion arm simulate``).

        Parameters
        ----------
        torques : RigidTorques or SolveResult or (t, tau), optional
            Anything with ``t`` [s] and ``tau`` (n_t, N) [N·m] (a SolveResult's histories), or
            the two arrays; default the rigid-model torques of the move.
        q0 : sequence of float, optional
            Start joint angles [rad]; default :meth:`start_pose`.
        t_end : float, optional
            End time [s]; default the last torque sample.
        dt_out : float
            Output step [s].
        model : {"reduced", "exact"}
            The reduced model of the case or the geometrically exact one (exact.py).
        integrator : {"auto", "bdf", "adams"}
        jit : bool
            Compile the reduced model's equations to C first.

        Returns
        -------
        SimulationResult

        Raises
        ------
        InputError
            No pose to start from, a bad time, or an exact model that cannot be built.
        SimulationError
            The integrator failed.
        """
        from .simulation import simulate
        t_s, tau_s = self._torque_samples(torques)
        if t_end is None:
            t_end = float(t_s[-1])
            if t_end <= 0:
                raise InputError(f"torques: they end at t = {t_s[-1]:g} s; give --t-end")
        q0_r = self.start_pose(q0)
        if model == "exact":
            from .refine import RefineError
            from .verify import exact_counterpart
            try:
                exact = exact_counterpart(self.model)
            except RefineError as exc:
                raise InputError(f"{self._where()}{exc}") from None
            res = exact.simulate(t_s, tau_s, q0_r, t_end, dt_out)
        elif model == "reduced":
            res = simulate(self.model, t_s, tau_s, q0_r, t_end, dt_out, integrator=integrator, jit=jit)
        else:
            raise InputError(f"model: must be 'reduced' or 'exact', got {model!r}")
        res.title = self.title
        return res

    def _torque_samples(self, torques) -> tuple[np.ndarray, np.ndarray]:
        if torques is None:
            torques = self.rigid_torques()
        if isinstance(torques, tuple) and len(torques) == 2:
            t, tau = torques
        elif hasattr(torques, "histories"):         # a SolveResult
            t, tau = torques.histories["t"], torques.histories["tau"]
        else:
            t, tau = torques.t, torques.tau
        return np.asarray(t, float), np.asarray(tau, float)

    # -- optimal control ------------------------------------------------------------------------
    def problem(self):
        """The :class:`~flexmotion.arm.problem.ArmProblem` of the move and [ocp]: horizon
        [0, t0 + duration + t_after], the output grid of [move]; an InputError naming the
        missing table."""
        from .problem import ArmProblem
        mv = self._need_move("arm solve")
        if self.settings is None:
            raise InputError(f"{self._where()}ocp: required for arm solve")
        s = self.settings
        return ArmProblem(self.model, mv.path, s.weights, mv.t, mv.ik_guess, redundancy=mv.redundancy,
                          t_start=0.0, t_end=mv.t_end, tolerance_m=s.tolerance_m, verify=s.verify,
                          options=dict(s.options), method=s.method)

    def solve(self, method: str | None = None, verify: bool = True, refine: bool | None = None, progress=None):
        """What ``flexmotion arm solve`` computes (solve.solve_verified): the OCP solved by
        ``method`` (default [ocp].method), verified in the exact model and, when the weights come
        from [ocp.tolerances] (or ``refine``), refined until the exact tip meets the tolerance.

        Returns
        -------
        SolveResult

        Raises
        ------
        InputError
            No [move] or [ocp], or a move out of reach, or a refinement that cannot run.
        """
        from .inverse_dynamics import solve_verified
        from .refine import RefineError
        from .trajectory import ReachError
        problem = self.problem()
        try:
            return solve_verified(problem, method, verify=verify, refine=refine, progress=progress, title=self.title)
        except RefineError as exc:
            raise InputError(f"{self._where()}{exc}") from None
        except ReachError as exc:
            raise InputError(f"{self._where()}move: {exc}") from None

