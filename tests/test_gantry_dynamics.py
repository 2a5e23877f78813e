"""The gantry simulated in time against the closed forms of Park et al. (2003) and limit cases
(issue 5, Sec. 3).

Quasi-static references: under a constant acceleration a, once the transients have died out,
the beam is in equilibrium in the accelerating frame. The head error, the joint moments, the
joint forces and the driving-force difference are then those of Eqs. (5), (11)–(16), (13)–(14)
and (24) with the simulated joint errors e₁, e₂.

Tolerances. The head error agrees to ~1e-8 and, with a ball screw, the joint loads too: the
simulation carries the absolute travel in one coordinate that no stiffness touches, so the
round-off scales with the small relative motions, and the exponential is exact. With a direct
drive the held actuator force steps every sample by the feed-forward's increment (the viscous
compensation grows with the velocity: c_v·a·dt ≈ 0.2 N of ~10³ N) and, with no screw to smooth
it, the carriage and the joint loads ripple at ~1e-5: hence 1e-4 for the loads (REL_LOADS) and
1e-6 for the head error (REL). Constant errors are held to ~1e-10 m by the sampled loop
(SAMPLING). The transients (slowest closed-loop pole, the integrator's, 94 rad/s; the beam's
damping set to 30 %) have decayed to below 1e-7 of their start by the sample times compared.
"""

import dataclasses
import math

import numpy as np
import pytest
from gantry_dynamics_support import BALL_SCREW, DIRECT, constant_acceleration_move, example_gantry, make_setup

from flexmotion.beam import Section
from flexmotion.gantry import closed_form as cf
from flexmotion.gantry import fe
from flexmotion.gantry.carriage import driving_force_case_i, driving_force_difference
from flexmotion.gantry.dynamics import (
    Drive,
    DynamicsError,
    DynamicsOptions,
    FrictionStepError,
    Mismatch,
    Move,
    Preparation,
    closed_loops,
    loop_modes,
    simulate,
)
from flexmotion.gantry.fe import GantryBeam
from flexmotion.gantry.profiles import make_profile
from flexmotion.gantry.servo import ServoDesign, gains_from_bandwidth, rigid_axis_poles
from flexmotion.gantry.system import Gantry

A, T, XI = 40.0, 0.2, 0.3
QS = DynamicsOptions(damping_ratio=0.3)     # heavy structural damping: transients die quickly
REL = 1e-6          # head error against Eq. (5)
REL_LOADS = 1e-4    # joint loads and driving forces (the direct drive's sample-rate ripple)
ROUND_OFF = 1e-9    # m: constant errors as the sampled loop holds them (module docstring)


@pytest.fixture(scope="module")
def gantry():
    return example_gantry()


def at(res, t):
    return int(round(t / res.setup.servo.dt))


@pytest.mark.parametrize("drive", [BALL_SCREW, DIRECT], ids=["ball-screw", "direct"])
@pytest.mark.parametrize("beta", [0.0, 0.95, math.inf], ids=["beta0", "beta0.95", "clamped"])
def test_constant_acceleration_reproduces_eqs_5_11_to_16(gantry, drive, beta):
    """Axis 2's scale reads 40 µm long, so it runs 40 µm behind: Eq. (5) with both terms,
    Eqs. (11)–(12) plus the mismatch moment of Eq. (16), and the joint forces of Eqs. (13)–(14)
    plus the shear pair the mismatch moments need (the beam's moment balance: the joints apply
    −M_δ and −M_δ, so R₁ = −2M_δ/l and R₂ = +2M_δ/l on top of Eqs. (13)–(14); the paper leaves
    this pair out)."""
    delta = 40e-6
    setup = make_setup(gantry, drive, move=constant_acceleration_move(A, T, XI), options=QS,
                       mismatch=Mismatch(encoder_offset=(0.0, delta)))
    res = simulate(setup, beta)
    h = res.histories
    w_a, P_a = gantry.inertia_loads(A)
    l, EI = gantry.length, gantry.EI
    for t in (0.15, 0.17, 0.19):
        k = at(res, t)
        e1, e2 = h["e1_m"][k], h["e2_m"][k]
        assert e2 == pytest.approx(-delta, abs=ROUND_OFF) and abs(e1) < ROUND_OFF
        assert h["head_error_m"][k] == pytest.approx(cf.head_error(XI, beta, e1, e2, w_a, P_a, l, EI), rel=REL)
        M1, M2 = cf.inertial_joint_moments(XI, beta, w_a, P_a, l)
        Md = float(cf.mismatch_moment(beta, e2 - e1, EI, l))
        assert h["joint_moment1_Nm"][k] == pytest.approx(M1 - Md, rel=REL_LOADS, abs=1e-3)
        assert h["joint_moment2_Nm"][k] == pytest.approx(M2 + Md, rel=REL_LOADS, abs=1e-3)
        R1, R2 = cf.inertial_reactions(XI, beta, w_a, P_a, l)
        assert h["joint_force1_N"][k] == pytest.approx(R1 - 2 * Md / l, rel=REL_LOADS)
        assert h["joint_force2_N"][k] == pytest.approx(R2 + 2 * Md / l, rel=REL_LOADS)


@pytest.mark.parametrize("beta", [0.3, 0.95, 5.0])
def test_constant_acceleration_driving_forces_are_eqs_21_and_24(gantry, beta):
    """Identical axes: F_By of each carriage from the simulated loads is Eq. (21) with the loads
    of Eqs. (7)–(14) (plus the carriage's own inertia m_c a in R_a), and their difference is
    Eq. (24), in which the carriage inertia cancels."""
    setup = make_setup(gantry, BALL_SCREW, move=constant_acceleration_move(A, T, XI), options=QS)
    res = simulate(setup, beta)
    h = res.histories
    car = gantry.carriage
    l1, l2 = gantry.axis_loads(XI, beta, A, 0.0)
    m_c = BALL_SCREW.carriage_mass
    P_g = gantry.weights()[1]
    for t in (0.16, 0.19):
        k = at(res, t)
        for F, loads in ((h["F_By1_N"][k], l1), (h["F_By2_N"][k], l2)):
            ref = driving_force_case_i(dataclasses.replace(loads, R_a=loads.R_a + m_c * A), car)
            assert F == pytest.approx(ref, rel=REL_LOADS)
        dF = float(driving_force_difference(XI, beta, A / gantry.gravity, car, gantry.length, P_g))
        assert h["F_By_difference_N"][k] == pytest.approx(dF, rel=REL_LOADS)


def test_encoder_offset_gives_a_steady_mismatch_and_the_eq16_moment(gantry):
    """At rest, before and after a move, axis 2 sits δ behind its scale's reading: the
    synchronous error is −δ, the joints carry ∓M_δ of Eq. (16) with δ_y = −δ, their forces are the
    shear pair ∓2M_δ/l, and the head error is Eq. (5) without inertia."""
    delta, beta = 25e-6, 0.95
    move = Move(make_profile("s_curve", 0.2, 2.0, 40.0, 8000.0, start_time=0.01), head_xi=XI, t_after=0.4)
    setup = make_setup(gantry, BALL_SCREW, move=move, mismatch=Mismatch(encoder_offset=(0.0, delta)))
    res = simulate(setup, beta)
    h = res.histories
    Md = float(cf.mismatch_moment(beta, -delta, gantry.EI, gantry.length))
    per_m = abs(Md) / delta              # N*m per m of mismatch: round-off in moments
    for k in (0, at(res, 0.009), -1):
        assert h["sync_error_m"][k] == pytest.approx(-delta, abs=ROUND_OFF)
        assert h["joint_moment1_Nm"][k] == pytest.approx(-Md, abs=per_m * ROUND_OFF)
        assert h["joint_moment2_Nm"][k] == pytest.approx(Md, abs=per_m * ROUND_OFF)
        assert h["joint_force1_N"][k] == pytest.approx(-2 * Md / gantry.length,
                                                       abs=2 * per_m * ROUND_OFF / gantry.length)
        assert h["head_error_m"][k] == pytest.approx(cf.head_error(XI, beta, 0.0, -delta, 0, 0, gantry.length,
                                                                   gantry.EI),
                                                     abs=ROUND_OFF)
    # before the move nothing moves: the integrators hold the equilibrium exactly
    early = slice(0, at(res, 0.009))
    assert np.max(np.abs(h["e1_m"][early])) < 1e-12


def test_command_delay_gives_v_tau_at_cruise(gantry):
    """A command delay τ on axis 2 leaves it v τ behind during the cruise (the loop, of type 3
    with the viscous friction fed forward, tracks a ramp without error), with the moments of
    Eq. (16) for δ_y = −v τ."""
    tau, v, beta = 2e-4, 1.0, 0.95
    move = Move(make_profile("trapezoidal", 0.5, v, 40.0), head_xi=XI, t_after=0.02)
    setup = make_setup(gantry, DIRECT, move=move, mismatch=Mismatch(command_delay=(0.0, tau)), options=QS)
    res = simulate(setup, beta)
    h = res.histories
    Md = float(cf.mismatch_moment(beta, -v * tau, gantry.EI, gantry.length))
    for t in (0.35, 0.45):
        k = at(res, t)
        assert h["sync_error_m"][k] == pytest.approx(-v * tau, abs=ROUND_OFF)
        assert h["e2_m"][k] == pytest.approx(-v * tau, abs=ROUND_OFF)
        assert h["joint_moment2_Nm"][k] == pytest.approx(Md, abs=abs(Md) / (v * tau) * ROUND_OFF)


def test_master_slave_ignores_the_slaves_command(gantry):
    """Master–slave: axis 2 follows axis 1's measured position, so a delay of axis 2's command
    (which then only shifts its feed-forward) leaves no mismatch in the cruise, where independent
    axes are v τ apart."""
    tau, v = 2e-4, 1.0
    move = Move(make_profile("trapezoidal", 0.5, v, 40.0), head_xi=XI, t_after=0.02)
    ms = simulate(make_setup(gantry, DIRECT, move=move, mismatch=Mismatch(command_delay=(0.0, tau)), options=QS,
                             scheme="master_slave"), 0.95)
    k = at(ms, 0.4)
    assert abs(ms.histories["sync_error_m"][k]) < ROUND_OFF


def test_motor_feedback_leaves_the_screw_compression(gantry):
    """With the motor encoder as the only feedback the motor tracks the command and the carriage
    lags it by the screw's compression: at constant acceleration e_i = −F_i/k_s with F_i the force
    the screw passes, m_c a + c_v v + the joint force: Eqs. (13)–(14) and the shear pair ∓2M_δ/l of
    the mismatch the unequal lags make (R₁ ≠ R₂ with the head off centre)."""
    drive = dataclasses.replace(BALL_SCREW, feedback="motor")
    res = simulate(make_setup(gantry, drive, move=constant_acceleration_move(A, T, XI), options=QS), 0.95)
    h = res.histories
    w_a, P_a = gantry.inertia_loads(A)
    R = cf.inertial_reactions(XI, 0.95, w_a, P_a, gantry.length)
    for t in (0.15, 0.19):
        k = at(res, t)
        v = A * res.t[k]
        Md = float(cf.mismatch_moment(0.95, h["e2_m"][k] - h["e1_m"][k], gantry.EI, gantry.length))
        shear = (-2 * Md / gantry.length, 2 * Md / gantry.length)
        for i in range(2):
            F = drive.carriage_mass * A + R[i] + shear[i] + drive.viscous_friction * v
            assert h[f"e{i + 1}_m"][k] == pytest.approx(-F / drive.stiffness, rel=REL_LOADS)


def test_identical_axes_with_the_head_at_midspan_keep_in_sync(gantry):
    setup = make_setup(gantry, BALL_SCREW, move=Move(make_profile("s_curve", 0.49, 2.0, 40.0, 8000.0), head_xi=0.5))
    res = simulate(setup, 0.95)
    h = res.histories
    assert np.max(np.abs(h["sync_error_m"])) < ROUND_OFF
    scale = np.max(np.abs(h["joint_moment1_Nm"]))
    assert np.max(np.abs(h["joint_moment1_Nm"] - h["joint_moment2_Nm"])) < 1e-6 * scale
    assert np.max(np.abs(h["head_rotation_rad"])) < ROUND_OFF / gantry.length
    # off centre, the same axes do lose sync during the move (the head loads them unequally)
    off = simulate(make_setup(gantry, BALL_SCREW), 0.95)
    assert off.peak("sync_error_m") > 1e-7


def test_clamped_joints_are_the_limit_of_stiff_ones(gantry):
    """β → ∞ approaches the clamped joints (β = inf, the end rotations removed) at the rate 1/β:
    the joint's compliance against the beam's. The fitted rate of the largest differences of the
    head error and the joint moment over β = 1e3 ... 1e5 is −1 to 2 %."""
    setup = make_setup(gantry, BALL_SCREW)
    prep = Preparation(setup)
    clamped = simulate(setup, math.inf, prep)
    betas = np.array([1e3, 1e4, 1e5])
    for key in ("head_error_m", "joint_moment1_Nm", "drive_force_difference_N"):
        ref = clamped.histories[key]
        d = [np.max(np.abs(simulate(setup, b, prep).histories[key] - ref)) / np.max(np.abs(ref)) for b in betas]
        rate = np.polyfit(np.log(betas), np.log(d), 1)[0]
        assert abs(rate + 1) < 0.02, (key, rate)
        assert d[-1] < 1e-5, key


def test_rigid_joint_is_the_limit_of_a_stiff_translational_joint(gantry):
    """A translational joint spring k_t between beam end and carriage (two more DOFs) approaches
    the rigid joint at the rate 1/k_t (its compliance against the rest), fitted over 1e10 ... 1e12
    N/m to 2 %."""
    rigid = simulate(make_setup(gantry, BALL_SCREW), 0.95)
    ks = np.array([1e10, 1e11, 1e12])
    runs = [simulate(make_setup(gantry, BALL_SCREW, options=DynamicsOptions(joint_translational_stiffness=k)), 0.95)
            for k in ks]
    assert runs[0].n_states == rigid.n_states + 4
    for key in ("head_error_m", "joint_moment1_Nm", "joint_force1_N"):
        ref = rigid.histories[key]
        d = [np.max(np.abs(r.histories[key] - ref)) / np.max(np.abs(ref)) for r in runs]
        assert abs(np.polyfit(np.log(ks), np.log(d), 1)[0] + 1) < 0.02, key


def test_direct_drive_is_the_limit_of_a_stiff_light_screw(gantry):
    """A ball screw 10⁴× stiffer than the example's with a rotor 300× lighter moves as a linear
    motor on a carriage carrying the rotor's reflected mass: the head error and the synchronous
    error to 1e-6 of their peaks (measured 3e-8, 2e-7), the joint moment, which has the most
    high-frequency content, to 1e-4 (measured 2.5e-5; the screw mode is at 1.6e5 Hz)."""
    J = 1e-6
    m_r = J * (2 * math.pi / 0.02) ** 2
    screw = Drive(carriage_mass=15.0, kind="ball_screw", lead=0.02, rotor_inertia=J, stiffness=1e12, damping=0.0,
                  viscous_friction=50.0, feedback="scale")
    direct = dataclasses.replace(DIRECT, carriage_mass=15.0 + m_r)
    a = simulate(make_setup(gantry, screw, bandwidth_hz=100.0), 0.95)
    b = simulate(make_setup(gantry, direct, bandwidth_hz=100.0), 0.95)
    for key, tol in (("head_error_m", 1e-6), ("sync_error_m", 1e-6), ("joint_moment1_Nm", 1e-4)):
        scale = np.max(np.abs(b.histories[key]))
        assert np.max(np.abs(a.histories[key] - b.histories[key])) < tol * scale, key


@pytest.mark.parametrize("beta", [0.3, 3.0])
def test_residual_vibration_spectrum_is_at_the_fe_modes(gantry, beta):
    """With carriages of 10⁶ kg the joints are held in y at the beam's frequencies, so the beam
    rings after a kick at the frequencies of the pinned beam with its joint springs and the head
    (fe.frequencies, a separate FE model with a node at the head). A command delay on axis 2 makes
    the kick uneven, so the second mode rings too; the head, heavy, sits near its node, so that
    mode shows in the head's rotation (the rotational error) rather than its displacement.
    Tolerance 2e-4: the spectral estimate (1 s window, the modes' decay times 0.3 s and 0.1 s)
    is good to ~1e-4, the carriage mass shifts the modes by ~ m_beam/m_c ~ 4e-5, the damping
    (0.05 % of the first mode, stiffness proportional) by < 1e-5."""
    from flexmotion.gantry.response import spectrum_peaks
    heavy = Drive(carriage_mass=1e6, kind="direct")
    move = Move(make_profile("trapezoidal", 2e-3, 1.0, 40.0), head_xi=XI, t_after=1.0)
    setup = make_setup(gantry, heavy, bandwidth_hz=5.0, move=move, mismatch=Mismatch(command_delay=(0.0, 3e-3)),
                       options=DynamicsOptions(n_elements=24, damping_ratio=0.0005))
    res = simulate(setup, beta)
    after = res.t >= setup.t_command_end
    ref = fe.frequencies(gantry.beam, beta, gantry.head_mass, XI, 2)
    f1 = spectrum_peaks(res.head_error[after], setup.servo.dt, 1, f_min=50.0)[0][0]
    rot = res.histories["head_rotation_rad"][after]
    f2 = spectrum_peaks(rot, setup.servo.dt, 1, f_min=0.5 * (ref[0] + ref[1]))[0][0]
    assert f1 == pytest.approx(ref[0], rel=2e-4)
    assert f2 == pytest.approx(ref[1], rel=2e-4)
    # and the simulated closed loop's own modes are these, to the carriage-mass shift
    assert [m["frequency_hz"] for m in res.modes[:2]] == pytest.approx(list(ref), rel=1e-4)


def test_rigid_axes_have_the_designed_poles():
    """Carriages on a massless rigid beam with pinned ends (β = 0): two rigid masses. The closed
    loop sampled at 1 MHz has the continuous design's complex poles, ω = 2π·60 Hz and ζ = 0.7, in
    the common mode; with cross-coupling k_c the difference of the axes has the poles of the
    gains times (1 + 2k_c) (np.roots of the scaled characteristic polynomial)."""
    g = Gantry(GantryBeam(1.0, Section(EI=1e9, mass_per_length=1e-4)), 0.0)
    m = 10.0
    drive = Drive(carriage_mass=m, kind="direct")
    gains = gains_from_bandwidth(m, 60.0, 0.7, 0.25)
    move = Move(make_profile("trapezoidal", 0.01, 1.0, 10.0), head_xi=0.5, t_after=0.0001)
    for kc in (0.0, 0.25):
        servo = ServoDesign((gains, gains), 1e6, "cross_coupled" if kc else "independent", kc, 0.0, 0)
        from flexmotion.gantry.dynamics import DynamicSetup
        setup = DynamicSetup(g, drive, servo, move, options=DynamicsOptions(n_elements=2, damping_ratio=0.0))
        loops, _ = closed_loops(Preparation(setup), 0.0)
        modes = loop_modes(loops[0], 1e-6, max_damping=0.99)
        expected = []
        for scale in (1.0, 1.0 + 2 * kc):
            s = [r for r in rigid_axis_poles(m, gains.scaled(scale)) if r.imag > 0][0]
            expected.append((abs(s) / (2 * math.pi), -s.real / abs(s)))
        assert expected[0][0] == pytest.approx(60.0, rel=1e-12) and expected[0][1] == pytest.approx(0.7, rel=1e-12)
        for f_hz, zeta in expected:
            best = min(modes, key=lambda md: abs(md["frequency_hz"] - f_hz))
            assert best["frequency_hz"] == pytest.approx(f_hz, rel=2e-3)
            assert best["damping_ratio"] == pytest.approx(zeta, rel=2e-3)


def test_single_pid_on_the_scale_across_the_screw_is_unstable(gantry):
    scale_only = dataclasses.replace(BALL_SCREW, feedback="scale")
    with pytest.raises(DynamicsError, match="unstable"):
        simulate(make_setup(gantry, scale_only), 0.95)


def test_too_steep_friction_is_refused(gantry):
    steep = dataclasses.replace(DIRECT, coulomb_friction=50.0, friction_velocity=1e-6)
    with pytest.raises(FrictionStepError, match="friction_velocity must be >="):
        simulate(make_setup(gantry, steep, bandwidth_hz=100.0), 0.95)


def test_lm_friction_in_the_loop_is_the_carriage_model(gantry):
    """With the LM friction acting on the motion, the friction force on each carriage during the
    cruise is the carriage model's F_By − R_a (evaluated after the run on the recorded loads,
    the vectorised solver against the loop's scalar one), to the one-sample lag of the loads in
    the loop (measured 8e-9: the loads are steady in the cruise)."""
    drive = dataclasses.replace(DIRECT, lm_friction=True)
    move = Move(make_profile("trapezoidal", 0.5, 1.0, 40.0), head_xi=XI, t_after=0.02)
    res = simulate(make_setup(gantry, drive, bandwidth_hz=100.0, move=move), 0.95)
    h = res.histories
    for t in (0.3, 0.4):
        k = at(res, t)
        for i in (1, 2):
            fr = -h[f"carriage_force{i}_N"][k]
            assert 1.0 < fr < 100.0
            assert fr == pytest.approx(h[f"F_By{i}_N"][k] - h[f"joint_force{i}_N"][k], rel=1e-7)


def test_moving_head_follows_eq5_along_its_path(gantry):
    """The head moving along X (up to 1 m/s) during a constant Y acceleration: e_F(t) is Eq. (5)
    at ξ(t) to 1e-3 (measured 6e-4 with the default grid of l/200 and 4.6e-4 on a grid 4× finer:
    the rest is the moving load's own dynamics, which the quasi-static Eq. (5) does not have),
    and a grid 4× finer changes the run by < 5e-4 of its peak (second-order interpolation)."""
    x = make_profile("s_curve", 0.3 * gantry.length, 1.0, 10.0, 1000.0, start=0.3 * gantry.length, start_time=0.02)
    move = Move(make_profile("trapezoidal", A * T * T, 1e3, A), x=x, t_after=0.01)
    res = simulate(make_setup(gantry, BALL_SCREW, move=move, options=QS), 0.95)
    fine = simulate(make_setup(gantry, BALL_SCREW, move=move,
                               options=dataclasses.replace(QS, head_grid_step=gantry.length / 800)), 0.95)
    h = res.histories
    w_a, P_a = gantry.inertia_loads(A)
    errs = []
    for t in np.linspace(0.1, 0.19, 10):
        k = at(res, t)
        xi = h["head_x_m"][k] / gantry.length
        ref = cf.head_error(xi, 0.95, h["e1_m"][k], h["e2_m"][k], w_a, P_a, gantry.length, gantry.EI)
        errs.append(abs(h["head_error_m"][k] / ref - 1))
    assert res.n_grid > 10 and max(errs) < 1e-3
    scale = np.max(np.abs(fine.head_error))
    assert np.max(np.abs(fine.head_error - res.head_error)) < 5e-4 * scale


def test_feedforward_preview_makes_the_delay_vanish_from_the_tracking(gantry):
    """The planned feed-forward is known in advance: issued delay_samples early it arrives on
    time, and a drive with one sample of computation delay tracks a smooth (cycloidal) move as
    the drive without delay does, far better than with the feed-forward delayed too."""
    move = Move(make_profile("cycloidal", 0.3, 2.0, 20.0), head_xi=0.5, t_after=0.02)

    def peak_tracking(delay, preview):
        setup = make_setup(gantry, DIRECT, move=move, options=QS)
        setup = dataclasses.replace(setup, servo=dataclasses.replace(setup.servo, delay_samples=delay,
                                                                     feedforward_preview=preview))
        h = simulate(setup, 0.95).histories
        return max(np.abs(h["e1_m"]).max(), np.abs(h["e2_m"]).max())
    none, late, early = peak_tracking(0, True), peak_tracking(1, False), peak_tracking(1, True)
    assert early < 0.6 * late                                # measured 1.76e-7 against 3.28e-7 m
    assert early == pytest.approx(none, rel=0.05)             # and 1.72e-7 m without the delay


def test_a_constant_load_is_held_from_the_start_and_leaves_the_move_unchanged(gantry):
    """The run starts in the servo equilibrium that already carries a constant load (the
    integrators hold it), so by linearity the move's errors are those without it."""
    move = Move(make_profile("cycloidal", 0.3, 2.0, 20.0), head_xi=0.5, t_after=0.02)
    runs = [simulate(make_setup(gantry, BALL_SCREW, move=move, options=QS, mismatch=Mismatch(load_force=f)), 0.95)
            for f in ((0.0, 0.0), (0.0, 100.0))]
    a, b = (r.histories["head_error_m"] for r in runs)
    assert np.abs(a - b).max() < 1e-9 * np.abs(a).max() + 1e-15
    assert abs(runs[1].histories["e2_m"][0]) < 1e-12                 # at rest on the command


def test_an_undamped_beam_is_flagged_for_aliasing(gantry):
    """With no structural damping the mesh modes above Nyquist fold into the sampled loop's
    eigenvalues: the run says so rather than listing the aliases as physical modes only."""
    move = Move(make_profile("cycloidal", 0.05, 1.0, 20.0), head_xi=0.5, t_after=0.02)
    res = simulate(make_setup(gantry, BALL_SCREW, move=move, options=DynamicsOptions(damping_ratio=0.0)), 0.95)
    assert any("alias" in n for n in res.notes)
    res = simulate(make_setup(gantry, BALL_SCREW, move=move, options=QS), 0.95)
    assert not any("alias" in n for n in res.notes)
