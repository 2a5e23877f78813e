"""TOML configuration of a flexible arm (one [[links]] table per link, the columns of Kim &
Lee's Table 1) and the joint-torque CSV. SI units; unknown keys are errors.

:func:`load_arm` reads a file into an :class:`~flexmotion.arm.case.ArmCase` of domain objects:
the configuration is validated and translated here and nowhere else.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
from pydantic import BeforeValidator, Field, ValidationError, model_validator

from ..arm.links import LinkSpec
from ..arm.model import ArmOptions
from ..arm.shooting import MAX_LEGS, MAX_STEPS
from .errors import InputError
from .limits import check_grid
from .schema import MASS_RATIO, Strict, bounded, describe, in_range, quantity, read_text, read_toml

__all__ = ["ArmConfig", "load_arm", "load_arm_config", "load_torques", "parse_arm_config"]

# The ranges (schema.py): the paper's links are 0.75 m of steel (A ~ 1e-4 m^2, I ~ 1e-10 m^4)
# with hubs and tips of 0.5-2 kg; industrial arms carry at most a few tonnes over a few metres.
MASS = (0.0, 1e4)              # kg: ten tonnes at one joint
INERTIA = (0.0, 1e4)           # kg m^2
ANGLE = (-1e3, 1e3)            # rad: 160 turns either way
COORDINATE = (-1e4, 1e4)       # m: a tip path point (the reach is checked against the links)
TIME = (0.0, 1e4)              # s: t0, t_after (~3 hours)
MOVE_TIME = (1e-3, 1e4)        # s: the duration of a move
Angles = list[bounded(*ANGLE)]


# The size of the symbolic model grows steeply with its coordinates (joints + modes): measured
# on the paper's links, building the equations took 2 s for 2 links of 10 modes, 46 s for 3 of
# 12 and 76 s for 8 of 4, and 2 links of 40 modes ran out of 24 GB. Beyond these the build
# would not finish, so they are refused.
MAX_LINKS = 8
MAX_LINK_MODES = 12
MAX_COORDINATES = 40


class LinkConfig(Strict):
    length: float = quantity("l", "m", 1e-3, 100.0)
    area: float = quantity("A", "m^2", 1e-10, 10.0)
    second_moment: float = quantity("I", "m^4", 1e-24, 10.0)
    density: float = quantity("rho", "kg/m^3", 0.1, 1e5)
    modulus: float = quantity("E", "Pa", 1e3, 1e13)
    hub_mass: float = quantity("hub mass at the joint", "kg", *MASS, 0.0)
    hub_inertia: float = quantity("hub rotary inertia", "kg m^2", *INERTIA, 0.0)
    tip_mass: float = quantity("tip mass", "kg", *MASS, 0.0)
    tip_inertia: float = quantity("tip rotary inertia", "kg m^2", *INERTIA, 0.0)
    elements: Annotated[int, Field(ge=1, le=500)] = 10
    modes: Annotated[int, Field(ge=0, le=MAX_LINK_MODES)] = Field(
        0, description=f"vibration modes kept for the link besides model.static_shapes, range [0, {MAX_LINK_MODES}]")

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
    rayleigh: Annotated[list[bounded(0.0, 1e6)], Field(min_length=2, max_length=2)] | None = Field(
        None, description="Rayleigh damping (alpha [1/s], beta [s]) of B_ee = alpha M_ee + beta K_ee, "
                          "each in [0, 1e+06]")

    @model_validator(mode="after")
    def _one(self):
        if self.rayleigh is not None and self.modal_ratio:
            raise ValueError("give modal_ratio or rayleigh, not both")
        return self


class ModelConfig(Strict):
    basis: Literal["loaded", "locked", "cantilever"] = "loaded"
    foreshortening: bool = True
    gravity: Annotated[list[bounded(-1e3, 1e3)], Field(min_length=2, max_length=2)] = Field(
        [0.0, 0.0], description=in_range("gravity in the plane of motion (x, y)", "m/s^2", -1e3, 1e3))
    q0: Angles | None = Field(None, description=in_range("initial joint angles", "rad", *ANGLE))
    damping: DampingConfig = DampingConfig()
    # static deflection shapes added to every link's modes (arm/links.py); by default ArmOptions'
    # (a tip force, a tip moment and a uniform load: docs/arm_basis.md); [] for modes alone
    static_shapes: Annotated[list[Literal["tip_force", "tip_moment", "uniform", "linear"]],
                             Field(max_length=4)] = Field(
        list(ArmOptions().static_shapes),
        description="loads whose static deflection shapes augment each link's basis: tip_force, tip_moment, "
                    "uniform (weight, translational acceleration), linear (angular acceleration)")

    @model_validator(mode="after")
    def _static_shapes(self):
        repeated = next((n for n in self.static_shapes if self.static_shapes.count(n) > 1), None)
        if repeated is not None:
            raise ValueError(f"static_shapes: {repeated!r} is given twice")
        return self


Point = Annotated[list[bounded(*COORDINATE)], Field(min_length=2, max_length=2)]


class MoveConfig(Strict):
    """The desired tip path: a straight line with the cycloidal profile, Eqs. (4.1)–(4.4), or a
    polyline (stopping at each via point) or a spline through via points; at rest before t0
    and after t0 + duration. The optimisation horizon is [0, t0 + duration + t_after]."""
    start: Point = Field(description=in_range("tip path start (x, y)", "m", *COORDINATE))
    end: Point = Field(description=in_range("tip path end (x, y)", "m", *COORDINATE))
    shape: Literal["line", "polyline", "spline"] = "line"
    via: list[Point] = Field([], max_length=1000,
                             description=in_range("via points (x, y), at most 1000", "m", *COORDINATE))
    t0: float = quantity("rest before the move", "s", *TIME, 0.0)
    duration: float = quantity("duration of the move", "s", *MOVE_TIME, 1.0)
    t_after: float = quantity("rest after the move", "s", *TIME, 1.0)
    elbow_guess: Angles | None = Field(None, description=in_range("joint angles picking the IK branch", "rad", *ANGLE))
    dt: float = quantity("output and torque sample step, at most duration/20 (the grid to t_end must fit in "
                         "memory, see io/limits.py)", "s", 0.0, MOVE_TIME[1] / 20, 0.002, lo_open=True)
    tip_angle: Annotated[list[bounded(*ANGLE)], Field(min_length=2, max_length=2)] | None = Field(
        None, description=in_range("tool angle (the last link's tip tangent) at the start and the end, a third "
                                   "task coordinate moving with the cycloidal profile (4.4)", "rad", *ANGLE))
    redundancy: Literal["minimum_norm"] | None = Field(
        None, description="resolution of an arm with more joints than task coordinates: the minimum-norm joint "
                          "velocity plus a posture term (trajectory.MinimumNorm)")
    posture_gain: float = quantity("rate of the posture term of the minimum-norm resolution", "1/s", 0.0, 1e3, 0.0)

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

    @property
    def n_task(self) -> int:
        """Task coordinates: the tip (2), and the tool angle (3) when ``tip_angle`` is given."""
        return 2 if self.tip_angle is None else 3

    def resolution(self):
        """The trajectory.MinimumNorm of ``redundancy``, or None."""
        from ..arm.trajectory import MinimumNorm
        return None if self.redundancy is None else MinimumNorm(self.posture_gain)

    def ik_guess(self, n_joints: int) -> list[float]:
        """``elbow_guess``, or 0 for the first joint and 0.5 rad for the others: a bent arm
        (the straight one is singular), picking the branch with positive relative angles."""
        return list(self.elbow_guess) if self.elbow_guess is not None else [0.0] + [0.5] * (n_joints - 1)

    def intervals(self, values_per_sample: int = 1) -> int:
        """Number of steps of :meth:`output_grid`, or an InputError naming move.dt when the
        grid of ``values_per_sample`` numbers a sample would not fit in memory (io/limits.py)."""
        n = check_grid("move.dt", self.t_end / self.dt - 1e-9, f"{self.dt:g} s over a {self.t_end:g} s horizon",
                       values_per_sample)
        return max(1, n)

    def output_grid(self) -> np.ndarray:
        """Uniform samples from 0 to t_end, with the step ``dt`` or just below it so that they
        divide the horizon evenly [s]."""
        return np.linspace(0.0, self.t_end, self.intervals() + 1)

    def path(self):
        """The tip path, with the tool angle (trajectory.OrientedPath) when ``tip_angle`` is given."""
        from ..arm.trajectory import OrientedPath, PolylinePath, SplinePath, StraightPath
        if self.shape == "line":
            path = StraightPath(self.start, self.end, self.t0, self.duration)
        else:
            cls = PolylinePath if self.shape == "polyline" else SplinePath
            path = cls([self.start, *self.via, self.end], self.t0, self.duration)
        return path if self.tip_angle is None else OrientedPath(path, *self.tip_angle)


def _as_list(value):
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return [value]
    if not isinstance(value, list):
        raise ValueError("must be a number or a list of numbers")
    return value


# A weight diagonal: one value for every entry, or one per entry. By Eq. (3.8) a weight is
# 1/(T tol^2): the tolerances' ranges below over horizons of 1 ms to 3e4 s give weights
# between 3e-17 and 1e21, inside WEIGHT.
WEIGHT = (1e-20, 1e24)
Diagonal = Annotated[list[bounded(*WEIGHT)], Field(min_length=1), BeforeValidator(_as_list)]
ITERATIONS = Annotated[int, Field(ge=1, le=10_000)]


class TolerancesConfig(Strict):
    """Eq. (3.8): weights from the largest allowed tip errors and joint-acceleration change."""
    position: float = quantity("largest allowed tip position error", "m", 1e-9, 1e3)
    velocity: float = quantity("largest allowed tip velocity error", "m/s", 1e-9, 1e3)
    acceleration: float = quantity("largest allowed joint acceleration change", "rad/s^2", 1e-6, 1e6)
    angle: float | None = quantity("largest allowed tool angle error (with move.tip_angle)", "rad", 1e-9, 10.0, None)
    angular_velocity: float | None = quantity("largest allowed tool angular velocity error (with move.tip_angle)",
                                              "rad/s", 1e-9, 1e3, None)


class DirectConfig(Strict):
    step: float | None = quantity("largest collocation interval; default from the dynamics (the grid must fit "
                                  "in memory, see io/limits.py)", "s", 0.0, 1e3, None, lo_open=True)
    compiled: bool = True
    tol: float = quantity("relative KKT stationarity (DirectSolver.solve)", "", 1e-14, 1.0, 1e-7)
    max_iter: ITERATIONS = 50


class ShootingConfig(Strict):
    step: float | None = quantity("RK4 step; default from the Hamiltonian's eigenvalues (at most "
                                  f"{MAX_STEPS} steps)", "s", 0.0, 1e3, None, lo_open=True)
    legs: Annotated[int, Field(ge=2, le=MAX_LEGS)] | None = Field(
        None, description=f"2 = the paper's midpoint matching, at most {MAX_LEGS}")
    continuation: bool = Field(True, description="climb the tracking weights if the problem as posed fails")
    tol: float = quantity("Newton tolerance on the matching conditions", "", 1e-15, 1.0, 1e-9)
    max_iter: ITERATIONS = 30


class VerifyConfig(Strict):
    pd_bandwidth_hz: float | None = quantity("joint PD loop bandwidth (default 2)", "Hz", 0.0, 1e4, None,
                                             lo_open=True)
    pd_damping: float | None = quantity("joint PD loop damping ratio (default 0.7)", "", 0.0, 100.0, None,
                                        lo_open=True)
    t_settle: float = quantity("simulate this long after the horizon", "s", 0.0, 1e3, 0.5)
    pd_loop: bool = Field(False, description="also simulate the torques with a joint PD loop around their joint "
                                             "trajectory (in the exact model it holds the reduced model's joint "
                                             "angles, which differ from the exact ones by ~5e-5 rad)")


class OCPConfig(Strict):
    """Inverse kinematics by optimal control, Eqs. (3.6)–(3.8): the weights A_p, A_v and B are
    given (a number for every diagonal entry, or one per entry) or set from [ocp.tolerances]."""
    position_weight: Diagonal | None = Field(None, description=in_range("A_p", "1/(m^2 s)", *WEIGHT))
    velocity_weight: Diagonal | None = Field(None, description=in_range("A_v", "s/m^2", *WEIGHT))
    control_weight: Diagonal | None = Field(None, description=in_range("B", "s^3/rad^2", *WEIGHT))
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

    def weights(self, n_joints: int, horizon_s: float, n_task: int = 2):
        """A_p, A_v (``n_task`` entries: the tip, and the tool angle) and B (``n_joints``)."""
        from ..arm.ocp import Weights
        if self.tolerances is not None:
            t = self.tolerances
            if n_task == 3 and (t.angle is None or t.angular_velocity is None):
                raise ValueError("ocp.tolerances.angle, ocp.tolerances.angular_velocity: required with move.tip_angle")
            if n_task == 2 and (t.angle is not None or t.angular_velocity is not None):
                raise ValueError("ocp.tolerances.angle: only with move.tip_angle (the tool angle as a task coordinate)")
            return Weights.from_tolerances(horizon_s, t.position, t.velocity, t.acceleration, n_joints,
                                           t.angle, t.angular_velocity)

        def diag(vals, n, name):
            vals = vals * n if len(vals) == 1 else vals
            if len(vals) != n:
                raise ValueError(f"ocp.{name}: {len(vals)} values for {n} entries")
            return tuple(float(v) for v in vals)
        return Weights(diag(self.position_weight, n_task, "position_weight"),
                       diag(self.velocity_weight, n_task, "velocity_weight"),
                       diag(self.control_weight, n_joints, "control_weight"))


class ArmConfig(Strict):
    title: str = "flexible arm"
    model: ModelConfig = ModelConfig()
    links: Annotated[list[LinkConfig], Field(min_length=1, max_length=MAX_LINKS)]
    move: MoveConfig | None = None
    ocp: OCPConfig | None = None

    @model_validator(mode="after")
    def _lengths(self):
        n = len(self.links)
        if not self.model.static_shapes:
            bare = next((i for i, lc in enumerate(self.links) if lc.modes == 0), None)
            if bare is not None:
                raise ValueError(f"links.{bare + 1}.modes: 0 modes and no model.static_shapes leave the link rigid "
                                 "(give modes >= 1 or static shapes)")
        coordinates = self.coordinates()
        if coordinates > MAX_COORDINATES:
            raise ValueError(f"links: {n} joints and {coordinates - n} modes and static shapes are {coordinates} "
                             "coordinates "
                             f"(at most {MAX_COORDINATES}: the equations of motion would take too long to build)")
        if self.move is not None:
            d = self.move.n_task
            if n < d:
                raise ValueError(f"move.tip_angle: {n} joints cannot set the tip and the tool angle ({d} task "
                                 "coordinates)")
            if n > d and self.move.redundancy is None:
                raise ValueError(f"move.redundancy: {n} joints and {d} task coordinates (the tip"
                                 f"{' and the tool angle' if d == 3 else ''}): the rigid IK of Eq. (3.1) is not "
                                 'unique; give move.tip_angle or redundancy = "minimum_norm"')
            if n == d and self.move.redundancy is not None:
                raise ValueError(f"move.redundancy: {n} joints and {d} task coordinates: the arm is not redundant")
        if self.ocp is not None:
            if self.move is None:
                raise ValueError("move: required with [ocp]")
            try:
                self.ocp.weights(n, self.move.t_end, self.move.n_task)
            except ValueError as exc:
                raise ValueError(str(exc)) from None
        if self.model.q0 is not None and len(self.model.q0) != n:
            raise ValueError(f"model.q0: {len(self.model.q0)} angles for {n} links")
        if self.move and self.move.elbow_guess is not None and len(self.move.elbow_guess) != n:
            raise ValueError(f"move.elbow_guess: {len(self.move.elbow_guess)} angles for {n} links")
        total = sum(lc.hub_mass + lc.density * lc.area * lc.length + lc.tip_mass for lc in self.links)
        for i, lc in enumerate(self.links):
            own = lc.density * lc.area * lc.length
            if own * MASS_RATIO < total:
                raise ValueError(f"links.{i + 1}: the link's own mass, {own:.3g} kg (density x area x length), is "
                                 f"less than 1/{MASS_RATIO:g} of the arm's {total:.3g} kg (its modes would lose "
                                 "their precision)")
        if self.move is not None:
            self.move.intervals(self.values_per_sample())
        return self

    def values_per_sample(self) -> int:
        """Numbers a sample of the output grid holds in ``arm solve`` (the largest user): q, q̇,
        q̈ and the state (5 per coordinate), τ, u and the rigid q_r*, q̇_r*, q̈_r* (5 per joint), the
        tip, its velocity and the desired ones (8), rounded up."""
        return 5 * self.coordinates() + 6 * len(self.links) + 12

    def coordinates(self) -> int:
        """Joints plus elastic coordinates at most: every link's modes and static shapes (a static
        shape already in the span of the modes is dropped by links.reduce_link)."""
        return sum(1 + lc.modes + len(self.model.static_shapes) for lc in self.links)

    def link_specs(self) -> list[LinkSpec]:
        return [lc.spec() for lc in self.links]

    def options(self) -> ArmOptions:
        d = self.model.damping
        return ArmOptions(basis=self.model.basis, foreshortening=self.model.foreshortening,
                          gravity=tuple(self.model.gravity), damping_ratio=d.modal_ratio,
                          rayleigh=None if d.rayleigh is None else tuple(d.rayleigh),
                          static_shapes=tuple(self.model.static_shapes))


def to_case(cfg: ArmConfig, source: str | None = None):
    """The :class:`~flexmotion.arm.case.ArmCase` of a validated configuration: the model built
    from [model] and [[links]], the move of [move] and the settings of [ocp] as domain objects."""
    from ..arm.case import ArmCase, Move, SolveSettings
    from ..arm.methods import DirectOptions, ShootingOptions
    from ..arm.model import ArmModel
    from ..arm.verify import VerifySettings
    model = ArmModel(cfg.link_specs(), cfg.options())
    n, mv = len(cfg.links), cfg.move
    move = settings = None
    if mv is not None:
        move = Move(mv.path(), mv.output_grid(), mv.ik_guess(n), mv.resolution())
    if cfg.ocp is not None:
        o = cfg.ocp
        settings = SolveSettings(
            weights=o.weights(n, mv.t_end, mv.n_task), method=o.method,
            options={"direct": DirectOptions(**o.direct.model_dump()),
                     "shooting": ShootingOptions(**o.shooting.model_dump())},
            tolerance_m=None if o.tolerances is None else o.tolerances.position,
            verify=VerifySettings(**o.verify.model_dump()))
    return ArmCase(model, cfg.title, move, None if cfg.model.q0 is None else tuple(cfg.model.q0), settings,
                   None if source is None else str(source))


def load_arm(path: str | Path):
    """Read, validate and translate an arm TOML file.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    flexmotion.arm.ArmCase
        The model, the move and the settings of the file.

    Raises
    ------
    InputError
        One line naming the file, the key and what is wrong.
    """
    return to_case(load_arm_config(path), str(path))


def parse_arm_config(data: dict, source: str = "config") -> ArmConfig:
    """Validate a parsed TOML mapping; raise :class:`InputError` naming the first bad key."""
    try:
        return ArmConfig.model_validate(data)
    except ValidationError as exc:
        raise InputError(f"{source}: {describe(exc.errors()[0], data)}") from None


def load_arm_config(path: str | Path) -> ArmConfig:
    """Read and validate an arm TOML file."""
    return parse_arm_config(read_toml(path), str(path))


def csv_rows(path: Path, what: str = "file") -> tuple[list[str], list[tuple[int, list[str]]]]:
    """The header and the numbered non-blank data rows of a CSV file; no duplicate columns.
    Comment lines (``#``) before the header are skipped, but one that marks the numbers as not
    to be used (an unconverged or non-finite solution, see writers.UNUSABLE_MARKS) is refused."""
    from .writers import UNUSABLE_MARKS
    lines = read_text(path).splitlines()
    first = 0
    while first < len(lines) and (not lines[first].strip() or lines[first].lstrip().startswith("#")):
        note = lines[first].strip().lstrip("#").strip()
        if note.startswith(UNUSABLE_MARKS):
            raise InputError(f"{path}: line {first + 1}: {note}; refusing the file (delete this line to use it anyway)")
        first += 1
    numbered = [(n, r) for n, r in enumerate(csv.reader(lines[first:]), start=first + 1)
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
    """t [s] (strictly increasing) and τ [N·m] (n_t, N) from a CSV with columns t_s,
    tau1_Nm..tauN_Nm (what arm rigid-torques writes) or, as written before, t, tau1..tauN."""
    path = Path(path)
    header, body = csv_rows(path, "torque file")
    units = "t_s" in header or any(h.endswith("_Nm") for h in header)
    need = ["t_s" if units else "t"] + [f"tau{i + 1}{'_Nm' if units else ''}" for i in range(n_joints)]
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
