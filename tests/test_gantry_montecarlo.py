"""The gantry tolerance Monte Carlo (issue 12, section 1): the [tolerances] table and its
refusals, the reproducibility of the samples, the distributions, the per-sample model against
the library's own design and simulation calls, the Wilson interval, the sensitivity ranking
and a sample whose loop is unstable."""

import json
import math
import pickle
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binomtest, truncnorm

from flexmotion import InputError
from flexmotion.gantry import study as design_study
from flexmotion.gantry.design import worst_over_travel
from flexmotion.gantry.montecarlo import (
    MonteCarloStudy,
    fundamental_hz,
    run_montecarlo,
    sample_uniforms,
    wilson_interval,
)
from flexmotion.gantry.tolerances import Normal, Uniform, make_tolerance
from flexmotion.io.gantry_config import load_gantry
from flexmotion.io.writers import dumps

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "gantry_chip_mounter_tolerances.toml"
BASE = (ROOT / "examples" / "gantry_chip_mounter.toml").read_text()
LINEAR = (ROOT / "examples" / "gantry_chip_mounter_linear.toml").read_text()


@pytest.fixture(scope="module")
def case():
    return load_gantry(EXAMPLE)


def write(tmp_path, tolerances: str, base: str = BASE) -> Path:
    f = tmp_path / "g.toml"
    f.write_text(base + "\n[tolerances]\n" + tolerances + "\n")
    return f


def study_of(case, specs: dict, n: int = 10, seed: int = 3, chunk: int = 5) -> MonteCarloStudy:
    tols = tuple(make_tolerance(k, v, case) for k, v in specs.items())
    return MonteCarloStudy(case, tols, n, seed, chunk)


# --- the table -----------------------------------------------------------------------------

def test_the_example_loads_its_tolerances(case):
    names = [t.parameter for t in case.tolerances]
    assert names[:3] == ["beam.EI", "beam.mass_per_length", "beta"]
    ei = case.tolerances[0].distribution
    assert isinstance(ei, Normal) and ei.mean == case.gantry.EI and ei.sd == pytest.approx(0.03 * case.gantry.EI)
    assert isinstance(case.tolerances[3].distribution, Uniform)
    # everything but the tolerances is the shipped example
    base = load_gantry(ROOT / "examples" / "gantry_chip_mounter.toml")
    assert case.gantry == base.gantry and case.dynamics == base.dynamics and case.beta == base.beta


def test_quoted_dotted_and_nested_keys_are_the_same(tmp_path):
    spec = '{ distribution = "normal", relative_sd = 0.05 }'
    forms = [f'"beam.EI" = {spec}', f"beam.EI = {spec}", f"[tolerances.beam]\nEI = {spec}"]
    got = []
    for form in forms:
        f = tmp_path / "g.toml"
        f.write_text(BASE + ("\n" if form.startswith("[") else "\n[tolerances]\n") + form + "\n")
        got.append(load_gantry(f).tolerances)
    assert got[0] == got[1] == got[2] and got[0][0].parameter == "beam.EI"


REFUSALS = [
    ('"beam.stiffness" = { distribution = "normal", relative_sd = 0.1 }',
     r"tolerances\.beam\.stiffness: unknown parameter"),
    ('"servo.gain_scale.2" = { distribution = "normal", relative_sd = 0.05 }',
     r"tolerances\.servo\.gain_scale\.2: unknown parameter \(did you mean mismatch\.gain_scale\.2\?\)"),
    ('"beam.EI" = { distribution = "normal", relative_sd = -0.1 }',
     r"tolerances\.beam\.EI\.relative_sd: Input should be greater than or equal to 0 \(got -0\.1\)"),
    ('"mismatch.encoder_offset.2" = { distribution = "normal", sd = -1e-6 }',
     r"tolerances\.mismatch\.encoder_offset\.2\.sd: Input should be greater than or equal to 0"),
    ('"head.mass" = { distribution = "uniform", low = 2.1, high = 1.9 }',
     r"tolerances\.head\.mass\.low: must be less than high \(got low 2\.1, high 1\.9\)"),
    ('"head.mass" = { distribution = "uniform", low = 2.0, high = 2.0 }', r"tolerances\.head\.mass\.low: must be less"),
    ('"head.mass" = { distribution = "uniform", low = -1.0, high = 21.0 }',
     r"tolerances\.head\.mass\.low: -1 is outside the physical bounds \(head\.mass must be >= 0 kg\)"),
    ('"mismatch.gain_scale.2" = { distribution = "uniform", low = 0.0, high = 1.0 }',
     r"tolerances\.mismatch\.gain_scale\.2\.low: 0 is outside the physical bounds"),
    ('"head.position" = { distribution = "uniform", low = 0.5, high = 1.2 }',
     r"tolerances\.head\.position\.high: 1\.2 is outside the physical bounds \(head\.position must be <= 1\)"),
    # a normal on a positive quantity that puts more than 1e-6 below zero, untruncated
    ('"beam.EI" = { distribution = "normal", relative_sd = 0.3 }',
     r"tolerances\.beam\.EI: a normal of mean .* puts a probability of 0\.000429 below 0 .*give truncate"),
    ('"mismatch.command_delay.2" = { distribution = "normal", sd = 1e-4 }',
     r"tolerances\.mismatch\.command_delay\.2: a normal of mean 0 .* below 0 s"),
    ('"beta" = { distribution = "normal", relative_sd = 0.5, truncate = [-0.1, 2.0] }',
     r"tolerances\.beta\.truncate: -0\.1 is outside the physical bounds \(beta must be >= 0\)"),
    ('"beam.EI" = { distribution = "normal", relative_sd = 0.3, truncate = [0.0, 1e6] }',
     r"tolerances\.beam\.EI\.truncate: 0 is outside the physical bounds \(beam\.EI must be > 0 N m\^2\)"),
    ('"beta" = { distribution = "normal", sd = 0.01, truncate = [2.0, 1.0] }',
     r"tolerances\.beta\.truncate: the lower end must be less than the upper"),
    ('"beta" = { distribution = "normal", sd = 0.01, truncate = [5.0, 6.0] }',
     r"tolerances\.beta\.truncate: \[5, 6\] keeps only 0 of the normal's probability"),
    ('"mismatch.encoder_offset.1" = { distribution = "normal", relative_sd = 0.1 }',
     r"tolerances\.mismatch\.encoder_offset\.1\.relative_sd: the nominal .* is 0.*give sd \[m\]"),
    ('"beam.EI" = { distribution = "normal", sd = 1.0, relative_sd = 0.1 }',
     r"tolerances\.beam\.EI: a normal distribution needs sd or relative_sd \(one of them\)"),
    ('"beam.EI" = { distribution = "normal" }', r"tolerances\.beam\.EI: a normal distribution needs sd or"),
    ('"head.mass" = { distribution = "normal", sd = 0.1, low = 1.0 }',
     r"tolerances\.head\.mass: low is not used by a normal distribution"),
    ('"head.mass" = { distribution = "uniform", low = 19.0, high = 21.0, sd = 0.1 }',
     r"tolerances\.head\.mass: sd is not used by a uniform distribution"),
    ('"head.mass" = { distribution = "uniform", low = 19.0 }', r"tolerances\.head\.mass: high is required"),
    ('"head.mass" = { distribution = "lognormal", sd = 0.1 }',
     r"tolerances\.head\.mass\.distribution: Input should be"),
    ('"head.mass" = { distribution = "normal", sd = 0.1, width = 2 }', r"tolerances\.head\.mass\.width: unknown key"),
    ('"head.mass" = 20.0', r"tolerances\.head\.mass: must be a table"),
    ('"beam.EI" = { distribution = "normal", sd = 1.0 }\nbeam.EI = { distribution = "normal", sd = 2.0 }',
     r"not valid TOML|tolerances\.beam\.EI: given twice"),
]


@pytest.mark.parametrize("text, message", REFUSALS, ids=[m[:40] for _, m in REFUSALS])
def test_the_loader_refuses_with_one_line_naming_the_key(tmp_path, text, message):
    with pytest.raises(InputError) as err:
        load_gantry(write(tmp_path, text))
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(str(tmp_path / "g.toml") + ": ")
    assert re.search(message, msg), msg


def test_a_direct_drive_has_no_screw_to_vary(tmp_path):
    with pytest.raises(InputError, match=r"tolerances\.drive\.stiffness: the drive is direct"):
        load_gantry(write(tmp_path, '"drive.stiffness" = { distribution = "normal", relative_sd = 0.1, '
                                    'truncate = [1e7, 1e9] }', LINEAR))


def test_tolerances_need_the_move_and_its_beta(tmp_path):
    no_move = BASE.split("# === The gantry in time")[0]
    with pytest.raises(InputError, match=r"drive: required table is missing \(needed by \[tolerances\]"):
        load_gantry(write(tmp_path, '"head.mass" = { distribution = "uniform", low = 19.0, high = 21.0 }', no_move))
    no_beta = BASE.replace("beta = 0.95  ", "# beta = 0.95")
    with pytest.raises(InputError, match=r"dynamics\.beta: required by \[tolerances\]"):
        load_gantry(write(tmp_path, '"head.mass" = { distribution = "uniform", low = 19.0, high = 21.0 }', no_beta))


# --- reproducibility -----------------------------------------------------------------------

def test_sample_i_depends_on_the_seed_and_i_alone(case):
    s = study_of(case, {"beam.EI": {"distribution": "normal", "relative_sd": 0.03}})
    rng = np.random.default_rng(np.random.SeedSequence(3, spawn_key=(7,)))
    u = (rng.integers(0, 2**53, size=1, dtype=np.int64) + 0.5) / 2.0**53
    assert s.values(7) == [s.tolerances[0].value(float(u[0]))]
    assert np.array_equal(sample_uniforms(3, 7, 1), u)
    other = MonteCarloStudy(case, s.tolerances, 1000, 3, 17)      # n and chunking do not matter
    assert other.values(7) == s.values(7)
    assert s.values(7) != s.values(8)
    assert study_of(case, {"beam.EI": {"distribution": "normal", "relative_sd": 0.03}}, seed=4).values(7) != s.values(7)


def test_chunks_give_the_same_rows(case):
    s = study_of(case, {"beta": {"distribution": "uniform", "low": 0.85, "high": 1.05},
                        "mismatch.encoder_offset.2": {"distribution": "normal", "sd": 2e-6}}, n=10)
    whole = s.run_chunk(0, 10)
    parts = pd.concat([s.run_chunk(5, 10), s.run_chunk(0, 5)]).sort_values("sample").reset_index(drop=True)
    pd.testing.assert_frame_equal(whole, parts, check_exact=True)
    assert list(whole.columns) == s.columns and whole.columns[0] == "sample"
    assert list(s.run_chunk(3, 3).dtypes) == list(whole.dtypes)       # an empty chunk has the same dtypes
    again = pickle.loads(pickle.dumps(s))                             # what an engine ships to a worker
    assert again.fingerprint() == s.fingerprint()
    pd.testing.assert_frame_equal(again.run_chunk(2, 4), whole.iloc[2:4].reset_index(drop=True), check_exact=True)


def test_the_fingerprint_follows_what_changes_the_results(case):
    spec = {"beam.EI": {"distribution": "normal", "relative_sd": 0.03}}
    s = study_of(case, spec)
    assert re.fullmatch(r"[0-9a-f]{64}", s.fingerprint())
    assert study_of(case, spec).fingerprint() == s.fingerprint()
    changed = [study_of(case, spec, seed=4), study_of(case, spec, n=11), study_of(case, spec, chunk=6),
               study_of(case, {"beam.EI": {"distribution": "normal", "relative_sd": 0.031}})]
    import dataclasses
    stiffer = dataclasses.replace(case, beta=0.96)
    changed.append(MonteCarloStudy(stiffer, s.tolerances, s.n_items, s.seed, s.chunk_size))
    assert len({c.fingerprint() for c in changed} | {s.fingerprint()}) == len(changed) + 1
    renamed = dataclasses.replace(case, title="another title")      # the title does not change the numbers
    assert MonteCarloStudy(renamed, s.tolerances, 10, 3, 5).fingerprint() == s.fingerprint()


# --- the distributions -----------------------------------------------------------------------

def draws(case, spec: dict, n: int = 2000) -> np.ndarray:
    s = study_of(case, spec, n=n)
    return np.array([s.values(i)[0] for i in range(n)])


@pytest.mark.parametrize("spec, mean, sd", [
    ({"distribution": "normal", "relative_sd": 0.03}, 714381.8640368738, 0.03 * 714381.8640368738),
    ({"distribution": "normal", "mean": 7e5, "sd": 1e4}, 7e5, 1e4),
    ({"distribution": "uniform", "low": 6e5, "high": 8e5}, 7e5, 2e5 / math.sqrt(12)),
    # truncated: the moments of scipy's truncnorm
    ({"distribution": "normal", "relative_sd": 0.3, "truncate": [5e5, 9e5]},
     *(lambda m, s: (float(truncnorm.mean((5e5 - m) / s, (9e5 - m) / s, m, s)),
                     float(truncnorm.std((5e5 - m) / s, (9e5 - m) / s, m, s))))(714381.8640368738,
                                                                                0.3 * 714381.8640368738)),
    # entirely in the upper tail (mirrored sampling)
    ({"distribution": "normal", "mean": 7e5, "sd": 1e4, "truncate": [7.3e5, 7.6e5]},
     float(truncnorm.mean(3, 6, 7e5, 1e4)), float(truncnorm.std(3, 6, 7e5, 1e4))),
])
def test_draws_have_their_distribution(case, spec, mean, sd):
    """Sample mean within 5 standard errors (sd/√n) of the mean; sample sd within 5 standard
    errors of the sd (≈ sd/√(2n) for a normal, sd √((κ − 1)/4n) with κ ≤ 3 for the others, so
    5 sd/√n bounds it); every draw inside the bounds."""
    x = draws(case, {"beam.EI": spec})
    n = x.size
    assert abs(x.mean() - mean) < 5 * sd / math.sqrt(n)
    assert abs(x.std(ddof=1) - sd) < 5 * sd / math.sqrt(n)
    lo, hi = spec.get("truncate", [spec.get("low", 0.0), spec.get("high", math.inf)])
    assert x.min() >= lo and x.max() <= hi


def test_a_zero_spread_is_the_nominal(case):
    assert draws(case, {"beam.EI": {"distribution": "normal", "sd": 0.0}}, 5).tolist() == [case.gantry.EI] * 5


# --- the model of one sample against the library's own calls --------------------------------------

def test_a_zero_spread_tolerance_reproduces_the_nominal_design_and_simulation(case):
    s = study_of(case, {"beam.EI": {"distribution": "normal", "sd": 0.0},
                        "beta": {"distribution": "normal", "sd": 0.0}}, n=1)
    row = s.run_chunk(0, 1).iloc[0]
    beta = case.beta
    assert row["beam_EI_Nm2"] == case.gantry.EI and row["beta"] == beta and row["beta_effective"] == beta
    sim = case.simulate(beta).summary()
    for k in ("peak_head_error_m", "settling_time_s", "peak_joint_moment_Nm", "peak_sync_error_m",
              "peak_driving_force_difference_N"):
        assert row[k] == sim[k], k
    point, _ = design_study.evaluate(case.gantry, beta, case.requirements)
    assert row["head_error_cf_m"] == point.head_error_cf
    assert row["joint_torque_cf_Nm"] == point.joint_torque_cf
    assert row["joint_stiffness_Nm_rad"] == point.joint_stiffness
    # exact (dynamic stiffness) against the design's 100-element FE at its worst head position
    assert row["fundamental_hz"] == pytest.approx(point.frequencies_fe_hz[0], rel=1e-7)
    assert row["no_self_locking"] == (not point.driving["self_locking"]) and row["failure"] == ""
    req = case.requirements
    assert row["meets_head_error"] == (point.head_error_cf <= req.head_error_limit)
    assert row["meets_torque"] == (point.joint_torque_cf <= req.torque_limit)
    assert row["meets_peak_head_error"] == (sim["peak_head_error_m"] <= req.head_error_limit)


@pytest.mark.parametrize("beta, head_mass, travel", [(0.0, 20.0, (0.0, 1.0)), (0.95, 20.0, (0.0, 1.0)),
                                                     (20.0, 200.0, (0.1, 0.9)), (1.0, 20.0, (0.0, 0.35)),
                                                     (math.inf, 5.0, (0.6, 1.0))])
def test_the_worst_head_position_of_the_fundamental_is_nearest_midspan(case, beta, head_mass, travel):
    """The search over the travel (FE, as the design procedure) finds no lower fundamental
    than :func:`fundamental_hz` at the travel point nearest midspan."""
    import dataclasses

    from flexmotion.gantry import fe
    g = dataclasses.replace(case.gantry, head_mass=head_mass, travel=travel)
    searched = worst_over_travel(lambda x: float(fe.frequencies(g.beam, beta, g.head_mass, x, 1, 60)[0]),
                                 g, False, 21, False)[0]
    assert fundamental_hz(g, beta) == pytest.approx(searched, rel=1e-6)


def test_an_unstable_loop_is_a_failure_row_not_an_exception(case):
    s = study_of(case, {"mismatch.gain_scale.2": {"distribution": "uniform", "low": 99.0, "high": 100.0}}, n=2)
    table = s.run_chunk(0, 2)
    for _, row in table.iterrows():
        assert "simulation: DynamicsError: the closed loop is unstable" in row["failure"]
        assert all(math.isnan(row[k]) for k in ("peak_head_error_m", "settling_time_s", "peak_joint_moment_Nm"))
        assert np.isfinite(row["head_error_cf_m"]) and row["meets_bandwidth"]       # the closed forms still hold
        assert not row["meets_peak_head_error"] and not row["no_self_locking"] and not row["meets_all"]
    summary = run_montecarlo(s).summary()
    assert summary["n_failures"] == 2 and summary["yield"]["meets_all"]["passed"] == 0
    dumps(summary)      # JSON without NaN


# --- statistics --------------------------------------------------------------------------------------

@pytest.mark.parametrize("k, n", [(0, 10), (3, 10), (10, 10), (187, 200), (1, 1), (500, 1000)])
def test_the_wilson_interval_is_scipys(k, n):
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-12)


def test_the_wilson_interval_at_zero_successes():
    """k = 0: the interval is [0, z²/(n + z²)] (the centre and the half-width are equal)."""
    z = 1.959963984540054
    for n in (1, 10, 400):
        lo, hi = wilson_interval(0, n)
        assert lo == 0.0 and hi == pytest.approx(z * z / (n + z * z), rel=1e-14)
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_one_varied_tolerance_ranks_first_with_the_right_sign(case):
    s = study_of(case, {"beam.mass_per_length": {"distribution": "normal", "sd": 0.0},
                        "beta": {"distribution": "uniform", "low": 0.6, "high": 1.4}}, n=24, chunk=12)
    res = run_montecarlo(s)
    sm = res.summary()
    rho = sm["sensitivity"]["rho"]["beta"]
    # stiffer joints: a smaller head error (closed form and simulated), a larger joint torque
    assert rho["head_error_cf_m"] == pytest.approx(-1.0)
    assert rho["joint_torque_cf_Nm"] == pytest.approx(1.0)
    assert rho["peak_head_error_m"] < -0.9 and rho["fundamental_hz"] == pytest.approx(1.0)
    assert sm["sensitivity"]["rho"]["beam_mass_per_length_kg_m"]["head_error_cf_m"] is None   # no spread
    for ranked in (sm["sensitivity"]["ranking"]["most_failed"]["ranked"], sm["sensitivity"]["ranking"]["worst_margin"]):
        assert ranked[0]["parameter"] == "beta"
    # head error fails at low beta, torque at high beta: neither yield is 0 or 1
    y = sm["yield"]
    assert 0 < y["meets_head_error"]["passed"] < 24 and 0 < y["meets_torque"]["passed"] < 24
    assert y["meets_all"]["passed"] == int(res.table["meets_all"].sum())
    json.loads(dumps(sm))


@pytest.mark.slow
def test_save_writes_everything_and_keeps_a_table_already_there(case, tmp_path):
    s = study_of(case, {"beta": {"distribution": "uniform", "low": 0.8, "high": 1.1},
                        "head.mass": {"distribution": "uniform", "low": 19.0, "high": 21.0}}, n=12, chunk=6)
    res = run_montecarlo(s)
    figs = res.plot()
    assert {"histograms", "yield_by_tolerance", "scatter_1", "scatter_2"} <= set(figs)
    out = tmp_path / "mc"
    names = {p.name for p in res.save(out)}
    assert {"summary.json", "report.md", "montecarlo.parquet", "run.json", "histograms.png"} <= names
    pd.testing.assert_frame_equal(pd.read_parquet(out / "montecarlo.parquet"), res.to_frame(), check_exact=True)
    summary = json.loads((out / "summary.json").read_text())
    assert summary["yield"]["meets_all"]["n"] == 12 and summary["fingerprint"] == s.fingerprint()
    report = (out / "report.md").read_text()
    assert "| meets_all" in report and "Wilson" in report and "![histograms](histograms.png)" in report
    (out / "montecarlo.parquet").write_bytes(b"engine's table")
    assert "montecarlo.parquet" not in {p.name for p in res.save(out)}
    assert (out / "montecarlo.parquet").read_bytes() == b"engine's table"


def test_histogram_edges_of_values_equal_to_round_off():
    """Found on the linear-motor example with β not sampled: the joint stiffness 6 EI_nom β/l is
    the same number to round-off in every sample, and equal bins could not split its range."""
    from flexmotion.plots.montecarlo import histogram_edges
    v = 3363878.9918557922 + np.array([0.0, 4.656612873077393e-10, 0.0])
    edges = histogram_edges(v, 5)
    assert edges.size == 2 and edges[0] < v.min() and v.max() < edges[1]
    counts, _ = np.histogram(v, bins=edges)
    assert counts.tolist() == [3]
    spread = np.array([1.0, 2.0, 3.0])
    np.testing.assert_array_equal(histogram_edges(spread, 4), np.histogram_bin_edges(spread, 4))
