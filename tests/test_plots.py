"""The figures read without the source: a title, axis labels with units, a legend entry for every line."""

from __future__ import annotations

from types import SimpleNamespace

import matplotlib
import numpy as np
import pytest
from matplotlib.colors import to_rgba
from matplotlib.lines import Line2D

from sim_harness import plots, walk_plots

matplotlib.use("Agg")


@pytest.fixture
def figures(monkeypatch):
    """Every figure the plot functions save, kept for inspection (and still written)."""
    saved = []
    orig = matplotlib.figure.Figure.savefig

    def keep(fig, *a, **kw):
        saved.append(fig)
        return orig(fig, *a, **kw)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", keep)
    return saved


def style(line: Line2D) -> tuple:
    return (to_rgba(line.get_color()), line.get_linestyle())


def check_readable(fig, *, units_y=True, colour_explained=False) -> list[str]:
    """The figure's legend texts, after checking title, labels with units and a legend entry for every line."""
    titles = [fig._suptitle.get_text()] if fig._suptitle is not None else []
    titles += [ax.get_title() for ax in fig.axes]
    assert any(t.strip() for t in titles), "no title"
    handles, texts = set(), []
    for ax in fig.axes:
        leg = ax.get_legend()
        if leg is not None:
            texts += [t.get_text() for t in leg.get_texts()]
            handles |= {style(h) for h in leg.legend_handles if isinstance(h, Line2D)}
    data_axes = [ax for ax in fig.axes if any(len(ln.get_xdata()) for ln in ax.get_lines())]
    assert data_axes
    assert any("[" in ax.get_xlabel() for ax in data_axes), "no x label with a unit"
    for ax in data_axes:
        if units_y:
            assert "[" in ax.get_ylabel(), f"y label without a unit: {ax.get_ylabel()!r}"
        for ln in ax.get_lines():
            if len(ln.get_xdata()) == 0 or (colour_explained and ln.get_linestyle() == "-"):
                continue
            assert style(ln) in handles, f"a line without a legend entry: {style(ln)} in {ax.get_title()!r}"
    return texts


def test_width_figure(tmp_path, figures):
    t = np.linspace(0, 0.4, 50)
    w = np.r_[np.linspace(40, -10, 49), -np.inf]
    plots.plot_width(tmp_path / "w.png", [("with reset", t, w + 30), ("without reset", t, w)], 20.0, [0.2],
                     width_mode="normalized", title="width")
    texts = check_readable(figures[-1])
    assert "fraction of the torque range" in figures[-1].axes[0].get_ylabel()
    assert any("omega" in s for s in texts) and any(s.startswith("0") for s in texts) and any("reset" in s for s in texts)
    assert any("infinite width not drawn" in tx.get_text() for tx in figures[-1].axes[0].texts)
    plots.plot_width(tmp_path / "w2.png", [("run", t, w)], 20.0, width_mode="paper")
    assert "mu" in figures[-1].axes[0].get_ylabel()


def test_torque_and_output_figures(tmp_path, figures):
    t = np.linspace(0, 0.4, 50)
    u = np.c_[np.sin(10 * t) * 50, np.cos(10 * t) * 40]
    plots.plot_torques(tmp_path / "u.png", t, u, np.array([55.0, 55.0]), ["hip", "knee"], reset_times=[0.2],
                       title="torques WITH the reset")
    texts = check_readable(figures[-1])
    assert any("u_{max}" in s for s in texts) and any("reset" in s for s in texts)
    assert "N m" in figures[-1].axes[0].get_ylabel()
    y = np.c_[t, 0.1 * t]
    plots.plot_outputs(tmp_path / "y.png", t, y, y + 0.01, ["com_x", "torso_pitch"], yd_original=y,
                       units=["m", "rad"], reset_times=[0.2])
    check_readable(figures[-1])
    assert [ax.get_ylabel() for ax in figures[-1].axes[:2]] == ["[m]", "[rad]"]


def test_zmp_and_snapshot_figures(tmp_path, figures, robot2d, x0_2d):
    t = np.linspace(0, 0.4, 20)
    z = np.c_[0.01 * t, 0.0 * t, 500 + t]
    contact = SimpleNamespace(x_min=-0.1, x_max=0.1, y_min=-0.05, y_max=0.05, margin=0.01)
    plots.plot_zmp(tmp_path / "z.png", [("with reset", t, z)], contact)
    texts = check_readable(figures[-1])
    assert any("sole edge" in s for s in texts) and any("margin" in s for s in texts)
    plots.plot_snapshots(tmp_path / "s.png", robot2d, [x0_2d, x0_2d], labels=["t = 0 s", "t = 0.2 s"])
    texts = check_readable(figures[-1])
    assert "t = 0 s" in texts and "ground" in texts


def fake_walk(steps: int, clip_below: float = -500.0):
    rows = []
    for k in range(steps):
        t = np.linspace(0, 0.4, 40)
        width = np.linspace(50, clip_below if k == 1 else 10, 40)
        reset = np.zeros(40, int)
        reset[5] = k == 0
        x = np.c_[np.sin(t + k), np.cos(t + k)]
        rows.append(SimpleNamespace(t_start=0.4 * k, trace=SimpleNamespace(t=t, width=width, reset=reset, x=x,
                                                                            x_end=x[-1]),
                                    impact=SimpleNamespace(x_post=x[0] * 0.9)))
    return SimpleNamespace(steps=rows)


def test_walk_figures_say_what_is_clipped(tmp_path, figures):
    walk_plots.plot_walk_width(tmp_path / "ww.png", [("hybrid", fake_walk(3)), ("plain", fake_walk(3))], 20.0,
                               title="walk")
    texts = check_readable(figures[-1])
    fig = figures[-1]
    assert "clipped at -200" in fig.axes[0].get_ylabel()
    assert any("axis clipped at -200" in tx.get_text() for tx in fig.axes[0].texts)
    assert any("touchdowns" in s for s in texts) and any("resets" in s for s in texts)
    walk_plots.plot_walk_width(tmp_path / "ww2.png", [("hybrid", fake_walk(2, clip_below=0.0))], 20.0)
    assert "clipped" not in figures[-1].axes[0].get_ylabel()
    walk_plots.plot_phase_portrait(tmp_path / "pp.png", fake_walk(3), 0, "knee")
    texts = check_readable(figures[-1], colour_explained=True)
    assert any("impact" in s for s in texts) and any(ax.get_ylabel() == "step" for ax in figures[-1].axes)
