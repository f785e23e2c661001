"""The closed loop on the physical plant: the C controller on MuJoCo, touchdown sensed, failure detected.

Each controller tick (1 kHz, zero-order hold over the plant's steps):

1. the encoders: x_phys = (q, qdot) of the controlled joints, by name; for
   the controller, x = x_phys on the first step's stance leg and
   ``feasctrl_relabel_state(x_phys)`` on the other leg's steps (the spec's
   [walking].relabel R, an involution: R R = I, checked), exactly as
   firmware maps its encoders once the stance leg has changed;
2. ``feasctrl_step(t, x)`` -> u in the controller's coordinates, applied as
   the joint torques u_phys = R' u (the same signed permutation back);
3. the harness records the tick and checks for failure (below);
4. MuJoCo steps over the tick; touchdown is the swing sole's contact normal
   force above TOUCHDOWN_FORCE_FRACTION of the robot's weight, once the step
   clock is past [touchdown].after x T (the step counts as completed
   there); TOUCHDOWN_DELAY (15 ms) later the new stance leg's coordinates:
   ``feasctrl_relabel_state`` of the measured state, its velocities put in
   double support (``both_soles_at_rest``), and ``feasctrl_begin_step`` (the
   step clock restarts at t = 0), as in the README's firmware main. In
   between, the old step's controller runs on with its clock held at T
   (HOLD_STEP_END). If the landing sole leaves the ground entirely in the
   meantime (a bounce: no contact force), the delay restarts from its next
   contact (TOUCHDOWN_REARM). The impact itself is MuJoCo's contact.
   ``handover_fraction``: begin earlier, once the old stance sole carries
   less than that fraction of the weight (off by default).

   Why the three (docs/mujoco.md, "The physical plant", measured on biped2d_flat's
   flat walk). The controller's model is rooted at its stance sole and
   takes that sole as flat and at rest, so any motion of the sole reads as
   the rest of the body's. The landing sole arrives heel first (pitch
   -1.25 deg, 0.58 m/s down: the swing height's parabola lands at
   4 apex / T), slaps flat within 4 ms at up to 8 rad/s, overshoots and
   rocks back at ~0.8 rad/s until ~25 ms. Begun at first contact, the new
   step's outputs see the slap as 4 rad/s of torso pitch and 2.6 m/s of
   COM: the walk diverges in step 2. Hence the delay (the lower end of its
   window, 8-10 ms, is the slap). Begun at 15 ms on the raw encoders, the
   re-fit (y^d(0) = y, ydot^d(0) = ydot) still took the rocking into the
   trajectory: COM x velocity 1.35 m/s for the gait's 0.66, torso pitch
   rate 1.1 rad/s for 0; the trajectory then braked the COM with the ZMP
   at the toe (ankle ~57 of 60 N m). The trailing sole is still loaded
   (~230 of 290 N) and at rest then, so the double-support projection takes
   out exactly the sole-to-sole motion. The old step's polynomial past T
   is an extrapolation (the swing height's below the ground, still falling
   at 0.6 m/s): the longer the delay, the harder the old controller pushed
   the landing leg into the ground, which closed the window at 20 ms. With
   both (before the re-arm below, which changes nothing on the flat walks
   at 15 ms), biped2d_flat's flat walk completes 20/20 for delays of 8-30 ms
   (40 ms: 8 steps) and biped3d's 10/10 for 10-40 ms; with neither (the
   slew-rate rows on), biped2d_flat's only for 12-18 ms. The re-arm is for
   the landings a push makes: in biped2d_flat's push walk the step after
   the push lands toe first at +2.8 deg, bounces off for 10 ms and strikes
   again with the heel; counted from the first contact, begin_step came in
   the middle of that heel slap (6 rad/s) and the walk diverged in step 5.

Failure kinds, checked at every tick on the measured plant (the first one
met stops the run; ``t_failure`` is the walk's time):

* ``fell``: the root body (pelvis / torso) below FELL_HEIGHT_FRACTION of its
  initial height, or its z axis tilted more than FELL_TILT_DEG from vertical;
* ``tipped``: the stance sole's z axis more than TIP_DEG from vertical;
* ``slipped``: the stance sole's origin moved more than SLIP_M (horizontally)
  from where it was when its step began;
* ``diverged``: the tracking error |y - y^d| (Euclidean over the outputs, m
  and rad) above DIVERGED_TRACKING, or V above DIVERGED_V_FACTOR x max(V at
  the run's first tick, DIVERGED_V_FLOOR);
* ``controller_error``: a negative status (or a non-finite torque);
* ``t_max``: the step clock reached the spec's t_max without a touchdown.

The checks of the stance sole (tipped, slipped) and of V start
TOUCHDOWN_GRACE after each begin_step: during the impact the new stance foot
is still settling into the ground (MuJoCo's soft contact, a heel or edge
landing) and the velocity errors of the impact make V spike (to ~100 on
biped3d's walk) for a few ticks.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

from robot.robot_model import RobotModel

from .mujoco_model import GroundStep, PlantParams, published_model
from .mujoco_plant import MujocoPlant
from .pin_numerics import PinNumerics

FELL_HEIGHT_FRACTION = 0.7
FELL_TILT_DEG = 30.0
TIP_DEG = 3.0
SLIP_M = 0.01
DIVERGED_TRACKING = 0.2
DIVERGED_V_FACTOR = 1e3
DIVERGED_V_FLOOR = 1.0
TOUCHDOWN_FORCE_FRACTION = 0.1
TOUCHDOWN_DELAY = 0.015    # s from the swing sole's contact (its last, after a bounce) to begin_step (see the docstring)
HOLD_STEP_END = True       # the old step's clock stops at T while the new step waits (see the docstring)
TOUCHDOWN_PROJECTION = True  # begin_step's velocities with both soles at rest (see the docstring)
TOUCHDOWN_REARM = True     # a landing sole that leaves the ground restarts the delay (see the docstring)
TOUCHDOWN_GRACE = 0.03     # s after a touchdown before the new stance sole and V are checked
FAILURES = ("fell", "tipped", "slipped", "diverged", "controller_error", "t_max")


@dataclass(frozen=True)
class PushSpec:
    """A force (world axes, N) on a frame of the published model during [t0, t0 + duration) of walk time."""

    frame: str
    force: np.ndarray
    step: int          # the push starts in this step ...
    phase: float       # ... at this fraction of T of the step clock
    duration: float


@dataclass
class MjRun:
    """One run on the MuJoCo plant: per-tick records and how it ended."""

    ticks: dict[str, np.ndarray]
    failure: str | None
    t_failure: float | None
    steps_completed: int
    steps_asked: int
    touchdowns: list[float]            # walk times of the touchdowns
    footfalls: list[np.ndarray]        # world positions of the new stance soles at touchdown
    qpos: np.ndarray                   # MuJoCo's qpos at every tick (the animation)
    plant: MujocoPlant
    detail: str = ""

    @property
    def completed(self) -> bool:
        return self.failure is None and self.steps_completed == self.steps_asked


def _tilt_deg(R: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(R[2, 2], -1.0, 1.0))))


def _frame_body(plant: MujocoPlant, frame: str) -> tuple[int, np.ndarray]:
    """The MuJoCo body carrying a published frame, and the frame's origin in that body."""
    pub = published_model(plant.robot)
    f = pub.frames[pub.getFrameId(frame)]
    name = plant.root_name if f.parentJoint == 0 else pub.names[f.parentJoint] + "_body"
    return plant.m.body(name).id, np.array(f.placement.translation)


@dataclass
class TouchdownRule:
    """When the next step begins: the firmware's touchdown logic (module docstring), one sole reading a tick.

    ``landed``: the swing sole's normal force is above ``threshold`` once the step clock is past ``earliest``
    (the step counts as completed there). ``lifted``: with ``rearm``, a landing sole that carries no force
    again (a bounce) restarts the delay. ``due``: ``delay`` after the (last) contact, or at once when the
    old stance sole has handed over, the new step begins."""

    earliest: float      # s of step clock before which no contact counts
    delay: float         # s from the (last) contact to begin_step
    threshold: float     # N
    rearm: bool
    contact_at: float | None = None   # step-clock time of the landing contact; None: no landing pending

    @property
    def pending(self) -> bool:
        return self.contact_at is not None

    def landed(self, t: float, normal: float) -> bool:
        if self.contact_at is None and t >= self.earliest and normal > self.threshold:
            self.contact_at = t
            return True
        return False

    def lifted(self, t: float, normal: float) -> None:
        if self.contact_at is not None and self.rearm and normal <= 0.0:
            self.contact_at = t

    def due(self, t: float, handed_over: bool = False) -> bool:
        if self.contact_at is not None and (t >= self.contact_at + self.delay - 1e-12 or handed_over):
            self.contact_at = None
            return True
        return False


def run_mujoco(controller, robot: RobotModel, x0: np.ndarray, steps: int, *, u_max: np.ndarray,
               control_dt: float, touchdown_after: float, params: PlantParams = PlantParams(),
               ground: GroundStep | None = None, push: PushSpec | None = None, begin_first: bool = False,
               on_tick: Callable[[float, np.ndarray, np.ndarray, Any], None] | None = None,
               t_max: float | None = None, touchdown_delay: float = TOUCHDOWN_DELAY,
               handover_fraction: float | None = None, hold_step_end: bool | None = None,
               touchdown_projection: bool | None = None, touchdown_rearm: bool | None = None,
               count_diverged: bool = True) -> MjRun:
    """Run ``steps`` steps from the controller's state x0 on the ground (see the module docstring);
    ``count_diverged=False`` stops only on the physical failures (and controller errors): a run whose tracking
    leaves the bound goes on, to show whether the robot falls, tips or slips, or lands."""
    spec = robot.spec
    hold_step_end = HOLD_STEP_END if hold_step_end is None else hold_step_end
    touchdown_projection = TOUCHDOWN_PROJECTION if touchdown_projection is None else touchdown_projection
    touchdown_rearm = TOUCHDOWN_REARM if touchdown_rearm is None else touchdown_rearm
    plant = MujocoPlant(robot, u_max, params, ground)
    # The controller's model of each stance leg (two with [walking].stance_models = "per_leg": on the other
    # leg's steps x = R x_phys is the mirrored model's state, robot/mirror.py), for its outputs and projection.
    pns = [PinNumerics(robot.stance(0)), PinNumerics(robot.stance(1))]
    n = robot.n
    T = spec.duration
    t_max = spec.t_max if t_max is None else t_max
    substeps = max(1, int(round(control_dt / params.timestep)))
    R = np.array(spec.walking.relabel, float) if spec.walking is not None else np.eye(n)
    if not np.allclose(R @ R, np.eye(n)):
        raise ValueError(f"{spec.spec_path}: [walking].relabel is not an involution; the MuJoCo loop maps the "
                         "encoders by R on every other step")
    has_relabel = hasattr(controller, "relabel") and spec.walking is not None
    stance, swing = plant.stance_frame, plant.swing_frame
    weight = plant.total_mass() * abs(plant.m.opt.gravity[2])
    f_touchdown = TOUCHDOWN_FORCE_FRACTION * weight
    u_scale = np.asarray(u_max, float)

    plant.place(x0)
    root_z0 = plant.root_pose()[0][2]
    parity = 0
    sole_ref = plant.site_pose(stance)[0]
    t, t_walk = 0.0, 0.0
    step_index = 0      # the step the controller is in
    steps_done = 0      # touchdowns so far
    failure, t_fail, detail = None, None, ""
    touchdowns: list[float] = []
    footfalls: list[np.ndarray] = []
    V0 = None
    u_prev = None
    rows: dict[str, list] = {k: [] for k in ("t", "step", "t_step", "V", "tracking_error", "torque_rate", "zmp",
                                             "zmp_margin", "friction_ratio", "normal_force", "width", "status",
                                             "reset", "u", "x", "root_height", "stance_tilt_deg", "stance_slip",
                                             "vdot_gap")}
    qpos: list[np.ndarray] = []
    push_body = push_point = None
    if push is not None:
        push_body, push_point = _frame_body(plant, push.frame)
    push_t0 = None
    touchdown = TouchdownRule(touchdown_after * T, touchdown_delay, f_touchdown, touchdown_rearm)
    if begin_first:
        if spec.walking is not None and hasattr(controller, "set_stance"):
            controller.set_stance(1)    # begin_step swaps it: the first step is leg 0's
        st = controller.begin_step(np.asarray(x0, float))
        if st != 0:
            raise ValueError(f"begin_step status {st}")

    def feet():
        a, b = (stance, swing) if parity == 0 else (swing, stance)
        return a, b

    while True:
        stance_now, swing_now = feet()
        if t > t_max + 1e-12:
            failure, t_fail, detail = "t_max", t_walk, f"no touchdown by t = {t_max:.3f} s of step {step_index}"
            break
        x_phys = plant.measure()
        x = x_phys if (parity == 0 or not has_relabel) else controller.relabel(x_phys)
        # between the touchdown and begin_step the old step's clock holds at T: its trajectory past T is an
        # extrapolation of the polynomial (the swing sole's z^d below the ground, x^d past the footfall)
        t_c = min(t, T) if (hold_step_end and touchdown.pending) else t
        u, info = controller.step(t_c, x)
        u = np.asarray(u, float)
        u_phys = u if parity == 0 else R.T @ u
        # records
        desired = getattr(controller, "desired", None)
        if desired is not None:
            yd = desired(t_c)[0]
            err = float(np.linalg.norm(pns[parity].outputs(x[:n], x[n:]).y - yd))
        else:
            err = float("nan")
        rate = 0.0 if u_prev is None else float(np.max(np.abs(u_phys - u_prev) / u_scale))
        c = plant.sole_contact(stance_now)
        p_sole, R_sole = plant.site_pose(stance_now)
        p_root, R_root = plant.root_pose()
        tilt = _tilt_deg(R_sole)
        slip = float(np.linalg.norm((p_sole - sole_ref)[:2]))
        V = float(info.V)
        if V0 is None:
            V0 = V
        for k_, v_ in (("t", t_walk), ("step", step_index), ("t_step", t), ("V", V), ("tracking_error", err),
                       ("torque_rate", rate), ("zmp", c.zmp.copy()), ("zmp_margin", c.margin),
                       ("friction_ratio", c.friction_ratio), ("normal_force", c.normal), ("width", float(info.width)),
                       ("status", int(info.status)), ("reset", int(getattr(info, "reset", 0))), ("u", u_phys.copy()),
                       ("x", x_phys), ("root_height", float(p_root[2])), ("stance_tilt_deg", tilt),
                       ("stance_slip", slip), ("vdot_gap", float(getattr(info, "vdot_gap", np.nan)))):
            rows[k_].append(v_)
        qpos.append(plant.d.qpos.copy())
        if on_tick is not None:
            on_tick(t_c, x, u, info)
        # failure checks
        settled = (step_index == 0) or (t >= TOUCHDOWN_GRACE)
        if info.status < 0 or not np.all(np.isfinite(u)):
            failure, detail = "controller_error", f"status {info.status}"
        elif p_root[2] < FELL_HEIGHT_FRACTION * root_z0 or _tilt_deg(R_root) > FELL_TILT_DEG:
            failure, detail = "fell", f"root height {p_root[2]:.3f} m (start {root_z0:.3f}), tilt {_tilt_deg(R_root):.1f} deg"
        elif settled and tilt > TIP_DEG:
            failure, detail = "tipped", f"stance sole tilted {tilt:.2f} deg"
        elif settled and slip > SLIP_M:
            failure, detail = "slipped", f"stance sole moved {slip * 100:.2f} cm"
        elif count_diverged and ((np.isfinite(err) and err > DIVERGED_TRACKING) or
                                 (settled and V > DIVERGED_V_FACTOR * max(V0, DIVERGED_V_FLOOR))):
            failure, detail = "diverged", f"|y - y^d| = {err:.3f}, V = {V:.3g}"
        if failure is not None:
            t_fail = t_walk
            break
        u_prev = u_phys
        plant.apply(u_phys)
        # the push (walk time)
        if push is not None:
            if push_t0 is None and step_index == push.step and t >= push.phase * T:
                push_t0 = t_walk
            on = push_t0 is not None and push_t0 <= t_walk < push_t0 + push.duration
            plant.d.xfrc_applied[push_body] = 0
            if on:
                b = push_body
                p = plant.d.xpos[b] + plant.d.xmat[b].reshape(3, 3) @ push_point
                F = np.asarray(push.force, float)
                plant.d.xfrc_applied[b, :3] = F
                plant.d.xfrc_applied[b, 3:] = np.cross(p - plant.d.xipos[b], F)
        plant.step(substeps)
        t += control_dt
        t_walk += control_dt
        # touchdown: the swing sole's normal force, after the minimum fraction of the step; the new step
        # begins touchdown_delay later (the old step's controller runs on meanwhile, its clock held at T)
        swing_normal = plant.sole_contact(swing_now).normal
        if touchdown.landed(t, swing_normal):   # the step is done at its touchdown ...
            touchdowns.append(t_walk)
            footfalls.append(plant.site_pose(swing_now)[0])
            steps_done += 1
            if steps_done >= steps:
                break
        touchdown.lifted(t, swing_normal)       # a bounce restarts the delay
        handed_over = (touchdown.pending and handover_fraction is not None
                       and plant.sole_contact(stance_now).normal < handover_fraction * weight)
        if touchdown.due(t, handed_over):       # ... and the next one begins touchdown_delay later
            step_index += 1
            x_phys = plant.measure()
            x_old = x_phys if (parity == 0 or not has_relabel) else controller.relabel(x_phys)
            x_new = controller.relabel(x_old) if has_relabel else x_old   # the firmware's touchdown call
            if (touchdown_projection and spec.walking is not None and plant.sole_contact(stance_now).normal > f_touchdown
                    and plant.sole_contact(swing_now).normal > f_touchdown):
                x_new = both_soles_at_rest(robot.stance(parity ^ 1), x_new)   # in double support only: both soles loaded
            parity ^= 1
            st = controller.begin_step(x_new)
            if st != 0:
                failure, t_fail, detail = "controller_error", t_walk, f"begin_step status {st}"
                break
            t = 0.0
            sole_ref = plant.site_pose(feet()[0])[0]
    ticks = {k: np.array(v) for k, v in rows.items()}
    return MjRun(ticks=ticks, failure=failure, t_failure=t_fail, steps_completed=steps_done, steps_asked=steps,
                 touchdowns=touchdowns, footfalls=footfalls, qpos=np.array(qpos), plant=plant, detail=detail)


def both_soles_at_rest(robot: RobotModel, x: np.ndarray) -> np.ndarray:
    """x with its joint velocities projected onto double support: the swing sole at rest relative to the stance sole.

    The sole-rooted model reads every motion of its stance sole as the rest of the body's, so the encoders'
    qdot at a touchdown, while the landing sole still rocks on the soft contact, make begin_step re-fit the
    new step on velocities no body has. In double support the trailing (the new step's swing) sole rests on
    the ground: qdot+ = qdot - M^-1 J' (J M^-1 J')^-1 J qdot, the plastic impact of that sole (J its frame
    Jacobian, x/z/pitch rows on a planar robot, (J M^-1 J')^-1 a pseudo-inverse where the leg has fewer joints
    than J rows; M the model's inertia), the least change of kinetic energy that stops it. Encoders and the model only, as firmware would compute it.
    """
    import pinocchio as pin
    spec = robot.spec
    model = robot.model
    data = model.createData()
    n = robot.n
    q, qd = np.asarray(x[:n], float), np.asarray(x[n:], float)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, model.getFrameId(spec.walking.swing_frame),
                             pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
    if spec.contact is not None and spec.contact.planar:
        J = J[[0, 2, 4]]
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    MiJt = np.linalg.solve(M, J.T)
    # pinv: a leg of fewer than 6 joints (biped3d's 5) moves its sole in only rank(J) directions
    qd = qd - MiJt @ (np.linalg.pinv(J @ MiJt, rcond=1e-10, hermitian=True) @ (J @ qd))
    return np.r_[q, qd]


def _gap_median(tk: dict, lo: float, hi: float) -> float | None:
    """The median of info.vdot_gap / V over the ticks of step clock in [lo, hi) where both are numbers."""
    t, g, V = (np.asarray(tk[k], float) for k in ("t_step", "vdot_gap", "V"))
    m = (t >= lo) & (t < hi) & np.isfinite(g) & (V > 0)
    return float(np.median(g[m] / V[m])) if np.any(m) else None


def run_summary(run: MjRun, controller: str, experiment: str) -> dict:
    """The JSON record of one run (results/<robot>/mujoco/<experiment>-<controller>.json)."""
    tk = run.ticks
    finite = lambda a: a[np.isfinite(a)]  # noqa: E731
    margin = finite(tk["zmp_margin"])
    fr = finite(tk["friction_ratio"])
    te = finite(tk["tracking_error"])
    statuses, counts = np.unique(tk["status"], return_counts=True)
    p = run.plant.params
    return {
        "controller": controller,
        "experiment": experiment,
        "robot": run.plant.spec.name,
        "completed": bool(run.completed),
        "failure": run.failure,
        "failure_detail": run.detail or None,
        "t_failure": run.t_failure,
        "steps_completed": int(run.steps_completed),
        "steps_asked": int(run.steps_asked),
        "touchdown_times": [round(v, 4) for v in run.touchdowns],
        "ticks": int(len(tk["t"])),
        "max_V": float(np.max(tk["V"])) if len(tk["V"]) else None,
        "rms_tracking_error": float(np.sqrt(np.mean(te ** 2))) if len(te) else None,
        "max_tracking_error": float(np.max(te)) if len(te) else None,
        "max_torque_rate": float(np.max(tk["torque_rate"])) if len(tk["t"]) else None,
        "median_torque_rate": float(np.median(tk["torque_rate"])) if len(tk["t"]) else None,
        "ticks_torque_rate_above_0.1": int(np.sum(tk["torque_rate"] > 0.1)),
        "min_zmp_margin": float(np.min(margin)) if len(margin) else None,
        "ticks_without_stance_contact": int(np.sum(~np.isfinite(tk["zmp_margin"]))),
        "max_friction_ratio": float(np.max(fr)) if len(fr) else None,
        "min_width": float(np.min(tk["width"])) if len(tk["width"]) else None,
        "resets": int(np.sum(tk["reset"])),
        "infeasible_ticks": int(np.sum(tk["status"] == 1)),
        "status_counts": {str(int(k)): int(v) for k, v in zip(statuses, counts)},
        "max_stance_tilt_deg": float(np.max(tk["stance_tilt_deg"])) if len(tk["t"]) else None,
        "max_stance_slip_m": float(np.max(tk["stance_slip"])) if len(tk["t"]) else None,
        # the plant against the model (info.vdot_gap over V, median): in a step's first 15 ms and after 60 ms
        "vdot_gap_over_V": {"first_15ms": _gap_median(tk, 0.0, 0.015), "after_60ms": _gap_median(tk, 0.06, np.inf)},
        "plant": {"timestep": p.timestep, "solref": list(p.solref),
                  "friction": p.friction if p.friction is not None else run.plant.spec.contact.friction},
    }


__all__ = ["MjRun", "PushSpec", "both_soles_at_rest", "run_mujoco", "run_summary", "FAILURES"]
