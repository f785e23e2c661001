"""HIL-style study: how the step and the width respond to sensor noise, delay, rate and motor saturation.

    python -m sim_harness.hil_study [ROBOT] [--steps N] [--out results/ROBOT/hil.json]

Each case walks N steps (default 3) with the C library (hybrid controller,
the walk's gait and torque bounds) under one HIL knob of
:class:`sim_harness.closed_loop.Hil` or one control rate, against the ideal
run: steps completed, step times and lengths, the width's minimum and its
largest change from the ideal run at the same tick, resets, the output
tracking error, and how often the plant's saturation cut the torque.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

import numpy as np

from feasctrl_tools.progress import bar

from .closed_loop import Hil
from .experiments import setup
from .pin_numerics import PinNumerics
from .walk_demo import Gait
from .walking import Walker

ROOT = Path(__file__).resolve().parent.parent


def cases(u_max: np.ndarray) -> dict[str, tuple[Hil, float | None]]:
    """name -> (HIL knobs, control rate or None for the scenario's)."""
    return {
        "ideal": (Hil(), None),
        "noise q 1e-3 rad, qdot 1e-2 rad/s": (Hil(noise_q=1e-3, noise_qd=1e-2, seed=1), None),
        "noise q 1e-2 rad, qdot 1e-1 rad/s": (Hil(noise_q=1e-2, noise_qd=1e-1, seed=1), None),
        "delay 1 tick": (Hil(delay_ticks=1), None),
        "delay 2 ticks": (Hil(delay_ticks=2), None),
        "control 500 Hz": (Hil(), 500.0),
        "control 2 kHz": (Hil(), 2000.0),
        "plant saturation 0.5 u_max": (Hil(saturation=0.5 * u_max), None),
    }


def tracking_error(robot, walk, desired_of_step) -> float:
    """max over ticks of |y^a - y^d| (m or rad), y^d from the controller's alpha of that step."""
    pn = PinNumerics(robot)
    n = robot.n
    worst = 0.0
    for r in walk.steps:
        for t, x in zip(r.trace.t[::5], r.trace.x[::5]):
            worst = max(worst, float(np.max(np.abs(pn.outputs(x[:n], x[n:]).y - desired_of_step(r.index, t)))))
    return worst


def run(robot_name: str, steps: int, out: Path | None) -> dict:
    s = setup(robot_name)
    g = Gait(s)
    results = {}
    ideal_width = None
    jobs = bar(list(cases(g.u_max).items()), desc=f"hil {robot_name}", unit="case")
    for name, (hil, rate) in jobs:
        jobs.set_postfix_str(name)
        scen = s.scenario if rate is None else dataclasses.replace(s.scenario, control_rate=rate)
        walker = Walker(s.robot, scen)
        ctrl = g.controller(1)
        alphas: dict[int, np.ndarray] = {}
        k = [0]

        def note_alpha(_x):
            k[0] += 1

        walk = walker.walk(ctrl, g.x0, steps, hil=hil, on_begin_step=note_alpha,
                           on_tick=lambda t, x, u, info: alphas.setdefault((k[0], t), ctrl.alpha), progress=name)

        def desired(step, t):
            keys = [key for key in alphas if key[0] == step and key[1] <= t + 1e-12]
            a = alphas[max(keys, key=lambda kk: kk[1])]
            m, d = s.robot.spec.n_outputs, s.robot.spec.degree
            return a.reshape(m, d + 1) @ (t ** np.arange(d + 1))

        widths = np.concatenate([r.trace.width for r in walk.steps])
        first = walk.steps[0].trace.width
        if name == "ideal":
            ideal_width = first
        dw = None
        if ideal_width is not None and rate is None:
            # tick by tick over the first step only: later touchdowns fall on different ticks
            nn = min(len(first), len(ideal_width)) - 1
            dw = float(np.max(np.abs(first[:nn] - ideal_width[:nn])))
        results[name] = {
            "steps_completed": walk.completed,
            "end_reason": walk.end_reason,
            "step_times": [round(r.trace.t_end, 4) for r in walk.steps],
            "step_lengths": [None if r.step_length is None else round(r.step_length, 4) for r in walk.steps],
            "min_width": float(widths.min()),
            "max_width_change_vs_ideal_first_step": dw,
            "resets": int(sum(r.resets for r in walk.steps)),
            "max_tracking_error": tracking_error(s.robot, walk, desired),
            "saturated_ticks": int(sum(r.trace.saturated_ticks for r in walk.steps)),
            "ticks": int(sum(len(r.trace.t) for r in walk.steps)),
            "error_ticks": int(sum(np.sum(r.trace.status < 0) for r in walk.steps)),
        }
    summary = {"robot": robot_name, "steps": steps, "controller": "hybrid (enable_reset = 1), the walk's gait",
               "cases": results}
    if out is not None:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m sim_harness.hil_study", description=__doc__.splitlines()[0])
    ap.add_argument("robot", nargs="?", default="biped2d")
    ap.add_argument("--steps", type=int, default=3)
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    out = args.out or ROOT / "results" / args.robot / "hil.json"
    print(closing_lines(run(args.robot, args.steps, out), out))
    return 0


def closing_lines(s: dict, out: Path) -> str:
    """One line per case; hil.json has every figure."""
    lines = [f"{s['robot']}: {s['steps']}-step walks, {s['controller']}",
             f"  {'case':36s} {'steps':>5s} {'min width':>9s} {'resets':>6s} {'tracking':>9s} {'saturated':>9s}"]
    for name, r in s["cases"].items():
        lines.append(f"  {name:36s} {r['steps_completed']:>2d}/{s['steps']:<2d} {r['min_width']:9.1f} {r['resets']:6d} "
                     f"{1e3 * r['max_tracking_error']:6.1f} mm {r['saturated_ticks']:9d}")
    lines.append(f"wrote {out}")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
