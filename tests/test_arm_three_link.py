"""Three links: the tool angle as a third task coordinate (square rigid IK) and the redundant
arm resolved by minimum-norm joint velocities with a posture term, checked against a closed-form
IK and against the defining properties of the resolution; then `arm solve` end to end."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from cli_support import assert_bad_input, edit_toml, run, strict_json

from flexmotion.arm.model import ArmModel
from flexmotion.arm.trajectory import MinimumNorm, StraightPath, rigid_joint_trajectory, task_functions
from flexmotion.io.arm_config import load_arm_config

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "arm_three_link.toml"
CFG = load_arm_config(EXAMPLE)
MODEL = ArmModel(CFG.link_specs(), CFG.options())
LENGTHS = [s.length for s in CFG.link_specs()]
T = np.linspace(0.0, 2.5, 251)


def closed_form_ik(x, y, phi, elbow_up=True):
    """The rigid 3-link arm's IK: the wrist is l3 back from the tip along the tool angle, the
    first two links reach it by the law of cosines."""
    l1, l2, l3 = LENGTHS
    wx, wy = x - l3 * np.cos(phi), y - l3 * np.sin(phi)
    c2 = (wx**2 + wy**2 - l1**2 - l2**2) / (2 * l1 * l2)
    q2 = np.arccos(c2) * (1 if elbow_up else -1)
    q1 = np.arctan2(wy, wx) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
    return np.array([q1, q2, phi - q1 - q2])


def test_the_oriented_rigid_ik_equals_the_closed_form():
    path = CFG.move.path()
    y, yd, ydd = path(T)
    q, qd, qdd = rigid_joint_trajectory(MODEL, T, y, yd, ydd, CFG.move.ik_guess(3))
    expected = np.array([closed_form_ik(*row) for row in y])
    assert np.abs(q - expected).max() < 1e-10
    # rates: q̇ = dq/dt and q̈ = dq̇/dt, by central differences of the closed form (O(h²): the
    # cycloid's third derivative is 4π²/T³ × 0.5 m ≈ 20 m/s³ and h = 10 ms give ~1e-3 relative)
    h = T[1] - T[0]
    fd = np.gradient(expected, h, axis=0)
    assert np.abs(fd - qd)[2:-2].max() < 5e-3 * np.abs(qd).max()
    assert np.abs(np.gradient(qd, h, axis=0) - qdd)[2:-2].max() < 5e-2 * np.abs(qdd).max()


def test_the_minimum_norm_motion_stays_on_the_path_with_minimum_norm_rates():
    """Posture gain 0: q̇ = J⁺ẏ, so J q̇ = ẏ and q̇ has no null-space part; the task stays on
    the path (the integration is checked inside to 1e-9 m); q̈ is the derivative of q̇."""
    path = StraightPath(CFG.move.start, CFG.move.end, CFG.move.t0, CFG.move.duration)
    motion = MinimumNorm().trajectory(MODEL, path, 0.0, 2.5, CFG.move.ik_guess(3))
    q, qd, qdd = motion(T)
    task, jac, _, _ = task_functions(MODEL)
    zeros = np.zeros(MODEL.n_elastic)
    y, yd, _ = path(T)
    for k in range(0, T.size, 10):
        full = np.concatenate([q[k], zeros])
        J = jac(full).full()
        assert np.abs(task(full).full().ravel() - y[k]).max() < 1e-9
        assert np.abs(J @ qd[k] - yd[k]).max() < 1e-9
        null = np.eye(3) - np.linalg.pinv(J) @ J
        assert np.abs(null @ qd[k]).max() < 1e-9 * max(1.0, np.abs(qd).max())
    h = T[1] - T[0]
    assert np.abs(np.gradient(qd, h, axis=0) - qdd)[2:-2].max() < 5e-2 * np.abs(qdd).max()
    assert np.abs(qd[0]).max() == 0 and np.abs(qd[-1]).max() < 1e-12        # at rest before and after


def test_the_posture_term_pulls_the_self_motion_back():
    """With gain k the null-space velocity is k N (q_p − q) [rad/s]; after the move (ẏ = 0)
    the posture error's null-space part decays, so the end pose is nearer the start posture
    than the pure minimum-norm one."""
    path = StraightPath(CFG.move.start, CFG.move.end, CFG.move.t0, CFG.move.duration)
    guess = CFG.move.ik_guess(3)
    q0, *_ = MinimumNorm().trajectory(MODEL, path, 0.0, 2.5, guess)(T)
    qk, qdk, _ = MinimumNorm(posture_gain=2.0).trajectory(MODEL, path, 0.0, 2.5, guess)(T)
    _, jac, _, _ = task_functions(MODEL)
    full = np.concatenate([qk[-50], np.zeros(MODEL.n_elastic)])
    J = jac(full).full()
    N = np.eye(3) - np.linalg.pinv(J) @ J
    assert np.abs(qdk[-50] - 2.0 * N @ (qk[0] - qk[-50])).max() < 1e-9
    assert np.linalg.norm(qk[-1] - qk[0]) < np.linalg.norm(q0[-1] - q0[0])


BAD = [
    (dict(remove=["move.tip_angle"]), "move.redundancy", "not unique"),
    (dict(add={"move": 'redundancy = "minimum_norm"'}), "move.redundancy", "not redundant"),
    (dict(remove=["ocp.tolerances.angle"]), "ocp.tolerances.angle", "required with move.tip_angle"),
    (dict(add={"move": 'redundancy = "pseudo"'}), "move.redundancy", "Input should be"),
]


@pytest.mark.parametrize("edits,name,problem", BAD)
def test_a_three_link_task_that_does_not_fix_the_joints_is_refused(tmp_path, capsys, edits, name, problem):
    cfg = edit_toml(EXAMPLE, tmp_path, **edits)
    out = tmp_path / "o"
    rc, so, se = run(["arm", "solve", cfg, "--out", out], capsys)
    assert_bad_input(rc, so, se, names=name, problem=problem, out_dir=out)


def test_a_tool_angle_on_two_links_is_refused(tmp_path, capsys):
    cfg = edit_toml(EXAMPLE.parent / "arm_precise.toml", tmp_path, add={"move": "tip_angle = [0.0, 1.0]"})
    rc, so, se = run(["arm", "solve", cfg, "--out", tmp_path / "o"], capsys)
    assert_bad_input(rc, so, se, names="move.tip_angle", problem="cannot set", out_dir=tmp_path / "o")


@pytest.mark.slow
def test_arm_solve_holds_the_three_link_tip_and_tool_angle(tmp_path, capsys):
    """The example end to end: converged; the tool angle predicted within its 0.1 mrad
    tolerance; the exact model's tip within the 20 µm tolerance (refined if needed)."""
    rc, out, err = run(["arm", "solve", EXAMPLE, "--out", tmp_path / "o", "--quiet"], capsys)
    assert rc == 0, err
    s = strict_json((tmp_path / "o" / "summary.json").read_text())
    assert s["converged"] and s["verified"]["tip_error_max_m"] <= 20e-6
    assert s["refinement"]["met"]


@pytest.mark.slow
def test_arm_solve_resolves_the_redundant_arm(tmp_path, capsys):
    """No tool angle: the minimum-norm resolution with a posture term; converged, and the
    predicted tip error within the tolerance."""
    cfg = edit_toml(EXAMPLE, tmp_path, remove=["move.tip_angle", "ocp.tolerances.angle",
                                               "ocp.tolerances.angular_velocity"],
                    add={"move": 'redundancy = "minimum_norm"\nposture_gain = 1.0'})
    rc, out, err = run(["arm", "solve", cfg, "--out", tmp_path / "o", "--quiet", "--no-verify"], capsys)
    assert rc == 0, err
    s = strict_json((tmp_path / "o" / "summary.json").read_text())
    assert s["converged"] and s["tip_error_max_m"] <= 20e-6
