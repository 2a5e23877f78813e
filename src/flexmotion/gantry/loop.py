"""The closed loop of the simulated gantry: the sampled plant closed with both axes' discrete
controllers (:mod:`flexmotion.gantry.servo`), its oscillatory modes, and its inputs over the
time grid (commands, encoder offsets, feed-forward, load forces)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import closed_form as cf
from .plant import OUTPUT_INDEX, OUTPUTS, Plant, Preparation, build_plant, damping_coefficient, discretise
from .servo import ServoDesign, controller_matrices
from .setup import Mismatch

__all__ = ["EXOGENOUS", "LOOP_OUTPUTS", "LOOP_OUTPUT_INDEX", "ClosedLoop", "close_loop", "closed_loops",
           "feedforward", "loop_inputs", "loop_modes"]

EXOGENOUS = ("r1", "r2", "o1", "o2", "ff1", "ff2", "fe1", "fe2")
LOOP_OUTPUTS = OUTPUTS + ("uc1", "uc2", "ua1", "ua2")
LOOP_OUTPUT_INDEX = {name: i for i, name in enumerate(LOOP_OUTPUTS)}


@dataclass
class ClosedLoop:
    """X_{k+1} = A X_k + B w_k, Y_k = Cy X_k + Dy w_k with w of :data:`EXOGENOUS` and Y of
    :data:`LOOP_OUTPUTS`; X = [x, ∫ẽ (2), D (2), ẽ (2), delayed forces (2·delay)]."""

    A: np.ndarray
    B: np.ndarray
    Cy: np.ndarray
    Dy: np.ndarray
    n_plant_state: int
    T: np.ndarray          # the plant's coordinate map q = T z

    @property
    def spectral_radius(self) -> float:
        return float(np.max(np.abs(np.linalg.eigvals(self.A))))


def close_loop(plant: Plant, Phi: np.ndarray, Gam: np.ndarray, servo: ServoDesign,
               mismatch: Mismatch, feedback: str) -> ClosedLoop:
    """The plant (Φ, Γ, outputs) closed with the discrete controller of :mod:`servo`."""
    n2 = Phi.shape[0]
    dl = servo.delay_samples
    nX = n2 + 6 + 2 * dl
    sI, sD, se = slice(n2, n2 + 2), slice(n2 + 2, n2 + 4), slice(n2 + 4, n2 + 6)
    S, alpha, beta, Kp, Ki, Kd = controller_matrices(servo, mismatch.gain_scale)
    O = plant.O
    # P and I act on the position measurement, D on the velocity measurement ('dual': the
    # linear scale for position, the motor encoder for damping, as full-closed drives do)
    pos_meas = ("ym1", "ym2") if feedback == "motor" else ("yc1", "yc2")
    vel_meas = ("yc1", "yc2") if feedback == "scale" else ("ym1", "ym2")

    def error_maps(meas):
        Cm = np.vstack([O[OUTPUT_INDEX[m], :n2] for m in meas])       # measurement (no feed-through)
        Ex, Ew = np.zeros((2, nX)), np.zeros((2, 8))
        if servo.scheme == "master_slave":
            Ex[0, :n2], Ex[1, :n2] = -Cm[0], Cm[0] - Cm[1]
            Ew[0, [0, 2]] = 1.0, -1.0
            Ew[1, [2, 3]] = 1.0, -1.0
        else:
            Ex[:, :n2] = -Cm
            Ew[0, [0, 2]] = 1.0, -1.0
            Ew[1, [1, 3]] = 1.0, -1.0
        return S @ Ex, S @ Ew

    Etx, Etw = error_maps(pos_meas)       # ẽ for P and I
    Edx, Edw = error_maps(vel_meas)       # ẽ for D
    Ucx = Kp @ Etx + beta * Kd @ Edx
    Ucx[:, sI] += Ki
    Ucx[:, sD] += alpha * Kd
    Ucx[:, se] += -beta * Kd
    Ucw = Kp @ Etw + beta * Kd @ Edw
    Ucw[:, 4:6] += np.eye(2)
    # applied actuator force
    if dl == 0:
        Uax, Uaw = Ucx, Ucw
    else:
        Uax, Uaw = np.zeros((2, nX)), np.zeros((2, 8))
        Uax[:, n2 + 6 + 2 * (dl - 1): n2 + 6 + 2 * dl] = np.eye(2)
    A = np.zeros((nX, nX))
    B = np.zeros((nX, 8))
    A[:n2, :n2] = Phi
    A[:n2] += Gam[:, :2] @ Uax
    B[:n2] += Gam[:, :2] @ Uaw
    B[:n2, 6:8] += Gam[:, 2:]
    A[sI] = Etx * servo.dt
    A[sI, sI] += np.eye(2)
    B[sI] = Etw * servo.dt
    A[sD] = beta * Edx
    A[sD, sD] += alpha * np.eye(2)
    A[sD, se] += -beta * np.eye(2)
    B[sD] = beta * Edw
    A[se], B[se] = Edx, Edw
    for j in range(dl):
        rows = slice(n2 + 6 + 2 * j, n2 + 8 + 2 * j)
        if j == 0:
            A[rows], B[rows] = Ucx, Ucw
        else:
            A[rows, n2 + 6 + 2 * (j - 1): n2 + 6 + 2 * j] = np.eye(2)
    # outputs: O on [x; u_applied; f_ext]
    Cy = np.zeros((len(LOOP_OUTPUTS), nX))
    Dy = np.zeros((len(LOOP_OUTPUTS), 8))
    Cy[:len(OUTPUTS), :n2] = O[:, :n2]
    Cy[:len(OUTPUTS)] += O[:, n2:n2 + 2] @ Uax
    Dy[:len(OUTPUTS)] += O[:, n2:n2 + 2] @ Uaw
    Dy[:len(OUTPUTS), 6:8] += O[:, n2 + 2:n2 + 4]
    uc = slice(LOOP_OUTPUT_INDEX["uc1"], LOOP_OUTPUT_INDEX["uc2"] + 1)
    ua = slice(LOOP_OUTPUT_INDEX["ua1"], LOOP_OUTPUT_INDEX["ua2"] + 1)
    Cy[uc], Dy[uc] = Ucx, Ucw
    Cy[ua], Dy[ua] = Uax, Uaw
    return ClosedLoop(A, B, Cy, Dy, n2, plant.T)


def loop_modes(loop: ClosedLoop, dt: float, max_damping: float = 0.5) -> list[dict]:
    """Oscillatory closed-loop modes: frequency [Hz] and damping ratio of each discrete
    eigenvalue pair, s = ln(λ)/dt, below a quarter of the sample rate and at most
    ``max_damping``; sorted by frequency."""
    lam = np.linalg.eigvals(loop.A)
    out = []
    for z in lam[np.imag(lam) > 1e-12]:
        s = np.log(z) / dt
        wn = abs(s)
        zeta = -s.real / wn if wn > 0 else 1.0
        fhz = wn / (2 * math.pi)
        if zeta <= max_damping and fhz < 0.25 / dt:
            out.append({"frequency_hz": float(fhz), "damping_ratio": float(zeta)})
    return sorted(out, key=lambda m: m["frequency_hz"])



def feedforward(prep: Preparation, beta: float) -> np.ndarray:
    """u_ff of both axes over the time grid: the acceleration feed-forward of the axis's own
    mass plus its share of the beam and head by Eqs. (13)–(14) at the head's position,
    viscous-friction and Coulomb-friction compensation, each times its fraction."""
    s = prep.setup
    g, d, sv = s.gantry, s.drive, s.servo
    ff = np.zeros((prep.t.size, 2))
    for i in range(2):
        _, v, a = prep.r[i]
        R = cf.inertial_reactions(prep.xi, beta, g.beam.mass_per_length * a, g.head_mass * a, g.length)[i]
        ff[:, i] = (sv.acceleration_feedforward * (d.moving_mass * a + R)
                    + sv.velocity_feedforward * d.viscous_friction * v
                    + sv.friction_feedforward * d.coulomb_friction * np.tanh(v / d.friction_velocity))
    return ff


def loop_inputs(prep: Preparation, beta: float) -> tuple[np.ndarray, np.ndarray]:
    """The closed loop's inputs W (n_t, 8) over the time grid (commands r₁, r₂, encoder offsets,
    feed-forward u_ff, load forces) and W_rest, those at rest, for the starting equilibrium.
    With ``feedforward_preview`` the planned u_ff is issued delay_samples early, so that it acts
    when planned (a controller knows its trajectory ahead)."""
    s = prep.setup
    mm = s.mismatch
    W = np.zeros((prep.t.size, 8))
    W[:, 0], W[:, 1] = prep.r[0][0], prep.r[1][0]
    W[:, 2], W[:, 3] = mm.encoder_offset
    ff = feedforward(prep, beta)
    W[:, 4:6] = ff
    W[:, 6], W[:, 7] = mm.load_force
    W_rest = W[0].copy()
    dl = s.servo.delay_samples if s.servo.feedforward_preview else 0
    if dl:
        W[:, 4:6] = np.vstack([ff[dl:], np.repeat(ff[-1:], dl, axis=0)])
    return W, W_rest


def closed_loops(prep: Preparation, beta: float) -> tuple[list[ClosedLoop], float]:
    """The closed loop at β at every head position of ``prep.f_grid`` (one for a fixed head),
    and the damping coefficient η [s] of the beam they share."""
    s = prep.setup
    eta = damping_coefficient(s, beta)
    loops = []
    for f in prep.f_grid:
        plant = build_plant(prep, beta, float(f), eta)
        Phi, Gam = discretise(plant, prep.dt)
        loops.append(close_loop(plant, Phi, Gam, s.servo, s.mismatch, s.drive.feedback))
    return loops, eta
