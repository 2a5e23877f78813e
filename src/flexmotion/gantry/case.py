"""A gantry case: everything one input file describes, as domain objects, with the calls a
user makes on it (design, simulate, sweep, the modes and error tables). Made by
:func:`flexmotion.io.gantry_config.load_gantry` from a TOML file, or by hand."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from ..errors import InputError
from . import fe
from .design import Requirements
from .setup import DynamicSetup
from .system import Gantry, checked_beta
from .tolerances import Tolerance

__all__ = ["AnalysisOptions", "GantryCase"]

DYNAMICS_TABLES = ("drive", "servo", "move")
# the fields that label a case or choose its outputs, and do not change what is computed (the
# tolerances are a study's own input, fingerprinted by it)
RESULT_FREE_FIELDS = ("title", "source", "inputs", "reference", "output_step", "missing_tables", "tolerances")


@dataclass(frozen=True)
class AnalysisOptions:
    """Options of the design procedure and the tables.

    Attributes
    ----------
    design_beta : float or None
        β to evaluate in detail (None: the middle of the window).
    betas : tuple of float
        β of the modes table.
    n_modes : int
        Modes reported.
    fe_elements : int
        Elements of the FE beam.
    """

    design_beta: float | None = None
    betas: tuple[float, ...] = (0.0, 0.5, 1.0, 2.0, math.inf)
    n_modes: int = 3
    fe_elements: int = fe.MODAL_ELEMENTS


@dataclass(frozen=True)
class GantryCase:
    """One gantry with its requirements and, when the file has [drive], [servo] and [move], the
    simulation setup.

    Attributes
    ----------
    title : str
    gantry : Gantry
        The beam, head, travel and carriage (Park et al. 2003).
    requirements : Requirements
    analysis : AnalysisOptions
    dynamics : DynamicSetup or None
        What a simulation in time needs besides β; None without [drive], [servo], [move]
        (``missing_tables`` then names the missing ones).
    beta : float or None
        The stiffness ratio simulated by default ([dynamics] beta).
    output_step : float or None
        Time step of the saved time histories [s] (None: every sample).
    reference : dict or None
        Published values to compare with (the paper's bounds).
    source : Path or None
        The input file.
    inputs : dict or None
        The validated input as a plain mapping, written into the results' JSON as "input".
    missing_tables : tuple of str
        The simulation tables the file lacks.
    tolerances : tuple of Tolerance
        The file's [tolerances] (:mod:`flexmotion.gantry.tolerances`): what a Monte Carlo
        varies (:meth:`montecarlo_study`).

    ``source`` and ``inputs`` describe where the case came from and do not take part in ==.
    """

    title: str
    gantry: Gantry
    requirements: Requirements
    analysis: AnalysisOptions = AnalysisOptions()
    dynamics: DynamicSetup | None = None
    beta: float | None = None
    output_step: float | None = None
    reference: dict | None = None
    source: Path | None = field(default=None, compare=False)
    inputs: dict | None = field(default=None, compare=False, repr=False)
    missing_tables: tuple[str, ...] = ()
    tolerances: tuple[Tolerance, ...] = ()

    # --- helpers ---------------------------------------------------------------------------

    def _where(self, message: str) -> str:
        return message if self.source is None else f"{self.source}: {message}"

    def require_dynamics(self, purpose: str = "gantry simulate") -> DynamicSetup:
        """The simulation setup; InputError naming the first missing table when there is none."""
        if self.dynamics is None:
            table = (self.missing_tables or DYNAMICS_TABLES)[0]
            raise InputError(self._where(f"{table}: required table is missing (needed by {purpose})"))
        return self.dynamics

    def result_inputs(self) -> dict:
        """The case's numbers that change a computation's results, exactly (studies.fingerprint
        .canonical): every field but the labels and output options (RESULT_FREE_FIELDS)."""
        from ..studies.fingerprint import canonical
        return {f.name: canonical(getattr(self, f.name)) for f in fields(self) if f.name not in RESULT_FREE_FIELDS}

    def _labels(self) -> dict:
        return {"title": self.title, "inputs": dict(self.inputs or {}),
                "source": None if self.source is None else str(self.source)}

    # --- the calls -------------------------------------------------------------------------

    def design(self, progress=None):
        """The design procedure (Fig. 10) with every method, and the design evaluated at the
        chosen β; with a settling-time requirement the simulated move gives a fourth bound.

        Parameters
        ----------
        progress : callable, optional
            ``progress(message)`` at each step.

        Returns
        -------
        DesignStudy
        """
        from . import study
        from .stepping import check_friction_step
        settling = None
        if self.requirements.settling_time_limit is not None:
            from .sweep import SettlingCriterion
            settling = SettlingCriterion(self.require_dynamics("requirements.settling_time_limit"))
            check_friction_step(settling.setup, settling.prep)
        a = self.analysis
        result = study.run_design(self.gantry, self.requirements, a.design_beta, a.n_modes, a.fe_elements,
                                  progress, settling)
        return replace(result, reference=self.reference, **self._labels())

    def simulate(self, beta: float | None = None, progress=None):
        """The file's move simulated in time at stiffness ratio β.

        Parameters
        ----------
        beta : float, optional
            β = k l/(6 EI) [-], >= 0 (inf: clamped); default the [dynamics] beta.
        progress : callable, optional
            ``progress(message)`` before the simulation.

        Returns
        -------
        SimulationResult
        """
        from . import stepping
        setup = self.require_dynamics("gantry simulate")
        if beta is None:
            beta = self.beta
        if beta is None:
            raise InputError("beta: required (or give beta in the file's [dynamics] table)")
        beta = checked_beta(beta)
        stepping.check_friction_step(setup)     # bad input before any work
        if progress:
            progress(f"simulating {setup.t_stop:.3g} s at beta = {beta:.4g}")
        res = stepping.simulate(setup, beta)
        return replace(res, output_step=self.output_step, **self._labels())

    def sweep(self, betas, progress=None):
        """The simulated move over a range of β.

        Parameters
        ----------
        betas : sequence of float
            β values, each >= 0.
        progress : callable, optional
            ``progress(i, beta)`` after each β.

        Returns
        -------
        SweepResult
        """
        from . import sweep as sw
        from .stepping import check_friction_step
        setup = self.require_dynamics("gantry sweep")
        betas = [checked_beta(b) for b in betas]
        check_friction_step(setup)
        result = sw.beta_sweep(setup, betas, progress)
        return replace(result, settling_time_limit=self.requirements.settling_time_limit, **self._labels())

    def modes(self, betas=None, positions: int = 5):
        """Natural frequencies against β (default: the file's analysis betas) and ``positions``
        head positions (:func:`flexmotion.gantry.tables.mode_table`)."""
        from .tables import mode_table
        betas = self.analysis.betas if betas is None else betas
        table = mode_table(self.gantry, betas, positions, self.analysis.n_modes, self.analysis.fe_elements)
        return replace(table, source=self._labels()["source"])

    def error_map(self, beta: float, positions: int = 11):
        """The head-error map over ``positions`` head positions at one β
        (:func:`flexmotion.gantry.tables.error_map`)."""
        from .tables import error_map
        return replace(error_map(self.gantry, self.requirements, beta, positions), source=self._labels()["source"])


    def montecarlo_study(self, n_items: int, seed: int = 0, chunk_size: int = 100, tolerances=None):
        """The tolerance Monte Carlo of this case (not run yet:
        :func:`flexmotion.gantry.montecarlo.run_montecarlo` runs it in this process).

        Parameters
        ----------
        n_items : int
            Samples, >= 0.
        seed : int
            Seed of the samples' random numbers, >= 0.
        chunk_size : int
            Samples per chunk.
        tolerances : sequence of Tolerance, optional
            Default: the file's [tolerances].

        Returns
        -------
        MonteCarloStudy
        """
        from .montecarlo import MonteCarloStudy
        tols = self.tolerances if tolerances is None else tuple(tolerances)
        if not tols:
            raise InputError(self._where("tolerances: the Monte Carlo needs a [tolerances] table"))
        self.require_dynamics("gantry montecarlo")
        if self.beta is None:
            raise InputError(self._where("dynamics.beta: required by the Monte Carlo (the nominal beta)"))
        return MonteCarloStudy(self, tols, n_items, seed, chunk_size)
