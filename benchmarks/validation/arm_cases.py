"""Validation cases for the planar flexible arm: links, gravity, start and joint torques.

Every case drives the arm open loop with the rigid-model inverse-dynamics torques of a move
(Kim & Lee Eq. (2.1) with q_e ≡ 0, computed with flexmotion's ``ArmModel`` under the case's
gravity): a task-space move through the rigid IK (Eq. (3.1)), as ``flexmotion arm
rigid-torques`` does, or a joint-space cycloidal move. The arm starts at rest at the move's
first joint angles, in static equilibrium under gravity with the joints held there, and the
joints are then free under the torques (linear between the samples, held after the last).

    from arm_cases import cases            # with benchmarks/validation on sys.path
    case = cases()["vertical"]

Cases:

- ``paper``: Kim & Lee's arm (``examples/arm_precise.toml``), horizontal plane, the 0.5 m
  straight tip line in 1 s from t0 = 0.5 s, 1 s of rest after it (2.5 s).
- ``vertical``: the same arm in a vertical plane, gravity (0, −9.81) m/s², hanging below its
  base: the tip moves 0.4 m sideways along y = −1.38 m in 1 s from t0 = 0.5 s. The links sag
  by at most 4.8 % (link 1) and 4.5 % (link 2) of their length (linear statics along the
  path). The 0.5 s of rest before the move shows the drift of the arm under the rigid holding
  torques, which do not quite hold the sagging links.
- ``three_link``: the paper's two links plus a lighter 0.5 m third link, no gravity, a
  joint-space cycloidal move of (0.5, −0.4, 0.6) rad in 1 s from t0 = 0.5 s (joint space:
  the three-joint IK of a tip path is redundant).
- ``fast``: the paper move in 0.8 s (t0 = 0.5 s, 1.2 s of rest after it).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
PRECISE = ROOT / "examples" / "arm_precise.toml"
TORQUE_DT = 0.001          # torque sample step [s] (linear between samples: ~h² error, < 2 um at 1 ms)


@dataclass(frozen=True, eq=False)
class ArmCase:
    name: str
    description: str
    links: list                  # list[LinkSpec]
    gravity: tuple               # (g_x, g_y) [m/s²]
    q0_r: np.ndarray             # (N,) joint angles at the start [rad]
    t_samples: np.ndarray        # (n_s,) [s]
    tau_samples: np.ndarray      # (n_s, N) [N·m]
    t_end: float                 # [s]
    dt_out: float                # output step [s]
    move: tuple                  # (t0, tf) [s]

    @property
    def n_joints(self) -> int:
        return len(self.links)


def paper_links():
    """Kim & Lee's Table 1 links as in examples/arm_precise.toml, 10 elements, with 2 + 2 modes
    (the example's own basis is the static shapes alone: the reduced-model variants set theirs)."""
    from flexmotion.io.arm_config import load_arm_config
    return [dataclasses.replace(s, n_modes=2) for s in load_arm_config(PRECISE).link_specs()]


def third_link():
    """A lighter 0.5 m steel link for the three-link case: 2/3 of link 2's cross-section area,
    I scaled as A² (same section shape), lighter hub and tip."""
    base = paper_links()[1]
    return dataclasses.replace(base, length=0.5, area=0.6e-4, second_moment=0.3e-10, hub_mass=0.25,
                               hub_inertia=1.0e-4, tip_mass=0.25, tip_inertia=1.0e-4)


def _rigid_model(links, gravity):
    from flexmotion.arm.model import ArmModel, ArmOptions
    return ArmModel(links, ArmOptions(gravity=tuple(gravity), static_shapes=()))


def _task_space_case(name, description, links, gravity, start, end, t0, duration, t_after, guess):
    from flexmotion.arm.trajectory import rigid_joint_trajectory, rigid_torques, straight_line
    model = _rigid_model(links, gravity)
    t_end = t0 + duration + t_after
    t = np.linspace(0.0, t_end, int(round(t_end / TORQUE_DT)) + 1)
    x, xd, xdd = straight_line(t, start, end, t0, duration)
    q, qd, qdd = rigid_joint_trajectory(model, t, x, xd, xdd, guess)
    tau = rigid_torques(model, q, qd, qdd)
    return ArmCase(name, description, list(links), tuple(gravity), q[0].copy(), t, tau, t_end, 0.005,
                   (t0, t0 + duration))


def _joint_space_case(name, description, links, gravity, q_start, q_end, t0, duration, t_after):
    from flexmotion.arm.trajectory import cycloidal, rigid_torques
    model = _rigid_model(links, gravity)
    t_end = t0 + duration + t_after
    t = np.linspace(0.0, t_end, int(round(t_end / TORQUE_DT)) + 1)
    d, dd, ddd = cycloidal(t, t0, duration)
    dq = np.asarray(q_end, float) - np.asarray(q_start, float)
    q = np.asarray(q_start, float) + d[:, None] * dq
    tau = rigid_torques(model, q, dd[:, None] * dq, ddd[:, None] * dq)
    return ArmCase(name, description, list(links), tuple(gravity), q[0].copy(), t, tau, t_end, 0.005,
                   (t0, t0 + duration))


@cache
def _all() -> dict:
    links = paper_links()
    start, end, guess = (0.9, 0.3), (0.9, 0.8), (-0.5, 1.8)        # examples/arm_precise.toml [move]
    out = [
        _task_space_case("paper", "arm_precise.toml move: 0.5 m line in 1 s, horizontal plane",
                         links, (0.0, 0.0), start, end, 0.5, 1.0, 1.0, guess),
        _task_space_case("vertical", "hanging arm, gravity (0, -9.81): 0.4 m sideways line in 1 s",
                         links, (0.0, -9.81), (-0.2, -1.38), (0.2, -1.38), 0.5, 1.0, 1.0, (-2.0, 0.8)),
        _joint_space_case("three_link", "3 links (+0.5 m light link), joint-space cycloidal move in 1 s",
                          links + [third_link()], (0.0, 0.0), (-0.6, 1.2, 0.9), (-0.1, 0.8, 1.5), 0.5, 1.0, 1.0),
        _task_space_case("fast", "paper move in 0.8 s", links, (0.0, 0.0), start, end, 0.5, 0.8, 1.2, guess),
    ]
    return {c.name: c for c in out}


def cases(names=None) -> dict:
    """The validation cases by name, all or those in ``names`` (an iterable or a
    comma-separated string; single letters a, b, c, d also select them in order)."""
    every = _all()
    if names is None:
        return dict(every)
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    letters = dict(zip("abcd", every))
    out = {}
    for n in names:
        key = letters.get(n, n)
        if key not in every:
            raise KeyError(f"unknown case {n!r}: choose from {', '.join(every)} (or a-d)")
        out[key] = every[key]
    return out
