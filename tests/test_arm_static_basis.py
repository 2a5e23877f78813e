"""Static shapes in the links' bases (arm/links.py, ``static_shapes``): the reduced link's
Galerkin statics against the FE model of the beam core and Euler–Bernoulli closed forms, the
orthogonality and the rank-revealing drop of the combined basis, its Ritz frequencies against
the FE ones (Rayleigh–Ritz from above, Kato–Temple from below), and the whole arm's linear
statics under gravity with and without the shapes."""

import dataclasses
import itertools
import math

import numpy as np
import pytest
from test_arm_model import LINK1, LINK2

from flexmotion.arm.links import RECOMMENDED_STATIC_SHAPES, STATIC_LOADS, outboard_load, reduce_link
from flexmotion.arm.model import ArmModel, ArmOptions
from flexmotion.beam import BeamModel, Section, elements
from flexmotion.io.arm_config import parse_arm_config
from flexmotion.io.errors import InputError

# Load magnitudes (SI): tip force P [N], tip moment M [N·m], uniform q [N/m], linear q0 x/l [N/m]
P, MOM, Q, Q0 = -3.0, 0.7, -9.2, 5.5
TIGHT = 1e-10


def closed_form(spec, loads: dict) -> tuple[float, float]:
    """Euler–Bernoulli cantilever (clamped at x = 0): tip deflection [m] and slope [rad] under
    the loads {name: magnitude}, superposed."""
    l, EI = spec.length, spec.EI
    per_unit = {"tip_force": (l**3 / (3 * EI), l**2 / (2 * EI)), "tip_moment": (l**2 / (2 * EI), l / EI),
                "uniform": (l**4 / (8 * EI), l**3 / (6 * EI)), "linear": (11 * l**4 / (120 * EI), l**3 / (8 * EI))}
    w = sum(v * per_unit[k][0] for k, v in loads.items())
    t = sum(v * per_unit[k][1] for k, v in loads.items())
    return w, t


def linear_load_vector(asm, length: float, q0: float) -> np.ndarray:
    """Consistent nodal loads of q0 x/l by 5-point Gauss quadrature of ∫N q (exact: degree 4),
    built here independently of links.static_loads."""
    g, wg = np.polynomial.legendre.leggauss(5)
    s = (g + 1) / 2
    f = np.zeros(asm.K.shape[0])
    for e in range(asm.nodes.size - 1):
        L = asm.nodes[e + 1] - asm.nodes[e]
        x = asm.nodes[e] + s * L
        N = elements.shape_functions(s, np.full(s.size, L), 0)
        np.add.at(f, asm.elem_dofs[e], (N * (q0 * x / length * wg / 2 * L)[:, None]).sum(axis=0))
    return f


def fe_reference(spec, loads: dict):
    """The link's FE model clamped at x = 0 (beam core) under the loads: its assembled load
    vector and the static tip deflection and slope."""
    l = spec.length
    fe = BeamModel(l, Section(spec.EI, spec.mass_per_length), spec.n_elements).clamp(0.0)
    fe.point_load(l, force=loads.get("tip_force", 0.0), moment=loads.get("tip_moment", 0.0))
    if "uniform" in loads:
        fe.distributed_load(loads["uniform"])
    asm = fe.assemble()
    f = asm.f + (linear_load_vector(asm, l, loads["linear"]) if "linear" in loads else 0.0)
    if "linear" not in loads:
        st = fe.static()
        return f, float(st.deflection(l)[0]), float(st.slope(l)[0])
    free = np.setdiff1d(np.arange(f.size), list(asm.fixed))
    u = np.zeros(f.size)
    u[free] = np.linalg.solve(asm.K[np.ix_(free, free)], f[free])
    tip = asm.node_dofs[-1]
    return f, float(u[tip[0]]), float(u[tip[1]])


def galerkin_tip(lm, f: np.ndarray) -> tuple[float, float]:
    """Reduced statics K_r e = Φᵀ F, then the tip deflection and slope of w = Φ e."""
    Phi = lm.modal.shapes * lm.scale
    e = np.linalg.solve(lm.K, Phi.T @ f)
    return float(lm.tip_deflection @ e), float(lm.tip_slope @ e)


MAGNITUDE = {"tip_force": P, "tip_moment": MOM, "uniform": Q, "linear": Q0}
COMBINATIONS = [(n,) for n in STATIC_LOADS] + [c for c in itertools.combinations(STATIC_LOADS, 2)] + [STATIC_LOADS]


@pytest.mark.parametrize("n_modes", [0, 1])
@pytest.mark.parametrize("loads", COMBINATIONS, ids=lambda c: "+".join(c))
def test_reduced_link_statics_are_the_fe_and_closed_form_statics(loads, n_modes):
    """Smallest basis (0 or 1 modes plus the shapes of exactly the loads applied)."""
    spec = dataclasses.replace(LINK1, n_modes=n_modes)
    lm = reduce_link(spec, "loaded", outboard_load([LINK1, LINK2], 0), loads)
    assert lm.static_shapes == tuple(loads) and lm.n_vibration_modes == n_modes
    assert lm.scale.size == n_modes + len(loads)
    applied = {k: MAGNITUDE[k] for k in loads}
    f, w_fe, t_fe = fe_reference(spec, applied)
    w_cf, t_cf = closed_form(spec, applied)
    w, t = galerkin_tip(lm, f)
    assert w == pytest.approx(w_fe, rel=TIGHT) and t == pytest.approx(t_fe, rel=TIGHT)
    assert w == pytest.approx(w_cf, rel=TIGHT) and t == pytest.approx(t_cf, rel=TIGHT)
    assert w_fe == pytest.approx(w_cf, rel=TIGHT) and t_fe == pytest.approx(t_cf, rel=TIGHT)


def test_tip_force_and_moment_shapes_make_the_tip_exact_for_any_load():
    """Maxwell–Betti: the Galerkin error is K-orthogonal to the basis, so the tip deflection
    (the work of a unit tip force) and slope (of a unit tip moment) are exact for every load
    once those two shapes are in the basis; the interior deflection is not."""
    spec = dataclasses.replace(LINK2, n_modes=0)
    lm = reduce_link(spec, "loaded", outboard_load([LINK1, LINK2], 1), ("tip_moment", "tip_force"))
    assert lm.static_shapes == ("tip_force", "tip_moment")   # canonical order
    for name in ("uniform", "linear"):
        f, w_fe, t_fe = fe_reference(spec, {name: MAGNITUDE[name]})
        w, t = galerkin_tip(lm, f)
        assert w == pytest.approx(w_fe, rel=TIGHT) and t == pytest.approx(t_fe, rel=TIGHT)


def test_without_static_shapes_the_modes_miss_the_statics():
    spec = dataclasses.replace(LINK1, n_modes=2)
    lm = reduce_link(spec, "loaded", outboard_load([LINK1, LINK2], 0))
    assert lm.static_shapes == () and lm.n_vibration_modes == 2
    for name in STATIC_LOADS:
        f, w_fe, t_fe = fe_reference(spec, {name: MAGNITUDE[name]})
        _, t = galerkin_tip(lm, f)
        assert abs(t / t_fe - 1) > 1e-4


@pytest.mark.parametrize("basis", ["loaded", "locked", "cantilever"])
def test_combined_basis_is_orthogonal_and_keeps_the_modes(basis):
    links = [LINK1, LINK2]
    spec = dataclasses.replace(LINK1, n_modes=2)
    plain = reduce_link(spec, basis, outboard_load(links, 0, basis))
    aug = reduce_link(spec, basis, outboard_load(links, 0, basis), STATIC_LOADS)
    Phi = aug.modal.shapes * aug.scale
    Mr = Phi.T @ aug.modal.assembly.M @ Phi
    for A in (Mr, aug.K):
        d = np.sqrt(np.diag(A))
        assert np.abs(A / np.outer(d, d) - np.eye(A.shape[0])).max() < 1e-10
    # the kept modes are the plain basis's, the added frequencies above them
    assert np.array_equal(aug.modal.shapes[:, :2], plain.modal.shapes)
    assert np.array_equal(aug.scale[:2], plain.scale)
    assert np.array_equal(aug.basis_frequencies_hz[:2], plain.basis_frequencies_hz)
    assert np.all(np.diff(aug.basis_frequencies_hz) > 0)
    # unit largest nodal deflection, positive at the tip
    w = aug._field(aug.modal.assembly.nodes, 0)
    assert np.abs(w).max(axis=0) == pytest.approx(np.ones(6), rel=1e-12) and np.all(aug.tip_deflection > 0)


@pytest.mark.parametrize("n_modes", [12, 19, 20])
def test_shapes_in_the_span_of_many_modes_are_dropped(n_modes):
    """On 10 elements (20 DOFs) the shapes are (numerically) in the span of many modes: they are
    dropped rather than made a singular basis; at 20 modes every one is."""
    spec = dataclasses.replace(LINK1, n_modes=n_modes)
    lm = reduce_link(spec, "loaded", outboard_load([LINK1, LINK2], 0), STATIC_LOADS)
    assert set(lm.static_shapes) | set(lm.static_shapes_dropped) == set(STATIC_LOADS)
    assert lm.scale.size == n_modes + len(lm.static_shapes) <= 2 * spec.n_elements
    if n_modes == 20:
        assert lm.static_shapes == ()
    Phi = lm.modal.shapes * lm.scale
    assert np.linalg.cond(Phi.T @ lm.modal.assembly.M @ Phi) < 1e3
    assert np.linalg.cond(lm.Mphi) < 1e3 * np.linalg.cond(Phi.T @ lm.modal.assembly.M @ Phi)


@pytest.mark.parametrize("n_modes,loads", [(0, STATIC_LOADS), (0, ("tip_force", "tip_moment", "uniform")),
                                           (1, STATIC_LOADS), (2, ("tip_force", "tip_moment", "uniform"))])
def test_ritz_frequencies_bound_the_fe_frequencies(n_modes, loads):
    """Rayleigh–Ritz: the basis's j-th frequency is at or above the FE model's j-th (same mesh,
    same tip loading), ω̃_j² ≥ λ_j. Kato–Temple gives the tolerance from below: with the
    residual r = Kφ − ω̃²Mφ of the mass-normalised vector and ε² = rᵀM⁻¹r, as long as
    ω̃_j² < λ_{j+1}, λ_j ≥ ω̃_j² − ε²/(λ_{j+1} − ω̃_j²). For the kept modes ε ≈ 0: equal."""
    links = [LINK1, LINK2]
    spec = dataclasses.replace(LINK1, n_modes=n_modes)
    load = outboard_load(links, 0)
    lm = reduce_link(spec, "loaded", load, loads)
    fe = BeamModel(spec.length, Section(spec.EI, spec.mass_per_length), spec.n_elements).clamp(0.0)
    fe.point_mass(spec.length, *load)
    k = lm.scale.size
    lam = fe.modes(k + 1).omega ** 2
    asm = fe.assemble()
    free = np.setdiff1d(np.arange(asm.K.shape[0]), list(asm.fixed))
    K, M = asm.K[np.ix_(free, free)], asm.M[np.ix_(free, free)]
    theta = (2 * np.pi * lm.basis_frequencies_hz) ** 2
    checked = 0
    for j in range(k):
        y = lm.modal.shapes[free, j]
        assert y @ M @ y == pytest.approx(1.0, rel=1e-12)
        assert theta[j] >= lam[j] * (1 - 1e-12)
        if theta[j] < lam[j + 1]:
            r = K @ y - theta[j] * (M @ y)
            eps2 = r @ np.linalg.solve(M, r)
            assert theta[j] - lam[j] <= eps2 / (lam[j + 1] - theta[j]) + 1e-11 * lam[j]
            checked += 1
    assert checked >= min(k, 2)
    if n_modes:
        assert theta[:n_modes] == pytest.approx(lam[:n_modes], rel=1e-11)
    # the static shapes alone (no mode) already give the fundamental to 0.1 %
    assert theta[0] == pytest.approx(lam[0], rel=1e-3)


def _arm_tip_deflections(arm, qr, tol=1e-15):
    qe = arm.static_equilibrium(np.asarray(qr, float), tol=tol)
    out, o = [], 0
    for lm in arm.reduced:
        k = lm.scale.size
        out.append((float(lm.tip_deflection @ qe[o:o + k]), float(lm.tip_slope @ qe[o:o + k])))
        o += k
    return out


@pytest.mark.parametrize("n_modes", [0, 1])
def test_one_link_arm_under_gravity_has_the_linear_statics(n_modes):
    """One link, joint held at 0.3 rad in a vertical plane, foreshortening off: the link's
    frame does not turn as it bends, so the statics are linear for any gravity."""
    g, q1 = 9.81, 0.3
    spec = dataclasses.replace(LINK1, n_modes=n_modes)
    shapes = ("tip_force", "uniform")
    arm = ArmModel([spec], ArmOptions(foreshortening=False, gravity=(0.0, -g), static_shapes=shapes))
    assert arm.n_elastic == n_modes + 2
    gn = -g * math.cos(q1)          # gravity across the link
    loads = {"tip_force": spec.tip_mass * gn, "uniform": spec.mass_per_length * gn}
    (w, t), = _arm_tip_deflections(arm, [q1])
    w_cf, t_cf = closed_form(spec, loads)
    _, w_fe, t_fe = fe_reference(spec, loads)
    assert w == pytest.approx(w_cf, rel=1e-9) and t == pytest.approx(t_cf, rel=1e-9)
    assert w == pytest.approx(w_fe, rel=1e-9) and t == pytest.approx(t_fe, rel=1e-9)
    plain = ArmModel([dataclasses.replace(LINK1, n_modes=1)],
                     ArmOptions(static_shapes=(), foreshortening=False, gravity=(0.0, -g)))
    (w0, t0), = _arm_tip_deflections(plain, [q1])
    assert abs(w0 / w_cf - 1) > 1e-4 and abs(t0 / t_cf - 1) > 1e-4


@pytest.mark.parametrize("n_modes", [0, 1])
def test_two_link_arm_under_gravity_has_the_linear_statics(n_modes):
    """Two links held straight out in a vertical plane, foreshortening off. Link 1 carries its
    weight, the outboard weight at its tip and that weight's moment; link 2 its own weight and
    tip mass. Link 2 turns with link 1's tip slope δ, which changes its loads by O(δ²): a small
    gravity (δ = 3.2e-6 rad; 2.6e-10 relative from δ² at 1e-3 m/s², δ = 3.2e-5) keeps that
    near 1e-12 relative."""
    g = 1e-4
    a, b = (dataclasses.replace(s, n_modes=n_modes) for s in (LINK1, LINK2))
    shapes = ("tip_force", "tip_moment", "uniform")
    arm = ArmModel([a, b], ArmOptions(foreshortening=False, gravity=(0.0, -g), static_shapes=shapes))
    assert arm.n_modes == [n_modes + 3, n_modes + 3]
    outboard = b.hub_mass + b.mass_per_length * b.length + b.tip_mass
    loads1 = {"tip_force": -(a.tip_mass + outboard) * g, "uniform": -a.mass_per_length * g,
              "tip_moment": -g * (b.mass_per_length * b.length**2 / 2 + b.tip_mass * b.length)}
    loads2 = {"tip_force": -b.tip_mass * g, "uniform": -b.mass_per_length * g}
    got = _arm_tip_deflections(arm, [0.0, 0.0])
    for (w, t), spec, loads in zip(got, (a, b), (loads1, loads2)):
        w_cf, t_cf = closed_form(spec, loads)
        _, w_fe, t_fe = fe_reference(spec, loads)
        assert w == pytest.approx(w_cf, rel=1e-9) and t == pytest.approx(t_cf, rel=1e-9)
        assert w == pytest.approx(w_fe, rel=1e-9) and t == pytest.approx(t_fe, rel=1e-9)
    plain = ArmModel([LINK1, LINK2], ArmOptions(static_shapes=(), foreshortening=False, gravity=(0.0, -g)))  # 2+1 modes
    for (w0, t0), spec, loads in zip(_arm_tip_deflections(plain, [0.0, 0.0]), (a, b), (loads1, loads2)):
        w_cf, t_cf = closed_form(spec, loads)
        assert abs(w0 / w_cf - 1) > 1e-4 and abs(t0 / t_cf - 1) > 1e-4


def test_options_and_configuration():
    assert ArmOptions().static_shapes == RECOMMENDED_STATIC_SHAPES      # the default: the configuration's
    assert ArmOptions(static_shapes=("uniform", "tip_force")).static_shapes == ("tip_force", "uniform")
    assert ArmOptions(static_shapes="tip_moment, linear").static_shapes == ("tip_moment", "linear")
    for bad in (("weight",), ("tip_force", "tip_force")):
        with pytest.raises(ValueError, match="static shapes"):
            ArmOptions(static_shapes=bad)
    with pytest.raises(ValueError, match="at least one mode or static shape"):
        reduce_link(dataclasses.replace(LINK1, n_modes=0))
    data = {"links": [{"length": 0.75, "area": 1.2e-4, "second_moment": 1.6e-10, "density": 7800.0,
                       "modulus": 2.1e11, "modes": 2}]}
    cfg = parse_arm_config({**data, "model": {"static_shapes": ["tip_moment", "uniform", "tip_force"]}})
    assert cfg.options().static_shapes == ("tip_force", "tip_moment", "uniform")
    # the configuration's default is the recommended set (docs/arm_basis.md); [] gives modes alone
    assert parse_arm_config(data).options().static_shapes == RECOMMENDED_STATIC_SHAPES
    assert parse_arm_config({**data, "model": {"static_shapes": []}}).options().static_shapes == ()
    with pytest.raises(InputError, match=r"model\.static_shapes.*'tip_force', 'tip_moment', 'uniform' or 'linear'"):
        parse_arm_config({**data, "model": {"static_shapes": ["tip_force", "weight"]}})
    with pytest.raises(InputError, match="static_shapes: 'uniform' is given twice"):
        parse_arm_config({**data, "model": {"static_shapes": ["uniform", "uniform"]}})
