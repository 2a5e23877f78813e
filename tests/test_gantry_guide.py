"""The carriage equilibrium along a time history (flexmotion.gantry.guide): the vectorised and
the scalar solver against carriage.solve_driving_force for motion in +y, and for motion in −y
against the equilibrium equations written directly with the friction reversed."""

import math

import numpy as np
import pytest

from flexmotion.gantry.carriage import Carriage, CarriageLoads, solve_driving_force
from flexmotion.gantry.guide import driving_force_scalar, driving_forces

CARS = [Carriage(d=0.25, e=0.04, s=0.01, h=0.01, c=0.05, mu=0.01, K_c=20.0, lm_roll_capacity=200.0),
        Carriage(d=0.1, e=0.05, s=0.03, h=0.06, c=0.05, mu=0.05, K_c=20.0, lm_roll_capacity=10.0),
        Carriage(d=0.2, e=0.0, s=0.02, h=0.03, c=-0.04, mu=0.03, K_c=5.0)]


def random_loads(rng, n):
    return (rng.uniform(-3000, 3000, n), rng.uniform(0, 800, n), rng.uniform(-400, 400, n),
            rng.uniform(-60, 60, n), rng.uniform(-80, 80, n))


@pytest.mark.parametrize("car", CARS, ids=["example", "case-ii-prone", "no-screw-lever"])
def test_positive_direction_matches_solve_driving_force(car):
    rng = np.random.default_rng(7)
    R_a, R_g, M_a, M_g, M_t = random_loads(rng, 300)
    if car.e == 0:
        M_g = np.clip(M_g, -car.lm_roll_capacity, car.lm_roll_capacity)
    F, fr, case = driving_forces(R_a, R_g, M_a, M_g, M_t, car)
    names = {"i": 0, "ii": 1, "ii-mirror": 2, "both-lifted": 3, "self-locking": -1}
    for k in range(R_a.size):
        ref = solve_driving_force(CarriageLoads(R_a[k], R_g[k], M_a[k], M_g[k], M_t[k]), car, warn=False)
        assert F[k] == pytest.approx(ref.F_By, rel=1e-12, abs=1e-9)
        assert fr[k] == pytest.approx(ref.friction, rel=1e-9, abs=1e-9)
        assert case[k] == names[ref.case]
        Fs, frs = driving_force_scalar(R_a[k], R_g[k], M_a[k], M_g[k], M_t[k], car)
        assert (Fs, frs) == pytest.approx((ref.F_By, ref.friction), rel=1e-12, abs=1e-9)


def reversed_equilibrium_residual(F, R_a, R_g, M_a, M_g, M_t, car):
    """The carrier of docs/gantry_carriage.md moving in −y: the same equilibrium equations,
    the friction now pushing +y: F_By = R_a − μ(Σ|R_LMx| + Σ|R_LMz| + K_c|M_LM|)."""
    M_LM = math.copysign(min(abs(M_g), car.lm_roll_capacity), M_g)
    F_Bz = (M_g - M_LM) / car.e if M_LM != M_g else 0.0
    rx = (M_a + car.e * F) / car.d
    pitch = (M_t - car.h * R_a - car.s * F - car.c * F_Bz) / car.d
    V = R_g + F_Bz
    rz1, rz2 = V / 2 - pitch, V / 2 + pitch
    friction = car.mu * (2 * abs(rx) + abs(rz1) + abs(rz2) + car.K_c * abs(M_LM))
    return F - (R_a - friction)


@pytest.mark.parametrize("car", CARS[:2], ids=["example", "case-ii-prone"])
def test_negative_direction_is_the_equilibrium_with_friction_reversed(car):
    rng = np.random.default_rng(11)
    R_a, R_g, M_a, M_g, M_t = random_loads(rng, 300)
    F, fr, case = driving_forces(R_a, R_g, M_a, M_g, M_t, car, direction=-1.0)
    for k in range(R_a.size):
        assert case[k] >= 0
        res = reversed_equilibrium_residual(F[k], R_a[k], R_g[k], M_a[k], M_g[k], M_t[k], car)
        assert abs(res) < 1e-9 * (abs(F[k]) + 1.0)
        assert fr[k] >= 0 and F[k] == pytest.approx(R_a[k] - fr[k], rel=1e-12, abs=1e-9)
        Fs, frs = driving_force_scalar(R_a[k], R_g[k], M_a[k], M_g[k], M_t[k], car, -1.0)
        assert (Fs, frs) == pytest.approx((F[k], fr[k]), rel=1e-12, abs=1e-9)


def test_self_locking_is_inf():
    car = Carriage(d=0.1, e=3.0, s=0.0, h=0.0, c=0.0, mu=0.05, K_c=0.0)   # d - 2eμ < 0
    F, fr, case = driving_forces(np.array([100.0]), 50.0, 10.0, 0.0, 0.0, car)
    assert math.isinf(F[0]) and case[0] == -1
    assert driving_force_scalar(100.0, 50.0, 10.0, 0.0, 0.0, car) == (math.inf, math.inf)
