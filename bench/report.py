"""bench/results/<robot>.md from bench/results/<robot>.json (and every other robot's there, side by side)."""

from __future__ import annotations

import json
from pathlib import Path


def us(ns, digits: int = 2) -> str:
    if ns is None:
        return "-"
    v = ns / 1e3
    if v >= 1000:
        return f"{v:,.0f}"
    return f"{v:.{digits}f}" if v < 100 else f"{v:.0f}"


def sci(v) -> str:
    return "-" if v is None else f"{v:.1e}"


def fmt_load(v) -> str:
    return "-" if not v else ", ".join(f"{x:.2f}" for x in v)


def table(head: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "| " + " | ".join("---" for _ in head) + " |"]
    out += ["| " + " | ".join(str(c) for c in r) + " |" for r in rows]
    return out


def summary_rows(r: dict) -> list[tuple[str, str]]:
    """The headline figures of one robot, for the side-by-side table."""
    h, p = r["tick"]["hybrid"], r["tick"]["plain"]
    a = r["tick"].get("anytime")   # absent in results from before the anytime run was measured
    qp = r["qp"]
    peers_run = qp.get("applicable", True)
    best = min((x for x in qp["peers"] if x["ns"]), key=lambda x: x["ns"]["median"]) if peers_run else None
    rs = r["reset"]
    ipo = rs["peers"][0]
    return [
        ("joints n (outputs, QP rows)", f"{r['n_joints']} ({r['ny']}, {r['nrows']})"),
        ("tick median / p99 / max, us (Fig. 1 hybrid, immediate reset)",
         f"{us(h['plain']['median'])} / {us(h['plain']['p99'])} / {us(h['plain']['max'])}"),
        ("tick median / p99 / max, us (hybrid, anytime reset b = 1)",
         f"{us(a['plain']['median'])} / {us(a['plain']['p99'])} / {us(a['plain']['max'])}" if a else "-"),
        ("tick median / p99 / max, us (plain CLF-QP)",
         f"{us(p['plain']['median'])} / {us(p['plain']['p99'])} / {us(p['plain']['max'])}"),
        ("tick with the reset, us (immediate)", ", ".join(us(t["plain_median_ns"]) for t in h["reset_ticks"]) or "-"),
        ("instructions per tick, median / p99 / worst (hybrid, immediate reset)",
         f"{h['icount']['ir_median']:,.0f} / {h['icount'].get('ir_p99', float('nan')):,.0f} / {h['icount']['ir_max']:,}"),
        ("instructions per tick, median / p99 / worst (hybrid, anytime reset b = 1)",
         f"{a['icount']['ir_median']:,.0f} / {a['icount'].get('ir_p99', float('nan')):,.0f} / {a['icount']['ir_max']:,}"
         if a else "-"),
        ("instructions per tick, median / p99 / worst (plain)",
         f"{p['icount']['ir_median']:,.0f} / {p['icount'].get('ir_p99', float('nan')):,.0f} / {p['icount']['ir_max']:,}"),
        ("model evaluation, us (median)", us(r["model"]["ns"]["median"], 3)),
        ("tick / model, medians (hybrid, immediate): time (instructions)",
         f"{h['plain']['median'] / r['model']['ns']['median']:.0f}x "
         f"({h['icount']['ir_median'] / r['model']['ir_per_call']:.0f}x)"),
        ("Python reference tick, ms (median)", f"{h['reference']['ns']['median'] / 1e6:.2f}"),
        ("reference / C, medians (hybrid, immediate)", f"{h['reference']['ratio_of_medians']:.0f}x"),
        ("our QP, us (median; max err)",
         f"{us(qp['ours']['ns']['median'])}; {sci(qp['ours']['err_max'])}" if peers_run else "- (not (19): see its section)"),
        ("fastest peer QP, us (median; max err)",
         f"{best['name']}: {us(best['ns']['median'])}; {sci(best['err_max'])}" if peers_run else "-"),
        ("our width LP / HiGHS (highspy), us", f"{us(r['lp']['ours']['ns']['median'])} / "
                                                 f"{us(r['lp']['highspy']['ns']['median'])}"),
        ("reset (QCQP) median / max, us", f"{us(rs['c']['ns']['median'])} / {us(rs['c']['ns']['max'])}"),
        ("Ipopt median / max, us", f"{us(ipo['ns']['median'])} / {us(ipo['ns']['max'])}"),
        ("targets met", f"{sum(t['met'] for t in r['targets'])} of {len(r['targets'])}"),
    ]


def work_ticks(b: dict) -> str:
    """The ticks that ran the reset's SQP phases (reset_work_ticks): how many, their span, the worst in time."""
    wt = b.get("reset_work_ticks")
    if not wt:
        return "-" if wt is not None or not b.get("resets") else "(not recorded)"
    worst = max(wt, key=lambda t: t["plain_median_ns"])
    return (f"{len(wt)} (ticks {wt[0]['tick']}-{wt[-1]['tick']}, {sum(t['phases'] for t in wt)} phases); worst tick "
            f"{worst['tick']}: {us(worst['plain_median_ns'])} ({worst['phases']} phase(s), reset phase "
            f"{us(worst['reset_phase_median_ns'])}{', the guard' if worst['guard'] and worst is wt[0] else ''})")


def robot_section(r: dict) -> list[str]:
    m = r["machine"]
    L = [f"# Benchmarks: {r['robot']}" + (" (fast mode: a smoke run, not figures)" if r["mode"] == "fast" else ""), ""]
    L += [f"Machine: {m['cpu']} ({m['cores']} cores{', %.0f MHz' % m['cpu_mhz'] if m['cpu_mhz'] else ''}), "
          f"Linux {m['kernel']}; {m['compiler']}; flags `{m['cflags']}`; Python {m['python']}; {m['date']}.",
          "Packages: " + ", ".join(f"{k} {v}" for k, v in m["packages"].items() if v) + ".",
          f"One run of `make bench ROBOT={r['robot']}` ({r['wall_seconds']:.0f} s); load average (1, 5, 15 min) "
          f"{fmt_load(m.get('loadavg_start'))} at the start, {fmt_load(m.get('loadavg_end'))} at the end; "
          f"{'pinned to CPU ' + m['pinned_cpu'] if m.get('pinned_cpu') else 'not pinned'}. {m['note']}.", ""]

    L += ["## The tick", "",
          "The C controller replays the states of a closed-loop step in order through one context "
          f"(fresh per repetition, so the warm starts are the loop's), {r['plan']['reps']} repetitions after one "
          "warm-up; clock_gettime(CLOCK_MONOTONIC) around each feasctrl_step, in C. Statistics over every "
          "(tick, repetition) sample; \"per-tick median\" first takes each tick's median over the repetitions.", ""]
    rows = []
    sc = r["tick"]
    names = list(sc)

    def row(label, f):
        rows.append([label] + [f(sc[n]) for n in names])

    row("ticks (of the loop's)", lambda b: f"{b['ticks']} ({b['ticks_in_loop']})")
    row("replay = loop, torques bit for bit", lambda b: "yes" if b["replay_matches_loop"] else "NO")
    row("relaxed-QP ticks; resets at tick", lambda b: f"{b['relaxed_ticks']}; {b['resets'] or '-'}")
    row("plain build: median / p99 / max (us)",
        lambda b: f"{us(b['plain']['median'])} / {us(b['plain']['p99'])} / {us(b['plain']['max'])}")
    row("plain build, per-tick median: median / p99 / max (us)",
        lambda b: " / ".join(us(b["plain_per_tick_median"][k]) for k in ("median", "p99", "max")))
    row("profiling build: median / p99 / max (us)",
        lambda b: f"{us(b['prof']['median'])} / {us(b['prof']['p99'])} / {us(b['prof']['max'])}")
    for ph in next(iter(sc.values()))["phases"]:
        row(f"phase {ph}: median / p99 (us), share",
            lambda b, ph=ph: f"{us(b['phases'][ph]['median'])} / {us(b['phases'][ph]['p99'])}, "
                             f"{100 * (b['phases'][ph]['share_of_sum_of_medians'] or 0):.0f} %")
    row("ticks running the reset's SQP phases: count; worst, plain (us)", work_ticks)
    row("the reset tick: plain / profiling (us)",
        lambda b: ", ".join(f"tick {t['tick']}: {us(t['plain_median_ns'])} / {us(t['prof_median_ns'])} "
                            f"(reset phase {us(t['phases_median_ns']['reset SQP'])}, {t['sqp_iter']} SQP it.)"
                            for t in b["reset_ticks"]) or "-")
    row("OSQP iterations per tick: median / max", lambda b: f"{b['qp_iter']['median']:.0f} / {b['qp_iter']['max']}")
    row("x86 instructions per tick (callgrind): median / worst",
        lambda b: f"{b['icount']['ir_median']:,.0f} / {b['icount']['ir_max']:,} (tick {b['icount']['worst_tick']}"
                  f"{', the reset' if b['icount']['worst_tick_reset'] else ''})")
    no_ref = "- (not run: an SQP in flight is no per-tick state)"
    row("Python reference: median / max (ms)",
        lambda b: f"{b['reference']['ns']['median'] / 1e6:.2f} / {b['reference']['ns']['max'] / 1e6:.1f}"
        if b.get("reference") else no_ref)
    row("reference / C: ratio of medians (per-tick ratio median)",
        lambda b: f"{b['reference']['ratio_of_medians']:.0f}x ({b['reference']['per_tick_ratio']['median']:.0f}x)"
        if b.get("reference") else "-")
    row("reference vs C torques, max |du| (N m)", lambda b: sci(b["reference"]["max_du_vs_c"]) if b.get("reference") else "-")
    L += table(["", *(sc[n]["scenario"] for n in names)], rows) + [""]

    mo = r["model"]
    L += ["## The floor: the generated model alone", "",
          f"`{mo['function']}` (D, h, y, J, Jdot qdot) at every state of the hybrid run, {mo['calls']} calls timed "
          f"one by one in C: median {us(mo['ns']['median'], 3)} us, p99 {us(mo['ns']['p99'], 3)} us "
          f"(clock pair overhead {mo['clock_overhead_ns']} ns, included); {mo['ir_per_call']:,.0f} x86 instructions "
          f"per call (callgrind). The tick's median is "
          f"{sc['hybrid']['plain']['median'] / mo['ns']['median']:.0f}x (hybrid) and "
          f"{sc['plain']['plain']['median'] / mo['ns']['median']:.0f}x (plain) of it in time, "
          f"{sc['hybrid']['icount']['ir_median'] / mo['ir_per_call']:.0f}x and "
          f"{sc['plain']['icount']['ir_median'] / mo['ir_per_call']:.0f}x in instructions.", ""]

    q = r["qp"]
    if not q.get("applicable", True):
        L += ["## The tick QP (19) against peer solvers", "", f"{q['why'][0].upper()}{q['why'][1:]}.", ""]
    else:
        L += qp_section(q)
    return L + rest_of_section(r)


def qp_section(q: dict) -> list[str]:
    L = []
    L += ["## The tick QP (19) against peer solvers", "",
          f"{q['instances']} QPs: {q['problem']}. Of these, mu = 0 is optimal in {q['mu_zero_optimal']} (every "
          f"b_i >= 0); active rows at the optimum: median {q['active_rows']['median']:.0f}, max "
          f"{q['active_rows']['max']}. Reference: {q['reference']}, KKT residuals <= {q['reference_kkt_max']:.1e}. "
          f"{q['accuracy']}. Ours: KKT residual (our mu and multipliers) <= {q['ours']['kkt_max']:.1e}.", ""]
    qrows = []
    for p in [q["ours"], *q["peers"]]:
        ns = p["ns"]
        qrows.append([p["name"], p["timer"], us(ns["median"]) if ns else "-", us(ns["p99"]) if ns else "-",
                      us(ns["max"]) if ns else "-", sci(p["err_median"]), sci(p["err_max"]), sci(p["viol_max"]),
                      p.get("failed", 0)])
    L += table(["solver", "time as", "median us", "p99 us", "max us", "err median", "err max", "viol max",
                "failed"], qrows) + [""]
    return L


def rest_of_section(r: dict) -> list[str]:
    L = []
    lp = r["lp"]
    L += ["## The width LP (11)", "",
          f"{lp['instances']} LPs (every tick's rows, scales: {lp['scales']}).", ""]
    o = lp["ours"]
    L += table(["solver", "time as", "median us", "p99 us", "max us", "max rel. |w - w_ours|"], [
        [o["name"], o["timer"], us(o["ns"]["median"]), us(o["ns"]["p99"]), us(o["ns"]["max"]),
         f"same as the tick's: {sci(o['same_as_tick']['max_rel'])}"],
        ["(ours inside the tick: phase 2)", "profiling build", us(o["in_tick_phase2"]["median"]),
         us(o["in_tick_phase2"]["p99"]), us(o["in_tick_phase2"]["max"]), ""],
        *[[lp[k]["name"], lp[k]["timer"], us(lp[k]["ns"]["median"]), us(lp[k]["ns"]["p99"]), us(lp[k]["ns"]["max"]),
           sci(lp[k]["vs_ours"]["max_rel"]) + ("" if lp[k]["vs_ours"]["infinities_agree"] else " (inf differ)")]
          for k in ("highs_scipy", "highspy")]]) + [""]

    rs = r["reset"]
    L += ["## The reset: the QCQP (24)", "",
          f"{rs['instances']} instances ({rs['sampling']}), torque bounds {rs['u_max'][0]:g} N m. The peers solve "
          "the reference's paper-form QCQP (sim_harness/reference_qcqp.py) as one parametric CasADi NLP, from "
          "ReferenceQcqp.initial_point; its optimum equals ReferenceQcqp.solve_ipopt's to "
          f"{sci(rs['parametric_nlp_vs_reference_solve_ipopt_max_rel_gap'])} (relative). Objective and violation "
          "are evaluated on the paper form for every solver.", ""]
    rrows = []
    for p in [rs["c"], *rs["peers"]]:
        ns = p["ns"]
        rrows.append([p["name"], p["timer"], f"{p['converged']}/{p['instances']}", us(ns["median"]) if ns else "-",
                      us(ns["max"]) if ns else "-", f"{p['iterations']['median']:.0f} / {p['iterations']['max']}" if p["iterations"] else "-",
                      sci(p["objective_rel_gap_to_ipopt_median"]), sci(p["objective_rel_gap_to_ipopt_max"]),
                      sci(p["violation_max"])])
    L += ["Times, iterations, gaps and violations over the converged solves only.", ""]
    L += table(["solver", "time as", "converged", "median us", "max us", "iterations median / max",
                "objective gap to Ipopt, median", "max", "violation max"], rrows) + [""]
    for p in [rs["c"], *rs["peers"]]:
        if p.get("failures"):
            L += [f"{p['name']}: {p['instances'] - p['converged']} not converged; " +
                  "; ".join(f"`{f}`" for f in p["failures"]), ""]
    if rs["speedup_vs_ipopt_median"]:
        L += [f"Ours against Ipopt, medians: {rs['speedup_vs_ipopt_median']:.0f}x.", ""]

    L += ["## Targets", ""]
    L += table(["target", "measured", "goal", "met"],
               [[t["target"], t["value"], t["goal"], "yes" if t["met"] else "**no**"] for t in r["targets"]]) + [""]

    pr = r.get("profile")
    if pr:
        L += ["## Where the instructions go (callgrind)", ""]
        for key, title in (("tick", "every feasctrl_step of the hybrid replay"),
                           ("reset", "every feasctrl_reset_solve of the reset instances")):
            p = pr[key]
            L += [f"{title}: {p['total_ir']:,} instructions; the functions with the most, exclusive (inclusive):", ""]
            inc = {x["function"]: x for x in p["inclusive"]}
            L += table(["function", "exclusive", "inclusive"],
                       [[x["function"], f"{100 * x['share']:.1f} %",
                         f"{100 * inc[x['function']]['share']:.1f} %" if x["function"] in inc else "-"]
                        for x in p["exclusive"][:10]]) + [""]
            L += ["Inclusive (callees of " + p["collected_in"] + "): " +
                  ", ".join(f"{x['function']} {100 * x['share']:.0f} %" for x in p["inclusive"][:8]), ""]
    return L


def side_by_side(results: list[dict]) -> list[str]:
    cols = [summary_rows(r) for r in results]
    head = ["figure"] + [f"{r['robot']} (n = {r['n_joints']})" for r in results]
    rows = [[cols[0][i][0]] + [c[i][1] for c in cols] for i in range(len(cols[0]))]
    return ["## All robots measured", ""] + table(head, rows) + [""]


def write_markdown(out_dir: Path, robot: str) -> Path:
    out_dir = Path(out_dir)
    me = json.loads((out_dir / f"{robot}.json").read_text())
    others = []
    for f in sorted(out_dir.glob("*.json")):
        r = json.loads(f.read_text())
        if r.get("mode") == me["mode"]:
            others.append(r)
    others.sort(key=lambda r: (r["n_joints"], r["robot"]))
    L = robot_section(me)
    L[2:2] = side_by_side(others)
    path = out_dir / f"{robot}.md"
    path.write_text("\n".join(L) + "\n")
    return path
