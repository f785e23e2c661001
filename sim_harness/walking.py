"""Walking: many steps in closed loop, with the impact and the leg swap between them.

Each step is one continuous phase (closed_loop.run_step) from the new
step's initial state to the swing foot's touchdown. At touchdown the plant
applies the rigid impact map and the leg swap (impact.py); the controller is
told through ``begin_step`` (feasctrl_begin_step: the step clock restarts at
t = 0 and alpha is re-fitted so the desired outputs start at the post-impact
outputs and end where the gait's do). Touchdown is detected here, in the
harness, as a firmware's foot-contact sensor would report it: the library
only sees states, and contact sensing is the robot's business.

World bookkeeping: the model is rooted at the stance foot, so each step has
a pose of that foot in the world (position, yaw, and for a mirroring leg swap
the parity of the mirror); world points are p + Rz(yaw) diag(1, parity, 1) r.

The step-to-step map P (post-impact state of step k -> that of step k + 1)
gives the gait's periodic orbit: its fixed point, and the eigenvalues of its
Jacobian by central differences (|lambda| < 1: the orbit is stable). A search
that does not reach its tolerance says so (``Orbit.converged``), and its
spectral radius is then no verdict.

Two stance models ([walking].stance_models = "per_leg"): the steps alternate
the legs, step k on leg k mod 2, whose model (leg 1's: the robot's mirror
image, robot/mirror.py) is the welded plant's, the impact map's and the
controller's (begin_step swaps the controller's leg); the world stays
mirrored every other step as with one model. The gait is then periodic over
two steps, and the orbit's map P is two steps: leg 0's, then leg 1's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import pinocchio as pin

from robot.contact import zmp, zmp_margin
from feasctrl_tools.progress import bar
from robot.robot_model import RobotModel

from .closed_loop import Hil, Trace, run_step
from .impact import ImpactMap, ImpactResult
from .pin_numerics import PinNumerics
from robot.scenario import Scenario


@dataclass
class Pose:
    """The stance foot's pose in the world."""

    p: np.ndarray = field(default_factory=lambda: np.zeros(3))
    yaw: float = 0.0
    parity: float = 1.0

    def matrix(self) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ np.diag([1.0, self.parity, 1.0])

    def world(self, r: np.ndarray) -> np.ndarray:
        return self.p + self.matrix() @ r

    def to_model(self, v: np.ndarray) -> np.ndarray:
        """A world vector (a force) in the model's frame."""
        return self.matrix().T @ v


@dataclass
class Push:
    """A force on a frame, constant over [t0, t0 + duration) of the walk's time (world axes, N)."""

    frame: str
    force: np.ndarray
    t0: float
    duration: float


@dataclass
class StepRecord:
    index: int
    pose: Pose                 # of the stance foot during this step
    trace: Trace
    impact: ImpactResult | None
    t_start: float             # walk time at the step's start
    resets: int
    min_width: float
    max_u_ratio: float
    step_length: float | None  # world distance (x-y) from this stance foot to the next
    zmp_margin: float | None   # min distance of the ZMP to the sole's edge over the step (m; flat feet)
    min_normal_force: float | None


@dataclass
class Walk:
    steps: list[StepRecord]
    end_reason: str            # "steps": all steps done; else how the last step ended
    x_final: np.ndarray

    @property
    def completed(self) -> int:
        return sum(1 for s in self.steps if s.trace.step_completed and s.impact is not None)

    @property
    def duration(self) -> float:
        return sum(s.trace.t_end for s in self.steps if s.trace.step_completed)

    @property
    def distance(self) -> float:
        done = [s for s in self.steps if s.step_length is not None]
        if not done:
            return 0.0
        last = done[-1]
        return float(np.linalg.norm((last.pose.world(last.trace.touchdown_position) - done[0].pose.p)[:2]))


class Walker:
    """Walks a robot: plant-side impact and leg swap, controller-side begin_step."""

    def __init__(self, robot: RobotModel, scenario: Scenario):
        w = robot.spec.walking
        if w is None:
            raise ValueError(f"{robot.spec.spec_path}: no [walking] section, the robot cannot swap legs")
        self.robot, self.scenario = robot, scenario
        self.frame = w.swing_frame
        self.mirror = w.mirror
        self.flat = robot.spec.contact is not None
        self.legs = 1 if robot.mirrored is None else 2
        self.impacts = [ImpactMap(robot.stance(k), self.frame, np.array(w.relabel), self.flat) for k in range(self.legs)]
        self.pins = [PinNumerics(robot.stance(k)) for k in range(self.legs)]
        self.impact, self.pin = self.impacts[0], self.pins[0]
        self.n = robot.n
        self.leg = 0          # the stance leg of the step in progress (step k: leg k mod 2)

    def use_leg(self, leg: int) -> None:
        """Make ``leg`` the stance leg of the next step (its model is the plant's)."""
        self.leg = leg % 2
        k = self.leg if self.legs == 2 else 0
        self.impact, self.pin = self.impacts[k], self.pins[k]

    # -- one step -------------------------------------------------------------------------------------
    def next_pose(self, pose: Pose, x_pre: np.ndarray) -> Pose:
        q = x_pre[: self.n]
        model, data = self.pin.model, self.pin.data
        pin.framesForwardKinematics(model, data, q)
        F = data.oMf[model.getFrameId(self.frame)]
        yaw = float(pin.rpy.matrixToRpy(F.rotation)[2]) if self.flat else 0.0
        return Pose(p=pose.world(F.translation), yaw=pose.yaw + pose.parity * yaw,
                    parity=pose.parity * (-1.0 if self.mirror else 1.0))

    def step(self, controller, x: np.ndarray, pose: Pose, t_start: float, *, hil: Hil | None = None,
             terrain: Callable[[np.ndarray], float] | None = None, pushes: tuple[Push, ...] = (),
             on_tick=None):
        """One step from x (the controller already told of it); returns (trace, impact or None, next pose)."""
        ground = None
        if terrain is not None:
            def ground(p_model: np.ndarray) -> float:
                return terrain(pose.world(p_model)) - pose.p[2]
        external = None
        if pushes:
            model, data = self.pin.model, self.pin.data

            def external(ts: float, xs: np.ndarray) -> np.ndarray | None:
                tw = t_start + ts
                f = np.zeros(self.n)
                hit = False
                for pu in pushes:
                    if pu.t0 <= tw < pu.t0 + pu.duration:
                        J = pin.computeFrameJacobian(model, data, xs[: self.n], model.getFrameId(pu.frame),
                                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
                        f += J[:3].T @ pose.to_model(np.asarray(pu.force, float))
                        hit = True
                return f if hit else None
        tr = run_step(controller, self.robot.stance(self.leg), self.scenario, x, hil=hil, ground=ground,
                      external=external, on_tick=on_tick)
        if tr.end_reason != "touchdown":
            return tr, None, None
        return tr, self.impact(tr.x_end), self.next_pose(pose, tr.x_end)

    # -- many steps -----------------------------------------------------------------------------------
    def walk(self, controller, x0: np.ndarray, steps: int, *, hil: Hil | None = None,
             terrain: Callable[[np.ndarray], float] | None = None, pushes: tuple[Push, ...] = (),
             begin_first: bool = False, on_tick=None, on_begin_step=None, progress: str | None = None) -> Walk:
        """Walk ``steps`` steps from x0 (the first step's initial state). ``begin_first``: call
        begin_step on x0 too (otherwise the controller's configured alpha drives the first step).
        ``on_tick(t, x, u, info)`` sees every tick, ``on_begin_step(x_post)`` every leg swap;
        ``progress``: a bar over the steps with that description (feasctrl_tools/progress.py)."""
        with bar(total=steps, desc=progress, unit="step", leave=False, **({} if progress else {"disable": True})) as pb:
            return self._walk(controller, x0, steps, hil, terrain, pushes, begin_first, on_tick, on_begin_step, pb)

    def _walk(self, controller, x0, steps, hil, terrain, pushes, begin_first, on_tick, on_begin_step, pb) -> Walk:
        pose, t_walk, x = Pose(), 0.0, np.array(x0, float)
        records: list[StepRecord] = []
        end = "steps"
        self.use_leg(0)
        if begin_first:
            # begin_step swaps the controller's stance leg: from leg 1, so that the first step is leg 0's.
            if hasattr(controller, "set_stance"):
                controller.set_stance(1)
            st = controller.begin_step(x)
            if st != 0:
                return Walk(records, f"begin_step status {st}", x)
        for k in range(steps):
            tr, imp, nxt = self.step(controller, x, pose, t_walk, hil=hil, terrain=terrain, pushes=pushes,
                                     on_tick=on_tick)
            rec = self._record(k, pose, tr, imp, nxt, t_walk, controller)
            records.append(rec)
            pb.update()
            if imp is None:
                end = tr.end_reason
                break
            t_walk += tr.t_end
            x, pose = imp.x_post, nxt
            self.use_leg(self.leg + 1)
            if on_begin_step is not None:
                on_begin_step(x)
            st = controller.begin_step(x)
            if st == 0 and hasattr(controller, "forget_torque"):
                # The ideal impact map makes the torque jump: the slew-rate rows start afresh (docs/feasibility.md: "No chatter").
                st = controller.forget_torque()
            if st != 0:
                end = f"begin_step status {st}"
                break
        return Walk(records, end, x)

    def _record(self, k, pose, tr, imp, nxt, t_start, controller) -> StepRecord:
        u_max = np.asarray(getattr(controller, "u_max", self.robot.u_max), float)
        margin = fz = None
        if self.flat and len(tr.t):
            c = self.robot.spec.contact
            z = contact_history(self.pin, tr)
            margin, fz = float(zmp_margin(c, z).min()), float(z[:, 2].min())
        length = None
        if nxt is not None:
            length = float(np.linalg.norm((nxt.p - pose.p)[:2]))
        return StepRecord(index=k, pose=pose, trace=tr, impact=imp, t_start=t_start, resets=int(np.sum(tr.reset)),
                          min_width=float(np.min(tr.width)) if len(tr.t) else float("nan"),
                          max_u_ratio=float(np.max(np.abs(tr.u) / u_max)) if len(tr.t) else float("nan"),
                          step_length=length, zmp_margin=margin, min_normal_force=fz)


def contact_history(pn: PinNumerics, tr: Trace) -> np.ndarray:
    """Per tick, (ZMP x, ZMP y, normal force) of the stance sole under the torques the plant applied."""
    n = pn.model.nv
    out = []
    for x, u in zip(tr.x, tr.u):
        qdd = pn.forward_dynamics(x[:n], x[n:], u)
        out.append(zmp(pn.contact_wrench(x[:n], x[n:], qdd)))
    return np.array(out)


# -- the periodic orbit --------------------------------------------------------------------------------

@dataclass
class Orbit:
    """The search's result. ``converged``: the last iteration moved x by less than ``tol``; if not,
    x_star is only the last iterate, the Jacobian is P's there, and its spectral radius says
    nothing about the gait's stability (``stable`` is None)."""

    x_star: np.ndarray          # post-impact state on the orbit (fixed point of P), or the last iterate
    residual: float             # max |P(x) - x| of the last iteration
    jacobian: np.ndarray
    eigenvalues: np.ndarray     # sorted by magnitude, largest first
    step_time: float
    step_length: float
    converged: bool = True
    iterations: int = 0         # iterations of P done
    tol: float = 0.0            # the residual asked for

    @property
    def spectral_radius(self) -> float:
        """Of the Jacobian at x_star: a stability verdict only if ``converged``."""
        return float(np.max(np.abs(self.eigenvalues)))

    @property
    def stable(self) -> bool | None:
        """spectral radius < 1 on a converged orbit; None when the search did not converge."""
        return bool(self.spectral_radius < 1.0) if self.converged else None

    def verdict(self) -> str:
        """One line: the stability verdict, or that the search did not converge (and no verdict)."""
        if not self.converged:
            return (f"NOT CONVERGED: fixed-point residual {self.residual:.1e} > {self.tol:.0e} after {self.iterations} "
                    f"iterations; spectral radius {self.spectral_radius:.4g} at the last iterate (no stability verdict)")
        return (f"spectral radius {self.spectral_radius:.4f} ({'stable' if self.stable else 'unstable'}), "
                f"fixed-point residual {self.residual:.1e} after {self.iterations} iterations")


def step_map(walker: Walker, make_controller: Callable[[], object], x_post: np.ndarray, leg: int = 0):
    """P(x_post): a fresh controller told of the step (on stance leg ``leg``), one step, the impact and
    the leg swap."""
    ctrl = make_controller()
    if walker.legs == 2:
        ctrl.set_stance(leg ^ 1)        # begin_step swaps it to ``leg``
    walker.use_leg(leg)
    try:
        if ctrl.begin_step(x_post) != 0:
            return None, None
        tr, imp, nxt = walker.step(ctrl, x_post, Pose(), 0.0)
    finally:
        walker.use_leg(0)
    if imp is None:
        return None, tr
    return imp.x_post, tr


def gait_map(walker: Walker, make_controller: Callable[[], object], x_post: np.ndarray):
    """The gait's period: one step (one stance model), or leg 0's step then leg 1's (two)."""
    x, tr = step_map(walker, make_controller, x_post, 0)
    if walker.legs == 1 or x is None:
        return x, tr
    return step_map(walker, make_controller, x, 1)


def periodic_orbit(walker: Walker, make_controller: Callable[[], object], x_guess: np.ndarray,
                   iterations: int = 30, tol: float = 1e-10, h: float = 1e-6, progress: str | None = None) -> Orbit:
    """The fixed point of P by iterating it from x_guess (the gait is attractive or this fails),
    then its Jacobian by central differences of step h (``progress``: a bar over the step maps)."""
    N = len(x_guess)
    with bar(total=iterations + 1 + 2 * N, desc=progress, unit="step", leave=False,
             **({} if progress else {"disable": True})) as pb:
        def counted(x):
            pb.update()
            return gait_map(walker, make_controller, x)
        return _periodic_orbit(walker, counted, x_guess, iterations, tol, h)


def _periodic_orbit(walker, P, x_guess, iterations, tol, h) -> Orbit:
    """periodic_orbit's work, P(x_post) -> (next x_post, trace) the step map."""
    x = np.array(x_guess, float)
    res = np.inf
    done = 0
    for _ in range(iterations):
        xn, _ = P(x)
        if xn is None:
            raise RuntimeError("the step-to-step map left the gait (a step did not end in touchdown)")
        res = float(np.max(np.abs(xn - x)))
        x = xn
        done += 1
        if res < tol:
            break
    _, tr = P(x)
    N = len(x)
    Jm = np.zeros((N, N))
    for i in range(N):
        e = np.zeros(N)
        e[i] = h * max(1.0, abs(x[i]))
        xp, _ = P(x + e)
        xm, _ = P(x - e)
        if xp is None or xm is None:
            raise RuntimeError("a perturbed step did not end in touchdown")
        Jm[:, i] = (xp - xm) / (2 * e[i])
    ev = np.linalg.eigvals(Jm)
    ev = ev[np.argsort(-np.abs(ev))]
    q = tr.x_end[: walker.n]
    pn = getattr(walker, "pins", [walker.pin])[-1]     # the model of P's last step
    length = float(np.linalg.norm(pn.frame_position(q, walker.frame)[:2]))
    return Orbit(x_star=x, residual=res, jacobian=Jm, eigenvalues=ev, step_time=tr.t_end, step_length=length,
                 converged=bool(res < tol), iterations=done, tol=tol)
