"""The settling-time bound of the design procedure with criteria whose answer is known: a
continuous one (a root), one that jumps, one that does not settle for soft joints; and how it
enters the window of Fig. 10 beside the other bounds."""

import dataclasses
import math

import pytest
from gantry_dynamics_support import EXAMPLE

from flexmotion.gantry.design import ClosedFormMethod, design_window, settling_bound
from flexmotion.io.gantry_config import load_gantry_config
from flexmotion.io.gantry_output import advice_lines, conflict_lines

LIMIT = 5e-3


@pytest.fixture(scope="module")
def example():
    cfg = load_gantry_config(EXAMPLE)
    return cfg.gantry(), dataclasses.replace(cfg.requirements_obj(), settling_time_limit=LIMIT)


def test_continuous_criterion_gives_its_root(example):
    req = example[1]
    b = settling_bound(lambda beta: 10e-3 / (1 + beta), req)     # 5 ms at beta = 1
    assert b.value == pytest.approx(1.0, rel=1e-4) and b.intervals[0][1] == math.inf
    assert b.residual < 1e-6 * LIMIT * 10


def test_jumping_criterion_gives_the_jump_and_reports_its_size(example):
    req = example[1]
    fun = lambda beta: 8e-3 if beta < 0.7 else 2e-3               # jumps across the limit
    b = settling_bound(fun, req)
    t = 0.7 / 1.7
    assert b.value / (1 + b.value) == pytest.approx(t, abs=1e-5)
    assert b.value >= 0.7 and b.residual == pytest.approx(3e-3)


def test_moves_that_do_not_settle_are_inadmissible(example):
    req = example[1]
    fun = lambda beta: math.inf if beta < 0.3 else 4e-3
    b = settling_bound(fun, req)
    assert b.value == pytest.approx(0.3, rel=1e-4) and math.isinf(b.at_beta_0)


def test_the_settling_bound_enters_the_window(example):
    g, req = example
    method = ClosedFormMethod(g)
    # stricter than head error (0.910): sets the lower end of the window
    strict = settling_bound(lambda beta: LIMIT * 1.95 / (1 + beta), req)     # 5 ms at beta = 0.95
    w = design_window(method, req, {"settling_min": strict})
    assert strict.value == pytest.approx(0.95, rel=1e-4)
    assert w.feasible[0] == pytest.approx(strict.value) and w.lower_set_by == "settling_min"
    assert w.feasible[1] == pytest.approx(1.0, rel=1e-8)
    # beyond the torque bound: a conflict, with the settling time that beta = 1 would give
    fun = lambda beta: 10e-3 / (1 + beta / 1.2)                    # 5 ms at beta = 1.2
    w = design_window(method, req, {"settling_min": settling_bound(fun, req)}, fun)
    assert w.feasible is None
    assert any(c.kind == "crossing" and c.bound == "settling_min" for c in w.conflicts)
    remedy = next(r for r in w.remedies if r.bound == "settling_min")
    assert remedy.accept == pytest.approx(fun(remedy.upper_beta), rel=1e-15)
    assert any("settling_min" in c and "torque_max" in c for c in conflict_lines(w))
    assert any("settling time of" in a and "at beta = 1" in a for a in advice_lines(w))


def test_without_the_requirement_there_is_no_bound(example):
    req = dataclasses.replace(example[1], settling_time_limit=None)
    with pytest.raises(ValueError, match="settling_time_limit"):
        settling_bound(lambda beta: 0.0, req)
