"""Grids refused before they are allocated when they would not fit in memory: the time grid
of a simulation or a solve, a gantry's grid of head positions, the direct method's collocation
intervals. The refusal is an :class:`~flexmotion.io.errors.InputError` (exit status 2) whose
message starts with the key that sets the grid's step and states the numbers.
"""

from __future__ import annotations

import math

from .errors import InputError

# float64 numbers the arrays of one grid may hold (1.6 GB): a time grid's histories, the
# closed-loop states of a gantry simulation, the KKT system of the direct method.
MAX_VALUES = 2 * 10**8


def check_grid(key: str, n: float, what: str, values_per_sample: int = 1, unit: str = "samples",
               cap: int | None = None) -> int:
    """``n`` (a float: it may be huge, inf or nan) rounded up, if a grid of that many samples
    of ``values_per_sample`` numbers each fits in :data:`MAX_VALUES` (and n <= ``cap``, a
    method's own limit, when given); otherwise an InputError "key: <what> is <n> <unit> (at
    most <cap>)", ``what`` saying where n comes from (e.g. "1e-300 s over a 2.5 s horizon")."""
    fits = max(1, MAX_VALUES // max(1, int(values_per_sample)))
    limit = fits if cap is None else min(cap, fits)
    if not n <= limit:                             # also refuses nan
        per = f"; {values_per_sample} numbers each" if values_per_sample > 1 and limit == fits else ""
        raise InputError(f"{key}: {what} is {n:.3g} {unit} (at most {limit:.3g}{per})")
    return max(0, int(math.ceil(n)))


__all__ = ["MAX_VALUES", "check_grid"]
