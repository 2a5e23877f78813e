"""Setups of the simulated gantry for the tests: the example's gantry (the paper's backed-out
beam and carriage) with drives, servos and moves chosen per test."""

from __future__ import annotations

from pathlib import Path

from flexmotion.gantry.dynamics import Drive, DynamicSetup, DynamicsOptions, Mismatch, Move, rigid_axis_mass
from flexmotion.gantry.profiles import make_profile
from flexmotion.gantry.servo import ServoDesign, gains_from_bandwidth
from flexmotion.io.gantry_config import load_gantry_config

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "gantry_chip_mounter.toml"
LINEAR_EXAMPLE = ROOT / "examples" / "gantry_chip_mounter_linear.toml"

BALL_SCREW = Drive(carriage_mass=12.0, kind="ball_screw", lead=0.02, rotor_inertia=3.2e-4, stiffness=1.0e8,
                   damping=2.8e3, viscous_friction=50.0, feedback="dual")
DIRECT = Drive(carriage_mass=15.0, kind="direct", viscous_friction=50.0)


def example_gantry():
    return load_gantry_config(EXAMPLE).gantry()


def make_setup(gantry=None, drive: Drive = BALL_SCREW, bandwidth_hz: float = 60.0, sample_rate_hz: float = 1e4,
               move: Move | None = None, mismatch: Mismatch = Mismatch(), options: DynamicsOptions = DynamicsOptions(),
               band: float = 5e-6, **servo) -> DynamicSetup:
    g = gantry or example_gantry()
    gains = gains_from_bandwidth(rigid_axis_mass(g, drive), bandwidth_hz, 0.7, 0.25)
    sv = dict(derivative_filter_hz=1500.0, delay_samples=1)
    sv.update(servo)
    design = ServoDesign((gains, gains), sample_rate_hz, **sv)
    if move is None:
        move = Move(make_profile("s_curve", 0.49, 2.0, 40.0, 8000.0), head_xi=0.3, t_after=0.1)
    return DynamicSetup(g, drive, design, move, mismatch, options, band)


def constant_acceleration_move(a: float = 40.0, T: float = 0.2, head_xi: float = 0.3) -> Move:
    """A triangle: accelerates at ``a`` for T seconds, then decelerates for T."""
    return Move(make_profile("trapezoidal", a * T * T, 1e3, a), head_xi=head_xi, t_after=0.01)
