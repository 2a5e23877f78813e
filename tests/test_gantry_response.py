"""Settling time and spectral peaks on signals whose answers are known in closed form."""

import math

import numpy as np
import pytest

from flexmotion.gantry.response import settling, spectrum_peaks

DT = 1e-5
T_END = 0.1


def grid(t_stop=0.3):
    return np.arange(0.0, t_stop + DT / 2, DT)


def test_exponential_decay_settles_at_the_log_time():
    """e = A exp(−(t − t_end)/τ): the last exit from ±b is at τ ln(A/b) after t_end; linear
    interpolation between samples errs by at most dt²|e''|/(8|e'|) = dt²/(8τ) = 2.5e-9 s here."""
    t = grid()
    A, tau, b = 20e-6, 5e-3, 5e-6
    e = np.where(t < T_END, A, A * np.exp(-(t - T_END) / tau))
    st = settling(t, e, b, T_END)
    assert st.settled
    assert st.time == pytest.approx(tau * math.log(A / b), abs=DT**2 / (8 * tau) * 1.01)


def test_ringing_settles_at_the_last_crossing_of_the_envelope_peak():
    """e = A exp(−στ) cos(ωτ): the last exit is the last root of |e| = b, bracketed here on a
    100× finer grid and solved by Brent's method (a second method); the linear interpolation
    of the sampled signal errs by at most dt²|e''|/(8|e'|) at the root."""
    from scipy.optimize import brentq
    A, sigma, w, b = 30e-6, 200.0, 2 * math.pi * 250.0, 5e-6
    t = grid()
    tau = np.clip(t - T_END, 0, None)
    e = A * np.exp(-sigma * tau) * np.cos(w * tau)
    st = settling(t, e, b, T_END)
    f = lambda x: abs(A * math.exp(-sigma * x) * math.cos(w * x)) - b
    fine = np.arange(0.0, 0.05, DT / 100)
    ef = np.array([f(x) for x in fine])
    k = np.nonzero(np.sign(ef[1:]) != np.sign(ef[:-1]))[0][-1]
    root = brentq(f, fine[k], fine[k + 1], xtol=1e-15)
    d1 = A * math.exp(-sigma * root) * math.hypot(sigma, w)       # bounds |e'| and |e''|/ω
    bound = DT**2 * (d1 * (sigma + w)) / (8 * abs((f(root + 1e-9) - f(root - 1e-9)) / 2e-9))
    assert st.settled and st.time == pytest.approx(root, abs=bound)
    assert bound < 0.05 * DT


def test_never_leaving_the_band_is_zero_and_ending_outside_is_not_settled():
    t = grid()
    assert settling(t, np.full(t.size, 1e-6), 5e-6, T_END).time == 0.0
    st = settling(t, np.where(t > 0.25, 9e-6, 0.0), 5e-6, T_END)
    assert not st.settled and st.time is None
    # leaving the band within the last quarter of the window: not settled for good
    late = np.where(np.abs(t - 0.28) < 1e-3, 9e-6, 0.0)
    st = settling(t, late, 5e-6, T_END)
    assert not st.settled and st.time is None and st.last_exit == pytest.approx(0.281, abs=2 * DT)


def test_spectrum_peaks_of_two_damped_tones():
    dt = 1e-4
    t = np.arange(0.0, 1.0, dt)
    f1, f2 = 123.4, 567.8
    x = np.exp(-2.0 * t) * np.sin(2 * math.pi * f1 * t) + 0.01 * np.exp(-5.0 * t) * np.sin(2 * math.pi * f2 * t)
    peaks = spectrum_peaks(x, dt, 2)
    assert [p[0] for p in peaks] == pytest.approx([f1, f2], rel=1e-4)
    assert peaks[0][1] > 10 * peaks[1][1]
    assert spectrum_peaks(np.zeros(100), dt) == []


def test_blackman_harris_window_is_scipys():
    from scipy.signal.windows import blackmanharris

    from flexmotion.gantry.response import blackman_harris
    for n in (8, 101, 1000):
        assert np.allclose(blackman_harris(n), blackmanharris(n, sym=False), atol=1e-15)
