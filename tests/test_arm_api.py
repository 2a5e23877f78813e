"""The arm's Python API: the loader's domain objects, the problem → method → result path, the
method registry and its protocol, and result objects that write exactly what the CLI writes."""

from __future__ import annotations

import csv
import importlib
from pathlib import Path

import numpy as np
import pytest
from cli_support import edit_toml, run

import flexmotion.arm as arm
from flexmotion.arm import (
    METHODS,
    ArmCase,
    ArmModel,
    ArmOptions,
    ArmProblem,
    DirectOptions,
    LinkSpec,
    Move,
    OCPMethod,
    ShootingOptions,
    SolveSettings,
    StraightPath,
    VerifySettings,
    Weights,
)
from flexmotion.arm.ocp import OCPSolution
from flexmotion.errors import InputError
from flexmotion.io.arm_config import load_arm, load_torques
from flexmotion.plots.arm_ocp import FIGURES

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "arm_paper.toml"
FAST = {"links.1.elements": "4", "links.2.elements": "4", "move.t0": "0.2", "move.duration": "0.6",
        "move.t_after": "0.3", "move.dt": "0.005"}


def header(path: Path) -> list[str]:
    with open(path, newline="") as f:
        return next(row for row in csv.reader(f) if not row[0].startswith("#"))


@pytest.fixture(scope="module")
def paper(tmp_path_factory):
    """The paper's example, coarse and short: the file, its case, the pipeline's result and the
    CLI's output folder of the same file."""
    tmp = tmp_path_factory.mktemp("api")
    cfg = edit_toml(EXAMPLE, tmp, set=FAST)
    from flexmotion.cli import main
    assert main(["arm", "solve", str(cfg), "--out", str(tmp / "cli"), "--quiet"]) == 0
    case = load_arm(cfg)
    return cfg, case, case.solve(), tmp


def test_the_public_names_are_exported():
    assert {"ArmCase", "ArmProblem", "solve", "solve_verified", "METHODS", "SolveResult", "SimulationResult",
            "ExactArm", "rigid_torques", "rigid_ik", "straight_line"} <= set(arm.__all__)
    assert all(hasattr(arm, name) for name in arm.__all__)
    modules = ("case", "problem", "methods", "inverse_dynamics", "simulation", "rigid", "verify", "refine", "model")
    for module in modules:
        assert importlib.import_module(f"flexmotion.arm.{module}").__all__


def test_library_default_static_shapes_are_the_configurations():
    from flexmotion.io.arm_config import ModelConfig
    assert ArmOptions().static_shapes == tuple(ModelConfig().static_shapes) == ("tip_force", "tip_moment", "uniform")


def test_the_loader_returns_domain_objects_equal_to_a_hand_built_case(paper):
    cfg, case, _, _ = paper
    assert isinstance(case, ArmCase) and case.source == str(cfg) and case.q0 is None
    links = [LinkSpec(0.75, 1.2e-4, 1.6e-10, 7800.0, 2.1e11, 2.0, 8.0e-4, 0.5, 2.0e-4, n_elements=4, n_modes=2),
             LinkSpec(0.75, 0.9e-4, 0.675e-10, 7800.0, 2.1e11, 0.5, 2.0e-4, 0.5, 2.0e-4, n_elements=4, n_modes=1)]
    options = ArmOptions(damping_ratio=case.model.options.damping_ratio, static_shapes=())
    assert case.model.links == links and case.model.options == options
    path = StraightPath((0.9, 0.3), (0.9, 0.8), 0.2, 0.6)
    hand = ArmCase(ArmModel(links, options), case.title, Move(path, np.linspace(0.0, 1.1, 221), (-0.5, 1.8)),
                   settings=SolveSettings(Weights((1e3, 1e3), (1e3, 1e3), (1.0, 1.0)), "direct",
                                          {"direct": DirectOptions(), "shooting": ShootingOptions()},
                                          None, VerifySettings()))
    assert hand.settings == case.settings and hand.move.ik_guess == case.move.ik_guess
    np.testing.assert_array_equal(hand.move.t, case.move.t)
    for a, b in zip(hand.move.path(case.move.t), case.move.path(case.move.t)):
        np.testing.assert_array_equal(a, b)
    # no configuration object anywhere in the case or its problem
    problem = case.problem()
    fields = (*vars(case).values(), *vars(problem).values())
    assert not any(type(v).__module__.startswith("flexmotion.io") for v in fields)
    np.testing.assert_array_equal(hand.rigid_torques().tau, case.rigid_torques().tau)


def test_the_registry_holds_both_methods_behind_one_protocol(paper):
    """Each method, built from (ocp, options), solves cold and then warm from its own solution
    in at most 2 iterations; both reach the same optimum."""
    _, case, _, _ = paper
    problem = case.problem()
    assert set(METHODS) == {"direct", "shooting"}
    costs = {}
    for name, cls in METHODS.items():
        method = cls(problem.ocp(), problem.options_for(name))
        assert isinstance(method, OCPMethod) and method.name == name
        cold = method.solve()
        assert isinstance(cold, OCPSolution) and cold.converged, cold.status
        warm = method.solve(cold)
        assert warm.converged and warm.iterations <= 2, (name, warm.iterations)
        costs[name] = warm.cost
    assert costs["shooting"] == pytest.approx(costs["direct"], rel=1e-4)


def test_solve_then_verify_gives_the_pipelines_verified_figure(paper):
    _, case, pipeline, _ = paper
    result = arm.solve(case.problem(), "direct")
    assert result.verification is None and "verified" not in result.summary()
    verification = result.verify()
    assert verification.tip_error_max_m == pipeline.summary()["verified"]["tip_error_max_m"]
    assert result.summary()["verified"] == pipeline.summary()["verified"]
    np.testing.assert_array_equal(result.histories["tau"], pipeline.histories["tau"])


def test_refine_to_a_tolerance_returns_the_refined_result_with_its_history(paper):
    _, case, pipeline, _ = paper
    with pytest.raises(arm.RefineError):
        pipeline.refine()                       # the example's weights are given: no tolerance
    verified = pipeline.summary()["verified"]["tip_error_max_m"]
    refined = pipeline.refine(verified / 2)
    r = refined.summary()["refinement"]
    assert r["tolerance_m"] == verified / 2 and r["history"][0]["verified_tip_error_max_m"] == verified
    assert refined.summary()["verified"]["tip_error_max_m"] == min(s["verified_tip_error_max_m"] for s in r["history"])


def test_to_frame_columns_are_the_csv_columns_with_units(paper):
    _, case, result, tmp = paper
    frame = result.to_frame()
    assert list(frame.columns) == header(tmp / "cli" / "trajectory.csv")
    assert list(frame.columns)[:3] == ["t_s", "q1_rad", "q2_rad"] and "desired_tip_x_m" in frame.columns
    assert {"e1_m", "tau1_Nm", "ddq2_rad_s2", "tip_y_m"} <= set(frame.columns)
    np.testing.assert_allclose(frame["tau1_Nm"], result.histories["tau"][:, 0], rtol=0, atol=0)
    rigid = case.rigid_torques()
    assert list(rigid.to_frame().columns[[0, -1]]) == ["t_s", "tau2_Nm"]
    sim = case.simulate(rigid, t_end=0.05)
    assert list(sim.to_frame().columns) == sim.columns()[0] == ["t_s", "q1_rad", "q2_rad", "dq1_rad_s", "dq2_rad_s",
                                                                  "e1_m", "e2_m", "e3_m", "tip_x_m", "tip_y_m"]


def test_save_writes_what_the_cli_writes(paper, capsys):
    cfg, case, result, tmp = paper
    written = result.save(tmp / "lib")
    cli = {p.name for p in (tmp / "cli").iterdir()}
    assert {p.name for p in written} == cli - {"run.json"} == {"trajectory.csv", "summary.json"} | {
        f + ".png" for f in FIGURES}
    assert (tmp / "lib" / "trajectory.csv").read_bytes() == (tmp / "cli" / "trajectory.csv").read_bytes()
    # the command says what it wrote
    rc, out, err = run(["arm", "solve", cfg, "--out", tmp / "again", "--quiet"], capsys)
    assert rc == 0 and f"wrote 12 files to {tmp / 'again'}: trajectory.csv, summary.json, run.json and 9 figures" in out


def test_simulation_and_rigid_torques_save_what_the_cli_writes(paper, tmp_path, capsys):
    cfg, case, _, _ = paper
    rigid = case.rigid_torques()
    rigid.save(tmp_path / "lib.csv")
    rc, out, err = run(["arm", "rigid-torques", cfg, "--out", tmp_path / "cli.csv"], capsys)
    assert rc == 0 and (tmp_path / "lib.csv").read_bytes() == (tmp_path / "cli.csv").read_bytes()
    sim = case.simulate(rigid, t_end=0.1)
    names = {p.name for p in sim.save(tmp_path / "sim")}
    rc, out, err = run(["arm", "simulate", cfg, "--torques", tmp_path / "cli.csv", "--out", tmp_path / "sim_cli",
                        "--t-end", "0.1"], capsys)
    assert rc == 0 and names == {p.name for p in (tmp_path / "sim_cli").iterdir()} - {"run.json"}
    assert (tmp_path / "sim" / "sim.csv").read_bytes() == (tmp_path / "sim_cli" / "sim.csv").read_bytes()


@pytest.mark.parametrize("head", ["t_s,tau1_Nm,tau2_Nm", "t,tau1,tau2"])
def test_load_torques_reads_the_new_and_the_old_header(tmp_path, head):
    path = tmp_path / "tau.csv"
    path.write_text(f"{head}\n0,1,2\n0.5,3,4\n")
    t, tau = load_torques(path, 2)
    np.testing.assert_array_equal(t, [0.0, 0.5])
    np.testing.assert_array_equal(tau, [[1.0, 2.0], [3.0, 4.0]])


def test_a_problem_needs_a_known_method(paper):
    _, case, _, _ = paper
    with pytest.raises(InputError, match=r"^method: must be one of direct, shooting \(got 'newton'\)$"):
        ArmProblem(case.model, case.move.path, case.settings.weights, case.move.t, case.move.ik_guess, method="newton")
