"""Stepping the closed loop through a move: the friction check, the simulation at one β, and
the post-processing of its states into named time histories and driving forces."""

from __future__ import annotations

import math
import time

import numpy as np

from ..blas import single_threaded_blas
from . import closed_form as cf
from . import fe
from .guide import driving_force_scalar, driving_forces
from .loop import LOOP_OUTPUT_INDEX as _Y
from .loop import LOOP_OUTPUTS, closed_loops, loop_inputs, loop_modes
from .plant import Preparation, clamped_joints
from .response import settling, spectrum_peaks
from .setup import DynamicsError, DynamicSetup, FrictionStepError
from .simulation_result import SimulationResult

__all__ = ["check_friction_step", "free_beam_dofs", "histories", "simulate"]

def check_friction_step(setup: DynamicSetup, prep: Preparation | None = None) -> None:
    """Refuse, before any work, a Coulomb friction too steep for the explicit update: its slope
    at v = 0, F/v_s, times dt/m_c must stay <= 1. F is the drive's Coulomb friction plus, with
    ``lm_friction``, twice the LM friction of the carriage model under the quasi-static loads
    of the command with clamped joints (the largest joint moments); the loop checks again with
    the simulated loads. Raises :class:`FrictionStepError`."""
    d, mm, g = setup.drive, setup.mismatch, setup.gantry
    if not (d.coulomb_friction > 0 or d.lm_friction):
        return
    F = d.coulomb_friction
    if d.lm_friction and g.carriage is not None:
        prep = prep or Preparation(setup)
        a = prep.gdd
        w_a, P_a = g.beam.mass_per_length * a, g.head_mass * a
        R = cf.inertial_reactions(prep.xi, math.inf, w_a, P_a, g.length)
        M = cf.inertial_joint_moments(prep.xi, math.inf, w_a, P_a, g.length)
        Mt = g.head_offset_y * prep.P_g + g.head_offset_z * P_a
        lm = 0.0
        for i, share in ((0, 1 - prep.xi), (1, prep.xi)):
            _, fr, _ = driving_forces(R[i] + d.carriage_mass * a, prep.R_g[i], M[i], prep.M_g[i], share * Mt,
                                      g.carriage, np.where(prep.gd < 0, -1.0, 1.0))
            lm = max(lm, float(np.max(fr[np.isfinite(fr)])) if np.isfinite(fr).any() else 0.0)
        F += 2 * lm
    F *= max(mm.friction_scale)
    if F / d.friction_velocity * setup.servo.dt / d.carriage_mass > 1.0:
        raise FrictionStepError(
            f"the Coulomb friction (up to {F:.4g} N) regularised over {d.friction_velocity:g} m/s is too steep "
            f"for the sample time: friction_velocity must be >= {F * setup.servo.dt / d.carriage_mass:.3g} m/s")


@single_threaded_blas
def simulate(setup: DynamicSetup, beta: float, prep: Preparation | None = None) -> SimulationResult:
    """Simulate the move at stiffness ratio β from rest in the equilibrium the servos hold at
    the start (encoder offsets and loads included). Raises :class:`DynamicsError` when the
    closed loop is unstable or a carriage self-locks.

    The X-beam (FE, joints K = 6EIβ/l to the carriages) on the two servo-driven carriages,
    stepped as one exact discrete recursion x_{k+1} = A x_k + B w_k (docs/gantry_dynamics.md).
    The histories give the head error e_F = w(f, t) − g(t) of Park et al. (2003), Eqs. (5)–(6),
    the joint moments and forces (the dynamic counterparts of Eqs. (11)–(14) and (16)), and,
    with the carriage geometry, the driving forces F_By of the carriage equilibrium,
    Eqs. (18)–(22), with the roll moment M_t of Eq. (15) and self-locking by Eq. (23).

    Parameters
    ----------
    setup : DynamicSetup
        Gantry, drive, servo, move, mismatch, options and the settling band [m].
    beta : float
        Joint stiffness ratio β = k l/(6EI) [-], ≥ 0; inf clamps the joints.
    prep : Preparation, optional
        The β-independent part (mesh, time grid, command samples, gravity loads) of ``setup``,
        to reuse across calls; built from ``setup`` when None.

    Returns
    -------
    SimulationResult
        Time histories over t (n_t,) [s] (``head_error_m``, ``joint_moment1_Nm``, ...; units in
        the names), the settling time [s], the closed-loop and FE modes [Hz] and notes.

    Raises
    ------
    ValueError
        ``drive.lm_friction`` without the gantry's carriage geometry.
    FrictionStepError
        The regularised Coulomb friction is too steep for the sample time
        (:func:`check_friction_step`, and again with the simulated loads).
    DynamicsError
        The plant cannot be built (mass matrix not positive definite), the closed loop is
        unstable (spectral radius ≥ 1), or a carriage self-locks (Eq. (23)).
    """
    t0 = time.perf_counter()
    prep = prep or Preparation(setup)
    g, d, mm = setup.gantry, setup.drive, setup.mismatch
    car = g.carriage
    if d.lm_friction and car is None:
        raise ValueError("lm_friction needs the gantry's carriage geometry")
    check_friction_step(setup, prep)
    try:
        loops, eta = closed_loops(prep, beta)
    except np.linalg.LinAlgError as exc:      # scipy's LinAlgError is numpy's
        raise DynamicsError(f"the plant at beta = {beta:.4g} cannot be built ({exc}): its mass matrix is not "
                            "positive definite in double precision (a drive or carriage mass too small against "
                            "the beam and head?)") from None
    for k in sorted({0, len(loops) // 2, len(loops) - 1}):
        rho = loops[k].spectral_radius
        if not rho < 1.0:
            raise DynamicsError(
                f"the closed loop is unstable at beta = {beta:.4g} (head at {prep.f_grid[k]:.4g} m): spectral "
                f"radius {rho:.6f} >= 1; lower the servo bandwidth, raise the sample rate or stiffen the drive")
    K = prep.t.size
    W, W_rest = loop_inputs(prep, beta)
    # head position → grid cell and weight
    if len(loops) == 1:
        cell, wgt = np.zeros(K, int), np.zeros(K)
    else:
        fg = prep.f_grid
        cell = np.clip(np.searchsorted(fg, prep.f, side="right") - 1, 0, fg.size - 2)
        wgt = np.clip((prep.f - fg[cell]) / (fg[cell + 1] - fg[cell]), 0.0, 1.0)
    nX = loops[0].A.shape[0]

    def mats(k):
        if len(loops) == 1:
            return loops[0].A, loops[0].B
        j, s = cell[k], wgt[k]
        return ((1 - s) * loops[j].A + s * loops[j + 1].A, (1 - s) * loops[j].B + s * loops[j + 1].B)

    A0, B0 = mats(0)
    X = np.linalg.solve(np.eye(nX) - A0, B0 @ W_rest)        # the servo's equilibrium at rest
    Xs = np.empty((K, nX))
    coulomb = d.coulomb_friction > 0 or d.lm_friction
    if coulomb:
        rows = [_Y[n] for n in ("R1", "R2", "ac1", "ac2", "M1", "M2", "ah")]
        vrows = [_Y["vc1"], _Y["vc2"]]
        limit = d.carriage_mass / prep.dt          # explicit friction: slope·dt/m_c <= 1
        eps_y, eps_z, M_h = g.head_offset_y, g.head_offset_z, g.head_mass
        fs, loads_f = mm.friction_scale, mm.load_force
    fe_prev = np.array(mm.load_force, float)
    moving = len(loops) > 1
    for k in range(K):
        Xs[k] = X
        if moving:
            j, s = cell[k], wgt[k]
            L0, L1 = loops[j], loops[j + 1]
        if coulomb:
            W[k, 6:8] = fe_prev
            if moving:
                Cy = (1 - s) * L0.Cy + s * L1.Cy
                Dy = (1 - s) * L0.Dy + s * L1.Dy
            else:
                Cy, Dy = loops[0].Cy, loops[0].Dy
            v = Cy[vrows] @ X
            fr = [d.coulomb_friction, d.coulomb_friction]
            if d.lm_friction:
                R1, R2, a1, a2, M1, M2, ah = Cy[rows] @ X + Dy[rows] @ W[k]
                xi = prep.xi[k]
                Mt = eps_y * prep.P_g + eps_z * M_h * ah
                for i, (R, a, Ma, share) in enumerate(((R1, a1, M1, 1 - xi), (R2, a2, M2, xi))):
                    _, mag = driving_force_scalar(R + d.carriage_mass * a, prep.R_g[i][k], Ma,
                                                  prep.M_g[i][k], share * Mt, car, 1.0 if v[i] >= 0 else -1.0)
                    if math.isinf(mag):
                        raise DynamicsError(f"carriage {i + 1} self-locks at t = {prep.t[k]:.4g} s "
                                            "(Eq. 23): no finite driving force moves it")
                    fr[i] += mag
            for i in range(2):
                slope = fs[i] * fr[i] / d.friction_velocity
                if slope > limit:
                    raise FrictionStepError(
                        f"the Coulomb friction {fs[i] * fr[i]:.4g} N regularised over {d.friction_velocity:g} m/s "
                        f"is too steep for the sample time (carriage {i + 1} at t = {prep.t[k]:.4g} s): "
                        f"friction_velocity must be >= {fs[i] * fr[i] * prep.dt / d.carriage_mass:.3g} m/s")
                W[k, 6 + i] = loads_f[i] - fs[i] * fr[i] * math.tanh(v[i] / d.friction_velocity)
            fe_prev = W[k, 6:8].copy()
        if moving:
            X = (1 - s) * (L0.A @ X + L0.B @ W[k]) + s * (L1.A @ X + L1.B @ W[k])
        else:
            X = A0 @ X + B0 @ W[k]
    # outputs
    Y = np.empty((K, len(LOOP_OUTPUTS)))
    for j in np.unique(cell):
        idx = np.nonzero(cell == j)[0]
        if len(loops) == 1:
            Y[idx] = Xs[idx] @ loops[0].Cy.T + W[idx] @ loops[0].Dy.T
        else:
            s = wgt[idx, None]
            Y[idx] = (1 - s) * (Xs[idx] @ loops[j].Cy.T + W[idx] @ loops[j].Dy.T) \
                + s * (Xs[idx] @ loops[j + 1].Cy.T + W[idx] @ loops[j + 1].Dy.T)
    hist = histories(prep, loops, beta, Xs, W, Y)
    notes = []
    if setup.options.damping_ratio < 1e-3:
        notes.append(f"the beam is (almost) undamped: its mesh modes above the Nyquist frequency "
                     f"({0.5 / prep.dt:.4g} Hz) alias in the sampled loop, and the closed-loop mode list may "
                     "show them folded into the band")
    self_locking = False
    if car is not None:
        self_locking = _driving_forces(prep, hist, Y)
        if self_locking:
            notes.append("a carriage is self-locking at some sample (Eq. 23): F_By is inf there")
    st = settling(prep.t, hist["head_error_m"], setup.settling_band, setup.t_command_end)
    after = prep.t >= setup.t_command_end
    peaks = []
    if after.sum() >= 16:
        # below ~4 cycles in the window a peak is the decay of the non-oscillatory servo poles
        window = float(prep.t[after][-1] - prep.t[after][0])
        peaks = spectrum_peaks(hist["head_error_m"][after], prep.dt, n_peaks=3, f_min=max(5.0, 4.0 / window))
    xi_end = float(prep.xi[-1])
    fe_f = fe.frequencies(g.beam, beta, g.head_mass, xi_end, 3, setup.options.modal_elements).tolist()
    j_end = int(cell[-1]) + (1 if len(loops) > 1 and wgt[-1] > 0.5 else 0)
    modes = loop_modes(loops[j_end], prep.dt)
    return SimulationResult(beta, setup, prep.t, hist, st, modes, fe_f, peaks,
                            time.perf_counter() - t0, nX, len(loops), self_locking, notes)


def histories(prep: Preparation, loops, beta, Xs, W, Y) -> dict[str, np.ndarray]:
    """Named time histories from the states and outputs."""
    plant_free = free_beam_dofs(prep, beta)
    n = loops[0].n_plant_state // 2
    T = loops[0].T
    q = np.zeros((Xs.shape[0], prep.n_b))
    q[:, plant_free] = (Xs[:, :n] @ T.T)[:, :plant_free.size]
    dofs, N = prep.shape(prep.f)
    dofs1, N1 = prep.shape(prep.f, 1)
    H = np.einsum("kj,kj->k", N, np.take_along_axis(q, dofs, axis=1))
    slope = np.einsum("kj,kj->k", N1, np.take_along_axis(q, dofs1, axis=1))
    yc1, yc2 = Y[:, _Y["yc1"]], Y[:, _Y["yc2"]]
    h = {
        "command_m": prep.g,
        "head_x_m": prep.f,
        "head_error_m": H - prep.g,
        "head_rotation_rad": slope,
        "e1_m": yc1 - prep.g,
        "e2_m": yc2 - prep.g,
        "sync_error_m": yc2 - yc1,
        "joint_moment1_Nm": Y[:, _Y["M1"]],
        "joint_moment2_Nm": Y[:, _Y["M2"]],
        "joint_force1_N": Y[:, _Y["R1"]],
        "joint_force2_N": Y[:, _Y["R2"]],
        "drive_force1_N": Y[:, _Y["Fd1"]],
        "drive_force2_N": Y[:, _Y["Fd2"]],
        "drive_force_difference_N": Y[:, _Y["Fd1"]] - Y[:, _Y["Fd2"]],
        "actuator_force1_N": Y[:, _Y["ua1"]],
        "actuator_force2_N": Y[:, _Y["ua2"]],
        "carriage_force1_N": W[:, 6],
        "carriage_force2_N": W[:, 7],
    }
    return h


def free_beam_dofs(prep: Preparation, beta: float) -> np.ndarray:
    """Positions, in the plant's free-DOF vector, of the beam DOFs (all but the fixed end
    rotations when the joints are clamped): the beam DOFs come first and in order."""
    nd = prep.node_dofs
    fixed = {int(nd[0, 1]), int(nd[-1, 1])} if clamped_joints(prep, beta) else set()
    return np.array([i for i in range(prep.n_b) if i not in fixed])


def _driving_forces(prep: Preparation, hist: dict, Y: np.ndarray) -> bool:
    """F_By of both carriages from the carriage equilibrium with the simulated loads (module
    docstring); adds F_By1_N, F_By2_N, F_By_difference_N. Returns True if any sample self-locks."""
    s = prep.setup
    g, d = s.gantry, s.drive
    car = g.carriage
    Mt = g.head_offset_y * prep.P_g + g.head_offset_z * g.head_mass * Y[:, _Y["ah"]]
    locked = False
    for i, share in ((0, 1 - prep.xi), (1, prep.xi)):
        v = Y[:, _Y[f"vc{i + 1}"]]
        R_a = Y[:, _Y[f"R{i + 1}"]] + d.carriage_mass * Y[:, _Y[f"ac{i + 1}"]]
        direction = np.where(v < 0, -1.0, 1.0)
        F, fr, case = driving_forces(R_a, prep.R_g[i], Y[:, _Y[f"M{i + 1}"]], prep.M_g[i], share * Mt, car, direction)
        locked |= bool(np.any(case < 0))
        phi = np.tanh(np.abs(v) / d.friction_velocity)
        finite = np.isfinite(fr)
        hist[f"F_By{i + 1}_N"] = np.where(finite, R_a + direction * phi * np.where(finite, fr, 0.0), np.inf)
    hist["F_By_difference_N"] = hist["F_By1_N"] - hist["F_By2_N"]
    return locked
