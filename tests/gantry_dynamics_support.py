"""Setups of the simulated gantry for the tests: the example's gantry (the paper's backed-out
beam and carriage) with drives, servos and moves chosen per test."""

from __future__ import annotations

from pathlib import Path

from flexmotion.gantry.dynamics import Drive, DynamicSetup, DynamicsOptions, Mismatch, Move
from flexmotion.gantry.profiles import make_profile
from flexmotion.gantry.servo import tuned_servo
from flexmotion.io.gantry_config import load_gantry

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "examples" / "gantry_chip_mounter.toml"
LINEAR_EXAMPLE = ROOT / "examples" / "gantry_chip_mounter_linear.toml"

BALL_SCREW = Drive(carriage_mass=12.0, kind="ball_screw", lead=0.02, rotor_inertia=3.2e-4, stiffness=1.0e8,
                   damping=2.8e3, viscous_friction=50.0, feedback="dual")
DIRECT = Drive(carriage_mass=15.0, kind="direct", viscous_friction=50.0)


def example_gantry():
    return load_gantry(EXAMPLE).gantry


def make_setup(gantry=None, drive: Drive = BALL_SCREW, bandwidth_hz: float = 60.0, sample_rate_hz: float = 1e4,
               move: Move | None = None, mismatch: Mismatch | None = None, options: DynamicsOptions | None = None,
               band: float = 5e-6, **servo) -> DynamicSetup:
    g = gantry or example_gantry()
    mismatch = Mismatch() if mismatch is None else mismatch
    options = DynamicsOptions() if options is None else options
    sv = dict(derivative_filter_hz=1500.0, delay_samples=1)
    sv.update(servo)
    design = tuned_servo(g, drive, sample_rate_hz, bandwidth_hz=bandwidth_hz, damping=0.7, integral_ratio=0.25, **sv)
    if move is None:
        move = Move(make_profile("s_curve", 0.49, 2.0, 40.0, 8000.0), head_xi=0.3, t_after=0.1)
    return DynamicSetup(g, drive, design, move, mismatch, options, band)


def constant_acceleration_move(a: float = 40.0, T: float = 0.2, head_xi: float = 0.3) -> Move:
    """A triangle: accelerates at ``a`` for T seconds, then decelerates for T."""
    return Move(make_profile("trapezoidal", a * T * T, 1e3, a), head_xi=head_xi, t_after=0.01)
