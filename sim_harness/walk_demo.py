"""Walking (``make demo ... STEPS=N``): many steps with the C controller, and what the reset buys.

    python -m sim_harness.walk_demo [ROBOT] [--steps N] [--out results/ROBOT/walk] [--no-animation]

Runs, each with the hybrid controller (enable_reset = 1) and the plain CLF-QP
(enable_reset = 0), from the gait's perturbed initial state:

* ``flat``: N steps on flat ground with the walk's torque bounds;
* ``push``: the same with the scenario's push (a force on a frame for a
  short time, [walking.push]);
* ``ground``: the same with the ground stepping by [walking.ground].height
  under the [walking.ground].step-th footfall;
* ``tight``: flat ground under the single-step scenario's tighter torque
  bounds ([controller].u_max, the Fig. 1 / Figs. 2-3 bounds);

then the periodic orbit of the hybrid flat walk (the step-to-step map's
fixed point and eigenvalues; a search that did not converge says so, with
``converged: false`` and ``stable: null`` in summary.json). Writes ``summary.json``, ``steps.json`` (a row
per step of every run), ``walk_width.png`` (and ``walk_width_<experiment>.png``),
``phase_portrait.png`` and ``walk.gif`` (stick figure of the flat hybrid walk).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from feasctrl_tools.progress import bar

from .experiments import Setup, setup
from .library import CController
from .reference import ReferenceController
from robot.scenario import tight_walk_bounds
from .initial_state import nominal_initial_state
from .plots import width_label
from .walk_plots import animate_walk, plot_phase_portrait, plot_walk_width
from .walking import Push, Walk, Walker, periodic_orbit

ROOT = Path(__file__).resolve().parent.parent


class Gait:
    """The walk's gait alpha, initial state and torque bounds for one robot."""

    def __init__(self, s: Setup):
        ws = s.scenario.walking
        if ws is None:
            raise SystemExit(f"{s.robot.spec.folder / 'scenario.toml'}: no [walking] section")
        self.s, self.ws = s, ws
        self.alpha = ws.gait_alpha(s.robot)
        ref = ReferenceController(s.robot, alpha0=self.alpha)
        self.x0 = nominal_initial_state(s.robot, ref.desired, s.scenario.q_guess) + np.r_[s.scenario.dq, s.scenario.dqd]
        self.u_max = ws.u_max if ws.u_max is not None else s.robot.u_max

    def controller(self, enable_reset: int, u_max: np.ndarray | None = None) -> CController:
        return CController(self.s.lib, enable_reset=enable_reset, alpha0=self.alpha,
                           u_max=self.u_max if u_max is None else u_max)

    def pushes(self) -> tuple[Push, ...]:
        ws, T = self.ws, self.s.robot.spec.duration
        if not np.any(ws.push_force):
            return ()
        # The walk's time at the push: its step starts after push_step nominal steps (approximately).
        return (Push(ws.push_frame, ws.push_force, (ws.push_step + ws.push_phase) * T, ws.push_duration),)

    def terrain(self, walk_flat: Walk):
        """Ground height: 0, then ground_height from midway between the footfalls before and at ground_step."""
        ws = self.ws
        k = min(ws.ground_step, len(walk_flat.steps) - 1)
        p_before = walk_flat.steps[k].pose.p[0]
        nxt = walk_flat.steps[k + 1].pose.p[0] if k + 1 < len(walk_flat.steps) else p_before + 0.2
        edge = 0.5 * (p_before + nxt)
        return (lambda p: ws.ground_height if p[0] > edge else 0.0), edge


def step_rows(walk: Walk) -> list[dict]:
    rows = []
    for r in walk.steps:
        imp = r.impact
        rows.append({
            "step": r.index, "t_start": r.t_start, "duration": r.trace.t_end, "end": r.trace.end_reason,
            "step_length": r.step_length, "stance_foot_world": [float(v) for v in r.pose.p],
            "resets": r.resets, "min_width": r.min_width, "max_u_ratio": r.max_u_ratio,
            "torque_violations": r.trace.torque_violations,
            "statuses": {str(int(k)): int(v) for k, v in zip(*np.unique(r.trace.status, return_counts=True))},
            "zmp_margin": r.zmp_margin, "min_normal_force": r.min_normal_force,
            "impulse": None if imp is None else [float(v) for v in imp.impulse],
            "liftoff_velocity": None if imp is None else [float(v) for v in imp.liftoff_velocity],
        })
    return rows


def walk_summary(walk: Walk, steps: int) -> dict:
    done = [r for r in walk.steps if r.impact is not None]
    lengths = [r.step_length for r in done]
    zm = [r.zmp_margin for r in walk.steps if r.zmp_margin is not None]
    lift = [r.impact.liftoff_velocity[2] for r in done]
    return {
        "steps_asked": steps,
        "steps_completed": walk.completed,
        "end_reason": walk.end_reason,
        "distance": walk.distance,
        "duration": walk.duration,
        "average_speed": walk.distance / walk.duration if walk.duration > 0 else 0.0,
        "step_length_mean": float(np.mean(lengths)) if lengths else None,
        "step_length_range": [float(min(lengths)), float(max(lengths))] if lengths else None,
        "resets_per_step": [r.resets for r in walk.steps],
        "min_width_per_step": [round(r.min_width, 3) for r in walk.steps],
        "max_u_ratio": float(max(r.max_u_ratio for r in walk.steps)) if walk.steps else None,
        "torque_violations": int(sum(r.trace.torque_violations for r in walk.steps)),
        "error_ticks": int(sum(np.sum(r.trace.status < 0) for r in walk.steps)),
        "min_zmp_margin": float(min(zm)) if zm else None,
        "min_zmp_margin_per_step": [round(v, 4) for v in zm] if zm else None,
        "min_normal_force": (float(min(r.min_normal_force for r in walk.steps))
                             if zm else None),
        "min_liftoff_vertical_velocity": float(min(lift)) if lift else None,
        "steps_trailing_foot_not_lifting": int(sum(v < 0 for v in lift)),
    }


def not_configured(push_from, ground_from) -> dict[str, str]:
    """The walks the scenarios (``[walking]`` sections) leave out, and why: a push of 0 N or a ground step
    of 0 m would be the flat walk again under another name, so the demos do not run it and say so."""
    why = {}
    if not np.any(push_from.push_force):
        why["push"] = "not configured: [walking.push] has no force"
    if ground_from.ground_height == 0:
        why["ground"] = "not configured: [walking.ground] has height 0"
    return why


def run(robot: str, steps: int | None, out: Path, animation: bool = True) -> dict:
    t_start = time.time()
    s = setup(robot)
    g = Gait(s)
    steps = steps or g.ws.steps
    walker = Walker(s.robot, s.scenario)
    out.mkdir(parents=True, exist_ok=True)
    runs: dict[str, dict[str, Walk]] = {}

    skipped = not_configured(g.ws, g.ws)
    names = [n for n in ("flat", "push", "ground") if n not in skipped] + \
        (["tight"] if s.scenario.u_max is not None else [])
    jobs = bar(total=2 * len(names) + 3, desc=f"walk {robot}", unit="job")

    def both(name, **kw):
        u = kw.pop("u_max", None)
        runs[name] = {}
        for label, er in (("hybrid", 1), ("plain", 0)):
            jobs.set_postfix_str(f"{name}, {label}")
            runs[name][label] = walker.walk(g.controller(er, u), g.x0, steps, progress=f"{name} {label}", **kw)
            jobs.update()

    both("flat")
    if "push" in names:
        both("push", pushes=g.pushes())
    terrain, edge = g.terrain(runs["flat"]["hybrid"])
    if "ground" in names:
        both("ground", terrain=terrain)
    if s.scenario.u_max is not None:
        both("tight", u_max=tight_walk_bounds(s.robot, s.scenario.u_max))

    flat = runs["flat"]["hybrid"]
    orbit = None
    jobs.set_postfix_str("periodic orbit")
    if flat.completed == steps and flat.end_reason == "steps":
        orbit = periodic_orbit(walker, lambda: g.controller(1), flat.x_final, progress="periodic orbit: step maps")
    jobs.update()
    jobs.set_postfix_str("plots")

    spec = s.robot.spec
    wl = width_label(spec.width_mode)
    um = f"u_max {max(g.u_max):g} N m" if np.ptp(g.u_max) == 0 else "the robot's u_max"
    plot_walk_width(out / "walk_width.png", [("hybrid", flat), ("plain", runs["flat"]["plain"])],
                    spec.omega_star, width_label=wl,
                    title=f"{robot}, {steps}-step walk on flat ground ({um}): width, hybrid (with reset) and plain")
    what = {"push": "with a push", "ground": "with a step in the ground",
            "tight": "under the single step's tight torque bounds"}
    for name in ("push", "ground", "tight"):
        if name in runs:
            plot_walk_width(out / f"walk_width_{name}.png", [("hybrid", runs[name]["hybrid"]),
                                                             ("plain", runs[name]["plain"])], spec.omega_star,
                            width_label=wl, title=f"{robot}, {steps}-step walk {what[name]}: width, hybrid and plain")
    joint = 1  # the stance knee (biped2d) / stance ankle pitch (biped3d): the second joint from the stance foot
    plot_phase_portrait(out / "phase_portrait.png", flat, joint, spec.joints[joint],
                        title=f"{robot}, flat hybrid walk: limit cycle of {spec.joints[joint]} over {len(flat.steps)} steps")
    jobs.update()
    frames = 0
    jobs.set_postfix_str("walk.gif")
    if animation:
        frames = animate_walk(out / "walk.gif", s.robot, flat, extra_frames=[spec.walking.swing_frame],
                              progress="walk.gif frames")
    jobs.update()
    jobs.close()

    ws = g.ws
    summary = {
        "robot": robot,
        "steps": steps,
        "gait": {"changed_outputs": sorted(ws.gait), "walk_u_max": [float(v) for v in g.u_max]},
        "touchdown_detection": "harness (plant side), as a foot-contact sensor; the controller is told by "
                               "feasctrl_begin_step after the impact and the leg swap",
        "experiments": {
            "push": {"frame": ws.push_frame, "force_N": [float(v) for v in ws.push_force],
                     "during_step": ws.push_step, "at_phase": ws.push_phase, "duration_s": ws.push_duration},
            "ground": {"height_m": ws.ground_height, "at_world_x_m": edge, "under_footfall": ws.ground_step},
            "tight": None if s.scenario.u_max is None else {
                "u_max": [float(v) for v in tight_walk_bounds(s.robot, s.scenario.u_max)]},
        },
        "not_run": skipped,
        "runs": {name: {label: walk_summary(w, steps) for label, w in pair.items()} for name, pair in runs.items()},
        "periodic_orbit": None if orbit is None else orbit_summary(orbit),
        "animation_frames": frames,
        "wall_time_s": time.time() - t_start,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    (out / "steps.json").write_text(json.dumps({f"{n}/{lab}": step_rows(w) for n, p in runs.items()
                                                for lab, w in p.items()}, indent=1) + "\n")
    return summary


def orbit_summary(orbit) -> dict:
    """summary.json's periodic_orbit: ``stable`` is None (no verdict) when the search did not converge."""
    return {
        "converged": orbit.converged,
        "iterations": orbit.iterations,
        "tolerance": orbit.tol,
        "fixed_point_residual": orbit.residual,
        "spectral_radius": orbit.spectral_radius,
        "eigenvalue_magnitudes": [float(v) for v in np.abs(orbit.eigenvalues)],
        "stable": orbit.stable,
        "verdict": orbit.verdict(),
        "step_time": orbit.step_time,
        "step_length": orbit.step_length,
        "x_star": [float(v) for v in orbit.x_star],
        "method": "P: post-impact state -> next post-impact state (fresh controller, begin_step, one step, "
                  "impact, leg swap); fixed point by iterating P; Jacobian by central differences "
                  "(at the last iterate, and no stability verdict, when the iteration did not converge)",
    }


def orbit_line(o: dict | None) -> str:
    """The closing line of the orbit (``o``: summary.json's periodic_orbit)."""
    if o is None:
        return "  periodic orbit: not computed (the flat hybrid walk did not complete)"
    return "  periodic orbit: " + o["verdict"]


def closing_lines(s: dict, out: Path) -> str:
    """One line per experiment and the orbit; summary.json and steps.json have every figure."""
    lines = [f"{s['robot']}: {s['steps']}-step walks ({s['wall_time_s']:.0f} s)"]
    for name, pair in s["runs"].items():
        parts = []
        for label, r in pair.items():
            txt = f"{label} {r['steps_completed']}/{s['steps']} steps"
            if r["steps_completed"] < s["steps"]:
                txt += f" ({r['end_reason']})"
            txt += f", {r['average_speed']:.3f} m/s, max |u|/u_max {r['max_u_ratio']:.2f}"
            parts.append(txt)
        lines.append(f"  {name:7s} " + "; ".join(parts))
    for name, why in s.get("not_run", {}).items():
        lines.append(f"  {name:7s} not run: {why}")
    lines.append(orbit_line(s["periodic_orbit"]))
    files = ["summary.json", "steps.json", "walk_width.png"]
    files += [f"walk_width_{n}.png" for n in ("push", "ground", "tight") if n in s["runs"]]
    files += ["phase_portrait.png"] + (["walk.gif"] if s["animation_frames"] else [])
    lines.append(f"wrote {out}/: {', '.join(files)}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim_harness.walk_demo", description=__doc__.splitlines()[0])
    ap.add_argument("robot", nargs="?", default="biped2d")
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--no-animation", action="store_true")
    args = ap.parse_args(argv)
    out = args.out or ROOT / "results" / args.robot / "walk"
    summary = run(args.robot, args.steps, out, animation=not args.no_animation)
    print(closing_lines(summary, out))
    flat = summary["runs"]["flat"]["hybrid"]
    return 0 if flat["steps_completed"] == summary["steps"] and flat["torque_violations"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
