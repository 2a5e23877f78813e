"""The OCP solvers never print: their iterations go to the "flexmotion.arm.direct" and
"flexmotion.arm.shooting" loggers, where a user who wants them can listen."""

from __future__ import annotations

import logging

from test_arm_direct_speed import problem

from flexmotion.arm.direct import DirectSolver


def test_the_direct_solver_logs_its_iterations_and_prints_nothing(caplog, capsys):
    solver = DirectSolver(problem(), 0.05, compiled=False)
    with caplog.at_level(logging.DEBUG, logger="flexmotion.arm.direct"):
        sol = solver.solve()
    out, err = capsys.readouterr()
    assert sol.converged and out == "" and err == ""
    lines = [r.getMessage() for r in caplog.records if r.name == "flexmotion.arm.direct"]
    assert len(lines) == sol.iterations + 1 and all(m.startswith("direct: iteration") for m in lines)


def test_quiet_by_default(caplog, capsys):
    with caplog.at_level(logging.WARNING):
        DirectSolver(problem(), 0.05, compiled=False).solve()
    assert capsys.readouterr() == ("", "") and not [r for r in caplog.records if r.name.startswith("flexmotion")]
