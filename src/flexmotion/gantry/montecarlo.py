"""The gantry tolerance Monte Carlo: what fraction of built gantries meets the requirements when
the beam, the joints, the head, the drives and the servo mismatch each scatter within their
tolerances (:mod:`flexmotion.gantry.tolerances`), and which tolerance matters most.

A :class:`MonteCarloStudy` is the whole study as domain objects (picklable: an engine ships
it to worker processes). Sample i draws one uniform number per tolerance from
``numpy.random.default_rng(numpy.random.SeedSequence(seed, spawn_key=(i,)))`` alone, so its
row is the same whatever process computes it and in what order. Per sample
(:meth:`MonteCarloStudy.evaluate`):

- the closed-form design quantities at the sample's parameters: the fundamental with the head
  at its worst position (exact, by the dynamic stiffness method), the worst head error over
  the travel (corrected Eq. (5) in the design case of Sec. 6), the worst joint torque
  (Eqs. (11)–(12) with (16)) and self-locking of the carriages (Eq. (23), over the travel);
- the file's [move] simulated in time (:func:`flexmotion.gantry.stepping.simulate`): peak head
  error, settling time, peak joint moment, peak synchronous error, peak driving-force
  difference;
- a pass column per requirement and ``meets_all``.

:func:`summarize` gives the yields with 95 % Wilson intervals and a rank-correlation
sensitivity ranking; :class:`MonteCarloResult` holds the table and the summary with
``summary()``, ``to_frame()``, ``plot()`` and ``save()``. docs/gantry_montecarlo.md describes
the method and its limits.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from .. import __version__
from ..beam import BeamModel
from ..beam.dynamic_stiffness import exact_frequencies
from ..errors import FlexmotionError
from ..studies.fingerprint import fingerprint_of
from . import closed_form as cf
from .case import GantryCase
from .design import ClosedFormMethod, Requirements
from .guide import driving_forces
from .stepping import check_friction_step, simulate
from .system import Gantry
from .tolerances import Tolerance, apply_values, effective_beta

__all__ = ["CLOSED_FORM_OUTPUTS", "SIMULATION_OUTPUTS", "MonteCarloResult", "MonteCarloStudy", "Requirement",
           "closed_form_outputs", "fundamental_hz", "margins", "requirements_of", "run_montecarlo",
           "sample_uniforms", "self_locking", "simulation_outputs", "spearman_table", "summarize",
           "wilson_interval", "point_outputs", "verdicts", "rows_frame"]

# the outputs of a sample, column -> meaning (units in the names)
CLOSED_FORM_OUTPUTS = {
    "beta_effective": "the model's stiffness ratio k l/(6 EI) of the sample [-]",
    "joint_stiffness_Nm_rad": "joint rotational stiffness k = 6 EI beta / l [N*m/rad]",
    "fundamental_hz": "fundamental frequency, head at its worst position (exact) [Hz]",
    "head_error_cf_m": "worst head error over the travel, corrected Eq. (5), design case of Sec. 6 [m]",
    "joint_torque_cf_Nm": "worst joint torque over the travel, Eqs. (11)-(12) with (16) [N*m]",
}
SIMULATION_OUTPUTS = {
    "peak_head_error_m": "peak |head error| of the simulated move [m]",
    "settling_time_s": "settling time into +-settling_band after the move (NaN: not settled) [s]",
    "peak_joint_moment_Nm": "peak |joint moment| of the simulated move [N*m]",
    "peak_sync_error_m": "peak |synchronous error| y_c2 - y_c1 [m]",
    "peak_driving_force_difference_N": "peak |F_By1 - F_By2| (carriage model; without [carriage] the drive "
                                       "forces' difference) [N]",
}

SELF_LOCKING_POSITIONS = 41   # head positions of the self-locking check, as the design point's


@dataclass(frozen=True)
class Requirement:
    """One requirement a sample is checked against.

    Attributes
    ----------
    column : str
        Its pass column (``meets_bandwidth``, ...).
    output : str or None
        The output it reads (None for ``no_self_locking``, a yes/no).
    sense : str
        ">=" (the output must reach the limit) or "<=".
    limit : float or None
        In the output's unit.
    unit : str
    text : str
        What it says, for the report.
    """

    column: str
    output: str | None
    sense: str
    limit: float | None
    unit: str
    text: str

    def margin(self, values):
        """Normalised margin [-]: f/f_req − 1 for ">=", 1 − x/limit for "<="; ≥ 0 passes.

        Parameters
        ----------
        values : array_like
            The output, in its unit.

        Returns
        -------
        numpy.ndarray
        """
        v = np.asarray(values, float)
        return v / self.limit - 1.0 if self.sense == ">=" else 1.0 - v / self.limit


def requirements_of(req: Requirements) -> list[Requirement]:
    """The requirements of a Monte Carlo sample, in the table's order.

    Parameters
    ----------
    req : Requirements
        The case's requirements (bandwidth [Hz], head-error limit [m], torque limit [N m],
        optional settling time [s]).

    Returns
    -------
    list of Requirement
    """
    out = [Requirement("meets_bandwidth", "fundamental_hz", ">=", req.bandwidth_hz, "Hz",
                       f"fundamental >= {req.bandwidth_hz:g} Hz"),
           Requirement("meets_head_error", "head_error_cf_m", "<=", req.head_error_limit, "m",
                       f"closed-form worst head error <= {req.head_error_limit * 1e6:g} um"),
           Requirement("meets_torque", "joint_torque_cf_Nm", "<=", req.torque_limit, "N*m",
                       f"joint torque <= {req.torque_limit:g} N*m")]
    if req.settling_time_limit is not None:
        out.append(Requirement("meets_settling", "settling_time_s", "<=", req.settling_time_limit, "s",
                               f"settling time <= {req.settling_time_limit * 1e3:g} ms "
                               f"(+-{req.settling_band * 1e6:g} um)"))
    out += [Requirement("meets_peak_head_error", "peak_head_error_m", "<=", req.head_error_limit, "m",
                        f"simulated peak head error <= {req.head_error_limit * 1e6:g} um"),
            Requirement("no_self_locking", None, "", None, "", "no carriage self-locks (Eq. 23)")]
    return out


# --- the per-sample computations ---------------------------------------------------------------

def _worst_fundamental_position(g: Gantry) -> float:
    lo, hi = g.travel
    return min(max(0.5, lo), hi)


def fundamental_hz(g: Gantry, beta: float) -> float:
    """The exact fundamental [Hz] of the beam pinned at the joints with rotational springs
    k = 6 EI β/l (clamped for β = ∞) and the head as a point mass at its worst position:
    the point of the travel nearest midspan (the bandwidth criterion of Sec. 3, Fig. 10).

    The joints are equal, so f₁(ξ) is symmetric about ξ = ½, and it falls as the head moves
    toward midspan: ∂ω²/∂ξ ∝ −φ(ξ) φ′(ξ), and the fundamental's peak lies between the head
    and midspan (tested against the search over the travel, tests/test_gantry_montecarlo.py).
    Computed without discretisation error by the dynamic stiffness method
    (:func:`flexmotion.beam.dynamic_stiffness.exact_frequencies`); the FE fundamental of the
    design procedure agrees to ~1e-9.

    Parameters
    ----------
    g : Gantry
    beta : float
        Stiffness ratio β = k l/(6 EI) [-], >= 0 (inf: clamped).

    Returns
    -------
    float
    """
    l = g.length
    model = BeamModel(l, g.beam.section, 1)
    if math.isinf(beta):
        model.clamp(0.0).clamp(l)
    else:
        k = float(cf.joint_stiffness(beta, g.EI, l))
        model.pin(0.0).pin(l).rotational_spring(0.0, k).rotational_spring(l, k)
    xi = _worst_fundamental_position(g)
    if 0.0 < xi < 1.0 and g.head_mass:
        model.point_mass(xi * l, g.head_mass)
    return float(exact_frequencies(model, 1)[0])


def self_locking(g: Gantry, beta: float, req: Requirements, n: int = SELF_LOCKING_POSITIONS) -> bool:
    """Whether a carriage self-locks (no finite driving force moves it, Eq. (23)) anywhere on a
    grid of ``n`` head positions over the travel under the maximum acceleration, with the
    normal synchronous error either way round: the check of the design point
    (:func:`flexmotion.gantry.study.evaluate`), with the carriage equilibrium of Eqs. (18)–(22)
    vectorised (:func:`flexmotion.gantry.guide.driving_forces`). False without a carriage.

    Parameters
    ----------
    g : Gantry
    beta : float
        Stiffness ratio [-].
    req : Requirements
        Its acceleration [m/s^2] and normal synchronous error [m].
    n : int
        Head positions.

    Returns
    -------
    bool
    """
    car = g.carriage
    if car is None:
        return False
    loads = [g.axis_loads(float(x), beta, req.acceleration, s * req.sync_error_normal)
             for x in g.travel_grid(n) for s in (1.0, -1.0)]
    for axis in (0, 1):
        a = np.array([[getattr(ld[axis], k) for k in ("R_a", "R_g", "M_a", "M_g", "M_t")] for ld in loads])
        _, _, case = driving_forces(*a.T, car)
        if np.any(case < 0):
            return True
    return False


def closed_form_outputs(g: Gantry, beta: float, req: Requirements) -> dict:
    """The closed-form design quantities at β (the keys of :data:`CLOSED_FORM_OUTPUTS` but
    ``beta_effective``, and ``self_locking``).

    Parameters
    ----------
    g : Gantry
    beta : float
        Stiffness ratio β = k l/(6 EI) [-].
    req : Requirements

    Returns
    -------
    dict
        ``joint_stiffness_Nm_rad``, ``fundamental_hz`` (:func:`fundamental_hz`),
        ``head_error_cf_m`` and ``joint_torque_cf_Nm``
        (:class:`~flexmotion.gantry.design.ClosedFormMethod`, worst over the travel) and
        ``self_locking`` (:func:`self_locking`).
    """
    cfm = ClosedFormMethod(g)
    return {"joint_stiffness_Nm_rad": float(cf.joint_stiffness(beta, g.EI, g.length)),
            "fundamental_hz": fundamental_hz(g, beta),
            "head_error_cf_m": float(cfm.head_error(beta, req)),
            "joint_torque_cf_Nm": float(cfm.joint_torque(beta, req)),
            "self_locking": self_locking(g, beta, req)}


def simulation_outputs(setup, beta: float) -> dict:
    """The file's move simulated at β (:func:`flexmotion.gantry.stepping.simulate`, after the
    friction check of :meth:`GantryCase.simulate`): the keys of :data:`SIMULATION_OUTPUTS`
    and ``self_locking``.

    Parameters
    ----------
    setup : DynamicSetup
    beta : float
        Stiffness ratio [-].

    Returns
    -------
    dict

    Raises
    ------
    DynamicsError
        The loop is unstable, a carriage self-locks, the friction is too steep.
    """
    check_friction_step(setup)
    s = simulate(setup, beta).summary()
    diff = s.get("peak_driving_force_difference_N", s["peak_actuator_force_difference_N"])
    ts = s["settling_time_s"]
    return {"peak_head_error_m": s["peak_head_error_m"],
            "settling_time_s": math.nan if ts is None or not s["settled"] else float(ts),
            "peak_joint_moment_Nm": s["peak_joint_moment_Nm"], "peak_sync_error_m": s["peak_sync_error_m"],
            "peak_driving_force_difference_N": diff, "self_locking": bool(s.get("self_locking", False))}


def sample_uniforms(seed: int, i: int, n: int) -> np.ndarray:
    """Sample i's ``n`` uniform numbers in the open interval (0, 1): from
    ``default_rng(SeedSequence(seed, spawn_key=(i,)))`` alone, (k + ½)/2⁵³ for k uniform on
    [0, 2⁵³) (never 0 or 1, where a normal's inverse is infinite).

    Parameters
    ----------
    seed : int
        The study's seed, >= 0.
    i : int
        The sample, >= 0.
    n : int
        How many (one per tolerance, in the study's order).

    Returns
    -------
    numpy.ndarray
    """
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(i,)))
    return (rng.integers(0, 2**53, size=n, dtype=np.int64) + 0.5) / 2.0**53


def point_outputs(case: GantryCase, beta: float, requirements, closed_forms: bool = True) -> tuple[dict, str]:
    """One gantry's outputs and verdicts: the closed forms (unless ``closed_forms`` is False)
    and the simulated move at β, and a pass column per requirement with ``meets_all``. A
    computation that fails leaves its outputs out (the caller's NaN stay) and fails the
    requirements it could not show; its error is the returned failure text (one line, empty
    when everything ran).

    Parameters
    ----------
    case : GantryCase
        The gantry (with its dynamics setup) to evaluate.
    beta : float
        The stiffness ratio it runs at [-] (``effective_beta`` of a sampled case).
    requirements : sequence of Requirement or None
        The verdicts to give (:func:`requirements_of`); None: none.
    closed_forms : bool
        Whether to compute the closed-form design quantities.

    Returns
    -------
    outputs : dict
        Column → value.
    failure : str
        What failed, on one line ("" when nothing did).
    """
    row, failures, locked_cf, locked_sim = {}, [], None, None
    if closed_forms:
        try:
            with np.errstate(all="ignore"):
                out = closed_form_outputs(case.gantry, beta, case.requirements)
            locked_cf = out.pop("self_locking")
            row.update(out)
        except (FlexmotionError, ArithmeticError, np.linalg.LinAlgError) as exc:
            failures.append(f"closed forms: {type(exc).__name__}: {exc}")
    try:
        out = simulation_outputs(case.dynamics, beta)
        locked_sim = out.pop("self_locking")
        row.update(out)
    except (FlexmotionError, ArithmeticError, np.linalg.LinAlgError) as exc:
        failures.append(f"simulation: {type(exc).__name__}: {exc}")
    if requirements is not None:
        row.update(verdicts(row, requirements, locked_cf, locked_sim))
    return row, " ".join("; ".join(failures).split())


def verdicts(row: dict, requirements, locked_cf, locked_sim) -> dict:
    """A pass column per requirement and ``meets_all``: an output missing from ``row`` or not
    finite fails its requirement; self-locking passes only when both the closed forms and the
    simulation showed none (``locked_cf`` and ``locked_sim`` False, not None)."""
    out = {}
    for r in requirements:
        if r.output is None:
            ok = locked_cf is False and locked_sim is False
        else:
            v = row.get(r.output, math.nan)
            ok = bool(np.isfinite(v) and (v >= r.limit if r.sense == ">=" else v <= r.limit))
        out[r.column] = bool(ok)
    out["meets_all"] = all(out.values())
    return out


def rows_frame(rows: list[dict], columns: list[str]):
    """Rows (dicts) as a :class:`pandas.DataFrame` of ``columns`` with fixed dtypes, the same
    for every chunk and an empty one: ``sample`` int64, ``failure`` str, the pass columns
    (``meets_*``, ``no_*``) bool, the rest float64; so that a study's parts concatenate into
    one table whatever their contents."""
    import pandas as pd
    data = {}
    for c in columns:
        vals = [r[c] for r in rows]
        if c == "sample":
            data[c] = np.array(vals, dtype=np.int64)
        elif c == "failure":
            data[c] = pd.Series(vals, dtype="str")
        elif c.startswith(("meets_", "no_")):
            data[c] = np.array(vals, dtype=bool)
        else:
            data[c] = np.array(vals, dtype=np.float64)
    return pd.DataFrame(data, columns=columns)


# --- the study ---------------------------------------------------------------------------------





@dataclass(frozen=True)
class MonteCarloStudy:
    """A tolerance Monte Carlo of one gantry: its nominal case, the tolerances, how many samples
    and the seed. Holds only domain objects (picklable).

    Attributes
    ----------
    case : GantryCase
        The nominal gantry with its simulation setup and [dynamics] beta.
    tolerances : tuple of Tolerance
        In the order their uniform numbers are drawn.
    n_items : int
        Samples, >= 0.
    seed : int
        Seed of every sample's random numbers, >= 0.
    chunk_size : int
        Samples per chunk of an engine's work (and of its parts on disk).
    name : str
    """

    case: GantryCase
    tolerances: tuple[Tolerance, ...]
    n_items: int
    seed: int
    chunk_size: int = 100
    name: str = "montecarlo"

    def __post_init__(self):
        object.__setattr__(self, "tolerances", tuple(self.tolerances))
        if self.case.dynamics is None or self.case.beta is None:
            raise ValueError("a Monte Carlo study needs the case's simulation setup and its [dynamics] beta")
        for key in ("n_items", "seed", "chunk_size"):
            v = getattr(self, key)
            if not isinstance(v, (int, np.integer)) or isinstance(v, bool) or v < (1 if key == "chunk_size" else 0):
                raise ValueError(f"{key} must be an integer >= {1 if key == 'chunk_size' else 0} (got {v!r})")
        names = [t.parameter for t in self.tolerances]
        if len(set(names)) != len(names):
            raise ValueError("a parameter has two tolerances")

    # --- what the table holds ------------------------------------------------------------

    @property
    def requirements(self) -> list[Requirement]:
        """The requirements checked, in the table's order (:func:`requirements_of`)."""
        return requirements_of(self.case.requirements)

    @property
    def input_columns(self) -> list[str]:
        """The sampled inputs' columns, in the tolerances' order."""
        return [t.column for t in self.tolerances]

    @property
    def output_columns(self) -> list[str]:
        """The outputs' columns."""
        return list(CLOSED_FORM_OUTPUTS) + list(SIMULATION_OUTPUTS)

    @property
    def columns(self) -> list[str]:
        """Every column of the table, in order: sample, inputs, outputs, pass columns,
        meets_all, failure."""
        return (["sample"] + self.input_columns + self.output_columns + [r.column for r in self.requirements]
                + ["meets_all", "failure"])

    @property
    def chunks(self) -> list[tuple[int, int]]:
        """(start, stop) of each chunk of ``chunk_size`` samples."""
        return [(a, min(a + self.chunk_size, self.n_items)) for a in range(0, self.n_items, self.chunk_size)]

    def fingerprint(self) -> str:
        """SHA-256 (hex) of everything that changes the results: the case's numbers (not its
        title, source or output options), the tolerances, n_items, seed, chunk_size and the
        flexmotion version.

        Returns
        -------
        str
        """
        data = {"case": self.case.result_inputs(), "tolerances": list(self.tolerances), "n_items": int(self.n_items),
                "seed": int(self.seed), "chunk_size": int(self.chunk_size), "flexmotion_version": __version__}
        return fingerprint_of(data)

    # --- one sample --------------------------------------------------------------------------

    def values(self, i: int) -> list[float]:
        """Sample i's value of each tolerance's parameter, in its unit.

        Parameters
        ----------
        i : int
            The sample, >= 0.

        Returns
        -------
        list of float
        """
        u = sample_uniforms(self.seed, i, len(self.tolerances))
        return [t.value(float(x)) for t, x in zip(self.tolerances, u, strict=True)]

    def sample_case(self, i: int) -> GantryCase:
        """The case of sample i: the nominal case with its sampled parameters.

        Parameters
        ----------
        i : int
            The sample, >= 0.

        Returns
        -------
        GantryCase
        """
        return apply_values(self.case, self.tolerances, self.values(i))

    def evaluate(self, i: int) -> dict:
        """Sample i's row: its inputs, outputs, pass columns and ``failure`` (empty when
        every computation ran; otherwise the error, the outputs it could not give NaN and the
        requirements it could not show failed).

        Parameters
        ----------
        i : int
            The sample, >= 0.

        Returns
        -------
        dict
            Column → value (the keys of :attr:`columns`).
        """
        values = self.values(i)
        row = {"sample": int(i)}
        row.update({t.column: v for t, v in zip(self.tolerances, values, strict=True)})
        row.update({k: math.nan for k in self.output_columns})
        case = apply_values(self.case, self.tolerances, values)
        beta = effective_beta(case, self.case.gantry.EI)
        row["beta_effective"] = beta
        outputs, failure = point_outputs(case, beta, self.requirements)
        row.update(outputs)
        row["failure"] = failure
        return row

    def run_chunk(self, start: int, stop: int):
        """The rows of samples start … stop − 1 as a :class:`pandas.DataFrame` (the columns of
        :attr:`columns`, ``sample`` first; the same dtypes for every chunk, an empty one too).

        Parameters
        ----------
        start, stop : int
            0 <= start <= stop.

        Returns
        -------
        pandas.DataFrame
        """
        if not (0 <= start <= stop):
            raise ValueError(f"need 0 <= start <= stop (got {start}, {stop})")
        return rows_frame([self.evaluate(i) for i in range(start, stop)], self.columns)


def run_montecarlo(study: MonteCarloStudy, progress=None) -> MonteCarloResult:
    """Run a study in this process, chunk after chunk (the reference an engine's result must
    equal), and summarise it.

    Parameters
    ----------
    study : MonteCarloStudy
    progress : callable, optional
        ``progress(done, total)`` after each chunk.

    Returns
    -------
    MonteCarloResult
    """
    import pandas as pd
    parts = []
    for a, b in study.chunks:
        parts.append(study.run_chunk(a, b))
        if progress:
            progress(b, study.n_items)
    table = pd.concat(parts, ignore_index=True) if parts else study.run_chunk(0, 0)
    return MonteCarloResult.from_table(table, study)


# --- statistics ----------------------------------------------------------------------------------

def wilson_interval(k: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a proportion (E. B. Wilson, JASA 22, 1927):

        (p̂ + z²/2n ± z √(p̂(1 − p̂)/n + z²/4n²)) / (1 + z²/n),  p̂ = k/n,

    z the two-sided normal quantile of ``confidence`` (1.959964 for 95 %). Unlike p̂ ± z√(p̂(1−p̂)/n)
    it stays inside [0, 1] and does not collapse at k = 0 or k = n.

    Parameters
    ----------
    k : int
        Successes, 0 <= k <= n.
    n : int
        Trials, >= 1.
    confidence : float
        In (0, 1).

    Returns
    -------
    (lower, upper) : tuple of float
    """
    from scipy.special import ndtri
    if not (n >= 1 and 0 <= k <= n):
        raise ValueError(f"need n >= 1 and 0 <= k <= n (got k = {k}, n = {n})")
    if not 0 < confidence < 1:
        raise ValueError("confidence must be in (0, 1)")
    z = float(ndtri(0.5 + confidence / 2))
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # the ends are exact at k = 0 and k = n (the centre and the half-width are equal there)
    return (0.0 if k == 0 else max(0.0, centre - half)), (1.0 if k == n else min(1.0, centre + half))


def margins(table, study: MonteCarloStudy):
    """Each requirement's normalised margin (:meth:`Requirement.margin`; ≥ 0 passes) and
    ``worst_margin``, the smallest (NaN where an output is missing): a number that is ≥ 0
    exactly when every numeric requirement passes.

    Parameters
    ----------
    table : pandas.DataFrame
        The sample table.
    study : MonteCarloStudy

    Returns
    -------
    pandas.DataFrame
        Columns ``margin_<requirement>`` and ``worst_margin``, the table's index.
    """
    import pandas as pd
    out = pd.DataFrame(index=table.index)
    for r in study.requirements:
        if r.output is not None:
            out[f"margin_{r.column}"] = r.margin(table[r.output].to_numpy(float))
    m = out.to_numpy(float)
    worst = np.full(len(out), np.nan)
    if m.size:
        ok = np.all(np.isfinite(m), axis=1)
        worst[ok] = m[ok].min(axis=1)
    out["worst_margin"] = worst
    return out


def spearman_table(table, inputs: list[str], targets: list[str]) -> dict:
    """Spearman's rank correlation ρ of each input with each target column (rows with a
    missing value left out of that pair; None when an input or target is constant).

    Parameters
    ----------
    table : pandas.DataFrame
    inputs, targets : list of str
        Column names (booleans count as 0/1).

    Returns
    -------
    dict
        input → target → ρ (float or None).
    """
    from scipy.stats import spearmanr
    out = {}
    for x in inputs:
        xs = table[x].to_numpy(float)
        out[x] = {}
        for y in targets:
            ys = table[y].to_numpy(float)
            ok = np.isfinite(xs) & np.isfinite(ys)
            if ok.sum() < 3 or np.ptp(xs[ok]) == 0 or np.ptp(ys[ok]) == 0:
                out[x][y] = None
                continue
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                rho = float(spearmanr(xs[ok], ys[ok]).statistic)
            out[x][y] = rho if math.isfinite(rho) else None
    return out


def _ranked(rho: dict, target: str, names: dict) -> list[dict]:
    items = [{"parameter": names[x], "column": x, "rho": rho[x][target]} for x in rho]
    return sorted(items, key=lambda d: 1.0 if d["rho"] is None else -abs(d["rho"]))


def summarize(table, study: MonteCarloStudy, confidence: float = 0.95) -> dict:
    """The study's summary as plain JSON types.

    Parameters
    ----------
    table : pandas.DataFrame
        The sample table (:meth:`MonteCarloStudy.run_chunk`, all chunks).
    study : MonteCarloStudy
    confidence : float
        Of the yield intervals.

    Returns
    -------
    dict
        ``n_samples``, ``n_failures``, ``failures`` (the most frequent messages and their
        counts), ``yield`` (per pass column and ``meets_all``: passed, n, yield and the Wilson
        interval ``ci``), ``most_failed`` (the requirement of lowest yield), ``sensitivity``
        (Spearman ρ of each input with each output, margin and pass column, and the inputs
        ranked by |ρ| against the most-failed requirement's output, against ``worst_margin``
        and against ``meets_all``), ``outputs`` (statistics of each output), ``requirements``
        and ``tolerances``.
    """
    n = int(len(table))
    fail = table["failure"].astype(str)
    failed = fail != ""
    counts = fail[failed].str.slice(0, 160).value_counts()
    reqs = study.requirements
    yields = {}
    for col in [r.column for r in reqs] + ["meets_all"]:
        k = int(table[col].sum())
        lo, hi = wilson_interval(k, n, confidence) if n else (None, None)
        yields[col] = {"passed": k, "n": n, "yield": k / n if n else None, "ci": [lo, hi]}
    most_failed = min((r.column for r in reqs), key=lambda c: yields[c]["passed"]) if n else None
    mf_req = next((r for r in reqs if r.column == most_failed), None)
    names = {t.column: t.parameter for t in study.tolerances}
    data = table.join(margins(table, study))
    targets = (study.output_columns + [c for c in data.columns if c.startswith("margin_")] + ["worst_margin"]
               + [r.column for r in reqs] + ["meets_all"])
    rho = spearman_table(data, study.input_columns, targets)
    mf_target = None if mf_req is None else (mf_req.output or mf_req.column)
    ranking = {"worst_margin": _ranked(rho, "worst_margin", names), "meets_all": _ranked(rho, "meets_all", names)}
    if mf_target is not None:
        ranking["most_failed"] = {"requirement": most_failed, "target": mf_target,
                                  "ranked": _ranked(rho, mf_target, names)}
    stats = {}
    for c in study.output_columns:
        v = table[c].to_numpy(float)
        v = v[np.isfinite(v)]
        stats[c] = ({"count": int(v.size), "mean": float(v.mean()), "sd": float(v.std(ddof=1)) if v.size > 1 else None,
                     "min": float(v.min()), "p05": float(np.quantile(v, 0.05)), "median": float(np.median(v)),
                     "p95": float(np.quantile(v, 0.95)), "max": float(v.max())} if v.size else {"count": 0})
    return {
        "name": study.name, "fingerprint": study.fingerprint(), "flexmotion_version": __version__,
        "seed": int(study.seed), "n_items": int(study.n_items), "n_samples": n, "n_failures": int(failed.sum()),
        "failures": {str(k): int(v) for k, v in counts.head(10).items()},
        "confidence": confidence, "interval": "wilson",
        "yield": yields, "most_failed": most_failed,
        "sensitivity": {"method": "spearman", "rho": rho, "ranking": ranking},
        "outputs": stats,
        "requirements": [{"column": r.column, "output": r.output, "sense": r.sense, "limit": r.limit,
                          "unit": r.unit, "text": r.text} for r in reqs],
        "tolerances": [t.describe() for t in study.tolerances],
        "beta_nominal": study.case.beta,
    }


# --- the result ----------------------------------------------------------------------------------

@dataclass
class MonteCarloResult:
    """A finished Monte Carlo: the sample table and its summary (:func:`summarize`).

    Attributes
    ----------
    study : MonteCarloStudy
    table : pandas.DataFrame
        One row per sample (:attr:`MonteCarloStudy.columns`), sorted by sample.
    summary_data : dict
    """

    study: MonteCarloStudy
    table: object
    summary_data: dict = field(default_factory=dict)

    @classmethod
    def from_table(cls, table, study: MonteCarloStudy) -> MonteCarloResult:
        """The result of a table of rows (any order; sorted by sample here) of ``study``.

        Parameters
        ----------
        table : pandas.DataFrame
        study : MonteCarloStudy

        Returns
        -------
        MonteCarloResult
        """
        table = table.sort_values("sample", kind="stable").reset_index(drop=True)
        return cls(study, table, summarize(table, study))

    def summary(self) -> dict:
        """The summary as plain JSON types (what summary.json holds besides the input)."""
        return self.summary_data

    def to_frame(self):
        """The sample table (:class:`pandas.DataFrame`), with units in the column names."""
        return self.table

    def plot(self) -> dict:
        """The figures: name -> Figure (:func:`flexmotion.plots.montecarlo.montecarlo_figures`)."""
        from ..plots.montecarlo import montecarlo_figures
        return montecarlo_figures(self)

    def save(self, folder, run=None) -> list:
        """Write summary.json, report.md, the figures and, if the folder does not hold it yet,
        the table (montecarlo.parquet) into ``folder``, all or none
        (:func:`flexmotion.io.montecarlo_report.write_montecarlo_outputs`). ``run``: the
        run's record (default: one for this Python call). Returns the paths written."""
        from ..io.gantry_output import library_run
        from ..io.montecarlo_report import write_montecarlo_outputs
        run = library_run("MonteCarloResult.save", self.study.case.source) if run is None else run
        return write_montecarlo_outputs(self, folder, run)
