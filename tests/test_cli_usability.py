"""Small traps for a new user (issue 9, section 5): command summaries in ``--help`` that stop
at an abbreviation, and an ``arm simulate`` that would start silently from q0 = [0, 0]."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from cli_support import assert_bad_input, edit_toml, run, strict_json

ARM = Path(__file__).resolve().parents[1] / "examples" / "arm_paper.toml"
ARM_FAST = {"links.1.elements": "4", "links.2.elements": "4"}
TORQUES = "t,tau1,tau2\n0,0,0\n0.1,0,0\n"
# a summary cut at the first full stop ends in one of these (click's default short help)
ABBREVIATION = re.compile(r"(?:\b(?:Fig|Figs|Eq|Eqs|Sec|Secs|Ref|al|Int|J|vs|cf|e\.g|i\.e|approx)\.|\.\.\.)$")


def command_summaries(argv, capsys) -> dict[str, str]:
    rc, out, err = run([*argv, "--help"], capsys)
    assert rc == 0, err
    summaries, name = {}, None
    for line in out.split("\nCommands:\n", 1)[1].splitlines():
        row = re.match(r"^  (\S+)\s+(.*)$", line)
        if row:                         # "  name  summary", or more of the summary, wrapped
            name, summaries[row.group(1)] = row.group(1), row.group(2)
        elif line.strip():
            summaries[name] += " " + line.strip()
    return summaries


@pytest.mark.parametrize("group, commands", [
    pytest.param([], {"gantry", "arm"}, id="flexmotion"),
    pytest.param(["gantry"], {"design", "modes", "error", "simulate", "sweep", "montecarlo"}, id="gantry"),
    pytest.param(["arm"], {"rigid-torques", "simulate", "solve"}, id="arm"),
])
def test_every_command_summary_is_a_whole_sentence(capsys, group, commands):
    summaries = command_summaries(group, capsys)
    assert set(summaries) == commands
    for name, text in summaries.items():
        assert text.endswith("."), (name, text)
        assert not ABBREVIATION.search(text), f"{name}: summary cut at an abbreviation: {text!r}"
        assert len(text.split()) >= 4, (name, text)


def test_the_abbreviation_check_catches_the_old_summaries():
    for old in ("Fig.", "Head-error map over the travel at one beta: Eqs.",
                "Natural frequencies against beta and head position: Eq.",
                "Dual-drive gantry with compliant joints (Park et al., KSME Int.",
                "Simulate the file's [move] in time: head error, joint..."):
        assert ABBREVIATION.search(old), old


def test_simulate_without_move_or_q0_requires_q0(tmp_path, capsys):
    """No [move] to take the start from and no model.q0: --q0 is required (exit 2, one line),
    rather than a silent start from q0 = [0, 0]."""
    cfg = edit_toml(ARM, tmp_path, set=ARM_FAST, remove=["move", "ocp"])
    tau = tmp_path / "tau.csv"
    tau.write_text(TORQUES)
    out = tmp_path / "out"
    rc, so, se = run(["arm", "simulate", cfg, "--torques", tau, "--out", out], capsys)
    assert_bad_input(rc, so, se, names="--q0", problem="required", out_dir=out)
    assert "model.q0" in se and "[move]" in se


def test_simulate_without_move_starts_at_model_q0(tmp_path, capsys):
    cfg = edit_toml(ARM, tmp_path, set=ARM_FAST, remove=["move", "ocp"], add={"model": "q0 = [0.3, 1.2]"})
    tau = tmp_path / "tau.csv"
    tau.write_text(TORQUES)
    out = tmp_path / "out"
    rc, so, se = run(["arm", "simulate", cfg, "--torques", tau, "--out", out], capsys)
    assert rc == 0, se
    assert strict_json((out / "sim.json").read_text())["q0"] == [0.3, 1.2]
