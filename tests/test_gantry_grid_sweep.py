"""``gantry sweep`` on the study engine (issue 12, Sec. 2): GridSweepStudy over several axes.
The expected rows come from independent paths: ``beta_sweep`` (the one-axis sweep, one process,
a shared Preparation) and ``GantryCase.simulate`` of a case edited by hand; the bytes of the
engine's table must not depend on the number of workers."""

from __future__ import annotations

import math
import pickle
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from cli_support import assert_bad_input, run, strict_json
from gantry_dynamics_support import EXAMPLE

from flexmotion.errors import InputError
from flexmotion.gantry.grid_sweep import GridSweepStudy, grid_axes, parse_axis
from flexmotion.gantry.sweep import beta_sweep
from flexmotion.io.gantry_config import load_gantry
from flexmotion.studies import run_study

OUTPUTS = ("peak_head_error_m", "settling_time_s", "peak_joint_moment_Nm", "peak_sync_error_m",
           "peak_driving_force_difference_N")


@pytest.fixture(scope="module")
def case():
    return load_gantry(EXAMPLE)


def test_one_beta_axis_on_the_engine_is_beta_sweep(case, tmp_path):
    betas = (0.3, 1.0, 4.0)
    study = GridSweepStudy(case, (("beta", betas),), chunk_size=2, closed_forms=False)
    table = run_study(study, tmp_path, workers=0).table()
    ref = beta_sweep(case.dynamics, betas)
    assert list(table["sample"]) == [0, 1, 2]
    assert list(table["beta"]) == list(betas)
    for k, row in enumerate(ref.rows):
        for col in OUTPUTS:
            expected = math.nan if row[col] is None else row[col]
            assert table[col][k] == pytest.approx(expected, rel=1e-12, abs=0.0, nan_ok=True), (k, col)
    assert (table["failure"] == "").all()


def test_two_axes_row_is_the_case_simulated_by_hand(case):
    betas, xis = (0.5, 2.0), (0.25, 0.4, 0.5)
    study = GridSweepStudy(case, (("beta", betas), ("head.position", xis)), chunk_size=4)
    assert study.n_items == 6 and study.shape == (2, 3)
    i, j = 1, 2
    sample = i * len(xis) + j                  # C order: the last axis fastest
    row = study.run_chunk(sample, sample + 1).iloc[0]
    assert (row["beta"], row["head_position"]) == (betas[i], xis[j])
    edited = replace(case, dynamics=replace(case.dynamics, move=replace(case.dynamics.move, head_xi=xis[j])))
    s = edited.simulate(betas[i]).summary()
    assert row["peak_head_error_m"] == pytest.approx(s["peak_head_error_m"], rel=1e-12)
    assert row["peak_joint_moment_Nm"] == pytest.approx(s["peak_joint_moment_Nm"], rel=1e-12)
    assert row["peak_sync_error_m"] == pytest.approx(s["peak_sync_error_m"], rel=1e-12)
    assert row["settling_time_s"] == pytest.approx(s["settling_time_s"], rel=1e-12)
    assert row["peak_driving_force_difference_N"] == pytest.approx(s["peak_driving_force_difference_N"], rel=1e-12)
    assert row["fundamental_hz"] > 0 and row["failure"] == ""
    pickle.loads(pickle.dumps(study))


def test_extra_axes_and_an_unstable_point_is_a_row(case):
    study = GridSweepStudy(case, (("mismatch.gain_scale.1", (1.0, 60.0)), ("move.max_acceleration", (20.0,)),
                                  ("requirements.bandwidth_hz", (1e4,))), closed_forms=True)
    table = study.run()
    assert list(table.columns[:4]) == ["sample", "gain_scale_1", "move_max_acceleration_m_s2",
                                       "requirements_bandwidth_hz"]
    assert not table["meets_bandwidth"].any()          # 10 kHz: nothing reaches it
    ok, bad = table.iloc[0], table.iloc[1]
    assert ok["failure"] == "" and np.isfinite(ok["peak_head_error_m"])
    # a 60x gain on one axis: the loop is unstable, a row with NaN and the reason, no crash
    assert "simulation: DynamicsError" in bad["failure"] and "unstable" in bad["failure"]
    assert math.isnan(bad["peak_head_error_m"]) and math.isnan(bad["settling_time_s"]) and not bad["meets_all"]
    assert np.isfinite(bad["fundamental_hz"])          # the closed forms still ran
    slower = study.point_case(0).dynamics.move.y
    assert slower.max_acceleration == 20.0


@pytest.mark.parametrize("axes, problem", [
    ((("bogus", (1.0,)),), "unknown parameter"),
    ((("beta", (1.0,)), ("beta", (2.0,))), "given twice"),
    ((("beta", tuple(np.linspace(0, 1, 1001))), ("head.position", tuple(np.linspace(0.2, 0.8, 1000)))),
     "more than 1000000 points"),
    ((("beta", (-1.0,)),), "outside the physical bounds"),
])
def test_bad_axes_are_one_line(case, axes, problem):
    with pytest.raises(InputError, match=problem) as info:
        grid_axes(case, axes)
    assert "--axis" in str(info.value) and "\n" not in str(info.value)


@pytest.mark.parametrize("text, problem", [("beta=1:2:0", "N must be in"), ("beta", "expected NAME=LO:HI:N"),
                                           ("head.position=0.5:0.2:3", "HI must be greater"),
                                           ("beam.EIx=1:2:3", "unknown parameter")])
def test_bad_axis_text(text, problem):
    with pytest.raises(InputError, match=problem):
        parse_axis(text)


def test_axis_spacing():
    assert parse_axis("beta=0.1:10:3")[1].tolist() == pytest.approx([0.1, 1.0, 10.0])
    assert parse_axis("head.position=0.2:0.6:3")[1].tolist() == pytest.approx([0.2, 0.4, 0.6])
    assert parse_axis("beam.EI=5e5:5e5:1")[1].tolist() == [5e5]


@pytest.mark.parametrize("extra, problem", [
    (["--axis", "nope=1:2:2"], "unknown parameter"),
    (["--axis", "head.position=0.3:0.5:0"], "N must be in"),
    (["--axis", "beta=0.5:1:2"], "given twice"),
    (["--axis", "head.position=0.2:0.8:1001", "--axis", "beam.EI=1e5:1e6:1000"], "more than 1000000"),
])
def test_cli_bad_axis(tmp_path, capsys, extra, problem):
    out = tmp_path / "o"
    rc, so, se = run(["gantry", "sweep", str(EXAMPLE), "--beta", "0.5:2:2", "--out", str(out), *extra], capsys)
    assert_bad_input(rc, so, se, names="--axis", problem=problem, out_dir=out)


def test_cli_axis_run_writes_the_files(tmp_path, capsys):
    out = tmp_path / "o"
    rc, so, se = run(["gantry", "sweep", str(EXAMPLE), "--beta", "0.5:2:2", "--axis", "head.position=0.3:0.5:2",
                      "--workers", "0", "--chunk-size", "3", "--out", str(out), "--quiet"], capsys)
    assert rc == 0, se
    table = pd.read_parquet(out / "sweep.parquet")
    assert list(table[["beta", "head_position"]].itertuples(index=False, name=None)) == [
        (0.5, 0.3), (0.5, 0.5), (2.0, 0.3), (2.0, 0.5)]
    js = strict_json((out / "sweep.json").read_text(encoding="utf-8"))
    assert js["shape"] == [2, 2] and js["n_points"] == 4 and [a["name"] for a in js["axes"]] == ["beta",
                                                                                                  "head.position"]
    best = js["best"]["peak_head_error_m"]
    assert best["value"] == table["peak_head_error_m"].min()
    assert (out / "sweep.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (out / "sweep.csv").exists()
    assert "in this process" in so and "sweep.parquet" in so


@pytest.mark.slow
def test_workers_0_and_2_write_the_same_bytes(tmp_path, capsys):
    argv = ["gantry", "sweep", str(EXAMPLE), "--axis", "beta=0.5:2:3", "--axis", "head.position=0.3:0.5:2",
            "--chunk-size", "2", "--quiet"]
    rc, _, se = run([*argv, "--workers", "0", "--out", str(tmp_path / "a")], capsys)
    assert rc == 0, se
    rc, so, se = run([*argv, "--workers", "2", "--out", str(tmp_path / "b")], capsys)
    assert rc == 0, se
    assert "on 2 workers" in so
    assert (tmp_path / "a" / "sweep.parquet").read_bytes() == (tmp_path / "b" / "sweep.parquet").read_bytes()
