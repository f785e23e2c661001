"""One campaign run, on a worker: the MuJoCo walk under a sample's perturbations, and its record.

A run is the flat walk of sim_harness/mujoco_demo.py (the robot's gait, its
perturbed initial state, the plant robot's library: biped2d runs on
biped2d_flat) with, from the sample (sampling.factors):

* every torque bound derated, in the motors' ``ctrlrange`` and in the
  controller alike (firmware knows its derating);
* a push of the sampled magnitude and direction on the scenario's push
  frame, for 0.1 s, starting at the sampled phase of the scenario's push
  step;
* the ground stepping by the sampled height 5 mm behind the heel of the
  scenario's ground step's footfall (placed from a nominal flat walk,
  computed once per worker);
* the initial state x_nom + k (dq, dqd) for the sampled k;
* encoders with white noise and a delay of whole ticks (``Encoders``);
* omega* for the hybrid controller.

The record (``record``) is the run's inputs and outcome: completed,
failure kind and time, steps, min width, resets, max torque rate, max V,
rms tracking error, wall time and the worker.
"""

from __future__ import annotations

import functools
import hashlib
import os
import socket
import time
import traceback
from collections import deque
from pathlib import Path

import numpy as np

from .sampling import RunSpec

ROOT = Path(__file__).resolve().parents[2]
PUSH_DURATION = 0.1   # s


def library_path(plant_robot: str) -> Path:
    return ROOT / "build" / plant_robot / "lib" / "libfeasctrl.so"


def library_sha256(plant_robot: str) -> str:
    p = library_path(plant_robot)
    if not p.is_file():
        raise FileNotFoundError(f"{p}: no library; run `make build ROBOT={plant_robot}` in {ROOT}")
    return hashlib.sha256(p.read_bytes()).hexdigest()


class Encoders:
    """The controller behind imperfect encoders: white noise on (q, qdot) and a delay of whole ticks.

    The controller is handed, at each tick, the measurement of ``delay`` ticks
    earlier. At a leg swap the buffered measurements are relabelled into the
    new stance leg's coordinates, and ``begin_step`` gets the same delayed,
    noisy measurement as the tick would."""

    def __init__(self, controller, n: int, noise_q: float, delay: int, seed: int):
        self.c = controller
        self.n = n
        self.sd = np.r_[np.full(n, noise_q), np.full(n, 10.0 * noise_q)]
        self.delay = int(delay)
        self.rng = np.random.Generator(np.random.PCG64(seed))
        self.buf: deque[np.ndarray] = deque()

    def _measure(self, x) -> np.ndarray:
        xm = np.asarray(x, float) + self.sd * self.rng.standard_normal(2 * self.n)
        self.buf.append(xm)
        while len(self.buf) > self.delay + 1:
            self.buf.popleft()
        return self.buf[0]

    def step(self, t: float, x):
        return self.c.step(t, self._measure(x))

    def relabel(self, x):
        return self.c.relabel(x)

    def begin_step(self, x) -> int:
        self.buf = deque(self.c.relabel(b) for b in self.buf)
        return self.c.begin_step(self._measure(x))

    def desired(self, t: float):
        return self.c.desired(t)


@functools.lru_cache(maxsize=4)
def _context(plant_robot: str, robot: str):
    """Per worker process: the robot's setup, gait, push/ground scenario and the nominal footfalls."""
    from ..experiments import setup
    from ..library import CController
    from ..mujoco_demo import asking_walking
    from ..mujoco_loop import run_mujoco
    from ..walk_demo import Gait

    s = setup(plant_robot)
    g = Gait(s)
    ws = g.ws
    if plant_robot != robot:      # the stand-in takes the asking robot's push and ground when it has none
        own = asking_walking(robot)
        if own is not None and not np.any(ws.push_force) and np.any(own.push_force):
            ws = own
    sc = s.scenario
    ctrl = CController(s.lib, alpha0=g.alpha, enable_reset=0, u_max=g.u_max)
    nominal = run_mujoco(ctrl, s.robot, g.x0, ws.ground_step + 2, u_max=g.u_max, control_dt=sc.control_dt,
                         touchdown_after=sc.touchdown_after)
    return s, g, ws, nominal


def push_force(magnitude: float, direction_deg: float, planar: bool) -> np.ndarray:
    if planar:
        return np.array([magnitude if direction_deg < 180.0 else -magnitude, 0.0, 0.0])
    a = np.radians(direction_deg)
    return magnitude * np.array([np.cos(a), np.sin(a), 0.0])


def execute(spec: RunSpec) -> dict:
    """Run one RunSpec; a harness exception is recorded (failure ``harness_error``), not raised."""
    from ..library import CController
    from ..mujoco_demo import ground_step
    from ..mujoco_loop import PushSpec, run_mujoco, run_summary

    sha = library_sha256(spec.plant_robot)
    if sha != spec.library_sha256:
        raise RuntimeError(f"worker {socket.gethostname()}: {library_path(spec.plant_robot)} is not the client's "
                           f"library (sha256 {sha[:12]} vs {spec.library_sha256[:12]}): build the same commit with "
                           f"`make build ROBOT={spec.plant_robot}` on every worker")
    t0 = time.perf_counter()
    v = spec.values
    out = {"run_id": spec.run_id, "robot": spec.robot, "plant_robot": spec.plant_robot, "sample": spec.sample,
           "controller": spec.controller, "seed": spec.seed, "steps_asked": spec.steps, **v}
    try:
        s, g, ws, nominal = _context(spec.plant_robot, spec.robot)
        sc = s.scenario
        n = s.robot.n
        u_max = v["torque_derating"] * np.asarray(g.u_max, float)
        policy = "naive" if spec.controller == "naive" else "relaxed"
        er = 1 if spec.controller == "hybrid" else 0
        kw = {"omega_star": v["omega_star"]} if er else {}
        ctrl = CController(s.lib, alpha0=g.alpha, enable_reset=er, u_max=u_max, infeasible_policy=policy, **kw)
        enc = Encoders(ctrl, n, v["noise_q_rad"], int(np.floor(v["delay_ticks"])), spec.noise_seed)
        pert = np.r_[sc.dq, sc.dqd]
        x0 = g.x0 - pert + v["x0_scale"] * pert
        push = PushSpec(ws.push_frame, push_force(v["push_N"], v["push_direction_deg"], s.robot.spec.contact.planar),
                        ws.push_step, v["push_phase"], PUSH_DURATION)
        ground = ground_step(_Ground(ws, v["ground_m"]), nominal, s.robot.spec.contact.x_min)
        r = run_mujoco(enc, s.robot, x0, spec.steps, u_max=u_max, control_dt=sc.control_dt,
                       touchdown_after=sc.touchdown_after, push=push, ground=ground)
        summ = run_summary(r, spec.controller, "campaign")
        out.update({k: summ[k] for k in ("completed", "failure", "failure_detail", "t_failure", "steps_completed",
                                          "min_width", "resets", "max_torque_rate", "max_V", "rms_tracking_error")})
        out["error"] = None
    except Exception as e:  # noqa: BLE001 - a run's crash is data, the campaign goes on
        out.update({"completed": False, "failure": "harness_error", "failure_detail": None, "t_failure": None,
                    "steps_completed": 0, "min_width": None, "resets": 0, "max_torque_rate": None, "max_V": None,
                    "rms_tracking_error": None,
                    "error": f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=3)}"})
    out["wall_time_s"] = time.perf_counter() - t0
    out["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    return out


class _Ground:
    """The scenario's ground step with the sampled height (what ``ground_step`` reads)."""

    def __init__(self, ws, height: float):
        self.ground_step = ws.ground_step
        self.ground_height = height


__all__ = ["Encoders", "execute", "library_sha256", "push_force"]
