"""Plots and the animation of the MuJoCo runs: the three controllers side by side, per experiment."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


# The width axis stops at -WIDTH_CLIP (5 torque ranges): a one-tick dip far below would flatten the rest.
WIDTH_CLIP = 5.0

STYLE = {"naive": "-", "relaxed": "--", "hybrid": ":"}   # identical runs stay visible on top of each other


def plot_overview(path: Path, title: str, runs: list[tuple[str, object]], omega_star: float | None, contact) -> None:
    """Width, V, measured ZMP in the sole and torque rate against the walk's time, one line per controller."""
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    for label, r in runs:
        tk = r.ticks
        ls = STYLE.get(label, "-")
        end = f" ({r.failure} at {r.t_failure:.3f} s)" if r.failure else " (completed)"
        axes[0].plot(tk["t"], np.clip(tk["width"], -WIDTH_CLIP, None), ls, lw=0.9, label=label + end)
        axes[1].semilogy(tk["t"], np.maximum(tk["V"], 1e-6), ls, lw=0.9, label=label)
        axes[2].plot(tk["t"], tk["zmp"][:, 0], ls, lw=0.9, label=f"{label}: ZMP x")
        axes[3].plot(tk["t"], tk["torque_rate"], ls, lw=0.7, label=label)
    if omega_star is not None:
        axes[0].axhline(omega_star, color="k", ls="--", lw=0.8, label=r"$\omega^*$")
    axes[0].axhline(0, color="r", lw=0.6, label="width 0 (QP (19) empty below)")
    clipped = any(np.nanmin(np.asarray(r.ticks["width"], float)) < -WIDTH_CLIP for _, r in runs)
    axes[0].set_ylabel("width, normalised\n[fraction of the torque range]" + (f"\n(clipped at {-WIDTH_CLIP:g})" if clipped else ""))
    axes[0].set_title(title)
    axes[1].set_ylabel("V [-]")
    axes[1].set_title("CLF value V = eta' P eta (log scale)")
    axes[2].axhline(contact.x_min, color="k", ls=":", lw=0.8, label="sole edges (x_min, x_max)")
    axes[2].axhline(contact.x_max, color="k", ls=":", lw=0.8)
    axes[2].set_ylabel("ZMP x in the stance sole [m]")
    axes[2].set_title("measured ZMP (MuJoCo contact forces, centre of pressure)")
    axes[3].axhline(0.1, color="k", ls="--", lw=0.8, label="0.1 u_max (the goal)")
    axes[3].set_ylabel("max_j |u_k - u_{k-1}| / u_max [-]")
    axes[3].set_title("torque rate per tick")
    axes[3].set_xlabel("walk time t [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_torques(path: Path, title: str, runs: list[tuple[str, object]], u_max: np.ndarray, joints: list[str]) -> None:
    """The joint torques of each controller (one panel each), the bounds dashed."""
    fig, axes = plt.subplots(len(runs), 1, figsize=(10, 3.2 * len(runs)), sharex=True, squeeze=False)
    for ax, (label, r) in zip(axes[:, 0], runs):
        tk = r.ticks
        for j, name in enumerate(joints):
            ax.plot(tk["t"], tk["u"][:, j], lw=0.7, label=name)
        ax.plot(tk["t"], np.full(len(tk["t"]), u_max.max()), "k--", lw=0.6, label="+-u_max (largest)")
        ax.plot(tk["t"], np.full(len(tk["t"]), -u_max.max()), "k--", lw=0.6)
        ax.set_ylabel("joint torque [N m]")
        ax.set_title(f"{title}: {label}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6, ncol=4, loc="best")
    axes[-1, 0].set_xlabel("walk time t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def animate(path: Path, run, fps: int = 25, width: int = 480, height: int = 360) -> tuple[int, str]:
    """A GIF of the run: MuJoCo's offscreen renderer (MUJOCO_GL=egl), else a stick figure. Returns (frames, how)."""
    import mujoco
    from PIL import Image

    plant = run.plant
    m = plant.m
    d = mujoco.MjData(m)
    every = max(1, int(round(1.0 / (fps * 1e-3))))
    frames_q = run.qpos[::every]
    images = []
    how = "mujoco"
    try:
        renderer = mujoco.Renderer(m, height, width)
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = plant.root_body
        cam.distance, cam.azimuth, cam.elevation = 2.5, 90.0, -10.0
        for q in frames_q:
            d.qpos[:] = q
            mujoco.mj_forward(m, d)
            renderer.update_scene(d, camera=cam)
            images.append(Image.fromarray(renderer.render()))
        renderer.close()
    except Exception:  # no EGL/OSMesa here: the stick figure of the bodies' origins
        how = "stick figure"
        images = []
        for q in frames_q:
            d.qpos[:] = q
            mujoco.mj_kinematics(m, d)
            fig, ax = plt.subplots(figsize=(width / 100, height / 100), dpi=100)
            for b in range(1, m.nbody):
                p = m.body_parentid[b]
                if p > 0:
                    ax.plot([d.xpos[p, 0], d.xpos[b, 0]], [d.xpos[p, 2], d.xpos[b, 2]], "b-o", ms=2, label=None)
            ax.axhline(0, color="k", lw=0.8)
            ax.set_xlim(d.xpos[1, 0] - 1, d.xpos[1, 0] + 1)
            ax.set_ylim(-0.1, 1.6)
            ax.set_aspect("equal")
            ax.set_xlabel("x [m]")
            ax.set_ylabel("z [m]")
            ax.set_title("MuJoCo run (bodies' origins)")
            fig.canvas.draw()
            images.append(Image.fromarray(np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()))
            plt.close(fig)
    if images:
        images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    return len(images), how
