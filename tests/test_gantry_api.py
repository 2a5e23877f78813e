"""The gantry as a library (issue 11): the loader's GantryCase against one built by hand from
domain objects, the result objects' frames against the files the command line writes, their
save() against the command line's folder, and the modes and error tables against what the
commands print and against independent values (the exact frequency equation, the limits
β = 0 and β → ∞)."""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pandas as pd
import pytest
from cli_support import edit_toml
from gantry_dynamics_support import EXAMPLE

import flexmotion.gantry as fg
from flexmotion.beam import Section
from flexmotion.cli import main
from flexmotion.errors import InputError
from flexmotion.gantry import closed_form as cf
from flexmotion.gantry.profiles import make_profile
from flexmotion.io.gantry_config import load_gantry
from flexmotion.io.gantry_output import error_map_text, mode_table_text
from flexmotion.io.writers import dumps, to_jsonable
from flexmotion.plots.gantry import DESIGN_FIGURES
from flexmotion.plots.gantry_dynamics import SIMULATION_FIGURES, SWEEP_FIGURES

PNG = b"\x89PNG\r\n\x1a\n"


def cli(argv) -> str:
    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        rc = main([str(a) for a in argv])
    assert rc == 0, se.getvalue()
    return so.getvalue()


def read_csv(path) -> pd.DataFrame:
    return pd.read_csv(path)


@pytest.fixture(scope="module")
def case():
    return load_gantry(EXAMPLE)


@pytest.fixture(scope="module")
def simulation(case):
    return case.simulate()


# --- the loader: the config translated in one place --------------------------------------------

def test_the_loaded_case_equals_one_built_by_hand(case):
    """The example file's numbers, put into the domain objects by hand (servo gains tuned by
    the library's tuned_servo), give the same case: the file's translation is the loader's
    alone."""
    g = fg.Gantry(fg.GantryBeam(1.2105003285994373, Section(EI=714381.8640368738, mass_per_length=29.52480002166973)),
                  20.0, 0.0, 0.03, (0.0, 1.0),
                  fg.Carriage(d=0.25, e=0.04, s=0.01, h=0.01, c=0.05, mu=0.01, K_c=20.0, lm_roll_capacity=200.0))
    req = fg.Requirements(bandwidth_hz=170.0, head_error_limit=60e-6, sync_error_normal=40e-6, acceleration=40.0,
                          mismatch_abnormal=200e-6, torque_limit=500.0)
    drive = fg.Drive(carriage_mass=12.0, kind="ball_screw", lead=0.02, rotor_inertia=3.2e-4, stiffness=1.0e8,
                     damping=2800.0, viscous_friction=50.0, feedback="dual")
    servo = fg.tuned_servo(g, drive, 1e4, bandwidth_hz=60.0, damping=0.7, integral_ratio=0.25,
                           derivative_filter_hz=1500.0, delay_samples=1)
    move = fg.Move(make_profile("s_curve", 0.49, 2.0, 40.0, 8000.0), head_xi=0.3, t_after=0.1)
    setup = fg.DynamicSetup(g, drive, servo, move, fg.Mismatch(gain_scale=(1.0, 0.9), friction_scale=(1.0, 1.2)),
                            fg.DynamicsOptions(n_elements=12, damping_ratio=0.02))
    by_hand = fg.GantryCase(case.title, g, req, case.analysis, setup, beta=0.95, reference=case.reference)
    assert by_hand.gantry == case.gantry and by_hand.requirements == case.requirements
    assert by_hand.dynamics.servo == case.dynamics.servo
    assert by_hand == case
    assert case.source == EXAMPLE and case.inputs["dynamics"]["beta"] == 0.95
    assert case.analysis == fg.AnalysisOptions(betas=case.analysis.betas)   # the file's defaults


def test_tuned_servo_places_the_rigid_axis_poles(case):
    """The tuned gains give the rigid mass each axis carries the designed poles: ω = 2π·60 Hz,
    ζ = 0.7 (roots of m s³ + K_d s² + K_p s + K_i)."""
    d = case.dynamics
    m = d.drive.moving_mass + 0.5 * (case.gantry.beam.mass_per_length * case.gantry.length + case.gantry.head_mass)
    poles = fg.servo.rigid_axis_poles(m, d.servo.gains[0])
    s = [p for p in poles if p.imag > 0][0]
    assert abs(s) == pytest.approx(2 * math.pi * 60.0, rel=1e-10)
    assert -s.real / abs(s) == pytest.approx(0.7, rel=1e-10)
    with pytest.raises(ValueError):
        fg.tuned_servo(case.gantry, d.drive, 1e4)


def test_a_case_without_the_simulation_tables_names_the_missing_one(tmp_path):
    path = edit_toml(EXAMPLE, tmp_path, remove=["servo"])
    c = load_gantry(path)
    assert c.dynamics is None and c.missing_tables == ("servo",)
    with pytest.raises(InputError, match=r"servo: required table is missing \(needed by gantry simulate\)") as exc:
        c.simulate()
    assert str(exc.value).startswith(f"{path}: ")


def test_library_input_checks(case):
    with pytest.raises(InputError, match=r"^beta: must be >= 0"):
        case.simulate(-1.0)
    with pytest.raises(InputError, match=r"^beta: must be >= 0"):
        case.error_map(-1.0)
    with pytest.raises(InputError, match=r"^positions: must be in \[2, 10000\] \(got 1\)"):
        case.error_map(1.0, positions=1)
    with pytest.raises(InputError, match=r"^positions: must be in \[1, 10000\] \(got 0\)"):
        case.modes(positions=0)


def test_the_design_methods_satisfy_the_protocol(case):
    for cls in fg.METHODS.values():
        assert isinstance(cls(case.gantry), fg.DesignMethod), cls


# --- the tables: what the commands print, and independent values -------------------------------

def test_mode_table_is_what_gantry_modes_prints(case):
    printed = json.loads(cli(["gantry", "modes", EXAMPLE, "--json", "--beta", "0", "--beta", "inf"]))
    table = case.modes([0.0, math.inf])
    assert json.loads(dumps(table.summary())) == printed
    text = cli(["gantry", "modes", EXAMPLE, "--positions", "3"])
    assert mode_table_text(case.modes(positions=3)) + "\n" == text


def test_mode_table_limits_are_the_exact_beam(case):
    """β = 0 is the pinned-pinned beam, β → ∞ the clamped-clamped one: the bare frequencies are
    (nπ)² and the clamped roots 4.7300², 7.8532², ... times sqrt(EI/(m l⁴))/(2π); the FE model
    with the head at a support (ξ = 0) is the bare beam (the head mass sits on the joint)."""
    g = case.gantry
    scale = math.sqrt(g.EI / (g.beam.mass_per_length * g.length**4)) / (2 * math.pi)
    table = case.modes([0.0, math.inf], positions=3)
    pinned = [(n * math.pi) ** 2 * scale for n in (1, 2, 3)]
    clamped = [lam**2 * scale for lam in (4.730040744862704, 7.853204624095838, 10.995607838001671)]
    assert table.bare_exact_hz[0] == pytest.approx(pinned, rel=1e-12)
    assert table.bare_exact_hz[1] == pytest.approx(clamped, rel=1e-10)
    assert table.fe_with_head_hz[0][0] == pytest.approx(pinned, rel=1e-6)
    assert table.fe_with_head_hz[1][0] == pytest.approx(clamped, rel=1e-6)
    frame = table.to_frame()
    assert list(frame.columns) == ["beta", "xi", "mode", "fe_with_head_hz", "bare_exact_hz", "harris_fundamental_hz"]
    assert len(frame) == 2 * 3 * 3
    assert frame.loc[frame["mode"] > 1, "harris_fundamental_hz"].isna().all()


def test_error_map_is_what_gantry_error_prints(case):
    printed = json.loads(cli(["gantry", "error", EXAMPLE, "--beta", "1", "--positions", "5", "--json"]))
    emap = case.error_map(1.0, positions=5)
    assert json.loads(dumps(emap.summary())) == printed
    text = cli(["gantry", "error", EXAMPLE, "--beta", "1", "--positions", "5"])
    assert error_map_text(emap) + "\n" == text


def test_error_map_limits(case):
    """β = 0: the head error at ξ is the delayed end's share δ₁ = 1 − ξ of the synchronous error
    plus the simply supported deflection; at the supports only the synchronous error is left,
    and the FE model agrees with the closed form to its discretisation."""
    emap = case.error_map(0.0, positions=5)
    assert emap.delta_1 == pytest.approx(1 - emap.xi, abs=1e-15)
    e = case.requirements.sync_error_normal
    assert emap.worst_head_error_m[0] == pytest.approx(e, rel=1e-12)
    assert emap.worst_head_error_fe_m == pytest.approx(emap.worst_head_error_m, rel=1e-6)
    g, req = case.gantry, case.requirements
    w_a, P_a = g.inertia_loads(req.acceleration)
    # mid-span of a simply supported beam: 5 w l⁴/(384 EI) + P l³/(48 EI)
    mid = 5 * w_a * g.length**4 / (384 * g.EI) + P_a * g.length**3 / (48 * g.EI)
    assert abs(emap.inertial_deflection_m[2]) == pytest.approx(mid, rel=1e-12)
    frame = emap.to_frame()
    assert list(frame.columns) == list(fg.ErrorMap.COLUMNS) and len(frame) == 5
    assert cf.influence_functions(0.5, 0.0)[0] == pytest.approx(0.5)


# --- result objects: frames, summaries, figures and files --------------------------------------

def test_simulation_frame_is_the_csv(case, simulation, tmp_path):
    written = simulation.save(tmp_path / "lib")
    csv = read_csv(tmp_path / "lib" / "timeseries.csv")
    frame = simulation.to_frame()
    assert list(frame.columns) == list(csv.columns)
    assert frame.columns[0] == "t_s" and "head_error_m" in frame.columns and "joint_moment1_Nm" in frame.columns
    assert np.allclose(frame.to_numpy(), csv.to_numpy(), rtol=1e-11, atol=1e-300)
    assert sorted(p.name for p in written) == sorted(
        ["timeseries.csv", "summary.json", "run.json"] + [f"{n}.png" for n in SIMULATION_FIGURES])
    s = simulation.summary()
    assert s["peak_head_error_m"] == pytest.approx(np.max(np.abs(frame["head_error_m"])), rel=1e-12)
    json.dumps(to_jsonable(s), allow_nan=False)


def test_save_writes_what_the_command_line_writes(case, simulation, tmp_path):
    """The same files, the same bytes but for the wall times and the run record."""
    cli(["gantry", "simulate", EXAMPLE, "--out", tmp_path / "cli", "--quiet"])
    simulation.save(tmp_path / "lib")
    a, b = tmp_path / "cli", tmp_path / "lib"
    assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in b.iterdir())
    assert (a / "timeseries.csv").read_bytes() == (b / "timeseries.csv").read_bytes()
    ja, jb = (json.loads((d / "summary.json").read_text()) for d in (a, b))
    ja.pop("wall_time_s"), jb.pop("wall_time_s")
    assert ja == jb
    for n in SIMULATION_FIGURES:
        assert (b / f"{n}.png").read_bytes()[:8] == PNG
    run = json.loads((b / "run.json").read_text())
    assert run["library_call"] == "SimulationResult.save" and run["inputs"]["config"]["path"] == str(EXAMPLE)


def test_simulation_plot_gives_its_figures(simulation):
    import matplotlib.figure
    figs = simulation.plot()
    assert tuple(figs) == SIMULATION_FIGURES
    assert all(isinstance(f, matplotlib.figure.Figure) for f in figs.values())


def test_sweep_frame_save_and_plot(case, tmp_path):
    sweep = case.sweep([0.5, 2.0])
    cli(["gantry", "sweep", EXAMPLE, "--beta", "0.5:2:2", "--out", tmp_path / "cli", "--quiet"])
    written = sweep.save(tmp_path / "lib")
    assert sorted(p.name for p in written) == sorted(p.name for p in (tmp_path / "cli").iterdir())
    assert sorted(p.name for p in written) == sorted(["sweep.csv", "sweep.json", "run.json"]
                                                     + [f"{n}.png" for n in SWEEP_FIGURES])
    assert (tmp_path / "cli" / "sweep.csv").read_bytes() == (tmp_path / "lib" / "sweep.csv").read_bytes()
    csv = read_csv(tmp_path / "lib" / "sweep.csv")
    frame = sweep.to_frame()
    assert list(frame.columns) == list(csv.columns) and frame.columns[0] == "beta" and "settling_time_s" in frame
    assert np.allclose(frame.to_numpy(), csv.to_numpy(), rtol=1e-11, equal_nan=True)
    assert sweep.summary()["n_beta"] == 2
    assert sweep.plot().axes


def test_the_case_simulates_what_the_setup_does(case, simulation):
    """case.simulate is fg.simulate on the case's setup (plus the labels for the files)."""
    direct = fg.simulate(case.dynamics, 0.95)
    assert np.array_equal(direct.head_error, simulation.head_error)
    assert simulation.title == case.title and direct.title == "gantry"


def test_a_simulation_built_by_hand_runs():
    g = load_gantry(EXAMPLE).gantry
    drive = fg.Drive(carriage_mass=15.0, kind="direct", viscous_friction=50.0)
    servo = fg.tuned_servo(g, drive, 1e4, bandwidth_hz=60.0, derivative_filter_hz=1500.0)
    move = fg.Move(make_profile("s_curve", 0.49, 2.0, 40.0, 8000.0), head_xi=0.3, t_after=0.05)
    res = fg.simulate(fg.DynamicSetup(g, drive, servo, move), 1.0)
    assert res.to_frame()["t_s"].iloc[-1] == pytest.approx(res.setup.t_stop, abs=res.setup.servo.dt)


@pytest.mark.slow
def test_design_save_frame_and_summary(tmp_path):
    """The design study: save() writes the command line's files with the same design.json (but
    for the timings) and report; to_frame holds the bounds of design.json."""
    cfg = edit_toml(EXAMPLE, tmp_path, add={"analysis": "fe_elements = 20"})
    cli(["gantry", "design", cfg, "--out", tmp_path / "cli", "--quiet"])
    study = load_gantry(cfg).design()
    written = study.save(tmp_path / "lib")
    a, b = tmp_path / "cli", tmp_path / "lib"
    assert sorted(p.name for p in a.iterdir()) == sorted(p.name for p in written)
    figures = {p.stem for p in written if p.suffix == ".png"}
    assert figures <= set(DESIGN_FIGURES) and "design_bounds" in figures
    ja, jb = (json.loads((d / "design.json").read_text()) for d in (a, b))
    ja.pop("timings_s"), jb.pop("timings_s")
    assert ja == jb
    ra, rb = ((d / "report.md").read_text().split("## Run time")[0] for d in (a, b))
    assert ra == rb
    frame = study.to_frame()
    fe_rows = frame[frame["method"] == "fe"].set_index("bound")
    for k, v in ja["beta_bounds_fe"].items():
        assert (math.isnan(fe_rows.loc[k, "beta"]) or math.isinf(fe_rows.loc[k, "beta"])) if v is None \
            else fe_rows.loc[k, "beta"] == v
    s = study.summary()
    assert s["feasible_beta"]["fe"] == ja["feasible_beta_fe"]
    json.dumps(s, allow_nan=False)
    assert study.feasible_beta is not None and study.feasible_beta[0] <= s["design_beta"] <= study.feasible_beta[1]
