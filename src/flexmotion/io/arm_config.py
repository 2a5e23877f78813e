"""TOML configuration of a flexible arm (one [[links]] table per link, the columns of Kim &
Lee's Table 1) and the joint-torque CSV. SI units; unknown keys are errors."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BeforeValidator, Field, ValidationError, model_validator

from ..arm.links import LinkSpec
from ..arm.model import ArmOptions
from .errors import InputError
from .schema import Finite, NonNegative, Positive, Strict, describe, read_text, read_toml

class LinkConfig(Strict):
    length: Positive = Field(description="l [m]")
    area: Positive = Field(description="A [m^2]")
    second_moment: Positive = Field(description="I [m^4]")
    density: Positive = Field(description="rho [kg/m^3]")
    modulus: Positive = Field(description="E [Pa]")
    hub_mass: NonNegative = 0.0
    hub_inertia: NonNegative = 0.0
    tip_mass: NonNegative = 0.0
    tip_inertia: NonNegative = 0.0
    elements: Annotated[int, Field(ge=1, le=500)] = 10
    modes: Annotated[int, Field(ge=1)] = 1

    @model_validator(mode="after")
    def _modes(self):
        if self.modes > 2 * self.elements:
            raise ValueError(f"modes = {self.modes} is more than the {2 * self.elements} the link's FE model has "
                             f"({self.elements} elements)")
        return self

    def spec(self) -> LinkSpec:
        return LinkSpec(self.length, self.area, self.second_moment, self.density, self.modulus,
                        self.hub_mass, self.hub_inertia, self.tip_mass, self.tip_inertia,
                        self.elements, self.modes)


class DampingConfig(Strict):
    modal_ratio: Annotated[float, Field(ge=0, lt=1, allow_inf_nan=False)] = 0.0
    rayleigh: Annotated[list[NonNegative], Field(min_length=2, max_length=2)] | None = None

    @model_validator(mode="after")
    def _one(self):
        if self.rayleigh is not None and self.modal_ratio:
            raise ValueError("give modal_ratio or rayleigh, not both")
        return self


class ModelConfig(Strict):
    basis: Literal["loaded", "locked", "cantilever"] = "loaded"
    foreshortening: bool = True
    gravity: Annotated[list[Finite], Field(min_length=2, max_length=2)] = [0.0, 0.0]
    q0: list[Finite] | None = Field(None, description="initial joint angles [rad]")
    damping: DampingConfig = DampingConfig()


Point = Annotated[list[Finite], Field(min_length=2, max_length=2)]


class MoveConfig(Strict):
    """The desired tip path: a straight line with the cycloidal profile, Eqs. (4.1)–(4.4), or a
    polyline (stopping at each via point) or a spline through via points; at rest before t0
    and after t0 + duration. The optimisation horizon is [0, t0 + duration + t_after]."""
    start: Point
    end: Point
    shape: Literal["line", "polyline", "spline"] = "line"
    via: list[Point] = []
    t0: NonNegative = 0.0
    duration: Positive = 1.0
    t_after: NonNegative = 1.0
    elbow_guess: list[Finite] | None = None
    dt: Positive = 0.002

    @model_validator(mode="after")
    def _via(self):
        if self.shape == "line" and self.via:
            raise ValueError("via: a line has no via points (use shape = \"polyline\" or \"spline\")")
        if self.shape != "line" and not self.via:
            raise ValueError(f"via: shape = \"{self.shape}\" needs at least one via point")
        if self.dt > self.duration / 20:
            raise ValueError(f"dt: {self.dt:g} s is too coarse for a {self.duration:g} s move "
                             f"(at most duration/20 = {self.duration / 20:g} s)")
        pts = np.array([self.start, *self.via, self.end])
        if np.any(np.linalg.norm(np.diff(pts, axis=0), axis=1) == 0):
            raise ValueError("via: two consecutive points of the path coincide")
        return self

    @property
    def t_end(self) -> float:
        return self.t0 + self.duration + self.t_after

    def ik_guess(self, n_joints: int) -> list[float]:
        """``elbow_guess``, or 0 for the first joint and 0.5 rad for the others: a bent arm
        (the straight one is singular), picking the branch with positive relative angles."""
        return list(self.elbow_guess) if self.elbow_guess is not None else [0.0] + [0.5] * (n_joints - 1)

    def output_grid(self) -> np.ndarray:
        """Uniform samples from 0 to t_end, with the step ``dt`` or just below it so that they
        divide the horizon evenly [s]."""
        n = max(1, int(np.ceil(self.t_end / self.dt - 1e-9)))
        return np.linspace(0.0, self.t_end, n + 1)

    def path(self):
        from ..arm.trajectory import PolylinePath, SplinePath, StraightPath
        if self.shape == "line":
            return StraightPath(self.start, self.end, self.t0, self.duration)
        cls = PolylinePath if self.shape == "polyline" else SplinePath
        return cls([self.start, *self.via, self.end], self.t0, self.duration)


def _as_list(value):
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return [value]
    if not isinstance(value, list):
        raise ValueError("must be a number or a list of numbers")
    return value


# a diagonal: one value for every entry, or one per entry
Diagonal = Annotated[list[Positive], Field(min_length=1), BeforeValidator(_as_list)]


class TolerancesConfig(Strict):
    """Eq. (3.8): weights from the largest allowed tip errors and joint-acceleration change."""
    position: Positive = Field(description="largest allowed tip position error [m]")
    velocity: Positive = Field(description="largest allowed tip velocity error [m/s]")
    acceleration: Positive = Field(description="largest allowed joint acceleration change [rad/s^2]")


class DirectConfig(Strict):
    step: Positive | None = Field(None, description="largest collocation interval [s]; default from the dynamics")
    compiled: bool = True
    tol: Positive = Field(1e-7, description="relative KKT stationarity (DirectSolver.solve)")
    max_iter: Annotated[int, Field(ge=1)] = 50


class ShootingConfig(Strict):
    step: Positive | None = Field(None, description="RK4 step [s]; default from the Hamiltonian's eigenvalues")
    legs: Annotated[int, Field(ge=2)] | None = Field(None, description="2 = the paper's midpoint matching")
    continuation: bool = Field(True, description="climb the tracking weights if the problem as posed fails")
    tol: Positive = 1e-9
    max_iter: Annotated[int, Field(ge=1)] = 30


class VerifyConfig(Strict):
    pd_bandwidth_hz: Positive | None = Field(None, description="joint PD loop bandwidth [Hz] (default 2)")
    pd_damping: Positive | None = Field(None, description="joint PD loop damping ratio (default 0.7)")
    t_settle: NonNegative = Field(0.5, description="simulate this long after the horizon [s]")


class OCPConfig(Strict):
    """Inverse kinematics by optimal control, Eqs. (3.6)–(3.8): the weights A_p, A_v and B are
    given (a number for every diagonal entry, or one per entry) or set from [ocp.tolerances]."""
    position_weight: Diagonal | None = Field(None, description="A_p [1/(m^2 s)]")
    velocity_weight: Diagonal | None = Field(None, description="A_v [s/m^2]")
    control_weight: Diagonal | None = Field(None, description="B [s^3/rad^2]")
    tolerances: TolerancesConfig | None = None
    method: Literal["direct", "shooting"] = "direct"
    direct: DirectConfig = DirectConfig()
    shooting: ShootingConfig = ShootingConfig()
    verify: VerifyConfig = VerifyConfig()

    @model_validator(mode="after")
    def _weights(self):
        given = [self.position_weight, self.velocity_weight, self.control_weight]
        if self.tolerances is not None and any(w is not None for w in given):
            raise ValueError("give the weights or [ocp.tolerances], not both")
        if self.tolerances is None and any(w is None for w in given):
            missing = [n for n, w in zip(("position_weight", "velocity_weight", "control_weight"), given) if w is None]
            raise ValueError(f"{missing[0]}: required (or give [ocp.tolerances])")
        return self

    def weights(self, n_joints: int, horizon_s: float):
        from ..arm.ocp import Weights
        if self.tolerances is not None:
            t = self.tolerances
            return Weights.from_tolerances(horizon_s, t.position, t.velocity, t.acceleration, n_joints)

        def diag(vals, n, name):
            vals = vals * n if len(vals) == 1 else vals
            if len(vals) != n:
                raise ValueError(f"ocp.{name}: {len(vals)} values for {n} entries")
            return tuple(float(v) for v in vals)
        return Weights(diag(self.position_weight, 2, "position_weight"), diag(self.velocity_weight, 2, "velocity_weight"),
                       diag(self.control_weight, n_joints, "control_weight"))


class ArmConfig(Strict):
    title: str = "flexible arm"
    model: ModelConfig = ModelConfig()
    links: Annotated[list[LinkConfig], Field(min_length=1)]
    move: MoveConfig | None = None
    ocp: OCPConfig | None = None

    @model_validator(mode="after")
    def _lengths(self):
        n = len(self.links)
        if self.ocp is not None:
            if self.move is None:
                raise ValueError("move: required with [ocp]")
            try:
                self.ocp.weights(n, self.move.t_end)
            except ValueError as exc:
                raise ValueError(str(exc)) from None
        if self.model.q0 is not None and len(self.model.q0) != n:
            raise ValueError(f"model.q0: {len(self.model.q0)} angles for {n} links")
        if self.move and self.move.elbow_guess is not None and len(self.move.elbow_guess) != n:
            raise ValueError(f"move.elbow_guess: {len(self.move.elbow_guess)} angles for {n} links")
        return self

    def link_specs(self) -> list[LinkSpec]:
        return [lc.spec() for lc in self.links]

    def options(self) -> ArmOptions:
        d = self.model.damping
        return ArmOptions(basis=self.model.basis, foreshortening=self.model.foreshortening,
                          gravity=tuple(self.model.gravity), damping_ratio=d.modal_ratio,
                          rayleigh=None if d.rayleigh is None else tuple(d.rayleigh))


def load_arm_config(path: str | Path) -> ArmConfig:
    """Read and validate an arm TOML file."""
    try:
        return ArmConfig.model_validate(read_toml(path))
    except ValidationError as exc:
        raise InputError(f"{path}: {describe(exc.errors()[0])}") from None


def csv_rows(path: Path, what: str = "file") -> tuple[list[str], list[tuple[int, list[str]]]]:
    """The header and the numbered non-blank data rows of a CSV file; no duplicate columns."""
    text = read_text(path)
    numbered = [(n, r) for n, r in enumerate(csv.reader(text.splitlines()), start=1)
                if r and any(c.strip() for c in r)]
    if not numbered:
        raise InputError(f"{path}: empty {what}")
    header = [h.strip() for h in numbered[0][1]]
    dup = next((h for h in header if header.count(h) > 1), None)
    if dup is not None:
        raise InputError(f"{path}: duplicate column {dup!r}")
    return header, numbered[1:]


def numeric_columns(path: Path, header: list[str], body, need: list[str]) -> tuple[np.ndarray, list[int]]:
    """The columns ``need`` (the first is t, strictly increasing) of the rows ``body`` as floats
    (n_rows, len(need)), and the rows' line numbers; one-line errors naming line and column."""
    if not body:
        raise InputError(f"{path}: no data rows")
    idx = [header.index(nm) for nm in need]
    data = np.empty((len(body), len(need)))
    lines = [n for n, _ in body]
    for k, (line, row) in enumerate(body):
        if len(row) != len(header):
            raise InputError(f"{path}: line {line}: {len(row)} fields, expected {len(header)}")
        for j, c in enumerate(idx):
            try:
                v = float(row[c])
            except ValueError:
                raise InputError(f"{path}: line {line}, {need[j]}: not a number ({row[c].strip()!r})") from None
            if not math.isfinite(v):
                raise InputError(f"{path}: line {line}, {need[j]}: not finite ({row[c].strip()})")
            data[k, j] = v
    t = data[:, 0]
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        k = bad[0] + 1
        raise InputError(f"{path}: line {lines[k]}, t: not increasing ({t[k]:g} after {t[k - 1]:g})")
    return data, lines


def load_torques(path: str | Path, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """t [s] (strictly increasing) and τ [N·m] (n_t, N) from a CSV with columns t, tau1..tauN."""
    path = Path(path)
    header, body = csv_rows(path, "torque file")
    need = ["t"] + [f"tau{i + 1}" for i in range(n_joints)]
    for name in need:
        if name not in header:
            raise InputError(f"{path}: column {name} is missing (need {', '.join(need)})")
    extra = [h for h in header if h not in need]
    if extra:
        raise InputError(f"{path}: unknown column {extra[0]!r}")
    data, lines = numeric_columns(path, header, body, need)
    if data[0, 0] < 0:
        raise InputError(f"{path}: line {lines[0]}, t: must be >= 0")
    return data[:, 0], data[:, 1:]
