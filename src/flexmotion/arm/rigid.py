"""The rigid-model ("non-optimised") inverse dynamics of a move: the joint motion of the rigid
arm whose tip follows the path exactly (Eq. (3.1)) and the torques that drive the flexible
arm's equations of motion (2.1) along it with the links undeformed (Sec. 4.4)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .trajectory import rigid_motion, rigid_torques

__all__ = ["RigidTorques", "rigid_torque_history"]


@dataclass
class RigidTorques:
    """Rigid-model torques along a move, on its output grid.

    Attributes
    ----------
    t : ndarray (n_t,)
        Times [s].
    q, qd, qdd : ndarray (n_t, N)
        Joint angles [rad], rates [rad/s] and accelerations [rad/s²] of Eq. (3.1).
    tau : ndarray (n_t, N)
        Joint torques [N·m] (trajectory.rigid_torques).
    """

    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau: np.ndarray

    @property
    def n_joints(self) -> int:
        return self.tau.shape[1]

    def columns(self) -> tuple[list[str], np.ndarray]:
        """Header and data of the rigid-torques CSV: t_s, tau1_Nm..tauN_Nm (what
        ``arm simulate --torques`` reads)."""
        return (["t_s"] + [f"tau{i + 1}_Nm" for i in range(self.n_joints)], np.column_stack([self.t, self.tau]))

    def to_frame(self):
        """The joint motion and torques as a pandas DataFrame: t_s, q<i>_rad, dq<i>_rad_s,
        ddq<i>_rad_s2, tau<i>_Nm."""
        import pandas as pd
        N = self.n_joints
        head = (["t_s"] + [f"q{i + 1}_rad" for i in range(N)] + [f"dq{i + 1}_rad_s" for i in range(N)]
                + [f"ddq{i + 1}_rad_s2" for i in range(N)] + [f"tau{i + 1}_Nm" for i in range(N)])
        return pd.DataFrame(np.column_stack([self.t, self.q, self.qd, self.qdd, self.tau]), columns=head)

    def summary(self) -> dict:
        """Samples, the time span [s] and the largest |τ| of each joint [N·m]."""
        return {"samples": int(self.t.size), "t_end_s": float(self.t[-1]),
                "max_torque_Nm": np.abs(self.tau).max(axis=0).tolist()}

    def plot(self):
        """The torques against time (a matplotlib Figure)."""
        from matplotlib.figure import Figure
        fig = Figure(figsize=(8, 4.5), layout="constrained")
        ax = fig.add_subplot()
        for i in range(self.n_joints):
            ax.plot(self.t, self.tau[:, i], label=f"joint {i + 1}")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("rigid-model torque [N·m]")
        ax.legend(loc="best", fontsize=8)
        ax.grid(True, alpha=0.3)
        return fig

    def save(self, path, run=None) -> list:
        """Write the CSV ``arm rigid-torques --out`` writes, at the file ``path``, all or nothing
        (io.writers.OutputFile); ``run`` (an io.provenance.RunRecord) is marked written. Returns
        [path]."""
        from pathlib import Path

        from ..io.writers import OutputFile, write_csv
        head, data = self.columns()
        with OutputFile(path, run=run) as tmp:
            write_csv(tmp, head, data)
        return [Path(path)]


def rigid_torque_history(model, path, t, ik_guess, redundancy=None) -> RigidTorques:
    """The rigid joint motion of Eq. (3.1) along ``path`` at the times ``t`` [s] (IK branch of
    ``ik_guess`` [rad], resolved by ``redundancy`` for a redundant arm) and its rigid-model
    torques (trajectory.rigid_torques; Kim & Lee Sec. 4.4, Eqs. (4.1)–(4.4) for a line).

    The torques are those of Eq. (2.1) with the links undeformed (q_e ≡ 0): the
    "non-optimised" feed-forward the paper compares the optimal-control torques with.

    Parameters
    ----------
    model : ArmModel
        The arm (N = ``model.n_joints`` joints).
    path : callable
        t (n_t,) [s] → (x̄, x̄̇, x̄̈), each (n_t, 2) [m, m/s, m/s²], or (n_t, 3) with the tool
        angle [rad, rad/s, rad/s²] (:func:`~flexmotion.arm.trajectory.rigid_motion`).
    t : array_like, shape (n_t,)
        Increasing output times [s].
    ik_guess : array_like, shape (N,)
        Joint angles near the start pose [rad]: selects the IK branch (the elbow).
    redundancy : MinimumNorm, optional
        The resolution of a redundant arm; None when the task determines the joints.

    Returns
    -------
    RigidTorques
        ``t`` (n_t,) [s]; q, qd, qdd (n_t, N) [rad, rad/s, rad/s²]; tau (n_t, N) [N m].

    Raises
    ------
    ReachError
        The path leaves the reach or passes a singularity.
    ValueError
        A redundant arm (fewer task coordinates than joints) without ``redundancy``.
    InputError
        The rigid-model torques are not finite (a move too fast for double precision).
    """
    t = np.asarray(t, float)
    q, qd, qdd = rigid_motion(model, path, t, ik_guess, redundancy)
    return RigidTorques(t, q, qd, qdd, rigid_torques(model, q, qd, qdd))
