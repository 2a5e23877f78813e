"""Dual-drive gantry (Park, Kim, Park, Hong, Cho, KSME Int. J. 17(4), 2003): the closed forms
of the paper, their FE counterparts, carriage forces, the design procedure (Fig. 10) and the
simulation in time.

The usual path::

    import flexmotion as fm
    case = fm.load("examples/gantry_chip_mounter.toml")   # a GantryCase
    study = case.design()              # DesignStudy: the admissible window of beta
    res = case.simulate(beta=0.95)     # SimulationResult: the move in time
    study.save("out/design"); res.save("out/simulate")

Modules: :mod:`closed_form` (one function per paper equation), :mod:`fe`, :mod:`design`
(bounds, windows, the methods behind :class:`DesignMethod`), :mod:`study` (:func:`run_design`),
:mod:`tables` (modes and error tables), :mod:`setup`, :mod:`plant`, :mod:`loop`,
:mod:`stepping`, :mod:`simulation_result` (the simulation in time; :mod:`dynamics` gathers
them), :mod:`sweep`, :mod:`servo`, :mod:`profiles`, :mod:`carriage`, :mod:`guide`,
:mod:`case` (:class:`GantryCase`), :mod:`tolerances` and :mod:`montecarlo` (the tolerance
Monte Carlo: :class:`MonteCarloStudy`, :func:`run_montecarlo`, :class:`MonteCarloResult`),
:mod:`grid_sweep` (multi-parameter sweeps on the study engine: :class:`GridSweepStudy`).
"""

from . import closed_form, fe
from .carriage import Carriage
from .case import AnalysisOptions, GantryCase
from .design import (
    Bound,
    ClosedFormMethod,
    Conflict,
    DesignMethod,
    DesignWindow,
    ExactRatioMethod,
    FEMethod,
    Remedy,
    Requirements,
    design_window,
    settling_bound,
)
from .fe import GantryBeam
from .grid_sweep import GridSweepStudy
from .montecarlo import MonteCarloResult, MonteCarloStudy, run_montecarlo, summarize, wilson_interval
from .profiles import Profile, make_profile
from .servo import PIDGains, ServoDesign, gains_from_bandwidth, tuned_servo
from .setup import Drive, DynamicsError, DynamicSetup, DynamicsOptions, FrictionStepError, Mismatch, Move
from .simulation_result import SimulationResult
from .stepping import simulate
from .study import METHODS, DesignPoint, DesignStudy, PrintedEq2Method, run_design
from .sweep import SettlingCriterion, Sweep, SweepResult, beta_sweep
from .system import Gantry
from .tables import ErrorMap, ModeTable, error_map, mode_table
from .tolerances import PARAMETERS, Normal, Tolerance, Uniform, make_tolerance

__all__ = [
    "METHODS", "PARAMETERS", "AnalysisOptions", "Bound", "Carriage", "ClosedFormMethod", "Conflict", "DesignMethod",
    "DesignPoint", "DesignStudy", "DesignWindow", "Drive", "DynamicSetup", "DynamicsError", "DynamicsOptions",
    "ErrorMap", "ExactRatioMethod", "FEMethod", "FrictionStepError", "Gantry", "GantryBeam", "GantryCase",
    "GridSweepStudy", "Mismatch", "ModeTable", "MonteCarloResult", "MonteCarloStudy", "Move", "Normal", "PIDGains",
    "PrintedEq2Method", "Profile", "Remedy", "Requirements", "ServoDesign", "SettlingCriterion", "SimulationResult",
    "Sweep", "SweepResult", "Tolerance", "Uniform", "beta_sweep", "closed_form", "design_window", "error_map", "fe",
    "gains_from_bandwidth", "make_profile", "make_tolerance", "mode_table", "run_design", "run_montecarlo",
    "settling_bound", "simulate", "summarize", "tuned_servo", "wilson_interval"
]
