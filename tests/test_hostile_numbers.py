"""Hostile numbers (issue 9, section 2): every number the schemas accept computes, or is refused
with exit status 2 and one line naming its key. The physical ranges are the specification
written in the schemas' field descriptions; the tables below restate them, so that a range that
moves without the tests moving fails here. Grids that would not fit in memory are refused
before they are allocated, and non-finite intermediate results are caught where each
computation ends, never reported as a small error."""

from __future__ import annotations

import math
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
from cli_support import assert_bad_input, edit_toml, run, strict_json

from flexmotion.arm.links import LinkSpec
from flexmotion.arm.model import ArmModel, ArmOptions
from flexmotion.arm.ocp import ArmOCP
from flexmotion.beam import BeamModel, BeamModelError, Section
from flexmotion.beam.dynamic_stiffness import exact_frequencies
from flexmotion.gantry.design import ClosedFormMethod, Requirements, SolverError, design_window
from flexmotion.gantry.fe import GantryBeam
from flexmotion.gantry.system import Gantry
from flexmotion.io.arm_config import load_arm_config, parse_arm_config
from flexmotion.io.errors import InputError
from flexmotion.io.gantry_config import parse_gantry_config
from flexmotion.io.limits import MAX_VALUES, check_grid

ROOT = Path(__file__).resolve().parents[1]
GANTRY = ROOT / "examples" / "gantry_chip_mounter.toml"
ARM = ROOT / "examples" / "arm_paper.toml"
ARM_FAST = {"links.1.elements": "4", "links.2.elements": "4"}
ARM_HORIZON = 0.5 + 1.0 + 1.0     # t0 + duration + t_after of examples/arm_paper.toml [s]
NO_TORQUES = "t,tau1,tau2\n0,0,0\n1,0,0\n"


def command(argv: list[str], cfg: Path, tmp_path: Path) -> tuple[list, Path]:
    """The full command line for ``argv`` (e.g. ["arm", "simulate"]) on ``cfg`` and its --out."""
    if argv == ["arm", "rigid-torques"]:
        out = tmp_path / "torques.csv"
        return [*argv, cfg, "--out", out], out
    out = tmp_path / "out"
    extra = []
    if argv == ["arm", "simulate"]:
        torques = tmp_path / "tau.csv"
        torques.write_text(NO_TORQUES, encoding="utf-8")
        extra = ["--torques", torques]
    elif argv[-1] in ("design", "solve") or argv == ["gantry", "simulate"]:
        extra = ["--quiet"]
    return [*argv, cfg, "--out", out, *extra], out


# --- the crash cases of the issue: each one value changed in a shipped example -----------------

CRASHES = [
    (GANTRY, ["gantry", "design"], {"beam.length": "1e300"}, "beam.length", "less than or equal to 1000"),
    (GANTRY, ["gantry", "design"], {"requirements.sync_error_normal": "1e300"}, "requirements.sync_error_normal",
     "less than or equal to 1 "),
    (ARM, ["arm", "simulate"], {"links.1.hub_mass": "1e300"}, "links.1.hub_mass", "less than or equal to 10000"),
    (ARM, ["arm", "simulate"], {"links.2.hub_mass": "1e300"}, "links.2.hub_mass", "less than or equal to 10000"),
    (ARM, ["arm", "simulate"], {"links.1.tip_mass": "1e300"}, "links.1.tip_mass", "less than or equal to 10000"),
    (ARM, ["arm", "simulate"], {"links.2.tip_mass": "1e300"}, "links.2.tip_mass", "less than or equal to 10000"),
    (ARM, ["arm", "simulate"], {"links.1.area": "1e300"}, "links.1.area", "less than or equal to 10 "),
    (ARM, ["arm", "solve"], {"links.1.area": "1e300"}, "links.1.area", "less than or equal to 10 "),
    (ARM, ["arm", "simulate"], {"model.gravity": "[1e300, 0.0]"}, "model.gravity.1", "less than or equal to 1000"),
    (GANTRY, ["gantry", "simulate"], {"move.max_velocity": "1e-300"}, "move.max_velocity",
     "greater than or equal to 1e-06"),
    (GANTRY, ["gantry", "simulate"], {"move.distance": "1e300"}, "move.distance", "less than or equal to 1000"),
    # 2.5 s / 1e-300 s: the grid is refused by its size, before numpy is asked for it
    (ARM, ["arm", "rigid-torques"], {"move.dt": "1e-300"}, "move.dt",
     f"1e-300 s over a 2.5 s horizon is {ARM_HORIZON / 1e-300:.3g} samples (at most"),
    (ARM, ["arm", "rigid-torques"], {"move.duration": "1e300"}, "move.duration", "less than or equal to 10000"),
]


@pytest.mark.parametrize("example, argv, edits, key, problem", CRASHES,
                         ids=[f"{' '.join(c[1])}:{next(iter(c[2]))}={next(iter(c[2].values()))}" for c in CRASHES])
def test_the_crash_cases_of_the_issue_are_refused_naming_the_key(tmp_path, capsys, example, argv, edits, key,
                                                                 problem):
    cfg = edit_toml(example, tmp_path, set=edits)
    line, out = command(argv, cfg, tmp_path)
    rc, so, se = run(line, capsys)
    assert_bad_input(rc, so, se, names=key, problem=problem, out_path=out)
    assert f": {key}: " in se, se          # the key leads the message, after the file name


# --- the ranges: both ends accepted, just beyond refused naming the key ------------------------

# (key, lower, upper, lower bound open, edits that keep the rest of the file consistent: one
# dict for both ends, or a pair for the lower and the upper end)
GANTRY_RANGES = [
    ("gravity", 1e-3, 1e3, False, {}),
    ("beam.length", 1e-3, 1e3, False, {}),
    ("beam.EI", 1e-6, 1e14, False, {}),
    ("beam.mass_per_length", 1e-6, 1e6, False, {"head.mass": "0.0"}),
    ("head.mass", 0.0, 1e6, False, {}),
    ("head.offset_z", -1e3, 1e3, False, {}),
    ("requirements.bandwidth_hz", 0.0, 1e6, True, {}),
    ("requirements.head_error_limit", 1e-12, 1.0, False, {}),
    ("requirements.sync_error_normal", 0.0, 1.0, False, {}),
    ("requirements.acceleration", 0.0, 1e4, False, {}),
    ("requirements.mismatch_abnormal", 0.0, 1.0, False, {}),
    ("requirements.torque_limit", 1e-6, 1e12, False, {}),
    ("carriage.d", 1e-4, 1e3, False, {}),
    ("carriage.mu", 0.0, 10.0, False, {}),
    ("drive.carriage_mass", 1e-3, 1e6, False, {}),
    ("drive.lead", 1e-5, 10.0, False, {}),
    ("drive.rotor_inertia", 1e-9, 1e3, False, {}),
    ("drive.stiffness", 1.0, 1e13, False, {}),
    ("servo.sample_rate_hz", 1.0, 1e8, False, {"servo.bandwidth_hz": "0.05", "servo.derivative_filter_hz": "0.1"}),
    ("move.distance", 1e-9, 1e3, False, {}),
    ("move.max_velocity", 1e-6, 1e3, False, {}),
    ("move.max_acceleration", 1e-6, 1e6, False, {}),
    ("move.jerk", 1e-6, 1e9, False, {}),
    ("move.t_after", 0.0, 1e4, True, {}),
]

ARM_RANGES = [
    ("links.2.length", 1e-3, 100.0, False, {}),
    # 0.75 m x 1e-10 m^2 of 1e5 kg/m^3 is 7.5e-6 kg: within a million times of the 3.5 kg arm
    ("links.2.area", 1e-10, 10.0, False, ({"links.2.density": "1e5"}, {})),
    ("links.2.second_moment", 1e-24, 10.0, False, {}),
    ("links.2.density", 0.1, 1e5, False, {}),
    ("links.2.modulus", 1e3, 1e13, False, {}),
    ("links.2.hub_mass", 0.0, 1e4, False, {}),
    ("links.2.tip_inertia", 0.0, 1e4, False, {}),
    ("move.duration", 1e-3, 1e4, False, ({"move.dt": "5e-5"}, {"move.dt": "0.01"})),
    ("move.t_after", 0.0, 1e4, False, {"move.dt": "0.01"}),
    ("ocp.position_weight", 1e-20, 1e24, False, {}),
]


def _edited(example: Path, key: str, value: float, edits: dict) -> dict:
    """The parsed example with ``edits`` (TOML values by "table.key", [[links]] counted from 1)
    and ``key`` = ``value``."""
    data = tomllib.loads(example.read_text(encoding="utf-8"))
    for k, v in {**edits, key: value}.items():
        *path, name = k.split(".")
        node = data
        for part in path:
            node = node[int(part) - 1] if isinstance(node, list) else node[part]
        node[name] = tomllib.loads(f"x = {v}")["x"] if isinstance(v, str) else v
    return data


def _ends(edits) -> tuple[dict, dict]:
    return edits if isinstance(edits, tuple) else (edits, edits)


def _beyond(bound: float, up: bool) -> float:
    """The next number past a bound, well clear of rounding: 1e-9 relative, or 1e-9 past zero."""
    step = 1e-9 * abs(bound) if bound else 1e-9
    return bound + step if up else bound - step


def _refused(validate, key: str, problem: str):
    with pytest.raises(InputError) as exc:
        validate()
    text = str(exc.value)
    assert "\n" not in text and f": {key}: " in text and problem in text, text


def _check_range(parse, example: Path, key: str, lo: float, hi: float, open_lo: bool, edits) -> None:
    at_lo, at_hi = _ends(edits)
    parse(_edited(example, key, _beyond(lo, True) if open_lo else lo, at_lo), "cfg.toml")
    parse(_edited(example, key, hi, at_hi), "cfg.toml")
    _refused(lambda: parse(_edited(example, key, _beyond(hi, True), at_hi), "cfg.toml"), key,
             f"less than or equal to {hi:g}")
    below, words = (lo, "greater than") if open_lo else (_beyond(lo, False), "greater than or equal to")
    _refused(lambda: parse(_edited(example, key, below, at_lo), "cfg.toml"), key, f"{words} {lo:g}")


@pytest.mark.parametrize("key, lo, hi, open_lo, edits", GANTRY_RANGES, ids=[r[0] for r in GANTRY_RANGES])
def test_gantry_ranges(key, lo, hi, open_lo, edits):
    _check_range(parse_gantry_config, GANTRY, key, lo, hi, open_lo, edits)


@pytest.mark.parametrize("key, lo, hi, open_lo, edits", ARM_RANGES, ids=[r[0] for r in ARM_RANGES])
def test_arm_ranges(key, lo, hi, open_lo, edits):
    _check_range(parse_arm_config, ARM, key, lo, hi, open_lo, edits)


def test_arm_time_step_is_bounded_by_the_move_and_by_memory():
    """move.dt is at most duration/20, so at most 500 s (a 1e4 s move); below, the grid over the
    horizon must fit in memory: 2e6 samples of the paper's arm do (about 50 numbers each, 0.8 GB),
    2e7 do not."""
    long_move = {"move.duration": "1e4", "move.t0": "0.0", "move.t_after": "0.0"}
    for dt in (500.0, 1e4 / 2e6):
        parse_arm_config(_edited(ARM, "move.dt", dt, long_move), "cfg.toml")
    _refused(lambda: parse_arm_config(_edited(ARM, "move.dt", _beyond(500.0, True), long_move), "cfg.toml"),
             "move.dt", "less than or equal to 500")
    _refused(lambda: parse_arm_config(_edited(ARM, "move.dt", 0.0, long_move), "cfg.toml"), "move.dt",
             "greater than 0")
    _refused(lambda: parse_arm_config(_edited(ARM, "move.dt", 1e4 / 2e7, long_move), "cfg.toml"), "move.dt",
             f"{1e4 / 2e7:g} s over a 10000 s horizon is 2e+07 samples (at most")


def test_cross_checks_of_the_ranges():
    """A section gives EI and the mass per length within their ranges; a structure carries at
    most a million times its own mass (beyond, its FE modes lose their digits)."""
    data = _edited(GANTRY, "beam.length", 1.2, {})
    del data["beam"]["EI"], data["beam"]["mass_per_length"]
    data["beam"]["section"] = {"shape": "rectangle", "b": 1e-6, "h": 1e-6}     # EI = E b h^3/12
    data["beam"]["material"] = {"E": 1e3, "rho": 1e3}
    _refused(lambda: parse_gantry_config(data, "cfg.toml"), "beam.section",
             f"EI = {1e3 * 1e-6 * 1e-18 / 12:.3g} N m^2")
    # a 20 kg head on a beam of 1.2105 m x 1e-6 kg/m
    _refused(lambda: parse_gantry_config(_edited(GANTRY, "beam.mass_per_length", 1e-6, {}), "cfg.toml"),
             "head.mass", "more than 1e+06 times the beam's")
    # link 2 of 0.75 m x 1e-10 m^2 x 7800 kg/m^3 in a 3.5 kg arm
    _refused(lambda: parse_arm_config(_edited(ARM, "links.2.area", 1e-10, {}), "cfg.toml"), "links.2",
             f"the link's own mass, {0.75 * 1e-10 * 7800:.3g} kg")


# --- grids that would not fit in memory are refused before they are allocated -------------------

def test_check_grid_refuses_beyond_its_cap_and_names_the_numbers():
    cap = MAX_VALUES // 50
    assert check_grid("k", cap, "what", 50) == cap
    assert check_grid("k", cap - 0.5, "what", 50) == cap            # rounded up, still within
    for n in (cap + 1, math.inf, math.nan, 1e300):
        with pytest.raises(InputError) as exc:
            check_grid("move.dt", n, "0.1 s over a 1 s horizon", 50)
        assert str(exc.value) == (f"move.dt: 0.1 s over a 1 s horizon is {n:.3g} samples "
                                  f"(at most {cap:.3g}; 50 numbers each)")
    with pytest.raises(InputError, match=r"^ocp.shooting.step: .* is 11 RK4 steps \(at most 10\)$"):
        check_grid("ocp.shooting.step", 11, "x", unit="RK4 steps", cap=10)


def test_arm_time_grid_cap_is_checked_when_the_file_is_read(tmp_path):
    """10 000 s at 1 ms is 1e7 samples of about 50 numbers (the paper's arm): 4 GB."""
    cfg = edit_toml(ARM, tmp_path, set={"move.t_after": "1e4", "move.dt": "1e-3"})
    with pytest.raises(InputError) as exc:
        load_arm_config(cfg)
    text = str(exc.value)
    assert f"move.dt: 0.001 s over a {0.5 + 1.0 + 1e4:g} s horizon is {(1.5 + 1e4) / 1e-3:.3g} samples" in text


def test_gantry_grids_are_refused_before_the_simulation(tmp_path, capsys):
    """0.4 s at 100 MHz is 4e7 samples of some 170 numbers (12 elements); a head grid of
    1e-300 m steps over its 0.48 m move has 4.8e299 points."""
    cfg = edit_toml(GANTRY, tmp_path, set={"servo.sample_rate_hz": "1e8"}, name="rate.toml")
    line, out = command(["gantry", "simulate"], cfg, tmp_path)
    rc, so, se = run(line, capsys)
    assert_bad_input(rc, so, se, names="servo.sample_rate_hz", problem=f"{0.4 * 1e8:.3g} samples (at most",
                     out_path=out)
    x = ('\n[move.x]\nprofile = "cycloidal"\nstart = 0.2\nend = 0.6\nmax_velocity = 1.0\n'
         'max_acceleration = 10.0\n')
    cfg = edit_toml(GANTRY, tmp_path, remove=["move.head_position"], add={"dynamics": "head_grid_step = 1e-300"},
                    append=x, name="grid.toml")
    rc, so, se = run(command(["gantry", "simulate"], cfg, tmp_path)[0], capsys)
    span = 0.4 * 1.2105003285994373
    assert_bad_input(rc, so, se, names="dynamics.head_grid_step",
                     problem=f"1e-300 m over the head's {span:.3g} m move is {span / 1e-300:.3g} grid points",
                     out_path=out)


@pytest.mark.parametrize("method, key, unit", [("direct", "ocp.direct.step", "intervals"),
                                               ("shooting", "ocp.shooting.step", "RK4 steps")])
def test_solver_grids_are_refused_before_they_are_built(tmp_path, capsys, method, key, unit):
    cfg = edit_toml(ARM, tmp_path, set=ARM_FAST, append=f"{method} = {{ step = 1e-300 }}\n")
    rc, so, se = run(["arm", "solve", cfg, "--method", method, "--out", tmp_path / "out", "--quiet"], capsys)
    assert_bad_input(rc, so, se, names=key, problem=f"is {ARM_HORIZON / 1e-300:.3g} {unit} (at most",
                     out_path=tmp_path / "out")


def test_arm_simulate_output_grid_is_refused_before_the_simulation(tmp_path, capsys):
    """--dt-out 1e-300 over the torques' 2.5 s, and --t-end 1e300 at the default 5 ms."""
    cfg = edit_toml(ARM, tmp_path, set=ARM_FAST)
    line, out = command(["arm", "simulate"], cfg, tmp_path)
    torques = tmp_path / "tau.csv"
    torques.write_text("t,tau1,tau2\n0,0,0\n2.5,0,0\n", encoding="utf-8")
    for extra, problem in ((["--dt-out", "1e-300"], f"is {2.5 / 1e-300:.3g} samples"),
                           (["--t-end", "1e300"], f"is {1e300 / 0.005:.3g} samples")):
        rc, so, se = run([*line, *extra], capsys)
        assert_bad_input(rc, so, se, names="--t-end", problem=problem, out_path=out)


def test_arm_solve_refuses_a_verification_grid_too_large_before_solving(tmp_path, capsys):
    """1000 s of settling at 0.1 ms is 1e7 samples of the simulations (about 30 numbers each)."""
    cfg = edit_toml(ARM, tmp_path, set={**ARM_FAST, "move.dt": "1e-4"},
                    append="verify = { t_settle = 1000.0 }\n")
    line, out = command(["arm", "solve"], cfg, tmp_path)
    rc, so, se = run(line, capsys)
    assert_bad_input(rc, so, se, names="ocp.verify.t_settle",
                     problem=f"1000 s after the 2.5 s horizon at 0.0001 s is {1002.5 / 1e-4:.3g} samples", out_path=out)


# --- non-finite intermediate results, at the end of each computation ---------------------------

def _paper_links(**change) -> list[LinkSpec]:
    cfg = load_arm_config(ARM)
    return [LinkSpec(**{**lc.spec().__dict__, **change}) if i == 0 else lc.spec() for i, lc in enumerate(cfg.links)]


def test_arm_model_build_refuses_numbers_beyond_double_precision():
    """rho*A = 7800 x 1e305 overflows: the link's own modes cannot be computed; at 1e300 each
    link is finite (7.8e303 kg/m) but the arm's equations of motion overflow."""
    with pytest.raises(InputError, match=r"^links\.1: the link's modes are not finite"):
        ArmModel(_paper_links(area=1e305))
    with pytest.raises(InputError, match=r"^links: the arm's equations of motion are not finite at rest"):
        ArmModel(_paper_links(area=1e300))


def test_static_equilibrium_blames_gravity_only_when_the_links_would_bend_too_far():
    """Linear statics of link 2 (a cantilever from the elbow) under 1e300 m/s^2: far beyond the
    model's validity, an InputError naming model.gravity; under 0.1 m/s^2 it bends by a small
    fraction of a per cent, so a Newton's method cut to one iteration is the solver's failure."""
    q = [-0.5, 1.8]
    strong = ArmModel(_paper_links(), ArmOptions(gravity=(1e300, 0.0)))
    with pytest.raises(InputError, match=r"^model\.gravity: .* beyond the model's validity"):
        strong.static_equilibrium(q)
    weak = ArmModel(_paper_links(), ArmOptions(gravity=(0.0, -0.1)))
    assert np.all(np.isfinite(weak.static_equilibrium(q)))
    with pytest.raises(SolverError, match="static equilibrium"):
        weak.static_equilibrium(q, max_iter=1)


def test_arm_simulate_with_a_crushing_gravity_is_an_input_error():
    """Through the library's simulate (the command line's file check refuses 1e300 first)."""
    from flexmotion.arm.simulation import simulate
    model = ArmModel(_paper_links(), ArmOptions(gravity=(1e300, 0.0)))
    with pytest.raises(InputError, match=r"^model\.gravity: "):
        simulate(model, [0.0, 1.0], [[0.0, 0.0], [0.0, 0.0]], [-0.5, 1.8], 0.1, 0.01)


def test_fe_solves_refuse_non_finite_systems():
    beam = BeamModel(1.0, Section(EI=1e300, mass_per_length=1.0), 4).pin(0.0, 1e300).pin(1.0)
    with pytest.raises(BeamModelError, match="not finite"):
        beam.static()
    with pytest.raises(BeamModelError, match="not finite"):       # 12 EI/h^3 overflows
        BeamModel(1.0, Section(EI=1e308, mass_per_length=1.0), 4).pin(0.0).pin(1.0).modes(1)


def test_the_gantry_design_reports_an_overflow_as_a_solver_failure():
    """A beam of 1e100 m (the schema stops at 1 km) overflows the exact frequency solver."""
    from flexmotion.gantry.study import run_design
    g = Gantry(GantryBeam(1e100, Section(EI=7e5, mass_per_length=29.5)), 20.0)
    req = Requirements(170.0, 60e-6, 40e-6, 40.0, 200e-6, 500.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)      # and quietly: one line on the command line
        with pytest.raises(SolverError, match=r"^design: numerical failure .* beam length 1e\+100 m"):
            run_design(g, req, fe_elements=20)


def test_a_non_finite_solution_is_never_reported_as_a_small_error(tmp_path, capsys, monkeypatch):
    """The issue's case: τ = NaN while the tip (from finite states) sits on the path, 1e-12 off.
    With the joint torques made NaN the solve must say non-finite, not converged, and report no
    tip error at all (null in summary.json), however small the finite parts are."""
    evaluate = ArmOCP.evaluate

    def nan_torques(self, *args, **kwargs):
        out = evaluate(self, *args, **kwargs)
        out["tau"] = np.full_like(out["tau"], np.nan)
        return out

    monkeypatch.setattr(ArmOCP, "evaluate", nan_torques)
    cfg = edit_toml(ARM, tmp_path, set={**ARM_FAST, "move.t0": "0.2", "move.duration": "0.6",
                                        "move.t_after": "0.2"})
    rc, so, se = run(["arm", "solve", cfg, "--out", tmp_path / "out", "--quiet", "--no-figures"], capsys)
    assert rc == 3 and "Traceback" not in se and "non-finite solution (tau)" in se, se
    summary = strict_json((tmp_path / "out" / "summary.json").read_text(encoding="utf-8"))
    assert summary["converged"] is False and summary["status"].startswith("non-finite solution (tau)")
    assert summary["non_finite"] == ["tau"]
    for key in ("tip_error_max_m", "tip_error_rms_m", "tip_velocity_error_max_m_s", "cost", "residual"):
        assert summary[key] is None, key
    assert "verification" not in summary           # a non-solution is not simulated


def test_a_finite_solution_reports_its_errors(tmp_path, capsys):
    """The converse: a converged solve has numbers, and an empty non_finite list."""
    cfg = edit_toml(ARM, tmp_path, set={**ARM_FAST, "move.t0": "0.2", "move.duration": "0.6",
                                        "move.t_after": "0.2"})
    rc, so, se = run(["arm", "solve", cfg, "--out", tmp_path / "out", "--quiet", "--no-figures", "--no-verify"],
                     capsys)
    assert rc == 0, se
    summary = strict_json((tmp_path / "out" / "summary.json").read_text(encoding="utf-8"))
    assert summary["non_finite"] == [] and summary["converged"] is True
    assert summary["tip_error_max_m"] > 0 and math.isfinite(summary["tip_error_max_m"])


# --- numbers at the ends of the ranges compute --------------------------------------------------

def test_exact_frequencies_keep_their_digits_for_a_heavy_head_on_a_light_beam():
    """A 1e6 kg head on a clamped–clamped beam of 1e-9 kg (l = 1 mm, EI = 1e-6 N m^2, head at
    0.3 l): the beam's mass is negligible and the fundamental is the spring–mass one,
    ω² = k/M with k = 3 EI l³/(a³ b³) (a, b the head's distances from the ends). The segments'
    frequency parameter λ is then 6e-4, where the closed-form dynamic stiffness cancels to
    nothing (1 − cos λ cosh λ ≈ λ⁴/6 below eps); the relative error of the spring–mass model is
    of the order of the mass ratio, 1e-15."""
    L, EI, m, M = 1e-3, 1e-6, 1e-6, 1e6
    a, b = 0.3 * L, 0.7 * L
    f_spring_mass = math.sqrt(3 * EI * L**3 / (a**3 * b**3) / M) / (2 * math.pi)
    model = BeamModel(L, Section(EI=EI, mass_per_length=m), 1).clamp(0.0).clamp(L).point_mass(a, M)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)       # no division by zero on the way
        f1 = exact_frequencies(model, 1)[0]
    assert f1 == pytest.approx(f_spring_mass, rel=1e-12)


def test_torque_bound_of_a_short_stiff_beam_is_found_at_a_tiny_beta():
    """l = 1 mm, EI = 1e14 N m^2, no head, 1e-6 kg/m: the joint torque is the mismatch moment of
    Eq. (16), 6 EI δ/l² · β/(1+β) = 1.2e17 β N m for δ = 200 um (the beam's inertia adds 1e-14
    of it), so 500 N m is reached at β = 500 l²/(6 EI δ) = 4.2e-15: far below an absolute
    tolerance of 1e-12 in t = β/(1+β), which found β = 0 and failed."""
    length, EI, delta = 1e-3, 1e14, 200e-6
    g = Gantry(GantryBeam(length, Section(EI=EI, mass_per_length=1e-6)), 0.0)
    req = Requirements(170.0, 60e-6, 40e-6, 40.0, delta, 500.0)
    beta = design_window(ClosedFormMethod(g), req).bounds["torque_max"].value
    assert beta == pytest.approx(500.0 * length**2 / (6 * EI * delta), rel=1e-9)


CORNERS = [
    pytest.param({"beam.length": "1e3", "beam.EI": "1e-6", "beam.mass_per_length": "1e6", "head.mass": "1e6",
                  "requirements.acceleration": "1e4"}, id="long-soft-heavy"),
    pytest.param({"beam.length": "1e-3", "beam.EI": "1e14", "beam.mass_per_length": "1e-6", "head.mass": "0.0"},
                 id="short-stiff-light"),
    pytest.param({"beam.length": "1e-3", "beam.EI": "1e-6", "beam.mass_per_length": "1e6", "head.mass": "0.0",
                  "requirements.sync_error_normal": "1.0", "requirements.mismatch_abnormal": "1.0",
                  "requirements.acceleration": "1e4"}, id="short-soft-heavy-large-errors"),
]


@pytest.mark.slow
@pytest.mark.parametrize("edits", CORNERS)
def test_gantry_design_at_the_corners_of_the_ranges(tmp_path, capsys, edits):
    cfg = edit_toml(GANTRY, tmp_path, set=edits, add={"analysis": "fe_elements = 20"})
    line, out = command(["gantry", "design"], cfg, tmp_path)
    rc, so, se = run(line, capsys)
    assert rc == 0 and se == "", se
    design = strict_json((out / "design.json").read_text(encoding="utf-8"))
    point = design["design_point"]
    for key in ("head_error_cf", "head_error_fe", "joint_torque_cf", "joint_torque_fe", "rotation_per_mismatch_max"):
        assert math.isfinite(point[key]), key
    assert all(math.isfinite(f) and f > 0 for f in point["frequencies_fe_hz"])


SIMULATE_ENDS = [
    pytest.param({"move.distance": "1e-9"}, id="distance-1nm"),
    pytest.param({"move.max_acceleration": "1e6", "move.jerk": "1e9", "move.max_velocity": "1e3"}, id="fastest"),
    pytest.param({"drive.stiffness": "1e13"}, id="stiffest-screw"),
    pytest.param({"mismatch.load_force": "[1e9, -1e9]", "mismatch.encoder_offset": "[1.0, -1.0]"},
                 id="largest-mismatch"),
    pytest.param({"move.t_after": "1e-300"}, id="no-time-after"),
    pytest.param({"beam.EI": "1e14", "dynamics.beta": "inf"}, id="stiffest-beam-clamped"),
    # a finite β or joint stiffness too stiff to add to the beam's is held rigid, as the beam
    # model holds one (6 EI β / l = 2e306 N m/rad overflowed the plant)
    pytest.param({"dynamics.beta": "1e300"}, id="beta-1e300"),
    pytest.param({"dynamics": "joint_translational_stiffness = 1e300"}, id="joint-1e300-N/m"),
]


@pytest.mark.parametrize("edits", SIMULATE_ENDS)
def test_gantry_simulate_at_the_ends_of_the_ranges(tmp_path, capsys, edits):
    edits = dict(edits)
    add = {k: edits.pop(k) for k in list(edits) if k == "dynamics"}
    cfg = edit_toml(GANTRY, tmp_path, set=edits, add=add)
    line, out = command(["gantry", "simulate"], cfg, tmp_path)
    rc, so, se = run(line, capsys)
    assert rc == 0 and se == "", se
    data = np.loadtxt(out / "timeseries.csv", delimiter=",", skiprows=1, ndmin=2, comments="#")
    assert np.all(np.isfinite(data))


def test_a_huge_finite_beta_is_the_clamped_limit():
    """β → ∞ is the clamped joint (the limit case of the paper's β): the simulated head error
    approaches the clamped one as the joint's compliance, 1/β (a fitted rate of −1 over
    β = 1e3 ... 1e5), and a spring too stiff to simulate (β = 1e9: 1.2e8 times the beam's own
    rotational stiffness at the joint) is held, within 1e-6 of the clamped response (its
    damping still set from the FE fundamental at that β); at β = 1e300 it is the clamped one."""
    from flexmotion.gantry.dynamics import Preparation, simulate
    from flexmotion.io.gantry_config import load_gantry_config
    setup = load_gantry_config(GANTRY).dynamic_setup()
    prep = Preparation(setup)

    def head_error(beta):
        return simulate(setup, beta, prep).histories["head_error_m"]

    clamped = head_error(math.inf)
    scale = np.max(np.abs(clamped))
    betas = np.array([1e3, 1e4, 1e5])
    errors = [np.max(np.abs(head_error(b) - clamped)) / scale for b in betas]
    rate = np.polyfit(np.log(betas), np.log(errors), 1)[0]
    assert abs(rate + 1) < 0.05, rate
    assert np.max(np.abs(head_error(1e9) - clamped)) < 1e-6 * scale
    assert np.array_equal(head_error(1e300), clamped)


ARM_ENDS = [
    pytest.param({"links.1.modulus": "1e13", "links.2.modulus": "1e13"}, id="stiffest"),
    pytest.param({"links.1.second_moment": "10.0", "links.2.second_moment": "10.0"}, id="thickest"),
    pytest.param({"links.1.density": "0.1", "links.2.density": "0.1"}, id="lightest"),
    pytest.param({"links.2.tip_mass": "1e4", "links.2.hub_inertia": "1e4"}, id="heaviest-tip"),
    pytest.param({f"links.{i}.{k}": v for i in (1, 2) for k, v in (("density", "1e5"), ("area", "10.0"))},
                 id="heaviest-links"),
]


@pytest.mark.parametrize("edits", ARM_ENDS)
def test_arm_rigid_torques_at_the_ends_of_the_ranges(tmp_path, capsys, edits):
    cfg = edit_toml(ARM, tmp_path, set={**ARM_FAST, **edits})
    line, out = command(["arm", "rigid-torques"], cfg, tmp_path)
    rc, so, se = run(line, capsys)
    assert rc == 0 and se == "", se
    data = np.loadtxt(out, delimiter=",", skiprows=1, ndmin=2, comments="#")
    assert np.all(np.isfinite(data)) and data.shape == (1251, 3)


# --- sizes: models and tables that would not finish -------------------------------------------

def _arm_with_links(n: int, modes: int) -> dict:
    data = tomllib.loads(ARM.read_text(encoding="utf-8"))
    link = dict(data["links"][1], modes=modes, elements=max(10, modes))
    data["links"] = [dict(link) for _ in range(n)]
    data.pop("ocp"), data.pop("move")
    return data


@pytest.mark.parametrize("n, modes, key, problem", [
    (9, 1, "links", "at most 8"),
    (2, 13, "links.1.modes", "less than or equal to 12"),
    (4, 10, "links", "44 coordinates (at most 40"),
])
def test_arm_models_too_large_to_build_are_refused(n, modes, key, problem):
    with pytest.raises(InputError) as err:
        parse_arm_config(_arm_with_links(n, modes), "arm.toml")
    assert f"arm.toml: {key}" in str(err.value) and problem in str(err.value), str(err.value)
    parse_arm_config(_arm_with_links(8, 4), "arm.toml")       # 40 coordinates: the largest accepted


def test_too_many_via_points_are_refused():
    data = tomllib.loads(ARM.read_text(encoding="utf-8"))
    data["move"] |= {"shape": "spline", "via": [[0.9, 0.3 + 0.5 * (k + 1) / 1002] for k in range(1001)]}
    with pytest.raises(InputError, match=r"arm.toml: move.via: .*at most 1000"):
        parse_arm_config(data, "arm.toml")


@pytest.mark.parametrize("sub, positions", [("modes", "0"), ("modes", "10001"), ("error", "1"), ("error", "10001")])
def test_head_position_counts_are_bounded(capsys, sub, positions):
    extra = ["--beta", "1"] if sub == "error" else []
    rc, out, err = run(["gantry", sub, GANTRY, *extra, "--positions", positions], capsys)
    assert_bad_input(rc, out, err, names="--positions", problem="must be in [")


@pytest.mark.parametrize("value, accepted", [(0.0, True), (5e-324, False), (1e-310, False), (0.999e-3, False),
                                             (1e-3, True)])
def test_a_derivative_filter_is_off_or_at_least_a_millihertz(value, accepted):
    """Found by the fuzzer: a denormal filter frequency passed validation and then made the
    loop's discretisation singular (LinAlgError). 0 is no filter; from 1 mHz it computes."""
    data = _edited(GANTRY, "servo.derivative_filter_hz", value, {})
    if accepted:
        parse_gantry_config(data, "cfg.toml")
    else:
        _refused(lambda: parse_gantry_config(data, "cfg.toml"), "servo", "at least 0.001 Hz")
