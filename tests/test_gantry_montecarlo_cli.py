"""`flexmotion gantry montecarlo`: the command over the study engine (studies/engine.py) and the
tolerance model (gantry/montecarlo.py). The expected table comes from an independent path, the
library's in-process serial run (run_montecarlo), compared value by value; the bytes must not
depend on the number of workers. The engine's own fault tests are in test_study_engine.py; here
an interrupt of the command itself, and its --resume."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest
from cli_support import assert_bad_input, edit_toml, run, strict_json

from flexmotion.gantry.montecarlo import run_montecarlo
from flexmotion.io.gantry_config import load_gantry

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "gantry_chip_mounter_tolerances.toml"
PLAIN = ROOT / "examples" / "gantry_chip_mounter.toml"
FLEXMOTION = [sys.executable, "-m", "flexmotion.cli"]


def montecarlo(out: Path, *extra) -> list[str]:
    return ["gantry", "montecarlo", str(EXAMPLE), "--out", str(out), "--quiet", *map(str, extra)]


def test_the_table_is_the_librarys_serial_run(tmp_path, capsys):
    """In-process (--workers 0): the Parquet table holds, row for row, what run_montecarlo
    computes for the same case, seed and count; summary.json's yields count its pass columns."""
    rc, out, err = run(montecarlo(tmp_path / "o", "--samples", 12, "--chunk-size", 5, "--workers", 0,
                                  "--seed", 3), capsys)
    assert rc == 0, err
    table = pd.read_parquet(tmp_path / "o" / "montecarlo.parquet")
    study = load_gantry(EXAMPLE).montecarlo_study(12, seed=3, chunk_size=5)
    pd.testing.assert_frame_equal(table, run_montecarlo(study).to_frame(), check_exact=True)
    summary = strict_json((tmp_path / "o" / "summary.json").read_text(encoding="utf-8"))
    assert summary["yield"]["meets_all"]["passed"] == int(table["meets_all"].sum())
    assert summary["yield"]["meets_all"]["n"] == 12
    assert "meets_all" in out and "wrote 9 files to" in out
    assert not (tmp_path / "o" / "parts").exists() or not any((tmp_path / "o" / "parts").iterdir())


@pytest.mark.slow
def test_two_workers_write_the_same_bytes(tmp_path, capsys):
    rc, _, err = run(montecarlo(tmp_path / "serial", "--samples", 24, "--chunk-size", 4, "--workers", 0), capsys)
    assert rc == 0, err
    rc, out, err = run(montecarlo(tmp_path / "cluster", "--samples", 24, "--chunk-size", 4, "--workers", 2), capsys)
    assert rc == 0, err
    assert "on 2 workers" in out
    serial = (tmp_path / "serial" / "montecarlo.parquet").read_bytes()
    assert (tmp_path / "cluster" / "montecarlo.parquet").read_bytes() == serial


@pytest.mark.slow
def test_ctrl_c_keeps_the_parts_and_resume_completes(tmp_path):
    """A real SIGINT to the command's process group (a terminal's Ctrl-C) once some parts exist:
    exit 130 and one line saying how many parts are kept; the same command with --resume then
    completes, with the bytes of an uninterrupted serial run."""
    out = tmp_path / "o"
    argv = FLEXMOTION + montecarlo(out, "--samples", 40, "--chunk-size", 2, "--workers", 1)
    env = {**os.environ, "MPLBACKEND": "Agg"}
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and len(list((out / "parts").glob("*.parquet"))) < 2:
            assert proc.poll() is None, proc.communicate()
            time.sleep(0.1)
        os.killpg(proc.pid, signal.SIGINT)
        so, se = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, se
    lines = se.strip().splitlines()
    assert "Traceback" not in se and len(lines) == 1, se
    kept = len(list((out / "parts").glob("*.parquet")))
    assert 2 <= kept < 20
    assert lines[0] == (f"flexmotion: aborted: {kept} finished parts kept in {out / 'parts'}; "
                        "run the same command with --resume to complete the study")
    done = subprocess.run(argv + ["--resume"], env=env, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    assert f"{kept} parts resumed" in done.stdout
    reference = tmp_path / "reference"
    ref = subprocess.run(FLEXMOTION + montecarlo(reference, "--samples", 40, "--chunk-size", 2, "--workers", 0),
                         env=env, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert ref.returncode == 0, ref.stderr
    assert (out / "montecarlo.parquet").read_bytes() == (reference / "montecarlo.parquet").read_bytes()


@pytest.mark.parametrize("argv, names, problem", [
    (["--samples", 0], "--samples", "must be in [1, "),
    (["--samples", 4, "--workers", -1], "--workers", "must be >= 0"),
    (["--samples", 4, "--seed", -2], "--seed", "must be >= 0"),
    (["--samples", 4, "--chunk-size", 0], "--chunk-size", "must be in [1, "),
    (["--samples", 4, "--workers", 2, "--scheduler", "tcp://127.0.0.1:1"], ("--workers", "--scheduler"), ""),
])
def test_bad_options_are_refused_before_any_work(tmp_path, capsys, argv, names, problem):
    rc, out, err = run(["gantry", "montecarlo", EXAMPLE, "--out", tmp_path / "o", "--quiet", *argv], capsys)
    assert_bad_input(rc, out, err, names=names, problem=problem, out_dir=tmp_path / "o")


def test_a_file_without_tolerances_is_refused(tmp_path, capsys):
    rc, out, err = run(["gantry", "montecarlo", PLAIN, "--out", tmp_path / "o", "--samples", 4], capsys)
    assert_bad_input(rc, out, err, names="tolerances", problem="[tolerances]", out_dir=tmp_path / "o")


def test_a_bad_tolerance_is_refused_with_its_key(tmp_path, capsys):
    """The [tolerances] table is the file's last: a line appended there is one more entry."""
    cfg = edit_toml(EXAMPLE, tmp_path, append='"drive.damping" = { distribution = "uniform", low = 5.0, high = 1.0 }\n')
    rc, out, err = run(["gantry", "montecarlo", cfg, "--out", tmp_path / "o", "--samples", 4], capsys)
    assert_bad_input(rc, out, err, names=("tolerances.drive.damping", "tolerances.drive.damping.low",
                                          "tolerances.drive.damping.high"), problem="", out_dir=tmp_path / "o")


def test_an_entry_without_its_distribution_says_so(tmp_path, capsys):
    """Found by the fuzzer: a tolerance entry without `distribution` was read as a group of
    parameter names, and the message named its first key instead."""
    cfg = edit_toml(EXAMPLE, tmp_path, append='"drive.damping" = { sd = 5.0 }\n')
    rc, out, err = run(["gantry", "montecarlo", cfg, "--out", tmp_path / "o", "--samples", 4], capsys)
    assert_bad_input(rc, out, err, names="tolerances.drive.damping.distribution", problem="required key is missing",
                     out_dir=tmp_path / "o")
