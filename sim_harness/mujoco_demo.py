"""The experiments on the physical plant (``make demo``): MuJoCo, three controllers, every experiment.

    python -m sim_harness.mujoco_demo [ROBOT] [--steps N] [--out results/ROBOT/mujoco] [--no-animation]

Experiments (the single step of sim_harness/demo.py and the walks of
sim_harness/walk_demo.py, on MuJoCo instead of the welded Pinocchio plant):

* ``step``: one step from the scenario's perturbed nominal state under the
  scenario's tight torque bounds ([controller].u_max: biped3d's Figs. 2-3 at
  90 N m; for biped2d, the footed stand-in biped2d_flat's own tight scenario, 25 N m);
* ``flat``: N steps (the scenario's: 20 biped2d, 10 biped3d) of the walking
  gait with the walk's torque bounds (the robot's own);
* ``push``: the same with [walking.push] (a force on a frame, world axes);
* ``ground``: the same with the ground stepping by [walking.ground].height
  5 mm behind the heel of the [walking.ground].step-th footfall of the flat
  hybrid run;
* ``tight``: the walk under the single step's tight bounds, made mirror-symmetric
  (scenario.tight_walk_bounds: per joint the larger of it and its mirror).

Controllers: ``naive`` (the paper's CLF-QP without its input rows when (19)
is empty, u clipped: infeasible_policy = FEASCTRL_POLICY_NAIVE, no reset),
``relaxed`` (the CLF-relaxed QP, no reset) and ``hybrid`` (the relaxed QP
and the reset).

The plant robot: a robot whose scenario.toml has ``[mujoco] robot = "<r>"``
runs on robot r's plant and controller (biped2d: its point foot cannot stand
on a physical plant, so biped2d_flat, the same links with flat feet, stands
in for it); the library of r is built first (``make build ROBOT=r``).

Writes results/<robot>/mujoco/<experiment>-<controller>.json, summary.json,
<experiment>_overview.png (width, V, ZMP, torque rate), <experiment>_torques.png
and walk.gif (the flat hybrid walk).
"""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")   # headless rendering; mujoco reads it at import

import argparse  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import tomllib  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from feasctrl_tools.progress import bar as progress_bar  # noqa: E402

from robot.errors import SpecError  # noqa: E402
from robot.spec import ROBOTS_DIR  # noqa: E402

from .library import CController  # noqa: E402
from .mujoco_loop import PushSpec, run_mujoco, run_summary  # noqa: E402
from .mujoco_model import GroundStep, PlantParams  # noqa: E402
from .mujoco_plots import animate, plot_overview, plot_torques  # noqa: E402
from .repro import first_resets, line as repro_line  # noqa: E402
from robot.scenario import tight_walk_bounds  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CONTROLLERS = (("naive", 0, "naive"), ("relaxed", 0, "relaxed"), ("hybrid", 1, "relaxed"))
EXPERIMENTS = ("step", "flat", "push", "ground", "tight")


def plant_robot(robot: str) -> str:
    """[mujoco].robot of the robot's scenario.toml (the robot itself if absent)."""
    path = ROBOTS_DIR / robot / "scenario.toml"
    if not path.is_file():
        raise SpecError(path, "(file)", "no scenario file for this robot")
    table = tomllib.loads(path.read_text()).get("mujoco", {})
    unknown = sorted(set(table) - {"robot"})
    if unknown:
        raise SpecError(path, f"[mujoco].{unknown[0]}", "unknown field (known: robot)")
    name = table.get("robot", robot)
    if not isinstance(name, str) or not (ROBOTS_DIR / name / "robot.toml").is_file():
        raise SpecError(path, "[mujoco].robot", f"no robot folder codegen/robots/{name}/")
    return name


def ensure_built(robot: str) -> None:
    """``make build ROBOT=robot`` with the running interpreter's venv, so that run from another checkout's
    venv (a git worktree using the main checkout's) make does not create and install a second one; from
    the checkout's own .venv (``make demo`` on a fresh clone) or outside any venv, the command is as before."""
    from feasctrl_tools.venv import override
    cmd = ["make", "--no-print-directory", "-s", "build", f"ROBOT={robot}"]
    venv = override(ROOT)
    if venv:
        cmd.append(f"VENV={venv}")
    subprocess.run(cmd, cwd=ROOT, check=True, stdout=subprocess.DEVNULL)


def run(robot: str, steps: int | None, out: Path, animation: bool = True,
        experiments: tuple[str, ...] = EXPERIMENTS, params: PlantParams = PlantParams()) -> dict:
    from .experiments import setup
    from .walk_demo import Gait, not_configured

    t_start = time.time()
    name = plant_robot(robot)
    ensure_built(name)
    s = setup(name)
    sc = s.scenario
    g = Gait(s) if sc.walking is not None else None
    steps = steps or (g.ws.steps if g else 1)
    out.mkdir(parents=True, exist_ok=True)
    tight = sc.u_max if sc.u_max is not None else s.robot.u_max
    tight_walk = tight_walk_bounds(s.robot, tight)
    runs: dict[str, dict[str, object]] = {}
    written: list[Path] = []
    T = s.robot.spec.duration

    def one(exp: str, label: str, er: int, policy: str, **kw):
        alpha = kw.pop("alpha", None)
        u_max = kw.pop("u_max")
        x0 = kw.pop("x0")
        n_steps = kw.pop("steps")
        ctrl = CController(s.lib, alpha0=alpha, enable_reset=er, u_max=u_max, infeasible_policy=policy)
        total = int(round(n_steps * T / sc.control_dt))
        with progress_bar(total=total, desc=f"{name} {exp:6s} {label:7s}", unit="tick", leave=False,
                  bar_format="{desc} {bar} {n_fmt}/{total_fmt} ticks [{elapsed}]") as bar:
            r = run_mujoco(ctrl, s.robot, x0, n_steps, u_max=u_max, control_dt=sc.control_dt,
                           touchdown_after=sc.touchdown_after, params=params,
                           on_tick=lambda *a: bar.update(1), **kw)
        summ = run_summary(r, label, exp)
        if r.failure == "diverged":
            # What the tracking bound hides: the same run again, ended only by a fall, a tipped or slipped sole,
            # a controller error or t_max (run_mujoco's count_diverged=False); docs/mujoco.md, "Judged physically".
            rp = run_mujoco(CController(s.lib, alpha0=alpha, enable_reset=er, u_max=u_max, infeasible_policy=policy),
                            s.robot, x0, n_steps, u_max=u_max, control_dt=sc.control_dt,
                            touchdown_after=sc.touchdown_after, params=params, count_diverged=False, **kw)
            summ["physically"] = {"completed": bool(rp.completed), "failure": rp.failure, "t_failure": rp.t_failure,
                                  "steps_completed": int(rp.steps_completed)}
        summ["robot"] = robot
        summ["plant_robot"] = name
        summ["u_max"] = [float(v) for v in u_max]
        path = out / f"{exp}-{label}.json"
        path.write_text(json.dumps(summ, indent=2) + "\n")
        written.append(path)
        runs.setdefault(exp, {})[label] = r
        return summ

    push_source = ground_source = g.ws if g is not None else None
    if name != robot and g is not None:
        # The stand-in runs the asking robot's push and ground step when its own scenario has none.
        own = asking_walking(robot)
        if own is not None and not np.any(g.ws.push_force) and np.any(own.push_force):
            push_source = own
        if own is not None and g.ws.ground_height == 0 and own.ground_height != 0:
            ground_source = own

    summaries: dict[str, dict[str, dict]] = {}
    skipped = {} if g is None else not_configured(push_source, ground_source)
    for exp in experiments:
        if exp != "step" and g is None:
            continue
        if exp == "tight" and sc.u_max is None:
            continue
        if exp in skipped:
            continue
        for label, er, policy in CONTROLLERS:
            if exp == "step":
                kw = dict(x0=s.x0, u_max=tight, steps=1)
            else:
                kw = dict(x0=g.x0, alpha=g.alpha, u_max=g.u_max if exp != "tight" else tight_walk, steps=steps)
            if exp == "push":
                ws = push_source
                kw["push"] = PushSpec(ws.push_frame, ws.push_force, ws.push_step, ws.push_phase, ws.push_duration)
            if exp == "ground":
                kw["ground"] = ground_step(ground_source, runs.get("flat", {}).get("hybrid"), s.robot.spec.contact.x_min)
            summaries.setdefault(exp, {})[label] = one(exp, label, er, policy, **kw)

    # The step's guard event from perturbed starts (sim_harness.repro): one run of a chaotic loop is not a property.
    repro = first_resets(s, "mujoco", tight) if "step" in experiments else None
    spec = s.robot.spec
    for exp, by in runs.items():
        pair = list(by.items())
        title = f"{name} on MuJoCo, {exp}"
        p = out / f"{exp}_overview.png"
        plot_overview(p, title, pair, spec.omega_star, spec.contact)
        written.append(p)
        p = out / f"{exp}_torques.png"
        u_max = np.array(summaries[exp]["hybrid"]["u_max"])
        plot_torques(p, title, pair, u_max, list(spec.joints))
        written.append(p)
    anim = None
    if animation and "flat" in runs:
        p = out / "walk.gif"
        frames, how = animate(p, runs["flat"]["hybrid"])
        anim = {"path": str(p.relative_to(ROOT) if p.is_relative_to(ROOT) else p), "frames": frames, "renderer": how}
        written.append(p)
    summary = {"robot": robot, "plant_robot": name, "steps": steps,
               "plant": {"timestep": params.timestep, "solref": list(params.solref),
                         "friction": spec.contact.friction},
               "experiments": None if g is None else {
                   "push": {"from": push_source is g.ws and name or robot, "frame": push_source.push_frame,
                            "force_N": [float(v) for v in push_source.push_force], "step": push_source.push_step,
                            "phase": push_source.push_phase, "duration_s": push_source.push_duration},
                   "ground": {"from": ground_source is g.ws and name or robot,
                              "height_m": ground_source.ground_height, "step": ground_source.ground_step},
                   "tight_u_max": [float(v) for v in tight], "tight_walk_u_max": [float(v) for v in tight_walk]},
               "not_run": {e: why for e, why in skipped.items() if e in experiments},
               "runs": summaries, "step_guard_reproducibility": repro, "animation": anim,
               "wall_time_s": time.time() - t_start}
    p = out / "summary.json"
    p.write_text(json.dumps(summary, indent=2) + "\n")
    written.append(p)
    summary["written"] = [str(w) for w in written]
    return summary


def asking_walking(robot: str):
    """The [walking] scenario of the robot the demo was asked for (None if it has none)."""
    from robot.robot_model import load_robot
    from robot.spec import load_spec
    from robot.scenario import load_scenario
    return load_scenario(load_robot(load_spec(robot))).walking


def ground_step(ws, flat_run, x_heel: float) -> GroundStep:
    """The ground's edge 5 mm behind the heel of the [walking].ground.step-th footfall of the flat hybrid run.

    Not midway between the footfalls as on the welded plant (where the ground is only a touchdown
    height): with 0.2 m steps and 0.21 m soles, a midway edge would be under the landing heel."""
    k = ws.ground_step
    falls = [np.zeros(3)] + (list(flat_run.footfalls) if flat_run is not None else [])
    if k + 1 < len(falls):
        x_land = falls[k + 1][0]
    else:  # the flat run did not get that far: the nominal step length
        length = float(np.mean(np.diff([f[0] for f in falls]))) if len(falls) > 1 else 0.2
        x_land = (k + 1) * length
    return GroundStep(edge=float(x_land + x_heel - 0.005), height=ws.ground_height)


def physically(r: dict) -> str:
    """A diverged run's outcome when run on until it falls, tips or slips (or lands): "-" for other runs."""
    p = r.get("physically")
    if not p:
        return "-"
    if p["completed"]:
        return f"completed {p['steps_completed']}/{r['steps_asked']}"
    return f"{p['failure']} @ {p['t_failure']:.3f} s ({p['steps_completed']})"


def table(summary: dict) -> str:
    rows = [f"{'experiment':10s} {'controller':9s} {'result':22s} {'steps':>6s} {'max V':>9s} {'rms |e|':>8s} "
            f"{'max du/umax':>11s} {'min ZMP m':>9s} {'max f_t/f_n':>11s} {'min width':>9s} {'resets':>6s} "
            f"{'gap/V 15ms':>10s} {'past diverged':26s}"]
    for exp, by in summary["runs"].items():
        for label, r in by.items():
            res = "completed" if r["completed"] else f"{r['failure']} @ {r['t_failure']:.3f} s"
            f = lambda v, fmt: "-" if v is None else format(v, fmt)  # noqa: E731
            rows.append(f"{exp:10s} {label:9s} {res:22s} {r['steps_completed']:>3d}/{r['steps_asked']:<2d} "
                        f"{f(r['max_V'], '9.3g')} {f(r['rms_tracking_error'], '8.4f')} "
                        f"{f(r['max_torque_rate'], '11.3f')} {f(r['min_zmp_margin'], '9.4f')} "
                        f"{f(r['max_friction_ratio'], '11.3f')} {f(r['min_width'], '9.2f')} {r['resets']:>6d} "
                        f"{f((r.get('vdot_gap_over_V') or {}).get('first_15ms'), '10.3g')} {physically(r):26s}")
    for exp, why in (summary.get("not_run") or {}).items():
        rows.append(f"{exp:10s} not run: {why}")
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim_harness.mujoco_demo", description=__doc__.splitlines()[0])
    ap.add_argument("robot", nargs="?", default="biped2d")
    ap.add_argument("--steps", type=int, default=None)
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--no-animation", action="store_true")
    ap.add_argument("--experiments", default=",".join(EXPERIMENTS))
    args = ap.parse_args(argv)
    out = args.out or ROOT / "results" / args.robot / "mujoco"
    exps = tuple(e for e in args.experiments.split(",") if e)
    bad = [e for e in exps if e not in EXPERIMENTS]
    if bad:
        ap.error(f"unknown experiment {bad[0]!r} (known: {', '.join(EXPERIMENTS)})")
    summary = run(args.robot, args.steps, out, animation=not args.no_animation, experiments=exps)
    print(f"MuJoCo plant: {summary['plant_robot']} (for {summary['robot']}), timestep {summary['plant']['timestep']} s, "
          f"{summary['wall_time_s']:.0f} s")
    print(table(summary))
    if summary.get("step_guard_reproducibility"):
        print("step:" + repro_line(summary["step_guard_reproducibility"]))
    print(written_line(out, summary["written"]))
    return 0


def written_line(out: Path, written: list) -> str:
    """One closing line: the folder and what kinds of file went into it (the full list is in summary.json)."""
    out = Path(out)
    shown = out.relative_to(ROOT) if out.is_relative_to(ROOT) else out
    names = [Path(w).name for w in written]
    runs = sum(n.endswith(".json") and n != "summary.json" for n in names)
    pngs = sum(n.endswith(".png") for n in names)
    rest = sorted(n for n in names if not n.endswith((".json", ".png")))
    parts = [f"{runs} runs (<experiment>-<controller>.json)", "summary.json" if "summary.json" in names else None,
             f"{pngs} plots (<experiment>_overview.png, <experiment>_torques.png)" if pngs else None, *rest]
    return f"wrote {shown}/: " + ", ".join(p for p in parts if p)


if __name__ == "__main__":
    sys.exit(main())
