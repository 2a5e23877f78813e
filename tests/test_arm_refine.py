"""The refinement loop (arm/refine.py): the shifted target, and the iteration's algebra on
stand-in problems whose answer is known exactly, then on the real arm in the exact model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from flexmotion.arm.refine import CorrectedPath, refine
from flexmotion.arm.trajectory import OrientedPath, StraightPath

PATH = StraightPath((0.9, 0.3), (0.9, 0.8), 0.5, 1.0)
T = np.linspace(0.0, 2.5, 501)


def test_the_corrected_path_passes_through_the_shift_and_rests_at_the_ends():
    """At the samples the target is x̄ + c exactly (an interpolating spline); its slope is x̄̇ + ċ
    with ċ = 0 at both ends (clamped spline) and outside the samples' span."""
    shift = np.column_stack([1e-4 * np.sin(3 * T), -2e-4 * T * (2.5 - T)])
    cp = CorrectedPath(PATH, T, shift)
    pos, vel, acc = cp(T)
    x, xd, xdd = PATH(T)
    assert np.abs(pos - (x + shift)).max() < 1e-15
    assert np.abs(vel[[0, -1]] - xd[[0, -1]]).max() < 1e-15
    # inside, ċ is the derivative of a smooth shift up to the spline's O(h³) slope error
    h = T[1] - T[0]
    exact_rate = np.column_stack([3e-4 * np.cos(3 * T), -2e-4 * (2.5 - 2 * T)])
    inner = slice(25, -25)         # away from the clamped ends, where ċ is forced to 0
    assert np.abs((vel - xd) - exact_rate)[inner].max() < 10 * 2.7e-4 * h**3 + 1e-9
    assert np.all(cp(np.array([3.0]))[0] == PATH(np.array([3.0]))[0] + shift[-1])
    assert cp.breaks == PATH.breaks and (cp.t0, cp.tf) == (PATH.t0, PATH.tf)


def test_a_correction_of_an_oriented_path_leaves_the_tool_angle():
    op = OrientedPath(PATH, 0.2, 0.9)
    shift = np.full((T.size, 2), 3e-5)
    pos, vel, _ = CorrectedPath(op, T, shift)(T)
    ref, ref_vel, _ = op(T)
    assert np.abs(pos[:, :2] - ref[:, :2] - 3e-5).max() < 1e-15
    assert np.array_equal(pos[:, 2], ref[:, 2]) and np.array_equal(vel[:, 2], ref_vel[:, 2])


@dataclass
class _Sol:
    converged: bool = True
    status: str = "converged"
    iterations: int = 1


@dataclass
class _Outcome:
    solution: _Sol
    histories: dict
    target: object


def _stand_in(model_error, gain: float = 0.0):
    """A problem whose reduced model tracks any target perfectly, and whose 'exact model' adds
    δ(t) = model_error(t) + gain × (target − x̄): the model error changes with the correction by
    the factor ``gain`` (0: a fixed model error)."""
    desired = PATH(T)[0]

    def solve_with(path, previous):
        return _Outcome(_Sol(), {"tip": path(T)[0][:, :2]}, path)

    def verify(outcome):
        shift = outcome.histories["tip"] - desired
        return outcome.histories["tip"] + model_error + gain * shift
    return solve_with, verify


SMOOTH_ERROR = np.column_stack([4e-4 * np.sin(2 * np.pi * T / 2.5), 1e-4 * np.cos(T)])


def test_a_fixed_model_error_is_removed_by_one_correction():
    """c₁ = −δ: the exact tip is x̄ − δ + δ = x̄ at every sample."""
    solve_with, verify = _stand_in(SMOOTH_ERROR)
    kept, tip, record = refine(solve_with, verify, PATH, T, 0.5, 1.5, tolerance=20e-6)
    assert record.reason == "tolerance met" and record.met and len(record.steps) == 2 and record.best == 1
    assert record.steps[0].verified_tip_error_max_m == pytest.approx(
        np.linalg.norm(SMOOTH_ERROR, axis=1)[(T >= 0.5) & (T <= 1.5)].max(), rel=1e-12)
    assert record.steps[1].verified_tip_error_max_m < 1e-15
    assert np.abs(tip - PATH(T)[0]).max() < 1e-15


def test_a_model_error_that_follows_the_correction_contracts_geometrically():
    """δ = δ₀ + g c: e_k = g^k δ₀ (e₀ = δ₀, c₁ = −δ₀, e₁ = −g δ₀, ...): the loop runs until the
    error meets the tolerance, keeping the best, with the history's ratios g."""
    g = 0.3
    solve_with, verify = _stand_in(SMOOTH_ERROR, gain=g)
    tolerance = 2e-6        # g^k e₀ is not near it for any k (log ratio 4.4), so k is not decided by rounding
    _, _, record = refine(solve_with, verify, PATH, T, 0.5, 1.5, tolerance=tolerance)
    errors = np.array([s.verified_tip_error_max_m for s in record.steps])
    assert np.allclose(errors[1:] / errors[:-1], g, rtol=1e-9)
    k = int(np.ceil(np.log(tolerance / errors[0]) / np.log(g)))      # first k with g^k e₀ ≤ tolerance
    assert len(errors) == k + 1 and record.met and record.best == k


def test_a_correction_that_makes_things_worse_stops_and_keeps_the_best():
    """δ = δ₀ + g c with g = −1.5: |e_k| = 1.5^k |δ₀| grows; the loop stops at the first
    iteration that does not improve by 10 % and keeps the plain solve."""
    solve_with, verify = _stand_in(SMOOTH_ERROR, gain=-1.5)
    kept, _, record = refine(solve_with, verify, PATH, T, 0.5, 1.5, tolerance=1e-9)
    assert len(record.steps) == 2 and record.best == 0 and not record.met
    assert record.reason.startswith("stopped improving")
    assert kept.target is PATH


def test_without_a_tolerance_the_loop_only_measures():
    solve_with, verify = _stand_in(SMOOTH_ERROR)
    _, _, record = refine(solve_with, verify, PATH, T, 0.5, 1.5, tolerance=None)
    assert len(record.steps) == 1 and record.reason == "measured only" and not record.met


def test_the_iteration_limit_is_kept():
    solve_with, verify = _stand_in(SMOOTH_ERROR, gain=0.8)
    _, _, record = refine(solve_with, verify, PATH, T, 0.5, 1.5, tolerance=1e-12, max_iterations=3)
    assert len(record.steps) == 4 and record.reason == "iteration limit (3)" and record.best == 3


# -- end to end: `arm solve` on the real arm, checked by `arm simulate --model exact` -------------

import csv  # noqa: E402
from pathlib import Path  # noqa: E402

from cli_support import edit_toml, run, strict_json  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


def _resimulate_written_torques(tmp_path, capsys, config, folder) -> float:
    """Largest tip error during the move when ``arm simulate --model exact`` runs the torques of
    ``folder``/trajectory.csv from rest at the start pose: the file holds what was verified."""
    with open(folder / "trajectory.csv", newline="") as f:
        rows = [r for r in csv.reader(f) if not r[0].startswith("#")]
    head, data = rows[0], np.array(rows[1:], float)
    cols = [0] + [head.index(c) for c in head if c.startswith("tau")]
    torque_file = tmp_path / "torques.csv"
    with open(torque_file, "w", newline="") as f:
        csv.writer(f).writerows([[head[c] for c in cols]] + data[:, cols].tolist())
    # from the solution's first joint angles: the static pose (2.6) with the sagging tip on the
    # path, not the rigid IK of move.start
    joints = [head.index(c) for c in head if c[0] == "q" and c[1:].split("_")[0].isdigit()]     # q1_rad, q2_rad
    q0 = ",".join(repr(float(v)) for v in data[0, joints])
    rc, _, err = run(["arm", "simulate", config, "--torques", torque_file, "--out", tmp_path / "sim",
                      "--model", "exact", "--dt-out", "0.001", "--q0", q0], capsys)
    assert rc == 0, err
    with open(tmp_path / "sim" / "sim.csv", newline="") as f:
        rows = list(csv.reader(f))
    head, sim = rows[0], np.array(rows[1:], float)
    t, tip = sim[:, 0], sim[:, [head.index("tip_x_m"), head.index("tip_y_m")]]
    from flexmotion.io.arm_config import load_arm_config
    mv = load_arm_config(config).move
    during = (t >= mv.t0) & (t <= mv.t0 + mv.duration)
    return float(np.linalg.norm(tip - mv.path()(t)[0][:, :2], axis=1)[during].max())


@pytest.mark.slow
def test_refinement_holds_the_hanging_arm_to_its_tolerance(tmp_path, capsys):
    """examples/arm_vertical.toml, gravity on: the plain solve misses the 20 µm tolerance in the
    exact model, the refined torques meet it, and the torques written to trajectory.csv do so
    when simulated again in the exact model by another command."""
    config = EXAMPLES / "arm_vertical.toml"
    rc, out, err = run(["arm", "solve", config, "--out", tmp_path / "o", "--no-figures", "--quiet"], capsys)
    assert rc == 0, err
    s = strict_json((tmp_path / "o" / "summary.json").read_text())
    steps = s["refinement"]["history"]
    assert steps[0]["verified_tip_error_max_m"] > 20e-6 >= s["verified"]["tip_error_max_m"]
    assert s["refinement"]["met"] and s["verified"]["tip_error_max_m"] == steps[s["refinement"]["kept"]][
        "verified_tip_error_max_m"]
    again = _resimulate_written_torques(tmp_path, capsys, config, tmp_path / "o")
    # the same model and torques, but q0 and the torques read back at 12 digits: open loop the
    # rigid-body motion is only neutrally stable, and at rtol 1e-8 the step sequence that
    # round-off picks moved a 6.2 µm open-loop error by up to 3 µm across CPUs
    # (tests/test_arm_verify.py): 5 µm apart at most, and within the tolerance
    assert again <= 20e-6 and abs(again - s["verified"]["tip_error_max_m"]) <= 5e-6
    # after the move the held torques let the undamped exact arm swing off the end point: said so
    after = s["verified"]["residual_vibration_m"]
    assert (after > 20e-6) == any(w.startswith("after the move") for w in s["warnings"])


@pytest.mark.slow
def test_an_unreachable_tolerance_says_so_and_exits_3(tmp_path, capsys):
    """A 1 nm tolerance on the paper arm, below the floor of the check itself: open loop the
    rigid-body motion is only neutrally stable, and the integrator's local errors at rtol 1e-8
    leave micrometres of kernel-dependent drift (tests/test_arm_verify.py); its weights (Eq. 3.8)
    are 1e17 times the example's. The refinement stops without meeting it (for whichever reason
    comes first: no improvement, or a correction's solve that does not converge), keeps its best
    converged torques, writes them and exits 3."""
    config = edit_toml(EXAMPLES / "arm_precise.toml", tmp_path, set={"ocp.tolerances.position": "1e-9"})
    rc, out, err = run(["arm", "solve", config, "--out", tmp_path / "o", "--no-figures", "--quiet"], capsys)
    lines = [ln for ln in err.splitlines() if not ln.startswith("flexmotion: warning:")]
    assert rc == 3 and "Traceback" not in err and len(lines) == 1
    assert "refinement did not reach the tolerance" in lines[0]
    s = strict_json((tmp_path / "o" / "summary.json").read_text())
    r = s["refinement"]
    assert s["converged"] and not r["met"] and r["stopped"] and r["stopped"] != "tolerance met"
    kept = r["history"][r["kept"]]["verified_tip_error_max_m"]
    assert kept == min(h["verified_tip_error_max_m"] for h in r["history"]) > 1e-9
    assert (tmp_path / "o" / "trajectory.csv").exists()
    assert strict_json((tmp_path / "o" / "run.json").read_text())["status"] == "tolerance_not_met"


def test_no_refine_reports_the_verified_figure_without_correcting(tmp_path, capsys):
    """--no-refine: one solve, measured in the exact model; nothing is corrected."""
    config = edit_toml(EXAMPLES / "arm_precise.toml", tmp_path,
                       set={"move.t0": "0.2", "move.t_after": "0.3", "move.dt": "0.002"})
    rc, out, err = run(["arm", "solve", config, "--out", tmp_path / "o", "--no-figures", "--quiet",
                        "--no-refine"], capsys)
    assert rc == 0, err
    s = strict_json((tmp_path / "o" / "summary.json").read_text())
    assert s["refinement"]["iterations"] == 0 and s["refinement"]["stopped"] == "measured only"
    assert s["verified"]["model"] == "exact" and s["verified"]["tip_error_max_m"] > 0


@pytest.mark.slow
def test_refinement_holds_a_fast_move_that_bends_link_1_by_a_tenth(tmp_path, capsys):
    """The paper move in 0.6 s: link 1 bends by about 12 % of its length, where the reduced
    model's tip is ~0.1 mm from the exact one; the refined torques meet the 20 µm tolerance."""
    config = edit_toml(EXAMPLES / "arm_precise.toml", tmp_path, set={"move.duration": "0.6"})
    rc, out, err = run(["arm", "solve", config, "--out", tmp_path / "o", "--no-figures", "--quiet"], capsys)
    assert rc == 0, err
    s = strict_json((tmp_path / "o" / "summary.json").read_text())
    assert max(s["max_link_deflection_ratio"]) > 0.10
    assert s["refinement"]["history"][0]["verified_tip_error_max_m"] > 20e-6 >= s["verified"]["tip_error_max_m"]
