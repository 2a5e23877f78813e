"""Tables of a gantry at given stiffness ratios: the natural frequencies against β and the head
position (:func:`mode_table`, what ``flexmotion gantry modes`` prints) and the head-error map
over the travel at one β (:func:`error_map`, ``flexmotion gantry error``). Pure computation;
the text is written by :mod:`flexmotion.io.gantry_output`."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..blas import single_threaded_blas
from ..errors import InputError
from . import closed_form as cf
from . import fe
from .design import ClosedFormMethod, Requirements
from .system import Gantry, checked_beta

__all__ = ["MAX_POSITIONS", "ErrorMap", "ModeTable", "error_map", "mode_table"]

# head positions of a modes or error table: each is an FE solve per beta (about a millisecond)
MAX_POSITIONS = 10_000


def _check_positions(positions, lo: int) -> int:
    if isinstance(positions, bool) or not isinstance(positions, (int, np.integer)):
        raise InputError(f"positions: must be a whole number in [{lo}, {MAX_POSITIONS}] (got {positions!r})")
    if not lo <= positions <= MAX_POSITIONS:
        raise InputError(f"positions: must be in [{lo}, {MAX_POSITIONS}] (got {positions})")
    return int(positions)


def _save(folder, run, call, stem, summary, frame, figure, source) -> list:
    """NAME.json, NAME.csv, NAME.png and run.json of a table, all or none."""
    from pathlib import Path

    from ..io.gantry_output import library_run
    from ..io.provenance import RUN_FILE
    from ..io.writers import OutputFolder, dumps, write_csv
    run = library_run(call, source) if run is None else run
    folder = Path(folder)
    files = (f"{stem}.json", f"{stem}.csv", f"{stem}.png", RUN_FILE)
    with OutputFolder(folder, managed=files, run=run) as tmp:
        (tmp / files[0]).write_text(dumps(summary) + "\n")
        write_csv(tmp / files[1], list(frame.columns), frame.to_numpy(dtype=float))
        fig = figure()
        fig.savefig(tmp / files[2], dpi=110)
    return [folder / f for f in files]


@dataclass
class ModeTable:
    """Natural frequencies [Hz] against β and the head position ξ (Sec. 3): per β, the bare
    beam's exact frequencies (the frequency equation, no head), Eq. (1) (Harris's ratio times
    the clamped fundamental with the head at its worst position) and the FE model with the
    head at each ξ of ``xi``.

    Attributes
    ----------
    betas : list of float
    xi : ndarray
        Head positions ξ = f/l [-].
    clamped_fundamental_with_head_hz : float
        f₀ of Eq. (1) [Hz].
    bare_exact_hz : list of list of float
        [β][mode].
    harris_fundamental_hz : list of float
        [β].
    fe_with_head_hz : list of list of list of float
        [β][ξ][mode].
    """

    betas: list[float]
    xi: np.ndarray
    clamped_fundamental_with_head_hz: float
    bare_exact_hz: list[list[float]]
    harris_fundamental_hz: list[float]
    fe_with_head_hz: list[list[list[float]]]
    source: str | None = None

    def rows(self) -> list[dict]:
        """One mapping per β, as ``gantry modes --json`` prints them."""
        return [{"beta": b, "bare_exact_hz": bare, "harris_fundamental_hz": h, "fe_with_head_hz": f}
                for b, bare, h, f in zip(self.betas, self.bare_exact_hz, self.harris_fundamental_hz,
                                         self.fe_with_head_hz)]

    def summary(self) -> dict:
        """What ``gantry modes --json`` prints: ``xi``, ``clamped_fundamental_with_head_hz``,
        ``rows`` (inf is left as a float; :func:`flexmotion.io.writers.dumps` writes it null)."""
        return {"xi": self.xi.tolist(), "clamped_fundamental_with_head_hz": self.clamped_fundamental_with_head_hz,
                "rows": self.rows()}

    def to_frame(self):
        """A long :class:`pandas.DataFrame`, one row per (β, ξ, mode): ``beta``, ``xi``,
        ``mode``, ``fe_with_head_hz``, ``bare_exact_hz``, ``harris_fundamental_hz`` (Eq. (1),
        the fundamental only: NaN for the higher modes)."""
        import pandas as pd
        rows = []
        for i, b in enumerate(self.betas):
            for j, x in enumerate(self.xi):
                for k, f in enumerate(self.fe_with_head_hz[i][j]):
                    rows.append({"beta": b, "xi": float(x), "mode": k + 1, "fe_with_head_hz": f,
                                 "bare_exact_hz": self.bare_exact_hz[i][k],
                                 "harris_fundamental_hz": self.harris_fundamental_hz[i] if k == 0 else math.nan})
        return pd.DataFrame(rows, columns=["beta", "xi", "mode", "fe_with_head_hz", "bare_exact_hz",
                                           "harris_fundamental_hz"])

    def plot(self):
        """The frequencies against ξ, one colour per β (a matplotlib Figure)."""
        from ..plots.gantry import mode_table_figure
        return mode_table_figure(self)

    def save(self, folder, run=None) -> list:
        """modes.json (:meth:`summary`), modes.csv (:meth:`to_frame`), modes.png and run.json
        into ``folder``, all or none (the command line prints this table and writes nothing).
        Returns the paths written."""
        return _save(folder, run, "ModeTable.save", "modes", self.summary(), self.to_frame(), self.plot,
                     self.source)


@single_threaded_blas
def mode_table(gantry: Gantry, betas, positions: int = 5, n_modes: int = 3,
               fe_elements: int = fe.MODAL_ELEMENTS) -> ModeTable:
    """Natural frequencies against β and head position: Eq. (1), the exact frequency equation
    and FE (Sec. 3 of Park et al. 2003).

    Parameters
    ----------
    gantry : Gantry
    betas : sequence of float
        Stiffness ratios β = k l/(6 EI) [-], each >= 0 (inf: clamped).
    positions : int
        Head positions over the travel, in [1, :data:`MAX_POSITIONS`]; one is mid-travel.
    n_modes : int
        Modes per β and position.
    fe_elements : int
        Elements of the FE beam.

    Returns
    -------
    ModeTable
    """
    beta_list = [checked_beta(b) for b in betas]
    positions = _check_positions(positions, 1)
    g = gantry
    xi = g.travel_grid(positions) if positions > 1 else np.array([sum(g.travel) / 2])
    f0 = ClosedFormMethod(g).clamped_fundamental_hz
    bare, harris, fe_hz = [], [], []
    for b in beta_list:
        bare.append([float(cf.natural_frequency(b, g.EI, g.beam.mass_per_length, g.length, k))
                     for k in range(1, n_modes + 1)])
        harris.append(float(f0 * cf.harris_frequency_ratio(b)))
        fe_hz.append([fe.frequencies(g.beam, b, g.head_mass, float(x), n_modes, fe_elements).tolist() for x in xi])
    return ModeTable(beta_list, xi, f0, bare, harris, fe_hz)


@dataclass
class ErrorMap:
    """The head-error map over the travel at one β (Eqs. (2)-(5), Fig. 6): per head position
    ξ the influence functions δ₁, δ₂ (Eqs. (3)-(4)), the inertial deflection δ_m [m] (Eq. (2),
    corrected), the worst head error |e_F| [m] with one end delayed by the synchronous error
    (Eq. (5)) by the closed form and by FE, and the rotation at the synchronous error [rad];
    ``max_head_error_m`` is the maximum over the whole travel (not only these rows)."""

    beta: float
    xi: np.ndarray
    delta_1: np.ndarray
    delta_2: np.ndarray
    inertial_deflection_m: np.ndarray
    worst_head_error_m: np.ndarray
    worst_head_error_fe_m: list[float]
    rotation_at_sync_error_rad: np.ndarray
    sync_error_m: float
    acceleration_m_s2: float
    max_head_error_m: float
    head_error_limit_m: float
    source: str | None = None

    COLUMNS = ("xi", "delta_1", "delta_2", "inertial_deflection_m", "worst_head_error_m", "worst_head_error_fe_m",
               "rotation_at_sync_error_rad")

    @property
    def meets_limit(self) -> bool:
        """The worst head error over the travel is within the limit."""
        return self.max_head_error_m <= self.head_error_limit_m

    def summary(self) -> dict:
        """What ``gantry error --json`` prints (the arrays as lists)."""
        out = {"beta": self.beta}
        for k in self.COLUMNS:
            out[k] = np.asarray(getattr(self, k), float).tolist()
        out.update(sync_error_m=self.sync_error_m, acceleration_m_s2=self.acceleration_m_s2,
                   max_head_error_m=self.max_head_error_m, head_error_limit_m=self.head_error_limit_m)
        return out

    def to_frame(self):
        """A :class:`pandas.DataFrame`, one row per head position, the columns of
        :attr:`COLUMNS` (``xi``, ``delta_1``, ``delta_2``, ``inertial_deflection_m``, ...)."""
        import pandas as pd
        return pd.DataFrame({k: np.asarray(getattr(self, k), float) for k in self.COLUMNS})

    def plot(self):
        """The worst head error over the travel with the limit (a matplotlib Figure)."""
        from ..plots.gantry import error_map_figure
        return error_map_figure(self)

    def save(self, folder, run=None) -> list:
        """error_map.json (:meth:`summary`), error_map.csv (:meth:`to_frame`), error_map.png and
        run.json into ``folder``, all or none (the command line prints this table and writes
        nothing). Returns the paths written."""
        return _save(folder, run, "ErrorMap.save", "error_map", self.summary(), self.to_frame(), self.plot,
                     self.source)


@single_threaded_blas
def error_map(gantry: Gantry, requirements: Requirements, beta: float, positions: int = 11,
              fe_elements: int = fe.STATIC_ELEMENTS) -> ErrorMap:
    """The head-error map over the travel at one β: Eqs. (2)-(5) and Fig. 6 of Park et al.
    (2003), with the FE model beside the closed form.

    Parameters
    ----------
    gantry : Gantry
    requirements : Requirements
        The synchronous error [m], the acceleration [m/s^2] and the head-error limit [m].
    beta : float
        Stiffness ratio β = k l/(6 EI) [-], >= 0 (inf: clamped).
    positions : int
        Head positions over the travel, in [2, :data:`MAX_POSITIONS`].
    fe_elements : int
        Elements of the FE beam's static solutions.

    Returns
    -------
    ErrorMap
    """
    b = checked_beta(beta)
    positions = _check_positions(positions, 2)
    g, req = gantry, requirements
    xi = g.travel_grid(positions)
    w_a, P_a = g.inertia_loads(req.acceleration)
    d1, d2 = cf.influence_functions(xi, b)
    dm = cf.inertial_deflection(xi, b, w_a, P_a, g.length, g.EI)
    worst = cf.worst_head_error(xi, b, req.sync_error_normal, w_a, P_a, g.length, g.EI)
    rot = cf.rotational_error(xi, b, 0.0, req.sync_error_normal, g.length)
    e = req.sync_error_normal
    worst_fe = [fe.worst_head_error(g.beam, b, float(x), e, w_a, P_a, fe_elements) for x in xi]
    # the maximum over the whole travel, not just these table rows
    max_err = max(float(np.max(worst)), ClosedFormMethod(g).head_error(b, req))
    return ErrorMap(b, xi, d1, d2, dm, worst, worst_fe, rot, e, req.acceleration, max_err, req.head_error_limit)
