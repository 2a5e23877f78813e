"""Motion profiles: rest to rest over the distance, the limits respected, the shortest time the
limits allow (durations from the textbook formulas), derivatives consistent, continuity as
promised."""

import math

import numpy as np
import pytest

from flexmotion.gantry.profiles import Cycloidal, SCurve, Trapezoidal, make_profile

D, V, A, J = 0.49, 2.0, 40.0, 8000.0


def sample(p, n=200001):
    t = np.linspace(p.start_time - 0.01, p.end_time + 0.01, n)
    return (t,) + p(t)


def test_trapezoid_duration_and_triangle():
    # velocity limit reached: T = D/v + v/a; triangle: T = 2 sqrt(D/a)
    assert Trapezoidal(D, V, A).duration == pytest.approx(D / V + V / A, rel=1e-14)
    assert Trapezoidal(0.05, V, A).duration == pytest.approx(2 * math.sqrt(0.05 / A), rel=1e-14)


def test_s_curve_duration_when_all_limits_reached():
    # T = D/v + v/a + a/j (Biagiotti & Melchiorri, double-S with both limits reached)
    assert SCurve(D, V, A, jerk=J).duration == pytest.approx(D / V + V / A + A / J, rel=1e-13)


def test_s_curve_short_move_reaches_neither_limit():
    # neither v nor a reached: a symmetric jerk pulse pair, T = 4 (D/(2j))^(1/3) ... peak v = j Tj²
    p = SCurve(1e-4, V, A, jerk=J)
    Tj = (1e-4 / (2 * J)) ** (1 / 3)
    assert p.duration == pytest.approx(4 * Tj, rel=1e-9)
    t, s, v, a = sample(p)
    assert s[-1] == pytest.approx(1e-4, rel=1e-12)
    assert np.max(np.abs(a)) == pytest.approx(J * Tj, rel=1e-3) and np.max(np.abs(a)) < A


def test_cycloid_duration_and_peaks():
    p = Cycloidal(D, V, A)
    T = max(math.sqrt(2 * math.pi * D / A), 2 * D / V)
    assert p.duration == pytest.approx(T, rel=1e-14)
    t, s, v, a = sample(p)
    assert np.max(v) == pytest.approx(2 * D / T, rel=1e-6)
    assert np.max(a) == pytest.approx(2 * math.pi * D / T**2, rel=1e-6)


@pytest.mark.parametrize("p", [Trapezoidal(D, V, A), SCurve(D, V, A, jerk=J), Cycloidal(D, V, A),
                               SCurve(0.02, V, A, jerk=J), Trapezoidal(0.3, 1.0, 10.0, start=0.1, start_time=0.05)],
                         ids=["trapezoid", "s-curve", "cycloid", "short-s-curve", "shifted-trapezoid"])
def test_rest_to_rest_within_limits_and_consistent(p):
    t, s, v, a = sample(p)
    assert s[0] == p.start and s[-1] == pytest.approx(p.start + p.distance, abs=1e-15)
    assert v[0] == v[-1] == 0.0 and a[0] == a[-1] == 0.0
    assert np.max(np.abs(v)) <= p.max_velocity * (1 + 1e-12)
    assert np.max(np.abs(a)) <= p.max_acceleration * (1 + 1e-12)
    # v = ds/dt and a = dv/dt (central differences away from the acceleration jumps)
    dt = t[1] - t[0]
    ds = (s[2:] - s[:-2]) / (2 * dt)
    assert np.max(np.abs(ds - v[1:-1])) < 1e-4 * p.max_velocity
    dv = (v[2:] - v[:-2]) / (2 * dt)
    smooth = np.abs(a[2:] - a[:-2]) < 1e-3 * p.max_acceleration
    assert np.max(np.abs(dv - a[1:-1])[smooth]) < 1e-4 * p.max_acceleration


def test_s_curve_and_cycloid_acceleration_is_continuous_trapezoid_jumps():
    for p, continuous in ((SCurve(D, V, A, jerk=J), True), (Cycloidal(D, V, A), True), (Trapezoidal(D, V, A), False)):
        t, s, v, a = sample(p, 400001)
        jump = np.max(np.abs(np.diff(a)))
        if continuous:
            # |Δa| per sample at most j·dt (S-curve) or 2πD/T²·2π/T·dt (cycloid), far below a
            assert jump < 1e-2 * A
        else:
            assert jump == pytest.approx(A, rel=1e-12)


def test_s_curve_jerk_is_the_limit():
    p = SCurve(D, V, A, jerk=J)
    t, s, v, a = sample(p, 400001)
    jerk = np.diff(a) / np.diff(t)
    assert np.max(np.abs(jerk)) == pytest.approx(J, rel=1e-6)


def test_negative_distance_mirrors():
    p, m = Trapezoidal(0.3, V, A, start=1.0), Trapezoidal(-0.3, V, A, start=1.0)
    t = np.linspace(0, 0.3, 101)
    assert np.allclose(m(t)[0] - 1.0, -(p(t)[0] - 1.0), atol=1e-15)
    assert np.allclose(m(t)[2], -p(t)[2])


def test_make_profile_errors():
    with pytest.raises(ValueError, match="jerk"):
        make_profile("s_curve", D, V, A)
    with pytest.raises(ValueError, match="unknown profile"):
        make_profile("sine", D, V, A)
    with pytest.raises(ValueError, match="max_velocity"):
        make_profile("trapezoidal", D, 0.0, A)
