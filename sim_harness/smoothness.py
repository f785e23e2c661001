"""Smoothness of the closed loop (docs/feasibility.md: "The width near eta = 0", "No chatter"), the C library on the welded plant.

    python -m sim_harness.smoothness ROBOT [fig] [walk] [tight] [probe] [mujoco] [repro] [parts] [divergence] [mujoco_walk]
                                           [runs] [jumps] [jumps_mujoco] [--build DIR]

fig: the scenario's step (Fig. 1 / Figs. 2-3) with and without the reset; walk / tight: 3 steps of the
walk with the walk's / the scenario's torque bounds, with and without the reset. Per run: the width's
median and minimum, its largest change per tick outside reset ticks relative to the median (and where:
step, tick), the largest |u_k - u_k-1| / u_max per tick within a step, resets, statuses and V.
probe / mujoco: the scenario's step on the welded plant / on MuJoCo with naive, relaxed and hybrid, the
C width's and the candidate w_K's (lqr_margin) largest change per tick; repro: the first reset and w_K's
first crossing of 0 from x0 and from three x0 + 1e-6 N(0, I), on both plants; parts: the width beside
the input rows' cap and the CLF + torque rows' width (width_parts); divergence: how fast the relaxed
welded loop amplifies a 1e-6 perturbation of x0; mujoco_walk: 3 flat steps on MuJoCo, the width's
largest change per tick within each step; runs: the scenario's step from x0 and 7 states x0 + 1e-6 N(0, I)
(seed 3, tests/test_physical.py's) on both plants (welded only for a point foot) with naive, relaxed and
hybrid: outcomes, the first guard and reset, V, the width's largest change per tick and the reset's COM drift
(counts over runs: the loops are chaotic, one run's ticks are not a property); jumps: what makes the width
jump without the reset (jump_causes; jumps_mujoco: the same on MuJoCo). --build DIR: the C library of another build of ROBOT (e.g. a variant
with [solver].clf_soft_gain = 1, generated and built outside the tree).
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

def max_jump(width, reset) -> tuple[float, int | None]:
    """The width's largest change per tick outside reset ticks, relative to |median| (issue 13's continuity
    measure), and the tick it arrives at. The change into a reset tick is the reset's own and left out;
    ticks with a non-finite width count as an infinite change."""
    w, r = np.asarray(width, float), np.asarray(reset, int)
    if len(w) < 2:
        return 0.0, None
    d = np.abs(np.diff(w))
    d[~np.isfinite(d)] = np.inf
    d[r[1:] == 1] = 0.0
    k = int(np.argmax(d))
    med = abs(float(np.median(w[np.isfinite(w)])))
    return float(d[k] / med) if med > 0 else np.inf, k + 1


def lqr_gain(ref, r: float) -> np.ndarray:
    """K = G'S / r, S from the CARE on (F, G) with state weight P_eps and input weight r I: (22) with
    another r than the QCQP's [clf].lqr_r (a gentler feedback for the candidate w_K)."""
    import scipy.linalg
    S = scipy.linalg.solve_continuous_are(ref.F, ref.G, ref.P_eps, r * np.eye(ref.m))
    return ref.G.T @ S / r


def lqr_margin(ref, A: np.ndarray, b: np.ndarray, d: dict, K: np.ndarray | None = None) -> float:
    """The candidate width w_K (docs/feasibility.md, "The width near eta = 0", evidence): the input rows' margin at the
    paper's explicit feedback mu = -K eta (22), in the normalised width's units (a fraction of every
    joint's torque range; contact rows in normalised torque). This is the margin the QCQP (24) asks of
    alpha*, evaluated at the current alpha; unlike the LP width it does not let mu range freely, so it
    sees the feed-forward and feedback torque the trajectory demands."""
    mu = -(ref.qcqp.K if K is None else K) @ d["eta"]
    s = np.linalg.norm(d["A_u"] * ref.u_max[None, :], axis=1)
    s[s <= 0] = 1.0
    return float(np.min((b[1:] - A[1:] @ mu) / s))


class Probe:
    """on_tick callback: records the C tick's width and reset, and the reference's w_K at the same (t, x)
    under the controller's current alpha."""

    def __init__(self, robot, ctrl, u_max):
        from .reference import ReferenceController
        self.ctrl, self.ref = ctrl, ReferenceController(robot, u_max=u_max)
        self.t, self.width, self.reset, self.wk, self.V = [], [], [], [], []

    def __call__(self, t, x, u, info):
        self.ref.alpha = self.ctrl.alpha.copy()
        A, b, d = self.ref.constraint_rows(t, x)
        self.t.append(t); self.width.append(float(info.width)); self.reset.append(int(info.reset))
        self.wk.append(lqr_margin(self.ref, A, b, d)); self.V.append(float(info.V))

    def summary(self) -> dict:
        jw, kw = max_jump(self.width, self.reset)
        jk, kk = max_jump(self.wk, self.reset)
        t = np.array(self.t)
        return dict(width_median=float(np.median(self.width)), width_min=float(np.min(self.width)),
                    width_max_jump_rel=jw, width_jump_t=None if kw is None else float(t[kw]),
                    wK_median=float(np.median(self.wk)), wK_max_jump_rel=jk,
                    wK_jump_t=None if kk is None else float(t[kk]),
                    resets=[float(v) for v in t[np.array(self.reset) == 1]], Vmax=float(np.max(self.V)))


def first_crossing(t, w, level: float) -> float | None:
    """The first time the width is <= level (the guard (29)-(30) of a width w), None if never."""
    w = np.asarray(w, float)
    k = np.flatnonzero(w <= level)
    return float(np.asarray(t)[k[0]]) if len(k) else None


def run_fig(s, plant: str, enable_reset: int, x0=None, policy: str = "relaxed", t_max: float | None = None):
    """The scenario's single step (its torque bounds) on the welded plant ('welded') or MuJoCo ('mujoco'),
    probed; returns (Probe, outcome dict)."""
    from .library import CController
    from .scenario_step import run_scenario_step
    sc = s.scenario
    ctrl = CController(s.lib, enable_reset=enable_reset, u_max=sc.u_max, infeasible_policy=policy)
    p = Probe(s.robot, ctrl, sc.u_max)
    run = run_scenario_step(s, plant, ctrl, x0=x0, on_tick=p, t_max=t_max)
    if plant == "welded":
        out = dict(completed=run.completed, end=run.raw.end_reason, t_end=float(run.raw.t_end))
    else:
        out = dict(completed=run.completed, end=run.failure or "touchdown", t_end=run.raw.t_failure)
    return p, out


def com_drift(s, alpha_after: np.ndarray, t0: float) -> dict[str, float]:
    """The largest |y^d_i(t, alpha_after) - y^d_i(t, alpha0)| over [t0, T] for the COM outputs (m)."""
    from .reference import ReferenceController
    ref = ReferenceController(s.robot)
    names = [o.name for o in s.robot.spec.outputs]
    ts = np.linspace(t0, max(t0, s.robot.spec.duration), 50)
    d = np.max([np.abs(ref.desired(t, alpha_after)[0] - ref.desired(t, s.lib.nominal_alpha())[0]) for t in ts], axis=0)
    return {k: float(d[names.index(k)]) for k in ("com_x", "com_y", "com_z") if k in names}


def scenario_runs(s, runs: int = 8, eps: float = 1e-6, seed: int = 3) -> dict:
    """The scenario's step over perturbed initial states, per plant and controller (see the module's "runs")."""
    from .experiments import perturbed
    from .library import CController
    from .scenario_step import run_scenario_step
    sc = s.scenario
    out = {}
    omega = s.robot.spec.omega_star
    for plant in ("welded", "mujoco") if s.robot.spec.contact is not None else ("welded",):
        for label, policy, er in (("naive", "naive", 0), ("relaxed", "relaxed", 0), ("hybrid", "relaxed", 1)):
            rows = []
            for si in perturbed(s, runs, eps, seed):
                ctrl = CController(si.lib, enable_reset=er, u_max=sc.u_max, infeasible_policy=policy)
                run = run_scenario_step(si, plant, ctrl)
                t, w, V, reset, fail = run.t, run.width, run.V, run.reset, run.failure
                rs = np.flatnonzero(reset)
                # the guard: the width (after a reset on its tick, as info.width reports it) at or below omega*, or a reset
                g = [v for v in (first_crossing(t, w, omega), float(t[rs[0]]) if len(rs) else None) if v is not None]
                row = dict(failure=fail, t_end=float(t[-1]), first_guard=min(g) if g else None,
                           resets=[round(float(t[i]), 3) for i in rs], Vmax=float(np.max(V)),
                           width_jump=max_jump(w, reset)[0])
                if len(rs):
                    row["com_drift"] = com_drift(si, ctrl.alpha, float(t[rs[0]]))
                rows.append(row)
            g = [r["first_guard"] for r in rows if r["first_guard"] is not None]
            drift = [r["com_drift"] for r in rows if "com_drift" in r]
            out[f"{plant}_{label}"] = dict(
                Vmax_min_max=[min(r["Vmax"] for r in rows), max(r["Vmax"] for r in rows)],
                width_jump_max=max(r["width_jump"] for r in rows),
                com_drift_max={k: max(d[k] for d in drift) for k in drift[0]} if drift else None,
                completed=sum(r["failure"] is None for r in rows), runs=len(rows),
                failures=sorted({str(r["failure"]) for r in rows if r["failure"] is not None}),
                first_guard_min_max=[min(g), max(g)] if g else None, guard_runs=len(g), runs_detail=rows)
    return out


def width_parts(ref, A: np.ndarray, b: np.ndarray, d: dict) -> tuple[float, float]:
    """(the input rows' cap, the CLF and torque rows' width): the width LP (HiGHS, the reference's scaled
    rows) without the CLF row, and without the contact rows. alpha moves only the CLF row, so the first is
    what no reset can raise; the width is at most the smaller of the two."""
    from .reference import width_of
    As, bs = ref.width_rows(A, b, d)
    nt = 1 + 2 * ref.n
    return width_of(As[1:], bs[1:]), width_of(As[:nt], bs[:nt])


def divergence(s, seed: int = 7, t_max: float | None = None) -> dict:
    """How fast the relaxed closed loop amplifies a 1e-6 N(0, I) perturbation of x0: the first time the
    state error max |x - x'| exceeds 1e-5, 1e-3 and 1e-1 (None: never within the step)."""
    rng = np.random.default_rng(seed)
    xs = []
    for k in range(2):
        x0 = np.array(s.x0) + (0.0 if k == 0 else 1e-6 * rng.standard_normal(len(s.x0)))
        from .closed_loop import run_step
        from .library import CController
        ctrl = CController(s.lib, enable_reset=0, u_max=s.scenario.u_max)
        tr = run_step(ctrl, s.robot, s.scenario, x0, t_max=t_max)
        xs.append(tr)
    n = min(len(xs[0].x), len(xs[1].x))
    dx = np.max(np.abs(xs[0].x[:n] - xs[1].x[:n]), axis=1)
    out = {}
    for thr in (1e-5, 1e-3, 1e-1):
        k = np.flatnonzero(dx > thr)
        out[f"t_dx_above_{thr:g}"] = float(xs[0].t[k[0]]) if len(k) else None
    return out


def clf_torque_width(ref, A: np.ndarray, b: np.ndarray, d: dict) -> tuple[float, np.ndarray, np.ndarray]:
    """The normalised width of the CLF row and the torque rows alone, in closed form (see jump_causes), from
    the reference's rows (A, b, d = ref.constraint_rows(t, x)): (width, g, u0_hat), g the CLF row's normal in
    normalised torque u / u_max and u0_hat the torque at mu = 0 over u_max."""
    um = ref.u_max
    kappa = ref.c3 / ref.spec.epsilon
    g = um * (d["A_io"].T @ A[0])
    u0 = d["A_io_inv"] @ (-d["b_io"] + d["yddd"]) / um
    k, b_s = kappa * (d["V"] + ref.spec.v_floor), b[0] + kappa * ref.spec.v_floor
    G = np.abs(g).sum()
    return min(1.0, (G + g @ u0 + b_s) / (G + k)), g, u0


def jump_causes(s, runs: int = 8, eps: float = 1e-6, seed: int = 3, top: int = 5, plant: str = "welded") -> dict:
    """What makes the width jump without the reset: on the relaxed step (the welded plant, or MuJoCo) from x0 and runs - 1 states
    x0 + eps N(0, I), the `top` largest per-tick changes of the width, each split by swapping rows
    between the two ticks (the reference's scaled rows, HiGHS): the next tick's CLF row on this tick's
    input rows gives the CLF row's share of the change, the rest is the input rows'. Also the CLF row's
    turn (degrees) and the largest torque change per tick / u_max there. Why a few degrees move the width so
    much: on the CLF and torque rows alone the width is, in closed form, (G + g'u0_hat + b_s) / (G + k) (at most
    1), g = diag(u_max) A_io' a the CLF row's normal in normalised torque, G = |g|_1, u0_hat = u0 / u_max the
    torque at mu = 0, b_s = b + kappa V_f and k = kappa (V + V_f) the row's shifted right side and V-rate scale
    (min over the box shrunk by w of g'u_hat is -(1 - w) G); so the width moves with the turn of g, not of a,
    and g turns by what A_io' (cond ~1e4) makes of a's turn. Reported: g's turn, the closed form on both
    ticks against HiGHS on those rows, |u0_hat|_inf, and |g| / (|diag(u_max) A_io'|_2 |a|) (min, median).
    Typical gain for comparison: the same ratio on every tick of the runs (median). Also, at each jump, the
    largest second difference of the state's velocities over its neighbours (rad/s): a flicker of period two
    ticks in the plant, which a turn of a of a fraction of a degree shows as a turn of g of tens of degrees."""
    from .experiments import perturbed
    from .scenario_step import run_scenario_step
    from .library import CController
    from .reference import ReferenceController, width_of
    um = s.scenario.u_max
    out = []
    all_gain = []
    for run in perturbed(s, runs, eps, seed):
        ctrl = CController(run.lib, enable_reset=0, u_max=um)
        ref = ReferenceController(run.robot, u_max=um)
        ticks = []

        def tick(t, x, u, info):
            ref.alpha = ctrl.alpha.copy()
            A, b, d = ref.constraint_rows(t, x)
            As, bs = ref.width_rows(A, b, d)
            closed, g, u0 = clf_torque_width(ref, A, b, d)
            # |g| against the most A_io' could make of a: small where g passes near zero (its direction swings)
            gain = np.linalg.norm(g) / (np.linalg.norm(um[:, None] * d["A_io"].T, 2) * np.linalg.norm(A[0]))
            ticks.append((float(info.width), As, bs, np.array(u, float), g, closed, float(np.abs(u0).max()), gain))
            vel.append(np.array(x[len(x) // 2:], float))
        vel = []
        run_scenario_step(run, plant, ctrl, on_tick=tick)
        vel = np.array(vel)
        w = np.array([k[0] for k in ticks])
        all_gain += [k[7] for k in ticks]
        med = abs(float(np.median(w)))
        for i in np.argsort(np.abs(np.diff(w)))[::-1][:top]:
            (w0, A0, b0, u0, g0, c0, f0, r0), (w1, A1, b1, u1, g1, c1, f1, r1) = ticks[i], ticks[i + 1]
            # both sides of the split by HiGHS on the same rows (the C width agrees with it to rounding)
            w0, w1 = width_of(A0, b0), width_of(A1, b1)
            clf_only = width_of(np.vstack([A1[:1], A0[1:]]), np.r_[b1[:1], b0[1:]]) - w0
            turn = np.degrees(np.arccos(np.clip(A0[0] @ A1[0] / (np.linalg.norm(A0[0]) * np.linalg.norm(A1[0])),
                                                -1.0, 1.0)))
            turn_g = np.degrees(np.arccos(np.clip(g0 @ g1 / (np.linalg.norm(g0) * np.linalg.norm(g1)), -1.0, 1.0)))
            n = len(u0)   # the CLF row and the torque rows alone, by HiGHS: what the closed form describes
            wt0, wt1 = width_of(A0[:1 + 2 * n], b0[:1 + 2 * n]), width_of(A1[:1 + 2 * n], b1[:1 + 2 * n])
            lo, hi = max(i - 1, 0), min(i + 3, len(vel))   # the jump's ticks and one on each side
            v = vel[lo:hi]
            flicker = float(np.abs(v[2:] - 2 * v[1:-1] + v[:-2]).max()) if len(v) >= 3 else 0.0
            out.append(dict(change_rel=float((w1 - w0) / med), clf_share=float(clf_only / (w1 - w0)),
                            change_abs=float(abs(w1 - w0)), velocity_flicker=flicker,
                            clf_turn_deg=float(turn), du_max=float(np.max(np.abs(u1 - u0) / um)),
                            torque_normal_turn_deg=float(turn_g),
                            closed_form_err=float(max(abs(c0 - wt0), abs(c1 - wt1))),
                            u0_hat_inf=float(max(f0, f1)), normal_gain=float(min(r0, r1))))
    col = {k: np.array([o[k] for o in out]) for k in out[0]}
    span = lambda k, nd: [round(float(col[k].min()), nd), round(float(col[k].max()), nd)]  # noqa: E731
    return dict(jumps=len(out), clf_share_min=float(col["clf_share"].min()),
                clf_share_median=float(np.median(col["clf_share"])), clf_turn_deg=span("clf_turn_deg", 2),
                du_max_at_jumps=span("du_max", 4), change_rel_max=float(np.abs(col["change_rel"]).max()),
                torque_normal_turn_deg=span("torque_normal_turn_deg", 2),
                closed_form_err_max=float(col["closed_form_err"].max()), u0_hat_inf=span("u0_hat_inf", 3),
                change_abs=span("change_abs", 3), velocity_flicker=span("velocity_flicker", 5),
                normal_gain=[float(col["normal_gain"].min()), float(np.median(col["normal_gain"]))],
                normal_gain_all_ticks_median=float(np.median(all_gain)))


if __name__ == "__main__":
    robot = sys.argv[1]
    args = sys.argv[2:]
    build = None
    if "--build" in args:   # another build of the robot's library (a variant generated outside the tree)
        k = args.index("--build")
        build, args = args[k + 1], args[:k] + args[k + 2:]
    what = args or ["fig", "walk"]
    if build is None:
        s = setup(robot)
    else:
        from pathlib import Path
        from .keep_study import setup_with
        s = setup_with(robot, Path(build))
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
    for plant in ("welded", "mujoco"):
        if plant not in what and not (plant == "welded" and "probe" in what):
            continue
        for label, policy, er in (("naive", "naive", 0), ("relaxed", "relaxed", 0), ("hybrid", "relaxed", 1)):
            p, o = run_fig(s, plant, er, policy=policy)
            out[f"{plant}_{label}"] = dict(o, **p.summary())
    if "repro" in what:
        # The guard's tick under 1e-6 perturbations of the initial state, on both plants: the C hybrid's
        # first reset, and the first tick where w_K (on the run without the reset) falls to 0.
        rng = np.random.default_rng(7)
        for plant in ("welded", "mujoco") if s.robot.spec.contact is not None else ("welded",):
            first, cross = [], []
            for k in range(4):
                x0 = np.array(s.x0) + (0.0 if k == 0 else 1e-6 * rng.standard_normal(len(s.x0)))
                p, _ = run_fig(s, plant, 1, x0=x0)
                first.append(p.summary()["resets"][:1])
                p, _ = run_fig(s, plant, 0, x0=x0)
                cross.append(first_crossing(p.t, p.wk, 0.0))
            out[f"repro_{plant}"] = dict(first_reset=first, wK_crossing_0=cross)
    if "parts" in what:
        # The width against its two parts along the relaxed welded step, every 20th tick.
        from .closed_loop import run_step
        from .library import CController
        from .reference import ReferenceController
        ctrl = CController(s.lib, enable_reset=0, u_max=s.scenario.u_max)
        ref = ReferenceController(s.robot, u_max=s.scenario.u_max)
        rows = []

        def part_tick(t, x, u, info):
            if int(round(t / s.scenario.control_dt)) % 20 == 0:
                A, b, d = ref.constraint_rows(t, x)
                cap, clf = width_parts(ref, A, b, d)
                rows.append([round(t, 3), round(float(info.width), 4), round(cap, 4), round(clf, 4),
                             round(float(info.V), 4)])
        run_step(ctrl, s.robot, s.scenario, s.x0, on_tick=part_tick)
        out["parts_t_width_cap_clftorque_V"] = rows
    if "mujoco_walk" in what:
        # The flat walk on MuJoCo (the walk's own bounds, 3 steps), with and without the reset: the width's
        # largest change per tick within a step (the change across a touchdown's begin_step left out).
        from .library import CController
        from .mujoco_loop import run_mujoco
        g = Gait(s)
        for er in (1, 0):
            ctrl = g.controller(er)
            r = run_mujoco(ctrl, s.robot, g.x0, 3, u_max=g.u_max, control_dt=s.scenario.control_dt,
                           touchdown_after=s.scenario.touchdown_after)
            tk = r.ticks
            jumps = [max_jump(tk["width"][tk["step"] == k], tk["reset"][tk["step"] == k])[0]
                     for k in np.unique(tk["step"])]
            out[f"mujoco_walk_reset{er}"] = dict(steps=r.steps_completed, failure=r.failure,
                                                 max_jump_rel_per_step=[round(j, 4) for j in jumps],
                                                 resets=int(np.sum(tk["reset"])))
    if "runs" in what:
        out.update(scenario_runs(s))
    if "divergence" in what:
        out["divergence_welded"] = divergence(s)
    if "jumps" in what:
        out["jump_causes_welded_relaxed"] = jump_causes(s)
    if "jumps_mujoco" in what:
        out["jump_causes_mujoco_relaxed"] = jump_causes(s, plant="mujoco")
    for k, v in out.items():
        print(k, json.dumps(v))
