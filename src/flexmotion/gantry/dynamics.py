"""The dual-drive gantry in time: the X-beam on two servo-driven Y-carriages, simulated through
a move (issue 5; docs/gantry_dynamics.md explains the model and what it neglects).

Model (planar, in the direction of motion y; SI units):

- The X-beam: Hermite-cubic Euler–Bernoulli elements of the beam core (``BeamModel``), nodal
  DOFs (w, θ) with w the absolute y-displacement. Its ends are joined to the carriages by
  rotational springs K = 6EIβ/l (Sec. 3 with erratum E1; β = ∞: clamped) to the carriage, which
  does not rotate (guided), and optionally by a translational spring (joint compliance in y).
- The head: a point mass M at f along the beam, placed with the Hermite shape functions
  (M Nᵀ(f) N(f)), fixed or moving along X by its own profile.
- Each Y-carriage: a mass m_c on its LM guide with viscous friction, driven either through a
  ball screw (a motor coordinate carrying the reflected rotor inertia m_m = J (2π/lead)²,
  joined to the carriage by the screw's axial stiffness and damping) or directly (the actuator
  force on the carriage).
- Damping of the beam and the joints: stiffness proportional, C = η K, η = 2ζ_b/ω₁ with ω₁ the
  fundamental of the beam at the same β with the head (:func:`fe.frequencies`), so the first
  mode has the damping ratio ζ_b at every β; rigid motion is undamped.
- Each axis's servo (:mod:`flexmotion.gantry.servo`): a discrete PID at the sample rate with a
  zero-order hold and computation delay, velocity and acceleration feed-forward, and the
  synchronisation scheme; feedback from the carriage's linear scale or the motor encoder.
- Mismatch sources: gain scales, friction scales and constant load forces per axis, an encoder
  offset and a command delay per axis.

Everything but the moving head and the (optional) Coulomb friction is linear time-invariant:
M q̈ + C q̇ + K q = B u is discretised exactly for the held inputs (matrix exponential) and
closed with the controller into x_{k+1} = A x_k + B w_k, stepped at the sample rate. A moving
head changes M(f): the closed loop is built on a grid of head positions and interpolated
linearly between them (second order in the grid step); the convective terms of the head's
acceleration (2ḟ w_xt, ḟ² w_xx, f̈ w_x) are neglected (docs: ~1e-3 of the inertia load).
Coulomb friction (regularised, |F| tanh(v/v_s)) is evaluated explicitly at each sample.

Driving forces: the force of the drive on each carriage and the actuator force come out of the
simulation; the paper's F_By (Eqs. (18)–(22)) is the carriage equilibrium of
:mod:`flexmotion.gantry.carriage` with the simulated joint loads R_a (joint force plus the
carriage's inertia), M_a (joint moment) and M_t (Eq. (15) with the head's simulated
acceleration), and the gravity loads of Eqs. (7)–(10).

The code is a module per concept: :mod:`~flexmotion.gantry.setup` (what a simulation needs),
:mod:`~flexmotion.gantry.plant` (the mechanical plant), :mod:`~flexmotion.gantry.loop` (the
closed loop), :mod:`~flexmotion.gantry.stepping` (the simulation) and
:mod:`~flexmotion.gantry.simulation_result` (its result). This module gathers their public
names.
"""

from __future__ import annotations

from .loop import (
    EXOGENOUS,
    LOOP_OUTPUT_INDEX,
    LOOP_OUTPUTS,
    ClosedLoop,
    close_loop,
    closed_loops,
    feedforward,
    loop_inputs,
    loop_modes,
)
from .plant import (
    OUTPUT_INDEX,
    OUTPUTS,
    RIGID_JOINT,
    Plant,
    Preparation,
    build_plant,
    clamped_joints,
    damping_coefficient,
    discretise,
    held_rigid,
)
from .setup import (
    DEFAULT_ELEMENTS,
    DRIVE_KINDS,
    FEEDBACK_KINDS,
    Drive,
    DynamicsError,
    DynamicSetup,
    DynamicsOptions,
    FrictionStepError,
    Mismatch,
    Move,
    head_grid_step,
    rigid_axis_mass,
)
from .simulation_result import SimulationResult
from .stepping import check_friction_step, free_beam_dofs, histories, simulate

__all__ = [
    "DEFAULT_ELEMENTS", "DRIVE_KINDS", "EXOGENOUS", "FEEDBACK_KINDS", "LOOP_OUTPUTS", "LOOP_OUTPUT_INDEX", "OUTPUTS",
    "OUTPUT_INDEX", "RIGID_JOINT", "ClosedLoop", "Drive", "DynamicSetup", "DynamicsError", "DynamicsOptions",
    "FrictionStepError", "Mismatch", "Move", "Plant", "Preparation", "SimulationResult", "build_plant",
    "check_friction_step", "clamped_joints", "close_loop", "closed_loops", "damping_coefficient", "discretise",
    "feedforward", "free_beam_dofs", "held_rigid", "head_grid_step", "histories", "loop_inputs", "loop_modes",
    "rigid_axis_mass", "simulate",
]
