"""make bench: the cost of a tick and of a reset, beside the reference and peer solvers, in one run.

    python bench/run.py ROBOT [--fast] [--out DIR]

Writes DIR/ROBOT.json (every figure) and DIR/ROBOT.md (the tables; every
robot with results in DIR side by side). DIR defaults to bench/results/.
--fast runs the same code on a few ticks and instances (the smoke test).
Needs `make bench-prep ROBOT=...` first (make bench does it). See
bench/README.md for what is measured and how.
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import json
import os
import platform
import subprocess
import sys
import time
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(HERE))

from tqdm import tqdm  # noqa: E402

import cbench  # noqa: E402
from feasctrl_tools.progress import bar  # noqa: E402
import peers  # noqa: E402
import report  # noqa: E402


@dataclass
class Plan:
    """How much of everything a run measures."""

    fast: bool
    reps: int            # repetitions of each C replay
    tick_limit: int      # ticks of the plain run replayed (0: all); the hybrid run keeps its first reset tick
    ref_stride: int      # every k-th tick for the Python reference
    peer_stride: int     # every k-th feasible tick for the QP peers and the LP
    icount_ticks: int    # ticks under callgrind (0: all)
    instances: int       # QCQP instances
    reset_reps: int
    model_reps: int
    chunks: int          # the tick replays' repetitions in this many alternating chunks per build


FULL = Plan(False, reps=200, tick_limit=0, ref_stride=1, peer_stride=1, icount_ticks=0, instances=100, reset_reps=20,
            model_reps=200, chunks=4)
FAST = Plan(True, reps=4, tick_limit=30, ref_stride=15, peer_stride=6, icount_ticks=6, instances=3, reset_reps=2,
            model_reps=3, chunks=2)


@contextlib.contextmanager
def quiet_stdout(fds=(1,)):
    """Silence what C libraries print on fd 1 (qpOASES's banner, OSQP's polish notes) and, for the
    NLP solves, fd 2 (CasADi's dumps of a failed subproblem: the failure is recorded in the results)."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(fd) for fd in fds]
    with open(os.devnull, "w") as dn:
        for fd in fds:
            os.dup2(dn.fileno(), fd)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            for fd, sv in zip(fds, saved):
                os.dup2(sv, fd)
                os.close(sv)


def log(msg: str) -> None:
    # above the progress bar (tqdm.write), on stderr like the bar
    tqdm.write(f"[bench] {msg}", file=sys.stderr)


# ---- the machine ------------------------------------------------------------------------

def machine(robot: str) -> dict:
    cpu, mhz = "unknown", None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name") and cpu == "unknown":
                cpu = line.split(":", 1)[1].strip()
            if line.startswith("cpu MHz") and mhz is None:
                mhz = float(line.split(":", 1)[1])
    except OSError:
        pass
    cc = os.environ.get("CC", "cc")
    try:
        compiler = subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.splitlines()[0]
    except (OSError, IndexError):
        compiler = cc
    flags = (ROOT / "build" / robot / "bench" / "bench.cflags")
    pkgs = {}
    for p in ("numpy", "scipy", "casadi", "osqp", "quadprog", "daqp", "proxsuite", "piqp", "highspy", "pin"):
        try:
            pkgs[p] = metadata.version(p)
        except metadata.PackageNotFoundError:
            pkgs[p] = None
    return dict(cpu=cpu, cpu_mhz=mhz, cores=os.cpu_count(), compiler=compiler, loadavg_start=loadavg(),
                cflags=flags.read_text().strip() if flags.is_file() else None,
                kernel=platform.release(), python=platform.python_version(),
                date=datetime.datetime.now().astimezone().isoformat(timespec="seconds"), packages=pkgs,
                pinned_cpu=os.environ.get("BENCH_CPU"),
                note="nothing is isolated: other processes on the machine share its cores (see the load averages)")


def loadavg() -> list[float] | None:
    try:
        return [float(v) for v in Path("/proc/loadavg").read_text().split()[:3]]
    except OSError:
        return None


# ---- the tick ----------------------------------------------------------------------------

def record_run(s, enable_reset: int, u_max, reset_budget: int | None = None):
    """A closed-loop step with the C controller (cffi, plain build): its states, and per tick the QP rows.
    ``reset_budget``: feasctrl_config_t.reset_budget (None: the spec's)."""
    from sim_harness.closed_loop import run_step
    from sim_harness.library import CController

    ctrl = CController(s.lib, enable_reset=enable_reset, u_max=u_max, reset_budget=reset_budget)
    rows = []
    alpha = [ctrl.alpha]
    u_prev = [None]   # the last torque: the slew-rate rows' centre on the next tick (none on a step's first)

    def on_tick(t, x, u, info):
        A, b, lam = ctrl.last_qp()
        rows.append(dict(A=A, b=b, lam=lam, mu=info.mu.copy(), relaxed=int(info.qp_relaxed), width=info.width,
                         reset=int(info.reset), V=info.V, first=len(rows) == 0, alpha_before=alpha[0],
                         t=float(t), x=np.array(x, float), u_prev=u_prev[0], rate_relaxed=int(info.rate_relaxed),
                         sqp_phases=int(info.sqp_phases), guard=int(info.guard)))
        alpha[0] = ctrl.alpha
        u_prev[0] = np.array(u, float)

    tr = run_step(ctrl, s.robot, s.scenario, s.x0, on_tick=on_tick)
    return tr, rows


def limit_ticks(tr, plan: Plan) -> int:
    """How many ticks of a recorded run to replay (in order, from the first)."""
    n = len(tr.t)
    if not plan.tick_limit:
        return n
    k = plan.tick_limit
    resets = np.flatnonzero(tr.reset)
    if len(resets):
        k = max(k, int(resets[0]) + 2)
    return min(n, k)


def budget_arg(s, reset_budget: int | None) -> int | None:
    """The driver's RESET_BUDGET argument: none where the budget is the spec's default (drivers built before
    the argument existed replay such a run too, bench/ab.py)."""
    return None if reset_budget is None or reset_budget == s.robot.spec.solver.reset_budget else int(reset_budget)


def tick_block(s, robot: str, name: str, enable_reset: int, u_max, plan: Plan, work: Path,
               reset_budget: int | None = None) -> tuple[dict, dict]:
    tr, rows = record_run(s, enable_reset, u_max, reset_budget)
    n = limit_ticks(tr, plan)
    t, x = tr.t[:n], tr.x[:n]
    samples = work / f"samples_{name}.bin"
    cbench.write_samples(samples, t, x)
    args = cbench.tick_args(enable_reset, u_max, budget_arg(s, reset_budget))
    # The two builds alternate in chunks of repetitions, so that a change of the machine's load
    # during the run falls on both alike; every chunk is its own process with its own warm-up.
    chunks = max(1, min(plan.chunks, plan.reps))
    log(f"{name}: {n} ticks x {plan.reps} repetitions, plain and profiling builds in {chunks} alternating chunks")
    outs = {False: [], True: []}
    for c in range(chunks):
        reps = plan.reps // chunks + (1 if c < plan.reps % chunks else 0)
        for prof in (False, True):
            outs[prof].append(cbench.run_driver(cbench.driver(robot, prof), "tick", samples,
                                                work / f"tick_{name}_{'prof' if prof else 'plain'}_{c}.bin", reps, args))
    same = all(np.array_equal(o.items["u"], tr.u[:n]) for o in outs[False] + outs[True])
    plain, prof = cbench.merge(outs[False]), cbench.merge(outs[True])
    if plain.phases is not None or prof.phases is None:
        # build/<robot>/ staged with PROFILE=1 earlier keeps it (the build does not track PROFILE)
        raise RuntimeError(f"build/{robot}/ must be the plain build and build/{robot}-prof/ the profiling one: "
                           f"remove them and run `make bench-prep ROBOT={robot}`")
    resets = [int(k) for k in np.flatnonzero(plain.items["reset"])]
    per_tick_med = np.median(plain.ns, axis=0)
    ph = prof.phases
    phases = {}
    tot_med = float(np.median(prof.ns))
    for i, pname in enumerate(cbench.PHASES):
        st = cbench.stats_ns(ph[:, :, i])
        st["share_of_sum_of_medians"] = None
        phases[pname] = st
    msum = sum(v["median"] for v in phases.values())
    for v in phases.values():
        v["share_of_sum_of_medians"] = v["median"] / msum if msum > 0 else None
    no_reset = np.ones(n, bool)
    no_reset[resets] = False
    # the ticks that ran the reset's SQP phases (the immediate reset: its guard tick, which applies it; the
    # anytime reset: the guard tick and the ticks after it until the tick that applies alpha*)
    work_ticks = [k for k in range(n) if rows[k]["sqp_phases"] > 0]
    out = dict(
        enable_reset=int(enable_reset), u_max=[float(v) for v in u_max], ticks=int(n), ticks_in_loop=int(len(tr.t)),
        reset_budget=None if reset_budget is None else int(reset_budget),
        reset_budget_arg=budget_arg(s, reset_budget),
        end_reason=tr.end_reason, reps=plan.reps, resets=resets,
        status_counts={str(int(k)): int(v) for k, v in zip(*np.unique(plain.items["status"], return_counts=True))},
        relaxed_ticks=int(np.sum(plain.items["qp_relaxed"])),
        replay_matches_loop=bool(same), chunks=chunks, clock_overhead_ns=plain.clock_overhead_ns,
        plain=cbench.stats_ns(plain.ns), plain_without_reset_ticks=cbench.stats_ns(plain.ns[:, no_reset]),
        plain_per_tick_median=cbench.stats_ns(per_tick_med),
        prof=cbench.stats_ns(prof.ns), prof_total_median=tot_med, phases=phases,
        qp_iter=dict(median=float(np.median(plain.items["qp_iter"])), max=int(plain.items["qp_iter"].max())),
        reset_ticks=[dict(tick=k, t=float(t[k]), plain_median_ns=float(np.median(plain.ns[:, k])),
                          prof_median_ns=float(np.median(prof.ns[:, k])),
                          phases_median_ns={p: float(np.median(ph[:, k, i])) for i, p in enumerate(cbench.PHASES)},
                          sqp_iter=int(plain.items["sqp_iter"][k])) for k in resets],
        reset_work_ticks=[dict(tick=k, phases=rows[k]["sqp_phases"], guard=rows[k]["guard"], reset=rows[k]["reset"],
                               plain_median_ns=float(np.median(plain.ns[:, k])),
                               reset_phase_median_ns=float(np.median(ph[:, k, cbench.PHASES.index("reset SQP")])))
                          for k in work_ticks],
    )
    data = dict(t=t, x=x, rows=rows[:n], samples=samples, qp_ns=np.median(ph[:, :, 4], axis=0),
                lp_ns=np.median(ph[:, :, 2], axis=0), tick_ns=per_tick_med, trace=tr,
                u_max=np.asarray(u_max, float))
    return out, data


def icount_block(robot: str, name: str, data: dict, enable_reset: int, u_max, plan: Plan, work: Path,
                 budget: int | None = None) -> dict:
    samples = data["samples"]
    if plan.icount_ticks:
        samples = work / f"samples_{name}_icount.bin"
        cbench.write_samples(samples, data["t"][:plan.icount_ticks], data["x"][:plan.icount_ticks])
    log(f"{name}: instructions per tick under callgrind")
    return cbench.callgrind_ticks(cbench.driver(robot, False), samples, work / f"callgrind_{name}", enable_reset, u_max,
                                  budget)


def reference_block(s, data: dict, enable_reset: int, u_max, plan: Plan) -> dict:
    """The Python reference controller on the same states, in order, one perf_counter per tick."""
    from sim_harness.reference import ReferenceController

    ref = ReferenceController(s.robot, enable_reset=bool(enable_reset), u_max=u_max)
    idx = np.arange(0, len(data["t"]), plan.ref_stride)
    sec, du = [], []
    for k in idx:
        # the C loop's alpha before the tick and last torque (the torque-rate term's): the replay strides over
        # ticks, and the reference's own reset must start from where the C controller's did
        ref.u_last = data["trace"].u[k - 1].copy() if k > 0 else None
        ref.alpha = data["rows"][k]["alpha_before"].copy()
        t0 = time.perf_counter()
        u, _ = ref.step(float(data["t"][k]), data["x"][k])
        sec.append(time.perf_counter() - t0)
        du.append(float(np.max(np.abs(u - data["trace"].u[k]))))
    ns = np.array(sec) * 1e9
    c_ns = data["tick_ns"][idx]
    return dict(ticks=int(len(idx)), timer="time.perf_counter around ReferenceController.step", ns=cbench.stats_ns(ns),
                ratio_of_medians=float(np.median(ns) / np.median(c_ns)),
                per_tick_ratio=cbench.stats_ns(ns / c_ns), max_du_vs_c=float(max(du)))


# ---- the QP and the LP against peers -------------------------------------------------------

def qp_block(s, blocks: dict, plan: Plan) -> dict:
    """Every feasible tick's QP (19) rows (feasctrl_last_qp), ours beside the peers. Only where the tick QP is
    (19)'s min mu'mu: with the soft CLF row or the feedback target (biped3d) it is another QP, and timing ours
    against peers that solve (19) would compare different problems (they differed by 0.14 in mu)."""
    sol = s.robot.spec.solver
    if sol.clf_soft_gain > 0 or sol.clf_feedback_gain > 0:
        why = (f"not run: this robot's tick QP is not (19)'s min mu'mu (clf_soft_gain {sol.clf_soft_gain:g}, "
               f"clf_feedback_gain {sol.clf_feedback_gain:g}: min |mu - mu_nom|^2 + p delta^2 under the soft CLF row), "
               "so no peer solves the QP the tick solves")
        log(f"QP (19) peers: {why}")
        return dict(applicable=False, instances=0, why=why)
    items = []
    onset = s.robot.spec.solver.torque_rate_onset
    for name, d in blocks.items():
        # the QP (19) itself, min mu'mu: the feasible ticks without the torque-rate term (width >= its onset)
        feas = [k for k, r in enumerate(d["rows"]) if not r["relaxed"] and (r["first"] or r["width"] >= onset
                                                                            or s.robot.spec.solver.torque_rate_weight == 0)]
        for k in feas[::plan.peer_stride]:
            items.append((name, k, d["rows"][k], float(d["qp_ns"][k])))
    log(f"QP (19): {len(items)} feasible ticks, ours and {7} peers")
    with quiet_stdout():
        ps = peers.qp_peers(s.robot, s.lib.nrows, s.lib.ny)
        res = {p.name: dict(t=[], err=[], viol=[], fail=0, iters=[]) for p in ps}
        ours = dict(t=[], err=[], viol=[], kkt=[])
        ref_kkt, trivial, active = [], 0, []
        for name, k, r, qp_ns in items:
            A, b = r["A"], qp_rows_b(s, blocks[name], r)
            mu_ref, lam_ref, kk = peers.qp_reference(A, b)
            ref_kkt.append(max(kk.values()))
            trivial += int(np.all(b >= 0))
            active.append(int(np.sum(lam_ref > 0)))
            acc = peers.accuracy(A, b, r["mu"], mu_ref)
            ours["t"].append(qp_ns * 1e-9)
            ours["err"].append(acc["err"])
            ours["viol"].append(acc["viol"])
            ours["kkt"].append(max(peers.kkt(A, b, r["mu"], r["lam"]).values()))
            for p in ps:
                pr = p.solve(A, b)
                if not pr.ok or pr.mu is None or not np.all(np.isfinite(pr.mu)):
                    res[p.name]["fail"] += 1
                    continue
                a = peers.accuracy(A, b, pr.mu, mu_ref)
                res[p.name]["t"].append(pr.time)
                res[p.name]["err"].append(a["err"])
                res[p.name]["viol"].append(a["viol"])
                res[p.name]["iters"].append(pr.iters)

    def summ(v: dict) -> dict:
        t = np.array(v["t"]) * 1e9
        return dict(solved=len(v["t"]), failed=v.get("fail", 0), ns=cbench.stats_ns(t) if len(t) else None,
                    err_median=float(np.median(v["err"])) if v["err"] else None,
                    err_max=float(np.max(v["err"])) if v["err"] else None,
                    viol_max=float(np.max(v["viol"])) if v["viol"] else None)

    out_peers = []
    for p in ps:
        d = summ(res[p.name])
        d.update(name=p.name, timer=p.timer,
                 iters_median=float(np.median(res[p.name]["iters"])) if res[p.name]["iters"] else None)
        out_peers.append(d)
    o = summ(ours)
    o.update(name="ours (embedded OSQP + exact refinement, in the tick)",
             timer="profiling build, phase 4 (QP), per-tick median over the repetitions",
             kkt_max=float(np.max(ours["kkt"])))
    return dict(instances=len(items), problem="min mu'mu s.t. A mu <= b (NROWS x NY, feasctrl_last_qp), "
                "b with the torque rows tightened by the slew-rate rows where the tick had them (not relaxed), "
                "the feasible ticks of both runs without the torque-rate term (width >= torque_rate_onset)", mu_zero_optimal=trivial,
                active_rows=dict(median=float(np.median(active)), max=int(np.max(active))),
                reference="quadprog (Goldfarb-Idnani, double)", reference_kkt_max=float(np.max(ref_kkt)),
                accuracy="err = |mu - mu_ref|_inf / max(1, |mu_ref|_inf); viol = max(0, max(A mu - b)) / max(1, |b|_inf)",
                ours=o, peers=out_peers)


def width_lp_rows(s, d: dict, r: dict):
    """The rows of one recorded tick as its width LP solved them: the reference's
    ReferenceController.width_rows (the Python mirror of c_runtime/src/width_scale.c), so the scaling
    has one source. The input rows' scales depend on the state alone (the contact rows' normals in
    torque space, A_u), the CLF row's on the tick's V (info.V, after a reset the new alpha's)."""
    ref = d.setdefault("_ref", None)
    if ref is None:
        from sim_harness.reference import ReferenceController
        ref = d["_ref"] = ReferenceController(s.robot, u_max=d["u_max"])
    if not ref.normalized:
        return r["A"], r["b"]
    _, _, dref = ref.constraint_rows(r["t"], r["x"])
    return ref.width_rows(r["A"], r["b"], dict(V=r["V"], A_u=dref["A_u"]))


def qp_rows_b(s, d: dict, r: dict) -> np.ndarray:
    """The right-hand side the tick's QP (19) solved: the torque rows tightened by the slew-rate rows
    |u - u_prev| <= r u_max ([solver].torque_rate_max; the reference's rate_rows_b, the C tick's
    build_qp), unless they were off (a step's first tick, r = 0) or gave way (info.rate_relaxed)."""
    ref = d.setdefault("_ref", None)
    if ref is None:
        from sim_harness.reference import ReferenceController
        ref = d["_ref"] = ReferenceController(s.robot, u_max=d["u_max"])
    if r["u_prev"] is None or r["rate_relaxed"]:
        return r["b"]
    ref.u_last = r["u_prev"]
    br = ref.rate_rows_b(r["b"], {})
    return r["b"] if br is None else br


def lp_block(s, robot: str, blocks: dict, plan: Plan, work: Path) -> dict:
    """The width LP (11) with the controller's row scales, on every tick's rows: ours (C) against HiGHS."""
    normalized = s.robot.spec.width_mode == "normalized"
    lps, tick_ns, c_widths = [], [], []
    for name, d in blocks.items():
        for k in range(0, len(d["rows"]), plan.peer_stride):
            r = d["rows"][k]
            A, b = width_lp_rows(s, d, r)
            lps.append((A, b, np.ones(A.shape[0])))
            tick_ns.append(float(d["lp_ns"][k]))
            c_widths.append(r["width"])
    path = work / "lps.bin"
    cbench.write_lps(path, lps)
    log(f"width LP: {len(lps)} LPs, ours (C) and HiGHS")
    ours = cbench.run_driver(cbench.driver(robot, False), "width", path, work / "width.bin", max(1, plan.reps // 4))
    hp = peers.HighsPy()
    hs_t, hs_w, hp_t, hp_w = [], [], [], []
    with quiet_stdout():
        for A, b, sc in lps:
            w, t, _ = peers.highs_scipy(A, b, None)
            hs_t.append(t)
            hs_w.append(w)
            w, t, _ = hp.solve(A, b, None)
            hp_t.append(t)
            hp_w.append(w)
    w_c = ours.items["width"]

    def diff(a, b):
        a, b = np.asarray(a), np.asarray(b)
        fin = np.isfinite(a) & np.isfinite(b)
        same_inf = bool(np.all(np.isfinite(a) == np.isfinite(b)))
        return dict(max_rel=float(np.max(np.abs(a[fin] - b[fin]) / np.maximum(1, np.abs(b[fin])))) if fin.any()
                    else 0.0, infinities_agree=same_inf)

    return dict(
        instances=len(lps), scales="the rows pre-scaled as the tick's normalised width (ReferenceController.width_rows: torque rows in "
        "fractions of u_max, contact rows in normalised torque, the CLF row in V-rate units)" if normalized else "none (the paper's width)",
        ours=dict(name="ours (feasctrl_width, dense simplex, exact re-solve)", timer="clock_gettime in C",
                  ns=cbench.stats_ns(np.median(ours.ns, axis=0)), in_tick_phase2=cbench.stats_ns(tick_ns),
                  status_nonzero=int(np.sum(ours.items["ret"] != 0)),
                  pivots_median=float(np.median(ours.items["iterations"])),
                  same_as_tick=diff(w_c, np.array(c_widths))),
        highs_scipy=dict(name="HiGHS via scipy.optimize.linprog (tol 1e-10)",
                         timer="time.perf_counter around linprog (scipy reports no solve time)",
                         ns=cbench.stats_ns(np.array(hs_t) * 1e9), vs_ours=diff(hs_w, w_c)),
        highspy=dict(name="HiGHS via highspy (tol 1e-10)", timer="Highs.getRunTime() after run()",
                     ns=cbench.stats_ns(np.array(hp_t) * 1e9), vs_ours=diff(hp_w, w_c)))


# ---- the reset --------------------------------------------------------------------------------

def sample_instances(s, u_fig, count: int, seed: int = 8):
    """(t, x, omega_target) along closed-loop steps, as tests/test_qcqp.py sample_instances draws them:
    the plain C controller under the scenario's bounds, and under the robot's own from x0 + 0.01."""
    from sim_harness.closed_loop import run_step
    from sim_harness.library import CController
    from sim_harness.reference import omega_target

    states = []
    for u_max, dx in ((u_fig, 0.0), (None, 0.01)):
        c = CController(s.lib, enable_reset=0, u_max=u_max)
        tr = run_step(c, s.robot, s.scenario, s.x0 + dx)
        states += list(zip(tr.t, tr.x))
    rng = np.random.default_rng(seed)
    idx = rng.choice(len(states), size=min(count, len(states)), replace=False)
    target = omega_target(s.robot.spec, s.robot.spec.omega_star)
    # U(0.5, 1.25): the normalised width is at most 1, and 1.25 omega_target (0.94) stays below it
    return [(float(states[i][0]), states[i][1], target * rng.uniform(0.5, 1.25)) for i in idx]


def reset_block(s, robot: str, u_fig, plan: Plan, work: Path) -> dict:
    from sim_harness.reference import ReferenceController

    spec = s.robot.spec
    inst = sample_instances(s, u_fig, plan.instances)
    if spec.omega_star > 0:     # the C takes omega*; its target is omega* reset_target / spec's omega*
        ratio = spec.reset_target / spec.omega_star
    else:                       # omega* = 0: the target is the spec's reset_target, not scaled
        ratio = None
        inst = [(t, x, spec.reset_target) for t, x, _ in inst]

    def omega_of(tg):
        return tg / ratio if ratio else 0.0

    path = work / "instances.bin"
    cbench.write_instances(path, u_fig, [(t, omega_of(tg), x) for t, x, tg in inst])
    log(f"reset: {len(inst)} QCQP instances x {plan.reset_reps} repetitions (C), Ipopt, sqpmethod")
    c = cbench.run_driver(cbench.driver(robot, False), "reset", path, work / "reset.bin", plan.reset_reps)
    ref = ReferenceController(s.robot, u_max=u_fig)
    with quiet_stdout():
        nlp = peers.QcqpNlp(s.lib.nalpha, s.lib.nrows)
    rows = {k: [] for k in ["c", *nlp.solvers]}
    check = []
    for j, (t, x, tg) in enumerate(inst):
        ref.omega_star, ref.omega_target = omega_of(tg), tg
        q = ref.reset_qcqp(t, x)
        z0 = ref.qcqp.initial_point(q)
        zc = np.r_[c.items["alpha"][j], c.items["w"][j]]
        rows["c"].append(dict(time=float(np.median(c.ns[:, j])) * 1e-9, f=float(q.cost(zc)),
                              violation=float(max(0.0, np.max(q.constraints(zc)))),
                              iterations=int(c.items["iterations"][j]), success=bool(c.items["status"][j] == 0),
                              status=f"feasctrl_reset_info_t.status {int(c.items['status'][j])}"))
        with quiet_stdout((1, 2)):
            for name in nlp.solvers:
                rows[name].append(nlp.solve(name, q, z0))
        if j < 2:   # the parametric NLP is the reference's: the same optimum as ReferenceQcqp.solve_ipopt
            ip = ref.qcqp.solve_ipopt(q)
            check.append(abs(ip["f"] - rows["ipopt"][-1]["f"]) / max(abs(ip["f"]), 1e-10))
    f_ip = np.array([r["f"] for r in rows["ipopt"]])
    ok_ip = np.array([r["success"] for r in rows["ipopt"]])

    def summ(name: str, label: str, timer: str) -> dict:
        rs = rows[name]
        t = np.array([r["time"] for r in rs]) * 1e9
        f = np.array([r["f"] for r in rs])
        ok = np.array([r["success"] for r in rs])
        both = ok & ok_ip
        gap = np.abs(f - f_ip) / np.maximum(np.abs(f_ip), 1e-10)
        gap[(f < 1e-12) & (f_ip < 1e-12)] = 0.0
        it = np.array([r["iterations"] for r in rs])
        fin = np.isfinite(t)
        v = np.array([r["violation"] for r in rs])
        return dict(name=label, timer=timer, converged=int(ok.sum()), instances=len(rs),
                    ns=cbench.stats_ns(t[fin & ok]) if (fin & ok).any() else None,
                    ns_all=cbench.stats_ns(t[fin]) if fin.any() else None,
                    iterations=dict(median=float(np.median(it[ok])), max=int(it[ok].max())) if ok.any() else None,
                    objective_rel_gap_to_ipopt_max=float(gap[both].max()) if both.any() else None,
                    objective_rel_gap_to_ipopt_median=float(np.median(gap[both])) if both.any() else None,
                    violation_max=float(v[ok].max()) if ok.any() else None,
                    objective_median=float(np.nanmedian(f)) if np.isfinite(f).any() else None,
                    failures=sorted({r.get("status", "") for r in rs if not r["success"]}))

    out = dict(instances=len(inst), sampling="tests/test_qcqp.py sample_instances (seed 8): states of two closed-loop "
               "steps, omega target x U(0.5, 1.25)", u_max=[float(v) for v in u_fig],
               parametric_nlp_vs_reference_solve_ipopt_max_rel_gap=float(max(check)) if check else None,
               c=summ("c", "ours (feasctrl_reset_solve: model, rows, SQP over embedded OSQP + refinement)",
                      f"clock_gettime in C, median of {plan.reset_reps} solves each on a fresh context"))
    out["peers"] = [summ(k, nlp.labels[k], "CasADi stats()['t_wall_total'] of the nlpsol call") for k in nlp.solvers]
    ipm = out["peers"][0]["ns"]
    out["speedup_vs_ipopt_median"] = (ipm["median"] / out["c"]["ns"]["median"]) if ipm else None
    return out


def model_block(robot: str, data: dict, plan: Plan, work: Path) -> dict:
    log("the floor: the generated model function alone")
    exe = cbench.driver(robot, False)
    o = cbench.run_driver(exe, "model", data["samples"], work / "model.bin", plan.model_reps)
    fn = f"feasctrl_{robot}_model"
    # its instructions per call (callgrind; the run is the warm-up pass and one timed pass)
    ir = cbench.callgrind_total(exe, "model", data["samples"], work / "callgrind_model", fn)
    return dict(function=fn, timer="clock_gettime in C around each call",
                calls=int(o.ns.size), ns=cbench.stats_ns(o.ns), clock_overhead_ns=o.clock_overhead_ns,
                ir_per_call=ir / (2 * o.n), checksum=o.items["checksum"])


def profile_block(robot: str, data: dict, u_max, work: Path) -> dict:
    log("callgrind profile of the hybrid replay and of the resets")
    tick = cbench.callgrind_profile(cbench.driver(robot, False), "tick", data["samples"], work / "profile_tick",
                                    "feasctrl_step", cbench.tick_args(1, u_max))
    reset = cbench.callgrind_profile(cbench.driver(robot, False), "reset", work / "instances.bin",
                                     work / "profile_reset", "feasctrl_reset_solve", [])
    return dict(tick=tick, reset=reset)


# ---- targets -----------------------------------------------------------------------------------

TARGETS = {  # robot: (tick median us, reset median us); the defaults for any other robot are biped3d's.
    # The tick medians are issue 15's (2 us, 12 us); so is the tick / model ratio in instructions (5x).
    "biped2d": (2.0, 200.0),
    "biped3d": (12.0, 500.0),
}
TICK_OVER_MODEL_IR = 5.0

# The tick runs: (name, enable_reset, reset_budget). "hybrid" is Fig. 1's controller with the immediate reset
# (the whole SQP on the guard tick, reset_budget 0); "anytime" the same controller with the anytime reset at
# one SQP phase per tick (reset_budget 1: the reset spread over the ticks after the guard's, its own closed
# loop recorded); "plain" the CLF-QP without the reset. The targets are judged on each.
SCENARIO_RUNS = (("hybrid", 1, 0), ("anytime", 1, 1), ("plain", 0, None))
SCENARIOS = tuple(n for n, _, _ in SCENARIO_RUNS)
SCENARIO_LABEL = dict(hybrid="hybrid, immediate reset", anytime="hybrid, anytime reset b = 1", plain="plain")
SCENARIO_TITLE = dict(
    hybrid="Fig. 1: hybrid feasibility controller (enable_reset = 1), the immediate reset (reset_budget = 0)",
    anytime="the same with the anytime reset (reset_budget = 1: one SQP phase per tick)",
    plain="plain CLF-QP (enable_reset = 0)")


def targets(robot: str, res: dict) -> list[dict]:
    tick_us, reset_us = TARGETS.get(robot, TARGETS["biped3d"])
    out = []

    def add(name, value, goal, met, note=""):
        out.append(dict(target=name, value=value, goal=goal, met=bool(met), note=note))

    for sc in (k for k in SCENARIOS if k in res["tick"]):
        b = res["tick"][sc]
        sc = SCENARIO_LABEL[sc]
        med = b["plain"]["median"] / 1e3
        add(f"tick median ({sc})", f"{med:.2f} us", f"< {tick_us:g} us", med < tick_us)
        p99 = b["plain"]["p99"] / b["plain"]["median"]
        add(f"tick p99 / median ({sc})", f"{p99:.2f}", "<= 3", p99 <= 3.0,
            "p99 over every (tick, repetition) sample of the plain build")
        ic = b["icount"]
        p99i = ic["ir_p99"] / ic["ir_median"]
        add(f"tick p99 / median, instructions ({sc})", f"{p99i:.2f}", "<= 3", p99i <= 3.0,
            "callgrind, one count per tick: independent of the machine's load")
        if b.get("reference") is not None:
            r = b["reference"]["ratio_of_medians"]
            add(f"reference / C tick, medians ({sc})", f"{r:.0f}x", ">= 300x", r >= 300)
        fl = b["plain"]["median"] / res["model"]["ns"]["median"]
        fi = b["icount"]["ir_median"] / res["model"]["ir_per_call"]
        add(f"tick / model evaluation, medians ({sc})", f"{fi:.1f}x in instructions (time: {fl:.1f}x)",
            f"<= {TICK_OVER_MODEL_IR:g}x in instructions", fi <= TICK_OVER_MODEL_IR,
            "instructions: callgrind, independent of the load (the target); time: medians of the two runs' own samples")
    q = res["qp"]
    peers_run = q.get("applicable", True)
    ours_t = q["ours"]["ns"]["median"] if peers_run else None
    ours_e = q["ours"]["err_max"] if peers_run else None
    for p in q["peers"] if peers_run else []:
        if p["ns"] is None:
            continue
        faster = ours_t < p["ns"]["median"]
        acc = ours_e <= max(p["err_max"], 1e-14)
        add(f"our QP vs {p['name']}", f"{ours_t / 1e3:.2f} us (err {ours_e:.1e}) vs {p['ns']['median'] / 1e3:.2f} us "
            f"(err {p['err_max']:.1e})", "faster at equal or better accuracy", faster and acc,
            "medians of the solve times; err: max over the QPs")
    rc = res["reset"]["c"]
    med = rc["ns"]["median"] / 1e3
    add("reset median (QCQP instances)", f"{med:.0f} us", f"< {reset_us:g} us", med < reset_us)
    sp = res["reset"]["speedup_vs_ipopt_median"]
    if sp is not None:
        add("reset vs Ipopt, medians", f"{sp:.0f}x", ">= 50x", sp >= 50)
    return out


# ---- main ---------------------------------------------------------------------------------------

class BenchStepFailed(RuntimeError):
    """A step of the run failed: its name and the cause, for the one line make bench ends with."""


def step(name: str, fn):
    """Run one step of the benchmark; a failure names the step and its cause (the traceback above it)."""
    try:
        return fn()
    except Exception as e:  # noqa: BLE001 (every failure is reported with its step, then re-raised)
        import traceback
        traceback.print_exc(file=sys.stderr)
        first = str(e).strip().splitlines()[0] if str(e).strip() else ""
        raise BenchStepFailed(f"step '{name}' failed: {type(e).__name__}: {first}") from e


def run(robot: str, plan: Plan, out_dir: Path) -> dict:
    from sim_harness.experiments import setup

    t_start = time.perf_counter()
    work = ROOT / "build" / robot / "bench" / ("work-fast" if plan.fast else "work")
    work.mkdir(parents=True, exist_ok=True)
    s = setup(robot)
    u_fig = s.scenario.u_max if s.scenario.u_max is not None else s.robot.u_max
    res = dict(robot=robot, mode="fast" if plan.fast else "full", n_joints=int(s.robot.n), nq=s.lib.nq, nu=s.lib.nu,
               ny=s.lib.ny, nrows=s.lib.nrows, nalpha=s.lib.nalpha, width_mode=s.robot.spec.width_mode,
               machine=machine(robot), plan=plan.__dict__.copy(), tick={})
    blocks = {}
    pb = bar(total=5 + len(SCENARIO_RUNS), desc=f"bench {robot}", unit="block")
    for name, er, budget in SCENARIO_RUNS:
        pb.set_postfix_str(f"tick ({name})")
        b, d = step(f"tick ({name}): record and replay",
                    lambda: tick_block(s, robot, name, er, u_fig, plan, work, budget))
        b["scenario"] = SCENARIO_TITLE[name] + ", the scenario's torque bounds"
        b["icount"] = step(f"tick ({name}): instructions under callgrind",
                           lambda: icount_block(robot, name, d, er, u_fig, plan, work, b["reset_budget_arg"]))
        if name == "anytime":
            # the per-tick reference replay sets alpha and the last torque tick by tick; an SQP in flight
            # across ticks is not a per-tick state it can be handed (tests/test_anytime_reset.py checks it)
            b["reference"] = None
        else:
            log(f"{name}: the Python reference")
            b["reference"] = step(f"tick ({name}): the Python reference",
                                  lambda: reference_block(s, d, er, u_fig, plan))
        res["tick"][name] = b
        if name != "anytime":   # the QP and LP peers: the immediate reset's and the plain run's ticks, as before
            blocks[name] = d
        pb.update()
    for key, label, fn in (("model", "the model floor", lambda: model_block(robot, blocks["hybrid"], plan, work)),
                           ("qp", "the QP (19) peers", lambda: qp_block(s, blocks, plan)),
                           ("lp", "the width LP against HiGHS", lambda: lp_block(s, robot, blocks, plan, work)),
                           ("reset", "the reset (QCQP) peers", lambda: reset_block(s, robot, u_fig, plan, work)),
                           ("profile", "the callgrind profile", lambda: profile_block(robot, blocks["hybrid"], u_fig, work))):
        pb.set_postfix_str(key)
        res[key] = step(label, fn)
        pb.update()
    pb.close()
    res["targets"] = targets(robot, res)
    res["wall_seconds"] = time.perf_counter() - t_start
    res["machine"]["loadavg_end"] = loadavg()
    out_dir.mkdir(parents=True, exist_ok=True)
    for sc in res["tick"].values():
        sc["icount"].pop("ir_per_tick", None) if plan.fast else None
    (out_dir / f"{robot}.json").write_text(json.dumps(res, indent=1) + "\n")
    report.write_markdown(out_dir, robot)
    met = sum(t["met"] for t in res["targets"])
    h, p_ = res["tick"]["hybrid"]["plain"], res["tick"]["plain"]["plain"]
    a_ = res["tick"]["anytime"]["plain"]
    print(f"{robot} ({res['mode']}, {res['wall_seconds']:.0f} s): tick median {h['median'] / 1e3:.2f} us (hybrid, "
          f"immediate reset), {a_['median'] / 1e3:.2f} us (hybrid, anytime reset b = 1), "
          f"{p_['median'] / 1e3:.2f} us (plain); reset median {res['reset']['c']['ns']['median'] / 1e3:.0f} us; "
          f"targets met {met} of {len(res['targets'])}\n"
          f"wrote {out_dir / (robot + '.json')} and {out_dir / (robot + '.md')}", flush=True)
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="bench/run.py", description=__doc__.splitlines()[0])
    ap.add_argument("robot")
    ap.add_argument("--fast", action="store_true", help="a few ticks and instances (the smoke test)")
    ap.add_argument("--out", type=Path, default=HERE / "results")
    a = ap.parse_args(argv)
    try:
        run(a.robot, FAST if a.fast else FULL, a.out)
    except BenchStepFailed as e:
        print(f"bench {a.robot}: FAILED: {e} (no results written)", file=sys.stderr, flush=True)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
