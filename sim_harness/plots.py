"""PNG plots of a closed-loop step (matplotlib, no screen needed).

Every figure reads without the source: a title, axis labels with units, a legend entry for
every line (reset markers, the zero line, bounds), and a note where an axis is clipped.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

RESET_STYLE = dict(color="g", ls="-.", lw=1)


def width_label(width_mode: str = "normalized") -> str:
    """The width's axis label with its unit: the normalised width is a fraction of the torque range."""
    if width_mode == "normalized":
        return "width of the feasible set [fraction of the torque range]"
    return "width (11) of the feasible set [units of mu: m/s², rad/s²]"


def output_unit(kind: str, axis: str) -> str:
    """m for positions, rad for angles (the spec's output kinds)."""
    return "rad" if kind == "frame_rpy" else "m"


def mark_resets(ax, reset_times, label: str = "reset (alpha re-solved)") -> None:
    for k, tg in enumerate(reset_times):
        ax.axvline(tg, label=label if k == 0 else None, **RESET_STYLE)


def plot_outputs(path: Path, t: np.ndarray, y: np.ndarray, yd: np.ndarray, names: list[str],
                 yd_original: np.ndarray | None = None, units: list[str] | None = None,
                 title: str | None = None, reset_times=()) -> None:
    """Each output y^a against its desired y^d (and the original y^d, dashed, when alpha was reset)."""
    m = y.shape[1]
    units = units or ["m or rad"] * m
    cols = 3 if m > 4 else 2
    rows = int(np.ceil(m / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.8 * rows + 0.5), squeeze=False)
    for i in range(m):
        ax = axes[i // cols][i % cols]
        if yd_original is not None:
            ax.plot(t, yd_original[:, i], "k--", lw=1.2, label="original $y^d$")
        ax.plot(t, yd[:, i], "b-", lw=1.4, label="desired $y^d$" if yd_original is None else "modified $y^d$")
        ax.plot(t, y[:, i], "r:", lw=1.4, label="actual $y^a$")
        mark_resets(ax, reset_times)
        ax.set_title(names[i], fontsize=9)
        ax.set_xlabel("t [s]", fontsize=8)
        ax.set_ylabel(f"[{units[i]}]", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    for j in range(m, rows * cols):
        axes[j // cols][j % cols].axis("off")
    axes[0][0].legend(fontsize=7)
    fig.suptitle(title or "outputs: actual $y^a$ against desired $y^d$", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_torques(path: Path, t: np.ndarray, u: np.ndarray, u_max: np.ndarray, names: list[str],
                 title: str | None = None, reset_times=()) -> None:
    """Each joint's torque against its bounds +-u_max (and the resets, if any)."""
    n = u.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(7, 1.6 * n + 0.6), sharex=True, squeeze=False)
    for i in range(n):
        ax = axes[i][0]
        ax.plot(t, u[:, i], "b-", lw=1.2, label="torque u")
        ax.axhline(u_max[i], color="r", ls="--", lw=1, label=r"bounds $\pm u_{max}$")
        ax.axhline(-u_max[i], color="r", ls="--", lw=1)
        mark_resets(ax, reset_times)
        ax.set_ylabel(f"{names[i]}\n[N m]", fontsize=7)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=7, loc="upper right", ncol=3)
    axes[-1][0].set_xlabel("t [s]")
    fig.suptitle(title or "joint torques", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_width(path: Path, runs: list[tuple[str, np.ndarray, np.ndarray]], omega_star: float | None,
               guard_times: list[float] = (), width_mode: str = "normalized", title: str | None = None) -> None:
    """Width of the feasible set against time for one or more runs, omega* and the resets marked."""
    fig, ax = plt.subplots(figsize=(7, 3.6))
    hidden = 0
    for label, t, w in runs:
        w = np.asarray(w, float)
        hidden += int(np.sum(~np.isfinite(w)))
        ax.plot(t, np.where(np.isfinite(w), w, np.nan), lw=1.4, label=label)
    if omega_star is not None:
        ax.axhline(omega_star, color="k", ls="--", lw=1, label=r"guard threshold $\omega^*$")
    ax.axhline(0.0, color="r", ls=":", lw=1, label="0: below it the QP (19) is empty")
    mark_resets(ax, guard_times)
    ax.set_xlabel("t [s]")
    ax.set_ylabel(width_label(width_mode))
    ax.set_title(title or "width of the feasible set", fontsize=10)
    if hidden:
        ax.text(0.01, 0.02, f"{hidden} ticks with an infinite width not drawn", transform=ax.transAxes, fontsize=7)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_snapshots(path: Path, robot, states: list[np.ndarray], labels: list[str] | None = None,
                   title: str | None = None) -> None:
    """Stick figures of the robot (x-z plane) at a few states: every joint joined to its parent, every
    frame attached to a joint drawn from it (Fig. 1, top left)."""
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    n = model.nv
    fig, ax = plt.subplots(figsize=(7.5, 4.6))
    colors = plt.cm.viridis(np.linspace(0.1, 0.9, len(states)))
    labels = labels or [f"state {k}" for k in range(len(states))]
    for x, c, lab in zip(states, colors, labels):
        pin.framesForwardKinematics(model, data, np.asarray(x)[:n])
        pts = [data.oMi[i].translation for i in range(model.njoints)]
        first = True
        for i in range(1, model.njoints):
            p, q = pts[model.parents[i]], pts[i]
            ax.plot([p[0], q[0]], [p[2], q[2]], "-o", color=c, lw=2, ms=3, label=lab if first else None)
            first = False
        for f in model.frames:
            if f.name == "universe":
                continue
            p = pts[f.parentJoint]
            q = data.oMf[model.getFrameId(f.name)].translation
            if np.linalg.norm(q - p) > 1e-6:
                ax.plot([p[0], q[0]], [p[2], q[2]], "-", color=c, lw=2)
    ax.axhline(0.0, color="k", lw=1, label="ground")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m] (stance foot at 0)")
    ax.set_ylabel("z [m]")
    ax.set_title(title or "the robot during the step (side view)", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_zmp(path: Path, runs, contact, title: str | None = None) -> None:
    """The ZMP of the applied torques against the sole's limits (with and without the margin)."""
    fig, axes = plt.subplots(2, 1, figsize=(7, 4.9), sharex=True)
    for label, t, z in runs:
        axes[0].plot(t, z[:, 0], lw=1.3, label=label)
        axes[1].plot(t, z[:, 1], lw=1.3, label=label)
    for ax, lo, hi, name in ((axes[0], contact.x_min, contact.x_max, "ZMP x [m]"),
                             (axes[1], contact.y_min, contact.y_max, "ZMP y [m]")):
        ax.axhline(lo, color="r", lw=1, label="sole edge")
        ax.axhline(hi, color="r", lw=1)
        ax.axhline(lo + contact.margin, color="r", ls="--", lw=0.8, label=f"sole edge - margin ({contact.margin:g} m)")
        ax.axhline(hi - contact.margin, color="r", ls="--", lw=0.8)
        ax.set_ylabel(name)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="upper right", ncol=2)
    axes[1].set_xlabel("t [s]")
    fig.suptitle(title or "zero-moment point in the stance sole's frame", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
