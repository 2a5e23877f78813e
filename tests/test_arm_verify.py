"""Verification of feed-forward torques (simulate with a joint PD loop, tracking figures)
against independent references: analytic signals, exact interpolation of cubics, the closed
form of a second-order loop, finite differences, and the rigid-arm limit."""

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from flexmotion.arm.model import ArmModel
from flexmotion.arm.simulation import JointFeedback, hermite_function, simulate
from flexmotion.arm.trajectory import rigid_ik, rigid_joint_trajectory, rigid_torques, straight_line
from flexmotion.arm.verify import pd_gains, tracking_figures, verify_feedforward
from flexmotion.io.arm_config import load_arm_config

CFG = load_arm_config(Path(__file__).parents[1] / "examples" / "arm_paper.toml")
MOVE = CFG.move
TF = MOVE.t0 + MOVE.duration


def stiff_specs(specs):
    """E × 10⁶: the rigid limit. The links' modes are then at tens of kHz; a heavy modal
    damping (set with the model) keeps CVODES from resolving their undamped ringing."""
    return [dataclasses.replace(s, modulus=s.modulus * 1e6) for s in specs]


STIFF = dataclasses.replace(CFG.options(), damping_ratio=0.9)


def desired(t):
    return straight_line(t, MOVE.start, MOVE.end, MOVE.t0, MOVE.duration)


def test_tracking_figures_of_analytic_signals():
    """Errors A sin(2πf(t − t0)) along a unit vector over two whole periods, then a ringing
    of amplitude C about the end point: max A, RMS A/√2 (the trapezoid rule is exact for
    a trigonometric polynomial over whole periods), velocity max Aω, RMS Aω/√2."""
    t0, tf, f, A, C = 0.5, 1.5, 2.0, 3e-3, 5e-4
    t = np.arange(0, 2001) / 800.0                     # quarter periods fall on samples
    u = np.array([0.6, 0.8])
    s = np.clip((t - t0) / (tf - t0), 0, 1)
    pos = np.column_stack([np.full_like(t, 0.9), 0.3 + 0.5 * s])
    vel = np.column_stack([np.zeros_like(t), np.where((t > t0) & (t < tf), 0.5, 0.0)])
    w = 2 * np.pi * f
    during, after = (t >= t0) & (t <= tf), t > tf
    tip = pos + np.outer(np.where(during, A * np.sin(w * (t - t0)), 0), u)
    tip[after, 0] += C * np.sin(2 * np.pi * 5 * (t[after] - tf))
    tip_v = vel + np.outer(np.where(during, A * w * np.cos(w * (t - t0)), 0), u)
    fig = tracking_figures(t, tip, tip_v, pos, vel, t0, tf)
    assert fig.tip_error_max_m == pytest.approx(A, rel=1e-12)
    assert fig.tip_error_rms_m == pytest.approx(A / math.sqrt(2), rel=1e-12)
    assert fig.residual_vibration_m == pytest.approx(C, rel=1e-12)
    assert fig.tip_velocity_error_max_m_s == pytest.approx(A * w, rel=1e-12)
    assert fig.tip_velocity_error_rms_m_s == pytest.approx(A * w / math.sqrt(2), rel=1e-12)
    assert set(fig.to_dict()) == {"tip_error_max_m", "tip_error_rms_m", "residual_vibration_m",
                                  "tip_velocity_error_max_m_s", "tip_velocity_error_rms_m_s"}


def test_hermite_reference_reproduces_a_cubic_and_holds_outside():
    t_s = np.array([0.0, 0.3, 0.35, 1.0, 1.7])          # uneven steps
    c = np.array([[1.0, 2.0, -3.0, 0.5], [0.0, 0.0, 0.0, -1.0]])

    def y(t):
        return np.polynomial.polynomial.polyval(t, c.T).T

    def yd(t):
        return np.polynomial.polynomial.polyval(t, np.polynomial.polynomial.polyder(c.T)).T

    H = hermite_function(t_s, y(t_s), yd(t_s))
    for t in np.linspace(0, 1.7, 23):
        v, d = (a.full().ravel() for a in H(t))
        assert v == pytest.approx(y(t), abs=1e-13) and d == pytest.approx(yd(t), abs=1e-12)
    for t, end in ((-0.5, 0.0), (2.5, 1.7)):
        v, d = (a.full().ravel() for a in H(t))
        assert v == pytest.approx(y(end), abs=1e-13) and d == pytest.approx(yd(end), abs=1e-12)


def one_stiff_link():
    spec = stiff_specs(CFG.link_specs())[0]
    # rigid link about its joint: ρA l³/3 + m_tip l² + hub and tip rotary inertia
    J = spec.mass_per_length * spec.length**3 / 3 + spec.tip_mass * spec.length**2 + spec.hub_inertia + spec.tip_inertia
    return ArmModel([spec], STIFF), J


def test_pd_step_response_of_a_rigid_link_is_the_second_order_closed_form():
    """One near-rigid link, no torque but the PD loop to a reference δ away: J θ̈ + k_d θ̇ +
    k_p θ = k_p θ_ref, so θ_ref − θ = δ e^{−ζωt}(cos ω_d t + ζ/√(1−ζ²) sin ω_d t)."""
    arm, J = one_stiff_link()
    f, zeta, q0, delta = 2.0, 0.4, 0.3, 0.1
    kp, kd = pd_gains(arm, [q0], bandwidth_hz=f, damping=zeta)
    w = 2 * np.pi * f
    assert kp == pytest.approx([J * w**2], rel=1e-10) and kd == pytest.approx([2 * zeta * J * w], rel=1e-10)
    fb = JointFeedback([0.0], [[q0 + delta]], [[0.0]], kp, kd)
    res = simulate(arm, [0.0], [[0.0]], [q0], 1.5, 0.01, feedback=fb)
    wd = w * math.sqrt(1 - zeta**2)
    t = res.t
    err = delta * np.exp(-zeta * w * t) * (np.cos(wd * t) + zeta / math.sqrt(1 - zeta**2) * np.sin(wd * t))
    assert np.max(np.abs((q0 + delta - res.q[:, 0]) - err)) < 2e-6 * delta   # compliance 1e-6 of the real arm


def test_feedforward_and_pd_together_follow_a_cubic_reference_exactly():
    """Reference θ(t) a cubic (the Hermite reference is exact) and τ_ff = J θ̈ linear in t (the
    linear torque interpolation is exact): starting on it, the rigid link stays on it, so
    both parts of the torque enter with the right sign and units."""
    arm, J = one_stiff_link()
    t = np.linspace(0.0, 1.0, 11)
    theta = 0.2 + 0.5 * t**2 - 0.3 * t**3
    theta_d = t - 0.9 * t**2
    kp, kd = pd_gains(arm, [0.2])
    fb = JointFeedback(t, theta[:, None], theta_d[:, None], kp, kd)
    res = simulate(arm, t, (J * (1.0 - 1.8 * t))[:, None], [0.2], 1.0, 0.01, feedback=fb)
    exact = 0.2 + 0.5 * res.t**2 - 0.3 * res.t**3
    assert np.max(np.abs(res.q[:, 0] - exact)) < 1e-7


def test_tip_velocity_is_the_derivative_of_the_tip_position():
    """SimResult.tip_velocity against a central difference of the tip function along q̇."""
    arm = ArmModel(CFG.link_specs(), CFG.options())
    res = simulate(arm, [0.0], [[0.0, 0.0]], [-0.5, 1.8], 0.3, 0.05,
                   qe0=[0.004, -0.0005, 0.003], qd0=[1.5, -2.0, 0.1, 0.02, -0.05])
    h = 1e-6
    for q, qd, v in zip(res.q, res.qd, res.tip_velocity):
        fd = (arm.tip(q + h * qd).full().ravel() - arm.tip(q - h * qd).full().ravel()) / (2 * h)
        assert v == pytest.approx(fd, rel=1e-7, abs=1e-9)


def test_zero_torque_leaves_the_arm_at_the_start():
    """τ = 0 from rest: the tip stays at the start, so the errors are those of the cycloidal
    path itself, L = 0.5 m, T = 1 s: max L, RMS L √(1/3 + 5/(8π²)); velocity max 2L/T, RMS
    (L/T) √(3/2); residual L."""
    arm = ArmModel(CFG.link_specs(), CFG.options())
    t = np.arange(0.0, TF + MOVE.t_after + 1e-9, 0.001)
    q_ref = np.tile(rigid_ik(arm, MOVE.start, MOVE.elbow_guess), (t.size, 1))
    qd_ref = np.zeros_like(q_ref)
    fig = verify_feedforward(arm, t, np.zeros((t.size, 2)), q_ref, qd_ref, desired, MOVE.t0, TF)["open_loop"][0]
    L, T = 0.5, MOVE.duration
    assert fig.tip_error_max_m == pytest.approx(L, rel=1e-9)
    assert fig.tip_error_rms_m == pytest.approx(L * math.sqrt(1 / 3 + 5 / (8 * math.pi**2)), rel=1e-6)
    assert fig.tip_velocity_error_max_m_s == pytest.approx(2 * L / T, rel=1e-9)
    assert fig.tip_velocity_error_rms_m_s == pytest.approx(L / T * math.sqrt(1.5), rel=1e-6)
    assert fig.residual_vibration_m == pytest.approx(L, rel=1e-9)


def rigid_feedforward_errors(arm, dt):
    """Tip position and velocity errors [m, m/s] on a common 2 ms output grid, open loop and
    with the PD loop, under the rigid torques sampled every ``dt`` [s], integrated with the
    tolerances TIGHT."""
    t = np.arange(0.0, TF + MOVE.t_after + 0.5 * dt, dt)
    x, xd, xdd = desired(t)
    q, qd, qdd = rigid_joint_trajectory(arm, t, x, xd, xdd, MOVE.elbow_guess)
    out = verify_feedforward(arm, t, rigid_torques(arm, q, qd, qdd), q, qd, desired, MOVE.t0, TF,
                             t_end=TF + MOVE.t_after, dt_out=0.002, **TIGHT)
    errors = {}
    for name, (fig, res) in out.items():
        pos, vel = desired(res.t)[:2]
        errors[name] = (fig, res.tip - pos, res.tip_velocity - vel)
    return errors


# The open-loop rigid-body motion is only neutrally stable, so the integrator's error-controlled
# local errors add up: at the default rtol 1e-8 each run drifts by a few µm, and by a different
# amount under each BLAS kernel (the step sequence follows round-off): measured 6.2-6.7 µm here
# under the Haswell, SkylakeX and Prescott kernels and 9.1 µm on an EPYC, against 6.21 µm
# converged. At rtol 1e-10 the runs of every kernel agree with rtol 1e-11 to < 10 nm, three
# orders below the interpolation error under test.
TIGHT = {"rtol": 1e-10, "atol": 1e-12}


def test_rigid_torques_drive_a_near_rigid_arm_along_the_path():
    """E × 10⁶: the rigid inverse dynamics (Eq. (3.1), (2.1)) is the exact feed-forward, so the
    only error left open loop is that of the linear interpolation between torque samples,
    O(h²) in the sample step h (the links' compliance, 10⁻⁶ of the real arm's, moves the tip by
    nanometres). So the error function itself must scale as h²: the tip error at h = 2 ms is
    four times that at 1 ms at every instant, during the move and after it (the residual
    vibration), and its h → 0 limit (4 e_1ms − e_2ms)/3, Richardson's extrapolation, vanishes.
    Budget of |e_2ms − 4 e_1ms|: the O(h⁴) remainder of the interpolation ((2π h/T)² ~ 10⁻⁴ of
    the error, T = 1 s) plus five times the integrator's < 10 nm: bound 5 % of max |e_2ms|
    (≈ 0.3 µm; measured 0.2 %). With the PD loop around the rigid joint trajectory the tip is
    held closer than open loop (measured 11x in position, 4.5x in velocity; bound 2x)."""
    arm = ArmModel(stiff_specs(CFG.link_specs()), STIFF)
    coarse, fine = rigid_feedforward_errors(arm, 0.002), rigid_feedforward_errors(arm, 0.001)

    def peak(e):
        return float(np.max(np.linalg.norm(e, axis=1)))

    for k in (1, 2):                                      # position, velocity
        e2, e1 = coarse["open_loop"][k], fine["open_loop"][k]
        assert peak(e2 - 4 * e1) < 0.05 * peak(e2), (k, peak(e2 - 4 * e1), peak(e2))
    open_fig, pd_fig = coarse["open_loop"][0], coarse["pd"][0]
    assert open_fig.tip_error_max_m > 0 and open_fig.residual_vibration_m > 0
    assert pd_fig.tip_error_max_m < 0.5 * open_fig.tip_error_max_m, (pd_fig, open_fig)
    assert pd_fig.residual_vibration_m < 0.5 * open_fig.residual_vibration_m, (pd_fig, open_fig)
    assert pd_fig.tip_velocity_error_max_m_s < 0.5 * open_fig.tip_velocity_error_max_m_s, (pd_fig, open_fig)
