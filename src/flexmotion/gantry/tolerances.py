"""Manufacturing and assembly tolerances of a gantry: the parameters a tolerance Monte Carlo
may vary (:data:`PARAMETERS`), their distributions (:class:`Normal`, :class:`Uniform`) and the
checks that refuse a distribution able to produce an unphysical value.

A parameter is named as in the gantry file, with the axis counted from 1 where a quantity
has one per axis: ``beam.EI``, ``beam.mass_per_length``, ``beta``, ``head.mass``,
``head.position``, ``drive.stiffness``, ``drive.damping``, ``mismatch.gain_scale.1`` ...
(docs/gantry_montecarlo.md). Each parameter knows its unit, its column name in the sample
table, how to read its nominal value from a :class:`~flexmotion.gantry.case.GantryCase`, how
to apply a value (a new case by :func:`dataclasses.replace`; the servo gains stay those tuned
for the nominal machine, as on a built one) and its physical bounds.

``beta`` is the joint's rotational stiffness expressed as the stiffness ratio of the nominal
beam, k = 6 EI_nom β / l: the joints are parts of their own, so a stiffer beam does not make
them stiffer. The model's ratio is then β_eff = k l/(6 EI) = β EI_nom/EI
(:func:`effective_beta`).

Every draw maps one uniform number u ∈ (0, 1) through the inverse distribution function
(:meth:`Normal.value`, :meth:`Uniform.value`), so a truncated normal needs no rejection and a
sample's values depend on its uniform numbers alone.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from scipy.special import ndtr, ndtri

from ..errors import InputError
from .fe import GantryBeam

if TYPE_CHECKING:
    from .case import GantryCase

__all__ = ["MAX_TAIL_PROBABILITY", "MIN_KEPT_PROBABILITY", "PARAMETERS", "Normal", "Parameter", "Tolerance",
           "Uniform", "apply_values", "effective_beta", "make_tolerance", "parameter"]

# A normal without truncation may put at most this probability outside the physical bounds;
# it is then truncated at them (the distribution changes by at most this much).
MAX_TAIL_PROBABILITY = 1e-6
# A truncation must keep at least this probability of its normal (else the numbers are a typo).
MIN_KEPT_PROBABILITY = 1e-6


# --- distributions ---------------------------------------------------------------------------

@dataclass(frozen=True)
class Normal:
    """A normal distribution of mean ``mean`` and standard deviation ``sd`` (in the
    parameter's unit), truncated to [``low``, ``high``] (±inf: not truncated).

    Attributes
    ----------
    mean, sd : float
        Mean and standard deviation of the untruncated normal; sd >= 0 (0: always the mean).
    low, high : float
        Truncation bounds, low < high.
    """

    mean: float
    sd: float
    low: float = -math.inf
    high: float = math.inf

    def value(self, u: float) -> float:
        """The value at probability u ∈ (0, 1) of the truncated distribution:
        x = μ + σ Φ⁻¹(Φ(a) + u (Φ(b) − Φ(a))), a = (low − μ)/σ, b = (high − μ)/σ, computed on
        the mirrored side when the truncation lies in the upper tail (no loss of digits).

        Parameters
        ----------
        u : float
            Probability in (0, 1).

        Returns
        -------
        float
            The value, in [low, high].
        """
        if self.sd == 0:
            return float(self.mean)
        a, b = (self.low - self.mean) / self.sd, (self.high - self.mean) / self.sd
        if a > 0:       # the kept interval is in the upper tail: draw its mirror image
            z = -float(ndtri(ndtr(-a) - u * (ndtr(-a) - ndtr(-b))))
        else:
            z = float(ndtri(ndtr(a) + u * (ndtr(b) - ndtr(a))))
        return float(min(max(self.mean + self.sd * z, self.low), self.high))

    @property
    def kept_probability(self) -> float:
        """Φ(b) − Φ(a): the probability of the untruncated normal inside [low, high]."""
        if self.sd == 0:
            return 1.0 if self.low <= self.mean <= self.high else 0.0
        a, b = (self.low - self.mean) / self.sd, (self.high - self.mean) / self.sd
        return float(ndtr(-a) - ndtr(-b)) if a > 0 else float(ndtr(b) - ndtr(a))

    def describe(self) -> dict:
        """The distribution as plain JSON types (inf as None)."""
        fin = lambda v: v if math.isfinite(v) else None   # noqa: E731
        return {"distribution": "normal", "mean": self.mean, "sd": self.sd,
                "truncate": [fin(self.low), fin(self.high)]}


@dataclass(frozen=True)
class Uniform:
    """A uniform distribution on [``low``, ``high``] (in the parameter's unit), low < high."""

    low: float
    high: float

    def value(self, u: float) -> float:
        """low + u (high − low).

        Parameters
        ----------
        u : float
            Probability in (0, 1).

        Returns
        -------
        float
        """
        return float(self.low + u * (self.high - self.low))

    def describe(self) -> dict:
        """The distribution as plain JSON types."""
        return {"distribution": "uniform", "low": self.low, "high": self.high}


# --- parameters ------------------------------------------------------------------------------

@dataclass(frozen=True)
class Parameter:
    """One model parameter a tolerance may vary.

    Attributes
    ----------
    name : str
        Its name in the [tolerances] table (``beam.EI``).
    unit : str
        SI unit ("" for a pure number).
    column : str
        Its column in the sample table, unit in the name (``beam_EI_Nm2``).
    description : str
    nominal : callable
        case → the nominal value.
    apply : callable
        (case, value) → the case with this value.
    bounds : callable
        case → (lower, upper) physical bounds.
    open_lower : bool
        The lower bound itself is unphysical (a stiffness of 0): values must exceed it.
    needs : callable or None
        case → a reason the parameter cannot be varied in this case (None when it can).
    """

    name: str
    unit: str
    column: str
    description: str
    nominal: Callable
    apply: Callable
    bounds: Callable
    open_lower: bool = False
    needs: Callable | None = None


def _with_gantry(case: GantryCase, gantry) -> GantryCase:
    dyn = case.dynamics if case.dynamics is None else replace(case.dynamics, gantry=gantry)
    return replace(case, gantry=gantry, dynamics=dyn)


def _with_section(case: GantryCase, **fields) -> GantryCase:
    g = case.gantry
    beam = GantryBeam(g.beam.length, replace(g.beam.section, **fields))
    return _with_gantry(case, replace(g, beam=beam))


def _with_dynamics(case: GantryCase, **fields) -> GantryCase:
    return replace(case, dynamics=replace(case.dynamics, **fields))


def _with_drive(case: GantryCase, **fields) -> GantryCase:
    return _with_dynamics(case, drive=replace(case.dynamics.drive, **fields))


def _with_axis(case: GantryCase, field_name: str, axis: int, value: float) -> GantryCase:
    mm = case.dynamics.mismatch
    pair = list(getattr(mm, field_name))
    pair[axis] = value
    return _with_dynamics(case, mismatch=replace(mm, **{field_name: tuple(pair)}))


def _fixed_head(case: GantryCase) -> str | None:
    if case.dynamics is not None and case.dynamics.move.x is not None:
        return "the head moves along the beam in this file ([move.x]); head.position varies a fixed head only"
    return None


def _ball_screw(case: GantryCase) -> str | None:
    if case.dynamics is not None and case.dynamics.drive.kind != "ball_screw":
        return "the drive is direct (a linear motor): it has no screw stiffness or damping"
    return None


_POSITIVE = lambda case: (0.0, math.inf)          # noqa: E731
_NON_NEGATIVE = lambda case: (0.0, math.inf)      # noqa: E731
_ANY = lambda case: (-math.inf, math.inf)         # noqa: E731
# the servo gain factors of the file's [mismatch] (io/gantry_config.py): an axis with less
# than 0.1 % of its gains has no servo
_GAIN_SCALE = lambda case: (1e-3, 100.0)          # noqa: E731


def _axis_parameters() -> list[Parameter]:
    out = []
    specs = (("gain_scale", "", "gain_scale_{i}", "servo gain factor of axis {i} (its PID gains times it)",
              _GAIN_SCALE, True),
             ("friction_scale", "", "friction_scale_{i}", "friction factor of axis {i} (viscous, Coulomb, LM)",
              _NON_NEGATIVE, False),
             ("load_force", "N", "load_force_{i}_N", "constant force on carriage {i}, +y", _ANY, False),
             ("encoder_offset", "m", "encoder_offset_{i}_m", "offset of axis {i}'s feedback (reads y + offset)",
              _ANY, False),
             ("command_delay", "s", "command_delay_{i}_s", "delay of axis {i}'s command", _NON_NEGATIVE, False))
    for field_name, unit, column, text, bounds, open_lower in specs:
        for i in (1, 2):
            out.append(Parameter(
                f"mismatch.{field_name}.{i}", unit, column.format(i=i), text.format(i=i),
                nominal=lambda case, f=field_name, k=i - 1: float(getattr(case.dynamics.mismatch, f)[k]),
                apply=lambda case, v, f=field_name, k=i - 1: _with_axis(case, f, k, v),
                bounds=bounds, open_lower=open_lower))
    return out


_LIST = [
    Parameter("beam.EI", "N m^2", "beam_EI_Nm2", "bending stiffness of the X-beam",
              nominal=lambda case: case.gantry.EI, apply=lambda case, v: _with_section(case, EI=v),
              bounds=_POSITIVE, open_lower=True),
    Parameter("beam.mass_per_length", "kg/m", "beam_mass_per_length_kg_m", "mass per length of the X-beam",
              nominal=lambda case: case.gantry.beam.mass_per_length,
              apply=lambda case, v: _with_section(case, mass_per_length=v), bounds=_POSITIVE, open_lower=True),
    Parameter("beta", "", "beta", "joint rotational stiffness as the ratio k l/(6 EI) of the nominal beam",
              nominal=lambda case: case.beta, apply=lambda case, v: replace(case, beta=v), bounds=_NON_NEGATIVE),
    Parameter("head.mass", "kg", "head_mass_kg", "head mass",
              nominal=lambda case: case.gantry.head_mass,
              apply=lambda case, v: _with_gantry(case, replace(case.gantry, head_mass=v)), bounds=_NON_NEGATIVE),
    Parameter("head.position", "", "head_position", "fixed head position during the move, fraction of the length",
              nominal=lambda case: case.dynamics.move.head_xi,
              apply=lambda case, v: _with_dynamics(case, move=replace(case.dynamics.move, head_xi=v)),
              bounds=lambda case: tuple(case.gantry.travel), needs=_fixed_head),
    Parameter("drive.stiffness", "N/m", "drive_stiffness_N_m", "axial stiffness motor-carriage (ball screw)",
              nominal=lambda case: case.dynamics.drive.stiffness, apply=lambda case, v: _with_drive(case, stiffness=v),
              bounds=_POSITIVE, open_lower=True, needs=_ball_screw),
    Parameter("drive.damping", "N s/m", "drive_damping_Ns_m", "axial damping motor-carriage (ball screw)",
              nominal=lambda case: case.dynamics.drive.damping, apply=lambda case, v: _with_drive(case, damping=v),
              bounds=_NON_NEGATIVE, needs=_ball_screw),
] + _axis_parameters()

PARAMETERS: dict[str, Parameter] = {p.name: p for p in _LIST}


def parameter(name: str, key: str | None = None) -> Parameter:
    """The parameter called ``name``; an InputError naming ``key`` (default
    ``tolerances.<name>``) when there is none, with the nearest known name.

    Parameters
    ----------
    name : str
        A key of :data:`PARAMETERS` (``beam.EI``, ``mismatch.gain_scale.2``, ...).
    key : str, optional
        The key to name in the message.

    Returns
    -------
    Parameter
    """
    if name in PARAMETERS:
        return PARAMETERS[name]
    near = difflib.get_close_matches(name, PARAMETERS, n=1, cutoff=0.6)
    hint = f" (did you mean {near[0]}?)" if near else ""
    raise InputError(f"{key or 'tolerances.' + name}: unknown parameter{hint}; known: {', '.join(PARAMETERS)}")


@dataclass(frozen=True)
class Tolerance:
    """One parameter and its distribution (see the module docstring).

    Attributes
    ----------
    parameter : str
        A key of :data:`PARAMETERS`.
    distribution : Normal or Uniform
        In the parameter's unit, within its physical bounds.
    """

    parameter: str
    distribution: Normal | Uniform

    @property
    def spec(self) -> Parameter:
        """The :class:`Parameter`."""
        return parameter(self.parameter)

    @property
    def column(self) -> str:
        """Its column in the sample table."""
        return self.spec.column

    def value(self, u: float) -> float:
        """The parameter's value at probability u ∈ (0, 1).

        Parameters
        ----------
        u : float
            Probability in (0, 1).

        Returns
        -------
        float
        """
        return self.distribution.value(u)

    def describe(self) -> dict:
        """Parameter, unit, column and distribution as plain JSON types."""
        p = self.spec
        return {"parameter": p.name, "unit": p.unit, "column": p.column, **self.distribution.describe()}


def _fmt(v: float) -> str:
    return f"{v:.6g}"


def _param_name(key: str) -> str:
    """The parameter's name in a message key ``tolerances.<name>[.<field>]``."""
    name = key.removeprefix("tolerances.")
    for p in sorted(PARAMETERS, key=len, reverse=True):
        if name == p or name.startswith(p + "."):
            return p
    return name


def make_tolerance(name: str, spec: dict, case: GantryCase) -> Tolerance:
    """A :class:`Tolerance` from a [tolerances] entry, checked against the case; an
    InputError on one line naming the key (``tolerances.<name>.<field>``) otherwise.

    Parameters
    ----------
    name : str
        The parameter (a key of :data:`PARAMETERS`).
    spec : dict
        ``distribution`` ("normal" or "uniform"); a normal takes ``sd`` (absolute, in the
        parameter's unit) or ``relative_sd`` (times the nominal), an optional ``mean``
        (default the nominal) and ``truncate = [lo, hi]``; a uniform takes ``low`` and ``high``.
        Keys absent or None are not given. The syntax is checked by the loader
        (:mod:`flexmotion.io.gantry_config`); this checks the numbers against the physics.
    case : GantryCase
        The nominal case (its simulation setup and [dynamics] beta are needed).

    Returns
    -------
    Tolerance

    Raises
    ------
    InputError
        Unknown parameter; a parameter this case cannot vary; a relative sd on a zero nominal;
        a distribution that can leave the physical bounds (a normal putting more than
        :data:`MAX_TAIL_PROBABILITY` outside them needs a truncation inside them; a uniform
        or truncation must lie inside them); a truncation keeping almost nothing.
    """
    key = f"tolerances.{name}"
    p = parameter(name, key)
    if p.needs is not None and (why := p.needs(case)):
        raise InputError(f"{key}: {why}")
    nominal = float(p.nominal(case))
    bounds = tuple(float(b) for b in p.bounds(case))
    unit = f" {p.unit}" if p.unit else ""
    get = lambda k: spec.get(k)   # noqa: E731
    if spec.get("distribution") == "uniform":
        lo, hi = float(get("low")), float(get("high"))
        if not lo < hi:
            raise InputError(f"{key}.low: must be less than high (got low {_fmt(lo)}, high {_fmt(hi)})")
        _check_range(key, "low", "high", lo, hi, bounds, p.open_lower, p.unit)
        return Tolerance(name, Uniform(lo, hi))
    mean = nominal if get("mean") is None else float(get("mean"))
    if get("relative_sd") is not None:
        if nominal == 0:
            raise InputError(f"{key}.relative_sd: the nominal {name} is 0, so a relative spread is none; "
                             f"give sd{unit and ' [' + p.unit + ']'}")
        sd = float(get("relative_sd")) * abs(nominal)
    else:
        sd = float(get("sd"))
    if sd < 0:
        raise InputError(f"{key}.sd: must be >= 0 (got {_fmt(sd)})")
    lower, upper = bounds
    if get("truncate") is not None:
        lo, hi = (float(v) for v in get("truncate"))
        if not lo < hi:
            raise InputError(f"{key}.truncate: the lower end must be less than the upper "
                             f"(got [{_fmt(lo)}, {_fmt(hi)}])")
        _check_range(key, "truncate", "truncate", lo, hi, bounds, p.open_lower, p.unit)
        dist = Normal(mean, sd, lo, hi)
        if dist.kept_probability < MIN_KEPT_PROBABILITY:
            raise InputError(f"{key}.truncate: [{_fmt(lo)}, {_fmt(hi)}] keeps only {dist.kept_probability:.3g} of the "
                             f"normal's probability (mean {_fmt(mean)}, sd {_fmt(sd)}{unit})")
        return Tolerance(name, dist)
    if mean < lower or mean > upper or (p.open_lower and mean <= lower):
        raise InputError(f"{key}.mean: {_fmt(mean)}{unit} is outside the physical bounds of {name} "
                         f"[{_fmt(lower)}, {_fmt(upper)}]{unit}")
    if sd > 0:
        below = float(ndtr((lower - mean) / sd)) if math.isfinite(lower) else 0.0
        above = float(ndtr((mean - upper) / sd)) if math.isfinite(upper) else 0.0
        for prob, side, bound in ((below, "below", lower), (above, "above", upper)):
            if prob > MAX_TAIL_PROBABILITY:
                raise InputError(f"{key}: a normal of mean {_fmt(mean)} and sd {_fmt(sd)}{unit} puts a probability of "
                                 f"{prob:.3g} {side} {_fmt(bound)}{unit}, outside the physical bounds of {name}; "
                                 "give truncate = [lo, hi] within them, or a smaller spread")
    return Tolerance(name, Normal(mean, sd, lower, upper))


def _check_range(key: str, low_key: str, high_key: str, lo: float, hi: float, bounds, open_lower: bool,
                 unit: str) -> None:
    """InputError unless [lo, hi] lies within the physical bounds."""
    lower, upper = bounds
    name = _param_name(key)
    u = f" {unit}" if unit else ""
    if (lo <= lower) if open_lower else (lo < lower):
        raise InputError(f"{key}.{low_key}: {_fmt(lo)} is outside the physical bounds "
                         f"({name} must be {'>' if open_lower else '>='} {_fmt(lower)}{u})")
    if hi > upper:
        raise InputError(f"{key}.{high_key}: {_fmt(hi)} is outside the physical bounds "
                         f"({name} must be <= {_fmt(upper)}{u})")


def effective_beta(case: GantryCase, nominal_EI: float) -> float:
    """The model's stiffness ratio β_eff = β EI_nom/EI [-] of a sampled case whose ``beta``
    is the joint stiffness as a ratio of the nominal beam (module docstring; β = ∞ stays ∞).

    Parameters
    ----------
    case : GantryCase
        The sampled case.
    nominal_EI : float
        EI of the nominal beam [N m^2].

    Returns
    -------
    float
    """
    beta = float(case.beta)
    if math.isinf(beta) or case.gantry.EI == nominal_EI:
        return beta
    return beta * nominal_EI / case.gantry.EI


def apply_values(case: GantryCase, tolerances, values) -> GantryCase:
    """The case with each tolerance's parameter set to its value.

    Parameters
    ----------
    case : GantryCase
        The nominal case.
    tolerances : sequence of Tolerance
    values : sequence of float
        One value per tolerance, in its unit.

    Returns
    -------
    GantryCase
    """
    for tol, v in zip(tolerances, values, strict=True):
        case = tol.spec.apply(case, float(np.float64(v)))
    return case
