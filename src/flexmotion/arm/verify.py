"""Verification of a feed-forward solution (issue 4, section 6): forward-simulate the full
model with the torques τ(t), open loop and with a joint PD loop around the optimised joint
trajectory, and measure how well the tip follows the desired path x̄(t) of Eq. (2.4): the
tracking error during the motion and the residual vibration after it."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from .model import ArmModel
from .simulation import JointFeedback, SimulationResult, simulate

__all__ = ["TrackingFigures", "Verification", "VerifySettings", "check_verification_grid", "exact_counterpart",
           "pd_gains", "tracking_figures", "verify_feedforward", "verify_solution"]


@dataclass(frozen=True)
class VerifySettings:
    """How torques are checked in the geometrically exact model ([ocp.verify]).

    Parameters
    ----------
    pd_bandwidth_hz : float or None
        Bandwidth of the joint PD loop [Hz] (None: :func:`pd_gains`' 2 Hz).
    pd_damping : float or None
        Damping ratio of the joint PD loop (None: 0.7).
    t_settle : float
        Simulate this long after the horizon [s].
    pd_loop : bool
        Also simulate the torques with the joint PD loop around their joint trajectory.
    """

    pd_bandwidth_hz: float | None = None
    pd_damping: float | None = None
    t_settle: float = 0.5
    pd_loop: bool = False

    @property
    def loops(self) -> tuple[str, ...]:
        """The simulations of each torque history: open loop, and with the PD loop when asked."""
        return ("open_loop", "pd") if self.pd_loop else ("open_loop",)


@dataclass
class TrackingFigures:
    tip_error_max_m: float              # max |r − x̄| over the samples in [t0, tf]
    tip_error_rms_m: float              # time-weighted RMS of |r − x̄| over [t0, tf]
    residual_vibration_m: float         # max |r − x̄(tf)| for t ≥ tf
    tip_velocity_error_max_m_s: float   # max |ṙ − x̄̇| over [t0, tf]
    tip_velocity_error_rms_m_s: float   # time-weighted RMS of |ṙ − x̄̇| over [t0, tf]

    def to_dict(self) -> dict:
        return asdict(self)


def _max_rms(t: np.ndarray, err: np.ndarray) -> tuple[float, float]:
    """Largest sample and trapezoid-weighted RMS over time of a (non-negative) error."""
    if t.size == 1:
        return float(err[0]), float(err[0])
    return float(np.max(err)), float(np.sqrt(np.trapezoid(err**2, t) / (t[-1] - t[0])))


def tracking_figures(t, tip, tip_velocity, desired_pos, desired_vel, t0: float, tf: float) -> TrackingFigures:
    """Tip tracking figures from samples at the times ``t`` (n_t,) [s]: the simulated tip
    position ``tip`` and velocity ``tip_velocity`` (n_t, 2) [m, m/s] against the desired
    ``desired_pos``, ``desired_vel`` (n_t, 2) at the same times. Errors are Euclidean norms;
    the motion window is the samples in [t0, tf] [s]; the residual vibration is measured from
    the desired final point x̄(tf) (linear between samples) over the samples at t ≥ tf."""
    t = np.asarray(t, float)
    tip, tip_velocity, desired_pos, desired_vel = (np.asarray(a, float).reshape(t.size, 2)
                                                   for a in (tip, tip_velocity, desired_pos, desired_vel))
    during = (t >= t0) & (t <= tf)
    after = t >= tf
    if not during.any() or not after.any():
        raise ValueError(f"t: samples from {t[0]:g} to {t[-1]:g} s miss the motion [{t0:g}, {tf:g}] s "
                         "or the time after it")
    pos_max, pos_rms = _max_rms(t[during], np.linalg.norm(tip - desired_pos, axis=1)[during])
    vel_max, vel_rms = _max_rms(t[during], np.linalg.norm(tip_velocity - desired_vel, axis=1)[during])
    final = np.array([np.interp(tf, t, desired_pos[:, j]) for j in range(2)])
    residual = float(np.max(np.linalg.norm(tip[after] - final, axis=1)))
    return TrackingFigures(pos_max, pos_rms, residual, vel_max, vel_rms)


def pd_gains(model: ArmModel, q_r, bandwidth_hz: float = 2.0, damping: float = 0.7) -> tuple[np.ndarray, np.ndarray]:
    """Joint PD gains k_p = J ω², k_d = 2ζJω [N·m/rad, N·m·s/rad], ω = 2π·``bandwidth_hz``,
    ζ = ``damping``, with J the diagonal of M_rr (Eq. (2.1)) at (q_r [rad], q_e = 0) [kg·m²]:
    each joint, the others held and the links rigid, is then J θ̈ + k_d θ̇ + k_p θ = 0, a
    second-order loop at ω with ratio ζ.

    Default 2 Hz, ζ = 0.7. The loop is meant to hold the joints on the optimised trajectory
    against drift (open loop the rigid-body motion is only neutrally stable), not to shape the
    vibration: 2 Hz is well below the arm's first free-joint flexible frequency (13.8 Hz for
    the paper's arm, docs/arm_model.md), which the feed-forward has to handle and where a
    design on the rigid inertia would mean little, and fast enough (time constant
    1/(ζω) ≈ 0.11 s) to correct within a 1 s move. Being above the locked-joint first
    frequency (0.9 Hz), the loop leaves the arm's lowest modes near the locked-joint ones (at
    the example's start pose 1.0 and 2.2 Hz with ratios 0.10 and 0.20). k_d acting on the hub
    inertias alone (the elastic coordinates free) adds fast real poles (there 0.3 and 2.5 kHz):
    the closed loop is stiff and ``simulate(integrator="auto")`` picks BDF.

    Parameters
    ----------
    model : ArmModel
        The reduced model, whose mass matrix M of Eq. (2.1) gives J.
    q_r : array_like, shape (N,)
        Joint angles at which J is taken [rad] (the elastic coordinates zero).
    bandwidth_hz : float
        Loop frequency f = ω/2π [Hz] (default 2).
    damping : float
        Damping ratio ζ of each joint's loop [-] (default 0.7).

    Returns
    -------
    (kp, kd) : tuple of ndarray, each (N,)
        Proportional gains k_p [N m/rad] and derivative gains k_d [N m s/rad].
    """
    N = model.n_joints
    q = np.concatenate([np.asarray(q_r, float), np.zeros(model.n_elastic)])
    J = np.diag(model.mass_matrix(q).full())[:N]
    w = 2 * np.pi * bandwidth_hz
    return J * w**2, 2 * damping * J * w


def verify_feedforward(model, t, tau, q_ref, qd_ref, desired, t0: float, tf: float, *,
                       t_end: float | None = None, dt_out: float | None = None, qe0=None, gains=None,
                       integrator: str = "auto", rtol: float = 1e-8, atol: float = 1e-10,
                       loops=("open_loop", "pd")) -> dict[str, tuple[TrackingFigures, SimulationResult]]:
    """Simulate the feed-forward torques ``tau`` (n_t, N) [N·m] sampled at ``t`` (n_t,) [s]
    open loop ("open_loop") and with the joint PD loop around ``q_ref``, ``qd_ref`` (n_t, N)
    [rad, rad/s] ("pd"), as ``loops`` asks, and measure each with ``tracking_figures``.

    ``model``: the reduced ArmModel (simulate.py) or the geometrically exact ExactArm
    (exact.py). Both start at (q_ref[0], ``qe0``) with the rates (qd_ref[0], 0); ``qe0`` [m]
    defaults to the model's static equilibrium (Eq. (2.6)). ``desired(t)`` returns the desired
    tip position and velocity (n, 2) [m, m/s] (further outputs, such as an acceleration, are
    ignored). ``t_end`` [s] defaults to the later of t[-1] and tf + (tf − t0) (at least one
    move duration of rest), ``dt_out`` [s] to the sample step t[1] − t[0]; ``gains`` (k_p, k_d)
    to ``pd_gains`` at q_ref[0] (a reduced model's); ``rtol``, ``atol`` are the integrator's
    tolerances.

    The simulations integrate the equations of motion (2.1)–(2.2) (reduced or exact model); the
    tip r and its velocity ṙ are those of Eq. (2.3), the desired path x̄(t) that of Eq. (2.4).

    Parameters
    ----------
    model : ArmModel or ExactArm
        The model to simulate (N = ``model.n_joints`` joints).
    t : array_like, shape (n_t,)
        Increasing sample times of the torques and the reference [s].
    tau : array_like, shape (n_t, N)
        Feed-forward joint torques [N m], linear between samples, held after the last.
    q_ref, qd_ref : array_like, shape (n_t, N)
        Reference joint angles [rad] and rates [rad/s]: the PD loop's reference and, at t[0],
        the start state.
    desired : callable
        t (n,) [s] → (x̄, x̄̇, ...), the desired tip position (n, 2) [m] and velocity (n, 2) [m/s].
    t0, tf : float
        Start and end of the motion [s]: the window of the tracking errors; the residual
        vibration is measured from tf.
    t_end : float, optional
        End of the simulations [s]; default max(t[-1], tf + (tf − t0)).
    dt_out : float, optional
        Output step of the simulations [s]; default t[1] − t[0].
    qe0 : array_like, optional
        Initial elastic coordinates [m] (reduced model: modal coordinates, shape (n − N,);
        exact model: shape amplitudes); default the static equilibrium (2.6).
    gains : tuple of array_like, optional
        (k_p [N m/rad], k_d [N m s/rad]), each (N,); default :func:`pd_gains` at q_ref[0],
        required with an exact model.
    integrator : str
        "auto", "bdf" or "adams" (reduced model only; :func:`~flexmotion.arm.simulation.simulate`).
    rtol : float
        Relative tolerance of CVODES [-] (default 1e-8).
    atol : float
        Absolute tolerance of CVODES, in the units of each state [rad, m, rad/s, m/s]
        (default 1e-10).
    loops : tuple of str
        Which runs: "open_loop" and/or "pd" (the joint PD loop around ``q_ref``, ``qd_ref``).

    Returns
    -------
    dict
        ``{loop: (TrackingFigures, SimulationResult)}`` for each name of ``loops``: the tracking
        errors [m, m/s] and the simulation.

    Raises
    ------
    ValueError
        An exact model without ``gains``, or too few samples around the motion for the figures.
    InputError
        The output grid would not fit in memory, or (exact model) bad tolerances or torques.
    SimulationError
        The integrator gave up.
    """
    t = np.asarray(t, float)
    q_ref, qd_ref = np.asarray(q_ref, float), np.asarray(qd_ref, float)
    t_end = max(t[-1], tf + (tf - t0)) if t_end is None else t_end
    dt_out = float(t[1] - t[0]) if dt_out is None else dt_out
    exact = not isinstance(model, ArmModel)
    if gains is None and exact:
        raise ValueError("verify_feedforward: give the PD gains with an exact model")
    kp, kd = pd_gains(model, q_ref[0]) if gains is None else gains
    out = {}
    for name in loops:
        feedback = JointFeedback(t, q_ref, qd_ref, kp, kd) if name == "pd" else None
        if exact:
            res = model.simulate(t, tau, q_ref[0], t_end, dt_out, rtol=rtol, atol=atol, qd0_r=qd_ref[0], a0=qe0,
                                 feedback=feedback)
        else:
            qd0 = np.concatenate([qd_ref[0], np.zeros(model.n_elastic)])
            res = simulate(model, t, tau, q_ref[0], t_end, dt_out, rtol=rtol, atol=atol, qe0=qe0, qd0=qd0,
                           integrator=integrator, feedback=feedback)
        pos, vel = desired(res.t)[:2]
        out[name] = (tracking_figures(res.t, res.tip, res.tip_velocity, pos, vel, t0, tf), res)
    return out


class Verification(dict):
    """The exact-model checks of a solution: ``{case: {loop: (TrackingFigures, SimulationResult)}}``
    with case "optimised" (the solved torques) and "non_optimised" (the rigid-model torques of
    the same path), loop "open_loop" and, when asked, "pd"."""

    @property
    def optimised(self) -> TrackingFigures:
        """The figures of the optimised torques, open loop."""
        return self["optimised"]["open_loop"][0]

    @property
    def tip_error_max_m(self) -> float:
        """Largest exact-model tip error of the optimised torques, open loop, during the move [m]."""
        return self.optimised.tip_error_max_m

    def to_dict(self) -> dict:
        """``{case: {loop: figures as a dict}}``: summary.json's "verification"."""
        return {case: {loop: figs.to_dict() for loop, (figs, _) in runs.items()} for case, runs in self.items()}


def exact_counterpart(model: ArmModel):
    """The geometrically exact model (exact.py) of the arm of ``model``: the same links, hubs,
    tips, joints, gravity and damping ratio; a RefineError when the model has Rayleigh damping
    (which the exact model has not)."""
    from .exact import ExactArm
    from .refine import RefineError
    opt = model.options
    if opt.rayleigh is not None:
        raise RefineError("model.damping.rayleigh: the geometrically exact model (the verification) has no Rayleigh "
                          "damping; give model.damping.modal_ratio, or run arm solve with --no-verify")
    return ExactArm(model.links, gravity=opt.gravity, damping_ratio=opt.damping_ratio)


def check_verification_grid(settings: VerifySettings, model: ArmModel, t: np.ndarray) -> None:
    """InputError naming ocp.verify.t_settle when the verification's simulations, on the output
    grid ``t`` [s] continued ``settings.t_settle`` past the horizon, would not fit in memory."""
    from ..io.limits import check_grid
    from .simulation import values_per_sample
    dt, t_settle = t[1] - t[0], settings.t_settle
    check_grid("ocp.verify.t_settle", (t[-1] + t_settle) / dt,
               f"{t_settle:g} s after the {t[-1]:g} s horizon at {dt:.3g} s", values_per_sample(model))


def verify_solution(settings: VerifySettings, model: ArmModel, path, exact, H: dict, rigid: dict | None,
                    loops=("open_loop", "pd")) -> Verification:
    """Forward simulations in the exact model ``exact`` of the optimised torques (histories
    ``H`` of ``ArmOCP.evaluate``) and, unless ``rigid`` is None, the rigid-model torques, each
    open loop and with a joint PD loop around its own joint trajectory (``loops``), from the
    static equilibrium (2.6) at their first joint angles, measured against the desired ``path``
    of the move to ``settings.t_settle`` [s] after the horizon."""
    N = model.n_joints
    desired = lambda tt: tuple(v[:, :2] for v in path(tt)[:2])         # noqa: E731  (the tip, not the tool angle)
    t_end = H["t"][-1] + settings.t_settle
    kw = {k: v for k, v in (("bandwidth_hz", settings.pd_bandwidth_hz), ("damping", settings.pd_damping))
          if v is not None}
    gains = pd_gains(model, H["q"][0, :N], **kw)
    common = dict(t_end=t_end, dt_out=float(H["t"][1] - H["t"][0]), gains=gains, loops=loops)
    # the open-loop run of the optimised torques is the refinement's (solve.solve_verified)
    opt_loops = loops if rigid is None else tuple(x for x in loops if x != "open_loop")
    out = Verification(optimised=verify_feedforward(exact, H["t"], H["tau"], H["q"][:, :N], H["qd"][:, :N], desired,
                                                    path.t0, path.tf, **{**common, "loops": opt_loops}))
    if rigid is not None:
        out["non_optimised"] = verify_feedforward(exact, rigid["t"], rigid["tau"], rigid["q"], rigid["qd"], desired,
                                                  path.t0, path.tf, **common)
    return out
