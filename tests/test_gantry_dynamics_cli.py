"""``flexmotion gantry simulate`` and ``gantry sweep``, and the settling-time bound of
``gantry design``: files and numbers checked against the written time histories, and bad input
(every new key) by the project standard: exit 2, one line naming the key, nothing written."""

from __future__ import annotations

import contextlib
import io
import tomllib

import numpy as np
import pytest
from cli_support import assert_bad_input, edit_toml, named, run, strict_json
from gantry_dynamics_support import EXAMPLE, LINEAR_EXAMPLE

from flexmotion.cli import main
from flexmotion.errors import InputError
from flexmotion.io.gantry_config import load_gantry, load_gantry_config

PNG = b"\x89PNG\r\n\x1a\n"
SUMMARY_KEYS = ("peak_head_error_m", "settling_time_s", "peak_joint_moment_Nm", "peak_sync_error_m")


def example(tmp_path, source=EXAMPLE, **edits):
    return edit_toml(source, tmp_path, **edits)


def read_csv(path):
    with open(path, encoding="utf-8") as fh:
        header = fh.readline().strip().split(",")
    return header, np.loadtxt(path, delimiter=",", skiprows=1)


def quiet_main(argv):
    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        rc = main([str(a) for a in argv])
    return rc, so.getvalue(), se.getvalue()


@pytest.fixture(scope="module")
def simulate_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sim") / "out"
    return quiet_main(["gantry", "simulate", EXAMPLE, "--out", out]) + (out,)


# --- gantry simulate ---------------------------------------------------------------------------

def test_simulate_writes_the_files(simulate_run):
    rc, out, err, folder = simulate_run
    assert rc == 0, err
    assert "Traceback" not in err and "... simulating" in err
    for name in ("timeseries.csv", "summary.json", "time_histories.png", "settling.png"):
        assert (folder / name).is_file(), name
    for name in ("time_histories.png", "settling.png"):
        assert (folder / name).read_bytes()[:8] == PNG
    assert "settling time into +-5 um" in out
    assert (f"wrote 5 files to {folder}: timeseries.csv, summary.json, run.json, time_histories.png and "
            "settling.png") in out
    assert not list(folder.parent.glob(".out.*"))


def test_simulate_summary_agrees_with_the_time_histories(simulate_run):
    """The summary's numbers, recomputed from timeseries.csv: the peaks as maxima of the columns,
    the settling time as the moment after which |e_F| stays inside the band."""
    folder = simulate_run[3]
    s = strict_json((folder / "summary.json").read_text(encoding="utf-8"))
    for key in SUMMARY_KEYS:
        assert isinstance(s[key], float) and s[key] > 0, key
    header, data = read_csv(folder / "timeseries.csv")
    col = {h: data[:, i] for i, h in enumerate(header)}
    assert set(s["columns"]) == set(header)
    assert s["peak_head_error_m"] == pytest.approx(np.max(np.abs(col["head_error_m"])), rel=1e-9)
    assert s["peak_joint_moment_Nm"] == pytest.approx(
        max(np.max(np.abs(col["joint_moment1_Nm"])), np.max(np.abs(col["joint_moment2_Nm"]))), rel=1e-9)
    assert s["peak_sync_error_m"] == pytest.approx(np.max(np.abs(col["sync_error_m"])), rel=1e-9)
    t, e = col["t_s"], np.abs(col["head_error_m"])
    band, t_end, ts = s["settling"]["band_m"], s["command_end_s"], s["settling_time_s"]
    dt = t[1] - t[0]
    assert np.all(e[t >= t_end + ts + dt] <= band)
    assert np.any(e[(t >= t_end + ts - dt) & (t < t_end + ts + dt)] >= band * 0.999)
    # the input is recorded, and the paper's example β is inside its window
    assert s["input"]["dynamics"]["beta"] == s["beta"] == 0.95


def test_simulate_beta_option_and_clamped(tmp_path, capsys):
    out = tmp_path / "out"
    rc, so, se = run(["gantry", "simulate", EXAMPLE, "--out", out, "--beta", "inf", "--quiet"], capsys)
    assert rc == 0, se
    assert se == ""
    s = strict_json((out / "summary.json").read_text(encoding="utf-8"))
    assert s["beta"] is None and s["joint_stiffness_Nm_rad"] is None    # inf is not JSON


def test_simulate_that_does_not_settle_says_so(tmp_path, capsys):
    cfg = example(tmp_path, set={"move.t_after": "0.002"})
    out = tmp_path / "out"
    rc, so, se = run(["gantry", "simulate", cfg, "--out", out, "--quiet"], capsys)
    assert rc == 0, se
    assert "did NOT settle" in so
    s = strict_json((out / "summary.json").read_text(encoding="utf-8"))
    assert s["settling_time_s"] is None and s["settled"] is False


def test_simulate_unstable_loop_is_a_solver_failure(tmp_path, capsys):
    """One PID on the linear scale across the compliant screw: the loop is unstable; the
    simulation says so, exits 1 and writes nothing."""
    cfg = example(tmp_path, set={"drive.feedback": '"scale"'})
    out = tmp_path / "out"
    rc, so, se = run(["gantry", "simulate", cfg, "--out", out], capsys)
    assert rc == 1 and "Traceback" not in se
    assert se.strip().splitlines()[-1].startswith("flexmotion: solver failed: simulation: the closed loop is unstable")
    assert not out.exists()


@pytest.mark.slow
def test_simulate_moving_head_and_schemes(tmp_path, capsys, simulate_run):
    """The other options run through the command line: a head moving along X, master-slave and
    cross-coupled control, Coulomb and LM friction in the motion."""
    x = ("\n[move.x]\nprofile = \"s_curve\"\nstart = 0.3\nend = 0.7\nmax_velocity = 1.5\n"
         "max_acceleration = 15.0\njerk = 2000.0\n")
    cases = {"moving-head": dict(remove=["move.head_position"], append=x),
             "master-slave": dict(set={"servo.scheme": '"master_slave"'}),
             "cross-coupled": dict(set={"servo.scheme": '"cross_coupled"'}, add={"servo": "coupling_gain = 0.5"}),
             "friction": dict(set={"drive.coulomb_friction": "5.0"},
                              add={"drive": "lm_friction = true\nfriction_velocity = 0.002"})}
    sync = {}
    for name, edits in cases.items():
        cfg = example(tmp_path, name=f"{name}.toml", **edits)
        out = tmp_path / name
        rc, so, se = run(["gantry", "simulate", cfg, "--out", out, "--quiet"], capsys)
        assert rc == 0, (name, se)
        s = strict_json((out / "summary.json").read_text(encoding="utf-8"))
        sync[name] = s["peak_sync_error_m"]
        if name == "moving-head":
            _, data = read_csv(out / "timeseries.csv")
            assert s["n_head_positions"] > 10
            assert np.ptp(data[:, 2]) == pytest.approx(0.4 * 1.2105003285994373, rel=1e-9)
    # cross-coupling shrinks the synchronous error of the mismatched axes (independent: the example)
    independent = strict_json((simulate_run[3] / "summary.json").read_text(encoding="utf-8"))["peak_sync_error_m"]
    assert sync["cross-coupled"] < independent


# --- gantry sweep ------------------------------------------------------------------------------

def test_sweep_writes_rows_with_a_progress_bar(tmp_path, capsys):
    out = tmp_path / "out"
    rc, so, se = run(["gantry", "sweep", EXAMPLE, "--beta", "0.2:5:3", "--out", out], capsys)
    assert rc == 0, se
    assert "beta sweep" in se
    header, data = read_csv(out / "sweep.csv")
    assert header[0] == "beta" and "settling_time_s" in header and data.shape[0] == 3
    assert data[:, 0] == pytest.approx([0.2, 1.0, 5.0], rel=1e-12)       # geometric
    js = strict_json((out / "sweep.json").read_text(encoding="utf-8"))
    assert len(js["rows"]) == 3 and js["settling_band_m"] == 5e-6
    assert (out / "sweep.png").read_bytes()[:8] == PNG
    # stiffer joints: smaller peak head error, larger joint moment (Figs. 8 and 11)
    k = {h: i for i, h in enumerate(header)}
    assert np.all(np.diff(data[:, k["peak_head_error_m"]]) < 0)
    assert np.all(np.diff(data[:, k["peak_joint_moment_Nm"]]) > 0)
    assert f"wrote 4 files to {out}: sweep.csv, sweep.json, run.json and sweep.png (3 moves in " in so


def test_sweep_marks_unstable_betas_and_goes_on(tmp_path, capsys):
    """A β at which the closed loop is unstable is a result of the sweep, not a failure: its row
    says so (stable = 0, no numbers) and the note gives the spectral radius."""
    cfg = example(tmp_path, set={"drive.feedback": '"scale"'})
    out = tmp_path / "out"
    rc, so, se = run(["gantry", "sweep", cfg, "--beta", "0.5:2:2", "--out", out, "--quiet"], capsys)
    assert rc == 0, se
    assert so.count("UNSTABLE closed loop") == 2 and "spectral radius" in so
    js = strict_json((out / "sweep.json").read_text(encoding="utf-8"))
    assert js["unstable_at_beta"] == [0.5, 2.0] and [r["stable"] for r in js["rows"]] == [0, 0]
    assert js["rows"][0]["settling_time_s"] is None
    header, *rows = (out / "sweep.csv").read_text(encoding="utf-8").splitlines()
    for row in rows:                  # the quantities that do not exist are empty fields, not "nan"
        fields = row.split(",")
        assert len(fields) == len(header.split(",")) and fields[1] == "0" and set(fields[2:]) == {""}, row


def test_settling_criterion_counts_an_unstable_beta_as_not_settling(tmp_path):
    from flexmotion.gantry.sweep import SettlingCriterion
    case = load_gantry(example(tmp_path, set={"drive.feedback": '"scale"'}))
    crit = SettlingCriterion(case.dynamics)
    assert crit(0.95) == float("inf") and "unstable" in crit.notes[0]


def test_sweep_quiet_and_linear_range(tmp_path, capsys):
    out = tmp_path / "out"
    rc, so, se = run(["gantry", "sweep", EXAMPLE, "--beta", "0:2:2", "--out", out, "--quiet"], capsys)
    assert rc == 0 and se == ""
    header, data = read_csv(out / "sweep.csv")
    assert data[:, 0].tolist() == [0.0, 2.0]


# --- the settling bound in gantry design -------------------------------------------------------

@pytest.fixture(scope="module")
def settling_design(tmp_path_factory):
    d = tmp_path_factory.mktemp("design")
    cfg = edit_toml(LINEAR_EXAMPLE, d, add={"analysis": "fe_elements = 20"})
    out = d / "out"
    return quiet_main(["gantry", "design", cfg, "--out", out, "--quiet"]) + (out, cfg)


@pytest.mark.slow
def test_design_reports_the_settling_bound(settling_design):
    rc, so, se, out, cfg = settling_design
    assert rc == 0, se
    data = strict_json((out / "design.json").read_text(encoding="utf-8"))
    for name in ("beta_bounds", "beta_bounds_fe"):
        assert set(data[name]) == {"bandwidth_min", "head_error_min", "torque_max", "settling_min"}
        assert 0 < data[name]["settling_min"] < data[name]["head_error_min"]
    sb = data["settling_bound"]
    assert sb["kind"] == "lower" and sb["unit"] == "s" and len(sb["samples"]) >= 17
    assert data["design_point"]["settling"]["settled"] is True
    lines = so.splitlines()
    assert any(ln.startswith("settling_min ") for ln in lines)
    report = (out / "report.md").read_text(encoding="utf-8")
    assert "`settling_min`" in report and "](settling_bound.png)" in report
    assert (out / "settling_bound.png").read_bytes()[:8] == PNG


@pytest.mark.slow
def test_the_settling_bound_separates_the_moves(settling_design):
    """Simulated just below the bound the move takes longer than the limit; at and above it, not."""
    from flexmotion.gantry.sweep import SettlingCriterion
    out, cfg_path = settling_design[3], settling_design[4]
    data = strict_json((out / "design.json").read_text(encoding="utf-8"))
    beta = data["beta_bounds"]["settling_min"]
    case = load_gantry(cfg_path)
    limit = case.requirements.settling_time_limit
    crit = SettlingCriterion(case.dynamics)
    t = beta / (1 + beta)
    below, above = (lambda u: u / (1 - u))(t - 1e-4), (lambda u: u / (1 - u))(t + 1e-4)
    assert crit(below) > limit
    assert crit(beta) <= limit and crit(above) <= limit


def test_linear_example_is_the_papers_gantry_with_a_settling_requirement():
    a, b = load_gantry_config(EXAMPLE), load_gantry_config(LINEAR_EXAMPLE)
    assert a.gantry() == b.gantry()
    ra, rb = a.requirements.model_dump(), b.requirements.model_dump()
    assert rb.pop("settling_time_limit") == 5e-3 and ra.pop("settling_time_limit") is None
    assert ra == rb
    assert a.reference == b.reference and a.analysis == b.analysis
    assert b.drive.type == "direct" and a.drive.type == "ball_screw"


# --- bad input ---------------------------------------------------------------------------------

BAD = [
    (dict(remove=["drive.carriage_mass"]), "drive.carriage_mass", "required key is missing"),
    (dict(add={"drive": "colour = 1"}), "drive.colour", "unknown key"),
    (dict(set={"drive.type": '"belt"'}), "drive.type", "Input should be"),
    (dict(remove=["drive.lead"]), ("drive", "lead"), "lead is required for a ball_screw drive"),
    (dict(set={"drive.stiffness": "-1e8"}), "drive.stiffness", "greater than or equal to 1"),
    (dict(set={"drive.rotor_inertia": "nan"}), "drive.rotor_inertia", "finite number"),
    (dict(set={"drive.carriage_mass": "0.0"}), "drive.carriage_mass", "greater than or equal to 0.001"),
    (dict(set={"drive.viscous_friction": "-5.0"}), "drive.viscous_friction", "greater than or equal to 0"),
    (dict(set={"drive.feedback": '"laser"'}), "drive.feedback", "Input should be"),
    (dict(set={"drive.type": '"direct"'}), ("drive", "lead"), "lead is not used by a direct drive"),
    (dict(add={"drive": "lm_friction = 1"}), "drive.lm_friction", "valid boolean"),
    (dict(remove=["carriage"], add={"drive": "lm_friction = true"}), "drive.lm_friction", "needs the [carriage] table"),
    (dict(remove=["servo.sample_rate_hz"]), "servo.sample_rate_hz", "required key is missing"),
    (dict(add={"servo": "kp = 1e6"}), ("servo", "kp"), "give bandwidth_hz or kp, ki, kd, not both"),
    (dict(remove=["servo.bandwidth_hz"], add={"servo": "kp = 1e6"}), ("servo", "ki"), "ki is required"),
    (dict(remove=["servo.bandwidth_hz"]), ("servo", "bandwidth_hz"), "bandwidth_hz (or kp, ki, kd) is required"),
    (dict(set={"servo.bandwidth_hz": "2000.0"}), ("servo", "bandwidth_hz"), "below a tenth of sample_rate_hz"),
    (dict(set={"servo.derivative_filter_hz": "6000.0"}), ("servo", "derivative_filter_hz"), "Nyquist"),
    (dict(set={"servo.delay_samples": "1.0"}), "servo.delay_samples", "valid integer"),
    (dict(set={"servo.delay_samples": "-1"}), "servo.delay_samples", "greater than or equal to 0"),
    (dict(set={"servo.feedforward_preview": '"yes"'}), "servo.feedforward_preview", "valid boolean"),
    (dict(set={"servo.scheme": '"gantry"'}), "servo.scheme", "Input should be"),
    (dict(set={"servo.scheme": '"cross_coupled"'}), ("servo", "coupling_gain"), "coupling_gain is required"),
    (dict(add={"servo": "coupling_gain = 0.5"}), ("servo", "coupling_gain"), "only used by the cross_coupled"),
    (dict(set={"servo.damping": "0.0"}), "servo.damping", "greater than 0"),
    (dict(set={"servo.acceleration_feedforward": "3.0"}), "servo.acceleration_feedforward", "less than or equal to 2"),
    (dict(set={"mismatch.gain_scale": "[1.0]"}), "mismatch.gain_scale", "at least 2 items"),
    (dict(set={"mismatch.gain_scale": "[1.0, 0.0]"}), "mismatch.gain_scale", "greater than or equal to 0.001"),
    (dict(set={"mismatch.gain_scale": "[5e-324, 1.0]"}), "mismatch.gain_scale", "greater than or equal to 0.001"),
    (dict(set={"mismatch.friction_scale": "[1.0, -1.0]"}), "mismatch.friction_scale", "greater than or equal to 0"),
    (dict(set={"mismatch.command_delay": "[0.0, -1e-3]"}), "mismatch.command_delay", "greater than or equal to 0"),
    (dict(set={"mismatch.encoder_offset": "[0.0, nan]"}), "mismatch.encoder_offset", "finite number"),
    (dict(set={"mismatch.load_force": "[0.0, 1.0, 2.0]"}), "mismatch.load_force", "at most 2 items"),
    (dict(add={"mismatch": "offset = 1"}), "mismatch.offset", "unknown key"),
    (dict(set={"move.profile": '"sine"'}), "move.profile", "Input should be"),
    (dict(set={"move.distance": "0.0"}), "move.distance", "greater than or equal to 1e-09"),
    (dict(set={"move.max_velocity": "-2.0"}), "move.max_velocity", "greater than or equal to 1e-06"),
    (dict(set={"move.max_acceleration": "inf"}), "move.max_acceleration", "finite number"),
    (dict(remove=["move.jerk"]), ("move", "jerk"), "jerk is required for an s_curve profile"),
    (dict(set={"move.profile": '"trapezoidal"'}), ("move", "jerk"), "jerk is not used by a trapezoidal profile"),
    (dict(set={"move.head_position": "1.2"}), "move.head_position", "less than or equal to 1"),
    (dict(set={"head.travel": "[0.4, 0.9]"}), "move.head_position", "outside head.travel"),
    (dict(remove=["move.head_position"]), ("move", "head_position"), "head_position (or a [move.x] table) is required"),
    (dict(append="\n[move.x]\nprofile = \"cycloidal\"\nstart = 0.2\nend = 0.6\nmax_velocity = 1.0\nmax_acceleration = "
                 "10.0\n"),
     ("move", "head_position"), "not both"),
    (dict(remove=["move.head_position"], append="\n[move.x]\nprofile = \"cycloidal\"\nstart = 0.5\nend = 0.5\n"
                                                 "max_velocity = 1.0\nmax_acceleration = 10.0\n"),
     ("move.x", "start"), "start and end must differ"),
    (dict(remove=["move.head_position"], set={"head.travel": "[0.0, 0.8]"},
          append="\n[move.x]\nprofile = \"cycloidal\"\nstart = 0.2\nend = 0.9\nmax_velocity = 1.0\nmax_acceleration = "
                 "10.0\n"),
     "move.x.end", "outside head.travel"),
    (dict(set={"move.t_after": "0.0"}), "move.t_after", "greater than 0"),
    (dict(set={"dynamics.n_elements": "1"}), "dynamics.n_elements", "greater than or equal to 2"),
    (dict(set={"dynamics.n_elements": "12.0"}), "dynamics.n_elements", "valid integer"),
    (dict(set={"dynamics.damping_ratio": "1.0"}), "dynamics.damping_ratio", "less than 1"),
    (dict(set={"dynamics.beta": "-1.0"}), "dynamics.beta", "greater than or equal to 0"),
    (dict(add={"dynamics": "joint_translational_stiffness = 0.0"}), "dynamics.joint_translational_stiffness",
     "greater than 0"),
    (dict(add={"dynamics": "head_grid_step = -0.01"}), "dynamics.head_grid_step", "greater than 0"),
    (dict(add={"dynamics": "output_step = 0.0"}), "dynamics.output_step", "greater than 0"),
    (dict(add={"requirements": "settling_time_limit = -1.0"}), "requirements.settling_time_limit", "greater than 0"),
    (dict(add={"requirements": "settling_band = 0.0"}), "requirements.settling_band", "greater than or equal to 1e-12"),
    (dict(add={"requirements": "settling_time_limit = 0.01"}, remove=["servo"]), "requirements.settling_time_limit",
     "needs the [servo] table"),
    (dict(remove=["servo"]), "servo", "required table is missing (needed by gantry simulate)"),
    (dict(remove=["move"]), "move", "required table is missing"),
    (dict(remove=["drive"]), "drive", "required table is missing"),
]


def _ids():
    return [f"{i:02d}-{(k if isinstance(k, str) else k[0])}" for i, (_, k, _) in enumerate(BAD)]


def _simulate_case(path):
    """The file loaded and its simulation setup asked for, as ``gantry simulate`` does."""
    return load_gantry(path).require_dynamics("gantry simulate")


@pytest.mark.parametrize("edits, key, problem", BAD, ids=_ids())
def test_bad_input_in_the_file(tmp_path, edits, key, problem):
    """Against the loader: one line, naming the file and the key, and the problem."""
    cfg = example(tmp_path, **edits)
    with pytest.raises(InputError) as exc:
        _simulate_case(cfg)
    line = str(exc.value)
    assert "\n" not in line and line.startswith(f"{cfg}: "), line
    names = (key,) if isinstance(key, str) else key
    assert any(named(n, line) for n in names), (names, line)
    assert problem in line, line


@pytest.mark.parametrize("edits, key, problem", [BAD[0], BAD[13], BAD[-3]], ids=["drive", "servo", "no-servo"])
def test_bad_input_in_the_file_from_the_command_line(tmp_path, capsys, edits, key, problem):
    """The mapping of the loader's errors to the command's standard: exit 2, one line, nothing
    written."""
    cfg = example(tmp_path, **edits)
    out = tmp_path / "out"
    rc, so, se = run(["gantry", "simulate", cfg, "--out", out], capsys)
    assert_bad_input(rc, so, se, names=key, problem=problem, out_dir=out)


@pytest.mark.parametrize("edits, key, problem", [BAD[0], BAD[26], BAD[-3]], ids=["drive", "mismatch", "no-servo"])
def test_bad_input_in_the_file_for_sweep(tmp_path, capsys, edits, key, problem):
    cfg = example(tmp_path, **edits)
    out = tmp_path / "out"
    rc, so, se = run(["gantry", "sweep", cfg, "--beta", "0.5:2:2", "--out", out], capsys)
    assert_bad_input(rc, so, se, names=key, problem=problem.replace("gantry simulate", "gantry sweep"), out_dir=out)


def test_friction_too_steep_for_the_sample_time_is_bad_input(tmp_path, capsys):
    cfg = example(tmp_path, set={"drive.coulomb_friction": "50.0"}, add={"drive": "friction_velocity = 1e-7"})
    out = tmp_path / "out"
    rc, so, se = run(["gantry", "simulate", cfg, "--out", out], capsys)
    assert_bad_input(rc, so, se, names="drive.friction_velocity", problem="must be >=", out_dir=out)


@pytest.mark.parametrize("value, problem", [("-1", "must be >= 0"), ("nan", "not a number"), ("x", "not a number")])
def test_simulate_bad_beta_option(tmp_path, capsys, value, problem):
    out = tmp_path / "out"
    rc, so, se = run(["gantry", "simulate", EXAMPLE, "--out", out, "--beta", value], capsys)
    assert_bad_input(rc, so, se, names="--beta", problem=problem, out_dir=out)


def test_simulate_without_any_beta(tmp_path, capsys):
    cfg = example(tmp_path, remove=["dynamics.beta"])
    out = tmp_path / "out"
    rc, so, se = run(["gantry", "simulate", cfg, "--out", out], capsys)
    assert_bad_input(rc, so, se, names="--beta", problem="required", out_dir=out)


@pytest.mark.parametrize("value, problem", [
    ("1:2", "expected LO:HI:N"), ("a:2:3", "must be numbers"), ("0.1:2:x", "must be an integer"),
    ("-1:2:3", "LO must be >= 0"), ("2:1:3", "HI must be greater than LO"), ("0.1:2:1", "at least 2"),
    ("0.1:inf:3", "finite"), ("0.1:2:5000", "at most 1000"),
])
def test_sweep_bad_range(tmp_path, capsys, value, problem):
    out = tmp_path / "out"
    rc, so, se = run(["gantry", "sweep", EXAMPLE, "--beta", value, "--out", out], capsys)
    assert_bad_input(rc, so, se, names="--beta", problem=problem, out_dir=out)


@pytest.mark.parametrize("sub", ["simulate", "sweep"])
def test_out_is_a_file(tmp_path, capsys, sub):
    target = tmp_path / "out"
    target.write_text("keep\n")
    argv = ["gantry", sub, EXAMPLE, "--out", target] + (["--beta", "0.5:1:2"] if sub == "sweep" else [])
    rc, so, se = run(argv, capsys)
    assert_bad_input(rc, so, se, names="--out", problem="is not a folder")
    assert target.read_text() == "keep\n"


def test_sweep_without_the_range_is_a_usage_error(capsys):
    rc, so, se = run(["gantry", "sweep", EXAMPLE, "--out", "x"], capsys)
    assert_bad_input(rc, so, se, names="--beta", problem="Missing option")


@pytest.mark.parametrize("path", [EXAMPLE, LINEAR_EXAMPLE], ids=["ball-screw", "linear"])
def test_examples_document_every_dynamics_key(path):
    """Each key of the new tables has its comment (unit, source or assumption) in the examples."""
    text = path.read_text(encoding="utf-8")
    data = tomllib.loads(text)
    for table in ("drive", "servo", "mismatch", "move", "dynamics"):
        assert table in data
        for key in data[table]:
            line = next(ln for ln in text.splitlines() if ln.startswith(f"{key} ") or ln.startswith(f"{key}="))
            assert "#" in line, (table, key)
