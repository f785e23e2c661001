"""One continuous step in closed loop: a sampled controller driving the plant.

HIL style: the controller runs at its own rate (1 kHz by default) and its
torque is held (zero-order hold) over the plant's finer RK4 steps (10 kHz),
as on a robot whose firmware samples the encoders once per tick. The step
ends at touchdown (the swing foot reaching the ground after a minimum time),
at t_max, or when the state is lost (NaN, or the controller returns an error).

The HIL knobs (:class:`Hil`): Gaussian sensor noise on q and qdot, a
measurement delay of whole ticks (the controller at tick k sees the state of
tick k - d), and torque saturation in the plant (the motors give at most
``saturation``, whatever the controller asks). The control rate is the
scenario's (``dataclasses.replace(scenario, control_rate=...)``). For the
walking harness, ``ground`` gives the ground's height under the swing foot
and ``external`` a generalised force the plant adds (a push).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, Protocol

import numpy as np

from feasctrl_tools.progress import bar
from robot.robot_model import RobotModel

from .plant import Plant
from robot.scenario import Scenario


class Controller(Protocol):
    def step(self, t: float, x: np.ndarray) -> tuple[np.ndarray, Any]: ...


@dataclass(frozen=True)
class Hil:
    """HIL-style imperfections between the plant and the controller (defaults: none)."""

    noise_q: float = 0.0            # std of the Gaussian noise on each measured q_i (rad or m)
    noise_qd: float = 0.0           # ... on each measured qdot_i (rad/s or m/s)
    delay_ticks: int = 0            # the controller at tick k sees the state of tick k - delay_ticks
    saturation: np.ndarray | None = None  # the plant applies clip(u, -saturation, saturation)
    seed: int = 0

    @property
    def ideal(self) -> bool:
        return self.noise_q == 0 and self.noise_qd == 0 and self.delay_ticks == 0 and self.saturation is None


@dataclass
class Trace:
    """One row per controller tick (arrays), plus how the step ended."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    width: np.ndarray
    status: np.ndarray
    reset: np.ndarray
    V: np.ndarray
    step_completed: bool
    t_end: float
    x_end: np.ndarray
    touchdown_position: np.ndarray | None
    end_reason: str
    torque_violations: int
    extra: dict[str, np.ndarray] = field(default_factory=dict)
    saturated_ticks: int = 0        # ticks at which the plant's saturation cut the torque (HIL)

    def arrays(self) -> dict[str, np.ndarray]:
        d = dict(t=self.t, x=self.x, u=self.u, width=self.width, status=self.status, reset=self.reset, V=self.V)
        d.update(self.extra)
        return d


def run_step(controller: Controller, robot: RobotModel, scenario: Scenario, x0: np.ndarray,
             t_max: float | None = None, on_tick: Callable[[float, np.ndarray, np.ndarray, Any], None] | None = None,
             extra_fields: tuple[str, ...] = (), hil: Hil | None = None,
             ground: Callable[[np.ndarray], float] | None = None,
             external: Callable[[float, np.ndarray], np.ndarray | None] | None = None,
             progress: str | None = None) -> Trace:
    """Run one step from x0; ``on_tick(t, x_measured, u, info)`` sees every tick (for side-by-side checks).

    Trace.x holds the plant's true state at each tick; ``ground(p)`` is the
    ground height (m, the stance foot's frame) under the swing frame at p
    (default 0); ``external(t, x)`` a generalised force the plant adds; ``progress``: a tick bar
    with that description (feasctrl_tools/progress.py)."""
    spec = robot.spec
    pb = None
    if progress:
        pb = bar(total=int(round((spec.t_max if t_max is None else t_max) / scenario.control_dt)) + 1,
                 desc=progress, unit="tick", leave=False)
        user_tick = on_tick

        def on_tick(t, x, u, info):  # noqa: F811 (the bar, then the caller's callback)
            pb.update()
            if user_tick is not None:
                user_tick(t, x, u, info)
    hil = hil or Hil()
    rng = np.random.default_rng(hil.seed)
    plant = Plant(robot, scenario.plant_dt)
    u_max = robot.u_max
    T = spec.duration
    t_max = spec.t_max if t_max is None else t_max
    h = scenario.control_dt / scenario.substeps
    frame = scenario.touchdown_frame
    rows: dict[str, list] = {k: [] for k in ("t", "x", "u", "width", "status", "reset", "V", *extra_fields)}
    x = np.array(x0, float)
    violations = 0
    end_reason, completed, t_end, x_end, td_pos = "t_max", False, t_max, x, None
    k = 0
    saturated = 0
    history: list[np.ndarray] = []

    def clearance(xs: np.ndarray) -> float:
        p = plant.pin.frame_position(xs[: robot.n], frame)
        return float(p[2] - (ground(p) if ground is not None else 0.0))

    z_prev = clearance(x)
    while True:
        t = k * scenario.control_dt
        if t > t_max + 1e-12:
            break
        history.append(x.copy())
        x_meas = history[max(0, len(history) - 1 - hil.delay_ticks)]
        if hil.noise_q or hil.noise_qd:
            x_meas = x_meas + np.r_[rng.normal(0, hil.noise_q, robot.n), rng.normal(0, hil.noise_qd, robot.n)]
        u, info = controller.step(t, x_meas)
        u = np.asarray(u, float)
        rows["t"].append(t)
        rows["x"].append(x.copy())
        rows["u"].append(u.copy())
        rows["width"].append(info.width)
        rows["status"].append(info.status)
        rows["reset"].append(getattr(info, "reset", 0))
        rows["V"].append(info.V)
        for f in extra_fields:
            rows[f].append(np.copy(getattr(info, f)))
        if on_tick is not None:
            on_tick(t, x_meas, u, info)
        if info.status < 0 or not np.all(np.isfinite(u)):
            end_reason, t_end, x_end = "controller_error", t, x
            break
        violations += int(np.any(np.abs(u) > u_max * (1 + 1e-9)))
        if hil.saturation is not None:
            u_applied = np.clip(u, -hil.saturation, hil.saturation)
            saturated += int(np.any(u_applied != u))
        else:
            u_applied = u
        done = False
        for s in range(scenario.substeps):
            ts = t + s * h
            tau = u_applied
            if external is not None:
                f = external(ts, x)
                if f is not None:
                    tau = u_applied + f
            x_new = plant.rk4(x, tau, h)
            if not np.all(np.isfinite(x_new)):
                end_reason, t_end, x_end, done = "state_lost", ts, x, True
                break
            z = clearance(x_new)
            if ts + h > scenario.touchdown_after * T and z <= 0.0 < z_prev:
                a = z_prev / (z_prev - z)       # linear interpolation to z = 0
                t_end = ts + a * h
                x_end = x + a * (x_new - x)
                td_pos = plant.pin.frame_position(x_end[: robot.n], frame)
                end_reason, completed, done = "touchdown", True, True
                break
            x, z_prev = x_new, z
        if done:
            break
        k += 1
    if end_reason == "t_max":
        x_end = x
    if pb is not None:
        pb.close()
    arr = {key: np.array(v) for key, v in rows.items()}
    return Trace(t=arr.pop("t"), x=arr.pop("x"), u=arr.pop("u"), width=arr.pop("width"), status=arr.pop("status"),
                 reset=arr.pop("reset"), V=arr.pop("V"), step_completed=completed, t_end=float(t_end), x_end=x_end,
                 touchdown_position=td_pos, end_reason=end_reason, torque_violations=violations, extra=arr,
                 saturated_ticks=saturated)
