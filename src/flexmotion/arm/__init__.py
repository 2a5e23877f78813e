"""Planar n-link flexible arm (Kim & Lee): links as Euler–Bernoulli beams reduced to a few modes
in floating frames, equations of motion in the paper's partitioned form, forward simulation,
the geometrically exact model, and inverse dynamics by optimal control.

The shortest path, from a TOML file::

    import flexmotion as fm
    case = fm.load("examples/arm_precise.toml")      # an ArmCase
    result = case.solve()                             # solved, verified, refined: a SolveResult
    result.save("out/precise")

or by parts: ``problem = case.problem()``, ``result = fm.arm.solve(problem, "direct")``,
``result.verify()``, ``result.refine()``; ``case.simulate(torques)``, ``case.rigid_torques()``.
"""

from .case import ArmCase, Move, SolveSettings
from .exact import ExactArm
from .inverse_dynamics import SolveResult, solve, solve_verified
from .links import RECOMMENDED_STATIC_SHAPES, LinkSpec
from .methods import METHODS, DirectMethod, DirectOptions, OCPMethod, ShootingMethod, ShootingOptions
from .model import ArmModel, ArmOptions
from .ocp import ArmOCP, OCPSolution, Weights
from .problem import ArmProblem
from .refine import RefineError, Refinement
from .rigid import RigidTorques, rigid_torque_history
from .simulation import JointFeedback, SimulationError, SimulationResult, simulate
from .trajectory import (
                         MinimumNorm,
                         OrientedPath,
                         PolylinePath,
                         ReachError,
                         SplinePath,
                         StraightPath,
                         rigid_ik,
                         rigid_motion,
                         rigid_torques,
                         straight_line,
)
from .verify import TrackingFigures, Verification, VerifySettings, pd_gains, verify_feedforward

__all__ = [
    "METHODS", "RECOMMENDED_STATIC_SHAPES", "ArmCase", "ArmModel", "ArmOCP", "ArmOptions", "ArmProblem",
    "DirectMethod", "DirectOptions", "ExactArm", "JointFeedback", "LinkSpec", "MinimumNorm", "Move", "OCPMethod",
    "OCPSolution", "OrientedPath", "PolylinePath", "ReachError", "RefineError", "Refinement", "RigidTorques",
    "ShootingMethod", "ShootingOptions", "SimulationError", "SimulationResult", "SolveResult", "SolveSettings",
    "SplinePath", "StraightPath", "TrackingFigures", "Verification", "VerifySettings", "Weights", "pd_gains",
    "rigid_ik", "rigid_motion", "rigid_torque_history", "rigid_torques", "simulate", "solve", "solve_verified",
    "straight_line", "verify_feedforward",
]
