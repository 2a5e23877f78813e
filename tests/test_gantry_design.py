"""The design procedure (Fig. 10) and the paper's example (Sec. 6)."""

import dataclasses
import math
import re
from pathlib import Path

import numpy as np
import pytest

from flexmotion.beam import Section
from flexmotion.gantry import closed_form as cf
from flexmotion.gantry import fe
from flexmotion.gantry.backout import back_out_beam
from flexmotion.gantry.design import REFINE_XATOL, ClosedFormMethod, FEMethod, Requirements, design_window
from flexmotion.gantry.study import evaluate, midspan_head_error_bound
from flexmotion.gantry.system import Gantry
from flexmotion.io.gantry_config import load_gantry_config
from flexmotion.io.gantry_output import advice_lines, conflict_lines

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "gantry_chip_mounter.toml"
PAPER_REQ = Requirements(bandwidth_hz=170.0, head_error_limit=60e-6, sync_error_normal=40e-6,
                         acceleration=40.0, mismatch_abnormal=200e-6, torque_limit=500.0)


@pytest.fixture(scope="module")
def example():
    cfg = load_gantry_config(EXAMPLE)
    return cfg.gantry(), cfg.requirements_obj()


@pytest.fixture(scope="module")
def windows(example):
    g, req = example
    return {"closed_form": design_window(ClosedFormMethod(g), req),
            "fe": design_window(FEMethod(g, n_grid=21, modal_elements=60), req)}


def test_example_requirements_are_the_papers(example):
    assert example[1] == PAPER_REQ
    assert example[0].head_mass == 20.0


def test_backed_out_beam_reproduces_the_paper(example):
    """378 Hz bare and 242 Hz with the head (clamped), and β ≤ 1.0 at 500 N·m — checked with
    the FE model, a different method from the exact one used to back the beam out."""
    g, req = example
    b = back_out_beam(378.0, 242.0, 20.0, 1.0, req)
    assert (b.length, b.EI, b.mass_per_length) == pytest.approx((g.length, g.EI, g.beam.mass_per_length), rel=1e-9)
    assert fe.frequencies(g.beam, math.inf, 0.0, 0.5, 1, 200)[0] == pytest.approx(378.0, rel=1e-8)
    assert fe.frequencies(g.beam, math.inf, 20.0, 0.5, 1, 200)[0] == pytest.approx(242.0, rel=1e-8)
    assert FEMethod(g).joint_torque(1.0, req) == pytest.approx(500.0, rel=1e-9)


def test_closed_form_and_fe_bounds_agree_where_both_are_exact(windows):
    cfb, feb = windows["closed_form"].bounds, windows["fe"].bounds
    for key in ("head_error_min", "torque_max"):
        assert cfb[key].value == pytest.approx(feb[key].value, rel=1e-7)
    assert cfb["torque_max"].value == pytest.approx(1.0, rel=1e-8)


def test_harris_bandwidth_bound_is_the_inverse_of_eq1(example, windows):
    """Eq. (1) inverted by hand: (2/3)²(1 + ρ/2)² = f/f₀ → ρ = 6β/(5+6β)."""
    g, req = example
    r = req.bandwidth_hz / ClosedFormMethod(g).clamped_fundamental_hz
    rho = 2 * (1.5 * math.sqrt(r) - 1)
    assert windows["closed_form"].bounds["bandwidth_min"].value == pytest.approx(5 * rho / (6 * (1 - rho)), rel=1e-9)


def test_fe_bandwidth_bound_meets_the_requirement_exactly(example, windows):
    g, req = example
    beta = windows["fe"].bounds["bandwidth_min"].value
    f_mid = fe.frequencies(g.beam, beta, g.head_mass, 0.5, 1, 60)[0]
    assert f_mid == pytest.approx(req.bandwidth_hz, rel=1e-8)   # midspan is the worst position
    for xi in (0.3, 0.45, 0.55):
        assert fe.frequencies(g.beam, beta, g.head_mass, xi, 1, 60)[0] > req.bandwidth_hz


def test_example_against_the_papers_conclusions(example, windows):
    g, req = example
    cfb = windows["closed_form"].bounds
    assert cfb["bandwidth_min"].value == pytest.approx(0.87, abs=0.02)    # read off Fig. 4
    assert midspan_head_error_bound(g, req) == pytest.approx(0.8, abs=0.03)  # "about 0.8"
    # the corrected worst case over the travel needs a stiffer joint than the paper's 0.8
    assert cfb["head_error_min"].value > 0.85
    lo, hi = windows["closed_form"].feasible
    assert lo == cfb["head_error_min"].value and hi == cfb["torque_max"].value
    assert windows["closed_form"].lower_set_by == "head_error_min"


def test_head_error_at_the_bound_is_the_limit_and_worst_off_centre(example, windows):
    g, req = example
    beta = windows["closed_form"].bounds["head_error_min"].value
    xi = np.linspace(0, 1, 20001)
    w_a, P_a = g.inertia_loads(req.acceleration)
    err = cf.worst_head_error(xi, beta, req.sync_error_normal, w_a, P_a, g.length, g.EI)
    assert err.max() == pytest.approx(req.head_error_limit, rel=1e-7)
    assert abs(xi[np.argmax(err)] - 0.5) > 0.05


def test_conflict_reports_what_would_open_the_window(example):
    g, req = example
    tight = dataclasses.replace(req, head_error_limit=50e-6)
    w = design_window(ClosedFormMethod(g), tight)
    assert w.feasible is None
    assert any(c.kind == "crossing" and c.bound == "head_error_min" and c.other == "torque_max" for c in w.conflicts)
    assert any("head_error_min" in c and "torque_max" in c for c in conflict_lines(w))
    # the advised abnormal mismatch, fed back in, puts the torque bound on the lower bound
    remedy = next(r for r in w.remedies if r.bound == "head_error_min")
    w_exact = design_window(ClosedFormMethod(g), dataclasses.replace(tight, mismatch_abnormal=remedy.max_mismatch))
    assert w_exact.bounds["torque_max"].value == pytest.approx(remedy.beta, rel=1e-6)
    text = next(a for a in advice_lines(w) if "mismatch" in a)
    advised = float(re.search(r"below ([0-9.eE+-]+) um", text).group(1)) * 1e-6
    w2 = design_window(ClosedFormMethod(g), dataclasses.replace(tight, mismatch_abnormal=advised))
    # (the advice is printed to 4 figures, rounded to the safe side: a slightly wider window)
    assert w2.bounds["torque_max"].value == pytest.approx(w.bounds["head_error_min"].value, rel=1e-2)
    assert w2.feasible is not None


def test_unattainable_and_unbounded_requirements(example):
    g, req = example
    w = design_window(ClosedFormMethod(g), dataclasses.replace(req, bandwidth_hz=300.0))
    assert w.bounds["bandwidth_min"].value is None and w.feasible is None
    assert [c.kind for c in w.conflicts] == ["unattainable"] and w.conflicts[0].bound == "bandwidth_min"
    assert any("bandwidth_min" in c for c in conflict_lines(w))
    w = design_window(ClosedFormMethod(g), dataclasses.replace(req, torque_limit=1e6, bandwidth_hz=50.0,
                                                               head_error_limit=1e-3))
    assert w.bounds["torque_max"].value == math.inf
    assert w.bounds["bandwidth_min"].value == 0.0 and w.feasible == (0.0, math.inf)


def test_restricted_travel_is_less_demanding(example):
    g, req = example
    short = dataclasses.replace(g, travel=(0.2, 0.8))
    full, part = ClosedFormMethod(g), ClosedFormMethod(short)
    assert part.head_error(0.5, req) <= full.head_error(0.5, req)
    assert part.joint_torque(0.5, req) <= full.joint_torque(0.5, req)
    # the inertial torque peaks near ξ ≈ 1/3 of the joint, inside (0.2, 0.8): same torque
    assert part.joint_torque(0.5, req) == pytest.approx(full.joint_torque(0.5, req), rel=1e-9)


@pytest.mark.slow
def test_design_methods_agree_on_a_second_gantry():
    """A different beam and head (not the paper's) so nothing is tuned to the example."""
    g = Gantry(fe.GantryBeam(0.8, Section(EI=2.0e5, mass_per_length=12.0)), 8.0, travel=(0.1, 0.9))
    req = Requirements(250.0, 20e-6, 10e-6, 25.0, 150e-6, 300.0)
    a = design_window(ClosedFormMethod(g), req)
    b = design_window(FEMethod(g, n_grid=21, modal_elements=60), req)
    for key in ("head_error_min", "torque_max"):
        va, vb = a.bounds[key].value, b.bounds[key].value
        assert (va is None and vb is None) or va == pytest.approx(vb, rel=1e-7)


def _brute_force_admissible(fun, limit, above=False, n=20001):
    t = np.linspace(0, 1, n)[:-1]
    beta = t / (1 - t)
    vals = np.array([fun(b) for b in beta])
    return beta, (vals >= limit) if above else (vals <= limit)


@pytest.mark.slow
def test_non_monotone_head_error_gives_the_right_admissible_set(example):
    """Without acceleration the head error is the synchronous part alone, which *rises* with β
    on a short mid travel: the head-error requirement then bounds β from above."""
    g, req = example
    g2 = dataclasses.replace(g, travel=(0.3, 0.6))
    req2 = dataclasses.replace(req, acceleration=0.0, head_error_limit=30e-6)
    method = ClosedFormMethod(g2)
    w = design_window(method, req2)
    b = w.bounds["head_error_min"]
    assert not b.monotone and b.value == 0.0
    beta, ok = _brute_force_admissible(lambda x: method.head_error(x, req2), req2.head_error_limit, n=4001)
    hi = b.intervals[0][1]
    assert math.isfinite(hi)
    assert np.all(ok[beta < hi * 0.999]) and not np.any(ok[beta > hi * 1.001])
    assert w.feasible[1] <= hi
    assert method.head_error(sum(w.feasible) / 2, req2) <= req2.head_error_limit


def test_rotation_per_mismatch_is_refined_on_an_asymmetric_travel(example):
    """design.json's rotation_per_mismatch_max, the worst |θ|/|δ_y| over the travel (Fig. 6).
    The beam's slope at the head under a mismatch δ_y at joint 2 is the derivative of the
    influence function δ₂ = ξ + β/(1+β)(3ξ² − 2ξ³ − ξ) of Eq. (4) over l:
    θ/δ_y = [1 + 6βξ(1−ξ)]/((1+β) l), largest at ξ = 1/2: (1 + 1.5β)/((1+β) l). On the travel
    [0.1, 0.7] a 201-point grid misses midspan by 1e-3 (its nearest point is 0.499), 2.4e-6 low;
    the refinement must find midspan to within its own tolerance."""
    g, req = example
    g = dataclasses.replace(g, travel=(0.1, 0.7))
    beta, length = 0.95, g.length
    exact = (1 + 1.5 * beta) / ((1 + beta) * length)
    # the formula against a second method: the FE beam's slope at the head (a node: exact)
    # under a unit mismatch, at midspan and on either side of it
    assert fe.head_rotation(g.beam, beta, 0.5, 0.0, 1.0) == pytest.approx(exact, rel=1e-12)
    assert max(fe.head_rotation(g.beam, beta, x, 0.0, 1.0) for x in (0.499, 0.501)) < exact
    # the refinement's tolerance: scipy's bounded Brent stops within 2 (√eps |ξ| + xatol/3) of
    # the maximiser, xatol = REFINE_XATOL (1 + bracket), the bracket two grid steps of 0.003.
    # θ/δ_y = exact − c (ξ − ½)² with c = 6β/((1+β) l), so the value is within c Δξ²; margin:
    # ten times that step in ξ (a hundred in the value), plus 8 ulp of rounding.
    eps = np.finfo(float).eps
    step = 2 * (math.sqrt(eps) * 0.5 + REFINE_XATOL * (1 + 2 * 0.6 / 200) / 3)
    tol = 6 * beta / ((1 + beta) * length) * (10 * step) ** 2 + 8 * eps * exact
    point, _ = evaluate(g, beta, req, fe_elements=20)
    assert abs(point.rotation_per_mismatch_max - exact) <= tol
    grid = np.linspace(0.1, 0.7, 201)
    grid_max = np.max((1 + 6 * beta * grid * (1 - grid)) / ((1 + beta) * length))
    assert exact - grid_max > 1e3 * tol          # what the grid alone reported: the test can tell
