"""A walk on MuJoCo recorded with one build of the library, replayed through another: a float build's ticks
against the double build's on the same states.

    python -m sim_harness.walk_replay record ROBOT OUT.npz [--build DIR] [--enable-reset 0|1] [--steps N]
    python -m sim_harness.walk_replay replay ROBOT IN.npz --build DIR       # prints one JSON line

record: the C controller walks on MuJoCo (the scenario's gait and walking bounds, a 100 N push along x at
phase 0.6 of the scenario's push step) and every tick is kept: (t, x) in the controller's coordinates, the
state each begin_step was given, the torques, statuses, resets, guards, alpha after the tick and the
rate-aware width before it (feasctrl_rate_width). replay: a fresh context of the other build is driven through
the same calls on the same states (open loop: its own torques only enter its slew-rate rows and its own
alpha its rows), and the differences are summarised. The two builds share a soname, and a process keeps the
first one it loads (sim_harness.library), so record and replay run in separate processes.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from .keep_study import setup_with
from .library import CController
from .mujoco_loop import run_mujoco
from .touchdown_study import phase06_push
from .walk_demo import Gait

FIELDS = ("t", "x", "begin", "u", "status", "reset", "guard", "alpha", "rate_width")


class Recorder:
    """run_mujoco's controller: the C one, each tick and begin_step kept."""

    def __init__(self, ctrl: CController):
        self.c = ctrl
        self.rows = {k: [] for k in FIELDS}
        self.begin_x = None

    def step(self, t, x):
        rw = self.c.rate_width(t, x)[0]
        u, info = self.c.step(t, x)
        for k, v in (("t", t), ("x", np.array(x, float)), ("u", u.copy()), ("status", info.status),
                     ("reset", info.reset), ("guard", info.guard), ("alpha", self.c.alpha), ("rate_width", rw)):
            self.rows[k].append(v)
        # the state begin_step was given before this tick (NaN: none)
        self.rows["begin"].append(self.begin_x if self.begin_x is not None else np.full(len(x), np.nan))
        self.begin_x = None
        return u, info

    def begin_step(self, x):
        self.begin_x = np.array(x, float)
        return self.c.begin_step(x)

    def __getattr__(self, k):
        return getattr(self.c, k)


def record(robot: str, out: Path, build: Path | None, enable_reset: int, steps: int) -> int:
    s = setup_with(robot, build)
    g = Gait(s)
    push = phase06_push(g.ws)
    rec = Recorder(CController(s.lib, alpha0=g.alpha, enable_reset=enable_reset, u_max=g.u_max))
    run_mujoco(rec, s.robot, g.x0, steps, u_max=g.u_max, control_dt=s.scenario.control_dt,
               touchdown_after=s.scenario.touchdown_after, push=push)
    np.savez(out, enable_reset=enable_reset, real=s.lib.real, **{k: np.array(v) for k, v in rec.rows.items()})
    return len(rec.rows["t"])


def replay(robot: str, path: Path, build: Path) -> dict:
    s = setup_with(robot, build)
    g = Gait(s)
    with np.load(path) as z:
        r = {k: z[k] for k in z.files}      # NpzFile reads (and checks) an array again on every access
    c = CController(s.lib, alpha0=g.alpha, enable_reset=int(r["enable_reset"]), u_max=g.u_max)
    du, da, dw, same = [], [], [], dict(status=0, reset=0, guard=0)
    for k in range(len(r["t"])):
        if np.all(np.isfinite(r["begin"][k])):
            c.begin_step(r["begin"][k])
        t, x = float(r["t"][k]), r["x"][k]
        w = c.rate_width(t, x)[0]
        u, info = c.step(t, x)
        du.append(float(np.max(np.abs(u - r["u"][k]) / g.u_max)))
        a = r["alpha"][k]
        da.append(float(np.max(np.abs(c.alpha - a)) / max(1.0, float(np.max(np.abs(a))))))
        if np.isfinite(w) and np.isfinite(r["rate_width"][k]):
            dw.append(abs(w - float(r["rate_width"][k])))
        for f in same:
            same[f] += int(getattr(info, f) == int(r[f][k]))
    n = len(r["t"])
    return dict(robot=robot, recorded=str(r["real"]), replayed=s.lib.real, ticks=n,
                same_status=same["status"], same_reset=same["reset"], same_guard=same["guard"],
                resets=int(np.sum(r["reset"])), guards=int(np.sum(r["guard"])),
                u_max_rel=max(du), u_p99_rel=float(np.percentile(du, 99)), u_median_rel=float(np.median(du)),
                alpha_max_rel=max(da), rate_width_median=float(np.median(dw)),
                rate_width_p99=float(np.percentile(dw, 99)), rate_width_max=max(dw))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim_harness.walk_replay", description=__doc__.split("\n")[0])
    ap.add_argument("mode", choices=("record", "replay"))
    ap.add_argument("robot")
    ap.add_argument("file", type=Path)
    ap.add_argument("--build", type=Path, default=None)
    ap.add_argument("--enable-reset", type=int, default=1)
    ap.add_argument("--steps", type=int, default=20)
    a = ap.parse_args(argv)
    if a.mode == "record":
        print(f"{record(a.robot, a.file, a.build, a.enable_reset, a.steps)} ticks recorded in {a.file}")
    else:
        if a.build is None:
            ap.error("replay needs --build (the other build)")
        print(json.dumps(replay(a.robot, a.file, a.build)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
