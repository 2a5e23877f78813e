"""Measures of a simulated move: settling time to a band and the spectrum of the residual
vibration. Pure functions of sampled signals (SI units)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Settling", "blackman_harris", "settling", "spectrum_peaks"]


@dataclass(frozen=True)
class Settling:
    """Settling of a signal into ±band after ``t_end`` (the end of the command).

    ``settled`` is False when the signal is outside the band at the last sample or leaves it
    within the last quarter of the observation window (it may not have settled for good); then
    ``time`` is None: "did not settle" is reported as such, never as a number. ``time`` is the
    last exit from the band after t_end, measured from t_end [s] (0 if it never leaves), found
    on the sample grid and refined by linear interpolation between the two samples around the
    exit. ``last_exit`` is the absolute time of that exit [s] (None if it never leaves)."""

    settled: bool
    time: float | None
    last_exit: float | None
    band: float
    t_end: float
    window_end: float
    final_value: float

    def to_dict(self) -> dict:
        return {"settled": self.settled, "settling_time_s": self.time, "last_exit_s": self.last_exit,
                "band_m": self.band, "command_end_s": self.t_end, "window_end_s": self.window_end,
                "final_error_m": self.final_value}


def settling(t, e, band: float, t_end: float, tail: float = 0.25) -> Settling:
    """Settling of e(t) into ±band after t_end on the sampled grid ``t`` (see :class:`Settling`).
    ``tail``: the fraction of the window after t_end within which a last exit means
    "not settled"."""
    t, e = np.asarray(t, float), np.asarray(e, float)
    if not band > 0:
        raise ValueError("band must be > 0")
    after = t >= t_end
    if not after.any():
        raise ValueError("no samples after the end of the command")
    window_end = float(t[-1])
    outside = np.abs(e) > band
    idx = np.nonzero(outside & after)[0]
    final = float(e[-1])
    if idx.size == 0:
        return Settling(True, 0.0, None, band, t_end, window_end, final)
    k = int(idx[-1])
    if k == t.size - 1:
        return Settling(False, None, None, band, t_end, window_end, final)
    # exit between samples k (outside) and k+1 (inside): interpolate |e| = band
    a0, a1 = abs(e[k]), abs(e[k + 1])
    frac = (a0 - band) / (a0 - a1) if a0 != a1 else 0.0
    exit_t = float(t[k] + frac * (t[k + 1] - t[k]))
    if exit_t > window_end - tail * (window_end - t_end):
        return Settling(False, None, exit_t, band, t_end, window_end, final)
    return Settling(True, max(exit_t - t_end, 0.0), exit_t, band, t_end, window_end, final)


def blackman_harris(n: int) -> np.ndarray:
    """The periodic 4-term Blackman–Harris window (Harris 1978, −92 dB side lobes)."""
    a0, a1, a2, a3 = 0.35875, 0.48829, 0.14128, 0.01168
    x = 2 * np.pi * np.arange(n) / n
    return a0 - a1 * np.cos(x) + a2 * np.cos(2 * x) - a3 * np.cos(3 * x)


def spectrum_peaks(signal, dt: float, n_peaks: int = 3, f_min: float = 0.0, pad: int = 16,
                   rel_height: float = 1e-4, f_max: float = math.inf) -> list[tuple[float, float]]:
    """Frequencies [Hz] and amplitudes of the largest peaks of a signal's spectrum, sorted by
    amplitude. The mean is removed, a 4-term Blackman–Harris window applied (side lobes below
    −92 dB, so a weak mode is not hidden by a strong one's side lobes), the transform
    zero-padded ``pad``-fold; local maxima in [f_min, f_max] above ``rel_height`` of the largest
    there and outside the main lobe (±4 bins of the unpadded transform) of a larger one are kept, each refined by a
    parabola through the log magnitudes of the three samples around it (the top of the window's
    main lobe is close to a Gaussian, for which this is exact)."""
    x = np.asarray(signal, float)
    x = x - x.mean()
    n = x.size
    if n < 8:
        raise ValueError("need at least 8 samples")
    nfft = 1 << int(math.ceil(math.log2(n * pad)))
    X = np.abs(np.fft.rfft(x * blackman_harris(n), nfft))
    f = np.fft.rfftfreq(nfft, dt)
    band = (f >= f_min) & (f <= f_max)
    top = X[band].max() if band.any() else 0.0
    if top == 0:
        return []
    cand = [i for i in np.nonzero(band)[0] if 0 < i < X.size - 1
            and X[i] >= X[i - 1] and X[i] > X[i + 1] and X[i] > rel_height * top]
    cand.sort(key=lambda i: -X[i])
    lobe = 4.0 / (n * dt)
    kept: list[int] = []
    for i in cand:
        if all(abs(f[i] - f[j]) > lobe for j in kept):
            kept.append(i)
        if len(kept) == n_peaks:
            break
    out = []
    for i in kept:
        la, lb, lc = np.log(X[i - 1:i + 2] + 1e-300)
        den = la - 2 * lb + lc
        shift = 0.5 * (la - lc) / den if den != 0 else 0.0
        out.append((float(f[i] + shift * (f[1] - f[0])), float(X[i])))
    return out
