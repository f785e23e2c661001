"""The scenario's single step (Fig. 1, Figs. 2-3) on either plant, in one form.

The studies and tests that compare the welded Pinocchio plant with MuJoCo ask the same of both: the
per-tick time, torque, width, V and reset flags, and how the step ended. ``run_scenario_step`` runs one
controller on one plant and returns them as a :class:`StepRun`, so each caller states what it measures
rather than how each plant reports it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

PLANTS = ("welded", "mujoco")


@dataclass
class StepRun:
    t: np.ndarray
    u: np.ndarray
    width: np.ndarray
    V: np.ndarray
    reset: np.ndarray
    completed: bool            # the step ended at its touchdown
    failure: str | None        # how it failed (the welded plant's end reason, MuJoCo's failure), None if it did not
    raw: Any                   # the plant's own record: closed_loop.Trace or mujoco_loop.MjRun

    def first_reset(self) -> float | None:
        k = np.flatnonzero(self.reset)
        return float(self.t[k[0]]) if len(k) else None


def run_scenario_step(s, plant: str, ctrl, *, u_max=None, x0=None,
                      on_tick: Callable[[float, np.ndarray, np.ndarray, Any], None] | None = None,
                      t_max: float | None = None, count_diverged: bool = True) -> StepRun:
    """One step of s's scenario with ``ctrl`` (a CController) from ``x0`` (default s.x0) on ``plant``, under the
    scenario's torque bounds unless ``u_max`` is given. ``count_diverged`` (MuJoCo only): False stops the run
    only on a physical failure, not on the tracking bound."""
    from .closed_loop import run_step
    from .mujoco_loop import run_mujoco
    sc = s.scenario
    x0 = s.x0 if x0 is None else x0
    u_max = sc.u_max if u_max is None else u_max
    if plant == "welded":
        tr = run_step(ctrl, s.robot, sc, x0, on_tick=on_tick, t_max=t_max)
        done = bool(tr.step_completed)
        return StepRun(tr.t, tr.u, tr.width, tr.V, tr.reset, done, None if done else tr.end_reason, tr)
    if plant == "mujoco":
        r = run_mujoco(ctrl, s.robot, x0, 1, u_max=u_max, control_dt=sc.control_dt,
                       touchdown_after=sc.touchdown_after, on_tick=on_tick, t_max=t_max,
                       count_diverged=count_diverged)
        tk = r.ticks
        return StepRun(tk["t"], tk["u"], tk["width"], tk["V"], tk["reset"], bool(r.completed), r.failure, r)
    raise ValueError(f"plant must be one of {PLANTS}, got {plant!r}")
