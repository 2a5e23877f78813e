"""Multi-parameter sweeps of the gantry on the study engine (issue 12, Sec. 2): the simulated
move (and, optionally, the closed-form design quantities) at every point of a grid over one or
more model parameters, for example β × head position × the move's acceleration.

A :class:`GridSweepStudy` holds the case and the axes as domain objects (picklable: an engine
ships it to worker processes, :func:`flexmotion.studies.run_study`). Its items are the grid
points in C order (the last axis varies fastest); item i's row depends on i alone. A parameter
is set on the case through the Monte Carlo's registry (:data:`flexmotion.gantry.tolerances.PARAMETERS`,
``beta``, ``head.position``, ``beam.EI``, ...), and the per-point outputs are the Monte Carlo's
(:func:`~flexmotion.gantry.montecarlo.simulation_outputs`,
:func:`~flexmotion.gantry.montecarlo.closed_form_outputs`), under the same column names.

Two axes beyond the registry (:data:`EXTRA_AXES`):

- ``move.max_acceleration`` [m/s^2]: the Y profile's acceleration limit of the simulated move
  (the closed forms keep the [requirements] acceleration);
- ``requirements.bandwidth_hz`` [Hz]: the bandwidth requirement; it changes only the
  ``meets_bandwidth`` verdict (with the closed forms on).

As in the Monte Carlo, ``beta`` is the joint stiffness as a ratio of the nominal beam, so that
with ``beam.EI`` on an axis the model's ratio is β_eff = β EI_nom/EI (column ``beta_effective``).
"""

from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, replace

import numpy as np

from .. import __version__
from ..errors import FlexmotionError, InputError
from ..studies.fingerprint import fingerprint_of
from .case import GantryCase
from .montecarlo import CLOSED_FORM_OUTPUTS, SIMULATION_OUTPUTS, point_outputs, requirements_of, rows_frame, verdicts
from .tolerances import PARAMETERS, Parameter, effective_beta

__all__ = ["EXTRA_AXES", "MAX_POINTS", "GridSweepStudy", "axis_names", "axis_parameter", "axis_values",
           "best_points", "grid_axes", "parse_axis"]

MAX_POINTS = 10**6   # grid points of one sweep at most





def _with_acceleration(case: GantryCase, value: float) -> GantryCase:
    move = case.dynamics.move
    return replace(case, dynamics=replace(case.dynamics, move=replace(move, y=replace(move.y, max_acceleration=value))))


EXTRA_AXES: dict[str, Parameter] = {
    "move.max_acceleration": Parameter(
        "move.max_acceleration", "m/s^2", "move_max_acceleration_m_s2",
        "acceleration limit of the simulated Y move (the closed forms keep [requirements] acceleration)",
        nominal=lambda case: case.dynamics.move.y.max_acceleration, apply=_with_acceleration,
        bounds=lambda case: (0.0, math.inf), open_lower=True),
    "requirements.bandwidth_hz": Parameter(
        "requirements.bandwidth_hz", "Hz", "requirements_bandwidth_hz",
        "bandwidth requirement (changes only the meets_bandwidth verdict)",
        nominal=lambda case: case.requirements.bandwidth_hz,
        apply=lambda case, v: replace(case, requirements=replace(case.requirements, bandwidth_hz=v)),
        bounds=lambda case: (0.0, math.inf), open_lower=True),
}


def axis_names() -> list[str]:
    """Every parameter a sweep axis may name: the Monte Carlo's and :data:`EXTRA_AXES`."""
    return list(PARAMETERS) + list(EXTRA_AXES)


def axis_parameter(name: str, key: str = "--axis") -> Parameter:
    """The :class:`~flexmotion.gantry.tolerances.Parameter` an axis names.

    Parameters
    ----------
    name : str
        A name of :func:`axis_names`.
    key : str
        What to name in the message.

    Returns
    -------
    Parameter

    Raises
    ------
    InputError
        Unknown name (with the nearest known one).
    """
    if name in PARAMETERS:
        return PARAMETERS[name]
    if name in EXTRA_AXES:
        return EXTRA_AXES[name]
    near = difflib.get_close_matches(name, axis_names(), n=1, cutoff=0.6)
    hint = f" (did you mean {near[0]}?)" if near else ""
    raise InputError(f"{key} {name}: unknown parameter{hint}; known: {', '.join(axis_names())}")


def axis_values(name: str, text: str, key: str = "--axis") -> np.ndarray:
    """``LO:HI:N`` → the N values of an axis: geometric from LO to HI for ``beta`` with LO > 0
    (β is a ratio, as ``--beta``), linear otherwise; N = 1 gives LO alone.

    Parameters
    ----------
    name : str
        The axis's parameter (only ``beta`` is spaced geometrically).
    text : str
        ``LO:HI:N``, N >= 1, HI >= LO (HI > LO when N > 1).
    key : str
        What to name in the message.

    Returns
    -------
    numpy.ndarray

    Raises
    ------
    InputError
        Not LO:HI:N, not finite, N < 1 or above :data:`MAX_POINTS`, HI below LO.
    """
    where = f"{key} {name}={text}"
    parts = text.split(":")
    if len(parts) != 3:
        raise InputError(f"{where}: expected NAME=LO:HI:N")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise InputError(f"{where}: LO and HI must be numbers") from None
    try:
        n = int(parts[2])
    except ValueError:
        raise InputError(f"{where}: N must be an integer") from None
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(f"{where}: LO and HI must be finite")
    if n < 1 or n > MAX_POINTS:
        raise InputError(f"{where}: N must be in [1, {MAX_POINTS}] (got {n})")
    if n == 1:
        return np.array([lo])
    if not hi > lo:
        raise InputError(f"{where}: HI must be greater than LO")
    return np.geomspace(lo, hi, n) if (name == "beta" and lo > 0) else np.linspace(lo, hi, n)


def parse_axis(text: str, key: str = "--axis") -> tuple[str, np.ndarray]:
    """``NAME=LO:HI:N`` → (name, values) (:func:`axis_values`; the name is checked).

    Parameters
    ----------
    text : str
    key : str
        What to name in the message.

    Returns
    -------
    (str, numpy.ndarray)
    """
    name, sep, rng = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise InputError(f"{key} {text}: expected NAME=LO:HI:N")
    axis_parameter(name, key)
    return name, axis_values(name, rng.strip(), key)


def grid_axes(case: GantryCase, axes, key: str = "--axis") -> tuple[tuple[str, tuple[float, ...]], ...]:
    """The axes checked against the case: known names, each once, at least one value each, the
    values finite and within the parameter's physical bounds, the parameter variable in this
    case, at most :data:`MAX_POINTS` points.

    Parameters
    ----------
    case : GantryCase
        With its simulation setup.
    axes : sequence of (str, sequence of float)
        (parameter name, values) in the grid's order.
    key : str
        What to name in the messages.

    Returns
    -------
    tuple of (str, tuple of float)

    Raises
    ------
    InputError
        One line naming ``key`` and the axis.
    """
    out, seen, total = [], set(), 1
    if not axes:
        raise InputError(f"{key}: at least one axis is needed")
    for name, values in axes:
        p = axis_parameter(name, key)
        if name in seen:
            raise InputError(f"{key} {name}: given twice")
        seen.add(name)
        vals = tuple(float(np.float64(v)) for v in np.atleast_1d(np.asarray(values, float)))
        if not vals:
            raise InputError(f"{key} {name}: needs at least one value")
        if p.needs is not None and (why := p.needs(case)):
            raise InputError(f"{key} {name}: {why}")
        lower, upper = (float(b) for b in p.bounds(case))
        for v in vals:
            if not math.isfinite(v) or v > upper or v < lower or (p.open_lower and v <= lower):
                u = f" {p.unit}" if p.unit else ""
                raise InputError(f"{key} {name}: {v:.6g}{u} is outside the physical bounds "
                                 f"[{lower:.6g}, {upper:.6g}]{u}" + (" (exclusive below)" if p.open_lower else ""))
        total *= len(vals)
        if total > MAX_POINTS:
            raise InputError(f"{key}: the grid has more than {MAX_POINTS} points")
        out.append((name, vals))
    if "beta" not in seen and case.beta is None:
        raise InputError(f"{key}: give a beta axis (or beta in the file's [dynamics] table)")
    return tuple(out)


@dataclass(frozen=True)
class GridSweepStudy:
    """A sweep of one gantry over a grid of parameters (the module docstring). Holds only domain
    objects (picklable); implements :class:`flexmotion.studies.Study`.

    Attributes
    ----------
    case : GantryCase
        The nominal gantry with its simulation setup (and [dynamics] beta unless β is an axis).
    axes : tuple of (str, tuple of float)
        (parameter name, values) in order, each a name of :func:`axis_names`, values in the
        parameter's unit; checked by :func:`grid_axes`.
    chunk_size : int
        Points per chunk of an engine's work (one part file each), >= 1.
    closed_forms : bool
        Also the closed-form design quantities and the requirement verdicts (about 13 ms a
        point beside the move's ~50 ms).
    name : str
        The engine's table is ``{name}.parquet``.
    """

    case: GantryCase
    axes: tuple
    chunk_size: int = 100
    closed_forms: bool = True
    name: str = "sweep"

    def __post_init__(self):
        if self.case.dynamics is None:
            raise ValueError("a grid sweep needs the case's simulation setup")
        object.__setattr__(self, "axes", grid_axes(self.case, self.axes))
        v = self.chunk_size
        if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < 1:
            raise ValueError(f"chunk_size must be an integer >= 1 (got {v!r})")

    # --- the grid ----------------------------------------------------------------------------

    @property
    def shape(self) -> tuple[int, ...]:
        """Values per axis."""
        return tuple(len(v) for _, v in self.axes)

    @property
    def n_items(self) -> int:
        """Grid points."""
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def parameters(self) -> list[Parameter]:
        """Each axis's parameter."""
        return [axis_parameter(n) for n, _ in self.axes]

    @property
    def input_columns(self) -> list[str]:
        """The axes' columns (units in the names: ``beta``, ``head_position``, ``beam_EI_Nm2``)."""
        return [p.column for p in self.parameters]

    @property
    def verdict_columns(self) -> list[str]:
        """The requirements' pass columns and ``meets_all`` (with the closed forms only)."""
        if not self.closed_forms:
            return []
        return [r.column for r in requirements_of(self.case.requirements)] + ["meets_all"]

    @property
    def output_columns(self) -> list[str]:
        """The outputs' columns: ``beta_effective``, ``joint_stiffness_Nm_rad``, the closed
        forms (optional) and the simulated move's (:data:`SIMULATION_OUTPUTS`)."""
        cf = list(CLOSED_FORM_OUTPUTS) if self.closed_forms else ["beta_effective", "joint_stiffness_Nm_rad"]
        return cf + list(SIMULATION_OUTPUTS)

    @property
    def columns(self) -> list[str]:
        """Every column of the table: sample, the axes, the outputs, the verdicts, failure."""
        return ["sample"] + self.input_columns + self.output_columns + self.verdict_columns + ["failure"]

    @property
    def chunks(self) -> list[tuple[int, int]]:
        """(start, stop) of each chunk."""
        n = self.n_items
        return [(a, min(a + self.chunk_size, n)) for a in range(0, n, self.chunk_size)]

    def values(self, i: int) -> list[float]:
        """Point i's value of each axis (C order: the last axis fastest), in its unit.

        Parameters
        ----------
        i : int
            The point, 0 <= i < n_items.

        Returns
        -------
        list of float
        """
        idx = np.unravel_index(int(i), self.shape)
        return [vals[int(k)] for (_, vals), k in zip(self.axes, idx, strict=True)]

    def point_case(self, i: int) -> GantryCase:
        """The case of point i: the nominal case with the point's values.

        Parameters
        ----------
        i : int

        Returns
        -------
        GantryCase
        """
        case = self.case
        for p, v in zip(self.parameters, self.values(i), strict=True):
            case = p.apply(case, float(v))
        return case

    def fingerprint(self) -> str:
        """SHA-256 (hex) of everything that changes the results: the case's numbers (not its
        title, source or output options), the axes, chunk_size, closed_forms and the version."""
        data = {"case": self.case.result_inputs(), "axes": [[n, list(v)] for n, v in self.axes],
                "chunk_size": int(self.chunk_size), "closed_forms": bool(self.closed_forms), "name": self.name,
                "flexmotion_version": __version__}
        return fingerprint_of(data)

    # --- one point -----------------------------------------------------------------------------

    def evaluate(self, i: int) -> dict:
        """Point i's row (the keys of :attr:`columns`): its axis values, outputs, verdicts and
        ``failure`` (empty when every computation ran; otherwise the error on one line, the
        outputs it could not give NaN, the requirements it could not show failed).

        Parameters
        ----------
        i : int

        Returns
        -------
        dict
        """
        values = self.values(i)
        row = {"sample": int(i)}
        row.update(dict(zip(self.input_columns, values, strict=True)))
        row.update({k: math.nan for k in self.output_columns})
        failure = []
        try:
            case = self.point_case(i)
            beta = effective_beta(case, self.case.gantry.EI)
            row["beta_effective"] = beta
            from . import closed_form as cf
            row["joint_stiffness_Nm_rad"] = float(cf.joint_stiffness(beta, case.gantry.EI, case.gantry.length))
        except (FlexmotionError, ArithmeticError, ValueError) as exc:
            case = None
            failure.append(f"parameters: {type(exc).__name__}: {exc}")
        reqs = requirements_of((self.case if case is None else case).requirements) if self.closed_forms else None
        if case is not None:
            outputs, failed = point_outputs(case, beta, reqs, closed_forms=self.closed_forms)
            row.update(outputs)
            failure += [failed] if failed else []
        elif reqs is not None:
            row.update(verdicts(row, reqs, None, None))
        row["failure"] = " ".join("; ".join(failure).split())
        return row

    def run_chunk(self, start: int, stop: int):
        """The rows of points start … stop − 1 as a :class:`pandas.DataFrame` (the columns of
        :attr:`columns`, ``sample`` first; the same dtypes for every chunk, an empty one too).

        Parameters
        ----------
        start, stop : int
            0 <= start <= stop <= n_items.

        Returns
        -------
        pandas.DataFrame
        """
        if not (0 <= start <= stop <= self.n_items):
            raise ValueError(f"need 0 <= start <= stop <= {self.n_items} (got {start}, {stop})")
        return rows_frame([self.evaluate(i) for i in range(start, stop)], self.columns)

    def run(self):
        """Every point in this process, chunk after chunk (the reference an engine's table
        equals), as one :class:`pandas.DataFrame`."""
        import pandas as pd
        parts = [self.run_chunk(a, b) for a, b in self.chunks]
        return pd.concat(parts, ignore_index=True) if parts else self.run_chunk(0, 0)


# the outputs whose best point sweep.json gives, and whether larger is better
_BEST = {"peak_head_error_m": False, "settling_time_s": False, "peak_joint_moment_Nm": False,
         "peak_sync_error_m": False, "peak_driving_force_difference_N": False, "fundamental_hz": True,
         "head_error_cf_m": False, "joint_torque_cf_Nm": False}


def best_points(table, study: GridSweepStudy) -> dict:
    """The best point of each output (the smallest; the largest fundamental), NaN left out.

    Parameters
    ----------
    table : pandas.DataFrame
        The sweep's table (:meth:`GridSweepStudy.run_chunk`, all chunks).
    study : GridSweepStudy

    Returns
    -------
    dict
        output → {"sample", "value", the axes' columns → values}; None when no point has it.
    """
    out = {}
    for col, larger in _BEST.items():
        if col not in table.columns:
            continue
        v = table[col].to_numpy(float)
        if not np.isfinite(v).any():
            out[col] = None
            continue
        k = int(np.nanargmax(v) if larger else np.nanargmin(v))
        out[col] = {"sample": int(table["sample"].iloc[k]), "value": float(v[k]),
                    **{c: float(table[c].iloc[k]) for c in study.input_columns}}
    return out
