"""Smoothness of the closed loop (README: "The width near eta = 0", "No chatter"), the C library on the welded plant.

    python -m sim_harness.smoothness ROBOT [fig] [walk] [tight]

fig: the scenario's step (Fig. 1 / Figs. 2-3) with and without the reset; walk / tight: 3 steps of the
walk with the walk's / the scenario's torque bounds, with and without the reset. Per run: the width's
median and minimum, its largest change per tick outside reset ticks relative to the median (and where:
step, tick), the largest |u_k - u_k-1| / u_max per tick within a step, resets, statuses and V.
"""
import json
import sys

import numpy as np
from .experiments import run_c, setup
from .walk_demo import Gait
from .walking import Walker

def metrics(segs, um):
    """segs: list of (width, reset, u) arrays per step."""
    allw = np.concatenate([w for w, r, u, V in segs])
    med = np.median(allw)
    jmax, rmax, where, rwhere, rnr = 0.0, 0.0, None, None, 0.0
    for k, (w, r, u, V) in enumerate(segs):
        d = np.abs(np.diff(w))
        d[r[1:] == 1] = 0          # the change into a reset tick
        if len(d) and d.max() > jmax:
            jmax, where = d.max(), (k, int(np.argmax(d)) + 1)
        du = np.abs(np.diff(u, axis=0)).max(axis=1) / um.min()
        du2 = np.abs(np.diff(u, axis=0)) / um
        du = du2.max(axis=1)
        if len(du) and du.max() > rmax:
            rmax, rwhere = du.max(), (k, int(np.argmax(du)) + 1)
        du[r[1:] == 1] = 0
        if len(du): rnr = max(rnr, du.max())
    return dict(median=float(med), min=float(allw.min()), max_jump_rel=float(jmax / abs(med)), at=where,
                max_rate=float(rmax), rate_at=rwhere, max_rate_outside_resets=float(rnr))

if __name__ == "__main__":
    robot = sys.argv[1]
    what = sys.argv[2:] or ["fig", "walk"]
    s = setup(robot)
    out = {}
    if "fig" in what:
        um = s.scenario.u_max
        for er in (1, 0):
            tr, c = run_c(s, enable_reset=er, u_max=um)
            m = metrics([(tr.width, tr.reset, tr.u, tr.V)], um)
            rs = np.flatnonzero(tr.reset)
            m.update(done=tr.step_completed, t_end=tr.t_end, resets=[float(tr.t[i]) for i in rs],
                     statuses={int(k): int(v) for k, v in zip(*np.unique(tr.status, return_counts=True))},
                     V0=float(tr.V[0]), Vmax=float(tr.V.max()), Vend=float(tr.V[-1]),
                     first_infeasible=float(tr.t[np.flatnonzero(tr.width < 0)[0]]) if np.any(tr.width < 0) else None)
            if len(rs):
                m["min_width_after_reset"] = float(tr.width[rs[0]:].min())
                m["V_after_resets"] = [[float(tr.V[i]), float(tr.V[min(i + 50, len(tr.V) - 1)])] for i in rs]
            out[f"fig_reset{er}"] = m
    if "walk" in what or "tight" in what:
        g = Gait(s); walker = Walker(s.robot, s.scenario)
        nsteps = 3
        for name, um in (("walk", g.u_max), ("tight", s.scenario.u_max)):
            if name not in what: continue
            for er in (1, 0):
                w = walker.walk(g.controller(er, um), g.x0, nsteps)
                segs = [(r.trace.width, r.trace.reset, r.trace.u, r.trace.V) for r in w.steps]
                m = metrics(segs, um)
                m.update(steps=w.completed, end=w.end_reason, resets=[int(r.resets) for r in w.steps],
                         first_tick_width=[float(r.trace.width[0]) for r in w.steps],
                         first_status=[int(r.trace.status[0]) for r in w.steps])
                out[f"{name}_reset{er}"] = m
    for k, v in out.items():
        print(k, json.dumps(v))
