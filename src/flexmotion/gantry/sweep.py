"""The simulated move over a range of β: peak head error, settling time, peak joint moment and
peak driving-force difference against the stiffness ratio (issue 5, Sec. 2), and the settling
criterion the design procedure uses for its settling-time bound.

Both reuse the β-independent work (the mesh and its matrices, the time grid, the command
samples and the gravity loads: :class:`~flexmotion.gantry.plant.Preparation`); per β only
the joint springs, the damping, the exact discretisation and the closed loop are rebuilt.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from ..blas import single_threaded_blas
from .plant import Preparation
from .setup import DynamicsError, DynamicSetup, FrictionStepError
from .simulation_result import SimulationResult
from .stepping import simulate

__all__ = ["SWEEP_COLUMNS", "SettlingCriterion", "Sweep", "SweepResult", "beta_sweep", "parse_beta_range", "row_of",
           "unstable_row"]

SWEEP_COLUMNS = (
    ("beta", "beta", ""),
    ("stable", "1 if the closed loop is stable at this beta, 0 if not (then the rest is empty)", ""),
    ("joint_stiffness_Nm_rad", "joint stiffness k = 6 EI beta / l", "N*m/rad"),
    ("peak_head_error_m", "peak |e_F| over the run", "m"),
    ("peak_head_error_after_move_m", "peak |e_F| after the command", "m"),
    ("settling_time_s", "settling time into the band (empty: did not settle)", "s"),
    ("peak_joint_moment_Nm", "peak |joint moment| of both joints", "N*m"),
    ("peak_driving_force_difference_N", "peak |F_By1 - F_By2| (carriage model)", "N"),
    ("peak_actuator_force_difference_N", "peak |drive force 1 - drive force 2| (simulated)", "N"),
    ("peak_sync_error_m", "peak |y_c2 - y_c1|", "m"),
    ("peak_head_rotation_rad", "peak |head rotation|", "rad"),
    ("fe_fundamental_hz", "FE fundamental, joints pinned at the carriages, head at its end position", "Hz"),
    ("loop_mode_hz", "lowest oscillatory closed-loop mode", "Hz"),
    ("loop_mode_damping", "its damping ratio", ""),
)


def row_of(result: SimulationResult) -> dict:
    """One sweep row from a simulation (keys of :data:`SWEEP_COLUMNS`)."""
    s = result.summary()
    mode = result.modes[0] if result.modes else {"frequency_hz": math.nan, "damping_ratio": math.nan}
    return {
        "beta": result.beta,
        "stable": 1,
        "joint_stiffness_Nm_rad": s["joint_stiffness_Nm_rad"],
        "peak_head_error_m": s["peak_head_error_m"],
        "peak_head_error_after_move_m": s["peak_head_error_after_move_m"],
        "settling_time_s": s["settling_time_s"],
        "peak_joint_moment_Nm": s["peak_joint_moment_Nm"],
        "peak_driving_force_difference_N": s.get("peak_driving_force_difference_N", math.nan),
        "peak_actuator_force_difference_N": s["peak_actuator_force_difference_N"],
        "peak_sync_error_m": s["peak_sync_error_m"],
        "peak_head_rotation_rad": s["peak_head_rotation_rad"],
        "fe_fundamental_hz": s["fe_frequencies_hz"][0],
        "loop_mode_hz": mode["frequency_hz"],
        "loop_mode_damping": mode["damping_ratio"],
    }


@dataclass
class SweepResult:
    """Rows of :data:`SWEEP_COLUMNS`, one per β, and the settings they were made with.

    ``title``, ``inputs`` (the validated input file as a plain mapping), ``settling_time_limit``
    [s] (drawn on the figure) and ``source`` (the input file) say what :meth:`save` writes:
    what ``flexmotion gantry sweep`` writes."""

    setup: DynamicSetup
    rows: list[dict]
    wall_time_s: float
    notes: list[str] = field(default_factory=list)
    title: str = "gantry"
    inputs: dict = field(default_factory=dict)
    settling_time_limit: float | None = None
    source: str | None = None

    def to_frame(self):
        """The rows as a :class:`pandas.DataFrame` with the columns of sweep.csv
        (:data:`SWEEP_COLUMNS`: ``beta``, ``settling_time_s``, ``peak_head_error_m``, ...); a
        move that did not settle, or an unstable β, is NaN."""
        import pandas as pd
        names, data = self.columns()
        return pd.DataFrame(data.reshape(len(self.rows), len(names)), columns=names)

    def plot(self):
        """The sweep figure (settling time, peak head error, joint moment and force
        difference against β) as a matplotlib Figure."""
        from ..plots.gantry_dynamics import sweep_figure
        return sweep_figure(self, self.title, self.settling_time_limit)

    def save(self, folder, run=None) -> list:
        """Write what ``flexmotion gantry sweep`` writes into ``folder``: sweep.csv,
        sweep.json, sweep.png and run.json, all or none. ``run``: the run's record (default:
        one for this Python call). Returns the paths written."""
        from ..io.gantry_dynamics_output import write_sweep_outputs
        from ..io.gantry_output import library_run
        run = library_run("SweepResult.save", self.source) if run is None else run
        return write_sweep_outputs(self, folder, run)

    @property
    def betas(self) -> np.ndarray:
        return np.array([r["beta"] for r in self.rows])

    def column(self, key: str) -> np.ndarray:
        """A column as floats (a move that did not settle is nan)."""
        return np.array([np.nan if r[key] is None else r[key] for r in self.rows], float)

    def columns(self) -> tuple[list[str], np.ndarray]:
        names = [c[0] for c in SWEEP_COLUMNS]
        return names, np.column_stack([self.column(k) for k in names])

    def summary(self) -> dict:
        st = self.column("settling_time_s")
        settled = np.isfinite(st)
        out = {"n_beta": len(self.rows), "beta": self.betas.tolist(), "wall_time_s": self.wall_time_s,
               "settling_band_m": self.setup.settling_band, "rows": self.rows,
               "columns": {k: {"meaning": m, "unit": u} for k, m, u in SWEEP_COLUMNS},
               "not_settled_at_beta": self.betas[~settled].tolist(),
               "unstable_at_beta": self.betas[self.column("stable") == 0].tolist(), "notes": self.notes}
        if settled.any():
            k = int(np.nanargmin(st))
            out["fastest_settling"] = {"beta": float(self.betas[k]), "settling_time_s": float(st[k])}
        return out


Sweep = SweepResult   # the name the guide uses


def unstable_row(beta: float) -> dict:
    """The row of a β at which the closed loop is unstable (or a carriage self-locks)."""
    row = {k: math.nan for k, _, _ in SWEEP_COLUMNS}
    row.update(beta=beta, stable=0, settling_time_s=None)
    return row


@single_threaded_blas
def beta_sweep(setup: DynamicSetup, betas, progress=None) -> SweepResult:
    """The simulated move over a range of β (issue 5): settling time, peak head error, joint
    moment (Eqs. (11)-(12), (16)) and driving-force difference (Eq. (24)) against β.

    Parameters
    ----------
    setup : DynamicSetup
        The gantry, drives, servos, move and mismatch.
    betas : sequence of float
        Stiffness ratios β = k l/(6 EI) [-], each >= 0 (inf: clamped joints).
    progress : callable, optional
        ``progress(i, beta)`` after each β.

    Returns
    -------
    SweepResult
        One row per β. A β at which the loop is unstable (or a carriage self-locks) gets a row
        marked ``stable = 0`` and a note; the sweep goes on. A Coulomb friction too steep for
        the sample time raises :class:`~flexmotion.gantry.setup.FrictionStepError`.
    """
    t0 = time.perf_counter()
    prep = Preparation(setup)
    rows, notes = [], []
    for i, b in enumerate(betas):
        try:
            rows.append(row_of(simulate(setup, float(b), prep)))
        except FrictionStepError:
            raise
        except DynamicsError as exc:
            rows.append(unstable_row(float(b)))
            notes.append(str(exc))
        if progress:
            progress(i, float(b))
    return SweepResult(setup, rows, time.perf_counter() - t0, notes)


class SettlingCriterion:
    """β → settling time [s] of the simulated move (inf when it does not settle, and when the
    closed loop is unstable or a carriage self-locks at that β: such a β cannot meet a settling
    requirement; ``notes`` says which), for the settling-time bound of the design procedure.
    Results are cached by β."""

    def __init__(self, setup: DynamicSetup):
        self.setup = setup
        self.prep = Preparation(setup)
        self.cache: dict[float, float] = {}
        self.calls = 0
        self.notes: list[str] = []

    def result(self, beta: float) -> SimulationResult:
        return simulate(self.setup, float(beta), self.prep)

    def __call__(self, beta: float) -> float:
        beta = float(beta)
        if beta not in self.cache:
            self.calls += 1
            try:
                st = self.result(beta).settling
            except FrictionStepError:
                raise
            except DynamicsError as exc:
                self.notes.append(str(exc))
                self.cache[beta] = math.inf
            else:
                self.cache[beta] = st.time if st.settled else math.inf
        return self.cache[beta]


def parse_beta_range(text: str) -> np.ndarray:
    """'LO:HI:N' → N values of β from LO to HI: geometric when LO > 0 (β is a ratio; the paper's
    figures use log β), linear when LO = 0. Raises ValueError with the problem."""
    parts = text.split(":")
    if len(parts) != 3:
        raise ValueError(f"expected LO:HI:N, got {text!r}")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"LO and HI must be numbers, got {text!r}") from None
    try:
        n = int(parts[2])
    except ValueError:
        raise ValueError(f"N must be an integer, got {text!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError(f"LO and HI must be finite, got {text!r}")
    if lo < 0:
        raise ValueError(f"LO must be >= 0, got {text!r}")
    if not hi > lo:
        raise ValueError(f"HI must be greater than LO, got {text!r}")
    if n < 2:
        raise ValueError(f"N must be at least 2, got {text!r}")
    if n > 1000:
        raise ValueError(f"N must be at most 1000, got {text!r}")
    return np.geomspace(lo, hi, n) if lo > 0 else np.linspace(lo, hi, n)

