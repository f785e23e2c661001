"""The main job (``make demo``): the Fig. 1 scenario, with and without the hybrid feasibility controller.

    python -m sim_harness.demo [ROBOT] [--out results/ROBOT]

One continuous step from the perturbed nominal post-impact state under the
scenario's torque bounds, run twice with the C library in closed loop:

* with the reset (``enable_reset = 1``): the main run, checked tick by tick
  against the reference controller (with its own Ipopt reset) and end to end
  against the reference's own closed loop;
* without it (``enable_reset = 0``): the QP (19) loses feasibility at t_fail.

Writes ``summary.json``, ``trace.npz`` (the hybrid run: one row per tick,
t, x, u, width, status, reset, V), ``trace_without_reset.npz`` and the plots
``width.png``, ``outputs.png`` (original dashed, modified solid), ``torques.png``,
``torques_without_reset.png`` and ``snapshots.png``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from robot.contact import zmp_margin
from feasctrl_tools.progress import bar

from .closed_loop import run_step
from .experiments import compare_in_loop, run_c, run_reference, setup
from .library import CController
from .pin_numerics import PinNumerics
from .plots import output_unit, plot_outputs, plot_snapshots, plot_torques, plot_width, plot_zmp
from .reference import WARN_CLF_SOFTENED, WARN_QP_INFEASIBLE, omega_target
from .repro import first_resets, line as repro_line
from .walking import contact_history as sole_history

ROOT = Path(__file__).resolve().parent.parent


def first_time(t: np.ndarray, mask: np.ndarray) -> float | None:
    idx = np.flatnonzero(mask)
    return float(t[idx[0]]) if len(idx) else None


def contact_history(s, tr) -> np.ndarray | None:
    """Per tick, the ZMP (p_x, p_y) and normal force of the torques the plant applied (None without contact)."""
    if s.robot.spec.contact is None:
        return None
    return sole_history(PinNumerics(s.robot), tr)


def contact_summary(s, z: np.ndarray | None) -> dict:
    if z is None:
        return {}
    c = s.robot.spec.contact
    margin = zmp_margin(c, z)
    return {"zmp_x_range": [float(z[:, 0].min()), float(z[:, 0].max())],
            "zmp_y_range": [float(z[:, 1].min()), float(z[:, 1].max())],
            "min_zmp_margin_to_sole_edge": float(np.min(margin)),
            "ticks_zmp_outside_sole": int(np.sum((margin < 0) | (z[:, 2] <= 0))),
            "min_normal_force": float(z[:, 2].min())}


def run_summary(tr, u_max) -> dict:
    statuses, counts = np.unique(tr.status, return_counts=True)
    return {
        "step_completed": bool(tr.step_completed),
        "end_reason": tr.end_reason,
        "t_end": tr.t_end,
        "touchdown_position": None if tr.touchdown_position is None else [float(v) for v in tr.touchdown_position],
        "max_u_ratio": float(np.max(np.abs(tr.u) / u_max)),
        "torque_violations": int(tr.torque_violations),
        "min_width": float(np.min(tr.width)),
        "infeasible_ticks": int(np.sum(tr.status == WARN_QP_INFEASIBLE)),
        "ticks": int(len(tr.t)),
        "status_counts": {str(int(k)): int(v) for k, v in zip(statuses, counts)},
    }


def loop_summary(tr, u_max, tracking_error: np.ndarray, window_s: float = 0.05) -> dict:
    """What the loop did, beyond the solvers' statuses (the brief: V, tracking, torque rate, failure): V's largest
    and last value and its mean rate over the window after each reset, the tracking error |y - y^d(t, alpha in use)|
    (its peak and rms), and the torque rate |u_k - u_k-1| / u_max (its largest per tick and the ticks at the
    slew-rate rows' 0.1, to rounding)."""
    rate = np.max(np.abs(np.diff(tr.u, axis=0)) / np.asarray(u_max, float), axis=1) if len(tr.u) > 1 else np.zeros(0)
    after = []
    for i in np.flatnonzero(tr.reset):
        j = int(np.searchsorted(tr.t, tr.t[i] + window_s))
        if j < len(tr.t):
            after.append(round(float((tr.V[j] - tr.V[i]) / (tr.t[j] - tr.t[i])), 4))
    return {"V_max": float(np.max(tr.V)), "V_end": float(tr.V[-1]),
            "V_rate_after_each_reset": after, "V_rate_window_s": window_s,
            "max_tracking_error": float(np.max(tracking_error)),
            "rms_tracking_error": float(np.sqrt(np.mean(tracking_error ** 2))),
            "max_torque_rate": float(rate.max()) if len(rate) else 0.0,
            "ticks_at_the_slew_limit": int(np.sum(rate >= 0.099)),
            "ticks_clf_softened": int(np.sum(tr.status == WARN_CLF_SOFTENED))}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim_harness.demo", description=__doc__.splitlines()[0])
    ap.add_argument("robot", nargs="?", default="biped2d")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    out = args.out or ROOT / "results" / args.robot
    out.mkdir(parents=True, exist_ok=True)

    s = setup(args.robot)
    spec = s.robot.spec
    u_max = s.scenario.u_max if s.scenario.u_max is not None else s.robot.u_max
    n = s.robot.n
    names = [o.name for o in spec.outputs]

    # The hybrid run, checked at every tick against the reference.
    jobs = bar(total=6, desc=f"demo {args.robot}", unit="job")
    jobs.set_postfix_str("with reset, the reference checked every tick")
    cmp = compare_in_loop(s, enable_reset=1, u_max=u_max, sync_alpha=True, progress="C with reset + reference")
    tr = cmp.trace
    jobs.update()
    jobs.set_postfix_str("the reference's own closed loop")
    ref_tr, ref = run_reference(s, enable_reset=True, u_max=u_max, progress="reference with reset")
    jobs.update()
    # The same step without the reset.
    jobs.set_postfix_str("without reset")
    tr0, _ = run_c(s, enable_reset=0, u_max=u_max, progress="C without reset")
    jobs.update()

    # The hybrid run once more, recording the alpha in use at every tick: it must be the same run.
    jobs.set_postfix_str("with reset again, alpha recorded")
    alphas = []
    ctrl = CController(s.lib, enable_reset=1, u_max=u_max)
    tr_c = run_step(ctrl, s.robot, s.scenario, s.x0, on_tick=lambda t, x, u, info: alphas.append(ctrl.alpha),
                    progress="C with reset, again")
    jobs.update()
    jobs.set_postfix_str("the guard from perturbed starts")
    repro = first_resets(s, "welded", u_max)
    jobs.update()
    jobs.set_postfix_str("plots")
    assert np.array_equal(tr_c.u, tr.u), "the C hybrid run is not reproducible"
    alpha0 = s.lib.nominal_alpha()
    guard_time = first_time(tr.t, tr.reset == 1)
    reset_times = [float(v) for v in tr.t[tr.reset == 1]]
    t_fail = first_time(tr0.t, tr0.width < 0)

    pn = PinNumerics(s.robot)
    y = np.array([pn.outputs(x[:n], x[n:]).y for x in tr.x])
    yd_used = np.array([ref.desired(tk, a)[0] for tk, a in zip(tr.t, alphas)])
    yd_orig = np.array([ref.desired(tk, alpha0)[0] for tk in tr.t])
    window = tr.t >= (guard_time if guard_time is not None else tr.t[-1] + 1)
    deviation = np.max(np.abs(yd_used - yd_orig), axis=0)
    y0 = np.array([pn.outputs(x[:n], x[n:]).y for x in tr0.x])   # without the reset alpha stays alpha0
    err = np.linalg.norm(y - yd_used, axis=1)
    err0 = np.linalg.norm(y0 - np.array([ref.desired(tk, alpha0)[0] for tk in tr0.t]), axis=1)

    z, z0 = contact_history(s, tr), contact_history(s, tr0)
    um = f"u_max {max(u_max):g} N m" if np.ptp(u_max) == 0 else "the scenario's u_max"
    head = f"{spec.name}, one step, {um}"
    if z is not None:
        plot_zmp(out / "zmp.png", [("with reset", tr.t, z), ("without reset", tr0.t, z0)], s.robot.spec.contact,
                 title=f"{head}\nzero-moment point in the stance sole's frame")
        cond = np.array([np.linalg.cond(np.linalg.solve(pn.mass_matrix(x[:n]).T, pn.outputs(x[:n], x[n:]).J.T).T)
                         for x in tr.x[::10]])
        cond_J = np.array([np.linalg.cond(pn.outputs(x[:n], x[n:]).J) for x in tr.x[::10]])
    plot_width(out / "width.png", [("with reset (C)", tr.t, tr.width), ("without reset (C)", tr0.t, tr0.width)],
               spec.omega_star, reset_times, width_mode=spec.width_mode,
               title=f"{head}\nwidth of the feasible set ({spec.width_mode} (11)), with and without the reset")
    units = [output_unit(o.kind, o.axis) for o in spec.outputs]
    plot_outputs(out / "outputs.png", tr.t, y, yd_used, names, yd_original=yd_orig, units=units,
                 reset_times=reset_times, title=f"{head}, with the reset\noutputs $y^a$ against $y^d$")
    plot_torques(out / "torques.png", tr.t, tr.u, u_max, list(spec.joints), reset_times=reset_times,
                 title=f"{head}\ntorques WITH the reset (hybrid controller, {len(reset_times)} reset(s))")
    plot_torques(out / "torques_without_reset.png", tr0.t, tr0.u, u_max, list(spec.joints),
                 title=f"{head}\ntorques WITHOUT the reset (plain CLF-QP; CLF relaxed where the width < 0)")
    mid = len(tr.x) // 2
    plot_snapshots(out / "snapshots.png", s.robot, [tr.x[0], tr.x[mid], tr.x_end],
                   labels=["t = 0 s (after impact)", f"t = {tr.t[mid]:.3f} s",
                           f"t = {tr.t_end:.3f} s ({'touchdown' if tr.step_completed else tr.end_reason})"],
                   title=f"{head}, with the reset\nthe robot at three instants")
    np.savez(out / "trace.npz", **tr.arrays())
    np.savez(out / "trace_without_reset.npz", **tr0.arrays())

    ref_resets = [float(v) for v in ref_tr.t[ref_tr.reset == 1]]
    summary = {
        "robot": spec.name,
        "scenario": "one continuous step (impact to impact) from the perturbed nominal post-impact state, "
                    "torque bounds of scenario.toml",
        "u_max": [float(v) for v in u_max],
        "width_definition": spec.width_mode,
        "omega_star": spec.omega_star,
        "omega_target": omega_target(spec, spec.omega_star),
        **run_summary(tr, u_max),
        "loop": loop_summary(tr, u_max, err),
        "guard_time": guard_time,
        "resets": len(reset_times),
        "reset_times": reset_times,
        "min_width_after_first_reset": float(np.min(tr.width[window])) if window.any() else None,
        "t_fail_without_reset": t_fail,
        "guard_reproducibility": repro,
        "max_deviation_from_original": dict(zip(names, (float(v) for v in deviation))),
        "max_deviation_note": "max over the ticks of |y^d in use - original y^d| (m, or rad for angles)",
        **contact_summary(s, z),
        "without_reset": {**run_summary(tr0, u_max), "loop": loop_summary(tr0, u_max, err0), **contact_summary(s, z0)},
        "c_vs_reference_max_du": float(np.max(cmp.du)),
        "c_vs_reference_max_dwidth": float(np.max(cmp.dwidth)),
        "c_vs_reference_same_status": bool(np.array_equal(tr.status, cmp.ref_status)),
        "reference_run": {"step_completed": bool(ref_tr.step_completed), "t_end": ref_tr.t_end,
                          "reset_times": ref_resets},
        "c_vs_reference_end_max_dq": (float(np.max(np.abs(tr.x_end[:n] - ref_tr.x_end[:n])))
                                      if ref_tr.step_completed and tr.step_completed else None),
        "c_vs_reference_alpha_max_diff": float(np.max(np.abs(ctrl.alpha - ref.alpha))),
    }
    if z is not None:
        summary["A_io_condition_number_along_step"] = {"min": float(cond.min()), "median": float(np.median(cond)),
                                                      "max": float(cond.max()), "every_ticks": 10}
        summary["J_y_condition_number_along_step"] = {"min": float(cond_J.min()), "median": float(np.median(cond_J)),
                                                     "max": float(cond_J.max()), "every_ticks": 10}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    jobs.update()
    jobs.close()
    written = ["summary.json", "trace.npz", "trace_without_reset.npz", "width.png", "outputs.png", "torques.png",
               "torques_without_reset.png", "snapshots.png"] + (["zmp.png"] if z is not None else [])
    print(closing_lines(summary, out, written))
    return 0 if tr.step_completed else 1


def closing_lines(s: dict, out: Path, written: list[str]) -> str:
    """A few lines a reader takes in at once; summary.json has every figure."""
    def run(r: dict) -> str:
        end = (f"touchdown at t = {r['t_end']:.3f} s" if r["step_completed"] else f"stopped ({r['end_reason']}) "
               f"at t = {r['t_end']:.3f} s")
        lp = r["loop"]
        return (f"{end}, min width {r['min_width']:.1f}, {r['infeasible_ticks']} infeasible ticks, "
                f"max |u|/u_max {r['max_u_ratio']:.2f}; V max {lp['V_max']:.3g}, tracking peak "
                f"{lp['max_tracking_error']:.3g}, torque rate max {lp['max_torque_rate']:.3f} u_max a tick")
    lines = [f"{s['robot']}: one step under u_max = {max(s['u_max']):g} N m, omega* = {s['omega_star']:g}",
             f"  with reset:    {s['resets']} reset(s)"
             + (f", first at t = {s['guard_time']:.3f} s" if s["guard_time"] is not None else "") + f"; {run(s)}",
             "  without reset: " + (f"width < 0 from t = {s['t_fail_without_reset']:.3f} s; "
                                    if s["t_fail_without_reset"] is not None else "") + run(s["without_reset"]),
             f"  C vs reference (every tick): max |du| {s['c_vs_reference_max_du']:.1e} N m, "
             f"same statuses: {'yes' if s['c_vs_reference_same_status'] else 'no'}"]
    if s.get("guard_reproducibility"):
        lines.append(repro_line(s["guard_reproducibility"]))
    lines.append(f"wrote {out}/: {', '.join(written)}")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
