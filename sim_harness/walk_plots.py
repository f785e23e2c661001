"""Plots of a walk: width across steps, a joint's limit cycle, and a stick-figure animation (GIF)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
from matplotlib.animation import FuncAnimation, PillowWriter  # noqa: E402


def plot_walk_width(path: Path, walks: list[tuple[str, object]], omega_star: float | None,
                    title: str | None = None, width_label: str = "width of the feasible set [fraction of the torque range]",
                    clip: float = -200.0) -> None:
    """The width (11) against the walk's time, steps marked, one line per controller."""
    fig, ax = plt.subplots(figsize=(10, 3.8))
    clipped = 0
    for label, walk in walks:
        t = np.concatenate([r.t_start + r.trace.t for r in walk.steps])
        w = np.concatenate([r.trace.width for r in walk.steps])
        clipped += int(np.sum(w < clip))
        ax.plot(t, np.clip(w, clip, None), lw=1.0, label=label)
        resets = np.concatenate([r.t_start + r.trace.t[r.trace.reset == 1] for r in walk.steps])
        if len(resets):
            ax.plot(resets, np.full(len(resets), omega_star or 0.0), "kx", ms=4, label=f"{label}: resets")
    first = walks[0][1]
    for k, r in enumerate(first.steps[1:]):
        ax.axvline(r.t_start, color="0.8", lw=0.6, zorder=0, label=f"touchdowns ({walks[0][0]})" if k == 0 else None)
    if omega_star is not None:
        ax.axhline(omega_star, color="k", ls="--", lw=0.8, label=r"guard threshold $\omega^*$")
    ax.axhline(0, color="r", lw=0.6, label="0: below it the QP (19) is empty")
    ax.set_xlabel("t [s] since the walk began")
    ax.set_ylabel(width_label + (f"\n(clipped at {clip:g})" if clipped else ""))
    if clipped:
        ax.text(0.01, 0.03, f"axis clipped at {clip:g}: {clipped} ticks lower drawn at {clip:g}",
                transform=ax.transAxes, fontsize=7)
    ax.set_title(title or "width of the feasible set during the walk", fontsize=10)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_phase_portrait(path: Path, walk, joint: int, name: str, title: str | None = None) -> None:
    """q_j against qdot_j over every step: a closed curve (with the impact's jump) when the gait is periodic."""
    n = walk.steps[0].trace.x.shape[1] // 2
    fig, ax = plt.subplots(figsize=(6, 4.4))
    cmap = plt.get_cmap("viridis")
    N = len(walk.steps)
    for k, r in enumerate(walk.steps):
        x = r.trace.x
        ax.plot(x[:, joint], x[:, n + joint], color=cmap(k / max(1, N - 1)), lw=1.0,
                label="a step (colour: step index)" if k == 0 else None)
        if r.impact is not None:
            pre, post = r.trace.x_end, r.impact.x_post
            ax.plot([pre[joint], post[joint]], [pre[n + joint], post[n + joint]], ":", color="0.5", lw=0.8,
                    label="impact + leg swap (jump)" if k == 0 else None)
    sm = plt.cm.ScalarMappable(cmap=cmap, norm=plt.Normalize(1, max(N, 2)))
    fig.colorbar(sm, ax=ax, label="step")
    ax.set_xlabel(f"{name} [rad]")
    ax.set_ylabel(f"d/dt {name} [rad/s]")
    ax.set_title(title or f"limit cycle of {name} over {N} steps", fontsize=10)
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _skeleton(model: pin.Model):
    """Segments of the whole robot: each joint to its parent joint, and each frame that sits away from
    its joint (the torso's top, the feet, the soles) to that joint: (start, end) as ("j", index) or
    ("f", frame id)."""
    segs = [(("j", int(model.parents[i])), ("j", i)) for i in range(1, model.njoints)]
    seen = set()
    for fid, f in enumerate(model.frames):
        if f.name == "universe" or np.linalg.norm(f.placement.translation) < 1e-6:
            continue
        key = (f.parentJoint, tuple(np.round(f.placement.translation, 9)))
        if key in seen:
            continue
        seen.add(key)
        segs.append((("j", int(f.parentJoint)), ("f", fid)))
    return segs


def _part(model: pin.Model, seg) -> str:
    """'stance' / 'swing' / 'torso' for colouring: the model is rooted at the stance sole."""
    (_, _), (kind, idx) = seg
    name = model.names[idx] if kind == "j" else model.frames[idx].name
    if "torso" in name or "base" in name or "pelvis" in name:
        return "torso"
    if "swing" in name or "left" in name:
        return "swing"
    return "stance"


def animate_walk(path: Path, robot, walk, frames_per_second: int = 25, extra_frames: list[str] = (),
                 progress: str | None = None) -> int:
    """A stick figure of the walk in the world (x-z side view; for a 3D robot also the front view y-z):
    the torso and both legs whole, a camera that follows the robot so that it fills the frame.
    Every frame of the model that sits away from its joint is drawn (``extra_frames`` is kept for
    callers and no longer needed)."""
    from feasctrl_tools.progress import bar

    model = robot.model
    # step k's stance model (leg k mod 2; with "per_leg" leg 1's is the mirror image): one topology, so one skeleton
    models = [robot.stance(0).model, robot.stance(1).model]
    datas = [m.createData() for m in models]
    n = robot.n
    segs = _skeleton(model)
    parts = [_part(model, sg) for sg in segs]
    colour = {"stance": "tab:blue", "swing": "tab:orange", "torso": "k"}
    frames = []
    for r in walk.steps:
        dt_frame = 1.0 / frames_per_second
        ts = r.trace.t
        picks = np.unique(np.searchsorted(ts, np.arange(0.0, ts[-1] + 1e-12, dt_frame)))
        model, data = models[r.index % 2], datas[r.index % 2]
        for i in picks:
            q = r.trace.x[i, :n]
            pin.framesForwardKinematics(model, data, q)

            def at(p):
                kind, idx = p
                return r.pose.world((data.oMi[idx] if kind == "j" else data.oMf[idx]).translation)
            P = np.array([[at(a), at(b)] for a, b in segs])        # segment, end, xyz
            frames.append((r.t_start + ts[i], r.index, P))
    allp = np.concatenate([f[2].reshape(-1, 3) for f in frames])
    is3d = np.ptp(allp[:, 1]) > 1e-6
    height = allp[:, 2].max() + 0.1
    span = max(np.ptp(f[2][..., 0]) for f in frames)
    half = max(0.35 * height, 0.5 * span + 0.15)    # the camera's half-width (m), fixed for the whole walk
    widths = [2 * half] + ([np.ptp(allp[:, 1]) + 0.4] if is3d else [])
    ax_h = 3.6                                        # inches of the axes' height; the figure fits around them
    fig, axes = plt.subplots(1, len(widths), figsize=(ax_h * sum(widths) / (height + 0.05) + 1.0 + 0.5 * is3d,
                                                      ax_h + 1.0),
                             squeeze=False, gridspec_kw={"width_ratios": widths})
    ax = axes[0][0]
    ax.set_ylim(-0.05, height)
    ax.set_aspect("equal")
    ax.axhline(0, color="0.4", lw=0.8)
    ax.set_xlabel("x [m] (world; the camera follows the robot)")
    ax.set_ylabel("z [m]")
    lines = [ax.plot([], [], "-", color=colour[p], lw=2.5 if p == "torso" else 2)[0] for p in parts]
    for p in ("stance", "swing", "torso"):
        if p in parts:
            ax.plot([], [], "-", color=colour[p], lw=2, label={"stance": "stance leg", "swing": "swing leg",
                                                                "torso": "torso / pelvis"}[p])
    ax.legend(fontsize=7, loc="upper right")
    title = fig.suptitle("", fontsize=10)
    side = []
    if is3d:
        ax2 = axes[0][1]
        ax2.set_xlim(allp[:, 1].min() - 0.2, allp[:, 1].max() + 0.2)
        ax2.set_ylim(-0.05, height)
        ax2.set_aspect("equal")
        ax2.axhline(0, color="0.4", lw=0.8)
        ax2.set_xlabel("y [m] (front view)")
        side = [ax2.plot([], [], "-", color=colour[p], lw=2)[0] for p in parts]
    ax.set_xlim(-half, half)
    fig.tight_layout()
    name = robot.spec.name
    pb = bar(total=len(frames), desc=progress, unit="frame", leave=False,
             **({} if progress else {"disable": True}))

    def draw(k):
        t, step, P = frames[k]
        centre = 0.5 * (P[..., 0].min() + P[..., 0].max())
        ax.set_xlim(centre - half, centre + half)
        for ln, seg in zip(lines, P):
            ln.set_data(seg[:, 0], seg[:, 2])
        for ln, seg in zip(side, P):
            ln.set_data(seg[:, 1], seg[:, 2])
        title.set_text(f"{name} walking: t = {t:.2f} s, step {step + 1} of {len(walk.steps)}")
        return lines + side + [title]

    anim = FuncAnimation(fig, draw, frames=len(frames), blit=False)
    anim.save(str(path), writer=PillowWriter(fps=frames_per_second), progress_callback=lambda i, n: pb.update())
    pb.close()
    plt.close(fig)
    return len(frames)
