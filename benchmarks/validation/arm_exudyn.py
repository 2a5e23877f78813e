"""Validate flexmotion's flexible two-link arm (Kim & Lee, Table 1) against Exudyn.

    .venv/bin/python benchmarks/validation/arm_exudyn.py [--torques FILE] [--skip-checks] [--diagnostics]

Both codes get the same joint-torque history (the rigid-model inverse-dynamics torques of
``flexmotion arm rigid-torques examples/arm_paper.toml``, recomputed in-process if no file is
given) from the same initial state (rigid IK of move.start, at rest, undeformed, no gravity) and
the tip of link 2 is compared on a 5 ms grid.

The Exudyn reference is a geometrically exact (Simo–Reissner) planar model:

- each link is a chain of 3-node (quadratic) ``ObjectBeamGeometricallyExact2D`` elements on
  ``NodeRigidBody2D`` nodes, EA = E·A, EI = E·I, ρA, cross-section inertia ρI, and a shear
  stiffness κGA (κ = 5/6, ν = 0.3); for these slender links EI/(κGA·l²) ≈ 1e-5, so shear and
  rotary inertia move the frequencies by ~1e-5 relative (Euler–Bernoulli to that level);
- hub i is an ``ObjectRigidBody2D`` (M_h, J_h) on the link's first node and tip mass i one
  (M_t, J_t) on its last node: sharing the node is an exact rigid clamp (position and slope);
- joint 1 is an ``ObjectJointRevolute2D`` between ground and hub 1, joint 2 one between link 1's
  last node (tip body 1) and hub 2 (a separate node at the same point);
- τ1 is a ``LoadTorqueVector`` on hub 1; τ2 acts +τ2 on hub 2 and −τ2 on link 1's tip node;
  torques are linear between the CSV samples and held after the last;
- time integration: generalized-α (index 3, spectral radius 0.9) with a fixed step, Newton
  converged on the increment; a trapezoidal (index 2, undamped) run is the solver cross-check.

Before the comparison the script checks the Exudyn model on its own: (a) one link clamped to a
fixed hub with its tip mass, small free vibration, first frequency against the frequency
equation of a cantilever with tip mass; (b) links 10⁴ times stiffer under the same torques
against an independent closed-form rigid two-link arm.

``run_exudyn`` is importable for tests. ``simulate_exudyn`` builds the same model for N ≥ 1
links (joint i+1 between link i's last node and hub i+1) and a planar ``gravity``: a
``LoadMassProportional`` on every beam element and rigid body. Under gravity the run starts
in static equilibrium with the joints held at q0: a geometrically nonlinear static solve with
each joint's relative rotation locked by a ``CoordinateConstraint``
(``exudyn_static_equilibrium``), whose nodal displacements become the initial coordinates of
the unlocked arm (checked against the elastica of a clamped link under gravity: 1-2 µm at
34-84 mm of tip deflection, the rest is axial stretch and shear). Without gravity the model
is exactly the two-link one above.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "arm_paper.toml"

# --------------------------------------------------------------------------------------------
# Exudyn model
# --------------------------------------------------------------------------------------------

POISSON = 0.3
SHEAR_FACTOR = 5.0 / 6.0


def _links_from_example():
    from flexmotion.io.arm_config import load_arm_config
    return load_arm_config(EXAMPLE).link_specs()


class _Torque:
    """τ_j(t): linear between samples, held before the first and after the last (as flexmotion)."""

    def __init__(self, t_samples, tau_samples):
        self.t = np.asarray(t_samples, float)
        self.tau = np.atleast_2d(np.asarray(tau_samples, float))
        if self.tau.shape[0] != self.t.size:
            self.tau = self.tau.T

    def __call__(self, t: float, j: int) -> float:
        return float(np.interp(t, self.t, self.tau[:, j]))  # np.interp holds the end values


def _add_beam(mbs, spec, p0, angle, n_elements, order=2, modulus_factor=1.0, nodes_velocity=None,
              kelvin_voigt=None):
    """A straight link of ``n_elements`` geometrically exact beam elements from p0 at ``angle``;
    returns its node list (order·n + 1 NodeRigidBody2D, first = hub, last = tip).
    ``kelvin_voigt`` β [s]: bending damping m_d = β·EI·κ̇ (none if None)."""
    import exudyn.itemInterface as eii
    c, s = math.cos(angle), math.sin(angle)
    n_nodes = order * n_elements + 1
    dx = spec.length / (order * n_elements)
    nodes = []
    for k in range(n_nodes):
        x = k * dx
        v0 = [0.0, 0.0, 0.0] if nodes_velocity is None else list(nodes_velocity(x, c, s))
        nodes.append(mbs.AddNode(eii.NodeRigidBody2D(referenceCoordinates=[p0[0] + x * c, p0[1] + x * s, angle],
                                                     initialVelocities=v0)))
    E = spec.modulus * modulus_factor
    EA = E * spec.area
    GA = SHEAR_FACTOR * E / (2 * (1 + POISSON)) * spec.area
    for k in range(n_elements):
        mbs.AddObject(eii.ObjectBeamGeometricallyExact2D(
            nodeNumbers=nodes[order * k:order * k + order + 1], length=spec.length / n_elements,
            massPerLength=spec.density * spec.area, crossSectionInertia=spec.density * spec.second_moment,
            bendingStiffness=E * spec.second_moment, axialStiffness=EA, shearStiffness=GA,
            bendingDamping=0.0 if kelvin_voigt is None else float(kelvin_voigt) * E * spec.second_moment))
    return nodes


def _settings(t_end, step, solver, spectral_radius=0.9, sensor_period=None, newton_tolerance=1e-10):
    import exudyn as exu
    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.endTime = float(t_end)
    ti.numberOfSteps = int(round(t_end / step))
    ti.verboseMode = 0
    ti.generalizedAlpha.spectralRadius = spectral_radius
    ti.adaptiveStep = False            # fixed step: a Newton failure is an error, not a silent step cut
    # Newton convergence on the coordinate increment, not on the residual: at rest under zero
    # torque the residual is round-off of the stiff axial terms and the default absolute
    # residual tolerance cannot be met, while a looser one lets the error accumulate into a
    # drift of the free-joint arm (tens of um over the rest phase with 16 elements/0.25 ms).
    ti.newton.residualMode = 1
    ti.newton.relativeTolerance = newton_tolerance
    ti.newton.absoluteTolerance = newton_tolerance
    ss.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    ss.solution.file.write = False
    ss.solution.sensors.writePeriod = step if sensor_period is None else sensor_period
    stype = {"alpha": exu.DynamicSolverType.GeneralizedAlpha,
             "trapezoidal": exu.DynamicSolverType.TrapezoidalIndex2}[solver]
    return ss, stype


@dataclass
class ExudynRun:
    t: np.ndarray                 # output grid [s]
    tip: np.ndarray               # (n_t, 2) tip of the last link [m]
    q: np.ndarray                 # (n_t, N) joint angles as flexmotion defines them [rad]
    tip_deflection: np.ndarray    # (n_t, N) link tip deflection in its hub frame [m]
    build_s: float
    simulate_s: float
    info: dict = field(default_factory=dict)


def _build_arm(links, q0, n_elements, order, modulus_factor, gravity, initial=None, lock=False, tau=None,
               kelvin_voigt=None):
    """The Exudyn arm in the straight reference pose of the joint angles ``q0``. ``initial``:
    per link, the nodes' initial displacements (n_nodes, 3) (a static solution); ``lock``:
    hold every joint's relative rotation by a coordinate constraint (for the static solve);
    ``tau``: the joint torques (a ``_Torque``), none if None; ``kelvin_voigt``: bending
    damping β [s] (``_add_beam``). Returns (SC, mbs, nodes per
    link, lock constraints)."""
    import exudyn as exu
    import exudyn.itemInterface as eii
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    ground = mbs.AddObject(eii.ObjectGround())
    chains, p, th = [], (0.0, 0.0), 0.0
    for i, spec in enumerate(links):
        th += float(q0[i])
        nodes = _add_beam(mbs, spec, p, th, n_elements, order, modulus_factor, kelvin_voigt=kelvin_voigt)
        chains.append(nodes)
        p = (p[0] + spec.length * math.cos(th), p[1] + spec.length * math.sin(th))
    if initial is not None:
        for nodes, u in zip(chains, initial):
            for node, uk in zip(nodes, u):
                mbs.SetNodeParameter(node, "initialCoordinates", [float(v) for v in uk])
    bodies = []
    for nodes, spec in zip(chains, links):
        bodies.append(mbs.AddObject(eii.ObjectRigidBody2D(mass=spec.hub_mass, inertia=spec.hub_inertia,
                                                          nodeNumber=nodes[0])))
        bodies.append(mbs.AddObject(eii.ObjectRigidBody2D(mass=spec.tip_mass, inertia=spec.tip_inertia,
                                                          nodeNumber=nodes[-1])))
    m_ground = mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=ground, localPosition=[0.0, 0.0, 0.0]))
    outer = [m_ground] + [mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=nodes[-1])) for nodes in chains[:-1]]
    for m_out, nodes in zip(outer, chains):
        m_hub = mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=nodes[0]))
        mbs.AddObject(eii.ObjectJointRevolute2D(markerNumbers=[m_out, m_hub]))

    if tau is not None:
        # Joint torques: τ_i on hub i, −τ_i on link i−1's tip node (tip body i−1), ground for i = 1.
        def torque_on(node, j, sign):
            marker = mbs.AddMarker(eii.MarkerNodeRigid(nodeNumber=node))
            mbs.AddLoad(eii.LoadTorqueVector(markerNumber=marker,
                                             loadVectorUserFunction=lambda mbs_, t, lv: [0.0, 0.0, sign * tau(t, j)]))

        torque_on(chains[0][0], 0, +1.0)
        for j in range(1, len(links)):
            torque_on(chains[j][0], j, +1.0)
            torque_on(chains[j - 1][-1], j, -1.0)

    g = [float(gravity[0]), float(gravity[1]), 0.0]
    if any(g):
        n_objects = mbs.systemData.NumberOfObjects()
        for obj in range(n_objects):     # every beam element and rigid body: mass-proportional dead load
            if mbs.GetObject(obj)["objectType"] in ("BeamGeometricallyExact2D", "RigidBody2D"):
                mbs.AddLoad(eii.LoadMassProportional(markerNumber=mbs.AddMarker(eii.MarkerBodyMass(bodyNumber=obj)),
                                                     loadVector=g))
    locks = []
    if lock:
        gnode = mbs.AddNode(eii.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
        prev = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=gnode, coordinate=0))
        for nodes in chains:
            hub = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=nodes[0], coordinate=2))
            # hub i's rotation displacement equals that of link i−1's tip (of ground): the
            # relative angle stays q0_i, the reference pose's.
            locks.append(mbs.AddObject(eii.CoordinateConstraint(markerNumbers=[prev, hub])))
            prev = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=nodes[-1], coordinate=2))
    return SC, mbs, chains, locks


def exudyn_static_equilibrium(links, q0, n_elements, gravity, order=2, modulus_factor=1.0, load_steps=5):
    """The arm at rest under ``gravity`` with every joint held at ``q0`` (relative rotations
    locked by coordinate constraints): per link the nodes' displacements (n_nodes, 3) from the
    straight reference pose (geometrically nonlinear static solve, ``load_steps`` load steps)."""
    import exudyn as exu
    SC, mbs, chains, _ = _build_arm(links, q0, n_elements, order, modulus_factor, gravity, lock=True)
    mbs.Assemble()
    ss = exu.SimulationSettings()
    st = ss.staticSolver
    st.numberOfLoadSteps = int(load_steps)
    st.verboseMode = 0
    st.newton.residualMode = 1          # converged on the increment, as the dynamic solve
    st.newton.relativeTolerance = 1e-12
    st.newton.absoluteTolerance = 1e-12
    st.newton.maxIterations = 50
    ss.linearSolver.solverType = exu.LinearSolverType.EigenSparse
    ss.solution.file.write = False
    mbs.SolveStatic(ss)
    coords = exu.OutputVariableType.Coordinates
    return [np.array([mbs.GetNodeOutput(n, coords) for n in nodes]) for nodes in chains]


def simulate_exudyn(t_samples, tau_samples, q0, t_end, dt_out, n_elements, step, links=None,
                    solver="alpha", modulus_factor=1.0, order=2, grid=None, gravity=(0.0, 0.0),
                    kelvin_voigt=None) -> ExudynRun:
    """Build and run the Exudyn arm of N ≥ 1 ``links`` (default: the example's two) from rest
    at the joint angles ``q0`` [rad]: undeformed without gravity, otherwise in static
    equilibrium under the planar ``gravity`` [m/s²] with the joints held at ``q0`` (then
    released under the torques). Results resampled (linearly, from the sensor values at
    every step) on the grid 0, dt_out, …, t_end, or on the times ``grid`` [s] if given (then
    ``dt_out`` is unused). ``kelvin_voigt`` β [s]: bending damping β·EI·κ̇ in every link
    (none by default; the static equilibrium does not depend on it)."""
    import exudyn as exu
    import exudyn.itemInterface as eii

    links = _links_from_example() if links is None else list(links)
    N = len(links)
    if N < 1 or len(q0) != N:
        raise ValueError(f"{N} links need {N} joint angles, got {len(q0)}")
    tau = _Torque(t_samples, tau_samples)
    if tau.tau.shape[1] != N:
        raise ValueError(f"{N} links need {N} torque columns, got {tau.tau.shape[1]}")
    t_build = time.perf_counter()
    initial = None
    if any(float(v) for v in gravity):
        initial = exudyn_static_equilibrium(links, q0, n_elements, gravity, order, modulus_factor)
    SC, mbs, chains, _ = _build_arm(links, q0, n_elements, order, modulus_factor, gravity, initial, tau=tau,
                                    kelvin_voigt=kelvin_voigt)
    sensors = {}
    for i, nodes in enumerate(chains):
        for name, node in ((f"hub{i + 1}", nodes[0]), (f"tip{i + 1}", nodes[-1])):
            for kind, ovt in (("p", exu.OutputVariableType.Position), ("r", exu.OutputVariableType.Rotation)):
                sensors[name + kind] = mbs.AddSensor(eii.SensorNode(nodeNumber=node, outputVariableType=ovt,
                                                                    storeInternal=True, writeToFile=False))
    mbs.Assemble()
    ss, stype = _settings(t_end, step, solver)
    build_s = time.perf_counter() - t_build

    t_sim = time.perf_counter()
    mbs.SolveDynamic(ss, solverType=stype)
    simulate_s = time.perf_counter() - t_sim

    grid = np.arange(0.0, t_end + 0.5 * dt_out, dt_out) if grid is None else np.asarray(grid, float)
    data = {k: mbs.GetSensorStoredData(s) for k, s in sensors.items()}
    ts = data[f"tip{N}p"][:, 0]

    def at(key, col):
        return np.interp(grid, ts, data[key][:, col])

    tip = np.column_stack([at(f"tip{N}p", 1), at(f"tip{N}p", 2)])
    phi = {k[:-1]: at(k, 3) for k in sensors if k.endswith("r")}
    # q_r1 from the x axis, q_r,i+1 from link i's tip tangent (its tip node's rotation)
    q = np.column_stack([phi["hub1"]] + [phi[f"hub{i + 1}"] - phi[f"tip{i}"] for i in range(1, N)])
    defl = []
    for i in range(1, N + 1):
        dx, dy = at(f"tip{i}p", 1) - at(f"hub{i}p", 1), at(f"tip{i}p", 2) - at(f"hub{i}p", 2)
        a = phi[f"hub{i}"]
        defl.append(-np.sin(a) * dx + np.cos(a) * dy)            # local y of the tip in the hub frame
    return ExudynRun(grid, tip, q, np.column_stack(defl), build_s, simulate_s,
                     {"steps": ss.timeIntegration.numberOfSteps, "solver": solver, "gravity": tuple(gravity),
                      "kelvin_voigt": kelvin_voigt})


def run_exudyn(t_samples, tau_samples, q0, t_end, dt_out, n_elements, step):
    """The Exudyn reference for the example arm: (t, tip_xy (n_t, 2), wall_time_s), wall time
    of build + simulate. ``n_elements`` quadratic elements per link, fixed ``step`` [s]."""
    r = simulate_exudyn(t_samples, tau_samples, q0, t_end, dt_out, n_elements, step)
    return r.t, r.tip, r.build_s + r.simulate_s


# --------------------------------------------------------------------------------------------
# Independent checks of the Exudyn model
# --------------------------------------------------------------------------------------------

def cantilever_tip_mass_frequency(spec, n=1):
    """Lowest n roots of 1 + cos λ cosh λ + r λ (cos λ sinh λ − sin λ cosh λ) = 0, r = M_t/(ρAl),
    as frequencies [Hz] (J_t ignored)."""
    from scipy.optimize import brentq
    r = spec.tip_mass / (spec.mass_per_length * spec.length)

    def f(lam):
        return (1 + math.cos(lam) * math.cosh(lam)
                + r * lam * (math.cos(lam) * math.sinh(lam) - math.sin(lam) * math.cosh(lam)))

    roots, grid = [], np.linspace(0.05, 20.0, 4000)
    for a, b in zip(grid[:-1], grid[1:]):
        if f(a) * f(b) < 0:
            roots.append(brentq(f, a, b, xtol=1e-14))
        if len(roots) == n:
            break
    scale = math.sqrt(spec.EI / (spec.mass_per_length * spec.length**4)) / (2 * math.pi)
    return np.array(roots) ** 2 * scale


def exudyn_cantilever_frequency(spec, n_elements, step=2e-4, t_end=2.0, angle=0.3, with_tip_inertia=False):
    """One link clamped to a fixed hub, tip mass, small free vibration started by a velocity
    field in the static tip-load shape. Returns (f1 from the time response [Hz], f1..f3 of the
    linearised Exudyn system [Hz])."""
    import exudyn as exu
    import exudyn.itemInterface as eii
    l, v0 = spec.length, 1e-3                                      # tip speed 1 mm/s: ~50 µm amplitude

    def vel(x, c, s):
        w_dot = v0 * x**2 * (3 * l - x) / (2 * l**3)
        th_dot = v0 * (6 * l * x - 3 * x**2) / (2 * l**3)
        return (-s * w_dot, c * w_dot, th_dot)

    def build(velocity):
        SC = exu.SystemContainer()
        mbs = SC.AddSystem()
        nodes = _add_beam(mbs, spec, (0.0, 0.0), angle, n_elements, nodes_velocity=velocity)
        mbs.AddObject(eii.ObjectRigidBody2D(mass=spec.tip_mass, inertia=spec.tip_inertia if with_tip_inertia else 0.0,
                                            nodeNumber=nodes[-1]))
        return SC, mbs, nodes

    # linearised eigenfrequencies, hub node's three coordinates fixed
    SC, mbs, nodes = build(None)
    mbs.Assemble()
    f_eig, _ = mbs.ComputeODE2Eigenvalues(exu.SimulationSettings(), useSparseSolver=False,
                                          constrainedCoordinates=[0, 1, 2], convert2Frequencies=True)
    # time response, hub clamped by coordinate constraints to ground
    SC, mbs, nodes = build(vel)
    g = mbs.AddNode(eii.NodePointGround(referenceCoordinates=[0.0, 0.0, 0.0]))
    mg = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=g, coordinate=0))
    for k in range(3):
        mk = mbs.AddMarker(eii.MarkerNodeCoordinate(nodeNumber=nodes[0], coordinate=k))
        mbs.AddObject(eii.CoordinateConstraint(markerNumbers=[mg, mk]))
    sens = mbs.AddSensor(eii.SensorNode(nodeNumber=nodes[-1], outputVariableType=exu.OutputVariableType.Position,
                                        storeInternal=True, writeToFile=False))
    mbs.Assemble()
    ss, stype = _settings(t_end, step, "trapezoidal")
    mbs.SolveDynamic(ss, solverType=stype)
    d = mbs.GetSensorStoredData(sens)
    c, s = math.cos(angle), math.sin(angle)
    w = -s * d[:, 1] + c * d[:, 2]                                 # transverse tip displacement
    t = d[:, 0]
    up = np.nonzero((w[:-1] < 0) & (w[1:] >= 0))[0]                # upward zero crossings
    tc = t[up] - w[up] * (t[up + 1] - t[up]) / (w[up + 1] - w[up])
    period = np.polyfit(np.arange(tc.size), tc, 1)[0]
    return 1.0 / period, np.asarray(f_eig[:3]), float(np.abs(w).max())


def rigid_two_link(links, t_samples, tau_samples, q0, t_end, dt_out):
    """Closed-form rigid two-link arm (relative angles, uniform links, hubs, tip masses, rotary
    inertias), integrated with scipy; returns (t, tip (n_t, 2), q (n_t, 2))."""
    from scipy.integrate import solve_ivp
    l1, l2 = links
    a = l1.length
    I1 = l1.mass_per_length * a**3 / 3 + l1.tip_mass * a**2 + l1.hub_inertia + l1.tip_inertia
    m2 = l2.hub_mass + l2.mass_per_length * l2.length + l2.tip_mass
    s2 = l2.mass_per_length * l2.length**2 / 2 + l2.tip_mass * l2.length
    I2 = l2.mass_per_length * l2.length**3 / 3 + l2.tip_mass * l2.length**2 + l2.hub_inertia + l2.tip_inertia
    tau = _Torque(t_samples, tau_samples)

    def rhs(t, x):
        q1, q2, w1, w2 = x
        c, sn = math.cos(q2), math.sin(q2)
        M = np.array([[I1 + I2 + m2 * a**2 + 2 * s2 * a * c, I2 + s2 * a * c], [I2 + s2 * a * c, I2]])
        h = s2 * a * sn
        bias = np.array([-h * (2 * w1 * w2 + w2**2), h * w1**2])
        acc = np.linalg.solve(M, np.array([tau(t, 0), tau(t, 1)]) - bias)
        return [w1, w2, acc[0], acc[1]]

    grid = np.arange(0.0, t_end + 0.5 * dt_out, dt_out)
    sol = solve_ivp(rhs, (0.0, grid[-1]), [q0[0], q0[1], 0.0, 0.0], t_eval=grid, rtol=1e-11, atol=1e-12,
                    max_step=float(np.min(np.diff(t_samples))), method="DOP853")
    q = sol.y[:2].T
    tip = np.column_stack([a * np.cos(q[:, 0]) + l2.length * np.cos(q.sum(1)),
                           a * np.sin(q[:, 0]) + l2.length * np.sin(q.sum(1))])
    return grid, tip, q


# --------------------------------------------------------------------------------------------
# flexmotion side
# --------------------------------------------------------------------------------------------

@dataclass
class FlexRun:
    name: str
    t: np.ndarray
    tip: np.ndarray
    q: np.ndarray                 # (n_t, 2) joint angles
    tip_deflection: np.ndarray    # (n_t, 2) w_i(l_i)
    max_deflection: np.ndarray    # (2,) max over time and x of |w_i(x)|
    build_s: float
    simulate_s: float
    integrator_s: float
    n_modes: tuple
    method: str = ""


def run_flexmotion(name, links, options, t_samples, tau_samples, q0, t_end, dt_out) -> FlexRun:
    from flexmotion.arm.model import ArmModel
    from flexmotion.arm.simulation import simulate
    t0 = time.perf_counter()
    model = ArmModel(links, options)
    build_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    res = simulate(model, t_samples, tau_samples, q0, t_end, dt_out)
    simulate_s = time.perf_counter() - t0
    N = model.n_joints
    qe = res.q[:, N:]
    defl_tip, defl_max, o = [], [], 0
    for lm, k in zip(model.reduced, model.n_modes):
        e = qe[:, o:o + k]
        o += k
        xs = np.linspace(0.0, lm.spec.length, 61)
        W = lm._field(xs, 0) @ e.T                                 # (x, t)
        defl_tip.append(e @ lm.tip_deflection)
        defl_max.append(np.abs(W).max())
    return FlexRun(name, res.t, res.tip, res.q[:, :N], np.column_stack(defl_tip), np.array(defl_max),
                   build_s, simulate_s, res.wall_time_s, tuple(model.n_modes), str(res.stats.get("integrator", "")))


# --------------------------------------------------------------------------------------------
# comparison
# --------------------------------------------------------------------------------------------

def path_difference(t, a, b, window=None):
    """(max, RMS) of |a(t) − b(t)| [m] over the samples in ``window`` (all if None)."""
    d = np.linalg.norm(np.asarray(a) - np.asarray(b), axis=1)
    if window is not None:
        sel = (t >= window[0] - 1e-12) & (t <= window[1] + 1e-12)
        d = d[sel]
    return float(d.max()), float(np.sqrt(np.mean(d**2)))


def _mm(x):
    return f"{x * 1e3:8.3f}"


def load_inputs(torque_file):
    from flexmotion.arm.model import ArmModel
    from flexmotion.arm.trajectory import rigid_ik, rigid_joint_trajectory, rigid_torques, straight_line
    from flexmotion.io.arm_config import load_arm_config, load_torques
    cfg = load_arm_config(EXAMPLE)
    model = ArmModel(cfg.link_specs(), cfg.options())
    mv = cfg.move
    if torque_file:
        t_s, tau_s = load_torques(torque_file, model.n_joints)
        source = torque_file
    else:  # the same computation as `flexmotion arm rigid-torques`
        t_s = np.arange(0.0, mv.t0 + mv.duration + mv.t_after + 0.5 * mv.dt, mv.dt)
        x, xd, xdd = straight_line(t_s, mv.start, mv.end, mv.t0, mv.duration)
        q, qd, qdd = rigid_joint_trajectory(model, t_s, x, xd, xdd, mv.elbow_guess)
        tau_s = rigid_torques(model, q, qd, qdd)
        source = "computed in-process (= flexmotion arm rigid-torques)"
    q0 = rigid_ik(model, mv.start, mv.elbow_guess)
    return cfg, t_s, tau_s, q0, source


def exudyn_arm_frequencies(links, q0, n_elements, n=6):
    """Lowest n flexible natural frequencies [Hz] of the Exudyn arm linearised at rest at q0,
    joints free (torque-driven arm), constraints kept by null-space projection."""
    import exudyn as exu
    import exudyn.itemInterface as eii
    SC = exu.SystemContainer()
    mbs = SC.AddSystem()
    ground = mbs.AddObject(eii.ObjectGround())
    th1 = float(q0[0])
    n1 = _add_beam(mbs, links[0], (0.0, 0.0), th1, n_elements)
    p1 = (links[0].length * math.cos(th1), links[0].length * math.sin(th1))
    n2 = _add_beam(mbs, links[1], p1, th1 + float(q0[1]), n_elements)
    for nodes, spec in zip((n1, n2), links):
        mbs.AddObject(eii.ObjectRigidBody2D(mass=spec.hub_mass, inertia=spec.hub_inertia, nodeNumber=nodes[0]))
        mbs.AddObject(eii.ObjectRigidBody2D(mass=spec.tip_mass, inertia=spec.tip_inertia, nodeNumber=nodes[-1]))
    mg = mbs.AddMarker(eii.MarkerBodyPosition(bodyNumber=ground, localPosition=[0.0, 0.0, 0.0]))
    m_hub1 = mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=n1[0]))
    mbs.AddObject(eii.ObjectJointRevolute2D(markerNumbers=[mg, m_hub1]))
    mbs.AddObject(eii.ObjectJointRevolute2D(markerNumbers=[mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=n1[-1])),
                                                           mbs.AddMarker(eii.MarkerNodePosition(nodeNumber=n2[0]))]))
    mbs.Assemble()
    f, _ = mbs.ComputeODE2Eigenvalues(exu.SimulationSettings(), useSparseSolver=False, ignoreAlgebraicEquations=False,
                                      convert2Frequencies=True, useAbsoluteValues=True)
    f = np.sort(np.asarray(f))
    return f[f > 1e-2][:n]   # drop the two (numerically ~1e-4 Hz) rigid-body modes


def flexmotion_arm_frequencies(model, q0, n=6):
    """The same for a flexmotion ArmModel: eig(K, M(q0)) with K = ∂(∂V/∂q)/∂q at rest."""
    import casadi as ca
    import scipy.linalg
    q = np.concatenate([np.asarray(q0, float), np.zeros(model.n_elastic)])
    M = model.mass_matrix(q).full()
    K = ca.Function("K", [model.q_sym], [ca.jacobian(model.elastic_force(model.q_sym), model.q_sym)])(q).full()
    w2 = scipy.linalg.eigh(K, M, eigvals_only=True)
    f = np.sqrt(np.clip(w2, 0, None)) / (2 * math.pi)
    return f[model.n_joints:model.n_joints + n]


def _with_modes(links, m1, m2, ne):
    return [dataclasses.replace(links[0], n_modes=m1, n_elements=ne),
            dataclasses.replace(links[1], n_modes=m2, n_elements=ne)]


def _compare_line(name, fr, ref, t, move):
    mxm, rmsm = path_difference(t, fr.tip, ref.tip, move)
    mxa, rmsa = path_difference(t, fr.tip, ref.tip)
    dq = np.abs(fr.q - ref.q).max() * 1e3
    return (f"  {name:36s} {_mm(mxm):>9s} {_mm(rmsm):>9s} {_mm(mxa):>9s} {_mm(rmsa):>9s} "
            f"{fr.build_s:8.3f} {fr.simulate_s:7.3f} {dq:9.3f} "
            f"{fr.max_deflection[0] * 1e3:8.2f} {fr.max_deflection[1] * 1e3:6.2f}")


_TABLE_HEAD = (f"  {'variant':36s} {'move max':>9s} {'move RMS':>9s} {'all max':>9s} {'all RMS':>9s} "
               f"{'build s':>8s} {'sim s':>7s} {'dq mrad':>9s} {'max|w| mm: 1':>13s} {'2':>6s}")


class _quiet_c_output:
    """Silence file descriptors 1 and 2 (C-level prints) inside a with block."""

    def __enter__(self):
        import os
        sys.stdout.flush()
        sys.stderr.flush()
        self._null = os.open(os.devnull, os.O_WRONLY)
        self._saved = [os.dup(1), os.dup(2)]
        os.dup2(self._null, 1)
        os.dup2(self._null, 2)
        return self

    def __exit__(self, *exc):
        import os
        sys.stdout.flush()
        sys.stderr.flush()
        for fd, saved in zip((1, 2), self._saved):
            os.dup2(saved, fd)
            os.close(saved)
        os.close(self._null)
        return False


def diagnostics(cfg, t_s, tau_s, q0, t_end, dt_out, move, n_el, step):
    """Evidence for the report (slow, ~6 min): error order in the deflection, the outboard
    rotary inertia in the 'loaded' basis, and the mass matrix at large deflection."""
    import flexmotion.arm.model as fm_model
    from flexmotion.arm.model import ArmModel
    from flexmotion.arm.simulation import SimulationError, simulate
    links, opt = cfg.link_specs(), cfg.options()

    print("\n[diag 1] error order: links E x k, flexmotion 6+6 (20 el.) vs Exudyn; a model exact to 2nd order in the")
    print("         deflection w has tip/joint errors ~ w^3 / w^2, i.e. x8 / x4 per halving of E")
    for k in (0.5, 1.0, 2.0):
        lk = [dataclasses.replace(sp, modulus=sp.modulus * k) for sp in links]
        ex = simulate_exudyn(t_s, tau_s, q0, t_end, dt_out, n_el, step, lk)
        fr = run_flexmotion(f"E x {k}", _with_modes(lk, 6, 6, 20), opt, t_s, tau_s, q0, t_end, dt_out)
        mx, _ = path_difference(ex.t, fr.tip, ex.tip)
        print(f"  E x {k:3.1f}: max |w1(l)| {np.abs(ex.tip_deflection[:, 0]).max() * 1e3:6.2f} mm; "
              f"tip error {mx * 1e6:7.2f} um; max |dq1| {np.abs(fr.q - ex.q)[:, 0].max() * 1e3:6.3f} mrad; "
              f"max |dw1(l)| {np.abs(fr.tip_deflection - ex.tip_deflection)[:, 0].max() * 1e3:6.3f} mm")

    print("\n[diag 2] 'loaded' basis: link 1 is loaded with the outboard rotary inertia about its tip for a locked")
    print("         elbow; the arm's elbow is torque-driven (free). Same run with mass-only outboard loading")
    print("         (monkeypatched outboard_load, this process only):")
    ref = simulate_exudyn(t_s, tau_s, q0, t_end, dt_out, n_el, step, links)
    print(f"    outboard load on link 1: {fm_model.outboard_load(links, 0)} (kg, kg m^2 about the tip)")
    print(_TABLE_HEAD)
    rows = [("loaded (as is), 2+1", links, opt),
            ("cantilever, 2+1", links, dataclasses.replace(opt, basis="cantilever")),
            ("loaded (as is), 2+2", _with_modes(links, 2, 2, 10), opt),
            ("cantilever, 2+2", _with_modes(links, 2, 2, 10), dataclasses.replace(opt, basis="cantilever"))]
    for name, lk, o in rows:
        print(_compare_line(name, run_flexmotion(name, lk, o, t_s, tau_s, q0, t_end, dt_out), ref, ref.t, move))
    original = fm_model.outboard_load
    fm_model.outboard_load = lambda lks, i, *basis: (original(lks, i, *basis)[0], lks[i].tip_inertia)
    try:
        for name, lk in (("loaded, mass-only outboard, 2+1", links),
                         ("loaded, mass-only outboard, 2+2", _with_modes(links, 2, 2, 10))):
            fr = run_flexmotion(name, lk, opt, t_s, tau_s, q0, t_end, dt_out)
            print(_compare_line(name, fr, ref, ref.t, move))
        print("    free-joint arm frequencies, mass-only 2+2 [Hz]:",
              np.round(flexmotion_arm_frequencies(ArmModel(_with_modes(links, 2, 2, 10), opt), q0, 4), 3))
    finally:
        fm_model.outboard_load = original

    print("\n[diag 3] large deflection: links E x 0.35, flexmotion 6+6 — smallest eigenvalue of M(q) along the run")
    lk = _with_modes([dataclasses.replace(sp, modulus=sp.modulus * 0.35) for sp in links], 6, 6, 20)
    model = ArmModel(lk, opt)
    try:
        with _quiet_c_output():                                    # CVODES prints its warnings from C
            simulate(model, t_s, tau_s, q0, t_end, dt_out)
        print("  (simulation succeeded)")
    except SimulationError as exc:
        print(f"  flexmotion simulate failed: {str(exc)[-75:]}")
    with _quiet_c_output():
        res = simulate(model, t_s, tau_s, q0, 0.654, 0.001)
    for i in list(range(500, res.t.size - 1, 25)) + [res.t.size - 1]:
        lam = np.linalg.eigvalsh(model.mass_matrix(res.q[i]).full()).min()
        print(f"    t = {res.t[i]:.3f} s: e1 = {res.q[i, 2] * 1e3:7.2f} mm, min eig M(q) = {lam:.3e}")
    ex = simulate_exudyn(t_s, tau_s, q0, t_end, dt_out, n_el, step, lk)
    print(f"  Exudyn, same links: runs through, max |w1(l)| = {np.abs(ex.tip_deflection[:, 0]).max() * 1e3:.1f} mm")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--torques", default=None,
                    help="CSV t_s,tau1_Nm,tau2_Nm as `flexmotion arm rigid-torques` writes it (the older t,tau1,tau2 "
                         "is read too; default: computed in-process as that command does)")
    ap.add_argument("--elements", type=int, default=8, help="quadratic Exudyn elements per link (reference run)")
    ap.add_argument("--step", type=float, default=2.5e-4, help="Exudyn time step [s] (reference run)")
    ap.add_argument("--skip-checks", action="store_true", help="skip the independent checks (a), (b)")
    ap.add_argument("--diagnostics", action="store_true", help="also run the slow diagnostics behind the report")
    args = ap.parse_args(argv)

    cfg, t_s, tau_s, q0, source = load_inputs(args.torques)
    links = cfg.link_specs()
    mv = cfg.move
    t_end, dt_out = float(t_s[-1]), 0.005
    move = (mv.t0, mv.t0 + mv.duration)
    ne, h = args.elements, args.step
    print(f"torques: {source}; {t_s.size} samples to {t_end:g} s, max |tau| = "
          + ", ".join(f"{v:.3f}" for v in np.abs(tau_s).max(0)) + " N*m")
    print(f"q0 = ({q0[0]:.4f}, {q0[1]:.4f}) rad (rigid IK of {mv.start}), at rest, undeformed, no gravity")

    # ---- (a), (b): the Exudyn model on its own ------------------------------------------------
    if not args.skip_checks:
        print("\n(a) one link clamped to a fixed hub, tip mass (J_t = 0), small free vibration (trapezoidal, 0.2 ms)")
        for i, spec in enumerate(links):
            theory = cantilever_tip_mass_frequency(spec, 1)[0]
            for n in (4, ne):
                f_t, f_eig, amp = exudyn_cantilever_frequency(spec, n)
                print(f"  link {i + 1}, {n:2d} el.: theory {theory:.5f} Hz | Exudyn free vibration {f_t:.5f} Hz "
                      f"({(f_t / theory - 1) * 100:+.4f} %), linearised {f_eig[0]:.5f} Hz "
                      f"({(f_eig[0] / theory - 1) * 100:+.4f} %); tip amplitude {amp * 1e6:.0f} um")
        print("\n(b) links with E x 1e4 under the same torques vs closed-form rigid two-link arm (scipy DOP853)")
        t_r, tip_r, q_r = rigid_two_link(links, t_s, tau_s, q0, t_end, dt_out)
        s = np.clip((t_r - mv.t0) / mv.duration, 0, 1)
        profile = s - np.sin(2 * np.pi * s) / (2 * np.pi)            # cycloidal, Eq. (4.4)
        line = np.array(mv.start) + (np.array(mv.end) - np.array(mv.start)) * profile[:, None]
        mx, rms = path_difference(t_r, tip_r, line)
        print(f"  rigid arm vs the planned straight line: max {_mm(mx)} mm, RMS {_mm(rms)} mm (torque/IK conventions)")
        stiff = simulate_exudyn(t_s, tau_s, q0, t_end, dt_out, ne, 1e-3, links, modulus_factor=1e4)
        mx, rms = path_difference(t_r, stiff.tip, tip_r)
        dq = np.abs(stiff.q - q_r).max(0)
        print(f"  Exudyn E x 1e4 ({ne} el., 1 ms) vs rigid: tip max {_mm(mx)} mm, RMS {_mm(rms)} mm; "
              f"max |dq| = {dq[0] * 1e3:.4f}, {dq[1] * 1e3:.4f} mrad")

    # ---- Exudyn reference and its convergence ---------------------------------------------------
    print("\nExudyn reference: geometrically exact 2D beams (3-node elements), generalized-alpha rho_inf = 0.9")
    runs = {}
    for key, n, hh, solver in (("ref", ne, h, "alpha"), ("mesh x2", 2 * ne, h, "alpha"),
                               ("step /2", ne, h / 2, "alpha"), ("trapez.", ne, h, "trapezoidal"),
                               ("1 ms", ne, 1e-3, "alpha")):
        r = simulate_exudyn(t_s, tau_s, q0, t_end, dt_out, n, hh, links, solver=solver)
        runs[key] = r
        print(f"  {key:8s}: {n:3d} el./link, step {hh * 1e3:5.3f} ms, {solver:11s}: build {r.build_s:6.3f} s, "
              f"simulate {r.simulate_s:6.3f} s")
    ref = runs["ref"]
    t = ref.t
    print("  change against the reference (tip of link 2; joint angles; link tip deflections):")
    for key in ("mesh x2", "step /2", "trapez.", "1 ms"):
        r = runs[key]
        mxm, rmsm = path_difference(t, r.tip, ref.tip, move)
        mxa, rmsa = path_difference(t, r.tip, ref.tip)
        print(f"    {key:8s}: tip move max {mxm * 1e6:7.3f} um RMS {rmsm * 1e6:7.3f} um | "
              f"0-{t_end:g} s max {mxa * 1e6:7.3f} um RMS {rmsa * 1e6:7.3f} um | "
              f"max|dq| {np.abs(r.q - ref.q).max() * 1e3:.3f} mrad, "
              f"max|dw| {np.abs(r.tip_deflection - ref.tip_deflection).max() * 1e3:.3f} mm")
    print(f"  max link tip deflection in the hub frame: link 1 {np.abs(ref.tip_deflection[:, 0]).max() * 1e3:.2f} mm, "
          f"link 2 {np.abs(ref.tip_deflection[:, 1]).max() * 1e3:.2f} mm")
    t_r, tip_r, _ = rigid_two_link(links, t_s, tau_s, q0, t_end, dt_out)
    rd = path_difference(t, ref.tip, tip_r, move)
    print(f"  for scale: flexible (Exudyn) vs rigid arm tip, during the move: max {rd[0] * 1e3:.3f} mm, "
          f"RMS {rd[1] * 1e3:.3f} mm")

    # ---- flexmotion variants ---------------------------------------------------------------------
    base = cfg.options()
    cant = dataclasses.replace(base, basis="cantilever")
    nofs = dataclasses.replace(base, foreshortening=False)
    lock = dataclasses.replace(base, basis="locked")
    variants = [
        ("paper config (loaded, fs on, 2+1)", links, base),
        ("cantilever basis, 2+1", links, cant),
        ("foreshortening off, 2+1", links, nofs),
        ("loaded, fs on, 4+4, 20 el.", _with_modes(links, 4, 4, 20), base),
        ("loaded, fs on, 6+6, 20 el.", _with_modes(links, 6, 6, 20), base),
        ("cantilever, fs on, 6+6, 20 el.", _with_modes(links, 6, 6, 20), cant),
        ("loaded, fs off, 6+6, 20 el.", _with_modes(links, 6, 6, 20), nofs),
        ("loaded, fs on, 2+2", _with_modes(links, 2, 2, 10), base),
        ("loaded, fs on, 3+2", _with_modes(links, 3, 2, 10), base),
        ("locked basis, 2+1", links, lock),
    ]
    print("\nflexmotion vs Exudyn reference, |tip_flexmotion - tip_Exudyn| [mm]; move = "
          f"{move[0]:g}-{move[1]:g} s, all = 0-{t_end:g} s; dq = max joint-angle difference; max|w| = flexmotion's")
    print(_TABLE_HEAD)
    results = []
    for name, lk, opt in variants:
        fr = run_flexmotion(name, lk, opt, t_s, tau_s, q0, t_end, dt_out)
        if not np.allclose(fr.t, t):
            raise RuntimeError("output grids differ")
        results.append(fr)
        print(_compare_line(name, fr, ref, t, move))
    print("  (flexmotion sim s = the whole simulate() call; CVODES alone [method]: "
          + ", ".join(f"{fr.integrator_s:.2f} [{fr.method}]" for fr in results) + " s)")
    for fr in (results[0], results[4]):
        d = np.abs(fr.tip_deflection - ref.tip_deflection).max(0)
        print(f"  link tip deflection w_i(l), {fr.name}: max |w_fm - w_ex| = {d[0] * 1e3:.3f}, {d[1] * 1e3:.3f} mm")

    print("\nlinearised free-joint arm at q0 (torque-driven, joints free), lowest flexible frequencies [Hz]")
    print(f"  {'Exudyn, ' + str(ne) + ' el./link':47s}:", np.round(exudyn_arm_frequencies(links, q0, ne, 4), 3))
    print(f"  {'Exudyn, ' + str(2 * ne) + ' el./link':47s}:", np.round(exudyn_arm_frequencies(links, q0, 2 * ne, 4), 3))
    from flexmotion.arm.model import ArmModel
    for name, lk, opt in variants[:2] + variants[3:6]:
        print(f"  flexmotion {name:36s}:", np.round(flexmotion_arm_frequencies(ArmModel(lk, opt), q0, 4), 3))

    if args.diagnostics:
        diagnostics(cfg, t_s, tau_s, q0, t_end, dt_out, move, ne, h)
    return 0


if __name__ == "__main__":
    sys.exit(main())
