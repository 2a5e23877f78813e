"""``flexmotion arm solve``: the files it writes, its figures, exit status 3 when the solver
does not converge, and bad input (one line naming the key, exit 2, nothing written)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest
from cli_support import assert_bad_input, edit_toml, run, strict_json

from flexmotion.arm.trajectory import straight_line

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "arm_paper.toml"
PRECISE = Path(__file__).resolve().parents[1] / "examples" / "arm_precise.toml"
# a shorter horizon and coarser links keep the runs quick
FAST = {"links.1.elements": "4", "links.2.elements": "4", "move.t0": "0.2", "move.duration": "0.6",
        "move.t_after": "0.3", "move.dt": "0.005"}
FIGURES = [f"fig{n:02d}_{s}.png" for n, s in ((4, "joint_displacement"), (5, "joint_velocity"),
           (6, "joint_acceleration"), (7, "joint_torque"), (8, "tip_path"), (9, "x_position"),
           (10, "x_velocity"), (11, "position_error"), (12, "velocity_error"))]
SUMMARY_KEYS = {"method", "status", "converged", "iterations", "cost", "solve_time_s", "build_time_s",
                "tip_error_max_m", "tip_error_rms_m", "verification"}


def config(tmp_path, set=None, example=EXAMPLE, remove=(), **kw):
    fast = {k: v for k, v in FAST.items() if k.rsplit(".", 1)[0] not in remove}
    return edit_toml(example, tmp_path, set={**fast, **(set or {})}, remove=remove, **kw)


def read(path: Path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], float)


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("solve")
    cfg = config(tmp)
    out = tmp / "out"
    from flexmotion.cli import main
    rc = main(["arm", "solve", str(cfg), "--out", str(out)])
    return rc, out


def test_solve_writes_the_trajectory_summary_and_figures(solved):
    rc, out = solved
    assert rc == 0
    head, data = read(out / "trajectory.csv")
    assert head == ["t_s", "q1_rad", "q2_rad", "dq1_rad_s", "dq2_rad_s", "ddq1_rad_s2", "ddq2_rad_s2", "e1_m", "e2_m",
                    "e3_m", "tau1_Nm", "tau2_Nm", "tip_x_m", "tip_y_m", "desired_tip_x_m", "desired_tip_y_m"]
    t = data[:, 0]
    assert t[0] == 0.0 and t[-1] == pytest.approx(1.1) and np.allclose(np.diff(t), 0.005)
    x, _, _ = straight_line(t, (0.9, 0.3), (0.9, 0.8), 0.2, 0.6)
    assert np.abs(data[:, 14:16] - x).max() < 1e-12                    # the desired path
    # dq is the derivative of q and ddq that of dq (central differences, O(h²))
    h = 0.005
    assert np.abs(np.gradient(data[:, 1:3], h, axis=0) - data[:, 3:5])[1:-1].max() < 1e-3 * np.abs(data[:, 3:5]).max()
    assert np.abs(np.gradient(data[:, 3:5], h, axis=0) - data[:, 5:7])[1:-1].max() < 2e-2 * np.abs(data[:, 5:7]).max()
    summary = strict_json((out / "summary.json").read_text())
    assert SUMMARY_KEYS <= set(summary) and summary["method"] == "direct" and summary["converged"] is True
    v = summary["verification"]
    assert set(v) == {"optimised", "non_optimised"} and set(v["optimised"]) == {"open_loop"}   # PD: opt-in
    # the paper's loose weights leave a 21 mm tracking error; the exact model under the written
    # torques retraces the predicted tip to the reduced model's own error (tens of um on this
    # arm, benchmarks/validation/README.md): 1 % of the tracking error, a margin of ~5
    assert summary["verified"]["tip_error_max_m"] == v["optimised"]["open_loop"]["tip_error_max_m"]
    assert v["optimised"]["open_loop"]["tip_error_max_m"] == pytest.approx(summary["tip_error_max_m"], rel=1e-2)
    for f in FIGURES:
        assert (out / f).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_precise_weights_beat_the_rigid_torques_twentyfold(tmp_path, capsys):
    """Eq. (3.8) weights from a 20 µm tolerance: the simulated tip error during the move is
    at most 1/20 of the rigid-model torques' (the model's own check; Exudyn in benchmarks/)."""
    cfg = config(tmp_path, example=PRECISE, set={"move.duration": "1.0"},   # the example's move
                 append="[ocp.verify]\npd_loop = true\n")
    rc, out, err = run(["arm", "solve", cfg, "--out", tmp_path / "o", "--no-figures"], capsys)
    assert rc == 0, err
    assert "solving" in err and "verifying" in err                       # progress, without --quiet
    v = strict_json((tmp_path / "o" / "summary.json").read_text())["verification"]
    opt, rigid = v["optimised"]["open_loop"], v["non_optimised"]["open_loop"]
    assert opt["tip_error_max_m"] < rigid["tip_error_max_m"] / 20
    assert set(v["optimised"]) == set(v["non_optimised"]) == {"open_loop", "pd"}          # asked for


@pytest.mark.slow
def test_a_polyline_through_a_via_point_is_followed(tmp_path, capsys):
    """Stopping at the corner: the corner is a break of the grid, and the simulated tip under
    the torques follows the predicted one as on a line."""
    cfg = config(tmp_path, example=PRECISE, set={"move.duration": "1.0", "move.dt": "0.001"},
                 add={"move": 'shape = "polyline"\nvia = [[0.95, 0.55]]'})
    rc, out, err = run(["arm", "solve", cfg, "--out", tmp_path / "o", "--no-figures"], capsys)
    assert rc == 0, err
    s = strict_json((tmp_path / "o" / "summary.json").read_text())
    opt, rigid = s["verification"]["optimised"]["open_loop"], s["verification"]["non_optimised"]["open_loop"]
    assert opt["tip_error_max_m"] < 1.5 * s["tip_error_max_m"] + 1e-6
    assert opt["tip_error_max_m"] < rigid["tip_error_max_m"] / 20


def test_shooting_reaches_the_direct_optimum(tmp_path, capsys, solved):
    """The paper's method through the same command: same cost as direct to the two methods'
    discretisation errors (docs/arm_shooting.md), same predicted tip error."""
    cfg = config(tmp_path)
    rc, out, err = run(["arm", "solve", cfg, "--method", "shooting", "--out", tmp_path / "o", "--no-figures",
                        "--no-verify"], capsys)
    assert rc == 0, err
    s = strict_json((tmp_path / "o" / "summary.json").read_text())
    d = strict_json((solved[1] / "summary.json").read_text())
    assert s["method"] == "shooting" and s["converged"] is True and s["iterations"] >= 1
    assert s["cost"] == pytest.approx(d["cost"], rel=1e-4)
    assert s["tip_error_max_m"] == pytest.approx(d["tip_error_max_m"], rel=1e-3)


def test_the_papers_two_leg_shooting_fails_plainly(tmp_path, capsys):
    """Midpoint matching from a zero costate on the example's horizon overflows
    (docs/arm_shooting.md): exit 3, the status says so, the outputs are marked."""
    cfg = edit_toml(EXAMPLE, tmp_path, set={"links.1.elements": "4", "links.2.elements": "4"},
                    append="shooting = { legs = 2, continuation = false }\n")
    rc, out, err = run(["arm", "solve", cfg, "--method", "shooting", "--out", tmp_path / "o", "--no-figures",
                        "--no-verify", "--quiet"], capsys)
    assert rc == 3 and "Traceback" not in err and len(err.splitlines()) == 1
    s = strict_json((tmp_path / "o" / "summary.json").read_text())
    assert s["converged"] is False and s["status"] != "converged"


def test_unconverged_exits_3_and_marks_the_outputs(tmp_path, capsys):
    cfg = config(tmp_path, append="direct = { max_iter = 1 }\n")
    rc, out, err = run(["arm", "solve", cfg, "--out", tmp_path / "o", "--no-verify", "--quiet"], capsys)
    assert rc == 3 and "Traceback" not in err
    assert len(err.splitlines()) == 1 and "not converged" in err and "residual" in err
    summary = strict_json((tmp_path / "o" / "summary.json").read_text())
    assert summary["converged"] is False and summary["status"] == "iteration limit"


# bad input the loader finds (load_arm: one line naming the file and the key)
BAD_FILE = [
    (dict(append="[ocp.tolerances]\nposition = 1e-5\nvelocity = 1e-3\nacceleration = 1.0\n"), "ocp", "not both"),
    (dict(remove=["ocp.control_weight"]), "control_weight", "required"),
    (dict(set={"ocp.position_weight": "-1.0"}), "ocp.position_weight", "greater than or equal to 1e-20"),
    (dict(set={"ocp.velocity_weight": "[1.0, 0.0]"}), "ocp.velocity_weight.2", "greater than or equal to 1e-20"),
    (dict(set={"ocp.control_weight": "[1.0, 2.0, 3.0]"}), "ocp.control_weight", "3 values for 2 entries"),
    (dict(set={"ocp.control_weight": '"x"'}), "ocp.control_weight", "a number or a list"),
    (dict(set={"ocp.method": '"newton"'}), "ocp.method", "Input should be"),
    (dict(add={"ocp": "colour = 1"}), "ocp.colour", "unknown key"),
    (dict(add={"move": "via = [[1.0, 0.5]]"}), "via", "a line has no via points"),
    (dict(add={"move": 'shape = "spline"'}), "via", "needs at least one via point"),
    (dict(add={"move": 'shape = "polyline"\nvia = [[0.9, 0.3]]'}), "via", "coincide"),
    (dict(add={"ocp": "direct = { step = -0.01 }"}), "ocp.direct.step", "greater than 0"),
    (dict(add={"ocp": "shooting = { legs = 1 }"}), "ocp.shooting.legs", "greater than or equal to 2"),
    (dict(set={"move.dt": "0.05"}), "move", "dt: 0.05 s is too coarse"),
    (dict(remove=["move.elbow_guess"], append="[[links]]\nlength = 0.3\narea = 1e-4\nsecond_moment = 1e-10\n"
          "density = 7800.0\nmodulus = 2.1e11\nmodes = 1\n"), "move.redundancy", "not unique"),
]
# bad input found when the case is solved (through the command: exit 2, one line, nothing written)
BAD = [
    BAD_FILE[0], BAD_FILE[7],
    (dict(set={"move.end": "[2.0, 0.8]"}), "move", "out of reach"),
    (dict(set={"move.start": "[-0.3, 0.3]", "move.end": "[0.3, -0.3]"}), "move", "singular"),  # through the base
    (dict(remove=["move"]), "move", "required"),
    (dict(remove=["ocp"]), "ocp", "required"),
    (dict(remove=["model.damping.modal_ratio"], add={"model.damping": "rayleigh = [0.0, 1e-5]"}),
     "model.damping.rayleigh", "no Rayleigh damping"),          # the exact model's verification
]


@pytest.mark.parametrize("edits,name,problem", BAD_FILE)
def test_the_loader_names_the_bad_value(tmp_path, edits, name, problem):
    from flexmotion.errors import InputError
    from flexmotion.io.arm_config import load_arm
    edits = dict(edits)
    cfg = config(tmp_path, set=edits.pop("set", None), **edits)
    with pytest.raises(InputError) as info:
        load_arm(cfg)
    message = str(info.value)
    assert message.startswith(f"{cfg}: ") and "\n" not in message and problem in message, message
    assert name in message, message


@pytest.mark.parametrize("edits,name,problem", BAD)
def test_bad_input_is_one_line_exit_2_nothing_written(tmp_path, capsys, edits, name, problem):
    edits = dict(edits)
    cfg = config(tmp_path, set=edits.pop("set", None), **edits)
    out = tmp_path / "o"
    rc, so, se = run(["arm", "solve", cfg, "--out", out], capsys)
    assert_bad_input(rc, so, se, names=name, problem=problem, out_dir=out)


def test_unconverged_with_verification_on_skips_it_and_exits_3(tmp_path, capsys):
    """The paper's two legs from λ = 0 overflow: no simulation of a non-solution, exit 3,
    outputs written and marked."""
    cfg = edit_toml(EXAMPLE, tmp_path, set={"links.1.elements": "4", "links.2.elements": "4"},
                    append="shooting = { legs = 2, continuation = false }\n")
    rc, out, err = run(["arm", "solve", cfg, "--method", "shooting", "--out", tmp_path / "o", "--no-figures",
                        "--quiet"], capsys)
    assert rc == 3 and "Traceback" not in err and len(err.splitlines()) == 1
    s = strict_json((tmp_path / "o" / "summary.json").read_text())
    assert s["converged"] is False and "verification" not in s


def test_a_failed_verification_keeps_the_solution_and_says_so(tmp_path, capsys, monkeypatch):
    from flexmotion.arm import verify
    from flexmotion.arm.simulation import SimulationError

    def fail(*args, **kwargs):
        raise SimulationError("CVODES gave up (CV_TOO_MUCH_WORK)")
    monkeypatch.setattr(verify, "verify_feedforward", fail)
    cfg = config(tmp_path)
    rc, out, err = run(["arm", "solve", cfg, "--out", tmp_path / "o", "--no-figures", "--quiet"], capsys)
    errors = [ln for ln in err.splitlines() if not ln.startswith("flexmotion: warning:")]
    assert rc == 1 and "Traceback" not in err and len(errors) == 1 and "verification" in errors[0]
    s = strict_json((tmp_path / "o" / "summary.json").read_text())
    assert s["converged"] is True and "CV_TOO_MUCH_WORK" in s["verification"]["failed"]
    assert (tmp_path / "o" / "trajectory.csv").exists()


def test_the_output_grid_ends_at_the_horizon_when_dt_does_not_divide_it(tmp_path, capsys):
    cfg = config(tmp_path, set={"move.dt": "0.007"})
    rc, out, err = run(["arm", "solve", cfg, "--out", tmp_path / "o", "--no-figures", "--no-verify", "--quiet"],
                       capsys)
    assert rc == 0, err
    _, data = read(tmp_path / "o" / "trajectory.csv")
    t = data[:, 0]
    assert t[-1] == pytest.approx(1.1, abs=1e-12)
    assert np.ptp(np.diff(t)) < 1e-9 and np.diff(t)[0] <= 0.007      # even, at most dt (12-digit CSV)


def test_without_an_elbow_guess_a_bent_arm_starts_the_ik(tmp_path, capsys):
    cfg = config(tmp_path, remove=["move.elbow_guess"])
    rc, out, err = run(["arm", "solve", cfg, "--out", tmp_path / "o", "--no-figures", "--no-verify", "--quiet"],
                       capsys)
    assert rc == 0, err


def test_rigid_torques_follow_the_configured_path_shape(tmp_path, capsys):
    """A polyline's rigid torques differ from the straight line's (and stop at the corner)."""
    line = config(tmp_path, name="line.toml")
    poly = config(tmp_path, name="poly.toml", add={"move": 'shape = "polyline"\nvia = [[1.0, 0.55]]'})
    for cfg, name in ((line, "l.csv"), (poly, "p.csv")):
        rc, out, err = run(["arm", "rigid-torques", cfg, "--out", tmp_path / name], capsys)
        assert rc == 0, err
    _, a = read(tmp_path / "l.csv")
    _, b = read(tmp_path / "p.csv")
    assert a.shape == b.shape and np.abs(a[:, 1:] - b[:, 1:]).max() > 0.1


def test_out_that_is_a_file_is_refused(tmp_path, capsys):
    cfg = config(tmp_path)
    target = tmp_path / "file.txt"
    target.write_text("x")
    rc, so, se = run(["arm", "solve", cfg, "--out", target], capsys)
    assert_bad_input(rc, so, se, names="--out", problem="not a folder")
