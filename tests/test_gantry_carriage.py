"""Carriage forces: the closed forms Eqs. (21), (22), (24) against a direct solution of the
carrier equilibrium with the friction law of Eq. (18), and self-locking (Eq. (23))."""

import math
import warnings

import numpy as np
import pytest

from flexmotion.beam import Section
from flexmotion.gantry.carriage import (
    Carriage,
    CarriageLoads,
    SelfLockingWarning,
    driving_force_case_i,
    driving_force_case_ii,
    driving_force_difference,
    roll_split,
    self_locking_denominators,
    solve_driving_force,
)
from flexmotion.gantry.fe import GantryBeam
from flexmotion.gantry.system import Gantry

CAR = Carriage(d=0.25, e=0.04, s=0.01, h=0.01, c=0.05, mu=0.01, K_c=20.0)


def residual(loads, car, res):
    """Re-check a solved state from its reactions: every equilibrium equation and Eq. (18)."""
    rx1, rx2 = res.R_LMx
    rz1, rz2 = res.R_LMz
    F = res.F_By
    friction = car.mu * (abs(rx1) + abs(rx2) + abs(rz1) + abs(rz2) + car.K_c * abs(res.M_LM))
    assert res.friction == pytest.approx(friction, rel=1e-12)
    return np.array([
        F - loads.R_a - friction,                                   # drive, Eqs. (18)-(20)
        rx1 * car.d - (loads.M_a + car.e * F),                      # yaw
        rx1 + rx2,
        rz1 + rz2 - (loads.R_g + res.F_Bz),                         # heave
        (rz2 - rz1) * car.d / 2 - (loads.M_t - car.h * loads.R_a - car.s * F - car.c * res.F_Bz),  # pitch
        res.M_LM + car.e * res.F_Bz - loads.M_g,                    # roll
    ])


def test_case_i_closed_form_eq21_matches_equilibrium():
    loads = CarriageLoads(R_a=900.0, R_g=400.0, M_a=250.0, M_g=30.0, M_t=5.0)
    res = solve_driving_force(loads, CAR)
    assert res.case == "i" and not res.self_locking
    assert res.F_By == pytest.approx(driving_force_case_i(loads, CAR), rel=1e-13)
    assert np.max(np.abs(residual(loads, CAR, res))) < 1e-9


def test_case_ii_closed_form_eq22_matches_equilibrium():
    # a large pitch moment lifts block 1
    car = Carriage(d=0.1, e=0.05, s=0.03, h=0.06, c=0.05, mu=0.05, K_c=20.0, lm_roll_capacity=10.0)
    loads = CarriageLoads(R_a=-1500.0, R_g=150.0, M_a=200.0, M_g=30.0, M_t=40.0)
    res = solve_driving_force(loads, car)
    assert res.case == "ii"
    assert res.F_By == pytest.approx(driving_force_case_ii(loads, car), rel=1e-13)
    assert np.max(np.abs(residual(loads, car, res))) < 1e-9
    assert res.F_Bz == pytest.approx((30.0 - 10.0) / 0.05)  # roll beyond the guide's rating


def test_roll_split():
    assert roll_split(30.0, CAR) == (30.0, 0.0)
    car = Carriage(**{**CAR.__dict__, "lm_roll_capacity": 12.0})
    assert roll_split(30.0, car) == pytest.approx((12.0, 18.0 / CAR.e))


def test_self_locking_is_reported():
    car = Carriage(d=0.05, e=0.2, s=0.0, h=0.0, c=0.0, mu=0.2, K_c=0.0)   # d − 2eμ = −0.03 m
    assert self_locking_denominators(car)[0] < 0
    loads = CarriageLoads(R_a=100.0, R_g=100.0, M_a=10.0, M_g=0.0)
    with pytest.warns(SelfLockingWarning):
        res = solve_driving_force(loads, car)
    assert res.self_locking and math.isinf(res.F_By)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert solve_driving_force(loads, car, warn=False).self_locking


def test_driving_force_grows_without_bound_towards_self_locking():
    loads = CarriageLoads(R_a=100.0, R_g=100.0, M_a=10.0, M_g=0.0)
    forces = [solve_driving_force(loads, Carriage(d=0.1, e=0.5, s=0.0, h=0.0, c=0.0, mu=mu, K_c=0.0)).F_By
              for mu in (0.05, 0.09, 0.099, 0.0999)]
    assert np.all(np.diff(forces) > 0) and forces[-1] > 100 * forces[0]


@pytest.mark.parametrize("beta", [0.0, 0.4, 1.0, 3.0, math.inf])
@pytest.mark.parametrize("accel", [5.0, 40.0])
def test_eq24_equals_difference_of_two_carriage_equilibria(beta, accel):
    """Eq. (24) against Eq. (21)/equilibrium solved for each axis with the loads of
    Eqs. (7)–(14) (guide carries the roll moment, no torsion, both blocks pressed)."""
    g = Gantry(GantryBeam(1.2, Section(7e5, 30.0)), 20.0, carriage=CAR)
    for xi in (0.0, 0.15, 0.5, 0.77, 1.0):
        l1, l2 = g.axis_loads(xi, beta, accel)
        r1, r2 = solve_driving_force(l1, CAR), solve_driving_force(l2, CAR)
        assert r1.case == r2.case == "i"
        eq24 = float(driving_force_difference(xi, beta, accel / g.gravity, CAR, g.length, g.weights()[1]))
        assert r1.F_By - r2.F_By == pytest.approx(eq24, rel=1e-10, abs=1e-9)


@pytest.mark.parametrize("beta", [0.3, 0.95, 4.0])
@pytest.mark.parametrize("xi", [0.2, 0.5])
def test_axis_loads_carry_the_mismatch_shear_pair_of_the_fe_model(beta, xi):
    """With a mismatch δ and no other load the FE supports push with ∓2M_δ/l, which balances
    the joint moments ∓M_δ; Eqs. (13)–(14) leave the pair out (erratum E9)."""
    from flexmotion.gantry import fe
    g = Gantry(GantryBeam(1.2, Section(7.0e5, 30.0)), head_mass=20.0, gravity=0.0)
    delta = 40e-6
    ref = fe.beam_model(g.beam, beta, 8, 0.0, delta).static()
    one, two = g.axis_loads(xi, beta, acceleration=0.0, mismatch=delta)
    assert one.R_a == pytest.approx(ref.support_force(0.0), rel=1e-9)
    assert two.R_a == pytest.approx(ref.support_force(g.length), rel=1e-9)
