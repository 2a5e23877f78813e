"""Figs. 4–12 of Kim & Lee from synthetic, analytic solutions (flexmotion.plots.arm_ocp)."""

import re
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.figure import Figure

from flexmotion.plots.arm_ocp import BANNER, magnification, solution_figures

STEMS = ["fig04_joint_displacement", "fig05_joint_velocity", "fig06_joint_acceleration",
         "fig07_joint_torque", "fig08_tip_path", "fig09_x_position", "fig10_x_velocity",
         "fig11_position_error", "fig12_velocity_error"]
A, L, DEV = np.array([0.3, 0.2]), 0.5, 1e-4  # line start [m], length [m], largest deviation [m]


def desired(t):
    """A 0.5 m line along x travelled at constant speed over [0, 1] s."""
    s = np.clip(t, 0.0, 1.0)[:, None]
    return A + s * [L, 0.0], np.where((t >= 0) & (t <= 1), 1.0, 0.0)[:, None] * [L, 0.0]


def deviation(t, amplitude):
    """Normal deviation amplitude·sin(πt) on [0, 1], largest (exactly) at the sample t = 0.5."""
    return amplitude * np.sin(np.pi * np.clip(t, 0, 1))[:, None] * [0.0, 1.0]


def cases(N=2, M=1):
    t = np.linspace(0.0, 1.0, 41)
    q = np.column_stack([np.sin((i + 1) * t) for i in range(N + M)])
    pos, vel = desired(t)
    opt = dict(t=t, q=q, qd=np.cos(t)[:, None] * q, qdd=-q, tau=q[:, :N] * 3.0,
               tip=pos + deviation(t, DEV), tip_velocity=vel + 1e-3, desired=pos, desired_velocity=vel,
               reference_q=q[:, :N] - 1e-4, n_joints=N, t0=0.0, tf=1.0)
    tr = np.linspace(0.0, 1.0, 21)
    qr = np.column_stack([np.sin((i + 1) * tr) for i in range(N)])
    rigid = dict(t=tr, q=qr, qd=qr, qdd=-qr, tau=2.0 * qr)
    return opt, rigid


def sim(t, amplitude):
    pos, vel = desired(t)
    return SimpleNamespace(t=t, tip=pos + deviation(t, amplitude), tip_velocity=vel + amplitude)


def texts(fig):
    return [t.get_text() for t in fig.texts]


def legend_texts(fig):
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


def test_every_figure_with_units_legend_and_title():
    opt, rigid = cases()
    figs = solution_figures(opt, rigid, title="two-link arm")
    assert list(figs) == STEMS
    for i, (stem, fig) in enumerate(figs.items()):
        assert isinstance(fig, Figure)
        assert fig.get_suptitle().startswith(f"Fig. {i + 4} — ") and "two-link arm" in fig.get_suptitle()
        shown = [ax for ax in fig.axes if ax.get_visible()]
        assert shown and all(ax.get_legend() is not None for ax in shown), stem
        for ax in shown:
            assert re.search(r"\[.+\]", ax.get_ylabel()), (stem, ax.get_ylabel())
        assert all(re.search(r"\[.+\]", ax.get_xlabel()) for ax in shown if ax.get_xlabel())
        assert any(ax.get_xlabel() for ax in shown)
        assert BANNER not in texts(fig)
    assert len(figs["fig04_joint_displacement"].axes) == 4  # per joint: angles, and q − q_r*
    assert len(figs["fig07_joint_torque"].axes) == 2
    # degrees on the joint figures: the optimised q1 line is sin(t) in deg
    line = figs["fig04_joint_displacement"].axes[0].get_lines()[0]
    np.testing.assert_allclose(line.get_ydata(), np.degrees(np.sin(opt["t"])))
    # µm on the position error: the largest |tip − desired| is DEV
    err = figs["fig11_position_error"].axes[0].get_lines()[0].get_ydata()
    assert np.max(err) == pytest.approx(DEV * 1e6)


@pytest.mark.parametrize("dev, span, k", [(1e-4, 0.5, 500.0), (3e-4, 0.5, 100.0), (2e-5, 0.5, 2000.0),
                                          (4e-3, 0.5, 10.0), (0.2, 0.5, 1.0), (0.0, 0.5, 1.0)])
def test_magnification_is_a_1_2_5_number_showing_the_deviation(dev, span, k):
    # the largest deviation is drawn at most (and within a 1-2-5 step of) a tenth of the span
    assert magnification(dev, span) == k


def test_tip_path_is_magnified_by_the_stated_factor():
    opt, rigid = cases()
    ax = solution_figures(opt, rigid)["fig08_tip_path"].axes[0]
    assert any("×500" in s for s in legend_texts(ax.figure))
    drawn = ax.get_lines()[1].get_ydata()  # the optimised tip, y = 0.2 + 500·deviation
    assert np.max(drawn - A[1]) == pytest.approx(500 * DEV)


def test_simulations_give_both_cases_and_the_banner_marks_every_figure():
    opt, rigid = cases()
    ts = np.linspace(0.0, 1.0, 31)
    sims = {"optimised": sim(ts, DEV), "non_optimised": sim(ts, 2e-2), "desired_fn": desired}
    figs = solution_figures(opt, rigid, sims=sims, unconverged=True)
    for fig in figs.values():
        assert BANNER in texts(fig)
        assert [t for t in fig.texts if t.get_text() == BANNER][0].get_color() == "red"
    legend = legend_texts(figs["fig08_tip_path"])
    assert any(s.startswith("non-optimised") and "×2" in s for s in legend)  # 0.05 / 0.02 -> 2
    for stem in STEMS[4:]:
        labels = legend_texts(figs[stem])
        assert any(s.startswith("optimised") for s in labels) and any(s.startswith("non-opt") for s in labels)
    # the prediction first (reduced model, beside the simulations), then the two simulations
    lines = figs["fig12_velocity_error"].axes[0].get_lines()
    assert lines[0].get_label().startswith("optimised, predicted")
    np.testing.assert_allclose(lines[2].get_ydata(), np.sqrt(2) * 2e-2 * 1e3)   # mm/s


def test_bad_input_names_the_field():
    opt, rigid = cases()
    with pytest.raises(ValueError, match="tip_velocity"):
        solution_figures({k: v for k, v in opt.items() if k != "tip_velocity"}, rigid)
    with pytest.raises(ValueError, match=r"rigid\['tau'\]"):
        solution_figures(opt, {**rigid, "tau": rigid["tau"][:, :1]})
    with pytest.raises(ValueError, match="unknown"):
        solution_figures(opt, rigid, sims={"optimized": sim(opt["t"], DEV)})
