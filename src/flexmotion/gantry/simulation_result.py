"""The result of one simulated move: time histories and what is measured on them."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import closed_form as cf
from .response import Settling
from .setup import DynamicSetup

__all__ = ["SimulationResult"]

@dataclass
class SimulationResult:
    """Time histories of one move at one β (SI units) and what is measured on them.

    ``histories`` maps column names (see :meth:`columns`; units in the names: ``head_error_m``,
    ``joint_moment1_Nm``, ...) to arrays over ``t`` [s]. ``title``, ``inputs`` (the validated
    input file as a plain mapping, for summary.json), ``output_step`` (the CSV's time step [s],
    None: every sample) and ``source`` (the input file) say what to write; :meth:`save` writes what ``flexmotion gantry
    simulate`` writes."""

    beta: float
    setup: DynamicSetup
    t: np.ndarray
    histories: dict[str, np.ndarray]
    settling: Settling
    modes: list[dict]
    fe_frequencies_hz: list[float]
    residual_peaks: list[tuple[float, float]]
    wall_time_s: float
    n_states: int
    n_grid: int
    self_locking: bool = False
    notes: list[str] = field(default_factory=list)
    title: str = "gantry"
    inputs: dict = field(default_factory=dict)
    output_step: float | None = None
    source: str | None = None      # the input file, for run.json

    @property
    def csv_step(self) -> int:
        """Samples per CSV row: ``output_step`` times the sample rate, at least 1."""
        if self.output_step is None:
            return 1
        return max(1, int(round(self.output_step * self.setup.servo.sample_rate_hz)))

    def to_frame(self, step: int = 1):
        """The time histories as a :class:`pandas.DataFrame`, one row per sample (every
        ``step``-th), the columns of timeseries.csv (``t_s``, ``head_error_m``, ...)."""
        import pandas as pd
        names, data = self.columns(step)
        return pd.DataFrame(data, columns=names)

    def plot(self) -> dict:
        """The figures of ``gantry simulate`` (time histories, settling), drawn: name -> Figure
        (:data:`flexmotion.plots.gantry_dynamics.SIMULATION_FIGURES`)."""
        from ..plots.gantry_dynamics import simulation_figures
        return simulation_figures(self, self.title)

    def save(self, folder, run=None, progress=None) -> list:
        """Write what ``flexmotion gantry simulate`` writes into ``folder``: timeseries.csv,
        summary.json, the figures and run.json, all or none (the folder keeps its previous
        results if anything fails). ``run``: the run's record (a
        :class:`~flexmotion.io.provenance.RunRecord`; default: one for this Python call).
        Returns the paths written."""
        from ..io.gantry_dynamics_output import write_simulation_outputs
        from ..io.gantry_output import library_run
        run = library_run("SimulationResult.save", self.source) if run is None else run
        return write_simulation_outputs(self, folder, progress, run)

    @property
    def head_error(self) -> np.ndarray:
        return self.histories["head_error_m"]

    def columns(self, step: int = 1) -> tuple[list[str], np.ndarray]:
        """(header, data) for a CSV, every ``step``-th sample."""
        names = ["t_s"] + list(self.histories)
        data = np.column_stack([self.t] + [self.histories[k] for k in self.histories])
        return names, data[::max(int(step), 1)]

    def peak(self, name: str, after: float | None = None) -> float:
        y = self.histories[name]
        if after is not None:
            y = y[self.t >= after]
        finite = y[np.isfinite(y)]
        return float(np.max(np.abs(finite))) if finite.size else math.inf

    def summary(self) -> dict:
        h = self.histories
        t_end = self.setup.t_command_end
        during = self.t <= t_end
        out = {
            "beta": self.beta,                       # null in JSON when clamped (inf)
            "clamped": bool(math.isinf(self.beta)),
            "joint_stiffness_Nm_rad": float(cf.joint_stiffness(self.beta, self.setup.gantry.EI,
                                                               self.setup.gantry.length)),
            "peak_head_error_m": self.peak("head_error_m"),
            "peak_head_error_during_move_m": float(np.max(np.abs(h["head_error_m"][during]))),
            "peak_head_error_after_move_m": self.peak("head_error_m", after=t_end),
            "settling_time_s": self.settling.time,
            "settled": self.settling.settled,
            "settling": self.settling.to_dict(),
            "peak_head_rotation_rad": self.peak("head_rotation_rad"),
            "peak_joint_moment_Nm": max(self.peak("joint_moment1_Nm"), self.peak("joint_moment2_Nm")),
            "peak_sync_error_m": self.peak("sync_error_m"),
            "peak_tracking_error_m": [self.peak("e1_m"), self.peak("e2_m")],
            "peak_actuator_force_N": [self.peak("actuator_force1_N"), self.peak("actuator_force2_N")],
            "peak_actuator_force_difference_N": self.peak("drive_force_difference_N"),
            "command_end_s": t_end,
            "closed_loop_modes": self.modes[:6],
            "fe_frequencies_hz": self.fe_frequencies_hz,
            "residual_vibration_hz": [p[0] for p in self.residual_peaks],
            "n_states": self.n_states, "n_head_positions": self.n_grid,
            "sample_rate_hz": self.setup.servo.sample_rate_hz,
            "n_elements": self.setup.options.n_elements,
            "wall_time_s": self.wall_time_s,
            "notes": self.notes,
        }
        if "F_By1_N" in h:
            out["peak_driving_force_N"] = [self.peak("F_By1_N"), self.peak("F_By2_N")]
            out["peak_driving_force_difference_N"] = self.peak("F_By_difference_N")
            out["self_locking"] = self.self_locking
        return out
