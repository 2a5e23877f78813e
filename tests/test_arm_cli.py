"""The ``flexmotion arm`` commands (rigid-torques, simulate).

Bad input (project standard): one line on stderr naming the key, column or option and the
problem, exit status 2, no traceback, nothing written to ``--out``. Good input: the CSV headers,
the figure and strict JSON; a simulation that starts where the rigid kinematics put it and, with
no torque and no gravity, stays there; all-or-nothing output folders.
"""

from __future__ import annotations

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
from flexmotion.io.arm_config import load_arm

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "arm_paper.toml"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SIM_HEADER = "t_s,q1_rad,q2_rad,dq1_rad_s,dq2_rad_s,e1_m,e2_m,e3_m,tip_x_m,tip_y_m"   # 2 joints, 2 + 1 modes
MANAGED = {"sim.csv", "sim.png", "sim.json", "run.json"}
L1 = L2 = 0.75                                          # the example's link lengths [m]
FAST = {"links.1.elements": "4", "links.2.elements": "4"}  # a quicker model for the runs


# --- helpers ---------------------------------------------------------------------------------

def write_example(tmp_path: Path, *, set: dict | None = None, remove=(), fast: bool = True,
                  name: str = "arm.toml", **edits) -> Path:
    """A modified copy of the arm example (see cli_support.edit_toml); ``fast``: 4 elements per
    link (the test's own ``set`` wins; not for a removed link)."""
    remove = list(remove)
    fast_edits = {k: v for k, v in FAST.items() if fast and k.rsplit(".", 1)[0] not in remove}
    return edit_toml(EXAMPLE, tmp_path, set={**fast_edits, **dict(set or {})}, remove=remove, name=name, **edits)


def write_torques(tmp_path: Path, text: str, name: str = "tau.csv") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def torque_csv(t_end: float = 0.3, dt: float = 0.01, amp=(0.5, -0.2)) -> str:
    """Smooth torques t, tau1, tau2 on [0, t_end]; amp = (0, 0) for none."""
    t = np.linspace(0.0, t_end, int(round(t_end / dt)) + 1)
    s = np.sin(np.pi * t / t_end) ** 2
    rows = [f"{a:.12g},{amp[0] * b:.12g},{amp[1] * b:.12g}" for a, b in zip(t, s)]
    return "t,tau1,tau2\n" + "\n".join(rows) + "\n"


GOOD_TORQUES = torque_csv()


def read_csv(path: Path) -> tuple[str, np.ndarray]:
    text = path.read_text(encoding="utf-8")
    header = text.splitlines()[0]
    return header, np.atleast_2d(np.loadtxt(path, delimiter=",", skiprows=1))


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def rigid_tip(q1: float, q2: float) -> tuple[float, float]:
    return (L1 * math.cos(q1) + L2 * math.cos(q1 + q2), L1 * math.sin(q1) + L2 * math.sin(q1 + q2))


def sim_argv(cfg: Path, torques: Path, out_dir: Path, *extra) -> list:
    return ["arm", "simulate", cfg, "--torques", torques, "--out", out_dir, *extra]


# --- bad input in the file -------------------------------------------------------------------

# (edits to the example, the key the message must name, the problem it must state)
FILE_CASES = [
    pytest.param(dict(set={"links.1.length": "0"}), "links.1.length", "greater than or equal to 0.001",
                 id="length-zero"),
    pytest.param(dict(set={"links.2.length": "0.0"}), "links.2.length", "greater than or equal to 0.001",
                 id="length-zero-link2"),
    pytest.param(dict(set={"links.1.area": "-1"}), "links.1.area", "greater than or equal to 1e-10",
                 id="area-negative"),
    pytest.param(dict(set={"links.2.second_moment": "0"}), "links.2.second_moment", "greater than or equal to 1e-24",
                 id="second_moment-zero"),
    pytest.param(dict(set={"links.1.density": "0"}), "links.1.density", "greater than or equal to 0.1",
                 id="density-zero"),
    pytest.param(dict(set={"links.1.modulus": "-2.1e11"}), "links.1.modulus", "greater than or equal to 1000",
                 id="modulus-negative"),
    pytest.param(dict(set={"links.2.hub_mass": "-1"}), "links.2.hub_mass", "greater than or equal to 0",
                 id="hub_mass-negative"),
    pytest.param(dict(set={"links.1.tip_inertia": "-1"}), "links.1.tip_inertia", "greater than or equal to 0",
                 id="tip_inertia-negative"),
    pytest.param(dict(set={"links.1.length": "nan"}), "links.1.length", "finite number", id="length-nan"),
    pytest.param(dict(set={"links.1.elements": "0"}), "links.1.elements", "greater than or equal to 1",
                 id="elements-zero"),
    pytest.param(dict(set={"links.1.elements": "4", "links.1.modes": "9"}), "links.1",
                 "modes = 9 is more than the 8", id="modes-more-than-FE-model"),
    pytest.param(dict(set={"links.1.modes": "13"}), "links.1.modes",
                 "less than or equal to 12", id="modes-more-than-the-build-can-take"),
    pytest.param(dict(set={"links.1.modes": "1.5"}), "links.1.modes", "valid integer", id="modes-not-integer"),
    pytest.param(dict(set={"links.1.modes": "-1"}), "links.1.modes", "greater than or equal to 0",
                 id="modes-negative"),
    pytest.param(dict(set={"links.1.modes": "0"}), "links.1.modes", "leave the link rigid",
                 id="modes-zero-without-static-shapes"),     # the example has static_shapes = []
    pytest.param(dict(add={"model.damping": "rayleigh = [0.1, 1e-4]"}, set={"model.damping.modal_ratio": "0.02"}),
                 "model.damping", "not both", id="damping-both-kinds"),
    pytest.param(dict(add={"links.2": "colour = 1"}), "links.2.colour", "unknown key", id="unknown-key-in-links"),
    pytest.param(dict(add={"model": "colour = 1"}), "model.colour", "unknown key", id="unknown-key-in-model"),
    pytest.param(dict(add={"model.damping": "ratio = 0.1"}), "model.damping.ratio", "unknown key",
                 id="unknown-key-in-damping"),
    pytest.param(dict(add={"": "titel = 'x'"}), "titel", "unknown key", id="unknown-top-level-key"),
    pytest.param(dict(set={"model.basis": '"foo"'}), "model.basis", "'loaded', 'locked' or 'cantilever'",
                 id="basis-foo"),
    pytest.param(dict(set={"model.damping.modal_ratio": "1.5"}), "model.damping.modal_ratio", "less than 1",
                 id="modal_ratio-1.5"),
    pytest.param(dict(set={"model.damping.modal_ratio": "-0.1"}), "model.damping.modal_ratio",
                 "greater than or equal to 0", id="modal_ratio-negative"),
    pytest.param(dict(set={"model.gravity": "[0.0, -9.81, 0.0]"}), "model.gravity", "at most 2 items",
                 id="gravity-length-3"),
    pytest.param(dict(add={"model": "q0 = [0.1, 0.2, 0.3]"}), "model.q0", "3 angles for 2 links",
                 id="q0-wrong-length"),
    pytest.param(dict(set={"move.elbow_guess": "[0.5]"}), "move.elbow_guess", "1 angles for 2 links",
                 id="elbow_guess-wrong-length"),
    pytest.param(dict(remove=["links.1", "links.2"], add={"": "links = []"}), "links", "at least 1 item",
                 id="empty-links-list"),
    pytest.param(dict(remove=["links.1", "links.2"]), "links", "required key is missing", id="no-links"),
    pytest.param(dict(remove=["links.1.length"]), "links.1.length", "required key is missing",
                 id="missing-length"),
]


@pytest.mark.parametrize("edits, key, problem", FILE_CASES)
def test_the_loader_names_the_bad_value(tmp_path, edits, key, problem):
    """load_arm: one line naming the file, then the key (``FILE: key: problem``,
    ``FILE: key.<index>: ...`` or, from the cross-checks of the whole file, ``FILE: key has ...``)."""
    cfg = write_example(tmp_path, **edits)
    with pytest.raises(InputError) as info:
        load_arm(cfg)
    message = str(info.value)
    assert "\n" not in message and problem in message, message
    assert re.match(rf"{re.escape(str(cfg))}: {re.escape(key)}(\.\d+)?[: ]", message), message


@pytest.mark.parametrize("command", ["simulate", "rigid-torques"])
@pytest.mark.parametrize("edits, key, problem", [FILE_CASES[0], FILE_CASES[-1]])
def test_bad_value_in_file_through_the_commands(tmp_path, capsys, command, edits, key, problem):
    """A few of the loader's cases through each command: exit 2, one line, nothing written."""
    cfg = write_example(tmp_path, **edits)
    if command == "simulate":
        out = tmp_path / "out"
        argv = sim_argv(cfg, write_torques(tmp_path, GOOD_TORQUES), out)
    else:
        out = tmp_path / "torques.csv"
        argv = ["arm", "rigid-torques", cfg, "--out", out]
    rc, so, err = run(argv, capsys)
    assert_bad_input(rc, so, err, names=key, problem=problem, out_path=out)
    assert re.match(rf"flexmotion: error: {re.escape(str(cfg))}: {re.escape(key)}(\.\d+)?[: ]", err), err


def test_rigid_torques_move_out_of_reach(tmp_path, capsys):
    cfg = write_example(tmp_path, set={"move.end": "[3.0, 0.0]"})
    out_file = tmp_path / "torques.csv"
    rc, out, err = run(["arm", "rigid-torques", cfg, "--out", out_file], capsys)
    assert_bad_input(rc, out, err, names="move", problem="out of reach", out_path=out_file)
    assert err.startswith(f"flexmotion: error: {cfg}: move"), err


def test_rigid_torques_without_move(tmp_path, capsys):
    cfg = write_example(tmp_path, remove=["move"])
    out_file = tmp_path / "torques.csv"
    rc, out, err = run(["arm", "rigid-torques", cfg, "--out", out_file], capsys)
    assert_bad_input(rc, out, err, names="move", problem="required", out_path=out_file)


def test_simulate_move_start_out_of_reach(tmp_path, capsys):
    """q0 defaults to the rigid IK of move.start: a start out of reach names move.start."""
    cfg = write_example(tmp_path, set={"move.start": "[3.0, 0.0]"})
    torques = write_torques(tmp_path, GOOD_TORQUES)
    out_dir = tmp_path / "out"
    rc, out, err = run(sim_argv(cfg, torques, out_dir), capsys)
    assert_bad_input(rc, out, err, names="move.start", problem="out of reach", out_path=out_dir)


def test_missing_config_file(tmp_path, capsys):
    cfg = tmp_path / "no_such_file.toml"
    torques = write_torques(tmp_path, GOOD_TORQUES)
    out_dir = tmp_path / "out"
    rc, out, err = run(sim_argv(cfg, torques, out_dir), capsys)
    assert_bad_input(rc, out, err, names=str(cfg), problem="cannot read file", out_path=out_dir)


# --- bad torque CSV ----------------------------------------------------------------------------

# (file text, the item the message must name, the problem it must state); None = no file
CSV_CASES = [
    pytest.param("t,tau1\n0,0\n0.1,0\n", "tau2", "missing", id="missing-column-tau2"),
    pytest.param("t,tau1,tau2,tau3\n0,0,0,0\n0.1,0,0,0\n", "tau3", "unknown column", id="extra-column"),
    pytest.param("t,tau1,tau2\n0,0,0\n0.1,0,0\n0.05,0,0\n", "line 4, t", "not increasing", id="t-decreasing"),
    pytest.param("t,tau1,tau2\n0,0,0\n0.1,0,0\n0.1,0,0\n", "line 4, t", "not increasing", id="t-repeated"),
    pytest.param("t,tau1,tau2\n0,0,0\n0.1,nan,0\n", "line 3, tau1", "not finite", id="nan"),
    pytest.param("t,tau1,tau2\n0,0,0\n0.1,0,inf\n", "line 3, tau2", "not finite", id="inf"),
    pytest.param("t,tau1,tau2\n0,0,0\nnan,0,0\n", "line 3, t", "not finite", id="nan-time"),
    pytest.param("t,tau1,tau2\n0,0,0\n0.1,0,abc\n", "line 3, tau2", "not a number", id="non-numeric"),
    pytest.param("t,tau1,tau2\n0,0,0\n0.1,0\n", "line 3", "2 fields, expected 3", id="short-row"),
    pytest.param("t,tau1,tau2\n0,0,0\n0.1,0,0,0\n", "line 3", "4 fields, expected 3", id="long-row"),
    pytest.param("", "TORQUES", "empty torque file", id="empty-file"),
    pytest.param("t,tau1,tau2\n", "TORQUES", "no data rows", id="header-only"),
    pytest.param(None, "TORQUES", "cannot read file", id="missing-file"),
    pytest.param("t,tau1,tau2\n-0.1,0,0\n0,0,0\n0.1,0,0\n", "line 2, t", "must be >= 0", id="negative-first-t"),
]


@pytest.mark.parametrize("text, names, problem", CSV_CASES)
def test_simulate_bad_torque_file(tmp_path, capsys, text, names, problem):
    cfg = write_example(tmp_path)
    torques = tmp_path / "tau.csv" if text is None else write_torques(tmp_path, text)
    out_dir = tmp_path / "out"
    rc, out, err = run(sim_argv(cfg, torques, out_dir), capsys)
    assert_bad_input(rc, out, err, names=str(torques) if names == "TORQUES" else names, problem=problem,
                     out_path=out_dir)
    assert err.startswith(f"flexmotion: error: {torques}: "), err


def test_simulate_torque_file_is_a_folder(tmp_path, capsys):
    cfg = write_example(tmp_path)
    torques = tmp_path / "tau.csv"
    torques.mkdir()
    out_dir = tmp_path / "out"
    rc, out, err = run(sim_argv(cfg, torques, out_dir), capsys)
    assert_bad_input(rc, out, err, names=str(torques), problem="cannot read file", out_path=out_dir)


def test_simulate_duplicate_torque_column(tmp_path, capsys):
    """A column given twice is ambiguous (which tau2?): bad input, not the first one silently."""
    cfg = write_example(tmp_path)
    torques = write_torques(tmp_path, "t,tau1,tau2,tau2\n0,0,0,5\n0.1,0,0,5\n")
    out_dir = tmp_path / "out"
    rc, out, err = run(sim_argv(cfg, torques, out_dir), capsys)
    assert_bad_input(rc, out, err, names="tau2", problem="", out_path=out_dir)


def test_simulate_torque_error_names_the_real_line(tmp_path, capsys):
    """The line number in the message is the line of the file, blank lines included."""
    cfg = write_example(tmp_path)
    # line 1 header, 2 data, 3 blank, 4 data, 5 the repeated time
    torques = write_torques(tmp_path, "t,tau1,tau2\n0,0,0\n\n0.1,0,0\n0.1,0,0\n")
    out_dir = tmp_path / "out"
    rc, out, err = run(sim_argv(cfg, torques, out_dir), capsys)
    assert_bad_input(rc, out, err, names="line 5, t", problem="not increasing", out_path=out_dir)


def test_simulate_torque_file_ending_at_zero_without_t_end(tmp_path, capsys):
    """--t-end 0 is refused; the default end time (the last torque sample) of 0 must be too,
    not a 0-s 'simulation' written as a success."""
    cfg = write_example(tmp_path)
    torques = write_torques(tmp_path, "t,tau1,tau2\n0,1,1\n")
    out_dir = tmp_path / "out"
    rc, out, err = run(sim_argv(cfg, torques, out_dir), capsys)
    assert_bad_input(rc, out, err, names=(str(torques), "--t-end"), problem="", out_path=out_dir)


# --- bad options -----------------------------------------------------------------------------

@pytest.mark.parametrize("extra, names, problem", [
    pytest.param(["--q0", "0.1"], "--q0", "need 2 finite angles", id="q0-one-angle"),
    pytest.param(["--q0", "0.1,0.2,0.3"], "--q0", "need 2 finite angles", id="q0-three-angles"),
    pytest.param(["--q0", "a,b"], "--q0", "not a comma-separated list of numbers", id="q0-not-numbers"),
    pytest.param(["--q0", "0.1,"], "--q0", "not a comma-separated list of numbers", id="q0-trailing-comma"),
    pytest.param(["--q0", "0.1,nan"], "--q0", "need 2 finite angles", id="q0-nan"),
    pytest.param(["--q0", "0.1,inf"], "--q0", "need 2 finite angles", id="q0-inf"),
    pytest.param(["--t-end", "0"], "--t-end", "must be > 0", id="t-end-zero"),
    pytest.param(["--t-end", "-1"], "--t-end", "must be > 0", id="t-end-negative"),
    pytest.param(["--t-end", "nan"], "--t-end", "must be > 0", id="t-end-nan"),
    pytest.param(["--t-end", "inf"], "--t-end", "must be > 0", id="t-end-inf"),
    pytest.param(["--t-end", "x"], "--t-end", "", id="t-end-not-a-number"),
    pytest.param(["--dt-out", "0"], "--dt-out", "must be > 0", id="dt-out-zero"),
    pytest.param(["--dt-out", "-0.01"], "--dt-out", "must be > 0", id="dt-out-negative"),
])
def test_simulate_bad_option(tmp_path, capsys, extra, names, problem):
    cfg = write_example(tmp_path)
    torques = write_torques(tmp_path, GOOD_TORQUES)
    out_dir = tmp_path / "out"
    rc, out, err = run(sim_argv(cfg, torques, out_dir, *extra), capsys)
    assert_bad_input(rc, out, err, names=names, problem=problem, out_path=out_dir)


@pytest.mark.parametrize("argv, names", [
    pytest.param(["arm", "simulate", EXAMPLE, "--out", "OUT"], "--torques", id="simulate-without-torques"),
    pytest.param(["arm", "simulate", EXAMPLE, "--torques", "T.csv"], "--out", id="simulate-without-out"),
    pytest.param(["arm", "rigid-torques", EXAMPLE], "--out", id="rigid-torques-without-out"),
])
def test_missing_required_option(tmp_path, capsys, argv, names):
    argv = [tmp_path / "out" if a == "OUT" else a for a in argv]
    rc, out, err = run(argv, capsys)
    assert_bad_input(rc, out, err, names=names, problem="Missing option")


def test_simulate_out_is_an_existing_file(tmp_path, capsys):
    cfg = write_example(tmp_path)
    torques = write_torques(tmp_path, GOOD_TORQUES)
    target = tmp_path / "out"
    target.write_text("not a folder\n")
    rc, out, err = run(sim_argv(cfg, torques, target), capsys)
    assert_bad_input(rc, out, err, names="--out", problem="is not a folder")
    assert target.read_text() == "not a folder\n"
    assert not list(tmp_path.glob(".out.*"))


def test_rigid_torques_out_is_an_existing_folder(tmp_path, capsys):
    """rigid-torques writes one CSV: --out naming a folder is bad input, not a traceback."""
    cfg = write_example(tmp_path)
    target = tmp_path / "out"
    target.mkdir()
    try:
        rc, out, err = run(["arm", "rigid-torques", cfg, "--out", target], capsys)
    except OSError as exc:
        pytest.fail(f"uncaught {type(exc).__name__}: {exc}")
    assert_bad_input(rc, out, err, names="--out", problem="")
    assert list(target.iterdir()) == []


def test_rigid_torques_out_in_missing_folder(tmp_path, capsys):
    """--out in a folder that does not exist: written (as simulate creates its folder) or a
    one-line bad-input message naming --out, never an uncaught exception."""
    cfg = write_example(tmp_path)
    target = tmp_path / "no_such_folder" / "torques.csv"
    try:
        rc, out, err = run(["arm", "rigid-torques", cfg, "--out", target], capsys)
    except OSError as exc:
        pytest.fail(f"uncaught {type(exc).__name__}: {exc}")
    if rc == 0:
        assert read_csv(target)[0] == "t_s,tau1_Nm,tau2_Nm"
    else:
        assert_bad_input(rc, out, err, names="--out", problem="", out_path=target)


def test_console_script_bad_input(tmp_path):
    """The installed ``flexmotion`` script (not only main()): exit status 2, no traceback."""
    exe = shutil.which("flexmotion") or str(Path(sys.executable).parent / "flexmotion")
    assert Path(exe).exists(), "the flexmotion console script is not installed"
    cfg = write_example(tmp_path, set={"links.1.length": "0"})
    torques = write_torques(tmp_path, GOOD_TORQUES)
    out_dir = tmp_path / "out"
    proc = subprocess.run([exe, "arm", "simulate", str(cfg), "--torques", str(torques), "--out", str(out_dir)],
                          capture_output=True, text=True, timeout=120)
    assert_bad_input(proc.returncode, proc.stdout, proc.stderr, names="links.1.length",
                     problem="greater than or equal to 0.001", out_path=out_dir)


# --- good input: rigid-torques -------------------------------------------------------------------

@pytest.fixture(scope="module")
def rigid_run(tmp_path_factory):
    """rigid-torques of the example (4 elements a link): (exit status, stdout, stderr, CSV)."""
    import contextlib
    import io
    d = tmp_path_factory.mktemp("rigid")
    cfg = write_example(d)
    out_file = d / "torques.csv"
    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        rc = main(["arm", "rigid-torques", str(cfg), "--out", str(out_file)])
    return rc, so.getvalue(), se.getvalue(), out_file


def test_rigid_torques_csv(rigid_run):
    rc, out, err, out_file = rigid_run
    assert rc == 0, err
    assert "Traceback" not in err
    header, data = read_csv(out_file)
    assert header == "t_s,tau1_Nm,tau2_Nm"
    assert data.shape[1] == 3
    # the example's move: t0 = 0.5, duration 1, t_after 1, dt = 0.002
    t = data[:, 0]
    assert t[0] == 0.0 and t[-1] == pytest.approx(2.5, abs=1e-12)
    assert data.shape[0] == 1251
    np.testing.assert_allclose(np.diff(t), 0.002, atol=1e-12)
    assert np.all(np.isfinite(data))
    # at rest before the move (no gravity): no torque; during the move: some
    assert np.max(np.abs(data[t < 0.5, 1:])) < 1e-12
    assert np.max(np.abs(data[(t > 0.5) & (t < 1.5), 1:])) > 1e-3
    assert f"wrote {out_file}" in out


def test_rigid_torques_overwrites_existing_csv(rigid_run, tmp_path, capsys):
    assert rigid_run[0] == 0
    cfg = write_example(tmp_path)
    out_file = tmp_path / "torques.csv"
    out_file.write_text("old\n")
    rc, out, err = run(["arm", "rigid-torques", cfg, "--out", out_file], capsys)
    assert rc == 0, err
    assert out_file.read_bytes() == rigid_run[3].read_bytes()


# --- good input: simulate ------------------------------------------------------------------------

Q0 = (0.3, 1.2)


@pytest.fixture(scope="module")
def sim_run(tmp_path_factory):
    """One simulation (4 elements a link, 0.3 s of small smooth torques, --q0 given):
    (exit status, stdout, stderr, out folder, torque file)."""
    import contextlib
    import io
    d = tmp_path_factory.mktemp("sim")
    cfg = write_example(d)
    torques = write_torques(d, GOOD_TORQUES)
    out_dir = d / "out"
    so, se = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se):
        rc = main([str(a) for a in sim_argv(cfg, torques, out_dir, "--q0", f"{Q0[0]},{Q0[1]}")])
    return rc, so.getvalue(), se.getvalue(), out_dir, torques


def test_simulate_writes_its_files(sim_run):
    rc, out, err, out_dir, _ = sim_run
    assert rc == 0, err
    assert "Traceback" not in err
    assert {p.name for p in out_dir.iterdir()} == MANAGED
    assert (out_dir / "sim.png").read_bytes()[:8] == PNG_SIGNATURE
    header, data = read_csv(out_dir / "sim.csv")
    assert header == SIM_HEADER
    assert data.shape == (61, 10)                           # 0 .. 0.3 s every 0.005 s
    np.testing.assert_allclose(data[:, 0], np.linspace(0.0, 0.3, 61), atol=1e-12)
    assert np.all(np.isfinite(data))
    assert not list(out_dir.parent.glob(".out.*")), "temporary folder left beside --out"
    # the command names every file it wrote (cli.common.wrote_line), in the order written
    assert f"wrote 4 files to {out_dir}: sim.csv, sim.json, run.json and sim.png" in out


def test_simulate_json_is_strict(sim_run):
    out_dir = sim_run[3]
    info = strict_json((out_dir / "sim.json").read_text(encoding="utf-8"))
    assert {"wall_time_s", "t_end_s", "q0", "tip_final_m", "stats"} <= set(info)
    assert info["t_end_s"] == 0.3
    assert info["q0"] == list(Q0)
    assert isinstance(info["wall_time_s"], float) and info["wall_time_s"] >= 0
    _, data = read_csv(out_dir / "sim.csv")
    assert info["tip_final_m"] == pytest.approx(data[-1, 8:10].tolist(), abs=1e-11)


def test_simulate_first_row_is_rigid_kinematics(sim_run):
    """No gravity: the arm starts undeformed at q0, its tip where the rigid arm puts it."""
    _, data = read_csv(sim_run[3] / "sim.csv")
    first = data[0]
    assert first[1:3].tolist() == list(Q0)
    assert first[3:8].tolist() == [0.0] * 5                # dq1, dq2, e1, e2, e3
    x, y = rigid_tip(*Q0)
    assert abs(first[8] - x) <= 1e-12 and abs(first[9] - y) <= 1e-12, (first[8:10], (x, y))


def test_simulate_torques_move_the_arm(sim_run):
    _, data = read_csv(sim_run[3] / "sim.csv")
    assert np.max(np.abs(data[:, 3:5])) > 1e-3             # joint rates
    assert np.max(np.abs(data[:, 5:8])) > 0                # the links bend
    assert np.hypot(*(data[-1, 8:10] - data[0, 8:10])) > 1e-4


def test_simulate_at_rest_without_torque_or_gravity(tmp_path, capsys):
    cfg = write_example(tmp_path)
    torques = write_torques(tmp_path, torque_csv(amp=(0.0, 0.0)))
    out_dir = tmp_path / "out"
    rc, out, err = run(sim_argv(cfg, torques, out_dir, "--q0", "-0.4,1.9", "--t-end", "0.3"), capsys)
    assert rc == 0, err
    header, data = read_csv(out_dir / "sim.csv")
    assert header == SIM_HEADER
    assert data[-1, 0] == pytest.approx(0.3, abs=1e-12)
    np.testing.assert_allclose(data[:, 1:3], np.array([[-0.4, 1.9]]).repeat(len(data), 0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(data[:, 3:8], 0.0, rtol=0, atol=1e-12)
    x, y = rigid_tip(-0.4, 1.9)
    np.testing.assert_allclose(data[:, 8], x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(data[:, 9], y, rtol=0, atol=1e-12)


def test_simulate_q0_from_the_file(tmp_path, capsys):
    cfg = write_example(tmp_path, add={"model": "q0 = [0.5, 1.0]"})
    torques = write_torques(tmp_path, torque_csv(t_end=0.05, amp=(0.0, 0.0)))
    out_dir = tmp_path / "out"
    rc, out, err = run(sim_argv(cfg, torques, out_dir), capsys)
    assert rc == 0, err
    _, data = read_csv(out_dir / "sim.csv")
    assert data[0, 1:3].tolist() == [0.5, 1.0]
    # --q0 wins over the file
    rc, out, err = run(sim_argv(cfg, torques, out_dir, "--q0", "0.2,0.7"), capsys)
    assert rc == 0, err
    _, data = read_csv(out_dir / "sim.csv")
    assert data[0, 1:3].tolist() == [0.2, 0.7]


def test_simulate_q0_default_is_ik_of_move_start(tmp_path, capsys):
    cfg = write_example(tmp_path)
    torques = write_torques(tmp_path, torque_csv(t_end=0.05, amp=(0.0, 0.0)))
    out_dir = tmp_path / "out"
    rc, out, err = run(sim_argv(cfg, torques, out_dir), capsys)
    assert rc == 0, err
    info = strict_json((out_dir / "sim.json").read_text(encoding="utf-8"))
    assert rigid_tip(*info["q0"]) == pytest.approx((0.9, 0.3), abs=1e-11)   # move.start
    _, data = read_csv(out_dir / "sim.csv")
    assert data[0, 8:10].tolist() == pytest.approx([0.9, 0.3], abs=1e-11)


def test_simulate_reaches_t_end(tmp_path, capsys):
    """The output ends at --t-end even when it is not a whole number of --dt-out steps."""
    cfg = write_example(tmp_path)
    torques = write_torques(tmp_path, torque_csv(t_end=0.31, amp=(0.0, 0.0)))
    out_dir = tmp_path / "out"
    rc, out, err = run(sim_argv(cfg, torques, out_dir, "--t-end", "0.31", "--dt-out", "0.02"), capsys)
    assert rc == 0, err
    _, data = read_csv(out_dir / "sim.csv")
    assert data[-1, 0] == pytest.approx(0.31, abs=1e-12), f"last output time {data[-1, 0]} s, t_end 0.31 s"
    assert np.all(np.diff(data[:, 0]) > 0)


def _copy_of_good_output(sim_run, tmp_path) -> Path:
    assert sim_run[0] == 0, sim_run[2]
    out_dir = tmp_path / "out"
    shutil.copytree(sim_run[3], out_dir)
    return out_dir


def test_simulate_rerun_into_same_out(sim_run, tmp_path, capsys):
    out_dir = _copy_of_good_output(sim_run, tmp_path)
    before = snapshot(out_dir)
    cfg = write_example(tmp_path)
    torques = write_torques(tmp_path, GOOD_TORQUES)
    rc, out, err = run(sim_argv(cfg, torques, out_dir, "--q0", "0.1,0.9", "--t-end", "0.2"), capsys)
    assert rc == 0, err
    assert {p.name for p in out_dir.iterdir()} == MANAGED
    after = snapshot(out_dir)
    assert after["sim.csv"] != before["sim.csv"]
    info = strict_json(after["sim.json"].decode("utf-8"))
    assert info["q0"] == [0.1, 0.9] and info["t_end_s"] == 0.2
    _, data = read_csv(out_dir / "sim.csv")
    assert data[-1, 0] == pytest.approx(0.2, abs=1e-12)
    assert not list(tmp_path.glob(".out.*")), "temporary folder left beside --out"


@pytest.mark.parametrize("edits, torques_text, extra", [
    pytest.param(dict(set={"links.1.length": "0"}), GOOD_TORQUES, [], id="bad-file"),
    pytest.param({}, "t,tau1,tau2\n0,0,0\n0.1,nan,0\n", [], id="bad-torques"),
    pytest.param({}, GOOD_TORQUES, ["--dt-out", "0"], id="bad-dt-out"),
    pytest.param({}, GOOD_TORQUES, ["--q0", "1,2,3"], id="bad-q0"),
    pytest.param(dict(set={"move.start": "[3.0, 0.0]"}), GOOD_TORQUES, [], id="start-out-of-reach"),
])
def test_bad_rerun_keeps_previous_good_output(sim_run, tmp_path, capsys, edits, torques_text, extra):
    out_dir = _copy_of_good_output(sim_run, tmp_path)
    before = snapshot(out_dir)
    cfg = write_example(tmp_path, **edits)
    torques = write_torques(tmp_path, torques_text)
    rc, out, err = run(sim_argv(cfg, torques, out_dir, *extra), capsys)
    assert rc == 2 and "Traceback" not in err and len(err.splitlines()) == 1, err
    assert snapshot(out_dir) == before
    assert not list(tmp_path.glob(".out.*"))


def test_solver_failure_exits_1_and_keeps_previous_output(sim_run, tmp_path, capsys, monkeypatch):
    from flexmotion.arm import simulation as sim_mod
    out_dir = _copy_of_good_output(sim_run, tmp_path)
    before = snapshot(out_dir)

    def failing(*args, **kwargs):
        raise sim_mod.SimulationError("integration failed (simulated)")
    monkeypatch.setattr(sim_mod, "simulate", failing)
    cfg = write_example(tmp_path)
    torques = write_torques(tmp_path, GOOD_TORQUES)
    rc, out, err = run(sim_argv(cfg, torques, out_dir), capsys)
    assert rc == 1, err
    assert err.splitlines() == ["flexmotion: solver failed: simulation: integration failed (simulated)"]
    assert snapshot(out_dir) == before
    assert not list(tmp_path.glob(".out.*"))


def test_failure_while_writing_keeps_previous_output(sim_run, tmp_path, capsys, monkeypatch):
    """All or nothing: sim.csv already written in the temporary folder when the figure fails
    leaves the old folder as it was, and no temporary folder."""
    from flexmotion.plots import arm as arm_plots
    out_dir = _copy_of_good_output(sim_run, tmp_path)
    before = snapshot(out_dir)

    def boom(*args, **kwargs):
        raise RuntimeError("disk full (simulated)")
    monkeypatch.setattr(arm_plots, "simulation_figure", boom)
    cfg = write_example(tmp_path)
    torques = write_torques(tmp_path, torque_csv(t_end=0.05, amp=(0.0, 0.0)))
    try:
        rc = main([str(a) for a in sim_argv(cfg, torques, out_dir)])
    except RuntimeError:
        rc = None
    capsys.readouterr()
    assert rc != 0
    assert snapshot(out_dir) == before
    assert not list(tmp_path.glob(".out.*")), "temporary folder left beside --out"
