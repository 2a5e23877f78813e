"""An --out that cannot be written (issue 9, section 3).

Every command that writes (the five that write a folder and ``arm rigid-torques``, which
writes a file) checks its --out before computing anything: an unwritable parent, an existing
read-only folder, a path under /proc or under a file give exit 2 and one line naming --out and
the operating system's reason, with nothing written. A write that fails at the end anyway (a
full disk, a folder made read-only meanwhile) is one line too, and leaves the folder as it was.

Mode bits do not stop root, and the suite runs as root in CI and as a normal user elsewhere:
the read-only cases run ``flexmotion`` in a subprocess to which the mode bits apply, as root
with the DAC capabilities dropped (``setpriv``), as anyone else just as they are.
"""

from __future__ import annotations

import errno
import importlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from cli_support import assert_bad_input, run

from flexmotion.io.writers import OutputError, OutputFolder

ROOT = Path(__file__).resolve().parents[1]
GANTRY = ROOT / "examples" / "gantry_chip_mounter.toml"
TOLERANCES = ROOT / "examples" / "gantry_chip_mounter_tolerances.toml"
ARM = ROOT / "examples" / "arm_paper.toml"
TORQUES = "t,tau1,tau2\n0,0,0\n0.1,0,0\n"

# what each command computes: replaced by a trap, so a test fails if --out is checked after it
# (test_each_command_reaches_its_trap checks that each command does run one of them)
COMPUTATIONS = [("flexmotion.gantry.study", "run_design"), ("flexmotion.gantry.stepping", "simulate"),
                ("flexmotion.gantry.sweep", "beta_sweep"), ("flexmotion.arm.trajectory", "rigid_joint_trajectory"),
                ("flexmotion.arm.simulation", "simulate"), ("flexmotion.arm.inverse_dynamics", "solve"),
                ("flexmotion.studies", "run_study")]

# command -> argv given --out (rigid-torques writes one file, the others a folder)
COMMANDS = {
    "gantry-design": lambda out, tau: ["gantry", "design", GANTRY, "--out", out, "--quiet"],
    "gantry-simulate": lambda out, tau: ["gantry", "simulate", GANTRY, "--out", out, "--quiet"],
    "gantry-sweep": lambda out, tau: ["gantry", "sweep", GANTRY, "--beta", "0.5:2:3", "--out", out, "--quiet"],
    "gantry-montecarlo": lambda out, tau: ["gantry", "montecarlo", TOLERANCES, "--samples", "4", "--workers", "0",
                                           "--out", out, "--quiet"],
    "arm-rigid-torques": lambda out, tau: ["arm", "rigid-torques", ARM, "--out", out],
    "arm-simulate": lambda out, tau: ["arm", "simulate", ARM, "--torques", tau, "--out", out],
    "arm-solve": lambda out, tau: ["arm", "solve", ARM, "--out", out, "--quiet"],
}
WRITES_A_FILE = {"arm-rigid-torques"}


def argv_for(command: str, out: Path, tmp_path: Path) -> list[str]:
    tau = tmp_path / "tau.csv"
    tau.write_text(TORQUES)
    if command in WRITES_A_FILE and out.suffix != ".csv":
        out = out / "torques.csv"
    return [str(a) for a in COMMANDS[command](out, tau)]


@pytest.fixture
def no_computation(monkeypatch):
    def trap(*args, **kwargs):
        raise AssertionError("computed before checking --out")
    # import them all before setting a trap, so that no module takes one in by "from ... import"
    modules = [importlib.import_module(module) for module, _ in COMPUTATIONS]
    for module, (_, name) in zip(modules, COMPUTATIONS):
        monkeypatch.setattr(module, name, trap)


def snapshot(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


# --- destinations nobody can write -----------------------------------------------------------

@pytest.mark.parametrize("command", COMMANDS)
@pytest.mark.parametrize("where, problem", [
    pytest.param("/proc/flexmotion-out", "No such file or directory", id="under-proc"),
    pytest.param("FILE/out", "is not a folder", id="under-a-file"),
])
def test_out_nobody_can_write_is_refused_before_computing(tmp_path, capsys, no_computation, command, where, problem):
    (tmp_path / "a_file").write_text("x\n")
    out = Path(where.replace("FILE", str(tmp_path / "a_file")))
    rc, so, se = run(argv_for(command, out, tmp_path), capsys)
    assert_bad_input(rc, so, se, names="--out", problem=problem)
    assert se.startswith("flexmotion: error: --out: "), se
    assert (tmp_path / "a_file").read_text() == "x\n"


@pytest.mark.parametrize("command", COMMANDS)
def test_each_command_reaches_its_trap(tmp_path, capsys, no_computation, command):
    """The control of the test above: with a writable --out each command does reach a trapped
    computation, so a refusal there came before any computation."""
    with pytest.raises(AssertionError, match="computed before checking --out"):
        run(argv_for(command, tmp_path / "out", tmp_path), capsys)


# --- read-only destinations (mode bits; as root with the DAC capabilities dropped) -----------

def without_dac_override(cmd: list[str]) -> list[str]:
    """``cmd`` in a process that the mode bits apply to. Root ignores them (CAP_DAC_OVERRIDE):
    drop that capability and CAP_DAC_READ_SEARCH from the bounding set, so the process, still
    uid 0 and the owner of pytest's temporary folders, is refused where its mode bits say so."""
    if os.geteuid() != 0:
        return cmd
    setpriv = shutil.which("setpriv")
    assert setpriv, "running as root: these tests need setpriv (util-linux) to drop CAP_DAC_OVERRIDE"
    return [setpriv, "--bounding-set=-dac_override,-dac_read_search", "--inh-caps=-all", "--", *cmd]


# Runs main() on each argv in one process (imports paid once), the computations trapped; first
# it checks that the mode bits do apply to it (it cannot make a folder in a read-only one).
DRIVER = r"""
import contextlib, io, json, os, sys, traceback
from importlib import import_module

def trap(*args, **kwargs):
    raise AssertionError("computed before checking --out")

computations, cases, read_only = json.loads(sys.argv[1])
modules = [import_module(module) for module, _ in computations]
for module, (_, name) in zip(modules, computations):
    setattr(module, name, trap)
from flexmotion.cli import main
try:
    os.mkdir(os.path.join(read_only, "probe"))
    mode_bits_apply = False
except PermissionError:
    mode_bits_apply = True
results = []
for argv in cases:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            rc = main(argv)
        except BaseException:
            rc = None
            traceback.print_exc()
    results.append({"rc": rc, "out": out.getvalue(), "err": err.getvalue()})
print(json.dumps({"mode_bits_apply": mode_bits_apply, "results": results}))
"""


def test_read_only_out_is_refused_at_once(tmp_path):
    """For each command: an --out inside a read-only folder, and an existing read-only --out
    (rigid-torques: an existing file in a read-only folder). Exit 2, one line naming --out and
    the OS reason, before any computation (the computations are trapped: reaching one fails the
    test), nothing changed."""
    locked = tmp_path / "locked"                      # read-only, with a previous result inside
    locked.mkdir()
    (locked / "torques.csv").write_text("old\n")
    (locked / "run.json").write_text("{}\n")
    cases, expected = [], []
    for command in COMMANDS:
        cases.append(argv_for(command, locked / "new", tmp_path))
        expected.append((command, "in a read-only parent", "new"))
        cases.append(argv_for(command, locked if command not in WRITES_A_FILE else locked / "torques.csv", tmp_path))
        expected.append((command, "read-only itself", "locked"))
    before = snapshot(locked)
    locked.chmod(0o555)
    try:
        proc = subprocess.run(without_dac_override([sys.executable, "-c", DRIVER,
                                                    json.dumps([COMPUTATIONS, cases, str(locked)])]),
                              capture_output=True, text=True, timeout=120, cwd=tmp_path)
    finally:
        locked.chmod(0o755)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["mode_bits_apply"], "the subprocess can still write into a read-only folder"
    for (command, case, name), r in zip(expected, report["results"]):
        try:
            assert_bad_input(r["rc"], r["out"], r["err"], names="--out", problem="Permission denied")
        except AssertionError as exc:
            raise AssertionError(f"{command}, --out {case}: {exc}") from None
        assert name in r["err"], (command, case, r["err"])
    assert snapshot(locked) == before
    assert not [p for p in tmp_path.rglob(".*") if p.name.startswith((".new.", ".locked.", ".torques.csv."))]


# --- failures while writing at the end -------------------------------------------------------

def test_disk_full_at_the_end_is_one_line_and_keeps_the_previous_result(tmp_path, capsys, monkeypatch):
    """The check passes, the computation runs, then writing fails (ENOSPC): exit 2, one line
    naming --out and the reason, the previous result in place, no temporary folder left."""
    from flexmotion.io import writers
    out = tmp_path / "out"
    out.mkdir()
    (out / "sim.csv").write_text("previous\n")
    (out / "run.json").write_text('{"started": "2001-02-03T04:05:06.000Z"}\n')
    before = snapshot(out)

    def disk_full(path, *args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
    monkeypatch.setattr(writers, "write_csv", disk_full)
    tau = tmp_path / "tau.csv"
    tau.write_text(TORQUES)
    rc, so, se = run(["arm", "simulate", ARM, "--torques", tau, "--out", out, "--q0", "0.1,0.9"], capsys)
    assert "Traceback" not in se and rc == 2, se
    assert se.splitlines() == [f"flexmotion: error: --out: writing {str(out)!r} failed: No space left on device "
                               f"(sim.csv); nothing was written, {str(out)!r} is as it was"]
    assert snapshot(out) == before
    assert not list(tmp_path.glob(".out.*"))


def failing_replace(fail_at: int, error: BaseException, then_all: bool = False):
    """A Path.replace that raises ``error`` on call ``fail_at`` and, with ``then_all``, on every
    later call too (so that putting the previous files back fails as well)."""
    real, calls = Path.replace, [0]

    def replace(path, target):
        calls[0] += 1
        if calls[0] == fail_at or (then_all and calls[0] > fail_at):
            raise error
        return real(path, target)
    return replace


def previous_result(tmp_path: Path) -> Path:
    out = tmp_path / "out"
    out.mkdir()
    for name in ("a.csv", "b.json", "stale.png", "notes.txt"):     # notes.txt is not managed
        (out / name).write_text(f"previous {name}\n")
    return out


def write_new(folder: Path, **kwargs) -> None:
    with OutputFolder(folder, managed=("a.csv", "b.json", "stale.png"), **kwargs) as tmp:
        (tmp / "a.csv").write_text("new\n")
        (tmp / "b.json").write_text("new\n")


@pytest.mark.parametrize("fail_at", [1, 3, 5], ids=["first-move", "middle", "last-move"])
def test_a_move_failing_in_the_commit_puts_everything_back(tmp_path, monkeypatch, fail_at):
    """A race at the very end (the folder made read-only, say): the files moved so far are
    moved back, the folder is exactly as it was, and the error says so."""
    out = previous_result(tmp_path)
    before = snapshot(out)
    monkeypatch.setattr(Path, "replace", failing_replace(fail_at, PermissionError(errno.EACCES, "Permission denied")))
    with pytest.raises(OutputError, match=r"failed: Permission denied; nothing was written, .* is as it was$"):
        write_new(out)
    monkeypatch.undo()
    assert snapshot(out) == before
    assert not list(tmp_path.glob(".out.*"))


def test_an_interrupt_in_the_commit_puts_everything_back(tmp_path, monkeypatch):
    out = previous_result(tmp_path)
    before = snapshot(out)
    monkeypatch.setattr(Path, "replace", failing_replace(4, KeyboardInterrupt()))
    with pytest.raises(KeyboardInterrupt):
        write_new(out)
    monkeypatch.undo()
    assert snapshot(out) == before
    assert not list(tmp_path.glob(".out.*"))


def test_when_nothing_can_be_put_back_the_error_says_where_the_previous_files_are(tmp_path, monkeypatch):
    out = previous_result(tmp_path)
    before = snapshot(out)
    monkeypatch.setattr(Path, "replace", failing_replace(3, OSError(errno.EIO, "Input/output error"), then_all=True))
    with pytest.raises(OutputError, match="is incomplete, its previous files are in") as info:
        write_new(out)
    monkeypatch.undo()
    kept = Path(str(info.value).rsplit(" are in ", 1)[1].strip("'"))
    assert {p.name: p.read_bytes() for p in kept.iterdir()} == {n: before[n] for n in ("a.csv", "b.json")}


def test_a_commit_into_a_new_folder_that_fails_leaves_no_folder(tmp_path, monkeypatch):
    out = tmp_path / "new"
    monkeypatch.setattr(Path, "replace", failing_replace(2, OSError(errno.ENOSPC, "No space left on device")))
    with pytest.raises(OutputError, match="No space left on device"):
        write_new(out)
    monkeypatch.undo()
    assert not out.exists() and not list(tmp_path.glob(".new.*"))


def test_a_successful_commit_replaces_managed_files_and_keeps_others(tmp_path):
    out = previous_result(tmp_path)
    write_new(out)
    assert snapshot(out) == {"a.csv": b"new\n", "b.json": b"new\n", "notes.txt": b"previous notes.txt\n"}
    assert not list(tmp_path.glob(".out.*"))


def test_an_output_file_is_renamed_in_whole_with_the_usual_mode(tmp_path):
    from flexmotion.io.writers import OutputFile
    target = tmp_path / "torques.csv"
    target.write_text("previous\n")
    with OutputFile(target) as tmp:
        tmp.write_text("new\n")
    assert target.read_text() == "new\n" and list(tmp_path.iterdir()) == [target]
    probe = tmp_path / "probe"
    probe.write_text("")
    assert target.stat().st_mode == probe.stat().st_mode      # not the private 0600 of mkstemp


def test_an_output_file_that_fails_to_write_keeps_the_previous_one(tmp_path):
    from flexmotion.io.writers import OutputFile
    target = tmp_path / "torques.csv"
    target.write_text("previous\n")
    with pytest.raises(OutputError, match=r"failed: No space left on device \(torques.csv\); nothing was written"):
        with OutputFile(target):
            raise OSError(errno.ENOSPC, "No space left on device", str(target))
    assert target.read_text() == "previous\n" and list(tmp_path.iterdir()) == [target]
