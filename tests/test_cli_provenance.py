"""Which run produced a result, and whether it may be used (issue 9, sections 4 and 2).

- Every output folder holds a run.json written with its other files: the command line, each
  input's path and SHA-256, the versions, the start and end times, the status.
- Ctrl-C exits 130 and says what --out holds: the previous run's results (named, with the
  start time from their run.json), nothing, or this run's complete results.
- An unconverged or non-finite ``arm solve`` trajectory.csv starts with a NOT CONVERGED / NOT
  FINITE line, and the project's CSV reader refuses it.
"""

from __future__ import annotations

import hashlib
import json
import platform
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

import click
import numpy as np
import pytest
from cli_support import assert_bad_input, edit_toml, run, strict_json

from flexmotion.io.arm_config import load_torques

ROOT = Path(__file__).resolve().parents[1]
GANTRY = ROOT / "examples" / "gantry_chip_mounter.toml"
ARM = ROOT / "examples" / "arm_paper.toml"
ARM_FAST = {"links.1.elements": "4", "links.2.elements": "4"}
SOLVE_FAST = {**ARM_FAST, "move.t0": "0.2", "move.duration": "0.6", "move.t_after": "0.3", "move.dt": "0.005"}
TORQUES = "t,tau1,tau2\n0,0,0\n0.1,0.01,0\n0.2,0,0\n"
DEPENDENCIES = ("numpy", "scipy", "casadi", "pydantic", "click", "matplotlib")
PREVIOUS_START = "2001-02-03T04:05:06.000Z"


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def utc(text: str) -> datetime:
    assert text.endswith("Z"), text
    return datetime.fromisoformat(text[:-1] + "+00:00")


def previous_result(tmp_path: Path, files=("design.json", "report.md")) -> Path:
    """A folder that holds an earlier run's complete result, its run.json included."""
    out = tmp_path / "out"
    out.mkdir()
    for name in files:
        (out / name).write_text(f"previous {name}\n")
    (out / "run.json").write_text(json.dumps({"started": PREVIOUS_START, "status": "ok"}) + "\n")
    return out


def interrupt(*args, **kwargs):
    raise KeyboardInterrupt


def message(err: str) -> list[str]:
    """stderr without the blank line click prints to close the terminal's ^C echo."""
    return [ln for ln in err.splitlines() if ln.strip()]


# --- run.json --------------------------------------------------------------------------------

def test_run_json_says_which_run_wrote_the_folder(tmp_path, capsys):
    cfg = edit_toml(ARM, tmp_path, set=ARM_FAST)
    tau = tmp_path / "tau.csv"
    tau.write_text(TORQUES)
    out = tmp_path / "out"
    argv = ["arm", "simulate", str(cfg), "--torques", str(tau), "--out", str(out), "--q0", "0.1,0.9"]
    before = datetime.now(UTC)
    rc, so, se = run(argv, capsys)
    after = datetime.now(UTC)
    assert rc == 0, se
    rec = strict_json((out / "run.json").read_text(encoding="utf-8"))
    assert rec["command"] == ["flexmotion", *argv]
    assert rec["cwd"] == str(Path.cwd())
    assert rec["inputs"] == {
        "config": {"path": str(cfg.resolve()), "sha256": hashlib.sha256(cfg.read_bytes()).hexdigest()},
        "torques": {"path": str(tau.resolve()), "sha256": hashlib.sha256(tau.read_bytes()).hexdigest()}}
    assert rec["flexmotion_version"] == metadata.version("flexmotion")
    assert rec["python"] == platform.python_version()
    assert rec["dependencies"] == {name: metadata.version(name) for name in DEPENDENCIES}
    # ISO 8601 in UTC, to the millisecond: the start before the end, both within the run
    start, end = utc(rec["started"]), utc(rec["finished"])
    assert before.replace(microsecond=before.microsecond // 1000 * 1000) <= start <= end <= after
    assert rec["status"] == "ok"


def test_a_sweep_folder_has_its_run_json(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["gantry", "sweep", str(GANTRY), "--beta", "0.5:1:2", "--out", str(out), "--quiet"]
    rc, so, se = run(argv, capsys)
    assert rc == 0, se
    rec = strict_json((out / "run.json").read_text(encoding="utf-8"))
    assert rec["command"] == ["flexmotion", *argv] and rec["status"] == "ok"
    assert rec["inputs"]["config"]["sha256"] == hashlib.sha256(GANTRY.read_bytes()).hexdigest()


def test_interrupt_after_writing_says_the_results_are_complete(tmp_path, capsys, monkeypatch):
    """Ctrl-C after the folder was written (while the summary is printed): exit 130, and the
    line says the folder holds this run's results, whose run.json (gantry) is there."""
    from flexmotion.io import gantry_dynamics_output
    monkeypatch.setattr(gantry_dynamics_output, "simulation_text", interrupt)
    out = tmp_path / "out"
    rc, so, se = run(["gantry", "simulate", GANTRY, "--out", out, "--quiet"], capsys)
    assert rc == 130 and "Traceback" not in se
    assert message(se) == [f"flexmotion: aborted after writing {out}"]
    rec = strict_json((out / "run.json").read_text(encoding="utf-8"))
    assert rec["status"] == "ok"
    assert rec["inputs"]["config"]["sha256"] == hashlib.sha256(GANTRY.read_bytes()).hexdigest()
    assert {"timeseries.csv", "summary.json", "run.json"} <= {p.name for p in out.iterdir()}


# --- interrupts ------------------------------------------------------------------------------

def test_interrupt_keeps_and_names_the_previous_result(tmp_path, capsys, monkeypatch):
    """Ctrl-C during a rerun: exit 130, the old folder untouched, and the line says that it
    still holds the previous run's results, and which run that was."""
    monkeypatch.setattr("flexmotion.gantry.study.run_design", interrupt)
    out = previous_result(tmp_path)
    before = snapshot(out)
    rc, so, se = run(["gantry", "design", GANTRY, "--out", out, "--quiet"], capsys)
    assert rc == 130 and "Traceback" not in se
    assert message(se) == [f"flexmotion: aborted, nothing written: {out} still holds the previous run's "
                           f"results (run.json: started {PREVIOUS_START})"]
    assert snapshot(out) == before
    assert not list(tmp_path.glob(".out.*"))


def test_interrupt_while_the_files_move_in_puts_the_previous_result_back(tmp_path, capsys, monkeypatch):
    """Ctrl-C in the middle of moving the new files in (a real arm simulation): the previous
    files are put back and the line says the folder still holds them."""
    cfg = edit_toml(ARM, tmp_path, set=ARM_FAST)
    tau = tmp_path / "tau.csv"
    tau.write_text(TORQUES)
    out = previous_result(tmp_path, files=("sim.csv", "sim.json", "sim.png"))
    before = snapshot(out)
    real, moved_in = Path.replace, []

    def replace(path, target):
        if Path(target).parent == out and path.parent.name.startswith(".out."):
            moved_in.append(path.name)
            if len(moved_in) == 2:          # one new file is in, the previous ones are aside
                raise KeyboardInterrupt
        return real(path, target)
    monkeypatch.setattr(Path, "replace", replace)
    rc, so, se = run(["arm", "simulate", cfg, "--torques", tau, "--out", out, "--q0", "0.1,0.9"], capsys)
    monkeypatch.undo()
    assert len(moved_in) == 2, "the interrupt did not come while the new files moved in"
    assert rc == 130 and "Traceback" not in se
    assert message(se)[-1].startswith(f"flexmotion: aborted, nothing written: {out} still holds the previous run's")
    assert snapshot(out) == before
    assert not list(tmp_path.glob(".out.*"))


def test_interrupt_into_a_new_folder_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("flexmotion.arm.inverse_dynamics.solve", interrupt)
    cfg = edit_toml(ARM, tmp_path, set=ARM_FAST)
    out = tmp_path / "out"
    rc, so, se = run(["arm", "solve", cfg, "--out", out, "--quiet"], capsys)
    assert rc == 130 and "Traceback" not in se
    assert message(se) == [f"flexmotion: aborted, nothing written to {out}"]
    assert not out.exists() and not list(tmp_path.glob(".out.*"))


def test_click_abort_exits_130_too(capsys, monkeypatch):
    """click's Abort (what click makes of ^C and ^D at a prompt) is an interrupt as well."""
    def abort(*args, **kwargs):
        raise click.exceptions.Abort()
    monkeypatch.setattr("flexmotion.gantry.closed_form.natural_frequency", abort)
    rc, so, se = run(["gantry", "modes", GANTRY], capsys)
    assert rc == 130 and message(se) == ["flexmotion: aborted"]


# --- unconverged and non-finite trajectories -------------------------------------------------

def solve_unconverged(tmp_path: Path, capsys, name: str = "o"):
    cfg = edit_toml(ARM, tmp_path, set=SOLVE_FAST, append="direct = { max_iter = 1 }\n", name=f"{name}.toml")
    out = tmp_path / name
    rc, so, se = run(["arm", "solve", cfg, "--out", out, "--no-verify", "--no-figures", "--quiet"], capsys)
    assert rc == 3 and "Traceback" not in se, se
    return out


def test_an_unconverged_trajectory_says_so_in_its_first_line(tmp_path, capsys):
    out = solve_unconverged(tmp_path, capsys)
    summary = strict_json((out / "summary.json").read_text())
    first, header = (out / "trajectory.csv").read_text().splitlines()[:2]
    assert first == (f"# NOT CONVERGED: direct status 'iteration limit', residual {summary['residual']:.3e} "
                     "after 1 iterations; do not use these torques")
    assert header.startswith("t_s,q1_rad,q2_rad,")
    assert strict_json((out / "run.json").read_text())["status"] == "unconverged"
    # the project's own reader refuses it, naming the file, the line and the mark
    rc, so, se = run(["arm", "simulate", ARM, "--torques", out / "trajectory.csv", "--out", tmp_path / "sim"], capsys)
    assert_bad_input(rc, so, se, names=str(out / "trajectory.csv"), problem="line 1: NOT CONVERGED",
                     out_dir=tmp_path / "sim")


def test_a_non_finite_trajectory_is_marked_too(tmp_path, capsys, monkeypatch):
    from flexmotion.arm.inverse_dynamics import SolveResult
    real = SolveResult.columns

    def with_a_nan(self):
        head, data = real(self)
        data = data.copy()
        data[5, head.index("tau1_Nm")] = np.nan
        return head, data
    monkeypatch.setattr(SolveResult, "columns", with_a_nan)
    out = solve_unconverged(tmp_path, capsys)
    lines = (out / "trajectory.csv").read_text().splitlines()
    assert lines[0].startswith("# NOT CONVERGED: ")
    assert lines[1] == "# NOT FINITE: non-finite values in tau1_Nm; do not use these torques"
    assert strict_json((out / "run.json").read_text())["status"] == "non_finite"


@pytest.mark.parametrize("mark", ["NOT CONVERGED: direct status 'x'", "NOT FINITE: tau2"])
def test_the_torque_reader_refuses_a_marked_file(tmp_path, mark):
    from flexmotion.io.errors import InputError
    path = tmp_path / "tau.csv"
    path.write_text(f"# a note\n# {mark}; do not use these torques\n{TORQUES}")
    with pytest.raises(InputError, match=rf"^{path}: line 2: {mark}; do not use these torques; refusing"):
        load_torques(path, 2)


def test_the_torque_reader_skips_ordinary_comment_lines(tmp_path):
    path = tmp_path / "tau.csv"
    path.write_text(f"# torques from the bench, 2024\n\n# N*m\n{TORQUES}")
    t, tau = load_torques(path, 2)
    assert t.tolist() == [0.0, 0.1, 0.2] and tau[1].tolist() == [0.01, 0.0]
