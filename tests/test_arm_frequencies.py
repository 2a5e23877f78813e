"""Natural frequencies of the linearised arm (stretched straight, at rest) against a fine FE
model of the whole arm built with the beam core: joints locked (one stepped cantilever) and
joints free (pinned base with the hub inertia, a hinge at the elbow)."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg
from test_arm_model import LINK1, LINK2

from flexmotion.arm.model import ArmModel, ArmOptions
from flexmotion.beam import BeamModel, Section


def whole_arm_fe(joints_free: bool, n_elements: int = 300, n_modes: int = 3) -> np.ndarray:
    a, b = LINK1, LINK2
    fe = BeamModel(a.length + b.length, Section(a.EI, a.mass_per_length), n_elements)
    fe.change_section(a.length, Section(b.EI, b.mass_per_length))
    if joints_free:
        fe.pin(0.0).point_mass(0.0, 0.0, a.hub_inertia).hinge(a.length)
        fe.point_mass(a.length, a.tip_mass + b.hub_mass, a.tip_inertia, side="left")
        fe.point_mass(a.length, 0.0, b.hub_inertia, side="right")
    else:
        fe.clamp(0.0).point_mass(a.length, a.tip_mass + b.hub_mass, a.tip_inertia + b.hub_inertia)
    fe.point_mass(a.length + b.length, b.tip_mass, b.tip_inertia)
    f = fe.modes(n_modes + (2 if joints_free else 0)).frequencies_hz
    return f[2:] if joints_free else f   # joints free: two rigid-body modes first


def arm_frequencies(modes1: int, modes2: int, basis: str = "loaded", n_elements: int = 20):
    links = [dataclasses.replace(LINK1, n_modes=modes1, n_elements=n_elements),
             dataclasses.replace(LINK2, n_modes=modes2, n_elements=n_elements)]
    arm = ArmModel(links, ArmOptions(static_shapes=(), basis=basis))
    M = arm.mass_matrix(np.zeros(arm.n)).full()
    K = np.zeros_like(M)
    K[2:, 2:] = arm.K_ee
    locked = scipy.linalg.eigh(arm.K_ee, M[2:, 2:], eigvals_only=True)
    free = scipy.linalg.eigh(K, M, eigvals_only=True)[2:]
    to_hz = lambda lam: np.sqrt(np.clip(lam, 0, None)) / (2 * np.pi)
    return to_hz(locked), to_hz(free)


@pytest.mark.parametrize("joints_free,basis", [(False, "locked"), (True, "loaded")])
def test_enough_modes_reproduce_the_whole_arm_fe(joints_free, basis):
    """With the basis that matches the joints (held: "locked"; torque-driven: "loaded")."""
    ref = whole_arm_fe(joints_free)
    locked, free = arm_frequencies(6, 6, basis)
    got = free if joints_free else locked
    assert got[:3] == pytest.approx(ref, rel=1e-4)


@pytest.mark.parametrize("basis", ["loaded", "locked", "cantilever"])
def test_modal_truncation_error_falls_as_modes_are_added(basis):
    ref_l, ref_f = whole_arm_fe(False), whole_arm_fe(True)
    prev = None
    for m in (2, 3, 4, 6):
        locked, free = arm_frequencies(m, m, basis)
        err = max(abs(locked[0] / ref_l[0] - 1), abs(free[0] / ref_f[0] - 1))
        assert prev is None or err <= prev
        prev = err


def test_the_papers_two_plus_one_modes():
    """2 + 1 modes hold the locked arm's fundamental but not the free arm's."""
    locked, _ = arm_frequencies(2, 1, "locked")
    _, free = arm_frequencies(2, 1, "loaded")
    assert abs(locked[0] / whole_arm_fe(False)[0] - 1) < 1e-3
    assert abs(free[0] / whole_arm_fe(True)[0] - 1) > 0.1


def test_loaded_bases_beat_the_bare_cantilever_basis():
    ref_l, ref_f = whole_arm_fe(False), whole_arm_fe(True)
    held, _ = arm_frequencies(2, 1, "locked")
    bare_l, bare_f = arm_frequencies(2, 2, "cantilever")
    _, free = arm_frequencies(2, 2, "loaded")
    assert abs(held[0] / ref_l[0] - 1) < 0.01 * abs(arm_frequencies(2, 1, "cantilever")[0][0] / ref_l[0] - 1)
    assert abs(free[0] / ref_f[0] - 1) < 0.1 * abs(bare_f[0] / ref_f[0] - 1)


def test_static_equilibrium_under_gravity_matches_whole_arm_fe():
    """Eq. (2.6): joints held, links sagging under a small gravity (linear range), against the
    whole arm as a stepped cantilever under its weight in the beam core."""
    g = 0.05  # m/s², small enough for linear bending
    links = [dataclasses.replace(LINK1, n_modes=6, n_elements=20), dataclasses.replace(LINK2, n_modes=6, n_elements=20)]
    arm = ArmModel(links, ArmOptions(static_shapes=(), gravity=(0.0, -g)))
    qe = arm.static_equilibrium([0.0, 0.0])
    tip = arm.tip(np.concatenate([[0.0, 0.0], qe])).full().ravel()
    a, b = LINK1, LINK2
    fe = BeamModel(a.length + b.length, Section(a.EI, a.mass_per_length), 300)
    fe.change_section(a.length, Section(b.EI, b.mass_per_length)).clamp(0.0)
    fe.distributed_load(-a.mass_per_length * g, 0.0, a.length)
    fe.distributed_load(-b.mass_per_length * g, a.length, a.length + b.length)
    fe.point_load(a.length, force=-(a.tip_mass + b.hub_mass) * g)
    fe.point_load(a.length + b.length, force=-b.tip_mass * g)
    w_tip = fe.static().deflection(a.length + b.length)[0]
    assert tip[1] == pytest.approx(w_tip, rel=2e-3)
