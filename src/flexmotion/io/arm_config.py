"""TOML configuration of a flexible arm (one [[links]] table per link, the columns of Kim &
Lee's Table 1) and the joint-torque CSV. SI units; unknown keys are errors."""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import Field, ValidationError, model_validator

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


class MoveConfig(Strict):
    """A straight tip move with the cycloidal profile, Eqs. (4.1)–(4.4)."""
    start: Annotated[list[Finite], Field(min_length=2, max_length=2)]
    end: Annotated[list[Finite], Field(min_length=2, max_length=2)]
    t0: NonNegative = 0.0
    duration: Positive = 1.0
    t_after: NonNegative = 1.0
    elbow_guess: list[Finite] | None = None
    dt: Positive = 0.002


class ArmConfig(Strict):
    title: str = "flexible arm"
    model: ModelConfig = ModelConfig()
    links: Annotated[list[LinkConfig], Field(min_length=1)]
    move: MoveConfig | None = None

    @model_validator(mode="after")
    def _lengths(self):
        n = len(self.links)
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


def load_torques(path: str | Path, n_joints: int) -> tuple[np.ndarray, np.ndarray]:
    """t [s] (strictly increasing) and τ [N·m] (n_t, N) from a CSV with columns t, tau1..tauN."""
    path = Path(path)
    text = read_text(path)
    numbered = [(n, r) for n, r in enumerate(csv.reader(text.splitlines()), start=1)
                if r and any(c.strip() for c in r)]
    if not numbered:
        raise InputError(f"{path}: empty torque file")
    header = [h.strip() for h in numbered[0][1]]
    dup = next((h for h in header if header.count(h) > 1), None)
    if dup is not None:
        raise InputError(f"{path}: duplicate column {dup!r}")
    need = ["t"] + [f"tau{i + 1}" for i in range(n_joints)]
    for name in need:
        if name not in header:
            raise InputError(f"{path}: column {name} is missing (need {', '.join(need)})")
    extra = [h for h in header if h not in need]
    if extra:
        raise InputError(f"{path}: unknown column {extra[0]!r}")
    idx = [header.index(nm) for nm in need]
    body = numbered[1:]
    if not body:
        raise InputError(f"{path}: no data rows")
    data = np.empty((len(body), len(need)))
    lines = np.array([n for n, _ in body])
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
    if t[0] < 0:
        raise InputError(f"{path}: line {lines[0]}, t: must be >= 0")
    return t, data[:, 1:]
