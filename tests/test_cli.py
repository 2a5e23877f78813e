"""The ``flexmotion`` command line.

Bad input (project standard): one line on stderr naming the key or option and the problem,
exit status 2, no traceback, nothing written to ``--out``. Good input: strict JSON, the report
and the figures, and closed forms that agree with the FE model where both are exact (statics).
"""

from __future__ import annotations

import contextlib
import io
import math
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_support import assert_bad_input, edit_toml, run, strict_json

from flexmotion.cli import main
from flexmotion.errors import InputError
from flexmotion.io.gantry_config import load_gantry

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "gantry_chip_mounter.toml"
FIGURE_PREFIXES = ("fig04", "fig05", "fig06", "fig08", "fig09", "fig11")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
BOUND_KEYS = {"bandwidth_min", "head_error_min", "torque_max"}


# --- helpers ---------------------------------------------------------------------------------

def dense_worst_head_error(beta, xi):
    """Worst head error of the example on a dense head-position grid (closed form)."""
    from flexmotion.gantry import closed_form as cf
    case = load_gantry(EXAMPLE)
    g, req = case.gantry, case.requirements
    w_a, P_a = g.inertia_loads(req.acceleration)
    return float(np.max(cf.worst_head_error(xi, beta, req.sync_error_normal, w_a, P_a, g.length, g.EI)))


def write_example(tmp_path: Path, *, name: str = "gantry.toml", **edits) -> Path:
    """A modified copy of the gantry example (see cli_support.edit_toml)."""
    return edit_toml(EXAMPLE, tmp_path, name=name, **edits)



def argv_for(sub: str, cfg: Path, out_dir: Path) -> list:
    return {"design": ["gantry", "design", cfg, "--out", out_dir],
            "error": ["gantry", "error", cfg, "--beta", "1"],
            "modes": ["gantry", "modes", cfg]}[sub]


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


# --- bad input in the file -------------------------------------------------------------------

# (edits to the example, the key the message must name, the problem it must state)
FILE_CASES = [
    pytest.param(dict(remove=["requirements.torque_limit"]), "requirements.torque_limit",
                 "required key is missing", id="missing-requirements.torque_limit"),
    pytest.param(dict(remove=["head"]), "head", "required key is missing", id="missing-head-table"),
    pytest.param(dict(add={"beam": "colour = 1"}), "beam.colour", "unknown key", id="unknown-beam.colour"),
    pytest.param(dict(rename={"carriage": "carriages"}), "carriages", "unknown key", id="misspelt-table-carriages"),
    pytest.param(dict(add={"": "titel = 'x'"}), "titel", "unknown key", id="misspelt-top-level-key"),
    pytest.param(dict(set={"beam.length": "-1.2"}), "beam.length", "greater than or equal to 0.001",
                 id="beam.length-negative"),
    pytest.param(dict(set={"beam.length": "0"}), "beam.length", "greater than or equal to 0.001",
                 id="beam.length-zero"),
    pytest.param(dict(set={"beam.length": "0.0"}), "beam.length", "greater than or equal to 0.001",
                 id="beam.length-zero-float"),
    pytest.param(dict(set={"beam.EI": "0"}), "beam.EI", "greater than or equal to 1e-06", id="beam.EI-zero"),
    pytest.param(dict(set={"beam.EI": "-5"}), "beam.EI", "greater than or equal to 1e-06", id="beam.EI-negative"),
    pytest.param(dict(set={"beam.mass_per_length": "-1.0"}), "beam.mass_per_length", "greater than or equal to 1e-06",
                 id="beam.mass_per_length-negative"),
    pytest.param(dict(set={"analysis.betas": "[0.0, -0.5, 1.0]"}), "analysis.betas", "greater than or equal to 0",
                 id="analysis.betas-negative"),
    pytest.param(dict(set={"analysis.betas": "[0.0, nan]"}), "analysis.betas", "greater than or equal to 0",
                 id="analysis.betas-nan"),
    pytest.param(dict(add={"analysis": "design_beta = -1.0"}), "analysis.design_beta", "greater than or equal to 0",
                 id="analysis.design_beta-negative"),
    pytest.param(dict(set={"head.travel": "[0.2, 1.3]"}), "head.travel", "less than or equal to 1",
                 id="head.travel-past-end"),
    pytest.param(dict(set={"head.travel": "[-0.1, 0.5]"}), "head.travel", "greater than or equal to 0",
                 id="head.travel-before-start"),
    pytest.param(dict(set={"head.travel": "[0.7, 0.3]"}), "head.travel", "travel start must be less than travel end",
                 id="head.travel-reversed"),
    pytest.param(dict(set={"head.travel": "[0.5, 0.5]"}), "head.travel", "travel start must be less than travel end",
                 id="head.travel-empty"),
    pytest.param(dict(set={"head.mass": '"abc"'}), "head.mass", "valid number", id="head.mass-string"),
    pytest.param(dict(set={"requirements.acceleration": '"40"'}), "requirements.acceleration", "valid number",
                 id="requirements.acceleration-numeric-string"),
    pytest.param(dict(set={"requirements.torque_limit": "nan"}), "requirements.torque_limit", "finite number",
                 id="requirements.torque_limit-nan"),
    pytest.param(dict(set={"beam.length": "inf"}), "beam.length", "finite number", id="beam.length-inf"),
    pytest.param(dict(set={"head.offset_z": "-inf"}), "head.offset_z", "finite number", id="head.offset_z-minus-inf"),
]


@pytest.mark.parametrize("edits, key, problem", FILE_CASES)
def test_bad_value_in_file(tmp_path, edits, key, problem):
    """Against the loader: one line, the key right after the file name, as "FILE: key: problem"
    (or "FILE: key.<index>: ...")."""
    cfg = write_example(tmp_path, **edits)
    with pytest.raises(InputError) as exc:
        load_gantry(cfg)
    line = str(exc.value)
    assert "\n" not in line
    assert re.match(rf"{re.escape(str(cfg))}: {re.escape(key)}(\.\d+)?: ", line), line
    assert problem in line, line


@pytest.mark.parametrize("sub", ["design", "error", "modes"])
@pytest.mark.parametrize("edits, key, problem", [FILE_CASES[0], FILE_CASES[5], FILE_CASES[13]])
def test_bad_value_in_file_from_the_command_line(tmp_path, capsys, sub, edits, key, problem):
    """The loader's error mapped to the command line's standard by every command."""
    cfg = write_example(tmp_path, **edits)
    out_dir = tmp_path / "out"
    rc, out, err = run(argv_for(sub, cfg, out_dir), capsys)
    assert_bad_input(rc, out, err, names=key, problem=problem, out_dir=out_dir)
    assert re.match(rf"flexmotion: error: {re.escape(str(cfg))}: {re.escape(key)}(\.\d+)?: ", err), err


def _missing(tmp_path):
    return tmp_path / "no_such_file.toml"


def _directory(tmp_path):
    d = tmp_path / "a_folder.toml"
    d.mkdir()
    return d


def _not_toml(tmp_path):
    p = tmp_path / "broken.toml"
    p.write_text(EXAMPLE.read_text(encoding="utf-8").replace("[analysis]", "[analysis"), encoding="utf-8")
    return p


def _not_utf8(tmp_path):
    p = tmp_path / "latin1.toml"
    data = EXAMPLE.read_bytes()
    assert b'title = "Chip' in data
    p.write_bytes(data.replace(b'title = "Chip', b'title = "\xe9\xff Chip'))
    return p


def _binary(tmp_path):
    p = tmp_path / "binary.toml"
    p.write_bytes(bytes(range(256)))
    return p


@pytest.mark.parametrize("sub", ["design", "error", "modes"])
@pytest.mark.parametrize("make, problem", [
    pytest.param(_missing, "cannot read file", id="does-not-exist"),
    pytest.param(_directory, "cannot read file", id="a-directory"),
    pytest.param(_not_toml, "not valid TOML", id="invalid-toml"),
    pytest.param(_not_utf8, "cannot read file", id="invalid-utf8"),
    pytest.param(_binary, "cannot read file", id="binary-junk"),
])
def test_unreadable_file(tmp_path, capsys, sub, make, problem):
    path = make(tmp_path)
    out_dir = tmp_path / "out"
    rc, out, err = run(argv_for(sub, path, out_dir), capsys)
    assert_bad_input(rc, out, err, names=str(path), problem=problem, out_dir=out_dir)


# --- bad options -----------------------------------------------------------------------------

@pytest.mark.parametrize("sub", ["error", "modes"])
@pytest.mark.parametrize("value, problem", [
    pytest.param("-1", "must be >= 0", id="negative"),
    pytest.param("-1e-9", "must be >= 0", id="slightly-negative"),
    pytest.param("-inf", "must be >= 0", id="minus-inf"),
    pytest.param("nan", "not a number", id="nan"),
    pytest.param("abc", "not a number", id="not-a-number"),
    pytest.param("", "not a number", id="empty"),
])
def test_bad_beta_option(capsys, sub, value, problem):
    rc, out, err = run(["gantry", sub, EXAMPLE, "--beta", value], capsys)
    assert_bad_input(rc, out, err, names="--beta", problem=problem)


@pytest.mark.parametrize("argv, names", [
    pytest.param(["gantry", "error", EXAMPLE, "--beta", "1", "--positions", "1"], "--positions",
                 id="error-positions-1"),
    pytest.param(["gantry", "modes", EXAMPLE, "--positions", "0"], "--positions", id="modes-positions-0"),
    pytest.param(["gantry", "modes", EXAMPLE, "--positions", "x"], "--positions", id="modes-positions-not-int"),
    pytest.param(["gantry", "error", EXAMPLE], "--beta", id="error-without-beta"),
])
def test_bad_other_options(capsys, argv, names):
    rc, out, err = run(argv, capsys)
    assert_bad_input(rc, out, err, names=names, problem="")


def test_design_without_out_is_usage_error(capsys):
    rc, out, err = run(["gantry", "design", EXAMPLE], capsys)
    assert_bad_input(rc, out, err, names="--out", problem="Missing option")


def test_beta_with_trailing_newline_still_one_line(capsys):
    # float() accepts surrounding whitespace, so "-1\n" reaches the ">= 0" check, which echoes
    # the raw text: the message must still be one line.
    rc, out, err = run(["gantry", "error", EXAMPLE, "--beta", "-1\n"], capsys)
    assert_bad_input(rc, out, err, names="--beta", problem="must be >= 0")


def test_unknown_quoted_key_with_newline_still_one_line(tmp_path, capsys):
    # TOML allows any string as a quoted key; the message names it and must stay one line.
    cfg = write_example(tmp_path, add={"beam": '"col\\nour" = 1'})
    rc, out, err = run(["gantry", "error", cfg, "--beta", "1"], capsys)
    assert_bad_input(rc, out, err, names="beam", problem="unknown key")


def test_console_script_bad_input(tmp_path):
    """The installed ``flexmotion`` script (not only main()): exit status 2, no traceback."""
    exe = shutil.which("flexmotion") or str(Path(sys.executable).parent / "flexmotion")
    assert Path(exe).exists(), "the flexmotion console script is not installed"
    cfg = write_example(tmp_path, set={"beam.length": "-1.2"})
    out_dir = tmp_path / "out"
    proc = subprocess.run([exe, "gantry", "design", str(cfg), "--out", str(out_dir)],
                          capture_output=True, text=True, timeout=120)
    assert_bad_input(proc.returncode, proc.stdout, proc.stderr, names="beam.length",
                     problem="greater than or equal to 0.001", out_dir=out_dir)


# --- good input: design ----------------------------------------------------------------------

@pytest.fixture(scope="module")
def design_run(tmp_path_factory):
    """One design run of the shipped example: (exit status, stdout, stderr, out folder)."""
    out_dir = tmp_path_factory.mktemp("design") / "out"
    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        rc = main(["gantry", "design", str(EXAMPLE), "--out", str(out_dir)])
    return rc, so.getvalue(), se.getvalue(), out_dir


@pytest.mark.slow
def test_design_exit_status_and_files(design_run):
    rc, out, err, out_dir = design_run
    assert rc == 0, err
    assert "Traceback" not in err
    assert (out_dir / "design.json").is_file()
    assert (out_dir / "report.md").is_file()
    pngs = sorted(out_dir.glob("*.png"))
    for prefix in FIGURE_PREFIXES:
        assert [p for p in pngs if p.name.startswith(prefix)], f"no {prefix}*.png in {[p.name for p in pngs]}"
    for p in pngs:
        assert p.read_bytes()[:8] == PNG_SIGNATURE, p.name
    assert not list(out_dir.parent.glob(".out.*")), "temporary folder left beside --out"
    # every file is counted, the figures among them
    assert f"wrote {len(list(out_dir.iterdir()))} files to {out_dir}: design.json, report.md, run.json and " \
           f"{len(pngs)} figures" in out


@pytest.mark.slow
def test_design_json_is_strict_with_bounds(design_run):
    out_dir = design_run[3]
    data = strict_json((out_dir / "design.json").read_text(encoding="utf-8"))
    for name in ("beta_bounds", "beta_bounds_fe"):
        assert BOUND_KEYS <= set(data[name]), (name, data[name])
        for k in BOUND_KEYS:
            v = data[name][k]
            assert v is None or (isinstance(v, float) and math.isfinite(v) and v >= 0), (name, k, v)
    for name in ("feasible_beta", "feasible_beta_fe"):
        win = data[name]
        assert win is None or (isinstance(win, list) and len(win) == 2), (name, win)
        if win is not None:
            lo, hi = win
            assert lo is not None and (hi is None or lo <= hi), (name, win)
    # the example has a window (Park et al.: about 0.87 .. 1.0)
    assert data["feasible_beta"] is not None
    # without a settling requirement the outputs are those of the paper's procedure alone
    assert set(data["beta_bounds"]) == set(data["beta_bounds_fe"]) == BOUND_KEYS
    assert "settling" not in data["design_point"] and "settling_bound" not in data


@pytest.mark.slow
def test_design_static_bounds_closed_form_equal_fe(design_run):
    """Head error and torque are statics, where closed forms and FE are both exact: two
    independent methods must give the same bounds."""
    data = strict_json((design_run[3] / "design.json").read_text(encoding="utf-8"))
    cf, fe = data["beta_bounds"], data["beta_bounds_fe"]
    for k in ("head_error_min", "torque_max"):
        assert cf[k] is not None and fe[k] is not None, (k, cf[k], fe[k])
        assert fe[k] == pytest.approx(cf[k], rel=1e-7), k


@pytest.mark.slow
def test_design_stdout_has_table(design_run):
    rc, out, err, out_dir = design_run
    lines = out.splitlines()
    head = next(i for i, ln in enumerate(lines) if ln.startswith("bound"))
    assert {"closed_form", "fe"} <= set(lines[head].split())
    assert set(lines[head + 1].replace(" ", "")) == {"-"}
    rows = {ln.split()[0]: ln for ln in lines[head + 2: head + 5]}
    assert set(rows) == BOUND_KEYS
    assert lines[head + 5].startswith("feasible beta")
    assert f"wrote 10 files to {out_dir}: design.json, " in out


@pytest.mark.slow
def test_design_report_shows_every_figure(design_run):
    out_dir = design_run[3]
    report = (out_dir / "report.md").read_text(encoding="utf-8")
    assert report.startswith("# ")
    for p in out_dir.glob("*.png"):
        assert f"]({p.name})" in report, p.name


def _copy_of_good_output(design_run, tmp_path) -> Path:
    assert design_run[0] == 0
    out_dir = tmp_path / "out"
    shutil.copytree(design_run[3], out_dir)
    return out_dir


FAST = dict(add={"analysis": "fe_elements = 20"})  # a quicker design run for the folder tests


@pytest.mark.slow
def test_design_twice_into_same_out_overwrites(design_run, tmp_path, capsys):
    out_dir = _copy_of_good_output(design_run, tmp_path)
    cfg = write_example(tmp_path, set={"title": '"second run"'}, **FAST)
    rc, out, err = run(["gantry", "design", cfg, "--out", out_dir, "--quiet"], capsys)
    assert rc == 0, err
    data = strict_json((out_dir / "design.json").read_text(encoding="utf-8"))
    assert data["input"]["title"] == "second run"
    assert data["input"]["analysis"]["fe_elements"] == 20
    assert (out_dir / "report.md").read_text(encoding="utf-8").startswith("# second run\n")
    assert not list(tmp_path.glob(".out.*")), "temporary folder left beside --out"


@pytest.mark.slow
@pytest.mark.parametrize("edits", [
    pytest.param(dict(remove=["requirements.torque_limit"]), id="missing-key"),
    pytest.param(dict(set={"beam.length": "-1.2"}), id="negative-length"),
    pytest.param(dict(set={"head.travel": "[0.2, 1.3]"}), id="travel-off-beam"),
])
def test_bad_run_keeps_previous_good_output(design_run, tmp_path, capsys, edits):
    out_dir = _copy_of_good_output(design_run, tmp_path)
    before = snapshot(out_dir)
    cfg = write_example(tmp_path, **edits)
    rc, out, err = run(["gantry", "design", cfg, "--out", out_dir], capsys)
    assert rc == 2 and "Traceback" not in err and len(err.splitlines()) == 1, err
    assert snapshot(out_dir) == before


@pytest.mark.slow
def test_failure_while_writing_keeps_previous_output(design_run, tmp_path, capsys, monkeypatch):
    """All or nothing: a run that fails after design.json and some figures were written leaves
    the old folder exactly as it was, and no temporary folder."""
    from flexmotion.plots import gantry as gantry_plots
    out_dir = _copy_of_good_output(design_run, tmp_path)
    before = snapshot(out_dir)
    real = gantry_plots.design_figure_builders

    def failing(study):
        figs = dict(real(study))

        def boom():
            raise RuntimeError("disk full (simulated)")
        figs["fig11_head_error"] = boom
        return figs

    monkeypatch.setattr(gantry_plots, "design_figure_builders", failing)
    cfg = write_example(tmp_path, set={"title": '"never written"'}, **FAST)
    try:
        rc = main(["gantry", "design", str(cfg), "--out", str(out_dir), "--quiet"])
    except RuntimeError:
        rc = None
    capsys.readouterr()
    assert rc != 0
    assert snapshot(out_dir) == before
    assert not list(tmp_path.glob(".out.*")), "temporary folder left beside --out"


@pytest.mark.slow
def test_design_rerun_leaves_no_stale_figure(design_run, tmp_path, capsys):
    """The folder after a run holds that run's output only: without a carriage there is no
    Fig. 9, so the previous run's fig09 (for another gantry) must not stay beside the new report."""
    out_dir = _copy_of_good_output(design_run, tmp_path)
    assert list(out_dir.glob("fig09*.png"))
    cfg = write_example(tmp_path, remove=["carriage"], **FAST)
    rc, out, err = run(["gantry", "design", cfg, "--out", out_dir, "--quiet"], capsys)
    assert rc == 0, err
    assert "fig09" not in (out_dir / "report.md").read_text(encoding="utf-8")
    assert not list(out_dir.glob("fig09*.png")), "stale fig09 from the previous run left in --out"


def test_design_out_is_an_existing_file(tmp_path, capsys):
    """--out naming a file is bad input: one line naming --out, exit 2, the file untouched."""
    cfg = write_example(tmp_path, **FAST)
    target = tmp_path / "out"
    target.write_text("not a folder\n")
    rc, out, err = run(["gantry", "design", cfg, "--out", target, "--quiet"], capsys)
    assert_bad_input(rc, out, err, names="--out", problem="")
    assert target.read_text() == "not a folder\n"


@pytest.mark.slow
def test_design_low_acceleration(tmp_path, capsys):
    """A valid input (the schema allows any acceleration >= 0): a gantry driven at 10 m/s^2
    must design without a solver failure; its worst head error sits at the end of the travel."""
    cfg = write_example(tmp_path, set={"requirements.acceleration": "10.0"}, **FAST)
    out_dir = tmp_path / "out"
    rc, out, err = run(["gantry", "design", cfg, "--out", out_dir, "--quiet"], capsys)
    assert rc == 0, err
    strict_json((out_dir / "design.json").read_text(encoding="utf-8"))


# --- good input: modes and error -------------------------------------------------------------

def test_modes_json(capsys):
    rc, out, err = run(["gantry", "modes", EXAMPLE, "--json"], capsys)
    assert rc == 0, err
    data = strict_json(out)
    betas = [0.0, 0.5, 0.87, 1.0, 2.0, None]  # the example's analysis.betas, inf as null
    assert [r["beta"] for r in data["rows"]] == betas
    assert len(data["xi"]) == 5
    for r in data["rows"]:
        assert len(r["bare_exact_hz"]) == 3
        assert len(r["fe_with_head_hz"]) == len(data["xi"])
        assert all(len(f) == 3 and f == sorted(f) and f[0] > 0 for f in r["fe_with_head_hz"])
    fundamentals = [r["bare_exact_hz"][0] for r in data["rows"]]
    assert fundamentals == sorted(fundamentals)  # stiffer joints, higher frequency


def test_modes_beta_options(capsys):
    rc, out, err = run(["gantry", "modes", EXAMPLE, "--json", "--beta", "1", "--beta", "inf",
                        "--positions", "1"], capsys)
    assert rc == 0, err
    data = strict_json(out)
    assert [r["beta"] for r in data["rows"]] == [1.0, None]
    assert data["xi"] == [0.5]


@pytest.mark.parametrize("beta", ["1", "0", "inf"])
def test_error_json_two_methods_agree(capsys, beta):
    rc, out, err = run(["gantry", "error", EXAMPLE, "--beta", beta, "--json"], capsys)
    assert rc == 0, err
    data = strict_json(out)
    assert data["beta"] == (None if beta == "inf" else float(beta))
    worst, worst_fe = data["worst_head_error_m"], data["worst_head_error_fe_m"]
    assert len(worst) == len(worst_fe) == len(data["xi"]) == 11
    assert all(isinstance(v, float) and v > 0 for v in worst)
    # the maximum over the whole travel: at least the table's, and the dense-grid value
    xi = np.linspace(0, 1, 20001)
    assert data["max_head_error_m"] >= max(worst)
    assert data["max_head_error_m"] == pytest.approx(dense_worst_head_error(float(beta), xi), rel=1e-9)
    assert worst_fe == pytest.approx(worst, rel=1e-8)


def test_error_table(capsys):
    rc, out, err = run(["gantry", "error", EXAMPLE, "--beta", "1", "--positions", "3"], capsys)
    assert rc == 0, err
    lines = out.splitlines()
    assert lines[1].startswith("xi ")
    assert [ln.split()[0] for ln in lines[2:5]] == ["0.000", "0.500", "1.000"]
    assert "the 60 um limit" in lines[-1]
